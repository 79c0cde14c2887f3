"""What a run kind is, and the registry of run kinds.

A *run kind* is one kind of table of a study file (``[ceiling]``, ``[map]``, ...): what the
table accepts, the configuration it is read into, the sample matrix the engine evaluates for
it, and the tables it stores. Each kind is a :class:`RunKind` in its own module of
:mod:`sfuq.runs`, which registers it (:func:`register`); the study reader
(:func:`sfuq.study.parse_study`), the engine (:mod:`sfuq.runner`), the report and the
comparison loop over :func:`run_kinds` and never name a kind.

Every kind has a fixed **seed index**: its sample matrix is drawn from child ``seed_index`` of
the study's ``SeedSequence(seed)`` (:meth:`RunKind.generator`), so a run's sample depends on
neither which other runs the study holds nor which kinds exist. A new kind takes an index no
other uses; the built-in ones hold 0 to 7 (see :mod:`sfuq.runs`).

To add a kind, see "Adding a run kind" in the documentation's Python page: subclass
:class:`RunKind`, give ``name``, ``seed_index``, ``table_spec`` and ``keys``, write ``parse``
and ``plan``, and call :func:`register` with an instance.
"""

from __future__ import annotations

import dataclasses
import re
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..conventions import KeySpec
from ..errors import SfuqError

if TYPE_CHECKING:  # pragma: no cover
    from ..priors import PriorSet

__all__ = ["RESERVED_NAMES", "RunKind", "RunPlan", "register", "run_kind", "run_kinds",
           "run_names", "unregister"]

RESERVED_NAMES = ("name", "priors", "seed", "staging", "model", "execution", "analyses", "runs",
                  "path", "priors_path")
"""Names no run kind may take: the study file's own top-level keys and the attributes of
:class:`sfuq.study.Study` that a run would hide."""

