"""Runs that cannot clobber each other: one writer per directory, no silent overwrite, resume
only by the same model, reports and ``sfuq verify`` from verified data only.

Concurrency is tested with real processes: a run started as a subprocess whose chunks wait at a
gate (a file the test creates), so that it holds its directory as long as the test needs, and
two runs started together. The study is the smoke study with ``--samples 8`` and a small
``chunk_size`` (25 chunks).
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sfuq import lock, runner
from sfuq.errors import InputFileError, SfuqError
from sfuq.fingerprint import MODEL_MODULES, fingerprint_difference, model_fingerprint
from sfuq.integrity import check_study
from sfuq.results import load_manifest, load_run, verify_study
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = 8
# chunk_size 240: ceiling 2 chunks, sobol 8, map 8 (60 cells and 5 ceilings of 20 per sample),
# sensitivity_map 7, frontier 17, shapley 18 (176 design rows, 4 points and a ceiling each)
N_CHUNKS = {"ceiling": 2, "sobol": 8, "map": 8, "sensitivity_map": 7, "frontier": 17,
            "shapley": 18}

GATED = r"""
import sys, time
from pathlib import Path
from sfuq import runner
gate, after = Path(sys.argv[1]), int(sys.argv[2])
real = runner.evaluate_chunk
calls = [0]
def gated(task):
    if calls[0] >= after:  # hold the directory until the test opens the gate
        while not gate.exists():
            time.sleep(0.01)
    calls[0] += 1
    return real(task)
