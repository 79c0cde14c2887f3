"""Shapley effects: closed forms of linear Gaussian models (Owen & Prieur 2017), Ishigami against
its Sobol' indices, bootstrap errors against the spread of replications, the design's layout."""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from sfuq.errors import SfuqError
from sfuq.priors import load_priors
from sfuq.priors.copula import GaussianCopula
from sfuq.stats.shapley import (
    inner_variances,
    shapley,
    shapley_convergence,
    shapley_design,
    shapley_effects,
    shapley_rows,
)

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = [(3000, 1), ("exact", 1500)]  # (n_perm, n_outer)
IDS = ["random", "exact"]


def gaussian(sigma, corr, mean=None):
    """X ~ N(mean, diag(sigma) corr diag(sigma)) as a copula with normal marginals."""
    mean = np.zeros(len(sigma)) if mean is None else mean
    return GaussianCopula(corr, [stats.norm(m, s).ppf for m, s in zip(mean, sigma, strict=True)])


def linear_closed_form(beta, cov):
    """Shapley effects of Y = beta^T X, X ~ N(mu, cov), from the exact costs
    c(J) = E[Var(Y | X_-J)] = beta_J^T (cov_JJ - cov_J,-J cov_-J,-J^-1 cov_-J,J) beta_J
    averaged over all orderings (Owen & Prieur 2017)."""
    d = len(beta)

    def cost(j):
        j = sorted(j)
        g = [i for i in range(d) if i not in j]
        if not j:
            return 0.0
        s = cov[np.ix_(j, j)]
        if g:
            s = s - cov[np.ix_(j, g)] @ np.linalg.solve(cov[np.ix_(g, g)], cov[np.ix_(g, j)])
        return float(beta[j] @ s @ beta[j])

    sh = np.zeros(d)
    for order in itertools.permutations(range(d)):
        for k in range(d):
            sh[order[k]] += cost(order[: k + 1]) - cost(order[:k])
    return sh / math.factorial(d) / float(beta @ cov @ beta)


def assert_within(result, truth, k=4.0, max_se=0.03):
    t = result.table
    se = t["Sh_se"].to_numpy()
    assert np.all(se < max_se), se  # the test is not vacuous
    err = np.abs(t["Sh"].to_numpy() - truth)
    assert np.all(err < k * se), (t, truth)


@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_linear_independent(n_perm, n_outer):
    beta = np.array([1.0, -2.0, 0.5, 3.0])
    sigma = np.array([1.0, 0.5, 2.0, 0.2])
    cop = gaussian(sigma, np.eye(4), mean=np.array([5.0, -1.0, 0.0, 100.0]))
    r = shapley(lambda x: x @ beta, cop, n_perm, n_outer, n_var=20_000, n_boot=300, rng=1)
    truth = beta**2 * sigma**2 / np.sum(beta**2 * sigma**2)
    np.testing.assert_allclose(linear_closed_form(beta, np.diag(sigma**2)), truth, atol=1e-14)
    assert_within(r, truth)
    assert list(r.table["parameter"]) == ["x0", "x1", "x2", "x3"]


@pytest.mark.parametrize("rho", [-0.6, 0.3, 0.8])
@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_linear_two_dependent_inputs_owen_prieur(n_perm, n_outer, rho):
    # Owen & Prieur (2017): Y = b1 X1 + b2 X2 with corr(X1, X2) = rho, in closed form
    b1, b2, s1, s2 = 1.0, 2.0, 1.5, 0.5
    var = b1**2 * s1**2 + 2 * rho * b1 * b2 * s1 * s2 + b2**2 * s2**2
    sh1 = (b1**2 * s1**2 * (1 - rho**2 / 2) + rho * b1 * b2 * s1 * s2
           + b2**2 * s2**2 * rho**2 / 2) / var
    truth = np.array([sh1, 1.0 - sh1])
    cov = np.array([[s1**2, rho * s1 * s2], [rho * s1 * s2, s2**2]])
    np.testing.assert_allclose(linear_closed_form(np.array([b1, b2]), cov), truth, atol=1e-14)
    cop = gaussian([s1, s2], np.array([[1.0, rho], [rho, 1.0]]))
    r = shapley(lambda x: b1 * x[:, 0] + b2 * x[:, 1], cop, n_perm, n_outer, n_var=20_000,
                n_boot=300, rng=2)
    assert_within(r, truth)


