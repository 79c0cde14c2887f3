"""The ``[model_form]`` run (every draw under every model form, paired) and its analysis: the
reader's errors, the paired rows, the evaluation against direct calls of each form's model,
the model-form share of the variance against its closed form, the section end to end, and the
same bytes for one and two workers."""

from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.ascent import ceiling_integrated, solve_integrated
from sfuq.envelope import CEILING_TOL, MASS_SEARCH_RANGE, ceiling
from sfuq.errors import InputFileError, SfuqError
from sfuq.forms import INTEGRATED_STEP
from sfuq.model import solve
from sfuq.params import Params
from sfuq.report import build_report
from sfuq.results import load_manifest, load_run
from sfuq.runner import run_study
from sfuq.runs import run_kind
from sfuq.stats.modelform import form_moments, form_variance_share
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]


def write(tmp: Path, body: str, model: str = "", execution: str = "") -> Path:
    path = tmp / "study.toml"
    path.write_text(f'name = "mf"\npriors = "{ROOT / "priors" / "default.toml"}"\nseed = 11\n'
                    + textwrap.dedent(model) + "\n[model_form]\n" + textwrap.dedent(body)
                    + "\n[execution]\nchunk_size = 64\n" + textwrap.dedent(execution))
    return path


def error(tmp: Path, body: str, model: str = "") -> str:
    with pytest.raises(InputFileError) as exc:
        load_study(write(tmp, body, model))
    return str(exc.value)


# --- reading the table -------------------------------------------------------------------------


@pytest.mark.parametrize(("body", "key", "words"), [
    ('samples = 4\nforms = [{ascent = "budget"}, {ascent = "flown"}]', "model_form.forms[1].ascent",
     "budget, integrated"),
    ('samples = 4\nforms = [{ascent = "budget"}, {ascent = "budget", thrust = 1}]',
     "model_form.forms[1].thrust", "unknown key"),
    ('samples = 4\nforms = [{ascent = "budget"}]', "model_form.forms", "two or more"),
    ('samples = 4\nforms = [{ascent = "budget"}, {ascent = "budget"}]', "model_form.forms",
     "listed twice"),
    ('samples = 4\nforms = [{ascent = "budget"}, {}]', "model_form.forms[1].ascent",
     "empty form"),
    ('samples = 4\nweights = [0.5, 0.4]', "model_form.weights", "sum to 1"),
    ('samples = 4\nweights = [1.0]', "model_form.weights", "2 numbers"),
    ("samples = 4\nweights = [1.5, -0.5]", "model_form.weights", "in (0, 1]"),
    ('samples = 4\nweights = [1e308, 1e308]', "model_form.weights", "in (0, 1]"),
    ('samples = 4\nsampler = "saltelli"', "model_form.sampler", "mc, lhs, sobol"),
    ('samples = 0', "model_form.samples", ">= 1"),
    ('samples = 4\npressures = [-1.0]', "model_form.pressures", ">= 0"),
    ('samples = 4\nplanet_mass = [1.0, 2.0]', "model_form.surface_pressure", "both"),
    ('samples = 4\ncolour = 1', "model_form.colour", "unknown key"),
])
def test_a_bad_table_is_refused_naming_the_file_and_the_key(tmp_path, body, key, words):
    msg = error(tmp_path, body)
    assert "study.toml" in msg and key in msg and words in msg, msg


def test_a_form_leaving_out_an_uncertain_choice_is_refused_when_planned(tmp_path):
    study = load_study(write(tmp_path, 'samples = 4\nforms = [{ascent = "budget"}, '
                             '{ascent = "integrated"}]',
                             '[model]\nstaging = {choices = ["reliability", "idealized"], '
                             'weights = [0.5, 0.5]}\n'))
    kind = run_kind("model_form")
    with pytest.raises(InputFileError, match=r"model_form.forms\[0\].*leaves out staging"):
        kind.plan(study, study.runs["model_form"], kind.generator(study.seed))


def test_forms_take_the_study_model_and_its_weights(tmp_path):
    study = load_study(write(
        tmp_path, 'samples = 4\nforms = [{ascent = "budget"}, {ascent = "integrated"}]',
        '[model]\nascent = {choices = ["budget", "integrated"], weights = [0.25, 0.75]}\n'
        'staging = "idealized"\n'))
    kind = run_kind("model_form")
    plan = kind.plan(study, study.runs["model_form"], kind.generator(study.seed))
    assert [f["staging"] for f in plan.info["forms"]] == ["idealized", "idealized"]
    assert plan.info["form_weights"] == [0.25, 0.75]
    assert plan.info["weights_source"] == "the study's [model] weights"


