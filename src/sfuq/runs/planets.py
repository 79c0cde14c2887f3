"""The known-planets run (``[planets]`` of a study): its sample matrix and its evaluation.

A ``[planets]`` run computes, for every planet of a catalog (:func:`sfuq.catalog.read_catalog`),
the probability that it is spacefaring with its measurement errors and the model's uncertain
parameters propagated together. Unlike the map, whose planet masses are a fixed grid, every row
of this run has its own planet: its mass and radius are drawn from the planet's published errors
(:func:`sfuq.measurements.sample_planet`) and its surface pressure, unknown for every catalog
planet, from the study's ``surface_pressure`` (a number [bar], or a distribution: by default
log-uniform on 0.1-10 bar).

The sample matrix has one block of rows per planet, in catalog order:

* the **probability sample**: ``samples`` rows of the run's sampler (``mc``, ``lhs`` or
  ``sobol``) over d + 4 unit-cube columns: the d sampled model parameters (through the priors'
  Gaussian copula when they are correlated), then the planet's three measurement columns
  (:data:`sfuq.measurements.MEASUREMENT_COLUMNS`: mass, radius, cos i) and the pressure. The
  four extra columns are drawn whether or not the planet uses them, so a planet's parameter
  draws do not depend on its errors. With R replicates (a QMC sampler, see
  :func:`sfuq.sampling.default_replicates`) the block is R independent samples of
  samples / R rows, drawn from the R children of the planet's generator, whose spread gives
  the error bars;
* after the probability samples of all planets, the **Sobol' design** of each planet (unless
  ``sobol = false``): a Saltelli design with base size N over the planet's uncertain inputs in
  up to three groups (:func:`sobol_groups`): ``planet`` (the measurement columns that change its
  draws, :func:`sfuq.measurements.uncertain_columns`), ``pressure`` (when it is a distribution)
  and ``technology`` (every sampled model parameter, including the mass-radius exponent). A
  planet with fewer than two uncertain groups needs no design: its one group carries all of the
  variance (Earth and Mars, which have no errors, under a fixed pressure), or nothing varies.

Planet k draws its probability sample from child k of the run's first child generator and its
Sobol' design from child k of the second, so the probability sample does not depend on the
Sobol' options. The draws are made once, before anything is evaluated, and chunks only slice
the matrix (bit-identical results for any number of workers).

Composition and radius (``[planets] composition`` and ``radius``). A draw (mass, radius) is
*rocky* when its radius is at or below that of a pure-silicate planet of its mass
(:func:`sfuq.massradius.is_rocky`, Zeng et al. 2016): a larger radius needs volatiles (water,
hydrogen) and is the top of an envelope, not a surface. Under ``composition = "rocky"`` (the
default) such a draw is not spacefaring, whatever the vehicle, and its binding constraint is
``composition``; ``"any"`` keeps the model's verdict (the radius is the launch surface whatever
the density). A planet without a measured radius gets one drawn at each drawn mass from the
probabilistic relation of Chen & Kipping (2017) with its intrinsic scatter (``radius =
"relation"``, the default: the uniform of the radius column is the relation's quantile, so the
radius joins the planet's Sobol' group), or the model's R = R_E mu^beta (``"model"``: no radius
is drawn, and such a draw is rocky by assumption). The composition is applied by the analysis
(:mod:`sfuq.analyses.planets`), so the stored rows are those of either composition.

Columns of the sample matrix: the sampled parameters [their units], then :data:`ROW_COLUMNS`:
``pl_index`` (row of the catalog's usable planets, 0-based), ``design`` (:data:`DESIGNS`),
``planet_mass`` [Earth masses], ``measured_radius`` [Earth radii: measured, or drawn from the
relation; NaN: the model's R = R_E mu^beta] and ``surface_pressure`` [bar].

The evaluated table ``planets`` (:func:`evaluate_rows`) holds, per row: ``sample``,
``pl_index``, ``pl_name``, ``design``, ``planet_mass`` [Earth masses], ``planet_radius`` (the
radius used [Earth radii]: the measured one, one drawn from the relation, or mu^beta),
``radius_measured`` (a radius was given, measured or drawn, not mu^beta),
``surface_pressure`` [bar], the sampled parameters, the point outputs of
:data:`sfuq.columns.POINT_OUTPUTS` (missing where no vehicle exists, see
:func:`sfuq.columns.point_columns`) and ``geophysics`` (the geophysical screen, Ra >= 1e6 and
Rm >= 50, :func:`sfuq.geophysics.geophysics_plausible`; spacefaring = feasible and geophysics,
the model's verdict before the composition screen) and ``rocky`` (the composition screen).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from ..catalog import Planet as CatalogPlanet
from ..catalog import read_catalog
from ..columns import point_columns
from ..conventions import BINDING_NAMES, KeySpec
from ..errors import SfuqError
from ..geophysics import geophysics_plausible
from ..inputfiles import resolve_input
from ..massradius import is_rocky, silicate_radius
from ..measurements import (
    MEASUREMENT_COLUMNS,
    RADIUS_RULES,
    Measurement,
    sample_planet,
    uncertain_columns,
)
from ..priors import DISTRIBUTIONS, check_args, freeze, support
from ..priors.copula import iman_conover
from ..reader import TableReader
from ..sampling import (
    UNIT_SAMPLERS,
    SaltelliDesign,
    choice_codes,
    spawn,
    unit_mc,
    unit_saltelli,
)
from ..stats.intervals import probability_interval
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    GRID_SAMPLERS,
    KEEP_POINTS,
    REPLICATES,
    SENSITIVITY_OUTPUTS,
    check_replicates,
    keep,
    model_factors,
    replicates,
    sampled_info,
    samples,
    with_model,
)

if TYPE_CHECKING:  # pragma: no cover
    from ..catalog import Catalog, Planet
    from ..priors import PriorSet

__all__ = ["ROW_COLUMNS", "DESIGNS", "SOBOL_GROUPS", "COMPOSITIONS", "radius_source",
           "DEFAULT_PRESSURE", "PRESSURE_DISTRIBUTIONS",
           "SurfacePressure", "PlanetSobol", "parse_surface_pressure", "sobol_groups",
           "design_rows", "plan", "evaluate_rows", "measured_planet", "format_measured",
           "nominal_verdict", "format_nominal",
           "KEYS", "SOBOL_KEYS", "PlanetsKind",
           "PlanetsRun"]

ROW_COLUMNS = ("pl_index", "design", "planet_mass", "measured_radius", "surface_pressure")
"""Columns of the run's sample matrix after the sampled parameters."""
DESIGNS = {0: "sample", 1: "sobol"}
"""Codes of the ``design`` column: a row of the probability sample or of a Sobol' design."""
SOBOL_GROUPS = ("planet", "pressure", "technology")
"""The factors of a planet's Sobol' decomposition, in design order."""
COMPOSITIONS = ("rocky", "any")
"""``[planets] composition``: ``rocky`` (a draw whose radius is above the pure-silicate radius
of its mass has no solid surface there and is not spacefaring) or ``any`` (the radius is the
launch surface whatever the density)."""
DEFAULT_PRESSURE = {"dist": "loguniform", "low": 0.1, "high": 10.0}
"""Surface pressure when the study gives none [bar]: log-uniform on 0.1-10 bar."""
PRESSURE_DISTRIBUTIONS = ("uniform", "loguniform", "truncnorm", "lognormal", "triangular",
                          "beta")