runner.evaluate_chunk = gated
from sfuq.cli import main
sys.exit(main(sys.argv[3:]))
"""
CLI = "import sys; from sfuq.cli import main; sys.exit(main())"


def smoke_folder(base: Path, seed: int | None = None, name: str | None = None) -> Path:
    """studies/smoke.toml (priors alongside, as in the repository) with chunk_size 240."""
    (base / "studies").mkdir(parents=True, exist_ok=True)
    (base / "priors").mkdir(exist_ok=True)
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    text = (ROOT / "studies" / "smoke.toml").read_text().replace("chunk_size = 1024",
                                                                 "chunk_size = 240")
    if seed is not None:
        text = text.replace("seed = 20261214", f"seed = {seed}")
    if name is not None:
        text = text.replace('name = "smoke"', f'name = "{name}"')
    path = base / "studies" / "smoke.toml"
    path.write_text(text)
    return path


def study_of(path: Path):
    return load_study(path).with_samples(SAMPLES)


@pytest.fixture(scope="module")
def references(tmp_path_factory):
    """Uninterrupted runs of the smoke study (seed 20261214) and of a variant (seed 777)."""
    base = tmp_path_factory.mktemp("ref")
    out = {}
    for seed in (20261214, 777):
        path = smoke_folder(base / str(seed), seed=seed)
        run_study(study_of(path), base / str(seed) / "out", quiet=True)
        out[seed] = base / str(seed) / "out"
    return out


def chunk_hashes(manifest) -> dict:
    return {run: {k: {t: f["sha256"] for t, f in c["files"].items()}
                  for k, c in rec["chunks"].items()}
            for run, rec in manifest["runs"].items()}


def assert_same_results(out: Path, ref: Path) -> None:
    a, b = load_manifest(out), load_manifest(ref)
    assert chunk_hashes(a) == chunk_hashes(b)
    assert ({r: x["samples_file"]["sha256"] for r, x in a["runs"].items()}
            == {r: x["samples_file"]["sha256"] for r, x in b["runs"].items()})


def run_args(path: Path, out: Path, *extra) -> list[str]:
    return ["run", str(path), "--out", str(out), "--samples", str(SAMPLES), "--quiet", *extra]


def start_gated(path: Path, out: Path, gate: Path, after: int, *extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", GATED, str(gate), str(after),
                             *run_args(path, out, *extra)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def recorded_chunks(out: Path) -> int:
    try:
        m = json.loads((out / "manifest.json").read_text())
    except (OSError, ValueError):
        return -1
    return sum(len(r.get("chunks", {})) for r in m.get("runs", {}).values())


def wait_for(proc: subprocess.Popen, out: Path, chunks: int) -> None:
    """Until the run in ``proc`` has recorded ``chunks`` chunks (0: written its manifest)."""
    deadline = time.monotonic() + 120
    while recorded_chunks(out) < chunks:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "the run never got there"
        time.sleep(0.01)


def snapshot(out: Path) -> dict[str, bytes]:
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and p.name != lock.LOCK_NAME}


# --- the lock itself --------------------------------------------------------------------------


def test_lock_one_writer_or_many_readers(tmp_path):
    d = tmp_path / "results"
    d.mkdir()
    assert lock.holder(d) is None
    with lock.exclusive(d, study="demo") as info:
        assert info["pid"] == os.getpid() and info["host"] == platform.node()
        assert lock.holder(d) == info
        with pytest.raises(lock.DirectoryLockedError) as refused:
            with lock.exclusive(d, study="other"):
                pass
        msg = str(refused.value)
        assert refused.value.holder == info
        assert (f"pid {os.getpid()} on {platform.node()}" in msg and "study 'demo'" in msg
                and info["started"] in msg and str(d) in msg)
        with pytest.raises(lock.DirectoryLockedError, match="writing here.*refusing to verify"):
            with lock.shared(d, purpose="verify it"):
                pass
    assert lock.holder(d) is None  # released, and no holder left on record
    with lock.shared(d), lock.shared(d):  # readers share
        assert lock.holder(d) is None
        with pytest.raises(lock.DirectoryLockedError, match="being read by sfuq report"):
            with lock.exclusive(d):
                pass
    with lock.exclusive(d):  # free again
        pass


def test_readers_of_a_directory_without_a_lock_file_that_cannot_make_one():
    # e.g. results on read-only media: no run can be writing there, they read unlocked
    # (/proc refuses new files even to root)
    with lock.shared(Path("/proc/self")):
        pass


# --- two writers ------------------------------------------------------------------------------


@pytest.mark.parametrize("second", ["same_study", "other_seed", "other_study"])
def test_a_second_run_is_refused_while_the_first_writes(references, tmp_path, sfuq_cli, second):
    path = smoke_folder(tmp_path / "a")
    other = {"same_study": path, "other_seed": smoke_folder(tmp_path / "b", seed=777),
             "other_study": smoke_folder(tmp_path / "c", seed=5, name="other")}[second]
    out = tmp_path / "out"
    gate = tmp_path / "gate"
    proc = start_gated(path, out, gate, after=1)
    try:
        wait_for(proc, out, 1)
        before = snapshot(out)
        for extra in ([], ["--resume"], ["--overwrite"]):
            status, _, err = sfuq_cli(run_args(other, out, *extra))
            assert status == 2, (extra, err)
            line = sfuq_cli.one_line(err)
            assert line.startswith(f"sfuq run: error: {out}: another sfuq run is writing here "
                                   f"(pid {proc.pid} on {platform.node()}, since "), line
            assert "study 'smoke'" in line and "refusing to start a second writer" in line
        assert snapshot(out) == before  # the refused runs touched nothing
        # readers are refused too while it writes, and say so
        for command in (["report", out, "--no-figures"], ["report", out, "--partial"],
                        ["verify", out]):
            status, _, err = sfuq_cli(command)
            assert status == 2
            line = sfuq_cli.one_line(err)
            assert f"a run is writing here (pid {proc.pid}" in line, line
        gate.touch()
        stdout, stderr = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, stderr
    assert lock.holder(out) is None
    assert load_manifest(out)["seed"] == 20261214
    verify_study(out)
    assert_same_results(out, references[20261214])


def test_two_runs_started_together_one_wins(references, tmp_path, sfuq_cli):
    """One study name, two seeds, one directory, started at once: whichever takes the lock
    first wins; the other is refused by the lock, or, if it comes after the winner has
    finished, because the directory holds a study."""
    out = tmp_path / "shared"
    paths = {20261214: smoke_folder(tmp_path / "a"), 777: smoke_folder(tmp_path / "b", seed=777)}
    procs = {seed: subprocess.Popen([sys.executable, "-c", CLI, *run_args(p, out)],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for seed, p in paths.items()}
    results = {seed: (p.wait(timeout=300), p.communicate()[1]) for seed, p in procs.items()}
    winners = [seed for seed, (rc, _) in results.items() if rc == 0]
    assert len(winners) == 1, results
    (loser,) = set(results) - set(winners)
    rc, err = results[loser]
    assert rc == 2
    line = sfuq_cli.one_line(err)
    # refused by the lock while the winner wrote, or by the winner's finished study
    assert ("another sfuq run is writing here" in line
            or "already holds study 'smoke' (seed" in line), line
    m = load_manifest(out)
    assert m["status"] == "complete" and m["seed"] == winners[0]
    verify_study(out)
    assert_same_results(out, references[winners[0]])


def test_sigkill_of_the_writer_leaves_no_stale_lock(references, tmp_path, sfuq_cli):
    path = smoke_folder(tmp_path)
    out = tmp_path / "out"
    proc = start_gated(path, out, tmp_path / "never", after=3)
    try:
        wait_for(proc, out, 3)
        assert lock.holder(out)["pid"] == proc.pid
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert lock.holder(out) is None  # the kernel released it with the process
    assert json.loads((out / lock.LOCK_NAME).read_text())["pid"] == proc.pid  # stale record
    m = load_manifest(out)
    assert m["status"] == "running"
    assert {r: len(x["chunks"]) for r, x in m["runs"].items()} == {"ceiling": 2, "sobol": 1}

    # nobody writes it any more: a report is refused as incomplete, unless partial
    status, _, err = sfuq_cli(["report", out, "--no-figures"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert "the study is running, but no sfuq run is writing it" in line
    assert "sobol (1 of 8 chunks), map (not started), sensitivity_map (not started)" in line
    assert "--resume" in line and "--partial" in line
    assert not (out / "report.md").exists()
    status, _, err = sfuq_cli(["report", out, "--no-figures", "--partial"])
    assert status == 0, err
    md = (out / "report.md").read_text()
    assert md.splitlines()[0] == (
        "PARTIAL REPORT: the study is running, not complete; runs missing: sobol (1 of 8 "
        "chunks), map (not started), sensitivity_map (not started), frontier (not started), "
        "shapley (not started). "
        "Only the complete runs are analysed.")
    assert "## Spread of the ceiling" in md and "## Sobol' sensitivity indices" not in md
    html = (out / "report.html").read_text()
    assert html.index("PARTIAL REPORT") < html.index("<h1>")
    status, out_text, err = sfuq_cli(["verify", out])
    assert status == 2 and "the study is running" in sfuq_cli.one_line(err)
    assert sfuq_cli(["verify", out, "--partial"])[0] == 0

    # --resume needs no clean-up and gives the uninterrupted results
    status, _, err = sfuq_cli(run_args(path, out, "--resume"))
    assert status == 0, err
    m = load_manifest(out)
    assert m["status"] == "complete" and m["sessions"][-1]["reused"] == 3
    verify_study(out)
    assert_same_results(out, references[20261214])
    assert lock.holder(out) is None


# --- no silent overwrite ----------------------------------------------------------------------


def test_a_fresh_run_does_not_replace_a_study_unless_asked(references, tmp_path, sfuq_cli,
                                                         monkeypatch):
    out = tmp_path / "out"
    shutil.copytree(references[777], out)
    before = snapshot(out)
    created = load_manifest(out)["created"]
    path = smoke_folder(tmp_path / "new")
    status, _, err = sfuq_cli(run_args(path, out))
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert (f"{out}: already holds study 'smoke' (seed 777, status complete, created {created})"
            in line and "--resume" in line and "--overwrite" in line), line
    # the two commands to paste: continue the stored study, or replace it with this one
    stored = load_manifest(out)["study"]["path"]
    assert f"`sfuq run {stored} --resume --out {out}" in line, line
    assert f"`sfuq run {path} --overwrite --out {out}`" in line, line
    assert snapshot(out) == before
    status, _, err = sfuq_cli(run_args(path, out, "--resume", "--overwrite"))
    assert status == 2 and "exclude each other" in sfuq_cli.one_line(err)
    assert snapshot(out) == before

    # --overwrite: the old results go only once the new manifest has replaced the old one
    seen = {}
    real = runner._remove_old_results

    def removal(d):
        seen["manifest"] = json.loads((d / "manifest.json").read_text())
        seen["old_files"] = snapshot(d)
        real(d)

    monkeypatch.setattr(runner, "_remove_old_results", removal)
    small = smoke_folder(tmp_path / "small", name="smoke")
    small.write_text(small.read_text().split("[sobol]")[0] + "[execution]\nchunk_size = 240\n")
    status, _, err = sfuq_cli(run_args(small, out, "--overwrite"))
    assert status == 0, err
    assert seen["manifest"]["seed"] == 20261214 and seen["manifest"]["runs"] == {}
    assert {k: v for k, v in seen["old_files"].items() if k != "manifest.json"} == {
        k: v for k, v in before.items() if k != "manifest.json"}  # all still there then
    m = load_manifest(out)
    assert list(m["runs"]) == ["ceiling"] and m["status"] == "complete"
    # nothing of the old study is left: only the new run's files, no directory moved aside
    assert sorted(p.name for p in out.iterdir()) == [lock.LOCK_NAME, "manifest.json", "runs"]
    assert [p.name for p in (out / "runs").iterdir()] == ["ceiling"]
    assert check_study(out).unrecorded == []
    verify_study(out)
    assert (chunk_hashes(m)["ceiling"]
            == chunk_hashes(load_manifest(references[20261214]))["ceiling"])


# --- resume only the same model ---------------------------------------------------------------


def _copy_package(tmp_path: Path) -> Path:
    dst = tmp_path / "pkg"
    shutil.copytree(ROOT / "src" / "sfuq", dst / "sfuq",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return dst


FINGERPRINTS = r"""
import importlib, json, sys
sys.dont_write_bytecode = True
for line in sys.stdin:
    pkg = line.rstrip("\n")
    for name in [m for m in sys.modules if m == "sfuq" or m.startswith("sfuq.")]:
        del sys.modules[name]
    sys.path.insert(0, pkg)
    importlib.invalidate_caches()
    try:
        from sfuq import fingerprint
        print(json.dumps([fingerprint.__file__, fingerprint.model_fingerprint()]), flush=True)
    finally:
        sys.path.remove(pkg)
