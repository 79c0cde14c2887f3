"""Stored results of a study: read and verify ``reports/<study>/`` without running the model.

The engine (:mod:`sfuq.runner`) writes ``manifest.json`` and, per run,
``runs/<run>/samples.parquet`` and ``runs/<run>/chunk-NNNNN.<table>.parquet``. Everything here
checks the chunk files against the manifest (number of chunks, byte size, SHA-256, row count)
before handing out data, so a truncated, missing or edited chunk is reported with a clear error
instead of silently changing an analysis.

Units are those of the tables (see :data:`sfuq.runner.UNITS`, also in the manifest): planet mass
[Earth masses], pressure [bar], masses [kg], speeds [m s^-1].
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from . import storage
from .conventions import NO_VEHICLE_MASKED
from .errors import DomainError, InputFileError, SfuqError
from .integrity import (
    JOINED_TABLES,
    check_columns,
    check_sample_ids,
    check_sample_table,
    check_study,
)
from .lock import shared
from .storage import MANIFEST_NAME, REDUCTIONS, RUNS_DIR

__all__ = [
    "iter_chunk_tables",
    "iter_reductions",
    "load_ceilings",
    "load_manifest",
    "load_points",
    "load_run",
    "load_samples",
    "numpy_columns",
    "verify_study",
]

TABLES = ("points", "ceilings", "planets")


def load_manifest(study_dir: str | Path) -> dict[str, Any]:
    """The manifest of a results directory.

    Parameters
    ----------
    study_dir : path-like
        ``reports/<study>`` (the directory holding ``manifest.json``).

    Raises
    ------
    sfuq.errors.InputFileError
        If the manifest is missing, not valid JSON, or does not match the schema
        (:func:`sfuq.storage.read_manifest`).
    """
    return storage.read_manifest(study_dir)


def _stored_path(study_dir: Path, run: str, record: dict[str, Any], key: str) -> Path:
    """The file of a manifest record, confined to the run's directory."""
    return storage.inside(study_dir, RUNS_DIR, run, record["file"], key=key,
                          record=study_dir / MANIFEST_NAME)


def _run_record(study_dir: Path, manifest: dict[str, Any], run: str,
                allow_incomplete: bool) -> dict[str, Any]:
    path = study_dir / MANIFEST_NAME
    runs = manifest.get("runs", {})
    if run not in runs:
        raise InputFileError(path, f"runs.{run}",
                             f"no such run; stored runs: {', '.join(runs) or '(none)'}")
    rec = runs[run]
    if rec.get("status") != "complete" and not allow_incomplete:
        raise SfuqError(
            f"{path}: run {run!r} is {rec.get('status')!r}, not complete; finish it with "
            "`sfuq run STUDY --resume` (or pass allow_incomplete=True)"
        )
    return rec


def _verified_bytes(path: Path, record: dict[str, Any], key: str,
                    what: str = "file") -> bytes:
    """A file's bytes after checking its size and SHA-256 against its manifest record."""
    if not path.is_file():
        raise InputFileError(path, key, f"{'chunk file' if what == 'chunk' else what} is "
                             "missing")
    data = storage.read_bytes(path, key)
    if len(data) != record.get("bytes"):
        raise InputFileError(
            path, key,
            f"{what} is truncated or altered: {len(data)} bytes, the manifest records "
            f"{record.get('bytes')}",
        )
    digest = hashlib.sha256(data).hexdigest()
    if digest != record.get("sha256"):
        raise InputFileError(
            path, key,
            f"{what} was altered: sha256 {digest[:12]}... does not match the manifest's "
            f"{str(record.get('sha256'))[:12]}...",
        )
    return data


def _read_verified(path: Path, record: dict[str, Any], key: str,
                   columns: list[str] | None = None, joined: _Joined | None = None
                   ) -> pa.Table:
    data = _verified_bytes(path, record, key, what="chunk")
    parquet = storage.parquet_file(data, path, key)
    rows = parquet.metadata.num_rows
    if rows != record.get("rows"):
        raise InputFileError(path, key, f"{rows} rows, the manifest records "
                             f"{record.get('rows')}")
    return _read_joined(parquet, path, key, columns, joined)


