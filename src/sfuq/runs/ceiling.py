"""The ``[ceiling]`` run: every sample's ceiling (the first infeasible planet mass) at each
pressure.

The sample matrix is ``samples`` draws of the priors by the run's sampler, as ``replicates``
independent replicates (scramblings) whose spread gives the error bars; each row's ceiling
and floor are found at every pressure (the ``ceilings`` table).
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
    GRID_SAMPLERS,
    KEEP_POINTS,
    REPLICATES,
    SAMPLER,
    SAMPLES,
    check_replicates,
    factor_priors,
    keep,
    model_columns,
    replicates,
    sampled_info,
    samples,
    with_model,
)

__all__ = ["CeilingKind", "CeilingRun", "KEYS"]

KEYS = {
    "sampler": SAMPLER,
    "samples": SAMPLES,
    "pressures": KeySpec("list of numbers", "required", "non-empty, each >= 0",
                         "surface pressures at which each sample's ceiling is found", BAR),
    "keep_points": KEEP_POINTS,
    "replicates": KeySpec("integer", *REPLICATES,
                          "independent replicates (scramblings) of the sample; their spread "
                          "gives the error bars", "-"),
}
"""The keys of ``[ceiling]``."""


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
    keep_points : bool
        Store the ``ceilings`` table (false: only the per-chunk reductions).
    replicates : int
        Independent replicates (0: the sampler's default, see :attr:`n_replicates`).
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
        return replicates(self)

    def config(self) -> dict[str, Any]:
        """JSON-ready description (stored in the manifest)."""
        return keep({"sampler": self.sampler, "samples": self.samples,
                     "pressures": list(self.pressures)}, self)


class CeilingKind(RunKind):
    """The ``[ceiling]`` run kind."""

    name = "ceiling"
    seed_index = 0
    table_spec = KeySpec("table", "absent", "see [ceiling]", "per-sample ceiling run")
    keys = {"ceiling": KEYS}
    tables = ("ceilings",)
    plural = "the ceiling runs"
    config_class = CeilingRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> CeilingRun:
        r = TableReader(path, table, "ceiling", tuple(KEYS))
        run = CeilingRun(
            sampler=r.string("sampler", "sobol", choices=GRID_SAMPLERS),
            samples=samples(r),
            pressures=r.numbers("pressures"),
            keep_points=r.boolean("keep_points", True),
            replicates=r.ruled("replicates") if r.has("replicates") else 0,
        )
        check_replicates(r, run)
        return run

    def plan(self, study, config: CeilingRun, rng: np.random.Generator) -> RunPlan:
        info = sampled_info(config, iid_replicates=True)
        priors = factor_priors(study)  # the uncertain model choices are factors too
        values = sample(priors, config.samples, config.sampler, rng=rng,
                        replicates=config.n_replicates)
        pressures = np.array(config.pressures, dtype=float)
        info["pressures"] = [float(v) for v in pressures]
        with_model(study, info, study.priors.dimension)
        return RunPlan(self.name, values, None, pressures, info,
                       columns=list(priors.sampled) if model_columns(study) else None)


register(CeilingKind())
