"""Gaussian copula: dependent priors with unchanged marginals.

A Gaussian copula with correlation matrix R couples d marginal distributions F_1 .. F_d: draw
normal scores z ~ N(0, R) and set x_j = F_j^-1(Phi(z_j)). Each x_j keeps its marginal F_j
exactly, and the dependence is that of z, read on the rank scale. For continuous marginals the
rank correlations of x follow from R in closed form (Kruskal 1958, J. Am. Stat. Assoc. 53, 814):

* Spearman's rho_S = (6 / pi) arcsin(r / 2), so r = 2 sin(pi rho_S / 6);
* Kendall's tau = (2 / pi) arcsin(r), so r = sin(pi tau / 2);

where r is the Pearson correlation of the normal scores (an entry of R). Prior files state rank
correlations; :func:`spearman_to_pearson` and :func:`kendall_to_pearson` give R. The two differ
little (at most 0.018 for Spearman), but the conversion makes the requested rank correlation the
one the sample realizes.

This module also holds

* the closed-form Gaussian conditionals of a subset of the scores given the rest
  (:meth:`GaussianCopula.conditional`), which the Shapley-effects design uses to resample some
  parameters with the others held fixed;
* Iman and Conover's rank reordering (:func:`iman_conover`), which imposes a rank correlation on
  a sample by permuting each column, so that a Latin hypercube keeps every column's strata.

Randomness follows SPEC 7 (``rng`` is None, an int, a SeedSequence or a Generator).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import linalg, special

from ..errors import DomainError

__all__ = [
    "GaussianCopula",
    "MIN_EIGENVALUE",
    "iman_conover",
    "kendall_to_pearson",
    "pearson_to_kendall",
    "pearson_to_spearman",
    "spearman_to_pearson",
]

MIN_EIGENVALUE = 1e-8
"""Smallest eigenvalue a copula correlation matrix may have [-]; below it the matrix counts as
not positive definite (its conditionals would be numerically singular)."""

# Unit-interval coordinates are kept strictly inside (0, 1) before Phi^-1, as the priors do
# (sfuq.priors.families.U_LOW, U_HIGH).
_U_LOW = 2.0**-53
_U_HIGH = 1.0 - 2.0**-53


def spearman_to_pearson(rho):
    """Pearson correlation of the normal scores that gives Spearman's ``rho`` [-].

    r = 2 sin(pi rho / 6) (Kruskal 1958), exact for a Gaussian copula with continuous marginals.

    >>> round(float(spearman_to_pearson(0.5)), 4)
    0.5176
    >>> round(float(pearson_to_spearman(spearman_to_pearson(0.3))), 12)
    0.3
    """
    return 2.0 * np.sin(np.pi * np.asarray(rho, dtype=float) / 6.0)


def pearson_to_spearman(r):
    """Spearman's rho of a Gaussian copula whose scores have Pearson correlation ``r`` [-]:
    (6 / pi) arcsin(r / 2)."""
    return 6.0 / np.pi * np.arcsin(np.asarray(r, dtype=float) / 2.0)


def kendall_to_pearson(tau):
    """Pearson correlation of the normal scores that gives Kendall's ``tau`` [-]:
    sin(pi tau / 2)."""
    return np.sin(np.pi * np.asarray(tau, dtype=float) / 2.0)


def pearson_to_kendall(r):
    """Kendall's tau of a Gaussian copula whose scores have Pearson correlation ``r`` [-]:
    (2 / pi) arcsin(r)."""
    return 2.0 / np.pi * np.arcsin(np.asarray(r, dtype=float))


def _check_correlation(corr, what: str = "corr") -> np.ndarray:
    """``corr`` as a float matrix, checked to be a correlation matrix.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) naming the argument and what is wrong with it.
    """
    try:
        r = np.array(corr, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DomainError(f"{what}: expected a square matrix of numbers, got {corr!r}") from exc
    if r.ndim != 2 or r.shape[0] != r.shape[1]:
        raise DomainError(f"{what}: a correlation matrix must be square (d, d), got shape "
                          f"{r.shape}")
    if not np.all(np.isfinite(r)):
        raise DomainError(f"{what}: a correlation matrix must be finite, got "
                          f"{int(np.count_nonzero(~np.isfinite(r)))} NaN or infinite entries")
    if not np.allclose(r, r.T, rtol=0.0, atol=1e-12):
        i, j = np.unravel_index(np.argmax(np.abs(r - r.T)), r.shape)
        raise DomainError(f"{what}: a correlation matrix must be symmetric, but entry [{i}, {j}] "
                          f"= {r[i, j]:g} and [{j}, {i}] = {r[j, i]:g}")
    if not np.allclose(np.diag(r), 1.0, rtol=0.0, atol=1e-12):
        i = int(np.argmax(np.abs(np.diag(r) - 1.0)))
        raise DomainError(f"{what}: a correlation matrix must have a unit diagonal, but entry "
                          f"[{i}, {i}] = {r[i, i]:g}")
    if r.size and np.linalg.eigvalsh(r)[0] <= MIN_EIGENVALUE:
        raise DomainError(
            f"{what}: a correlation matrix must be positive definite (smallest eigenvalue "
            f"{np.linalg.eigvalsh(r)[0]:.3g}, must be > {MIN_EIGENVALUE:g})"
        )
    r = (r + r.T) / 2.0
    np.fill_diagonal(r, 1.0)
    return r


class GaussianCopula:
    """A Gaussian copula over d variables with given marginal inverse CDFs.

    Parameters
    ----------
    corr : array_like, shape (d, d)
        Pearson correlation matrix R of the normal scores [-]; symmetric, unit diagonal and
        positive definite (smallest eigenvalue above :data:`MIN_EIGENVALUE`).
    ppfs : sequence of callables, optional
        Marginal inverse CDFs, ``ppf_j(u) -> x_j`` [unit of variable j] for u in (0, 1). Without
        them the variables are the standard normal scores themselves.
    names : sequence of str, optional
        Variable names (default ``x0, x1, ...``).

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) if ``corr`` is not such a matrix, or ``ppfs`` or ``names`` do not give
        one entry per variable.

    Notes
    -----
    Scores are drawn as z = e L^T with e standard normal and L the lower Cholesky factor of R,
    so that the first score is the first standard normal draw itself.
    """

    def __init__(self, corr, ppfs: Sequence[Callable] | None = None,
                 names: Sequence[str] | None = None):
        self.corr = _check_correlation(corr)
        self.corr.setflags(write=False)
        d = self.corr.shape[0]
        if ppfs is not None and len(ppfs) != d:
            raise DomainError(f"ppfs: {len(ppfs)} marginal ppfs for {d} variables (a "
                              f"{d} x {d} corr): give one per variable")
        self.ppfs = None if ppfs is None else tuple(ppfs)
        self.names = tuple(names) if names is not None else tuple(f"x{j}" for j in range(d))
        if len(self.names) != d:
            raise DomainError(f"names: {len(self.names)} names for {d} variables (a "
                              f"{d} x {d} corr): give one per variable")
        self._chol = np.linalg.cholesky(self.corr) if d else np.empty((0, 0))
        self._conditionals: dict[tuple[tuple[int, ...], tuple[int, ...]], tuple] = {}

    @property
    def dimension(self) -> int:
        """Number of variables d."""
        return self.corr.shape[0]

    @property
    def independent(self) -> bool:
        """Whether R is the identity (the variables are independent)."""
        return bool(np.array_equal(self.corr, np.eye(self.dimension)))

    def correlate(self, e: np.ndarray) -> np.ndarray:
        """Correlated scores z = e L^T from independent standard normal ``e``, shape (n, d)."""
        return np.asarray(e, dtype=float) @ self._chol.T

    def sample_scores(self, n: int, rng=None) -> np.ndarray:
        """Normal scores z ~ N(0, R), shape (n, d) [-]."""
        rng = np.random.default_rng(rng)
        return self.correlate(rng.standard_normal((n, self.dimension)))

    def unit_to_unit(self, u: np.ndarray) -> np.ndarray:
        """Map independent uniform points to dependent ones: Phi(Phi^-1(u) L^T).

        Parameters
        ----------
        u : array_like, shape (n, d)
            Points of the unit hypercube [-] (independent coordinates), clipped into (0, 1).

        Returns
        -------
        numpy.ndarray, shape (n, d)
            Points whose coordinates are each still uniform on (0, 1), coupled by the copula.
        """
        u = np.clip(np.asarray(u, dtype=float), _U_LOW, _U_HIGH)
        return special.ndtr(self.correlate(special.ndtri(u)))

    def values(self, z: np.ndarray) -> np.ndarray:
        """Variables from normal scores: x_j = ppf_j(Phi(z_j)), shape (n, d) [units of the
        variables]; the scores themselves when no ppfs were given."""
        z = np.asarray(z, dtype=float)
        if self.ppfs is None:
            return z.copy()
        u = special.ndtr(z)
        out = np.empty_like(u)
        for j, ppf in enumerate(self.ppfs):
            out[:, j] = ppf(u[:, j])
        return out

    def conditional(self, free: Sequence[int], given: Sequence[int]):
        """The Gaussian conditional of the scores ``free`` given the scores ``given``.

        Parameters
        ----------
        free, given : sequence of int
            Disjoint column indices.

        Returns
        -------
        A : numpy.ndarray, shape (len(free), len(given))
            Regression matrix: E[z_free | z_given] = A z_given, A = R_fg R_gg^-1.
        L : numpy.ndarray, shape (len(free), len(free))
            Lower Cholesky factor of Cov[z_free | z_given] = R_ff - A R_gf (Schur complement).
        """
        key = (tuple(int(i) for i in free), tuple(int(i) for i in given))
        if key in self._conditionals:
            return self._conditionals[key]
        f, g = np.array(key[0], dtype=int), np.array(key[1], dtype=int)
        d = self.dimension
        for what, idx, got in (("free", f, key[0]), ("given", g, key[1])):
            if idx.size and (idx.min() < 0 or idx.max() >= d or np.unique(idx).size != idx.size):
                raise DomainError(f"{what}: column indices must be distinct and in 0 .. {d - 1}, "
                                  f"got {list(got)}")
        if np.intersect1d(f, g).size:
            raise DomainError(f"free {key[0]} and given {key[1]} overlap: the two sets of "
                              "columns must be disjoint")
        r = self.corr
        if g.size:
            a = linalg.solve(r[np.ix_(g, g)], r[np.ix_(g, f)], assume_a="pos").T
            cov = r[np.ix_(f, f)] - a @ r[np.ix_(g, f)]
        else:
            a = np.zeros((f.size, 0))
            cov = r[np.ix_(f, f)].copy()
        cov = (cov + cov.T) / 2.0
        chol = np.linalg.cholesky(cov) if f.size else np.empty((0, 0))
        self._conditionals[key] = (a, chol)
        return a, chol


def _score_matrix(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """Van der Waerden scores Phi^-1(i / (n + 1)), i = 1..n, independently permuted per column."""
    scores = special.ndtri(np.arange(1, n + 1) / (n + 1.0))
    return rng.permuted(np.tile(scores[:, None], (1, d)), axis=0)


def iman_conover(x: np.ndarray, corr, rng=None) -> np.ndarray:
    """Reorder each column of a sample so that its rank dependence follows ``corr``.

    Iman and Conover (1982, Commun. Stat. Simul. Comput. 11, 311): take a score matrix S whose
    columns are independent random permutations of the van der Waerden scores
    Phi^-1(i / (n + 1)); correct its sample correlation T to the target C by
    S* = S Q^-T P^T, where T = Q Q^T and C = P P^T are Cholesky factorizations, so that S* has
    sample correlation exactly C; then arrange each column of ``x`` in the rank order of the
    matching column of S*. Only the order of the values changes, so every marginal (and a Latin
    hypercube's one value per stratum) is kept exactly.

    Parameters
    ----------
    x : array_like, shape (n, d)
        Sample with independent columns [any units].
    corr : array_like, shape (d, d)
        Target correlation C of the scores [-] (a Gaussian copula's Pearson matrix R, so that the
        rank correlations realized are those of the copula).
    rng : None, int, SeedSequence or Generator
        Randomness of the score permutations (SPEC 7).

    Returns
    -------
    numpy.ndarray, shape (n, d)
        ``x`` with each column permuted.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) if ``x`` is not 2-D, or ``corr`` is not a (d, d) correlation matrix.

    Notes
    -----
    When T is singular (n <= d, or n = 2) the correction by Q is skipped and S* = S P^T, which
    still has correlation C in expectation.
    """
    x = np.asarray(x, dtype=float)
    c = _check_correlation(corr)
    if x.ndim != 2:
        raise DomainError(f"x: expected a sample of shape (n, d), got shape {x.shape}")
    n, d = x.shape
    if c.shape != (d, d):
        raise DomainError(f"corr: a {c.shape} correlation for a sample of {d} columns (x of "
                          f"shape {x.shape}): it must be ({d}, {d})")
    rng = np.random.default_rng(rng)
    if n < 2 or d < 2:
        return x.copy()
    s = _score_matrix(n, d, rng)
    p = np.linalg.cholesky(c)
    t = np.corrcoef(s, rowvar=False)
    if np.linalg.eigvalsh(t)[0] > MIN_EIGENVALUE:
        q = np.linalg.cholesky(t)
        m = linalg.solve_triangular(q.T, p.T, lower=False)  # Q^-T P^T
    else:
        m = p.T
    target = s @ m
    out = np.empty_like(x)
    for j in range(d):
        ranks = np.argsort(np.argsort(target[:, j], kind="stable"), kind="stable")
        out[:, j] = np.sort(x[:, j])[ranks]
    return out
