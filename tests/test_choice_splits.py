"""Report tables and figures split by an uncertain model choice (beyond the spread, the
boundaries and the map): the ceiling ECDF's legend and line styles, the ceiling-shift table
under each choice, the transition per choice and the frontiers per choice, each against the
pooled computation applied to that choice alone."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.colors import to_rgba

ROOT = Path(__file__).resolve().parents[1]


def _ceilings(n=60, seed=5):
    rng = np.random.default_rng(seed)
    code = rng.integers(0, 2, n).astype(np.int8)
    c = np.where(code == 1, 7.0, 9.0) + 4.0 * rng.random(n)
    one = pd.DataFrame({"surface_pressure": 1.0, "ceiling": c,
                        "ceiling_binding": np.ones(n, dtype=np.int8), "model_ascent": code})
    return pd.concat([one, one.assign(surface_pressure=10.0, ceiling=c + 1)], ignore_index=True)


RECORD = {"ascent": {"choices": ["budget", "integrated"], "weights": [0.5, 0.5],
                     "column": "model_ascent", "index": 8},
          "staging": {"choices": ["reliability"], "weights": [1.0]}}


def test_the_ecdf_tells_the_choices_curves_from_the_published_ceilings():
    from sfuq.analyses.spread import REFERENCE_MASSES, ecdf_splits, plot_ceiling_ecdf

    t = _ceilings()
    splits = ecdf_splits(t, {"model": RECORD})
    fig = plot_ceiling_ecdf(t, splits=splits)
    ax = fig.axes[0]
    lines = ax.get_lines()
    steps = [ln for ln in lines if ln.get_drawstyle() == "steps-post"]
    thin = [ln for ln in steps if ln.get_linewidth() < 2]
    refs = [ln for ln in lines if ln.get_label() in REFERENCE_MASSES.values()]
    assert len(refs) == len(REFERENCE_MASSES) and len(thin) == 4
    # a published ceiling never shares its colour with a curve, nor its style with a choice's
    curve_colours = {to_rgba(ln.get_color()) for ln in steps}
    for r in refs:
        assert to_rgba(r.get_color()) not in curve_colours
        assert r.get_linestyle() not in {ln.get_linestyle() for ln in thin}
    assert len({to_rgba(r.get_color()) for r in refs}) == len(refs)
    # three legends: pressures (thick), model choices (thin), published ceilings
    legends = [a for a in ax.get_children() if type(a).__name__ == "Legend"]
    titles = [lg.get_title().get_text() for lg in legends]
    assert any(x.startswith("surface pressure") for x in titles)
    assert any(x.startswith("model choice") for x in titles)
    assert any(x.startswith("published ceilings") for x in titles)
    texts = {x.get_text() for lg in legends for x in lg.get_texts()}
    assert {"ascent = budget", "ascent = integrated", *REFERENCE_MASSES.values()} <= texts
    choice_legend = next(lg for lg in legends if lg.get_title().get_text().startswith("model"))
    styles = [h.get_linestyle() for h in choice_legend.legend_handles]
    assert styles == [ln.get_linestyle() for ln in thin[:2]]
    # without choices the figure is as before: the references in grey, one legend
    plain = plot_ceiling_ecdf(t.drop(columns="model_ascent")).axes[0]
    assert [a for a in plain.get_children() if type(a).__name__ == "Legend"][0].get_title(
        ).get_text() == "surface pressure"


# --- the ceiling shift under each choice ----------------------------------------------------

STAGING = {"staging": {"choices": ["reliability", "idealized"], "weights": [0.5, 0.5],
                       "column": "model_staging", "index": 8}}


def test_the_shift_under_each_choice_is_the_shift_table_of_that_form():
    """With the staging rule uncertain, each block is the pooled table of a study whose
    staging rule is that choice (the budget ascent: the paper's model)."""
    from sfuq.analyses.spread import shift_by_model, shift_table
    from sfuq.priors import load_priors

    priors = load_priors("priors/default.toml")
    manifest = {"staging": "reliability"}
    t = shift_by_model(priors, [1.0, 10.0], manifest, {"model": STAGING})
    assert list(dict.fromkeys(t["model_value"])) == ["reliability", "idealized"]
    for code, value in enumerate(["reliability", "idealized"]):
        ref = shift_table(priors, [1.0, 10.0], {"staging": value})
        part = t[t["model_code"] == code].reset_index(drop=True)
        assert (part["choice"] == "staging").all() and (part["model_value"] == value).all()
        pd.testing.assert_frame_equal(part.drop(columns=["choice", "model_code",
                                                         "model_value"]), ref)
    # the forms differ: idealized staging moves the paper's ceiling
    c = t[(t["step"] == 0) & (t["surface_pressure"] == 1.0)]["ceiling_after_moves"]
    assert c.iloc[0] != c.iloc[1]
    assert shift_by_model(priors, [1.0], manifest, {}).empty


def test_the_shift_under_the_integrated_ascent_is_the_forms_own_ceiling():
    """Every row of the integrated block is the integrated ascent's reference ceiling of its
    parameters (:func:`sfuq.forms.reference_ceiling`), the budget block the pooled table."""
    from sfuq.analyses.spread import prior_medians, shift_by_model, shift_table
    from sfuq.forms import reference_ceiling
    from sfuq.params import PARAMETERS, Params
    from sfuq.priors import load_priors

    priors = load_priors("priors/default.toml")
    t = shift_by_model(priors, [1.0], {}, {"model": RECORD})
    budget = t[t["model_code"] == 0].drop(columns=["choice", "model_code", "model_value"])
    pd.testing.assert_frame_equal(budget.reset_index(drop=True), shift_table(priors, [1.0], {}))
    med = prior_medians(priors)
    integ = t[t["model_code"] == 1].reset_index(drop=True)
    moves = [n for n in integ["parameter"] if n]
    form = {"ascent": "integrated", "staging": "reliability", "dv_split": "equal"}
    for i in (0, 1, len(moves)):  # the paper's values, the first alone, all moved
        if i == 0:
            p = Params()
            want = integ["ceiling_after_moves"].iloc[0]
        else:
            p = Params(**{m: med[m] for m in moves[:i]}) if i == len(moves) else Params(
                **{moves[0]: med[moves[0]]})
            want = (integ["ceiling_after_moves"].iloc[i] if i == len(moves)
                    else integ["ceiling_moved_alone"].iloc[1])
        assert want == reference_ceiling(1.0, p, form), i
    assert integ["ceiling_after_moves"].iloc[0] < budget["ceiling_after_moves"].iloc[0]
    assert all(n in PARAMETERS for n in moves)


# --- the frontiers per choice ---------------------------------------------------------------

FRONTIER_STUDY = """priors = "{priors}"
seed = 11
{model}
[[frontier]]
name = "nom"
x = {{parameter = "isp_lower", values = [300.0, 380.0, 460.0]}}
y = {{parameter = "structural_fraction", values = [0.06, 0.1]}}
pressures = [1.0]
levels = [9.0, 12.0]

[[frontier]]
name = "pri"
x = {{parameter = "isp_lower", values = [300.0, 460.0]}}
y = {{parameter = "structural_fraction", values = [0.06, 0.1]}}
pressures = [1.0, 10.0]
others = "priors"
samples_per_point = 12
sampler = "mc"
"""

STAGING_MODEL = '[model]\nstaging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}'


def test_a_nominal_frontier_solves_every_form_at_every_grid_point():
    from sfuq.priors import load_priors
    from sfuq.runs.frontier import (
        Frontier,
        FrontierAxis,
        FrontierRun,
        design,
        layout,
        nominal_forms,
        with_forms,
    )

    factors = [("model_ascent", (0.5, 0.5)), ("model_staging", (0.3, 0.7))]
    assert nominal_forms(factors) == [(0, 0), (1, 0), (0, 1)]
    assert nominal_forms([("model_ascent", (0.2, 0.3, 0.5))]) == [(0,), (1,), (2,)]
    assert nominal_forms([]) == [()]
    priors = load_priors("priors/default.toml")
    f = Frontier("f", FrontierAxis("isp_lower", (300.0, 400.0)),
                 FrontierAxis("structural_fraction", (0.05, 0.1, 0.15)), (1.0,))
    run = FrontierRun((f,))
    assert with_forms(run, []) is run
    plain, names = design(run, priors, rng=1)
    formed = with_forms(run, factors)
    x, names2 = design(formed, priors, rng=1, factors=factors)
    assert names == names2 and formed.samples == 3 * run.samples == x.shape[0]
    d = len(names)
    # each grid point's three rows: its parameters, under each form in turn
    np.testing.assert_array_equal(x[:, :d], np.repeat(plain, 3, axis=0))
    np.testing.assert_array_equal(x[:, d:], np.tile([[0, 0], [1, 0], [0, 1]], (6, 1)))
    rec = layout(formed, priors, factors)[0]
    assert rec["forms"] == [[0, 0], [1, 0], [0, 1]] and rec["rows"] == 18
    assert "forms" not in layout(run, priors)[0]


def _frontier_report(tmp_path, model):
    from sfuq.report import build_report
    from sfuq.runner import run_study
    from sfuq.study import load_study

    path = tmp_path / "f.toml"
    path.write_text(FRONTIER_STUDY.format(priors=ROOT / "priors" / "default.toml",
                                          model=model))
    run_study(load_study(path), tmp_path / "out", n_jobs=1, quiet=True)
    res = build_report(tmp_path / "out", tmp_path / "r", figures=True, n_jobs=1, n_boot=20)
    assert not res["failures"]
    return tmp_path / "out", tmp_path / "r", res


def test_the_frontiers_per_choice_are_each_choices_own_ceilings(tmp_path):
    """The nominal frontier under each staging rule is that rule's ceiling of the grid point
    (and its pooled table the first rule's); the priors frontier's per-choice median is the
    median over the draws of that choice, from the stored ceilings."""
    from sfuq.envelope import ceiling
    from sfuq.params import Params
    from sfuq.results import load_run
    from sfuq.stats.intervals import censored_quantile

    out, r, res = _frontier_report(tmp_path, STAGING_MODEL)
    by = pd.read_csv(r / "tables" / "frontier_by_model.csv")
    pooled = pd.read_csv(r / "tables" / "frontier.csv")
    assert set(by["model_value"]) == {"reliability", "idealized"}
    nom = by[by["frontier"] == "nom"]
    for row in nom.itertuples():
        p = Params(isp_lower=row.isp_lower, structural_fraction=row.structural_fraction)
        want = float(ceiling(row.surface_pressure, p, staging=row.model_value).mass)
        assert row.ceiling == want and row.n == 1
    first = nom[nom["model_code"] == 0].drop(columns=["choice", "model_code", "model_value"])
    pd.testing.assert_frame_equal(
        first.reset_index(drop=True)[list(pooled.columns)],
        pooled[pooled["frontier"] == "nom"].reset_index(drop=True), check_dtype=False)
    t = load_run(out, "frontier", "ceilings")
    rows = t[t["sample"] >= 12]  # the priors frontier: 4 points x 12 draws after nom's 6 x 2
    assert len(rows) == 4 * 12 * 2
    pri = by[by["frontier"] == "pri"]
    for (code, x, y, p), g in pri.groupby(["model_code", "isp_lower", "structural_fraction",
                                           "surface_pressure"]):
        sub = rows[(rows["model_staging"] == code) & (rows["isp_lower"] == x)
                   & (rows["structural_fraction"] == y) & (rows["surface_pressure"] == p)]
        q = censored_quantile(sub["ceiling"].to_numpy(), (0.05, 0.5, 0.95))
        assert 0 < len(sub) < 12 and g["n"].iloc[0] == len(sub)
        assert g["ceiling"].iloc[0] == q[1] and g["ceiling_q95"].iloc[0] == q[2]
    reqs = pd.read_csv(r / "tables" / "frontier_requirements_by_model.csv")
    assert set(reqs["model_value"]) == {"reliability", "idealized"}
    figs = {p.name for p in (r / "figures").glob("frontier_*.png")}
    assert {"frontier_nom_staging_idealized.png", "frontier_pri_staging_reliability.png"} <= figs
    assert "frontier_by_model" in res["markdown"].read_text()


def test_a_study_with_every_choice_fixed_has_no_frontier_split(tmp_path):
    out, r, _ = _frontier_report(tmp_path, '[model]\nstaging = "idealized"')
    assert not list((r / "tables").glob("*_by_model.csv"))
    t = pd.read_csv(r / "tables" / "frontier.csv")
    assert len(t[t["frontier"] == "nom"]) == 6


def test_the_size_check_counts_a_nominal_frontiers_model_forms(tmp_path, monkeypatch):
    """A nominal frontier with an uncertain choice solves each grid point under every form, so
    its sample matrix is the grid times the forms: the refusal counts them and names ``model``."""
    import sfuq.runs.frontier as frontier
    from sfuq.errors import InputFileError
    from sfuq.runs.common import model_factors
    from sfuq.study import check_size, load_study

    path = tmp_path / "f.toml"
    text = FRONTIER_STUDY.format(priors=ROOT / "priors" / "default.toml", model=STAGING_MODEL)
    path.write_text(text.split('[[frontier]]\nname = "pri"')[0])  # the nominal frontier alone
    study = load_study(path)
    run = frontier.with_forms(study.runs["frontier"], model_factors(study))
    assert run.samples == 12  # 3 x 2 grid points, under 2 forms
    d = study.priors.dimension + 1
    monkeypatch.setattr(frontier, "MAX_SAMPLE_BYTES", 8 * d * 8)  # room for 8 rows, not 12
    with pytest.raises(InputFileError, match=r"3 \(frontier\[0\]\.x\.values\) x 2 "
                       r"\(frontier\[0\]\.y\.values\) x 2 \(model\) = 12 rows"):
        check_size(study)
    monkeypatch.setattr(frontier, "MAX_SAMPLE_BYTES", 12 * d * 8)
    check_size(study)
