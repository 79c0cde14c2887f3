"""Study files, ``studies/*.toml``: which priors, which seed, and which runs to evaluate.

A study names a prior file (relative to the study file), a seed and one or more runs::

    name = "smoke"                     # optional; default: the file stem
    priors = "../priors/default.toml"
    seed = 20261214
    staging = "reliability"            # or "idealized"

    [model]                            # optional: the model's structural choices
    ascent = "budget"                  # or "integrated" (sfuq.ascent), or uncertain:
    # ascent = {choices = ["budget", "integrated"], weights = [0.5, 0.5]}
    staging = "reliability"            # as the top-level key (both given: they must agree)
    dv_split = "equal"                 # or "optimal" (sfuq.dvsplit)

    An uncertain choice (``{choices, weights}``: two or more distinct values, weights > 0
    summing to 1 within 1e-9) is a discrete factor of every run: the run's own sampler draws
    one more uniform column, mapped to the choice by the weights' cumulative sums (so a Sobol'
    or Latin design stratifies it and a Saltelli design treats it as a factor), and the
    sample matrix and the stored tables hold its integer code as ``model_<choice>`` (the index
    in ``choices``, named in the run's record). In a Saltelli design the uncertain choices
    form one group, ``model_form``, against the parameters; a frontier with ``others =
    "nominal"`` solves every grid point under each form (every choice at its first value, then
    each other value of each choice). A ``[planets]`` run takes the paper's
    model only. Every row is solved with its own form's model (:mod:`sfuq.forms`).

    [ceiling]                          # per-sample ceiling (first infeasible planet mass)
    sampler = "sobol"
    samples = 1024
    pressures = [0.1, 1.0, 10.0]       # [bar]

    [sobol]                            # Saltelli design for Sobol' indices
    samples = 1024                     # base N; rows N (D + 2), or N (2 D + 2)
    second_order = false
    groups = {}                        # e.g. {isp = ["isp_upper", "isp_lower"]}

    [[sobol.outputs]]                  # one table per output (see sfuq.outputs)
    quantity = "launch_mass"           # a stored field of sfuq.model.Solution, or "ceiling"
    planet_mass = 6.0                  # [Earth masses] (not for the ceiling)
    surface_pressure = 1.0             # [bar]
    transform = "log10"                # or "none"
    nonfinite = "error"                # or "clip" with clip = <value replacing +inf>

    The design is solved at the points (planet mass, pressure) and ceiling pressures the
    outputs read; ``points = [[m, p], ...]`` and ``ceiling_pressures = [p, ...]`` may list
    them too, but each must be read by some output. Without ``[[sobol.outputs]]`` the outputs
    are those of :data:`sfuq.outputs.SOBOL_OUTPUTS` at the listed points
    (``ceiling_pressures`` defaults to [1.0]).

    [map]                              # probability-of-spacefaring maps
    sampler = "sobol"
    samples = 256
    planet_mass = {start = 0.1, stop = 20.0, num = 40, spacing = "log"}  # or a list
    surface_pressure = {start = 0.1, stop = 10.0, num = 15, spacing = "log"}

    [sensitivity_map]                  # Saltelli design solved on a coarse grid: per-cell
    samples = 512                      # Sobol' indices of one output; base N
    planet_mass = {start = 0.1, stop = 20.0, num = 10, spacing = "log"}
    surface_pressure = [0.1, 1.0, 10.0]
    output = "engine_demand"           # a column of the points table
    log10 = true
    cap = 1.0e6                        # output clipped at min(value, cap) before log10 [unit
                                       # of the output]; inf (no vehicle) becomes the cap;
                                       # default per quantity (sfuq.outputs.QUANTITIES)
    # or, instead of output/log10/cap:
    # [sensitivity_map.output]
    # quantity = "launch_mass"
    # transform = "log10"
    # cap = 1.0e12

    [planets]                          # known planets: P(spacefaring) per catalog planet
    catalog = "../planets/known.csv"   # an archive download (relative to the study file)
    samples = 4096                     # per planet
    sampler = "mc"                     # or "sobol", "lhs" (then with replicates)
    surface_pressure = {dist = "loguniform", low = 0.1, high = 10.0}   # or a number [bar]
    sobol = {samples = 256}            # per-planet Saltelli design (base N), or false; also
                                       # output, log10, cap as for [sensitivity_map]

    [[frontier]]                       # technology frontier: the ceiling over a grid of two
    name = "isp-structure"             # parameters (one [frontier] table, or several
    x = {parameter = "isp_lower", start = 250.0, stop = 490.0, num = 25}   # [[frontier]])
    y = {parameter = "structural_fraction", values = [0.06, 0.10, 0.14]}  # or a list
    pressures = [1.0]                  # [bar]
    others = "priors"                  # or "nominal" (the paper's values); "priors": per point a
    samples_per_point = 64             # sample of the other parameters (drawn once, the same
    sampler = "sobol"                  # at every point) from the study's priors
    levels = [8.0, 10.0, 11.5, 15.0, 20.0]  # contour levels of the figure [Earth masses]

    [shapley]                          # Shapley effects (valid under correlated priors)
    permutations = 2000                # random orderings, or "exact" (all d!, d <= 12)
    n_outer = 1                        # outer draws per subset of an ordering (>= 1)
    n_inner = 3                        # inner (conditional) draws per outer draw (>= 2)
    n_var = 10000                      # independent draws for Var(Y) (>= 2)
    ceiling_pressures = [1.0]          # [bar]
    points = [[1.0, 1.0]]              # (planet mass [Earth masses], pressure [bar])

    [model_form]                       # every sample under every model form (paired)
    samples = 64
    pressures = [1.0]                  # [bar]
    forms = [{ascent = "budget"}, {ascent = "integrated"}]

    [execution]                        # optional
    n_jobs = 1
    backend = "loky"                   # or "dask", "threads"
    chunk_size = 65536                 # model evaluations per chunk
    scheduler = ""                     # tcp://host:port of a Dask scheduler

    [analyses]                         # optional; keys: analysis_options()
    n_boot = 1000                      # ceiling-quantile bootstrap resamples
    num_resamples = 100                # Sobol' bootstrap resamples
    conf_level = 0.95
    convergence_target = 0.05
    rsa_targets = [8.0, 10.0, 11.5, 15.0]  # regional sensitivity of the ceiling run [Earth
                                       # masses]; also delta_samples, delta_resamples,
                                       # pawn_samples, pawn_slides (sfuq.analyses.regional)

Every run but ``frontier`` also takes ``keep_points = true`` (default: store every
evaluated point as Parquet) or ``false`` (store only the per-chunk reductions the report
needs, e.g. for a 10^9-evaluation map; the report then says so); a frontier run is small
and always keeps its ceilings (see :mod:`sfuq.runs.frontier`). ``[ceiling]`` and ``[map]`` take
``replicates = R``: the sample is R independent samples of samples / R rows (for the QMC
samplers, independent scramblings), whose spread gives the error bars; default 8 for
``sobol`` and ``lhs`` when samples is a multiple of 8 and at least 64, else 1 (the report
then says its error bars are iid formulas).
:data:`SECTION_KEYS` lists every key of every table. Each run table is read by its run kind
(:mod:`sfuq.runs`, one module per kind); this module reads the top level, ``[execution]`` and
``[analyses]`` and loops over the registered kinds for the rest.

At least one of [ceiling], [sobol], [map], [sensitivity_map], [planets], [frontier],
[shapley], [model_form] is required. Loading is strict: an unknown key, a value of the wrong
type or outside its range raises :class:`sfuq.errors.InputFileError` naming the file, the key
and the problem.
Planet masses are in Earth masses and pressures in bar, as everywhere at the edges of sfuq.
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .conventions import (
    BACKENDS,
    INTEGRATED_CEILING_STEP,
    MAX_SAMPLE_BYTES,
    MODEL_CHOICES,
    STAGING_RULES,
    WEIGHT_TOL,
    KeySpec,
    human_bytes,
    jobs_problem,
)
from .errors import InputFileError
from .inputfiles import read_toml, resolve_input
from .priors import PriorSet, load_priors
from .reader import TableReader
from .runs import run_kind, run_kinds, run_names
from .runs.common import GRID_KEYS, NAME_RE, SENSITIVITY_OUTPUTS

__all__ = [
    "BACKENDS",
    "analysis_options",
    "Execution",
    "KeySpec",
    "ModelChoice",
    "ModelForm",
    "RUN_NAMES",
    "SECTION_KEYS",
    "SENSITIVITY_OUTPUTS",
    "Study",
    "TableReader",
    "load_study",
    "parse_study",
    "section_keys",
    "sha256_file",
]


def __getattr__(name: str) -> Any:
    """``RUN_NAMES``, and the configuration classes of the run kinds by their names
    (``CeilingRun``, ...; they live in :mod:`sfuq.runs`), looked up in the registry."""
    if name == "RUN_NAMES":
        return run_names()
    for kind in run_kinds():
        if kind.config_class is not None and kind.config_class.__name__ == name:
            return kind.config_class
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


RUN_NAMES: tuple[str, ...]
"""The names of the registered run kinds (the tables a study can hold) in the order they are
evaluated and seeded (:func:`sfuq.runs.base.run_names`; read from the registry at each access).
A run's seed is child ``seed_index`` of the study's SeedSequence
(:meth:`sfuq.runs.base.RunKind.generator`); for the built-in kinds that is their position here,
and a new kind takes a new index, so the others' samples stay unchanged."""