@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_linear_dependent_with_an_input_the_model_ignores(n_perm, n_outer):
    # X3 does not enter Y but is correlated with X0: it gets a positive share (Owen & Prieur
    # 2017), which Sobol' indices of a dependent design could not give consistently
    beta = np.array([1.0, 0.5, -1.0, 0.0])
    sigma = np.array([1.0, 2.0, 0.7, 1.0])
    corr = np.array([[1.0, 0.4, 0.0, 0.7],
                     [0.4, 1.0, -0.3, 0.0],
                     [0.0, -0.3, 1.0, 0.2],
                     [0.7, 0.0, 0.2, 1.0]])
    truth = linear_closed_form(beta, corr * np.outer(sigma, sigma))
    assert truth[3] > 0.05
    r = shapley(lambda x: x @ beta, gaussian(sigma, corr), n_perm, n_outer, n_var=20_000,
                n_boot=300, rng=3)
    assert_within(r, truth)
    assert r.table["Sh"].iloc[3] > 4 * r.table["Sh_se"].iloc[3]


@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_effects_sum_to_one_within_their_intervals(n_perm, n_outer):
    cop = gaussian([1.0, 1.0, 1.0], np.array([[1.0, 0.5, 0.2], [0.5, 1.0, 0.0],
                                              [0.2, 0.0, 1.0]]))
    r = shapley(lambda x: x[:, 0] * x[:, 1] + np.sin(x[:, 2]), cop, n_perm, n_outer,
                n_var=5000, n_boot=200, rng=4)
    t = r.table
    # efficiency holds term by term for this estimator, in every bootstrap replicate too
    assert r.total == pytest.approx(1.0, abs=1e-12)
    assert r.total_interval[0] == pytest.approx(1.0, abs=1e-12)
    assert r.total_interval[1] == pytest.approx(1.0, abs=1e-12)
    assert t["Sh_low"].sum() <= 1.0 <= t["Sh_high"].sum()
    assert np.all((t["Sh_low"] <= t["Sh"]) & (t["Sh"] <= t["Sh_high"]))
    assert r.variance > 0 and not r.constant


# --- Ishigami: S1 <= Sh <= ST under independence ------------------------------------------------

A, B = 7.0, 0.1


def ishigami(x):
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_closed_form():
    """S1, ST and Shapley effects (Ishigami & Homma 1990; the X1-X3 interaction is shared
    equally, Owen 2014)."""
    var = A**2 / 8 + B * np.pi**4 / 5 + B**2 * np.pi**8 / 18 + 0.5
    v1 = 0.5 * (1 + B * np.pi**4 / 5) ** 2
    v2 = A**2 / 8
    v13 = B**2 * np.pi**8 * (1 / 18 - 1 / 50)
    s1 = np.array([v1, v2, 0.0]) / var
    st = np.array([v1 + v13, v2, v13]) / var
    sh = np.array([v1 + v13 / 2, v2, v13 / 2]) / var
    return s1, st, sh


@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_ishigami_between_first_and_total_order(n_perm, n_outer):
    from sfuq.sampling import unit_saltelli
    from sfuq.stats.sobol import sobol_indices

    s1_true, st_true, sh_true = ishigami_closed_form()
    uniform = stats.uniform(-np.pi, 2 * np.pi).ppf
    cop = GaussianCopula(np.eye(3), [uniform] * 3)
    r = shapley(ishigami, cop, n_perm, n_outer, n_var=20_000, n_boot=300, rng=5)
    assert_within(r, sh_true)
    sh, sh_se = r.table["Sh"].to_numpy(), r.table["Sh_se"].to_numpy()
    # Sobol' indices of the same function, SALib's Saltelli estimators
    n = 2**13
    u = unit_saltelli(n, 3, rng=6)
    sob = sobol_indices({"names": ["x0", "x1", "x2"], "num_vars": 3},
                        ishigami(2 * np.pi * u - np.pi), n_base=n, second_order=False,
                        num_resamples=200, rng=7).indices
    z = stats.norm.ppf(0.975)
    s1, s1_se = sob["S1"].to_numpy(), sob["S1_conf"].to_numpy() / z
    st, st_se = sob["ST"].to_numpy(), sob["ST_conf"].to_numpy() / z
    assert np.all(np.abs(s1 - s1_true) < 4 * s1_se + 1e-3)
    assert np.all(np.abs(st - st_true) < 4 * st_se + 1e-3)
    assert np.all(sh - s1 > -4 * np.hypot(sh_se, s1_se)), (s1, sh)
    assert np.all(st - sh > -4 * np.hypot(st_se, sh_se)), (sh, st)
    # strictly inside where the closed form says so (x0 and x2 interact)
    for i in (0, 2):
        assert sh[i] - s1[i] > 2 * np.hypot(sh_se[i], s1_se[i])
        assert st[i] - sh[i] > 2 * np.hypot(st_se[i], sh_se[i])


