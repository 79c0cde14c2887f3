"""The model's structural choices as data: the ``[model]`` table, the discrete factors it
samples, the dispatch of rows to their vehicle model (:mod:`sfuq.forms`), and the share of
variance a model-form group carries (against closed forms)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.errors import InputFileError
from sfuq.priors import load_priors, parse_priors
from sfuq.sampling import (
    FactorPriors,
    SaltelliDesign,
    choice_codes,
    sample,
    with_factors,
)
from sfuq.study import load_study, parse_study

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PRIORS = ROOT / "priors" / "default.toml"
def _study(model=None, **top):
    data = {"priors": str(DEFAULT_PRIORS), "seed": 3,
            "ceiling": {"samples": 8, "pressures": [1.0]}, **top}
    if model is not None:
        data["model"] = model
    return data


# ---------------------------------------------------------------------------------------------
# The [model] table

BAD = [
    ({"ascent": {"choices": ["budget", "integrated"], "weights": [0.5, 0.4]}},
     "model.ascent.weights", "sum to 1"),
    ({"ascent": {"choices": ["budget", "integrated"], "weights": [1.5, -0.5]}},
     "model.ascent.weights", r"in \(0, 1\]"),
    ({"ascent": {"choices": ["budget", "integrated"], "weights": [1e308, 1e308]}},
     "model.ascent.weights", r"in \(0, 1\]"),
    ({"ascent": {"choices": ["budget", "integrated"], "weights": [1.0]}},
     "model.ascent.weights", "one per choice"),
    ({"ascent": {"choices": ["budget", "rk4"], "weights": [0.5, 0.5]}},
     "model.ascent.choices", "budget, integrated"),
    ({"ascent": {"choices": ["budget", "budget"], "weights": [0.5, 0.5]}},
     "model.ascent.choices", "distinct"),
    ({"ascent": {"choices": ["budget"], "weights": [1.0]}},
     "model.ascent.choices", "two or more"),
    ({"ascent": "rk4"}, "model.ascent", "budget, integrated"),
    ({"ascent": 3}, "model.ascent", "budget, integrated"),
    ({"staging": "greedy"}, "model.staging", "reliability, idealized"),
    ({"dv_split": {"choices": ["equal", "optimal"], "weights": [0.5, 0.5], "x": 1}},
     "model.dv_split.x", "unknown key"),
    ({"nope": 1}, "model.nope", "unknown key"),
]


@pytest.mark.parametrize(("model", "key", "words"), BAD)
def test_a_bad_model_table_names_the_file_the_key_and_the_allowed_values(model, key, words,
                                                                         tmp_path):
    path = tmp_path / "bad.toml"
    with pytest.raises(InputFileError, match=words) as err:
        parse_study(_study(model), path)
    assert err.value.key == key
    assert err.value.path == str(path)


def test_a_sobol_group_may_not_take_the_model_forms_name(tmp_path):
    path = tmp_path / "s.toml"
    data = _study({"ascent": {"choices": ["budget", "integrated"], "weights": [0.5, 0.5]}})
    data["sobol"] = {"samples": 8, "groups": {"model_form": ["isp_upper", "isp_lower"]},
                     "outputs": [{"quantity": "ceiling", "surface_pressure": 1.0}]}
    with pytest.raises(InputFileError, match="model form") as err:
        parse_study(data, path)
    assert err.value.key == "sobol.groups.model_form"
    data["sobol"]["groups"] = {"isp": ["isp_upper", "isp_lower"]}
    assert parse_study(data, path).runs["sobol"].groups == {"isp": ("isp_upper", "isp_lower")}


def test_the_top_level_staging_and_the_model_table_must_agree(tmp_path):
    path = tmp_path / "s.toml"
    with pytest.raises(InputFileError, match="contradicts") as err:
        parse_study(_study({"staging": "reliability"}, staging="idealized"), path)
    assert err.value.key == "model.staging"
    same = parse_study(_study({"staging": "idealized"}, staging="idealized"), path)
    assert same.staging == "idealized" and same.model.staging.value == "idealized"
    assert parse_study(_study({}, staging="idealized"), path).staging == "idealized"
    assert parse_study(_study({"staging": "idealized"}), path).staging == "idealized"


def test_the_paper_model_leaves_the_configuration_as_it_was(tmp_path):
    path = tmp_path / "s.toml"
    plain = parse_study(_study(), path)
    explicit = parse_study(_study({"ascent": "budget", "dv_split": "equal",
                                   "staging": "reliability"}), path)
    assert plain.model.default and explicit.model.default
    assert "model" not in plain.config() and plain.config() == explicit.config()
    for name in ("default", "smoke", "paper", "correlated"):
        assert load_study(ROOT / "studies" / f"{name}.toml").model.default


def test_an_uncertain_choice_is_recorded_in_the_configuration(tmp_path):
    s = parse_study(_study({"ascent": {"choices": ["budget", "integrated"],
                                       "weights": [0.25, 0.75]}}), tmp_path / "s.toml")
    assert [c.column for c in s.model.uncertain] == ["model_ascent"]
    assert s.config()["model"] == {"ascent": {"choices": ["budget", "integrated"],
                                              "weights": [0.25, 0.75]},
                                   "staging": "reliability", "dv_split": "equal"}


# ---------------------------------------------------------------------------------------------
# Sampling the choices


def test_choice_codes_follow_the_cumulative_weights():
    w = (0.2, 0.5, 0.3)
    u = np.array([0.0, 0.1999, 0.2, 0.6999, 0.7, 0.99999, 1.0])
    assert choice_codes(u, w).tolist() == [0, 0, 1, 1, 2, 2, 2]


@pytest.mark.parametrize("sampler", ["mc", "lhs", "sobol"])
def test_the_sampled_choice_frequencies_match_the_weights(sampler):
    priors = load_priors(DEFAULT_PRIORS)
    w = (0.3, 0.7)
    fp = FactorPriors(priors, [("model_ascent", w)])
    n = 4096
    x = sample(fp, n, sampler, rng=11)
    assert x.shape == (n, priors.dimension + 1)
    share = np.mean(x[:, -1] == 1.0)
    se = math.sqrt(w[1] * w[0] / n)  # binomial; the QMC samplers stratify, and do better
    assert abs(share - w[1]) < 4 * se
    assert set(np.unique(x[:, -1])) == {0.0, 1.0}
    # the parameters keep their priors' marginals: every value inside its prior's support
    ref = sample(priors, n, sampler, rng=11)
    assert np.all(x[:, :-1].min(axis=0) >= ref.min(axis=0) - 0.05 * np.ptp(ref, axis=0))


def test_no_uncertain_choice_samples_exactly_as_before():
    priors = load_priors(DEFAULT_PRIORS)
    assert with_factors(priors, []) is priors


# ---------------------------------------------------------------------------------------------
# The dispatch: every row gets what its own model gives


def _rows(n=6, seed=4):
    from sfuq.model import Params

    priors = load_priors(DEFAULT_PRIORS)
    x = sample(priors, n, "mc", rng=seed)
    params = Params(**priors.fixed, **{p: x[:, j].reshape(-1, 1)
                                       for j, p in enumerate(priors.sampled)})
    return priors, x, params


def _record(d, ascent=("budget", "integrated"), staging=None):
    rec = {"ascent": {"choices": list(ascent), "weights": [0.5, 0.5], "column": "model_ascent",
                      "index": d},
           "staging": {"choices": ["reliability"], "weights": [1.0]},
           "dv_split": {"choices": ["equal"], "weights": [1.0]}}
    if staging is not None:
        rec["staging"] = {"choices": list(staging), "weights": [0.5, 0.5],
                          "column": "model_staging", "index": d + 1}
    return rec


def _one(params, i):
    from sfuq.model import Params

    return Params(**{k: (v[i, 0] if isinstance(v, np.ndarray) else v)
                     for k, v in ((k, getattr(params, k)) for k in Params.names())})


def test_solve_rows_gives_each_row_its_own_models_vehicle_bit_for_bit():
    from sfuq.ascent import solve_integrated
    from sfuq.forms import solve_rows
    from sfuq.model import solve

    priors, x, params = _rows()
    d = priors.dimension
    codes = np.array([0, 1, 1, 0, 1, 0], dtype=float)
    xx = np.column_stack([x, codes])
    masses, pressures = np.array([[1.0, 4.0]]), np.array([[1.0, 1.0]])
    sol = solve_rows(masses, pressures, params, xx, _record(d), "reliability")
    budget = solve(masses, pressures, params, staging="reliability")
    flown = solve_integrated(masses, pressures, params, staging="reliability")
    b, i = codes == 0, codes == 1
    for name in ("launch_mass", "engine_demand", "delta_v", "gravity_loss", "drag_loss",
                 "stages", "engines", "binding_code", "spacefaring", "mission_reliability",
                 "expected_mass", "first_stage_mass", "surface_gravity", "drag_fraction"):
        got = np.ma.getdata(getattr(sol, name))
        np.testing.assert_array_equal(got[b], np.ma.getdata(getattr(budget, name))[b], name)
    for name in ("launch_mass", "engine_demand", "delta_v", "gravity_loss", "drag_loss",
                 "stages", "engines", "binding_code", "first_stage_mass", "escape_velocity"):
        got = np.ma.getdata(getattr(sol, name))
        np.testing.assert_array_equal(got[i], np.asarray(getattr(flown, name))[i], name)
    rs = np.broadcast_to(params.stage_reliability, (6, 2))
    np.testing.assert_array_equal(np.ma.getdata(sol.mission_reliability)[i],
                                  (rs ** flown.stages)[i])
    np.testing.assert_array_equal(np.ma.getdata(sol.surface_gravity), budget.surface_gravity)


def test_ceiling_rows_equal_the_direct_ceilings_per_form():
    from sfuq.envelope import ceiling
    from sfuq.forms import ceiling_rows, reference_ceiling

    priors, x, params = _rows(n=5, seed=8)
    d = priors.dimension
    ascent = np.array([0, 1, 0, 1, 0], dtype=float)
    staging = np.array([0, 0, 1, 1, 1], dtype=float)
    xx = np.column_stack([x, ascent, staging])
    rec = _record(d, staging=("reliability", "idealized"))
    pr = np.array([1.0])
    c = ceiling_rows(pr, params, xx, rec, "reliability")
    assert c.mass.shape == (5, 1) and c.binding_code.dtype == np.int8
    for s, rule in enumerate(("reliability", "idealized")):
        direct = ceiling(pr[None, :], params, staging=rule)
        rows = (ascent == 0) & (staging == s)
        np.testing.assert_array_equal(c.mass[rows], direct.mass[rows])
        np.testing.assert_array_equal(c.binding_code[rows], direct.binding_code[rows])
    for row in np.flatnonzero(ascent == 1):
        rule = ("reliability", "idealized")[int(staging[row])]
        ref = reference_ceiling(1.0, _one(params, row), {"ascent": "integrated",
                                                         "staging": rule, "dv_split": "equal"})
        assert c.mass[row, 0] == ref  # bit for bit: the same scan and bisection


def test_the_integrated_ceiling_of_every_row_equals_the_scalar_search():
    from sfuq.ascent import ceiling_integrated, solve_integrated
    from sfuq.forms import integrated_ceilings

    _, _, params = _rows(n=3, seed=21)
    mass, code = integrated_ceilings(10.0, params, "reliability")
    for row in range(3):
        p = _one(params, row)
        assert mass[row] == ceiling_integrated(10.0, p, "reliability")
        want = solve_integrated(mass[row], 10.0, p).binding_code if math.isfinite(
            mass[row]) else 0
        assert code[row] == want and code[row] > 0


def test_the_optimal_split_rows_equal_the_direct_calls():
    from sfuq import dvsplit
    from sfuq.forms import ceiling_rows, solve_rows

    priors, x, params = _rows()
    d = priors.dimension
    codes = np.array([0, 1, 1, 0, 1, 0], dtype=float)
    xx = np.column_stack([x, codes])
    rec = {"ascent": {"choices": ["budget"], "weights": [1.0]},
           "staging": {"choices": ["reliability"], "weights": [1.0]},
           "dv_split": {"choices": ["equal", "optimal"], "weights": [0.5, 0.5],
                        "column": "model_dv_split", "index": d}}
    masses, pressures = np.array([[1.0, 4.0]]), np.array([[1.0, 1.0]])
    sol = solve_rows(masses, pressures, params, xx, rec, "reliability")
    opt = dvsplit.solve_optimal(masses, pressures, params, staging="reliability")
    rows = codes == 1
    np.testing.assert_array_equal(np.asarray(sol.launch_mass)[rows],
                                  np.asarray(opt.launch_mass)[rows])
    c = ceiling_rows(np.array([1.0]), params, xx, rec, "reliability")
    direct = dvsplit.ceiling_optimal(np.array([[1.0]]), params, staging="reliability")
    np.testing.assert_array_equal(c.mass[rows], np.broadcast_to(direct.mass, c.mass.shape)[rows])


def test_integrated_rows_with_the_optimal_split_equal_the_direct_calls():
    from sfuq.ascent import solve_integrated
    from sfuq.forms import ceiling_rows, reference_ceiling, solve_rows

    priors, x, params = _rows(n=4, seed=5)
    d = priors.dimension
    ascent = np.array([1, 1, 0, 1], dtype=float)
    split = np.array([1, 0, 1, 1], dtype=float)
    xx = np.column_stack([x, ascent, split])
    rec = {"ascent": {"choices": ["budget", "integrated"], "weights": [0.5, 0.5],
                      "column": "model_ascent", "index": d},
           "staging": {"choices": ["reliability"], "weights": [1.0]},
           "dv_split": {"choices": ["equal", "optimal"], "weights": [0.5, 0.5],
                        "column": "model_dv_split", "index": d + 1}}
    masses, pressures = np.array([[1.0, 4.0]]), np.array([[1.0, 1.0]])
    sol = solve_rows(masses, pressures, params, xx, rec, "reliability")
    flown = solve_integrated(masses, pressures, params, staging="reliability",
                             dv_split="optimal")
    rows = (ascent == 1) & (split == 1)
    np.testing.assert_array_equal(np.asarray(sol.launch_mass)[rows],
                                  np.asarray(flown.launch_mass)[rows])
    equal = solve_integrated(masses, pressures, params, staging="reliability")
    assert not np.array_equal(np.asarray(equal.launch_mass)[rows],
                              np.asarray(flown.launch_mass)[rows])
    c = ceiling_rows(np.array([1.0]), params, xx, rec, "reliability")
    for row in np.flatnonzero(rows):
        ref = reference_ceiling(1.0, _one(params, row), {"ascent": "integrated",
                                                         "staging": "reliability",
                                                         "dv_split": "optimal"})
        assert c.mass[row, 0] == ref


# ---------------------------------------------------------------------------------------------
# The model-form share of variance: closed forms


def _toy():
    """Y = a D + X: X ~ U(300, 400) (isp_upper), D ~ Bernoulli(w) (a model choice, code 1 with
    probability w). D and X independent and additive: S_D = a^2 w (1 - w) / Var Y, no
    interactions (first order = total order = Shapley effect)."""
    priors = parse_priors({"isp_upper": {"dist": "uniform", "low": 300.0, "high": 400.0,
                                         "unit": "s", "source": "test"}})
    a, w = 100.0, 0.3
    var_d, var_x = a * a * w * (1 - w), 100.0 ** 2 / 12
    fp = FactorPriors(priors, [("model_d", (1 - w, w))])
    return fp, (lambda x: a * x[:, 1] + x[:, 0]), var_d / (var_d + var_x)


def test_the_sobol_indices_of_a_model_form_group_match_the_closed_form():
    from sfuq.stats.sobol import sobol_indices

    fp, f, share = _toy()
    n = 4096
    design = SaltelliDesign(fp.sampled, n, False, {"model_form": ("model_d",)})
    x = sample(fp, n, "saltelli", rng=5, groups=design.groups)
    assert design.factors == ["isp_upper", "model_form"]
    res = sobol_indices(design.salib_problem(), f(x), n_base=n, second_order=False,
                        num_resamples=200, rng=6)
    t = res.indices.set_index("parameter")
    for name, exact in (("model_form", share), ("isp_upper", 1 - share)):
        for idx in ("S1", "ST"):
            # the bootstrap half-width (95%) is the sampling error; 2 of them: about 4 sigma
            assert abs(t.loc[name, idx] - exact) < 2 * t.loc[name, f"{idx}_conf"], (name, idx)


def test_the_shapley_effect_of_a_model_choice_matches_the_closed_form():
    from sfuq.stats.shapley import shapley_design, shapley_effects

    fp, f, share = _toy()
    x, layout = shapley_design(fp.copula(), "exact", 64, 3, n_var=20000, rng=7)
    assert layout["names"] == ["isp_upper", "model_d"]
    assert set(np.unique(x[:, 1])) == {0.0, 1.0}
    res = shapley_effects(f(x), layout, n_boot=300, rng=8)
    t = res.table.set_index("parameter")
    for name, exact in (("model_d", share), ("isp_upper", 1 - share)):
        half = (t.loc[name, "Sh_high"] - t.loc[name, "Sh_low"]) / 2
        assert abs(t.loc[name, "Sh"] - exact) < 2 * half, name


# ---------------------------------------------------------------------------------------------
# Through the engine


TINY = """
name = "tiny"
priors = "{priors}"
seed = 5
[model]
ascent = {{choices = ["budget", "integrated"], weights = [0.5, 0.5]}}
[ceiling]
sampler = "sobol"
samples = 16
pressures = [1.0]
[sobol]
samples = 2
[[sobol.outputs]]
quantity = "ceiling"
surface_pressure = 1.0
[map]
sampler = "sobol"
samples = 8
planet_mass = [1.0, 6.0]
surface_pressure = [1.0]
crossings = false
[sensitivity_map]
samples = 2
planet_mass = [1.0, 4.0]
surface_pressure = [1.0]
output = "launch_mass"
[[frontier]]
name = "f"
x = {{parameter = "isp_lower", values = [300.0, 350.0]}}
y = {{parameter = "structural_fraction", values = [0.1, 0.12]}}
pressures = [1.0]
others = "priors"
samples_per_point = 2
sampler = "mc"
[shapley]
permutations = 2
n_var = 8
ceiling_pressures = []
points = [[1.0, 1.0]]
[execution]
chunk_size = 120
"""


def _tables(out: Path, run: str, table: str) -> pd.DataFrame:
    """A run's stored table as its readers see it (the chunks joined with the run's samples,
    which hold the sampled parameters and the choices' codes once per sample)."""
    from sfuq.results import load_run

    return load_run(out, run, table)


