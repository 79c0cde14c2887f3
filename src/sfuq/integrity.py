"""End-to-end checks of a results directory against its manifest, before anything is read.

:func:`check_study` goes through every file the manifest records, for every run: the sample
table (``samples_file``), a run's merged reductions (:data:`sfuq.storage.MERGED`) and every
file listed under each chunk's ``files``, whatever its table name (Parquet tables, reductions,
...). Each file must exist and match the recorded size and
SHA-256, and a Parquet file the recorded number of rows. It also checks that each run has the
chunks it should, that every chunk holds each of the run's tables, and lists the files of
``runs/`` that the manifest does not record (they are never read). For a run of format 4,
whose chunk tables take the columns of ``joined_columns`` from the sample table, it checks the
join as :mod:`sfuq.results` makes it (:func:`check_sample_table`, :func:`check_sample_ids`):
the sample table holds ``sample`` = 0, 1, 2, ... and every joined column, and each chunk's
sample ids are rows of it (only the ``sample`` columns are read).

:func:`verified_for_report` is the gate of ``sfuq report``: under the directory's shared lock
(:mod:`sfuq.lock`) it refuses a study that fails the checks (naming the first bad file) or that
did not complete, unless a partial report is asked for. :func:`verified_studies` passes several
directories through it at once, after :func:`results_directory` has checked that each exists:
the set-up that ``sfuq report`` and ``sfuq compare`` share.
"""

from __future__ import annotations

import shlex
from collections.abc import Iterable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from . import storage
from .errors import InputFileError, SfuqError
from .lock import shared
from .storage import MANIFEST_NAME, RUNS_DIR
from .study import sha256_file

__all__ = ["FileCheck", "RunCheck", "StudyCheck", "check_columns", "check_file",
           "check_sample_ids", "check_sample_table", "check_study", "results_directory",
           "resume_command", "resume_command_of", "verified_for_report", "verified_studies"]



@dataclass
class FileCheck:
    """One stored file checked against its manifest record.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    key : str
        Where the manifest records it, e.g. ``runs.map.chunks[3].points``.
    bytes : int or None
        Size on disk [bytes] (None if missing).
    rows : int or None
        Rows of a Parquet file (None for other files or when not read).
    problem : sfuq.errors.InputFileError or None
        What is wrong, naming the file and key; None if the file matches.
    columns : list of str or None
        The columns of a Parquet table whose ``sample`` column was asked for.
    ids : pyarrow.ChunkedArray or None
        That ``sample`` column while the run is checked (None if it has none, if it was not
        asked for, and once :func:`check_study` has checked the run).
    """

    path: Path
    key: str
    bytes: int | None = None
    rows: int | None = None
    problem: InputFileError | None = None
    columns: list[str] | None = None
    ids: Any = None


@dataclass
class RunCheck:
    """The checks of one run.

    Attributes
    ----------
    name : str
        Run name.
    status : str
        The run's status in the manifest.
    n_chunks : int
        Chunks the run is cut into.
    missing : list of int
        Chunks not recorded (finished) yet.
    rows : dict of str to int
        Table name to rows, summed over the recorded chunks (from the files' records).
    files : list of FileCheck
        Every file checked, the sample table first.
    """

    name: str
    status: str
    n_chunks: int
    missing: list[int] = field(default_factory=list)
    rows: dict[str, int] = field(default_factory=dict)
    files: list[FileCheck] = field(default_factory=list)

    @property
    def complete(self) -> bool:
        """Status ``complete`` and every chunk recorded."""
        return self.status == "complete" and not self.missing


@dataclass
class StudyCheck:
    """The checks of a results directory (see :func:`check_study`).

    Attributes
    ----------
    directory : pathlib.Path
    manifest : dict
    runs : dict of str to RunCheck
        Runs the manifest records, in its order.
    not_started : list of str
        Runs of the study's configuration that the manifest does not record yet.
    problems : list of sfuq.errors.InputFileError
        Every problem found, in the order checked (files and manifest records).
    unrecorded : list of pathlib.Path
        Files under ``runs/`` that the manifest does not record (never read).
    """

    directory: Path
    manifest: dict[str, Any]
    runs: dict[str, RunCheck] = field(default_factory=dict)
    not_started: list[str] = field(default_factory=list)
    problems: list[InputFileError] = field(default_factory=list)
    unrecorded: list[Path] = field(default_factory=list)

    @property
    def status(self) -> str:
        """The study's status in the manifest."""
        return str(self.manifest.get("status"))

    @property
    def ok(self) -> bool:
        """Every recorded file matches the manifest."""
        return not self.problems

    @property
    def complete(self) -> bool:
        """Status ``complete``, every configured run recorded and complete."""
        return (self.status == "complete" and not self.not_started
                and all(r.complete for r in self.runs.values()))

    @property
    def files(self) -> list[FileCheck]:
        """Every file checked."""
        return [f for r in self.runs.values() for f in r.files]

    def missing_runs(self) -> list[str]:
        """The runs that are not complete, each with how much of it is stored, e.g.
        ``"map (3 of 5 chunks)"`` or ``"sobol (not started)"``."""
        out = []
        for r in self.runs.values():
            if not r.complete:
                out.append(f"{r.name} ({r.n_chunks - len(r.missing)} of {r.n_chunks} chunks)")
        out += [f"{name} (not started)" for name in self.not_started]
        return out

    def raise_first(self) -> None:
        """Raise the first problem found, if any.

        Raises
        ------
        sfuq.errors.InputFileError
        """
        if self.problems:
            raise self.problems[0]


