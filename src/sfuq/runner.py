"""The Monte Carlo engine: evaluate a study's runs in chunks and store them as Parquet.

For each run of a :class:`sfuq.study.Study` (one per run kind, :mod:`sfuq.runs`: ``ceiling``,
``sobol``, ``map``, ``sensitivity_map``, ``planets``, ``frontier``, ``shapley``) the engine

1. draws the whole sample matrix once, from the run's child of the study's
   ``SeedSequence(seed)``: child ``seed_index`` of its run kind (:mod:`sfuq.runs`), so a
   run's sample does not depend on which other runs the study holds);
2. cuts it into chunks of consecutive samples so that one chunk is at most ``chunk_size`` model
   evaluations (bounded memory; a ceiling search counts as :data:`CEILING_COST`), and
   evaluates the chunks sequentially, in parallel with joblib's loky backend, or on a Dask
   cluster through joblib's dask backend. Chunks only slice the drawn matrix, so the stored
   results are bit-identical for any number of workers and any backend;
3. writes each chunk atomically (temporary file, then :func:`os.replace`) to
   ``<out>/runs/<run>/chunk-NNNNN.<table>.parquet`` and records its rows and SHA-256 in
   ``<out>/manifest.json``, which is written at the start (status ``running``) and updated as
   chunks complete, so that ``resume=True`` finishes an interrupted study without recomputing
   finished chunks.

The results directory is locked for the whole run (:func:`sfuq.lock.exclusive`), so a second
run into it is refused at once; a fresh run into a directory that already holds a study is
refused unless ``overwrite=True``, and the old results are removed only after the new manifest
has replaced theirs. The manifest records the model's fingerprint
(:func:`sfuq.fingerprint.model_fingerprint`), and a resume by a different model is refused.

Tables (units: planet mass [Earth masses], pressure [bar], masses [kg], speeds [m s^-1]), as
:mod:`sfuq.results` reads them back. The chunk files of ``points`` and ``ceilings`` do not
repeat the sampled parameters on every row (results format 4): each run stores them once per
sample, in ``samples.parquet``, and its record's ``joined_columns`` lists the columns that the
readers join back by ``sample`` (:data:`JOINED_TABLES`).

``points``
    sample, planet_mass, surface_pressure, the sampled parameters, then :data:`POINT_OUTPUTS`
    (where no vehicle exists, the outputs of :data:`sfuq.model.NO_VEHICLE_MASKED` are null, as
    in :meth:`sfuq.model.Solution.to_frame`: see :func:`sfuq.columns.point_columns`);
``ceilings``
    sample, surface_pressure, the sampled parameters, floor [Earth masses; the smallest mass
    that passes the geophysical screen, :func:`sfuq.envelope.floor`], ceiling [Earth masses; inf
    when feasible up to the search bound], ceiling_binding. The ``ceiling`` and ``sobol`` runs
    find ceilings at their pressures; the ``map`` run (unless ``crossings = false``) at every
    pressure of its grid, for the map's contours and its check of the envelope;
``planets``
    one row per (planet, draw) of a known-planets run: sample, pl_index, pl_name, design, the
    planet's drawn mass, radius and pressure, the sampled parameters, :data:`POINT_OUTPUTS` and
    geophysics (:mod:`sfuq.runs.planets`).

The ``frontier`` run's sample matrix is its grids (:func:`sfuq.runs.frontier.design`): its columns,
and those of its tables, are the parameters its rows set (grid and drawn ones), and every other
parameter is nominal.

The ceiling search range and bracket width (:data:`sfuq.envelope.MASS_SEARCH_RANGE`,
:data:`sfuq.envelope.CEILING_TOL`) are passed to every ceiling search explicitly and recorded in
the manifest (``ceiling_search``), so that an analysis reads the bound that censored a ceiling
from the results instead of from the current code.

Workers return Parquet bytes and the calling process writes the files, so a Dask cluster needs
no shared file system.
"""

from __future__ import annotations

import errno
import io
import os
import platform
import shlex
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import __version__
from .analyses import for_run
from .analyses.base import pack, prefixed, unprefixed
from .analyses.registry import ensure_registered, get
from .columns import CEILING_OUTPUTS, POINT_OUTPUTS, UNITS, point_columns
from .conventions import (
    BINDING_NAMES,
    MODEL_CHOICES,
    NO_VEHICLE_MASKED,
    check_jobs,
    resolve_jobs,
)
from .errors import SfuqError
from .fingerprint import fingerprint_difference, model_fingerprint
from .integrity import resume_command_of
from .lock import exclusive
from .plausibility import study_warnings
from .runs import RunPlan, run_kind
from .runs.planets import evaluate_rows, planet_names
from .storage import (
    MANIFEST_FORMAT,
    MANIFEST_NAME,
    MERGED,
    REDUCTIONS,
    RUNS_DIR,
    SAMPLES_NAME,
    chunk_file,
    inside,
    load_npz,
    make_directory,
    merged_file,
    read_bytes,
    read_manifest,
    write_file,
    write_manifest,
)
from .study import BACKENDS, Study, sha256_file

__all__ = [
    "CEILING_OUTPUTS",
    "MANIFEST_NAME",
    "NO_VEHICLE_METADATA",
    "POINT_OUTPUTS",
    "UNITS",
    "ChunkTask",
    "chunk_file",
    "ceiling_search",
    "evaluate_chunk",
    "point_columns",
    "run_study",
]


CEILING_COST = 20
"""Model evaluations one ceiling search counts as when chunks are sized (a ceiling costs about
twenty vehicle solutions), so that ``chunk_size`` evaluations take about the same time whatever
the run."""


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="seconds")


# ---------------------------------------------------------------------------------------------
# One chunk (runs in a worker)


@dataclass(frozen=True)
class ChunkTask:
    """Everything a worker needs to evaluate one chunk (picklable).

    Attributes
    ----------
    run : str
        Run name.
    index : int
        Chunk number within the run.
    start : int
        Sample index of the first row of ``values``.
    values : numpy.ndarray, shape (n, d)
        The chunk's slice of the sample matrix [parameter units].
    names : tuple of str
        Sampled parameters (columns of ``values``).
    fixed : dict
        Parameters fixed by the priors.
    staging : str
        Stage-count rule.
    points : numpy.ndarray or None, shape (m, 2)
        (planet mass [Earth masses], pressure [bar]) to solve on every sample.
    pressures : numpy.ndarray or None, shape (k,)
        Pressures at which to find the ceiling [bar].
    mass_range : (float, float) or None
        Planet-mass search range of the ceiling [Earth masses]; None: the envelope default.
    tol : float or None
        Bracket width of the ceiling [Earth masses]; None: the envelope default.
    keep_points : bool
        Return the chunk's tables as Parquet (False: only its reductions).
    reducers : tuple of str
        Names of the analyses (:data:`sfuq.analyses.ANALYSES`) whose reductions to compute.
    reducer_modules : tuple of str
        Modules that register plug-in analyses among ``reducers`` (their ``module``), imported
        by a worker process that does not have them registered.
    info : dict or None
        The run's record, handed to each reduction.
    row_inputs : tuple of str
        Columns of ``values`` after the sampled parameters that give every row its own planet
        (a planets run, :data:`sfuq.runs.planets.ROW_COLUMNS`); empty for the other runs.
    merged : bool
        The run keeps its reductions merged (:class:`_Merger`): the worker returns them as
        arrays, which the calling process folds (or, waiting for their group, stores packed
        without compression: they are read back once and removed).
    joined : tuple of str
        Columns of the ``points`` and ``ceilings`` tables that are not stored in the chunk's
        Parquet file: the sampled parameters (and model codes), stored once per sample in
        ``samples.parquet`` and joined by ``sample`` when read (the run record's
        ``joined_columns``, :func:`sfuq.results.load_run`). The reductions still see them.
    """

    run: str
    index: int
    start: int
    values: np.ndarray
    names: tuple[str, ...]
    fixed: dict[str, float]
    staging: str
    points: np.ndarray | None = None
    pressures: np.ndarray | None = None
    mass_range: tuple[float, float] | None = None
    tol: float | None = None
    keep_points: bool = True
    reducers: tuple[str, ...] = ()
    info: dict | None = None
    row_inputs: tuple[str, ...] = ()
    reducer_modules: tuple[str, ...] = ()
    merged: bool = False
    joined: tuple[str, ...] = ()


