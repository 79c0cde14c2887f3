"""Hostile paths, sizes and options through the command line: exit status 2 with one line
naming the file (or the option) and the key, before anything is read, allocated or written.

test_hostile_inputs.py covers broken contents of prior and study files; this module covers the
paths a user gives (symlink loops, dangling links, missing directories, permissions, devices,
``extends`` chains), sizes refused before anything of that size exists (frontier axes, map
grids, catalogs, sample matrices), the options a study file and a command line share (one rule
each, :data:`sfuq.conventions.RULES`) and extreme but valid values of ``sfuq solve``. Every
case runs in ``tmp_path`` and checks that nothing there was created or changed.
"""

from __future__ import annotations

import os
import shutil
import tracemalloc
import warnings
from pathlib import Path

import pytest

from sfuq.conventions import RULES

ROOT = Path(__file__).resolve().parents[1]


def tree(root: Path) -> dict[str, tuple[int, int]]:
    """Every entry under ``root`` (links not followed) with its size and mtime [ns]."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            st = p.lstat()
            out[str(p.relative_to(root))] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture
def folder(tmp_path, monkeypatch):
    """A working directory with the default priors and the known-planets catalog."""
    (tmp_path / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    (tmp_path / "planets").mkdir()
    shutil.copy(ROOT / "planets" / "known.csv", tmp_path / "planets" / "known.csv")
    monkeypatch.chdir(tmp_path)
    return tmp_path


@pytest.fixture
def refused(folder, sfuq_cli):
    """``refused(argv, *fragments) -> line``: run the command line in ``folder``, assert exit
    status 2, one line holding every fragment, and nothing created or changed in ``folder``."""

    def check(argv, *fragments):
        before = tree(folder)
        status, _, err = sfuq_cli(argv)
        assert status == 2, err
        line = sfuq_cli.one_line(err)
        for f in fragments:
            assert str(f) in line, (f, line)
        assert "internal error" not in line
        assert tree(folder) == before, "a refused command created or changed files"
        return line

    return check


def study(text: str, name: str = "s.toml", priors: str = "priors/default.toml") -> str:
    """A study file's text: ``priors``, ``seed`` and then ``text``."""
    return f'priors = "{priors}"\nseed = 1\n{text}'


MAP = '[map]\nsamples = 2\nplanet_mass = [1.0]\nsurface_pressure = [1.0]\n'


# --- paths: one resolver for prior files, study files, extends and catalogs -------------------

def test_symlink_loop_as_a_prior_file(folder, refused):
    os.symlink("b.toml", folder / "a.toml")
    os.symlink("a.toml", folder / "b.toml")
    refused(["priors", "check", "a.toml"], "a.toml: ", "symlink loop")
    refused(["solve", "--priors", "a.toml"], "a.toml: ", "symlink loop")


def test_symlink_loop_named_by_a_study_an_extends_and_a_catalog(folder, refused):
    os.symlink("loop2", folder / "loop1")
    os.symlink("loop1", folder / "loop2")
    (folder / "s.toml").write_text(study(MAP, priors="loop1"))
    refused(["run", "s.toml", "--out", "out"], "s.toml: priors: loop1: ", "symlink loop",
            str(folder / "loop1"))
    (folder / "child.toml").write_text('extends = "loop1"\n')
    refused(["priors", "check", "child.toml"], "child.toml: extends: loop1: ", "symlink loop")
    (folder / "p.toml").write_text(study('[planets]\ncatalog = "loop1"\nsamples = 8\n'))
    refused(["run", "p.toml", "--out", "out"], "p.toml: planets.catalog: loop1: ",
            "symlink loop")


@pytest.mark.parametrize(("make", "given", "fragment"), [
    (lambda d: os.symlink("gone.toml", d / "dangling.toml"), "dangling.toml",
     "is a symlink to gone.toml, which does not exist"),
    (lambda d: None, "no/such/dir/p.toml", "the directory no/such/dir does not exist"),
    (lambda d: None, "priors/default.toml/p.toml", "a component of the path is a file"),
    (lambda d: (d / "adir.toml").mkdir(), "adir.toml", "is a directory, not a prior file"),
    (lambda d: os.mkfifo(d / "fifo.toml"), "fifo.toml", "not a regular file"),
    (lambda d: None, "/dev/zero", "not a regular file"),
])
def test_unusable_prior_paths(folder, refused, make, given, fragment):
    make(folder)
    refused(["priors", "check", given], f"{given}: ", fragment)
    # the same path written in a study file names the study, the key and the path
    (folder / "s.toml").write_text(study(MAP, priors=given))
    refused(["run", "s.toml", "--out", "out"], "s.toml: priors: ", fragment)


