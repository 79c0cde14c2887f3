"""The ``[frontier]`` run: technology frontiers, the ceiling over a grid of two parameters.

A study holds one ``[frontier]`` table or several ``[[frontier]]``; they are evaluated together
as one run, whose sample matrix is every frontier's grid (times its samples of the other
parameters, with ``others = "priors"``; see :func:`design`), each row's ceiling
found at every pressure some frontier asks for (the ``ceilings`` table).

A frontier (:class:`sfuq.runs.frontier.Frontier`) asks what two parameters - say
``isp_lower`` [s] and ``structural_fraction`` [-] - would have to be for the ceiling to reach a
target planet mass: the ceiling is found on every point of an (x, y) grid at the frontier's
pressures, and the report draws its contours (:mod:`sfuq.analyses.frontier`).

The parameters off the grid are held at

* ``others = "nominal"``: the paper's values (the defaults of :class:`sfuq.params.Params`), one
  row per grid point - with uncertain ``[model]`` choices, one row per grid point and model
  form (:func:`nominal_forms`: every choice at its first value, then each other value of each
  choice), so that the report can draw the frontier under each choice;
* ``others = "priors"``: ``samples_per_point`` draws of the study's priors (with the sampler the
  frontier names), drawn once and used at every grid point, so that neighbouring points differ
  by x and y only and the contours of the median stay smooth. The grid parameters' own priors
  are not used; parameters the prior file fixes keep its values.

All frontiers of a study form one sample matrix: frontier after frontier, grid point after grid
point (x outer, y inner), draw after draw, so that row ``offset + (i * ny + j) * k + r`` is x
value ``i``, y value ``j`` and draw ``r`` of the frontier at ``offset`` with ``k`` draws per
point. Its columns are every parameter that some row sets away from its nominal value (the grid
parameters, and for a ``priors`` frontier the sampled and fixed parameters of the priors), in the
order of :data:`sfuq.params.PARAMETERS`; every other parameter is nominal. The draws of frontier
``f`` come from child ``f`` of the run's generator, so adding a frontier at the end of a study
leaves the draws of the others unchanged.

Depends on :mod:`sfuq.params`, :mod:`sfuq.priors`, :mod:`sfuq.sampling` and the study-file
reader. Values are in the units of :data:`sfuq.params.PARAMETERS` (SI, as the model takes them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from ..conventions import MAX_SAMPLE_BYTES, KeySpec, human_bytes
from ..errors import InputFileError
from ..params import PARAMETERS
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import sample, with_factors
from .base import RunKind, RunPlan, register
from .common import BAR, GRID_SAMPLERS, MASSES, NAME_RE, model_factors, with_model

__all__ = ["AXIS_KEYS", "FRONTIER_LEVELS", "FRONTIER_OTHERS", "Frontier", "FrontierAxis",
           "FrontierKind", "FrontierRun", "KEYS", "design", "frontier_columns", "layout",
           "nominal_forms", "with_forms"]

FRONTIER_OTHERS = ("nominal", "priors")
"""What a frontier holds the parameters off its grid at: the paper's nominal values, or a
sample of the study's priors at every grid point."""

FRONTIER_LEVELS = (8.0, 10.0, 11.5, 15.0, 20.0)
"""Default contour levels of a frontier [Earth masses]: 8 (about the mass of the large rocky
planets found so far), Hippke's 10, the paper's 11.5 and two beyond."""

KEYS = {
    "name": KeySpec("string", '"<x parameter>-<y parameter>"',
                    "letters, digits, _ . -; one per frontier", "the frontier's name"),
    "x": KeySpec("table", "required", "see frontier axes", "the first grid parameter"),
    "y": KeySpec("table", "required", "see frontier axes",
                 "the second grid parameter (another one)"),
    "pressures": KeySpec("list of numbers", "required", "non-empty, each >= 0",
                         "surface pressures at which the ceiling is found", BAR),
    "others": KeySpec("string", '"nominal"', ", ".join(FRONTIER_OTHERS),
                      "the parameters off the grid: the paper's values, or a sample of "
                      "the study's priors at every grid point"),
    "samples_per_point": KeySpec("integer", "64", '>= 1; only with others = "priors"',
                                 "samples of the other parameters per grid point", "-"),
    "sampler": KeySpec("string", '"sobol"', ", ".join(GRID_SAMPLERS)
                       + '; only with others = "priors"', "how they are sampled"),
    "levels": KeySpec("list of numbers", str(list(FRONTIER_LEVELS)),
                      "increasing, each > 0", "contour levels of the figure", MASSES),
}
"""The keys of a ``[frontier]`` table (or of each ``[[frontier]]``)."""

