"""What every analysis of a study shares: the reduction protocol, storage and the report context.

An analysis reads one table of one run (``ceiling``/``ceilings``, ``map``/``points``, ...) and is
written as

* ``reduce(columns, info) -> dict of arrays``: a summary of one chunk, computed where the chunk
  is evaluated (a loky or Dask worker), so that a study is reported without moving its points;
  ``columns`` holds the chunk's table as numpy arrays (binding constraints as their int8 codes,
  see :data:`sfuq.model.BINDING_NAMES`) and ``info`` the run's record in the manifest;
* ``merge(parts, info) -> state``: the summaries of all chunks, given in chunk order, folded into
  one state; counts and histograms merge exactly and in any order, concatenated values are
  placed by chunk index, so a merge never depends on the order chunks finished in;
* a chunk of zero rows reduces to ``{}`` and every merge ignores it (:func:`chunk_is_empty`,
  :func:`nonempty_parts`);
* ``section(report, state, ctx)``: the tables, figures and summary sentences of the report.

The engine stores each chunk's reductions beside the chunk as ``chunk-NNNNN.reductions.npz``
(plain arrays, no pickles; keys ``<analysis>/<name>``), or, for a run whose analyses all
``combine`` (:attr:`Analysis.combines`: the map), folds them as the run goes into one
``merged-NNNNN.reductions.npz`` holding the first NNNNN chunks (one combined part); each file is
recorded with its size and SHA-256 in the manifest like the Parquet tables, and the manifest's
run record lists the analyses and their versions under ``reductions``. A report reads those
files; where they were stored by another version of an analysis (or the run records none for
it), it computes the reductions from the stored points chunk by chunk, and refuses when the run
kept no points.
"""

from __future__ import annotations

import io
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from ..conventions import RULES
from ..errors import SfuqError

__all__ = ["Analysis", "Option", "COMMON_OPTIONS", "ReportContext", "CompareContext", "pack",
           "unpack", "prefixed", "unprefixed", "binding_codes", "grid_index", "chunk_is_empty",
           "nonempty_parts"]


@dataclass(frozen=True)
class Option:
    """One key of a study's ``[analyses]`` table.

    Attributes
    ----------
    name : str
        The key.
    allowed : str
        The values accepted, in words (shown in errors and in the file-format reference).
    meaning : str
        What it sets, with its unit and default.
    parse : callable, optional
        ``parse(reader, runs) -> value``: the value of the key read with ``reader`` (a
        :class:`sfuq.reader.TableReader` over ``[analyses]``; ``reader.fail(key, problem)``
        refuses it, naming the file and the key), ``runs`` being the study's parsed runs (run
        name to configuration). None: the rule of the same name in
        :data:`sfuq.conventions.RULES`, which also checks the command-line option.
    """

    name: str
    allowed: str
    meaning: str
    parse: Callable[[Any, dict], Any] | None = None

    def read(self, reader, runs: dict) -> Any:
        """The checked value of this key in ``reader``'s table."""
        if self.parse is None:
            return reader.ruled(self.name)
        return self.parse(reader, runs)


def _ruled(name: str, meaning: str) -> Option:
    return Option(name, RULES[name].allowed, meaning)


COMMON_OPTIONS: tuple[Option, ...] = (
    _ruled("n_boot", "bootstrap resamples of the ceiling quantiles (default 1000)"),
    _ruled("num_resamples", "bootstrap resamples of the Sobol' confidence half-widths "
           "(default 100)"),
    _ruled("conf_level", "confidence level of every interval (default 0.95)"),
    _ruled("convergence_target", "Sobol' half-width the convergence check asks for "
           "(default 0.05)"),
    _ruled("ceiling_clip", "value of a censored ceiling in the Sobol', regional and Shapley "
           "analyses [Earth masses] (default: the upper bound of the ceiling search)"),
)
"""The ``[analyses]`` keys several analyses read (declared once; each analysis's own keys are
its :attr:`Analysis.options`), checked by :data:`sfuq.conventions.RULES` as their command-line
options are."""


