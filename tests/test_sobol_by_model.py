"""Sobol' indices conditional on a model choice: the blocks of a Saltelli design whose A and B
rows drew the same choice are a Saltelli design of the model under that choice.

Closed form: an Ishigami function f(x, c) = sin x1 + a_c sin^2 x2 + b_c x3^4 sin x1 on
U(-pi, pi)^3 with other (a, b) under each code c, whose indices are known exactly; and SALib's
own analysis run on the selected rows."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from sfuq.errors import SfuqError
from sfuq.sampling import SaltelliDesign, choice_codes, unit_saltelli
from sfuq.stats.sobol import conditional_design

COEF = {0: (7.0, 0.1), 1: (2.0, 0.0)}
"""(a, b) of the Ishigami function under each code."""

WEIGHTS = (0.4, 0.6)
NAMES = ("x1", "x2", "x3", "model_ascent")
GROUPS = {"model_form": ("model_ascent",)}


def ishigami_indices(a: float, b: float) -> dict[str, tuple[float, float]]:
    """Exact (S1, ST) of x1, x2, x3 of the Ishigami function (Sobol' and Levitan 1999)."""
    pi4 = math.pi ** 4
    v1 = 0.5 * (1 + b * pi4 / 5) ** 2
    v2 = a * a / 8
    v13 = b * b * pi4 * pi4 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return {"x1": (v1 / v, (v1 + v13) / v), "x2": (v2 / v, v2 / v), "x3": (0.0, v13 / v)}


def toy(n_base: int, seed: int):
    """The design (unit columns, the last one the model choice's), its codes and outputs."""
    u = unit_saltelli(n_base, len(NAMES), rng=seed, names=NAMES, groups=GROUPS)
    x = -math.pi + 2 * math.pi * u[:, :3]
    codes = choice_codes(u[:, 3], WEIGHTS).astype(np.int8)
    a = np.where(codes == 0, COEF[0][0], COEF[1][0])
    b = np.where(codes == 0, COEF[0][1], COEF[1][1])
    y = np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])
    design = SaltelliDesign(NAMES, n_base, False, GROUPS)
    return design, codes, y


INFO = {"model": {"ascent": {"choices": ["budget", "integrated"], "weights": list(WEIGHTS),
                             "column": "model_ascent", "index": 3}}}


def conditional(n_base: int, seed: int, num_resamples: int = 200) -> pd.DataFrame:
    from sfuq.analyses.sobol import sobol_by_model

    design, codes, y = toy(n_base, seed)
    outs = pd.DataFrame({"f": y}, index=pd.Index(np.arange(y.size), name="sample"))
    outs.attrs["model_codes"] = {"model_ascent": codes.tobytes()}
    return sobol_by_model(design, outs, INFO, {}, {"num_resamples": num_resamples,
                                                   "conf_level": 0.95}, seed)


def test_every_selected_row_has_the_code_and_the_blocks_follow_salibs_layout():
    design, codes, _ = toy(256, 3)
    problem = {"names": list(NAMES), "num_vars": 4, "groups": ["x1", "x2", "x3", "model_form"]}
    total = 0
    for code in (0, 1):
        rows, sub, n = conditional_design(codes, code, problem=problem, n_base=256,
                                          second_order=False, factor="model_form")
        assert sub == {"names": ["x1", "x2", "x3"], "num_vars": 3}
        assert rows.size == n * 5 and np.all(codes[rows] == code)
        blocks = rows.reshape(n, 5)
        assert np.all(blocks % 6 == np.array([0, 1, 2, 3, 5]))  # A, AB_1..3, B (not AB_model)
        total += n
    # P(A and B draw the same code) = sum w^2
    p = sum(w * w for w in WEIGHTS)
    assert abs(total / 256 - p) <= 4 * math.sqrt(p * (1 - p) / 256)
    with pytest.raises(SfuqError, match="not a factor"):
        conditional_design(codes, 0, problem=problem, n_base=256, second_order=False,
                           factor="x9")


