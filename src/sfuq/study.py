"""Study files, ``studies/*.toml``: which priors, which seed, and which runs to evaluate.

A study names a prior file (relative to the study file), a seed and one or more runs::

    name = "smoke"                     # optional; default: the file stem
    priors = "../priors/default.toml"
    seed = 20261214
    staging = "reliability"            # or "idealized"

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
    are those of :data:`sfuq.sensitivity.SOBOL_OUTPUTS` at the listed points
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

    [execution]                        # optional
    n_jobs = 1
    backend = "loky"                   # or "dask"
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
and always keeps its ceilings (see :mod:`sfuq.frontier`). ``[ceiling]`` and ``[map]`` take
``replicates = R``: the sample is R independent samples of samples / R rows (for the QMC
samplers, independent scramblings), whose spread gives the error bars; default 8 for
``sobol`` and ``lhs`` when samples is a multiple of 8 and at least 64, else 1 (the report
then says its error bars are iid formulas).
:data:`SECTION_KEYS` lists every key of every table.

At least one of [ceiling], [sobol], [map], [sensitivity_map], [planets], [frontier],
[shapley] is required. Loading is strict: an unknown key, a value of the wrong type or outside
its range raises :class:`sfuq.errors.InputFileError` naming the file, the key and the problem.
Planet masses are in Earth masses and pressures in bar, as everywhere at the edges of sfuq.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, NamedTuple

import numpy as np

from .conventions import (
    BACKENDS,
    MAX_SAMPLE_BYTES,
    RULES,
    STAGING_RULES,
    KeySpec,
    human_bytes,
    jobs_problem,
)
from .errors import InputFileError
from .inputfiles import read_toml, resolve_input
from .outputs import (
    OUTPUT_KEY_SPECS,
    QUANTITIES,
    SENSITIVITY_OUTPUT_KEY_SPECS,
    SENSITIVITY_OUTPUT_KEYS,
    parse_sensitivity_output,
    spec_config,
)
from .priors import PriorSet, load_priors
from .sampling import SAMPLERS

__all__ = [
    "ANALYSIS_OPTIONS",
    "BACKENDS",
    "analysis_options",
    "CeilingRun",
    "Execution",
    "Frontier",
    "FrontierAxis",
    "FrontierRun",
    "MapRun",
    "KeySpec",
    "PlanetsRun",
    "RUN_NAMES",
    "SECTION_KEYS",
    "SENSITIVITY_OUTPUTS",
    "SensitivityMapRun",
    "ShapleyRun",
    "SobolRun",
    "Study",
    "load_study",
    "sha256_file",
]

RUN_NAMES = ("ceiling", "sobol", "map", "sensitivity_map", "planets", "frontier", "shapley")
"""The runs a study can hold, in the order they are evaluated and seeded (a run's seed is child
``RUN_NAMES.index(run)`` of the study's SeedSequence, so adding a run name at the end leaves the
others' samples unchanged)."""

SENSITIVITY_OUTPUTS = tuple(k for k, q in QUANTITIES.items() if q.table == "points")
"""Columns of the points table that ``[sensitivity_map] output`` may name (see
:data:`sfuq.outputs.QUANTITIES`)."""

_GRID_SAMPLERS = tuple(k for k in SAMPLERS if k != "saltelli")
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")


FRONTIER_OTHERS = ("nominal", "priors")
"""What a frontier holds the parameters off its grid at: the paper's nominal values, or a
sample of the study's priors at every grid point."""

FRONTIER_LEVELS = (8.0, 10.0, 11.5, 15.0, 20.0)
"""Default contour levels of a frontier [Earth masses]: 8 (about the mass of the large rocky
planets found so far), Hippke's 10, the paper's 11.5 and two beyond."""

_GRID = "list of numbers, or a grid table"
_MASS_GRID = "each > 0"
_PRESSURE_GRID = "each >= 0"
_MASSES = "Earth masses"
_BAR = "bar"
_KEEP = KeySpec("boolean", "true", "true, false",
                "store every evaluated point as Parquet; false stores only the per-chunk "
                "reductions the report needs")
_REPLICATES = ("8 for sobol and lhs when samples is a multiple of 8 and >= 64, else 1",
               ">= 1, dividing samples")
_OUTPUT_CAP = ("the output's default cap (sfuq.outputs.QUANTITIES); none for an output without "
               "one")

SECTION_KEYS: dict[str, dict[str, KeySpec]] = {
    "": {
        "name": KeySpec("string", "the file's stem", "letters, digits, _ . - (a directory name)",
                        "study name; results go to reports/<name>/"),
        "priors": KeySpec("string", "required", "an existing prior file",
                          "the prior file, relative to the study file's directory"),
        "seed": KeySpec("integer", "required", ">= 0",
                        "seed of the study's SeedSequence: fixes every run bit for bit", "-"),
        "staging": KeySpec("string", '"reliability"', ", ".join(STAGING_RULES),
                           "stage-count rule: n* minimizes m0 R_s^-n with both constraints, or "
                           "m0 with the launch-mass limit only"),
        "ceiling": KeySpec("table", "absent", "see [ceiling]", "per-sample ceiling run"),
        "sobol": KeySpec("table", "absent", "see [sobol]", "Saltelli design for Sobol' indices"),
        "map": KeySpec("table", "absent", "see [map]", "probability-of-spacefaring maps"),
        "sensitivity_map": KeySpec("table", "absent", "see [sensitivity_map]",
                                   "per-cell Sobol' indices on a coarse grid"),
        "planets": KeySpec("table", "absent", "see [planets]",
                           "P(spacefaring) of every planet of a catalog"),
        "frontier": KeySpec("table, or array of tables [[frontier]]", "absent",
                            "see [frontier]", "technology frontiers: the ceiling over a grid of "
                            "two parameters"),
        "shapley": KeySpec("table", "absent", "see [shapley]",
                           "Shapley effects, valid under correlated priors"),
        "execution": KeySpec("table", "all defaults", "see [execution]",
                             "parallelism and chunking (never changes the results)"),
        "analyses": KeySpec("table", "{}", "see [analyses]",
                            "options of the report's analyses"),
    },
    "ceiling": {
        "sampler": KeySpec("string", '"sobol"', ", ".join(_GRID_SAMPLERS),
                           "how the priors are sampled"),
        "samples": KeySpec("integer", "required", ">= 1", "number of parameter samples", "-"),
        "pressures": KeySpec("list of numbers", "required", "non-empty, each >= 0",
                             "surface pressures at which each sample's ceiling is found", _BAR),
        "keep_points": _KEEP,
        "replicates": KeySpec("integer", *_REPLICATES,
                              "independent replicates (scramblings) of the sample; their spread "
                              "gives the error bars", "-"),
    },
    "sobol": {
        "samples": KeySpec("integer", "required", ">= 1 (a power of two)",
                           "base size N; the design has N (D + 2) rows, N (2 D + 2) with "
                           "second order", "-"),
        "second_order": KeySpec("boolean", "false", "true, false",
                                "add the rows for second-order indices"),
        "ceiling_pressures": KeySpec("list of numbers", "the pressures the outputs read ([1.0] "
                                     "with the default outputs)",
                                     "each >= 0; may be empty; each read by an output",
                                     "pressures at which the ceiling of every row is found",
                                     _BAR),
        "points": KeySpec("list of [mass, pressure] pairs", "the points the outputs read ([] "
                          "with the default outputs)",
                          "mass > 0, pressure >= 0; each read by an output",
                          "(planet mass, surface pressure) vehicles solved on every row",
                          f"[{_MASSES}, {_BAR}]"),
        "outputs": KeySpec("array of tables [[sobol.outputs]]",
                           "the default outputs (sfuq.sensitivity.SOBOL_OUTPUTS) at the points "
                           "and ceiling pressures given", "see [[sobol.outputs]]",
                           "the outputs whose indices are computed"),
        "groups": KeySpec("table of name = [parameters]", "{}",
                          "sampled parameters, each in one group at most",
                          "parameters treated as one factor"),
        "keep_points": _KEEP,
    },
    "sobol.outputs": OUTPUT_KEY_SPECS,
    "map": {
        "sampler": KeySpec("string", '"sobol"', ", ".join(_GRID_SAMPLERS),
                           "how the priors are sampled"),
        "samples": KeySpec("integer", "required", ">= 1", "number of parameter samples", "-"),
        "planet_mass": KeySpec(_GRID, "required", _MASS_GRID, "planet masses of the grid",
                               _MASSES),
        "surface_pressure": KeySpec(_GRID, "required", _PRESSURE_GRID,
                                    "surface pressures of the grid", _BAR),
        "keep_points": _KEEP,
        "replicates": KeySpec("integer", *_REPLICATES,
                              "independent replicates (scramblings) of the sample; their spread "
                              "gives the error bars", "-"),
        "crossings": KeySpec("boolean", "true", "true, false",
                             "also find every sample's ceiling and floor at each grid pressure "
                             "(the map's contours are drawn from their quantiles)"),
    },
    "sensitivity_map": {
        "samples": KeySpec("integer", "required", ">= 1 (a power of two)",
                           "base size N of the Saltelli design (first and total order)", "-"),
        "planet_mass": KeySpec(_GRID, "required", _MASS_GRID, "planet masses of the grid",
                               _MASSES),
        "surface_pressure": KeySpec(_GRID, "required", _PRESSURE_GRID,
                                    "surface pressures of the grid", _BAR),
        "output": KeySpec("string, or a table [sensitivity_map.output]", '"engine_demand"',
                          ", ".join(SENSITIVITY_OUTPUTS),
                          "column of the points table analysed in each cell (a table: "
                          "quantity, transform and cap, without log10 and cap here)"),
        "log10": KeySpec("boolean", "true", "true, false; false for feasible and spacefaring",
                         "analyse log10 of the capped output"),
        "cap": KeySpec("number", _OUTPUT_CAP, "> 0",
                       "the output is clipped at min(value, cap) first; inf becomes the cap",
                       "unit of the output"),
        "keep_points": _KEEP,
    },
    "sensitivity_map.output": SENSITIVITY_OUTPUT_KEY_SPECS,
    "planets": {
        "catalog": KeySpec("string", "required", "an existing planet catalog (CSV)",
                           "the catalog, relative to the study file's directory"),
        "samples": KeySpec("integer", "required", ">= 1", "samples per planet", "-"),
        "sampler": KeySpec("string", '"mc"', ", ".join(_GRID_SAMPLERS),
                           "how the priors and the measurements are sampled"),
        "surface_pressure": KeySpec(
            "number, or a table {dist = ..., arguments}", "loguniform on [0.1, 10]",
            ">= 0; dist uniform, loguniform, truncnorm, lognormal, triangular or beta",
            "the surface pressure of every planet, fixed or uncertain", _BAR),
        "sobol": KeySpec("table, true or false", "{samples = 256}", "see [planets.sobol]",
                         "per-planet Sobol' indices (false: none)"),
        "keep_points": _KEEP,
        "replicates": KeySpec("integer", *_REPLICATES,
                              "independent replicates of each planet's sample", "-"),
    },
    "planets.sobol": {
        "samples": KeySpec("integer", "256", ">= 1", "base size N of each planet's design", "-"),
        "output": KeySpec("string", '"engine_demand"', ", ".join(SENSITIVITY_OUTPUTS),
                          "column analysed"),
        "log10": KeySpec("boolean", "true", "true, false", "analyse log10 of the capped output"),
        "cap": KeySpec("number", "1.0e6", "> 0",
                       "the output is clipped at min(value, cap) first; inf becomes the cap",
                       "unit of the output"),
    },
    "frontier": {
        "name": KeySpec("string", '"<x parameter>-<y parameter>"',
                        "letters, digits, _ . -; one per frontier", "the frontier's name"),
        "x": KeySpec("table", "required", "see frontier axes", "the first grid parameter"),
        "y": KeySpec("table", "required", "see frontier axes",
                     "the second grid parameter (another one)"),
        "pressures": KeySpec("list of numbers", "required", "non-empty, each >= 0",
                             "surface pressures at which the ceiling is found", _BAR),
        "others": KeySpec("string", '"nominal"', ", ".join(FRONTIER_OTHERS),
                          "the parameters off the grid: the paper's values, or a sample of "
                          "the study's priors at every grid point"),
        "samples_per_point": KeySpec("integer", "64", '>= 1; only with others = "priors"',
                                     "samples of the other parameters per grid point", "-"),
        "sampler": KeySpec("string", '"sobol"', ", ".join(_GRID_SAMPLERS)
                           + '; only with others = "priors"', "how they are sampled"),
        "levels": KeySpec("list of numbers", str(list(FRONTIER_LEVELS)),
                          "increasing, each > 0", "contour levels of the figure", _MASSES),
    },
    "frontier.axis": {
        "parameter": KeySpec("string", "required", "a model parameter",
                             "the parameter varied along the axis"),
        "start": KeySpec("number", "required without values", "in the parameter's domain",
                         "first value", "unit of the parameter"),
        "stop": KeySpec("number", "required without values", "> start, in the domain",
                        "last value", "unit of the parameter"),
        "num": KeySpec("integer", "required without values", ">= 2", "number of values", "-"),
        "spacing": KeySpec("string", '"linear"', "linear, log", "even steps or even ratios"),
        "values": KeySpec("list of numbers", "absent", "strictly increasing, >= 2, in the domain",
                          "the values themselves, instead of start, stop, num",
                          "unit of the parameter"),
    },
    "shapley": {
        "permutations": KeySpec('integer, or "exact"', "required",
                                '>= 1, or "exact" (all d! orderings, d <= 12)',
                                "random orderings of the sampled parameters", "-"),
        "n_outer": KeySpec("integer", "1", ">= 1", "outer draws per subset of an ordering", "-"),
        "n_inner": KeySpec("integer", "3", ">= 2", "inner (conditional) draws per outer draw",
                           "-"),
        "n_var": KeySpec("integer", "10000", ">= 2", "independent draws for Var(Y)", "-"),
        "ceiling_pressures": KeySpec("list of numbers", "[1.0]", "each >= 0; may be empty",
                                     "pressures at which the ceiling of every row is found",
                                     _BAR),
        "points": KeySpec("list of [mass, pressure] pairs", "[]", "mass > 0, pressure >= 0",
                          "(planet mass, surface pressure) vehicles solved on every row",
                          f"[{_MASSES}, {_BAR}]"),
        "keep_points": _KEEP,
    },
    "execution": {
        "n_jobs": KeySpec("integer", "1", ">= 1, or -1 (all cores)", "parallel workers (loky)",
                          "-"),
        "backend": KeySpec("string", '"loky"', ", ".join(BACKENDS),
                           "local processes or a Dask cluster"),
        "chunk_size": KeySpec("integer", "65536", ">= 1",
                              "model evaluations per chunk (bounds a worker's memory)", "-"),
        "scheduler": KeySpec("string", '""', "empty, or tcp://host:port",
                             "address of a Dask scheduler; implies the dask backend"),
    },
    "grid": {
        "start": KeySpec("number", "required", "finite; > 0 with log spacing", "first value",
                         "Earth masses or bar (those of the grid key)"),
        "stop": KeySpec("number", "required", ">= start", "last value",
                        "Earth masses or bar (those of the grid key)"),
        "num": KeySpec("integer", "required", ">= 1", "number of values", "-"),
        "spacing": KeySpec("string", '"linear"', "linear, log", "even steps or even ratios"),
    },
}
"""Every key each table of a study file accepts: section -> key -> :class:`KeySpec`. ``""`` is
the top level; ``grid`` is the ``{start, stop, num, spacing}`` table that a grid key
(``planet_mass``, ``surface_pressure``) may hold instead of a list, ``frontier.axis`` the table
of a frontier's ``x`` and ``y``, ``planets.sobol`` the table of ``[planets] sobol``, and
``sobol.outputs`` and ``sensitivity_map.output`` the output tables read by :mod:`sfuq.outputs`
(:data:`sfuq.outputs.OUTPUT_KEY_SPECS`, :data:`sfuq.outputs.SENSITIVITY_OUTPUT_KEY_SPECS`). The
readers accept exactly these keys, and the file-format reference is generated from this table."""



def _keys(section: str) -> tuple[str, ...]:
    """The keys a section accepts, in :data:`SECTION_KEYS` order."""
    return tuple(SECTION_KEYS[section])


MAX_GRID_CELLS = 1_000_000
"""Most cells a (planet mass x pressure) grid of a ``[map]`` or ``[sensitivity_map]`` may have
(a 1000 x 1000 map): every sample is solved in every cell within one chunk, so a chunk holds at
least one sample's outputs on the whole grid. Checked before the grid is built."""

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
    """Refuse a study whose sample matrix could not be held (see :data:`MAX_SAMPLE_BYTES`).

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
    d = max(1, study.priors.dimension)
    for name, run in study.runs.items():
        if isinstance(run, FrontierRun):  # its rows are its grids': name the keys that set them
            big = max(run.frontiers, key=lambda f: f.rows)
            factors = _frontier_factors(
                big.key, len(big.x.values), f"{big.key}.x.{_axis_count_key(big.x)}",
                len(big.y.values), f"{big.key}.y.{_axis_count_key(big.y)}",
                big.samples_per_point, big.others)
            others = run.samples - big.rows
            if others:  # the other frontiers' rows
                factors = [(run.samples, "frontier")]
            _check_rows(study.path, factors, d,
                        lower="the frontiers' grids" if others else None)
            continue
        rows = design_rows(run, study.priors.dimension)
        need = rows * (d + getattr(run, "extra_columns", 0)) * 8
        if need > MAX_SAMPLE_BYTES:
            key = "permutations" if isinstance(run, ShapleyRun) else "samples"
            what = getattr(run, key)
            lower = (f"lower {name}.permutations, n_outer, n_inner or n_var"
                     if isinstance(run, ShapleyRun) else f"lower {name}.samples")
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


def _axis_count_key(axis: FrontierAxis) -> str:
    """The key that sets how many values a frontier axis has: ``values`` or ``num``."""
    return "values" if axis.spacing == "list" else "num"


def sha256_file(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@dataclass(frozen=True)
class CeilingRun:
    """Per-sample ceiling: the first infeasible planet mass at each pressure.

    Attributes
    ----------
    sampler : str
        ``mc``, ``lhs`` or ``sobol``.
    samples : int
        Number of parameter samples.
    pressures : tuple of float
        Surface pressures [bar].
    """

    sampler: str
    samples: int
    pressures: tuple[float, ...]
    keep_points: bool = True
    replicates: int = 0

    @property
    def n_replicates(self) -> int:
        """Independent replicates of the sample (0 in the file: the sampler's default,
        :func:`sfuq.sampling.default_replicates`)."""
        return _replicates(self)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return _keep({"sampler": self.sampler, "samples": self.samples,
                      "pressures": list(self.pressures)}, self)


@dataclass(frozen=True)
class SobolRun:
    """Saltelli design for Sobol' indices.

    Attributes
    ----------
    samples : int
        Base size N (a power of two).
    second_order : bool
        Whether the design carries the rows for second-order indices.
    ceiling_pressures : tuple of float
        Pressures at which the ceiling is found on every row [bar].
    points : tuple of (float, float)
        (planet mass [Earth masses], surface pressure [bar]) solved on every row.
    groups : dict of str to tuple of str
        Groups of parameters treated as one factor.
    outputs : tuple of sfuq.sensitivity.OutputSpec
        The outputs analysed (``[[sobol.outputs]]``, see :mod:`sfuq.outputs`); every point and
        ceiling pressure is read by at least one of them.
    """

    samples: int
    second_order: bool = False
    ceiling_pressures: tuple[float, ...] = (1.0,)
    points: tuple[tuple[float, float], ...] = ()
    groups: dict[str, tuple[str, ...]] = field(default_factory=dict)
    keep_points: bool = True
    outputs: tuple = ()

    sampler = "saltelli"

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return _keep({
            "sampler": self.sampler,
            "samples": self.samples,
            "second_order": self.second_order,
            "ceiling_pressures": list(self.ceiling_pressures),
            "points": [list(p) for p in self.points],
            "groups": {k: list(v) for k, v in self.groups.items()},
            "outputs": [spec_config(o) for o in self.outputs],
        }, self)


def _replicates(run) -> int:
    from .sampling import default_replicates

    return run.replicates or default_replicates(run.sampler, run.samples)


def _keep(cfg: dict[str, Any], run) -> dict[str, Any]:
    """A run's configuration with ``keep_points`` recorded when it is not the default, and the
    number of independent replicates of a sampled run when there are several."""
    if not run.keep_points:
        cfg["keep_points"] = False
    if hasattr(run, "replicates") and _replicates(run) > 1:
        cfg["replicates"] = _replicates(run)
    return cfg


def _grid_config(run) -> dict[str, Any]:
    """The sampler, base size and (planet mass x pressure) grid of a gridded run, JSON-ready."""
    return _keep({
        "sampler": run.sampler,
        "samples": run.samples,
        "planet_mass": list(run.planet_mass),
        "surface_pressure": list(run.surface_pressure),
    }, run)


@dataclass(frozen=True)
class MapRun:
    """Probability-of-spacefaring maps on a planet-mass x pressure grid.

    Attributes
    ----------
    sampler : str
        ``mc``, ``lhs`` or ``sobol``.
    samples : int
        Number of parameter samples.
    planet_mass : tuple of float
        Grid of planet masses [Earth masses].
    surface_pressure : tuple of float
        Grid of surface pressures [bar].
    crossings : bool
        Also find every sample's ceiling and floor at each grid pressure (a ceiling search, about
        20 vehicle solutions, per sample and pressure): the map's contours are then drawn from
        their quantiles and the report checks that every solved vehicle is spacefaring exactly
        between floor and ceiling. Default true.
    replicates : int
        Independent replicates (see :class:`CeilingRun`).
    """

    sampler: str
    samples: int
    planet_mass: tuple[float, ...]
    surface_pressure: tuple[float, ...]
    keep_points: bool = True
    replicates: int = 0
    crossings: bool = True

    @property
    def n_replicates(self) -> int:
        """Independent replicates of the sample (see :attr:`CeilingRun.n_replicates`)."""
        return _replicates(self)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        cfg = _grid_config(self)
        if not self.crossings:
            cfg["crossings"] = False
        return cfg


@dataclass(frozen=True)
class SensitivityMapRun:
    """Saltelli design solved in every cell of a coarse (planet mass x pressure) grid.

    The report computes, per cell, the Sobol' indices of ``log10(min(output, cap))`` (or of
    ``min(output, cap)`` with ``log10 = false``) and maps the dominant parameter.

    Attributes
    ----------
    samples : int
        Base size N of the Saltelli design (first order and total order only).
    planet_mass : tuple of float
        Grid of planet masses [Earth masses].
    surface_pressure : tuple of float
        Grid of surface pressures [bar].
    output : str
        Column of the points table analysed, one of :data:`SENSITIVITY_OUTPUTS`, given as
        ``output = "engine_demand"`` (with ``log10`` and ``cap`` beside it) or as a table
        ``[sensitivity_map.output]`` with ``quantity``, ``transform`` (default ``log10``, as
        ``log10 = true``) and ``cap``.
    log10 : bool
        Analyse log10 of the (capped) output.
    cap : float or None
        Upper clip of the output before the log [unit of the output]; ``inf`` (no vehicle
        exists, e.g. staging infeasible) becomes ``cap``. Default per quantity
        (:attr:`sfuq.outputs.Quantity.cap`): 1e6 for the engine demand, ten thousand times
        the clustering limit N_max = 100, above every finite demand up to 20 Earth masses
        under the default priors (at most about 8e4 there); 1e12 kg for the vehicle masses;
        none for quantities that stay finite (an infinite value then leaves its cell
        unanalysed). So in practice only the infinite values are replaced; the report flags a
        cap that clips finite values.
    """

    samples: int
    planet_mass: tuple[float, ...]
    surface_pressure: tuple[float, ...]
    output: str = "engine_demand"
    log10: bool = True
    cap: float | None = 1.0e6
    keep_points: bool = True

    sampler = "saltelli"

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return {
            **_grid_config(self),
            "output": self.output,
            "log10": self.log10,
            "cap": self.cap,
        }


@dataclass(frozen=True)
class FrontierAxis:
    """One axis of a frontier grid.

    Attributes
    ----------
    parameter : str
        A :class:`sfuq.params.Params` field.
    values : tuple of float
        Grid values, increasing [unit of the parameter].
    spacing : str
        ``linear``, ``log`` (from start, stop, num) or ``list`` (given values); sets the axis
        scale of the figure.
    """

    parameter: str
    values: tuple[float, ...]
    spacing: str = "linear"

    def config(self) -> dict[str, Any]:
        return {"parameter": self.parameter, "values": list(self.values),
                "spacing": self.spacing}


@dataclass(frozen=True)
class Frontier:
    """A technology frontier: the ceiling over a grid of two parameters.

    Attributes
    ----------
    name : str
        Name in the tables and figure files.
    x, y : FrontierAxis
        The two grid axes (different parameters).
    pressures : tuple of float
        Surface pressures [bar].
    others : str
        ``nominal`` (every parameter off the grid at the paper's value) or ``priors`` (per grid
        point, ``samples_per_point`` draws of the study's priors for the parameters off the
        grid; the same draws at every point).
    samples_per_point : int
        Draws of the other parameters per grid point (1 for ``nominal``).
    sampler : str
        Sampler of those draws (``mc``, ``lhs`` or ``sobol``).
    levels : tuple of float
        Contour levels [Earth masses], increasing.
    key : str
        Its table as written in the study file (``frontier`` or ``frontier[i]``), for messages.
    """

    name: str
    x: FrontierAxis
    y: FrontierAxis
    pressures: tuple[float, ...]
    others: str = "nominal"
    samples_per_point: int = 1
    sampler: str = "sobol"
    levels: tuple[float, ...] = FRONTIER_LEVELS
    key: str = field(default="frontier", compare=False)

    @property
    def points(self) -> int:
        """Grid points (x values times y values)."""
        return len(self.x.values) * len(self.y.values)

    @property
    def rows(self) -> int:
        """Rows of the sample matrix: grid points times samples per point."""
        return self.points * self.samples_per_point

    def config(self) -> dict[str, Any]:
        cfg = {"name": self.name, "x": self.x.config(), "y": self.y.config(),
               "pressures": list(self.pressures), "others": self.others,
               "levels": list(self.levels)}
        if self.others == "priors":
            cfg.update(samples_per_point=self.samples_per_point, sampler=self.sampler)
        return cfg


@dataclass(frozen=True)
class FrontierRun:
    """The study's frontiers, evaluated together as one run (ceilings only).

    Attributes
    ----------
    frontiers : tuple of Frontier
        In file order; names are unique.
    """

    frontiers: tuple[Frontier, ...]
    keep_points: bool = True

    sampler = "grid"

    @property
    def samples(self) -> int:
        """Rows of the run's sample matrix (every frontier's grid times its samples)."""
        return sum(f.rows for f in self.frontiers)

    @property
    def pressures(self) -> tuple[float, ...]:
        """Every pressure some frontier asks for, increasing [bar] (each row is evaluated at
        all of them)."""
        return tuple(sorted({p for f in self.frontiers for p in f.pressures}))

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return {"sampler": self.sampler, "samples": self.samples,
                "frontiers": [f.config() for f in self.frontiers]}


@dataclass(frozen=True)
class PlanetsRun:
    """Known planets: P(spacefaring) of every planet of a catalog (see :mod:`sfuq.planetrun`).

    Attributes
    ----------
    catalog_file : str
        The catalog as the study names it (relative to the study file).
    catalog : sfuq.catalog.Catalog
        The catalog, read when the study is loaded (its SHA-256 goes to the manifest).
    samples : int
        Rows of the probability sample per planet.
    sampler : str
        ``mc`` (default: independent draws, for which the binomial error and the Wilson
        interval of P(spacefaring) hold), ``lhs`` or ``sobol``.
    surface_pressure : sfuq.planetrun.SurfacePressure
        A number or a distribution [bar]; default log-uniform on 0.1-10 bar.
    sobol : sfuq.planetrun.PlanetSobol or None
        The per-planet Sobol' decomposition (None: ``sobol = false``).
    """

    catalog_file: str
    catalog: Any
    samples: int
    sampler: str = "mc"
    surface_pressure: Any = None
    sobol: Any = None
    keep_points: bool = True
    sampled: tuple[str, ...] = ()
    replicates: int = 0

    extra_columns = 5

    @property
    def n_replicates(self) -> int:
        """Independent replicates of each planet's probability sample (see
        :attr:`CeilingRun.n_replicates`)."""
        return _replicates(self)

    def rows(self, dimension: int) -> int:
        """Rows of the sample matrix (``dimension`` is not needed: the sampled parameters are
        recorded in :attr:`sampled`)."""
        from .planetrun import design_rows as planet_rows

        return planet_rows(self.catalog, self.samples, self.sobol, self.sampled,
                           self.surface_pressure.sampled)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return _keep({
            "catalog": self.catalog_file,
            "catalog_sha256": self.catalog.sha256,
            "sampler": self.sampler,
            "samples": self.samples,
            "surface_pressure": self.surface_pressure.config(),
            "sobol": self.sobol.config() if self.sobol is not None else False,
        }, self)


@dataclass(frozen=True)
class ShapleyRun:
    """Shapley effects (Owen 2014) of the ceiling and point outputs, valid for dependent priors.

    The design (:func:`sfuq.shapley.shapley_design`) is ``n_var`` independent draws of the
    joint prior (for Var(Y)) followed by nested blocks: for each subset J of an ordering,
    ``n_outer`` draws of the parameters outside J, each with ``n_inner`` draws of J from the
    copula's conditional given them (estimator of Song, Nelson and Staum 2016).

    Attributes
    ----------
    permutations : int or "exact"
        Number of random orderings of the parameters, or ``"exact"``: all d! orderings through
        the 2^d - 2 subsets (d <= :data:`sfuq.shapley.EXACT_MAX_DIMENSION`).
    n_outer : int
        Outer draws per subset (>= 1); Song et al. suggest 1 with random orderings.
    n_inner : int
        Inner draws per outer draw (>= 2); Song et al. suggest 3.
    n_var : int
        Independent draws of all parameters for Var(Y) (>= 2).
    ceiling_pressures : tuple of float
        Pressures at which the ceiling is found on every row [bar].
    points : tuple of (float, float)
        (planet mass [Earth masses], surface pressure [bar]) solved on every row.
    """

    permutations: int | str
    n_outer: int = 1
    n_inner: int = 3
    n_var: int = 10_000
    ceiling_pressures: tuple[float, ...] = (1.0,)
    points: tuple[tuple[float, float], ...] = ()
    keep_points: bool = True

    sampler = "shapley"

    @property
    def samples(self) -> int:
        """Independent draws of the joint prior (``n_var``)."""
        return self.n_var

    def rows(self, dimension: int) -> int:
        """Model evaluations of the design for ``dimension`` sampled parameters."""
        from .stats.shapley import shapley_rows

        return shapley_rows(dimension, self.permutations, self.n_outer, self.n_inner,
                            self.n_var)

    def with_samples(self, n: int) -> ShapleyRun:
        """A copy with ``n_var = n`` and, for random orderings, ``n`` orderings (the exact
        variant keeps all of its orderings and ``n_outer``)."""
        perms = self.permutations if self.permutations == "exact" else n
        return dataclasses.replace(self, n_var=max(2, n), permutations=perms)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return _keep({
            "sampler": self.sampler,
            "permutations": self.permutations,
            "n_outer": self.n_outer,
            "n_inner": self.n_inner,
            "n_var": self.n_var,
            "ceiling_pressures": list(self.ceiling_pressures),
            "points": [list(p) for p in self.points],
        }, self)


@dataclass(frozen=True)
class Execution:
    """How to run: parallelism and chunking (does not change the results).

    Attributes
    ----------
    n_jobs : int
        Parallel workers (processes) for the loky backend: k >= 1, or -1 for all cores (the
        convention of :data:`sfuq.conventions.JOBS_RULE`, shared with ``workers`` of
        :func:`sfuq.model.solve`).
    backend : str
        ``loky`` or ``dask``.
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
        ``reliability`` or ``idealized``.
    ceiling, sobol, map, sensitivity_map, planets, frontier, shapley : run or None
        The runs.
    execution : Execution
        Parallelism and chunking.
    analyses : dict
        Options for the analyses (``[analyses]``, keys in :data:`ANALYSIS_OPTIONS`).
    """

    path: Path
    name: str
    priors_path: Path
    priors: PriorSet
    seed: int
    staging: str = "reliability"
    ceiling: CeilingRun | None = None
    sobol: SobolRun | None = None
    map: MapRun | None = None
    sensitivity_map: SensitivityMapRun | None = None
    planets: PlanetsRun | None = None
    frontier: FrontierRun | None = None
    shapley: ShapleyRun | None = None
    execution: Execution = field(default_factory=Execution)
    analyses: dict[str, Any] = field(default_factory=dict)

    @property
    def runs(self) -> dict[str, CeilingRun | SobolRun | MapRun | SensitivityMapRun
                           | PlanetsRun | FrontierRun | ShapleyRun]:
        """The runs present, in :data:`RUN_NAMES` order."""
        return {n: getattr(self, n) for n in RUN_NAMES if getattr(self, n) is not None}

    def with_samples(self, n: int) -> Study:
        """A copy with every run's sample size (the base N for ``sobol``; for ``shapley``
        ``n_var`` and the number of random orderings, see :meth:`ShapleyRun.with_samples`) set
        to ``n``; a frontier run, whose size is its grids', is left as it is."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputFileError(self.path, "samples", f"must be a positive integer, got {n!r}")
        for k, r in self.runs.items():
            if getattr(r, "replicates", 0) and n % r.replicates:
                raise InputFileError(self.path, f"{k}.replicates",
                                     f"{n} samples cannot be split into {r.replicates} equal "
                                     "replicates: give a multiple of replicates")
        changes = {k: (r.with_samples(n) if isinstance(r, ShapleyRun)
                       else dataclasses.replace(r, samples=n))
                   for k, r in self.runs.items() if k != "frontier"}
        out = dataclasses.replace(self, **changes)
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
        if self.priors.overrides:  # sfuq run --set
            cfg["prior_overrides"] = list(self.priors.overrides)
        return cfg


