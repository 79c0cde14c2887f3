"""Technology frontiers: the study table, the sample matrix, the ceilings against
sfuq.envelope.ceiling, the priors' quantiles against a direct computation, the requirements on
known cases, order-free merges and the figure."""

from __future__ import annotations

import json
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses import frontier as fa
from sfuq.analyses.base import unprefixed
from sfuq.envelope import ceiling
from sfuq.errors import InputFileError
from sfuq.params import PARAMETERS, Params
from sfuq.report import build_report
from sfuq.results import iter_reductions, load_run
from sfuq.runner import run_study
from sfuq.runs.frontier import design, layout
from sfuq.sampling import sample
from sfuq.study import RUN_NAMES, load_study

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
name = "fr"
priors = "priors/default.toml"
seed = 7

[[frontier]]
name = "nominal"
x = {parameter = "isp_lower", start = 300.0, stop = 400.0, num = 5}
y = {parameter = "structural_fraction", values = [0.06, 0.10, 0.14]}
pressures = [0.1, 1.0]
levels = [10.0, 11.0, 15.0]

[[frontier]]
name = "marginal"
x = {parameter = "isp_lower", start = 300.0, stop = 400.0, num = 3}
y = {parameter = "pump_pressure_rise", start = 50.0, stop = 200.0, num = 3, spacing = "log"}
pressures = [1.0]
others = "priors"
samples_per_point = 16
sampler = "mc"

[execution]
chunk_size = 200
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "priors").mkdir()
    for f in ("default.toml", "correlated.toml"):
        shutil.copy(ROOT / "priors" / f, tmp_path / "priors" / f)
    return tmp_path


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """The study above, run and reported (tables only)."""
    base = tmp_path_factory.mktemp("frontier")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    study = load_study(write(base, STUDY))
    out = base / "out"
    run_study(study, out, quiet=True)
    rep = build_report(out, figures=False, n_jobs=1)
    assert not rep["failures"]
    return study, out


def _table(out: Path, name: str) -> pd.DataFrame:
    return pd.read_csv(out / "tables" / f"{name}.csv")


# --- the study table ----------------------------------------------------------------------


def test_frontier_table_parses_with_defaults(folder):
    s = load_study(write(folder, STUDY))
    assert "frontier" in RUN_NAMES[4:]  # appended: the other runs keep their seeds
    f0, f1 = s.frontier.frontiers
    assert (f0.name, f0.x.parameter, f0.y.parameter) == ("nominal", "isp_lower",
                                                         "structural_fraction")
    np.testing.assert_allclose(f0.x.values, np.linspace(300.0, 400.0, 5))
    assert f0.y.values == (0.06, 0.10, 0.14) and f0.y.spacing == "list"
    assert (f0.others, f0.samples_per_point, f0.levels) == ("nominal", 1, (10.0, 11.0, 15.0))
    np.testing.assert_allclose(f1.y.values, np.geomspace(50.0, 200.0, 3))
    assert (f1.others, f1.samples_per_point, f1.sampler) == ("priors", 16, "mc")
    assert f1.levels == (8.0, 10.0, 11.5, 15.0, 20.0)
    assert s.frontier.samples == 15 + 9 * 16
    assert s.frontier.pressures == (0.1, 1.0)
    # --samples leaves the grids alone
    assert s.with_samples(4).frontier == s.frontier
    one = load_study(write(folder, STUDY.replace("[[frontier]]", "[frontier]", 1).split(
        "[[frontier]]")[0], "one.toml"))
    assert [f.name for f in one.frontier.frontiers] == ["nominal"]


_Y0 = 'y = {parameter = "structural_fraction", values = [0.06, 0.10, 0.14]}'


