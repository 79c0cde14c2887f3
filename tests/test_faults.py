"""Faults of a running study: bad options, unwritable output, a full disk, SIGKILL, dead workers.

Every user-facing failure must end with exit status 2 and a one-line message (no traceback), and
must leave what is already stored intact: finished chunks still verify against the manifest and
``sfuq run --resume`` completes the study with results bit-identical to an uninterrupted run.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from sfuq import cli, runner
from sfuq.errors import InputFileError
from sfuq.results import load_manifest, load_run, load_samples, verify_study
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

SMALL = """\
name = "faults"
priors = "priors/default.toml"
seed = 11

[ceiling]
sampler = "sobol"
samples = 8
pressures = [1.0]

[map]
sampler = "lhs"
samples = 24
planet_mass = [0.5, 2.0, 8.0, 15.0]
surface_pressure = [0.1, 1.0]

[execution]
chunk_size = 40
"""
# ceiling: 2 samples per chunk (20 evaluations each) -> 4 chunks; map: 5 samples per chunk -> 5


def study_folder(base: Path, text: str = SMALL) -> Path:
    base.mkdir(parents=True, exist_ok=True)
    (base / "priors").mkdir(exist_ok=True)
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    (base / "study.toml").write_text(textwrap.dedent(text))
    return base / "study.toml"


def stored(out: Path) -> dict[tuple[str, str], pd.DataFrame]:
    m = load_manifest(out)
    return {(run, t): load_run(out, run, t) for run, rec in m["runs"].items()
            for t in rec["tables"]}


def chunk_hashes(manifest) -> dict:
    return {run: {k: {t: f["sha256"] for t, f in c["files"].items()}
                  for k, c in rec["chunks"].items()}
            for run, rec in manifest["runs"].items()}


def assert_same_results(out: Path, ref: Path) -> None:
    """Bitwise: every chunk's SHA-256, every table, every sample matrix."""
    assert chunk_hashes(load_manifest(out)) == chunk_hashes(load_manifest(ref))
    a, b = stored(out), stored(ref)
    assert a.keys() == b.keys()
    for key in a:
        pd.testing.assert_frame_equal(a[key], b[key], check_exact=True)
    for run in load_manifest(ref)["runs"]:
        pd.testing.assert_frame_equal(load_samples(out, run), load_samples(ref, run),
                                      check_exact=True)


def no_temp_files(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(".tmp")]


