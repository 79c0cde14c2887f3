"""Borgonovo's delta of one parameter, as SALib's given-data estimator computes it
(:func:`SALib.analyze.delta.analyze`, ``method="delta"``), bit for bit and several times faster.

SALib's estimator (Plischke, Borgonovo and Smith 2013, eqs. 26 and 30) cuts the sample into
``M`` classes of the parameter's ranks and, per class, integrates the absolute difference of two
Gaussian kernel density estimates of the output (Silverman's bandwidth,
:class:`scipy.stats.gaussian_kde`) on a 100-point grid; it repeats that on ``num_resamples``
bootstrap resamples for the bias correction and its half-width, for each of its variants
("balanced", "raw", "step"). Nearly all of its time goes into the kernel sums and into the
per-class Python overhead of building a :class:`~scipy.stats.gaussian_kde`.

:func:`delta_analyze` takes the same draws from numpy's global generator, in the same order
(SALib's own resampling functions draw them), and evaluates the same floating-point operations
in the same order: the bandwidth through numpy's own covariance operations, the kernel sums
compiled with numba (one term per sample, added in sample order, each sample's row of terms
computed once however often the bootstrap drew it), the trapezoid sum as numpy's pairwise sum.
It returns what SALib returns for the keys the caller reads, or None where it does not follow
SALib (a "step" variant to compute, a degenerate class or sample, non-finite values): the caller
then runs SALib itself, which draws the same numbers again from the same seed.

:func:`fast_path_holds` checks, once per process, that this gives SALib's numbers on a test
sample (another numpy, scipy or BLAS could round differently); where it does not, the caller
uses SALib throughout.
"""

from __future__ import annotations

import math
from functools import cache

import numba
import numpy as np

__all__ = ["delta_analyze", "fast_path_holds"]

GRID = 100
"""Points of SALib's output grid."""

_NORM = math.pow(2 * math.pi, -0.5)
"""The Gaussian kernel's normalisation in one dimension, as scipy's kernel sum computes it."""


class _Unlike(Exception):
    """The case is not one this module follows SALib on: run SALib."""