def _load_manifest(directory: Path) -> dict[str, Any]:
    """The manifest, validated against the schema (:func:`sfuq.storage.read_manifest`)."""
    return storage.read_manifest(directory)


def _sha256(path: Path) -> str:
    return sha256_file(path)


def check_file(path: Path, record: Any, key: str, manifest_path: Path,
               what: str = "chunk", sample: bool = False) -> FileCheck:
    """Check one stored file against its record (``file``, ``bytes``, ``sha256``, ``rows``).

    Parameters
    ----------
    path : pathlib.Path
        The file.
    record : dict
        Its manifest record.
    key : str
        The record's key in the manifest, for messages.
    manifest_path : pathlib.Path
        The manifest, named when the record itself is bad.
    what : str
        What the file is, for messages (``"chunk"``, ``"sample table"``).
    sample : bool
        Also read a Parquet file's column names and ``sample`` column (only that column is
        decoded), for :func:`check_sample_table` and :func:`check_sample_ids`.

    Returns
    -------
    FileCheck
    """
    fc = FileCheck(path, key)
    if (not isinstance(record, dict) or not isinstance(record.get("bytes"), int)
            or not isinstance(record.get("sha256"), str)):
        fc.problem = InputFileError(manifest_path, key, "no size and SHA-256 recorded for "
                                    "this file")
        return fc
    if not path.is_file():
        fc.problem = InputFileError(path, key, f"{what} file is missing")
        return fc
    fc.bytes = path.stat().st_size
    if fc.bytes != record["bytes"]:
        fc.problem = InputFileError(path, key, f"{what} is truncated or altered: {fc.bytes} "
                                    f"bytes, the manifest records {record['bytes']}")
        return fc
    digest = _sha256(path)
    if digest != record["sha256"]:
        fc.problem = InputFileError(path, key, f"{what} was altered: sha256 {digest[:12]}... "
                                    f"does not match the manifest's {record['sha256'][:12]}...")
        return fc
    if path.suffix == ".parquet" and ("rows" in record or sample):
        try:
            parquet = storage.parquet_file(path, path, key)
        except InputFileError as exc:
            fc.problem = exc
            return fc
        fc.rows = parquet.metadata.num_rows
        if "rows" in record and fc.rows != record["rows"]:
            fc.problem = InputFileError(path, key, f"{fc.rows} rows, the manifest records "
                                        f"{record['rows']}")
            return fc
        if sample:
            fc.columns = parquet.schema_arrow.names
            if "sample" in fc.columns:
                try:
                    fc.ids = storage.read_parquet(parquet, path, key, ["sample"],
                                                  use_threads=False).column("sample")
                except InputFileError as exc:
                    fc.problem = exc
    return fc


JOINED = "joined_columns"
"""The key of a run record (format 4) listing the columns its chunk tables take from its
sample table by ``sample``."""
JOINED_TABLES = ("points", "ceilings")
"""Tables whose sampled-parameter columns a run of format 4 stores in its sample table."""


def check_columns(path: Path, key: str, wanted: list[str], have: list[str]) -> None:
    """Refuse a chunk that lacks any of the columns ``wanted`` (it has ``have``).

    Raises
    ------
    sfuq.errors.InputFileError
    """
    unknown = [c for c in wanted if c not in have]
    if unknown:
        raise InputFileError(path, key, f"no column(s) {unknown}; the chunk has: "
                             f"{', '.join(have)}")


