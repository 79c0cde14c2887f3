"""Envelope boundaries as quantiles of each sample's crossing masses: the geophysical floor
against a brute-force scan of the screen, boundaries against quantiles of known samples, the
intervals' coverage on a synthetic case, the sketch's error bound, the classification of
disagreements, and the consistency count on the flagship study's map run."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binom, norm

from sfuq.analyses import boundaries as bd
from sfuq.analyses import for_run
from sfuq.analyses.base import unprefixed
from sfuq.analyses.boundaries import Boundaries
from sfuq.envelope import CEILING_TOL, floor
from sfuq.errors import SfuqError
from sfuq.geophysics import (
    LOG_RA_THRESHOLD,
    LOG_RM_THRESHOLD,
    RA_ROBUST,
    RM_ONSET,
    geophysical_floor,
    geophysics_plausible,
    magnetic_reynolds_number,
    rayleigh_number,
)
from sfuq.model import Params, solve
from sfuq.report import build_report
from sfuq.results import iter_reductions, load_run
from sfuq.runner import run_study
from sfuq.stats.intervals import (
    censored_quantile,
    crossing_quantiles,
    order_statistic_interval,
    replicate_interval,
    replicate_limits,
)
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
LEVELS = (0.95, 0.5, 0.05)

# --- the floor -------------------------------------------------------------------------------


def test_floor_is_the_smallest_mass_that_passes_the_screen():
    rng = np.random.default_rng(0)
    beta = np.r_[rng.uniform(0.0, 0.5, 20000), 1e-9, 0.27, 0.5 - 1e-9]
    f = geophysical_floor(beta)
    assert np.all(geophysics_plausible(f, beta))
    assert not np.any(geophysics_plausible(np.nextafter(f, 0.0), beta))


@pytest.mark.parametrize("beta", [0.02, 0.26, 0.27, 0.28, 0.45, 0.49])
def test_floor_against_a_brute_force_scan_of_the_screen(beta):
    """The first mass of a fine log grid that passes the screen is the first one at or above
    the floor (the screen passes on [floor, inf) and nowhere below)."""
    grid = np.geomspace(1e-3, 1.0, 200001)
    passes = geophysics_plausible(grid, beta)
    f = float(geophysical_floor(beta))
    assert passes.any() and np.all(passes[np.argmax(passes):])  # one interval, open above
    assert grid[np.argmax(passes)] == grid[np.searchsorted(grid, f)]


@pytest.mark.parametrize("beta", [0.02, 0.27, 0.45, 0.49])
def test_floor_sits_where_the_binding_number_meets_its_threshold(beta):
    f = geophysical_floor(beta)
    ra, rm = rayleigh_number(f, beta), magnetic_reynolds_number(f, beta)
    a = 2.115 - 1.5 * beta  # Ra exponent, docs/model.md "Geophysics"
    b = (0.5 + 2 * beta) / 3 + beta
    ra_binds = LOG_RA_THRESHOLD / a > LOG_RM_THRESHOLD / b
    if ra_binds:
        assert ra == pytest.approx(RA_ROBUST, rel=1e-12) and rm >= RM_ONSET
    else:
        assert rm == pytest.approx(RM_ONSET, rel=1e-12) and ra >= RA_ROBUST
    assert ra_binds == (beta < 0.4689)  # convection binds below beta = 0.4689


def test_floor_of_params_and_the_compiled_screen():
    beta = np.array([0.26, 0.27, 0.28])
    f = floor(Params(mass_radius_exponent=beta))
    np.testing.assert_array_equal(f, geophysical_floor(beta))
    assert float(floor()) == pytest.approx(0.0834, abs=5e-5)  # nominal, convection binds
    # the solver's compiled screen agrees at the edge: spacefaring at the floor, not below
    p = Params(mass_radius_exponent=beta)
    assert solve(f, 1.0, p).spacefaring.all()
    assert not solve(np.nextafter(f, 0.0), 1.0, p).spacefaring.any()
    with pytest.raises(ValueError, match="mass_radius_exponent must lie in"):
        geophysical_floor(0.5)


# --- boundaries from known samples ------------------------------------------------------------


def _known(n=997, seed=1, censor_every=0):
    rng = np.random.default_rng(seed)
    rows = []
    for p, scale in ((0.1, 1.0), (1.0, 1.02)):
        c = scale * np.exp(rng.normal(math.log(9.0), 0.15, n))
        if censor_every:
            c[::censor_every] = np.inf
        f = rng.uniform(0.081, 0.083, n)
        rows.append(pd.DataFrame({"surface_pressure": p, "floor": f, "ceiling": c}))
    return pd.concat(rows, ignore_index=True)


@pytest.mark.parametrize("censor_every", [0, 13])
def test_boundaries_are_quantiles_of_known_samples(censor_every):
    t = _known(censor_every=censor_every)
    b = bd.exact_boundaries(t, LEVELS, conf_level=0.9).set_index("surface_pressure")
    for p, g in t.groupby("surface_pressure"):
        c, f = np.sort(g["ceiling"].to_numpy()), np.sort(g["floor"].to_numpy())
        n = c.size
        assert b.loc[p, "n"] == n and b.loc[p, "n_censored"] == np.isinf(c).sum()
        for level in LEVELS:
            for side, x, q in (("mass_at", c, 1 - level), ("lower_mass_at", f, level)):
                name = f"{side}_{level:g}"
                lo, hi = order_statistic_interval(n, q, 0.9)
                if np.isfinite(x).all():
                    assert b.loc[p, name] == pytest.approx(np.quantile(x, q), rel=1e-15)
                assert b.loc[p, f"{name}_low"] == x[lo - 1]
                assert b.loc[p, f"{name}_high"] == (x[hi - 1] if hi <= n else np.inf)
        assert b.loc[p, "floor_max"] == f[-1] and b.loc[p, "ceiling_min"] == c[0]
    if censor_every:  # a 1/13 censored share reaches the 95% quantile of the ceiling
        assert np.isinf(b["mass_at_0.05"]).all() and np.isfinite(b["mass_at_0.5"]).all()


def test_boundaries_without_floors_and_bad_input():
    t = _known().drop(columns="floor")
    b = bd.exact_boundaries(t)
    assert b["lower_mass_at_0.5"].isna().all() and np.isfinite(b["mass_at_0.5"]).all()
    with pytest.raises(SfuqError, match="levels must lie in"):
        bd.exact_boundaries(t, (0.5, 1.0))
    bad = t.copy()
    bad.loc[3, "ceiling"] = np.nan
    with pytest.raises(SfuqError, match="NaN"):
        bd.exact_boundaries(bad)
    with pytest.raises(SfuqError, match="column 'ceiling' missing"):
        bd.exact_boundaries(t.drop(columns="ceiling"))


@pytest.mark.parametrize("n", [60, 400])
def test_boundary_intervals_cover_the_true_boundary(n):
    """Synthetic envelope: log-normal ceilings and normal floors with known quantiles. Each
    interval must cover its true boundary as often as the binomial law of the order statistics
    says (F(u - 1) - F(l - 1) >= conf_level); tolerance four standard errors of the coverage
    estimate over the replications."""
    rng = np.random.default_rng(n)
    reps, conf = 3000, 0.9
    mu, sigma = math.log(9.0), 0.15
    fm, fs = 0.082, 0.0005
    hits = {(side, lv): 0 for side in ("upper", "lower") for lv in LEVELS}
    # the true boundaries, per level: the ceilings' (1 - level) and the floors' level quantile
    true = [(math.exp(mu + sigma * norm.ppf(1 - lv)), fm + fs * norm.ppf(lv)) for lv in LEVELS]
    for _ in range(reps):
        c = np.exp(rng.normal(mu, sigma, n))
        f = rng.normal(fm, fs, n)
        _, clo, chi = crossing_quantiles(c, [1 - v for v in LEVELS], conf)
        _, flo, fhi = crossing_quantiles(f, LEVELS, conf)
        for i, lv in enumerate(LEVELS):
            true_c, true_f = true[i]
            hits[("upper", lv)] += clo[i] <= true_c <= chi[i]
            hits[("lower", lv)] += flo[i] <= true_f <= fhi[i]
    for (side, lv), k in hits.items():
        q = 1 - lv if side == "upper" else lv
        lo, hi = order_statistic_interval(n, q, conf)
        exact = binom.cdf(hi - 1, n, q) - binom.cdf(lo - 1, n, q)
        assert exact >= conf - 1e-12
        se = math.sqrt(exact * (1 - exact) / reps)
        assert abs(k / reps - exact) <= 4 * se + 1e-12, (side, lv, k / reps, exact)


def test_sketched_boundaries_within_alpha_of_the_exact_ones():
    from sfuq.stats.sketch import LogHistogram

    t = _known(n=20000, censor_every=97)
    g = (t["surface_pressure"] == 1.0).to_numpy().astype(int)
    alpha = 1e-4
    ch = LogHistogram.from_values(t["ceiling"], g, 2, alpha)
    fh = LogHistogram.from_values(t["floor"], g, 2, alpha)
    sk = bd.exact_boundaries_from_histograms(ch, fh, [0.1, 1.0], LEVELS)
    ex = bd.exact_boundaries(t, LEVELS)
    assert list(sk.columns) == list(ex.columns)
    for col in ex.columns:
        a, b = sk[col].to_numpy(dtype=float), ex[col].to_numpy(dtype=float)
        assert np.array_equal(np.isinf(a), np.isinf(b)), col
        fin = np.isfinite(b)
        assert np.all(np.abs(a[fin] - b[fin]) <= alpha * np.abs(b[fin]) * (1 + 1e-12)), col


def test_boundaries_reduction_merges_in_any_order_and_sketches_large_runs():
    a = Boundaries()
    t = _known(n=3000)
    info = {"pressures": [0.1, 1.0], "samples": 3000}
    parts = [a.reduce({"ceilings": {k: t[k].to_numpy()[i::3] for k in t.columns}}, info)
             for i in range(3)]
    from sfuq.analyses.boundaries import crossing_table

    exact = bd.exact_boundaries(t)
    s1 = a.merge(iter(parts), info)
    s2 = a.merge(iter(parts[::-1]), info)
    for s in (s1, s2):
        got = crossing_table(s, s["pressures"])
        pd.testing.assert_frame_equal(got, exact, check_exact=True)
    big = {"pressures": [0.1, 1.0], "samples": 10**9}  # above the exact limit: sketch only
    s = a.merge(iter([a.reduce({"ceilings": {k: t[k].to_numpy() for k in t.columns}}, big)]),
                big)
    assert "values" not in s
    sk = crossing_table(s, s["pressures"])
    np.testing.assert_allclose(sk["mass_at_0.5"], exact["mass_at_0.5"], rtol=1e-4)
    np.testing.assert_allclose(sk["lower_mass_at_0.5"], exact["lower_mass_at_0.5"], rtol=1e-4)


# --- disagreements ---------------------------------------------------------------------------


def test_classify_envelope_names_every_kind():
    f, c, tol = 0.08, 10.0, 1e-3
    cases = [  # (mass, spacefaring, feasible, expected)
        (5.0, True, True, "agree"),
        (12.0, False, False, "agree"),
        (0.05, False, True, "agree"),
        (c - 0.5 * tol, False, False, "infeasible_within_tol_below_ceiling"),
        (c - 0.1, False, False, "unexplained"),  # infeasible well below the ceiling
        (c, True, True, "feasible_within_tol_above_ceiling"),
        (c + 0.5 * tol, True, True, "feasible_within_tol_above_ceiling"),
        (c + 0.3, True, True, "feasible_window_above_ceiling"),
        (f * (1 + 1e-12), False, True, "at_floor_rounding"),
        (f * (1 - 1e-12), True, True, "at_floor_rounding"),
        (0.05, True, True, "unexplained"),  # spacefaring far below the floor
        (1.0, False, True, "unexplained"),  # a failed screen far above the floor
    ]
    m, sf, feas, want = zip(*cases, strict=True)
    got = bd.classify_envelope(m, sf, feas, c, f, tol)
    assert [bd.ENVELOPE_KINDS[k] for k in got] == list(want)
    # a censored ceiling: spacefaring everywhere above the floor
    assert bd.classify_envelope([50.0], [True], [True], np.inf, f, tol)[0] == 0


# --- the flagship study's map run --------------------------------------------------------------


@pytest.fixture(scope="module")
def flagship_map(tmp_path_factory):
    """The map run of studies/default.toml, full size (2048 samples, 40 x 15 cells, a ceiling
    search per sample and pressure), alone."""
    s = load_study(ROOT / "studies" / "default.toml")
    s = s.with_runs(ceiling=None, sobol=None, sensitivity_map=None)
    s = s.with_execution(n_jobs=1)
    out = tmp_path_factory.mktemp("flagship") / "out"
    run_study(s, out, quiet=True)
    return out


@pytest.fixture(scope="module")
def flagship_map_report(flagship_map, tmp_path_factory):
    """The report of the flagship map run, without figures: (its result, its folder)."""
    rep = tmp_path_factory.mktemp("flagship_report") / "rep"
    return build_report(flagship_map, rep, figures=False, n_jobs=1), rep


def test_consistency_count_on_the_flagship_map(flagship_map, flagship_map_report):
    out = flagship_map
    m = json.loads((out / "manifest.json").read_text())
    info = m["runs"]["map"]
    assert info["tables"] == ["points", "ceilings"]
    assert info["ceiling_search"]["tol"] == CEILING_TOL
    a = for_run("map")[0]
    parts = [unprefixed(a.name, r) for r in iter_reductions(out, "map")]
    state = a.merge(iter(parts), info)
    counts = state["consistency"].sum(axis=1)
    # recount from the stored tables, each (sample, cell) against its sample's envelope
    pts = load_run(out, "map", "points")
    cei = load_run(out, "map", "ceilings")
    assert len(cei) == 2048 * 15 and np.isfinite(cei["floor"]).all()
    j = pts.merge(cei[["sample", "surface_pressure", "ceiling", "floor"]],
                  on=["sample", "surface_pressure"], how="left", validate="many_to_one")
    assert len(j) == 2048 * 600 and j["ceiling"].notna().all()
    kind = bd.classify_envelope(j["planet_mass"], j["spacefaring"], j["feasible"],
                                j["ceiling"], j["floor"], CEILING_TOL)
    np.testing.assert_array_equal(np.bincount(kind, minlength=len(bd.ENVELOPE_KINDS)), counts)
    by = dict(zip(bd.ENVELOPE_KINDS, counts.tolist(), strict=True))
    assert by["unexplained"] == 0, by
    assert sum(by.values()) == 2048 * 600
    # the envelope's reading of each cell differs from the stored share by the disagreements
    pred = (j["planet_mass"] >= j["floor"]) & (j["planet_mass"] < j["ceiling"])
    assert int((pred != j["spacefaring"]).sum()) == 2048 * 600 - by["agree"]
    rep, folder = flagship_map_report
    assert not rep["failures"]
    md = rep["markdown"].read_text()
    assert (f"Envelope check on the map run: {2048 * 600 - by['agree']} of {2048 * 600} "
            "(sample, cell) pairs disagree") in md
    tab = pd.read_csv(folder / "tables" / "map_consistency.csv").set_index("kind")
    assert tab["pairs"].to_dict() == by
    print("flagship map consistency:", by)


def test_map_contours_are_the_quantiles_of_the_map_samples(flagship_map, flagship_map_report):
    out = flagship_map
    rep, folder = flagship_map_report
    mb = pd.read_csv(folder / "tables" / "map_boundaries.csv")
    cei = load_run(out, "map", "ceilings")
    info = json.loads((out / "manifest.json").read_text())["runs"]["map"]
    assert info["replicates"] == 8  # the sobol sampler's default: randomized QMC replicates
    cei["replicate"] = cei["sample"] // (info["samples"] // info["replicates"])
    ex = bd.exact_boundaries(cei[["surface_pressure", "floor", "ceiling", "replicate"]])
    assert ex.attrs["replicates"] == 8
    np.testing.assert_allclose(mb[ex.columns].to_numpy(dtype=float), ex.to_numpy(dtype=float),
                               rtol=1e-12)
    assert len(mb) == 15 and not rep["failures"]


def test_an_unexplained_disagreement_is_listed_with_its_parameters_and_fails_when_strict(
        tmp_path):
    """A map whose stored flags contradict the stored envelope: the report warns at its top
    and lists the pair with its sample's parameters (a model edge case), and exits 0; with
    ``strict`` the section fails and the report records the failure (``sfuq report --strict``
    then exits 1)."""
    rng = np.random.default_rng(2)
    n, masses = 20, [0.5, 2.0, 8.0, 15.0]
    c = rng.uniform(9.0, 12.0, n)
    f = np.full(n, 0.0834)
    mm = np.tile(masses, n)
    sample = np.repeat(np.arange(n), len(masses))
    cs = np.repeat(c, len(masses))
    sf = (mm >= 0.0834) & (mm < cs)
    sf[5] = not sf[5]  # sample 1 at 2 Earth masses: infeasible far below its ceiling
    pts = pd.DataFrame({"sample": sample, "planet_mass": mm, "surface_pressure": 1.0,
                        "spacefaring": sf, "feasible": sf, "launch_mass": 1e6,
                        "engines": 10})
    beta = rng.uniform(0.26, 0.28, n)
    cei = pd.DataFrame({"sample": np.arange(n), "surface_pressure": 1.0, "floor": f,
                        "ceiling": c, "mass_radius_exponent": beta,
                        "isp_lower": np.linspace(300.0, 360.0, n)})
    tables = {("map", "points"): pts, ("map", "ceilings"): cei}

    def load(study_dir, run, table):
        if (run, table) not in tables:
            raise SfuqError(f"no table {table} in run {run}")
        return tables[(run, table)].copy()

    (tmp_path / "warn").mkdir()
    res = build_report(tmp_path / "warn", load_run=load, figures=False, n_jobs=1)
    assert res["failures"] == []
    tab = pd.read_csv(tmp_path / "warn" / "tables" / "map_consistency.csv").set_index("kind")
    assert tab.loc["unexplained", "pairs"] == 1 and tab["pairs"].sum() == n * len(masses)
    edge = pd.read_csv(tmp_path / "warn" / "tables" / "map_edge_cases.csv")
    assert len(edge) == 1
    r = edge.iloc[0]
    assert (r["sample"], r["planet_mass"], r["surface_pressure"]) == (1, 2.0, 1.0)
    assert r["ceiling"] == c[1] and not r["feasible"] and not r["spacefaring"]
    assert r["mass_radius_exponent"] == beta[1] and r["isp_lower"] == cei["isp_lower"][1]
    md = (tmp_path / "warn" / "report.md").read_text()
    warning = "Warning: 1 (sample, cell) pair(s) of the map disagree"
    # at the top (the notes under the summary), before the map's section
    assert warning in md and md.index(warning) < md.index("Probability-of-spacefaring maps")
    res = build_report(tmp_path, load_run=load, figures=False, n_jobs=1, strict=True)
    assert len(res["failures"]) == 1 and res["failures"][0].startswith("map: ")
    assert "1 (sample, cell) pair(s) of the map disagree" in res["failures"][0]
    assert "sample 1 at 2 Earth masses" in res["failures"][0]
    assert "--strict" in res["failures"][0]


def test_a_map_run_without_crossings_is_not_checked(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(
        f'priors = "{ROOT / "priors" / "default.toml"}"\nseed = 4\n[map]\nsamples = 4\n'
        "planet_mass = [1.0, 12.0]\nsurface_pressure = [1.0]\ncrossings = false\n")
    m = run_study(load_study(study), tmp_path / "out", quiet=True)
    rec = m["runs"]["map"]
    assert rec["tables"] == ["points"] and "ceiling_search" not in rec
    assert m["config"]["runs"]["map"]["crossings"] is False
    rep = build_report(tmp_path / "out", figures=False, n_jobs=1)
    assert not rep["failures"]
    md = rep["markdown"].read_text()
    assert "Not checked: this map run stores no ceilings and floors" in md
    assert "Envelope check" not in md
    study.write_text(study.read_text().replace("crossings = false", 'crossings = "no"'))
    from sfuq.errors import InputFileError

    with pytest.raises(InputFileError, match=r"map.*crossings"):
        load_study(study)


# --- randomized QMC: intervals from independent replicates --------------------------------------


def _replicated(n_rep=8, m=400, seed=3):
    t = _known(n=n_rep * m, seed=seed)
    t["sample"] = np.tile(np.arange(n_rep * m), 2)
    t["replicate"] = t["sample"] // m
    return t


def test_replicate_limits_are_the_replicates_spread():

    t = _replicated()
    b = bd.exact_boundaries(t, LEVELS, conf_level=0.9).set_index("surface_pressure")
    assert b.attrs["replicates"] == 8 and "replicates" in b.attrs["interval"]
    for p, g in t.groupby("surface_pressure"):
        for side, col, qs in (("mass_at", "ceiling", [1 - v for v in LEVELS]),
                              ("lower_mass_at", "floor", list(LEVELS))):
            x = g[col].to_numpy()
            q_r = np.array([censored_quantile(x[g["replicate"] == r], qs) for r in range(8)])
            for i, level in enumerate(LEVELS):
                name = f"{side}_{level:g}"
                est = np.quantile(x, qs[i])
                se, a, hi = replicate_interval(q_r[:, i], 0.9)
                shift = est - q_r[:, i].mean()
                assert b.loc[p, name] == pytest.approx(est, rel=1e-15)
                assert b.loc[p, f"{name}_low"] == pytest.approx(a + shift, rel=1e-12)
                assert b.loc[p, f"{name}_high"] == pytest.approx(hi + shift, rel=1e-12)


def test_replicate_intervals_cover_the_true_boundary():
    """R = 8 independent replicates of m iid log-normal ceilings: the Student-t interval of the
    replicate quantiles covers the true quantile at about its level (four standard errors of
    the coverage estimate)."""
    rng = np.random.default_rng(11)
    reps, conf, R, m = 2000, 0.9, 8, 512
    mu, sigma = math.log(9.0), 0.15
    qs = np.array([1 - v for v in LEVELS])
    truth = np.exp(mu + sigma * norm.ppf(qs))
    hits = np.zeros(qs.size)
    block = 250  # replications drawn and summarised together (the same draws as one by one)
    for _ in range(reps // block):
        x = np.exp(rng.normal(mu, sigma, (block, R, m)))
        pooled = np.quantile(x.reshape(block, R * m), qs, axis=1).T  # (block, levels)
        each = np.quantile(x, qs, axis=2).transpose(1, 2, 0)  # (block, R, levels)
        for est, per_replicate in zip(pooled, each, strict=True):
            lo, hi = replicate_limits(est, per_replicate, conf)
            hits += (lo <= truth) & (truth <= hi)
    se = math.sqrt(conf * (1 - conf) / reps)
    assert np.all(np.abs(hits / reps - conf) <= 4 * se), hits / reps


def test_replicated_reduction_and_its_sketch():
    """A run of 8 replicates: the merged reductions give exact_boundaries of the table (limits
    from the replicates); the sketched path is within the histograms' error bound."""
    from scipy.stats import t as student_t

    from sfuq.analyses.boundaries import ALPHA, crossing_table

    a = Boundaries()
    t = _replicated(m=500)
    cols = {k: t[k].to_numpy() for k in ("sample", "surface_pressure", "ceiling", "floor")}
    info = {"pressures": [0.1, 1.0], "samples": 4000, "replicates": 8}
    parts = [a.reduce({"ceilings": {k: v[i::2] for k, v in cols.items()}}, info)
             for i in range(2)]
    exact = bd.exact_boundaries(t.drop(columns="sample"))
    got = crossing_table(a.merge(iter(parts[::-1]), info), [0.1, 1.0])
    pd.testing.assert_frame_equal(got, exact, check_exact=False, rtol=1e-12)
    big = dict(info, samples=10**9)  # above the exact limit: replicate histograms only
    big_cols = dict(cols, sample=cols["sample"] * (10**9 // 4000))  # same replicates
    s = a.merge(iter([a.reduce({"ceilings": big_cols}, big)]), big)
    assert "values" not in s and s["replicate_hists"] is not None
    sk = crossing_table(s, [0.1, 1.0])
    t_crit = student_t.ppf(0.975, 7)
    for side, col in (("mass_at", "ceiling"), ("lower_mass_at", "floor")):
        for level in LEVELS:
            name = f"{side}_{level:g}"
            # a limit is est -/+ t se: every sketched quantile is within a relative alpha, so
            # |d est| <= alpha est and |d se| <= sd(d q) / sqrt(R) <= alpha max(q) / sqrt(R - 1)
            bound = ALPHA * exact[name] + t_crit * ALPHA * t[col].max() / math.sqrt(7)
            for suffix in ("", "_low", "_high"):
                diff = np.abs(sk[name + suffix] - exact[name + suffix])
                assert np.all(diff <= bound * (1 + 1e-9)), (name, suffix)