"""Families of :data:`sfuq.priors.DISTRIBUTIONS` a surface pressure may follow (every one whose
support can lie in [0, inf); ``normal`` cannot)."""
_UNIT_COLUMNS = (*MEASUREMENT_COLUMNS, "surface_pressure")
"""The unit-cube columns of a planet after the model parameters."""


# ---------------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class SurfacePressure:
    """The surface pressure of every catalog planet: a number or a distribution [bar].

    Attributes
    ----------
    dist : str
        ``fixed`` or one of :data:`PRESSURE_DISTRIBUTIONS`.
    args : dict
        Its arguments [bar, except shape arguments], as for a prior (:mod:`sfuq.priors`).
    """

    dist: str
    args: dict[str, float]
    _frozen: Any = field(default=None, repr=False, compare=False)

    @property
    def sampled(self) -> bool:
        """Whether the pressure is drawn (not a fixed number)."""
        return self.dist != "fixed"

    def ppf(self, u) -> np.ndarray:
        """Pressures [bar] at uniforms ``u`` (clipped into (0, 1) as the priors do)."""
        u = np.clip(np.asarray(u, dtype=float), 2.0**-53, 1.0 - 2.0**-53)
        if not self.sampled:
            return np.full(u.shape, float(self.args["value"]))
        return np.maximum(np.asarray(self._frozen.ppf(u), dtype=float), 0.0)

    def quantile(self, q) -> np.ndarray:
        """Quantiles [bar] at probabilities ``q``."""
        return self.ppf(q)

    def describe(self) -> str:
        """E.g. ``loguniform(low=0.1, high=10) bar`` or ``1 bar``."""
        if not self.sampled:
            return f"{self.args['value']:g} bar"
        return f"{self.dist}({', '.join(f'{k}={v:g}' for k, v in self.args.items())}) bar"

    def config(self) -> float | dict[str, Any]:
        """JSON-ready: the number [bar], or ``{"dist": ..., <arguments>}``."""
        if not self.sampled:
            return float(self.args["value"])
        return {"dist": self.dist, **{k: float(v) for k, v in self.args.items()}}