_TOP_KEYS = {
    "name": KeySpec("string", "the file's stem", "letters, digits, _ . - (a directory name)",
                    "study name; results go to reports/<name>/"),
    "priors": KeySpec("string", "required", "an existing prior file",
                      "the prior file, relative to the study file's directory"),
    "seed": KeySpec("integer", "required", ">= 0",
                    "seed of the study's SeedSequence: fixes every run bit for bit", "-"),
    "staging": KeySpec("string", '"reliability"', ", ".join(STAGING_RULES),
                       "stage-count rule: n* minimizes m0 R_s^-n with both constraints, or "
                       "m0 with the launch-mass limit only"),
}
"""The top-level keys of a study file before its run tables."""

_EXECUTION_KEYS = {
    "n_jobs": KeySpec("integer", "1", ">= 1, or -1 (all cores)",
                      "parallel workers (loky processes or threads)", "-"),
    "backend": KeySpec("string", '"loky"', ", ".join(BACKENDS),
                       "local processes, a Dask cluster, or threads of the running process"),
    "chunk_size": KeySpec("integer", "65536", ">= 1",
                          "model evaluations per chunk (bounds a worker's memory)", "-"),
    "scheduler": KeySpec("string", '""', "empty, or tcp://host:port",
                         "address of a Dask scheduler; implies the dask backend"),
}
"""The keys of ``[execution]``."""