class Analysis(ABC):
    """Base class of an analysis (see the module docstring).

    Attributes
    ----------
    name : str
        Key of the analysis (prefix of its arrays in the reduction files).
    run : str
        The run it reads.
    tables : tuple of str
        The tables of that run it reduces (``points``, ``ceilings``); ``reduce`` receives a dict
        of table name to that table's columns (a missing table is absent).
    version : int
        Raised whenever ``reduce`` changes what it stores; stored reductions of another version
        are recomputed from the points (or refused when the points were not kept).
    columns : dict of str to tuple of str, or None
        Per table, the columns ``reduce`` needs (None: all), so that a report computing
        reductions from stored points decodes only those.
    after : tuple of str
        Analyses whose summary entries this one's section reads (``ctx.summary``): the report
        writes this section once theirs are written. Sections run two at a time otherwise.
    order : int
        Place of the section in the report (increasing; the built-in ones hold 10 to 95).
    summary_order : int
        Place of its sentences in the report's summary (increasing).
    seed_index : int
        Child of the report's ``SeedSequence`` its bootstrap draws from: one no other analysis
        uses (the built-in ones hold 0 to 9), so that adding an analysis changes no other's
        numbers. ``register`` refuses a taken one.
    cost_rank : int or None
        When the report starts the section (increasing: the sections that keep the workers
        busiest first); None: after the ranked ones, in report order.
    options : tuple of Option
        Its own ``[analyses]`` keys (besides :data:`COMMON_OPTIONS`): the study reader accepts
        exactly these and the common ones.
    rounded : tuple of tuple of str
        Paths (keys, outermost first) of the state's entries that a merge computes in floating
        point from the parts (the spread's moments, by Chan's pairwise update): another
        grouping or order of the chunks changes them in their last bits. Everything else
        (counts, histograms, concatenated values) merges exactly.
    module : str or None
        For a plug-in registered outside :mod:`sfuq.analyses`: an importable module whose import
        registers it, which a worker process of the engine imports before reducing a chunk
        (worker processes import :mod:`sfuq.analyses` only). None for the built-in analyses.
    """

    name: str = ""
    run: str = ""
    tables: tuple[str, ...] = ("points",)
    version: int = 1
    columns: dict[str, tuple[str, ...]] | None = None
    after: tuple[str, ...] = ()
    order: int = 100
    summary_order: int = 100
    seed_index: int = -1
    cost_rank: int | None = None
    options: tuple[Option, ...] = ()
    rounded: tuple[tuple[str, ...], ...] = ()
    module: str | None = None

    def summary_lines(self, summary: dict) -> list[str]:
        """The report's summary sentences of this analysis, from the entries its section wrote
        into ``summary`` (default none)."""
        return []

    def findings(self, summary: dict) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
        """The main findings this analysis contributes to the head of the report's summary
        (default none): ``(sentence, refs, covers)`` with ``refs`` the figures and tables
        (by name) that show it and ``covers`` the summary sentences it replaces there."""
        return []

    compares: bool = False
    """Whether :meth:`compare` is defined: ``sfuq compare`` merges this analysis's state in
    every study and calls it; an analysis that does not compare is listed as such."""

    def compare(self, ctx: CompareContext) -> bool:
        """Write this analysis's comparison of the studies into ``ctx.rep`` (the first study is
        the baseline) and return whether anything was compared; what only some studies have
        goes to ``ctx.left_out``. The default compares nothing."""
        return False

    def plan_info(self, study, run: str) -> dict[str, Any]:
        """JSON-ready entries this analysis adds to the run's record when the run is planned
        (default none), e.g. a fixed histogram grid its reductions need; ``reduce`` finds them
        in ``info``."""
        return {}

    def wanted(self, info: dict[str, Any]) -> bool:
        """Whether this analysis applies to a run with this record (default: always)."""
        return True

    @abstractmethod
    def reduce(self, columns: dict[str, dict[str, np.ndarray]],
               info: dict[str, Any]) -> dict[str, Any]:
        """See the module docstring."""

    @abstractmethod
    def merge(self, parts: Iterable[dict[str, Any]], info: dict[str, Any]) -> Any:
        """See the module docstring."""

    @abstractmethod
    def section(self, rep, state: Any, ctx: ReportContext) -> None:
        """See the module docstring."""

    combines: bool = False
    """Whether :meth:`combine` is defined. The engine keeps the reductions of a run whose
    analyses all combine merged in one file as the run goes (their size then grows with the
    run's cells, not with its chunks); the others are stored one file per chunk."""

    def combine(self, parts: Iterable[dict[str, Any]], info: dict[str, Any]) -> dict[str, Any]:
        """One part standing for ``parts``, the reductions of consecutive chunks given in chunk
        order (the first may itself be a combined part): ``merge`` of the combined part
        followed by the later parts must give exactly, bit for bit, the state ``merge`` gives
        of all the parts. Only an analysis that sets :attr:`combines` defines it (one whose
        state has no :attr:`rounded` entries)."""
        raise NotImplementedError(f"analysis {self.name!r} does not combine its reductions")


