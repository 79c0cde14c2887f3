"""Gaussian copula: rank-correlation conversions, conditionals, uniform marginals, Iman-Conover."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from sfuq.priors.copula import (
    GaussianCopula,
    iman_conover,
    kendall_to_pearson,
    pearson_to_kendall,
    pearson_to_spearman,
    spearman_to_pearson,
)


def fisher_sd(rho_s: float, n: int) -> float:
    """Sampling sd of atanh(Spearman's rho), Bonett & Wright (2000, Psychometrika 65, 23)."""
    return np.sqrt((1.0 + rho_s**2 / 2.0) / (n - 3))


R4 = np.array([[1.0, 0.5, -0.3, 0.0],
               [0.5, 1.0, 0.2, 0.4],
               [-0.3, 0.2, 1.0, 0.1],
               [0.0, 0.4, 0.1, 1.0]])


def test_conversions_are_inverse_and_fix_the_endpoints():
    r = np.linspace(-0.99, 0.99, 41)
    np.testing.assert_allclose(spearman_to_pearson(pearson_to_spearman(r)), r, atol=1e-14)
    np.testing.assert_allclose(kendall_to_pearson(pearson_to_kendall(r)), r, atol=1e-14)
    for f in (spearman_to_pearson, kendall_to_pearson):
        np.testing.assert_allclose(f(np.array([-1.0, 0.0, 1.0])), [-1.0, 0.0, 1.0], atol=1e-15)
    # the Pearson correlation of the scores is larger in magnitude than the rank correlation
    assert np.all(np.abs(spearman_to_pearson(r)) >= np.abs(r) - 1e-15)


@pytest.mark.parametrize("r", [-0.7, 0.3, 0.8])
def test_conversions_match_bivariate_normal_samples(r):
    # independent of sfuq's sampling: numpy's multivariate normal
    n = 20_000
    z = np.random.default_rng(1).multivariate_normal([0, 0], [[1, r], [r, 1]], size=n)
    rho_s = stats.spearmanr(z).statistic
    want = float(pearson_to_spearman(r))
    assert abs(np.arctanh(rho_s) - np.arctanh(want)) < 4 * fisher_sd(want, n)
    tau = stats.kendalltau(z[:5000, 0], z[:5000, 1]).statistic
    want_tau = float(pearson_to_kendall(r))
    # sd of Kendall's tau under dependence is below its null value sqrt(2 (2n+5) / (9n(n-1)))
    assert abs(tau - want_tau) < 4 * np.sqrt(2 * (2 * 5000 + 5) / (9 * 5000 * 4999))


@pytest.mark.parametrize(("bad", "what"), [
    (np.ones((2, 3)), "square"),
    (np.array([[1.0, 0.2], [0.3, 1.0]]), "symmetric"),
    (np.array([[2.0, 0.0], [0.0, 1.0]]), "unit diagonal"),
    (np.array([[1.0, 1.0], [1.0, 1.0]]), "positive definite"),
    (np.array([[1.0, np.nan], [np.nan, 1.0]]), "finite"),
])
def test_bad_correlation_matrices(bad, what):
    with pytest.raises(ValueError, match=what):
        GaussianCopula(bad)


def test_conditional_matches_the_precision_matrix_form():
    cop = GaussianCopula(R4)
    prec = np.linalg.inv(R4)
    for free, given in (([0], [1, 2, 3]), ([1, 3], [0, 2]), ([0, 1, 2], [3]), ([2], [])):
        a, chol = cop.conditional(free, given)
        if given:
            # z_f | z_g ~ N(-P_ff^-1 P_fg z_g, P_ff^-1) with P = R^-1 over the free and given
            # block of the marginal of (free, given)
            idx = free + given
            p = np.linalg.inv(R4[np.ix_(idx, idx)])
            k = len(free)
            np.testing.assert_allclose(a, -np.linalg.solve(p[:k, :k], p[:k, k:]), atol=1e-12)
            np.testing.assert_allclose(chol @ chol.T, np.linalg.inv(p[:k, :k]), atol=1e-12)
        else:
            np.testing.assert_allclose(chol @ chol.T, R4[np.ix_(free, free)], atol=1e-12)
    a, chol = cop.conditional([0], [1, 2, 3])
    np.testing.assert_allclose(chol**2, 1.0 / prec[0, 0], atol=1e-12)
    with pytest.raises(ValueError, match="overlap"):
        cop.conditional([0, 1], [1])


def test_scores_have_the_requested_correlation():
    n = 20_000
    cop = GaussianCopula(R4)
    z = cop.sample_scores(n, rng=3)
    np.testing.assert_array_equal(z, cop.sample_scores(n, rng=3))
    r = np.corrcoef(z, rowvar=False)
    # sd of a sample Pearson correlation: (1 - r^2) / sqrt(n)
    assert np.all(np.abs(r - R4) <= 4.5 * (1 - R4**2) / np.sqrt(n) + 1e-12)


def test_unit_to_unit_keeps_uniform_marginals():
    n = 5000
    cop = GaussianCopula(R4)
    u = cop.unit_to_unit(np.random.default_rng(4).random((n, 4)))
    assert u.min() > 0 and u.max() < 1
    for j in range(4):
        assert stats.kstest(u[:, j], "uniform").pvalue > 1e-3
    np.testing.assert_array_equal(cop.unit_to_unit(np.array([[0.0, 1.0, 0.5, 0.5]])) > 0, True)
    rho_s = stats.spearmanr(u).statistic
    want = pearson_to_spearman(R4)
    err = np.abs(np.arctanh(np.clip(rho_s, -0.999, 0.999))
                 - np.arctanh(np.clip(want, -0.999, 0.999)))
    off = ~np.eye(4, dtype=bool)
    assert np.all(err[off] < 4 * fisher_sd(want, n)[off])


def test_values_apply_the_marginals():
    ppfs = [stats.expon(scale=2.0).ppf, stats.uniform(1, 3).ppf]
    cop = GaussianCopula(np.array([[1.0, 0.6], [0.6, 1.0]]), ppfs, names=("a", "b"))
    z = cop.sample_scores(4000, rng=0)
    x = cop.values(z)
    np.testing.assert_allclose(x[:, 0], stats.expon(scale=2.0).ppf(stats.norm.cdf(z[:, 0])))
    assert stats.kstest(x[:, 0], stats.expon(scale=2.0).cdf).pvalue > 1e-3
    assert stats.kstest(x[:, 1], stats.uniform(1, 3).cdf).pvalue > 1e-3
    np.testing.assert_array_equal(GaussianCopula(np.eye(2)).values(z), z)
    with pytest.raises(ValueError, match="3 names"):
        GaussianCopula(np.eye(2), names=("a", "b", "c"))


@pytest.mark.parametrize("n", [500, 4000])
def test_iman_conover_keeps_values_and_induces_the_rank_correlation(n):
    rng = np.random.default_rng(7)
    x = np.column_stack([rng.exponential(size=n), rng.uniform(size=n), rng.normal(size=n),
                         rng.lognormal(size=n)])
    y = iman_conover(x, R4, rng=8)
    np.testing.assert_array_equal(np.sort(y, axis=0), np.sort(x, axis=0))
    np.testing.assert_array_equal(y, iman_conover(x, R4, rng=8))
    rho_s = stats.spearmanr(y).statistic
    want = pearson_to_spearman(R4)
    off = ~np.eye(4, dtype=bool)
    err = np.abs(np.arctanh(rho_s[off]) - np.arctanh(want[off]))
    assert np.all(err < 4 * fisher_sd(want[off], n))


def test_iman_conover_small_samples():
    x = np.arange(12.0).reshape(3, 4)
    y = iman_conover(x, R4, rng=1)        # n <= d: the correction is skipped
    np.testing.assert_array_equal(np.sort(y, axis=0), x)
    np.testing.assert_array_equal(iman_conover(x[:1], R4, rng=1), x[:1])
    with pytest.raises(ValueError, match="4 columns"):
        iman_conover(x, np.eye(3), rng=1)