_CHOICE_ALLOWED = ("a string ({values}), or a table {{choices = [...], weights = [...]}}: "
                   "two or more distinct values with positive weights summing to 1 (within "
                   f"{WEIGHT_TOL:g})")

_MODEL_KEYS = {
    "ascent": KeySpec("string or table", '"budget"',
                      _CHOICE_ALLOWED.format(values=", ".join(MODEL_CHOICES["ascent"])),
                      "ascent model: the paper's loss budget, or the sized vehicle flown to "
                      "escape (integrated); uncertain: a discrete factor of every run"),
    "staging": KeySpec("string or table", "the top-level staging",
                       _CHOICE_ALLOWED.format(values=", ".join(MODEL_CHOICES["staging"])),
                       "stage-count rule (as the top-level staging, which it must not "
                       "contradict); uncertain: a discrete factor of every run"),
    "dv_split": KeySpec("string or table", '"equal"',
                        _CHOICE_ALLOWED.format(values=", ".join(MODEL_CHOICES["dv_split"])),
                        "split of the delta-v across the stages: equal, or optimal "
                        "(Lagrange multipliers); uncertain: a discrete factor of every run"),
}
"""The keys of ``[model]``: the model's structural choices, each fixed or uncertain."""

_AFTER_RUNS = {
    "model": KeySpec("table", "all defaults (budget, the top-level staging, equal)",
                     "see [model]", "the model's structural choices, fixed or uncertain"),
    "execution": KeySpec("table", "all defaults", "see [execution]",
                         "parallelism and chunking (never changes the results)"),
    "analyses": KeySpec("table", "{}", "see [analyses]", "options of the report's analyses"),
}
"""The top-level keys of a study file after its run tables."""


