"""Mergeable quantile summaries with a stated error bound: grouped log-bucket histograms.

The analyses of a study are per-chunk reductions merged at report time (:mod:`sfuq.analyses`).
Counts, sums and probabilities merge exactly; quantiles need a summary that merges. This module
holds one: :class:`LogHistogram`, a histogram on logarithmically spaced buckets, one per group
(a grid cell, a pressure), in the manner of the relative-error sketch of Masson, Rim and Lee
(2019, "DDSketch", PVLDB 12, 2195):

* bucket ``i`` holds the positive values in ``(gamma^(i-1), gamma^i]``, with
  ``gamma = (1 + alpha) / (1 - alpha)``, and stands for ``2 gamma^i / (gamma + 1)``, which lies
  within a relative ``alpha`` of every value in the bucket;
* ``+inf`` (e.g. a ceiling censored above the search bound) is counted per group and sorts above
  every finite value; NaN, ``-inf``, zero and negative values are refused;
* merging adds integer counts, so it is exact and independent of the order of the parts.

**Error bound.** :meth:`LogHistogram.quantile` follows :func:`numpy.quantile`'s default
("linear", Hyndman and Fan type 7): at h = (n - 1) p it interpolates between the order statistics
x_(j) and x_(j+1), j = floor(h), each replaced by its bucket's representative. Every
representative is within ``alpha`` of the value it replaces, so for positive data the estimate is
within a relative ``alpha`` of the exact sample quantile:
|q_hat - q| <= alpha q. An estimate is ``inf`` exactly when the exact quantile is. The tests check
this bound against :func:`numpy.quantile`.

Why not a library sketch: Apache DataSketches' KLL and REQ sketches bound the *rank* error (about
1.3% of n at k = 200), which on a per-cell median of launch mass spread over two decades is a
value error of several per cent, and they compact with a random coin, so two builds of the same
report could differ; the ``ddsketch`` package implements the same log buckets as here but adds
values one at a time in Python, far too slow for 10^8 values. This module vectorizes the
bucketing with numpy over all groups of a chunk at once (benchmarks/README.md compares them).

:class:`PairSum` and :class:`HistogramSum` fold many parts into one (the merge of a report's
chunks), :func:`unique_pairs` sums integer counts over equal (group, value) pairs, and
:func:`int_histogram_quantile` reads exact quantiles of integer data (e.g. engine counts) given
as counts per value.

Depends on numpy and :mod:`sfuq.errors` only; it knows nothing of studies or runs. Values are in
whatever unit the caller stores (Earth masses, kg, engines): a histogram keeps them as given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import SfuqError

__all__ = ["HistogramSum", "LogHistogram", "PairSum", "int_histogram_quantile", "unique_pairs"]


@dataclass
class LogHistogram:
    """Grouped log-bucket histograms of positive values (see the module docstring).

    Attributes
    ----------
    alpha : float
        Relative accuracy of every quantile, in (0, 0.5).
    n_groups : int
        Number of groups.
    group, bucket : numpy.ndarray of int64
        Occupied (group, bucket) pairs, sorted by group then bucket, each pair once.
    count : numpy.ndarray of int64
        Number of values in each occupied bucket.
    n_inf : numpy.ndarray of int64, shape (n_groups,)
        Number of ``+inf`` values per group.
    """

    alpha: float
    n_groups: int
    group: np.ndarray
    bucket: np.ndarray
    count: np.ndarray
    n_inf: np.ndarray

    # construction --------------------------------------------------------------------------

    @staticmethod
    def _gamma(alpha: float) -> float:
        if not 0.0 < alpha < 0.5:
            raise SfuqError(f"relative accuracy alpha must lie in (0, 0.5), got {alpha!r}")
        return (1.0 + alpha) / (1.0 - alpha)

    @classmethod
    def empty(cls, n_groups: int, alpha: float) -> LogHistogram:
        """A histogram with ``n_groups`` empty groups."""
        cls._gamma(alpha)
        z = np.zeros(0, dtype=np.int64)
        return cls(float(alpha), int(n_groups), z, z.copy(), z.copy(),
                   np.zeros(int(n_groups), dtype=np.int64))

    @classmethod
    def from_values(cls, values, groups, n_groups: int, alpha: float,
                    what: str = "values") -> LogHistogram:
        """Histogram of ``values`` [any positive unit], ``groups[i]`` naming the group of
        ``values[i]`` (integers in [0, n_groups)).

        Raises
        ------
        SfuqError
            If a value is NaN, ``-inf``, zero or negative (named by ``what``).
        """
        gamma = cls._gamma(alpha)
        x = np.asarray(values, dtype=float).ravel()
        g = np.asarray(groups, dtype=np.int64).ravel()
        if g.shape != x.shape:
            raise SfuqError(f"{what}: {x.size} values but {g.size} group labels")
        if g.size and (g.min() < 0 or g.max() >= n_groups):
            raise SfuqError(f"{what}: group labels outside [0, {n_groups})")
        inf = np.isposinf(x)
        bad = ~inf & ~(x > 0)  # NaN, -inf, zero, negative
        if bad.any():
            raise SfuqError(f"{what}: {int(bad.sum())} value(s) that are not positive "
                            f"(e.g. {x[bad][:3].tolist()}); a log histogram holds values > 0 "
                            "and +inf")
        n_inf = np.bincount(g[inf], minlength=n_groups).astype(np.int64)
        fin = ~inf
        b = np.ceil(np.log(x[fin]) / math.log(gamma)).astype(np.int64)
        gb = g[fin]
        out = cls.empty(n_groups, alpha)
        out.n_inf = n_inf
        if b.size:
            out.group, out.bucket, out.count = unique_pairs(gb, b, np.ones(b.size, np.int64))
        return out

    # merging -------------------------------------------------------------------------------

    def merge(self, other: LogHistogram) -> LogHistogram:
        """The histogram of the union of both data sets (exact; order does not matter)."""
        if other.alpha != self.alpha or other.n_groups != self.n_groups:
            raise SfuqError(
                f"cannot merge histograms of alpha {self.alpha:g} / {self.n_groups} groups with "
                f"alpha {other.alpha:g} / {other.n_groups} groups"
            )
        g, b, c = unique_pairs(np.r_[self.group, other.group], np.r_[self.bucket, other.bucket],
                                np.r_[self.count, other.count])
        return LogHistogram(self.alpha, self.n_groups, g, b, c, self.n_inf + other.n_inf)

    # storage ------------------------------------------------------------------------------

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        """Plain arrays for an ``.npz`` file, keys ``<prefix>.<field>``."""
        return {f"{prefix}.alpha": np.array(self.alpha), f"{prefix}.n_groups":
                np.array(self.n_groups), f"{prefix}.group": self.group,
                f"{prefix}.bucket": self.bucket, f"{prefix}.count": self.count,
                f"{prefix}.n_inf": self.n_inf}

    @classmethod
    def from_arrays(cls, arrays, prefix: str) -> LogHistogram:
        """Inverse of :meth:`to_arrays`."""
        return cls(float(arrays[f"{prefix}.alpha"]), int(arrays[f"{prefix}.n_groups"]),
                   np.asarray(arrays[f"{prefix}.group"], dtype=np.int64),
                   np.asarray(arrays[f"{prefix}.bucket"], dtype=np.int64),
                   np.asarray(arrays[f"{prefix}.count"], dtype=np.int64),
                   np.asarray(arrays[f"{prefix}.n_inf"], dtype=np.int64))

    # queries -------------------------------------------------------------------------------

    @property
    def n_finite(self) -> np.ndarray:
        """Number of finite values per group."""
        return np.bincount(self.group, weights=self.count, minlength=self.n_groups
                           ).astype(np.int64)

    @property
    def n(self) -> np.ndarray:
        """Number of values per group (finite and ``+inf``)."""
        return self.n_finite + self.n_inf

    def representatives(self) -> np.ndarray:
        """The value each occupied bucket stands for [unit of the values]."""
        gamma = self._gamma(self.alpha)
        return 2.0 * np.exp(self.bucket * math.log(gamma)) / (gamma + 1.0)

    def bucket_edges(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) edge of each occupied bucket [unit of the values]."""
        lg = math.log(self._gamma(self.alpha))
        return np.exp((self.bucket - 1) * lg), np.exp(self.bucket * lg)

    def quantile(self, probs) -> np.ndarray:
        """Quantiles per group, shape (n_groups, len(probs)) [unit of the values].

        Type 7 ("linear") like :func:`numpy.quantile`, on the bucket representatives: within a
        relative ``alpha`` of the exact sample quantile; ``inf`` where the exact quantile is
        (it touches a ``+inf`` value with non-zero weight); NaN for an empty group.
        """
        p = np.atleast_1d(np.asarray(probs, dtype=float))
        n = self.n
        h = (np.maximum(n, 1) - 1)[:, None] * p[None, :]
        j = np.floor(h).astype(np.int64)
        frac = h - j
        j_hi = np.minimum(j + 1, np.maximum(n - 1, 0)[:, None])
        lo = self._gather(j)
        hi = self._gather(j_hi)
        with np.errstate(invalid="ignore"):
            val = lo + (hi - lo) * frac
        val = np.where(frac == 0.0, lo, val)
        val = np.where(np.isposinf(hi) & (frac > 0.0), np.inf, val)
        return np.where((n == 0)[:, None], np.nan, val)

    def _gather(self, ranks: np.ndarray) -> np.ndarray:
        """Order statistics at per-group ranks, ``ranks`` of shape (n_groups, k)."""
        nf = self.n_finite
        cum = np.cumsum(self.count)
        start = np.zeros(self.n_groups, dtype=np.int64)
        start[1:] = np.cumsum(nf)[:-1]
        reps = self.representatives()
        if reps.size == 0:
            return np.where(ranks >= nf[:, None], np.inf, np.nan)
        target = start[:, None] + ranks + 1
        idx = np.searchsorted(cum, target, side="left")
        idx = np.minimum(idx, reps.size - 1)
        return np.where(ranks >= nf[:, None], np.inf, reps[idx])

    def rank_value(self, ranks: np.ndarray) -> np.ndarray:
        """The ``ranks``-th smallest value (0-based) of each group, ``ranks`` of shape
        (n_groups, k); within ``alpha`` of the exact order statistic; ``inf`` among the
        ``+inf`` values."""
        return self._gather(np.asarray(ranks, dtype=np.int64))


