"""The [shapley] study run: a small study end to end (design in the stored samples, reduction
against the stored points, merges in another order, the report's effects against the estimator on
the stored points, realized rank correlations), S1/Sh/ST side by side under independent priors,
reproducibility for any number of workers, the orderings' seed record, and the file errors."""

from __future__ import annotations

import json
import math
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from sfuq.analyses import for_run
from sfuq.analyses.base import unprefixed
from sfuq.analyses.common import sobol_outputs
from sfuq.analyses.shapley import output_specs
from sfuq.cli import main as cli_main
from sfuq.errors import InputFileError, SfuqError
from sfuq.report import build_report
from sfuq.results import iter_reductions, load_run, load_samples
from sfuq.runner import run_study
from sfuq.runs.shapley import design_layout
from sfuq.stats.shapley import shapley_effects, shapley_rows
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
name = "shap"
priors = "priors/correlated.toml"
seed = 11

[shapley]
permutations = 12
n_var = 96
ceiling_pressures = [1.0]
points = [[1.0, 1.0], [0.5, 10.0]]

[execution]
chunk_size = 1500
"""


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    base = tmp_path_factory.mktemp("shapley")
    (base / "priors").mkdir()
    for name in ("correlated.toml", "default.toml"):
        shutil.copy(ROOT / "priors" / name, base / "priors" / name)
    return base


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def run(folder):
    """A [shapley] run under priors/correlated.toml, several chunks."""
    study = load_study(write(folder, STUDY, "shap.toml"))
    out = folder / "out"
    run_study(study, out, quiet=True)
    return study, out


def _info(out):
    return json.loads((out / "manifest.json").read_text())["runs"]["shapley"]


def _parts(out):
    a = for_run("shapley")[0]
    return a, [unprefixed(a.name, r) for r in iter_reductions(out, "shapley")]


def _exact_outputs(out, info):
    return sobol_outputs(load_run(out, "shapley", "points"), load_run(out, "shapley", "ceilings"),
                         outputs=output_specs(info))


# --- the run ---------------------------------------------------------------------------------


def test_run_records_the_design_and_stores_its_rows(run):
    study, out = run
    info = _info(out)
    d = study.priors.dimension
    assert info["reductions"] == {"shapley": 1}
    assert info["n_chunks"] > 2
    assert info["rows"] == shapley_rows(d, 12, 1, 3, 96) == 96 + 12 * (d - 1) * 3
    rec = info["design"]
    assert "permutations" not in rec and "subsets" not in rec  # drawn again from their seed
    assert rec["names"] == list(study.priors.sampled)
    np.testing.assert_array_equal(rec["correlation"], study.priors.correlation_matrix)
    assert info["correlated"] and info["correlation"]["pairs"][0][:2] == ["isp_lower",
                                                                          "pump_pressure_rise"]
    # every block of the stored design resamples exactly the subset J that the rebuilt layout
    # says: inside each outer draw the parameters outside J repeat, those in J all differ
    layout = design_layout(rec)
    x = load_samples(out, "shapley").drop(columns="sample").to_numpy()
    assert x.shape == (info["rows"], d)
    blocks = x[96:].reshape(layout["n_blocks"], layout["n_outer"], layout["n_inner"], d)
    index = np.arange(d)
    for b, mask in enumerate(layout["subsets"]):
        free = (mask >> index) & 1 == 1
        inner = blocks[b, 0]
        assert np.all(inner[:, ~free] == inner[0, ~free])
        assert np.all(np.ptp(inner[:, free], axis=0) > 0)
    for p, perm in enumerate(layout["permutations"]):  # the subsets grow along the ordering
        masks = layout["subsets"][p * (d - 1):(p + 1) * (d - 1)]
        assert masks == list(np.cumsum([1 << int(i) for i in perm[:-1]]))


def test_the_orderings_record_is_checked(run):
    _, out = run
    rec = json.loads(json.dumps(_info(out)["design"]))
    rec["orderings"]["spawn_key"][-1] += 1  # another seed: other orderings
    with pytest.raises(SfuqError, match="SHA-256 mismatch"):
        design_layout(rec)
    with pytest.raises(SfuqError, match="records no design"):
        design_layout(None)


def test_reduction_is_the_outputs_of_the_stored_points_in_any_merge_order(run):
    study, out = run
    info = _info(out)
    a, parts = _parts(out)
    state = a.merge(iter(parts), info)
    exact = _exact_outputs(out, info)
    assert list(exact.columns) == ["ceiling_1bar", "log10_launch_mass_1ME_1bar",
                                   "log10_launch_mass_0.5ME_10bar", "drag_fraction_0.5ME_10bar"]
    pd.testing.assert_frame_equal(state.outputs, exact, check_names=False)
    samples = load_samples(out, "shapley")
    want = samples[samples["sample"] < 96].set_index("sample")[list(study.priors.sampled)]
    pd.testing.assert_frame_equal(state.draws, want, check_names=False)
    rev = a.merge(iter(parts[::-1]), info)
    pd.testing.assert_frame_equal(rev.outputs, state.outputs)
    pd.testing.assert_frame_equal(rev.draws, state.draws)
    with pytest.raises(SfuqError, match="distinct rows of a design"):
        a.merge(iter(parts[1:]), info)


def test_report_effects_are_the_estimator_on_the_stored_points(run, tmp_path):
    study, out = run
    info = _info(out)
    res = build_report(out, tmp_path / "r", figures=True, n_jobs=1, n_boot=60)
    assert not res["failures"]
    tables = tmp_path / "r" / "tables"
    eff = pd.read_csv(tables / "shapley_effects.csv")
    layout = design_layout(info["design"])
    exact = _exact_outputs(out, info)
    for name in exact.columns:
        rule = "clip:100" if name.startswith("ceiling") else "error"
        ref = shapley_effects(exact[name].to_numpy(), layout, n_boot=2, rng=0, nonfinite=rule)
        got = eff[eff["output"] == name]
        assert list(got["parameter"]) == list(study.priors.sampled)
        np.testing.assert_allclose(got["Sh"], ref.table["Sh"], rtol=1e-12, atol=1e-14)
        assert np.all((got["Sh_low"] <= got["Sh"]) & (got["Sh"] <= got["Sh_high"]))
    sums = pd.read_csv(tables / "shapley_sums.csv")
    assert np.all(np.abs(sums["sum_minus_1"]) < 1e-12)
    # the realized rank correlations are those of the Var(Y) draws
    ranks = pd.read_csv(tables / "shapley_rank_correlations.csv")
    d = study.priors.dimension
    assert len(ranks) == d * (d - 1) // 2 and ranks["listed"].sum() == 3
    samples = load_samples(out, "shapley")
    x = samples[samples["sample"] < 96]
    for r in ranks.itertuples():
        rho = stats.spearmanr(x[r.parameter_1], x[r.parameter_2]).statistic
        assert r.realized == pytest.approx(rho, abs=1e-12)
    req = {tuple(sorted(p[:2])): p[2] for p in info["correlation"]["pairs"]}
    for r in ranks.itertuples():
        assert r.requested == req.get(tuple(sorted((r.parameter_1, r.parameter_2))), 0.0)
        assert r.low < r.requested < r.high
    matrix = pd.read_csv(tables / "shapley_correlation_matrix.csv").set_index("parameter")
    np.testing.assert_allclose(matrix.to_numpy(), study.priors.correlation_matrix, atol=1e-15)
    conv = pd.read_csv(tables / "shapley_convergence.csv")
    assert sorted(set(conv["units"])) == [2, 4, 8, 12]
    full = conv[conv["units"] == 12]
    for name in exact.columns:  # the last step is the whole design
        np.testing.assert_allclose(full[full["output"] == name]["Sh"],
                                   eff[eff["output"] == name]["Sh"], rtol=1e-12, atol=1e-14)
    assert not (tables / "shapley_vs_sobol.csv").exists()  # correlated: no Sobol' indices
    figures = {p.name for p in (tmp_path / "r" / "figures").glob("*.png")}
    assert {"shapley_effects.png", "shapley_correlation.png",
            "shapley_convergence_ceiling_1bar.png"} <= figures
    assert "Shapley effects of the ceiling at 1 bar under the correlated priors" in (
        res["markdown"].read_text())


def test_report_from_points_equals_report_from_reductions(run, tmp_path, without_reductions):
    _, out = run
    a = build_report(out, tmp_path / "a", figures=False, n_jobs=1, n_boot=40)
    legacy = without_reductions(out, tmp_path / "legacy")
    b = build_report(legacy, tmp_path / "b", figures=False, n_jobs=2, n_boot=40)
    assert not a["failures"] and not b["failures"]
    for f in sorted((tmp_path / "a" / "tables").glob("shapley_*.csv")):
        pd.testing.assert_frame_equal(pd.read_csv(f), pd.read_csv(tmp_path / "b" / "tables" /
                                                                  f.name), obj=f.name)


def test_same_results_for_any_number_of_workers(run, folder):
    study, out = run
    other = folder / "out2"
    run_study(study, other, n_jobs=2, quiet=True)
    one, two = _info(out), _info(other)
    assert one["samples_file"]["sha256"] == two["samples_file"]["sha256"]
    for k, c in one["chunks"].items():
        for t, f in c["files"].items():
            assert f["sha256"] == two["chunks"][k]["files"][t]["sha256"], (k, t)


def test_independent_priors_show_s1_sh_and_st_side_by_side(folder, tmp_path):
    text = STUDY.replace("correlated.toml", "default.toml").replace(
        "[execution]", "[sobol]\nsamples = 64\nceiling_pressures = [1.0]\n"
        "points = [[1.0, 1.0], [0.5, 10.0]]\n\n[execution]")
    study = load_study(write(folder, text, "indep.toml"))
    out = tmp_path / "indep"
    run_study(study, out, quiet=True)
    res = build_report(out, figures=True, n_jobs=1, n_boot=40, num_resamples=20)
    assert not res["failures"]
    tables = out / "tables"
    side = pd.read_csv(tables / "shapley_vs_sobol.csv")
    sobol = pd.read_csv(tables / "sobol_indices.csv")
    eff = pd.read_csv(tables / "shapley_effects.csv")
    assert len(side) == len(eff)
    # log10 launch mass at 0.5 Earth masses, 10 bar is no output of the Sobol' study
    matched = side.dropna(subset=["S1"])
    assert set(matched["output"]) == set(sobol["output"]) == set(side["output"]) - {
        "log10_launch_mass_0.5ME_10bar"}
    both = matched.merge(sobol, on=["output", "parameter"], suffixes=("", "_sobol"))
    assert len(both) == len(sobol)
    np.testing.assert_array_equal(both["S1"], both["S1_sobol"])
    np.testing.assert_array_equal(both["ST"], both["ST_sobol"])
    np.testing.assert_array_equal(side["Sh"], eff["Sh"])
    assert (out / "figures" / "shapley_vs_sobol.png").is_file()
    assert not list(tables.glob("*by_model*"))  # no uncertain model choice
    ranks = pd.read_csv(tables / "shapley_rank_correlations.csv")
    assert (ranks["requested"] == 0).all() and not ranks["listed"].any()
    # without the sobol run the comparison is not shown
    alone = tmp_path / "alone"
    run_study(load_study(write(folder, STUDY.replace("correlated.toml", "default.toml"),
                               "alone.toml")), alone, quiet=True)
    res = build_report(alone, figures=False, n_jobs=1, n_boot=40)
    assert not res["failures"] and not (alone / "tables" / "shapley_vs_sobol.csv").exists()


def test_exact_variant_end_to_end(folder, tmp_path):
    text = STUDY.replace("permutations = 12", 'permutations = "exact"\nn_outer = 2').replace(
        "points = [[1.0, 1.0], [0.5, 10.0]]", "points = []")
    study = load_study(write(folder, text, "exact.toml"))
    assert study.shapley.rows(8) == 96 + 254 * 2 * 3
    out = tmp_path / "exact"
    run_study(study, out, quiet=True)
    info = _info(out)
    assert info["design"]["variant"] == "exact" and info["design"]["orderings"] is None
    res = build_report(out, figures=False, n_jobs=1, n_boot=40)
    assert not res["failures"]
    eff = pd.read_csv(out / "tables" / "shapley_effects.csv")
    y = sobol_outputs(None, load_run(out, "shapley", "ceilings"), outputs=output_specs(info))
    ref = shapley_effects(y["ceiling_1bar"].to_numpy(), design_layout(info["design"]), n_boot=2,
                          rng=0, nonfinite="clip:100")
    np.testing.assert_allclose(eff["Sh"], ref.table["Sh"], rtol=1e-12, atol=1e-14)
    assert set(pd.read_csv(out / "tables" / "shapley_convergence.csv")["unit"]) == {"outer"}


def test_with_samples_sets_n_var_and_the_orderings(folder):
    s = load_study(write(folder, STUDY, "ws.toml")).with_samples(20)
    assert (s.shapley.n_var, s.shapley.permutations) == (20, 20)
    exact = load_study(write(folder, STUDY.replace("permutations = 12",
                                                   'permutations = "exact"'), "wse.toml"))
    assert exact.with_samples(20).shapley.permutations == "exact"


# --- file errors -----------------------------------------------------------------------------


def check(folder, text, key, fragment):
    path = write(folder, text, "bad.toml")
    with pytest.raises(InputFileError) as info:
        load_study(path)
    assert info.value.key == key, str(info.value)
    assert fragment in str(info.value)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize(("old", "new", "key", "fragment"), [
    ("permutations = 12", "permutations = 0", "shapley.permutations", "integer >= 1"),
    ("permutations = 12", 'permutations = "all"', "shapley.permutations", '"exact"'),
    ("permutations = 12", "permutations = 2.5", "shapley.permutations", "integer >= 1"),
    ("permutations = 12", "permutations = true", "shapley.permutations", "integer >= 1"),
    ("permutations = 12\n", "", "shapley.permutations", "missing"),
    ("n_var = 96", "n_var = 1", "shapley.n_var", ">= 2"),
    ("n_var = 96", "n_var = 96\nn_inner = 1", "shapley.n_inner", ">= 2"),
    ("n_var = 96", "n_var = 96\nn_outer = 0", "shapley.n_outer", ">= 1"),
    ("n_var = 96", "n_var = 96\nsamples = 5", "shapley.samples", "unknown key"),
    ("[[1.0, 1.0], [0.5, 10.0]]", "[[1.0]]", "shapley.points", "[planet mass, pressure]"),
    ("[[1.0, 1.0], [0.5, 10.0]]", "[[-1.0, 1.0]]", "shapley.points", "non-positive"),
    ("ceiling_pressures = [1.0]", "ceiling_pressures = [-1.0]", "shapley.ceiling_pressures",
     "negative"),
    ("ceiling_pressures = [1.0]\npoints = [[1.0, 1.0], [0.5, 10.0]]",
     "ceiling_pressures = []", "shapley.points", "nothing to evaluate"),
    ("permutations = 12", "permutations = 100000000000", "shapley.permutations", "limit"),
])
def test_file_errors(folder, old, new, key, fragment):
    assert old in STUDY
    check(folder, STUDY.replace(old, new), key, fragment)


def test_exact_needs_few_parameters(folder):
    """Thirteen sampled parameters: one more than the exact variant allows."""
    from sfuq.params import PARAMETERS

    lines = []
    specs = [s for s in PARAMETERS.values() if not s.integer][:13]
    assert len(specs) == 13
    for spec in specs:
        name = spec.name
        low, high = 0.99 * spec.nominal, 1.01 * spec.nominal
        lines.append(f'[{name}]\ndist = "uniform"\nlow = {low!r}\nhigh = {high!r}\n'
                     f'unit = "{spec.unit}"\nsource = "test"\n')
    (folder / "priors" / "all.toml").write_text("\n".join(lines))
    text = STUDY.replace("correlated.toml", "all.toml").replace("permutations = 12",
                                                                'permutations = "exact"')
    check(folder, text, "shapley.permutations", "d <= 12")


def test_needs_sampled_parameters(folder):
    shutil.copy(ROOT / "priors" / "paper.toml", folder / "priors" / "paper.toml")
    check(folder, STUDY.replace("correlated.toml", "paper.toml"), "shapley",
          "nothing to analyze")


def test_cli_refuses_a_bad_shapley_table_in_one_line(folder, capsys):
    path = write(folder, STUDY.replace("n_var = 96", "n_var = 0"), "cli.toml")
    assert cli_main(["run", str(path), "--out", str(folder / "never"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "shapley.n_var" in err[0] and str(path) in err[0]
    assert not (folder / "never").exists()


# --- the shipped study -------------------------------------------------------------------------


def test_shipped_correlated_study():
    s = load_study(ROOT / "studies" / "correlated.toml")
    default = load_study(ROOT / "studies" / "default.toml")
    assert set(s.runs) == {"ceiling", "shapley"}
    assert s.priors_path == (ROOT / "priors" / "correlated.toml").resolve()
    assert s.priors.correlated and s.priors.sampled == default.priors.sampled
    assert s.ceiling == default.ceiling and s.seed == default.seed
    # the outputs of the flagship's Sobol' study, under the same names
    info = {"ceiling_pressures": list(s.shapley.ceiling_pressures),
            "points": [list(p) for p in s.shapley.points]}
    sobol = {"ceiling_pressures": list(default.sobol.ceiling_pressures),
             "points": [list(p) for p in default.sobol.points]}
    names = {o.name for o in output_specs(info)}
    assert {o.name for o in output_specs(sobol)} == names
    from sfuq.outputs import SOBOL_OUTPUTS

    assert {o.name for o in SOBOL_OUTPUTS} <= names
    assert s.shapley.permutations != "exact" and s.shapley.rows(8) <= 2 * 10**5


# --- per model choice: a design per value, against closed forms -----------------------------

SPLIT_PRIORS = """\
[structural_fraction]
dist = "uniform"
low = 0.06
high = 0.14
unit = "-"
source = "test"