def test_conditional_indices_recover_each_choices_closed_form():
    by = conditional(4096, 1)
    assert set(by["model_value"]) == {"budget", "integrated"}
    assert set(by["parameter"]) == {"x1", "x2", "x3"}  # the model form is conditioned on
    for code, (a, b) in COEF.items():
        exact = ishigami_indices(a, b)
        g = by[by["model_code"] == code].set_index("parameter")
        assert (g["choice"] == "ascent").all()
        for name, (s1, st) in exact.items():
            # tolerance from the bootstrap's 95% half-width (4 standard errors), at least 0.01
            for est, conf, true in ((g.loc[name, "S1"], g.loc[name, "S1_conf"], s1),
                                    (g.loc[name, "ST"], g.loc[name, "ST_conf"], st)):
                assert abs(est - true) <= max(4 * conf / 1.96, 0.01), (code, name, est, true)
    # the choices differ: x3 acts only through b, which is zero under code 1
    g0 = by[by["model_code"] == 0].set_index("parameter")
    g1 = by[by["model_code"] == 1].set_index("parameter")
    assert g1.loc["x3", "ST"] < 0.01 < g0.loc["x3", "ST"]


def test_conditional_indices_are_salibs_analysis_of_the_selected_rows():
    from SALib.analyze import sobol as salib_sobol

    from sfuq.stats.sobol import _salib_seed

    design, codes, y = toy(512, 5)
    by = conditional(512, 5, num_resamples=50)
    problem = {"names": list(NAMES), "num_vars": 4, "groups": ["x1", "x2", "x3", "model_form"]}
    gens = np.random.default_rng(5).spawn(2)  # one child per (value, output), in that order
    for code in (0, 1):
        rows, sub, n = conditional_design(codes, code, problem=problem, n_base=512,
                                          second_order=False, factor="model_form")
        seed = _salib_seed(np.random.default_rng(gens[code]))
        ref = salib_sobol.analyze(dict(sub), y[rows], calc_second_order=False,
                                  num_resamples=50, conf_level=0.95, seed=seed)
        g = by[by["model_code"] == code]
        np.testing.assert_array_equal(g["n_base"], n)
        for k in ("S1", "S1_conf", "ST", "ST_conf"):
            np.testing.assert_allclose(g[k].to_numpy(), ref[k], rtol=1e-12, atol=1e-15)


def _blocks_codes(n_small: int, n_mixed: int, n_base: int = 64) -> np.ndarray:
    """Codes of the toy's rows block by block (A, AB_x1..x3, AB_model, B): the first
    ``n_small`` blocks all 0, the next ``n_mixed`` with A on 0 and B on 1 (in neither
    conditional design), the rest all 1."""
    codes = np.ones((n_base, 6), dtype=np.int8)
    codes[:n_small] = 0
    codes[n_small:n_small + n_mixed, :4] = 0
    return codes.ravel()


