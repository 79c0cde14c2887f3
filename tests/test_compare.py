"""``sfuq compare``: intervals of differences that cover at their level, two deterministic
studies with a known difference, and studies with different outputs compared on what they
share (one of them kept only its reductions)."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import norm

from sfuq.cli import main as cli_main
from sfuq.compare import (
    compare_studies,
    mover_difference,
    proportion_difference,
    quantile_difference,
)
from sfuq.envelope import ceiling
from sfuq.errors import SfuqError
from sfuq.model import Params

ROOT = Path(__file__).resolve().parents[1]


# --- intervals ---------------------------------------------------------------------------------


@pytest.mark.parametrize("method,probs", [("bootstrap", (0.25, 0.5, 0.75)),
                                          ("order-statistic", (0.05, 0.5, 0.95))])
def test_quantile_difference_interval_covers_the_true_difference(method, probs):
    """Two normal samples with a known quantile difference; coverage over replications at
    least the level minus four binomial standard errors (the bootstrap is tested where its
    percentile interval is known to work, away from the extreme quantiles of small samples)."""
    rng = np.random.default_rng(8)
    reps, conf = 300, 0.9
    z = norm.ppf(probs)
    truth = (0.5 + 1.5 * z) - z  # b ~ N(0.5, 1.5^2) minus a ~ N(0, 1)
    hits = np.zeros(len(probs))
    for _ in range(reps):
        a, b = rng.normal(0.0, 1.0, 150), rng.normal(0.5, 1.5, 200)
        d = quantile_difference(a, b, probs, n_boot=200, conf_level=conf, rng=rng,
                                method=method)
        assert np.allclose(d["difference"], np.quantile(b, probs) - np.quantile(a, probs))
        hits += (d["low"].to_numpy() <= truth) & (truth <= d["high"].to_numpy())
    se = math.sqrt(conf * (1 - conf) / reps)
    assert np.all(hits / reps >= conf - 4 * se), hits / reps


def test_censored_quantiles_and_auto_method():
    a = np.r_[np.linspace(5.0, 10.0, 90), np.full(10, np.inf)]
    b = np.r_[np.linspace(6.0, 11.0, 80), np.full(20, np.inf)]
    d = quantile_difference(a, b, (0.5, 0.85, 0.95), n_boot=100, rng=0)
    assert d["method"].iloc[0].startswith("percentile bootstrap")
    assert np.isfinite(d["difference"].iloc[0])
    assert d["difference"].iloc[1] == np.inf  # only b's quantile is censored
    assert np.isnan(d["difference"].iloc[2]) and np.isnan(d["low"].iloc[2])
    big = np.random.default_rng(1).normal(size=70000)
    assert quantile_difference(big, big + 1.0, (0.5,))["method"].iloc[0].startswith(
        "order-statistic")


def test_mover_with_symmetric_intervals_is_the_root_sum_of_squares():
    d, lo, hi = mover_difference(2.0, 1.7, 2.3, 5.0, 4.6, 5.4)
    assert d == 3.0
    np.testing.assert_allclose([lo, hi], [3.0 - math.hypot(0.3, 0.4), 3.0 + 0.5], rtol=1e-12)
    assert np.isnan(mover_difference(1.0, 0.5, np.inf, 2.0, 1.5, 2.5)[1])


def test_newcombe_interval_covers():
    rng = np.random.default_rng(9)
    reps, conf = 2000, 0.95
    for pa, pb, na, nb in ((0.3, 0.5, 80, 120), (0.02, 0.0, 200, 150)):
        ka, kb = rng.binomial(na, pa, reps), rng.binomial(nb, pb, reps)
        hit = 0
        for x, y in zip(ka, kb, strict=True):
            r = proportion_difference(x, na, y, nb, conf_level=conf)
            hit += r["low"] <= pb - pa <= r["high"]
        assert hit / reps >= conf - 4 * math.sqrt(conf * (1 - conf) / reps)
    r = proportion_difference(0, 50, 50, 50)
    assert r["difference"] == 1.0 and r["high"] == 1.0 and 0.85 < r["low"] < 1.0


# --- studies -----------------------------------------------------------------------------------


def run(tmp_path, name, body, *extra):
    path = tmp_path / f"{name}.toml"
    path.write_text(textwrap.dedent(body))
    out = tmp_path / name
    assert cli_main(["run", str(path), "--out", str(out), "--quiet", *extra]) == 0
    return out


PAPER = f"""
    name = "paper"
    priors = "{ROOT / 'priors' / 'paper.toml'}"
    seed = 1
    [ceiling]
    sampler = "mc"
    samples = 4
    pressures = [1.0, 10.0]
    [map]
    sampler = "mc"
    samples = 2
    planet_mass = {{start = 4.0, stop = 16.0, num = 7, spacing = "log"}}
    surface_pressure = [1.0, 10.0]
    """


@pytest.mark.parametrize("sampler,samples", [("mc", 4), ("sobol", 64)])  # 64: 8 replicates
def test_two_deterministic_studies_with_a_known_difference(tmp_path, capsys, sampler, samples):
    body = PAPER.replace('sampler = "mc"\n    samples = 4', f'sampler = "{sampler}"\n    '
                         f'samples = {samples}', 1)
    assert f"samples = {samples}" in body
    a = run(tmp_path, "a", body)
    b = run(tmp_path, "b", body, "--set", "max_engines=50")
    out = tmp_path / "cmp"
    assert cli_main(["compare", str(a), str(b), "--out", str(out), "--n-jobs", "1",
                     "--n-boot", "50"]) == 0
    capsys.readouterr()
    q = pd.read_csv(out / "tables" / "ceiling_quantiles.csv")
    for p in (1.0, 10.0):
        ca = float(ceiling(p, Params()).mass)
        cb = float(ceiling(p, Params(max_engines=50)).mass)
        g = q[q["surface_pressure"] == p]
        assert len(g) == 5
        np.testing.assert_allclose(g["a"], ca, rtol=1e-12)
        np.testing.assert_allclose(g["value"], cb, rtol=1e-12)
        np.testing.assert_allclose(g["difference"], cb - ca, rtol=1e-9)
        # a degenerate distribution: the interval is the difference itself
        np.testing.assert_allclose(g["low"], cb - ca, rtol=1e-9)
        np.testing.assert_allclose(g["high"], cb - ca, rtol=1e-9)
    probs = pd.read_csv(out / "tables" / "ceiling_probabilities.csv")
    for r in probs.itertuples(index=False):
        ca = float(ceiling(r.surface_pressure, Params()).mass)
        cb = float(ceiling(r.surface_pressure, Params(max_engines=50)).mass)
        assert r.a == float(ca < r.threshold) and r.value == float(cb < r.threshold)
        assert r.low <= r.difference <= r.high
    diff = pd.read_csv(out / "tables" / "prior_differences.csv")
    assert diff["parameter"].tolist() == ["max_engines"]
    assert diff["a"].iloc[0] == "nominal (100)" and diff["b"].iloc[0] == "fixed(value=50)"
    # the boundaries side by side, with their limits, are those of each study's own report:
    # the ceiling run's (envelope_boundaries) and the map's crossing masses (map_boundaries)
    for label, d in (("a", a), ("b", b)):
        rep = tmp_path / f"rep-{label}"
        assert cli_main(["report", str(d), "--out", str(rep), "--no-figures", "--n-jobs", "1",
                         "--n-boot", "50"]) == 0
        for name in ("envelope_boundaries", "map_boundaries"):
            own = pd.read_csv(rep / "tables" / f"{name}.csv").set_index("surface_pressure")
            got = pd.read_csv(out / "tables" / f"{name}.csv")
            assert set(got["surface_pressure"]) == {1.0, 10.0}
            assert len(got) == 2 * 2 * 3  # pressures x sides x levels
            for r in got.to_dict("records"):
                col = ("mass_at_" if r["boundary"] == "upper" else "lower_mass_at_") + \
                    f"{r['level']:g}"
                for suffix, key in (("", label), ("_low", f"{label} low"),
                                    ("_high", f"{label} high")):
                    want = own.loc[r["surface_pressure"], col + suffix]
                    assert r[key] == want or (np.isnan(r[key]) and np.isnan(want)), (name, r)
            # the difference of two degenerate samples is exact, its interval that point
            up = got[got["boundary"] == "upper"]
            np.testing.assert_allclose(up["b - a"], up["b"] - up["a"], rtol=1e-12)
    capsys.readouterr()
    assert (out / "figures" / "ceiling_ecdf_overlay.png").is_file()
    md = (out / "report.md").read_text()
    assert "baseline: a" in md and "## What differs" in md
    # replicates: the ceiling quantiles' differences use each study's own interval
    assert ("MOVER" in md.split("## Envelope boundaries")[0]) == (sampler == "sobol")
    from sfuq.analyses.common import fmt

    d1 = float(ceiling(1.0, Params(max_engines=50)).mass) - float(ceiling(1.0, Params()).mass)
    assert f"a difference of {fmt(d1)} (95% interval {fmt(d1)} to {fmt(d1)})" in md


SOBOL_A = f"""
    name = "with-ceiling"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 4
    [sobol]
    samples = 16
    [[sobol.outputs]]
    quantity = "ceiling"
    surface_pressure = 1.0
    [[sobol.outputs]]
    quantity = "launch_mass"
    planet_mass = 2.0
    surface_pressure = 1.0
    transform = "log10"
    [map]
    samples = 8
    planet_mass = [1.0, 10.0]
    surface_pressure = [1.0]
    """

SOBOL_B = f"""
    name = "with-engines"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 4
    [sobol]
    samples = 16
    keep_points = false
    [[sobol.outputs]]
    quantity = "launch_mass"
    planet_mass = 2.0
    surface_pressure = 1.0
    transform = "log10"
    [[sobol.outputs]]
    quantity = "engines"
    planet_mass = 2.0
    surface_pressure = 1.0
    """


def test_studies_with_different_outputs_are_compared_on_what_they_share(tmp_path):
    a = run(tmp_path, "a", SOBOL_A)
    b = run(tmp_path, "b", SOBOL_B, "--set", "isp_lower.low=340")
    assert not list(b.glob("runs/*/chunk-*.parquet"))  # reductions only
    res = compare_studies([a, b], tmp_path / "cmp", figures=False, n_jobs=1,
                          num_resamples=20, rng=3)
    assert not res["failures"]
    left = " | ".join(res["left_out"])
    assert "with-ceiling: Sobol' output(s) ceiling_1bar" in left
    assert "with-engines: Sobol' output(s) engines_2ME_1bar" in left
    assert "the envelope boundaries (a `map` run in only with-ceiling)" in left
    t = pd.read_csv(tmp_path / "cmp" / "tables" / "sobol_rankings.csv")
    assert set(t["output"]) == {"log10_launch_mass_2ME_1bar"}
    # the indices are those of each study's own report
    for d, label in ((a, "with-ceiling"), (b, "with-engines")):
        rep = tmp_path / f"rep-{label}"
        cli_main(["report", str(d), "--out", str(rep), "--no-figures", "--n-jobs", "1",
                  "--num-resamples", "20"])
        own = pd.read_csv(rep / "tables" / "sobol_indices.csv")
        own = own[own["output"] == "log10_launch_mass_2ME_1bar"].set_index("parameter")
        got = t.set_index("parameter")
        np.testing.assert_allclose(got[f"{label} ST"], own.loc[got.index, "ST"], rtol=1e-12)
        ranks = own["ST"].rank(ascending=False, method="min")
        assert got[f"{label} rank"].tolist() == ranks.loc[got.index].tolist()
    diff = pd.read_csv(tmp_path / "cmp" / "tables" / "prior_differences.csv")
    assert diff.set_index("parameter").loc["isp_lower", "with-engines"] == (
        "uniform(low=340, high=360)")
    md = res["markdown"].read_text()
    assert "### Left out" in md
    own = t.set_index("parameter")
    top = {lab: own.index[own[f"{lab} rank"] == 1][0] for lab in ("with-ceiling", "with-engines")}
    if top["with-ceiling"] == top["with-engines"]:
        assert ("The leading parameter is the same in every study for "
                f"log10_launch_mass_2ME_1bar ({top['with-ceiling']})") in md
    else:
        assert (f"changes for log10_launch_mass_2ME_1bar: {top['with-ceiling']} in "
                f"with-ceiling, {top['with-engines']} in with-engines") in md


def test_nothing_shared_and_bad_arguments(tmp_path, capsys):
    a = run(tmp_path, "a", PAPER.replace("[map]", "[mapx]").split("[mapx]")[0])
    b = run(tmp_path, "b", SOBOL_B)
    assert cli_main(["compare", str(a), str(b), "--out", str(tmp_path / "c"), "--no-figures",
                     "--n-jobs", "1"]) == 1
    assert "not compared: the studies share no run" in capsys.readouterr().err
    assert cli_main(["compare", str(a)]) == 2
    assert cli_main(["compare", str(a), str(a)]) == 2
    assert "given twice" in capsys.readouterr().err
    with pytest.raises(SfuqError, match="would overwrite a study's report"):
        compare_studies([a, b], a)


SHAPLEY = f"""
    name = "shap"
    priors = "{ROOT / 'priors' / 'correlated.toml'}"
    seed = 11
    [shapley]
    permutations = 6
    n_var = 24
    ceiling_pressures = [1.0]
    points = [[1.0, 1.0]]
    """


def test_studies_with_shapley_runs_have_a_shapley_section(tmp_path):
    """Two studies with Shapley runs are compared on their Shapley effects (the numbers of each
    study's own report), and what only one study has (here a map) is listed as left out."""
    a = run(tmp_path, "a", SHAPLEY + """
    [map]
    samples = 8
    planet_mass = [1.0, 10.0]
    surface_pressure = [1.0]
    """)
    b = run(tmp_path, "b", SHAPLEY, "--set", "isp_lower.low=340")
    res = compare_studies([a, b], tmp_path / "cmp", labels=["a", "b"], figures=False, n_jobs=1,
                          n_boot=40, rng=2)
    assert not res["failures"]
    md = res["markdown"].read_text()
    assert "## Shapley effects" in md
    assert "the envelope boundaries (a `map` run in only a)" in " | ".join(res["left_out"])
    t = pd.read_csv(tmp_path / "cmp" / "tables" / "shapley_rankings.csv")
    assert set(t["output"]) == {"ceiling_1bar", "log10_launch_mass_1ME_1bar"}
    for d, label in ((a, "a"), (b, "b")):
        rep = tmp_path / f"rep-{label}"
        assert cli_main(["report", str(d), "--out", str(rep), "--no-figures", "--n-jobs", "1",
                         "--n-boot", "40"]) == 0
        own = pd.read_csv(rep / "tables" / "shapley_effects.csv")
        for r in t.to_dict("records"):
            o = own[(own["output"] == r["output"]) & (own["parameter"] == r["parameter"])]
            assert len(o) == 1
            np.testing.assert_allclose(r[f"{label} Sh"], o["Sh"].iloc[0], rtol=1e-12)


def own_table(tmp_path, study: Path, label: str, name: str) -> pd.DataFrame:
    """Table ``name`` of the study's own report."""
    rep = tmp_path / f"rep-{label}"
    if not rep.exists():
        assert cli_main(["report", str(study), "--out", str(rep), "--no-figures", "--n-jobs",
                         "1", "--n-boot", "40", "--num-resamples", "20"]) == 0
    return pd.read_csv(rep / "tables" / f"{name}.csv")


def compared(tmp_path, a, b, table: str) -> tuple[str, pd.DataFrame]:
    res = compare_studies([a, b], tmp_path / "cmp", labels=["a", "b"], figures=False, n_jobs=1,
                          n_boot=40, num_resamples=20, rng=2)
    assert not res["failures"]
    return res["markdown"].read_text(), pd.read_csv(tmp_path / "cmp" / "tables" / f"{table}.csv")


CATALOG = """\
pl_name,hostname,pl_bmasse,pl_bmasseerr1,pl_bmasseerr2,pl_bmasselim,pl_bmassprov,\
pl_rade,pl_radeerr1,pl_radeerr2,pl_radelim,pl_refname,sy_dist
Inner b,Star A,1.20,0.10,-0.10,0,Mass,1.050,0.030,-0.020,0,Test 2020,10.1
Big d,Star C,9.70,1.41,-1.44,0,Mass,1.868,0.066,-0.034,0,Test 2016,290
"""


def test_studies_with_planets_runs_have_a_planets_section(tmp_path):
    """Per shared planet, P(spacefaring) of each study's own report and their difference."""
    (tmp_path / "cat.csv").write_text(CATALOG)
    body = f"""
    name = "pl"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 5
    [planets]
    catalog = "cat.csv"
    samples = 64
    sampler = "mc"
    """
    a = run(tmp_path, "a", body)
    b = run(tmp_path, "b", body, "--set", "isp_lower.low=340")
    md, t = compared(tmp_path, a, b, "planets_comparison")
    assert "## Known planets" in md
    assert list(t["pl_name"]) == ["Inner b", "Big d"]
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "planets").set_index("pl_name")
        for col in ("p_spacefaring", "p_spacefaring_low", "p_spacefaring_high"):
            np.testing.assert_allclose(t[f"{label} {col}"], own.loc[t["pl_name"], col],
                                       rtol=1e-12)
    np.testing.assert_allclose(t["b - a p_spacefaring"],
                               t["b p_spacefaring"] - t["a p_spacefaring"], atol=1e-15)
    assert (t["b - a p_spacefaring_low"] <= t["b - a p_spacefaring"]).all()


