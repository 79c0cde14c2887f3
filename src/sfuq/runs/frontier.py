"""The ``[frontier]`` run: technology frontiers, the ceiling over a grid of two parameters.

A study holds one ``[frontier]`` table or several ``[[frontier]]``; they are evaluated together
as one run, whose sample matrix is every frontier's grid (times its samples of the other
parameters, with ``others = "priors"``; see :func:`sfuq.frontier.design`), each row's ceiling
found at every pressure some frontier asks for (the ``ceilings`` table).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import KeySpec
from ..errors import InputFileError
from ..params import PARAMETERS
from ..priors import PriorSet
from ..reader import TableReader
from .base import RunKind, RunPlan, register
from .common import BAR, GRID_SAMPLERS, MASSES, NAME_RE

__all__ = ["AXIS_KEYS", "FRONTIER_LEVELS", "FRONTIER_OTHERS", "Frontier", "FrontierAxis",
           "FrontierKind", "FrontierRun", "KEYS"]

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
    """

    name: str
    x: FrontierAxis
    y: FrontierAxis
    pressures: tuple[float, ...]
    others: str = "nominal"
    samples_per_point: int = 1
    sampler: str = "sobol"
    levels: tuple[float, ...] = FRONTIER_LEVELS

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


def _axis(path: Path, key: str, v: Any) -> FrontierAxis:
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
        values = [a.number("values", x) for x in raw]
        if any(b <= c for c, b in zip(values, values[1:], strict=False)):
            a.fail("values", f"must increase strictly, got {values}")
        spacing = "list"
    else:
        start = a.number("start", a.get("start"))
        stop = a.number("stop", a.get("stop"))
        num = a.integer("num", minimum=2)
        spacing = a.string("spacing", "linear", choices=("linear", "log"))
        if not stop > start:
            a.fail("stop", f"must exceed start = {start:g}, got {stop:g}")
        if spacing == "log" and not start > 0:
            a.fail("start", f"log spacing needs start > 0, got {start:g}")
        values = (np.geomspace(start, stop, num) if spacing == "log"
                  else np.linspace(start, stop, num)).tolist()
    bad = [x for x in values if not spec.contains(np.array(x))]
    if bad:
        where = "values" if spacing == "list" else ("start" if bad[0] == values[0] else "stop")
        a.fail(where, f"{bad[0]:g} is outside the domain of {name}, {spec.domain}"
               f"{' (integers)' if spec.integer else ''} [{spec.unit}]")
    if len(values) < 2:
        a.fail("values", "a frontier axis needs at least two values")
    return FrontierAxis(name, tuple(float(x) for x in values), spacing)


def _parse_frontier(path: Path, table: Any, priors: PriorSet) -> FrontierRun:
    """``[frontier]`` (one frontier) or ``[[frontier]]`` (several)."""
    tables = table if isinstance(table, list) else [table]
    if not tables:
        raise InputFileError(path, "frontier", "empty list: give at least one frontier")
    frontiers: list[Frontier] = []
    for i, t in enumerate(tables):
        prefix = "frontier" if not isinstance(table, list) else f"frontier[{i}]"
        r = TableReader(path, t, prefix, tuple(KEYS))
        x = _axis(path, r.key("x"), r.get("x"))
        y = _axis(path, r.key("y"), r.get("y"))
        if x.parameter == y.parameter:
            r.fail("y", f"x and y are both {x.parameter!r}: give two different parameters")
        name = r.string("name", f"{x.parameter}-{y.parameter}")
        if not NAME_RE.match(name):
            r.fail("name", f"{name!r} is not usable in a file name (letters, digits, _ . -)")
        if any(f.name == name for f in frontiers):
            r.fail("name", f"{name!r} names two frontiers: give each its own name")
        pressures = r.numbers("pressures")
        others = r.string("others", "nominal", choices=FRONTIER_OTHERS)
        if others == "priors":
            spp = r.integer("samples_per_point", 64, minimum=1)
            sampler = r.string("sampler", "sobol", choices=GRID_SAMPLERS)
            _refuse_grid_correlations(r, priors, (x.parameter, y.parameter))
        else:
            for k in ("samples_per_point", "sampler"):
                if r.has(k):
                    r.fail(k, 'only with others = "priors" (the nominal frontier has one '
                           "point per grid point)")
            spp, sampler = 1, "sobol"
        levels = r.numbers("levels", list(FRONTIER_LEVELS), positive=True)
        if any(b <= a for a, b in zip(levels, levels[1:], strict=False)):
            r.fail("levels", f"must increase strictly, got {list(levels)} [Earth masses]")
        frontiers.append(Frontier(name, x, y, pressures, others, spp, sampler, levels))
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
        # the grids and their draws (sfuq.frontier imports this module's dataclasses)
        from ..frontier import design, layout

        info: dict[str, Any] = {"sampler": config.sampler, "samples": config.samples}
        values, names = design(config, study.priors, rng=rng)
        pressures = np.array(config.pressures, dtype=float)
        info.update(pressures=[float(v) for v in pressures], names=list(names),
                    frontiers=layout(config, study.priors))
        # every parameter a row sets is a column; the others are nominal
        return RunPlan(self.name, values, None, pressures, info, names=names, fixed={})

    def with_samples(self, config: FrontierRun, n: int) -> FrontierRun:
        """The run as it is: its size is its grids'."""
        return config


register(FrontierKind())