"""


class Fingerprints:
    """The fingerprint computed by another copy of sfuq: one interpreter (not this one) that
    imports every sfuq module afresh from the copy at each request, so that the third-party
    modules are imported once for all the copies a test asks about."""

    def __init__(self):
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
        self.proc = subprocess.Popen([sys.executable, "-c", FINGERPRINTS], env=env, text=True,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def __call__(self, pkg: Path) -> dict:
        self.proc.stdin.write(f"{pkg}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, f"the fingerprint of {pkg} failed (status {self.proc.wait()})"
        file, fingerprint = json.loads(line)
        assert Path(file).is_relative_to(pkg), file  # the copy's code, not this sfuq's
        return fingerprint

    def close(self) -> None:
        self.proc.stdin.close()
        assert self.proc.wait(timeout=60) == 0


@pytest.fixture
def fingerprint_of():
    """``fingerprint_of(pkg) -> dict``: :class:`Fingerprints` for one test."""
    f = Fingerprints()
    try:
        yield f
    finally:
        if f.proc.poll() is None:
            f.close()


def test_the_fingerprint_covers_the_model_code_and_the_version(tmp_path, fingerprint_of):
    here = model_fingerprint()
    assert sorted(here["modules"]) == sorted(f"{m}.py" for m in MODEL_MODULES)
    pkg = _copy_package(tmp_path)
    assert fingerprint_of(pkg) == here  # (the copy is the same code)
    kernel = pkg / "sfuq" / "_kernel.py"
    kernel.write_bytes(kernel.read_bytes().replace(b"\n", b"\r\n"))  # another checkout's EOLs
    assert fingerprint_of(pkg) == here
    for module in ("_kernel", "staging", "priors/families"):
        src = pkg / "sfuq" / f"{module}.py"
        src.write_text(src.read_text() + "# an edit\n")
        other = fingerprint_of(pkg)
        assert other["sha256"] != here["sha256"]
        assert f"{module}.py" in fingerprint_difference(other)
    shutil.rmtree(pkg)
    pkg = _copy_package(tmp_path)
    init = pkg / "sfuq" / "__init__.py"
    init.write_text(init.read_text().replace(f'"{here["sfuq_version"]}"', '"9.9.9"'))
    other = fingerprint_of(pkg)
    assert other["sfuq_version"] == "9.9.9" and other["modules"] == here["modules"]
    assert f"version 9.9.9 -> {here['sfuq_version']}" in fingerprint_difference(other)
    assert fingerprint_difference(here) is None


def test_resume_refuses_results_of_another_model(references, tmp_path, sfuq_cli,
                                                  fingerprint_of):
    ref = references[20261214]
    assert load_manifest(ref)["fingerprint"] == model_fingerprint()
    path = smoke_folder(tmp_path)
    out = tmp_path / "out"
    shutil.copytree(ref, out)
    mpath = out / "manifest.json"
    m = json.loads(mpath.read_text())
    m["status"] = "interrupted"  # as if an older sfuq had been stopped here
    pkg = _copy_package(tmp_path)
    kernel = pkg / "sfuq" / "_kernel.py"
    kernel.write_text(kernel.read_text() + "# a kernel change\n")
    m["fingerprint"] = fingerprint_of(pkg)
    mpath.write_text(json.dumps(m))
    before = snapshot(out)
    status, _, err = sfuq_cli(run_args(path, out, "--resume"))
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert "refusing to resume" in line and "changed: _kernel.py" in line, line
    assert f"sfuq run {path} --overwrite" in line
    assert snapshot(out) == before
    del m["fingerprint"]  # no fingerprint: an unknown model, refused too
    mpath.write_text(json.dumps(m))
    status, _, err = sfuq_cli(run_args(path, out, "--resume"))
    assert status == 2 and "recorded with no model fingerprint" in sfuq_cli.one_line(err)
    # starting again as the message says works
    status, _, err = sfuq_cli(run_args(path, out, "--overwrite"))
    assert status == 0, err
    assert_same_results(out, ref)


# --- reports and sfuq verify from verified data only ------------------------------------------


def _flip_byte(path: Path) -> None:
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0x01
    path.write_bytes(bytes(data))


def _add_extra_file(out: Path) -> Path:
    """Replace a chunk's reduction file by other bytes, recorded in the manifest."""
    import hashlib

    mpath = out / "manifest.json"
    m = json.loads(mpath.read_text())
    extra = out / "runs" / "sobol" / "chunk-00001.reductions.npz"
    extra.write_bytes(b"reduction bytes " * 64)
    m["runs"]["sobol"]["chunks"]["1"]["files"]["reductions"] = {
        "file": extra.name, "bytes": extra.stat().st_size,
        "sha256": hashlib.sha256(extra.read_bytes()).hexdigest()}
    mpath.write_text(json.dumps(m))
    return extra