AXIS_KEYS = {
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
}
"""The keys of a frontier axis (the tables ``x`` and ``y``)."""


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
    forms: int = 1

    @property
    def points(self) -> int:
        """Grid points (x values times y values)."""
        return len(self.x.values) * len(self.y.values)

    @property
    def rows(self) -> int:
        """Rows of the sample matrix: grid points times samples per point (times the model
        forms of a nominal frontier, :func:`nominal_forms`)."""
        return self.points * self.samples_per_point * self.forms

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

    def check_size(self, path: Path, columns: int, study=None) -> None:
        """Refuse a sample matrix too large to hold (:data:`sfuq.conventions.MAX_SAMPLE_BYTES`),
        naming the keys of the file that set its rows: the largest frontier's axes, samples
        per point and model forms (``model``), or ``frontier`` when only the frontiers together
        are too large."""
        # a nominal frontier solves every grid point under each model form (set at plan time)
        run = self if study is None else with_forms(self, model_factors(study))
        big = max(run.frontiers, key=lambda f: f.rows)
        factors = _frontier_factors(
            big.key, len(big.x.values), f"{big.key}.x.{_axis_count_key(big.x)}",
            len(big.y.values), f"{big.key}.y.{_axis_count_key(big.y)}",
            big.samples_per_point, big.others)
        if big.forms > 1:
            factors.append((big.forms, "model"))
        others = run.samples - big.rows
        if others:  # the other frontiers' rows
            factors = [(run.samples, "frontier")]
        _check_rows(path, factors, columns, lower="the frontiers' grids" if others else None)


class AxisPlan(NamedTuple):
    """A frontier axis read but not yet built: its parameter, how many values it will have,
    the key as written that says so (``frontier.x.num`` or ``frontier.x.values``), and the
    function that builds it (after the grid's size is checked)."""

    parameter: str
    count: int
    key: str
    build: Callable[[], FrontierAxis]


def _axis(path: Path, key: str, v: Any) -> AxisPlan:
    """One frontier axis: {parameter, start, stop, num, spacing} or {parameter, values}."""
    if not isinstance(v, Mapping):
        raise InputFileError(path, key, "expected a table {parameter, start, stop, num, "
                             f"spacing}} or {{parameter, values}}, got {v!r}")
    a = TableReader(path, v, key, tuple(AXIS_KEYS))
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

    return AxisPlan(name, count, a.key("values" if spacing == "list" else "num"), build)