def check_sample_table(path: Path, key: str, run: str, names: list[str], have: list[str],
                       sample) -> None:
    """Refuse a sample table that cannot serve the joins of a run's chunks.

    Parameters
    ----------
    path : pathlib.Path
        The sample table (``runs/<run>/samples.parquet``).
    key : str
        Its manifest key (``runs.<run>.samples_file``).
    run : str
        The run.
    names : list of str
        The run's joined columns (its record's ``joined_columns``).
    have : list of str
        The table's columns.
    sample : pyarrow.Array or pyarrow.ChunkedArray
        Its ``sample`` column (ignored if it has none).

    Raises
    ------
    sfuq.errors.InputFileError
        If a column is absent or ``sample`` is not 0, 1, 2, ... (the row numbers).
    """
    import numpy as np
    import pyarrow as pa

    absent = [c for c in ("sample", *names) if c not in have]
    if absent:
        raise InputFileError(path, key, f"no column(s) {absent}, which the manifest's "
                             f"runs.{run}.{JOINED} lists")
    if (not pa.types.is_integer(sample.type) or sample.null_count
            or not (sample.to_numpy() == np.arange(len(sample))).all()):
        raise InputFileError(path, key, "the sample column is not 0, 1, 2, ... (the "
                             "row numbers the chunks refer to)")


def check_sample_ids(path: Path, key: str, ids, n_samples: int) -> None:
    """Refuse a chunk whose ``sample`` column (``ids``) is not rows of a sample table of
    ``n_samples`` rows.

    Raises
    ------
    sfuq.errors.InputFileError
    """
    import pyarrow as pa
    import pyarrow.compute as pc

    if not pa.types.is_integer(ids.type) or ids.null_count:
        raise InputFileError(path, key, "the sample column is not an integer column "
                             "without nulls")
    if len(ids):
        span = pc.min_max(ids)
        if span["min"].as_py() < 0 or span["max"].as_py() >= n_samples:
            raise InputFileError(path, key, f"sample indices outside the sample table's rows "
                                 f"0 to {n_samples - 1}")


def _check_joins(run: str, names: list[str], table: FileCheck,
                 chunks: list[FileCheck]) -> list[InputFileError]:
    """The joins of a run of format 4, as :mod:`sfuq.results` makes them: the chunk files
    (``chunks``) that lack a joined column must hold ``sample`` ids that are rows of the
    sample table (``table``), which must hold ``sample`` and every joined column."""
    needed = [fc for fc in chunks if [c for c in names if c not in fc.columns]]
    try:
        for fc in needed:
            check_columns(fc.path, fc.key, ["sample"], fc.columns)
        if needed:
            check_sample_table(table.path, table.key, run, names, table.columns, table.ids)
        for fc in needed:
            check_sample_ids(fc.path, fc.key, fc.ids, len(table.ids))
    except InputFileError as exc:
        return [exc]
    return []


def _confined(directory: Path, run: str, name: str, key: str, mpath: Path,
              check: StudyCheck) -> Path | None:
    """``runs/<run>/<name>`` if it stays inside the directory; else a problem (None)."""
    try:
        return storage.inside(directory, RUNS_DIR, run, name, key=key, record=mpath)
    except InputFileError as exc:
        check.problems.append(exc)
        return None


