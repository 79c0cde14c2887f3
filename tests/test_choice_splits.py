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