def _axis_count_key(axis: FrontierAxis) -> str:
    """The key that sets how many values a frontier axis has: ``values`` or ``num``."""
    return "values" if axis.spacing == "list" else "num"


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
    :data:`sfuq.conventions.MAX_SAMPLE_BYTES`, naming the key as written of its largest factor
    (``factors``: (count, key) pairs)."""
    rows = math.prod(n for n, _ in factors)
    need = rows * columns * 8
    if need <= MAX_SAMPLE_BYTES:
        return
    key = max(factors, key=lambda f: f[0])[1]
    shown = " x ".join(f"{m} ({k})" for m, k in factors)
    raise InputFileError(
        path, key, f"a sample matrix of {shown} = {rows} rows x {columns} values, "
        f"which needs {human_bytes(need)} (about {human_bytes(3 * need)} while it is drawn and "
        f"stored); the limit is {human_bytes(MAX_SAMPLE_BYTES)}: lower {lower or key} or split "
        "the study into several")


def _parse_frontier(path: Path, table: Any, priors: PriorSet) -> FrontierRun:
    """``[frontier]`` (one frontier) or ``[[frontier]]`` (several)."""
    tables = table if isinstance(table, list) else [table]
    if not tables:
        raise InputFileError(path, "frontier", "empty list: give at least one frontier")
    frontiers: list[Frontier] = []
    for i, t in enumerate(tables):
        prefix = "frontier" if not isinstance(table, list) else f"frontier[{i}]"
        r = TableReader(path, t, prefix, tuple(KEYS))
        xp = _axis(path, r.key("x"), r.get("x"))
        yp = _axis(path, r.key("y"), r.get("y"))
        if xp.parameter == yp.parameter:
            r.fail("y", f"x and y are both {xp.parameter!r}: give two different parameters")
        name = r.string("name", f"{xp.parameter}-{yp.parameter}")
        if not NAME_RE.match(name):
            r.fail("name", f"{name!r} is not usable in a file name (letters, digits, _ . -)")
        if any(f.name == name for f in frontiers):
            r.fail("name", f"{name!r} names two frontiers: give each its own name")
        pressures = r.numbers("pressures")
        others = r.string("others", "nominal", choices=FRONTIER_OTHERS)
        if others == "priors":
            spp = r.integer("samples_per_point", 64, minimum=1)
            sampler = r.string("sampler", "sobol", choices=GRID_SAMPLERS)
            _refuse_grid_correlations(r, priors, (xp.parameter, yp.parameter))
        else:
            for k in ("samples_per_point", "sampler"):
                if r.has(k):
                    r.fail(k, 'only with others = "priors" (the nominal frontier has one '
                           "point per grid point)")
            spp, sampler = 1, "sobol"
        # the grid's size before anything of that size exists
        _check_rows(path, _frontier_factors(prefix, xp.count, xp.key, yp.count, yp.key,
                                            spp, others), max(1, priors.dimension))
        x, y = xp.build(), yp.build()
        levels = r.numbers("levels", list(FRONTIER_LEVELS), positive=True)
        if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            r.fail("levels", f"must increase strictly, got {list(levels)} [Earth masses]")
        frontiers.append(Frontier(name, x, y, pressures, others, spp, sampler, levels,
                                  key=prefix))
    return FrontierRun(tuple(frontiers))


def _refuse_grid_correlations(r: TableReader, priors: PriorSet, grid: tuple[str, str]) -> None:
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


class FrontierKind(RunKind):
    """The ``[frontier]`` run kind (ceilings only; its size is its grids', so
    ``--samples`` leaves it as it is)."""

    name = "frontier"
    seed_index = 5
    table_spec = KeySpec("table, or array of tables [[frontier]]", "absent",
                         "see [frontier]", "technology frontiers: the ceiling over a grid of "
                         "two parameters")
    keys = {"frontier": KEYS, "frontier.axis": AXIS_KEYS}
    tables = ("ceilings",)
    label = "grid rows"
    plural = "the technology frontiers"
    config_class = FrontierRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> FrontierRun:
        return _parse_frontier(path, table, priors)

    def plan(self, study, config: FrontierRun, rng: np.random.Generator) -> RunPlan:

        factors = model_factors(study)
        config = with_forms(config, factors)
        info: dict[str, Any] = {"sampler": config.sampler, "samples": config.samples}
        values, names = design(config, study.priors, rng=rng, factors=factors)
        pressures = np.array(config.pressures, dtype=float)
        info.update(pressures=[float(v) for v in pressures], names=list(names),
                    frontiers=layout(config, study.priors, factors))
        with_model(study, info, len(names))
        # every parameter a row sets is a column; the others are nominal
        return RunPlan(self.name, values, None, pressures, info, names=names, fixed={},
                       columns=[*names, *(c for c, _ in factors)] if factors else None)

    def with_samples(self, config: FrontierRun, n: int) -> FrontierRun:
        """The run as it is: its size is its grids'."""
        return config


register(FrontierKind())


# ---------------------------------------------------------------------------------------------
# The design: every frontier's grid as one sample matrix



def nominal_forms(factors) -> list[tuple[int, ...]]:
    """The model forms a nominal frontier solves at every grid point, as codes of the
    uncertain choices (``factors``: (column, weights) each): first every choice at its first
    value (code 0), then each other value of each choice with the other choices at their
    first; ``[()]`` without an uncertain choice."""
    forms = [tuple(0 for _ in factors)]
    for j, (_, weights) in enumerate(factors):
        for code in range(1, len(weights)):
            forms.append(tuple(code if i == j else 0 for i in range(len(factors))))
    return forms


def with_forms(run: FrontierRun, factors) -> FrontierRun:
    """The run with each nominal frontier solving every form of :func:`nominal_forms` (the run
    itself without an uncertain choice)."""
    if not factors:
        return run
    n = len(nominal_forms(factors))
    return replace(run, frontiers=tuple(replace(f, forms=n) if f.others == "nominal" else f
                                        for f in run.frontiers))


def frontier_columns(run: FrontierRun, priors: PriorSet) -> tuple[str, ...]:
    """The parameters that are columns of the frontier run's sample matrix, in
    :data:`sfuq.params.PARAMETERS` order."""
    wanted = set()
    for f in run.frontiers:
        wanted |= {f.x.parameter, f.y.parameter}
        if f.others == "priors":
            wanted |= set(priors.sampled) | set(priors.fixed)
    return tuple(n for n in PARAMETERS if n in wanted)


def _prior_box(priors: PriorSet, name: str) -> dict[str, Any]:
    """The 5% and 95% points of a parameter's prior [unit of the parameter], and whether the
    priors sample it (else both are its fixed or nominal value)."""
    if name in priors.sampled:
        lo, hi = priors[name].quantile(np.array([0.05, 0.95]))
        return {"q05": float(lo), "q95": float(hi), "sampled": True}
    v = float(priors.fixed.get(name, PARAMETERS[name].nominal))
    return {"q05": v, "q95": v, "sampled": False}