# --------------------------------------------------------------------------------------------
# Storage of reductions


NARROWED = "__int64__"
"""Key of the list of int64 arrays that :func:`pack` stored in a narrower integer type."""

_NARROW_MIN = 256  # smaller arrays are stored as they are


def pack(arrays: dict[str, Any], compress: bool = True) -> bytes:
    """``.npz`` bytes of a flat dict of arrays, integers compressed (zlib level 1), no pickles.

    Large int64 arrays (histogram bins, counts, group indices) are stored in the narrowest
    signed integer type that holds their values and :func:`unpack` restores them: with the
    compression, a map chunk's per-cell histograms take 25 times less disk (77 KB instead of
    1.9 MB for a 65 536-row chunk of a 10 000-cell map) at about 7 ms per chunk. Keys are
    written in sorted order with a fixed time stamp, so equal reductions give equal bytes.
    ``compress=False`` stores every entry as it is (reductions on their way to a merge, which
    are read back once and removed).
    """
    import zipfile

    buf = io.BytesIO()
    narrowed = []
    with zipfile.ZipFile(buf, "w") as zf:  # each entry sets its own compression
        items = {k: np.asarray(arrays[k]) for k in arrays}
        for k in sorted(items):
            a = items[k]
            if a.dtype == np.int64 and a.size >= _NARROW_MIN:
                lo, hi = int(a.min()), int(a.max())
                for dt in (np.int8, np.int16, np.int32):
                    if np.iinfo(dt).min <= lo and hi <= np.iinfo(dt).max:
                        a = a.astype(dt)
                        narrowed.append(k)
                        break
            items[k] = a
        if narrowed:
            items[NARROWED] = np.array(narrowed)
        for k in sorted(items):
            info = zipfile.ZipInfo(k + ".npy", date_time=(1980, 1, 1, 0, 0, 0))
            # integers and flags compress well (sorted bins, small counts); floating-point
            # values hardly do, and are stored as they are (no time spent packing them)
            if compress and items[k].dtype.kind in "biuU" and items[k].nbytes >= 1024:
                info.compress_type = zipfile.ZIP_DEFLATED
                # the level's attribute is public from Python 3.13
                setattr(info, "compress_level" if hasattr(info, "compress_level")
                        else "_compresslevel", 1)
            else:
                info.compress_type = zipfile.ZIP_STORED
            with zf.open(info, "w", force_zip64=True) as fh:
                np.lib.format.write_array(fh, items[k], allow_pickle=False)
    return buf.getvalue()