# --- the bootstrap errors are honest -----------------------------------------------------------


@pytest.mark.parametrize(("n_perm", "n_outer"), [(200, 1), ("exact", 60)], ids=IDS)
def test_bootstrap_standard_error_matches_the_spread_of_replications(n_perm, n_outer):
    beta = np.array([1.0, 0.5, 2.0])
    sigma = np.array([1.0, 2.0, 0.5])
    corr = np.array([[1.0, 0.6, 0.0], [0.6, 1.0, 0.3], [0.0, 0.3, 1.0]])
    cop = gaussian(sigma, corr)
    reps = 40
    est, se = [], []
    for k in range(reps):
        r = shapley(lambda x: x @ beta, cop, n_perm, n_outer, n_var=1000, n_boot=200, rng=100 + k)
        est.append(r.table["Sh"].to_numpy())
        se.append(r.table["Sh_se"].to_numpy())
    spread = np.std(est, axis=0, ddof=1)
    claimed = np.mean(se, axis=0)
    # (reps - 1) s^2 / sigma^2 ~ chi2(reps - 1): the spread lies in these bounds of the true sd
    lo = np.sqrt(stats.chi2.ppf(0.0005, reps - 1) / (reps - 1))
    hi = np.sqrt(stats.chi2.ppf(0.9995, reps - 1) / (reps - 1))
    ratio = spread / claimed
    assert np.all((ratio > lo * 0.9) & (ratio < hi * 1.1)), ratio
    # and the estimates are centred on the closed form
    truth = linear_closed_form(beta, corr * np.outer(sigma, sigma))
    bias = np.mean(est, axis=0) - truth
    assert np.all(np.abs(bias) < 4 * spread / np.sqrt(reps)), bias


# --- the design --------------------------------------------------------------------------------

R3 = np.array([[1.0, 0.5, -0.3], [0.5, 1.0, 0.2], [-0.3, 0.2, 1.0]])


@pytest.mark.parametrize("n_perm", [5, "exact"])
def test_design_layout(n_perm):
    cop = GaussianCopula(R3)  # no marginals: the design holds the normal scores
    n_outer, n_inner, n_var = 4, 3, 10
    x, lay = shapley_design(cop, n_perm, n_outer, n_inner, n_var=n_var, rng=0)
    json.dumps(lay)
    d = 3
    assert lay["rows"] == x.shape[0] == shapley_rows(d, n_perm, n_outer, n_inner, n_var)
    assert x.shape[1] == d and lay["names"] == ["x0", "x1", "x2"]
    if n_perm == "exact":
        assert lay["subsets"] == list(range(1, 7)) and lay["permutations"] is None
        assert lay["n_perm"] == 6 and lay["n_blocks"] == 6
    else:
        perms = np.array(lay["permutations"])
        assert perms.shape == (5, 3)
        assert np.all(np.sort(perms, axis=1) == np.arange(3))
        masks = [sum(1 << int(i) for i in p[: j + 1]) for p in perms for j in range(d - 1)]
        assert lay["subsets"] == masks and lay["n_blocks"] == 10
    blocks = x[n_var:].reshape(lay["n_blocks"], n_outer, n_inner, d)
    for b, mask in enumerate(lay["subsets"]):
        free = [(mask >> j) & 1 == 1 for j in range(d)]
        for o in range(n_outer):
            rows = blocks[b, o]
            for j in range(d):  # the given columns are shared by the inner draws
                if free[j]:
                    assert np.unique(rows[:, j]).size == n_inner
                else:
                    assert np.unique(rows[:, j]).size == 1
    again, lay2 = shapley_design(cop, n_perm, n_outer, n_inner, n_var=n_var, rng=0)
    np.testing.assert_array_equal(x, again)
    assert lay == lay2
    assert not np.array_equal(x, shapley_design(cop, n_perm, n_outer, n_inner, n_var=n_var,
                                                rng=1)[0])


