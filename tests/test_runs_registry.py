"""The registry of run kinds, and a run kind defined here (not in src/) that goes through the
study reader, the engine, a resume, ``sfuq verify`` and ``sfuq report``."""

from __future__ import annotations

import shutil
import textwrap
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from sfuq import runner
from sfuq.conventions import KeySpec
from sfuq.errors import InputFileError, SfuqError
from sfuq.reader import TableReader
from sfuq.results import load_manifest, load_points, verify_study
from sfuq.runner import evaluate_chunk, iter_chunk_tasks, run_study
from sfuq.runs import RunKind, RunPlan, register, run_kind, run_kinds, run_names, unregister
from sfuq.sampling import sample
from sfuq.study import RUN_NAMES, SECTION_KEYS, load_study

ROOT = Path(__file__).resolve().parents[1]

BUILTIN = {"ceiling": 0, "sobol": 1, "map": 2, "sensitivity_map": 3, "planets": 4,
           "frontier": 5, "shapley": 6, "model_form": 7}
"""The built-in kinds and the seed indices their results were always drawn with."""


# --- the registry -------------------------------------------------------------------------------


def test_the_registry_lists_the_builtin_kinds_in_seed_order():
    assert {k.name: k.seed_index for k in run_kinds()} == BUILTIN
    indices = [k.seed_index for k in run_kinds()]
    assert indices == sorted(indices) and len(set(indices)) == len(indices)
    assert run_names() == tuple(BUILTIN) == RUN_NAMES
    assert [s for s in SECTION_KEYS[""] if s in BUILTIN] == list(BUILTIN)


@pytest.mark.parametrize("name", list(BUILTIN))
def test_each_kind_draws_from_the_child_it_always_drew_from(name):
    # before the registry, run i drew from child i of SeedSequence(seed).spawn(7) (a child
    # does not depend on how many are spawned: a later kind takes child 7 and on)
    old = np.random.default_rng(
        np.random.SeedSequence(42).spawn(max(7, BUILTIN[name] + 1))[BUILTIN[name]])
    new = run_kind(name).generator(42)
    assert np.array_equal(old.random(5), new.random(5))


def test_each_kind_declares_its_table_and_keys():
    for kind in run_kinds():
        assert kind.name in kind.keys and all(isinstance(s, KeySpec)
                                              for s in kind.keys[kind.name].values())
        assert set(kind.tables) <= {"points", "ceilings", "planets"} and kind.tables
        assert kind.label and kind.plural and kind.config_class is not None


class _Named(RunKind):
    table_spec = KeySpec("table", "absent", "see it", "a test kind")

    def __init__(self, name, seed_index, keys=None):
        self.name, self.seed_index = name, seed_index
        self.keys = {name: {}} if keys is None else keys

    def parse(self, path, table, priors):
        return None

    def plan(self, study, config, rng):
        raise AssertionError("not planned")


@pytest.mark.parametrize("name, index, message", [
    ("map", 90, "already registered"),
    ("other", 2, "seed index 2 is taken by <run kind 'map'"),
    ("execution", 90, "reserved"),
    ("Bad-Name", 90, "lower-case identifier"),
    ("other", -1, "seed_index must be an integer >= 0"),
    ("other", True, "seed_index must be an integer >= 0"),
])
def test_register_refuses_a_taken_name_or_seed_index(name, index, message):
    with pytest.raises(SfuqError, match=message):
        register(_Named(name, index))
    assert run_names() == tuple(BUILTIN)


def test_register_refuses_a_kind_without_its_keys():
    with pytest.raises(SfuqError, match=r"keys must hold the keys of its table, keys\['x'\]"):
        register(_Named("x", 90, keys={}))
    no_spec = _Named("x", 90)
    no_spec.table_spec = None
    with pytest.raises(SfuqError, match="table_spec must be a KeySpec"):
        register(no_spec)
    assert run_names() == tuple(BUILTIN)


def test_unknown_kinds_are_named():
    with pytest.raises(SfuqError, match="unknown run kind 'nope'; known: ceiling, sobol"):
        run_kind("nope")
    with pytest.raises(SfuqError, match="no run kind 'nope' is registered"):
        unregister("nope")
    with pytest.raises(SfuqError, match="expected a RunKind instance"):
        register(_Named)


# --- a toy run kind, defined here ---------------------------------------------------------------

TOY_KEYS = {
    "samples": KeySpec("integer", "required", ">= 1", "draws of the priors", "-"),
    "planet_mass": KeySpec("number", "required", "> 0", "the planet", "Earth masses"),
    "surface_pressure": KeySpec("number", "1.0", ">= 0", "its pressure", "bar"),
}


@dataclass(frozen=True)
class ToyRun:
    samples: int
    planet_mass: float
    surface_pressure: float = 1.0
    keep_points: bool = True

    sampler = "mc"

    def config(self) -> dict[str, Any]:
        return {"sampler": self.sampler, "samples": self.samples,
                "planet_mass": self.planet_mass, "surface_pressure": self.surface_pressure}


class ToyKind(RunKind):
    """``[toy]``: independent draws of the priors, each solved at one (mass, pressure)."""

    name = "toy"
    seed_index = 40
    table_spec = KeySpec("table", "absent", "see [toy]", "a toy run")
    keys = {"toy": TOY_KEYS}
    tables = ("points",)
    label = "toy rows"
    plural = "the toy runs"
    config_class = ToyRun

    def parse(self, path, table, priors):
        r = TableReader(path, table, "toy", tuple(TOY_KEYS))
        mass = r.number("planet_mass", r.get("planet_mass"))
        if not mass > 0:
            r.fail("planet_mass", f"must be > 0 [Earth masses], got {mass:g}")
        return ToyRun(r.integer("samples", minimum=1), mass,
                      r.number("surface_pressure", r.get("surface_pressure", 1.0)))

    def plan(self, study, config, rng):
        values = sample(study.priors, config.samples, "mc", rng=rng)
        return RunPlan(self.name, values,
                       points=np.array([[config.planet_mass, config.surface_pressure]]),
                       info={"sampler": "mc", "samples": config.samples})


