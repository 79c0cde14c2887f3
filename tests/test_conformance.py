"""Conformance suite of the plug-ins: every registered analysis and every run kind checked the
same way (the idea of scikit-learn's ``check_estimator``), on one small study computed once.

Per analysis: the merge of the stored per-chunk reductions is order-free (apart from the values
it concatenates, which the protocol places by the position of their part) and associative (two
halves of the run reduced as two chunks merge to the same state), it equals the reduction of the
whole stored table as one chunk, an empty chunk reduces and changes nothing when merged in, the
reductions are identical for 1 and 2 workers and after an interrupted run was resumed, an
unknown option is refused by name while every option the analysis reads is accepted, and its
section writes tables or figures. Per run kind: the declared tables are stored for every chunk,
the chunk count is the manifest's, and the stored bytes do not depend on the number of workers
or on an interruption.

States are compared by :func:`differences`, exact and NaN-aware. A check is run ``exact`` and
``rounding`` (floating-point values within a relative 1e-12, everything else exact): merging
moments in another grouping (Chan's pairwise update) changes their last bits, which the
reduction protocol does not promise to avoid. Checks that fail today are listed in
:data:`KNOWN_FAILURES` and marked ``xfail(strict=True)``, so that a fix turns them into failures
to be removed from that table.
"""

from __future__ import annotations

import ast
import copy
import dataclasses
import inspect
import math
import random
import shutil
import textwrap
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pytest

# --- the registries and the reduction protocol: the only lines that name them -----------------
from sfuq import runner
from sfuq.analyses import ANALYSES  # every registered analysis
from sfuq.analyses.base import ReportContext, unprefixed
from sfuq.compare import compare_studies
from sfuq.conventions import ANALYSIS_DEFAULTS
from sfuq.errors import InputFileError
from sfuq.report import Report, execution_order, run_info  # run_info: what reduce receives
from sfuq.results import iter_chunk_tables, iter_reductions, load_manifest, load_run
from sfuq.runner import run_study
from sfuq.runs import run_kind
from sfuq.study import RUN_NAMES, analysis_options, load_study  # every run kind; [analyses] keys

RUN_KINDS = RUN_NAMES
"""Every registered run kind (names)."""


def evaluate_chunk_attr():
    """(module, name) of the function the engine calls on every chunk in this process."""
    return runner, "evaluate_chunk"


# -----------------------------------------------------------------------------------------------

ROOT = Path(__file__).resolve().parents[1]
ROUNDING = 1e-12
"""Relative tolerance of the ``rounding`` variant of a check."""

KNOWN_FAILURES: dict[tuple[str, str], tuple[str, type | tuple[type, ...]]] = {}
"""(check, analysis or run kind) -> (why it fails today, the exception it fails with)."""


def _marks(check: str, name: str) -> list:
    known = KNOWN_FAILURES.get((check, name))
    if known is None:
        return []
    return [pytest.mark.xfail(strict=True, reason=known[0], raises=known[1])]


def analysis_params(check: str) -> list:
    """Every registered analysis as a parameter, strictly xfail where :data:`KNOWN_FAILURES`
    lists it for ``check``."""
    return [pytest.param(a, id=a.name, marks=_marks(check, a.name)) for a in ANALYSES]


def tolerance_params(check: str) -> list:
    """(analysis, rtol) parameters of a check run exact and to rounding. The exact variant
    compares what the protocol promises exactly: every entry of the state but those the
    analysis declares merged to rounding (:attr:`sfuq.analyses.base.Analysis.rounded`, e.g.
    the spread's moments); the rounding variant compares them too, to :data:`ROUNDING`."""
    return [pytest.param(a, rtol, id=f"{a.name}-{label}", marks=_marks(f"{check}_{label}", a.name))
            for a in ANALYSES for label, rtol in (("exact", 0.0), ("rounding", ROUNDING))]


# --- deep equality -----------------------------------------------------------------------------

Path_ = tuple  # of ("item", key) / ("attr", name) steps


def _show(path: Path_) -> str:
    return "state" + "".join(f"[{k!r}]" if kind == "item" else f".{k}" for kind, k in path)