@pytest.fixture(scope="module")
def tiny_runs(tmp_path_factory):
    from sfuq.runner import run_study

    base = tmp_path_factory.mktemp("modelform")
    path = base / "tiny.toml"
    path.write_text(TINY.format(priors=DEFAULT_PRIORS))
    study = load_study(path)
    outs = {}
    for jobs in (1, 2):
        outs[jobs] = base / f"jobs{jobs}"
        run_study(study, outs[jobs], n_jobs=jobs, quiet=True)
    return study, outs


def test_every_run_stores_the_choice_per_row_and_names_it_in_its_record(tiny_runs):
    study, outs = tiny_runs
    out = outs[1]
    manifest = json.loads((out / "manifest.json").read_text())
    for run, table in (("ceiling", "ceilings"), ("sobol", "ceilings"), ("map", "points"),
                       ("sensitivity_map", "points"), ("frontier", "ceilings"),
                       ("shapley", "points")):
        rec = manifest["runs"][run]["model"]["ascent"]
        d = len(manifest["runs"][run].get("names") or study.priors.sampled)
        assert rec == {"choices": ["budget", "integrated"], "weights": [0.5, 0.5],
                       "column": "model_ascent", "index": d, "ceiling_step": 0.05}, run
        samples = pd.read_parquet(out / "runs" / run / "samples.parquet")
        assert samples["model_ascent"].dtype == np.int8
        t = _tables(out, run, table)
        assert t["model_ascent"].dtype == np.int8
        by_sample = t.groupby("sample")["model_ascent"].first()
        np.testing.assert_array_equal(by_sample.to_numpy(),
                                      samples.set_index("sample").loc[by_sample.index,
                                                                      "model_ascent"])
    assert manifest["runs"]["shapley"]["design"]["names"][-1] == "model_ascent"
    assert manifest["runs"]["sensitivity_map"]["factors"][-1] == "model_ascent"
    assert manifest["runs"]["sobol"]["factors"][-1] == "model_form"
    assert manifest["runs"]["sobol"]["groups"] == {"model_form": ["model_ascent"]}
    assert manifest["config"]["model"]["ascent"]["weights"] == [0.5, 0.5]


