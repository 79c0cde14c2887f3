"""The ``[sensitivity_map]`` run: a Saltelli design solved in every cell of a coarse
(planet mass x pressure) grid, for per-cell Sobol' indices of one output.

The sample matrix is a first- and total-order Saltelli design of base size N over the sampled
parameters; every row is solved at every grid point (the ``points`` table).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import KeySpec
from ..errors import InputFileError
from ..outputs import (
    QUANTITIES,
    SENSITIVITY_OUTPUT_KEY_SPECS,
    SENSITIVITY_OUTPUT_KEYS,
    parse_sensitivity_output,
)
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import SaltelliDesign, sample
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    GRID,
    KEEP_POINTS,
    MASS_GRID,
    MASSES,
    OUTPUT_CAP,
    PRESSURE_GRID,
    SENSITIVITY_OUTPUTS,
    check_cells,
    factor_priors,
    grid,
    grid_config,
    model_columns,
    refuse_correlated,
    sampled_info,
    samples,
    with_model,
)

__all__ = ["KEYS", "SensitivityMapKind", "SensitivityMapRun"]

KEYS = {
    "samples": KeySpec("integer", "required", ">= 1 (a power of two)",
                       "base size N of the Saltelli design (first and total order)", "-"),
    "planet_mass": KeySpec(GRID, "required", MASS_GRID, "planet masses of the grid", MASSES),
    "surface_pressure": KeySpec(GRID, "required", PRESSURE_GRID,
                                "surface pressures of the grid", BAR),
    "output": KeySpec("string, or a table [sensitivity_map.output]", '"engine_demand"',
                      ", ".join(SENSITIVITY_OUTPUTS),
                      "column of the points table analysed in each cell (a table: "
                      "quantity, transform and cap, without log10 and cap here)"),
    "log10": KeySpec("boolean", "true", "true, false; false for feasible and spacefaring",
                     "analyse log10 of the capped output"),
    "cap": KeySpec("number", OUTPUT_CAP, "> 0",
                   "the output is clipped at min(value, cap) first; inf becomes the cap",
                   "unit of the output"),
    "keep_points": KEEP_POINTS,
}
"""The keys of ``[sensitivity_map]``."""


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
        Column of the points table analysed, one of :data:`sfuq.runs.common.SENSITIVITY_OUTPUTS`,
        given as ``output = "engine_demand"`` (with ``log10`` and ``cap`` beside it) or as a
        table ``[sensitivity_map.output]`` with ``quantity``, ``transform`` (default
        ``log10``, as ``log10 = true``) and ``cap``.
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
            **grid_config(self),
            "output": self.output,
            "log10": self.log10,
            "cap": self.cap,
        }


class SensitivityMapKind(RunKind):
    """The ``[sensitivity_map]`` run kind."""

    name = "sensitivity_map"
    seed_index = 3
    table_spec = KeySpec("table", "absent", "see [sensitivity_map]",
                         "per-cell Sobol' indices on a coarse grid")
    keys = {"sensitivity_map": KEYS, "sensitivity_map.output": SENSITIVITY_OUTPUT_KEY_SPECS}
    tables = ("points",)
    label = "design rows"
    plural = "the sensitivity maps"
    config_class = SensitivityMapRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> SensitivityMapRun:
        r = TableReader(path, table, "sensitivity_map", tuple(KEYS))
        n = samples(r)
        check_cells(r, "planet_mass", "surface_pressure")
        masses = grid(r, "planet_mass", positive=True)
        pressures = grid(r, "surface_pressure", positive=False)
        if isinstance(r.get("output", None), Mapping):  # [sensitivity_map.output] table
            for k in ("log10", "cap"):
                if r.has(k):
                    r.fail(k, "with an [sensitivity_map.output] table, give transform and cap "
                           "inside it")
            output, log10, cap = parse_sensitivity_output(
                TableReader(path, r.get("output"), "sensitivity_map.output",
                            SENSITIVITY_OUTPUT_KEYS))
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
        refuse_correlated(path, "sensitivity_map", priors)
        return SensitivityMapRun(n, masses, pressures, output, log10, cap,
                                 keep_points=keep_points)

    def plan(self, study, config: SensitivityMapRun, rng: np.random.Generator) -> RunPlan:
        priors = factor_priors(study)  # the uncertain model choices are factors too
        info = sampled_info(config)
        design = SaltelliDesign(tuple(priors.sampled), config.samples, False)
        values = sample(priors, config.samples, "saltelli", rng=rng, second_order=False)
        design.check(values.shape[0], "sensitivity_map run: sample matrix")
        mm, pp = np.meshgrid(np.array(config.planet_mass), np.array(config.surface_pressure),
                             indexing="ij")
        pts = np.column_stack([mm.ravel(), pp.ravel()])
        info.update(
            second_order=False, groups={}, factors=design.factors, design=design.record(),
            problem=design.salib_problem(), planet_mass=list(config.planet_mass),
            surface_pressure=list(config.surface_pressure), output=config.output,
            log10=config.log10, cap=config.cap,
        )
        with_model(study, info, study.priors.dimension)
        return RunPlan(self.name, values, pts, None, info,
                       columns=list(priors.sampled) if model_columns(study) else None)


register(SensitivityMapKind())