def test_the_plan_pairs_every_draw_with_every_form(tmp_path):
    study = load_study(write(tmp_path, 'samples = 8\nforms = [{ascent = "budget"}, '
                             '{staging = "idealized"}, {ascent = "integrated"}]'))
    kind = run_kind("model_form")
    plan = kind.plan(study, study.runs["model_form"], kind.generator(study.seed))
    d = study.priors.dimension
    assert plan.values.shape == (24, d + 2)
    assert plan.columns == [*study.priors.sampled, "model_ascent", "model_staging"]
    x = plan.values.reshape(8, 3, -1)
    assert (x[:, :, :d] == x[:, :1, :d]).all()  # the same parameters under every form
    assert len(np.unique(x[:, 0, :d], axis=0)) == 8  # and another per draw
    rec = plan.info["model"]
    for f, form in enumerate(plan.info["forms"]):
        for key, col in (("ascent", d), ("staging", d + 1)):
            assert {rec[key]["choices"][int(v)] for v in x[:, f, col]} == {form[key]}
    assert plan.info["forms"][1] == {"ascent": "budget", "staging": "idealized",
                                     "dv_split": "equal"}
    assert "index" not in rec["dv_split"]


# --- evaluation ---------------------------------------------------------------------------------


SMALL = """\
samples = 4
sampler = "mc"
pressures = [1.0, 10.0]
planet_mass = [0.5, 6.0]
surface_pressure = [1.0]
"""


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("mf")
    path = write(base, SMALL)
    one = base / "one"
    run_study(load_study(path), one, n_jobs=1, quiet=True)
    return path, one


def _row_params(row: pd.Series, names) -> Params:
    return Params(**{n: float(row[n]) for n in names})