class PairSum:
    """Sums of counts over (group, value) pairs, added a part at a time and folded a batch at a
    time: merging each part into the running total would re-sort the whole total once per
    part (quadratic in the number of chunks), this sorts it once per batch of ``batch`` pairs.
    Exact: the result does not depend on the batch size or the order of the parts.

    ``fold(g, v, c) -> (g, v, c)`` sums equal pairs (default the one-key encoding of bucket
    indices; a lexicographic sort for values too large to encode, as engine counts)."""

    def __init__(self, batch: int = 1 << 22, fold=None):
        self.batch = int(batch)
        self._fold = fold or unique_pairs
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self._pending = 0

    def add(self, g, v, c) -> None:
        """Add the triples (group, value, count) of one part."""
        self._parts.append((np.asarray(g, dtype=np.int64), np.asarray(v, dtype=np.int64),
                            np.asarray(c, dtype=np.int64)))
        self._pending += self._parts[-1][0].size
        if self._pending >= self.batch and len(self._parts) > 1:
            self._parts = [self.result()]
            self._pending = self._parts[0][0].size

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(group, value, count) of every occupied pair, sorted by group then value."""
        if len(self._parts) == 1:
            return self._parts[0]
        if not self._parts:
            z = np.zeros(0, dtype=np.int64)
            return z, z.copy(), z.copy()
        return self._fold(*(np.concatenate(x) for x in zip(*self._parts, strict=True)))


class HistogramSum:
    """:class:`LogHistogram` parts merged a batch at a time (see :class:`PairSum`); the same
    histogram as merging them one by one."""

    def __init__(self, batch: int = 1 << 22):
        self._pairs = PairSum(batch)
        self._first: LogHistogram | None = None
        self._n_inf: np.ndarray | None = None

    def add(self, h: LogHistogram) -> None:
        if self._first is None:
            self._first, self._n_inf = h, h.n_inf.copy()
        elif h.alpha != self._first.alpha or h.n_groups != self._first.n_groups:
            raise SfuqError(
                f"cannot merge histograms of alpha {self._first.alpha:g} / "
                f"{self._first.n_groups} groups with alpha {h.alpha:g} / {h.n_groups} groups")
        else:
            self._n_inf += h.n_inf
        self._pairs.add(h.group, h.bucket, h.count)

    def result(self) -> LogHistogram | None:
        """The merged histogram (None if nothing was added)."""
        if self._first is None:
            return None
        g, b, c = self._pairs.result()
        return LogHistogram(self._first.alpha, self._first.n_groups, g, b, c,
                            self._n_inf.copy())


def unique_pairs(g: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Sum the counts ``c`` over equal (g, b) pairs; pairs sorted by g then b.

    The pairs are encoded as one integer key g * span + (b - b_min); a dense ``bincount`` is used
    when the key range is small (the usual case within a chunk), a sort otherwise, and a
    lexicographic sort of the pairs when the key would not fit an int64 (values of any size,
    e.g. 10^18 engines). Counts are integers, so the result does not depend on the order of
    the input.
    """
    if g.size == 0:
        z = np.zeros(0, dtype=np.int64)
        return z, z.copy(), z.copy()
    b_min = int(b.min())
    span = int(b.max()) - b_min + 1
    n_keys = (int(g.max()) + 1) * span
    if n_keys >= 2**62:  # values too far apart to encode in one int64 key: sort the pairs
        order = np.lexsort((b, g))
        g, b, c = g[order], b[order], np.asarray(c)[order]
        first = np.flatnonzero(np.r_[True, (g[1:] != g[:-1]) | (b[1:] != b[:-1])])
        return g[first], b[first], np.add.reduceat(c, first).astype(np.int64)
    key = g * span + (b - b_min)
    if n_keys <= max(4 * g.size, 1 << 20):
        total = np.bincount(key, weights=c, minlength=n_keys)
        keys = np.flatnonzero(total)
        counts = total[keys].astype(np.int64)
    else:
        keys, inverse = np.unique(key, return_inverse=True)
        counts = np.bincount(inverse, weights=c).astype(np.int64)
    return keys // span, keys % span + b_min, counts