def _by_model_of(codes: np.ndarray, y: np.ndarray, outputs: dict | None = None):
    from sfuq.analyses.sobol import sobol_by_model

    design = SaltelliDesign(NAMES, codes.size // 6, False, GROUPS)
    outs = pd.DataFrame(outputs or {"f": y},
                        index=pd.Index(np.arange(y.size), name="sample"))
    outs.attrs["model_codes"] = {"model_ascent": codes.tobytes()}
    return sobol_by_model(design, outs, INFO, {}, {"num_resamples": 20, "conf_level": 0.95},
                          7)


class _Rep:
    """Records what a report section writes."""

    def __init__(self):
        self.paras, self.tables = [], {}

    def para(self, text):
        self.paras.append(text)

    def table(self, name, df, caption, **kw):
        self.tables[name] = df

    def figure(self, *a, **kw):
        pass


def test_a_choice_with_too_few_base_samples_is_named_in_the_report_not_dropped_silently():
    from sfuq.analyses.sobol import MIN_CONDITIONAL_BASE, _by_model_section

    _, _, y = toy(64, 2)
    small = MIN_CONDITIONAL_BASE - 2
    by = _by_model_of(_blocks_codes(small, 10 - small), y)
    assert set(by["model_value"]) == {"integrated"}
    assert by.attrs["left_out"] == [f"ascent = budget (N' = {small} base samples, fewer "
                                    f"than {MIN_CONDITIONAL_BASE})"]
    rep = _Rep()
    _by_model_section(rep, by, {}, INFO)
    assert f"Left out (no indices): ascent = budget (N' = {small} base samples" in rep.paras[0]
    assert "sobol_indices_by_model" in rep.tables
    # every (value, output) has rows or is named
    full = _by_model_of(_blocks_codes(10, 0), y)
    assert set(full["model_value"]) == {"budget", "integrated"} and not full.attrs["left_out"]
    rep = _Rep()
    _by_model_section(rep, full, {}, INFO)
    assert "Left out" not in rep.paras[0]


def test_a_failed_output_under_a_choice_is_named_with_its_error():
    from sfuq.analyses.sobol import _by_model_section

    _, _, y = toy(64, 2)
    codes = _blocks_codes(10, 0)
    g = y.copy()
    g[np.flatnonzero(codes == 1)[0]] = np.nan  # non-finite and no rule for it: an error
    by = _by_model_of(codes, y, {"f": y, "g": g})
    assert set(zip(by["output"], by["model_value"], strict=True)) == {
        ("f", "budget"), ("f", "integrated"), ("g", "budget")}
    (left,) = by.attrs["left_out"]
    assert left.startswith("g under ascent = integrated (N' = 54: ")
    rep = _Rep()
    _by_model_section(rep, by, {}, INFO)
    assert "g under ascent = integrated (N' = 54: " in rep.paras[0]


def test_a_choices_seeds_do_not_depend_on_another_choice_being_left_out():
    _, _, y = toy(64, 2)
    skipped = _by_model_of(_blocks_codes(2, 8), y)  # budget: 2 base samples, left out
    kept = _by_model_of(_blocks_codes(10, 0), y)  # budget: 10 base samples
    assert set(skipped["model_value"]) == {"integrated"}
    a = skipped[skipped["model_value"] == "integrated"].reset_index(drop=True)
    b = kept[kept["model_value"] == "integrated"].reset_index(drop=True)
    assert (a["n_base"] == 54).all()
    pd.testing.assert_frame_equal(a, b)  # the same rows and the same bootstrap seeds


def test_without_codes_there_is_no_split():
    from sfuq.analyses.sobol import sobol_by_model

    design, _, y = toy(64, 2)
    outs = pd.DataFrame({"f": y}, index=pd.Index(np.arange(y.size), name="sample"))
    assert sobol_by_model(design, outs, INFO, {}, {"num_resamples": 10, "conf_level": 0.95},
                          0) is None


STUDY = """priors = "{priors}"
seed = 5
{model}
[sobol]
samples = 64
second_order = false
groups = {{}}
[[sobol.outputs]]
quantity = "launch_mass"
planet_mass = 1.0
surface_pressure = 1.0
transform = "log10"
[sensitivity_map]
samples = 32
planet_mass = [0.5, 4.0]
surface_pressure = [1.0]
output = "engine_demand"
[execution]
chunk_size = 200
"""

MODEL = """[model]
staging = {choices = ["reliability", "idealized"], weights = [0.5, 0.5]}"""


@pytest.fixture(scope="module", params=["model", "none"])
def reported(request, tmp_path_factory):
    from pathlib import Path

    from sfuq.report import build_report
    from sfuq.runner import run_study
    from sfuq.study import load_study

    priors = Path(__file__).resolve().parents[1] / "priors" / "default.toml"
    base = tmp_path_factory.mktemp("sobol_by_model")
    path = base / "s.toml"
    path.write_text(STUDY.format(priors=priors, model=MODEL if request.param == "model"
                                 else ""))
    run_study(load_study(path), base / "out", n_jobs=2, backend="threads", quiet=True)
    res = build_report(base / "out", figures=False, n_jobs=1, num_resamples=20)
    assert not res["failures"]
    return request.param == "model", base / "out"


def _conditional_reference(out, run, design, values, code, factor):
    """S1 and ST from SALib's estimators on the stored rows of one choice: the codes read
    from the run's sample table, the outputs from its points."""
    from SALib.analyze import sobol as salib_sobol

    from sfuq.analyses.sobol import analysis_problem
    from sfuq.results import load_samples

    codes = load_samples(out, run)["model_staging"].to_numpy()
    rows, sub, n = conditional_design(codes, code, problem=analysis_problem(design),
                                      n_base=design.n_base, second_order=False, factor=factor)
    ref = salib_sobol.analyze(dict(sub), values[rows], calc_second_order=False,
                              num_resamples=2, conf_level=0.95, seed=1)
    return ref, sub, n


def test_a_runs_sobol_indices_by_model_are_salibs_on_each_choices_stored_rows(reported):
    from sfuq.analyses.sobol import design_of
    from sfuq.results import load_manifest, load_run

    model, out = reported
    path = out / "tables" / "sobol_indices_by_model.csv"
    assert path.exists() == model
    if not model:
        return
    by = pd.read_csv(path, keep_default_na=False)
    pooled = pd.read_csv(out / "tables" / "sobol_indices.csv", keep_default_na=False)
    # the pooled table's columns, three in front
    assert list(by.columns[:3]) == ["choice", "model_code", "model_value"]
    assert list(by.columns[3:]) == list(pooled.columns)
    assert (by["description"] == by["output"].map(
        dict(zip(pooled["output"], pooled["description"], strict=False)))).all()
    by = pd.read_csv(path)
    pts = load_run(out, "sobol", "points")
    y = np.log10(pts.sort_values("sample")["launch_mass"].to_numpy())
    design, _ = design_of(load_manifest(out))
    assert "model_form" in design.factors
    for code, value in enumerate(["reliability", "idealized"]):
        ref, sub, n = _conditional_reference(out, "sobol", design, y, code, "model_form")
        g = by[by["model_code"] == code]
        assert (g["model_value"] == value).all() and (g["n_base"] == n).all()
        assert list(g["parameter"]) == sub["names"]  # the model form conditioned away
        np.testing.assert_allclose(g["S1"], ref["S1"], rtol=1e-9)
        np.testing.assert_allclose(g["ST"], ref["ST"], rtol=1e-9)


def test_a_runs_sensitivity_map_by_model_names_each_choices_dominant_parameter(reported):
    from sfuq.analyses.sobol import design_of
    from sfuq.results import load_manifest, load_run

    model, out = reported
    path = out / "tables" / "sensitivity_map_by_model.csv"
    assert path.exists() == model
    if not model:
        return
    by = pd.read_csv(path)
    pts = load_run(out, "sensitivity_map", "points")
    design, _ = design_of(load_manifest(out), "sensitivity_map")
    assert "model_staging" in design.factors
    for code in (0, 1):
        for (mass, pressure), cell in pts.groupby(["planet_mass", "surface_pressure"]):
            y = np.log10(np.minimum(cell.sort_values("sample")["engine_demand"].to_numpy(),
                                    1e6))
            ref, sub, n = _conditional_reference(out, "sensitivity_map", design, y, code,
                                                 "model_staging")
            assert "model_staging" not in sub["names"]
            row = by[(by["model_code"] == code) & (by["planet_mass"] == mass)
                     & (by["surface_pressure"] == pressure)]
            assert len(row) == 1 and int(row["n_base"].iloc[0]) == n
            st = np.asarray(ref["ST"], dtype=float)
            if np.isfinite(st).any():
                assert row["dominant"].iloc[0] == sub["names"][int(np.nanargmax(st))]
                assert row["dominant_index"].iloc[0] == pytest.approx(np.nanmax(st), rel=1e-9)


def test_a_second_order_design_gives_the_first_order_rows_of_each_block():
    """With second order the block is A, AB_1..D, BA_1..D, B: the conditional design skips the
    BA rows and the model form's AB row."""
    u = unit_saltelli(64, len(NAMES), rng=4, second_order=True, names=NAMES, groups=GROUPS)
    codes = choice_codes(u[:, 3], WEIGHTS).astype(np.int8)
    problem = {"names": list(NAMES), "num_vars": 4, "groups": ["x1", "x2", "x3", "model_form"]}
    rows, sub, n = conditional_design(codes, 1, problem=problem, n_base=64, second_order=True,
                                      factor="model_form")
    assert n > 0 and np.all(rows.reshape(n, 5) % 10 == np.array([0, 1, 2, 3, 9]))
    blocks = rows.reshape(n, 5) // 10
    # the parameters of AB_i are B's in column i and A's elsewhere
    a, b = u[blocks[:, 0] * 10], u[blocks[:, 0] * 10 + 9]
    for i in range(3):
        ab = u[rows.reshape(n, 5)[:, 1 + i]]
        np.testing.assert_array_equal(ab[:, i], b[:, i])
        np.testing.assert_array_equal(np.delete(ab, i, axis=1), np.delete(a, i, axis=1))


def test_the_sensitivity_map_by_model_figure_is_drawn_with_its_table(reported, tmp_path):
    """The figure of the dominant parameter per choice is written when the table is, listed
    in the report right after it, and not without uncertain choices."""
    from sfuq.report import build_report

    model, out = reported
    res = build_report(out, tmp_path, figures=True, n_jobs=1, num_resamples=20)
    assert not res["failures"]
    fig = tmp_path / "figures" / "sensitivity_map_by_model.png"
    assert fig.exists() == model == (tmp_path / "tables" / "sensitivity_map_by_model.csv"
                                     ).exists()
    conv = sorted(p.name for p in (tmp_path / "figures").glob("sobol_convergence_by_model_*"))
    assert conv == ([f"sobol_convergence_by_model_log10_launch_mass_1ME_1bar_staging_{v}.png"
                     for v in ("idealized", "reliability")] if model else [])
    text = (tmp_path / "report.md").read_text()
    if model:
        assert fig.stat().st_size > 0
        lines = [ln for ln in text.splitlines() if ln.strip()]
        at = next(i for i, ln in enumerate(lines) if "sensitivity_map_by_model.csv" in ln)
        assert "(figures/sensitivity_map_by_model.png)" in lines[at + 1]  # next to the table
    else:
        assert "sensitivity_map_by_model" not in text


def test_the_by_model_panels_are_the_first_choices_values_in_shared_colours():
    from sfuq.analyses.sensitivity_map import plot_dominant_by_model

    rows = []
    for choice, values in (("staging", ("reliability", "idealized")), ("ascent", ("a", "b"))):
        for code, value in enumerate(values):
            for mass in (0.5, 4.0):
                rows.append({"choice": choice, "model_code": code, "model_value": value,
                             "planet_mass": mass, "surface_pressure": 1.0,
                             "dominant": "x1" if (code, mass) == (0, 0.5) else "x2",
                             "dominant_index": 0.5, "runner_up_index": 0.2, "n_base": 10})
    fig = plot_dominant_by_model(pd.DataFrame(rows), output_label="y")
    shown = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_title() for ax in shown] == ["staging = reliability (N = 10)",
                                               "staging = idealized (N = 10)"]
    # one colour per parameter across the panels: x1 in the first panel only
    colours = [m.to_rgba(np.asarray(m.get_array()).ravel())
               for m in (ax.collections[0] for ax in shown)]
    assert not np.array_equal(colours[0][0], colours[0][1])
    np.testing.assert_array_equal(colours[0][1], colours[1][0])
    np.testing.assert_array_equal(colours[1][0], colours[1][1])


