"""``sfuq compare`` of the tables split by model choice: two small studies with an uncertain
staging rule compared block by block, each study's numbers in the comparison equal to its own
report's ``*_by_model`` tables bit for bit, the differences and their MOVER intervals built
from them; a study without a split, and studies split by different choices, said so."""

from __future__ import annotations

import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses.common import compare_by_model
from sfuq.stats.differences import mover_difference

ROOT = Path(__file__).resolve().parents[1]

CATALOG = """\
pl_name,hostname,pl_bmasse,pl_bmasseerr1,pl_bmasseerr2,pl_bmasselim,pl_bmassprov,\
pl_rade,pl_radeerr1,pl_radeerr2,pl_radelim,pl_refname,sy_dist
Low,Star A,1.000,0.001,-0.001,0,Mass,1.0000,0.001,-0.001,0,test,1
Mid,Star B,6.000,0.500,-0.500,0,Mass,1.6000,0.050,-0.050,0,test,1
"""

STUDY = """\
name = "{name}"
priors = "{priors}"
seed = {seed}
{model}
[ceiling]
sampler = "mc"
samples = 160
pressures = [1.0, 10.0]

[map]
sampler = "mc"
samples = 48
planet_mass = [1.0, 6.0, 12.0]
surface_pressure = [1.0]

[sobol]
samples = 32
second_order = false
groups = {{}}
[[sobol.outputs]]
quantity = "ceiling"
surface_pressure = 1.0

[sensitivity_map]
samples = 16
planet_mass = [1.0, 8.0]
surface_pressure = [1.0]
output = "engine_demand"
log10 = true
cap = 1.0e6

[[frontier]]
name = "nom"
x = {{parameter = "isp_lower", values = [300.0, 460.0]}}
y = {{parameter = "structural_fraction", values = [0.06, 0.1]}}
pressures = [1.0]

[planets]
catalog = "cat.csv"
samples = 64
sampler = "mc"
sobol = false

[analyses]
delta_resamples = 4
pawn_slides = 4

[execution]
chunk_size = 100000
"""

OPTIONS = {"n_boot": 200, "num_resamples": 20}
"""Bootstrap sizes of the reports and the comparisons (small: the test checks equality)."""

STAGING = '[model]\nstaging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}'

BY_MODEL = {  # comparison table -> (the study's own table, its keys)
    "ceiling_spread_by_model_comparison": ("ceiling_spread_by_model", ["surface_pressure"]),
    "envelope_boundaries_by_model_comparison": ("envelope_boundaries_by_model",
                                                ["surface_pressure"]),
    "map_cells_by_model_comparison": ("map_cells_by_model", ["planet_mass",
                                                             "surface_pressure"]),
    "regional_ks_by_model_comparison": ("regional_ks_by_model",
                                        ["surface_pressure", "target", "parameter"]),
    "regional_requirements_by_model_comparison": ("regional_requirements_by_model",
                                                  ["surface_pressure", "target", "parameter"]),
    "moment_independent_by_model_comparison": ("moment_independent_by_model", ["parameter"]),
    "sobol_indices_by_model_comparison": ("sobol_indices_by_model", ["output", "parameter"]),
    "sensitivity_map_by_model_comparison": ("sensitivity_map_by_model",
                                            ["planet_mass", "surface_pressure"]),
    "planets_by_model_comparison": ("planets_by_model", ["pl_name"]),
}


@pytest.fixture(scope="module")
def studies(tmp_path_factory):
    """Three runs (a, b: staging uncertain, other seeds; c: every choice fixed), the reports
    of a and b, and the comparisons a vs b and a vs c."""
    from sfuq.compare import compare_studies
    from sfuq.report import build_report
    from sfuq.runner import run_study
    from sfuq.study import load_study

    base = tmp_path_factory.mktemp("compare_by_model")
    (base / "cat.csv").write_text(CATALOG)
    out = {}
    ceiling_only = STUDY.split("[map]")[0] + "[execution]" + STUDY.split("[execution]")[1]
    for name, seed, model, body in (("a", 3, STAGING, STUDY), ("b", 4, STAGING, STUDY),
                                    ("c", 3, "", ceiling_only)):
        path = base / f"{name}.toml"
        path.write_text(body.format(name=name, priors=ROOT / "priors" / "default.toml",
                                    seed=seed, model=model))
        run_study(load_study(path), base / name, n_jobs=1, quiet=True)
        out[name] = base / name
    for name in ("a", "b"):  # the report's and the comparison's options alike
        res = build_report(out[name], figures=False, n_jobs=1, **OPTIONS)
        assert not res["failures"], res["failures"]
    ab = compare_studies([out["a"], out["b"]], base / "ab", figures=False, n_jobs=1, **OPTIONS)
    ac = compare_studies([out["a"], out["c"]], base / "ac", figures=False, n_jobs=1, **OPTIONS)
    return out, ab, ac