def differences(a: Any, b: Any, rtol: float = 0.0, path: Path_ = ()) -> list[tuple[Path_, str]]:
    """Where ``a`` and ``b`` differ, as (path, what) pairs; empty when they are equal.

    Walks dicts, lists, tuples, numpy arrays and scalars, pandas objects (frames, series,
    indexes, extension arrays, and their ``attrs``), dataclasses and plain objects (their
    ``vars``, e.g. the sketches of :mod:`sfuq.stats.sketch`). Exact: types, keys, dtypes and shapes
    must match, NaN equals NaN; with ``rtol`` > 0 floating-point values may differ by that
    relative amount (everything else stays exact).
    """
    numbers = (int, float, np.number)
    if type(a) is not type(b) and not (isinstance(a, numbers) and isinstance(b, numbers)):
        return [(path, f"type {type(a).__name__} != {type(b).__name__}")]
    if isinstance(a, dict):
        if set(a) != set(b):
            return [(path, f"keys {sorted(map(str, set(a) ^ set(b)))} in one only")]
        return [d for k in a for d in differences(a[k], b[k], rtol, (*path, ("item", k)))]
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return [(path, f"length {len(a)} != {len(b)}")]
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True))
                for d in differences(x, y, rtol, (*path, ("item", i)))]
    if isinstance(a, (np.ndarray, np.generic)):
        x, y = np.asarray(a), np.asarray(b)
        if x.dtype != y.dtype or x.shape != y.shape:
            return [(path, f"{x.dtype}{x.shape} != {y.dtype}{y.shape}")]
        if x.dtype.kind == "O":
            return [d for i, (u, v) in enumerate(zip(x.ravel(), y.ravel(), strict=True))
                    for d in differences(u, v, rtol, (*path, ("item", i)))]
        if x.dtype.kind in "fc":
            same = (x == y) | (np.isnan(x) & np.isnan(y))
            if rtol:
                with np.errstate(invalid="ignore"):
                    same |= np.isclose(x, y, rtol=rtol, atol=0.0)
            bad = int(np.size(same) - np.count_nonzero(same))
            return [(path, f"{bad} of {x.size} values differ")] if bad else []
        return [] if np.array_equal(x, y) else [(path, "values differ")]
    if isinstance(a, pd.api.extensions.ExtensionArray):
        return differences(pd.Series(a), pd.Series(b), rtol, path)
    if isinstance(a, (pd.DataFrame, pd.Series, pd.Index)):
        check = {pd.DataFrame: pd.testing.assert_frame_equal,
                 pd.Series: pd.testing.assert_series_equal}.get(type(a),
                                                                pd.testing.assert_index_equal)
        try:
            check(a, b, **({"check_exact": False, "rtol": rtol, "atol": 0.0} if rtol
                           else {"check_exact": True}))
        except AssertionError as exc:
            return [(path, " ".join(str(exc).split())[:200])]
        return differences(getattr(a, "attrs", {}), getattr(b, "attrs", {}), rtol,
                           (*path, ("attr", "attrs")))
    if isinstance(a, float):
        if a == b or (math.isnan(a) and math.isnan(b)) or (
                rtol and math.isclose(a, b, rel_tol=rtol)):
            return []
        return [(path, f"{a!r} != {b!r}")]
    if dataclasses.is_dataclass(a):
        return [d for f in dataclasses.fields(a)
                for d in differences(getattr(a, f.name), getattr(b, f.name), rtol,
                                     (*path, ("attr", f.name)))]
    if hasattr(a, "__dict__") and not callable(a):
        return [d for k in vars(a) | vars(b)
                for d in differences(vars(a).get(k), vars(b).get(k), rtol,
                                     (*path, ("attr", k)))]
    return [] if a == b else [(path, f"{a!r} != {b!r}")]


def at(state: Any, path: Path_) -> Any:
    """The part of ``state`` at ``path`` (see :func:`differences`)."""
    for kind, k in path:
        state = state[k] if kind == "item" else getattr(state, k)
    return state


def assert_same(a: Any, b: Any, rtol: float = 0.0, what: str = "") -> None:
    diffs = differences(a, b, rtol)
    assert not diffs, f"{what}: " + "; ".join(f"{_show(p)}: {w}" for p, w in diffs[:8])


def merge_differences(analysis, a: Any, b: Any, rtol: float) -> list[tuple[Path_, str]]:
    """:func:`differences` of two merged states; exact (``rtol`` 0), those in the entries the
    analysis declares merged to rounding (``analysis.rounded``) are not counted."""
    diffs = differences(a, b, rtol)
    if rtol > 0:
        return diffs
    rounded = [tuple(("item", k) for k in path) for path in analysis.rounded]
    return [(p, w) for p, w in diffs if not any(tuple(p[:len(r)]) == r for r in rounded)]


def assert_merged_same(analysis, a: Any, b: Any, rtol: float, what: str) -> None:
    diffs = merge_differences(analysis, a, b, rtol)
    assert not diffs, f"{what}: " + "; ".join(f"{_show(p)}: {w}" for p, w in diffs[:8])


