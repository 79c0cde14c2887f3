"""The bootstrap sums of SALib's first- and total-order Sobol' estimators, compiled (numba).

For each bootstrap resample (a column of SALib's index array ``r``) SALib evaluates, on the
resampled rows ``A[r]``, ``B[r]`` and ``AB[r, j]`` of the Saltelli design (Saltelli et al.
2010),

* ``np.var(np.r_[A[r], B[r]], axis=0)``, the output's variance;
* ``np.mean(B[r] * (AB[r, j] - A[r]), axis=0)``, the numerator of S1 (eq. b of their table 2);
* ``np.mean((A[r] - AB[r, j]) ** 2, axis=0)``, twice the numerator of ST (eq. f).

numpy reduces such an (N, R) array along its first axis row after row, each column's sum in
row order; :func:`first_total_sums` adds the same terms in the same order (one pass over the
rows for every parameter at once, without the resampled copies), so its sums are numpy's to the
last bit, and the caller divides them as numpy's ``mean`` and ``var`` do. Values are those of
the outputs passed in (dimensionless once standardised).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["first_total_sums"]


@numba.njit(cache=True)
def first_total_sums(a, b, ab, r):  # pragma: no cover - compiled
    """The bootstrap sums of one Saltelli design.

    Parameters
    ----------
    a, b : numpy.ndarray, shape (N,)
        The outputs of the design's A and B matrices (float64, contiguous).
    ab : numpy.ndarray, shape (N, D)
        The outputs of the AB matrices, one column per parameter or group.
    r : numpy.ndarray, shape (N, R)
        The bootstrap's row indices, one column per resample.

    Returns
    -------
    (var, s1, st, lo, hi)
        ``var`` (R,): ``np.var(np.r_[A[r], B[r]], axis=0)``; ``s1`` and ``st`` (D, R): the
        column sums of ``B[r] * (AB[r, j] - A[r])`` and ``(A[r] - AB[r, j]) ** 2``; ``lo``,
        ``hi``: the least and greatest resampled value.
    """
    n, m = r.shape
    d = ab.shape[1]
    tot = np.empty(m)
    lo, hi = np.inf, -np.inf
    for c in range(m):  # numpy's sum starts from the first row
        tot[c] = a[r[0, c]]
    for i in range(n):
        for c in range(m):
            v = a[r[i, c]]
            if i:
                tot[c] += v
            lo = min(lo, v)
            hi = max(hi, v)
    for i in range(n):
        for c in range(m):
            v = b[r[i, c]]
            tot[c] += v
            lo = min(lo, v)
            hi = max(hi, v)
    mean = tot / (2 * n)
    sq = np.empty(m)
    for c in range(m):
        x = a[r[0, c]] - mean[c]
        sq[c] = x * x
    for i in range(1, n):
        for c in range(m):
            x = a[r[i, c]] - mean[c]
            sq[c] += x * x
    for i in range(n):
        for c in range(m):
            x = b[r[i, c]] - mean[c]
            sq[c] += x * x
    var = sq / (2 * n)
    s1 = np.empty((m, d))  # one resample's sums side by side
    st = np.empty((m, d))
    for c in range(m):
        k = r[0, c]
        for j in range(d):
            w = a[k] - ab[k, j]
            s1[c, j] = b[k] * (ab[k, j] - a[k])
            st[c, j] = w * w
    for i in range(1, n):
        for c in range(m):
            k = r[i, c]
            ak, bk = a[k], b[k]
            for j in range(d):
                abj = ab[k, j]
                w = ak - abj
                s1[c, j] += bk * (abj - ak)
                st[c, j] += w * w
    return var, s1.T, st.T, lo, hi
