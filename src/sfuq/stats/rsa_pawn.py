"""SALib's output-space RSA (:func:`SALib.analyze.rsa.analyze`, ``target="Y"``) and PAWN
(:func:`SALib.analyze.pawn.analyze`) statistics, the same numbers, without the work their
results do not need.

RSA compares, per quantile bin of the output and per parameter, the parameter's values in the
bin with the others by scipy's two-sample Cramer-von Mises statistic
(:func:`scipy.stats.cramervonmises_2samp`), which sorts both parts and ranks the pooled sample
again for each of the ``bins x d`` comparisons. The pooled sample is always the whole column,
and a value's mid-rank (``rankdata(method="average")``: the ordinal rank of the first of its
ties plus half their number less one, exact in floating point) depends only on the column, so
the ranks are computed once per parameter, in sorted order; each comparison takes the ranks of
its two parts in that order (both then sorted, as scipy's are) and evaluates scipy's own
expressions on them (its sums are numpy's pairwise sums over the same arrays).

PAWN computes, per conditioning slide of each parameter, scipy's two-sample
Kolmogorov-Smirnov distance (:func:`scipy.stats.ks_2samp`) between the output in the slide and
the whole output. scipy sorts the whole output again for each slide and computes a p-value
that PAWN does not read (the Kolmogorov distribution's survival function, most of its cost).
Here the output is sorted once, the distance is evaluated by scipy's operations on the sorted
samples, and where scipy's distance is not that expression (its exact method, with at most
:data:`KS_EXACT_LIMIT` values on both sides, rounds the distance to a multiple of
``1 / lcm(n1, n2)``) scipy's own function runs.

:func:`fast_path_holds` checks, once per process, both functions against SALib on test samples
(another numpy or scipy could compute otherwise); where they differ the caller runs SALib.
Non-finite values and parts too small for scipy are left to SALib as well (None).
"""

from __future__ import annotations

from functools import cache

import numpy as np

__all__ = ["KS_EXACT_LIMIT", "fast_path_holds", "pawn_statistics", "rsa_statistics"]

KS_EXACT_LIMIT = 10000
"""scipy's ``MAX_AUTO_N``: ``ks_2samp``'s method "auto" is exact when neither sample is
larger."""


def _cvm_statistic(ranks_sorted: np.ndarray, inside: np.ndarray) -> float:
    """scipy's ``cramervonmises_2samp(x[inside], x[~inside]).statistic`` from the column's
    mid-ranks in sorted order and the mask of the first part in that order."""
    rx = ranks_sorted[inside]
    ry = ranks_sorted[~inside]
    nx, ny = rx.size, ry.size
    u = (nx * np.sum((rx - np.arange(1, nx + 1, dtype=np.float64)) ** 2)
         + ny * np.sum((ry - np.arange(1, ny + 1, dtype=np.float64)) ** 2))
    k, n = nx * ny, nx + ny
    return float(u / (k * n) - (4 * k - 1) / (6 * n))


def _midranks_sorted(col: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The column's sort permutation and its mid-ranks in sorted order (scipy's
    ``rankdata(col, method="average")`` permuted)."""
    order = np.argsort(col, kind="stable")
    v = col[order]
    first = np.concatenate([[True], v[:-1] != v[1:]])
    starts = np.flatnonzero(first)
    counts = np.diff(starts, append=v.size)
    ranks = (starts + 1) + (counts - 1) / 2
    return order, np.repeat(ranks, counts)


def rsa_statistics(x: np.ndarray, y: np.ndarray, bins: int) -> np.ndarray | None:
    """SALib's ``rsa(X, y, bins, target="Y")``: the Cramer-von Mises statistic per output bin
    (rows) and parameter (columns), NaN where SALib leaves NaN; None where this module does not
    follow scipy (non-finite values, a part of fewer than two values).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, d)
        The parameters' values.
    y : numpy.ndarray, shape (n,)
        The output's values.
    bins : int
        Quantile bins of the output.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 1 or x.shape[0] != y.size or bins < 1:
        return None
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        return None
    n, d = x.shape
    seq = np.append(np.arange(0.0, 1.0, (1 / bins)), 1.0)
    quants = np.quantile(y, seq)
    masks = []
    for s in range(bins):  # SALib's bins and its test of each (the first closed below)
        b = ((quants[0] <= y) & (y <= quants[1]) if s == 0
             else (quants[s] < y) & (y <= quants[s + 1]))
        use = (np.count_nonzero(b) != 0 and len(y[~b]) != 0 and np.unique(y[b]).size > 1)
        if use and n - np.count_nonzero(b) < 2:
            return None  # scipy's too-small sample: its own handling
        masks.append(b if use else None)
    out = np.full((bins, d), np.nan)
    for i in range(d):
        order, ranks = _midranks_sorted(np.ascontiguousarray(x[:, i]))
        for s, b in enumerate(masks):
            if b is not None:
                out[s, i] = _cvm_statistic(ranks, b[order])
    return out