def section_keys() -> dict[str, dict[str, KeySpec]]:
    """Every key each table of a study file accepts, from the registered run kinds: section ->
    key -> :class:`KeySpec` (the value of :data:`SECTION_KEYS`)."""
    kinds = run_kinds()
    out: dict[str, dict[str, KeySpec]] = {
        "": {**_TOP_KEYS, **{k.name: k.table_spec for k in kinds}, **_AFTER_RUNS}}
    for k in kinds:
        out.update(k.keys)
    out["model"] = _MODEL_KEYS
    out["execution"] = _EXECUTION_KEYS
    out["grid"] = GRID_KEYS
    return out


class _SectionKeys(Mapping):
    """:func:`section_keys`, read at each access (so that it follows the registry)."""

    def __getitem__(self, section: str) -> dict[str, KeySpec]:
        return section_keys()[section]

    def __iter__(self) -> Iterator[str]:
        return iter(section_keys())

    def __len__(self) -> int:
        return len(section_keys())

    def __repr__(self) -> str:
        return f"SECTION_KEYS({section_keys()!r})"


SECTION_KEYS: Mapping[str, dict[str, KeySpec]] = _SectionKeys()
"""Every key each table of a study file accepts: section -> key -> :class:`KeySpec`. ``""`` is
the top level, then each run kind's sections in seed order (its table, then its sub-tables:
``sobol.outputs`` and ``sensitivity_map.output`` are the output tables read by
:mod:`sfuq.outputs`, ``planets.sobol`` the table of ``[planets] sobol``, ``frontier.axis`` the
table of a frontier's ``x`` and ``y``), ``execution``, and ``grid``: the
``{start, stop, num, spacing}`` table that a grid key (``planet_mass``, ``surface_pressure``)
may hold instead of a list. Built from the registered run kinds (:func:`section_keys`). The
readers accept exactly these keys, and the file-format reference is generated from this
table."""

_human = human_bytes


def design_rows(run, dimension: int) -> int:
    """Rows of a run's sample matrix: its samples, or N (D + 2) / N (2 D + 2) for a Saltelli
    design (D = parameters or groups); a planets or shapley run says itself."""
    if hasattr(run, "rows"):
        return run.rows(dimension)
    if getattr(run, "sampler", None) != "saltelli":
        return int(run.samples)
    d = len(run.groups) + dimension - sum(len(v) for v in run.groups.values()) if getattr(
        run, "groups", None) else dimension
    step = 2 * d + 2 if getattr(run, "second_order", False) else d + 2
    return int(run.samples) * step