@pytest.fixture
def toy():
    kind = register(ToyKind())
    try:
        yield kind
    finally:
        unregister("toy")


def _folder(tmp_path: Path, runs: str) -> Path:
    (tmp_path / "priors").mkdir(parents=True)
    shutil.copy(ROOT / "priors" / "default.toml", tmp_path / "priors" / "default.toml")
    path = tmp_path / "study.toml"
    path.write_text(textwrap.dedent("""\
        name = "toy-study"
        priors = "priors/default.toml"
        seed = 11

        [execution]
        chunk_size = 4
        """) + textwrap.dedent(runs))
    return path


TOY = """
[toy]
samples = 12
planet_mass = 2.0
surface_pressure = 1.0
"""


def test_the_toy_table_is_read_only_while_its_kind_is_registered(tmp_path, toy):
    path = _folder(tmp_path, TOY)
    study = load_study(path)
    assert list(study.runs) == ["toy"] and study.toy == ToyRun(12, 2.0, 1.0)
    assert study.ceiling is None and "toy" in SECTION_KEYS and "toy" in SECTION_KEYS[""]
    assert RUN_NAMES != run_names()  # a snapshot, taken at import
    import sfuq.study

    assert sfuq.study.RUN_NAMES[-1] == "toy"
    bad = _folder(tmp_path / "bad", TOY.replace("surface_pressure", "pressure"))
    with pytest.raises(InputFileError, match=r"toy\.pressure.*valid keys of \[toy\] are: "
                                             "samples, planet_mass, surface_pressure"):
        load_study(bad)
    unregister("toy")
    try:
        with pytest.raises(InputFileError, match="toy: unknown key"):
            load_study(path)
    finally:
        register(toy)


def test_a_toy_run_leaves_the_other_runs_samples_unchanged(tmp_path, toy):
    ceiling = "\n[ceiling]\nsamples = 8\npressures = [1.0]\n"
    alone = load_study(_folder(tmp_path / "a", ceiling))
    both = load_study(_folder(tmp_path / "b", ceiling + TOY))
    assert list(both.runs) == ["ceiling", "toy"]  # seed order
    a = {(t.run, t.index): t.values for t in iter_chunk_tasks(alone)}
    b = {(t.run, t.index): t.values for t in iter_chunk_tasks(both)}
    assert set(a) < set(b)
    assert all(np.array_equal(a[k], b[k]) for k in a)


class _Crash:
    """evaluate_chunk that fails after ``after`` chunks."""

    def __init__(self, after):
        self.after, self.calls = after, 0

    def __call__(self, task):
        if self.calls >= self.after:
            raise RuntimeError("simulated crash")
        self.calls += 1
        return evaluate_chunk(task)


def test_a_toy_run_kind_runs_resumes_verifies_and_reports(tmp_path, toy, monkeypatch,
                                                          sfuq_cli):
    path = _folder(tmp_path, TOY)
    out = tmp_path / "out"
    monkeypatch.setattr(runner, "evaluate_chunk", _Crash(1))
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_study(load_study(path), out, quiet=True)
    assert load_manifest(out)["status"] == "failed"
    assert len(load_manifest(out)["runs"]["toy"]["chunks"]) == 1
    counter = _Crash(after=99)
    monkeypatch.setattr(runner, "evaluate_chunk", counter)
    lines = []
    m = run_study(load_study(path), out, resume=True, quiet=True, log=lines.append)
    assert counter.calls == 2  # 12 rows, 4 per chunk (one vehicle each): 3 chunks, 1 kept
    assert "toy: 12 toy rows, 3 chunk(s), 1 reused" in lines
    rec = m["runs"]["toy"]
    assert m["status"] == "complete" and rec["tables"] == ["points"]
    assert rec["table_rows"] == {"points": 12} and rec["chunk_samples"] == 4
    verify_study(out)

    # the stored points are the toy's draws from its own generator, solved at its point
    points = load_points(out, "toy")
    study = load_study(path)
    expected = sample(study.priors, 12, "mc", rng=toy.generator(11))
    assert np.array_equal(points[list(study.priors.sampled)].to_numpy(), expected)
    assert (points["planet_mass"] == 2.0).all() and (points["surface_pressure"] == 1.0).all()
    assert points["launch_mass"].notna().any()

    status, stdout, _ = sfuq_cli(["verify", out])
    assert status == 0 and "toy" in stdout
    status, _, err = sfuq_cli(["report", out, "--no-figures", "--n-jobs", "1"])
    assert status == 0, err
    md = (out / "report.md").read_text()
    assert "run `toy` has no analysis in this sfuq" in md


def test_sfuq_compare_lists_a_toy_run_as_not_compared(tmp_path, toy, sfuq_cli):
    dirs = []
    for label in ("a", "b"):
        path = _folder(tmp_path / label, TOY + "\n[ceiling]\nsamples = 8\npressures = [1.0]\n")
        run_study(load_study(path), tmp_path / label / "out", quiet=True)
        dirs.append(tmp_path / label / "out")
    status, _, err = sfuq_cli(["compare", *dirs, "--out", tmp_path / "c", "--no-figures",
                               "--n-jobs", "1", "--labels", "a,b"])
    assert status == 0, err
    md = (tmp_path / "c" / "report.md").read_text()
    assert "the toy runs (not compared; see each study's report): a, b" in md
