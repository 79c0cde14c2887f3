"""Samplers: SPEC 7 randomness, LHS strata, Sobol' balance, Saltelli's design."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from sfuq.errors import SfuqError
from sfuq.priors import load_priors
from sfuq.sampling import (
    SAMPLERS,
    UNIT_SAMPLERS,
    SobolSizeWarning,
    group_names,
    is_power_of_two,
    saltelli_rows,
    sample,
    spawn,
    unit_lhs,
    unit_saltelli,
    unit_sobol,
)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def priors():
    return load_priors(ROOT / "priors" / "default.toml")


def test_samplers_by_name():
    assert set(SAMPLERS) == {"mc", "lhs", "sobol", "saltelli"} == set(UNIT_SAMPLERS)
    with pytest.raises(ValueError, match="unknown sampler 'halton'.*mc, lhs, sobol, saltelli"):
        sample(None, 4, "halton")


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol", "saltelli"])
def test_rng_forms_are_equivalent(priors, method):
    a = sample(priors, 16, method, rng=7)
    b = sample(priors, 16, method, rng=np.random.SeedSequence(7))
    c = sample(priors, 16, method, rng=np.random.default_rng(7))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    assert not np.array_equal(a, sample(priors, 16, method, rng=8))
    assert sample(priors, 16, method).shape == a.shape  # rng=None works


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol", "saltelli"])
def test_seed_zero_is_a_real_seed(priors, method):
    # the `if seed:` slip would make seed 0 behave like None (irreproducible)
    a = sample(priors, 8, method, rng=0)
    np.testing.assert_array_equal(a, sample(priors, 8, method, rng=0))
    assert not np.array_equal(a, sample(priors, 8, method, rng=1))


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol", "saltelli"])
def test_values_lie_in_the_priors_support(priors, method):
    x = sample(priors, 64, method, rng=3)
    assert x.shape[1] == priors.dimension
    for j, name in enumerate(priors.sampled):
        lo, hi = priors[name].args["low"], priors[name].args["high"]
        assert lo <= x[:, j].min() and x[:, j].max() <= hi


def test_mc_mean_within_sampling_error(priors):
    n = 4000
    x = sample(priors, n, "mc", rng=11)
    for j, name in enumerate(priors.sampled):
        p = priors[name]
        se = np.sqrt(p.frozen.var() / n)
        assert abs(x[:, j].mean() - p.mean()) < 4.5 * se


@pytest.mark.parametrize("n", [7, 64, 100])
def test_lhs_one_point_per_stratum_per_dimension(n):
    u = unit_lhs(n, 5, rng=2)
    for j in range(5):
        np.testing.assert_array_equal(np.sort(np.floor(u[:, j] * n)), np.arange(n))


def test_lhs_prior_sample_has_one_value_per_quantile_stratum(priors):
    n = 50
    x = sample(priors, n, "lhs", rng=5)
    for j, name in enumerate(priors.sampled):
        cdf = priors[name].frozen.cdf(x[:, j])
        np.testing.assert_array_equal(np.sort(np.floor(cdf * n)), np.arange(n))


@pytest.mark.parametrize("m", [4, 7])
def test_sobol_balance(m):
    n = 2**m
    u = unit_sobol(n, 6, rng=4)
    assert u.shape == (n, 6)
    for j in range(6):
        for k in range(1, m + 1):  # every dyadic interval of width 2^-k holds n / 2^k points
            counts = np.bincount(np.floor(u[:, j] * 2**k).astype(int), minlength=2**k)
            assert np.all(counts == n // 2**k)
    # two-dimensional elementary intervals of the first pair (t = 0 for dims 1 and 2)
    k = m // 2
    cells = np.floor(u[:, 0] * 2**k) * 2 ** (m - k) + np.floor(u[:, 1] * 2 ** (m - k))
    assert np.all(np.bincount(cells.astype(int), minlength=n) == 1)


def test_sobol_warns_when_size_is_not_a_power_of_two(priors):
    with pytest.warns(SobolSizeWarning, match="not a power of two"):
        x = sample(priors, 12, "sobol", rng=0)
    assert x.shape == (12, 8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sample(priors, 16, "sobol", rng=0)


def test_saltelli_warns_when_base_size_is_not_a_power_of_two(priors):
    with pytest.warns(SobolSizeWarning, match="Saltelli"):
        sample(priors, 12, "saltelli", rng=0)


@pytest.mark.parametrize("second_order", [False, True])
def test_saltelli_row_count_and_structure(priors, second_order):
    n, d = 8, priors.dimension
    u = unit_saltelli(n, d, rng=9, second_order=second_order)
    rows = saltelli_rows(n, d, second_order)
    assert rows == n * (2 * d + 2 if second_order else d + 2)
    assert u.shape == (rows, d)
    block = 2 * d + 2 if second_order else d + 2
    for i in range(n):
        b = u[i * block:(i + 1) * block]
        a_row, b_row = b[0], b[-1]
        for j in range(d):  # AB_j: A with column j from B
            expect = a_row.copy()
            expect[j] = b_row[j]
            np.testing.assert_array_equal(b[1 + j], expect)
        if second_order:  # BA_j: B with column j from A
            for j in range(d):
                expect = b_row.copy()
                expect[j] = a_row[j]
                np.testing.assert_array_equal(b[1 + d + j], expect)
    x = sample(priors, n, "saltelli", rng=9, second_order=second_order)
    np.testing.assert_array_equal(x, priors.ppf(u))


def test_saltelli_groups(priors):
    groups = {"isp": ["isp_upper", "isp_lower"]}
    factors = group_names(priors.sampled, groups)
    assert len(factors) == 7 and "isp" in factors
    x = sample(priors, 8, "saltelli", rng=1, groups=groups)
    assert x.shape == (saltelli_rows(8, 7), 8)
    x2 = sample(priors, 8, "saltelli", rng=1, groups=groups, second_order=True)
    assert x2.shape == (saltelli_rows(8, 7, True), 8)
    with pytest.raises(SfuqError, match="not a sampled parameter"):
        sample(priors, 8, "saltelli", rng=1, groups={"g": ["payload_mass"]})


def test_zero_dimensional_priors():
    paper = load_priors(ROOT / "priors" / "paper.toml")
    for method in ("mc", "lhs", "sobol"):
        assert sample(paper, 5, method, rng=0).shape == (5, 0)
    with pytest.raises(ValueError, match="at least one sampled parameter"):
        sample(paper, 4, "saltelli", rng=0)


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_sizes_must_be_positive_integers(priors, bad):
    with pytest.raises(ValueError, match="positive integer"):
        sample(priors, bad, "mc", rng=0)


def test_spawn_children_are_reproducible_and_independent():
    a = [g.random(4) for g in spawn(123, 3)]
    b = [g.random(4) for g in spawn(np.random.SeedSequence(123), 3)]
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not np.array_equal(a[0], a[1])


def test_is_power_of_two():
    assert [n for n in range(1, 20) if is_power_of_two(n)] == [1, 2, 4, 8, 16]
    assert not is_power_of_two(0)


# --- correlated priors (Gaussian copula) -------------------------------------------------------

from scipy import stats  # noqa: E402

from sfuq.priors import parse_priors  # noqa: E402
from sfuq.priors.copula import pearson_to_spearman  # noqa: E402
from sfuq.sampling import unit_mc  # noqa: E402


@pytest.fixture(scope="module")
def correlated():
    return load_priors(ROOT / "priors" / "correlated.toml")


def mixed_correlated():
    """Non-uniform marginals, an integer parameter left out, negative and positive pairs."""
    src = lambda **kw: {**kw, "source": "t"}  # noqa: E731
    data = {
        "structural_fraction": src(dist="beta", a=2.0, b=5.0, low=0.05, high=0.2, unit="-"),
        "isp_lower": src(dist="triangular", low=290.0, mode=340.0, high=360.0, unit="s"),
        "pump_pressure_rise": src(dist="loguniform", low=50.0, high=300.0, unit="bar"),
        "payload_mass": src(dist="lognormal", median=1000.0, sigma=0.4, unit="kg"),
        "stage_reliability": src(dist="truncnorm", mean=0.97, std=0.02, low=0.9, high=0.999,
                                 unit="-"),
        "correlation": {"method": "spearman", "pairs": [
            ["isp_lower", "pump_pressure_rise", 0.6], ["structural_fraction", "payload_mass", -0.4],
            ["stage_reliability", "structural_fraction", 0.3]]},
    }
    return parse_priors(data, "mixed.toml")


def fisher_sd(rho_s, n):
    """Sampling sd of atanh(Spearman's rho): Bonett & Wright (2000, Psychometrika 65, 23)."""
    return np.sqrt((1.0 + np.asarray(rho_s) ** 2 / 2.0) / (n - 3))


@pytest.mark.parametrize("which", ["shipped", "mixed"])
@pytest.mark.parametrize("method", ["mc", "lhs", "sobol"])
def test_realized_spearman_and_unchanged_marginals(correlated, which, method):
    ps = correlated if which == "shipped" else mixed_correlated()
    n = 4096
    x = sample(ps, n, method, rng=21)
    assert x.shape == (n, ps.dimension)
    want = pearson_to_spearman(ps.correlation_matrix)  # requested pairs, 0 elsewhere
    got = stats.spearmanr(x).statistic
    off = ~np.eye(ps.dimension, dtype=bool)
    err = np.abs(np.arctanh(got[off]) - np.arctanh(want[off]))
    # randomized QMC and LHS only lower the error of the rank correlations below MC's
    assert np.all(err < 4.0 * fisher_sd(want[off], n)), np.round(got - want, 3)
    for a, b, rank in ps.correlation.pairs:
        i, j = ps.sampled.index(a), ps.sampled.index(b)
        assert want[i, j] == pytest.approx(rank, abs=1e-12)
    for j, name in enumerate(ps.sampled):
        cdf = ps[name].frozen.cdf
        if method == "lhs":  # Iman-Conover only reorders: one value per stratum stays
            np.testing.assert_array_equal(np.sort(np.floor(cdf(x[:, j]) * n)), np.arange(n))
        else:
            assert stats.kstest(x[:, j], cdf).pvalue > 1e-3, name
        lo, hi, _, _ = ps[name].support
        assert lo <= x[:, j].min() and x[:, j].max() <= hi


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol"])
def test_correlated_samples_are_reproducible(correlated, method):
    a = sample(correlated, 64, method, rng=5)
    np.testing.assert_array_equal(a, sample(correlated, 64, method,
                                            rng=np.random.SeedSequence(5)))
    np.testing.assert_array_equal(a, sample(correlated, 64, method,
                                            rng=np.random.default_rng(5)))
    assert not np.array_equal(a, sample(correlated, 64, method, rng=6))


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol"])
def test_independent_priors_take_the_plain_path(priors, method, tmp_path):
    # the copula is skipped exactly: same numbers as the unit sampler through the ppfs, also for
    # a [correlation] table whose pairs are all zero
    from sfuq.sampling import UNIT_SAMPLERS

    plain = priors.ppf(UNIT_SAMPLERS[method](32, priors.dimension, 9))
    np.testing.assert_array_equal(sample(priors, 32, method, rng=9), plain)
    text = (ROOT / "priors" / "default.toml").read_text()
    zero = tmp_path / "zero.toml"
    zero.write_text(text + '\n[correlation]\nmethod = "spearman"\n'
                    'pairs = [["isp_lower", "pump_pressure_rise", 0.0]]\n')
    np.testing.assert_array_equal(sample(load_priors(zero), 32, method, rng=9), plain)


def test_mc_copula_is_the_cholesky_map_of_the_plain_draws(correlated):
    # the dependent sample is the independent one moved through Phi(Phi^-1(u) L^T)
    n, d = 200, correlated.dimension
    u = unit_mc(n, d, 3)
    z = stats.norm.ppf(u) @ np.linalg.cholesky(correlated.correlation_matrix).T
    np.testing.assert_allclose(sample(correlated, n, "mc", rng=3),
                               correlated.ppf(stats.norm.cdf(z)), rtol=1e-12)


def test_saltelli_refuses_correlated_priors(correlated):
    with pytest.raises(ValueError, match="independent inputs.*Shapley"):
        sample(correlated, 8, "saltelli", rng=0)


@pytest.mark.parametrize("method", ["mc", "lhs", "sobol"])
def test_the_spearman_conversion_is_resolved(method):
    # large enough a sample to tell Spearman's rho from the copula's Pearson correlation
    # (using rho itself as the Pearson correlation would realize 0.786, not 0.8)
    data = {"isp_lower": {"dist": "uniform", "low": 300.0, "high": 360.0, "unit": "s",
                          "source": "t"},
            "pump_pressure_rise": {"dist": "uniform", "low": 70.0, "high": 200.0, "unit": "bar",
                                   "source": "t"},
            "correlation": {"method": "spearman",
                            "pairs": [["isp_lower", "pump_pressure_rise", 0.8]]}}
    ps = parse_priors(data, "p.toml")
    n = 2**16
    got = stats.spearmanr(sample(ps, n, method, rng=2)).statistic
    tol = 4.0 * fisher_sd(0.8, n)
    assert abs(np.arctanh(got) - np.arctanh(0.8)) < tol
    unconverted = pearson_to_spearman(0.8)
    assert abs(np.arctanh(unconverted) - np.arctanh(0.8)) > 2 * tol


@pytest.mark.parametrize("second_order", [False, True])
@pytest.mark.parametrize(("d", "groups"), [
    (1, None), (3, None), (8, None), (4, {"g": ["x1", "x3"]}),
    (5, {"a": ["x4", "x0"], "b": ["x1", "x2"]}), (3, {"all": ["x0", "x1", "x2"]})])
def test_saltelli_design_is_salibs_own(d, groups, second_order):
    """The design's rows are those of SALib.sample.sobol.sample for the same seed and problem,
    bit for bit (sfuq lays them out with array operations instead of SALib's loop)."""
    from SALib.sample import sobol as salib_sobol

    from sfuq.sampling import SaltelliDesign, _int_seed

    names = [f"x{j}" for j in range(d)]
    for n, seed in ((4, 0), (64, 3), (1024, 11)):
        u = unit_saltelli(n, d, rng=seed, second_order=second_order, names=names,
                          groups=groups)
        problem = SaltelliDesign(tuple(names), n, second_order,
                                 {k: tuple(v) for k, v in (groups or {}).items()}
                                 ).salib_problem()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            warnings.simplefilter("ignore", DeprecationWarning)
            expect = salib_sobol.sample(problem, n, calc_second_order=second_order,
                                        scramble=True,
                                        seed=_int_seed(np.random.default_rng(seed)))
        assert u.dtype == expect.dtype and u.shape == expect.shape
        np.testing.assert_array_equal(u, expect)