@pytest.mark.parametrize("damage", ["sample_table", "extra_file", "missing_chunk"])
def test_report_refuses_a_tampered_study(references, tmp_path, sfuq_cli, damage):
    out = tmp_path / "out"
    shutil.copytree(references[20261214], out)
    extra = _add_extra_file(out)
    assert verify_study(out)["map"]["points"] == 480  # the extra file checks out
    if damage == "sample_table":
        target = out / "runs" / "sobol" / "samples.parquet"
        _flip_byte(target)
        fragment = "sample table was altered"
    elif damage == "extra_file":
        target = extra
        target.write_bytes(target.read_bytes()[:-3])
        fragment = "chunk is truncated or altered"
    else:
        target = out / "runs" / "sensitivity_map" / "chunk-00004.points.parquet"
        target.unlink()
        fragment = "chunk file is missing"
    with pytest.raises(InputFileError) as info:
        verify_study(out)
    assert str(target) in str(info.value) and fragment in str(info.value)
    status, _, err = sfuq_cli(["report", out, "--no-figures"])
    assert status == 2
    line = sfuq_cli.one_line(err)
    assert str(target) in line and fragment in line, line
    assert not (out / "report.md").exists()
    # a partial report does not accept damaged files either
    assert sfuq_cli(["report", out, "--no-figures", "--partial"])[0] == 2