@pytest.fixture(scope="module")
def own_options(tmp_path_factory):
    """A study (d) whose ``[analyses]`` sets ``n_boot``, its report (no option given), run a
    (staging uncertain, no ``n_boot`` in its ``[analyses]``) and the comparisons a vs d with no
    option given and with d's ``n_boot``."""
    from sfuq.compare import compare_studies
    from sfuq.report import build_report
    from sfuq.runner import run_study
    from sfuq.study import load_study

    base = tmp_path_factory.mktemp("compare_own_options")
    head, tail = STUDY.split("[map]")[0], "[execution]" + STUDY.split("[execution]")[1]
    out = {}
    for name, seed, analyses in (("a", 3, ""), ("d", 4, "[analyses]\nn_boot = 150\n")):
        path = base / f"{name}.toml"
        path.write_text((head + analyses + tail).format(
            name=name, priors=ROOT / "priors" / "default.toml", seed=seed, model=STAGING))
        run_study(load_study(path), base / name, n_jobs=1, quiet=True)
        out[name] = base / name
    res = build_report(out["d"], figures=False, n_jobs=1)
    assert not res["failures"], res["failures"]
    plain = compare_studies([out["a"], out["d"]], base / "plain", figures=False, n_jobs=1)
    given = compare_studies([out["a"], out["d"]], base / "given", figures=False, n_jobs=1,
                            n_boot=150)
    return out, plain, given


def _own_rows(out, cmp, lab):
    """The ceiling spread per choice of study ``lab`` in comparison ``cmp`` and in its own
    report, row by row."""
    t = _csv(cmp["tables"] / "ceiling_spread_by_model_comparison.csv")
    mine = _csv(out[lab] / "tables" / "ceiling_spread_by_model.csv")
    return t.merge(mine, on=["choice", "model_value", "surface_pressure"], how="inner",
                   validate="one_to_one")


def test_a_comparison_says_when_a_studys_report_takes_other_options(own_options):
    out, plain, given = own_options
    text = plain["markdown"].read_text()
    assert "d: n_boot = 150 there, 1000 here" in text
    assert any(x.startswith("d: the numbers repeated from its report") and "n_boot = 150"
               in x for x in plain["left_out"]), plain["left_out"]
    assert not any(x.startswith("a: the numbers repeated") for x in plain["left_out"])
    assert "the same options except for d, whose report" in text
    assert "the same samples, options and" not in text
    m = _own_rows(out, plain, "d")  # other bootstrap sizes: other limits
    assert len(m) and (m["d q50_low"] != m["q50_low"]).any()
    # given d's n_boot, d's numbers are its report's and a is the one named
    text = given["markdown"].read_text()
    assert "d: n_boot" not in text and "a: n_boot = 1000 there, 150 here" in text
    m = _own_rows(out, given, "d")
    for c in ("q50", "q50_low", "q50_high", "q05_low", "q95_high"):
        np.testing.assert_array_equal(m[f"d {c}"], m[c])


def _csv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, keep_default_na=False, na_values=[""])


def test_the_per_choice_numbers_are_each_studys_own_by_model_tables(studies):
    out, ab, _ = studies
    assert not ab["failures"], ab["failures"]
    for name, (own, keys) in BY_MODEL.items():
        t = _csv(ab["tables"] / f"{name}.csv")
        assert len(t), name
        assert set(t["model_value"]) == {"reliability", "idealized"}, name
        for lab in ("a", "b"):
            mine = _csv(out[lab] / "tables" / f"{own}.csv")
            cols = [c[len(lab) + 1:] for c in t.columns
                    if c.startswith(f"{lab} ") and not c.startswith(f"{lab} - ")]
            m = t.merge(mine, on=["choice", "model_value", *keys], how="left",
                        validate="one_to_one", suffixes=("", "_own"))
            assert m["model_code"].notna().all(), (name, lab)  # every row is in its table
            assert cols, (name, lab)
            assert set(cols) - set(mine.columns) <= {"rank"}, (name, lab)  # added: S_T rank
            for c in (c for c in cols if c in mine.columns):
                pd.testing.assert_series_equal(m[f"{lab} {c}"], m[c], check_names=False,
                                               check_dtype=False, obj=f"{name}: {lab} {c}")
        # every block both studies split, every row both have
        a = _csv(out["a"] / "tables" / f"{own}.csv")
        b = _csv(out["b"] / "tables" / f"{own}.csv")
        both = a.merge(b, on=["choice", "model_value", *keys], how="inner")
        assert len(both) == len(t), name
    t = _csv(ab["tables"] / "frontier_by_model_comparison.csv")
    assert len(t) == 2 * 4  # two choices, 2 x 2 grid points at one pressure
    for lab in ("a", "b"):
        mine = _csv(out[lab] / "tables" / "frontier_by_model.csv").rename(
            columns={"isp_lower": "x value", "structural_fraction": "y value"})
        m = t.merge(mine, on=["choice", "model_value", "frontier", "x value", "y value",
                              "surface_pressure"], validate="one_to_one")
        assert len(m) == len(t)
        np.testing.assert_array_equal(m[f"{lab} ceiling"], m["ceiling"])


