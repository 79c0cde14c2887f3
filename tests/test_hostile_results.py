"""Hostile results directories: stored data that must not be turned against its reader.

A results directory may come from anyone. Each case below is a directory a stranger could hand
over (a symlinked lock or report, names that climb out of the directory, counts that would
allocate terabytes, files that pass their checksum but are not what they claim); each goes
through the command line (``sfuq run``, ``verify``, ``report``, ``compare``) and must end with
exit status 2 and one line naming the file and the key, or 0 where that is the honest outcome,
and nothing outside the directory may be read or written: every file outside keeps its bytes
and modification time, no file appears, and no file outside is opened.

The last test mutates a real manifest at random (Hypothesis) and asks the same of ``sfuq
verify`` and ``sfuq report``.
"""

from __future__ import annotations

import builtins
import hashlib
import io
import json
import os
import shutil
import textwrap
import zipfile
from pathlib import Path

import numpy as np
import pytest

from sfuq import storage
from sfuq.errors import InputFileError
from sfuq.results import load_run
from sfuq.runner import run_study
from sfuq.study import load_study

ROOT = Path(__file__).resolve().parents[1]

SMALL = """\
name = "hostile"
priors = "priors/default.toml"
seed = 5

[ceiling]
sampler = "sobol"
samples = 8
pressures = [1.0]

[execution]
chunk_size = 40
"""
# 2 samples per chunk (a ceiling counts as 20 evaluations): 4 chunks


@pytest.fixture(scope="module")
def stored(tmp_path_factory):
    """The small study, run once: (study file, results directory)."""
    base = tmp_path_factory.mktemp("hostile-ref")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    path = base / "study.toml"
    path.write_text(textwrap.dedent(SMALL))
    out = base / "out"
    run_study(load_study(path), out, quiet=True)
    return path, out


@pytest.fixture
def study(stored, tmp_path):
    """A fresh copy of the stored study in ``tmp_path/home/study``, a file ``victim`` beside it
    (outside the study), and the study file."""
    path, ref = stored
    out = tmp_path / "home" / "study"
    shutil.copytree(ref, out)
    victim = tmp_path / "home" / "victim.txt"
    victim.write_text("a file of the user's, outside the study\n")
    return out, victim, path


def outside(base: Path, study_dir: Path) -> dict[str, tuple[str, int]]:
    """Every file under ``base`` but outside ``study_dir``: its SHA-256 and mtime [ns]
    (symbolic links as links, never followed)."""
    snap = {}
    for root, dirs, files in os.walk(base, followlinks=False):
        r = Path(root)
        if r == study_dir or study_dir in r.parents:
            continue
        for name in files + [d for d in dirs if (r / d).is_symlink()]:
            p = r / name
            st = os.lstat(p)
            data = (os.readlink(p).encode() if p.is_symlink() else p.read_bytes())
            snap[str(p)] = (hashlib.sha256(data).hexdigest(), st.st_mtime_ns)
    return snap


@pytest.fixture
def opened(monkeypatch):
    """Every path opened by this process (``open``, ``io.open``, ``os.open``) while the test
    runs, resolved."""
    seen: list[Path] = []
    real_open, real_io_open, real_os_open = builtins.open, io.open, os.open

    def note(file):
        if isinstance(file, str | bytes | os.PathLike):
            try:
                seen.append(Path(os.fsdecode(file)).resolve())
            except (OSError, RuntimeError):
                seen.append(Path(os.fsdecode(file)))

    def b_open(file, *a, **k):
        note(file)
        return real_open(file, *a, **k)

    def i_open(file, *a, **k):
        note(file)
        return real_io_open(file, *a, **k)

    def o_open(file, *a, **k):
        note(file)
        return real_os_open(file, *a, **k)

    monkeypatch.setattr(builtins, "open", b_open)
    monkeypatch.setattr(io, "open", i_open)
    monkeypatch.setattr(os, "open", o_open)
    return seen


def opened_under(seen: list[Path], base: Path, study_dir: Path, *allowed: Path) -> list[Path]:
    """The paths opened under ``base`` but outside ``study_dir`` (and not ``allowed``)."""
    base, study_dir = base.resolve(), study_dir.resolve()
    ok = {a.resolve() for a in allowed}
    return [p for p in seen if (p == base or base in p.parents)
            and not (p == study_dir or study_dir in p.parents) and p not in ok]


def edit_manifest(out: Path, change) -> None:
    path = out / "manifest.json"
    m = json.loads(path.read_text())
    change(m)
    path.write_text(json.dumps(m))


def rehash(out: Path, run: str, index: str, table: str, data: bytes) -> Path:
    """Replace a chunk file by ``data`` and record its size and SHA-256 in the manifest, as a
    careful forger would."""
    def change(m):
        rec = m["runs"][run]["chunks"][index]["files"][table]
        rec["bytes"] = len(data)
        rec["sha256"] = hashlib.sha256(data).hexdigest()
        (out / "runs" / run / rec["file"]).write_bytes(data)
    edit_manifest(out, change)
    m = json.loads((out / "manifest.json").read_text())
    return out / "runs" / run / m["runs"][run]["chunks"][index]["files"][table]["file"]