def finished_chunks_verify(out: Path) -> int:
    """Read every chunk the manifest records (checked against size and SHA-256)."""
    m = load_manifest(out)
    n = 0
    for run, rec in m["runs"].items():
        for t in rec["tables"]:
            load_run(out, run, t, allow_incomplete=True)
        n += len(rec["chunks"])
    return n


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The small study, run once, sequentially, without faults."""
    base = tmp_path_factory.mktemp("ref")
    path = study_folder(base)
    out = base / "out"
    run_study(load_study(path), out, quiet=True)
    return path, out


# --- command line ---------------------------------------------------------------------------


@pytest.mark.parametrize(("options", "fragment"), [
    (["--bogus"], "unrecognized arguments: --bogus"),
    (["--n-jobs", "0"], "argument --n-jobs: must be a positive integer or -1 (all cores), got 0"),
    (["--n-jobs", "-3"], "--n-jobs: must be a positive integer or -1 (all cores), got -3"),
    (["--n-jobs", "two"], "--n-jobs: must be a positive integer or -1 (all cores), got 'two'"),
    (["--samples", "-1"], "argument --samples: must be an integer >= 1, got -1"),
    (["--samples", "0"], "argument --samples: must be an integer >= 1, got 0"),
    (["--samples", "abc"], "argument --samples: must be an integer >= 1, got 'abc'"),
    (["--samples", "1e3"], "argument --samples: must be an integer >= 1, got '1e3'"),
    (["--samples"], "argument --samples: expected one argument"),
])
def test_bad_options_exit_2_with_a_clear_message(tmp_path, sfuq_cli, options, fragment):
    path = study_folder(tmp_path)
    out = tmp_path / "out"
    status, _, err = sfuq_cli(["run", path, "--out", out, *options])
    assert status == 2
    assert fragment in sfuq_cli.one_line(err), err
    assert not (out / "manifest.json").exists()  # nothing was started


@pytest.mark.parametrize("exc", [ValueError("an internal value"), KeyError("row"),
                                 ZeroDivisionError("float division by zero")])
def test_an_internal_error_is_reported_as_a_bug_not_as_a_user_error(sfuq_cli, monkeypatch, exc):
    """Only an SfuqError (or an OSError) is the user's to fix; any other exception, a plain
    ValueError included, is a bug: exit status 1, a short message that says so, and the
    traceback with --debug."""
    from sfuq.commands import solve_command

    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(solve_command, "describe", broken)
    status, out, err = sfuq_cli(["solve", "--mass", "2"])
    assert status == cli.EXIT_BUG == 1
    assert "Traceback" not in err and out == ""
    assert "bug in sfuq" in err and type(exc).__name__ in err and len(err.splitlines()) <= 3
    with pytest.raises(type(exc)):
        cli.main(["--debug", "solve", "--mass", "2"])


def test_a_domain_error_is_a_one_line_user_error_and_debug_shows_it(sfuq_cli):
    status, _, err = sfuq_cli(["solve", "--mass", "-1"])
    assert status == cli.EXIT_USER_ERROR == 2
    line = sfuq_cli.one_line(err)
    assert "planet_mass must lie in (0, inf)" in line and "bug" not in line
    from sfuq.errors import DomainError

    with pytest.raises(DomainError, match="planet_mass"):
        cli.main(["--debug", "solve", "--mass", "-1"])


def test_missing_study_argument(sfuq_cli):
    status, _, err = sfuq_cli(["run"])
    assert status == 2 and "the following arguments are required: study" in err


def test_unknown_command(sfuq_cli):
    status, _, err = sfuq_cli(["fly"])
    assert status == 2 and "invalid choice: 'fly'" in err and "Traceback" not in err


@pytest.mark.parametrize("where", ["under_a_file", "proc"])
def test_unwritable_output_directory(tmp_path, sfuq_cli, where):
    # tests may run as root, where a read-only directory does not stop writes: use a path that
    # cannot be a directory for anyone (below a regular file, or inside /proc)
    path = study_folder(tmp_path)
    if where == "under_a_file":
        blocker = tmp_path / "afile"
        blocker.write_text("not a directory\n")
        out = blocker / "sub"
    else:
        out = Path("/proc/sfuq-no-such-dir/out")
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert str(out) in line and "results directory" in line, line
    if where == "under_a_file":
        assert blocker.read_text() == "not a directory\n"


# --- a full disk ------------------------------------------------------------------------------


class DiskFills:
    """Replaces ``os.replace`` in the engine's writes: after ``after`` chunk files, completing
    the write of a chunk (and, with ``everything``, of any file, including the manifest) fails
    with ENOSPC. The temporary file has already been written when the rename fails, as on a
    real full disk (the engine flushes a run's files together when it completes, not each one:
    the error of a full disk reaches it when the file is written)."""

    def __init__(self, after: int, everything: bool = False):
        self.after = after
        self.everything = everything
        self.chunks = 0
        self.real = os.replace

    def __call__(self, src, dst):
        name = os.path.basename(os.fspath(src))
        is_chunk = name.startswith(".chunk-")
        if self.chunks >= self.after and (is_chunk or self.everything):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self.real(src, dst)
        if is_chunk:
            self.chunks += 1


@pytest.mark.parametrize("everything", [False, True], ids=["chunks_fail", "all_writes_fail"])
def test_full_disk_keeps_finished_chunks_and_resume_completes(reference, tmp_path, sfuq_cli,
                                                              monkeypatch, everything):
    ref_path, ref_out = reference
    path = study_folder(tmp_path)
    out = tmp_path / "out"
    full = DiskFills(after=6, everything=everything)  # 3 chunks: a table and reductions each
    monkeypatch.setattr(runner.os, "replace", full)
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet"])
    monkeypatch.undo()
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert "No space left on device" in line and "--resume" in line, line
    assert no_temp_files(out) == []  # the failed write left no partial file
    m = load_manifest(out)  # still valid JSON: it is only ever replaced atomically
    assert m["status"] == ("running" if everything else "failed")
    # the third chunk's file is complete, but when every write fails its manifest entry is not:
    # it is not counted as finished and --resume computes it again
    assert finished_chunks_verify(out) == (2 if everything else 3)
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])
    assert status == 0, err
    assert load_manifest(out)["status"] == "complete"
    verify_study(out)
    assert_same_results(out, ref_out)


# --- SIGKILL of the whole process -----------------------------------------------------------

LONG = """\
name = "long"
priors = "priors/default.toml"
seed = 11