JOINED_TABLES = ("points", "ceilings")
"""Tables whose sampled-parameter columns are stored once per sample, in ``samples.parquet``
(format 4): a chunk of a map repeated them for every cell."""


def ceiling_search() -> dict[str, Any]:
    """The ceiling search the engine uses: ``mass_range`` [Earth masses] and ``tol`` [Earth
    masses], from :mod:`sfuq.envelope` (recorded in the manifest)."""
    from .envelope import CEILING_TOL, MASS_SEARCH_RANGE

    return {"mass_range": [float(MASS_SEARCH_RANGE[0]), float(MASS_SEARCH_RANGE[1])],
            "tol": float(CEILING_TOL), "unit": "Earth masses"}


NO_VEHICLE_METADATA = {b"sfuq.no_vehicle": b"null"}
"""Parquet schema metadata of a chunk table whose outputs of
:data:`sfuq.model.NO_VEHICLE_MASKED` are null where no vehicle exists (every such table of
format :data:`sfuq.storage.MANIFEST_FORMAT`): it says so to readers of the Parquet files other
than sfuq."""


def _arrow_column(name: str, values: Any) -> Any:
    """A column as pyarrow stores it: the missing values of :data:`sfuq.model.NO_VEHICLE_MASKED`
    (NaN, or pandas' NA) as nulls; any other column as it is."""
    if name not in NO_VEHICLE_MASKED:
        return values
    if isinstance(values, pd.api.extensions.ExtensionArray):
        return pa.array(values)
    return pa.array(np.asarray(values), from_pandas=True)  # NaN -> null


PLAIN_COLUMNS = frozenset({"launch_mass", "expected_mass", "first_stage_mass", "engine_demand",
                           "delta_v", "drag_loss", "drag_fraction", "ceiling"})
"""Float columns of the chunk tables stored without compression: every vehicle's own value
(zstd saves 4 % of their bytes at a third of a chunk's encoding time). The columns that
repeat along a grid or a sample (masses, pressures, gravity, floors) stay compressed."""


def _parquet_bytes(columns: dict[str, Any], metadata: dict[bytes, bytes] | None = None,
                   plain: Any = PLAIN_COLUMNS) -> bytes:
    """A table's Parquet bytes: zstd, but for the float columns in ``plain`` (stored as they
    are); dictionary pages only for the columns that are not floats."""
    table = pa.table({k: _arrow_column(k, v) for k, v in columns.items()})
    if metadata:
        table = table.replace_schema_metadata(metadata)
    # dictionary pages pay off only for the low-cardinality columns (binding, flags, counts);
    # for float columns they cost 3x the encoding time and make the file larger
    dictionary = [f.name for f in table.schema if not pa.types.is_floating(f.type)]
    compression = {f.name: "none" if f.name in plain and pa.types.is_floating(f.type)
                   else "zstd" for f in table.schema}
    buf = io.BytesIO()
    # no column statistics (min/max per page): sfuq reads whole columns, never filters on them
    pq.write_table(table, buf, compression=compression, use_dictionary=dictionary,
                   write_statistics=False)
    return buf.getvalue()


def _binding_array(codes: np.ndarray) -> pa.DictionaryArray:
    return pa.DictionaryArray.from_arrays(
        pa.array(np.asarray(codes, dtype=np.int8)), pa.array(list(BINDING_NAMES))
    )


def evaluate_chunk(task: ChunkTask) -> dict[str, Any]:
    """Evaluate one chunk.

    Parameters
    ----------
    task : ChunkTask

    Returns
    -------
    dict
        ``run``, ``index``, ``seconds`` and ``tables``: a dict of table name to
        ``(bytes, rows, sha256)`` (hashed here, in the worker, not in the calling process); the
        reductions of a run that keeps them merged as ``(arrays, rows, None)``, which the
        calling process folds (:class:`_Merger`).
    """
    from .envelope import ceiling, floor
    from .model import Params, solve

    t0 = time.perf_counter()
    tables: dict[str, tuple[bytes, int]] = {}
    x = np.asarray(task.values, dtype=float)
    n = x.shape[0]
    params = Params(**task.fixed, **{p: x[:, j].reshape(-1, 1) for j, p in enumerate(task.names)})
    sample_ids = np.arange(task.start, task.start + n, dtype=np.int64)

    model = (task.info or {}).get("model")  # the rows' model forms (sfuq.forms)
    if model:
        from .forms import ceiling_rows, code_columns, solve_rows

    raw: dict[str, dict[str, np.ndarray]] = {}
    if task.row_inputs:  # a planets run: every row its own planet
        raw["planets"] = evaluate_rows(x, task.names, task.fixed, task.staging, task.start,
                                       model)
    if task.points is not None and len(task.points):
        pts = np.asarray(task.points, dtype=float)
        m = pts.shape[0]
        sol = (solve_rows(pts[None, :, 0], pts[None, :, 1], params, x, model, task.staging)
               if model else solve(pts[None, :, 0], pts[None, :, 1], params,
                                   staging=task.staging))

        def flat(a):
            return np.ascontiguousarray(np.broadcast_to(a, (n, m))).reshape(-1)

        cols: dict[str, Any] = {
            "sample": np.repeat(sample_ids, m),
            "planet_mass": np.tile(pts[:, 0], n),
            "surface_pressure": np.tile(pts[:, 1], n),
        }
        for j, p in enumerate(task.names):
            cols[p] = np.repeat(x[:, j], m)
        cols.update(code_columns(x, model, m) if model else {})
        cols.update(point_columns(sol, flat, np.int32))
        raw["points"] = cols

    if task.pressures is not None and len(task.pressures):
        pr = np.asarray(task.pressures, dtype=float)
        k = pr.size
        search = {}
        if task.mass_range is not None:
            search["mass_range"] = tuple(task.mass_range)
        if task.tol is not None:
            search["tol"] = task.tol
        c = (ceiling_rows(pr, params, x, model, task.staging, task.mass_range, task.tol)
             if model else ceiling(pr[None, :], params, staging=task.staging, **search))
        cols = {"sample": np.repeat(sample_ids, k), "surface_pressure": np.tile(pr, n)}
        for j, p in enumerate(task.names):
            cols[p] = np.repeat(x[:, j], k)
        cols.update(code_columns(x, model, k) if model else {})
        cols["floor"] = np.ascontiguousarray(
            np.broadcast_to(floor(params), (n, k))).reshape(-1).astype(np.float64)
        cols["ceiling"] = np.ascontiguousarray(np.broadcast_to(c.mass, (n, k))).reshape(-1)
        cols["ceiling_binding"] = np.ascontiguousarray(
            np.broadcast_to(c.binding_code, (n, k))).reshape(-1).astype(np.int8)
        raw["ceilings"] = cols

    if task.keep_points:
        joined = set(task.joined)
        for table, cols in raw.items():
            binding = "ceiling_binding" if table == "ceilings" else "binding"
            out = dict(cols, **{binding: _binding_array(cols[binding])})
            if joined and table in JOINED_TABLES:  # stored once, in samples.parquet
                out = {k: v for k, v in out.items() if k not in joined}
            if table == "planets":
                out = _with_planet_names(out, task.info)
            meta = NO_VEHICLE_METADATA if table in ("points", "planets") else None
            data = _parquet_bytes(out, meta)
            tables[table] = (data, len(cols["sample"]), _sha256(data))
    if task.reducers:
        ensure_registered(task.reducers, task.reducer_modules)
        arrays: dict[str, Any] = {}
        for name in task.reducers:
            arrays.update(prefixed(name, get(name).reduce(raw, task.info or {})))
        if task.merged:  # folded by the calling process: the arrays themselves
            tables[REDUCTIONS] = (arrays, n, None)
        else:
            data = pack(arrays)
            tables[REDUCTIONS] = (data, n, _sha256(data))

    return {"run": task.run, "index": task.index, "tables": tables,
            "seconds": time.perf_counter() - t0}