def test_permission_denied_names_the_file(folder, refused, monkeypatch):
    """A file this user may not read (simulated: the tests may run as root, who may read
    anything) is a user error naming the file, not an internal error."""
    import types

    import sfuq.inputfiles as inputfiles

    def stat(path, *args, **kwargs):
        if Path(path).name == "secret.toml":
            raise PermissionError(13, "Permission denied", str(path))
        return os.stat(path, *args, **kwargs)

    shutil.copy(folder / "priors" / "default.toml", folder / "secret.toml")
    # the resolver's view of the system only: os itself is left alone
    monkeypatch.setattr(inputfiles, "os", types.SimpleNamespace(**{**vars(os), "stat": stat}))
    refused(["priors", "check", "secret.toml"], "secret.toml: permission denied")
    (folder / "s.toml").write_text(study(MAP, priors="secret.toml"))
    refused(["run", "s.toml", "--out", "out"], "s.toml: priors: secret.toml: ",
            "permission denied")


@pytest.mark.skipif(os.geteuid() == 0, reason="root may read a file of mode 000")
def test_unreadable_file_names_the_file(folder, refused):
    path = folder / "secret.toml"
    shutil.copy(folder / "priors" / "default.toml", path)
    path.chmod(0)
    try:
        refused(["priors", "check", path], f"{path}: permission denied")
    finally:
        path.chmod(0o644)


def test_oversized_study_file_is_refused_before_it_is_read(folder, refused):
    from sfuq.inputfiles import MAX_TEXT_BYTES

    path = folder / "big.toml"
    with open(path, "wb") as fh:  # sparse: no 16 MiB written
        fh.truncate(MAX_TEXT_BYTES + 1)
    refused(["run", "big.toml", "--out", "out"], "big.toml: larger than 16 MiB")


def _chain(folder: Path, files: int) -> Path:
    """``files`` prior files, f0 extending f1 ... extending the last, a full prior file."""
    d = folder / "chain"
    d.mkdir()
    shutil.copy(folder / "priors" / "default.toml", d / f"f{files - 1}.toml")
    for i in range(files - 1):
        (d / f"f{i}.toml").write_text(f'extends = "f{i + 1}.toml"\n')
    return d


def test_extends_chain_of_1200_files_is_refused_at_the_limit(folder, refused):
    from sfuq.priors import MAX_EXTENDS

    assert MAX_EXTENDS == 64
    d = _chain(folder, 1200)
    refused(["priors", "check", d / "f0.toml"], f"{d / 'f63.toml'}: extends: ",
            "longer than 64 files", f"it starts at {d / 'f0.toml'}")


def test_extends_chain_of_64_files_is_read(folder, sfuq_cli):
    from sfuq.priors import load_priors

    d = _chain(folder, 64)
    priors = load_priors(d / "f0.toml")
    assert len(priors.chain) == 64
    assert priors.chain[-1] == (d / "f63.toml").resolve()
    status, out, err = sfuq_cli(["priors", "check", d / "f0.toml"])
    assert status == 0, err


def test_extends_cycle_is_still_named(folder, refused):
    (folder / "a.toml").write_text('extends = "b.toml"\n')
    (folder / "b.toml").write_text('extends = "a.toml"\n')
    refused(["priors", "check", "a.toml"], "b.toml: extends: ", "cycle: a.toml -> b.toml -> "
            "a.toml")


# --- sizes, checked before anything of that size exists -----------------------------------

def refused_small(refused, argv, *fragments, peak: int = 256 << 20) -> str:
    """``refused`` with the peak of the memory Python and numpy allocated during the call
    below ``peak`` [bytes] (the sizes refused here would take gigabytes): the size was
    refused before anything of that size existed."""
    import sfuq.commands.run_command  # noqa: F401 - imported before tracing: modules are not the
    import sfuq.commands.solve_command  # noqa: F401 - allocations measured
    import sfuq.probability  # noqa: F401
    import sfuq.runner  # noqa: F401

    tracemalloc.start()
    try:
        line = refused(argv, *fragments)
        _, top = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert top < peak, f"{top / 2**20:.0f} MiB allocated before the refusal"
    return line


FRONTIER = """\
[frontier]
x = {{parameter = "isp_lower", start = 250.0, stop = 490.0, num = {nx}}}
y = {{parameter = "structural_fraction", {y}}}
pressures = [1.0]
{extra}"""