@numba.njit(cache=True)
def _block_sum(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise sum of a block of at most 128 values, ``a[lo:lo + n]``."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
    r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
    i = 8
    while i < n - (n % 8):
        r0 += a[lo + i]
        r1 += a[lo + i + 1]
        r2 += a[lo + i + 2]
        r3 += a[lo + i + 3]
        r4 += a[lo + i + 4]
        r5 += a[lo + i + 5]
        r6 += a[lo + i + 6]
        r7 += a[lo + i + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[lo + i]
        i += 1
    return res


@numba.njit(cache=True)
def _pairwise_sum(a, lo, n):  # pragma: no cover - compiled
    """numpy's pairwise summation of ``a[lo:lo + n]`` (float64, contiguous): blocks of at
    most 128 values, halves split at a multiple of 8, summed as numpy's recursion does (an
    explicit stack: numba caches no recursive function)."""
    if n <= 128:
        return _block_sum(a, lo, n)
    # post-order walk of the halving tree; each entry (lo, n, state)
    los = np.empty(64, dtype=np.int64)
    ns = np.empty(64, dtype=np.int64)
    done = np.zeros(64, dtype=np.int64)
    vals = np.empty(64)
    top = 0
    los[0], ns[0], done[0] = lo, n, 0
    while True:
        cl, cn = los[top], ns[top]
        if cn <= 128 or done[top] == 2:
            if cn <= 128:
                v = _block_sum(a, cl, cn)
            else:
                v = vals[top]
            if top == 0:
                return v
            top -= 1
            if done[top] == 1:  # the left half's sum: keep it, walk the right half
                vals[top] = v
                done[top] = 3
                h = ns[top] // 2
                h -= h % 8
                top += 1
                los[top], ns[top], done[top] = los[top - 1] + h, ns[top - 1] - h, 0
            else:  # the right half's: left + right
                vals[top] = vals[top] + v
                done[top] = 2
            continue
        done[top] = 1
        h = cn // 2
        h -= h % 8
        top += 1
        los[top], ns[top], done[top] = cl, h, 0


@numba.njit(cache=True)
def _kde(vals, keys, lo, n, inv, norm, w, grid, slot, terms, out):  # pragma: no cover
    """scipy's one-dimensional Gaussian kernel sum of ``vals[lo:lo + n]`` on ``grid`` into
    ``out``: whitened by ``inv`` (the inverse bandwidth), terms ``w * exp(-r**2 / 2) * norm``
    added in sample order; a sample drawn again (same key) reuses its row of terms."""
    m = grid.size
    xi = np.empty(m)
    for j in range(m):
        out[j] = 0.0
        xi[j] = grid[j] * inv
    used = 0
    for i in range(lo, lo + n):
        k = keys[i]
        u = slot[k]
        if u < 0:
            u = used
            slot[k] = u
            used += 1
            p = vals[i] * inv
            for j in range(m):
                r = p - xi[j]
                arg = r * r
                terms[u, j] = w * (math.exp(-arg / 2.0) * norm)
        for j in range(m):
            out[j] += terms[u, j]
    for i in range(lo, lo + n):
        slot[keys[i]] = -1


@numba.njit(cache=True)
def _d_hat(vals, keys, starts, lens, inv, norm, w, grid, dgrid, nkeys):  # pragma: no cover
    """SALib's ``calc_delta`` of one resample: segment 0 is the whole resample, the others
    its classes (empty and constant ones left out), in class order."""
    m = grid.size
    slot = np.full(nkeys, -1, dtype=np.int64)
    terms = np.empty((lens[0], m))
    fy = np.empty(m)
    fyc = np.empty(m)
    t = np.empty(m - 1)
    _kde(vals, keys, starts[0], lens[0], inv[0], norm[0], w[0], grid, slot, terms, fy)
    big_n = lens[0]
    d_hat = 0.0
    for b in range(1, starts.size):
        _kde(vals, keys, starts[b], lens[b], inv[b], norm[b], w[b], grid, slot, terms, fyc)
        for j in range(m - 1):
            t[j] = dgrid[j] * (abs(fy[j + 1] - fyc[j + 1]) + abs(fy[j] - fyc[j])) / 2.0
        d_hat += (lens[b] / (2 * big_n)) * _pairwise_sum(t, 0, m - 1)
    return d_hat


@cache
def _weights(n: int):
    """scipy's kernel weights of ``n`` samples and the constants numpy's weighted covariance
    and Silverman's factor derive from them alone."""
    from scipy.stats import gaussian_kde

    w = np.ones(n) / n
    wgt = np.broadcast_to(w, (1, n))
    scl = wgt.sum(axis=(1,), dtype=np.float64)
    fact = scl[0] - 1 * np.sum(w * w) / scl[0]
    if not fact > 0:
        raise _Unlike("too few samples")
    factor = gaussian_kde(np.arange(n, dtype=float) % 3.0, bw_method="silverman").factor
    return w, wgt, scl, np.true_divide(1, fact), factor


def _bandwidth(a: np.ndarray) -> float:
    """The Cholesky factor of ``gaussian_kde(a, bw_method="silverman")``'s covariance [units of
    ``a``], through the operations of :func:`numpy.cov` with its weights."""
    w, wgt, scl, inv_fact, factor = _weights(a.size)
    x = np.array(a, ndmin=2, dtype=np.float64)
    avg = np.multiply(x, wgt, dtype=np.float64).sum(axis=(1,)) / scl
    x -= avg[:, None]
    c = np.dot(x, (x * w).T)
    c *= inv_fact
    cov = float(c[0, 0])
    if not (math.isfinite(cov) and cov > 0.0):
        raise _Unlike("singular covariance")
    return math.sqrt(cov) * factor


@numba.njit(cache=True)
def _segments(y, idx, rank_x, n_ranks, m):  # pragma: no cover - compiled
    """The kernel sums' inputs of SALib's ``calc_delta(Y[idx], Ygrid, X[idx], m)``: the
    values and keys (indices into ``y``) of the whole resample, then of each of its classes
    of ranks of ``X[idx]`` (empty and constant ones left out), in class order, and each
    segment's length.

    ``rank_x`` holds the dense rank (0 to ``n_ranks - 1``) of each value of X, so that the
    stable counting sorts below give the permutations of numpy's stable ``argsort`` of
    ``X[idx]`` and of the class of each sample."""
    n = idx.size
    n_cls = m.size - 1
    # ranks 1..n of X[idx], ties in sample order (numpy's stable argsort)
    first = np.zeros(n_ranks + 1, dtype=np.int64)
    for i in range(n):
        first[rank_x[idx[i]] + 1] += 1
    for r in range(n_ranks):
        first[r + 1] += first[r]
    cls = np.empty(n, dtype=np.int64)
    counts = np.zeros(n_cls + 1, dtype=np.int64)
    for i in range(n):
        r = rank_x[idx[i]]
        rank = first[r] + 1
        first[r] += 1
        # numpy's searchsorted(m, rank, side="left") - 1
        lo, hi = 0, m.size
        while lo < hi:
            mid = (lo + hi) // 2
            if m[mid] < rank:
                lo = mid + 1
            else:
                hi = mid
        c = lo - 1
        cls[i] = c
        counts[c + 1] += 1
    for c in range(n_cls):
        counts[c + 1] += counts[c]
    order = np.empty(n, dtype=np.int64)
    for i in range(n):  # a stable sort by class
        c = cls[i]
        order[counts[c]] = i
        counts[c] += 1
    vals = np.empty(2 * n)
    keys = np.empty(2 * n, dtype=np.int64)
    lens = np.empty(n_cls + 1, dtype=np.int64)
    for i in range(n):
        vals[i] = y[idx[i]]
        keys[i] = idx[i]
    lens[0] = n
    used, kept, start = n, 1, 0
    for c in range(n_cls):
        stop = counts[c]  # the end of class c after the sort
        if stop == start:
            continue
        lo_v = hi_v = vals[order[start]]
        for k in range(start, stop):
            v = vals[order[k]]
            lo_v = min(lo_v, v)
            hi_v = max(hi_v, v)
        if hi_v - lo_v != 0.0:  # numpy's ptp
            for k in range(start, stop):
                vals[used + k - start] = vals[order[k]]
                keys[used + k - start] = idx[order[k]]
            used += stop - start
            lens[kept] = stop - start
            kept += 1
        start = stop
    return vals[:used], keys[:used], lens[:kept]


def _calc_delta(y, idx, rank_x, m, grid, dgrid, value: bool = True,
                regular: bool = False) -> float:
    """SALib's ``calc_delta`` of the resample ``idx``; ``value`` False: only the checks of its
    segments' bandwidths (raising where SALib's would fail), no kernel sums (returns NaN).
    ``regular``: ``y`` is :func:`_regular`, so that no bandwidth of a resample with two
    distinct values fails; a constant resample is refused (then SALib runs, whatever its own
    bandwidth gives)."""
    if not value and regular:
        yi = y[idx]
        if yi.min() == yi.max():
            raise _Unlike("constant resample")
        return math.nan
    vals, keys, lens_a = _segments(y, np.asarray(idx, dtype=np.int64), rank_x[0], rank_x[1], m)
    starts = np.concatenate([[0], np.cumsum(lens_a)[:-1]]).astype(np.int64)
    bands_a = np.array([_bandwidth(vals[a:a + n]) for a, n in zip(starts.tolist(),
                                                                  lens_a.tolist(),
                                                                  strict=True)],
                       dtype=np.float64)
    if not value:
        return math.nan
    inv = 1.0 / bands_a
    norm = _NORM / bands_a
    w = 1.0 / lens_a.astype(np.float64)  # np.ones(n) / n
    return float(_d_hat(vals, keys, starts, lens_a, inv, norm, w, grid, dgrid, y.size))


def _more_resamples(x, n, mode, bin_edges, name, mcs, resamples) -> list:
    """SALib's further resamples, ``obtain_resampled_subset(..., warn_print=False)`` drawn
    ``resamples`` times, after a first draw that passed its checks (they do not depend on
    the draw): the balanced variant's bins of ``x`` are found once, and each resample draws
    the same numbers from each bin in turn (``np.random.choice``, as SALib does)."""
    from SALib.analyze.delta import obtain_bins_indices, obtain_resampled_subset

    if mode != "balanced":
        return [obtain_resampled_subset(x, n, mode, bin_edges, name, mcs, warn_print=False)
                for _ in range(resamples)]
    _, final = obtain_bins_indices(bin_edges, x, mcs)
    per_bin = n // len(final)
    remaining = n - per_bin * len(final)
    sizes = [(b, per_bin + (1 if i < remaining else 0)) for i, b in enumerate(final) if len(b)]
    return [np.concatenate([np.random.choice(b, size=k, replace=True)  # noqa: NPY002
                            for b, k in sizes]) for _ in range(resamples)]


def _regular(y: np.ndarray) -> bool:
    """Whether every part of ``y`` with two distinct values has a positive, finite bandwidth
    (:func:`_bandwidth` does not fail): its values are at most 1e100 in magnitude (no
    overflow) and distinct ones at least 1e-100 apart (then a part's largest deviation from
    its mean is at least 5e-101, and its squares do not underflow)."""
    u = np.unique(y)
    return bool(np.abs(u).max() <= 1e100 and (u.size < 2 or np.diff(u).min() >= 1e-100))


def _bias_reduced(y, x, m, grid, dgrid, resamples, conf_level, mode, bin_edges, name, mcs,
                  value: bool = True):
    """SALib's ``bias_reduced_delta``: the estimate and its bootstrap half-width; ``value``
    False: the same draws and checks without the kernel sums (NaN, NaN)."""
    from SALib.analyze.delta import obtain_resampled_subset
    from scipy.stats import norm

    regular = not value and _regular(y)

    _, inverse = np.unique(x, return_inverse=True)  # the dense ranks of x
    rank_x = (np.ascontiguousarray(inverse, dtype=np.int64).reshape(-1),
              int(inverse.max()) + 1)
    ind = obtain_resampled_subset(x, y.size, mode, bin_edges, name, mcs, warn_print=True)
    d_hat = _calc_delta(y, ind, rank_x, m, grid, dgrid, value, regular)
    r = _more_resamples(x, y.size, mode, bin_edges, name, mcs, resamples)
    d = np.empty(resamples)
    for i, r_i in enumerate(r):
        d[i] = _calc_delta(y, r_i, rank_x, m, grid, dgrid, value, regular)
    d = 2.0 * d_hat - d
    return d.mean(), norm.ppf(0.5 + conf_level / 2) * d.std(ddof=1)


def delta_analyze(x, y, num_resamples: int, conf_level: float, seed: int,
                  name: str = "x", compare: bool = True) -> dict | None:
    """``SALib.analyze.delta.analyze`` of one parameter with ``method="delta"``: its
    ``delta_raw``, ``delta_raw_conf`` and ``notes`` (one-element lists), or None where this
    module does not follow SALib (run SALib then).

    Parameters
    ----------
    x : numpy.ndarray, shape (n,) or (n, 1)
        The parameter's values.
    y : numpy.ndarray, shape (n,)
        The output's values.
    num_resamples, conf_level, seed : as SALib's
        ``seed`` (>= 1) seeds numpy's global generator, as SALib does; the caller restores it.
    name : str
        The parameter's name (SALib's messages).
    compare : bool
        Compute SALib's "balanced" variant too, for the note comparing it with the raw one
        (default). False: its draws are taken all the same (so that the raw variant's are
        SALib's) and it is checked as SALib would build it, but its kernel sums, nearly half
        of the time, are left out, and so is that note (``delta_raw`` and ``delta_raw_conf``
        are the same bits).
    """
    from SALib.analyze.delta import check_specified_bininfo

    x = np.ascontiguousarray(np.asarray(x, dtype=np.float64).reshape(-1))
    y = np.ascontiguousarray(np.asarray(y, dtype=np.float64))
    if (not seed or y.ndim != 1 or x.size != y.size or y.size < 2
            or not (np.isfinite(x).all() and np.isfinite(y).all()) or x.max() == x.min()):
        return None
    np.random.seed(seed)  # noqa: NPY002 - SALib's generator
    n = y.size
    exp = 2.0 / (7.0 + np.tanh((1500.0 - n) / 500.0))
    m = np.linspace(0, n, int(np.round(min(int(np.ceil(n**exp)), 48))) + 1)
    grid = np.linspace(np.min(y), np.max(y), GRID)
    dgrid = np.ascontiguousarray(np.diff(grid))
    mcs = max(int(n * 0.005), 10)
    bin_edges, note = check_specified_bininfo(bininfo=None, Xmin=x.min(), Xmax=x.max(),
                                              paramname=name)
    zeroes, nonzeroes = np.sum(x <= 0), np.sum(x > 0)
    if not (zeroes < mcs or nonzeroes < mcs):
        return None  # SALib's "step" variant would run
    try:
        out = {mode: _bias_reduced(y, x, m, grid, dgrid, num_resamples, conf_level, mode,
                                   bin_edges, name, mcs, compare or mode == "raw")
               for mode in ("balanced", "raw")}
    except Exception:  # noqa: BLE001 - any case SALib handles its own way (its notes)
        return None
    note += f"Step: too few samples. {zeroes} (<=0),   {nonzeroes} (>0); "
    diff = abs(out["balanced"][0] - out["raw"][0])
    if compare and diff > 0.1:
        note += f"Raw delta differs from balanced by {diff:.2f}; "
    return {"delta_raw": np.array([out["raw"][0]]), "delta_raw_conf": np.array([out["raw"][1]]),
            "notes": [note.strip() if note else ""]}


@cache
def fast_path_holds() -> bool:
    """Whether :func:`delta_analyze` gives SALib's numbers, bit for bit, on a test sample in
    this process (numpy, scipy and their BLAS as installed)."""
    import warnings

    from SALib.analyze import delta

    rng = np.random.default_rng(20261222)
    x = rng.random(300)
    y = np.minimum(np.sin(6.0 * x) + 0.3 * rng.standard_normal(300), 0.9)
    problem = {"num_vars": 1, "names": ["x"], "bounds": [[0.0, 1.0]]}
    state = np.random.get_state()  # noqa: NPY002
    fmt = warnings.formatwarning
    try:
        with warnings.catch_warnings(record=True):
            ours = delta_analyze(x, y, 3, 0.95, 7)
            ref = delta.analyze(problem, x[:, None], y, num_resamples=3, conf_level=0.95,
                                seed=7, method="delta")
    finally:
        warnings.formatwarning = fmt
        np.random.set_state(state)  # noqa: NPY002
    return (ours is not None
            and np.array_equal(ours["delta_raw"], ref["delta_raw"])
            and np.array_equal(ours["delta_raw_conf"], ref["delta_raw_conf"])
            and ours["notes"] == list(ref["notes"]))