def _with_planet_names(cols: dict[str, Any], info: dict | None) -> dict[str, Any]:
    """The planets table with ``pl_name`` (dictionary-encoded) after ``pl_index``."""
    names = pa.DictionaryArray.from_arrays(pa.array(cols["pl_index"]),
                                           pa.array(planet_names(info), type=pa.string()))
    out: dict[str, Any] = {}
    for k, v in cols.items():
        out[k] = v
        if k == "pl_index":
            out["pl_name"] = names
    return out


# ---------------------------------------------------------------------------------------------
# Planning


def _plan(study: Study, name: str, rng: np.random.Generator) -> RunPlan:
    """The run's plan from its kind (:meth:`sfuq.runs.base.RunKind.plan`), with its chunks
    sized (at most ``chunk_size`` model evaluations each, a ceiling search counting as
    :data:`CEILING_COST`) and its record completed."""
    kind = run_kind(name)
    plan = kind.plan(study, study.runs[name], rng)
    info = plan.info
    n_points, n_ceilings = kind.evaluations_per_row(plan)
    if n_ceilings:
        info["ceiling_search"] = ceiling_search()
    cost = n_points + CEILING_COST * n_ceilings
    plan.chunk_samples = max(1, study.execution.chunk_size // max(1, cost))
    info.update(rows=int(plan.values.shape[0]), chunk_samples=plan.chunk_samples,
                points_per_sample=n_points, ceilings_per_sample=n_ceilings)
    for analysis in _reducers(name):  # what a reduction needs to know beyond the run's config
        info.update(analysis.plan_info(study, name))
    return plan


def _reducers(run: str):
    """The analyses that reduce a run's chunks."""
    return for_run(run)


def _reducer_modules(run: str) -> tuple[str, ...]:
    """The modules registering plug-in analyses of a run (their ``module``), for workers."""
    return tuple(sorted({a.module for a in _reducers(run) if a.module}))


def _reducer_info(rec: dict[str, Any]) -> dict[str, Any]:
    """The part of a run record the reductions read (no chunk list)."""
    return {k: v for k, v in rec.items() if k not in ("chunks", "samples_file")}


def _search_args(plan: RunPlan) -> tuple[tuple[float, float] | None, float | None]:
    """(mass_range, tol) of the run's ceiling searches, as recorded in its plan."""
    search = plan.info.get("ceiling_search")
    if not search:
        return None, None
    return tuple(search["mass_range"]), float(search["tol"])


def _samples_bytes(plan: RunPlan, names: tuple[str, ...]) -> bytes:
    cols: dict[str, Any] = {"sample": np.arange(plan.values.shape[0], dtype=np.int64)}
    for j, p in enumerate(plan.columns or names):
        cols[p] = plan.values[:, j]
        if p.startswith("model_"):  # a model choice's code (sfuq.forms)
            cols[p] = cols[p].astype(np.int8)
    return _parquet_bytes(cols, plain=())  # (a Saltelli design repeats its values: zstd)


def _joined_columns(plan: RunPlan, names: tuple[str, ...]) -> list[str]:
    """The columns of a run's ``points`` and ``ceilings`` tables that are stored once per
    sample, in ``samples.parquet``, with the same values and dtype: the sampled parameters
    (float64) and the uncertain model choices' codes (``model_<choice>``, int8), in the
    tables' column order."""
    stored = set(plan.columns or names)
    model = plan.info.get("model") or {}
    codes = [rec["column"] for key in MODEL_CHOICES
             if isinstance(rec := model.get(key) or {}, dict) and "column" in rec]
    return [c for c in (*[p for p in names if not p.startswith("model_")], *codes)
            if c in stored and c != "sample"]


# ---------------------------------------------------------------------------------------------
# Files


def _atomic_write(path: Path, data: bytes) -> None:
    """A new file, renamed into place (:func:`sfuq.storage.write_file`), not flushed to disk
    yet: a kill leaves either the whole file or none, and the files of a run are flushed in a
    thread (:class:`_Completions`) before its record says it is complete. A file that a power cut
    loses before then fails its SHA-256 on ``--resume`` and is computed again."""
    write_file(path, data, fsync=False)


FLUSH_THREADS = 8
"""Threads that flush many files of a run at once (:func:`_flush`)."""


def _flushed_files(rec: dict[str, Any]) -> list[str]:
    """The files a run's record lists (the chunks' files, the merged reductions, the sample
    table), which :func:`_flush` flushes."""
    names = [f["file"] for c in rec["chunks"].values() for f in c["files"].values()]
    return names + [r["file"] for r in (rec.get(MERGED), rec.get("samples_file")) if r]


def _flush(run_dir: Path, names: list[str], directory: bool = False) -> None:
    """Flush the files ``names`` of a run to disk (in a thread of :class:`_Completions`, while
    the engine goes on: not before each file's rename), and with ``directory`` the run's
    directory too (its entries: the renames). A file removed since is skipped (it is checked
    against its record when read); any other error is raised (the run then stays unfinished)."""

    def flush(name: str) -> None:
        try:
            fd = os.open(run_dir / name, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
        except FileNotFoundError:
            return  # (checked against its record when read)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)

    if len(names) < 2 * FLUSH_THREADS:
        for name in names:
            flush(name)
    else:
        from concurrent.futures import ThreadPoolExecutor

        # several fsyncs in flight: the file system commits them together (about half the
        # time of one after the other for a run of a few hundred files)
        with ThreadPoolExecutor(max_workers=FLUSH_THREADS) as pool:
            for f in [pool.submit(flush, name) for name in names]:
                f.result()
    if directory:
        _flush_directory(run_dir)


def _flush_directory(path: Path) -> None:
    """Flush a directory's entries to disk; a file system that cannot flush a directory
    (EINVAL, ENOTSUP, EBADF, EISDIR, EACCES on open) is left as it is."""
    refused = {errno.EINVAL, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EBADF, errno.EISDIR,
               errno.EACCES, errno.EPERM}
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        if exc.errno in refused:
            return
        raise
    try:
        os.fsync(fd)
    except OSError as exc:
        if exc.errno not in refused:
            raise
    finally:
        os.close(fd)


class _Completions:
    """Flushes to disk (:func:`_flush`) in a thread while the engine goes on: each chunk's
    files as soon as they are stored, and the rest of a run's files (the merged reductions,
    the sample table, chunks of an earlier session) once its chunks are all stored. A run's
    record says ``complete`` only once every file it lists is on disk (:meth:`settle`), so a
    run cut short before then is resumed as an unfinished one (its chunks, checked against
    their SHA-256, are kept). The flushes run in order in one thread: a run's last flush done
    means all of its files are."""

    def __init__(self) -> None:
        self.pool = None
        # (the run's record for its last flush, else None; the run's directory; the flush)
        self.pending: list[tuple[dict[str, Any] | None, Path, Any]] = []
        self.sent: dict[Path, set[str]] = {}  # files of a run already flushed or on their way
        self.failed: set[Path] = set()  # runs of which a flush failed: never marked complete

    def _submit(self, rec: dict[str, Any] | None, run_dir: Path, names: list[str]) -> None:
        if self.pool is None:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sfuq-flush")
        sent = self.sent.setdefault(run_dir, set())
        names = [n for n in names if n not in sent]
        sent.update(names)
        self.pending.append((rec, run_dir, self.pool.submit(_flush, run_dir, names,
                                                            rec is not None)))

    def chunk(self, run_dir: Path, files: dict[str, Any]) -> None:
        """Flush the files of a chunk just stored (``files``: its record's)."""
        self._submit(None, run_dir, [f["file"] for f in files.values()])

    def run(self, run_dir: Path, rec: dict[str, Any]) -> None:
        """Flush the files of a run whose chunks are all stored that are not flushed yet, and
        its directory (its record stays ``running`` until :meth:`settle` finds them flushed)."""
        self._submit(rec, run_dir, _flushed_files(rec))
        self.sent.pop(run_dir, None)

    def settle(self, wait: bool = False, errors: bool = True) -> None:
        """Mark ``complete`` the records of the runs whose files are flushed (with ``wait``,
        once every flush submitted is done); a flush's error is raised here (with ``errors``;
        else it is passed over). A run of which any flush failed (in this call or an earlier
        one) stays ``running``."""
        while self.pending and (wait or self.pending[0][2].done()):
            rec, run_dir, flushed = self.pending.pop(0)
            try:
                flushed.result()
            except Exception:
                self.failed.add(run_dir)
                if errors:
                    raise
                continue
            if rec is not None and run_dir not in self.failed:
                rec["status"] = "complete"

    def close(self) -> None:
        """Wait for the flushes under way."""
        if self.pool is not None:
            self.pool.shutdown(wait=True)


def _sha256(data: bytes) -> str:
    import hashlib

    return hashlib.sha256(data).hexdigest()


MANIFEST_FLUSH_SECONDS = 1.0
"""Shortest time [s] between two flushes to disk of the manifest saved after each chunk."""

_last_flush = [0.0]


def _save_manifest(out: Path, manifest: dict[str, Any], final: bool = False,
                   chunk: bool = False) -> None:
    """Write the manifest atomically. Saves after each chunk are compact (json's C encoder,
    about 10x faster than the indented one, whose cost grows with the number of chunks); the
    last save of a study, complete or not, is indented for people to read. Every save is
    renamed into place (a kill leaves the last one whole); a save during the study (``chunk``:
    after a chunk, at the start and at the end of a run) is flushed to disk only if the last
    flush is :data:`MANIFEST_FLUSH_SECONDS` old, the first and the last save always (a power
    cut loses at most the records of the last second, whose files are then checked against
    the older records and computed again)."""
    manifest["updated"] = _now()
    now = time.monotonic()
    flush = not chunk or now - _last_flush[0] >= MANIFEST_FLUSH_SECONDS
    write_manifest(out, manifest, final=final, fsync=flush)
    if flush:
        _last_flush[0] = now


def _git_commit() -> str | None:
    here = Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True,
                             text=True, timeout=5, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    if res.returncode != 0:
        return None
    return res.stdout.strip() or None


def _machine() -> dict[str, Any]:
    from importlib.metadata import PackageNotFoundError, version

    def ver(dist: str) -> str | None:
        # a module already imported says its version (reading the distribution's metadata of
        # numpy and scipy parses their license texts: about 20 ms per run)
        known = getattr(sys.modules.get(dist), "__version__", None)
        if isinstance(known, str) and known:
            return known
        try:
            return version(dist)
        except PackageNotFoundError:
            return None

    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "node": platform.node(),
        "python": platform.python_version(),
        "cpu_count": os.cpu_count(),
        "versions": {d: ver(d) for d in ("numpy", "scipy", "SALib", "pyarrow", "joblib",
                                         "numba", "dask", "distributed")},
    }


def _file_ok(path: Path, record: dict[str, Any]) -> bool:
    """Whether a stored file (a regular file, not a symbolic link) matches its record."""
    if (path.is_symlink() or not path.is_file()
            or path.stat().st_size != record.get("bytes")):
        return False
    return sha256_file(path) == record.get("sha256")


# ---------------------------------------------------------------------------------------------
# Execution


def _resolve_backend(study: Study, n_jobs: int | None, scheduler: str | None,
                     backend: str | None) -> dict[str, Any]:
    ex = study.execution
    n_jobs = check_jobs(ex.n_jobs if n_jobs is None else n_jobs, "n_jobs")
    scheduler = ex.scheduler if scheduler is None else scheduler
    backend = ex.backend if backend is None else backend
    if backend not in BACKENDS:
        raise SfuqError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if scheduler:
        backend = "dask"
    if backend in ("loky", "threads") and n_jobs == 1:
        backend = "sequential"
    return {"name": backend, "n_jobs": n_jobs, "scheduler": scheduler or ""}


def _execute(tasks: list[ChunkTask], backend: dict[str, Any]) -> Iterator[dict[str, Any]]:
    """Yield chunk results as they complete."""
    if not tasks:
        return
    fn = evaluate_chunk
    if backend["name"] == "sequential":
        for t in tasks:
            yield fn(t)
        return
    if backend["name"] == "threads":
        yield from _execute_threads(fn, tasks, resolve_jobs(backend["n_jobs"]))
        return
    from joblib import Parallel, delayed, parallel_config

    if backend["name"] == "loky":
        # max_nbytes=None: the settings of the report's loky workers (sfuq.report.Workers),
        # so that joblib keeps one pool for both instead of replacing it at each switch
        yield from Parallel(n_jobs=backend["n_jobs"], backend="loky", max_nbytes=None,
                            return_as="generator_unordered")(delayed(fn)(t) for t in tasks)
        return
    from distributed import Client, LocalCluster

    if backend["scheduler"]:
        client = Client(backend["scheduler"])
        cluster = None
    else:  # backend = "dask" without an address: a local cluster for this run
        workers = resolve_jobs(backend["n_jobs"])
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               host="127.0.0.1", dashboard_address=None)
        client = Client(cluster)
    try:
        with parallel_config(backend="dask"):
            yield from Parallel(n_jobs=-1, return_as="generator_unordered")(
                delayed(fn)(t) for t in tasks
            )
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _execute_threads(fn: Callable[[ChunkTask], dict[str, Any]], tasks: list[ChunkTask],
                     workers: int) -> Iterator[dict[str, Any]]:
    """Yield ``fn(task)`` for every task as they complete, from ``workers`` threads of this
    process, with at most ``2 workers`` chunks submitted ahead of the caller (bounded memory).

    A chunk is a pure function of its task, so the results do not depend on the threads; the
    compiled kernel (``nogil``), pyarrow's Parquet writer and :mod:`hashlib` release the GIL,
    so the threads share the cores without the start-up of worker processes. If the caller
    stops early (an error, a kill), the chunks not yet started are cancelled."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    pending: set = set()
    queue = iter(tasks)
    pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="sfuq-chunk")
    try:
        for t in queue:
            pending.add(pool.submit(fn, t))
            if len(pending) >= 2 * workers:
                break
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for t in queue:  # keep the threads fed before handing results back
                pending.add(pool.submit(fn, t))
                if len(pending) >= 2 * workers:
                    break
            for f in done:
                yield f.result()
    finally:
        for f in pending:
            f.cancel()
        pool.shutdown(wait=True)


class _NoProgress:
    """The progress bar of a run without one (tqdm not even imported: it imports asyncio)."""

    def __enter__(self) -> _NoProgress:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def update(self, n: int = 1) -> None:
        return None


def _progress(total: int, desc: str, quiet: bool):
    if quiet or not (hasattr(sys.stderr, "isatty") and sys.stderr.isatty()):
        return _NoProgress()
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc, unit="chunk", leave=False)


def _fresh_manifest(study: Study, hashes: dict[str, str], backend: dict[str, Any]) -> dict:
    return {
        "format": MANIFEST_FORMAT,
        "kind": "sfuq-study-results",
        "status": "running",
        "sfuq_version": __version__,
        "fingerprint": model_fingerprint(),
        "git_commit": _git_commit(),
        "study": {"name": study.name, "path": str(study.path.resolve()),
                  "sha256": hashes["study"]},
        "priors": {"path": str(study.priors_path), "sha256": hashes["priors"],
                   "sampled": list(study.priors.sampled), "fixed": study.priors.fixed,
                   **_priors_provenance(study, hashes)},
        **({"catalog": {"path": str(study.planets.catalog.path), "sha256": hashes["catalog"]}}
           if "catalog" in hashes else {}),
        "seed": study.seed,
        "staging": study.staging,
        "ceiling_search": ceiling_search(),
        "warnings": study_warnings(study),  # values outside their plausible ranges
        "config": study.config(),
        "analyses": study.analyses,
        "units": UNITS,
        "backend": backend,
        "machine": _machine(),
        "created": _now(),
        "sessions": [],
        "runs": {},
    }


def _priors_provenance(study: Study, hashes: dict[str, Any]) -> dict[str, Any]:
    """What the manifest records of the priors besides the file: every file of the chain
    (``extends``) with its SHA-256, the ``--set`` overrides, and the resolved priors."""
    pri = study.priors
    return {"chain": hashes.get("priors_chain", []), "overrides": list(pri.overrides),
            "description": pri.description, "origins": dict(pri.origins),
            "resolved": pri.resolved()}


def _hashes(study: Study) -> dict[str, Any]:
    """SHA-256 of the study file, the prior file and every file of the prior chain."""
    chain = study.priors.chain or (study.priors_path,)
    digests = {p: sha256_file(p) for p in dict.fromkeys((study.priors_path, *chain))}
    return {"study": sha256_file(study.path), "priors": digests[study.priors_path],
            "priors_chain": [{"path": str(p), "sha256": digests[p]} for p in chain]}


def _load_for_resume(out: Path, study: Study, hashes: dict[str, str]) -> dict[str, Any]:
    path = out / MANIFEST_NAME
    if not path.is_file():
        raise SfuqError(f"{path}: nothing to resume (no manifest); run without --resume")
    try:
        manifest = read_manifest(out)
    except SfuqError as exc:
        raise SfuqError(f"{path}: unreadable manifest ({exc}); refusing to resume: start "
                        "again with --overwrite") from None
    if manifest.get("format") != MANIFEST_FORMAT:
        raise SfuqError(f"{path}: results of format {manifest.get('format')}, written by an "
                        f"older sfuq; this one resumes format {MANIFEST_FORMAT} only: finish "
                        "them with the sfuq that wrote them, or start again with --overwrite")
    for key, label in (("study", "study"), ("priors", "priors"), ("catalog", "catalog")):
        if key not in hashes:
            continue
        recorded = manifest.get(key, {}).get("sha256")
        if recorded != hashes[key]:
            file = {"study": study.path, "priors": study.priors_path}.get(
                key, study.planets.catalog.path if study.planets else None)
            raise SfuqError(
                f"{file}: the {label} file changed since the run in {out} started "
                f"(sha256 {hashes[key][:12]} vs recorded {str(recorded)[:12]}); refusing to "
                "resume: start again with --overwrite"
            )
    # the files the prior file extends, by position (a moved directory keeps its hashes)
    recorded_chain = (manifest.get("priors") or {}).get("chain") or []
    current = hashes.get("priors_chain", [])
    if recorded_chain and [c.get("sha256") for c in recorded_chain] != [
            c["sha256"] for c in current]:
        k = next((i for i, (a, b) in enumerate(zip(recorded_chain, current, strict=False))
                  if a.get("sha256") != b["sha256"]), min(len(recorded_chain), len(current)))
        what = (f"{current[k]['path']}: the prior file"
                + (f" extended by {Path(current[k - 1]['path']).name}" if k else "")
                + " changed" if k < len(current) else
                f"{study.priors_path}: the chain of extended prior files changed "
                f"({len(recorded_chain)} file(s) then, {len(current)} now)")
        raise SfuqError(f"{what} since the run in {out} started; refusing to resume: start "
                        "again with --overwrite")
    if manifest.get("config") != study.config():
        raise SfuqError(
            f"{path}: the run configuration differs from the interrupted run (e.g. --samples, "
            "--set or chunk_size); refusing to resume: use the same options or start again with "
            "--overwrite"
        )
    changed = fingerprint_difference(manifest.get("fingerprint"))
    if changed:
        raise SfuqError(
            f"{path}: the results were {changed}; refusing to resume, which would mix chunks "
            f"of two models: start again with `sfuq run {study.path} --overwrite` (or --out "
            "for another directory), or resume with the sfuq that wrote them"
        )
    return manifest


def _refuse_existing(out: Path, study: Study) -> None:
    """Refuse a fresh run into a directory that holds a study (readable manifest or not); the
    message gives the commands that continue the stored study and that replace it, to paste
    as they are."""
    path = out / MANIFEST_NAME
    if not (path.exists() or path.is_symlink()):
        return
    replace = shlex.join(["sfuq", "run", str(study.path), "--overwrite", "--out", str(out)])
    try:
        m = read_manifest(out)
        what = (f"study {(m.get('study') or {}).get('name')!r} (seed {m.get('seed')}, status "
                f"{m.get('status')}, created {m.get('created')})")
        cont = f"continue it with --resume (`{resume_command_of(m, out)}`), "
    except (OSError, SfuqError) as exc:
        what = f"a manifest that cannot be read ({exc})"
        cont = ""
    raise SfuqError(
        f"{out}: already holds {what}; refusing to overwrite it: {cont}replace it with "
        f"--overwrite (`{replace}`), or use --out for another directory"
    )


def _remove_old_results(out: Path) -> None:
    """Remove the chunk files of an earlier study, once the new manifest has replaced its own:
    moved aside first, so that ``runs/`` never holds half of them."""
    for d in out.glob(".runs-replaced-*"):  # left by a removal that was cut short
        shutil.rmtree(d, ignore_errors=True)
    old = out / RUNS_DIR
    if old.is_symlink():  # not followed: only the link goes
        old.unlink()
    elif old.exists():
        aside = out / f".runs-replaced-{os.getpid()}"
        os.replace(old, aside)
        shutil.rmtree(aside, ignore_errors=True)


def run_study(
    study: Study,
    out: str | Path | None = None,
    *,
    n_jobs: int | None = None,
    scheduler: str | None = None,
    backend: str | None = None,
    resume: bool = False,
    overwrite: bool = False,
    quiet: bool = False,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Evaluate every run of a study and store the results.

    Parameters
    ----------
    study : Study
        The study (see :func:`sfuq.study.load_study`).
    out : path-like, optional
        Results directory; ``reports/<study.name>`` by default.
    n_jobs : int, optional
        Parallel workers (overrides ``[execution] n_jobs``): k >= 1, or -1 for one per core
        (:data:`sfuq.conventions.JOBS_RULE`).
    scheduler : str, optional
        Dask scheduler address; implies the dask backend.
    backend : {"loky", "dask"}, optional
        Overrides ``[execution] backend``.
    resume : bool
        Finish an interrupted run: keep chunks whose files match the manifest, compute the rest.
        Refuses if the study or prior file, the configuration or the model code (fingerprint)
        changed since.
    overwrite : bool
        Replace the study stored in ``out``; without it (and without ``resume``) a directory
        that holds a manifest is refused. The old results are removed only after the new
        manifest has been written.
    quiet : bool
        No progress bars (they are also off when stderr is not a terminal).
    log : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    dict
        The final manifest (also in ``<out>/manifest.json``).

    Raises
    ------
    sfuq.lock.DirectoryLockedError
        At once, if another process writes to (or reads) ``out``.
    sfuq.errors.SfuqError
        On a refused resume or overwrite, or a bad option (a bad ``n_jobs`` is a
        :class:`sfuq.errors.DomainError`, from :func:`sfuq.conventions.check_jobs`).
    """
    t_start = time.perf_counter()
    out = Path(out) if out is not None else Path("reports") / study.name
    hashes = _hashes(study)
    if study.planets is not None:  # the catalog was read (and hashed) when the study was loaded
        hashes["catalog"] = study.planets.catalog.sha256
    be = _resolve_backend(study, n_jobs, scheduler, backend)
    if resume and overwrite:
        raise SfuqError("--resume and --overwrite exclude each other: --resume continues the "
                        "study stored there, --overwrite replaces it")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SfuqError(f"{out}: cannot create the results directory "
                        f"({exc.strerror or exc})") from None
    import gc

    # the objects alive before the run (the imported modules: most of the process's) are left
    # out of the collector's full passes while it runs, and given back to it afterwards
    freeze = gc.isenabled() and gc.get_freeze_count() == 0
    if freeze:
        gc.freeze()
    try:
        with exclusive(out, study=study.name):  # one writer per directory, for the whole run
            return _run_locked(study, out, hashes, be, resume, overwrite, quiet, log, t_start)
    finally:
        if freeze:
            gc.unfreeze()