def test_the_stored_ceilings_are_those_of_each_rows_model(tiny_runs):
    from sfuq.forms import reference_ceiling
    from sfuq.model import Params

    study, outs = tiny_runs
    t = _tables(outs[1], "ceiling", "ceilings")
    names = study.priors.sampled
    for code in (0, 1):
        row = t[t["model_ascent"] == code].iloc[0]
        p = Params(**study.priors.fixed, **{n: float(row[n]) for n in names})
        form = {"ascent": ("budget", "integrated")[code], "staging": "reliability",
                "dv_split": "equal"}
        assert row["ceiling"] == reference_ceiling(1.0, p, form)


def test_the_results_do_not_depend_on_the_workers(tiny_runs):
    _, outs = tiny_runs
    m1, m2 = (json.loads((outs[j] / "manifest.json").read_text()) for j in (1, 2))
    for run in m1["runs"]:
        r1, r2 = m1["runs"][run], m2["runs"][run]
        assert r1["samples_file"]["sha256"] == r2["samples_file"]["sha256"]
        files1 = {k: {t: f["sha256"] for t, f in c["files"].items()}
                  for k, c in r1["chunks"].items()}
        files2 = {k: {t: f["sha256"] for t, f in c["files"].items()}
                  for k, c in r2["chunks"].items()}
        assert files1 == files2, run