[isp_upper]
dist = "uniform"
low = 420.0
high = 465.0
unit = "s"
source = "test"

[isp_lower]
dist = "uniform"
low = 300.0
high = 360.0
unit = "s"
source = "test"
"""

SPLIT_STUDY = """\
name = "split"
priors = "split-priors.toml"
seed = 5

[model]
ascent = {choices = ["budget", "integrated"], weights = [0.3, 0.7]}

[shapley]
permutations = 1500
n_var = 20000
ceiling_pressures = [1.0]
"""

# per value of the ascent, Y is linear in the parameters scaled to [0, 1]: independent
# uniform inputs, so Sh_i = b_i^2 / sum_j b_j^2 (each U_i has variance 1/12)
SPLIT_BETA = {0: np.array([1.0, 2.0, 0.5]), 1: np.array([3.0, 0.0, -1.0])}
SPLIT_RANGE = (np.array([0.06, 420.0, 300.0]), np.array([0.14, 465.0, 360.0]))


def _split_model(x: np.ndarray) -> np.ndarray:
    u = (x[:, :3] - SPLIT_RANGE[0]) / (SPLIT_RANGE[1] - SPLIT_RANGE[0])
    code = x[:, 3].astype(int)
    return np.where(code == 0, u @ SPLIT_BETA[0], u @ SPLIT_BETA[1] + 10.0)


@pytest.fixture(scope="module")
def split_plan(folder):
    from sfuq.runs.base import run_kind

    (folder / "split-priors.toml").write_text(SPLIT_PRIORS)
    study = load_study(write(folder, SPLIT_STUDY, "split.toml"))
    kind = run_kind("shapley")
    config = study.runs["shapley"]
    return study, kind, config, kind.plan(study, config, kind.generator(study.seed))


def test_the_per_choice_designs_leave_the_runs_own_design_as_it_was(split_plan):
    from sfuq.runs.common import factor_priors
    from sfuq.runs.shapley import draw_design

    study, kind, config, plan = split_plan
    # the run's own design, drawn as a study without the split draws it
    alone, record = draw_design(factor_priors(study).copula(), config,
                                kind.generator(study.seed))
    rows = record["rows"]
    assert plan.info["design"] == record
    assert np.array_equal(plan.values[:rows], alone)  # bit for bit
    split = plan.info["design_by_model"]
    assert [(r["choice"], r["model_code"], r["model_value"]) for r in split] == [
        ("ascent", 0, "budget"), ("ascent", 1, "integrated")]
    assert [r["offset"] for r in split] == [rows, rows + split[0]["design"]["rows"]]
    assert plan.values.shape[0] == rows + sum(r["design"]["rows"] for r in split)
    for r in split:  # the held choice at its code; the parameters the only players
        block = plan.values[r["offset"]: r["offset"] + r["design"]["rows"]]
        assert np.all(block[:, 3] == r["model_code"])
        assert r["design"]["names"] == list(study.priors.sampled)
        assert r["design"]["n_perm"] == 1500 and r["design"]["n_var"] == 20000
    # each value's design has a seed of its own
    a, b = (plan.values[r["offset"]: r["offset"] + 100, :3] for r in split)
    assert not np.array_equal(a, b)
    assert split[0]["design"]["orderings"]["sha256"] != split[1]["design"]["orderings"][
        "sha256"]


def test_the_per_choice_effects_match_each_values_closed_form(split_plan):
    from types import SimpleNamespace

    from sfuq.analyses.shapley import Shapley, shapley_by_model

    study, _, _, plan = split_plan
    y = _split_model(plan.values)
    info = plan.info
    n_var = info["design"]["n_var"]
    part = {"names": np.array(["y"]), "skipped_names": np.array([], dtype=str),
            "skipped_why": np.array([], dtype=str), "sample": np.arange(y.size),
            "values": y[:, None], "draw_sample": np.arange(n_var),
            "draws": plan.values[:n_var]}
    state = Shapley().merge(iter([part]), info)
    assert np.array_equal(state.outputs["y"].to_numpy(), y[: info["design"]["rows"]])
    ctx = SimpleNamespace(rng=np.random.default_rng(3),
                          parallel=lambda f, tasks: [f(t) for t in tasks])
    table, problems = shapley_by_model(state, ctx, {}, 0.95, 300)
    assert not problems
    for code, beta in SPLIT_BETA.items():
        t = table[table["model_code"] == code]
        assert list(t["parameter"]) == list(study.priors.sampled)
        truth = beta**2 / np.sum(beta**2)
        se = t["Sh_se"].to_numpy()
        assert np.all(se < 0.03), se  # the test is not vacuous
        err = np.abs(t["Sh"].to_numpy() - truth)
        assert np.all(err < 4.0 * se), (t, truth)
        # Var(Y) under the value: sum b_i^2 / 12, within its sampling error
        var = float(t["variance"].iloc[0])
        assert abs(var - np.sum(beta**2) / 12) < 4.0 * var * math.sqrt(2 / (n_var - 1))


SPLIT_RESUME = """\
name = "split-resume"
priors = "priors/default.toml"
seed = 9