REPORT = ["--no-figures", "--n-jobs", "1", "--n-boot", "20"]


def refused(sfuq_cli, argv, *fragments) -> str:
    status, _, err = sfuq_cli(argv)
    assert status == 2, err
    line = sfuq_cli.one_line(err)
    for f in fragments:
        assert str(f) in line, (f, line)
    return line


# --- the lock ---------------------------------------------------------------------------------


def test_a_lock_symlinked_to_a_file_elsewhere_is_refused_by_run(study, tmp_path, sfuq_cli):
    out, victim, path = study
    lock = out / ".sfuq.lock"
    lock.unlink()
    lock.symlink_to(victim)
    before = outside(tmp_path, out)
    # resume, and a fresh run into a new directory holding only the link
    refused(sfuq_cli, ["run", path, "--out", out, "--resume"], lock, "symbolic link")
    fresh = tmp_path / "home" / "fresh"
    fresh.mkdir()
    (fresh / ".sfuq.lock").symlink_to(victim)
    before = outside(tmp_path, out)
    refused(sfuq_cli, ["run", path, "--out", fresh], fresh / ".sfuq.lock", "symbolic link")
    assert outside(tmp_path, out) == before
    assert victim.read_text() == "a file of the user's, outside the study\n"
    assert sorted(p.name for p in fresh.iterdir()) == [".sfuq.lock"]


@pytest.mark.parametrize("command", ["verify", "report", "run"])
def test_a_dangling_lock_symlink_creates_nothing(study, tmp_path, sfuq_cli, command):
    out, _, path = study
    lock = out / ".sfuq.lock"
    lock.unlink()
    target = tmp_path / "home" / "created-by-sfuq"
    lock.symlink_to(target)
    before = outside(tmp_path, out)
    argv = {"verify": ["verify", out], "report": ["report", out, *REPORT],
            "run": ["run", path, "--out", out, "--resume"]}[command]
    refused(sfuq_cli, argv, lock, "symbolic link")
    assert not target.exists()
    assert outside(tmp_path, out) == before


def test_readers_create_no_lock_file(study, tmp_path, sfuq_cli):
    out, _, _ = study
    (out / ".sfuq.lock").unlink()
    status, _, err = sfuq_cli(["verify", out])
    assert status == 0, err
    assert not (out / ".sfuq.lock").exists()
    status, _, err = sfuq_cli(["report", out, *REPORT])
    assert status == 0, err
    assert not (out / ".sfuq.lock").exists()


# --- the report's outputs ---------------------------------------------------------------------


@pytest.mark.parametrize("target", ["report.md", "report.html", "tables", "figures"])
def test_a_symlinked_report_output_is_refused_not_followed(study, tmp_path, sfuq_cli, target):
    out, victim, _ = study
    link = out / target
    if target in ("tables", "figures"):
        elsewhere = tmp_path / "home" / "elsewhere"
        elsewhere.mkdir()
        (elsewhere / "kept.csv").write_text("x\n")
        link.symlink_to(elsewhere, target_is_directory=True)
    else:
        link.symlink_to(victim)
    before = outside(tmp_path, out)
    refused(sfuq_cli, ["report", out, *REPORT], link, "symbolic link")
    assert outside(tmp_path, out) == before
    assert not (out / "report.md").is_file() or target == "report.md"


def test_a_symlinked_table_file_is_replaced_not_followed(study, tmp_path, sfuq_cli):
    out, victim, _ = study
    status, _, err = sfuq_cli(["report", out, *REPORT])
    assert status == 0, err
    table = next((out / "tables").glob("*.csv"))
    table.unlink()
    table.symlink_to(victim)
    before = outside(tmp_path, out)
    status, _, err = sfuq_cli(["report", out, *REPORT])
    assert status == 0, err  # stale tables are removed (the link, not its target) and rebuilt
    assert table.is_file() and not table.is_symlink()
    assert outside(tmp_path, out) == before


# --- names in the manifest --------------------------------------------------------------------


@pytest.mark.parametrize("name", ["../../../x", "/tmp/sfuq-hostile-abs", "a/b", "..", ""])
def test_a_study_name_that_is_not_a_plain_name_is_refused(study, tmp_path, sfuq_cli,
                                                          monkeypatch, name):
    out, _, _ = study
    other = tmp_path / "home" / "other"
    shutil.copytree(out, other)
    for d in (out, other):
        edit_manifest(d, lambda m: m["study"].update(name=name))
    monkeypatch.chdir(tmp_path / "home")
    before = outside(tmp_path, out)
    line = refused(sfuq_cli, ["compare", out, other, *REPORT], out / "manifest.json",
                   "study.name", "not a plain name")
    assert json.dumps(name) in line
    assert outside(tmp_path, out) == before
    assert not Path("/tmp/sfuq-hostile-abs").exists()
    refused(sfuq_cli, ["verify", out], "study.name")
    refused(sfuq_cli, ["report", out, *REPORT], "study.name")


