"""Determinism: one study and seed give bit-identical stored results and identical report tables
with 1 job, 2 loky jobs, 2 threads, a Dask cluster, and across a crash and ``--resume`` (a
crash in a worker thread, the resume by threads).

test_runner.py already compares chunk hashes for 2 loky jobs and Dask; here the comparison goes
on to every stored byte (samples and chunks), the DataFrames, and the tables of the report built
from them (``sfuq.report.build_report(..., figures=False)``, ``tables/*.csv``).
"""

from __future__ import annotations

import shutil
import textwrap
from pathlib import Path

import pandas as pd
import pytest

from sfuq import runner
from sfuq.report import build_report
from sfuq.results import load_manifest, load_run, load_samples
from sfuq.runner import evaluate_chunk, run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

STUDY = """\
name = "det"
priors = "priors/default.toml"
seed = 20261214

[ceiling]
sampler = "sobol"
samples = 16
pressures = [0.1, 1.0, 10.0]

[sobol]
samples = 8
ceiling_pressures = [1.0]
points = [[1.0, 1.0], [10.0, 1.0]]

[map]
sampler = "lhs"
samples = 16
planet_mass = {start = 0.5, stop = 20.0, num = 6, spacing = "log"}
surface_pressure = [0.1, 1.0, 10.0]

[execution]
chunk_size = 200

[analyses]
n_boot = 100
num_resamples = 20
"""
# provenance rows of settings.csv that differ between two runs by design (times; the git commit
# of the checkout, which moves if a commit lands between two runs)
PROVENANCE = {"created", "updated", "git commit (run)"}


class CrashAfter:
    """evaluate_chunk that fails after ``n`` chunks (a worker dying mid-study)."""

    def __init__(self, n: int):
        self.n = n
        self.calls = 0

    def __call__(self, task):
        if self.calls >= self.n:
            raise RuntimeError("simulated crash")
        self.calls += 1
        return evaluate_chunk(task)


def _stored_bytes(out: Path) -> dict[str, bytes]:
    """Every stored Parquet file recorded by the manifest (samples and chunks), by path."""
    m = load_manifest(out)
    files = {}
    for run, rec in m["runs"].items():
        names = [rec["samples_file"]["file"]]
        names += [f["file"] for c in rec["chunks"].values() for f in c["files"].values()]
        for name in names:
            files[f"{run}/{name}"] = (out / "runs" / run / name).read_bytes()
    return files


def _tables(out: Path) -> dict[str, str]:
    tables = {}
    for path in sorted((out / "tables").glob("*.csv")):
        text = path.read_text()
        if path.name == "settings.csv":
            df = pd.read_csv(path)
            text = df[~df["setting"].isin(PROVENANCE)].to_csv(index=False)
        tables[path.name] = text
    return tables


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The study run four ways from one study file; a report built for each."""
    from distributed import LocalCluster

    base = tmp_path_factory.mktemp("det")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    path = base / "study.toml"
    path.write_text(textwrap.dedent(STUDY))
    study = load_study(path)
    outs = {}
    outs["one_job"] = base / "one"
    run_study(study, outs["one_job"], n_jobs=1, quiet=True)
    outs["two_jobs"] = base / "two"
    run_study(study, outs["two_jobs"], n_jobs=2, quiet=True)
    outs["threads"] = base / "threads"
    m = run_study(study, outs["threads"], n_jobs=2, backend="threads", quiet=True)
    assert m["backend"]["name"] == "threads"
    outs["threads_resumed"] = base / "threads_resumed"
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "evaluate_chunk", CrashAfter(5))
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_study(study, outs["threads_resumed"], n_jobs=2, backend="threads", quiet=True)
    mp.undo()
    m = load_manifest(outs["threads_resumed"])
    assert m["status"] == "failed"
    done = sum(len(r["chunks"]) for r in m["runs"].values())
    assert 0 < done <= 5  # every chunk finished before the crash is kept
    m = run_study(study, outs["threads_resumed"], n_jobs=2, backend="threads", resume=True,
                  quiet=True)
    assert m["sessions"][-1]["reused"] == done and m["status"] == "complete"
    outs["dask"] = base / "dask"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        m = run_study(study, outs["dask"], scheduler=cluster.scheduler_address, quiet=True)
    assert m["backend"]["name"] == "dask"
    outs["resumed"] = base / "resumed"
    mp = pytest.MonkeyPatch()
    mp.setattr(runner, "evaluate_chunk", CrashAfter(7))
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_study(study, outs["resumed"], n_jobs=1, quiet=True)
    mp.undo()
    assert load_manifest(outs["resumed"])["status"] == "failed"
    m = run_study(study, outs["resumed"], n_jobs=2, resume=True, quiet=True)
    assert m["sessions"][-1]["reused"] == 7 and m["status"] == "complete"
    for out in outs.values():  # (the report's own workers: test_reductions.py)
        build_report(out, figures=False, n_jobs=1)
    return outs


VARIANTS = ["two_jobs", "threads", "threads_resumed", "dask", "resumed"]


@pytest.mark.parametrize("variant", VARIANTS)
def test_stored_bytes_are_identical(runs, variant):
    ref, new = _stored_bytes(runs["one_job"]), _stored_bytes(runs[variant])
    assert new.keys() == ref.keys()
    assert len(ref) > 20
    for name in ref:
        assert new[name] == ref[name], name


@pytest.mark.parametrize("variant", VARIANTS)
def test_loaded_tables_are_identical(runs, variant):
    ref, new = runs["one_job"], runs[variant]
    m = load_manifest(ref)
    for run, rec in m["runs"].items():
        pd.testing.assert_frame_equal(load_samples(new, run), load_samples(ref, run),
                                      check_exact=True)
        for table in rec["tables"]:
            a, b = load_run(new, run, table), load_run(ref, run, table)
            pd.testing.assert_frame_equal(a, b, check_exact=True)
    ceilings = load_run(ref, "ceiling", "ceilings")["ceiling"]
    assert ceilings.nunique() > 10  # a real spread, not a constant


@pytest.mark.parametrize("variant", VARIANTS)
def test_report_tables_are_identical(runs, variant):
    ref, new = _tables(runs["one_job"]), _tables(runs[variant])
    assert {"ceiling_spread.csv", "map_cells.csv", "settings.csv"} <= set(ref)
    assert new.keys() == ref.keys()
    for name in ref:
        assert new[name] == ref[name], name


def test_rebuilding_a_report_gives_the_same_tables(runs, tmp_path):
    build_report(runs["one_job"], tmp_path / "again", figures=False, n_jobs=1)
    assert _tables(tmp_path / "again") == _tables(runs["one_job"])


def test_another_seed_gives_other_results(runs, tmp_path):
    # guard against a comparison that passes because nothing depends on the seed
    base = runs["one_job"].parent
    other = base / "other_seed.toml"
    other.write_text(textwrap.dedent(STUDY).replace("seed = 20261214", "seed = 7"))
    run_study(load_study(other).with_samples(4), tmp_path / "o", quiet=True)
    a = load_samples(tmp_path / "o", "map")
    b = load_samples(runs["one_job"], "map").iloc[:4]
    assert not a.drop(columns="sample").equals(b.drop(columns="sample"))