def test_differences_finds_what_differs_and_nothing_else():
    """The comparison itself: NaN-aware, exact, through every container a state uses."""
    from sfuq.stats.sketch import LogHistogram

    h = LogHistogram.from_values([1.0, 2.0, np.inf], [0, 1, 1], 2, 1e-3)
    state = {"n": np.array([1, 2]), "x": [np.array([np.nan, 1.0]), (3, "a")],
             "t": pd.DataFrame({"q": [np.nan, 0.5]}), "h": h, "c": pd.Categorical(["a", "b"]),
             "f": float("nan")}
    twin = {"n": np.array([1, 2]), "x": [np.array([np.nan, 1.0]), (3, "a")],
            "t": pd.DataFrame({"q": [np.nan, 0.5]}),
            "h": LogHistogram.from_values([1.0, 2.0, np.inf], [0, 1, 1], 2, 1e-3),
            "c": pd.Categorical(["a", "b"]), "f": float("nan")}
    assert differences(state, twin) == []
    twin["x"][0] = np.array([np.nan, 1.0 + 1e-15])
    twin["t"].attrs["k"] = 1
    twin["h"] = LogHistogram.from_values([1.0, 2.5, np.inf], [0, 1, 1], 2, 1e-3)
    twin["n"] = np.array([1, 2], dtype=np.int32)
    found = {_show(p) for p, _ in differences(state, twin)}
    assert found == {"state['x'][0]", "state['t'].attrs", "state['h'].bucket", "state['n']"}
    assert {_show(p) for p, _ in differences(state, twin, rtol=1e-12)} == {
        "state['t'].attrs", "state['h'].bucket", "state['n']"}


# --- the study, computed once -------------------------------------------------------------------

CATALOG = """\
pl_name,hostname,pl_bmasse,pl_bmasseerr1,pl_bmasseerr2,pl_bmasselim,pl_bmassprov,\
pl_rade,pl_radeerr1,pl_radeerr2,pl_radelim,pl_refname,sy_dist
Inner b,Star A,1.20,0.10,-0.10,0,Mass,1.050,0.030,-0.020,0,Test 2020,10.1
RV c,Star B,3.00,0.40,-0.30,0,Msini,,,,,Test 2021,3.2
Big d,Star C,9.70,1.41,-1.44,0,Mass,1.868,0.066,-0.034,0,Test 2016,290
Earth,Sun,1.0,,,0,Mass,1.0,,,0,controls,0
"""

EXTRA = """\
[planets]
catalog = "cat.csv"
samples = 400
sampler = "mc"
sobol = {samples = 8}

[model_form]
samples = 32
pressures = [1.0, 10.0]
forms = [{staging = "reliability"}, {staging = "idealized"}]
planet_mass = [1.0, 4.0, 10.0]
surface_pressure = [1.0]

[analyses]
n_boot = 40
num_resamples = 20
"""

CHUNK_SIZE = 512
"""Model evaluations per chunk: every run of the study gets at least three chunks (4 to 20)."""

INTERRUPT_AFTER = 20
"""Chunks evaluated before the interrupted run stops: the first two runs and part of the
third (``ceiling`` 8, ``sobol`` 8, ``map`` 11 chunks)."""


def write_study(base: Path, analyses: str | None = None) -> Path:
    """studies/smoke.toml (every run kind but planets) with a small planets run, chunks of
    :data:`CHUNK_SIZE` evaluations and quick bootstraps; ``analyses``: the body of another
    ``[analyses]`` table."""
    text = (ROOT / "studies" / "smoke.toml").read_text()
    text = text.replace('priors = "../priors/default.toml"',
                        f'priors = "{ROOT / "priors" / "default.toml"}"')
    head, execution = text.split("[execution]")
    execution = execution.replace("chunk_size = 1024", f"chunk_size = {CHUNK_SIZE}")
    extra = EXTRA if analyses is None else EXTRA.split("[analyses]")[0] + "[analyses]\n" + (
        textwrap.dedent(analyses))
    base.mkdir(parents=True, exist_ok=True)
    (base / "cat.csv").write_text(CATALOG)
    path = base / "study.toml"
    path.write_text(head + extra + "\n[execution]" + execution)
    return path