def _read_columns(parquet: pq.ParquetFile, path: Path, key: str,
                  columns: list[str] | None) -> pa.Table:
    """Only the columns asked for (all when None): decoding is most of the cost of a load.
    Where no vehicle exists the outputs of :data:`sfuq.model.NO_VEHICLE_MASKED` are null, as
    the engine stores them."""
    if columns is not None:
        check_columns(path, key, columns, parquet.schema_arrow.names)
        table = storage.read_parquet(parquet, path, key, columns).select(columns)
    else:
        table = storage.read_parquet(parquet, path, key)
    return table.replace_schema_metadata(None)


JOINED = "joined_columns"
"""Key of a run record (format 4) listing the columns of its ``points`` and ``ceilings``
tables that the chunk files do not hold: the sampled parameters and model codes, stored once
per sample in ``samples.parquet`` and joined here by ``sample`` (placed after
``surface_pressure``, where the chunks of format 3 held them)."""


class _Joined:
    """The columns a run's chunk tables take from its sample table (:data:`JOINED`), read
    (and checked against the manifest) once, when a chunk first needs them."""

    def __init__(self, study_dir: Path, run: str, rec: dict[str, Any], verify: bool):
        self.study_dir, self.run, self.rec, self.verify = study_dir, run, rec, verify
        self.names = list(dict.fromkeys(rec.get(JOINED) or ()))  # (each once)
        self.table: pa.Table | None = None

    def missing(self, schema: list[str]) -> list[str]:
        """The joined columns a chunk with these stored columns lacks."""
        return [c for c in self.names if c not in schema]

    def _samples(self) -> pa.Table:
        if self.table is not None:
            return self.table
        key = f"runs.{self.run}.samples_file"
        srec = self.rec.get("samples_file")
        if srec is None:
            raise InputFileError(self.study_dir / MANIFEST_NAME, key,
                                 f"no sample table recorded, and the chunks take "
                                 f"{', '.join(self.names)} from it")
        path = _stored_path(self.study_dir, self.run, srec, key)
        if self.verify:
            table = _read_verified(path, srec, key)
        else:
            table = _read_columns(storage.parquet_file(path, path, key), path, key, None)
        have = table.column_names
        check_sample_table(path, key, self.run, self.names, have,
                           table.column("sample") if "sample" in have else None)
        self.table = table.select(self.names)
        return self.table

    def join(self, table: pa.Table, path: Path, key: str, names: list[str]) -> pa.Table:
        """``table`` (a chunk's stored columns, ``sample`` among them) with the columns
        ``names`` of the sample table, at each row's sample, after ``surface_pressure`` (or
        ``sample``)."""
        if not names:
            return table
        samples = self._samples()
        ids = table.column("sample")
        check_sample_ids(path, key, ids, samples.num_rows)
        taken = samples.select(names).take(pa.array(ids.to_numpy()))
        cols = table.column_names
        at = (cols.index("surface_pressure") if "surface_pressure" in cols
              else cols.index("sample")) + 1
        order = [*cols[:at], *names, *cols[at:]]
        arrays = {c: table.column(c) for c in cols}
        arrays.update({c: taken.column(c) for c in names})
        return pa.table({c: arrays[c] for c in order})


def _read_joined(parquet: pq.ParquetFile, path: Path, key: str, columns: list[str] | None,
                 joined: _Joined | None) -> pa.Table:
    """The columns asked for of a stored chunk (all when None), those the chunk does not hold
    joined from the run's sample table (:data:`JOINED`)."""
    if joined is None or not joined.names:
        return _read_columns(parquet, path, key, columns)
    schema = parquet.schema_arrow.names
    lacks = joined.missing(schema)
    if columns is None:
        return joined.join(_read_columns(parquet, path, key, None), path, key, lacks)
    want = [c for c in columns if c in lacks]
    if not want:
        return _read_columns(parquet, path, key, columns)
    stored = [c for c in columns if c not in want]
    read = stored if "sample" in stored else [*stored, "sample"]
    table = joined.join(_read_columns(parquet, path, key, read), path, key, want)
    return table.select(columns)