def test_compare_builds_its_default_folder_from_sanitized_labels(study, tmp_path, sfuq_cli,
                                                                 monkeypatch):
    out, _, _ = study
    other = tmp_path / "home" / "other"
    shutil.copytree(out, other)
    monkeypatch.chdir(tmp_path / "home")
    status, text, err = sfuq_cli(["compare", out, other, "--labels", "../../up,/abs/x",
                                  *REPORT])
    assert status in (0, 1), err  # 1: a comparison the two identical studies cannot make
    made = [p for p in (tmp_path / "home" / "reports" / "compare").iterdir()]
    assert [p.name for p in made] == ["up-vs-abs_x"], made
    assert not (tmp_path / "up").exists() and not Path("/abs").exists()


@pytest.mark.parametrize("name", ["../../../../etc", "/etc", "..", "ceiling/../../x"])
def test_a_run_name_that_climbs_out_is_refused(study, tmp_path, sfuq_cli, opened, name):
    out, _, _ = study
    edit_manifest(out, lambda m: m["runs"].update({name: m["runs"].pop("ceiling")}))
    before = outside(tmp_path, out)
    for argv in (["verify", out], ["report", out, *REPORT]):
        line = refused(sfuq_cli, argv, out / "manifest.json", f"runs.{name}",
                       "not a plain name")
        assert "OK" not in line
    assert outside(tmp_path, out) == before
    assert not [p for p in opened if str(p).startswith("/etc")]


@pytest.mark.parametrize("field", ["file", "table"])
def test_a_chunk_or_table_name_that_climbs_out_is_refused(study, tmp_path, sfuq_cli, field):
    out, victim, _ = study

    def change(m):
        files = m["runs"]["ceiling"]["chunks"]["1"]["files"]
        if field == "file":
            files["ceilings"]["file"] = "../../../victim.txt"
        else:
            files["../../x"] = files.pop("ceilings")
    edit_manifest(out, change)
    key = ("runs.ceiling.chunks[1].ceilings.file" if field == "file"
           else "runs.ceiling.chunks[1].files")
    refused(sfuq_cli, ["verify", out], out / "manifest.json", key, "not a plain name")


def test_a_run_directory_symlinked_outside_is_refused(study, tmp_path, sfuq_cli, opened):
    out, _, _ = study
    elsewhere = tmp_path / "home" / "elsewhere"
    shutil.move(out / "runs" / "ceiling", elsewhere)
    (out / "runs" / "ceiling").symlink_to(elsewhere, target_is_directory=True)
    before = outside(tmp_path, out)
    opened.clear()
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "runs" / "ceiling", "outside")
    assert not opened_under(opened, tmp_path, out)
    assert outside(tmp_path, out) == before


def test_a_chunk_symlinked_to_an_identical_copy(study, tmp_path, sfuq_cli, opened):
    out, _, _ = study
    chunk = out / "runs" / "ceiling" / "chunk-00001.ceilings.parquet"
    inner = out / "copy.parquet"
    shutil.copy(chunk, inner)
    chunk.unlink()
    chunk.symlink_to(inner)  # inside the directory: the honest outcome is OK
    status, text, err = sfuq_cli(["verify", out])
    assert status == 0, err
    assert "OK" in text
    outer = tmp_path / "home" / "copy.parquet"
    shutil.move(inner, outer)
    chunk.unlink()
    chunk.symlink_to(outer)  # outside: never read
    before = outside(tmp_path, out)
    opened.clear()
    refused(sfuq_cli, ["verify", out], chunk, "runs.ceiling.chunks[1].ceilings", "outside")
    refused(sfuq_cli, ["report", out, *REPORT], chunk, "outside")
    assert not opened_under(opened, tmp_path, out)
    assert outside(tmp_path, out) == before


# --- counts and sizes -------------------------------------------------------------------------


@pytest.mark.parametrize(("key", "value", "fragment"), [
    ("n_chunks", 10**12, "runs.ceiling.n_chunks: 1000000000000 is outside [0, 1000000]"),
    ("n_chunks", 5, "runs.ceiling.n_chunks: 5 chunks, but 8 rows of 2 per chunk make 4"),
    ("n_chunks", -1, "runs.ceiling.n_chunks: -1 is outside"),
    ("n_chunks", "4", "runs.ceiling.n_chunks: expected an integer"),
    ("n_chunks", 4.0, "runs.ceiling.n_chunks: expected an integer"),
    ("n_chunks", True, "runs.ceiling.n_chunks: expected an integer"),
    ("rows", 10**30, "does not fit in 64 bits"),
    ("replicates", 10**9, "runs.ceiling.replicates"),
    ("pressures", "1 bar", "runs.ceiling.pressures: expected a list"),
    ("pressures", [float("nan")], "runs.ceiling.pressures[0]: expected a finite number"),
    ("tables", ["ceilings", "ceilings"], "runs.ceiling.tables[1]: 'ceilings' listed twice"),
    ("chunks", [], "runs.ceiling.chunks: expected a table"),
    ("status", "done", "runs.ceiling.status: unknown status"),
])
def test_counts_and_types_are_checked_before_use(study, sfuq_cli, key, value, fragment):
    out, _, _ = study
    edit_manifest(out, lambda m: m["runs"]["ceiling"].__setitem__(key, value))
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", fragment)