def test_every_design_row_is_a_draw_of_the_joint_distribution():
    # outer draw and conditional inner draw together must follow N(0, R): a wrong conditional
    # mean or covariance shows in the correlations of the pooled rows of each subset
    cop = GaussianCopula(R3)
    n_outer, n_inner = 4000, 2
    x, lay = shapley_design(cop, "exact", n_outer, n_inner, n_var=2, rng=11)
    blocks = x[2:].reshape(lay["n_blocks"], n_outer * n_inner, 3)
    n = n_outer  # inner draws of one outer draw are dependent: count outer draws only
    for b in range(lay["n_blocks"]):
        r = np.corrcoef(blocks[b], rowvar=False)
        assert np.all(np.abs(r - R3) < 4.5 * (1 - R3**2) / np.sqrt(n) + 1e-12), (b, r)
        np.testing.assert_allclose(blocks[b].std(axis=0), 1.0, atol=4.5 / np.sqrt(2 * n))


def test_design_on_priors_keeps_the_marginals():
    ps = load_priors(ROOT / "priors" / "correlated.toml")
    x, lay = shapley_design(ps, 20, 1, 3, n_var=4000, rng=3)
    assert lay["names"] == list(ps.sampled)
    np.testing.assert_array_equal(np.array(lay["correlation"]), ps.correlation_matrix)
    for j, name in enumerate(ps.sampled):
        cdf = ps[name].frozen.cdf
        assert stats.kstest(x[:4000, j], cdf).pvalue > 1e-3
        assert stats.kstest(x[4000:, j], cdf).pvalue > 1e-3
        lo, hi, _, _ = ps[name].support
        assert lo <= x[:, j].min() and x[:, j].max() <= hi


# --- analysis helpers and errors ------------------------------------------------------------------


def test_inner_variances_and_convergence():
    cop = gaussian([1.0, 2.0], np.array([[1.0, 0.5], [0.5, 1.0]]))
    x, lay = shapley_design(cop, 64, 1, 3, n_var=500, rng=0)
    y = x[:, 0] + x[:, 1] ** 2
    y_var, v = inner_variances(y, lay)
    np.testing.assert_array_equal(y_var, y[:500])
    np.testing.assert_allclose(v[5, 0], np.var(y[500 + 15:500 + 18], ddof=1))
    full = shapley_effects(y, lay, n_boot=50, rng=1)
    conv = shapley_convergence(y, lay, n_boot=50, rng=1)
    assert sorted(set(conv["units"])) == [2, 4, 8, 16, 32, 64]
    last = conv[conv["units"] == 64]
    np.testing.assert_allclose(last["Sh"].to_numpy(), full.table["Sh"].to_numpy(), rtol=1e-12)
    assert list(last["rows"].unique()) == [lay["rows"]]
    assert set(conv["unit"]) == {"permutations"}
    x, lay = shapley_design(cop, "exact", 16, 3, n_var=500, rng=0)
    conv = shapley_convergence(x[:, 0] + x[:, 1] ** 2, lay, steps=[4, 16], n_boot=20, rng=2)
    assert set(conv["unit"]) == {"outer"} and sorted(set(conv["units"])) == [4, 16]
    assert sorted(set(conv["rows"])) == [500 + 2 * 4 * 3, 500 + 2 * 16 * 3]
    with pytest.raises(SfuqError, match="steps"):
        shapley_convergence(x[:, 0], lay, steps=[32])


def test_one_parameter_has_the_whole_effect():
    cop = gaussian([2.0], np.eye(1))
    for n_perm in (10, "exact"):
        r = shapley(lambda x: x[:, 0] ** 3, cop, n_perm, n_var=100, n_boot=20, rng=0)
        assert r.table["Sh"].tolist() == [pytest.approx(1.0, abs=1e-12)]