@dataclasses.dataclass(repr=False)
class Runs:
    """The conformance study run once with 1 worker, and (when first asked for) with 2 workers
    and interrupted then resumed; with the stored reductions, tables and merged states of each
    analysis, read once."""

    path: Path
    one: Path  # 1 worker
    base: Path
    _two: Path | None = None
    _resumed: Path | None = None
    _cache: dict = dataclasses.field(default_factory=dict)

    def __repr__(self) -> str:  # short: pytest shows it in the report of a failure
        return f"Runs({self.base})"

    def _cached(self, key, make):
        """A copy of what ``make()`` gave the first time (a copy, so that a test that changes
        what it is given cannot change what the others see)."""
        if key not in self._cache:
            self._cache[key] = make()
        return copy.deepcopy(self._cache[key])

    def info(self, analysis) -> dict:
        """The run record the analysis's merge and reduce receive."""
        return self._cached(("info", analysis.name), lambda: present(self, analysis))

    def parts(self, analysis) -> list[dict[str, np.ndarray]]:
        """The per-chunk reductions of the 1-worker run: those stored, or, for a run that keeps
        its reductions merged (an analysis that combines), each chunk's stored tables
        reduced."""
        def make():
            if "merged_reductions" in load_manifest(self.one)["runs"][analysis.run]:
                info = self.info(analysis)
                return [analysis.reduce(c, info) for c in self.tables(analysis)]
            return stored_parts(self.one, analysis)

        return self._cached(("parts", analysis.name), make)

    def state(self, analysis) -> Any:
        """Those merged in chunk order (the reference state)."""
        return self._cached(("state", analysis.name), lambda: merged(
            analysis, self.parts(analysis), self.info(analysis)))

    def regrouped(self, analysis, cuts: tuple[int, ...]) -> Any:
        """The stored tables cut before the chunks ``cuts`` (() for the whole table), each
        piece reduced as one chunk, the reductions merged."""
        def make():
            chunks, info = self.tables(analysis), self.info(analysis)
            bounds = [0, *cuts, len(chunks)]
            pieces = [as_one_chunk(chunks[a:b]) for a, b in zip(bounds, bounds[1:], strict=False)]
            return merged(analysis, [analysis.reduce(p, info) for p in pieces], info)

        return self._cached(("regrouped", analysis.name, cuts), make)

    def tables(self, analysis) -> list[dict]:
        """The stored tables of every chunk of the analysis's run."""
        return self._cached(("tables", analysis.name), lambda: chunk_tables(self.one, analysis))

    @property
    def two(self) -> Path:
        """The study run again with 2 workers."""
        if self._two is None:
            self._two = self.base / "two"
            run_study(load_study(self.path), self._two, n_jobs=2, quiet=True)
        return self._two

    @property
    def resumed(self) -> Path:
        """The study interrupted after :data:`INTERRUPT_AFTER` chunks (Ctrl-C in the engine,
        as tests/test_faults.py simulates it), then resumed."""
        if self._resumed is None:
            out = self._resumed = self.base / "resumed"
            module, name = evaluate_chunk_attr()
            real = getattr(module, name)
            calls = {"n": 0}

            def interrupted(task):
                calls["n"] += 1
                if calls["n"] > INTERRUPT_AFTER:
                    raise KeyboardInterrupt
                return real(task)

            mp = pytest.MonkeyPatch()
            mp.setattr(module, name, interrupted)
            try:
                with pytest.raises(KeyboardInterrupt):
                    run_study(load_study(self.path), out, n_jobs=1, quiet=True)
            finally:
                mp.undo()
            m = load_manifest(out)
            assert m["status"] == "interrupted"
            done = sum(len(r["chunks"]) for r in m["runs"].values())
            assert done == INTERRUPT_AFTER
            m = run_study(load_study(self.path), out, n_jobs=1, resume=True, quiet=True)
            assert m["status"] == "complete" and m["sessions"][-1]["reused"] == INTERRUPT_AFTER
        return self._resumed


@pytest.fixture(scope="session")
def runs(tmp_path_factory) -> Runs:
    base = tmp_path_factory.mktemp("conformance")
    path = write_study(base / "study")
    one = base / "one"
    run_study(load_study(path), one, n_jobs=1, quiet=True)
    return Runs(path, one, base)


def stored_parts(out: Path, analysis) -> list[dict[str, np.ndarray]]:
    """The stored per-chunk reductions of one analysis, in chunk order."""
    return [unprefixed(analysis.name, x)
            for x in iter_reductions(out, analysis.run, analysis=analysis.name)]


def merged(analysis, parts: Iterable[dict], info: dict) -> Any:
    return analysis.merge(iter(list(parts)), info)


def chunk_tables(out: Path, analysis) -> list[dict]:
    """The stored tables of every chunk of the analysis's run, as ``reduce`` takes them."""
    return list(iter_chunk_tables(out, analysis.run, list(analysis.tables), analysis.columns))


def as_one_chunk(chunks: list[dict]) -> dict:
    """Several chunks' tables as one chunk (columns concatenated in chunk order, pandas
    arrays such as the categorical binding columns kept as pandas arrays)."""
    out: dict[str, dict[str, Any]] = {}
    for table, cols in chunks[0].items():
        out[table] = {}
        for c, first in cols.items():
            arrays = [ch[table][c] for ch in chunks]
            out[table][c] = (np.concatenate(arrays) if isinstance(first, np.ndarray) else
                             pd.concat([pd.Series(a) for a in arrays], ignore_index=True).array)
    return out


