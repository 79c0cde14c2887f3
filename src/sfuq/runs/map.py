"""The ``[map]`` run: probability-of-spacefaring maps on a planet-mass x pressure grid.

The sample matrix is ``samples`` draws of the priors by the run's sampler (as ``replicates``
independent replicates); every row is solved at every grid point (the ``points`` table) and,
unless ``crossings = false``, its ceiling and floor are found at every grid pressure (the
``ceilings`` table: the map's contours and its check of the envelope).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import KeySpec
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import sample
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    GRID,
    GRID_SAMPLERS,
    KEEP_POINTS,
    MASS_GRID,
    MASSES,
    PRESSURE_GRID,
    REPLICATES,
    SAMPLER,
    SAMPLES,
    check_cells,
    check_replicates,
    factor_priors,
    grid,
    grid_config,
    model_columns,
    replicates,
    sampled_info,
    samples,
    with_model,
)

__all__ = ["KEYS", "MapKind", "MapRun"]

KEYS = {
    "sampler": SAMPLER,
    "samples": SAMPLES,
    "planet_mass": KeySpec(GRID, "required", MASS_GRID, "planet masses of the grid", MASSES),
    "surface_pressure": KeySpec(GRID, "required", PRESSURE_GRID,
                                "surface pressures of the grid", BAR),
    "keep_points": KEEP_POINTS,
    "replicates": KeySpec("integer", *REPLICATES,
                          "independent replicates (scramblings) of the sample; their spread "
                          "gives the error bars", "-"),
    "crossings": KeySpec("boolean", "true", "true, false",
                         "also find every sample's ceiling and floor at each grid pressure "
                         "(the map's contours are drawn from their quantiles)"),
}
"""The keys of ``[map]``."""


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
        Independent replicates (see :class:`sfuq.runs.ceiling.CeilingRun`).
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
        """Independent replicates of the sample (0 in the file: the sampler's default,
        :func:`sfuq.sampling.default_replicates`)."""
        return replicates(self)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        cfg = grid_config(self)
        if not self.crossings:
            cfg["crossings"] = False
        return cfg


class MapKind(RunKind):
    """The ``[map]`` run kind."""

    name = "map"
    seed_index = 2
    table_spec = KeySpec("table", "absent", "see [map]", "probability-of-spacefaring maps")
    keys = {"map": KEYS}
    tables = ("points", "ceilings")
    plural = "the maps"
    config_class = MapRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> MapRun:
        r = TableReader(path, table, "map", tuple(KEYS))
        check_cells(r, "planet_mass", "surface_pressure")
        run = MapRun(
            sampler=r.string("sampler", "sobol", choices=GRID_SAMPLERS),
            samples=samples(r),
            planet_mass=grid(r, "planet_mass", positive=True),
            surface_pressure=grid(r, "surface_pressure", positive=False),
            keep_points=r.boolean("keep_points", True),
            replicates=r.ruled("replicates") if r.has("replicates") else 0,
            crossings=r.boolean("crossings", True),
        )
        check_replicates(r, run)
        return run

    def plan(self, study, config: MapRun, rng: np.random.Generator) -> RunPlan:
        info = sampled_info(config, iid_replicates=True)
        priors = factor_priors(study)  # the uncertain model choices are factors too
        values = sample(priors, config.samples, config.sampler, rng=rng,
                        replicates=config.n_replicates)
        mm, pp = np.meshgrid(np.array(config.planet_mass), np.array(config.surface_pressure),
                             indexing="ij")
        pts = np.column_stack([mm.ravel(), pp.ravel()])
        # each sample's ceiling and floor at every map pressure: the map's contours and its
        # check that the vehicle is feasible exactly below the first crossing
        pressures = (np.array(config.surface_pressure, dtype=float) if config.crossings
                     else None)
        info.update(planet_mass=list(config.planet_mass),
                    surface_pressure=list(config.surface_pressure))
        with_model(study, info, study.priors.dimension)
        return RunPlan(self.name, values, pts, pressures, info,
                       columns=list(priors.sampled) if model_columns(study) else None)


register(MapKind())
