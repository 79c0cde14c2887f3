"""Report tables and figures split by an uncertain model choice (beyond the spread, the
boundaries and the map): the ceiling ECDF's legend and line styles, the ceiling-shift table
under each choice, the transition per choice and the frontiers per choice, each against the
pooled computation applied to that choice alone."""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.colors import to_rgba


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