def present(runs: Runs, analysis) -> dict:
    """The analysis's run record (skipping an analysis whose run the study lacks)."""
    m = load_manifest(runs.one)
    if analysis.run not in m["runs"] or analysis.name not in (
            m["runs"][analysis.run].get("reductions") or {}):
        pytest.fail(f"the conformance study has no {analysis.run!r} run reduced by "
                    f"{analysis.name!r}: extend write_study")
    return run_info(m, analysis.run)


# --- analyses: merging ---------------------------------------------------------------------


@pytest.mark.parametrize(("analysis", "rtol"), tolerance_params("order_free"))
def test_merge_is_order_free(runs, analysis, rtol):
    """Parts merged in a shuffled order and in reverse give the state of the chunk order,
    except for values the merge concatenates: those follow the order of their parts, each
    part's values where the merge of that part alone puts them (the protocol gives the parts
    in chunk order, :func:`sfuq.results.iter_reductions`)."""
    info, parts, ref = runs.info(analysis), runs.parts(analysis), runs.state(analysis)
    assert len(parts) >= 3, "too few chunks to test the order of a merge"
    alone: list = []  # each part merged alone (computed when needed)
    shuffled = list(range(len(parts)))
    random.Random(len(parts)).shuffle(shuffled)
    for order in (shuffled, shuffled[::-1], list(range(len(parts)))[::-1]):
        state = merged(analysis, [parts[i] for i in order], info)
        unexplained = []
        for path, what in merge_differences(analysis, ref, state, rtol):
            alone = alone or [merged(analysis, [p], info) for p in parts]
            pieces = [at(s, path) for s in alone]
            if not all(isinstance(p, np.ndarray) and p.ndim >= 1 for p in pieces):
                unexplained.append(f"{_show(path)}: {what}")
                continue
            # a concatenation placed by the position of its parts?
            by_position = (differences(at(ref, path), np.concatenate(pieces), rtol) == []
                           and differences(at(state, path),
                                           np.concatenate([pieces[i] for i in order]),
                                           rtol) == [])
            if not by_position:
                unexplained.append(f"{_show(path)}: {what}")
        assert not unexplained, f"order {order}: " + "; ".join(unexplained[:8])


@pytest.mark.parametrize("analysis", analysis_params("combine"))
def test_combined_parts_merge_to_the_chunk_by_chunk_state(runs, analysis):
    """An analysis that combines (the engine then stores its reductions merged): the stored
    merged reductions, and any run of consecutive parts combined into one, merge exactly to
    the state of the chunk-by-chunk merge."""
    if not analysis.combines:
        pytest.skip(f"{analysis.name} does not combine its reductions")
    info, parts, ref = runs.info(analysis), runs.parts(analysis), runs.state(analysis)
    assert len(parts) >= 3
    assert_merged_same(analysis, ref, merged(analysis, stored_parts(runs.one, analysis), info),
                       0.0, "the stored merged reductions")
    for a, b in ((0, 2), (1, len(parts)), (0, len(parts))):
        combined = analysis.combine(iter(parts[a:b]), info)
        assert_merged_same(analysis, ref, merged(analysis, [*parts[:a], combined, *parts[b:]],
                                                 info), 0.0, f"parts {a} to {b} combined")