def layout(run: FrontierRun, priors: PriorSet, factors=()) -> list[dict[str, Any]]:
    """Where each frontier sits in the sample matrix, JSON-ready (stored in the run's record).

    Returns
    -------
    list of dict
        Per frontier: its configuration (``name``, ``x``, ``y``, ``pressures``, ``others``,
        ``levels``, ...), ``offset`` and ``rows`` in the matrix, ``samples_per_point``,
        ``forms`` (a nominal frontier of a study with uncertain model choices: the codes of
        the choices of each row of a grid point, :func:`nominal_forms`),
        ``nominal`` (the paper's value of x and y [their units]), ``prior_box`` (per axis,
        the 5% and 95% points of the prior and whether the priors sample it) and ``held``
        (every other column of the matrix: the value it is held at, None where drawn).
    """
    names = frontier_columns(run, priors)
    out, offset = [], 0
    for f in run.frontiers:
        rec = f.config()
        held = {}
        for n in names:
            if n in (f.x.parameter, f.y.parameter):
                continue
            if f.others == "priors" and n in priors.sampled:
                held[n] = None
            elif f.others == "priors" and n in priors.fixed:
                held[n] = float(priors.fixed[n])
            else:
                held[n] = float(PARAMETERS[n].nominal)
        if f.forms > 1:
            rec["forms"] = [list(c) for c in nominal_forms(factors)]
        rec.update(offset=offset, rows=f.rows, samples_per_point=f.samples_per_point, held=held,
                   nominal={"x": PARAMETERS[f.x.parameter].nominal,
                            "y": PARAMETERS[f.y.parameter].nominal},
                   prior_box={"x": _prior_box(priors, f.x.parameter),
                              "y": _prior_box(priors, f.y.parameter)})
        out.append(rec)
        offset += f.rows
    return out


def _draws(f: Frontier, priors, rng: np.random.Generator) -> np.ndarray:
    """The frontier's draws of the priors, shape (samples_per_point, priors.dimension)."""
    return sample(priors, f.samples_per_point, f.sampler, rng=rng)


def design(run: FrontierRun, priors: PriorSet, rng=None, factors=()
           ) -> tuple[np.ndarray, tuple[str, ...]]:
    """The frontier run's sample matrix (see the module docstring for its layout).

    Parameters
    ----------
    run : FrontierRun
    priors : PriorSet
        The study's priors (used by ``others = "priors"`` frontiers).
    rng : None, int, SeedSequence or Generator
        The run's randomness (SPEC 7); frontier ``f`` draws from its child ``f``.

    factors : sequence of (str, weights)
        The uncertain model choices (:func:`sfuq.runs.common.model_factors`): columns after
        the parameters, drawn with the other parameters by an ``others = "priors"`` frontier;
        a nominal frontier (``forms`` set by :func:`with_forms`) solves every grid point
        under each form of :func:`nominal_forms`, consecutive rows (row ``(i * ny + j) * F +
        r`` is form ``r`` of F).

    Returns
    -------
    values : numpy.ndarray, shape (run.samples, len(names) + len(factors))
        Parameter values [units of the parameters], then the factors' codes.
    names : tuple of str
        The parameters' columns (:func:`frontier_columns`).
    """
    names = frontier_columns(run, priors)
    col = {n: j for j, n in enumerate(names)}
    children = np.random.default_rng(rng).spawn(len(run.frontiers))
    values = np.zeros((run.samples, len(names) + len(factors)))
    drawn = with_factors(priors, list(factors))
    offset = 0
    for f, child in zip(run.frontiers, children, strict=True):
        block = values[offset:offset + f.rows]
        block[:, :len(names)] = [PARAMETERS[n].nominal for n in names]
        k = f.samples_per_point * f.forms
        if f.forms > 1:  # every form at every grid point
            codes = np.asarray(nominal_forms(factors), dtype=float)
            block[:, len(names):] = np.tile(codes, (f.points, 1))
        if f.others == "priors":
            for n, v in priors.fixed.items():
                block[:, col[n]] = v
            draws = _draws(f, drawn, child)
            for j, n in enumerate(priors.sampled):
                block[:, col[n]] = np.tile(draws[:, j], f.points)
            for j in range(len(factors)):
                block[:, len(names) + j] = np.tile(draws[:, priors.dimension + j], f.points)
        xx, yy = np.meshgrid(np.asarray(f.x.values), np.asarray(f.y.values), indexing="ij")
        block[:, col[f.x.parameter]] = np.repeat(xx.ravel(), k)
        block[:, col[f.y.parameter]] = np.repeat(yy.ravel(), k)
        offset += f.rows
    return values, names