@pytest.mark.parametrize(("change", "fragment"), [
    (lambda m: m["runs"]["ceiling"]["chunks"].update({"99": m["runs"]["ceiling"]["chunks"]["0"]}),
     "runs.ceiling.chunks[99]: not a chunk of this run (it has chunks 0 to 3)"),
    (lambda m: m["runs"]["ceiling"]["chunks"].update({"01": m["runs"]["ceiling"]["chunks"]["0"]}),
     "runs.ceiling.chunks[01]: not a chunk of this run"),
    (lambda m: m["runs"]["ceiling"]["chunks"]["0"].update(index=3),
     "runs.ceiling.chunks[0].index: 3, the record's key is 0"),
    (lambda m: m["runs"]["ceiling"]["chunks"]["0"]["files"]["ceilings"].update(bytes=2**50),
     "runs.ceiling.chunks[0].ceilings.bytes"),
    (lambda m: m["runs"]["ceiling"]["chunks"]["0"]["files"]["ceilings"].update(sha256=1),
     "runs.ceiling.chunks[0].ceilings.sha256: expected 64 hexadecimal digits"),
    (lambda m: m["runs"]["ceiling"]["chunks"]["0"]["files"].pop("ceilings"),
     "runs.ceiling.chunks[0]: no file recorded for table(s) ceilings"),
    (lambda m: m["runs"]["ceiling"].pop("n_chunks"), "runs.ceiling.n_chunks: missing"),
    (lambda m: m.update(runs=[1, 2]), "runs: expected a table"),
    (lambda m: m.pop("runs"), "runs: missing"),
    (lambda m: m.update(kind="zip"), "kind: not a manifest of sfuq run"),
    (lambda m: m.update(seed=-1), "seed: -1 is outside"),
    (lambda m: m.update(status=None), "status: unknown status null"),
    (lambda m: m.update(extra=json.loads("[" * 40 + "]" * 40)), "nested deeper than 32"),
])
def test_the_manifest_schema_names_the_key(study, sfuq_cli, change, fragment):
    out, _, _ = study
    edit_manifest(out, change)
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", fragment)


def _with_designs(m, change) -> None:
    """A run record with a pooled design and a per-choice one after it (as a ``shapley`` run
    with an uncertain model choice records them), then ``change`` applied to the record."""
    rec = m["runs"]["ceiling"]
    rec["design"] = {"rows": 4, "n_var": 2, "names": ["isp_upper"]}
    rec["design_by_model"] = [{"choice": "staging", "model_code": 1,
                               "model_value": "idealized", "offset": 4,
                               "design": {"rows": 4, "n_var": 2, "names": ["isp_upper"]}}]
    change(rec)


def _split(**kv):
    return lambda rec: rec["design_by_model"][0].update(kv)


@pytest.mark.parametrize(("change", "fragment"), [
    (lambda rec: rec.update(design_by_model="xy"),
     "runs.ceiling.design_by_model: expected a list, got a string"),
    (lambda rec: rec.update(design_by_model={"a": 1}),
     "runs.ceiling.design_by_model: expected a list, got a table"),
    (lambda rec: rec.update(design_by_model=5),
     "runs.ceiling.design_by_model: expected a list, got an integer"),
    (lambda rec: rec.update(design_by_model=["xy"]),
     "runs.ceiling.design_by_model[0]: expected a table"),
    (lambda rec: rec.update(design_by_model=rec["design_by_model"] * 40),
     "runs.ceiling.design_by_model: 40 entries, at most"),
    (_split(offset="abc"), "runs.ceiling.design_by_model[0].offset: expected an integer"),
    (_split(offset=3), "runs.ceiling.design_by_model[0].offset: 3, but the designs before it "
     "end at row 4"),
    (_split(choice="colour"), "runs.ceiling.design_by_model[0].choice: \"colour\" is not a "
     "model choice; one of ascent, staging, dv_split expected"),
    (_split(model_code=64), "runs.ceiling.design_by_model[0].model_code: 64 is outside [0, 63]"),
    (_split(model_value=1), "runs.ceiling.design_by_model[0].model_value: expected a string"),
    (_split(design={"n_var": 2}), "runs.ceiling.design_by_model[0].design.rows: missing"),
    (_split(design={"rows": 0}), "runs.ceiling.design_by_model[0].design.rows: 0 is outside"),
    (_split(design={"rows": 4, "names": [1]}),
     "runs.ceiling.design_by_model[0].design.names[0]: expected a string"),
    (_split(design={"rows": 5}), "runs.ceiling.design_by_model: the designs hold 9 rows, more "
     "than the run's 8 rows"),
    (lambda rec: rec["design_by_model"][0].pop("design"),
     "runs.ceiling.design_by_model[0].design: missing"),
    (lambda rec: rec.pop("design"), "runs.ceiling.design: missing"),
    (lambda rec: rec["design"].pop("rows"), "runs.ceiling.design.rows: missing"),
    (lambda rec: rec["design"].update(n_var="2"), "runs.ceiling.design.n_var: expected an "
     "integer"),
    (lambda rec: rec["design"].update(names="isp_upper"), "runs.ceiling.design.names: "
     "expected a list"),
])
def test_per_choice_designs_are_checked_before_use(study, sfuq_cli, change, fragment):
    out, _, _ = study
    edit_manifest(out, lambda m: _with_designs(m, change))
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", fragment)