@pytest.mark.parametrize(("analysis", "rtol"), tolerance_params("associative"))
def test_merge_is_associative(runs, analysis, rtol):
    """Each half of the run's chunks reduced as one chunk, the two merged: the state of the
    chunk-by-chunk merge (the grouping of rows into chunks does not matter)."""
    ref, chunks = runs.state(analysis), runs.tables(analysis)
    assert len(chunks) >= 3
    for cut in (1, len(chunks) // 2):
        assert_merged_same(analysis, ref, runs.regrouped(analysis, (cut,)), rtol,
                           f"halves at chunk {cut}")


@pytest.mark.parametrize(("analysis", "rtol"), tolerance_params("whole_table"))
def test_reductions_equal_the_whole_table_computation(runs, analysis, rtol):
    """The stored per-chunk reductions merged: the state of the whole stored table reduced as
    one chunk (what a report computes from points read through a loader)."""
    assert_merged_same(analysis, runs.state(analysis), runs.regrouped(analysis, ()), rtol,
                       "whole table")


@pytest.mark.parametrize("analysis", analysis_params("inputs_kept"))
def test_reduce_and_merge_leave_their_inputs_unchanged(runs, analysis):
    """reduce does not change the chunk's columns, merge does not change the parts (the
    engine and the report may hand the same arrays to several analyses)."""
    info, parts, chunks = runs.info(analysis), runs.parts(analysis), runs.tables(analysis)
    kept_parts, kept_chunk, kept_info = copy.deepcopy(parts), copy.deepcopy(chunks[0]), (
        copy.deepcopy(info))
    analysis.reduce(chunks[0], info)
    merged(analysis, parts, info)
    assert_same(kept_chunk, chunks[0], 0.0, "the chunk after reduce")
    assert_same(kept_parts, parts, 0.0, "the parts after merge")
    assert_same(kept_info, info, 0.0, "the run record")


@pytest.mark.parametrize("analysis", analysis_params("empty_chunk"))
def test_an_empty_chunk_reduces_and_changes_nothing(runs, analysis):
    """A chunk of zero rows (the run's columns and dtypes) reduces without error, and merged
    first, in the middle or last it leaves the state unchanged."""
    info, parts, ref = runs.info(analysis), runs.parts(analysis), runs.state(analysis)
    first = runs.tables(analysis)[0]
    empty = {t: {c: v[:0] for c, v in cols.items()} for t, cols in first.items()}
    assert all(len(v) == 0 for cols in empty.values() for v in cols.values())
    e = analysis.reduce(empty, info)
    for where, seq in (("first", [e, *parts]), ("middle", [*parts[:1], e, *parts[1:]]),
                       ("last", [*parts, e])):
        assert_same(ref, merged(analysis, seq, info), 0.0, f"empty chunk {where}")


# --- analyses: the engine ------------------------------------------------------------------


def reductions_of(out: Path, analysis) -> list[dict[str, np.ndarray]]:
    return stored_parts(out, analysis)


@pytest.mark.parametrize("analysis", analysis_params("workers"))
def test_reductions_identical_for_one_and_two_workers(runs, analysis):
    runs.info(analysis)
    assert_same(stored_parts(runs.one, analysis), reductions_of(runs.two, analysis), 0.0,
                "2 workers")


@pytest.mark.parametrize("analysis", analysis_params("resume"))
def test_reductions_identical_after_an_interrupted_run_is_resumed(runs, analysis):
    runs.info(analysis)
    assert_same(stored_parts(runs.one, analysis), reductions_of(runs.resumed, analysis), 0.0,
                "resumed")


# --- analyses: options -----------------------------------------------------------------------


def _load_error(tmp: Path, body: str) -> str | None:
    """The message of the error reading the conformance study with this [analyses] body."""
    try:
        load_study(write_study(tmp, body))
    except InputFileError as exc:
        return str(exc)
    return None


def test_the_conformance_study_reads_with_its_analyses_table(tmp_path):
    assert _load_error(tmp_path, EXTRA.split("[analyses]")[1]) is None


@pytest.mark.parametrize("analysis", analysis_params("unknown_option"))
def test_an_unknown_option_is_refused_by_name(tmp_path, analysis):
    key = f"{analysis.name}_no_such_option"
    err = _load_error(tmp_path, f"{key} = 1\n")
    assert err is not None, f"[analyses] {key} was accepted"
    assert f"analyses.{key}" in err and "unknown key" in err, err


def _reads_of(node: ast.AST) -> bool:
    """Whether ``node`` is the [analyses] table: a name ``analyses`` or ``<x>.analyses``."""
    return ((isinstance(node, ast.Name) and node.id == "analyses")
            or (isinstance(node, ast.Attribute) and node.attr == "analyses"))


def option_keys_in_source(module) -> set[str]:
    """The [analyses] keys a module reads: ``analyses["k"]``, ``analyses.get("k")``,
    ``"k" in analyses`` and ``f(analyses, "k")`` (also through ``ctx.analyses``)."""
    keys: set[str] = set()
    for node in ast.walk(ast.parse(inspect.getsource(module))):
        if (isinstance(node, ast.Subscript) and _reads_of(node.value)
                and isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str)):
            keys.add(node.slice.value)
        elif isinstance(node, ast.Call):
            args = node.args
            if (isinstance(node.func, ast.Attribute) and node.func.attr in ("get", "pop")
                    and _reads_of(node.func.value) and args):
                args = [None, *args]
            if (len(args) >= 2 and (args[0] is None or _reads_of(args[0]))
                    and isinstance(args[1], ast.Constant) and isinstance(args[1].value, str)):
                keys.add(args[1].value)
        elif (isinstance(node, ast.Compare) and isinstance(node.left, ast.Constant)
              and isinstance(node.left.value, str)
              and any(isinstance(op, (ast.In, ast.NotIn)) for op in node.ops)
              and any(_reads_of(c) for c in node.comparators)):
            keys.add(node.left.value)
    return keys