def _run_record(study: Study, manifest: dict[str, Any], name: str, plan: RunPlan,
                run_dir: Path, samples_file: dict[str, Any]) -> dict[str, Any]:
    """The manifest's record of a run: the interrupted run's, once its sample matrix and ceiling
    search are checked to be the ones planned now, else a new record (added to the manifest)."""
    rec = manifest["runs"].get(name)
    if rec is not None and rec.get("samples_file", {}).get("sha256") != samples_file["sha256"]:
        raise SfuqError(
            f"{run_dir}: the sample matrix differs from the interrupted run (library "
            "versions changed?); refusing to resume: start again with --overwrite"
        )
    if rec is not None and rec.get("ceiling_search") != plan.info.get("ceiling_search"):
        raise SfuqError(
            f"{run_dir}: the ceiling search range differs from the interrupted run "
            f"({rec.get('ceiling_search')} vs {plan.info.get('ceiling_search')}); "
            "refusing to resume: start again with --overwrite"
        )
    if rec is None:
        keep = run_kind(name).keep_points(study.runs[name])
        tables = plan.tables() if keep else []
        joined = (_joined_columns(plan, study.priors.sampled if plan.names is None
                                  else plan.names)
                  if any(t in JOINED_TABLES for t in tables) else [])
        rec = {**plan.info, "tables": tables,
               **({"joined_columns": joined} if joined else {}),
               "evaluated_tables": plan.tables(), "n_chunks": plan.n_chunks,
               "reductions": {a.name: a.version for a in _reducers(name)},
               "samples_file": samples_file, "status": "running", "chunks": {}}
        manifest["runs"][name] = rec
    return rec