def unpack(data: bytes, prefix: str | None = None) -> dict[str, np.ndarray]:
    """Inverse of :func:`pack`; with ``prefix``, only the arrays whose keys start with it."""
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        keys = [k for k in z.files if k != NARROWED and (prefix is None or k.startswith(prefix))]
        out = {k: z[k] for k in keys}
        narrowed = z[NARROWED].tolist() if NARROWED in z.files else []
    for k in narrowed:
        if k in out:
            out[k] = out[k].astype(np.int64)
    return out


def prefixed(name: str, arrays: dict[str, Any]) -> dict[str, Any]:
    """``{name/key: value}``."""
    return {f"{name}/{k}": v for k, v in arrays.items()}


def unprefixed(name: str, arrays: dict[str, Any]) -> dict[str, Any]:
    """The arrays of one analysis from a reduction file, keys without the prefix."""
    p = f"{name}/"
    return {k[len(p):]: v for k, v in arrays.items() if k.startswith(p)}


def binding_codes(values) -> np.ndarray:
    """Binding constraints as int8 codes of :data:`sfuq.model.BINDING_NAMES` (from codes,
    strings or a pandas Categorical)."""
    from ..model import BINDING_NAMES

    if isinstance(values, pd.Series):
        values = values.to_numpy()
    dtype = getattr(values, "dtype", None)
    if isinstance(values, pd.Categorical) or dtype is np.dtype(object) or (
            hasattr(values, "categories")):
        names = np.asarray(pd.Series(values).astype(str))
        lookup = {n: i for i, n in enumerate(BINDING_NAMES)}
        unknown = sorted(set(names) - set(lookup))
        if unknown:
            raise SfuqError(f"binding constraint(s) {unknown} not among {list(BINDING_NAMES)}")
        return np.array([lookup[n] for n in names], dtype=np.int8)
    return np.asarray(values, dtype=np.int8)


def grid_index(values: np.ndarray, grid: Sequence[float], what: str) -> np.ndarray:
    """Index of each value in ``grid`` (exact match), e.g. of a row's planet mass in the map's
    mass grid.

    Raises
    ------
    SfuqError
        If a value is not on the grid.
    """
    g = np.asarray(grid, dtype=float)
    order = np.argsort(g, kind="stable")
    s = g[order]
    v = np.asarray(values, dtype=float)
    pos = np.clip(np.searchsorted(s, v), 0, max(s.size - 1, 0))
    if s.size == 0 or not np.array_equal(s[pos], v):
        bad = v[s[pos] != v] if s.size else v
        raise SfuqError(f"{what}: value(s) {bad[:3].tolist()} not on the grid {g[:6].tolist()}")
    return order[pos]


# --------------------------------------------------------------------------------------------
# The report's context


@dataclass
class FigureJob:
    """A figure to draw: ``fn(*args, **kwargs) -> matplotlib Figure``, saved as
    ``figures/<name>.png``."""

    name: str
    fn: Callable[..., Any]
    args: tuple
    kwargs: dict


@dataclass
class ReportContext:
    """What a section needs besides its merged state.

    Attributes
    ----------
    manifest : dict
        The study's manifest (``{}`` if none).
    info : dict
        The run record of the section's run in the manifest.
    opts : dict
        Analysis options (``n_boot``, ``num_resamples``, ``conf_level``,
        ``convergence_target``).
    analyses : dict
        The study's ``[analyses]`` table.
    rng : numpy.random.Generator
        This section's own generator (a fixed child of the report's seed).
    summary : dict
        Shared results the summary sentences are built from.
    notes : list of str
        Notes shown under the summary.
    failures : list of str
        Sections that were asked for and could not be computed (the report then exits non-zero).
    parallel : callable
        ``parallel(fn, tasks) -> list``: ``fn`` applied to every task on the report's workers, in
        task order.
    from_reductions_only : bool
        The run kept no points (the section is built from its reductions alone).
    extras : dict
        What the report knows beyond the manifest: ``runs_present``, the runs whose
        analyses the report writes (a frozenset of run names).
    sections : callable, optional
        ``sections(name) -> dict``: the summary entries written by the section of another
        analysis (one of this analysis's ``after``), once that section is done; ``{}`` if the
        study has no such section. See :meth:`of`.
    """

    manifest: dict
    info: dict
    opts: dict
    analyses: dict
    rng: np.random.Generator
    summary: dict
    notes: list
    failures: list
    parallel: Callable[[Callable, list], list]
    from_reductions_only: bool = False
    extras: dict = field(default_factory=dict)
    sections: Callable[[str], dict] | None = None

    def of(self, name: str) -> dict:
        """The summary entries of the section of analysis ``name`` (waiting for it while it is
        being written; it must be among this analysis's ``after``); ``{}`` if there is none."""
        if self.sections is None:  # one section after the other, into one summary
            return self.summary
        return self.sections(name)