_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass
class RunPlan:
    """What the engine evaluates for one run: its sample matrix and what to solve per row.

    A run kind's :meth:`RunKind.plan` fills everything but ``chunk_samples``; the engine
    (:mod:`sfuq.runner`) then sizes the chunks and completes ``info``.

    Attributes
    ----------
    name : str
        The run's name (its kind's :attr:`RunKind.name`).
    values : numpy.ndarray, shape (rows, columns)
        The whole sample matrix, drawn once [parameter units]; chunks are slices of its rows.
    points : numpy.ndarray or None, shape (m, 2)
        (planet mass [Earth masses], pressure [bar]) solved on every row: the ``points`` table.
    pressures : numpy.ndarray or None, shape (k,)
        Pressures at which every row's ceiling is found [bar]: the ``ceilings`` table.
    info : dict
        The run's JSON-ready record in the manifest (``sampler``, ``samples`` and what the
        run's analyses need); the engine adds ``rows``, ``chunk_samples``,
        ``points_per_sample``, ``ceilings_per_sample``, ``ceiling_search`` (when the run finds
        ceilings) and the analyses' entries.
    columns : list of str or None
        Column names of ``values`` in ``samples.parquet`` (None: ``names``).
    table_names : tuple of str or None
        The tables the run stores (None: ``points`` and/or ``ceilings``, as ``points`` and
        ``pressures`` ask).
    row_inputs : tuple of str
        Columns of ``values`` after the model parameters that give every row its own planet
        (the known-planets run); empty for the others.
    names : tuple of str or None
        The model parameters that are columns of ``values`` (None: the priors' sampled ones).
    fixed : dict or None
        Parameters set for every row (None: those the priors fix).
    chunk_samples : int
        Rows per chunk (set by the engine).
    """

    name: str
    values: np.ndarray
    points: np.ndarray | None = None
    pressures: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    columns: list[str] | None = None
    table_names: tuple[str, ...] | None = None
    row_inputs: tuple[str, ...] = ()
    names: tuple[str, ...] | None = None
    fixed: dict[str, float] | None = None
    chunk_samples: int = 0

    @property
    def n_chunks(self) -> int:
        """Number of chunks."""
        return -(-self.values.shape[0] // self.chunk_samples)

    def bounds(self, index: int) -> tuple[int, int]:
        """First and one-past-last row of chunk ``index``."""
        start = index * self.chunk_samples
        return start, min(start + self.chunk_samples, self.values.shape[0])

    def tables(self) -> list[str]:
        """The tables the run evaluates (and stores, unless ``keep_points = false``)."""
        if self.table_names is not None:
            return list(self.table_names)
        out = []
        if self.points is not None and len(self.points):
            out.append("points")
        if self.pressures is not None and len(self.pressures):
            out.append("ceilings")
        return out


class RunKind(ABC):
    """One kind of run: its study table, its configuration and its sample matrix.

    Subclasses set the class attributes and implement :meth:`parse` and :meth:`plan`; the other
    methods have defaults that fit a run whose configuration has ``samples`` and
    ``keep_points``.

    Attributes
    ----------
    name : str
        The study table (``[name]``) and the run's name in the results (``runs/<name>/``).
    seed_index : int
        The child of the study's ``SeedSequence(seed)`` the run draws from (unique, fixed).
    table_spec : KeySpec
        The top-level entry of the table in the file-format reference.
    keys : dict of str to dict of str to KeySpec
        Every key of the run's tables: section (``name`` first, then sub-tables such as
        ``sobol.outputs``) to key to :class:`sfuq.conventions.KeySpec`. The reader accepts
        exactly these, and the reference is generated from them.
    tables : tuple of str
        The tables a run of this kind may store (``points``, ``ceilings``, ``planets``).
    label : str
        What its rows are, in the engine's progress line ("samples", "design rows", ...).
    plural : str
        The runs of this kind in a sentence ("the sensitivity maps").
    size_keys : tuple of str
        The keys that set the size of its sample matrix, the first named when it is too
        large (:func:`sfuq.study.check_size`).
    config_class : type or None
        The configuration dataclass :meth:`parse` returns.
    """

    name: str = ""
    seed_index: int = -1
    table_spec: KeySpec
    keys: dict[str, dict[str, KeySpec]] = {}
    tables: tuple[str, ...] = ()
    label: str = "samples"
    plural: str = ""
    size_keys: tuple[str, ...] = ("samples",)
    config_class: type | None = None

    @abstractmethod
    def parse(self, path: Path, table: Any, priors: PriorSet) -> Any:
        """The run's configuration from its table of the study file.

        Parameters
        ----------
        path : pathlib.Path
            The study file (relative paths in the table are resolved against its directory).
        table : Any
            The table as parsed from TOML (not yet checked to be a table).
        priors : PriorSet
            The study's priors.

        Raises
        ------
        sfuq.errors.InputFileError
            Naming the file, the key (``name.key``) and the problem.
        """

    @abstractmethod
    def plan(self, study: Any, config: Any, rng: np.random.Generator) -> RunPlan:
        """Draw the run's sample matrix from ``rng`` and say what to evaluate on each row.

        Parameters
        ----------
        study : sfuq.study.Study
            The study the run belongs to (typed ``Any`` here: the study layer lies above the
            run kinds).
        config : Any
            The run's configuration (from :meth:`parse`).
        rng : numpy.random.Generator
            The run's generator (:meth:`generator`); the only source of randomness.
        """

    def generator(self, seed: int) -> np.random.Generator:
        """The run's generator: child :attr:`seed_index` of ``SeedSequence(seed)``."""
        return np.random.default_rng(
            np.random.SeedSequence(seed).spawn(self.seed_index + 1)[self.seed_index])

    def evaluations_per_row(self, plan: RunPlan) -> tuple[int, int]:
        """(vehicles solved, ceilings searched) per row of the plan's sample matrix, from which
        the engine sizes the chunks (default: its points and its pressures)."""
        return (0 if plan.points is None else len(plan.points),
                0 if plan.pressures is None else len(plan.pressures))

    def with_samples(self, config: Any, n: int) -> Any:
        """A copy of ``config`` at sample size ``n`` (``sfuq run --samples``); default: its
        ``samples`` set to ``n``."""
        return dataclasses.replace(config, samples=n)

    def keep_points(self, config: Any) -> bool:
        """Whether the run stores its evaluated tables (default its ``keep_points``, else
        true)."""
        return getattr(config, "keep_points", True)

    def __repr__(self) -> str:
        return f"<run kind {self.name!r} (seed index {self.seed_index})>"


_REGISTRY: dict[str, RunKind] = {}


def register(kind: RunKind) -> RunKind:
    """Add a run kind to the registry (each module of :mod:`sfuq.runs` registers its own).

    Returns
    -------
    RunKind
        ``kind``.

    Raises
    ------
    sfuq.errors.SfuqError
        If its name is not a lower-case identifier, is reserved (:data:`RESERVED_NAMES`) or
        taken, its ``table_spec`` or the keys of its table are missing, or its seed index is
        negative or taken: a seed index names the random stream of a run's sample, and two
        kinds sharing one would draw the same numbers.
    """
    if not isinstance(kind, RunKind):
        raise SfuqError(f"register: expected a RunKind instance, got {kind!r}")
    name, index = kind.name, kind.seed_index
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise SfuqError(f"run kind {name!r}: a name is a lower-case identifier "
                        "(letters, digits, _), the name of its study table")
    if name in RESERVED_NAMES:
        raise SfuqError(f"run kind {name!r}: the name is reserved (a top-level key of a "
                        f"study file or an attribute of a Study: {', '.join(RESERVED_NAMES)})")
    if name in _REGISTRY:
        raise SfuqError(f"run kind {name!r} is already registered ({_REGISTRY[name]!r})")
    if not isinstance(getattr(kind, "table_spec", None), KeySpec):
        raise SfuqError(f"run kind {name!r}: table_spec must be a KeySpec (the table's entry "
                        "in the file-format reference)")
    if not isinstance(kind.keys.get(name), dict):
        raise SfuqError(f"run kind {name!r}: keys must hold the keys of its table, "
                        f"keys[{name!r}] = {{key: KeySpec, ...}}")
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise SfuqError(f"run kind {name!r}: seed_index must be an integer >= 0, got {index!r}")
    other = next((k for k in _REGISTRY.values() if k.seed_index == index), None)
    if other is not None:
        raise SfuqError(f"run kind {name!r}: seed index {index} is taken by {other!r}; give "
                        f"another (taken: {sorted(k.seed_index for k in _REGISTRY.values())})")
    _REGISTRY[name] = kind
    return kind


def unregister(name: str) -> RunKind:
    """Remove a run kind from the registry (for tests and plug-ins) and return it.

    Raises
    ------
    sfuq.errors.SfuqError
        If no kind of that name is registered.
    """
    try:
        return _REGISTRY.pop(name)
    except KeyError:
        raise SfuqError(f"no run kind {name!r} is registered") from None


def run_kinds() -> tuple[RunKind, ...]:
    """Every registered run kind, in seed-index order (the order runs are evaluated in)."""
    return tuple(sorted(_REGISTRY.values(), key=lambda k: k.seed_index))


def run_names() -> tuple[str, ...]:
    """The names of the registered run kinds, in seed-index order."""
    return tuple(k.name for k in run_kinds())


def run_kind(name: str) -> RunKind:
    """The registered run kind called ``name``.

    Raises
    ------
    sfuq.errors.SfuqError
        If there is none (the message lists those there are).
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SfuqError(f"unknown run kind {name!r}; known: "
                        f"{', '.join(run_names()) or '(none)'}") from None
