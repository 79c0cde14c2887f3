"""A results directory on disk: its layout, its manifest, and every read and write of them.

A results directory (``reports/<study>``) may come from another machine or another person, so
everything here treats it as input from a stranger:

* **Layout.** ``manifest.json``; per run ``runs/<run>/samples.parquet``,
  ``runs/<run>/chunk-NNNNN.<table>.parquet`` and ``runs/<run>/chunk-NNNNN.reductions.npz``
  (for a run whose analyses combine their reductions, the map, one
  ``runs/<run>/merged-NNNNN.reductions.npz`` holding those of its first NNNNN chunks, and
  per-chunk reduction files only for later chunks not merged yet: :data:`MERGED`); the lock
  ``.sfuq.lock``; a report's ``report.md``, ``report.html``, ``tables/*.csv`` and
  ``figures/*.png``. The names are defined here and nowhere else.
* **One manifest reader.** :func:`read_manifest` parses the manifest and validates all of it
  against the schema (:func:`validate_manifest`) before anything uses it: names of the study,
  runs, tables and files are single path components of :data:`NAME_PATTERN`; counts and sizes
  are integers within stated bounds (:data:`MAX_CHUNKS`, :data:`MAX_ROWS`,
  :data:`MAX_FILE_BYTES`) and consistent with each other (a run's ``n_chunks`` is what its
  ``rows`` and ``chunk_samples`` give), so that no count read from a manifest sizes anything
  before it is checked; types and required keys are checked. Every failure is an
  :class:`sfuq.errors.InputFileError` naming the manifest and the key as written in it (e.g.
  ``runs.ceiling.n_chunks``). :func:`write_manifest` is the one writer.
* **Confined paths.** :func:`inside` builds every path from stored names and refuses one that
  resolves outside its directory (through ``..``, an absolute name or a symbolic link).
* **Safe writes.** :func:`write_file` creates a new temporary file in the target's directory
  (``O_CREAT | O_EXCL | O_NOFOLLOW``) and renames it into place; an existing symbolic link at the
  target name is refused, never followed. :func:`make_directory` refuses a directory that is a
  symbolic link.
* **Loads that refuse.** :func:`parquet_file` and :func:`load_npz` turn every way a stored file
  can fail to load (garbage bytes, a zip that is not one, an object array, a header promising
  more data than the file holds) into a :class:`StoredFileError` naming the file. Pickles are
  never loaded (``allow_pickle=False``).
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import shlex
import zipfile
from pathlib import Path
from typing import Any

from .conventions import MODEL_CHOICES, STAGING_RULES
from .errors import InputFileError

__all__ = [
    "FIGURES_DIR", "LOCK_NAME", "MANIFEST_NAME", "MAX_CHUNKS", "MAX_FILE_BYTES", "MAX_ROWS",
    "MERGED", "NAME_PATTERN", "READ_FORMATS", "REDUCTIONS", "REPORT_HTML", "REPORT_MD",
    "RUNS_DIR", "SAMPLES_NAME", "STATUSES", "TABLES_DIR", "StoredFileError", "chunk_file",
    "inside", "load_npz", "make_directory", "manifest_path", "merged_file", "parquet_file",
    "read_bytes", "read_manifest", "read_parquet", "refuse_link", "run_directory", "safe_name",
    "sanitized_name", "validate_manifest", "write_file", "write_manifest",
]

# --------------------------------------------------------------------------------------------
# Layout

MANIFEST_NAME = "manifest.json"
"""The manifest of a results directory."""
LOCK_NAME = ".sfuq.lock"
"""The lock file of a results directory (see :mod:`sfuq.lock`)."""
RUNS_DIR = "runs"
"""Directory of the runs: ``runs/<run>/``."""
SAMPLES_NAME = "samples.parquet"
"""A run's sample matrix, in its run directory."""
REDUCTIONS = "reductions"
"""Table name of a chunk's reduction file (``chunk-NNNNN.reductions.npz``)."""
REPORT_MD, REPORT_HTML = "report.md", "report.html"
"""The report's two documents."""
TABLES_DIR, FIGURES_DIR = "tables", "figures"
"""The report's directories of CSV tables and PNG figures."""
MANIFEST_KIND = "sfuq-study-results"
MANIFEST_FORMAT = 4
"""Format of the results layout this sfuq writes (the manifest's ``format``). A manifest of a
format not in :data:`READ_FORMATS`, or without one, is refused with a one-line message saying
how to regenerate the results (:func:`validate_manifest`).
Format 2: reductions stored for every chunk, nulls where no vehicle exists, the resolved priors
and each run's design recorded in the manifest. Format 3: as 2, and the run whose analyses
combine their reductions (the map) keeps them merged in one file (:data:`MERGED`), so that they
grow with the map's cells, not with its chunks. Format 4: as 3, and the ``points`` and
``ceilings`` chunk files no longer repeat the sampled parameters (and model codes) on every
row: a run record's ``joined_columns`` lists them, stored once per sample in
``samples.parquet``, and :mod:`sfuq.results` joins them back by ``sample``."""
READ_FORMATS = (2, 3, 4)
"""Formats this sfuq reads (a format-2 directory reads as it was written; it is not resumed)."""
MERGED = "merged_reductions"
"""Key of a run record holding its merged reduction file: ``file``, ``bytes``, ``sha256``,
``rows`` (samples covered) and ``chunks`` (it holds the reductions of chunks 0 to chunks - 1,
whose chunk records then list no reduction file of their own)."""
STATUSES = ("running", "complete", "failed", "interrupted")
"""Statuses of a study and of a run."""