# ---------------------------------------------------------------------------------------------
# Parsing


class _Reader:
    """Typed access to one table of a study file, with errors naming file and key."""

    def __init__(self, path: Path, table: Any, prefix: str, allowed: tuple[str, ...]):
        self.path = path
        self.prefix = prefix
        if not isinstance(table, Mapping):
            raise InputFileError(path, prefix or None, f"expected a table, got {table!r}")
        self.table = table
        unknown = [k for k in table if k not in allowed]
        if unknown:
            raise InputFileError(
                path, self.key(unknown[0]),
                f"unknown key; valid keys{' of [' + prefix + ']' if prefix else ''} are: "
                f"{', '.join(allowed)}",
            )

    def key(self, k: str) -> str:
        return f"{self.prefix}.{k}" if self.prefix else k

    def fail(self, k: str, problem: str):
        raise InputFileError(self.path, self.key(k), problem)

    def has(self, k: str) -> bool:
        return k in self.table

    def get(self, k: str, default: Any = ...):
        if k not in self.table:
            if default is ...:
                self.fail(k, "missing (required)")
            return default
        return self.table[k]

    def integer(self, k: str, default: Any = ..., minimum: int | None = None) -> int:
        v = self.get(k, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(k, f"expected an integer, got {v!r}")
        if minimum is not None and v < minimum:
            self.fail(k, f"must be >= {minimum}, got {v}")
        return v

    def ruled(self, k: str, default: Any = ..., rule: str | None = None):
        """The value of ``k`` checked by ``RULES[rule or k]`` (:data:`sfuq.conventions.RULES`),
        the rule the command-line option of the same name is checked by."""
        spec = RULES[rule or k]
        v = (self.integer(k, default) if spec.kind == "integer"
             else self.number(k, self.get(k, default)))
        problem = spec.problem(v)
        if problem is not None:
            self.fail(k, problem)
        return v

    def boolean(self, k: str, default: Any = ...) -> bool:
        v = self.get(k, default)
        if not isinstance(v, bool):
            self.fail(k, f"expected true or false, got {v!r}")
        return v

    def string(self, k: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        v = self.get(k, default)
        if not isinstance(v, str):
            self.fail(k, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            self.fail(k, f"{v!r} is not one of: {', '.join(choices)}")
        return v

    def number(self, k: str, v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            self.fail(k, f"expected a finite number, got {v!r}")
        return float(v)

    def numbers(self, k: str, default: Any = ..., positive: bool = False,
                allow_empty: bool = False) -> tuple[float, ...]:
        v = self.get(k, default)
        if not isinstance(v, list):
            self.fail(k, f"expected a list of numbers, got {v!r}")
        if not v and not allow_empty:
            self.fail(k, "empty list: give at least one value")
        out = tuple(self.number(k, x) for x in v)
        _check_values(self, k, out, positive)
        return out


def _check_values(r: _Reader, k: str, values, positive: bool) -> None:
    what = "planet mass" if positive else "surface pressure"
    for x in values:
        if positive and not x > 0:
            r.fail(k, f"non-positive {what} {x:g}: masses must be > 0 [Earth masses]")
        if not positive and x < 0:
            r.fail(k, f"negative {what} {x:g}: pressures must be >= 0 [bar]")


def _grid_size(r: _Reader, k: str) -> tuple[int, str]:
    """How many values the grid ``k`` will have, and the key as written that says so
    (``map.planet_mass`` for a list, ``map.planet_mass.num`` for a grid table), read without
    building the grid (0 when the value is malformed: :func:`_grid` says why)."""
    v = r.table.get(k)
    if isinstance(v, list):
        return len(v), r.key(k)
    num = v.get("num") if isinstance(v, Mapping) else None
    if isinstance(num, int) and not isinstance(num, bool):
        return num, f"{r.key(k)}.num"
    return 0, r.key(k)


def _check_cells(r: _Reader, masses: str, pressures: str) -> None:
    """Refuse a (planet mass x pressure) grid of more than :data:`MAX_GRID_CELLS` cells before
    it is built, naming the key of its larger axis as written in the file."""
    (nm, km), (np_, kp) = _grid_size(r, masses), _grid_size(r, pressures)
    cells = max(nm, 1) * max(np_, 1)
    if cells > MAX_GRID_CELLS:
        n, key = (nm, km) if nm >= np_ else (np_, kp)
        raise InputFileError(r.path, key, f"{n} values give a grid of {nm} planet masses x "
                             f"{np_} pressures = {cells} cells, more than the {MAX_GRID_CELLS} "
                             "a grid may have (every sample is solved in every cell of a "
                             "chunk): use fewer values")


def _grid(r: _Reader, k: str, positive: bool) -> tuple[float, ...]:
    """A grid given as a list or as {start, stop, num, spacing}."""
    v = r.get(k)
    if isinstance(v, list):
        return r.numbers(k, positive=positive)
    if not isinstance(v, Mapping):
        r.fail(k, f"expected a list or a table {{start, stop, num, spacing}}, got {v!r}")
    g = _Reader(r.path, v, r.key(k), _keys("grid"))
    start = g.number("start", g.get("start"))
    stop = g.number("stop", g.get("stop"))
    num = g.integer("num")
    if num < 1:
        g.fail("num", f"grid with no points (num = {num}); need num >= 1")
    spacing = g.string("spacing", "linear", choices=("linear", "log"))
    if stop < start:
        g.fail("stop", f"reversed grid: stop = {stop:g} is below start = {start:g}")
    if spacing == "log":
        if not start > 0:
            g.fail("start", f"log spacing needs start > 0, got {start:g}")
        values = np.geomspace(start, stop, num)
    else:
        values = np.linspace(start, stop, num)
    out = tuple(float(x) for x in values)
    _check_values(g, "start", out, positive)
    return out


def _samples(r: _Reader) -> int:
    return r.ruled("samples")


def _parse_ceiling(path: Path, table: Any) -> CeilingRun:
    r = _Reader(path, table, "ceiling", _keys("ceiling"))
    run = CeilingRun(
        sampler=r.string("sampler", "sobol", choices=_GRID_SAMPLERS),
        samples=_samples(r),
        pressures=r.numbers("pressures"),
        keep_points=r.boolean("keep_points", True),
        replicates=r.ruled("replicates") if r.has("replicates") else 0,
    )
    _check_replicates(r, run)
    return run


def _check_replicates(r: _Reader, run) -> None:
    if run.replicates and run.samples % run.replicates:
        r.fail("replicates", f"{run.samples} samples cannot be split into {run.replicates} "
               "equal replicates: samples must be a multiple of replicates")


def _refuse_correlated(path: Path, run: str, priors: PriorSet) -> None:
    """Saltelli designs (and Sobol' indices) are defined for independent inputs only."""
    if priors.correlated:
        pairs = ", ".join(f"{a} ~ {b}" for a, b, r in priors.correlation.pairs if r != 0.0)
        raise InputFileError(
            path, run,
            f"the priors {priors.path.name if priors.path else ''} correlate {pairs}, but a "
            f"Saltelli design and its Sobol' indices assume independent inputs; use a "
            f"[shapley] run (Shapley effects stay valid under dependence), or priors without "
            f"[correlation]",
        )


def _points(r: _Reader) -> list[tuple[float, float]]:
    """``points``: (planet mass [Earth masses], pressure [bar]) pairs of a design run."""
    raw_points = r.get("points", [])
    if not isinstance(raw_points, list):
        r.fail("points", f"expected a list of [planet mass, pressure] pairs, got {raw_points!r}")
    points = []
    for p in raw_points:
        if not (isinstance(p, list) and len(p) == 2):
            r.fail("points", f"expected [planet mass, pressure] pairs, got {p!r}")
        m, pr = r.number("points", p[0]), r.number("points", p[1])
        _check_values(r, "points", (m,), True)
        _check_values(r, "points", (pr,), False)
        points.append((m, pr))
    return points


def _evaluations(r: _Reader) -> tuple[tuple[float, ...], tuple[tuple[float, float], ...]]:
    """``ceiling_pressures`` [bar] and ``points`` ((planet mass [Earth masses], pressure
    [bar]) pairs) of a design run; at least one of them must be non-empty."""
    cps = r.numbers("ceiling_pressures", [1.0], allow_empty=True)
    points = _points(r)
    if not cps and not points:
        r.fail("points", "nothing to evaluate: give ceiling_pressures or points")
    return cps, tuple(points)


def _parse_sobol(path: Path, table: Any, priors: PriorSet) -> SobolRun:
    from .outputs import sobol_outputs_of

    r = _Reader(path, table, "sobol", _keys("sobol"))
    samples = _samples(r)
    second = r.boolean("second_order", False)
    cps = r.numbers("ceiling_pressures", allow_empty=True) if r.has("ceiling_pressures") else None
    points = _points(r)
    outputs, points, cps = sobol_outputs_of(r, r.get("outputs", None),
                                            points if r.has("points") else None,
                                            None if cps is None else list(cps))
    raw_groups = r.get("groups", {})
    if not isinstance(raw_groups, Mapping):
        r.fail("groups", f"expected a table of name = [parameters], got {raw_groups!r}")
    groups: dict[str, tuple[str, ...]] = {}
    seen: dict[str, str] = {}
    for g, members in raw_groups.items():
        key = f"groups.{g}"
        if not isinstance(members, list) or not members or not all(
            isinstance(m, str) for m in members
        ):
            r.fail(key, f"expected a non-empty list of parameter names, got {members!r}")
        for m in members:
            if m not in priors.sampled:
                r.fail(key, f"{m!r} is not a sampled parameter of the priors; sampled: "
                       f"{', '.join(priors.sampled) or '(none)'}")
            if m in seen:
                r.fail(key, f"{m!r} is already in group {seen[m]!r}")
            seen[m] = g
        groups[g] = tuple(members)
    if priors.dimension == 0:
        raise InputFileError(path, "sobol", "the priors sample no parameter: nothing to analyze")
    keep_points = r.boolean("keep_points", True)
    _refuse_correlated(path, "sobol", priors)
    return SobolRun(samples, second, cps, tuple(points), groups, keep_points=keep_points,
                    outputs=outputs)


def _parse_map(path: Path, table: Any) -> MapRun:
    r = _Reader(path, table, "map", _keys("map"))
    _check_cells(r, "planet_mass", "surface_pressure")
    run = MapRun(
        sampler=r.string("sampler", "sobol", choices=_GRID_SAMPLERS),
        samples=_samples(r),
        planet_mass=_grid(r, "planet_mass", positive=True),
        surface_pressure=_grid(r, "surface_pressure", positive=False),
        keep_points=r.boolean("keep_points", True),
        replicates=r.ruled("replicates") if r.has("replicates") else 0,
        crossings=r.boolean("crossings", True),
    )
    _check_replicates(r, run)
    return run


def _parse_sensitivity_map(path: Path, table: Any, priors: PriorSet) -> SensitivityMapRun:
    r = _Reader(path, table, "sensitivity_map", _keys("sensitivity_map"))
    samples = _samples(r)
    _check_cells(r, "planet_mass", "surface_pressure")
    masses = _grid(r, "planet_mass", positive=True)
    pressures = _grid(r, "surface_pressure", positive=False)
    if isinstance(r.get("output", None), Mapping):  # [sensitivity_map.output] table
        for k in ("log10", "cap"):
            if r.has(k):
                r.fail(k, "with an [sensitivity_map.output] table, give transform and cap "
                       "inside it")
        output, log10, cap = parse_sensitivity_output(
            _Reader(path, r.get("output"), "sensitivity_map.output", SENSITIVITY_OUTPUT_KEYS))
    else:
        output = r.string("output", "engine_demand", choices=SENSITIVITY_OUTPUTS)
        log10 = r.boolean("log10", True)
        q = QUANTITIES[output]
        if log10 and q.kind == "boolean":
            r.fail("log10", f"log10 of {output}, which is 0 or 1, is not finite: use "
                   "log10 = false")
        cap = q.cap
        if r.has("cap"):
            cap = r.number("cap", r.get("cap"))
            if not cap > 0:
                r.fail("cap", f"must be > 0 [{q.unit}], got {cap:g}")
    if priors.dimension == 0:
        raise InputFileError(path, "sensitivity_map",
                             "the priors sample no parameter: nothing to analyze")
    keep_points = r.boolean("keep_points", True)
    _refuse_correlated(path, "sensitivity_map", priors)
    return SensitivityMapRun(samples, masses, pressures, output, log10, cap,
                             keep_points=keep_points)


def _parse_planets(path: Path, table: Any, priors: PriorSet) -> PlanetsRun:
    from .catalog import read_catalog
    from .planetrun import DEFAULT_PRESSURE, PlanetSobol, parse_surface_pressure

    r = _Reader(path, table, "planets", _keys("planets"))
    rel = r.string("catalog")
    cpath = resolve_input(path.parent / rel, "catalog", named_by=(path, "planets.catalog", rel))
    catalog = read_catalog(cpath)
    if not catalog.planets:
        r.fail("catalog", f"no planet of {rel} has a usable mass ({len(catalog.skipped)} "
                          f"row(s) skipped, e.g. {catalog.skipped[0].name}: "
                          f"{catalog.skipped[0].reason})" if catalog.skipped else
               f"no planet in {rel}")
    samples = _samples(r)
    sampler = r.string("sampler", "mc", choices=_GRID_SAMPLERS)
    replicates = r.ruled("replicates") if r.has("replicates") else 0

    def fail_pressure(suffix: str, problem: str):
        r.fail("surface_pressure" + suffix, problem)

    pressure = parse_surface_pressure(r.get("surface_pressure", dict(DEFAULT_PRESSURE)),
                                      fail_pressure)
    raw = r.get("sobol", {})
    sobol = None
    if raw is True:
        raw = {}
    if raw is not False:
        if not isinstance(raw, Mapping):
            r.fail("sobol", f"expected a table {{samples = N, ...}} or false, got {raw!r}")
        s = _Reader(path, raw, "planets.sobol", _keys("planets.sobol"))
        output = s.string("output", "engine_demand", choices=SENSITIVITY_OUTPUTS)
        cap = s.number("cap", s.get("cap", 1.0e6))
        if not cap > 0:
            s.fail("cap", f"must be > 0 [unit of {output}], got {cap:g}")
        sobol = PlanetSobol(samples=s.integer("samples", 256, minimum=1), output=output,
                            log10=s.boolean("log10", True), cap=cap)
        if priors.correlated:
            pairs = ", ".join(f"{a} ~ {b}" for a, b, c in priors.correlation.pairs if c != 0.0)
            r.fail("sobol", f"the priors correlate {pairs}, but a Saltelli design and its "
                            "Sobol' indices assume independent inputs: set planets.sobol = "
                            "false (the probabilities do not need it), or use priors without "
                            "[correlation]")
    run = PlanetsRun(catalog_file=rel, catalog=catalog, samples=samples, sampler=sampler,
                     surface_pressure=pressure, sobol=sobol,
                     keep_points=r.boolean("keep_points", True), sampled=priors.sampled,
                     replicates=replicates)
    _check_replicates(r, run)
    return run


class _AxisPlan(NamedTuple):
    """A frontier axis read but not yet built: its parameter, how many values it will have,
    the key as written that says so (``frontier.x.num`` or ``frontier.x.values``), and the
    function that builds it (after the grid's size is checked)."""

    parameter: str
    count: int
    key: str
    build: Callable[[], FrontierAxis]


def _axis(path: Path, key: str, v: Any) -> _AxisPlan:
    """One frontier axis: {parameter, start, stop, num, spacing} or {parameter, values}."""
    from .params import PARAMETERS

    if not isinstance(v, Mapping):
        raise InputFileError(path, key, "expected a table {parameter, start, stop, num, "
                             f"spacing}} or {{parameter, values}}, got {v!r}")
    a = _Reader(path, v, key, _keys("frontier.axis"))
    name = a.string("parameter")
    if name not in PARAMETERS:
        a.fail("parameter", f"{name!r} is not a model parameter; valid: "
               f"{', '.join(PARAMETERS)}")
    spec = PARAMETERS[name]
    if a.has("values"):
        extra = [k for k in ("start", "stop", "num", "spacing") if a.has(k)]
        if extra:
            a.fail(extra[0], "give either values or start, stop, num (and spacing), not both")
        raw = a.get("values")
        if not isinstance(raw, list) or not raw:
            a.fail("values", f"expected a non-empty list of numbers, got {raw!r}")
        given = [a.number("values", x) for x in raw]
        if any(b <= c for c, b in zip(given, given[1:], strict=False)):
            a.fail("values", f"must increase strictly, got {given}")
        spacing, count = "list", len(given)
    else:
        start = a.number("start", a.get("start"))
        stop = a.number("stop", a.get("stop"))
        count = a.integer("num", minimum=2)
        spacing = a.string("spacing", "linear", choices=("linear", "log"))
        if not stop > start:
            a.fail("stop", f"must exceed start = {start:g}, got {stop:g}")
        if spacing == "log" and not start > 0:
            a.fail("start", f"log spacing needs start > 0, got {start:g}")

    def build() -> FrontierAxis:
        values = given if spacing == "list" else (
            np.geomspace(start, stop, count) if spacing == "log"
            else np.linspace(start, stop, count)).tolist()
        bad = [x for x in values if not spec.contains(np.array(x))]
        if bad:
            where = "values" if spacing == "list" else (
                "start" if bad[0] == values[0] else "stop")
            a.fail(where, f"{bad[0]:g} is outside the domain of {name}, {spec.domain}"
                   f"{' (integers)' if spec.integer else ''} [{spec.unit}]")
        if len(values) < 2:
            a.fail("values", "a frontier axis needs at least two values")
        return FrontierAxis(name, tuple(float(x) for x in values), spacing)

    return _AxisPlan(name, count, a.key("values" if spacing == "list" else "num"), build)


def _frontier_factors(prefix: str, nx: int, x_key: str, ny: int, y_key: str,
                      spp: int, others: str) -> list[tuple[int, str]]:
    """The factors of a frontier's rows (values on x, on y, samples per point), each with the
    key as written in the file that sets it."""
    factors = [(nx, x_key), (ny, y_key)]
    if others == "priors":
        factors.append((spp, f"{prefix}.samples_per_point"))
    return factors


def _check_rows(path: Path, factors: list[tuple[int, str]], columns: int,
                lower: str | None = None) -> None:
    """Refuse a sample matrix of ``prod(factors)`` rows x ``columns`` values above
    :data:`MAX_SAMPLE_BYTES`, naming the key as written of its largest factor (``factors``:
    (count, key) pairs)."""
    rows = math.prod(n for n, _ in factors)
    need = rows * columns * 8
    if need <= MAX_SAMPLE_BYTES:
        return
    key = max(factors, key=lambda f: f[0])[1]
    shown = " x ".join(f"{m} ({k})" for m, k in factors)
    raise InputFileError(
        path, key, f"a sample matrix of {shown} = {rows} rows x {columns} values, "
        f"which needs {_human(need)} (about {_human(3 * need)} while it is drawn and stored); "
        f"the limit is {_human(MAX_SAMPLE_BYTES)}: lower {lower or key} or split the study "
        "into several")


def _parse_frontier(path: Path, table: Any, priors: PriorSet) -> FrontierRun:
    """``[frontier]`` (one frontier) or ``[[frontier]]`` (several)."""
    tables = table if isinstance(table, list) else [table]
    if not tables:
        raise InputFileError(path, "frontier", "empty list: give at least one frontier")
    frontiers: list[Frontier] = []
    for i, t in enumerate(tables):
        prefix = "frontier" if not isinstance(table, list) else f"frontier[{i}]"
        r = _Reader(path, t, prefix, _keys("frontier"))
        xp = _axis(path, r.key("x"), r.get("x"))
        yp = _axis(path, r.key("y"), r.get("y"))
        if xp.parameter == yp.parameter:
            r.fail("y", f"x and y are both {xp.parameter!r}: give two different parameters")
        name = r.string("name", f"{xp.parameter}-{yp.parameter}")
        if not _NAME_RE.match(name):
            r.fail("name", f"{name!r} is not usable in a file name (letters, digits, _ . -)")
        if any(f.name == name for f in frontiers):
            r.fail("name", f"{name!r} names two frontiers: give each its own name")
        pressures = r.numbers("pressures")
        others = r.string("others", "nominal", choices=FRONTIER_OTHERS)
        if others == "priors":
            spp = r.integer("samples_per_point", 64, minimum=1)
            sampler = r.string("sampler", "sobol", choices=_GRID_SAMPLERS)
            _refuse_grid_correlations(r, priors, (xp.parameter, yp.parameter))
        else:
            for k in ("samples_per_point", "sampler"):
                if r.has(k):
                    r.fail(k, 'only with others = "priors" (the nominal frontier has one '
                           "point per grid point)")
            spp, sampler = 1, "sobol"
        # the grid's size before anything of that size exists
        _check_rows(path, _frontier_factors(prefix, xp.count, xp.key, yp.count,
                                                        yp.key, spp, others),
                    max(1, priors.dimension))
        x, y = xp.build(), yp.build()
        levels = r.numbers("levels", list(FRONTIER_LEVELS), positive=True)
        if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            r.fail("levels", f"must increase strictly, got {list(levels)} [Earth masses]")
        frontiers.append(Frontier(name, x, y, pressures, others, spp, sampler, levels,
                                  key=prefix))
    return FrontierRun(tuple(frontiers))


def _refuse_grid_correlations(r: _Reader, priors: PriorSet, grid: tuple[str, str]) -> None:
    """A frontier draws the parameters off its grid from their joint prior, which leaves out
    their dependence on the grid's parameters: refuse priors that correlate the two."""
    if priors.correlation is None:
        return
    pairs = [f"{a} ~ {b}" for a, b, rho in priors.correlation.pairs
             if rho != 0.0 and ((a in grid) != (b in grid))]
    if pairs:
        r.fail("others", f"the priors correlate {', '.join(pairs)}: a grid parameter with one "
               "the frontier draws, which would need draws conditional on every grid point; "
               'use others = "nominal" or priors without those pairs')
ANALYSIS_OPTIONS: tuple[tuple[str, str, str], ...] = (
    ("n_boot", RULES["n_boot"].allowed,
     "bootstrap resamples of the ceiling quantiles (default 1000)"),
    ("num_resamples", RULES["num_resamples"].allowed,
     "bootstrap resamples of the Sobol' confidence half-widths (default 100)"),
    ("conf_level", RULES["conf_level"].allowed,
     "confidence level of every interval (default 0.95)"),
    ("convergence_target", RULES["convergence_target"].allowed,
     "Sobol' half-width the convergence check asks for (default 0.05)"),
    ("ceiling_clip", RULES["ceiling_clip"].allowed,
     "value of a censored ceiling in the Sobol' analysis [Earth masses] (default: the upper "
     "bound of the ceiling search)"),
    ("sobol_nonfinite", "a table of output name = \"error\" or \"clip:<number>\"",
     "non-finite rule per Sobol' output, overriding the output's own"),
)
"""The keys ``[analyses]`` accepts besides those of the regional sensitivity
(:data:`sfuq.analyses.regional.OPTIONS`): (key, allowed values, meaning). The numeric ones are
checked by :data:`sfuq.conventions.RULES`, as their command-line options are."""


def analysis_options() -> tuple[tuple[str, str, str], ...]:
    """Every key ``[analyses]`` accepts: :data:`ANALYSIS_OPTIONS` and the regional
    sensitivity's, as (key, allowed values, meaning)."""
    from .analyses.regional import OPTIONS

    return ANALYSIS_OPTIONS + tuple(OPTIONS)


def _parse_analyses(path: Path, table: Any, sobol: SobolRun | None) -> dict[str, Any]:
    from .analyses.regional import check_options

    allowed = {k: a for k, a, _ in analysis_options()}
    unknown = [k for k in table if k not in allowed] if isinstance(table, Mapping) else []
    if unknown:
        raise InputFileError(path, f"analyses.{unknown[0]}", "unknown key; valid keys of "
                             "[analyses] are: " + ", ".join(f"{k} ({a})"
                                                            for k, a in allowed.items()))
    r = _Reader(path, table, "analyses", tuple(allowed))
    check_options(path, table)  # the regional sensitivity's keys, kept as given
    general = {k for k, _, _ in ANALYSIS_OPTIONS}
    out: dict[str, Any] = {k: v for k, v in table.items() if k not in general}
    for k in ("n_boot", "num_resamples", "conf_level", "convergence_target", "ceiling_clip"):
        if r.has(k):
            out[k] = r.ruled(k)
    if r.has("sobol_nonfinite"):
        raw = r.get("sobol_nonfinite")
        if not isinstance(raw, Mapping):
            r.fail("sobol_nonfinite", f"expected {allowed['sobol_nonfinite']}, got {raw!r}")
        names = [o.name for o in sobol.outputs] if sobol is not None else []
        rules = {}
        for name, rule in raw.items():
            key = f"sobol_nonfinite.{name}"
            if name not in names:
                r.fail(key, "not an output of the [sobol] run; its outputs are: "
                       + (", ".join(names) or "(no [sobol] run)"))
            ok = isinstance(rule, str) and (rule == "error" or (
                rule.startswith("clip:") and _finite_number(rule[5:])))
            if not ok:
                r.fail(key, f"expected \"error\" or \"clip:<number>\", got {rule!r}")
            rules[name] = rule
        out["sobol_nonfinite"] = rules
    return out


def _finite_number(text: str) -> bool:
    try:
        return math.isfinite(float(text))
    except ValueError:
        return False


def _parse_shapley(path: Path, table: Any, priors: PriorSet) -> ShapleyRun:
    from .stats.shapley import EXACT_MAX_DIMENSION

    r = _Reader(path, table, "shapley", _keys("shapley"))
    perms = r.get("permutations")
    d = priors.dimension
    if perms == "exact":
        if d > EXACT_MAX_DIMENSION:
            r.fail("permutations",
                   f"'exact' costs all 2^d - 2 = {2**d - 2} subsets of the d = {d} sampled "
                   f"parameters (allowed for d <= {EXACT_MAX_DIMENSION}); give a number of "
                   "random orderings (an integer >= 1) instead")
    elif isinstance(perms, bool) or not isinstance(perms, int) or perms < 1:
        r.fail("permutations",
               f"expected a number of random orderings (an integer >= 1) or \"exact\", got "
               f"{perms!r}")
    n_outer = r.integer("n_outer", 1, minimum=1)
    n_inner = r.integer("n_inner", 3, minimum=2)
    n_var = r.integer("n_var", 10_000, minimum=2)
    cps, points = _evaluations(r)
    if d == 0:
        raise InputFileError(path, "shapley", "the priors sample no parameter: nothing to "
                             "analyze")
    keep_points = r.boolean("keep_points", True)
    return ShapleyRun(perms, n_outer, n_inner, n_var, cps, points, keep_points=keep_points)


def _parse_execution(path: Path, table: Any) -> Execution:
    r = _Reader(path, table, "execution", _keys("execution"))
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
    r = _Reader(path, data, "", _keys(""))
    name = r.string("name", path.stem)
    if not _NAME_RE.match(name):
        r.fail("name", f"{name!r} is not usable as a directory name (letters, digits, _ . -)")
    seed = r.ruled("seed")
    staging = r.string("staging", "reliability", choices=STAGING_RULES)
    priors_rel = r.string("priors")
    priors_path = resolve_input(path.parent / priors_rel, "prior file",
                                named_by=(path, "priors", priors_rel))
    priors = load_priors(priors_path, prior_overrides)
    if not any(k in data for k in RUN_NAMES):
        raise InputFileError(
            path, None, "no runs: give at least one of the tables [ceiling], [sobol], [map], "
            "[sensitivity_map], [planets], [frontier], [shapley]"
        )
    sobol = _parse_sobol(path, data["sobol"], priors) if "sobol" in data else None
    analyses = _parse_analyses(path, r.get("analyses", {}), sobol)
    study = Study(
        path=path,
        name=name,
        priors_path=priors_path,
        priors=priors,
        seed=seed,
        staging=staging,
        ceiling=_parse_ceiling(path, data["ceiling"]) if "ceiling" in data else None,
        sobol=sobol,
        map=_parse_map(path, data["map"]) if "map" in data else None,
        sensitivity_map=(_parse_sensitivity_map(path, data["sensitivity_map"], priors)
                         if "sensitivity_map" in data else None),
        planets=_parse_planets(path, data["planets"], priors) if "planets" in data else None,
        frontier=_parse_frontier(path, data["frontier"], priors) if "frontier" in data else None,
        shapley=_parse_shapley(path, data["shapley"], priors) if "shapley" in data else None,
        execution=_parse_execution(path, data.get("execution", {})),
        analyses=dict(analyses),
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
