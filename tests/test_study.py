"""Study files: the shipped smoke study and every validation error."""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest

from sfuq.errors import InputFileError
from sfuq.study import RUN_NAMES, load_study

ROOT = Path(__file__).resolve().parents[1]

BASE = """\
priors = "priors/default.toml"
seed = 0
"""
CEILING = """
[ceiling]
sampler = "lhs"
samples = 8
pressures = [1.0]
"""
SOBOL = """
[sobol]
samples = 4
points = [[1.0, 1.0]]
"""
MAP = """
[map]
samples = 4
planet_mass = [1.0, 2.0]
surface_pressure = {start = 0.0, stop = 2.0, num = 3}
"""


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    return tmp_path


def write(folder: Path, text: str, name: str = "s.toml") -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def test_smoke_study_loads():
    s = load_study(ROOT / "studies" / "smoke.toml")
    assert s.name == "smoke"
    # every run but planets (its own study)
    assert set(s.runs) == {"ceiling", "sobol", "map", "sensitivity_map", "frontier", "shapley"}
    assert s.priors.dimension == 8
    assert s.sobol.points == ((1.0, 1.0), (4.0, 1.0), (10.0, 1.0), (0.5, 10.0))
    assert len(s.map.planet_mass) == 12
    np.testing.assert_allclose(s.map.planet_mass[0], 0.1)
    np.testing.assert_allclose(s.map.planet_mass[-1], 20.0)
    # geometric spacing
    ratios = np.diff(np.log(s.map.planet_mass))
    np.testing.assert_allclose(ratios, ratios[0])


def test_defaults_and_name_from_stem(folder):
    s = load_study(write(folder, BASE + MAP, "mystudy.toml"))
    assert s.name == "mystudy"
    assert s.staging == "reliability"
    assert s.ceiling is None and s.sobol is None
    assert s.map.sampler == "sobol"
    assert s.map.surface_pressure == (0.0, 1.0, 2.0)
    assert s.execution.n_jobs == 1 and s.execution.backend == "loky"
    assert s.execution.chunk_size == 65536 and s.execution.scheduler == ""
    assert s.priors_path == (folder / "priors" / "default.toml").resolve()


def test_sobol_defaults_and_groups(folder):
    s = load_study(write(folder, BASE + """
        [sobol]
        samples = 8
        second_order = true
        groups = {isp = ["isp_upper", "isp_lower"]}
        """))
    assert s.sobol.ceiling_pressures == (1.0,)
    assert s.sobol.points == ()
    assert s.sobol.groups == {"isp": ("isp_upper", "isp_lower")}
    assert s.sobol.second_order is True


def test_with_samples_overrides_every_run(folder):
    s = load_study(write(folder, BASE + CEILING + SOBOL + MAP)).with_samples(2)
    assert [r.samples for r in s.runs.values()] == [2, 2, 2]


def test_analyses_are_read_strictly(folder):
    s = load_study(write(folder, BASE + SOBOL + '\n[analyses]\nn_boot = 100\nconf_level = 0.9\n'
                         'ceiling_clip = 30\nsobol_nonfinite = {log10_launch_mass_1ME_1bar = '
                         '"clip:9"}\n'))
    assert s.analyses == {"n_boot": 100, "conf_level": 0.9, "ceiling_clip": 30.0,
                          "sobol_nonfinite": {"log10_launch_mass_1ME_1bar": "clip:9"}}