def test_well_formed_per_choice_designs_pass_the_schema(study):
    out, _, _ = study
    edit_manifest(out, lambda m: _with_designs(m, lambda rec: None))
    storage.validate_manifest(json.loads((out / "manifest.json").read_text()),
                              out / "manifest.json")


# --- the format of the results ----------------------------------------------------------------


@pytest.mark.parametrize(("change", "found"), [
    (lambda m: m.update(format=1), "results of format 1,"),
    (lambda m: m.update(format=99), "results of format 99,"),
    (lambda m: m.update(format="2"), 'results of format "2",'),
    (lambda m: m.update(format=True), "results of format true,"),
    (lambda m: m.pop("format"), "results of no format recorded,"),
])
def test_results_of_another_format_are_refused_with_the_command_that_regenerates_them(
        study, sfuq_cli, change, found):
    out, _, path = study
    edit_manifest(out, change)
    recorded = json.loads((out / "manifest.json").read_text())["study"]["path"]
    assert recorded == str(path.resolve())
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", found,
                "this sfuq reads formats "
                f"{', '.join(map(str, storage.READ_FORMATS))} only",
                f"`sfuq run {recorded} --overwrite --out {out}`")
    with pytest.raises(InputFileError, match="format"):
        load_run(out, "ceiling", "ceilings")


@pytest.mark.parametrize("staging", [["reliability"], "optimistic", 3, {"x": "idealized"}])
def test_a_staging_rule_that_is_not_one_is_refused_before_any_analysis(study, sfuq_cli,
                                                                        staging):
    """The analyses solve vehicles under the manifest's staging rule: one that is not a rule
    is refused when the manifest is read (status 2, naming the key), not reported as a failed
    section."""
    out, _, _ = study
    edit_manifest(out, lambda m: m.update(staging=staging))
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", "staging: ",
                "is not a staging rule; one of reliability, idealized expected")


@pytest.mark.parametrize("study_path", ["/tmp/a b.toml", "x; rm -rf ~", 7, None, "-x.toml"])
def test_a_study_path_that_is_not_plain_gives_a_generic_hint(study, sfuq_cli, study_path):
    out, _, _ = study

    def change(m):
        m.update(format=1)
        if study_path is None:
            m["study"].pop("path")
        else:
            m["study"]["path"] = study_path
    edit_manifest(out, change)
    line = refused(sfuq_cli, ["verify", out], out / "manifest.json",
                   f"`sfuq run <study file> --overwrite --out {out}`")
    assert "rm -rf" not in line


def test_results_of_another_format_are_regenerated_as_the_message_says(study, sfuq_cli):
    out, _, path = study
    edit_manifest(out, lambda m: m.update(format=1))
    line = refused(sfuq_cli, ["verify", out], "format 1")
    command = line.split("`")[1].split()
    assert command[:2] == ["sfuq", "run"]
    status, _, err = sfuq_cli(command[1:] + ["--quiet"])
    assert status == 0, err
    assert sfuq_cli(["verify", out])[0] == 0


@pytest.mark.parametrize(("text", "fragment"), [
    ("[" * 100_000 + "]" * 100_000, "manifest is not valid JSON"),
    ('{"kind": "sfuq-study-results", "seed": ' + "9" * 5000 + "}", "manifest is not valid JSON"),
    ("[1, 2]", "expected a table"),
    ("\xff\xfe", "not UTF-8"),
    ('{"kind": "sfuq', "not valid JSON"),
])
def test_a_manifest_that_is_not_json_is_refused(study, sfuq_cli, text, fragment):
    out, _, _ = study
    (out / "manifest.json").write_bytes(text.encode("latin-1") if text == "\xff\xfe"
                                        else text.encode())
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", fragment)


def test_a_manifest_symlinked_outside_is_not_read(study, tmp_path, sfuq_cli, opened):
    out, _, _ = study
    elsewhere = tmp_path / "home" / "manifest.json"
    shutil.move(out / "manifest.json", elsewhere)
    (out / "manifest.json").symlink_to(elsewhere)
    opened.clear()
    refused(sfuq_cli, ["verify", out], out / "manifest.json", "outside")
    assert not opened_under(opened, tmp_path, out)


# --- stored files that pass their checksum but cannot be loaded ---------------------------------


def _npz(**arrays) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, a in arrays.items():
            with zf.open(k + ".npy", "w") as fh:
                np.lib.format.write_array(fh, a, allow_pickle=True)
    return buf.getvalue()