def test_the_differences_and_their_mover_intervals_are_built_from_the_two_tables(studies):
    _, ab, _ = studies
    t = _csv(ab["tables"] / "ceiling_spread_by_model_comparison.csv")
    for est in ("q50", "q05", "q95", "p_below_10"):
        d = t[f"b {est}"] - t[f"a {est}"]
        fin = np.isfinite(d)
        np.testing.assert_array_equal(t[f"b - a {est}"][fin], d[fin])
        for _, r in t.iterrows():
            want = mover_difference(*(r[f"a {est}{x}"] for x in ("", "_low", "_high")),
                                    *(r[f"b {est}{x}"] for x in ("", "_low", "_high")))
            got = (r[f"b - a {est}"], r[f"b - a {est}_low"], r[f"b - a {est}_high"])
            for g, w in zip(got[1:], want[1:], strict=True):
                assert (math.isnan(g) and math.isnan(w)) or g == w
    cells = _csv(ab["tables"] / "map_cells_by_model_comparison.csv")
    lo, hi = cells["b - a p_spacefaring_low"], cells["b - a p_spacefaring_high"]
    d = cells["b - a p_spacefaring"]
    assert ((lo <= d) & (d <= hi)).all() and (lo >= -1).all() and (hi <= 1).all()
    text = ab["markdown"].read_text()
    assert "The ceiling spread per model choice" in text
    assert "MOVER interval" in text


def test_a_study_without_a_split_is_named_and_nothing_is_compared_per_choice(studies):
    _, _, ac = studies
    assert not list(ac["tables"].glob("*_by_model_comparison.csv"))
    text = ac["markdown"].read_text()
    # one note and one left-out line for every table a splits and c does not
    assert text.count("Only a splits") == 1
    assert "Only a splits its tables by model choice (its uncertain choices: staging" in text
    assert "c has none (every choice of its model fixed" in text
    assert "the ceiling spread, " in text.split("Only a splits")[1].split("\n")[0]
    assert "per model choice" not in "".join(ln for ln in text.splitlines()
                                             if ln.startswith("#"))
    lines = [x for x in ac["left_out"] if "per model choice (a split in a only)" in x]
    assert len(lines) == 1 and lines[0].endswith(": the ceiling spread, the envelope "
                                                 "boundaries of the ceiling runs, the KS "
                                                 "distances of the regional sensitivity, the "
                                                 "requirements of the regional sensitivity, "
                                                 "the moment-independent indices"), lines


class _Rep:
    def __init__(self):
        self.paras, self.tables, self.headings = [], {}, []

    def heading(self, text, level=2):
        self.headings.append(text)

    def para(self, text):
        self.paras.append(text)

    def table(self, name, df, caption, **kw):
        self.tables[name] = df


def _ctx():
    return SimpleNamespace(rep=_Rep(), opts={"conf_level": 0.95}, left_out=[])


def _block(choice, values, p=(0.5, 0.6)):
    return pd.DataFrame({"choice": choice, "model_code": range(len(values)),
                         "model_value": list(values), "x": 1.0, "v": list(p)[:len(values)],
                         "v_low": 0.0, "v_high": 1.0})


def test_studies_split_by_other_choices_compare_the_values_they_share_and_say_so():
    ctx = _ctx()
    a = pd.concat([_block("staging", ["reliability", "idealized"]),
                   _block("ascent", ["budget", "integrated"])], ignore_index=True)
    b = _block("staging", ["idealized", "reliability"], p=(0.9, 0.2))  # other code order
    assert compare_by_model(ctx, {"A": a, "B": b}, name="t", what="the thing", keys=["x"],
                            values=["v", "v_low", "v_high"], differences=["v"],
                            movers=(("v", "v_low", "v_high"),))
    t = ctx.rep.tables["t"]
    assert list(zip(t["choice"], t["model_value"], strict=True)) == [
        ("staging", "reliability"), ("staging", "idealized")]
    # matched on the value, not the code
    np.testing.assert_array_equal(t["B - A v"], [0.2 - 0.5, 0.9 - 0.6])
    text = ctx.rep.paras[-1]
    assert "The studies split by different model choices" in text
    assert "A: staging (reliability, idealized); ascent (budget, integrated)" in text
    assert ctx.left_out == ["A: the thing under ascent = budget, ascent = integrated (a choice "
                            "value not split by every study)"]
    ctx = _ctx()
    assert not compare_by_model(ctx, {"A": _block("ascent", ["budget"]),
                                      "B": _block("staging", ["idealized"])}, name="t",
                                what="the thing", keys=["x"], values=["v"],
                                differences=["v"])
    assert "they share no choice value, so nothing is compared" in ctx.rep.paras[-1]
    assert not ctx.rep.tables
    ctx = _ctx()  # no study splits: nothing at all is written
    assert not compare_by_model(ctx, {"A": None, "B": pd.DataFrame()}, name="t",
                                what="the thing", keys=["x"], values=["v"], differences=["v"])
    assert not ctx.rep.headings and not ctx.rep.paras and not ctx.left_out
