"""The map run's reductions kept merged as the run goes (one file whose size grows with the
map's cells, not with its chunks): the same state as merging every chunk's reductions, the same
bytes for any number of workers and after a cut-short run is resumed."""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

from sfuq import runner, storage
from sfuq.analyses import get
from sfuq.analyses.base import unprefixed
from sfuq.results import iter_chunk_tables, iter_reductions, verify_study
from sfuq.runner import run_study
from sfuq.study import load_study

STUDY = """\
name = "merged"
priors = "{priors}"
seed = 11

[map]
sampler = "sobol"
samples = 64
planet_mass = {{start = 0.5, stop = 20.0, num = 5, spacing = "log"}}
surface_pressure = [0.1, 1.0, 10.0]

[execution]
chunk_size = 260
"""
# 15 points + 3 ceilings x 20 = 75 evaluations per sample: 3 samples per chunk, 22 chunks: one
# group (runner.MERGE_MIN_GROUP), or groups of 3 (the last one chunk) where a test sets
# runner.MERGE_MIN_GROUP = 1, as the runs compared with the reference do: the bytes do not
# depend on the grouping.


@pytest.fixture
def groups_of_3(monkeypatch):
    monkeypatch.setattr(runner, "MERGE_MIN_GROUP", 1)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    path = tmp_path_factory.mktemp("merged") / "study.toml"
    path.write_text(STUDY.format(priors=root / "priors" / "default.toml"))
    return load_study(path)