def check_size(study: Study, option: str | None = None) -> None:
    """Refuse a study whose sample matrix could not be held (see
    :data:`sfuq.conventions.MAX_SAMPLE_BYTES`).

    Parameters
    ----------
    study : Study
    option : str, optional
        The command-line option that set the sizes (``--samples 100000000``): the message then
        names it rather than the file's key.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file, the run's ``samples`` key (or ``option``), the size and the memory it
        would need.
    """
    k = len(study.model.uncertain)  # the model choices' columns (one factor of a design each)
    d = max(1, study.priors.dimension + k)
    for name, run in study.runs.items():
        size_check = getattr(run, "check_size", None)
        # a run whose rows its own keys set (the frontiers' grids): its configuration's
        # check_size(path, columns, study=None) refuses it, naming those keys
        if size_check is not None:
            size_check(study.path, d, study=study)
            continue
        # a shapley run makes two or more model choices one player
        players = 1 if k >= 2 and getattr(run, "sampler", None) == "shapley" else k
        rows = design_rows(run, study.priors.dimension + players)
        if k and getattr(run, "sampler", None) == "shapley":
            # and a design per value of each choice, the others one player (if any)
            rows += sum(len(c.choices) for c in study.model.uncertain) * design_rows(
                run, study.priors.dimension + min(k - 1, 1))
        need = rows * (d + getattr(run, "extra_columns", 0)) * 8
        if need > MAX_SAMPLE_BYTES:
            keys = run_kind(name).size_keys
            key = keys[0]
            what = getattr(run, key)
            lower = f"lower {name}.{key}" + (
                f", {', '.join(keys[1:-1])} or {keys[-1]}" if len(keys) > 1 else "")
            if option is not None:
                key, lower = f"{name} run, set by {option}", f"lower {option.split()[0]}"
            else:
                key = f"{name}.{key}"
            raise InputFileError(
                study.path, key,
                f"{what} gives a sample matrix of {rows} x "
                f"{d + getattr(run, 'extra_columns', 0)} values, which needs "
                f"{_human(need)} (about {_human(3 * need)} while it is drawn and stored); "
                f"the limit is {_human(MAX_SAMPLE_BYTES)}: {lower} or split the study into "
                "several")