def int_histogram_quantile(counts: np.ndarray, probs) -> np.ndarray:
    """Exact type-7 quantiles of integer data given as counts per value.

    Parameters
    ----------
    counts : numpy.ndarray, shape (n_groups, v)
        ``counts[g, k]`` = number of values equal to ``k`` in group ``g``.
    probs : sequence of float
        Quantile levels in [0, 1].

    Returns
    -------
    numpy.ndarray, shape (n_groups, len(probs))
        As :func:`numpy.quantile` of the expanded data; NaN for an empty group.
    """
    counts = np.asarray(counts, dtype=np.int64)
    p = np.atleast_1d(np.asarray(probs, dtype=float))
    n = counts.sum(axis=1)
    cum = np.cumsum(counts, axis=1)
    h = (np.maximum(n, 1) - 1)[:, None] * p[None, :]
    j = np.floor(h).astype(np.int64)
    frac = h - j
    j_hi = np.minimum(j + 1, np.maximum(n - 1, 0)[:, None])

    def at(r):
        return np.array([np.searchsorted(cum[g], r[g] + 1, side="left")
                         for g in range(counts.shape[0])], dtype=float).reshape(r.shape)

    lo, hi = at(j), at(j_hi)
    val = np.where(frac == 0.0, lo, lo + (hi - lo) * frac)
    return np.where((n == 0)[:, None], np.nan, val)