def test_frontier_axis_of_a_billion_values_is_refused_before_allocation(folder, refused):
    (folder / "s.toml").write_text(study(FRONTIER.format(
        nx=10**9, y="values = [0.06, 0.10, 0.14]", extra="")))
    line = refused_small(refused, ["run", "s.toml", "--out", "out"], "s.toml: frontier.x.num: ",
                         "1000000000 (frontier.x.num) x 3 (frontier.y.values)",
                         "lower frontier.x.num")
    assert "frontier.samples" not in line


def test_frontier_grid_names_the_keys_in_the_file(folder, refused):
    (folder / "s.toml").write_text(study(FRONTIER.format(
        nx=31623, y="start = 0.05, stop = 0.2, num = 31623", extra="")))
    line = refused_small(refused, ["run", "s.toml", "--out", "out"], "s.toml: frontier.x.num: ",
                         "31623 (frontier.x.num) x 31623 (frontier.y.num) = 1000014129 rows")
    assert "frontier.samples" not in line
    (folder / "s.toml").write_text(study(FRONTIER.format(
        nx=3, y="values = [0.06, 0.10]", extra='others = "priors"\nsamples_per_point = '
        '100000000\n')))
    refused_small(refused, ["run", "s.toml", "--out", "out"],
                  "s.toml: frontier.samples_per_point: ", "lower frontier.samples_per_point")


def test_frontiers_too_large_together_name_the_frontier_table(folder, refused):
    one = ('[[frontier]]\nname = "{n}"\nx = {{parameter = "isp_lower", start = 250.0, '
           'stop = 490.0, num = 5000}}\ny = {{parameter = "structural_fraction", start = 0.05, '
           'stop = 0.2, num = 4000}}\npressures = [1.0]\n')
    (folder / "s.toml").write_text(study(one.format(n="a") + one.format(n="b")))
    refused(["run", "s.toml", "--out", "out"], "s.toml: frontier: ", "40000000 (frontier)",
            "lower the frontiers' grids")


@pytest.mark.parametrize(("run", "grids", "key"), [
    ("map", "planet_mass = {start = 0.1, stop = 20.0, num = 1000000000}\n"
            "surface_pressure = [1.0, 2.0]\n", "map.planet_mass.num"),
    ("sensitivity_map", "planet_mass = {start = 0.1, stop = 20.0, num = 1000}\n"
                        "surface_pressure = [" + ", ".join(["1.0"] * 2000) + "]\n",
     "sensitivity_map.surface_pressure"),
])
def test_map_grid_too_large_is_refused_before_it_is_built(folder, refused, run, grids, key):
    (folder / "s.toml").write_text(study(f"[{run}]\nsamples = 2\n{grids}"))
    refused_small(refused, ["run", "s.toml", "--out", "out"], f"s.toml: {key}: ",
                  "more than the 1000000 a grid may have")


def test_catalog_with_too_many_rows_is_refused(folder, refused, monkeypatch):
    import sfuq.catalog as catalog

    monkeypatch.setattr(catalog, "MAX_CATALOG_ROWS", 3)
    (folder / "s.toml").write_text(study('[planets]\ncatalog = "planets/known.csv"\n'
                                         "samples = 8\n"))
    refused(["run", "s.toml", "--out", "out"], "known.csv: ", "planet rows, more than the 3")


def test_solve_sample_matrix_too_large_is_refused_before_allocation(folder, refused):
    refused_small(refused, ["solve", "--priors", "priors/default.toml", "--samples", 10**12],
                  "--samples 1000000000000", "58.2 TiB", "the limit is 2 GiB")


# --- options: one rule for the command line and the study file -----------------------------

# (command line, option, a value the rule refuses); the commands are given a directory that
# does not exist, so a refusal of the option proves it came before anything was read
BAD_OPTIONS = [
    (["report", "missing"], "--seed", "-1"),
    (["report", "missing"], "--n-boot", "0"),
    (["report", "missing"], "--n-boot", "1.5"),
    (["report", "missing"], "--num-resamples", "1"),
    (["report", "missing"], "--conf-level", "2"),
    (["report", "missing"], "--conf-level", "nan"),
    (["compare", "missing", "missing2"], "--seed", "-1"),
    (["compare", "missing", "missing2"], "--n-boot", "0"),
    (["compare", "missing", "missing2"], "--conf-level", "1"),
    (["solve", "--priors", "missing.toml"], "--seed", "-1"),
    (["solve", "--priors", "missing.toml"], "--samples", "0"),
    (["solve", "--priors", "missing.toml"], "--replicates", "0"),
    (["solve", "--priors", "missing.toml"], "--conf-level", "0"),
    (["run", "missing.toml"], "--samples", "-3"),
]