def _promising_npz() -> bytes:
    """An .npz whose one array's header promises 8 TB in a few bytes."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                                "shape": (10**12,)})
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("spread/values.npy", buf.getvalue() + b"\0" * 64)
    return out.getvalue()


def _text_zip() -> bytes:
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w") as zf:
        zf.writestr("readme.txt", "not an array")
    return out.getvalue()


@pytest.mark.parametrize(("case", "data", "fragment"), [
    ("garbage", b"not a zip at all " * 20, "not a readable reduction file"),
    ("object_array", _npz(**{"spread/values": np.array([{"a": 1}, None], dtype=object)}),
     "Python objects"),
    ("text_zip", _text_zip(), "is not an array"),
    ("promising_header", _promising_npz(), "promises"),
    ("truncated_zip", _npz(**{"spread/values": np.arange(50.0)})[:-30],
     "not a readable reduction file"),
])
def test_a_reduction_file_that_cannot_be_loaded_is_refused(study, sfuq_cli, case, data,
                                                           fragment):
    out, _, _ = study
    path = rehash(out, "ceiling", "2", "reductions", data)
    status, _, err = sfuq_cli(["verify", out])
    assert status == 0, err  # size and SHA-256 match: verify checks no more
    line = refused(sfuq_cli, ["report", out, *REPORT], path,
                   "runs.ceiling.chunks[2].reductions", fragment)
    assert "internal error" not in line
    assert not (out / "report.md").exists()


@pytest.mark.parametrize("data", [b"PAR1 garbage PAR1", b"", b"\0" * 4096])
def test_a_parquet_chunk_that_cannot_be_loaded_is_refused(study, sfuq_cli, data):
    out, _, _ = study
    path = rehash(out, "ceiling", "1", "ceilings", data)
    refused(sfuq_cli, ["verify", out], path, "runs.ceiling.chunks[1].ceilings",
            "not a readable Parquet file")
    refused(sfuq_cli, ["report", out, *REPORT], path, "not a readable Parquet file")


def test_the_public_api_refuses_the_same(study):
    from sfuq.errors import InputFileError
    from sfuq.results import iter_reductions, load_ceilings, load_manifest, verify_study

    out, _, _ = study
    assert len(load_ceilings(out, "ceiling")) == 8
    path = rehash(out, "ceiling", "0", "reductions", b"garbage" * 9)
    with pytest.raises(InputFileError, match="not a readable reduction file") as info:
        list(iter_reductions(out, "ceiling"))
    assert str(path) in str(info.value)
    edit_manifest(out, lambda m: m["runs"]["ceiling"].update(n_chunks=10**12))
    for fn in (load_manifest, verify_study, lambda d: load_ceilings(d, "ceiling")):
        with pytest.raises(InputFileError, match=r"runs\.ceiling\.n_chunks"):
            fn(out)


# --- the merged reductions of a map run (format 3) ---------------------------------------------

MAP = """\
name = "hostile-map"
priors = "priors/default.toml"
seed = 5

[map]
sampler = "sobol"
samples = 16
planet_mass = [1.0, 8.0]
surface_pressure = [1.0]
keep_points = false