FRONTIER = f"""
    name = "fr"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 7
    [[frontier]]
    name = "isp-structure"
    x = {{parameter = "isp_lower", start = 300.0, stop = 400.0, num = 3}}
    y = {{parameter = "structural_fraction", start = 0.06, stop = 0.14, num = 2}}
    pressures = [1.0]
    others = "priors"
    samples_per_point = 4
    """


def test_studies_with_frontier_runs_have_a_frontier_section(tmp_path):
    """The ceiling at every shared frontier grid point, as in each study's own report."""
    a = run(tmp_path, "a", FRONTIER)
    b = run(tmp_path, "b", FRONTIER.replace("seed = 7", "seed = 8"))
    md, t = compared(tmp_path, a, b, "frontier_comparison")
    assert "## Technology frontiers" in md
    assert len(t) == 6 and set(t["x"]) == {"isp_lower"}
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "frontier")
        m = t.merge(own, left_on=["x value", "y value"],
                    right_on=["isp_lower", "structural_fraction"])
        assert len(m) == 6
        np.testing.assert_allclose(m[f"{label} ceiling"], m["ceiling"], rtol=1e-12)
    assert not np.allclose(t["b - a ceiling"], 0.0)  # other draws of the other parameters


SMAP = f"""
    name = "sm"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 9
    [sensitivity_map]
    samples = 8
    planet_mass = [1.0, 10.0]
    surface_pressure = [1.0]
    output = "engine_demand"
    """