[model]
staging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}

[shapley]
permutations = 2
n_var = 16
ceiling_pressures = [1.0]
points = [[1.0, 1.0]]

[execution]
chunk_size = 40
"""


def test_a_run_with_per_choice_designs_resumes_and_merges_them_apart(folder):
    from sfuq.results import verify_study

    study = load_study(write(folder, SPLIT_RESUME, "split-resume.toml"))
    out = folder / "split-resume"
    first = run_study(study, out, quiet=True)
    info = first["runs"]["shapley"]
    split = info["design_by_model"]
    rows = info["design"]["rows"]
    assert info["rows"] == rows + sum(r["design"]["rows"] for r in split)
    a, parts = _parts(out)
    state = a.merge(iter(parts), info)
    exact = _exact_outputs(out, info)
    pd.testing.assert_frame_equal(state.outputs, exact.iloc[:rows], check_names=False)
    for rec, got in state.by_model:
        want = exact.iloc[rec["offset"]: rec["offset"] + rec["design"]["rows"]]
        np.testing.assert_array_equal(got.to_numpy(), want.to_numpy())
    # the last two chunks (rows of the per-choice designs) computed again on resume: the same
    # files
    last = sorted((out / "runs" / "shapley").glob("chunk-*.ceilings.parquet"))[-2:]
    for p in last:
        p.unlink()
    again = run_study(study, out, resume=True, quiet=True)
    assert again["sessions"][-1]["computed"] == 2
    assert {k: c["files"] for k, c in again["runs"]["shapley"]["chunks"].items()} == {
        k: c["files"] for k, c in first["runs"]["shapley"]["chunks"].items()}
    verify_study(out)


def test_the_size_check_counts_the_per_choice_designs(folder, monkeypatch):
    import sfuq.study as study_module
    from sfuq.study import check_size

    study = load_study(write(folder, SPLIT_RESUME, "split-size.toml"))
    d = study.priors.dimension
    # the run's design (the choice a player) and one per value (the parameters the players)
    rows = shapley_rows(d + 1, 2, 1, 3, 16) + 2 * shapley_rows(d, 2, 1, 3, 16)
    monkeypatch.setattr(study_module, "MAX_SAMPLE_BYTES", (rows - 1) * (d + 1) * 8)
    with pytest.raises(InputFileError, match=rf"sample matrix of {rows} x {d + 1} values"):
        check_size(study)
    monkeypatch.setattr(study_module, "MAX_SAMPLE_BYTES", rows * (d + 1) * 8)
    check_size(study)


SPLIT_DIAG = SPLIT_RESUME.replace('name = "split-resume"', 'name = "split-diag"').replace(
    "[execution]", "[sobol]\nsamples = 32\nceiling_pressures = [1.0]\n"
    "points = [[1.0, 1.0]]\ngroups = {}\n\n[execution]").replace("chunk_size = 40",
                                                                 "chunk_size = 400")


def _read(path):
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


def test_the_diagnostics_per_choice_are_the_pooled_ones_on_each_design(folder, tmp_path):
    from sfuq.analyses.shapley import (
        Shapley,
        rules_of,
        shapley_by_model_rngs,
        shapley_outputs,
        shapley_vs_sobol,
    )
    from sfuq.report import study_seed

    study = load_study(write(folder, SPLIT_DIAG, "split-diag.toml"))
    out = tmp_path / "split-diag"
    manifest = run_study(study, out, quiet=True)
    res = build_report(out, tmp_path / "r", figures=True, n_jobs=1, n_boot=30,
                       num_resamples=20)
    assert not res["failures"]
    tables = tmp_path / "r" / "tables"
    info = manifest["runs"]["shapley"]
    a, parts = _parts(out)
    state = a.merge(iter(parts), info)
    # the section's generator, past the pooled effects' children
    gen = np.random.default_rng(study_seed(manifest)).spawn(Shapley.seed_index + 1)[
        Shapley.seed_index]
    gen.spawn(state.outputs.shape[1])
    gens = shapley_by_model_rngs(gen, len(state.by_model), state.outputs.shape[1])
    rules = rules_of({}, manifest, output_specs(info))
    conv = _read(tables / "shapley_convergence_by_model.csv")
    sums = _read(tables / "shapley_sums_by_model.csv")
    nonf = _read(tables / "shapley_nonfinite_by_model.csv")
    assert len(state.by_model) == 2
    for (rec, outs), g in zip(state.by_model, gens, strict=True):
        want_rules, _, want_sums, want_convs = shapley_outputs(
            outs, design_layout(rec["design"]), rules, 0.95, 30, g,
            lambda f, tasks: [f(t) for t in tasks])
        key = (conv["choice"] == rec["choice"]) & (conv["model_value"] == rec["model_value"])
        got = conv[key].drop(columns=["choice", "model_code", "model_value"])
        want = pd.concat([c for _, c in want_convs], ignore_index=True)
        assert len(want) and set(want["output"]) == set(outs.columns)
        pd.testing.assert_frame_equal(got.reset_index(drop=True), want, check_exact=True,
                                      check_dtype=False)
        key = (sums["choice"] == rec["choice"]) & (sums["model_value"] == rec["model_value"])
        got = sums[key].drop(columns=["choice", "model_code", "model_value"])
        pd.testing.assert_frame_equal(got.reset_index(drop=True), pd.DataFrame(want_sums),
                                      check_exact=True, check_dtype=False)
        key = (nonf["choice"] == rec["choice"]) & (nonf["model_value"] == rec["model_value"])
        got = nonf[key].drop(columns=["choice", "model_code", "model_value"])
        pd.testing.assert_frame_equal(got.reset_index(drop=True), pd.DataFrame(want_rules),
                                      check_exact=True, check_dtype=False)
        for col in outs.columns:
            assert (tmp_path / "r" / "figures" / f"shapley_convergence_by_model_{col}_"
                    f"{rec['choice']}_{rec['model_value']}.png").is_file()
    # per choice, the last step is the whole design: the effects of shapley_by_model
    eff = _read(tables / "shapley_by_model.csv")
    last = conv[conv["units"] == conv["units"].max()]
    np.testing.assert_array_equal(last["Sh"].to_numpy(), eff["Sh"].to_numpy())
    # S1, Sh and S_T per choice value: the pooled comparison on each value's rows
    side = _read(tables / "shapley_vs_sobol_by_model.csv")
    by_sobol = _read(tables / "sobol_indices_by_model.csv")
    assert len(side) == len(eff) and side["S1"].notna().all()
    for (choice, value), want_eff in eff.groupby(["choice", "model_value"]):
        sob = by_sobol[(by_sobol["choice"] == choice) & (by_sobol["model_value"] == value)]
        want = shapley_vs_sobol(want_eff.reset_index(drop=True), sob)
        got = side[(side["choice"] == choice) & (side["model_value"] == value)]
        pd.testing.assert_frame_equal(
            got.drop(columns=["choice", "model_code", "model_value"]).reset_index(drop=True),
            want, check_exact=True, check_dtype=False)
        assert (tmp_path / "r" / "figures" /
                f"shapley_vs_sobol_by_model_{choice}_{value}.png").is_file()


def test_no_diagnostics_per_choice_without_an_uncertain_choice(run, tmp_path):
    _, out = run
    res = build_report(out, tmp_path / "r", figures=True, n_jobs=1, n_boot=20)
    assert not res["failures"]
    tables = {p.name for p in (tmp_path / "r" / "tables").glob("shapley_*.csv")}
    assert {"shapley_convergence.csv", "shapley_sums.csv"} <= tables
    assert not {t for t in tables if "by_model" in t}
    figures = {p.name for p in (tmp_path / "r").glob("figures/shapley_*.png")}
    assert "shapley_convergence_ceiling_1bar.png" in figures
    assert not {f for f in figures if "by_model" in f}


@pytest.mark.parametrize("splits", [
    "xy", {"a": 1}, 5, ["xy"],
    [{"offset": "abc", "design": {"rows": 2}}],
    [{"offset": 4, "design": {"n_var": 2}}],
    [{"offset": 4}],
    [{"offset": 3, "design": {"rows": 2}}],
])
def test_the_merge_refuses_per_choice_designs_that_are_not_records(splits):
    from sfuq.analyses.shapley import Shapley
    from sfuq.errors import SfuqError

    info = {"design": {"rows": 4, "n_var": 2, "names": ["isp_upper"]},
            "design_by_model": splits}
    with pytest.raises(SfuqError, match="design_by_model"):
        Shapley().merge([], info)