# ---------------------------------------------------------------------------------------------
# The report's split of the ceiling spread by choice


def _ceilings(n=40, seed=2):
    rng = np.random.default_rng(seed)
    code = rng.integers(0, 2, n).astype(np.int8)
    c = np.where(code == 1, 7.0, 9.0) + rng.random(n)
    return pd.DataFrame({"sample": np.arange(n), "surface_pressure": 1.0, "ceiling": c,
                         "ceiling_binding": np.ones(n, dtype=np.int8), "model_ascent": code})


def test_the_spread_reduction_keeps_each_ceilings_choice():
    from sfuq.analyses.registry import get

    t = _ceilings()
    info = {"samples": len(t), "pressures": [1.0], "model": _record(8)}
    cols = {k: t[k].to_numpy() for k in t}
    spread = get("spread")
    state = spread.merge(iter([spread.reduce({"ceilings": {k: v[:25] for k, v in cols.items()}},
                                             info),
                               spread.reduce({"ceilings": {k: v[25:] for k, v in cols.items()}},
                                             info)]), info)
    table = spread.table_of(state)
    np.testing.assert_array_equal(table["model_ascent"], t["model_ascent"])
    np.testing.assert_array_equal(table["ceiling"], t["ceiling"])
    plain = spread.reduce({"ceilings": {k: v for k, v in cols.items() if k != "model_ascent"}},
                          {"samples": len(t), "pressures": [1.0]})
    assert not any(k.startswith("model.") for k in plain)


