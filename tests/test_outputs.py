"""Outputs as data: [[sobol.outputs]] and [sensitivity_map.output] tables, analysed as listed
(against a direct SALib call on the same design), unused points refused, caps per quantity and
a wrong cap flagged."""

from __future__ import annotations

import json
import textwrap
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq.analyses.common import out_of_range
from sfuq.cli import main as cli_main
from sfuq.errors import InputFileError
from sfuq.outputs import QUANTITIES, SOBOL_OUTPUTS, sobol_rule, spec_from_config
from sfuq.report import build_report
from sfuq.results import load_run
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
PRIORS = ROOT / "priors" / "default.toml"


def study_file(tmp_path: Path, body: str, name: str = "s.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'priors = "{PRIORS}"\nseed = 11\n' + textwrap.dedent(body))
    return path


def refused(tmp_path, body, key, *fragments):
    path = study_file(tmp_path, body, "bad.toml")
    with pytest.raises(InputFileError) as info:
        load_study(path)
    msg = str(info.value)
    assert info.value.key == key, msg
    assert str(path) in msg and "\n" not in msg
    for f in fragments:
        assert f in msg, msg
    return msg


# --- the shipped studies ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["default", "smoke"])
def test_shipped_studies_list_the_six_outputs(name):
    s = load_study(ROOT / "studies" / f"{name}.toml").sobol
    assert [(o.name, o.label, o.table, o.column, o.planet_mass, o.surface_pressure, o.log10)
            for o in s.outputs] == [
        (o.name, o.label, o.table, o.column, o.planet_mass, o.surface_pressure, o.log10)
        for o in SOBOL_OUTPUTS]
    # the design is solved where the outputs read it, as when the points were listed by hand
    assert s.points == ((1.0, 1.0), (4.0, 1.0), (10.0, 1.0), (0.5, 10.0))
    assert s.ceiling_pressures == (1.0,)
    # the records stored in the manifest give back the same outputs
    assert [spec_from_config(r) for r in s.config()["outputs"]] == list(s.outputs)


# --- parsing ---------------------------------------------------------------------------------


def test_unused_point_is_refused(tmp_path):
    # a point the default outputs do not read
    msg = refused(tmp_path, "[sobol]\nsamples = 4\npoints = [[6.0, 1.0]]\n", "sobol.points",
                  "[6, 1]", "used by no output", "[[sobol.outputs]]")
    assert "default outputs" in msg
    # with listed outputs, an extra point or ceiling pressure
    out = """
        [[sobol.outputs]]
        quantity = "launch_mass"
        planet_mass = 6.0
        surface_pressure = 1.0
        """
    refused(tmp_path, "[sobol]\nsamples = 4\npoints = [[6.0, 1.0], [2.0, 1.0]]\n" + out,
            "sobol.points", "[2, 1]", "used by no output")
    refused(tmp_path, "[sobol]\nsamples = 4\nceiling_pressures = [1.0]\n" + out,
            "sobol.ceiling_pressures", "1 bar", "used by no output")


def test_output_point_not_evaluated_is_refused(tmp_path):
    refused(tmp_path, """
        [sobol]
        samples = 4
        points = [[1.0, 1.0]]
        [[sobol.outputs]]
        quantity = "launch_mass"
        planet_mass = 6.0
        surface_pressure = 1.0
        """, "sobol.outputs[0]", "[6, 1]", "sobol.points")


@pytest.mark.parametrize("table,key,fragment", [
    ('quantity = "thrust"\nsurface_pressure = 1.0', "quantity", "not one of"),
    ('quantity = "ceiling"\nplanet_mass = 2.0\nsurface_pressure = 1.0', "planet_mass",
     "itself a planet mass"),
    ('quantity = "launch_mass"\nsurface_pressure = 1.0', "planet_mass", "missing"),
    ('quantity = "spacefaring"\nplanet_mass = 2.0\nsurface_pressure = 1.0\n'
     'transform = "log10"', "transform", "0 or 1"),
    ('quantity = "launch_mass"\nplanet_mass = 2.0\nsurface_pressure = 1.0\n'
     'transform = "ln"', "transform", "not one of"),
    ('quantity = "launch_mass"\nplanet_mass = 2.0\nsurface_pressure = 1.0\nclip = 5.0',
     "clip", 'needs nonfinite = "clip"'),
    ('quantity = "launch_mass"\nplanet_mass = 2.0\nsurface_pressure = 1.0\n'
     'nonfinite = "clip"', "nonfinite", "needs clip"),
    ('quantity = "launch_mass"\nplanet_mass = -2.0\nsurface_pressure = 1.0', "planet_mass",
     "non-positive"),
    ('quantity = "launch_mass"\nplanet_mass = 2.0\nsurface_pressure = 1.0\nlevel = 3',
     "level", "unknown key"),
])
def test_bad_output_tables_name_the_key(tmp_path, table, key, fragment):
    refused(tmp_path, "[sobol]\nsamples = 4\n[[sobol.outputs]]\n" + table + "\n",
            f"sobol.outputs[0].{key}", fragment)


def test_two_outputs_of_one_name_are_refused(tmp_path):
    one = ('[[sobol.outputs]]\nquantity = "engines"\nplanet_mass = 2.0\n'
           'surface_pressure = 1.0\n')
    refused(tmp_path, "[sobol]\nsamples = 4\n" + one + one, "sobol.outputs[1]",
            "engines_2ME_1bar", "also sobol.outputs[0]")
    ok = load_study(study_file(tmp_path, "[sobol]\nsamples = 4\n" + one
                               + one.replace("\n\n", "\n") + 'name = "second"\n'))
    assert [o.name for o in ok.sobol.outputs] == ["engines_2ME_1bar", "second"]


def test_nonfinite_rules_in_the_units_of_the_output(tmp_path):
    s = load_study(study_file(tmp_path, """
        [sobol]
        samples = 4
        [[sobol.outputs]]
        quantity = "launch_mass"
        planet_mass = 2.0
        surface_pressure = 1.0
        transform = "log10"
        nonfinite = "clip"
        clip = 1.0e12
        [[sobol.outputs]]
        quantity = "ceiling"
        surface_pressure = 0.5
        [[sobol.outputs]]
        quantity = "ceiling"
        surface_pressure = 2.0
        clip = 30.5
        [[sobol.outputs]]
        quantity = "delta_v"
        planet_mass = 2.0
        surface_pressure = 1.0
        [[sobol.outputs]]
        quantity = "floor"
        surface_pressure = 2.0
        """)).sobol
    assert [sobol_rule(o, 40.0) for o in s.outputs] == ["clip:12", "clip:40", "clip:30.5",
                                                        "error", "error"]
    assert s.points == ((2.0, 1.0),) and s.ceiling_pressures == (0.5, 2.0)
    assert s.outputs[-1].name == "floor_2bar" and s.outputs[-1].table == "ceilings"
    assert [o.label for o in s.outputs][:2] == [
        "log10 launch mass at 2 Earth masses, 1 bar [log10 kg]",
        "ceiling at 0.5 bar [Earth masses]"]


# --- a custom output analysed ----------------------------------------------------------------


CUSTOM = """
    [sobol]
    samples = 32

    [[sobol.outputs]]
    quantity = "launch_mass"
    planet_mass = 6.0
    surface_pressure = 1.0
    transform = "log10"

    [[sobol.outputs]]
    quantity = "engines"
    planet_mass = 6.0
    surface_pressure = 1.0

    [[sobol.outputs]]
    quantity = "drag_fraction"
    planet_mass = 0.5
    surface_pressure = 0.0
    transform = "log10"
    """


@pytest.fixture(scope="module")
def custom(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("custom")
    study = load_study(study_file(tmp, CUSTOM))
    out = tmp / "out"
    run_study(study, out, quiet=True)
    return study, out


def test_custom_output_against_salib_on_the_same_design(custom, tmp_path):
    from SALib.analyze import sobol as salib

    study, out = custom
    m = json.loads((out / "manifest.json").read_text())
    rec = m["runs"]["sobol"]
    assert [o["name"] for o in rec["outputs"]] == [
        "log10_launch_mass_6ME_1bar", "engines_6ME_1bar", "log10_drag_fraction_0.5ME_0bar"]
    assert rec["ceilings_per_sample"] == 0 and rec["points_per_sample"] == 2  # no ceiling search
    paths = build_report(out, tmp_path / "rep", figures=False, n_jobs=1, num_resamples=20)
    ind = pd.read_csv(tmp_path / "rep" / "tables" / "sobol_indices.csv")
    pts = load_run(out, "sobol", "points")
    problem = {"names": list(study.priors.sampled), "num_vars": study.priors.dimension}
    for name, column, log in (("log10_launch_mass_6ME_1bar", "launch_mass", True),
                              ("engines_6ME_1bar", "engines", False)):
        sel = pts[pts["planet_mass"] == 6.0].sort_values("sample")
        y = sel[column].to_numpy(dtype=float)
        assert y.size == 32 * (study.priors.dimension + 2) and np.all(y > 0)
        y = np.log10(y) if log else y
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref = salib.analyze(problem, y, calc_second_order=False, num_resamples=20, seed=1)
        got = ind[ind["output"] == name].set_index("parameter").loc[problem["names"]]
        np.testing.assert_allclose(got["S1"], ref["S1"], rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(got["ST"], ref["ST"], rtol=1e-10, atol=1e-12)
    # log10 of a zero drag share (no atmosphere) is -inf: that output is not analysed, and the
    # report says so and fails
    rules = pd.read_csv(tmp_path / "rep" / "tables" / "sobol_nonfinite.csv").set_index("output")
    assert rules.loc["log10_drag_fraction_0.5ME_0bar", "status"].startswith("not analysed")
    assert [f for f in paths["failures"] if "log10_drag_fraction_0.5ME_0bar" in f]
    md = paths["markdown"].read_text()
    assert "log10 launch mass at 6 Earth masses, 1 bar" in md


def test_report_of_an_output_that_cannot_be_analysed_exits_1(custom, tmp_path, capsys):
    _, out = custom
    status = cli_main(["report", str(out), "--out", str(tmp_path / "r"), "--no-figures",
                       "--n-jobs", "1", "--num-resamples", "10"])
    err = capsys.readouterr().err
    assert status == 1
    assert "section not computed: Sobol' output log10_drag_fraction_0.5ME_0bar not analysed" in err


# --- the sensitivity map's output and cap -----------------------------------------------------


GRID = """
    samples = 16
    planet_mass = [2.0, 12.0]
    surface_pressure = [1.0]
"""


def test_sensitivity_output_table_and_default_caps(tmp_path):
    def smap(body):
        return load_study(study_file(tmp_path, "[sensitivity_map]" + GRID + body)
                          ).sensitivity_map

    s = smap('[sensitivity_map.output]\nquantity = "launch_mass"\n')
    assert (s.output, s.log10, s.cap) == ("launch_mass", True, QUANTITIES["launch_mass"].cap)
    assert s.cap == 1.0e12
    s = smap('[sensitivity_map.output]\nquantity = "delta_v"\ntransform = "none"\n')
    assert (s.output, s.log10, s.cap) == ("delta_v", False, None)
    assert s.config()["cap"] is None
    s = smap('output = "engine_demand"\n')  # the short form keeps its default
    assert (s.output, s.log10, s.cap) == ("engine_demand", True, 1.0e6)
    s = smap('output = "launch_mass"\nlog10 = true\n')  # default cap per quantity
    assert s.cap == 1.0e12
    refused(tmp_path, "[sensitivity_map]" + GRID + 'cap = 5.0\n[sensitivity_map.output]\n'
            'quantity = "launch_mass"\n', "sensitivity_map.cap", "inside it")
    refused(tmp_path, "[sensitivity_map]" + GRID + '[sensitivity_map.output]\n'
            'quantity = "ceiling"\n', "sensitivity_map.output.quantity", "not one of")
    refused(tmp_path, "[sensitivity_map]" + GRID + '[sensitivity_map.output]\n'
            'quantity = "launch_mass"\nplanet_mass = 3.0\n',
            "sensitivity_map.output.planet_mass", "unknown key")


def test_out_of_range_rule():
    idx = np.array([-0.2, -0.05, 0.5, 1.05, 1.3, np.nan])
    conf = np.array([0.1, 0.1, 0.1, 0.1, 0.1, 0.1])
    assert out_of_range(idx, conf).tolist() == [True, False, False, False, True, False]


def test_a_wrong_cap_is_flagged(tmp_path):
    """A cap below most values: launch mass capped at 1e6 kg clips most finite values."""
    path = study_file(tmp_path, "[sensitivity_map]" + GRID + """
        [sensitivity_map.output]
        quantity = "launch_mass"
        transform = "log10"
        cap = 1.0e6
        """)
    out = tmp_path / "out"
    run_study(load_study(path), out, quiet=True)
    paths = build_report(out, figures=False, n_jobs=1, num_resamples=20)
    raw = load_run(out, "sensitivity_map", "points")["launch_mass"].to_numpy()
    n_clipped = int((np.isfinite(raw) & (raw > 1e6)).sum())
    assert n_clipped > raw.size / 4  # the heavy end of the grid is all above the cap
    md = paths["markdown"].read_text()
    summary = md.split("## Summary")[1].split("## Study settings")[0]
    assert (f"the cap of 1e6 kg clips {n_clipped} finite values of the launch mass"
            in summary)
    smap = pd.read_csv(out / "tables" / "sensitivity_map.csv")
    expect = (out_of_range(smap["S1"], smap["S1_conf"]) | out_of_range(smap["ST"], smap["ST_conf"]))
    assert smap["out_of_range"].tolist() == expect.tolist()
    dom = pd.read_csv(out / "tables" / "sensitivity_dominant.csv")
    assert dom["out_of_range"].sum() == smap.groupby(["planet_mass", "surface_pressure"])[
        "out_of_range"].any().sum()
    assert ("outside [-CI, 1 + CI]" in summary.split("Which assumption decides where")[1]) == (
        bool(expect.any()))
    # a cap above every finite value: nothing clipped, nothing said
    good = study_file(tmp_path, "[sensitivity_map]" + GRID + """
        [sensitivity_map.output]
        quantity = "launch_mass"
        """, "good.toml")
    run_study(load_study(good), tmp_path / "good", quiet=True)
    md = build_report(tmp_path / "good", figures=False, n_jobs=1, num_resamples=20
                      )["markdown"].read_text()
    assert "finite values of the launch mass" not in md
    assert "clipped at min(value, 1e12 kg) before the log10 (0 of " in md


def test_quantities_are_the_stored_columns():
    from sfuq.runner import CEILING_OUTPUTS, POINT_OUTPUTS

    points = {k for k, q in QUANTITIES.items() if q.table == "points"}
    assert points == set(POINT_OUTPUTS) - {"binding"}  # a category, not a number
    assert {k for k, q in QUANTITIES.items() if q.table == "ceilings"} == (
        set(CEILING_OUTPUTS) - {"ceiling_binding"})


def test_a_missing_engine_count_reads_as_infinite():
    """No vehicle: the stored count is NA, which the analyses read as +inf like the engine
    demand; the other outputs stay NaN there."""
    from sfuq.outputs import as_float

    counts = pd.array([3, None, 1, 0], dtype="Int32")
    np.testing.assert_array_equal(as_float("engines", counts), [3.0, np.inf, 1.0, 0.0])
    np.testing.assert_array_equal(as_float("engines", np.array([2.0, np.nan])), [2.0, np.inf])
    got = as_float("stages", counts)
    assert got[0] == 3.0 and np.isnan(got[1]) and got[3] == 0.0
    np.testing.assert_array_equal(as_float("delta_v", [1.5, np.nan]), [1.5, np.nan])