def test_bad_outputs_and_options():
    cop = GaussianCopula(R3)
    x, lay = shapley_design(cop, 4, 1, 3, n_var=20, rng=0)
    y = x.sum(axis=1)
    bad = y.copy()
    bad[[3, 30]] = [np.nan, np.inf]
    with pytest.raises(SfuqError, match=r"ceiling_1bar: 2 of 44 .*NaN 1, \+inf 1.*\[3, 30\]"):
        shapley_effects(bad, lay, output_name="ceiling_1bar")
    clipped = y.copy()
    clipped[30] = np.inf
    r = shapley_effects(clipped, lay, nonfinite="clip:50", n_boot=10, rng=0)
    assert r.nonfinite["n_replaced"] == 1
    with pytest.raises(SfuqError, match="45 outputs for a Shapley design of 44 rows"):
        shapley_effects(np.append(y, 1.0), lay)
    const = shapley_effects(np.ones_like(y), lay, n_boot=10)
    assert const.constant and const.table["Sh"].isna().all()
    with pytest.raises(SfuqError, match="conf_level"):
        shapley_effects(y, lay, conf_level=1.5)
    with pytest.raises(SfuqError, match="not a Shapley design"):
        shapley_effects(y, {"rows": 44})
    for kwargs, what in (({"n_perm": 0}, "n_perm"), ({"n_perm": "all"}, "n_perm"),
                         ({"n_perm": 4, "n_inner": 1}, "n_inner"),
                         ({"n_perm": 4, "n_var": 1}, "n_var"),
                         ({"n_perm": 4, "n_outer": 0}, "n_outer")):
        with pytest.raises(ValueError, match=what):
            shapley_design(cop, **kwargs)
    with pytest.raises(ValueError, match="exact variant"):
        shapley_design(GaussianCopula(np.eye(13)), "exact", rng=0)
    with pytest.raises(TypeError, match="PriorSet or a GaussianCopula"):
        shapley_design(R3, 4)


def bernoulli(w):
    """Inverse CDF of a 0/1 variable that is 1 with probability w."""
    return lambda u: (np.asarray(u) >= 1.0 - w).astype(float)


@pytest.mark.parametrize(("n_perm", "n_outer"), VARIANTS, ids=IDS)
def test_grouped_discrete_players(n_perm, n_outer):
    # Y = a D1 + b D2 + X, D1 ~ Bernoulli(w1), D2 ~ Bernoulli(w2), X ~ N(0, s^2), independent:
    # the group {D1, D2} carries Var(a D1 + b D2) = a^2 w1 (1 - w1) + b^2 w2 (1 - w2) of Var Y
    a, b, w1, w2, s = 2.0, -1.5, 0.3, 0.6, 0.8
    cop = GaussianCopula(np.eye(3), [stats.norm(0.0, s).ppf, bernoulli(w1), bernoulli(w2)],
                         names=["x", "d1", "d2"])
    group = a**2 * w1 * (1 - w1) + b**2 * w2 * (1 - w2)
    truth = np.array([s**2, group]) / (s**2 + group)
    r = shapley(lambda x: x[:, 0] + a * x[:, 1] + b * x[:, 2], cop, n_perm, n_outer,
                n_var=20_000, n_boot=300, rng=4, groups={"model_form": ["d1", "d2"]})
    assert list(r.table["parameter"]) == ["x", "model_form"]
    assert_within(r, truth)
    assert r.rows == shapley_rows(2, n_perm, n_outer, 3, 20_000)


def test_groups_of_one_keep_the_design():
    cop = gaussian(np.array([1.0, 2.0, 0.5]), np.eye(3))
    x0, lay0 = shapley_design(cop, 5, n_var=50, rng=9)
    x1, lay1 = shapley_design(cop, 5, n_var=50, rng=9, groups={"g": ["x1"]})
    np.testing.assert_array_equal(x0, x1)
    assert lay1["names"] == ["x0", "g", "x2"] and lay1["players"] == [[0], [1], [2]]
    assert lay1["columns"] == ["x0", "x1", "x2"] and "columns" not in lay0
    # a group's members move together in the inner loop, the others stay put
    x, lay = shapley_design(cop, 4, n_var=10, rng=3, groups={"g": ["x0", "x2"]})
    blocks = x[10:].reshape(lay["n_blocks"], 1, 3, 3)
    for mask, blk in zip(lay["subsets"], blocks[:, 0], strict=True):
        varied = np.ptp(blk, axis=0) > 0
        assert varied[0] == varied[2] == bool(mask & 1) and varied[1] == bool(mask & 2)
    for bad in ({"g": ["x9"]}, {"g": ["x0"], "h": ["x0"]}, {"g": []}, {"x1": ["x0"]}):
        with pytest.raises(ValueError):
            shapley_design(cop, 4, n_var=10, rng=3, groups=bad)