def test_the_spread_by_model_has_a_row_per_choice_equal_to_its_rows_spread():
    from sfuq.analyses.spread import ceiling_spread, spread_by_model

    t = _ceilings().drop(columns="sample")
    info = {"model": _record(8)}
    s = spread_by_model(t, info, n_boot=50, conf_level=0.9, rng=1)
    assert list(s["model_value"]) == ["budget", "integrated"]
    for code in (0, 1):
        part = t[t["model_ascent"] == code].drop(columns="model_ascent").reset_index(drop=True)
        ref = ceiling_spread(part, n_boot=50, conf_level=0.9, rng=1)
        row = s[s["model_code"] == code].iloc[0]
        assert row["n"] == len(part)
        for col in ("mean_uncensored", "std_uncensored", "q05", "q50", "q95"):
            assert row[col] == ref[col].iloc[0], col


def test_the_ceiling_ecdf_draws_one_curve_per_choice_beside_the_pooled_one():
    from sfuq.analyses.spread import ecdf_splits, plot_ceiling_ecdf

    one = _ceilings(60, seed=5)
    one.loc[one.index[:6], "ceiling"] = np.inf  # censored: the curves end below 1
    t = pd.concat([one, one.assign(surface_pressure=10.0, ceiling=one["ceiling"] + 1)],
                  ignore_index=True)
    splits = ecdf_splits(t, {"model": _record(8)})
    assert splits == [("ascent = budget", "model_ascent", 0),
                      ("ascent = integrated", "model_ascent", 1)]
    assert ecdf_splits(t.drop(columns="model_ascent"), {"model": _record(8)}) == []
    assert ecdf_splits(t, {}) == []
    plain = plot_ceiling_ecdf(t).axes[0].get_lines()
    lines = plot_ceiling_ecdf(t, splits=splits).axes[0].get_lines()
    steps = [ln for ln in lines if ln.get_drawstyle() == "steps-post"]
    assert len([ln for ln in plain if ln.get_drawstyle() == "steps-post"]) == 2
    assert len(steps) == 2 * 3  # per pressure: all samples, then each choice
    for k, (_, g) in enumerate(t.groupby("surface_pressure")):
        pooled, *parts = steps[3 * k: 3 * k + 3]
        np.testing.assert_array_equal(pooled.get_xydata(), plain[k].get_xydata())
        assert pooled.get_linewidth() > parts[0].get_linewidth()
        for code, ln in enumerate(parts):
            sub = g[g["model_ascent"] == code]["ceiling"].to_numpy()
            x, y = ln.get_xdata(), ln.get_ydata()
            np.testing.assert_array_equal(x[1:], np.sort(sub[np.isfinite(sub)]))
            assert y[-1] == pytest.approx(np.isfinite(sub).mean(), abs=1e-15)
            assert ln.get_color() == pooled.get_color()
        assert parts[0].get_linestyle() != parts[1].get_linestyle()