@pytest.mark.parametrize("analysis", analysis_params("options_accepted"))
def test_every_option_an_analysis_reads_is_accepted(tmp_path, sections, analysis):
    """The [analyses] keys the analysis reads (in its module's source, and those its section
    read while writing the conformance study's report) are all accepted by the study reader."""
    import sys

    read = option_keys_in_source(sys.modules[type(analysis).__module__])
    read |= sections[analysis.name].keys_read
    accepted = {k for k, _, _ in analysis_options()}
    assert not read - accepted, (f"{analysis.name} reads [analyses] keys the study reader "
                                 f"does not list: {sorted(read - accepted)}")
    for key in sorted(read):  # and the reader does not refuse them as unknown
        err = _load_error(tmp_path / key, f"{key} = {{}}\n")
        assert err is None or "unknown key" not in err, err


# --- analyses: the report section -----------------------------------------------------------


class RecordingDict(dict):
    """A dict that records the keys read through it."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.read: set[str] = set()

    def __getitem__(self, key):
        self.read.add(key)
        return super().__getitem__(key)

    def get(self, key, default=None):
        self.read.add(key)
        return super().get(key, default)

    def __contains__(self, key):
        self.read.add(key)
        return super().__contains__(key)


@dataclasses.dataclass(repr=False)
class Section:
    report: Report
    keys_read: set[str]
    error: BaseException | None = None


@pytest.fixture(scope="session")
def sections(runs, tmp_path_factory) -> dict[str, Section]:
    """Every analysis's section of the conformance study, written once, in the report's
    execution order into one summary (so that a section finds those it reads, its ``after``);
    figures are asked for but not drawn."""
    out = tmp_path_factory.mktemp("sections")
    m = load_manifest(runs.one)
    summary: dict[str, Any] = {}
    done: dict[str, Section] = {}
    for a in execution_order(list(ANALYSES)):
        info = run_info(m, a.run)
        options = RecordingDict(m.get("analyses") or {})
        opts = {k: m.get("analyses", {}).get(k, v) for k, v in ANALYSIS_DEFAULTS.items()}
        rep = Report(out, figures=True, workers=None, clear=False)
        ctx = ReportContext(manifest=m, info=info, opts=opts, analyses=options,
                            rng=np.random.default_rng(0), summary=summary, notes=[],
                            failures=[], parallel=lambda fn, tasks: [fn(t) for t in tasks],
                            extras={"has_sensitivity_map": "sensitivity_map" in m["runs"]})
        section = Section(rep, options.read)
        try:
            a.section(rep, runs.state(a), ctx)
        except Exception as exc:  # reported by the test of this analysis
            section.error = exc
        done[a.name] = section
    return done


@pytest.mark.parametrize("analysis", analysis_params("section"))
def test_the_section_writes_tables_or_figures(runs, sections, analysis):
    runs.info(analysis)
    s = sections[analysis.name]
    if s.error is not None:
        raise s.error
    assert s.report.tables or s.report.figures, f"{analysis.name}: an empty section"
    assert s.report.blocks, f"{analysis.name}: no text"
    for name, path in s.report.tables.items():
        assert path.is_file() and pd.read_csv(path).shape[1] > 0, name


# --- run kinds ---------------------------------------------------------------------------------


def run_kind_params(check: str) -> list:
    return [pytest.param(name, id=name, marks=_marks(check, name)) for name in RUN_KINDS]


def run_record(out: Path, run: str) -> dict:
    m = load_manifest(out)
    if run not in m["runs"]:
        pytest.fail(f"the conformance study has no {run!r} run: extend write_study")
    return m["runs"][run]


@pytest.mark.parametrize("run", run_kind_params("tables"))
def test_a_run_stores_its_declared_tables_in_every_chunk(runs, run):
    """The run's record declares its tables and chunk count; every chunk stores each table
    and its reductions, the chunks cover the sample matrix in order, the rows add up, and the
    analyses of the run find the tables they reduce."""
    rec = run_record(runs.one, run)
    run_dir = runs.one / "runs" / run
    assert rec["status"] == "complete"
    assert rec["n_chunks"] == len(rec["chunks"]) >= 3
    assert list(rec["chunks"]) == [str(i) for i in range(rec["n_chunks"])]
    assert rec["tables"], f"run {run!r} declares no table"
    stop = 0
    merged = rec.get("merged_reductions")  # a run whose analyses combine: one merged file
    if merged is not None:
        assert merged["chunks"] == rec["n_chunks"]
        assert (run_dir / merged["file"]).stat().st_size == merged["bytes"]
    for k, c in rec["chunks"].items():
        assert c["index"] == int(k) and c["samples"][0] == stop < c["samples"][1]
        stop = c["samples"][1]
        own = set() if merged is not None else {"reductions"}
        assert set(c["files"]) == {*rec["tables"], *own}, k
        for f in c["files"].values():
            assert (run_dir / f["file"]).stat().st_size == f["bytes"]
    assert stop == rec["samples_file"]["rows"]
    for t in rec["tables"]:
        rows = sum(c["files"][t]["rows"] for c in rec["chunks"].values())
        assert rows == rec["table_rows"][t] == len(load_run(runs.one, run, t, columns=[
            "sample"]))
    readers = [a for a in ANALYSES if a.run == run]
    assert sorted(rec["reductions"]) == sorted(a.name for a in readers)
    for a in readers:
        assert set(a.tables) & set(rec["tables"]), f"{a.name} finds none of {a.tables}"
    stored = {p.name for p in run_dir.iterdir()}
    recorded = {f["file"] for c in rec["chunks"].values() for f in c["files"].values()}
    if merged is not None:
        recorded.add(merged["file"])
    assert stored == recorded | {rec["samples_file"]["file"]}


def stored_bytes(out: Path, run: str) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "runs" / run).iterdir())}


def chunk_records(out: Path, run: str) -> dict:
    """The run's chunk records without their timings."""
    rec = run_record(out, run)
    return {k: {f: v for f, v in c.items() if f != "seconds"} for k, c in rec["chunks"].items()}