def test_verify_good_and_bad_directories(references, tmp_path, sfuq_cli):
    out = tmp_path / "out"
    shutil.copytree(references[20261214], out)
    extra = _add_extra_file(out)
    status, text, err = sfuq_cli(["verify", out])
    assert status == 0, err
    lines = text.splitlines()
    m = load_manifest(out)
    assert lines[0] == (f"{out / 'manifest.json'}: study 'smoke', seed 20261214, status "
                        f"complete, created {m['created']}, updated {m['updated']}")
    assert lines[1].startswith(f"model: sfuq {m['sfuq_version']}, fingerprint "
                               f"{m['fingerprint']['sha256'][:12]} (the same as this sfuq's")
    rows = {r: x["table_rows"] for r, x in m["runs"].items()}
    for run, n in N_CHUNKS.items():
        tables = "; ".join(f"{t} {k} rows" for t, k in rows[run].items())
        samples = m["runs"][run]["samples_file"]["rows"]
        assert (f"run {run}: complete, {n} of {n} chunk(s); {tables}; sample table {samples} "
                "rows") in lines
    # every chunk: its tables and its reductions (sobol, map and shapley chunks have two
    # tables), but the map's reductions are one merged file; one sample table per run
    n_files = (2 * sum(N_CHUNKS.values()) + m["runs"]["sobol"]["n_chunks"]
               + m["runs"]["shapley"]["n_chunks"] + 1 + len(N_CHUNKS))
    assert f"checked {n_files} file(s), " in text
    assert lines[-1] == "OK: every recorded file matches the manifest and the study is complete"

    # every problem is listed, the first one is the error
    (out / "runs" / "ceiling" / "chunk-00001.ceilings.parquet").unlink()
    _flip_byte(extra)
    stray = out / "runs" / "map" / "chunk-00009.points.parquet"
    stray.write_bytes(b"not recorded")
    status, text, err = sfuq_cli(["verify", out])
    assert status == 2
    bad = [ln for ln in text.splitlines() if ln.startswith("BAD ")]
    assert len(bad) == 2
    assert "chunk-00001.ceilings.parquet: runs.ceiling.chunks[1].ceilings: chunk file is " \
           "missing" in bad[0]
    assert f"{extra}: runs.sobol.chunks[1].reductions: chunk was altered" in bad[1]
    assert "not recorded in the manifest (never read): runs/map/chunk-00009.points.parquet" \
        in text
    line = sfuq_cli.one_line(err)
    assert line.startswith(f"sfuq verify: error: {out}: 2 problem(s), the first: ")
    assert "chunk-00001.ceilings.parquet" in line

    status, _, err = sfuq_cli(["verify", tmp_path / "nowhere"])
    assert status == 2 and "no such results directory" in sfuq_cli.one_line(err)
    (tmp_path / "empty").mkdir()
    status, _, err = sfuq_cli(["verify", tmp_path / "empty"])
    assert status == 2 and "no manifest: not a results directory" in sfuq_cli.one_line(err)


def test_verified_loading_still_reads_the_recorded_tables(references, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(references[20261214], out)
    rows = verify_study(out)
    m = load_manifest(out)
    assert rows == {r: x["table_rows"] for r, x in m["runs"].items()}
    assert len(load_run(out, "map", "points")) == rows["map"]["points"]
    with pytest.raises(SfuqError, match="not complete"):
        m["runs"]["map"]["status"] = "running"
        m["status"] = "failed"
        (out / "manifest.json").write_text(json.dumps(m))
        verify_study(out)
    assert verify_study(out, allow_incomplete=True)["map"] == rows["map"]
