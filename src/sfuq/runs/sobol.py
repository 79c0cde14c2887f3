"""The ``[sobol]`` run: a Saltelli design of the priors for Sobol' indices.

The sample matrix is SALib's Saltelli design of base size N over the sampled parameters (or
their groups): N (D + 2) rows, N (2 D + 2) with second order. Every row is solved at the
run's points (the ``points`` table) and its ceiling found at its ceiling pressures (the
``ceilings`` table); the outputs analysed are ``[[sobol.outputs]]`` (:mod:`sfuq.outputs`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import KeySpec
from ..errors import InputFileError
from ..outputs import OUTPUT_KEY_SPECS, sobol_outputs_of, spec_config
from ..priors import PriorSet
from ..reader import TableReader
from ..sampling import SaltelliDesign, sample
from .base import RunKind, RunPlan, register
from .common import (
    BAR,
    KEEP_POINTS,
    MASSES,
    factor_priors,
    keep,
    model_columns,
    points,
    refuse_correlated,
    sampled_info,
    with_model,
)

__all__ = ["KEYS", "MODEL_GROUP", "SobolKind", "SobolRun"]

MODEL_GROUP = "model_form"
"""The factor of a Saltelli design that holds every uncertain model choice (the
``model_<choice>`` columns), against the parameters: its indices are the share of an
output's variance that is model form."""

KEYS = {
    "samples": KeySpec("integer", "required", ">= 1 (a power of two)",
                       "base size N; the design has N (D + 2) rows, N (2 D + 2) with "
                       "second order", "-"),
    "second_order": KeySpec("boolean", "false", "true, false",
                            "add the rows for second-order indices"),
    "ceiling_pressures": KeySpec("list of numbers", "the pressures the outputs read ([1.0] "
                                 "with the default outputs)",
                                 "each >= 0; may be empty; each read by an output",
                                 "pressures at which the ceiling of every row is found",
                                 BAR),
    "points": KeySpec("list of [mass, pressure] pairs", "the points the outputs read ([] "
                      "with the default outputs)",
                      "mass > 0, pressure >= 0; each read by an output",
                      "(planet mass, surface pressure) vehicles solved on every row",
                      f"[{MASSES}, {BAR}]"),
    "outputs": KeySpec("array of tables [[sobol.outputs]]",
                       "the default outputs (sfuq.outputs.SOBOL_OUTPUTS) at the points "
                       "and ceiling pressures given", "see [[sobol.outputs]]",
                       "the outputs whose indices are computed"),
    "groups": KeySpec("table of name = [parameters]", "{}",
                      "sampled parameters, each in one group at most",
                      "parameters treated as one factor"),
    "keep_points": KEEP_POINTS,
}
"""The keys of ``[sobol]``."""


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
    outputs : tuple of sfuq.outputs.OutputSpec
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
        return keep({
            "sampler": self.sampler,
            "samples": self.samples,
            "second_order": self.second_order,
            "ceiling_pressures": list(self.ceiling_pressures),
            "points": [list(p) for p in self.points],
            "groups": {k: list(v) for k, v in self.groups.items()},
            "outputs": [spec_config(o) for o in self.outputs],
        }, self)


class SobolKind(RunKind):
    """The ``[sobol]`` run kind."""

    name = "sobol"
    seed_index = 1
    table_spec = KeySpec("table", "absent", "see [sobol]", "Saltelli design for Sobol' indices")
    keys = {"sobol": KEYS, "sobol.outputs": OUTPUT_KEY_SPECS}
    tables = ("points", "ceilings")
    label = "design rows"
    plural = "the Sobol' runs"
    config_class = SobolRun

    def parse(self, path: Path, table: Any, priors: PriorSet) -> SobolRun:
        r = TableReader(path, table, "sobol", tuple(KEYS))
        n = r.integer("samples", minimum=1)
        second = r.boolean("second_order", False)
        cps = (r.numbers("ceiling_pressures", allow_empty=True) if r.has("ceiling_pressures")
               else None)
        pts = points(r)
        outputs, pts, cps = sobol_outputs_of(r, r.get("outputs", None),
                                             pts if r.has("points") else None,
                                             None if cps is None else list(cps))
        groups = _groups(r, priors)
        if priors.dimension == 0:
            raise InputFileError(path, "sobol",
                                 "the priors sample no parameter: nothing to analyze")
        keep_points = r.boolean("keep_points", True)
        refuse_correlated(path, "sobol", priors)
        return SobolRun(n, second, cps, tuple(pts), groups, keep_points=keep_points,
                        outputs=outputs)

    def plan(self, study, config: SobolRun, rng: np.random.Generator) -> RunPlan:
        priors = factor_priors(study)  # the uncertain model choices are factors too
        groups = dict(config.groups)
        if model_columns(study):  # one factor: the model form, against the parameters
            groups[MODEL_GROUP] = tuple(model_columns(study))
        design = SaltelliDesign(tuple(priors.sampled), config.samples, config.second_order,
                                groups)
        info = sampled_info(config)
        values = sample(priors, config.samples, "saltelli", rng=rng,
                        second_order=config.second_order, groups=groups or None)
        design.check(values.shape[0], "sobol run: sample matrix")
        pts = np.array(config.points, dtype=float).reshape(-1, 2)
        pressures = np.array(config.ceiling_pressures, dtype=float)
        info.update(
            second_order=config.second_order,
            groups={k: list(v) for k, v in groups.items()},
            factors=design.factors,
            design=design.record(),
            problem=design.salib_problem(),  # exactly what SALib's sampler was given
            outputs=config.config()["outputs"],
        )
        with_model(study, info, study.priors.dimension)
        return RunPlan(self.name, values, pts, pressures, info,
                       columns=list(priors.sampled) if model_columns(study) else None)


def _groups(r: TableReader, priors: PriorSet) -> dict[str, tuple[str, ...]]:
    """``groups``: name = [sampled parameters], each parameter in one group at most."""
    raw_groups = r.get("groups", {})
    if not isinstance(raw_groups, Mapping):
        r.fail("groups", f"expected a table of name = [parameters], got {raw_groups!r}")
    groups: dict[str, tuple[str, ...]] = {}
    seen: dict[str, str] = {}
    for g, members in raw_groups.items():
        key = f"groups.{g}"
        if g.startswith("model_"):
            r.fail(key, f"{g!r}: names starting with model_ are the model form's (the group "
                   "of a study's uncertain [model] choices and their columns); choose another")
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
    return groups


register(SobolKind())
