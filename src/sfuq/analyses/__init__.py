"""The analyses of a study, one module each: the in-memory function on a stored table, the
reduction and merge, the tables, figures and summary. The estimators they share, which know
nothing of studies, are in :mod:`sfuq.stats`.

:data:`ANALYSES` lists them in report order. Each is an :class:`sfuq.analyses.base.Analysis`;
the engine calls ``reduce`` on every chunk it evaluates (:mod:`sfuq.runner`) and the report
merges the stored reductions and calls ``section`` (:mod:`sfuq.report`). To add an analysis,
write a module with an ``Analysis`` subclass and its ``summary_lines``, and append it here (a
new analysis takes the next bootstrap generator, so the others keep theirs).

The report writes two sections at a time (in threads, while worker processes do their heavy
tasks and draw their figures), in :data:`sfuq.report.EXECUTION_ORDER`, and assembles them in
the order of :data:`ANALYSES`. A section writes only its own summary entries; one that reads
another's (as the regional sensitivity reads the Sobol' indices) names it in ``after`` and reads
it with ``ctx.of(name)``, which waits for that section.
"""

from __future__ import annotations

from . import (
    boundaries,
    frontier,
    maps,
    planets,
    regional,
    sensitivity_map,
    shapley,
    sobol,
    spread,
)
from .base import Analysis

ANALYSES: tuple[Analysis, ...] = (
    spread.Spread(),
    sobol.Sobol(),
    maps.Map(),
    sensitivity_map.SensitivityMap(),
    boundaries.Boundaries(),
    planets.Planets(),
    frontier.Frontier(),
    regional.Regional(),
    shapley.Shapley(),
)
"""Every analysis, in the order of the report's sections."""

SEED_INDEX = {"spread": 0, "sobol": 1, "sensitivity_map": 2, "map": 3, "boundaries": 4,
              "planets": 5, "frontier": 6, "regional": 7, "shapley": 8}
"""Child of the report's SeedSequence that each analysis draws its bootstrap from (fixed, so
that adding an analysis changes no other's numbers)."""

SUMMARIES = (spread.summary_lines, sobol.summary_lines, boundaries.summary_lines,
             maps.summary_lines, sensitivity_map.summary_lines, planets.summary_lines,
             frontier.summary_lines, regional.summary_lines, shapley.summary_lines)
"""Summary-sentence builders, in the order of the report's summary."""


def for_run(run: str) -> list[Analysis]:
    """The analyses that read a run."""
    return [a for a in ANALYSES if a.run == run]


__all__ = ["ANALYSES", "SEED_INDEX", "SUMMARIES", "for_run"]
