"""Hostile input files and values through the command line: exit status 2, one line, no traceback.

test_priors.py and test_study.py check the loaders' exceptions (InputFileError with file and
key); here every broken file goes through ``sfuq.cli.main`` (``sfuq priors check`` or
``sfuq run``), and the one line on stderr must name the file, the key and the problem.
"""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import pytest

from sfuq import cli

ROOT = Path(__file__).resolve().parents[1]

GOOD_PRIOR = """\
[isp_upper]
dist = "uniform"
low = 420.0
high = 465.0
unit = "s"
source = "test"
"""


def prior(**changes) -> str:
    """GOOD_PRIOR with some lines replaced (value None drops the key)."""
    lines = []
    for line in GOOD_PRIOR.splitlines():
        key = line.split(" = ")[0]
        if key in changes:
            if changes[key] is not None:
                lines.append(f"{key} = {changes[key]}")
        else:
            lines.append(line)
    return "\n".join(lines) + "\n"


def run_cli(argv, capsys) -> tuple[int, str]:
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as exc:  # argparse
        status = exc.code
    cap = capsys.readouterr()
    return status, cap.err


def assert_one_line(err: str, *fragments: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1, err
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


# --- prior files: sfuq priors check FILE -------------------------------------------------------

BROKEN_PRIORS = {
    # name: (file text, key named in the message, problem fragment)
    "malformed_toml": ("[isp_upper\ndist = 'uniform'\n", None, "not valid TOML"),
    "duplicate_key": (GOOD_PRIOR + "low = 430.0\n", None, "not valid TOML"),
    "wrong_type_string": (prior(low='"420"'), "isp_upper.low", "expected a number"),
    "wrong_type_bool": (prior(high="true"), "isp_upper.high", "expected a number"),
    "wrong_type_table": ("isp_upper = 450.0\n", "isp_upper", "expected a table"),
    "missing_argument": (prior(high=None), "isp_upper", "missing argument(s) high"),
    "missing_dist": (prior(dist=None), "isp_upper", "missing 'dist'"),
    "missing_unit": (prior(unit=None), "isp_upper", "unit"),
    "missing_source": (prior(source=None), "isp_upper", "missing 'source'"),
    "unknown_parameter": (GOOD_PRIOR.replace("[isp_upper]", "[isp_uper]"), "isp_uper",
                          "unknown parameter"),
    "unknown_argument": (prior(high="465.0\nmode = 450.0"), "isp_upper",
                         "unexpected argument(s) mode"),
    "unknown_distribution": (prior(dist='"gamma"'), "isp_upper",
                             "unknown distribution 'gamma'"),
    "reversed_bounds": (prior(low="465.0", high="420.0"), "isp_upper", "reversed bounds"),
    "zero_width": (prior(low="450.0", high="450.0"), "isp_upper", "empty bounds"),
    "zero_width_loguniform": (prior(dist='"loguniform"', low="450.0", high="450.0"),
                              "isp_upper", "empty bounds"),
    "negative_scale_truncnorm": (
        prior(dist='"truncnorm"', low="400.0\nmean = 450.0\nstd = -5.0"), "isp_upper",
        "non-positive"),
    "negative_scale_lognormal": (
        '[payload_mass]\ndist = "lognormal"\nmedian = 1000.0\nsigma = -0.5\nunit = "kg"\n'
        'source = "t"\n', "payload_mass", "non-positive"),
    "nan_bound": (prior(high="nan"), "isp_upper", ""),
    "inf_bound": (prior(high="inf"), "isp_upper", ""),
    "support_leaves_domain": (
        '[thrust_to_weight]\ndist = "uniform"\nlow = 0.9\nhigh = 2.0\nunit = "-"\n'
        'source = "t"\n', "thrust_to_weight", "leaves the physical domain (1, inf)"),
    "support_reaches_open_bound": (
        '[structural_fraction]\ndist = "uniform"\nlow = 0.5\nhigh = 1.0\nunit = "-"\n'
        'source = "t"\n', "structural_fraction", "(0, 1)"),
    "unbounded_normal": ('[isp_upper]\ndist = "normal"\nmean = 450.0\nstd = 5.0\nunit = "s"\n'
                         'source = "t"\n', "isp_upper", "truncnorm"),
    "fixed_outside_domain": ('[pump_efficiency]\ndist = "fixed"\nvalue = 1.5\nunit = "-"\n'
                             'source = "t"\n', "pump_efficiency", "outside the domain"),
    "fixed_non_integer_count": ('[max_stages]\ndist = "fixed"\nvalue = 2.5\nunit = "-"\n'
                                'source = "t"\n', "max_stages", ""),
    "wrong_unit": (prior(unit='"ms"'), "isp_upper.unit", "'s'"),
    "empty_file": ("# nothing here\n", None, "no parameters"),
}


@pytest.mark.parametrize("case", sorted(BROKEN_PRIORS))
def test_broken_prior_file_exits_2_with_one_line(tmp_path, capsys, case):
    text, key, problem = BROKEN_PRIORS[case]
    path = tmp_path / f"{case}.toml"
    path.write_text(text)
    status, err = run_cli(["priors", "check", path], capsys)
    assert status == 2, err
    line = assert_one_line(err, str(path), problem)
    assert line.startswith("sfuq priors: error: ")
    if key is not None:
        assert f": {key}: " in line or f" {key}" in line, line


def test_prior_file_that_does_not_exist_or_is_a_directory(tmp_path, capsys):
    status, err = run_cli(["priors", "check", tmp_path / "nope.toml"], capsys)
    assert status == 2
    assert_one_line(err, str(tmp_path / "nope.toml"), "not found")
    status, err = run_cli(["priors", "check", tmp_path], capsys)
    assert status == 2
    assert_one_line(err, str(tmp_path), "is a directory, not a prior file")


@pytest.mark.parametrize("command", ["priors", "run"])
def test_binary_file_names_the_file(tmp_path, capsys, command):
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\xff\xfe[isp\x00")
    argv = ["priors", "check", path] if command == "priors" else ["run", path]
    status, err = run_cli(argv, capsys)
    assert status == 2
    assert_one_line(err, str(path))


# --- study files: sfuq run STUDY -----------------------------------------------------------

STUDY = """\
priors = "priors/default.toml"
seed = 1

[map]
samples = 2
planet_mass = [1.0, 2.0]
surface_pressure = {start = 0.0, stop = 2.0, num = 3}
"""

BROKEN_STUDIES = {
    "malformed_toml": (STUDY + "[map\n", None, "not valid TOML"),
    "wrong_type_seed": (STUDY.replace("seed = 1", 'seed = "1"'), "seed", "expected an integer"),
    "wrong_type_samples": (STUDY.replace("samples = 2", "samples = 2.5"), "map.samples",
                           "expected an integer"),
    "wrong_type_grid": (STUDY.replace("[1.0, 2.0]", '"1-2"'), "map.planet_mass",
                        "a list or a table"),
    "wrong_type_pressure": (STUDY.replace("[1.0, 2.0]", '[1.0, "two"]'), "map.planet_mass",
                            "expected a finite number"),
    "missing_seed": (STUDY.replace("seed = 1\n", ""), "seed", "missing"),
    "missing_samples": (STUDY.replace("samples = 2\n", ""), "map.samples", "missing"),
    "missing_priors_key": (STUDY.replace('priors = "priors/default.toml"\n', ""), "priors",
                           "missing"),
    "unknown_top_key": ("colour = 1\n" + STUDY, "colour", "unknown key"),
    "unknown_run_key": (STUDY.replace("samples = 2", "samples = 2\nsampels = 3"),
                        "map.sampels", "unknown key"),
    "unknown_run": (STUDY + "[maps]\nsamples = 2\n", "maps", "unknown key"),
    "unknown_sampler": (STUDY.replace("samples = 2", 'samples = 2\nsampler = "halton"'),
                        "map.sampler", "'halton' is not one of"),
    "grid_no_points_range": (STUDY.replace("num = 3", "num = 0"), "map.surface_pressure.num",
                             "no points"),
    "grid_no_points_list": (STUDY.replace("[1.0, 2.0]", "[]"), "map.planet_mass", "empty"),
    "grid_reversed": (STUDY.replace("start = 0.0, stop = 2.0", "start = 2.0, stop = 0.5"),
                      "map.surface_pressure.stop", "reversed"),
    "grid_negative_pressure": (STUDY.replace("start = 0.0", "start = -1.0"),
                               "map.surface_pressure.start", "negative surface pressure"),
    "grid_zero_mass": (STUDY.replace("[1.0, 2.0]", "[0.0, 2.0]"), "map.planet_mass",
                       "non-positive planet mass"),
    "grid_nan": (STUDY.replace("[1.0, 2.0]", "[nan, 2.0]"), "map.planet_mass",
                 "expected a finite number"),
    "grid_inf": (STUDY.replace("stop = 2.0", "stop = inf"), "map.surface_pressure.stop",
                 "expected a finite number"),
    "negative_samples": (STUDY.replace("samples = 2", "samples = -2"), "map.samples", ">= 1"),
    "negative_seed": (STUDY.replace("seed = 1", "seed = -1"), "seed", ">= 0"),
    "no_runs": (STUDY[: STUDY.index("[map]")], None, "no runs"),
    "missing_priors_file": (STUDY.replace("default.toml", "missing.toml"), "priors",
                            "prior file not found"),
    "bad_execution": (STUDY + "[execution]\nn_jobs = 0\n", "execution.n_jobs", "-1"),
    "bad_backend": (STUDY + '[execution]\nbackend = "mpi"\n', "execution.backend", "loky, dask"),
    "bad_staging": (STUDY.replace("seed = 1", 'seed = 1\nstaging = "best"'), "staging",
                    "reliability, idealized"),
    "bad_name": (STUDY.replace("seed = 1", 'seed = 1\nname = "a/b"'), "name", "directory name"),
}


@pytest.fixture
def folder(tmp_path):
    (tmp_path / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    return tmp_path


@pytest.mark.parametrize("case", sorted(BROKEN_STUDIES))
def test_broken_study_file_exits_2_with_one_line(folder, capsys, case):
    text, key, problem = BROKEN_STUDIES[case]
    path = folder / f"{case}.toml"
    path.write_text(textwrap.dedent(text))
    out = folder / "out"
    status, err = run_cli(["run", path, "--out", out, "--quiet"], capsys)
    assert status == 2, err
    line = assert_one_line(err, str(path), problem)
    assert line.startswith("sfuq run: error: ")
    if key is not None:
        assert f": {key}: " in line, line
    assert not out.exists()  # a broken study writes nothing


def test_study_pointing_to_a_broken_prior_file_names_the_prior_file(folder, capsys):
    bad = folder / "priors" / "default.toml"
    bad.write_text(prior(low="465.0", high="420.0"))
    path = folder / "s.toml"
    path.write_text(STUDY)
    status, err = run_cli(["run", path, "--out", folder / "out"], capsys)
    assert status == 2
    assert_one_line(err, str(bad), "isp_upper", "reversed bounds")


def test_study_that_does_not_exist(folder, capsys):
    status, err = run_cli(["run", folder / "none.toml"], capsys)
    assert status == 2
    assert_one_line(err, str(folder / "none.toml"), "study file not found")


# --- hostile values on the command line ----------------------------------------------------------


@pytest.mark.parametrize(("argv", "fragment"), [
    (["solve", "--mass", "nan"], "planet_mass must lie in"),
    (["solve", "--mass", "-1"], "planet_mass must lie in"),
    (["solve", "--mass", "inf"], "planet_mass must lie in"),
    (["solve", "--pressure", "-0.5"], "surface_pressure must lie in"),
    (["solve", "--mass", "heavy"], "invalid float value: 'heavy'"),
    (["solve", "--set", "thrust_to_weight=1.0"], "thrust_to_weight must lie in (1, inf)"),
    (["solve", "--set", "structural_fraction=nan"], "structural_fraction must lie in"),
    (["solve", "--set", "max_stages=2.5"], "max_stages must lie in"),
    (["solve", "--set", "stage_reliability=1.5"], "stage_reliability must lie in (0, 1]"),
    (["solve", "--set", "warp_factor=9"], "warp_factor"),
    (["solve", "--set", "isp_upper"], "isp_upper"),
    (["solve", "--staging", "best"], "invalid choice: 'best'"),
])
def test_hostile_solve_values_exit_2(capsys, argv, fragment):
    status, err = run_cli(argv, capsys)
    assert status == 2, err
    assert "Traceback" not in err
    assert fragment in err.strip().splitlines()[-1], err


# --- bad arguments of the Python API ---------------------------------------------------------

def _api_cases():
    """(call, fragments): each call gets a bad argument; the message must name it and say what
    is allowed."""
    import numpy as np

    from sfuq.measurements import Measurement
    from sfuq.paper import check_match
    from sfuq.priors import load_priors
    from sfuq.priors.copula import GaussianCopula, iman_conover
    from sfuq.results import load_run
    from sfuq.sampling import sample
    from sfuq.stats.shapley import shapley_design

    default = load_priors(ROOT / "priors" / "default.toml")
    paper = load_priors(ROOT / "priors" / "paper.toml")  # every parameter fixed
    correlated = load_priors(ROOT / "priors" / "correlated.toml")
    cop = GaussianCopula(np.eye(3))
    return [
        (lambda: GaussianCopula(np.ones((2, 3))), ("corr", "square", "(2, 3)")),
        (lambda: GaussianCopula([[1.0, np.nan], [np.nan, 1.0]]), ("corr", "finite", "2 NaN")),
        (lambda: GaussianCopula([[1.0, 0.2], [0.3, 1.0]]), ("corr", "symmetric", "0.2", "0.3")),
        (lambda: GaussianCopula([[2.0, 0.0], [0.0, 1.0]]), ("corr", "unit diagonal", "[0, 0]")),
        (lambda: GaussianCopula(np.ones((2, 2))), ("corr", "positive definite", "> 1e-08")),
        (lambda: GaussianCopula("abc"), ("corr", "square matrix of numbers")),
        (lambda: GaussianCopula(np.eye(2), ppfs=[abs]), ("ppfs", "1 marginal", "2 variables")),
        (lambda: GaussianCopula(np.eye(2), names=("a",)), ("names", "1 names", "2 variables")),
        (lambda: cop.conditional([0, 1], [1]), ("free", "given", "overlap", "disjoint")),
        (lambda: cop.conditional([0, 5], [1]), ("free", "0 .. 2", "[0, 5]")),
        (lambda: iman_conover(np.ones(4), np.eye(2)), ("x", "(n, d)", "(4,)")),
        (lambda: iman_conover(np.ones((5, 4)), np.eye(3)), ("corr", "4 columns", "(4, 4)")),
        (lambda: Measurement(0.0), ("value", "> 0", "0.0")),
        (lambda: Measurement(1.0, -0.1), ("err_plus", ">= 0", "-0.1")),
        (lambda: Measurement(1.0, 0.1, float("nan")), ("err_minus", "finite", "nan")),
        (lambda: Measurement("1"), ("value", "finite and > 0", "'1'")),
        (lambda: default.ppf(np.ones((3, 2))), ("unit", "(n, 8)", "(3, 2)")),
        (lambda: load_run(ROOT, "map", "point"), ("table", "points, ceilings, planets",
                                                  "'point'")),
        (lambda: check_match(1.0, 1.0, "near"), ("rule", "decimals, sigfigs", "'near'")),
        (lambda: check_match(1.0, 1.0, "range", 1), ("'range'", "needs low and high")),
        (lambda: sample(default, 0), ("n", "positive integer (>= 1)", "0")),
        (lambda: sample(default, 8, "halton"), ("method", "'halton'", "mc, lhs, sobol")),
        (lambda: sample(paper, 8, "saltelli"), ("d", "at least one sampled parameter")),
        (lambda: sample(correlated, 8, "saltelli"), ("'saltelli'", "correlated.toml",
                                                     "Shapley")),
        (lambda: shapley_design(cop, 0), ("n_perm", ">= 1", "0")),
        (lambda: shapley_design(cop, "all"), ("n_perm", "'exact'", "'all'")),
        (lambda: shapley_design(cop, 4, n_inner=1), ("n_inner", ">= 2", "1")),
        (lambda: shapley_design(cop, "exact", orderings=[[0, 1, 2]]),
         ("orderings", "random orderings", "'exact'")),
        (lambda: shapley_design(cop, 2, orderings=[[0, 1, 1], [2, 1, 0]]),
         ("orderings", "(2, 3)", "0 .. 2")),
        (lambda: shapley_design(GaussianCopula(np.eye(13)), "exact"),
         ("exact variant", "d = 13", "at most d = 12")),
        (lambda: shapley_design(paper, 4), ("dist", "at least one sampled parameter",
                                            "paper.toml")),
    ]


def test_bad_api_arguments_raise_a_domain_error_naming_them():
    """A bad argument of the API is the user's to fix: an SfuqError (a DomainError, still a
    ValueError for callers that catch that) on one line naming the argument and what it may
    be, never a plain ValueError that the command line would report as a bug."""
    from sfuq.errors import DomainError

    for call, fragments in _api_cases():
        with pytest.raises(DomainError) as err:
            call()
        assert isinstance(err.value, ValueError), fragments
        assert_one_line(str(err.value), *fragments)