# --------------------------------------------------------------------------------------------
# Convergence per choice


def _convergence(n_base: int, seed: int, num_resamples: int = 50):
    from sfuq.analyses.sobol import sobol_by_model_convergence

    design, codes, y = toy(n_base, seed)
    outs = pd.DataFrame({"f": y}, index=pd.Index(np.arange(y.size), name="sample"))
    outs.attrs["model_codes"] = {"model_ascent": codes.tobytes()}
    opts = {"num_resamples": num_resamples, "conf_level": 0.95, "convergence_target": 0.05}
    return sobol_by_model_convergence(design, outs, INFO, {}, opts, seed), (design, codes, y)


def test_convergence_per_choice_is_the_pooled_convergence_of_the_choices_blocks():
    """Each choice's convergence is :func:`sobol_convergence` run on its conditional design
    (bit for bit, with the part's generators), its last prefix the table's indices, and
    computing it leaves the indices unchanged."""
    from sfuq.stats.sobol import sobol_convergence, sobol_indices

    (by, convs), (design, codes, y) = _convergence(512, 5)
    pd.testing.assert_frame_equal(by, conditional(512, 5, num_resamples=50))
    problem = {"names": list(NAMES), "num_vars": 4, "groups": ["x1", "x2", "x3", "model_form"]}
    gens = np.random.default_rng(5).spawn(2)  # one child per (value, output), in that order
    assert [(k, code, v) for k, code, v, _ in convs] == [("ascent", 0, "budget"),
                                                        ("ascent", 1, "integrated")]
    for (_, code, _, conv), gen in zip(convs, gens, strict=True):
        rows, sub, n = conditional_design(codes, code, problem=problem, n_base=512,
                                          second_order=False, factor="model_form")
        kw = dict(n_base=n, second_order=False, num_resamples=50, conf_level=0.95,
                  output_name="f")
        conv_gen = gen.spawn(1)[0]
        full = sobol_indices(sub, y[rows], rng=gen, **kw)
        ref = sobol_convergence(sub, y[rows], rng=conv_gen, target=0.05, min_base=8,
                                full=full, **kw)
        pd.testing.assert_frame_equal(conv.table, ref.table)
        assert (conv.met, conv.worst_half_width) == (ref.met, ref.worst_half_width)
        sizes = sorted(set(conv.table["n_base"]))
        assert sizes[0] == 8 and sizes[-1] == n and all(b == 2 * a for a, b in
                                                       zip(sizes[:-2], sizes[1:-1], strict=True))
        last = conv.table[conv.table["n_base"] == n].reset_index(drop=True)
        g = by[by["model_code"] == code].reset_index(drop=True)
        for k in ("parameter", "S1", "S1_conf", "ST", "ST_conf"):
            np.testing.assert_array_equal(last[k].to_numpy(), g[k].to_numpy())