NAME_PATTERN = r"[A-Za-z0-9][A-Za-z0-9._-]{0,127}"
"""Names of studies, runs, tables and stored files: one path component (no ``/``, no leading
dot, so neither ``.`` nor ``..``), at most 128 characters."""
NAME_RULE = "letters, digits, '.', '_' and '-', starting with a letter or digit, at most 128"
""":data:`NAME_PATTERN` in words, for messages."""
_NAME_RE = re.compile(NAME_PATTERN)
_SHA256_RE = re.compile(r"[0-9a-f]{64}")

MAX_CHUNKS = 1_000_000
"""Most chunks a run may have (a million chunk files per table; sfuq's largest studies have
thousands)."""
MAX_ROWS = 2**40
"""Most rows a table, or samples a run, may have."""
MAX_FILE_BYTES = 2**40
"""Largest stored file [bytes] (1 TiB)."""
MAX_MANIFEST_BYTES = 2**30
"""Largest manifest read [bytes] (1 GiB; a million chunks take about 400 MB)."""
MAX_RUNS = 64
"""Most runs a manifest may record."""
MAX_FILES_PER_CHUNK = 64
"""Most files a chunk record may list."""
MAX_GRID = 10**6
"""Longest grid (masses, pressures) a run record may hold."""
MAX_DEPTH = 32
"""Deepest nesting of lists and tables in a manifest."""
MAX_WARNINGS = 10_000
"""Most plausibility warnings (``warnings``, :mod:`sfuq.plausibility`) a manifest may list."""
_MAX_INT = 2**63 - 1

_ZLIB_RATIO = 1100
"""Deflate expands at most about 1032:1: a zip member claiming more is not an honest one."""


class StoredFileError(InputFileError):
    """A stored file (chunk, sample table, reductions) that passed its checksum but cannot be
    loaded: a refusal of the whole results directory, never a note in a report."""


def chunk_file(index: int, table: str) -> str:
    """File name of a chunk's table, e.g. ``chunk-00003.points.parquet``, or of its
    reductions, ``chunk-00003.reductions.npz``."""
    ext = "npz" if table == REDUCTIONS else "parquet"
    return f"chunk-{index:05d}.{table}.{ext}"


def merged_file(chunks: int) -> str:
    """File name of a run's merged reductions of its first ``chunks`` chunks, e.g.
    ``merged-00029.reductions.npz`` (see :data:`MERGED`)."""
    return f"merged-{chunks:05d}.{REDUCTIONS}.npz"


def safe_name(name: Any) -> bool:
    """Whether ``name`` is a string of :data:`NAME_PATTERN` (one safe path component)."""
    return isinstance(name, str) and _NAME_RE.fullmatch(name) is not None


def sanitized_name(text: str, limit: int = 40) -> str:
    """``text`` made a name of :data:`NAME_PATTERN` (for a folder named after studies): every
    other character becomes ``_``, leading dots and dashes go, at most ``limit`` characters;
    ``study`` if nothing is left."""
    name = re.sub(r"[^A-Za-z0-9._-]", "_", str(text))[:limit].lstrip("._-")
    return name or "study"


def manifest_path(directory: str | Path) -> Path:
    """``<directory>/manifest.json``."""
    return Path(directory) / MANIFEST_NAME


# --------------------------------------------------------------------------------------------
# Confined paths