@dataclass
class CompareContext:
    """What an analysis's :meth:`Analysis.compare` hook receives.

    Attributes
    ----------
    rep : sfuq.report.Report
        The comparison's body: the hook writes its heading, tables and figures.
    studies : list
        The studies, the baseline first. Each has ``label``, ``dir``, ``manifest``,
        ``states`` (analysis name -> merged state, for the analyses that compare and whose run
        the study holds complete), ``errors`` (analysis name -> why its state could not be
        read), ``info(run)`` (the run's record, :func:`sfuq.report.run_info`) and
        ``report_rng(analysis)`` (the generator the study's own report gives that analysis).
    opts : dict
        ``n_boot``, ``num_resamples``, ``conf_level``.
    rng : numpy.random.Generator
        This analysis's generator (child ``seed_index`` of the comparison's seed).
    parallel : callable
        ``parallel(fn, tasks) -> list``, as in :class:`ReportContext`.
    left_out : list of str
        Lines for "Left out": what not every study has.
    summary : list of str
        The comparison's summary sentences (the hook appends its own).
    unsplit : dict
        The tables per model choice only one study has: (that study, the others, its choices)
        -> what each table holds, said once per pair in "What differs" (see
        :func:`sfuq.analyses.common.compare_by_model`).
    """

    rep: Any
    studies: list
    opts: dict
    rng: np.random.Generator
    parallel: Callable[[Callable, list], list]
    left_out: list
    summary: list
    unsplit: dict = field(default_factory=dict)

    def holding(self, name: str) -> list:
        """The studies whose merged state of analysis ``name`` was read."""
        return [s for s in self.studies if name in s.states]

    def comparable(self, name: str, run: str, what: str, noun: str) -> list | None:
        """The studies holding analysis ``name``'s state when at least two do; else None,
        having said so under the section's heading ("Fewer than two studies hold a `run` run:
        the ``noun`` are not compared.") and listed ``what`` as left out when one study holds
        it."""
        have = self.holding(name)
        if len(have) >= 2:
            return have
        self.rep.para(f"Fewer than two studies hold a `{run}` run: the {noun} are not compared.")
        if have:
            self.left_out.append(f"{what} (a `{run}` run in only "
                                 + ", ".join(s.label for s in have) + ")")
        return None


def chunk_is_empty(columns: dict[str, dict[str, np.ndarray]]) -> bool:
    """Whether a chunk's tables (as ``reduce`` receives them) hold no row. An empty chunk
    reduces to ``{}`` (it contributes nothing) and :func:`nonempty_parts` drops it in a merge,
    so that it changes no merged state."""
    lengths = [len(next(iter(cols.values()))) for cols in columns.values() if cols]
    return bool(lengths) and not any(lengths)


def nonempty_parts(parts: Iterable[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    """The reductions of ``parts`` but those of empty chunks (``{}``), in order."""
    return (p for p in parts if p)


def concat_in_order(parts: Iterator[dict[str, Any]], key: str) -> np.ndarray:
    """Concatenate one array of every part (parts come in chunk order)."""
    arrays = [np.asarray(p[key]) for p in parts]
    return np.concatenate(arrays) if arrays else np.zeros(0)