def _to_pandas(table: pa.Table) -> pd.DataFrame:
    """A chunk table as a DataFrame, as :meth:`sfuq.model.Solution.to_frame` gives the
    outputs: the counts of :data:`sfuq.model.NO_VEHICLE_MASKED` (``stages``, ``engines``) as
    pandas' nullable integers, NA where no vehicle exists (not floats, nor an integer dtype
    that depends on whether a chunk had such a row); the float outputs NaN there."""
    counts = [f.name for f in table.schema
              if f.name in NO_VEHICLE_MASKED and pa.types.is_integer(f.type)]
    if not counts:
        return table.to_pandas()
    df = table.drop_columns(counts).to_pandas()
    for name in sorted(counts, key=table.column_names.index):
        col = table.column(name)
        dtype = pd.api.types.pandas_dtype(f"Int{col.type.bit_width}")
        df.insert(table.column_names.index(name), name, dtype.__from_arrow__(col))
    return df


def numpy_columns(df: pd.DataFrame) -> dict[str, Any]:
    """A table as the reductions of :mod:`sfuq.analyses` take it: column name to a numpy
    array, or to a pandas array for the categorical ``binding`` columns and the nullable
    counts (see :func:`sfuq.runner.point_columns`)."""
    return {name: (df[name].array
                   if isinstance(df[name].dtype, pd.api.extensions.ExtensionDtype)
                   else df[name].to_numpy()) for name in df.columns}


def load_run(
    study_dir: str | Path,
    run: str,
    table: str = "points",
    *,
    columns: list[str] | None = None,
    verify: bool = True,
    allow_incomplete: bool = False,
) -> pd.DataFrame:
    """One table of one run, all chunks in order, as a DataFrame.

    Parameters
    ----------
    study_dir : path-like
        ``reports/<study>``.
    run : str
        The run: a run the manifest records (its run kind's name, see :mod:`sfuq.runs`).
    table : {"points", "ceilings", "planets"}
        ``points``: sample, planet_mass, surface_pressure, sampled parameters, outputs;
        ``ceilings``: sample, surface_pressure, sampled parameters, ceiling, ceiling_binding;
        ``planets`` (run ``planets``): one row per planet and draw, see
        :mod:`sfuq.runs.planets`.
    columns : list of str, optional
        Columns to keep.
    verify : bool
        Check every chunk's size and SHA-256 against the manifest (on by default).
    allow_incomplete : bool
        Read the finished chunks of a run that did not complete.

    Returns
    -------
    pandas.DataFrame
        Rows ordered by sample (for the ``sobol`` run this is SALib's Saltelli row order),
        then by grid point; ``binding`` columns are categorical. Where no vehicle exists the
        outputs of :data:`sfuq.model.NO_VEHICLE_MASKED` are missing, as in
        :meth:`sfuq.model.Solution.to_frame`: ``stages`` and ``engines`` are pandas' nullable
        integers (NA there), the others NaN; so ``mean()`` and ``count()`` skip them.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the chunk file when a chunk is missing, truncated or altered, or when the
        manifest's chunk list is incomplete.
    sfuq.errors.DomainError
        (a ValueError) for a ``table`` that is not one of :data:`TABLES`.
    """
    study_dir = Path(study_dir)
    if table not in TABLES:
        raise DomainError(f"table must be one of {', '.join(TABLES)}, got {table!r}")
    manifest = load_manifest(study_dir)
    rec = _run_record(study_dir, manifest, run, allow_incomplete)
    if table not in rec["tables"]:
        raise InputFileError(study_dir / MANIFEST_NAME, f"runs.{run}.tables",
                             f"run {run!r} has no {table!r} table; it has: "
                             f"{', '.join(rec['tables']) or '(none)'}")
    chunks = rec["chunks"]
    if not allow_incomplete:
        _all_chunks(study_dir, run, rec)
    joined = _Joined(study_dir, run, rec, verify) if table in JOINED_TABLES else None
    parts = []
    for key in sorted(chunks, key=int):
        frec = chunks[key]["files"][table]
        ckey = f"runs.{run}.chunks[{key}].{table}"
        path = _stored_path(study_dir, run, frec, ckey)
        if verify:
            parts.append(_read_verified(path, frec, ckey, columns, joined))
        else:
            parts.append(_read_joined(storage.parquet_file(path, path, ckey), path, ckey,
                                      columns, joined))
    if not parts:
        return pd.DataFrame(columns=columns or [])
    return _to_pandas(pa.concat_tables(parts))