@pytest.mark.parametrize("old,new,key,words", [
    ('x = {parameter = "isp_lower"', 'x = {parameter = "isp_lowr"', "frontier[0].x.parameter",
     "not a model parameter"),
    (_Y0, 'y = {parameter = "isp_lower", values = [310.0, 320.0]}', "frontier[0].y",
     "both 'isp_lower'"),
    (_Y0, 'y = {parameter = "structural_fraction", values = [0.06, 0.10, 1.4]}',
     "frontier[0].y.values", "(0, 1)"),
    (_Y0, 'y = {parameter = "structural_fraction", values = [0.10, 0.06]}',
     "frontier[0].y.values", "increase strictly"),
    (_Y0, 'y = {parameter = "structural_fraction", values = [0.1], start = 0.1}',
     "frontier[0].y.start", "not both"),
    ("levels = [10.0, 11.0, 15.0]", "levels = [15.0, 11.0, 10.0]", "frontier[0].levels",
     "increase strictly"),
    ("levels = [10.0, 11.0, 15.0]", "levels = [10.0, 11.0, 15.0]\nsamples_per_point = 4",
     "frontier[0].samples_per_point", 'others = "priors"'),
    ("levels = [10.0, 11.0, 15.0]", "levels = [10.0, 11.0, 15.0]\ncolour = 1", "frontier[0].colour",
     "unknown key"),
    ("pressures = [0.1, 1.0]", "pressures = [0.1, -1.0]", "frontier[0].pressures", "negative"),
    ('name = "marginal"', 'name = "nominal"', "frontier[1].name", "names two frontiers"),
    ('others = "priors"', 'others = "prior"', "frontier[1].others", "not one of"),
    ("samples_per_point = 16", "samples_per_point = 0", "frontier[1].samples_per_point",
     ">= 1"),
    ('num = 3, spacing = "log"', 'num = 3, spacing = "logarithmic"', "frontier[1].y.spacing",
     "not one of"),
    ("start = 50.0, stop = 200.0, num = 3", "start = 50.0, stop = 200.0, num = 1",
     "frontier[1].y.num", ">= 2"),
])
def test_bad_frontier_tables_name_the_key(folder, old, new, key, words):
    assert old in STUDY
    with pytest.raises(InputFileError) as err:
        load_study(write(folder, STUDY.replace(old, new, 1)))
    msg = str(err.value)
    assert key in msg and words in msg and "s.toml" in msg and "\n" not in msg


def test_a_priors_frontier_refuses_priors_that_correlate_its_grid(folder):
    text = STUDY.replace("priors/default.toml", "priors/correlated.toml")
    with pytest.raises(InputFileError, match=r"frontier\[1\]\.others.*isp_upper ~ "
                                             r"isp_lower") as err:
        load_study(write(folder, text))
    # isp_lower ~ pump_pressure_rise are both on the grid: no draw depends on them
    assert "pump_pressure_rise" not in str(err.value)
    # a nominal frontier draws nothing; correlations among the drawn parameters are kept
    nominal = text.split("[[frontier]]\nname = \"marginal\"")[0] + "[execution]\nn_jobs = 1\n"
    assert load_study(write(folder, nominal, "n.toml")).frontier is not None


# --- the sample matrix ----------------------------------------------------------------------


def test_design_rows_follow_the_documented_layout(folder):
    s = load_study(write(folder, STUDY))
    values, names = design(s.frontier, s.priors, rng=3)
    assert names == tuple(n for n in PARAMETERS if n in set(s.priors.sampled))
    col = {n: j for j, n in enumerate(names)}
    f0, f1 = s.frontier.frontiers
    # nominal frontier: x outer, y inner, everything else nominal
    for i, xv in enumerate(f0.x.values):
        for j, yv in enumerate(f0.y.values):
            row = values[i * 3 + j]
            assert row[col["isp_lower"]] == xv and row[col["structural_fraction"]] == yv
            for n in names:
                if n not in ("isp_lower", "structural_fraction"):
                    assert row[col[n]] == PARAMETERS[n].nominal
    # priors frontier: the same draws at every grid point, from child 1 of the run's generator
    block = values[15:].reshape(9, 16, len(names))
    child = np.random.default_rng(3).spawn(2)[1]
    draws = sample(s.priors, 16, "mc", rng=child)
    for n in names:
        if n not in ("isp_lower", "pump_pressure_rise"):
            for p in range(9):
                assert np.array_equal(block[p, :, col[n]], draws[:, s.priors.sampled.index(n)])
    np.testing.assert_array_equal(block[:, 0, col["pump_pressure_rise"]],
                                  np.tile(f1.y.values, 3))
    # reproducible, and a frontier added at the end leaves the others' rows alone
    again, _ = design(s.frontier, s.priors, rng=3)
    assert np.array_equal(values, again)
    text = STUDY.replace("[execution]", """[[frontier]]
x = {parameter = "drag_coefficient", values = [0.2, 0.4]}
y = {parameter = "thrust_to_weight", values = [1.3, 1.6]}
pressures = [1.0]
others = "priors"
samples_per_point = 4

[execution]""")
    s3 = load_study(write(folder, text, "three.toml"))
    more, names3 = design(s3.frontier, s3.priors, rng=3)
    assert s3.frontier.frontiers[2].name == "drag_coefficient-thrust_to_weight"
    assert np.array_equal(more[:values.shape[0], [names3.index(n) for n in names]], values)
    lay = layout(s3.frontier, s3.priors)
    assert [r["offset"] for r in lay] == [0, 15, 15 + 144]
    assert lay[1]["held"]["structural_fraction"] is None  # drawn
    assert lay[0]["held"]["pump_pressure_rise"] == 100.0  # nominal
    assert lay[1]["prior_box"]["x"] == {"q05": 303.0, "q95": 357.0, "sampled": True}