def inside(directory: str | Path, *parts: str, key: str | None = None,
           record: str | Path | None = None) -> Path:
    """``directory / parts...``, checked to lie inside ``directory`` once resolved.

    Parameters
    ----------
    directory : path-like
        The directory the path belongs to.
    *parts : str
        Path components (names read from stored data or given by a user).
    key : str, optional
        The manifest key the names come from, for the message.
    record : path-like, optional
        The file that holds the names (the manifest), named when a name is not a single safe
        component; default the path itself.

    Returns
    -------
    pathlib.Path
        The unresolved path ``directory / parts...`` (as messages show it).

    Raises
    ------
    sfuq.errors.InputFileError
        If a part is not a single safe path component, or the path resolves (following
        symbolic links) outside ``directory``.
    """
    directory = Path(directory)
    for part in parts:
        if not safe_name(part):
            raise InputFileError(record or directory, key,
                                 f"{part!r} is not a plain name ({NAME_RULE}): refusing a "
                                 "path outside the results directory")
    path = directory.joinpath(*parts)
    try:
        root = directory.resolve()
        real = path.resolve()
    except (OSError, RuntimeError) as exc:  # a loop of symbolic links
        raise InputFileError(path, key, f"cannot be resolved ({exc})") from None
    if real != root and root not in real.parents:
        raise InputFileError(path, key, f"resolves to {real}, outside {directory}: refusing "
                             "to read or write outside the results directory")
    return path


def run_directory(directory: str | Path, run: str, key: str | None = None) -> Path:
    """``<directory>/runs/<run>``, confined (see :func:`inside`)."""
    return inside(directory, RUNS_DIR, run, key=key or f"runs.{run}",
                  record=manifest_path(directory))


# --------------------------------------------------------------------------------------------
# Safe writes


def refuse_link(path: str | Path) -> None:
    """Refuse to write to ``path`` if it is a symbolic link (see :func:`write_file`).

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the link.
    """
    path = Path(path)
    if path.is_symlink():
        raise InputFileError(path, None, "is a symbolic link: refusing to write through it "
                             "(remove it, or write elsewhere)")


def make_directory(path: str | Path, root: str | Path | None = None) -> Path:
    """Create ``path`` (and its parents) unless it exists; refuse one that is a symbolic link
    or, with ``root``, that resolves outside ``root``.

    Raises
    ------
    sfuq.errors.InputFileError
        If ``path`` is a symbolic link or resolves outside ``root``.
    OSError
        If it cannot be created.
    """
    path = Path(path)
    refuse_link(path)
    path.mkdir(parents=True, exist_ok=True)
    refuse_link(path)
    if root is not None:
        real, top = path.resolve(), Path(root).resolve()
        if real != top and top not in real.parents:
            raise InputFileError(path, None, f"resolves to {real}, outside {root}: refusing to "
                                 "write there")
    return path


def write_file(path: str | Path, data: bytes | str, *, fsync: bool = True) -> Path:
    """Write ``data`` to ``path`` as a new file: a temporary file created exclusively in the
    same directory (never following a symbolic link), renamed into place.

    Parameters
    ----------
    path : path-like
        The target; its directory must exist.
    data : bytes or str
        The content (str is written as UTF-8).
    fsync : bool
        Flush the file to disk before the rename (the engine's chunks and manifest).

    Raises
    ------
    sfuq.errors.InputFileError
        If the target is a symbolic link (never followed: refused).
    OSError
        If the file cannot be written (no partial file is left behind).
    """
    path = Path(path)
    refuse_link(path)
    if isinstance(data, str):
        data = data.encode("utf-8")
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{os.urandom(4).hex()}.tmp")
    fd = os.open(tmp, flags, 0o644)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            if fsync:
                os.fsync(fh.fileno())
        os.replace(tmp, path)  # replaces the name itself, whatever it was
    except BaseException:  # e.g. a full disk: leave no partial file behind
        tmp.unlink(missing_ok=True)
        raise
    return path


# --------------------------------------------------------------------------------------------
# Reading stored files


