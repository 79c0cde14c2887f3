"""One source for each shared concept: stage-count rules, backends, binding names, the
gravity-loss formula, the worker-count convention.

Each test asserts behaviour that a second, diverging copy of the concept would break.
"""

from __future__ import annotations

import math
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sfuq import conventions, missions, planet
from sfuq.analyses.spread import ceiling_spread
from sfuq.errors import InputFileError
from sfuq.model import Params, solve
from sfuq.reference import solve_one
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
priors = "priors/default.toml"
seed = 0
{extra}
[map]
samples = 4
planet_mass = [1.0, 2.0]
surface_pressure = [1.0]
"""


def _study(tmp_path: Path, extra: str) -> Path:
    (tmp_path / "priors").mkdir(exist_ok=True)
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    path = tmp_path / "s.toml"
    path.write_text(textwrap.dedent(STUDY.format(extra=extra)))
    return path


def test_study_files_accept_exactly_the_models_staging_rules(tmp_path):
    for rule in conventions.STAGING_RULES:
        assert load_study(_study(tmp_path, f'staging = "{rule}"')).staging == rule
        solve(1.0, 1.0, staging=rule)  # and the model takes each
    with pytest.raises(InputFileError, match=", ".join(conventions.STAGING_RULES)):
        load_study(_study(tmp_path, 'staging = "cheapest"'))


def test_study_files_accept_exactly_the_engines_backends(tmp_path):
    for backend in conventions.BACKENDS:
        s = load_study(_study(tmp_path, f'[execution]\nbackend = "{backend}"\n'))
        assert s.execution.backend == backend
    with pytest.raises(InputFileError, match=", ".join(conventions.BACKENDS)):
        load_study(_study(tmp_path, '[execution]\nbackend = "ray"\n'))


@pytest.mark.parametrize("n_jobs", [0, -2])
def test_study_n_jobs_follows_the_shared_worker_rule(tmp_path, n_jobs):
    with pytest.raises(InputFileError, match=r"must be a positive integer or -1 \(all cores\)"):
        load_study(_study(tmp_path, f"[execution]\nn_jobs = {n_jobs}\n"))
    assert load_study(_study(tmp_path, "[execution]\nn_jobs = -1\n")).execution.n_jobs == -1
    assert conventions.resolve_jobs(-1) == conventions.cpu_count() >= 1


@pytest.mark.parametrize("bad", [0, -2, 2.5, True])
def test_every_worker_count_follows_the_shared_rule(tmp_path, capsys, bad):
    """The engine, the report, the comparison and the solver take a worker count under one
    rule and one message (sfuq.conventions.check_jobs); the command line refuses a bad
    --n-jobs of each command before anything starts."""
    from sfuq.cli import main as cli
    from sfuq.compare import compare_studies
    from sfuq.errors import DomainError
    from sfuq.report import build_report
    from sfuq.runner import run_study

    study = load_study(_study(tmp_path, ""))
    out = tmp_path / "out"
    rule = f"must be {conventions.JOBS_RULE}, got {bad!r}"
    calls = {"run_study": lambda: run_study(study, out, n_jobs=bad, quiet=True),
             "build_report": lambda: build_report(tmp_path, n_jobs=bad, figures=False),
             "compare_studies": lambda: compare_studies([tmp_path, ROOT], tmp_path / "c",
                                                        n_jobs=bad, figures=False),
             "solve": lambda: solve(1.0, 1.0, workers=bad)}
    for name, call in calls.items():
        with pytest.raises(DomainError) as err:
            call()
        what = "workers" if name == "solve" else "n_jobs"
        assert str(err.value) == f"{what} {rule}", name
    assert not out.exists()  # refused before the results directory was made
    if isinstance(bad, bool):
        return  # not a command-line value
    for command in (["run", _study(tmp_path, ""), "--out", out], ["report", tmp_path],
                    ["compare", tmp_path, ROOT]):
        with pytest.raises(SystemExit) as exit_:
            cli([str(c) for c in command] + ["--n-jobs", str(bad)])
        assert exit_.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert "Traceback" not in "\n".join(err)
        shown = repr(bad) if isinstance(bad, int) else repr(str(bad))
        assert err[-1].endswith(f"error: argument --n-jobs: must be {conventions.JOBS_RULE}, "
                                f"got {shown}"), err
    assert not out.exists()


def test_binding_names_keep_one_order_from_model_to_spread():
    """The spread's share columns and categories follow the codes' order (BINDING_NAMES),
    the same order as Solution.binding and the frames."""
    codes = np.array([3, 1, 1, 2, 0, 1])
    names = np.asarray(conventions.BINDING_NAMES, dtype=object)[codes]
    df = pd.DataFrame({"surface_pressure": 1.0,
                       "ceiling": [0.1, 9.0, 10.5, 12.0, np.inf, 11.0],
                       "ceiling_binding": names})
    out = ceiling_spread(df, n_boot=20, rng=0)
    shares = [c for c in out.columns if c.startswith("share_")]
    assert shares == [f"share_{b}" for b in conventions.BINDING_NAMES]
    assert [out[f"share_{b}"].iloc[0] for b in conventions.BINDING_NAMES] == [
        1 / 6, 3 / 6, 1 / 6, 1 / 6]
    sol = solve(np.array([1.0, 30.0]), 1.0)
    frame = sol.to_frame()
    assert list(frame["binding"].cat.categories) == list(conventions.BINDING_NAMES)
    assert [conventions.BINDING_NAMES.index(b) for b in sol.binding] == list(sol.binding_code)


def test_gravity_loss_is_one_formula_in_kernel_reference_and_missions():
    """The compiled kernel and the reference path evaluate the same function of their surface
    gravity: bit for bit (two ways of writing the formula differ in the last bit for about
    half the inputs)."""
    rng = np.random.default_rng(5)
    n = 300
    mass = 10.0 ** rng.uniform(-1.0, 1.3, n)
    twr = 1.0 + 10.0 ** rng.uniform(-3.0, 0.7, n)
    lg = rng.uniform(500.0, 3000.0, n)
    sol = solve(mass, 1.0, Params(thrust_to_weight=twr, gravity_loss_earth=lg, max_stages=20))
    np.testing.assert_array_equal(sol.gravity_loss,
                                  planet.gravity_loss(sol.surface_gravity, twr, lg))
    for i in range(0, n, 5):
        p = Params(thrust_to_weight=twr[i], gravity_loss_earth=lg[i], max_stages=20)
        ref = solve_one(mass[i], 1.0, {name: getattr(p, name) for name in Params.names()})
        assert ref["gravity_loss"] == float(planet.gravity_loss(ref["surface_gravity"], twr[i],
                                                                lg[i])), i
    # the closed form at TWR = 1.5: L_g sqrt(g / g0)
    g = float(planet.surface_gravity(1.0))
    assert float(planet.gravity_loss(g)) == 1500.0 * math.sqrt(g / 9.80665)


def test_parking_orbit_gravity_loss_takes_the_thrust_to_weight_ratio():
    g = float(planet.surface_gravity(1.0))
    base = missions.parking_delta_v("seed")
    for twr in (1.2, 2.0, 3.0):
        moved = missions.parking_delta_v("seed", thrust_to_weight=twr)
        assert moved - base == pytest.approx(
            float(planet.gravity_loss(g, twr) - planet.gravity_loss(g)), rel=1e-12)
    # the paper's value at the nominal TWR = 1.5 (about 9.4 km/s with the seed drag)
    assert round(base / 1e3, 2) == 9.41