# --- the ceilings -----------------------------------------------------------------------------


def test_frontier_ceilings_equal_envelope_ceiling(done):
    study, out = done
    t = _table(out, "frontier")
    f0 = study.frontier.frontiers[0]
    sub = t[t["frontier"] == "nominal"]
    assert len(sub) == 5 * 3 * 2
    for p in f0.pressures:
        xx, yy = np.meshgrid(np.linspace(300.0, 400.0, 5), [0.06, 0.10, 0.14], indexing="ij")
        direct = ceiling(p, Params(isp_lower=xx, structural_fraction=yy))
        got = (sub[sub["surface_pressure"] == p].set_index(["isp_lower", "structural_fraction"])
               .reindex(pd.MultiIndex.from_arrays([xx.ravel(), yy.ravel()])))
        np.testing.assert_array_equal(got["ceiling"].to_numpy(), direct.mass.ravel())
        assert list(got["ceiling_binding"]) == list(direct.binding.ravel())
        # the parameters off the grid are held at the paper's values
        assert (got["pump_pressure_rise"] == 100.0).all() and (got["isp_upper"] == 450.0).all()
        assert got["ceiling_q05"].isna().all() and (got["n"] == 1).all()
    # the nominal point is the paper's 11.58 Earth masses at 1 bar
    nom = sub[(sub["isp_lower"] == 350.0) & (sub["structural_fraction"] == 0.10)
              & (sub["surface_pressure"] == 1.0)]
    assert nom["ceiling"].iloc[0] == pytest.approx(11.58, abs=0.005)


def test_priors_frontier_quantiles_against_a_direct_computation(done):
    study, out = done
    t = _table(out, "frontier")
    sub = t[t["frontier"] == "marginal"]
    f1 = study.frontier.frontiers[1]
    seeds = np.random.SeedSequence(study.seed).spawn(len(RUN_NAMES))
    child = np.random.default_rng(seeds[RUN_NAMES.index("frontier")]).spawn(2)[1]
    draws = sample(study.priors, 16, "mc", rng=child)
    kwargs = {n: draws[:, j] for j, n in enumerate(study.priors.sampled)}
    assert len(sub) == 9
    for x in f1.x.values:
        for y in f1.y.values:
            p = Params(**{**kwargs, "isp_lower": np.full(16, x), "pump_pressure_rise":
                          np.full(16, y)})
            c = ceiling(1.0, p).mass
            assert np.isfinite(c).all()
            q = np.quantile(c, [0.05, 0.5, 0.95])
            row = sub[(sub["isp_lower"] == x) & (np.isclose(sub["pump_pressure_rise"], y,
                                                            rtol=1e-15, atol=0))]
            assert len(row) == 1
            np.testing.assert_allclose(row[["ceiling_q05", "ceiling", "ceiling_q95"]]
                                       .to_numpy()[0], q, rtol=1e-13)
            assert int(row["n"].iloc[0]) == 16
    # parameters drawn from the priors are empty in the table
    assert sub["structural_fraction"].isna().all()
    # and the stored ceilings table has those draws at every grid point
    stored = load_run(out, "frontier", "ceilings")
    m = stored[stored["sample"] >= 15].sort_values(["sample", "surface_pressure"])
    m = m[m["surface_pressure"] == 1.0]
    sf = m["structural_fraction"].to_numpy().reshape(9, 16)
    assert (sf == draws[:, study.priors.sampled.index("structural_fraction")]).all()


def test_frontier_merge_is_order_free(done):
    study, out = done
    a = fa.Frontier()
    info = json.loads((out / "manifest.json").read_text())["runs"]["frontier"]
    parts = [unprefixed(a.name, p) for p in iter_reductions(out, "frontier")]
    assert len(parts) > 10
    s1 = a.merge(iter(parts), info)
    s2 = a.merge(iter(parts[::-1]), info)
    for k in ("ceiling", "binding", "pressures"):
        assert np.array_equal(s1[k], s2[k])
    with pytest.raises(Exception, match="one ceiling per row"):
        a.merge(iter(parts[1:]), info)


# --- requirements -------------------------------------------------------------------------------