def test_paired_ceilings_equal_direct_calls_of_each_forms_model(small_run):
    path, out = small_run
    study = load_study(path)
    names = study.priors.sampled
    c = load_run(out, "model_form", "ceilings")
    assert len(c) == 4 * 2 * 2
    assert (c["sample"] % 2 == c["model_ascent"]).all()
    for _, r in c.iterrows():
        p = _row_params(r, names)
        if r["model_ascent"] == 0:
            want = float(ceiling(float(r["surface_pressure"]), p,
                                 mass_range=MASS_SEARCH_RANGE, tol=CEILING_TOL).mass)
        else:
            want = ceiling_integrated(float(r["surface_pressure"]), p, "reliability",
                                      mass_range=MASS_SEARCH_RANGE, step=INTEGRATED_STEP,
                                      tol=CEILING_TOL)
        assert r["ceiling"] == want or (math.isinf(want) and math.isinf(r["ceiling"]))
    # the two forms of a draw share its parameters
    for _, g in c.groupby(c["sample"] // 2):
        assert (g[list(names)].nunique() == 1).all()


def test_paired_points_equal_direct_calls(small_run):
    path, out = small_run
    names = load_study(path).priors.sampled
    pts = load_run(out, "model_form", "points")
    for _, r in pts.iterrows():
        p = _row_params(r, names)
        m, pr = float(r["planet_mass"]), float(r["surface_pressure"])
        s = (solve(m, pr, p) if r["model_ascent"] == 0 else solve_integrated(m, pr, p))
        assert float(r["launch_mass"]) == float(np.asarray(s.launch_mass)) or not bool(
            r["feasible"])
        assert bool(r["feasible"]) == bool(np.asarray(s.feasible))


def test_the_run_is_the_same_for_one_and_two_workers(small_run, tmp_path):
    path, one = small_run
    two = tmp_path / "two"
    run_study(load_study(path), two, n_jobs=2, quiet=True)
    files = sorted(p.name for p in (one / "runs" / "model_form").iterdir())
    assert len([f for f in files if f.endswith(".ceilings.parquet")]) >= 2
    for name in files:
        assert (one / "runs" / "model_form" / name).read_bytes() == (
            two / "runs" / "model_form" / name).read_bytes(), name


# --- the variance share -------------------------------------------------------------------------


@pytest.mark.parametrize(("a", "w"), [(2.0, 0.5), (-3.0, 0.2), (0.5, 0.9)])
def test_the_share_of_a_bernoulli_shift_is_its_closed_form_exactly(a, w):
    """Y = a D + X, D ~ Bernoulli(w): share = a^2 w (1 - w) / (a^2 w (1 - w) + Var X), exact
    for the plug-in estimator with Var X the population variance of the draws."""
    x = np.random.default_rng(3).gamma(2.0, 1.5, size=301)
    y = np.column_stack([x, a + x])  # form 0: D = 0 (weight 1 - w); form 1: D = 1 (weight w)
    c = a * a * w * (1 - w)
    m = form_moments(y, [1 - w, w])
    assert m["between"] == pytest.approx(c, rel=1e-12)
    assert m["variance"] == pytest.approx(c + x.var(), rel=1e-12)
    assert m["share"] == pytest.approx(c / (c + x.var()), rel=1e-12)


def test_the_share_converges_to_the_closed_form_within_its_sampling_error():
    """X ~ N(0, s^2): the estimate differs from a^2 w(1-w) / (a^2 w(1-w) + s^2) by the error of
    the sample variance of X (delta method: SE = c s^2 sqrt(2 / n) / (c + s^2)^2); the
    bootstrap interval covers the truth."""
    a, w, s, n = 1.5, 0.3, 1.2, 4000
    x = np.random.default_rng(12).normal(0.0, s, size=n)
    c = a * a * w * (1 - w)
    truth = c / (c + s * s)
    r = form_variance_share(np.column_stack([x, a + x]), [1 - w, w], n_boot=400, rng=5)
    se = c * s * s * math.sqrt(2.0 / n) / (c + s * s) ** 2
    assert abs(r["share"] - truth) < 4 * se
    assert r["low"] < truth < r["high"]
    assert r["high"] - r["low"] < 8 * se


def test_the_share_refuses_what_it_cannot_estimate():
    with pytest.raises(SfuqError, match="finite"):
        form_moments([[1.0, np.inf], [2.0, 3.0]], [0.5, 0.5])
    with pytest.raises(SfuqError, match="weights"):
        form_moments([[1.0, 2.0], [2.0, 3.0]], [1.0])
    assert math.isnan(form_moments([[1.0, 1.0], [1.0, 1.0]], [0.5, 0.5])["share"])


# --- the section --------------------------------------------------------------------------------


def test_the_section_states_the_claims_with_their_numbers(small_run, tmp_path):
    path, out = small_run
    res = build_report(out, tmp_path / "r", figures=False, n_jobs=1, n_boot=40)
    assert not res.get("failures")
    tables = tmp_path / "r" / "tables"
    paper = pd.read_csv(tables / "model_form_paper_values.csv")
    nominal = Params()
    for _, r in paper.iterrows():
        p = float(r["surface_pressure [bar]"])
        want = (float(ceiling(p, nominal).mass) if r["form"].startswith("budget/")
                else ceiling_integrated(p, nominal, step=INTEGRATED_STEP))
        assert r["ceiling at the paper's values [Earth masses]"] == pytest.approx(want,
                                                                                  rel=1e-12)
    c = load_run(out, "model_form", "ceilings")
    one = c[c["surface_pressure"] == 1.0]
    y = np.column_stack([one.loc[one["model_ascent"] == f, "ceiling"].to_numpy()
                         for f in (0, 1)])
    shift = pd.read_csv(tables / "model_form_shift.csv")
    row = shift[shift["surface_pressure [bar]"] == 1.0].iloc[0]
    d = y[:, 1] - y[:, 0]
    assert row["shift median [Earth masses]"] == pytest.approx(np.median(d), rel=1e-12)
    assert row["largest shift [Earth masses]"] == d[np.argmax(np.abs(d))]
    share = pd.read_csv(tables / "model_form_variance_share.csv")
    s1 = share[share["surface_pressure [bar]"] == 1.0].iloc[0]
    assert s1["share [-]"] == pytest.approx(form_moments(y, [0.5, 0.5])["share"], rel=1e-12)
    assert s1["low [-]"] <= s1["share [-]"] <= s1["high [-]"]
    grid = pd.read_csv(tables / "model_form_map.csv")
    pts = load_run(out, "model_form", "points")
    for f, label in enumerate(("budget", "integrated")):
        col = f"P {label}/reliability/equal [-]"
        want = pts[pts["model_ascent"] == f].groupby("planet_mass")["spacefaring"].mean()
        assert grid[col].to_numpy() == pytest.approx(want.to_numpy())
    assert grid["P averaged over forms [-]"].to_numpy() == pytest.approx(0.5 * (
        grid["P budget/reliability/equal [-]"] + grid["P integrated/reliability/equal [-]"]
    ).to_numpy(), rel=1e-12)
    text = (tmp_path / "r" / "report.md").read_text()
    assert "refinements to the ascent trajectory" in text
    assert "the priors' spread" in text
    assert "model form explains" in text
    assert text.count("refinements to the ascent trajectory") == 1  # the section's lead
    summary = text.split("## Summary", 1)[1].split("\n## ", 1)[0]
    finding = [line for line in summary.splitlines() if "Model form explains" in line]
    assert len(finding) == 1  # a main finding: both forms' ceilings and the share
    p1 = paper[paper["surface_pressure [bar]"] == 1.0]
    for c in p1["ceiling at the paper's values [Earth masses]"]:
        assert f"{c:#.4g} Earth masses under the" in finding[0]
    assert f"interval {s1['low [-]']:.4g} to {s1['high [-]']:.4g}" in finding[0]
    assert load_manifest(out)["runs"]["model_form"]["forms"][1]["ascent"] == "integrated"


def test_the_share_is_read_from_the_sobol_model_form_group(tmp_path):
    """A study whose Sobol' run has the model_form group (an uncertain staging rule): the
    section lists that group's S1 of the 1-bar ceiling, as the Sobol' table gives it, beside
    the paired estimate."""
    path = write(tmp_path, 'samples = 32\npressures = [1.0]\n'
                 'forms = [{staging = "reliability"}, {staging = "idealized"}]\n',
                 '[model]\nstaging = {choices = ["reliability", "idealized"], '
                 'weights = [0.5, 0.5]}\n\n[sobol]\nsamples = 16\nsecond_order = false\n'
                 'groups = {}\n[[sobol.outputs]]\nquantity = "ceiling"\n'
                 'surface_pressure = 1.0\n')
    out = tmp_path / "out"
    run_study(load_study(path), out, n_jobs=1, quiet=True)
    res = build_report(out, tmp_path / "r", figures=False, n_jobs=1, n_boot=40)
    assert not res.get("failures")
    tables = tmp_path / "r" / "tables"
    sobol = pd.read_csv(tables / "sobol_indices.csv")
    want = sobol[sobol["parameter"] == "model_form"].iloc[0]
    share = pd.read_csv(tables / "model_form_variance_share.csv")
    got = share[share["source"].str.startswith("Sobol")]
    assert len(got) == 1 and got.iloc[0]["output"] == want["output"]
    assert got.iloc[0]["share [-]"] == want["S1"]
    assert got.iloc[0]["low [-]"] == pytest.approx(want["S1"] - want["S1_conf"], rel=1e-12)
    assert "Sobol' run's model_form group" in (tmp_path / "r" / "report.md").read_text()


def test_the_run_record_keys_are_documented(small_run):
    """The keys only a [model_form] run records are on the results page (whose own test runs
    the smoke study, which has no such run)."""
    import test_docs

    rec = load_manifest(small_run[1])["runs"]["model_form"]
    assert set(test_docs.MODEL_FORM_RECORD_KEYS) <= set(rec)
    assert set(rec) - {"model"} <= set(test_docs.reference.RUN_RECORD_KEYS)


def test_the_optimal_split_form_equals_its_own_ceiling(tmp_path):
    """A form with the optimal split of delta-v: its ceilings are sfuq.dvsplit's."""
    dvsplit = pytest.importorskip("sfuq.dvsplit")
    path = write(tmp_path, 'samples = 4\nsampler = "mc"\npressures = [1.0]\n'
                 'forms = [{dv_split = "equal"}, {dv_split = "optimal"}]\n')
    out = tmp_path / "out"
    run_study(load_study(path), out, n_jobs=1, quiet=True)
    names = load_study(path).priors.sampled
    c = load_run(out, "model_form", "ceilings")
    assert (c["sample"] % 2 == c["model_dv_split"]).all()
    for _, r in c.iterrows():
        fn = dvsplit.ceiling_optimal if r["model_dv_split"] == 1 else ceiling
        want = float(fn(1.0, _row_params(r, names), staging="reliability",
                        mass_range=MASS_SEARCH_RANGE, tol=CEILING_TOL).mass)
        assert r["ceiling"] == want or (math.isinf(want) and math.isinf(r["ceiling"]))