def _chunks_to_do(study: Study, name: str, plan: RunPlan, rec: dict[str, Any], run_dir: Path,
                  names: tuple[str, ...], fixed: dict[str, Any]) -> list[ChunkTask]:
    """The tasks of the chunks of a run not yet stored intact (a chunk whose files are missing
    or differ from their record is dropped from it and evaluated again)."""
    todo = []
    for index in range(plan.n_chunks):
        crec = rec["chunks"].get(str(index))
        if crec is not None and all(
            _file_ok(run_dir / t["file"], t) for t in crec["files"].values()
        ):
            continue
        rec["chunks"].pop(str(index), None)
        start, stop = plan.bounds(index)
        todo.append(ChunkTask(name, index, start, plan.values[start:stop], names,
                              fixed, study.staging, plan.points, plan.pressures,
                              *_search_args(plan), keep_points=bool(rec["tables"]),
                              reducers=tuple(rec.get("reductions") or ()),
                              info=_reducer_info(rec), row_inputs=plan.row_inputs,
                              reducer_modules=_reducer_modules(name),
                              merged=_merges(name),
                              joined=tuple(rec.get("joined_columns") or ())))
    return todo


def _store_chunk(res: dict[str, Any], plan: RunPlan, rec: dict[str, Any], run_dir: Path
                 ) -> None:
    """Write an evaluated chunk's tables (atomically) and record them in the run's record."""
    files = {}
    for table, (data, rows, digest) in res["tables"].items():
        if isinstance(data, dict):  # reductions waiting for their group (read back once)
            data = pack(data, compress=False)
            digest = _sha256(data)
        fname = chunk_file(res["index"], table)
        _atomic_write(run_dir / fname, data)
        files[table] = {"file": fname, "rows": int(rows), "sha256": digest, "bytes": len(data)}
    start, stop = plan.bounds(res["index"])
    rec["chunks"][str(res["index"])] = {
        "index": res["index"], "samples": [start, stop], "files": files,
        "seconds": round(res["seconds"], 6),
    }