@pytest.mark.parametrize(("argv", "option", "value"), BAD_OPTIONS)
def test_bad_option_is_refused_before_anything_is_read(refused, argv, option, value):
    rule = RULES[option[2:].replace("-", "_")]
    refused([*argv, option, value], f"argument {option}: must be {rule.allowed}, got")


@pytest.mark.parametrize(("key", "value"), [
    ("n_boot", 0), ("num_resamples", 1), ("conf_level", 2.0), ("conf_level", 1.0),
])
def test_study_key_and_option_are_checked_by_the_same_rule(folder, refused, key, value):
    """``[analyses] KEY = v`` and ``sfuq report --KEY v`` are refused with the same words."""
    problem = RULES[key].problem(value)
    assert problem is not None
    (folder / "s.toml").write_text(study(MAP + f"[analyses]\n{key} = {value}\n"))
    file_line = refused(["run", "s.toml", "--out", "out"], f"s.toml: analyses.{key}: ")
    option = "--" + key.replace("_", "-")
    cli_line = refused(["report", "missing", option, str(value)], f"argument {option}: ")
    assert file_line.endswith(problem) and cli_line.endswith(problem), (file_line, cli_line)


def test_seed_of_the_study_and_of_the_command_line_share_a_rule(folder, refused):
    (folder / "s.toml").write_text(study(MAP).replace("seed = 1", "seed = -1"))
    problem = RULES["seed"].problem(-1)
    assert refused(["run", "s.toml", "--out", "out"], "s.toml: seed: ").endswith(problem)
    assert refused(["solve", "--priors", "priors/default.toml", "--seed", "-1"]).endswith(problem)


def test_valid_options_pass_the_rules():
    for key, value in [("seed", 0), ("n_boot", 2), ("num_resamples", 2), ("conf_level", 0.5),
                       ("convergence_target", 1.0), ("samples", 1), ("replicates", 1),
                       ("ceiling_clip", 1e-9)]:
        assert RULES[key].problem(value) is None, key
    assert RULES["n_boot"].problem(True) is not None  # a boolean is not a count


# --- extreme but valid values of sfuq solve: quiet inf with a sentence --------------------------

@pytest.mark.parametrize("argv", [
    ["--mass", "1e308"],
    ["--mass", "1e308", "--json"],
    ["--mass", "1e200"],
    ["--set", "pump_pressure_rise=1e308"],
    ["--set", "stage_reliability=1e-308"],
    ["--set", "engine_mass_flow=1e-308"],
    ["--set", "thrust_to_weight=1e308", "--json"],
    ["--set", "payload_mass=1e308"],
])
def test_extreme_solve_values_print_no_warning(sfuq_cli, argv):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a numpy RuntimeWarning would be an internal error
        status, out, err = sfuq_cli(["solve", *argv])
    assert status == 0, err
    # nothing on stderr but, for a changed parameter, the one line saying that the value lies
    # outside its plausible range (sfuq.params); the planet mass has none
    lines = err.splitlines()
    assert len(lines) == (1 if "--set" in argv else 0), err
    assert all(x.startswith("sfuq: warning: ") and "plausible range" in x for x in lines)
    assert out.strip()


def test_solve_says_in_words_when_gravity_is_beyond_a_double(sfuq_cli):
    import json

    status, out, err = sfuq_cli(["solve", "--mass", "1e308"])
    assert status == 0 and err == ""
    assert "g = inf m/s^2" in out
    assert "beyond the range of a double (inf): no vehicle can lift off" in out
    status, out, err = sfuq_cli(["solve", "--mass", "1e308", "--json"])
    d = json.loads(out)
    assert d["surface_gravity"] is None and d["geophysics"]["rayleigh"] is None
    assert d["feasible"] is False


def test_run_samples_option_too_large_names_the_option(folder, refused):
    """``sfuq run --samples N`` sets every run's size: a refusal names the option, not a key
    of the file (which asked for 2 samples)."""
    (folder / "s.toml").write_text(study(MAP))
    line = refused(["run", "s.toml", "--samples", 10**8, "--out", "out"],
                   "s.toml: map run, set by --samples 100000000: ", "lower --samples")
    assert "map.samples" not in line


def test_toml_nested_too_deeply_names_the_file(folder, refused):
    (folder / "deep.toml").write_text("x = " + "[" * 100_000 + "]" * 100_000 + "\n")
    refused(["priors", "check", "deep.toml"], "deep.toml: not valid TOML: nested too deeply")
    refused(["run", "deep.toml", "--out", "out"], "deep.toml: not valid TOML")