def parse_surface_pressure(value: Any, fail) -> SurfacePressure:
    """A :class:`SurfacePressure` from a study's ``surface_pressure`` value.

    Parameters
    ----------
    value : number or mapping
        A pressure >= 0 [bar], or a table ``{dist = ..., <arguments>}`` with a family of
        :data:`PRESSURE_DISTRIBUTIONS` and its arguments (as in a prior file) [bar].
    fail : callable
        ``fail(key_suffix, problem)`` raises the caller's one-line error (the suffix is ``""``
        or ``".<argument>"``).
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, Mapping)):
        fail("", f"expected a pressure [bar] or a table {{dist = ..., ...}}, got {value!r}")
    if not isinstance(value, Mapping):
        x = float(value)
        if not (math.isfinite(x) and x >= 0.0):
            fail("", f"must be a finite pressure >= 0 [bar], got {value!r}")
        return SurfacePressure("fixed", {"value": x})
    dist = value.get("dist")
    if dist not in PRESSURE_DISTRIBUTIONS:
        fail(".dist", f"{dist!r} is not one of: {', '.join(PRESSURE_DISTRIBUTIONS)} (or give "
                      "a number [bar])")
    names = DISTRIBUTIONS[dist].args
    unknown = [k for k in value if k not in ("dist", *names)]
    if unknown:
        fail(f".{unknown[0]}", f"unknown argument; {dist} takes exactly: {', '.join(names)}")
    args: dict[str, float] = {}
    for k in names:
        if k not in value:
            fail(f".{k}", f"missing (required by {dist}: {', '.join(names)})")
        v = value[k]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            fail(f".{k}", f"expected a number [bar], got {v!r}")
        args[k] = float(v)
    problem = check_args(dist, args)
    if problem:
        fail("", problem)
    low, high, _, _ = support(dist, args)
    if low < 0.0:
        fail("", f"the support [{low:g}, {high:g}] of {dist} leaves [0, inf) [bar]: a surface "
                 "pressure is >= 0")
    return SurfacePressure(dist, args, freeze(dist, args))


@dataclass(frozen=True)
class PlanetSobol:
    """The Sobol' decomposition of each planet's uncertainty (``[planets] sobol``).

    Attributes
    ----------
    samples : int
        Base size N of each planet's Saltelli design (first and total order); a power of two.
    output : str
        The column analysed, one of :data:`sfuq.study.SENSITIVITY_OUTPUTS`.
    log10 : bool
        Analyse log10 of the (capped) output.
    cap : float
        Upper clip of the output before the log [unit of the output]: inf (no vehicle exists)
        becomes the cap (see :class:`sfuq.study.SensitivityMapRun`).
    """

    samples: int = 256
    output: str = "engine_demand"
    log10: bool = True
    cap: float = 1.0e6

    def config(self) -> dict[str, Any]:
        """JSON-ready description."""
        return {"samples": self.samples, "output": self.output, "log10": self.log10,
                "cap": self.cap}


def sobol_groups(planet: Planet, sampled: tuple[str, ...], pressure_sampled: bool,
                 radius_rule: str = "model") -> dict[str, tuple[str, ...]]:
    """The non-empty groups of a planet's Sobol' decomposition, in :data:`SOBOL_GROUPS` order.

    Returns
    -------
    dict of str to tuple of str
        ``planet``: the planet's uncertain measurement columns (mass, radius, inclination;
        the radius of a planet without one under ``radius_rule = "relation"``, whose draw is
        the relation's scatter);
        ``pressure``: ``("surface_pressure",)`` when it is drawn; ``technology``: the sampled
        model parameters (``sampled``, which for a run with uncertain model choices also holds
        their ``model_<choice>`` columns). Empty groups are left out.
    """
    groups = {"planet": tuple(uncertain_columns(planet, radius_rule)),
              "pressure": ("surface_pressure",) if pressure_sampled else (),
              "technology": tuple(sampled)}
    return {g: m for g, m in groups.items() if m}


def design_rows(catalog: Catalog, samples: int, sobol: PlanetSobol | None,
                sampled: tuple[str, ...], pressure_sampled: bool,
                radius_rule: str = "model") -> int:
    """Rows of the run's sample matrix: ``samples`` per planet plus N (D + 2) per planet with
    D >= 2 uncertain groups."""
    rows = len(catalog.planets) * int(samples)
    if sobol is not None:
        for p in catalog.planets:
            d = len(sobol_groups(p, sampled, pressure_sampled, radius_rule))
            if d >= 2:
                rows += sobol.samples * (d + 2)
    return rows


# ---------------------------------------------------------------------------------------------
# The sample matrix


def _unit_params(priors: PriorSet, unit: np.ndarray, sampler: str, rng) -> np.ndarray:
    """Parameter columns of a probability sample: through the copula for correlated priors
    (Iman-Conover reordering after a Latin hypercube, as :mod:`sfuq.sampling` does)."""
    if not priors.correlated:
        return unit
    if sampler == "lhs":
        return iman_conover(unit, priors.correlation_matrix, rng)
    return priors.copula().unit_to_unit(unit)


def _values(priors: PriorSet, planet: Planet, pressure: SurfacePressure, index: int, design: int,
            u_params: np.ndarray, u_planet: np.ndarray, radius_rule: str = "model",
            u_factors: np.ndarray | None = None, factors=()) -> np.ndarray:
    """Rows of the sample matrix from unit-cube points: parameters, then :data:`ROW_COLUMNS`,
    then the codes of the uncertain model choices (``factors``: (column, weights) each, drawn
    from the columns of ``u_factors``)."""
    n = u_planet.shape[0]
    params = priors.ppf(u_params) if priors.dimension else np.empty((n, 0))
    mass, radius = sample_planet(planet, u_planet[:, :len(MEASUREMENT_COLUMNS)], radius_rule)
    p = pressure.ppf(u_planet[:, len(MEASUREMENT_COLUMNS)])
    codes = [choice_codes(u_factors[:, j], w).astype(float) for j, (_, w) in enumerate(factors)]
    return np.column_stack([params, np.full(n, float(index)), np.full(n, float(design)), mass,
                            radius, p, *codes])


def _measurement(m) -> list[float] | None:
    return None if m is None else [m.value, m.err_plus, m.err_minus]


def radius_source(planet: Planet, radius_rule: str = "model") -> str:
    """Where a planet's radius comes from: ``measured``, ``relation`` (drawn from Chen &
    Kipping 2017) or ``model`` (R = R_E mu^beta)."""
    if planet.radius is not None:
        return "measured"
    return "relation" if radius_rule == "relation" else "model"


def planet_record(planet: Planet, index: int, radius_rule: str = "model") -> dict[str, Any]:
    """What the report needs of a planet, JSON-ready (stored in the manifest's run record):
    index, name, line, mass and radius as [value, err_plus, err_minus] [Earth masses, Earth
    radii] (radius None: none measured), ``radius_source`` (:func:`radius_source`),
    provenance, flags and reference."""
    return {
        "index": index, "name": planet.name, "line": planet.line,
        "mass": _measurement(planet.mass), "mass_provenance": planet.mass_provenance,
        "minimum_mass": planet.minimum_mass, "radius": _measurement(planet.radius),
        "flags": list(planet.flags), "volatile_rich": planet.volatile_rich,
        "low_density_probability": planet.low_density_probability,
        "reference": planet.reference,
        "uncertain": list(uncertain_columns(planet, radius_rule)),
        "radius_source": radius_source(planet, radius_rule),
    }


def plan(priors: PriorSet, run, rng: np.random.Generator, factors=()
         ) -> tuple[np.ndarray, list[str], dict]:
    """Draw the whole sample matrix of a ``[planets]`` run.

    Parameters
    ----------
    priors : PriorSet
        The study's priors.
    run : PlanetsRun
        The run.
    rng : numpy.random.Generator
        The run's generator (its child of the study's SeedSequence).
    factors : sequence of (str, sequence of float)
        The uncertain model choices (column ``model_<choice>``, weights): each one more
        unit-cube column of the probability samples, after the planet's; in the Sobol'
        designs, members of the ``technology`` group. None: the matrix is as without a
        ``[model]`` table.

    Returns
    -------
    values : numpy.ndarray, shape (rows, priors.dimension + 5 + len(factors))
        The sample matrix (see the module docstring).
    columns : list of str
        Its column names.
    info : dict
        JSON-ready facts for the manifest's run record: ``planets`` (one
        :func:`planet_record` per planet, with its ``rows`` [start, stop) and its ``sobol``
        design: ``rows``, ``factors`` and ``design`` (a
        :meth:`sfuq.sampling.SaltelliDesign.record`), or ``rows`` None and ``why``),
        ``catalog`` (path, sha256, skipped rows), ``surface_pressure``, ``sobol`` (the
        settings, or None), ``replicates`` and ``iid`` (plain Monte Carlo draws).
    """
    d = priors.dimension
    planets = run.catalog.planets
    k_planets = len(planets)
    pressure = run.surface_pressure
    g_sample, g_sobol = spawn(rng, 2)
    sample_gens, sobol_gens = spawn(g_sample, k_planets), spawn(g_sobol, k_planets)
    reps = run.n_replicates
    m = run.samples // reps
    blocks, records = [], []
    start = 0
    for k, planet in enumerate(planets):
        for gen in (spawn(sample_gens[k], reps) if reps > 1 else [sample_gens[k]]):
            unit = UNIT_SAMPLERS[run.sampler](m, d + len(_UNIT_COLUMNS) + len(factors),
                                              rng=gen)
            u_params = _unit_params(priors, unit[:, :d], run.sampler, gen)
            e = d + len(_UNIT_COLUMNS)
            blocks.append(_values(priors, planet, pressure, k, 0, u_params, unit[:, d:e],
                                  run.radius_rule, unit[:, e:], factors))
        rec = planet_record(planet, k, run.radius_rule)
        rec["rows"] = [start, start + run.samples]
        start += run.samples
        records.append(rec)
    for k, planet in enumerate(planets):
        model_cols = tuple(c for c, _ in factors)
        groups = sobol_groups(planet, (*priors.sampled, *model_cols), pressure.sampled,
                              run.radius_rule)
        rec = records[k]
        if run.sobol is None:
            rec["sobol"] = {"rows": None, "factors": list(groups), "why": "not asked for "
                            "(sobol = false)"}
            continue
        if len(groups) < 2:
            why = (f"only one uncertain group ({next(iter(groups))}): it carries all of the "
                   "variance" if groups else "nothing about this planet is uncertain")
            rec["sobol"] = {"rows": None, "factors": list(groups), "why": why}
            continue
        names = [c for members in groups.values() for c in members]
        design = SaltelliDesign(tuple(names), run.sobol.samples, False, groups)
        unit = unit_saltelli(run.sobol.samples, len(names), rng=sobol_gens[k], names=names,
                             groups=groups)
        design.check(unit.shape[0], f"planets run: Sobol' design of {planet.name}")
        n = unit.shape[0]
        u_planet = np.full((n, len(_UNIT_COLUMNS)), 0.5)  # columns without effect
        for j, c in enumerate(names):
            if c in _UNIT_COLUMNS:
                u_planet[:, _UNIT_COLUMNS.index(c)] = unit[:, j]
        u_params = unit[:, [names.index(p) for p in priors.sampled]] if d else np.empty((n, 0))
        u_factors = unit[:, [names.index(c) for c in model_cols]]
        blocks.append(_values(priors, planet, pressure, k, 1, u_params, u_planet,
                              run.radius_rule, u_factors, factors))
        rec["sobol"] = {"rows": [start, start + n], "factors": design.factors,
                        "design": design.record()}
        start += n
    values = np.concatenate(blocks, axis=0)
    assert values.shape[0] == start
    cat = run.catalog
    info = {
        "catalog": {"file": run.catalog_file, "path": str(cat.path), "sha256": cat.sha256,
                    "planets": k_planets,
                    "skipped": [{"name": s.name, "line": s.line, "reason": s.reason}
                                for s in cat.skipped]},
        "surface_pressure": pressure.config(),
        "surface_pressure_quantiles": [float(v) for v in pressure.quantile([0.05, 0.5, 0.95])],
        "sobol": None if run.sobol is None else run.sobol.config(),
        "replicates": reps, "iid": run.sampler == "mc",
        "composition": run.composition, "radius_rule": run.radius_rule,
        "designs": {str(k): v for k, v in DESIGNS.items()},
        "planets": records,
    }
    return values, [*priors.sampled, *ROW_COLUMNS, *(c for c, _ in factors)], info


# ---------------------------------------------------------------------------------------------
# Evaluation (in a worker)


def evaluate_rows(values: np.ndarray, names: tuple[str, ...], fixed: dict[str, float],
                  staging: str, start: int, model: Mapping[str, Any] | None = None
                  ) -> dict[str, np.ndarray]:
    """Solve every row of a chunk of a planets run's sample matrix.

    Parameters
    ----------
    values : numpy.ndarray, shape (n, len(names) + 5)
        The chunk's rows: sampled parameters, then :data:`ROW_COLUMNS`.
    names : tuple of str
        Sampled parameters.
    fixed : dict
        Parameters fixed by the priors.
    staging : str
        Stage-count rule.
    start : int
        Row index of the chunk's first row.
    model : mapping, optional
        The run's model record (:mod:`sfuq.forms`): each row is solved under its own form
        (the code columns after :data:`ROW_COLUMNS`), and the table gets the
        ``model_<choice>`` code columns after the sampled parameters.

    Returns
    -------
    dict of str to numpy.ndarray
        The ``planets`` table's columns (see the module docstring), ``pl_name`` excepted.
    """
    from ..model import Params, solve

    x = np.asarray(values, dtype=float)
    n, d = x.shape[0], len(names)
    extra = {c: x[:, d + j] for j, c in enumerate(ROW_COLUMNS)}
    params = Params(**fixed, **{p: x[:, j] for j, p in enumerate(names)})
    mass, radius, pressure = (extra["planet_mass"], extra["measured_radius"],
                              extra["surface_pressure"])
    if model:
        from ..forms import solve_each

        sol = solve_each(mass, pressure, radius, params, x, model, staging)
    else:
        sol = solve(mass, pressure, params, staging=staging, planet_radius=radius)
    beta = np.broadcast_to(np.asarray(params.mass_radius_exponent, dtype=float), (n,))
    measured = ~np.isnan(radius)
    cols: dict[str, Any] = {
        "sample": np.arange(start, start + n, dtype=np.int64),
        "pl_index": extra["pl_index"].astype(np.int32),
        "design": extra["design"].astype(np.int8),
        "planet_mass": mass.copy(),
        "planet_radius": np.where(measured, radius, mass ** beta),  # Eq. (radius) if not measured
        "radius_measured": measured,
        "surface_pressure": pressure.copy(),
    }
    for j, p in enumerate(names):
        cols[p] = x[:, j].copy()
    if model:
        from ..forms import code_columns

        cols.update(code_columns(x, model))
    # counts int64 as solved: a true mass drawn far out in the m sin i tail (sin i -> 0) can
    # need more engines than an int32 holds
    cols.update(point_columns(sol, np.ascontiguousarray, np.int64))
    cols["geophysics"] = np.asarray(geophysics_plausible(mass, beta), dtype=bool)
    # the composition screen: at or below the pure-silicate radius (Zeng et al. 2016); the
    # model's R_E mu^beta is a rocky radius by assumption
    cols["rocky"] = np.where(measured, is_rocky(mass, radius), True)
    return cols


def measured_planet(priors: PriorSet, mass: float, radius: float, surface_pressure: float, *,
                    mass_err: float = 0.0, radius_err: float = 0.0, composition: str = "rocky",
                    samples: int = 4096, seed: int = 0, staging: str = "reliability",
                    conf_level: float = 0.95) -> dict[str, Any]:
    """P(spacefaring) of one measured planet under priors, by the rules of a ``[planets]`` run
    (``sfuq solve --radius``).

    Mass and radius are split normals (here symmetric: ``value +/- err``) truncated to positive
    values, independent; the sampled model parameters and the planet's two measurement columns
    are ``samples`` plain Monte Carlo draws from ``numpy.random.default_rng(seed)`` (through the
    priors' copula when they are correlated); each draw is solved at its own mass and radius
    (:func:`evaluate_rows`) and screened for composition (rocky: at or below the pure-silicate
    radius of its mass).

    Parameters
    ----------
    priors : sfuq.priors.PriorSet
        The priors.
    mass, radius : float
        Measured mass [Earth masses] and radius [Earth radii], > 0.
    surface_pressure : float
        [bar], >= 0.
    mass_err, radius_err : float
        One-sigma errors [Earth masses, Earth radii], >= 0 (0: exact).
    composition : {"rocky", "any"}
        As ``[planets] composition``.
    samples, seed, staging, conf_level
        Number of draws, seed, stage-count rule and coverage of the intervals.

    Returns
    -------
    dict
        Plain Python values: the inputs; ``silicate_radius`` [Earth radii] at the mass;
        ``rocky``, ``spacefaring`` (composition-aware), ``spacefaring_if_rocky``,
        ``spacefaring_any`` and ``feasible``, each with ``p``, ``se``, ``low``, ``high`` and
        ``method`` (:func:`sfuq.stats.intervals.probability_interval`; None where no draw is
        rocky); ``binding``: share of draws per binding constraint, ``composition`` included.

    Raises
    ------
    SfuqError
        A bad mass, radius, error, pressure, sample size or composition (one line naming the
        option).
    """
    for name, v, positive, unit in (("--mass", mass, True, "Earth masses"),
                                    ("--radius", radius, True, "Earth radii"),
                                    ("--mass-err", mass_err, False, "Earth masses"),
                                    ("--radius-err", radius_err, False, "Earth radii"),
                                    ("--pressure", surface_pressure, False, "bar")):
        if not (math.isfinite(v) and (v > 0 if positive else v >= 0)):
            raise SfuqError(f"{name} must be finite and {'>' if positive else '>='} 0 [{unit}], "
                            f"got {v:g}")
    if composition not in COMPOSITIONS:
        raise SfuqError(f"--composition must be one of {', '.join(COMPOSITIONS)}, got "
                        f"{composition!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise SfuqError(f"--samples must be a positive integer, got {samples!r}")
    planet = CatalogPlanet(name="planet", mass=Measurement(mass, mass_err, mass_err),
                           mass_provenance="Mass", radius=Measurement(radius, radius_err,
                                                                      radius_err),
                           reference="", line=0, flags=(), low_density_probability=None)
    d = priors.dimension
    rng = np.random.default_rng(seed)
    unit = unit_mc(samples, d + len(_UNIT_COLUMNS), rng)
    u_params = _unit_params(priors, unit[:, :d], "mc", rng)
    pressure = SurfacePressure("fixed", {"value": float(surface_pressure)})
    values = _values(priors, planet, pressure, 0, 0, u_params, unit[:, d:])
    cols = evaluate_rows(values, priors.sampled, priors.fixed, staging, 0)
    rocky = np.asarray(cols["rocky"], dtype=bool)
    sf_any = np.asarray(cols["spacefaring"], dtype=bool)
    screened = ~rocky if composition == "rocky" else np.zeros(samples, dtype=bool)
    out: dict[str, Any] = {
        "planet_mass": float(mass), "mass_err": float(mass_err), "planet_radius": float(radius),
        "radius_err": float(radius_err), "surface_pressure": float(surface_pressure),
        "silicate_radius": float(silicate_radius(mass)), "composition": composition,
        "priors": str(priors.path) if priors.path else None, "samples": samples, "seed": seed,
        "sampler": "mc", "staging": staging, "conf_level": conf_level,
    }
    for key, hits, of in (("rocky", rocky, None), ("spacefaring", sf_any & ~screened, None),
                          ("spacefaring_if_rocky", sf_any & rocky, rocky),
                          ("spacefaring_any", sf_any, None),
                          ("feasible", np.asarray(cols["feasible"], dtype=bool), None)):
        n = samples if of is None else int(of.sum())
        out[key] = (None if n == 0 else
                    {**probability_interval(int(hits.sum()), n, conf_level), "count":
                     int(hits.sum())})
    codes = np.asarray(cols["binding"], dtype=np.int64)
    out["binding"] = {b: float(np.mean((codes == j) & ~screened))
                      for j, b in enumerate(BINDING_NAMES)}
    out["binding"]["composition"] = float(screened.mean())
    return out


def nominal_verdict(mass: float, radius: float, surface_pressure: float, params, *,
                    composition: str = "rocky", staging: str = "reliability") -> dict[str, Any]:
    """The verdict on one planet of measured ``mass`` [Earth masses] and ``radius`` [Earth
    radii] at ``surface_pressure`` [bar] with scalar ``params`` (a :class:`sfuq.model.Params`):
    the vehicle launched from that radius and the composition screen (``sfuq solve --radius``
    without priors). Returns plain values: the inputs, ``silicate_radius`` [Earth radii],
    ``rocky``, ``feasible``, ``geophysics``, ``spacefaring_any`` (the model's verdict),
    ``spacefaring`` (composition-aware), ``binding`` (``composition`` when screened out),
    ``launch_mass_t`` [t] and ``engines`` (None without a vehicle) and ``surface_gravity``
    [m/s^2]."""
    from ..model import solve

    for name, v in (("--mass", mass), ("--radius", radius)):
        if not (math.isfinite(v) and v > 0):
            raise SfuqError(f"{name} must be finite and > 0, got {v:g}")
    if not (math.isfinite(surface_pressure) and surface_pressure >= 0):
        raise SfuqError(f"--pressure must be finite and >= 0 [bar], got {surface_pressure:g}")
    if composition not in COMPOSITIONS:
        raise SfuqError(f"--composition must be one of {', '.join(COMPOSITIONS)}, got "
                        f"{composition!r}")
    sol = solve(float(mass), float(surface_pressure), params, staging=staging,
                planet_radius=float(radius))
    beta = float(np.asarray(params.mass_radius_exponent))
    rocky = bool(is_rocky(mass, radius))
    geo = bool(geophysics_plausible(float(mass), beta))
    sf_any = bool(sol.feasible) and geo
    screened = composition == "rocky" and not rocky
    lm = float(sol.launch_mass)
    return {
        "planet_mass": float(mass), "planet_radius": float(radius),
        "surface_pressure": float(surface_pressure), "composition": composition,
        "staging": staging, "silicate_radius": float(silicate_radius(mass)), "rocky": rocky,
        "feasible": bool(sol.feasible), "geophysics": geo, "spacefaring_any": sf_any,
        "spacefaring": sf_any and not screened,
        "binding": "composition" if screened else str(np.ravel(sol.binding)[0]),
        "launch_mass_t": lm / 1e3 if math.isfinite(lm) else None,
        "engines": int(sol.engines) if bool(sol.buildable) else None,
        "surface_gravity": float(sol.surface_gravity),
    }


def format_nominal(d: dict[str, Any]) -> str:
    """The text of ``sfuq solve --radius`` without priors: :func:`nominal_verdict`'s output."""
    yes = {True: "yes", False: "no"}
    lm = "none" if d["launch_mass_t"] is None else f"{d['launch_mass_t']:,.1f} t"
    return "\n".join([
        f"Planet {d['planet_mass']:g} M_E, radius {d['planet_radius']:g} R_E (g = "
        f"{d['surface_gravity']:.2f} m/s^2), surface pressure {d['surface_pressure']:g} bar, "
        f"staging {d['staging']}",
        f"Pure-silicate radius at this mass (Zeng et al. 2016, CMF = 0): "
        f"{d['silicate_radius']:.3f} R_E; rocky: {yes[d['rocky']]}",
        f"Vehicle launched from the measured radius: launch mass {lm}, engines "
        f"{d['engines'] if d['engines'] is not None else 'none'}; feasible: "
        f"{yes[d['feasible']]}; geophysics: {yes[d['geophysics']]}",
        f"Binding constraint: {d['binding']}",
        f"Spacefaring (composition {d['composition']}): {yes[d['spacefaring']]}; with any "
        f"composition: {yes[d['spacefaring_any']]}",
    ])


def format_measured(d: dict[str, Any]) -> str:
    """The text of ``sfuq solve --radius ... --priors``: :func:`measured_planet`'s output."""

    def prob(r):
        if r is None:
            return "undefined (no rocky draw)"
        return (f"{r['p']:.4f} (standard error {r['se']:.4f}; {100 * d['conf_level']:g}% "
                f"interval {r['low']:.4f}-{r['high']:.4f}, {r['method']})")

    lines = [
        f"Planet {d['planet_mass']:g} +/- {d['mass_err']:g} M_E, radius {d['planet_radius']:g} "
        f"+/- {d['radius_err']:g} R_E, surface pressure {d['surface_pressure']:g} bar; "
        f"{d['samples']} draws (mc, seed {d['seed']}) of the priors {d['priors'] or ''} and "
        "the measurement",
        f"Pure-silicate radius at {d['planet_mass']:g} M_E (Zeng et al. 2016, CMF = 0): "
        f"{d['silicate_radius']:.3f} R_E",
        f"P(rocky)                      {prob(d['rocky'])}",
        f"P(spacefaring)                {prob(d['spacefaring'])}   [composition "
        f"{d['composition']}]",
        f"P(spacefaring | rocky)        {prob(d['spacefaring_if_rocky'])}",
        f"P(spacefaring), any compos.   {prob(d['spacefaring_any'])}",
        f"P(feasible vehicle)           {prob(d['feasible'])}",
        "Binding constraint shares: " + ", ".join(f"{k} {v:.3f}"
                                                  for k, v in d["binding"].items()),
    ]
    return "\n".join(lines)


def planet_names(info: dict[str, Any] | None) -> list[str]:
    """Planet names by ``pl_index``, from the run record."""
    return [str(p["name"]) for p in (info or {}).get("planets", [])]


# ---------------------------------------------------------------------------------------------
# The run kind

SOBOL_KEYS = {
    "samples": KeySpec("integer", "256", ">= 1", "base size N of each planet's design", "-"),
    "output": KeySpec("string", '"engine_demand"', ", ".join(SENSITIVITY_OUTPUTS),
                      "column analysed"),
    "log10": KeySpec("boolean", "true", "true, false", "analyse log10 of the capped output"),
    "cap": KeySpec("number", "1.0e6", "> 0",
                   "the output is clipped at min(value, cap) first; inf becomes the cap",
                   "unit of the output"),
}
"""The keys of ``[planets] sobol``."""

KEYS = {
    "catalog": KeySpec("string", "required", "an existing planet catalog (CSV)",
                       "the catalog, relative to the study file's directory"),
    "samples": KeySpec("integer", "required", ">= 1", "samples per planet", "-"),
    "sampler": KeySpec("string", '"mc"', ", ".join(GRID_SAMPLERS),
                       "how the priors and the measurements are sampled"),
    "surface_pressure": KeySpec(
        "number, or a table {dist = ..., arguments}", "loguniform on [0.1, 10]",
        ">= 0; dist uniform, loguniform, truncnorm, lognormal, triangular or beta",
        "the surface pressure of every planet, fixed or uncertain", BAR),
    "sobol": KeySpec("table, true or false", "{samples = 256}", "see [planets.sobol]",
                     "per-planet Sobol' indices (false: none)"),
    "keep_points": KEEP_POINTS,
    "replicates": KeySpec("integer", *REPLICATES,
                          "independent replicates of each planet's sample", "-"),
    "composition": KeySpec("string", '"rocky"', ", ".join(COMPOSITIONS),
                           "rocky: a draw above the pure-silicate radius of its mass (Zeng et "
                           "al. 2016) has no solid surface and is not spacefaring; any: the "
                           "radius is the launch surface whatever the density"),
    "radius": KeySpec("string", '"relation"', ", ".join(RADIUS_RULES),
                      "the radius of a planet without a measured one: drawn from the "
                      "mass-radius relation of Chen & Kipping (2017) with its scatter, or the "
                      "model's R = R_E mu^beta"),
}
"""The keys of ``[planets]``."""


@dataclass(frozen=True)
class PlanetsRun:
    """Known planets: P(spacefaring) of every planet of a catalog (see the module docstring).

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
    surface_pressure : SurfacePressure
        A number or a distribution [bar]; default log-uniform on 0.1-10 bar.
    sobol : PlanetSobol or None
        The per-planet Sobol' decomposition (None: ``sobol = false``).
    composition : str
        ``[planets] composition``, one of :data:`COMPOSITIONS`.
    radius_rule : str
        ``[planets] radius``, one of :data:`sfuq.measurements.RADIUS_RULES`.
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
    composition: str = "rocky"
    radius_rule: str = "relation"

    extra_columns = 5

    @property
    def n_replicates(self) -> int:
        """Independent replicates of each planet's probability sample (0 in the file: the
        sampler's default, :func:`sfuq.sampling.default_replicates`)."""
        return replicates(self)

    def rows(self, dimension: int) -> int:
        """Rows of the sample matrix (``dimension`` is not needed: the sampled parameters are
        recorded in :attr:`sampled`)."""
        return design_rows(self.catalog, self.samples, self.sobol, self.sampled,
                           self.surface_pressure.sampled, self.radius_rule)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return keep({
            "catalog": self.catalog_file,
            "catalog_sha256": self.catalog.sha256,
            "sampler": self.sampler,
            "samples": self.samples,
            "surface_pressure": self.surface_pressure.config(),
            "sobol": self.sobol.config() if self.sobol is not None else False,
            "composition": self.composition,
            "radius": self.radius_rule,
        }, self)


class PlanetsKind(RunKind):
    """The ``[planets]`` run kind: one block of rows per catalog planet, every row its own
    planet (:data:`ROW_COLUMNS`), stored in the ``planets`` table."""

    name = "planets"
    seed_index = 4
    table_spec = KeySpec("table", "absent", "see [planets]",
                         "P(spacefaring) of every planet of a catalog")
    keys = {"planets": KEYS, "planets.sobol": SOBOL_KEYS}
    tables = ("planets",)
    label = "rows"
    plural = "the known-planets runs"
    config_class = PlanetsRun

    def parse(self, path, table: Any, priors: PriorSet) -> PlanetsRun:
        r = TableReader(path, table, "planets", tuple(KEYS))
        rel = r.string("catalog")
        cpath = resolve_input(path.parent / rel, "catalog",
                              named_by=(path, "planets.catalog", rel))
        catalog = read_catalog(cpath)
        if not catalog.planets:
            r.fail("catalog", f"no planet of {rel} has a usable mass ({len(catalog.skipped)} "
                              f"row(s) skipped, e.g. {catalog.skipped[0].name}: "
                              f"{catalog.skipped[0].reason})" if catalog.skipped else
                   f"no planet in {rel}")
        n = samples(r)
        sampler = r.string("sampler", "mc", choices=GRID_SAMPLERS)
        reps = r.ruled("replicates") if r.has("replicates") else 0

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
            s = TableReader(path, raw, "planets.sobol", tuple(SOBOL_KEYS))
            output = s.string("output", "engine_demand", choices=SENSITIVITY_OUTPUTS)
            cap = s.number("cap", s.get("cap", 1.0e6))
            if not cap > 0:
                s.fail("cap", f"must be > 0 [unit of {output}], got {cap:g}")
            sobol = PlanetSobol(samples=s.integer("samples", 256, minimum=1), output=output,
                                log10=s.boolean("log10", True), cap=cap)
            if priors.correlated:
                pairs = ", ".join(f"{a} ~ {b}" for a, b, c in priors.correlation.pairs
                                  if c != 0.0)
                r.fail("sobol", f"the priors correlate {pairs}, but a Saltelli design and its "
                                "Sobol' indices assume independent inputs: set planets.sobol = "
                                "false (the probabilities do not need it), or use priors "
                                "without [correlation]")
        run = PlanetsRun(catalog_file=rel, catalog=catalog, samples=n, sampler=sampler,
                         surface_pressure=pressure, sobol=sobol,
                         keep_points=r.boolean("keep_points", True), sampled=priors.sampled,
                         replicates=reps,
                         composition=r.string("composition", "rocky", choices=COMPOSITIONS),
                         radius_rule=r.string("radius", "relation", choices=RADIUS_RULES))
        check_replicates(r, run)
        return run

    def plan(self, study, config: PlanetsRun, rng: np.random.Generator) -> RunPlan:
        info = sampled_info(config)
        factors = model_factors(study)  # after the row columns (sfuq.forms reads the index)
        values, columns, extra = plan(study.priors, config, rng, factors)
        info.update(extra)
        with_model(study, info, study.priors.dimension + len(ROW_COLUMNS))
        return RunPlan(self.name, values, None, None, info, columns=columns,
                       table_names=("planets",), row_inputs=ROW_COLUMNS)

    def evaluations_per_row(self, plan: RunPlan) -> tuple[int, int]:
        """One vehicle per row (its own planet), no ceiling search."""
        return 1, 0


register(PlanetsKind())