def test_a_failed_convergence_keeps_the_choices_indices_and_names_only_the_convergence(
        monkeypatch):
    import sfuq.analyses.sobol as sobol_mod
    from sfuq.errors import SfuqError

    def fails(*args, **kwargs):
        raise SfuqError("no prefix")

    monkeypatch.setattr(sobol_mod, "sobol_convergence", fails)
    (by, convs), _ = _convergence(512, 5)
    pd.testing.assert_frame_equal(by, conditional(512, 5, num_resamples=50))
    assert convs == []
    assert by.attrs["left_out"] == [
        f"the convergence of f under ascent = {v} (N' = {n}: no prefix)"
        for v, n in by.groupby("model_value", sort=False)["n_base"].first().items()]


def test_convergence_per_choice_follows_each_choices_closed_form():
    """Ishigami under each code: under code 1 (b = 0) x3 has no effect, so its S1 and ST are
    exactly 0 on every prefix; under code 0 it interacts with x1. At the full N' every index
    is within its sampling error of the exact value, and the largest half-width shrinks from
    the smallest prefix to the full N'."""
    from sfuq.analyses.sobol import convergence_by_model_tables

    (by, convs), _ = _convergence(4096, 1, num_resamples=200)
    full, short = convergence_by_model_tables(convs)
    assert list(full.columns[:3]) == ["choice", "model_code", "model_value"]
    assert list(full.columns[3:]) == list(convs[0][3].table.columns)
    assert list(short.columns) == ["choice", "model_code", "model_value", "output", "n_base",
                                   "worst_half_width", "target", "met"]
    for _, code, value, conv in convs:
        t = conv.table
        exact = ishigami_indices(*COEF[code])
        n = int(t["n_base"].max())
        assert n == int(by.loc[by["model_code"] == code, "n_base"].iloc[0])
        at = t[t["n_base"] == n].set_index("parameter")
        for name, (s1, st) in exact.items():
            for k, true in (("S1", s1), ("ST", st)):
                est, conf = at.loc[name, k], at.loc[name, f"{k}_conf"]
                assert abs(est - true) <= max(4 * conf / 1.96, 0.01), (value, name, k)
        x3 = t[t["parameter"] == "x3"]
        if code == 1:
            assert (x3["ST"] == 0).all() and (x3["S1"] == 0).all()
        else:
            assert (x3.loc[x3["n_base"] >= 64, "ST"] > 0.1).all()
        worst = t.groupby("n_base")[["S1_conf", "ST_conf"]].max().max(axis=1)
        assert worst.iloc[-1] < worst.iloc[0]
        row = short[short["model_code"] == code].iloc[0]
        assert row["n_base"] == n and row["worst_half_width"] == conv.worst_half_width
        assert row["met"] == (conv.worst_half_width <= 0.05)