@pytest.mark.parametrize("run", run_kind_params("workers"))
def test_a_run_is_bit_identical_for_one_and_two_workers(runs, run):
    assert stored_bytes(runs.one, run) == stored_bytes(runs.two, run)
    assert chunk_records(runs.one, run) == chunk_records(runs.two, run)


@pytest.mark.parametrize("run", run_kind_params("resume"))
def test_a_run_is_bit_identical_after_an_interrupted_run_is_resumed(runs, run):
    assert stored_bytes(runs.one, run) == stored_bytes(runs.resumed, run)
    assert chunk_records(runs.one, run) == chunk_records(runs.resumed, run)


def test_the_interrupted_run_left_runs_whole_partial_and_untouched(runs):
    """The resume test covers the three cases: runs finished before the interruption, the run
    cut in the middle, and runs not started."""
    m = load_manifest(runs.one)
    n = [m["runs"][r]["n_chunks"] for r in RUN_KINDS if r in m["runs"]]
    ends = np.cumsum(n)
    assert ends[0] < INTERRUPT_AFTER < ends[-1]
    assert INTERRUPT_AFTER not in ends  # one run is cut in the middle
    assert load_manifest(runs.resumed)["sessions"][-1]["reused"] == INTERRUPT_AFTER


# --- compare hooks -----------------------------------------------------------------------------


@pytest.fixture(scope="session")
def compared(runs, tmp_path_factory) -> dict[str, Any]:
    """``sfuq compare`` of the conformance study with a copy of itself, every analysis's compare
    hook recorded: name -> (returned value, raised exception or None)."""
    base = tmp_path_factory.mktemp("compare")
    copy_dir = base / "copy"
    shutil.copytree(runs.one, copy_dir)
    seen: dict[str, Any] = {}
    mp = pytest.MonkeyPatch()
    for a in ANALYSES:
        real = type(a).compare

        def hook(self, ctx, _real=real):
            try:
                out = _real(self, ctx)
            except Exception as exc:  # reported by the test of this analysis
                seen[self.name] = (None, exc)
                raise
            seen[self.name] = (out, None)
            return out

        mp.setattr(type(a), "compare", hook)
    try:
        paths = compare_studies([runs.one, copy_dir], base / "out", labels=["a", "b"],
                                n_boot=20, num_resamples=10, figures=False, n_jobs=1)
    finally:
        mp.undo()
    return {"hooks": seen, "paths": paths}


@pytest.mark.parametrize("analysis", analysis_params("compare"))
def test_the_compare_hook_runs(compared, analysis):
    """An analysis that defines a comparison (``compares``) has its hook called on two studies
    that both hold its run, and the hook compares them without an error; one that defines none
    is listed among what the comparison left out, never skipped without a word."""
    paths = compared["paths"]
    assert not paths.get("failures"), paths["failures"]
    if not analysis.compares:
        assert analysis.name not in compared["hooks"]
        said = (f"the {analysis.name} analysis", run_kind(analysis.run).plural)
        assert any(line.startswith(said) for line in paths["left_out"]), (
            f"{analysis.name}: neither compared nor listed as left out: {paths['left_out']}")
        return
    assert analysis.name in compared["hooks"], f"{analysis.name}: compare hook not called"
    out, exc = compared["hooks"][analysis.name]
    if exc is not None:
        raise exc
    assert out is True, f"{analysis.name}: compared nothing of two studies that hold its run"