def test_studies_with_sensitivity_maps_have_a_sensitivity_map_section(tmp_path):
    """The dominant parameter and its S_T per shared cell, as in each study's own report."""
    a = run(tmp_path, "a", SMAP)
    b = run(tmp_path, "b", SMAP, "--set", "isp_lower.low=340")
    md, t = compared(tmp_path, a, b, "sensitivity_dominant_comparison")
    assert "## Sensitivity maps" in md
    assert sorted(t["planet_mass"]) == [1.0, 10.0]
    st = pd.read_csv(tmp_path / "cmp" / "tables" / "sensitivity_map_st_comparison.csv")
    keys = ["planet_mass", "surface_pressure"]
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "sensitivity_dominant")
        m = t.merge(own, on=keys)
        assert len(m) == 2 and (m[f"{label} dominant"] == m["dominant"]).all()
        np.testing.assert_allclose(m[f"{label} dominant_index"], m["dominant_index"],
                                   rtol=1e-12)
        own_st = own_table(tmp_path, d, label, "sensitivity_map")
        m = st.merge(own_st, on=[*keys, "parameter"])
        assert len(m) == len(st) > 0
        np.testing.assert_allclose(m[f"{label} ST"], m["ST"], rtol=1e-12)


REGIONAL = f"""
    name = "rg"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 13
    [ceiling]
    sampler = "mc"
    samples = 200
    pressures = [1.0]
    """