def test_the_map_counts_each_cell_per_choice_and_sums_them_across_chunks():
    from sfuq.analyses.maps import ALPHA, map_by_model
    from sfuq.analyses.registry import get

    rng = np.random.default_rng(3)
    n, masses = 30, np.array([1.0, 5.0])
    code = rng.integers(0, 2, n).astype(np.int8)
    sf = rng.random((n, 2)) < np.where(code[:, None] == 1, 0.3, 0.8)
    cols = {"sample": np.repeat(np.arange(n), 2), "planet_mass": np.tile(masses, n),
            "surface_pressure": np.ones(2 * n), "model_ascent": np.repeat(code, 2),
            "spacefaring": sf.ravel(), "feasible": sf.ravel(),
            "launch_mass": np.full(2 * n, 1e5), "engines": np.ones(2 * n, dtype=np.int64)}
    info = {"samples": n, "planet_mass": list(masses), "surface_pressure": [1.0],
            "model": _record(8)}
    maps = get("map")
    half = {k: v[:20] for k, v in cols.items()}, {k: v[20:] for k, v in cols.items()}
    state = maps.merge(iter([maps.reduce({"points": h}, info) for h in half]), info)
    table = map_by_model(state, info)
    for c in (0, 1):
        for j, m in enumerate(masses):
            row = table[(table["model_code"] == c) & (table["planet_mass"] == m)].iloc[0]
            assert row["n"] == np.sum(code == c)
            assert row["p_spacefaring"] == np.mean(sf[code == c, j])
    combined = maps.combine(iter([maps.reduce({"points": h}, info) for h in half]), info)
    assert np.array_equal(combined["model.model_ascent.n"], state["model.model_ascent.n"])
    # the per-choice pieces written back give the same table, medians included
    pd.testing.assert_frame_equal(map_by_model(maps.merge(iter([combined]), info), info), table)
    for c in (0, 1):
        row = table[table["model_code"] == c].iloc[0]
        assert row["n_feasible"] == np.sum(sf[code == c, 0])
        assert row["n_feasible"] > 0 and row["median_engines"] == 1.0
        assert abs(row["median_launch_mass_t"] - 100.0) <= ALPHA * 100.0
    plain = maps.reduce({"points": {k: v for k, v in cols.items() if k != "model_ascent"}},
                        {k: v for k, v in info.items() if k != "model"})
    assert not any(k.startswith("model.") for k in plain)


# ---------------------------------------------------------------------------------------------
# Shapley with several uncertain choices: one player, the model form