@pytest.mark.parametrize("text,key,fragment", [
    ("bogus = 1", "analyses.bogus", "unknown key"),
    ("conf_levle = 0.9", "analyses.conf_levle", "conf_level (a number in (0, 1))"),
    ("conf_level = 1.5", "analyses.conf_level", "must be a number in (0, 1), got 1.5"),
    ("conf_level = \"high\"", "analyses.conf_level", "expected a finite number"),
    ("n_boot = 1", "analyses.n_boot", "must be an integer >= 2, got 1"),
    ("num_resamples = 2.5", "analyses.num_resamples", "expected an integer"),
    ("convergence_target = 0", "analyses.convergence_target", "a number in (0, 1]"),
    ("ceiling_clip = -3", "analyses.ceiling_clip", "a number > 0"),
    ("sobol_nonfinite = {ceiling_2bar = \"error\"}", "analyses.sobol_nonfinite.ceiling_2bar",
     "not an output of the [sobol] run"),
    ("sobol_nonfinite = {ceiling_1bar = \"clip\"}", "analyses.sobol_nonfinite.ceiling_1bar",
     "clip:<number>"),
])
def test_unknown_or_bad_analyses_keys_are_refused(folder, text, key, fragment):
    check(folder, BASE + SOBOL
          + f"\n[analyses]\n{text}\n", key, fragment)


# --- validation errors --------------------------------------------------------------------------


def check(folder, text, key, *fragments):
    path = write(folder, text, "bad.toml")
    with pytest.raises(InputFileError) as info:
        load_study(path)
    err = info.value
    msg = str(err)
    assert str(path) in msg
    if key is not None:
        assert err.key == key, msg
    for f in fragments:
        assert f in msg, msg
    return msg


def test_no_runs(folder):
    check(folder, BASE, None, "[ceiling], [sobol], [map]")


def test_unknown_top_key(folder):
    check(folder, BASE + "sed = 1\n" + MAP, "sed", "unknown key", "seed")


def test_unknown_run_key(folder):
    check(folder, BASE + CEILING.replace("samples = 8", "samples = 8\nsampels = 2"),
          "ceiling.sampels", "unknown key", "pressures")


def test_unknown_execution_key(folder):
    check(folder, BASE + MAP + "[execution]\nworkers = 2\n", "execution.workers", "n_jobs")


def test_missing_priors_key(folder):
    check(folder, "seed = 1\n" + MAP, "priors", "missing")


def test_missing_priors_file(folder):
    check(folder, BASE.replace("default.toml", "nope.toml") + MAP, "priors",
          "prior file not found")


def test_bad_prior_file_is_reported_by_name(folder):
    (folder / "priors" / "default.toml").write_text('[isp_upper]\ndist = "uniform"\n')
    with pytest.raises(InputFileError, match=r"default\.toml: isp_upper: missing argument"):
        load_study(write(folder, BASE + MAP))


def test_missing_seed(folder):
    check(folder, 'priors = "priors/default.toml"\n' + MAP, "seed", "missing")


@pytest.mark.parametrize("seed", ["1.5", '"1"', "-1", "true"])
def test_bad_seed(folder, seed):
    check(folder, BASE.replace("seed = 0", f"seed = {seed}") + MAP, "seed")


def test_bad_staging(folder):
    check(folder, BASE + 'staging = "optimal"\n' + MAP, "staging", "reliability, idealized")


def test_bad_name(folder):
    check(folder, BASE + 'name = "../x"\n' + MAP, "name", "directory name")


@pytest.mark.parametrize("value", ["0", "-4"])
def test_samples_below_one(folder, value):
    check(folder, BASE + CEILING.replace("samples = 8", f"samples = {value}"),
          "ceiling.samples", ">= 1")


def test_samples_wrong_type(folder):
    check(folder, BASE + CEILING.replace("samples = 8", 'samples = "8"'), "ceiling.samples",
          "expected an integer")


def test_missing_samples(folder):
    check(folder, BASE + "[map]\nplanet_mass = [1.0]\nsurface_pressure = [1.0]\n",
          "map.samples", "missing")


def test_bad_sampler(folder):
    check(folder, BASE + CEILING.replace('"lhs"', '"saltelli"'), "ceiling.sampler",
          "mc, lhs, sobol")


def test_empty_pressures(folder):
    check(folder, BASE + CEILING.replace("[1.0]", "[]"), "ceiling.pressures", "empty")


def test_negative_pressure(folder):
    check(folder, BASE + CEILING.replace("[1.0]", "[1.0, -0.5]"), "ceiling.pressures",
          "negative surface pressure")