def test_studies_with_ceiling_runs_have_a_regional_section(tmp_path):
    """The KS distances per parameter and target, as in each study's own report."""
    a = run(tmp_path, "a", REGIONAL)
    b = run(tmp_path, "b", REGIONAL, "--set", "isp_lower.low=340")
    md, t = compared(tmp_path, a, b, "regional_ks_comparison")
    assert "## Regional sensitivity of the ceiling" in md
    keys = ["surface_pressure", "target", "parameter"]
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "regional_ks")
        m = t.merge(own, on=keys)
        assert len(m) == len(t) == len(own)
        np.testing.assert_allclose(m[f"{label} ks"], m["ks"], rtol=1e-12, equal_nan=True)
    assert np.isfinite(t["a ks"]).any()
    np.testing.assert_allclose(t["b - a ks"], t["b ks"] - t["a ks"], equal_nan=True)
    # the requirements and the moment-independent indices, as in each study's own report
    # (delta is random: the same seed as the report's gives the same numbers)
    assert "### Moment-independent indices of the ceiling" in md
    req = pd.read_csv(tmp_path / "cmp" / "tables" / "regional_requirements_comparison.csv")
    mi = pd.read_csv(tmp_path / "cmp" / "tables" / "moment_independent_comparison.csv")
    assert list(mi["parameter"])[-1] == "dummy" and len(mi) == 9  # eight and the null row
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "regional_requirements")
        m = req.merge(own, on=keys)
        assert len(m) == len(req) == len(own)
        for col in ("p_reach", "p_reach_low", "p_reach_high", "q50", "q50_all"):
            np.testing.assert_allclose(m[f"{label} {col}"], m[col], rtol=1e-12, equal_nan=True)
        own = own_table(tmp_path, d, label, "moment_independent")
        m = mi.merge(own, on="parameter")
        assert len(m) == len(mi) == len(own)
        for col in ("delta", "delta_low", "delta_high", "pawn_median", "pawn_min", "pawn_max"):
            np.testing.assert_allclose(m[f"{label} {col}"], m[col], rtol=1e-12)
        assert (m[f"{label} above_null"].fillna(-1) == m["above_null"].fillna(-1)).all()
    np.testing.assert_allclose(mi["b - a delta"], mi["b delta"] - mi["a delta"], atol=1e-15)
    assert (mi["b - a delta_low"] <= mi["b - a delta"]).all()
    assert (mi["b - a delta"] <= mi["b - a delta_high"]).all()
    summary = md.split("## Summary")[1].split("\n## ")[0]
    assert "\n- Delta of the ceiling changes most for " in summary