def test_two_uncertain_choices_are_one_shapley_player(tmp_path):
    from sfuq.analyses.common import sobol_outputs
    from sfuq.analyses.shapley import output_specs
    from sfuq.report import build_report
    from sfuq.results import load_run
    from sfuq.runner import run_study
    from sfuq.runs.shapley import design_layout
    from sfuq.stats.shapley import shapley_effects

    path = tmp_path / "s.toml"
    path.write_text(f"""priors = "{DEFAULT_PRIORS}"
seed = 3
[model]
staging = {{choices = ["reliability", "idealized"], weights = [0.5, 0.5]}}
dv_split = {{choices = ["equal", "optimal"], weights = [0.7, 0.3]}}
[shapley]
permutations = 3
n_var = 16
ceiling_pressures = [1.0]
points = []
""")
    study = load_study(path)
    out = tmp_path / "out"
    run_study(study, out, n_jobs=1, quiet=True)
    info = json.loads((out / "manifest.json").read_text())["runs"]["shapley"]
    design = info["design"]
    d = study.priors.dimension
    assert design["names"] == [*study.priors.sampled, "model_form"]
    assert design["dimension"] == d + 1
    assert design["columns"][-2:] == ["model_staging", "model_dv_split"]
    assert design["players"][-1] == [d, d + 1]
    assert design["rows"] == 16 + 3 * d * 3  # n_var + orderings (players - 1) n_inner
    # then one design per value of each choice, the other choice a player of its own
    split = info["design_by_model"]
    assert [(r["choice"], r["model_value"]) for r in split] == [
        ("staging", "reliability"), ("staging", "idealized"), ("dv_split", "equal"),
        ("dv_split", "optimal")]
    assert [r["design"]["names"][-1] for r in split] == ["model_dv_split"] * 2 + [
        "model_staging"] * 2
    assert info["rows"] == 5 * design["rows"]
    # in every block the two choices are resampled together or both kept
    layout = design_layout(design)
    t = _tables(out, "shapley", "ceilings").sort_values("sample")
    t = t[t["sample"] < design["rows"]]
    x = t[["model_staging", "model_dv_split"]].to_numpy()[16:]
    for mask, blk in zip(layout["subsets"], x.reshape(layout["n_blocks"], 3, 2), strict=True):
        if not mask >> d & 1:
            assert np.ptp(blk, axis=0).max() == 0
    res = build_report(out, tmp_path / "r", figures=False, n_jobs=1, n_boot=20)
    assert not res["failures"]
    eff = pd.read_csv(tmp_path / "r" / "tables" / "shapley_effects.csv")
    assert list(eff["parameter"]) == list(design["names"])
    y = sobol_outputs(None, load_run(out, "shapley", "ceilings"),
                      outputs=output_specs(info))["ceiling_1bar"].to_numpy()
    ref = shapley_effects(y[: design["rows"]], layout, n_boot=2, rng=0, nonfinite="clip:100")
    np.testing.assert_allclose(eff["Sh"], ref.table["Sh"], rtol=1e-12, atol=1e-14)
    # each value's effects from its own rows, the held choice's column at its code
    split_eff = pd.read_csv(tmp_path / "r" / "tables" / "shapley_by_model.csv")
    t_all = _tables(out, "shapley", "ceilings").sort_values("sample")
    assert len(t_all) == info["rows"]
    for rec in split:
        rows = slice(rec["offset"], rec["offset"] + rec["design"]["rows"])
        assert t_all.iloc[rows][rec["column"]].eq(rec["model_code"]).all()
        got = split_eff[(split_eff["choice"] == rec["choice"])
                        & (split_eff["model_value"] == rec["model_value"])]
        assert list(got["parameter"]) == rec["design"]["names"]
        ref = shapley_effects(y[rows], design_layout(rec["design"]), n_boot=2, rng=0,
                              nonfinite="clip:100")
        np.testing.assert_allclose(got["Sh"], ref.table["Sh"], rtol=1e-12, atol=1e-14)
    assert "are one player, `model_form`" in res["markdown"].read_text()


# ---------------------------------------------------------------------------------------------
# A planets run with uncertain choices

PLANETS = """priors = "{priors}"
seed = 11
[model]
ascent = {{choices = ["budget", "integrated"], weights = [0.5, 0.5]}}
staging = {{choices = ["reliability", "idealized"], weights = [0.3, 0.7]}}
[planets]
catalog = "{catalog}"
samples = 64
sampler = "{sampler}"
sobol = {{samples = 4, output = "engine_demand", log10 = true, cap = 1.0e6}}
[execution]
chunk_size = 400
"""


@pytest.fixture(scope="module", params=["mc", "sobol"])
def planets_run(request, tmp_path_factory):
    from sfuq.runner import run_study

    base = tmp_path_factory.mktemp("planets")
    path = base / "p.toml"
    path.write_text(PLANETS.format(priors=DEFAULT_PRIORS, catalog=ROOT / "planets" / "known.csv",
                                   sampler=request.param))
    study = load_study(path)
    run_study(study, base / "out", n_jobs=1, quiet=True)
    return study, base / "out"