[execution]
chunk_size = 44
"""
# 2 samples per chunk (2 points + 20 for the ceiling at the one pressure): 8 chunks, one group


@pytest.fixture(scope="module")
def stored_map(tmp_path_factory):
    """A map study that keeps only its merged reductions, run once: (study file, results)."""
    base = tmp_path_factory.mktemp("hostile-map-ref")
    (base / "priors").mkdir()
    shutil.copy(ROOT / "priors" / "default.toml", base / "priors" / "default.toml")
    path = base / "study.toml"
    path.write_text(textwrap.dedent(MAP))
    out = base / "out"
    run_study(load_study(path), out, quiet=True)
    return path, out


@pytest.fixture
def map_study(stored_map, tmp_path):
    path, ref = stored_map
    out = tmp_path / "home" / "study"
    shutil.copytree(ref, out)
    return out


def test_a_map_run_stores_one_merged_reduction_file(map_study, sfuq_cli):
    out = map_study
    rec = json.loads((out / "manifest.json").read_text())["runs"]["map"]
    assert rec["n_chunks"] == 8 and rec[storage.MERGED]["chunks"] == 8
    assert all(c["files"] == {} for c in rec["chunks"].values())
    assert sorted(p.name for p in (out / "runs" / "map").iterdir()) == [
        "merged-00008.reductions.npz", "samples.parquet"]
    assert sfuq_cli(["verify", out])[0] == 0


def _merged(m):
    return m["runs"]["map"][storage.MERGED]


@pytest.mark.parametrize(("change", "fragment"), [
    (lambda m: _merged(m).update(chunks=9), "runs.map.merged_reductions.chunks: 9 is outside"),
    (lambda m: _merged(m).update(chunks=0), "runs.map.merged_reductions.chunks: 0 is outside"),
    (lambda m: _merged(m).update(chunks=True), "runs.map.merged_reductions.chunks: expected an "
     "integer"),
    (lambda m: _merged(m).pop("chunks"), "runs.map.merged_reductions.chunks: missing"),
    (lambda m: _merged(m).update(file="../../victim.txt"), "runs.map.merged_reductions.file"),
    (lambda m: _merged(m).update(bytes=-1), "runs.map.merged_reductions.bytes"),
    (lambda m: _merged(m).pop("sha256"), "runs.map.merged_reductions.sha256: missing"),
    (lambda m: m["runs"]["map"].update(merged_reductions=[1]),
     "runs.map.merged_reductions: expected a table"),
    (lambda m: m["runs"]["map"]["chunks"]["3"]["files"].update(reductions=_merged(m)),
     "runs.map.chunks[3].reductions: chunk 3 is merged into runs.map.merged_reductions"),
])
def test_the_merged_record_is_checked_before_use(map_study, sfuq_cli, change, fragment):
    out = map_study
    edit_manifest(out, change)
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, out / "manifest.json", fragment)


def test_a_merged_file_climbing_out_through_a_link_is_refused(map_study, tmp_path, sfuq_cli):
    out = map_study
    victim = tmp_path / "home" / "victim.npz"
    merged = out / "runs" / "map" / "merged-00008.reductions.npz"
    shutil.copy(merged, victim)
    merged.unlink()
    merged.symlink_to(victim)
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, "runs.map.merged_reductions", "outside")


@pytest.mark.parametrize(("damage", "fragment"), [
    (lambda p: p.unlink(), "merged reduction file is missing"),
    (lambda p: p.write_bytes(p.read_bytes()[:-10]), "merged reduction is truncated or altered"),
])
def test_a_damaged_merged_file_is_refused(map_study, sfuq_cli, damage, fragment):
    out = map_study
    path = out / "runs" / "map" / "merged-00008.reductions.npz"
    damage(path)
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, path, "runs.map.merged_reductions", fragment)


def test_a_merged_file_that_cannot_be_loaded_is_refused(map_study, sfuq_cli):
    out = map_study
    data = b"not a zip at all " * 20

    def change(m):
        rec = _merged(m)
        rec.update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())
        (out / "runs" / "map" / rec["file"]).write_bytes(data)
    edit_manifest(out, change)
    assert sfuq_cli(["verify", out])[0] == 0  # size and SHA-256 match: verify checks no more
    refused(sfuq_cli, ["report", out, *REPORT], "runs.map.merged_reductions",
            "not a readable reduction file")


def test_format_2_results_read_but_are_not_resumed(stored, tmp_path, sfuq_cli):
    """Results of format 2 (reductions per chunk, as this layout still stores them for every
    run but the map) read as they were written; resuming them is refused with the reason."""
    path, ref = stored
    out = tmp_path / "old"
    shutil.copytree(ref, out)
    edit_manifest(out, lambda m: m.update(format=2))
    assert sfuq_cli(["verify", out])[0] == 0
    assert len(load_run(out, "ceiling", "ceilings")) == 8
    refused(sfuq_cli, ["run", path, "--out", out, "--resume", "--quiet"],
            "results of format 2", "--overwrite")


# --- a property: any mutation of a real manifest ------------------------------------------------

try:
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover
    given = None

if given is not None:
    _json = st.recursive(
        st.none() | st.booleans() | st.integers(-2**70, 2**70)
        | st.sampled_from([0, 1, -1, 10**12, 2**63]) | st.floats(allow_nan=True)
        | st.text(max_size=8) | st.sampled_from(["../../x", "/etc", "..", "a/b", "complete"]),
        lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                    max_size=3),
        max_leaves=6)

    def _nodes(v, path=()):
        yield path
        if isinstance(v, dict):
            for k, x in v.items():
                yield from _nodes(x, (*path, k))
        elif isinstance(v, list):
            for i, x in enumerate(v):
                yield from _nodes(x, (*path, i))

    def _mutate(m, data):
        # the storage-owned part of the manifest: the top level and the run records' structure
        nodes = [p for p in _nodes(m) if p and (p[0] != "runs" or len(p) < 3 or p[2] in (
            "status", "n_chunks", "tables", "chunks", "samples_file", "rows", "chunk_samples",
            "table_rows", "reductions", "samples", "replicates", "pressures"))
            and p[0] not in ("priors", "fingerprint", "machine", "config", "units")]
        path = data.draw(st.sampled_from(nodes))
        parent = m
        for k in path[:-1]:
            parent = parent[k]
        last = path[-1]
        action = data.draw(st.sampled_from(["value", "delete", "rename", "nest", "count"]))
        if action == "value":
            parent[last] = data.draw(_json)
        elif action == "delete":
            del parent[last]
        elif action == "rename" and isinstance(parent, dict):
            parent[data.draw(st.sampled_from(["../../x", "/abs", "", ".", "01", "99", "é"])
                             | st.text(max_size=6))] = parent.pop(last)
        elif action == "nest":
            parent[last] = data.draw(st.sampled_from([[parent[last]], {"x": parent[last]}]))
        else:
            parent[last] = data.draw(st.sampled_from([0, -1, 1, 3, 5, 10**12, 2**64, 1.5]))

    @settings(max_examples=40, deadline=None,
              suppress_health_check=[HealthCheck.function_scoped_fixture,
                                     HealthCheck.too_slow])
    @given(data=st.data())
    def test_any_manifest_mutation_is_refused_or_reported(stored, tmp_path_factory, sfuq_cli,
                                                          data):
        _, ref = stored
        base = tmp_path_factory.mktemp("mutation")
        out = base / "study"
        shutil.copytree(ref, out)
        (base / "victim.txt").write_text("outside\n")
        path = out / "manifest.json"
        m = json.loads(path.read_text())
        _mutate(m, data)
        path.write_text(json.dumps(m))
        before = outside(base, out)
        for argv in (["verify", out], ["report", out, *REPORT]):
            status, _, err = sfuq_cli(argv)
            assert status in (0, 2), err
            if status == 2:
                line = sfuq_cli.one_line(err)
                assert "internal error" not in line, line
        assert outside(base, out) == before
        assert sorted(p.name for p in base.iterdir()) == ["study", "victim.txt"]


# --- read-only commands read only the directories they were given ----------------------------


def test_report_and_verify_open_nothing_outside_the_results_and_output(tmp_path, sfuq_cli,
                                                                        opened):
    """The prior files a manifest names (here a chain: the study's file extends another) lie
    outside the results directory: the report describes the priors from the manifest alone and
    neither it nor verify opens them, nor the study file, nor anything else under the study's
    home but the results and the report's output folder."""
    home = tmp_path / "home"
    (home / "priors").mkdir(parents=True)
    shutil.copy(ROOT / "priors" / "default.toml", home / "priors" / "default.toml")
    child = home / "priors" / "child.toml"
    child.write_text('extends = "default.toml"\n\n[isp_upper]\ndist = "uniform"\n'
                     'low = 430.0\nhigh = 460.0\nunit = "s"\nsource = "a test"\n')
    path = home / "study.toml"
    path.write_text(textwrap.dedent(SMALL).replace("priors/default.toml", "priors/child.toml"))
    out, report_out = home / "out", tmp_path / "elsewhere" / "report"
    run_study(load_study(path), out, quiet=True)
    child.write_text("this prior file changed since the run\n")  # and is not read
    opened.clear()
    assert sfuq_cli(["verify", out])[0] == 0
    status, _, err = sfuq_cli(["report", out, "--out", report_out, *REPORT])
    assert status == 0, err
    assert opened, "the patched open saw nothing: the check would not see a read"
    assert any(p == out.resolve() or out.resolve() in p.parents for p in opened)
    assert not opened_under(opened, tmp_path, out, *[p for p in opened
                                                     if report_out.resolve() in p.parents])
    text = (report_out / "report.md").read_text()
    assert "drawn from the resolved priors recorded in the manifest" in text
    assert "the file itself is not read" in text
    chain = (report_out / "tables" / "prior_chain.csv").read_text().splitlines()
    assert chain[0] == "file,role,sha256"
    m = json.loads((out / "manifest.json").read_text())
    assert [row.split(",")[-1] for row in chain[1:]] == [
        c["sha256"] for c in m["priors"]["chain"]]
    assert "430" in (report_out / "tables" / "priors.csv").read_text()


# --- the joins of format 4: the sample table and the chunks' sample ids ------------------------


def _parquet_bytes(table) -> bytes:
    import pyarrow.parquet as pq

    sink = io.BytesIO()
    pq.write_table(table, sink)
    return sink.getvalue()


def test_a_sample_table_without_a_joined_column_is_refused_by_verify_and_report(study,
                                                                                 sfuq_cli):
    import pyarrow.parquet as pq

    out, _, _ = study
    m = json.loads((out / "manifest.json").read_text())
    rec = m["runs"]["ceiling"]
    dropped = rec["joined_columns"][0]
    path = out / "runs" / "ceiling" / rec["samples_file"]["file"]
    data = _parquet_bytes(pq.read_table(path).drop_columns([dropped]))

    def change(m):  # a consistent forgery: only the join is wrong
        srec = m["runs"]["ceiling"]["samples_file"]
        srec["bytes"], srec["sha256"] = len(data), hashlib.sha256(data).hexdigest()
        path.write_bytes(data)
    edit_manifest(out, change)
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, path, "runs.ceiling.samples_file", f"no column(s) "
                f"['{dropped}']", "runs.ceiling.joined_columns")
    assert not (out / "report.md").exists()


def test_a_chunk_sample_id_past_the_sample_table_is_refused_by_verify_and_report(study,
                                                                                  sfuq_cli):
    import pyarrow as pa
    import pyarrow.parquet as pq

    out, _, _ = study
    m = json.loads((out / "manifest.json").read_text())
    n = m["runs"]["ceiling"]["samples_file"]["rows"]
    crec = m["runs"]["ceiling"]["chunks"]["1"]["files"]["ceilings"]
    chunk = out / "runs" / "ceiling" / crec["file"]
    table = pq.read_table(chunk)
    ids = table.column("sample").to_numpy().copy()
    assert ids.max() < n
    ids[-1] = n  # one past the last row
    at = table.column_names.index("sample")
    table = table.set_column(at, "sample", pa.array(ids, table.schema.field("sample").type))
    path = rehash(out, "ceiling", "1", "ceilings", _parquet_bytes(table))
    assert path == chunk
    for argv in (["verify", out], ["report", out, *REPORT]):
        refused(sfuq_cli, argv, path, "runs.ceiling.chunks[1].ceilings",
                f"sample indices outside the sample table's rows 0 to {n - 1}")
    assert not (out / "report.md").exists()