# --- the largest change is named among the rows both studies analysed ---------------------------


class _Study:
    """A study as a comparison hook sees it, holding the state of one analysis."""

    def __init__(self, label: str, analysis: str):
        self.label, self.states, self.manifest = label, {analysis: {}}, {}

    def info(self, run):
        return {}


def _hook_context(tmp_path, analysis: str):
    from sfuq.analyses.base import CompareContext
    from sfuq.report import Report

    studies = [_Study("a", analysis), _Study("b", analysis)]
    return CompareContext(rep=Report(tmp_path, figures=False), studies=studies,
                          opts={"conf_level": 0.95, "n_boot": 10, "num_resamples": 10},
                          rng=np.random.default_rng(0), parallel=lambda fn, ts: [fn(t) for t in ts],
                          left_out=[], summary=[])


def test_regional_comparison_names_the_largest_change_among_rows_both_analysed(tmp_path,
                                                                               monkeypatch):
    """A target skipped in one study (KS distance NaN) comes first in the table: the sentence
    still names the largest change of the rows both studies analysed (numpy's argmax alone
    would pick the NaN row)."""
    from sfuq.analyses import regional

    rows = {"surface_pressure": [1.0] * 3, "target": [15.0, 10.0, 10.0],
            "parameter": ["isp_lower", "isp_lower", "structural_fraction"],
            "n_reach": [3, 900, 900], "ks_upper": [np.nan, 0.3, 0.2], "p_value": [np.nan] * 3}
    tables = {"a": pd.DataFrame({**rows, "ks": [np.nan, 0.10, 0.20]}),
              "b": pd.DataFrame({**rows, "ks": [np.nan, 0.15, 0.05]})}
    tables["a"].loc[0, "ks"] = 0.9  # analysed in a, skipped in b
    monkeypatch.setattr(regional, "_ks_table", lambda s: tables[s.label])
    for part in ("_compare_requirements", "_compare_moments"):  # (they read real states)
        monkeypatch.setattr(regional, part, lambda ctx, have: None)
    ctx = _hook_context(tmp_path, "regional")
    assert regional.compare_regional(ctx)
    (line,) = [x for x in ctx.summary if x.startswith("The KS distance changes most")]
    assert line.startswith("The KS distance changes most for structural_fraction (target 10 ")
    assert "0.2 in a, 0.05 in b" in line and "nan" not in line.lower()