def test_a_planets_run_solves_each_row_under_its_own_form(planets_run):
    from sfuq.ascent import solve_integrated
    from sfuq.model import Params, solve

    study, out = planets_run
    info = json.loads((out / "manifest.json").read_text())["runs"]["planets"]
    d = study.priors.dimension
    assert info["model"]["ascent"]["index"] == d + 5
    assert info["model"]["staging"]["index"] == d + 6
    samples = pd.read_parquet(out / "runs" / "planets" / "samples.parquet")
    assert list(samples.columns[-2:]) == ["model_ascent", "model_staging"]
    t = _tables(out, "planets", "planets").sort_values("sample").reset_index(drop=True)
    assert t["model_ascent"].dtype == np.int8
    np.testing.assert_array_equal(t["model_ascent"], samples["model_ascent"])
    main = t[t["design"] == 0]
    # both choices drawn about as often as their weights say, within 5 binomial sds
    for col, w in (("model_ascent", 0.5), ("model_staging", 0.7)):
        k, n = int((main[col] == 1).sum()), len(main)
        assert abs(k - n * w) < 5 * math.sqrt(n * w * (1 - w)), col
    # a few rows of every form against the direct calls with the row's planet radius
    rng = np.random.default_rng(0)
    for (a, st), g in main.groupby(["model_ascent", "model_staging"]):
        rows = g.iloc[rng.choice(len(g), min(3, len(g)), replace=False)]
        params = Params(**study.priors.fixed, **{p: rows[p].to_numpy()
                                                 for p in study.priors.sampled})
        radius = np.where(rows["radius_measured"], rows["planet_radius"], np.nan)
        staging = ["reliability", "idealized"][st]
        args = (rows["planet_mass"].to_numpy(), rows["surface_pressure"].to_numpy(), params)
        ref = (solve(*args, staging=staging, planet_radius=radius) if a == 0 else
               solve_integrated(*args, staging=staging, planet_radius=radius))
        np.testing.assert_array_equal(rows["delta_v"].to_numpy(),
                                      np.ma.getdata(np.asarray(ref.delta_v, dtype=float)))
        np.testing.assert_array_equal(rows["feasible"].to_numpy(),
                                      np.asarray(ref.binding_code) == 0)


def test_planets_by_model_splits_each_planets_probability_by_choice(planets_run, tmp_path):
    from sfuq.report import build_report
    from sfuq.stats.intervals import probability_interval

    study, out = planets_run
    res = build_report(out, tmp_path / "r", figures=False, n_jobs=1, n_boot=20)
    assert not res["failures"]
    info = json.loads((out / "manifest.json").read_text())["runs"]["planets"]
    by = pd.read_csv(tmp_path / "r" / "tables" / "planets_by_model.csv")
    pooled = pd.read_csv(tmp_path / "r" / "tables" / "planets.csv")
    names = list(pooled["pl_name"])
    assert len(by) == len(names) * 4  # two choices of two values each
    t = _tables(out, "planets", "planets")
    main = t[t["design"] == 0].sort_values("sample")
    reps = int(info.get("replicates") or 1)
    assert (reps == 1) == (info["sampler"] == "mc")  # both error rules are checked
    for (pl, key), g in by.groupby(["pl_name", "choice"], sort=False):
        # the draws of a planet split between the values of each choice
        row = pooled[pooled["pl_name"] == pl].iloc[0]
        assert g["n"].sum() == row["n"]
        sub = main[main["pl_name"] == pl]
        for r in g.itertuples():
            part = sub[sub[f"model_{key}"] == r.model_code]
            assert r.n == len(part)
            sf = part["spacefaring"] & part["rocky"]
            if reps > 1:
                m = study.runs["planets"].samples // reps
                rep = (part["sample"].to_numpy() - sub["sample"].min()) // m
                hits = np.bincount(rep[sf.to_numpy()], minlength=reps)
                n = np.bincount(rep, minlength=reps)
            else:
                hits, n = np.array([sf.sum()]), np.array([len(part)])
            ref = probability_interval(hits, n, 0.95, iid=bool(info.get("iid", True)))
            assert r.p_spacefaring == pytest.approx(ref["p"], abs=1e-15)
            assert r.p_spacefaring_low == pytest.approx(max(0.0, ref["low"]), abs=1e-12)
            assert r.p_spacefaring_high == pytest.approx(min(1.0, ref["high"]), abs=1e-12)
            assert r.p_spacefaring_low <= r.p_spacefaring <= r.p_spacefaring_high
    # the pooled probability is the choices' counts together
    g = by[by["choice"] == "ascent"]
    hits = (g["p_spacefaring"] * g["n"]).groupby(g["pl_name"], sort=False).sum()
    np.testing.assert_allclose(hits.to_numpy() / pooled.set_index("pl_name").loc[
        hits.index, "n"].to_numpy(), pooled.set_index("pl_name").loc[hits.index,
                                                                     "p_spacefaring"],
        atol=1e-12)