MERGE_COMMITS = 8
"""Into how many consecutive groups of chunks a merging run's chunks fall (:class:`_Merger`):
the merged reductions are rewritten once per group, and a group's per-chunk reduction files
live until their group is merged."""

MERGE_MIN_GROUP = 64
"""Fewest chunks of a group (a run of at most this many chunks is merged once, when its last
chunk is stored: its waiting reduction files are few and small)."""

MERGE_MEMORY = 128 << 20
"""Bytes of waiting chunks' reductions the engine also keeps in memory for their group's
merge (beyond it they are read back from their files)."""


def _merges(run: str) -> bool:
    """Whether a run's reductions are kept merged (every analysis of it combines)."""
    analyses = _reducers(run)
    return bool(analyses) and all(a.combines for a in analyses)


class _Merger:
    """Folds the reductions of a run's chunks into one file as the run goes (format 3,
    :data:`sfuq.storage.MERGED`).

    The chunks fall into consecutive groups of ``max(MERGE_MIN_GROUP, ceil(n_chunks /
    MERGE_COMMITS))`` (a function of the study only, never of the workers). Once every chunk of
    the next group is stored, the group is combined into the merged part
    (:meth:`sfuq.analyses.base.Analysis.combine`, chunk order), ``merged-NNNNN.reductions.npz``
    is written for the first NNNNN chunks and the run's record points at it; the chunks it
    covers list no reduction file of their own, and those files (and the previous merged file)
    are removed once the manifest saying so is written. A chunk that finishes its group is
    merged without being written on its own; the others wait in their own reduction files, so
    that a kill loses no finished chunk. The combine is exact, so the merged file's bytes do not
    depend on when the groups were merged.
    """

    def __init__(self, name: str, rec: dict[str, Any], run_dir: Path, plan: RunPlan):
        self.analyses = _reducers(name)
        self.rec, self.run_dir, self.plan = rec, run_dir, plan
        self.n = plan.n_chunks
        self.group = max(1, MERGE_MIN_GROUP, -(-self.n // MERGE_COMMITS))
        merged = rec.get(MERGED)
        if merged is not None and not _file_ok(run_dir / merged["file"], merged):
            # lost or damaged: the chunks it held are computed again
            for i in range(merged["chunks"]):
                rec["chunks"].pop(str(i), None)
            rec.pop(MERGED)
            merged = None
        self.done = merged["chunks"] if merged is not None else 0
        self.arrays: dict[str, Any] | None = None  # the merged part, read when first needed
        self.present = {int(k) for k in rec["chunks"] if int(k) >= self.done}
        self.held: dict[int, dict] = {}  # reductions merged before being written
        self.waiting: dict[int, dict] = {}  # written, and kept for the merge while they fit
        self.waiting_bytes = 0
        self.stale: list[str] = self._leftovers()

    def _leftovers(self) -> list[str]:
        """Reduction files a cut-short run left behind that no record lists any more."""
        keep = {f["file"] for c in self.rec["chunks"].values() for f in c["files"].values()}
        if self.rec.get(MERGED):
            keep.add(self.rec[MERGED]["file"])
        return [p.name for p in self.run_dir.glob(f"*.{REDUCTIONS}.npz")
                if p.name not in keep and not p.is_symlink()]

    def _reach(self) -> int:
        """The end of the last group all of whose chunks are stored."""
        end = self.done
        while end < self.n:
            stop = min(end + self.group, self.n)
            if not all(i in self.present for i in range(end, stop)):
                break
            end = stop
        return end

    def accept(self, res: dict[str, Any]) -> None:
        """Take a chunk's reductions out of its result when they are merged at once (or were
        merged already, by an earlier session: a chunk computed again for its other files)."""
        index = res["index"]
        if index < self.done:
            res["tables"].pop(REDUCTIONS, None)
            return
        self.present.add(index)
        if index < self._reach():
            self.held[index] = res["tables"].pop(REDUCTIONS)[0]
            return
        arrays = res["tables"][REDUCTIONS][0]
        size = sum(np.asarray(v).nbytes for v in arrays.values())
        if self.waiting_bytes + size <= MERGE_MEMORY:
            self.waiting[index] = arrays
            self.waiting_bytes += size

    def _part(self, index: int, prefix: str) -> dict[str, Any]:
        arrays = self.held.get(index, self.waiting.get(index))
        if arrays is not None:
            return {k: v for k, v in arrays.items() if k.startswith(prefix)}
        # written by this engine, and checked against its record if by an earlier session
        path = self.run_dir / chunk_file(index, REDUCTIONS)
        return load_npz(read_bytes(path), path, prefix=prefix)

    def _merged_arrays(self) -> dict[str, Any]:
        if self.arrays is None:
            m = self.rec[MERGED]
            path = inside(self.run_dir, m["file"], key="merged reductions")
            self.arrays = load_npz(read_bytes(path), path)
        return self.arrays

    def commit(self) -> bool:
        """Merge every group whose chunks are all stored; True if the record changed."""
        reach = self._reach()
        if reach <= self.done:
            return False
        info = _reducer_info(self.rec)
        arrays = self._merged_arrays() if self.done else None
        start = self.done
        while start < reach:  # one group at a time: the grouping depends on the study only
            stop = min(start + self.group, self.n)
            combined: dict[str, Any] = {}
            for a in self.analyses:
                p = f"{a.name}/"
                parts = ([unprefixed(a.name, arrays)] if arrays is not None else [])
                parts = _chain_parts(parts, (unprefixed(a.name, self._part(i, p))
                                             for i in range(start, stop)))
                combined.update(prefixed(a.name, a.combine(parts, info)))
            arrays, start = combined, stop
        data = pack(arrays, compress=reach == self.n)  # (compressed once, when complete)
        name = merged_file(reach)
        _atomic_write(self.run_dir / name, data)
        old = self.rec.get(MERGED)
        if old is not None and old["file"] != name:
            self.stale.append(old["file"])
        self.rec[MERGED] = {"file": name, "rows": int(self.plan.bounds(reach - 1)[1]),
                            "chunks": reach, "sha256": _sha256(data), "bytes": len(data)}
        for i in range(self.done, reach):
            frec = self.rec["chunks"][str(i)]["files"].pop(REDUCTIONS, None)
            if frec is not None:
                self.stale.append(frec["file"])
            self.held.pop(i, None)
            w = self.waiting.pop(i, None)
            if w is not None:
                self.waiting_bytes -= sum(np.asarray(v).nbytes for v in w.values())
            self.present.discard(i)
        self.arrays, self.done = arrays, reach
        return True

    def commit_or_forget(self) -> None:
        """:meth:`commit`; if it fails (a full disk), the chunks whose reductions were held for
        it leave the record, so that the saved manifest lists none without its reductions."""
        try:
            self.commit()
        except BaseException:
            for i in self.held:
                self.rec["chunks"].pop(str(i), None)
                self.present.discard(i)
            self.held = {}
            raise

    def clean(self) -> None:
        """Remove the files the saved manifest no longer lists."""
        for name in self.stale:
            # only a reduction file of this run, confined to its directory (the names come
            # from stored records): any other name is left alone
            if not name.endswith(f".{REDUCTIONS}.npz"):
                continue
            path = inside(self.run_dir, name, key="reduction file")
            if not path.is_symlink():
                path.unlink(missing_ok=True)
        self.stale = []


def _chain_parts(first: list, rest: Iterable) -> Iterator:
    yield from first
    yield from rest


def _run_locked(study: Study, out: Path, hashes: dict[str, str], be: dict[str, Any],
                resume: bool, overwrite: bool, quiet: bool, log: Callable[[str], None] | None,
                t_start: float) -> dict[str, Any]:
    """The body of :func:`run_study`, under the directory's exclusive lock."""
    if resume:
        manifest = _load_for_resume(out, study, hashes)
        manifest["status"] = "running"
        manifest["backend"] = be
        manifest.pop("error", None)
    else:
        if not overwrite:
            _refuse_existing(out, study)
        manifest = _fresh_manifest(study, hashes, be)
    session = {"started": _now(), "resume": bool(resume), "backend": be, "computed": 0,
               "reused": 0}
    manifest.setdefault("sessions", []).append(session)
    plans = _Plans(study, ahead=be["name"] != "sequential")
    try:
        _save_manifest(out, manifest)
        if not resume:  # the new manifest no longer records them: stale chunks must not survive
            _remove_old_results(out)
    except BaseException:
        plans.close()
        raise
    say = log or (lambda msg: None)

    names = study.priors.sampled
    fixed = study.priors.fixed
    flushes = _Completions()
    try:
        for name in study.runs:  # in seed order; each run draws from its own generator
            plan, t_sample, sbytes, sdigest = next(plans)
            run_dir = make_directory(out / RUNS_DIR / name, root=out)
            pnames = names if plan.names is None else plan.names
            pfixed = fixed if plan.fixed is None else plan.fixed
            srec = {"file": SAMPLES_NAME, "sha256": sdigest, "bytes": len(sbytes),
                    "rows": plan.info["rows"]}
            rec = _run_record(study, manifest, name, plan, run_dir, srec)
            if not _file_ok(run_dir / SAMPLES_NAME, srec):
                _atomic_write(run_dir / SAMPLES_NAME, sbytes)
            rec["status"] = "running"

            if rec.get("reductions") != {a.name: a.version for a in _reducers(name)}:
                raise SfuqError(
                    f"{run_dir}: the interrupted run was written by another version of the "
                    f"analyses ({rec.get('reductions')}); refusing to resume: run without "
                    "--resume")
            merger = _Merger(name, rec, run_dir, plan) if _merges(name) else None
            todo = _chunks_to_do(study, name, plan, rec, run_dir, pnames, pfixed)
            reused = plan.n_chunks - len(todo)
            session["reused"] += reused
            if merger is not None:
                merger.present &= {int(k) for k in rec["chunks"]}
                merger.commit()
            _save_manifest(out, manifest, chunk=True)
            if merger is not None:
                merger.clean()
            say(f"{name}: {plan.info['rows']} {run_kind(name).label}, {plan.n_chunks} chunk(s)"
                + (f", {reused} reused" if reused else ""))

            t1 = time.perf_counter()
            with _progress(len(todo), name, quiet) as bar:
                for res in _execute(todo, be):
                    if merger is not None:
                        merger.accept(res)
                    _store_chunk(res, plan, rec, run_dir)
                    flushes.chunk(run_dir, rec["chunks"][str(res["index"])]["files"])
                    if merger is not None:
                        merger.commit_or_forget()
                    session["computed"] += 1
                    flushes.settle()
                    _save_manifest(out, manifest, chunk=True)
                    if merger is not None:
                        merger.clean()
                    bar.update(1)
            rec["chunks"] = {k: rec["chunks"][k]
                             for k in sorted(rec["chunks"], key=int)}
            rec["table_rows"] = {
                t: sum(c["files"][t]["rows"] for c in rec["chunks"].values())
                for t in rec["tables"]
            }
            rec["timings"] = {"sampling_seconds": round(t_sample, 6),
                              "evaluation_seconds": round(time.perf_counter() - t1, 6)}
            flushes.run(run_dir, rec)  # complete once flushed, while the next run goes on
            flushes.settle()
            _save_manifest(out, manifest, chunk=True)
        plans.close()
        flushes.settle(wait=True)
        flushes.close()
    except BaseException as exc:
        plans.close()
        try:
            flushes.settle(wait=True, errors=False)  # the runs already on disk say so
        finally:
            flushes.close()
        manifest["status"] = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
        manifest["error"] = f"{type(exc).__name__}: {exc}"
        session["finished"] = _now()
        try:
            _save_manifest(out, manifest, final=True)
        except OSError:  # a full disk: keep the last manifest written, report the first error
            pass
        raise
    session["finished"] = _now()
    session["seconds"] = round(time.perf_counter() - t_start, 6)
    manifest["status"] = "complete"
    manifest["timings"] = {
        "seconds": session["seconds"],
        "runs": {k: r.get("timings", {}) for k, r in manifest["runs"].items()},
    }
    _save_manifest(out, manifest, final=True)
    return manifest


def _timed_plan(study: Study, name: str) -> tuple[RunPlan, float, bytes, str]:
    """A run's plan, the seconds it took to draw, and its sample table's Parquet bytes and
    their SHA-256 (encoded with the plan: ahead, in the planning thread, when plans are)."""
    t0 = time.perf_counter()
    plan = _plan(study, name, run_kind(name).generator(study.seed))
    t_sample = time.perf_counter() - t0
    sbytes = _samples_bytes(plan, study.priors.sampled if plan.names is None else plan.names)
    return plan, t_sample, sbytes, _sha256(sbytes)


class _Plans:
    """The plans of a study's runs in order (:func:`_timed_plan`), as an iterator. ``ahead``:
    drawn in a thread, the first from the start (while the manifest is written), each next one
    while the current run is evaluated (its workers would otherwise wait for the sampling); a
    plan is a function of the study and the run's own generator only, so it does not depend on
    when or where it is drawn. At most one plan is drawn ahead (a run's sample matrix may be
    large). :meth:`close` stops the thread."""

    def __init__(self, study: Study, ahead: bool):
        self.study, self.names, self.k = study, list(study.runs), 0
        self.pool = self.next_plan = None
        if ahead and self.names:
            from concurrent.futures import ThreadPoolExecutor

            self.pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="sfuq-plan")
            self.next_plan = self.pool.submit(_timed_plan, study, self.names[0])

    def __iter__(self) -> _Plans:
        return self

    def __next__(self) -> tuple[RunPlan, float, bytes, str]:
        if self.k >= len(self.names):
            raise StopIteration
        name = self.names[self.k]
        self.k += 1
        if self.pool is None:
            return _timed_plan(self.study, name)
        current = self.next_plan.result()
        if self.k < len(self.names):
            self.next_plan = self.pool.submit(_timed_plan, self.study, self.names[self.k])
        return current

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)


def iter_chunk_tasks(study: Study) -> Iterable[ChunkTask]:
    """Every chunk task of a study, in order (for benchmarks and debugging)."""
    for name in study.runs:
        plan = _plan(study, name, run_kind(name).generator(study.seed))
        for index in range(plan.n_chunks):
            start, stop = plan.bounds(index)
            yield ChunkTask(name, index, start, plan.values[start:stop],
                            study.priors.sampled if plan.names is None else plan.names,
                            study.priors.fixed if plan.fixed is None else plan.fixed,
                            study.staging, plan.points, plan.pressures,
                            *_search_args(plan),
                            keep_points=run_kind(name).keep_points(study.runs[name]),
                            reducers=tuple(a.name for a in _reducers(name)),
                            info=_reducer_info(plan.info), row_inputs=plan.row_inputs,
                            reducer_modules=_reducer_modules(name), merged=_merges(name),
                            joined=tuple(_joined_columns(
                                plan, study.priors.sampled if plan.names is None
                                else plan.names)))