def sha256_file(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class Execution:
    """How to run: parallelism and chunking (does not change the results).

    Attributes
    ----------
    n_jobs : int
        Parallel workers (processes, or threads) for the loky (threads) backend: k >= 1, or -1
        for all cores (the convention of :data:`sfuq.conventions.JOBS_RULE`, shared with
        ``workers`` of :func:`sfuq.model.solve`).
    backend : str
        ``loky``, ``dask`` or ``threads``.
    chunk_size : int
        Model evaluations (rows of output) per chunk; bounds the memory of a worker.
    scheduler : str
        Address of a Dask scheduler (``tcp://host:port``); implies the dask backend.
    """

    n_jobs: int = 1
    backend: str = "loky"
    chunk_size: int = 65536
    scheduler: str = ""


@dataclass(frozen=True)
class ModelChoice:
    """One structural choice of the model (a key of ``[model]``): fixed, or uncertain.

    Attributes
    ----------
    key : str
        ``ascent``, ``staging`` or ``dv_split`` (:data:`sfuq.conventions.MODEL_CHOICES`).
    choices : tuple of str
        The values it may take: one (fixed) or several (uncertain).
    weights : tuple of float
        Their probabilities [-], positive, summing to 1 within
        :data:`sfuq.conventions.WEIGHT_TOL` (as given in the file: not renormalized).
    """

    key: str
    choices: tuple[str, ...]
    weights: tuple[float, ...] = (1.0,)

    @property
    def uncertain(self) -> bool:
        """Whether the choice is a discrete factor (two or more values)."""
        return len(self.choices) > 1

    @property
    def value(self) -> str:
        """The fixed value (the first choice of an uncertain one)."""
        return self.choices[0]

    @property
    def column(self) -> str:
        """Its column in the sample matrix and the tables: ``model_<key>``, the integer code
        of the choice (the index in :attr:`choices`)."""
        return f"model_{self.key}"

    def config(self) -> Any:
        """JSON-ready: the value, or ``{choices, weights}``."""
        if not self.uncertain:
            return self.value
        return {"choices": list(self.choices), "weights": list(self.weights)}


@dataclass(frozen=True)
class ModelForm:
    """The model's structural choices (``[model]``), each fixed or uncertain.

    Attributes
    ----------
    ascent, staging, dv_split : ModelChoice
        The ascent model, the stage-count rule and the split of delta-v across the stages.
    """

    ascent: ModelChoice = ModelChoice("ascent", ("budget",))
    staging: ModelChoice = ModelChoice("staging", ("reliability",))
    dv_split: ModelChoice = ModelChoice("dv_split", ("equal",))

    @property
    def choices(self) -> tuple[ModelChoice, ...]:
        """The three choices, in the order of :data:`sfuq.conventions.MODEL_CHOICES`."""
        return tuple(getattr(self, k) for k in MODEL_CHOICES)

    @property
    def uncertain(self) -> tuple[ModelChoice, ...]:
        """The uncertain choices, in that order: the discrete factors of every run, whose code
        columns follow the sampled parameters."""
        return tuple(c for c in self.choices if c.uncertain)

    @property
    def default(self) -> bool:
        """Whether the model is the paper's: the budget ascent and the equal split, fixed, and
        a fixed staging rule (the engine then solves as it always did)."""
        return (not self.uncertain and self.ascent.value == "budget"
                and self.dv_split.value == "equal")

    def config(self) -> dict[str, Any]:
        """JSON-ready: key to value or ``{choices, weights}``."""
        return {c.key: c.config() for c in self.choices}

    def record(self) -> dict[str, Any]:
        """What a run's record (and every chunk task) carries: per choice its ``choices`` and
        ``weights`` and, for an uncertain one, its ``column`` (``model_<key>``); with the
        integrated ascent among the choices, its ceiling search's scan step
        (``ascent.ceiling_step`` [Earth masses])."""
        rec = {c.key: {"choices": list(c.choices), "weights": list(c.weights),
                       **({"column": c.column} if c.uncertain else {})}
               for c in self.choices}
        if "integrated" in self.ascent.choices:  # the scan step of its ceiling search
            rec["ascent"]["ceiling_step"] = INTEGRATED_CEILING_STEP
        return rec


@dataclass(frozen=True)
class Study:
    """A parsed and checked study file.

    Attributes
    ----------
    path : pathlib.Path
        The study file.
    name : str
        Study name; results go to ``reports/<name>/``.
    priors_path : pathlib.Path
        The prior file (resolved against the study file's directory).
    priors : PriorSet
        The priors.
    seed : int
        Seed of the study's :class:`numpy.random.SeedSequence`.
    staging : str
        ``reliability`` or ``idealized`` (with an uncertain staging in ``[model]``, its first
        choice; the rows' own rule is their ``model_staging`` code).
    runs : dict
        The runs present: name to the configuration its run kind read
        (:meth:`sfuq.runs.base.RunKind.parse`), in seed order. Each is also an attribute:
        ``study.ceiling``, ``study.map``, ... (None when the study has no such run).
    execution : Execution
        Parallelism and chunking.
    analyses : dict
        Options for the analyses (``[analyses]``, keys: :func:`analysis_options`).
    samples_option : int or None
        The sample size :meth:`with_samples` set (``sfuq run --samples``), recorded in
        :meth:`config` so that the command finishing an interrupted run can repeat it.
    model : ModelForm
        The model's structural choices (``[model]``; the paper's model by default).
    """

    path: Path
    name: str
    priors_path: Path
    priors: PriorSet
    seed: int
    staging: str = "reliability"
    runs: dict[str, Any] = field(default_factory=dict)
    execution: Execution = field(default_factory=Execution)
    analyses: dict[str, Any] = field(default_factory=dict)
    samples_option: int | None = None
    model: ModelForm = field(default_factory=ModelForm)

    def __getattr__(self, name: str) -> Any:
        """A run by its kind's name (None when the study has none)."""
        if not name.startswith("_") and name in run_names():
            return self.__dict__.get("runs", {}).get(name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def with_runs(self, **runs: Any) -> Study:
        """A copy with some runs replaced (name = configuration) or removed (name = None).

        Raises
        ------
        sfuq.errors.SfuqError
            For a name that is no registered run kind.
        """
        for name in runs:
            run_kind(name)
        merged = {**self.runs, **runs}
        return dataclasses.replace(self, runs={n: merged[n] for n in run_names()
                                               if merged.get(n) is not None})

    def with_samples(self, n: int) -> Study:
        """A copy with every run's sample size set to ``n``, as its run kind says
        (:meth:`sfuq.runs.base.RunKind.with_samples`): the base N for ``sobol``; for
        ``shapley`` ``n_var`` and the number of random orderings (see
        :meth:`sfuq.runs.shapley.ShapleyRun.with_samples`); a frontier run, whose size is its
        grids', is left as it is."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputFileError(self.path, "samples", f"must be a positive integer, got {n!r}")
        for k, r in self.runs.items():
            if getattr(r, "replicates", 0) and n % r.replicates:
                raise InputFileError(self.path, f"{k}.replicates",
                                     f"{n} samples cannot be split into {r.replicates} equal "
                                     "replicates: give a multiple of replicates")
        out = dataclasses.replace(self, runs={k: run_kind(k).with_samples(r, n)
                                              for k, r in self.runs.items()},
                                  samples_option=n)
        check_size(out, option=f"--samples {n}")
        return out

    def with_execution(self, **changes: Any) -> Study:
        """A copy with some :class:`Execution` fields changed."""
        return dataclasses.replace(self, execution=dataclasses.replace(self.execution, **changes))

    def config(self) -> dict[str, Any]:
        """What determines the results (stored in the manifest and compared on resume)."""
        cfg = {
            "name": self.name,
            "seed": self.seed,
            "staging": self.staging,
            "chunk_size": self.execution.chunk_size,
            "sampled": list(self.priors.sampled),
            "runs": {k: r.config() for k, r in self.runs.items()},
        }
        if not self.model.default:  # [model]: a choice other than the paper's, or uncertain
            cfg["model"] = self.model.config()
        if self.priors.overrides:  # sfuq run --set
            cfg["prior_overrides"] = list(self.priors.overrides)
        if self.samples_option is not None:  # sfuq run --samples
            cfg["samples_option"] = self.samples_option
        return cfg


# ---------------------------------------------------------------------------------------------
# Parsing


def analysis_options() -> tuple[tuple[str, str, str], ...]:
    """Every key ``[analyses]`` accepts, as (key, allowed values, meaning): the options of the
    registered analyses (:func:`sfuq.analyses.registry.options`), the common ones first."""
    from .analyses import options  # (deferred: see the package docstring)

    return tuple((o.name, o.allowed, o.meaning) for o in options())


def _parse_analyses(path: Path, table: Any, runs: Mapping[str, Any]) -> dict[str, Any]:
    """The ``[analyses]`` table, each key read and checked by the option that declares it."""
    from .analyses import options  # (deferred: see the package docstring)

    declared = {o.name: o for o in options()}
    if isinstance(table, Mapping) and any(k not in declared for k in table):
        unknown = next(k for k in table if k not in declared)
        raise InputFileError(path, f"analyses.{unknown}", "unknown key; valid keys of "
                             "[analyses] are: " + ", ".join(f"{k} ({o.allowed})"
                                                            for k, o in declared.items()))
    r = TableReader(path, table, "analyses", tuple(declared))
    return {k: declared[k].read(r, dict(runs)) for k in table}


def _parse_choice(path: Path, r: TableReader, key: str, default: str) -> ModelChoice:
    """One key of ``[model]``: a value, or ``{choices, weights}``."""
    allowed = MODEL_CHOICES[key]
    raw = r.get(key, default)
    if isinstance(raw, str):
        if raw not in allowed:
            r.fail(key, f"unknown value {raw!r}; allowed: {', '.join(allowed)}")
        return ModelChoice(key, (raw,))
    if not isinstance(raw, Mapping):
        r.fail(key, f"expected one of {', '.join(allowed)}, or a table {{choices = [...], "
               f"weights = [...]}}, got {raw!r}")
    t = TableReader(path, raw, r.key(key), ("choices", "weights"))
    choices = t.get("choices")
    if (not isinstance(choices, list) or len(choices) < 2
            or not all(isinstance(c, str) and c in allowed for c in choices)
            or len(set(choices)) != len(choices)):
        t.fail("choices", f"expected two or more distinct values of {', '.join(allowed)}, "
               f"got {choices!r}")
    weights = t.weights("weights", len(choices), "choice")
    return ModelChoice(key, tuple(choices), weights)


def _parse_model(path: Path, table: Any, staging: str | None) -> ModelForm:
    """``[model]``; ``staging``: the top-level key's value (None when absent), which a fixed
    or uncertain staging of ``[model]`` must not contradict."""
    r = TableReader(path, table, "model", tuple(_MODEL_KEYS))
    model = ModelForm(
        ascent=_parse_choice(path, r, "ascent", "budget"),
        staging=_parse_choice(path, r, "staging", staging or "reliability"),
        dv_split=_parse_choice(path, r, "dv_split", "equal"),
    )
    if staging is not None and r.has("staging") and model.staging.choices != (staging,):
        r.fail("staging", f"{model.staging.config()!r} contradicts the top-level staging = "
               f"{staging!r}: give the staging rule in one place")
    return model


def _parse_execution(path: Path, table: Any) -> Execution:
    r = TableReader(path, table, "execution", tuple(_EXECUTION_KEYS))
    n_jobs = r.integer("n_jobs", 1)
    problem = jobs_problem(n_jobs)
    if problem is not None:
        r.fail("n_jobs", problem)
    return Execution(
        n_jobs=n_jobs,
        backend=r.string("backend", "loky", choices=BACKENDS),
        chunk_size=r.integer("chunk_size", 65536, minimum=1),
        scheduler=r.string("scheduler", ""),
    )


def parse_study(data: Mapping[str, Any], path: str | Path,
                prior_overrides: Mapping[str, Any] | None = None) -> Study:
    """Build and check a :class:`Study` from the parsed contents of a study file.

    Parameters
    ----------
    data : mapping
        Parsed TOML.
    path : path-like
        The study file; the prior file is resolved against its directory.
    prior_overrides : mapping, optional
        Changes to the priors after they are read (``sfuq run --set``; see
        :func:`sfuq.priors.parse_overrides`); recorded in the configuration.

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file, the key and the problem.
    """
    path = Path(path)
    r = TableReader(path, data, "", tuple(section_keys()[""]))
    name = r.string("name", path.stem)
    if not NAME_RE.match(name):
        r.fail("name", f"{name!r} is not usable as a directory name (letters, digits, _ . -)")
    seed = r.ruled("seed")
    staging = r.string("staging", "reliability", choices=STAGING_RULES)
    model = _parse_model(path, r.get("model", {}), staging if r.has("staging") else None)
    staging = model.staging.value
    priors_rel = r.string("priors")
    priors_path = resolve_input(path.parent / priors_rel, "prior file",
                                named_by=(path, "priors", priors_rel))
    priors = load_priors(priors_path, prior_overrides)
    kinds = run_kinds()
    if not any(k.name in data for k in kinds):
        raise InputFileError(
            path, None, "no runs: give at least one of the tables "
            + ", ".join(f"[{k.name}]" for k in kinds))
    runs = {k.name: k.parse(path, data[k.name], priors) for k in kinds if k.name in data}
    # [analyses] may override the non-finite rules of the Sobol' outputs
    analyses = _parse_analyses(path, r.get("analyses", {}), runs)
    study = Study(
        path=path,
        name=name,
        priors_path=priors_path,
        priors=priors,
        seed=seed,
        staging=staging,
        runs=runs,
        execution=_parse_execution(path, data.get("execution", {})),
        analyses=dict(analyses),
        model=model,
    )
    check_size(study)
    return study


def load_study(path: str | Path, prior_overrides: Mapping[str, Any] | None = None) -> Study:
    """Read and check a study file and its prior file.

    Parameters
    ----------
    path : path-like
        A ``studies/*.toml`` file.
    prior_overrides : mapping, optional
        Changes to the priors (``sfuq run --set isp_lower.low=340``), see
        :func:`sfuq.priors.parse_overrides`.

    Returns
    -------
    Study

    Raises
    ------
    sfuq.errors.InputFileError
        If the file is missing or not TOML, or any key is wrong (named in the message).
    """
    path = Path(path)
    return parse_study(read_toml(path, "study file"), path, prior_overrides)