def _check_run(directory: Path, mpath: Path, name: str, rec: dict[str, Any],
               check: StudyCheck, recorded: set[Path], pool) -> None:
    """The files of one run (its record is validated by :func:`sfuq.storage.read_manifest`:
    names, counts and chunk keys are sound)."""
    prefix = f"runs.{name}"
    n = rec["n_chunks"]
    chunks = rec["chunks"]
    rc = RunCheck(name, str(rec["status"]), n)
    check.runs[name] = rc

    srec = rec.get("samples_file")
    names = list(dict.fromkeys(rec.get(JOINED) or ()))
    sample_table = None  # the sample table's check (a future), when chunks join from it
    if srec is None:
        check.problems.append(InputFileError(mpath, f"{prefix}.samples_file",
                                             "no sample table recorded"))
    else:
        key = f"{prefix}.samples_file"
        spath = _confined(directory, name, srec["file"], key, mpath, check)
        if spath is not None:
            sample_table = pool.submit(check_file, spath, srec, key, mpath, "sample table",
                                       bool(names))
            rc.files.append(sample_table)
            recorded.add(spath)

    mrec = rec.get(storage.MERGED)
    if mrec is not None:  # the merged reductions of the run's first chunks (format 3)
        key = f"{prefix}.{storage.MERGED}"
        path = _confined(directory, name, mrec["file"], key, mpath, check)
        if path is not None:
            rc.files.append(pool.submit(check_file, path, mrec, key, mpath,
                                         "merged reduction"))
            recorded.add(path)

    joined = []  # the checks of the chunk files that may take joined columns
    for key in sorted(chunks, key=int):
        ckey = f"{prefix}.chunks[{key}]"
        files = chunks[key]["files"]
        for table, frec in files.items():
            if isinstance(frec.get("rows"), int) and frec["file"].endswith(".parquet"):
                rc.rows[table] = rc.rows.get(table, 0) + frec["rows"]  # tables, not reductions
            path = _confined(directory, name, frec["file"], f"{ckey}.{table}", mpath, check)
            if path is None:
                continue
            join = bool(names) and table in JOINED_TABLES and frec["file"].endswith(".parquet")
            rc.files.append(pool.submit(check_file, path, frec, f"{ckey}.{table}", mpath,
                                        "chunk", join))
            if join:
                joined.append(rc.files[-1])
            recorded.add(path)
    rc.files = [f.result() for f in rc.files]  # in the order the files were listed
    if sample_table is not None and joined and not any(fc.problem for fc in rc.files):
        check.problems += _check_joins(name, names, sample_table.result(),
                                       [f.result() for f in joined])
    for fc in rc.files:
        fc.ids = None  # (checked: 8 bytes a row not kept for the whole check)
    if len(chunks) != n:
        rc.missing = [i for i in range(n) if str(i) not in chunks]  # n <= storage.MAX_CHUNKS
    if rc.status == "complete":
        if rc.missing:
            check.problems.append(InputFileError(
                mpath, f"{prefix}.chunks",
                f"{n - len(rc.missing)} chunk(s) recorded, {n} expected (missing "
                f"{rc.missing[:5]})"))
        expected = rec.get("table_rows")
        if isinstance(expected, dict):
            for table, rows in expected.items():
                if rc.rows.get(table) != rows:
                    check.problems.append(InputFileError(
                        mpath, f"{prefix}.table_rows.{table}",
                        f"{rows} rows recorded, the chunks record {rc.rows.get(table, 0)}"))
    for fc in rc.files:
        if fc.problem is not None:
            check.problems.append(fc.problem)


def check_study(study_dir: str | Path) -> StudyCheck:
    """Check a results directory end to end against its manifest.

    Parameters
    ----------
    study_dir : path-like
        ``reports/<study>`` (the directory holding ``manifest.json``).

    Returns
    -------
    StudyCheck
        Every file checked and every problem found (the check goes on after a problem, so
        that all of them are listed); see :attr:`StudyCheck.ok` and
        :attr:`StudyCheck.complete`.

    Raises
    ------
    sfuq.errors.InputFileError
        If there is no readable manifest of ``sfuq run``.

    Notes
    -----
    No lock is taken here: callers that may race a writer hold :func:`sfuq.lock.shared`.
    """
    directory = Path(study_dir)
    mpath = directory / MANIFEST_NAME
    manifest = _load_manifest(directory)
    check = StudyCheck(directory, manifest)
    runs = manifest["runs"]
    recorded: set[Path] = set()
    from concurrent.futures import ThreadPoolExecutor

    # the files are hashed two at a time (hashlib and the reads release the GIL)
    with ThreadPoolExecutor(2, thread_name_prefix="sfuq-check") as pool:
        for name, rec in runs.items():
            _check_run(directory, mpath, name, rec, check, recorded, pool)
    configured = ((manifest.get("config") or {}).get("runs") or {})
    check.not_started = [r for r in configured if r not in runs]
    root = directory / RUNS_DIR
    if root.is_dir() and not root.is_symlink():
        check.unrecorded = sorted(p for p in root.rglob("*")
                                  if p.is_file() and p not in recorded)
    check.unrecorded += sorted(p for p in directory.glob(".runs-replaced-*"))
    return check


@contextmanager
def verified_for_report(study_dir: str | Path, *, partial: bool = False) -> Iterator[str | None]:
    """Hold a study directory for reading, verified: the gate of ``sfuq report``.

    Under the directory's shared lock (held until the block ends, so no run can start writing
    meanwhile), :func:`check_study` must find every recorded file intact, and the study must
    be complete unless ``partial``.

    Parameters
    ----------
    study_dir : path-like
        ``reports/<study>``.
    partial : bool
        Accept a study whose status is ``running`` (a run that was killed), ``failed`` or
        ``interrupted``; only its complete runs can then be analysed.

    Yields
    ------
    str or None
        For an incomplete study (``partial``), the line a report must start with: that it is
        partial and which runs are missing; None for a complete study.

    Raises
    ------
    sfuq.lock.DirectoryLockedError
        If a run is writing to the directory.
    sfuq.errors.InputFileError
        At the first file (or manifest record) that does not match, naming it.
    sfuq.errors.SfuqError
        If the study is incomplete and ``partial`` is False.
    """
    directory = Path(study_dir)
    with shared(directory, purpose="build a report"):
        check = check_study(directory)
        check.raise_first()
        if check.complete:
            yield None
            return
        missing = ", ".join(check.missing_runs()) or "none"
        status = check.status
        if not partial:
            if status == "running":  # we hold the shared lock: nobody is writing it
                status = "running, but no sfuq run is writing it (killed?)"
            raise SfuqError(
                f"{directory}: the study is {status}; runs missing: {missing}; refusing to "
                "build a report from it: finish it with "
                f"`{resume_command_of(check.manifest, directory)}`, or pass --partial for a "
                "report of the complete runs"
            )
        yield (f"PARTIAL REPORT: the study is {check.status}, not complete; runs missing: "
               f"{missing}. Only the complete runs are analysed.")