def _all_chunks(study_dir: Path, run: str, rec: dict[str, Any]) -> None:
    """Refuse a run that does not record all its chunks (the manifest's chunk keys are
    validated chunk numbers below ``n_chunks``, so counting them is enough)."""
    chunks, n = rec["chunks"], rec["n_chunks"]
    if len(chunks) != n:
        missing = []
        for i in range(n):  # the first few only: n may be large
            if str(i) not in chunks:
                missing.append(i)
                if len(missing) == 5:
                    break
        raise InputFileError(
            study_dir / MANIFEST_NAME, f"runs.{run}.chunks",
            f"{len(chunks)} chunk(s) recorded, {n} expected (missing {missing})",
        )


def _chunk_records(study_dir: Path, run: str, allow_incomplete: bool = False):
    manifest = load_manifest(study_dir)
    rec = _run_record(study_dir, manifest, run, allow_incomplete)
    chunks = rec["chunks"]
    if not allow_incomplete:
        _all_chunks(study_dir, run, rec)
    return rec, [(k, chunks[k]) for k in sorted(chunks, key=int)]


def iter_reductions(study_dir: str | Path, run: str, *, verify: bool = True,
                    analysis: str | None = None):
    """The reductions of a run, in chunk order, each file checked against the manifest; with
    ``analysis``, only that analysis's arrays (the others are not decoded).

    A run whose analyses combine their reductions (format 3, :data:`sfuq.storage.MERGED`)
    yields its merged file first (the reductions of its first chunks, merged), then the
    reduction file of each later chunk; any other run, one reduction file per chunk.

    Yields
    ------
    dict of str to numpy.ndarray
        The arrays of one reduction file (keys ``<analysis>/<name>``, see
        :mod:`sfuq.analyses.base`).

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file when a reduction file is missing, truncated or altered, or the run
        stores none.
    """
    study_dir = Path(study_dir)
    rec, chunks = _chunk_records(study_dir, run)
    prefix = None if analysis is None else f"{analysis}/"
    merged = rec.get(storage.MERGED)
    if merged is not None:
        key = f"runs.{run}.{storage.MERGED}"
        path = _stored_path(study_dir, run, merged, key)
        data = _verified_bytes(path, merged, key) if verify else storage.read_bytes(path, key)
        yield storage.load_npz(data, path, key, prefix=prefix)
    first = merged["chunks"] if merged is not None else 0
    for index, c in chunks:
        if int(index) < first:
            continue
        frec = c["files"].get(REDUCTIONS)
        key = f"runs.{run}.chunks[{index}].{REDUCTIONS}"
        if frec is None:
            raise InputFileError(study_dir / MANIFEST_NAME, key, "no reduction file recorded")
        path = _stored_path(study_dir, run, frec, key)
        data = _verified_bytes(path, frec, key) if verify else storage.read_bytes(path, key)
        yield storage.load_npz(data, path, key, prefix=prefix)