def test_planets_comparison_names_the_largest_change_among_rows_both_analysed(tmp_path,
                                                                              monkeypatch):
    """A planet without a probability in one study (NaN) does not win the largest change."""
    from sfuq.analyses import planets

    def table(p):
        p = np.asarray(p, dtype=float)
        return pd.DataFrame({"pl_name": ["Skipped c", "Inner b", "Big d"], "p_spacefaring": p,
                             "p_spacefaring_low": p - 0.05, "p_spacefaring_high": p + 0.05})

    tables = {"a": table([0.5, 0.9, 0.4]), "b": table([np.nan, 0.8, 0.1])}
    monkeypatch.setattr(planets.PLANETS, "planets_table",
                        lambda state, info, cl: tables[state["label"]])
    ctx = _hook_context(tmp_path, "planets")
    for s in ctx.studies:
        s.states["planets"] = {"label": s.label}
    assert planets.compare_planets(ctx)
    (line,) = [x for x in ctx.summary if x.startswith("P(spacefaring) changes most")]
    assert line == "P(spacefaring) changes most for Big d: 0.4 in a, 0.1 in b."


MAPS = f"""
    name = "mp"
    priors = "{ROOT / 'priors' / 'default.toml'}"
    seed = 17
    [map]
    sampler = "sobol"
    samples = 64
    planet_mass = [4.0, 8.0, 16.0]
    surface_pressure = [1.0, 10.0]
    """