def results_directory(path: str | Path) -> Path:
    """``path`` as a results directory to read (``reports/<study>``).

    Raises
    ------
    sfuq.errors.SfuqError
        If it is not a directory.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise SfuqError(f"{directory}: no such results directory")
    return directory


@contextmanager
def verified_studies(study_dirs, *, partial: bool = False,
                     verify: bool = True) -> Iterator[list[str | None]]:
    """Hold results directories for reading: the set-up of ``sfuq report`` and ``sfuq compare``.

    Every directory must exist (:func:`results_directory`); with ``verify`` each is then held
    by :func:`verified_for_report`, in the order given, until the block ends: under its shared
    lock, every recorded file intact, the study complete unless ``partial``.

    Parameters
    ----------
    study_dirs : sequence of path-like
        The results directories.
    partial : bool
        Accept studies that did not complete.
    verify : bool
        False: only check that the directories exist (for results read through another loader,
        which are not locked or checked against a manifest).

    Yields
    ------
    list of (str or None)
        Per directory, the line its report must start with when it is partial; None for a
        complete study, and for every directory without ``verify``.

    Raises
    ------
    sfuq.errors.SfuqError
        As :func:`results_directory` and :func:`verified_for_report`, for the first directory
        that fails.
    """
    dirs = [results_directory(d) for d in study_dirs]
    if not verify:
        yield [None] * len(dirs)
        return
    with ExitStack() as stack:
        yield [stack.enter_context(verified_for_report(d, partial=partial)) for d in dirs]


# --------------------------------------------------------------------------------------------
# The command that finishes an interrupted run


def resume_command(study: str | Path, out: str | Path, *, overrides: Iterable[str] = (),
                   samples: int | None = None, scheduler: str | None = None,
                   n_jobs: int | None = None) -> str:
    """The ``sfuq run ... --resume`` command line that finishes the run of ``study`` into
    ``out``, repeating every option that decides what is computed and where: ``--out``, each
    ``--set``, ``--samples``, and how it was run (``--scheduler``, ``--n-jobs``). Arguments are
    shell-quoted where needed, so the line can be pasted as it is.

    Parameters
    ----------
    study : path-like
        The study file.
    out : path-like
        The results directory.
    overrides : iterable of str
        The ``--set`` items (``NAME[.KEY]=VALUE``), in order.
    samples : int, optional
        The ``--samples`` option.
    scheduler : str, optional
        The Dask scheduler address (empty or None: none).
    n_jobs : int, optional
        The ``--n-jobs`` option (None: the study file's).

    Returns
    -------
    str
    """
    words = ["sfuq", "run", str(study), "--resume", "--out", str(out)]
    for item in overrides:
        words += ["--set", str(item)]
    if samples is not None:
        words += ["--samples", str(int(samples))]
    if scheduler:
        words += ["--scheduler", str(scheduler)]
    elif n_jobs is not None:
        words += ["--n-jobs", str(int(n_jobs))]
    return shlex.join(words)


def resume_command_of(manifest: dict[str, Any], out: str | Path) -> str:
    """:func:`resume_command` for the study recorded in ``manifest``, stored in ``out``: its
    study file, ``--set`` items and ``--samples`` (``config.prior_overrides`` and
    ``config.samples_option``) and its backend (``backend.scheduler`` and ``n_jobs``)."""
    study = (manifest.get("study") or {}).get("path") or "STUDY"
    cfg = manifest.get("config") or {}
    be = manifest.get("backend") or {}
    n_jobs = be.get("n_jobs")
    samples = cfg.get("samples_option")
    return resume_command(
        study, out, overrides=[str(x) for x in cfg.get("prior_overrides") or ()],
        samples=samples if type(samples) is int else None,
        scheduler=str(be.get("scheduler") or "") or None,
        n_jobs=n_jobs if type(n_jobs) is int else None)