def test_pressure_wrong_type(folder):
    check(folder, BASE + CEILING.replace("[1.0]", '["1 bar"]'), "ceiling.pressures",
          "expected a finite number")


def test_grid_with_no_points_list(folder):
    check(folder, BASE + MAP.replace("[1.0, 2.0]", "[]"), "map.planet_mass", "empty")


def test_grid_with_no_points_range(folder):
    check(folder, BASE + MAP.replace("num = 3", "num = 0"), "map.surface_pressure.num",
          "no points")


def test_non_positive_mass(folder):
    check(folder, BASE + MAP.replace("[1.0, 2.0]", "[0.0, 2.0]"), "map.planet_mass",
          "non-positive planet mass")


def test_non_positive_mass_in_range(folder):
    check(folder, BASE + MAP.replace("[1.0, 2.0]", "{start = -1.0, stop = 2.0, num = 4}"),
          "map.planet_mass.start", "non-positive planet mass")


def test_negative_pressure_in_range(folder):
    check(folder, BASE + MAP.replace("start = 0.0", "start = -1.0"),
          "map.surface_pressure.start", "negative surface pressure")


def test_log_grid_needs_positive_start(folder):
    check(folder, BASE + MAP.replace("num = 3}", 'num = 3, spacing = "log"}'),
          "map.surface_pressure.start", "log spacing")


def test_reversed_grid(folder):
    check(folder, BASE + MAP.replace("start = 0.0, stop = 2.0", "start = 2.0, stop = 1.0"),
          "map.surface_pressure.stop", "reversed")


def test_bad_spacing(folder):
    check(folder, BASE + MAP.replace("num = 3}", 'num = 3, spacing = "cubic"}'),
          "map.surface_pressure.spacing", "linear, log")


def test_grid_unknown_key(folder):
    check(folder, BASE + MAP.replace("num = 3}", "num = 3, step = 1}"),
          "map.surface_pressure.step", "unknown key")


def test_grid_wrong_type(folder):
    check(folder, BASE + MAP.replace("[1.0, 2.0]", "5.0"), "map.planet_mass",
          "a list or a table")


def test_sobol_bad_point(folder):
    check(folder, BASE + SOBOL.replace("[[1.0, 1.0]]", "[[1.0]]"), "sobol.points",
          "[planet mass, pressure]")


def test_sobol_point_non_positive_mass(folder):
    check(folder, BASE + SOBOL.replace("[[1.0, 1.0]]", "[[0.0, 1.0]]"), "sobol.points",
          "non-positive planet mass")


def test_sobol_nothing_to_evaluate(folder):
    check(folder, BASE + SOBOL.replace("points = [[1.0, 1.0]]",
                                       "points = []\nceiling_pressures = []"),
          "sobol.points", "nothing to evaluate")


def test_sobol_second_order_type(folder):
    check(folder, BASE + SOBOL + "second_order = 1\n", "sobol.second_order", "true or false")


def test_sobol_group_unknown_parameter(folder):
    check(folder, BASE + SOBOL + 'groups = {g = ["payload_mass"]}\n', "sobol.groups.g",
          "not a sampled parameter")


def test_sobol_group_duplicate(folder):
    check(folder, BASE + SOBOL + 'groups = {a = ["isp_upper"], b = ["isp_upper"]}\n',
          "sobol.groups.b", "already in group 'a'")


def test_sobol_needs_sampled_parameters(folder):
    shutil.copy(ROOT / "priors" / "paper.toml", folder / "priors" / "default.toml")
    check(folder, BASE + SOBOL, "sobol", "nothing to analyze")


@pytest.mark.parametrize(("line", "key", "frag"), [
    ("n_jobs = 0", "execution.n_jobs", "-1"),
    ('backend = "ray"', "execution.backend", "loky, dask, threads"),
    ("chunk_size = 0", "execution.chunk_size", ">= 1"),
    ("scheduler = 5", "execution.scheduler", "a string"),
])
def test_bad_execution(folder, line, key, frag):
    check(folder, BASE + MAP + f"[execution]\n{line}\n", key, frag)