def read_bytes(path: str | Path, key: str | None = None, limit: int = MAX_FILE_BYTES) -> bytes:
    """The bytes of a stored regular file (a path confined by :func:`inside`), at most
    ``limit``; a FIFO or device is refused without blocking on it.

    Raises
    ------
    sfuq.errors.InputFileError
        If it is missing, not a regular file, larger than ``limit`` or unreadable.
    """
    import stat

    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        with os.fdopen(fd, "rb") as fh:
            st = os.fstat(fh.fileno())
            if not stat.S_ISREG(st.st_mode):
                raise InputFileError(path, key, "is not a regular file")
            if st.st_size > limit:
                raise InputFileError(path, key, f"{st.st_size} bytes, more than the {limit} "
                                     "allowed")
            data = fh.read(st.st_size + 1)  # (more only if it grows meanwhile)
    except FileNotFoundError:
        raise InputFileError(path, key, "file is missing") from None
    except (IsADirectoryError, NotADirectoryError):
        raise InputFileError(path, key, "is not a regular file") from None
    except OSError as exc:
        raise InputFileError(path, key, f"cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise InputFileError(path, key, f"more than the {limit} bytes allowed")
    return data


def parquet_file(source, path: str | Path, key: str | None = None):
    """A :class:`pyarrow.parquet.ParquetFile` of stored bytes (or a path), refusing a file that
    is not one.

    Raises
    ------
    StoredFileError
        Naming the file, if pyarrow cannot read its metadata.
    """
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(io.BytesIO(source) if isinstance(source, bytes) else source)
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
        raise StoredFileError(path, key, f"not a readable Parquet file ({_one_line(exc)})"
                              ) from None


def read_parquet(parquet, path: str | Path, key: str | None = None, columns=None,
                 use_threads: bool = True):
    """``parquet.read(columns=..., use_threads=...)``, refusing a file whose data cannot be
    decoded (``use_threads=False`` is quicker for one small column).

    Raises
    ------
    StoredFileError
        Naming the file.
    """
    try:
        return parquet.read(columns=columns, use_threads=use_threads)
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - pyarrow raises several kinds
        raise StoredFileError(path, key, f"not a readable Parquet file ({_one_line(exc)})"
                              ) from None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return (text[:200] + "...") if len(text) > 200 else (text or type(exc).__name__)


def _check_npz(zf: zipfile.ZipFile, size: int) -> None:
    """Refuse members that are not ``.npy`` arrays of plain dtypes whose header promises no more
    data than the member holds, and members claiming more than deflate can give."""
    import numpy as np

    for info in zf.infolist():
        if not info.filename.endswith(".npy"):
            raise ValueError(f"member {info.filename!r} is not an array (.npy)")
        if info.file_size > _ZLIB_RATIO * max(info.compress_size, 1) + 4096 or (
                info.compress_size > size):
            raise ValueError(f"member {info.filename!r} claims {info.file_size} bytes, more "
                             "than the file can hold")
        with zf.open(info) as fh:
            version = np.lib.format.read_magic(fh)
            if version == (1, 0):
                shape, _, dtype = np.lib.format.read_array_header_1_0(fh)
            elif version == (2, 0):
                shape, _, dtype = np.lib.format.read_array_header_2_0(fh)
            else:
                raise ValueError(f"member {info.filename!r}: .npy format {version} not read")
            if dtype.hasobject:
                raise ValueError(f"member {info.filename!r} holds Python objects (pickles are "
                                 "never loaded)")
            n = math.prod(shape) * dtype.itemsize
            if n > info.file_size:
                raise ValueError(f"member {info.filename!r} promises {n} bytes in "
                                 f"{info.file_size}")


def load_npz(data: bytes, path: str | Path, key: str | None = None, prefix: str | None = None):
    """The arrays of a stored reduction file (see :func:`sfuq.analyses.base.unpack`).

    Raises
    ------
    StoredFileError
        Naming the file, if it is not a zip of plain ``.npy`` arrays (garbage bytes, object
        arrays, a header promising more data than it holds).
    """
    from .analyses.base import unpack

    try:
        with zipfile.ZipFile(io.BytesIO(data)) as zf:
            _check_npz(zf, len(data))
        return unpack(data, prefix=prefix)
    except MemoryError:
        raise
    except Exception as exc:  # noqa: BLE001 - zipfile, zlib and numpy raise several kinds
        raise StoredFileError(path, key, f"not a readable reduction file (.npz of plain "
                              f"arrays): {_one_line(exc)}") from None


# --------------------------------------------------------------------------------------------
# The manifest


def read_manifest(directory: str | Path) -> dict[str, Any]:
    """The manifest of a results directory, parsed and validated against the schema.

    Parameters
    ----------
    directory : path-like
        ``reports/<study>`` (the directory holding ``manifest.json``).

    Returns
    -------
    dict
        The manifest, as written.

    Raises
    ------
    sfuq.errors.InputFileError
        If it is missing, outside the directory (a symbolic link), too large, not JSON, or
        does not match the schema (naming the key).
    """
    directory = Path(directory)
    path = manifest_path(directory)
    if not path.exists() and not path.is_symlink():
        raise InputFileError(path, None, "no manifest: not a results directory of sfuq run")
    inside(directory, MANIFEST_NAME)
    data = read_bytes(path, limit=MAX_MANIFEST_BYTES)
    try:
        manifest = json.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputFileError(path, None, f"manifest is not UTF-8 text ({exc.reason} at byte "
                             f"{exc.start})") from None
    except json.JSONDecodeError as exc:
        raise InputFileError(path, None, f"manifest is not valid JSON: {exc}") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of 5000 digits, deep nesting
        raise InputFileError(path, None, f"manifest is not valid JSON: {_one_line(exc)}"
                             ) from None
    import hashlib

    digest = hashlib.sha256(data).digest()
    if digest not in _VALIDATED:  # a report reads the manifest once per analysis
        validate_manifest(manifest, path)
        if len(_VALIDATED) >= 64:
            _VALIDATED.clear()
        _VALIDATED.add(digest)
    return manifest


_VALIDATED: set[bytes] = set()
"""SHA-256 of manifests (their bytes) that passed :func:`validate_manifest` in this process."""


def write_manifest(directory: str | Path, manifest: dict[str, Any], *,
                   final: bool = False, fsync: bool = True) -> Path:
    """Write the manifest (see :func:`write_file`; ``fsync=False``: not flushed to disk yet).
    Saves after each chunk are compact (json's C encoder, about 10x faster than the indented
    one, whose cost grows with the number of chunks); the last save of a run, complete or not,
    is indented for people to read."""
    text = (json.dumps(manifest, indent=1) if final
            else json.dumps(manifest, separators=(",", ":")))
    return write_file(manifest_path(directory), text + "\n", fsync=fsync)


class _Schema:
    """Checks of one manifest; each failure names the key."""

    def __init__(self, path: Path):
        self.path = path

    def fail(self, key: str | None, problem: str):
        raise InputFileError(self.path, key, problem)

    def dict(self, v, key) -> dict:
        if not isinstance(v, dict):
            self.fail(key, f"expected a table, got {_kind(v)}")
        return v

    def list(self, v, key, limit: int) -> list:
        if not isinstance(v, list):
            self.fail(key, f"expected a list, got {_kind(v)}")
        if len(v) > limit:
            self.fail(key, f"{len(v)} entries, at most {limit} allowed")
        return v

    def str(self, v, key) -> str:
        if not isinstance(v, str):
            self.fail(key, f"expected a string, got {_kind(v)}")
        return v

    def name(self, v, key) -> str:
        if not safe_name(v):
            self.fail(key, f"{_short(v)} is not a plain name ({NAME_RULE})")
        return v

    def int(self, v, key, low: int = 0, high: int = MAX_ROWS) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"expected an integer, got {_kind(v)}")
        if not low <= v <= high:
            self.fail(key, f"{v} is outside [{low}, {high}]")
        return v

    def number(self, v, key) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            self.fail(key, f"expected a finite number, got {_short(v)}")
        return v

    def numbers(self, v, key, limit: int = MAX_GRID) -> list:
        for i, x in enumerate(self.list(v, key, limit)):
            self.number(x, f"{key}[{i}]")
        return v

    def names(self, v, key) -> list:
        seen = set()
        for i, x in enumerate(self.list(v, key, MAX_FILES_PER_CHUNK)):
            self.name(x, f"{key}[{i}]")
            if x in seen:
                self.fail(f"{key}[{i}]", f"{x!r} listed twice")
            seen.add(x)
        return v

    def file(self, v, key) -> None:
        rec = self.dict(v, key)
        for k in ("file", "bytes", "sha256"):
            if k not in rec:
                self.fail(f"{key}.{k}", "missing")
        self.name(rec["file"], f"{key}.file")
        self.int(rec["bytes"], f"{key}.bytes", 0, MAX_FILE_BYTES)
        if not (isinstance(rec["sha256"], str) and _SHA256_RE.fullmatch(rec["sha256"])):
            self.fail(f"{key}.sha256", f"expected 64 hexadecimal digits, got "
                      f"{_short(rec['sha256'])}")
        if "rows" in rec:
            self.int(rec["rows"], f"{key}.rows")


