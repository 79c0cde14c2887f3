"""The run kinds of a study, one module each, registered by the module itself.

A run kind (:class:`sfuq.runs.base.RunKind`) owns one table of a study file: the keys it
accepts and their reference, the configuration it is read into, the sample matrix the engine
evaluates (:class:`sfuq.runs.base.RunPlan`), the tables it stores and its fixed seed index.
The study reader, the engine, the report and the comparison loop over
:func:`sfuq.runs.base.run_kinds` (in seed-index order) and never name a kind.

The built-in kinds, imported here (each registers itself), with their seed indices:

========================  ====  =========================================================
``ceiling``               0     :mod:`sfuq.runs.ceiling`
``sobol``                 1     :mod:`sfuq.runs.sobol`
``map``                   2     :mod:`sfuq.runs.map`
``sensitivity_map``       3     :mod:`sfuq.runs.sensitivity_map`
``planets``               4     :mod:`sfuq.runs.planets`
``frontier``              5     :mod:`sfuq.runs.frontier`
``shapley``               6     :mod:`sfuq.runs.shapley`
``model_form``            7     :mod:`sfuq.runs.model_form`
========================  ====  =========================================================

A new kind is one more module that calls :func:`sfuq.runs.base.register`, listed here (or
registered by the code that uses it, as the tests' toy kind is).
"""

from __future__ import annotations

# the built-in kinds: importing a module registers its kind
from . import (  # noqa: F401
    ceiling,
    frontier,
    map,
    model_form,
    planets,
    sensitivity_map,
    shapley,
    sobol,
)
from .base import RunKind, RunPlan, register, run_kind, run_kinds, run_names, unregister

__all__ = ["RunKind", "RunPlan", "register", "run_kind", "run_kinds", "run_names",
           "unregister"]