def test_the_convergence_blocks_per_choice_only_with_an_uncertain_choice():
    from sfuq.analyses.sobol import convergence_by_model_blocks

    (_, convs), _ = _convergence(64, 2)
    rep = _Rep()
    figures = []
    rep.figure = lambda name, *a, **kw: figures.append(name)
    convergence_by_model_blocks(rep, {"sobol_convergence_by_model": convs})
    assert set(rep.tables) == {"sobol_convergence_by_model",
                               "sobol_convergence_by_model_summary"}
    assert figures == ["sobol_convergence_by_model_f_ascent_budget",
                       "sobol_convergence_by_model_f_ascent_integrated"]
    rep = _Rep()
    convergence_by_model_blocks(rep, {})
    assert not rep.tables and not rep.paras


def test_a_runs_convergence_by_model_ends_at_its_indices_by_model(reported):
    """The report's per-choice convergence tables exist with the split only, and the full N'
    rows of each choice are the rows of ``sobol_indices_by_model.csv``."""
    model, out = reported
    tables = out / "tables"
    for name in ("sobol_convergence_by_model", "sobol_convergence_by_model_summary"):
        assert (tables / f"{name}.csv").exists() == model
    if not model:
        return
    conv = pd.read_csv(tables / "sobol_convergence_by_model.csv")
    short = pd.read_csv(tables / "sobol_convergence_by_model_summary.csv")
    by = pd.read_csv(tables / "sobol_indices_by_model.csv")
    pooled = pd.read_csv(tables / "sobol_convergence.csv")
    assert list(conv.columns[3:]) == list(pooled.columns)
    keys = ["choice", "model_code", "model_value", "output", "parameter"]
    last = conv[conv["n_base"] == conv.groupby(keys[:4])["n_base"].transform("max")]
    m = last.merge(by, on=keys, suffixes=("", "_by"), validate="one_to_one")
    assert len(m) == len(by)
    for k in ("n_base", "S1", "S1_conf", "ST", "ST_conf"):
        np.testing.assert_array_equal(m[k], m[f"{k}_by"])
    worst = last.groupby(keys[:4])[["S1_conf", "ST_conf"]].max().max(axis=1)
    np.testing.assert_array_equal(
        short.set_index(keys[:4])["worst_half_width"].loc[worst.index], worst)