def test_studies_with_maps_compare_every_shared_cell(tmp_path):
    """P(spacefaring) per shared cell with its limits, as in each study's own report (the
    table ``map_cells``: replicate limits of a QMC map), and the difference with its
    interval; the cell only one map has is left out."""
    a = run(tmp_path, "a", MAPS)
    b = run(tmp_path, "b", MAPS.replace("[4.0, 8.0, 16.0]", "[4.0, 8.0, 12.0, 16.0]"),
            "--set", "isp_lower.low=340")
    res = compare_studies([a, b], tmp_path / "cmp", labels=["a", "b"], figures=False, n_jobs=1,
                          n_boot=40, rng=2)
    assert not res["failures"]
    md = res["markdown"].read_text()
    t = pd.read_csv(tmp_path / "cmp" / "tables" / "map_cells_comparison.csv")
    keys = ["planet_mass", "surface_pressure"]
    for d, label in ((a, "a"), (b, "b")):
        own = own_table(tmp_path, d, label, "map_cells")
        m = t.merge(own, on=keys)
        assert len(m) == len(t) == 6  # 3 shared masses x 2 pressures
        for col in ("n", "probability", "probability_low", "probability_high"):
            np.testing.assert_allclose(m[f"{label} {col}"], m[col], rtol=1e-12)
    assert "b: 2 map cell(s) (not in every study)" in res["left_out"]
    np.testing.assert_allclose(t["b - a probability"], t["b probability"] - t["a probability"],
                               atol=1e-15)
    assert (t["b - a probability_low"] <= t["b - a probability"]).all()
    assert (t["b - a probability"] <= t["b - a probability_high"]).all()
    assert "### Cells of the map" in md and "P(spacefaring) changes most at" in md