def test_analyses_must_be_a_table(folder):
    check(folder, BASE + "analyses = 3\n" + MAP, "analyses", "expected a table")


def test_run_must_be_a_table(folder):
    check(folder, BASE + "map = 3\n", "map", "expected a table")


def test_bad_toml(folder):
    check(folder, BASE + "[map\n", None, "not valid TOML")


def test_missing_file(folder):
    with pytest.raises(InputFileError, match="study file not found"):
        load_study(folder / "nothing.toml")


# --- [sensitivity_map] --------------------------------------------------------------------------

SMAP = """
[sensitivity_map]
samples = 8
planet_mass = {start = 0.5, stop = 20.0, num = 4, spacing = "log"}
surface_pressure = [0.1, 10.0]
"""


def test_sensitivity_map_defaults(folder):
    s = load_study(write(folder, BASE + SMAP))
    sm = s.sensitivity_map
    assert list(s.runs) == ["sensitivity_map"]
    # appended after the first three, and later runs after it: the others keep their seeds
    assert RUN_NAMES[:4] == ("ceiling", "sobol", "map", "sensitivity_map")
    assert (sm.samples, sm.output, sm.log10, sm.cap, sm.sampler) == (
        8, "engine_demand", True, 1.0e6, "saltelli")
    np.testing.assert_allclose([sm.planet_mass[0], sm.planet_mass[-1]], [0.5, 20.0])
    assert sm.surface_pressure == (0.1, 10.0)
    assert s.config()["runs"]["sensitivity_map"]["cap"] == 1.0e6
    assert s.with_samples(2).sensitivity_map.samples == 2


def test_sensitivity_map_options(folder):
    s = load_study(write(folder, BASE + SMAP + 'output = "launch_mass"\nlog10 = false\n'
                         "cap = 1e9\n"))
    assert (s.sensitivity_map.output, s.sensitivity_map.log10, s.sensitivity_map.cap) == (
        "launch_mass", False, 1e9)


@pytest.mark.parametrize(("extra", "key", "frag"), [
    ("sampler = 'sobol'\n", "sensitivity_map.sampler", "unknown key"),
    ('output = "binding"\n', "sensitivity_map.output", "engine_demand"),
    ("log10 = 1\n", "sensitivity_map.log10", "true or false"),
    ("cap = 0\n", "sensitivity_map.cap", "> 0"),
    ("cap = inf\n", "sensitivity_map.cap", "finite number"),
    ("samples = 0\n", "sensitivity_map.samples", ">= 1"),
])
def test_sensitivity_map_validation(folder, extra, key, frag):
    text = BASE + SMAP
    if extra.startswith("samples"):
        text = text.replace("samples = 8\n", "")
    check(folder, text + extra, key, frag)


def test_sensitivity_map_needs_a_grid_and_sampled_parameters(folder):
    check(folder, BASE + "[sensitivity_map]\nsamples = 4\nsurface_pressure = [1.0]\n",
          "sensitivity_map.planet_mass", "missing")
    shutil.copy(ROOT / "priors" / "paper.toml", folder / "priors" / "default.toml")
    check(folder, BASE + SMAP, "sensitivity_map", "nothing to analyze")


# --- correlated priors ------------------------------------------------------------------------


@pytest.mark.parametrize("run", ["sobol", "sensitivity_map"])
def test_saltelli_runs_refuse_correlated_priors(folder, run):
    shutil.copy(ROOT / "priors" / "correlated.toml", folder / "priors" / "correlated.toml")
    base = BASE.replace("default.toml", "correlated.toml")
    body = SOBOL if run == "sobol" else SMAP
    msg = check(folder, base + body, run, "correlated.toml",
                "isp_lower ~ pump_pressure_rise", "assume independent inputs", "[shapley]")
    assert len(msg.splitlines()) == 1
    # the sample-based runs take correlated priors, and Saltelli runs take independent ones
    s = load_study(write(folder, base + CEILING + MAP))
    assert s.priors.correlated and set(s.runs) == {"ceiling", "map"}
    assert load_study(write(folder, BASE + body)).priors.correlation is None