@pytest.fixture(scope="module")
def reference(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("merged-ref") / "out"
    run_study(study, out, n_jobs=1, quiet=True)
    return out


def _merged_bytes(out) -> tuple[dict, bytes]:
    m = json.loads((out / "manifest.json").read_text())
    rec = m["runs"]["map"][storage.MERGED]
    return rec, (out / "runs" / "map" / rec["file"]).read_bytes()


def _equal_states(a, b) -> None:
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _equal_states(a[k], b[k])
    elif isinstance(a, tuple | list):
        assert len(a) == len(b)
        for x, y in zip(a, b, strict=True):
            _equal_states(x, y)
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and np.array_equal(a, b, equal_nan=True)
    elif hasattr(a, "__dataclass_fields__"):
        _equal_states(vars(a), vars(b))
    else:
        assert a == b


def test_one_merged_file_holds_every_chunk(study, reference):
    rec, data = _merged_bytes(reference)
    run = json.loads((reference / "manifest.json").read_text())["runs"]["map"]
    assert run["n_chunks"] == 22 and rec["chunks"] == 22 and rec["rows"] == 64
    assert all(storage.REDUCTIONS not in c["files"] for c in run["chunks"].values())
    assert not list((reference / "runs" / "map").glob("chunk-*.reductions.npz"))
    assert hashlib.sha256(data).hexdigest() == rec["sha256"]
    verify_study(reference)


def test_merged_state_is_the_merge_of_every_chunk(study, reference):
    """Bit for bit the state of merging each chunk's reductions, recomputed from its points."""
    a = get("map")
    info = runner._reducer_info(json.loads((reference / "manifest.json").read_text()
                                           )["runs"]["map"])
    stored = list(iter_reductions(reference, "map", analysis="map"))
    assert len(stored) == 1
    merged = a.merge((unprefixed("map", p) for p in stored), info)
    chunks = list(iter_chunk_tables(reference, "map", a.tables, a.columns))
    assert len(chunks) == 22
    direct = a.merge((a.reduce(c, info) for c in chunks), info)
    _equal_states(merged, direct)
    # and a combine of any consecutive split merges to the same state
    parts = [a.reduce(c, info) for c in chunks]
    split = a.merge(iter([a.combine(iter(parts[:7]), info), *parts[7:]]), info)
    _equal_states(split, direct)


def test_two_workers_store_the_same_bytes(study, reference, tmp_path, groups_of_3):
    out = tmp_path / "two"
    run_study(study, out, n_jobs=2, quiet=True)
    assert _merged_bytes(out)[1] == _merged_bytes(reference)[1]


def _cut_after(monkeypatch, k: int) -> None:
    """Let the engine store ``k`` chunks of the map run, then interrupt it."""
    real = runner._execute

    def execute(tasks, backend):
        for i, res in enumerate(real(tasks, backend)):
            if i == k:
                raise KeyboardInterrupt
            yield res
    monkeypatch.setattr(runner, "_execute", execute)


@pytest.mark.parametrize("order", ["in order", "out of order"])
def test_a_cut_short_run_resumes_to_the_same_bytes(study, reference, tmp_path, monkeypatch,
                                                   order):
    out = tmp_path / "cut"
    monkeypatch.setattr(runner, "MERGE_MIN_GROUP", 1)
    if order == "out of order":  # chunks finishing out of order wait in their own files
        real = runner._execute

        def shuffled(tasks, backend):
            yield from real(tasks[::-1], backend)
        monkeypatch.setattr(runner, "_execute", shuffled)
    _cut_after(monkeypatch, 10)
    with pytest.raises(KeyboardInterrupt):
        run_study(study, out, n_jobs=1, quiet=True)
    m = json.loads((out / "manifest.json").read_text())
    run = m["runs"]["map"]
    assert m["status"] == "interrupted" and len(run["chunks"]) == 10
    own = [k for k, c in run["chunks"].items() if storage.REDUCTIONS in c["files"]]
    merged = run.get(storage.MERGED, {}).get("chunks", 0)
    if order == "in order":
        assert merged == 9 and own == ["9"]  # chunk 9 waits for 10 and 11, its group's others
    else:
        assert merged == 0 and len(own) == 10  # chunks 21 down to 12: no group starts at 0
    on_disk = sorted(p.name for p in (out / "runs" / "map").glob("*.reductions.npz"))
    assert on_disk == sorted([storage.merged_file(merged)] * bool(merged)
                             + [storage.chunk_file(int(k), storage.REDUCTIONS) for k in own])
    monkeypatch.undo()
    run_study(study, out, n_jobs=1, resume=True, quiet=True)
    assert _merged_bytes(out)[1] == _merged_bytes(reference)[1]
    assert not list((out / "runs" / "map").glob("chunk-*.reductions.npz"))
    verify_study(out)


def test_a_lost_merged_file_is_computed_again_on_resume(study, reference, tmp_path,
                                                        monkeypatch):
    out = tmp_path / "lost"
    monkeypatch.setattr(runner, "MERGE_MIN_GROUP", 1)
    _cut_after(monkeypatch, 12)
    with pytest.raises(KeyboardInterrupt):
        run_study(study, out, n_jobs=1, quiet=True)
    monkeypatch.undo()
    rec = json.loads((out / "manifest.json").read_text())["runs"]["map"][storage.MERGED]
    assert rec["chunks"] == 12
    (out / "runs" / "map" / rec["file"]).write_bytes(b"lost to a power cut")
    (out / "runs" / "map" / storage.merged_file(4)).write_bytes(b"left by a kill")
    m = run_study(study, out, n_jobs=1, resume=True, quiet=True)
    assert m["sessions"][-1]["reused"] == 0  # the 12 chunks it held are computed again
    assert _merged_bytes(out)[1] == _merged_bytes(reference)[1]
    assert sorted(p.name for p in (out / "runs" / "map").glob("*.npz")) == [
        storage.merged_file(22)]




def test_a_merge_removes_only_reduction_files_inside_the_run_directory(tmp_path):
    """The files a merge retires are named by stored records: only a reduction file inside the
    run's directory is removed; any other name is left alone and a name leading out of the
    directory is refused."""
    from sfuq.errors import InputFileError

    run_dir = tmp_path / "out" / "runs" / "map"
    run_dir.mkdir(parents=True)
    (run_dir / storage.chunk_file(3, "points")).write_bytes(b"a points table")
    (run_dir / storage.merged_file(9)).write_bytes(b"retired")
    merger = object.__new__(runner._Merger)  # only the directory and the names to retire
    merger.run_dir = run_dir
    merger.stale = [storage.chunk_file(3, "points"), storage.merged_file(9)]
    merger.clean()
    assert [p.name for p in run_dir.iterdir()] == [storage.chunk_file(3, "points")]
    assert merger.stale == []
    victim = run_dir.parent / "victim.reductions.npz"
    victim.write_bytes(b"a file of another run")
    merger.stale = ["../victim.reductions.npz"]
    with pytest.raises(InputFileError, match="reduction file"):
        merger.clean()
    assert victim.read_bytes() == b"a file of another run"