def iter_chunk_tables(study_dir: str | Path, run: str, tables, columns=None, *,
                      verify: bool = True):
    """The stored tables of every chunk of a run, in chunk order, as numpy columns.

    Parameters
    ----------
    tables : sequence of str
        Tables to read (those the run does not store are left out).
    columns : dict of str to sequence of str, optional
        Per table, the columns to decode (default all).

    Yields
    ------
    dict
        Table name -> {column name: array} for one chunk (see :func:`numpy_columns`: numpy
        arrays, the binding columns as pandas Categoricals and the counts ``stages`` and
        ``engines`` as nullable integer arrays, NA where no vehicle exists).
    """
    study_dir = Path(study_dir)
    rec, chunks = _chunk_records(study_dir, run)
    have = [t for t in tables if t in rec["tables"]]
    joined = {t: _Joined(study_dir, run, rec, verify) for t in have if t in JOINED_TABLES}
    if len(joined) > 1:  # one sample table, read once
        first = next(iter(joined.values()))
        joined = dict.fromkeys(joined, first)
    for index, c in chunks:
        out = {}
        for t in have:
            frec = c["files"].get(t)
            key = f"runs.{run}.chunks[{index}].{t}"
            if frec is None:
                raise InputFileError(study_dir / MANIFEST_NAME, key,
                                     f"no {t} table stored (the run kept only its reductions)")
            path = _stored_path(study_dir, run, frec, key)
            cols = None if columns is None or columns.get(t) is None else list(columns[t])
            if verify:
                parquet = storage.parquet_file(_verified_bytes(path, frec, key, "chunk"), path,
                                               key)
                if parquet.metadata.num_rows != frec.get("rows"):
                    raise InputFileError(path, key, f"{parquet.metadata.num_rows} rows, the "
                                         f"manifest records {frec.get('rows')}")
            else:
                parquet = storage.parquet_file(path, path, key)
            j = joined.get(t)
            if cols is not None:
                schema = parquet.schema_arrow.names
                lacks = j.missing(schema) if j is not None else []
                cols = [x for x in cols if x in schema or x in lacks]
            out[t] = numpy_columns(_to_pandas(_read_joined(parquet, path, key, cols, j)))
        yield out


def load_points(study_dir: str | Path, run: str, **kwargs) -> pd.DataFrame:
    """The ``points`` table of a run (see :func:`load_run`)."""
    return load_run(study_dir, run, "points", **kwargs)


def load_ceilings(study_dir: str | Path, run: str, **kwargs) -> pd.DataFrame:
    """The ``ceilings`` table of a run (see :func:`load_run`)."""
    return load_run(study_dir, run, "ceilings", **kwargs)


def load_samples(study_dir: str | Path, run: str, *, verify: bool = True) -> pd.DataFrame:
    """The sample matrix of a run: sample index and the sampled parameters [parameter units]."""
    study_dir = Path(study_dir)
    manifest = load_manifest(study_dir)
    rec = _run_record(study_dir, manifest, run, allow_incomplete=True)
    key = f"runs.{run}.samples_file"
    if "samples_file" not in rec:
        raise InputFileError(study_dir / MANIFEST_NAME, key, "no sample table recorded")
    srec = rec["samples_file"]
    path = _stored_path(study_dir, run, srec, key)
    if verify:
        return _read_verified(path, srec, key).to_pandas()
    return _read_columns(storage.parquet_file(path, path, key), path, key, None).to_pandas()


def verify_study(study_dir: str | Path, *,
                 allow_incomplete: bool = False) -> dict[str, dict[str, int]]:
    """Check every stored file of a study against its manifest.

    Every run's sample table and every file recorded under each chunk's ``files``, whatever its
    table name, must match the recorded size, SHA-256 and (Parquet) rows, and each run must
    hold all its chunks (see :func:`sfuq.integrity.check_study`). Reads under the directory's
    shared lock (:func:`sfuq.lock.shared`).

    Parameters
    ----------
    study_dir : path-like
        ``reports/<study>``.
    allow_incomplete : bool
        Accept a study that did not complete (only the recorded files are checked).

    Returns
    -------
    dict
        Run name to table name to number of rows.

    Raises
    ------
    sfuq.errors.InputFileError or sfuq.errors.SfuqError
        At the first problem (naming the file), if the study is incomplete (unless
        ``allow_incomplete``), or if a run is writing to the directory.
    """
    study_dir = Path(study_dir)
    with shared(study_dir, purpose="verify it"):
        check = check_study(study_dir)
    check.raise_first()
    if not allow_incomplete and not check.complete:
        raise SfuqError(
            f"{study_dir}: the study is {check.status}, not complete (runs missing: "
            f"{', '.join(check.missing_runs()) or 'none'}); finish it with "
            "`sfuq run STUDY --resume` (or pass allow_incomplete=True)"
        )
    return {name: dict(r.rows) for name, r in check.runs.items()}