[ceiling]
sampler = "sobol"
samples = 128
pressures = [0.1, 1.0, 10.0]

[map]
sampler = "sobol"
samples = 256
planet_mass = {start = 0.1, stop = 20.0, num = 30, spacing = "log"}
surface_pressure = {start = 0.1, stop = 10.0, num = 10, spacing = "log"}

[execution]
chunk_size = 1200
"""
# 7 ceiling chunks and 64 map chunks: about two seconds of work


def _recorded_chunks(out: Path) -> int:
    try:
        m = json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return 0
    return sum(len(r.get("chunks", {})) for r in m.get("runs", {}).values())


@pytest.mark.slow
def test_sigkill_then_resume_is_bit_identical(tmp_path, sfuq_cli):
    path = study_folder(tmp_path, LONG)
    out = tmp_path / "killed"
    exe = [sys.executable, "-c", "import sys; from sfuq.cli import main; sys.exit(main())"]
    proc = subprocess.Popen([*exe, "run", str(path), "--out", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while _recorded_chunks(out) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "the run never recorded a chunk"
            time.sleep(0.005)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    m = load_manifest(out)
    assert m["status"] == "running"  # nobody could mark it: killed without a chance to clean
    done = finished_chunks_verify(out)
    assert 2 <= done < 7 + 64  # (the map run is recorded once the ceiling run is done)
    # debris a kill can leave: a temporary file half written, and a chunk file the manifest does
    # not know about (e.g. a stale one); neither may ever be read back
    run_dir = out / "runs" / next(iter(m["runs"]))
    (run_dir / ".chunk-00001.ceilings.parquet.99999.tmp").write_bytes(b"PAR1 partial")
    unknown = [i for i in range(7) if str(i) not in m["runs"]["ceiling"]["chunks"]][-1]
    (run_dir / f"chunk-{unknown:05d}.ceilings.parquet").write_bytes(b"garbage")

    # changed inputs are refused, with the file named, before anything is touched
    (path.parent / "priors" / "default.toml").write_text(
        (path.parent / "priors" / "default.toml").read_text() + "# edit\n")
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert "default.toml" in line and "priors file changed" in line and "refusing" in line
    shutil.copy(ROOT / "priors" / "default.toml", path.parent / "priors" / "default.toml")

    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])
    assert status == 0, err
    m = load_manifest(out)
    assert m["status"] == "complete" and m["sessions"][-1]["reused"] >= 2
    files = {f["file"] for r in m["runs"].values() for c in r["chunks"].values()
             for f in c["files"].values()}
    assert not any(f.endswith(".tmp") for f in files)
    verify_study(out)

    ref = tmp_path / "uninterrupted"
    run_study(load_study(path), ref, quiet=True)
    assert_same_results(out, ref)
    ref_m = load_manifest(ref)
    for run in ("ceiling", "map"):
        table = "ceilings" if run == "ceiling" else "points"
        pd.testing.assert_series_equal(load_run(out, run, table).iloc[:, -2],
                                       load_run(ref, run, table).iloc[:, -2], check_exact=True)
    assert ref_m["runs"]["ceiling"]["table_rows"] == m["runs"]["ceiling"]["table_rows"]


def test_resume_refuses_a_changed_study_from_the_command_line(reference, tmp_path, sfuq_cli):
    _, ref_out = reference
    path = study_folder(tmp_path)
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    path.write_text(path.read_text().replace("seed = 11", "seed = 12"))
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert str(path) in line and "study file changed" in line
    assert_same_results(out, ref_out)  # nothing stored was touched
    status, _, err = sfuq_cli(["run", path, "--out", tmp_path / "empty", "--quiet", "--resume"])
    assert status == 2 and "nothing to resume" in sfuq_cli.one_line(err)


# --- a failing worker -----------------------------------------------------------------------


def test_worker_exception_keeps_finished_chunks(reference, tmp_path, capsys, sfuq_cli, monkeypatch):
    _, ref_out = reference
    path = study_folder(tmp_path)
    out = tmp_path / "out"
    calls = {"n": 0}
    real = runner.evaluate_chunk

    def flaky(task):
        calls["n"] += 1
        if calls["n"] == 6:
            raise MemoryError("simulated worker failure")
        return real(task)

    monkeypatch.setattr(runner, "evaluate_chunk", flaky)
    with pytest.raises(MemoryError):
        cli.main(["run", str(path), "--out", str(out), "--quiet"])
    monkeypatch.undo()
    capsys.readouterr()
    m = load_manifest(out)
    assert m["status"] == "failed" and "simulated worker failure" in m["error"]
    assert finished_chunks_verify(out) == 5
    assert sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])[0] == 0
    assert_same_results(out, ref_out)


def test_ctrl_c_marks_the_run_interrupted_and_resume_completes(reference, tmp_path, sfuq_cli,
                                                                monkeypatch):
    _, ref_out = reference
    path = study_folder(tmp_path)
    out = tmp_path / "out"
    calls = {"n": 0}
    real = runner.evaluate_chunk

    def interrupted(task):
        calls["n"] += 1
        if calls["n"] == 4:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(runner, "evaluate_chunk", interrupted)
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet"])
    monkeypatch.undo()
    assert status == 130
    assert sfuq_cli.one_line(err).startswith("sfuq run: interrupted; the chunks finished so far "
                                             f"are kept in {out}: finish with `sfuq run")
    m = load_manifest(out)
    assert m["status"] == "interrupted" and finished_chunks_verify(out) == 3
    assert sfuq_cli(["run", path, "--out", out, "--quiet", "--resume"])[0] == 0
    assert_same_results(out, ref_out)


def _hint(err: str) -> list[str]:
    """The command quoted in backticks in a one-line message, split as a shell would."""
    import shlex

    line = [ln for ln in err.splitlines() if "`" in ln][-1]
    words = shlex.split(line.split("`")[1])
    assert words[:2] == ["sfuq", "run"], line
    return words[1:]


def test_the_hint_of_an_interrupted_run_resumes_it_when_pasted(tmp_path, sfuq_cli, monkeypatch):
    """The hint of an interrupted run into its own directory with --set and --samples repeats
    them, and pasted from the directory the run was started in, it finishes that study, not
    reports/<name>, to the results of an uninterrupted run with the same options; the report's
    refusal of the unfinished study names the same command."""
    path = study_folder(tmp_path / "study")
    opts = ["--set", "isp_lower.low=340", "--set", "drag_coefficient=0.3", "--samples", "16"]
    ref = tmp_path / "reference"
    assert sfuq_cli(["run", path, "--out", ref, "--quiet", *opts])[0] == 0
    out = tmp_path / "my scenario"  # a space: the hint must quote it
    calls = {"n": 0}
    real = runner.evaluate_chunk

    def interrupted(task):
        calls["n"] += 1
        if calls["n"] == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(runner, "evaluate_chunk", interrupted)
    status, _, err = sfuq_cli(["run", path, "--out", out, "--quiet", *opts])
    monkeypatch.undo()
    assert status == 130 and load_manifest(out)["status"] == "interrupted"
    words = _hint(err)
    assert words[words.index("--out") + 1] == str(out)
    assert [words[i + 1] for i, w in enumerate(words) if w == "--set"] == [
        "isp_lower.low=340", "drag_coefficient=0.3"]
    assert words[words.index("--samples") + 1] == "16"
    # the report refuses the unfinished study with the command that finishes it
    status, _, err = sfuq_cli(["report", out, "--out", tmp_path / "rep"])
    assert status == 2
    again = _hint(err)
    assert again[again.index("--out") + 1] == str(out) and "--resume" in again
    assert [again[i + 1] for i, w in enumerate(again) if w == "--set"] == [
        "isp_lower.low=340", "drag_coefficient=0.3"]
    assert again[again.index("--samples") + 1] == "16"
    monkeypatch.chdir(tmp_path)  # no reports/ here: a hint without --out would write one
    assert sfuq_cli([*words, "--quiet"])[0] == 0
    assert not (tmp_path / "reports").exists()
    assert load_manifest(out)["status"] == "complete"
    assert_same_results(out, ref)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:Port 8787 is already in use")
def test_dask_worker_killed_mid_run(tmp_path):
    """SIGKILL of one of two Dask workers while chunks are in flight: the scheduler reschedules
    the lost tasks (the nanny restarts the worker) and the study completes with results
    bit-identical to a sequential run."""
    from distributed import Client, LocalCluster

    # 2 ceiling + 16 map chunks
    text = LONG.replace("samples = 128", "samples = 64").replace("samples = 256", "samples = 128")
    text = text.replace("chunk_size = 1200", "chunk_size = 2400")
    path = study_folder(tmp_path, text)
    out = tmp_path / "dask"
    killed: dict[str, int] = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        pids = client.run(os.getpid)
        assert len(pids) == 2

        def killer():
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                n = _recorded_chunks(out)
                if n >= 3:
                    victim = sorted(pids.values())[0]
                    os.kill(victim, signal.SIGKILL)
                    killed.update(pid=victim, at=n)
                    return
                time.sleep(0.002)

        th = threading.Thread(target=killer, daemon=True)
        th.start()
        try:
            manifest = run_study(load_study(path), out, scheduler=cluster.scheduler_address,
                                 quiet=True)
            outcome = "complete"
        except Exception as exc:  # allowed: a clear error, and the chunks kept
            outcome = f"{type(exc).__name__}: {exc}"
        th.join(timeout=10)
    assert killed, "the killer thread never fired"
    total = sum(r["n_chunks"] for r in load_manifest(out)["runs"].values())
    assert killed["at"] < total, "the worker was killed after the run had finished"
    # what the code does today: Dask reschedules and the study completes
    assert outcome == "complete", outcome
    assert manifest["status"] == "complete"
    ref = tmp_path / "sequential"
    run_study(load_study(path), ref, quiet=True)
    assert_same_results(out, ref)


# --- stored results checked against the manifest --------------------------------------------


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 3] ^= 0x01
    path.write_bytes(bytes(data))


@pytest.mark.parametrize("damage", ["flip_chunk", "truncate_chunk", "flip_samples",
                                    "swap_chunks", "flip_reductions", "bad_manifest"])
def test_damaged_results_are_refused_not_analysed(reference, tmp_path, sfuq_cli, damage):
    _, ref_out = reference
    out = tmp_path / "out"
    shutil.copytree(ref_out, out)
    run_dir = out / "runs" / "map"
    target = run_dir / "chunk-00002.points.parquet"
    if damage == "flip_chunk":
        _flip_byte(target)
        fragment = "altered"
    elif damage == "truncate_chunk":
        target.write_bytes(target.read_bytes()[:-1])
        fragment = "truncated"
    elif damage == "flip_samples":
        target = run_dir / "samples.parquet"
        _flip_byte(target)
        fragment = "altered"
    elif damage == "flip_reductions":  # the map's merged reductions (one file)
        target, = run_dir.glob("merged-*.reductions.npz")
        _flip_byte(target)
        fragment = "altered"
    elif damage == "swap_chunks":  # two valid Parquet files, each in the other's place
        other = run_dir / "chunk-00003.points.parquet"
        a, b = target.read_bytes(), other.read_bytes()
        target.write_bytes(b)
        other.write_bytes(a)
        fragment = "chunk"
    else:
        target = out / "manifest.json"
        target.write_text(target.read_text()[:-20])
        fragment = "not valid JSON"
    with pytest.raises(InputFileError) as info:
        verify_study(out)
    assert str(target) in str(info.value) and fragment in str(info.value)
    # the report verifies every file it would read before it builds anything: a damaged
    # study is refused with exit status 2, naming the first bad file, and nothing is written
    status, _, err = sfuq_cli(["report", out, "--no-figures"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert str(target) in line and fragment in line, line
    assert not (out / "report.md").exists() and not (out / "tables").exists()