def _ks_statistic(a_sorted: np.ndarray, b_sorted: np.ndarray) -> float:
    """scipy's ``ks_2samp`` distance (two-sided, asymptotic method) of two sorted samples."""
    n1, n2 = a_sorted.size, b_sorted.size
    both = np.concatenate([a_sorted, b_sorted])
    cddiffs = (np.searchsorted(a_sorted, both, side="right") / n1
               - np.searchsorted(b_sorted, both, side="right") / n2)
    low = np.clip(-cddiffs[np.argmin(cddiffs)], 0, 1)
    high = cddiffs[np.argmax(cddiffs)]
    return float(low if low > high else high)


def pawn_statistics(x: np.ndarray, y: np.ndarray, slides: int) -> dict | None:
    """SALib's ``pawn.analyze(problem, X, Y, S=slides)``: its ``minimum``, ``median`` and
    ``maximum`` per parameter, or None where this module does not follow it (non-finite
    values).

    Parameters
    ----------
    x : numpy.ndarray, shape (n, d)
        The parameters' values.
    y : numpy.ndarray, shape (n,)
        The output's values.
    slides : int
        Conditioning slides per parameter (SALib's ``S``).
    """
    from scipy.stats import ks_2samp

    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if x.ndim != 2 or y.ndim != 1 or x.shape[0] != y.size or slides < 1 or not y.size:
        return None
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        return None
    d = x.shape[1]
    y_sorted = np.sort(y)
    step = 1 / slides
    temp = np.full((slides, d), np.nan)
    for i in range(d):
        seq = np.arange(0, 1 + step, step)
        col = x[:, i]
        q = np.nanquantile(col, seq)
        for s in range(slides):
            sel = y[(col >= q[s]) & (col < q[s + 1])]
            if len(sel) == 0:
                continue
            if max(sel.size, y.size) <= KS_EXACT_LIMIT:
                temp[s, i] = ks_2samp(sel, y).statistic
            else:
                temp[s, i] = _ks_statistic(np.sort(sel), y_sorted)
    out: dict[str, np.ndarray] = {k: np.empty(d) for k in ("minimum", "median", "maximum")}
    for i in range(d):
        p = temp[:, i]
        out["minimum"][i] = np.nanmin(p)
        out["median"][i] = np.nanmedian(p)
        out["maximum"][i] = np.nanmax(p)
    return out


@cache
def fast_path_holds() -> bool:
    """Whether :func:`rsa_statistics` and :func:`pawn_statistics` give SALib's numbers, bit
    for bit, on test samples in this process (numpy and scipy as installed): an output with
    ties (a clipped one) and a parameter with ties, PAWN on both sides of
    :data:`KS_EXACT_LIMIT`."""
    import warnings

    from SALib.analyze import pawn, rsa

    rng = np.random.default_rng(20261222)
    n = KS_EXACT_LIMIT + 500
    x = rng.random((n, 2))
    x[:, 1] = np.round(x[:, 1] * 40.0)  # ties in a parameter
    y = np.minimum(np.sin(6.0 * x[:, 0]) + 0.3 * rng.standard_normal(n), 0.8)  # ties in y
    problem = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0.0, 1.0], [0.0, 40.0]]}
    fmt = warnings.formatwarning
    ok = True
    try:
        with warnings.catch_warnings(record=True):
            # RSA: one rule whatever the size; PAWN: scipy's exact method below the limit,
            # the sorted-sample distance above it (the whole output, 3 slides)
            for size, bins, d in ((700, 7, 2), (n, 3, 1)):
                names = problem["names"][:d]
                sub = {"num_vars": d, "names": names, "bounds": problem["bounds"][:d]}
                xs, ys = x[:size, :d], y[:size]
                if size < n:
                    ours = rsa_statistics(xs, ys, bins)
                    ref = rsa.analyze(sub, xs, ys, bins=bins, target="Y")
                    ok &= ours is not None and all(
                        np.asarray(ref[k], dtype=float).tobytes() == ours[:, i].tobytes()
                        for i, k in enumerate(names))
                mine = pawn_statistics(xs, ys, bins)
                theirs = pawn.analyze(sub, xs, ys, S=bins)
                ok &= mine is not None and all(
                    np.asarray(theirs[k], dtype=float).tobytes() == mine[k].tobytes()
                    for k in ("minimum", "median", "maximum"))
    finally:
        warnings.formatwarning = fmt
    return bool(ok)