def _kind(v) -> str:
    return {dict: "a table", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null", int: "an integer", float: "a number"}.get(type(v), "?"
                                                                          ) + f" ({_short(v)})"


def _short(v) -> str:
    text = json.dumps(v) if isinstance(v, str | int | float | bool | type(None)) else (
        type(v).__name__)
    return text if len(text) <= 40 else text[:37] + "..."


def _depth_and_ints(s: _Schema, manifest) -> None:
    """No nesting deeper than :data:`MAX_DEPTH`, no integer beyond int64 (anywhere)."""
    stack = [(manifest, "", 0)]
    while stack:
        v, key, depth = stack.pop()
        if depth > MAX_DEPTH:
            s.fail(key or None, f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(v, dict):
            stack += [(x, f"{key}.{k}" if key else str(k), depth + 1) for k, x in v.items()]
        elif isinstance(v, list):
            stack += [(x, f"{key}[{i}]", depth + 1) for i, x in enumerate(v)]
        elif isinstance(v, int) and not isinstance(v, bool) and abs(v) > _MAX_INT:
            s.fail(key, f"{v} does not fit in 64 bits")


_RUN_COUNTS = {"rows": (0, MAX_ROWS), "samples": (0, MAX_ROWS), "chunk_samples": (1, MAX_ROWS),
               "points_per_sample": (0, MAX_ROWS), "ceilings_per_sample": (0, MAX_ROWS),
               "replicates": (1, 2**20)}
_RUN_GRIDS = ("planet_mass", "surface_pressure", "pressures", "ceiling_pressures")


def _search(s: _Schema, v, key) -> None:
    rec = s.dict(v, key)
    if "mass_range" in rec:
        r = s.numbers(rec["mass_range"], f"{key}.mass_range", 2)
        if len(r) != 2 or not 0 < r[0] < r[1]:
            s.fail(f"{key}.mass_range", f"expected [low, high] with 0 < low < high, got {r}")
    if "tol" in rec and not s.number(rec["tol"], f"{key}.tol") > 0:
        s.fail(f"{key}.tol", f"must be positive, got {rec['tol']}")


_MAX_SPLITS = sum(len(v) for v in MODEL_CHOICES.values())
"""Most per-choice designs of a run (``design_by_model``): one per value of each model choice."""

_MAX_NAMES = 10**4
"""Most parameter names of a design record."""


def _design(s: _Schema, v, key: str) -> int:
    """A design record (a ``sobol`` or ``shapley`` run's ``design``, or a per-choice one): its
    ``rows`` (returned), and ``n_var``, ``names``, ``columns`` when present."""
    d = s.dict(v, key)
    if "rows" not in d:
        s.fail(f"{key}.rows", "missing")
    rows = s.int(d["rows"], f"{key}.rows", 1, MAX_ROWS)
    if "n_var" in d:
        s.int(d["n_var"], f"{key}.n_var", 0, MAX_ROWS)
    for k in ("names", "columns"):
        if d.get(k) is not None:
            for i, x in enumerate(s.list(d[k], f"{key}.{k}", _MAX_NAMES)):
                s.str(x, f"{key}.{k}[{i}]")
    return rows


def _design_by_model(s: _Schema, rec: dict, key: str) -> None:
    """A run's per-choice designs (:func:`sfuq.runs.shapley.by_model_designs`): their rows
    follow those of the run's ``design`` one design after the other, within the run's rows."""
    k = f"{key}.design_by_model"
    splits = s.list(rec["design_by_model"], k, _MAX_SPLITS)
    if "design" not in rec:
        s.fail(f"{key}.design", "missing (the per-choice designs follow its rows)")
    total = _design(s, rec["design"], f"{key}.design")
    for i, e in enumerate(splits):
        ek = f"{k}[{i}]"
        e = s.dict(e, ek)
        for f in ("choice", "model_code", "model_value", "offset", "design"):
            if f not in e:
                s.fail(f"{ek}.{f}", "missing")
        if not isinstance(e["choice"], str) or e["choice"] not in MODEL_CHOICES:
            s.fail(f"{ek}.choice", f"{_short(e['choice'])} is not a model choice; one of "
                   f"{', '.join(MODEL_CHOICES)} expected")
        s.int(e["model_code"], f"{ek}.model_code", 0, 63)
        s.str(e["model_value"], f"{ek}.model_value")
        offset = s.int(e["offset"], f"{ek}.offset", 0, MAX_ROWS)
        if offset != total:
            s.fail(f"{ek}.offset", f"{offset}, but the designs before it end at row {total} "
                   "(each design's rows follow the previous one's)")
        total += _design(s, e["design"], f"{ek}.design")
    if "rows" in rec and total > rec["rows"]:
        s.fail(k, f"the designs hold {total} rows, more than the run's {rec['rows']} rows")


def _run(s: _Schema, rec, key: str) -> None:
    rec = s.dict(rec, key)
    for k in ("status", "n_chunks", "tables", "chunks"):
        if k not in rec:
            s.fail(f"{key}.{k}", "missing")
    if rec["status"] not in STATUSES:
        s.fail(f"{key}.status", f"unknown status {_short(rec['status'])}; one of "
               f"{', '.join(STATUSES)} expected")
    n = s.int(rec["n_chunks"], f"{key}.n_chunks", 0, MAX_CHUNKS)
    tables = s.names(rec["tables"], f"{key}.tables")
    if "evaluated_tables" in rec:
        s.names(rec["evaluated_tables"], f"{key}.evaluated_tables")
    if "joined_columns" in rec:  # format 4: columns stored in samples.parquet
        for i, x in enumerate(s.list(rec["joined_columns"], f"{key}.joined_columns", 10**4)):
            s.name(x, f"{key}.joined_columns[{i}]")
    for k, (low, high) in _RUN_COUNTS.items():
        if k in rec:
            s.int(rec[k], f"{key}.{k}", low, high)
    if "rows" in rec and "chunk_samples" in rec:
        expected = -(-rec["rows"] // rec["chunk_samples"])
        if n != expected:
            s.fail(f"{key}.n_chunks", f"{n} chunks, but {rec['rows']} rows of "
                   f"{rec['chunk_samples']} per chunk make {expected}")
    for k in _RUN_GRIDS:
        if k in rec:
            v = rec[k]
            if k == "surface_pressure" and isinstance(v, dict | int | float) and not isinstance(
                    v, bool):  # a planets run: one pressure, or a distribution of them
                continue
            s.numbers(v, f"{key}.{k}")
    if "ceiling_search" in rec:
        _search(s, rec["ceiling_search"], f"{key}.ceiling_search")
    if "design_by_model" in rec:
        _design_by_model(s, rec, key)
    elif "design" in rec:
        _design(s, rec["design"], f"{key}.design")
    if "samples_file" in rec:
        s.file(rec["samples_file"], f"{key}.samples_file")
    for k in ("reductions", "table_rows"):
        if k in rec:
            for name, v in s.dict(rec[k], f"{key}.{k}").items():
                s.name(name, f"{key}.{k}")
                s.int(v, f"{key}.{k}.{name}")
    merged = 0
    if MERGED in rec:
        mkey = f"{key}.{MERGED}"
        s.file(rec[MERGED], mkey)
        if "chunks" not in rec[MERGED]:
            s.fail(f"{mkey}.chunks", "missing")
        merged = s.int(rec[MERGED]["chunks"], f"{mkey}.chunks", 1, max(n, 1))
        if n == 0:
            s.fail(f"{mkey}.chunks", "a run of no chunks has nothing to merge")
    chunks = s.dict(rec["chunks"], f"{key}.chunks")
    for c, crec in chunks.items():
        ckey = f"{key}.chunks[{c}]"
        if not (isinstance(c, str) and c.isdigit() and c.isascii() and str(int(c)) == c
                and int(c) < n):
            s.fail(ckey, f"not a chunk of this run (it has chunks 0 to {n - 1})")
        crec = s.dict(crec, ckey)
        if "index" in crec and s.int(crec["index"], f"{ckey}.index", 0, MAX_CHUNKS) != int(c):
            s.fail(f"{ckey}.index", f"{crec['index']}, the record's key is {c}")
        if "samples" in crec:
            b = s.list(crec["samples"], f"{ckey}.samples", 2)
            if len(b) != 2 or not all(not isinstance(x, bool) and isinstance(x, int)
                                      and 0 <= x <= MAX_ROWS for x in b) or b[0] > b[1]:
                s.fail(f"{ckey}.samples", f"expected [start, stop] of sample indices, got "
                       f"{_short(b) if not isinstance(b, list) else b}")
        if "files" not in crec:
            s.fail(f"{ckey}.files", "missing")
        files = s.dict(crec["files"], f"{ckey}.files")
        if len(files) > MAX_FILES_PER_CHUNK:
            s.fail(f"{ckey}.files", f"{len(files)} files, at most {MAX_FILES_PER_CHUNK}")
        for t, frec in files.items():
            s.name(t, f"{ckey}.files")
            s.file(frec, f"{ckey}.{t}")
        if int(c) < merged and REDUCTIONS in files:
            s.fail(f"{ckey}.{REDUCTIONS}", f"chunk {c} is merged into {key}.{MERGED} (chunks 0 "
                   f"to {merged - 1}) but records a reduction file of its own too")
        absent = [t for t in tables if t not in files]
        if absent:
            s.fail(ckey, f"no file recorded for table(s) {', '.join(absent)}")
    if len(chunks) > n:  # (cannot happen once every key is a chunk number below n)
        s.fail(f"{key}.chunks", f"{len(chunks)} chunk records, more than the run's "
               f"n_chunks {n}")


_PLAIN_PATH = re.compile(r"[A-Za-z0-9_+./][A-Za-z0-9_+./-]{0,1023}")
"""A recorded study path that may be quoted in a suggested command as it is."""


def _format(s: _Schema, m: dict) -> None:
    """Refuse a manifest whose ``format`` is not one of :data:`READ_FORMATS` (or that has none),
    with the command that regenerates the results: the recorded study file when its path is
    plain (:data:`_PLAIN_PATH`), a placeholder otherwise."""
    found = m.get("format")
    if type(found) is int and found in READ_FORMATS:
        return
    study = m.get("study")
    path = study.get("path") if isinstance(study, dict) else None
    study_file = (path if isinstance(path, str) and _PLAIN_PATH.fullmatch(path)
                  else "<study file>")
    out = str(s.path.parent)
    out = out if _PLAIN_PATH.fullmatch(out) else shlex.quote(out)
    what = ("no format recorded" if "format" not in m else f"format {_short(found)}")
    s.fail("format", f"results of {what}, this sfuq reads formats "
           f"{', '.join(map(str, READ_FORMATS))} only: regenerate them with "
           f"`sfuq run {study_file} --overwrite --out {out}`")


def validate_manifest(manifest: Any, path: str | Path) -> None:
    """Check a parsed manifest against the schema (see the module docstring).

    Only what sfuq reads is checked: required keys (``kind``, ``status``, ``runs``; per run
    ``status``, ``n_chunks``, ``tables``, ``chunks``), the types and bounds of the names,
    counts, sizes, hashes, grids and search ranges, and, anywhere, nesting depth and integers
    beyond 64 bits. Other keys (a newer sfuq's, the provenance records) pass as they are.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming ``path`` and the first key that fails.
    """
    s = _Schema(Path(path))
    m = s.dict(manifest, None)
    if m.get("kind") != MANIFEST_KIND:
        s.fail("kind", f"not a manifest of sfuq run (kind is not {MANIFEST_KIND!r})")
    _depth_and_ints(s, m)
    _format(s, m)
    if m.get("status") not in STATUSES:
        s.fail("status", f"unknown status {_short(m.get('status'))}; one of "
               f"{', '.join(STATUSES)} expected")
    if "study" in m:
        study = s.dict(m["study"], "study")
        if study.get("name") is not None:
            s.name(study["name"], "study.name")
        if study.get("path") is not None:
            s.str(study["path"], "study.path")
    if m.get("seed") is not None:
        s.int(m["seed"], "seed", 0, _MAX_INT)
    if m.get("staging") is not None and m["staging"] not in STAGING_RULES:  # the analyses' rule
        s.fail("staging", f"{_short(m['staging'])} is not a staging rule; one of "
               f"{', '.join(STAGING_RULES)} expected")
    for k in ("config", "analyses", "priors", "units", "backend"):
        if m.get(k) is not None:
            s.dict(m[k], k)
    cfg = m.get("config") or {}
    if cfg.get("name") is not None:
        s.name(cfg["name"], "config.name")
    if cfg.get("runs") is not None:
        for r in s.dict(cfg["runs"], "config.runs"):
            s.name(r, "config.runs")
    if "ceiling_search" in m:
        _search(s, m["ceiling_search"], "ceiling_search")
    if m.get("warnings") is not None:  # values outside their plausible ranges (sfuq.params)
        for i, w in enumerate(s.list(m["warnings"], "warnings", MAX_WARNINGS)):
            s.str(w, f"warnings[{i}]")
    if m.get("sessions") is not None:
        for i, x in enumerate(s.list(m["sessions"], "sessions", 10**6)):
            s.dict(x, f"sessions[{i}]")
    if "runs" not in m:
        s.fail("runs", "missing: no run records")
    runs = s.dict(m["runs"], "runs")
    if len(runs) > MAX_RUNS:
        s.fail("runs", f"{len(runs)} runs, at most {MAX_RUNS}")
    for name, rec in runs.items():
        s.name(name, f"runs.{name}" if isinstance(name, str) and len(name) < 200 else "runs")
        _run(s, rec, f"runs.{name}")