def test_requirement_on_known_lines():
    v = np.array([0.0, 1.0, 2.0, 3.0])
    assert fa.requirement(v, [5.0, 7.0, 9.0, 11.0], 8.0, 0.0) == ("at least", 1.5, 1)
    assert fa.requirement(v, [11.0, 9.0, 7.0, 5.0], 8.0, 0.0) == ("at most", 1.5, 1)
    assert fa.requirement(v, [5.0, 7.0, 9.0, 11.0], 4.0, 0.0)[0] == "any value on the grid"
    assert fa.requirement(v, [5.0, 7.0, 9.0, 11.0], 12.0, 0.0)[0] == "not reached on the grid"
    # log axis: c = 2 + 2 log10(v) crosses 5 at v = 10^1.5
    req, val, n = fa.requirement([1.0, 10.0, 100.0], [2.0, 4.0, 6.0], 5.0, 10.0, log=True)
    assert req == "at least" and val == pytest.approx(10**1.5, rel=1e-12) and n == 1
    # a ceiling that rises and falls: the crossing nearest the nominal value
    c = [5.0, 9.0, 5.0]
    assert fa.requirement(v[:3], c, 7.0, 0.2) == ("at least", 0.5, 2)
    assert fa.requirement(v[:3], c, 7.0, 1.9) == ("at most", 1.5, 2)


def test_requirements_table_on_a_known_case(done):
    """Along the grid line structural_fraction = 0.10 (the nominal value, on the grid) the
    requirement on isp_lower is where the directly computed ceilings cross the level,
    interpolated linearly; along isp_lower = 350 s, the same for structural_fraction."""
    study, out = done
    r = _table(out, "frontier_requirements")
    x = np.linspace(300.0, 400.0, 5)
    y = np.array([0.06, 0.10, 0.14])
    seen = set()
    for level in (10.0, 11.0, 15.0):
        c = ceiling(1.0, Params(isp_lower=x, structural_fraction=0.10)).mass
        row = r[(r["frontier"] == "nominal") & (r["surface_pressure"] == 1.0)
                & (r["level"] == level) & (r["parameter"] == "isp_lower")].iloc[0]
        assert row["requirement"] == "at least" and row["held_at"] == 0.10
        assert np.all(np.diff(c) > 0)
        assert row["value"] == pytest.approx(np.interp(level, c, x), rel=1e-12)
        cy = ceiling(1.0, Params(isp_lower=350.0, structural_fraction=y)).mass
        row = r[(r["frontier"] == "nominal") & (r["surface_pressure"] == 1.0)
                & (r["level"] == level) & (r["parameter"] == "structural_fraction")].iloc[0]
        assert np.all(np.diff(cy) < 0)
        if cy.min() > level:
            assert row["requirement"] == "any value on the grid"
        elif cy.max() > level:
            assert row["requirement"] == "at most"
            assert row["value"] == pytest.approx(np.interp(level, cy[::-1], y[::-1]),
                                                 rel=1e-12)
        else:
            assert row["requirement"] == "not reached on the grid"
        seen.add(row["requirement"])
    assert seen == {"any value on the grid", "at most", "not reached on the grid"}
    # the trade-off table is the contour read along y on every x grid line
    tr = _table(out, "frontier_tradeoff")
    row = tr[(tr["frontier"] == "nominal") & (tr["surface_pressure"] == 1.0)
             & (tr["level"] == 11.0) & (tr["x"] == 350.0)].iloc[0]
    cy = ceiling(1.0, Params(isp_lower=350.0, structural_fraction=y)).mass
    assert row["y_requirement"] == "at most"
    assert row["y"] == pytest.approx(np.interp(11.0, cy[::-1], y[::-1]), rel=1e-12)
    assert len(tr[tr["frontier"] == "nominal"]) == 3 * 5 * 2  # levels x x values x pressures


def test_frontier_figure_marks_the_nominal_point_and_the_prior_box(done, texts_inside):
    from matplotlib.patches import Rectangle

    study, out = done
    t = _table(out, "frontier")
    info = json.loads((out / "manifest.json").read_text())["runs"]["frontier"]
    spec = info["frontiers"][0]
    fig = texts_inside(fa.plot_frontier(t[t["frontier"] == "nominal"], spec, 100.0))
    axes = [ax for ax in fig.axes if ax.get_title()]
    assert [ax.get_title() for ax in axes] == ["nominal: 0.1 bar", "nominal: 1 bar"]
    for ax in axes:
        star = [ln for ln in ax.lines if ln.get_marker() == "*"]
        assert star and tuple(star[0].get_xydata()[0]) == (350.0, 0.10)
        boxes = [p for p in ax.patches if isinstance(p, Rectangle)]
        assert len(boxes) == 1
        assert boxes[0].get_x() == pytest.approx(303.0)
        assert boxes[0].get_y() == pytest.approx(0.064)
        assert boxes[0].get_width() == pytest.approx(54.0)
        assert ax.collections  # the contours
