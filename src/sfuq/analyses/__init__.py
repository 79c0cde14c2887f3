"""The analyses of a study, one module each: the in-memory function on a stored table, the
reduction and merge, the tables, figures and summary, its ``[analyses]`` options and its
comparison of two studies. The estimators they share, which know nothing of studies, are in
:mod:`sfuq.stats`.

Each module defines an :class:`sfuq.analyses.base.Analysis` subclass and registers an instance
(:func:`sfuq.analyses.registry.register`); :data:`BUILTIN` below lists the modules imported here.
The engine calls ``reduce`` on every chunk it evaluates (:mod:`sfuq.runner`), the report merges
the stored reductions and calls ``section`` (:mod:`sfuq.report`), the study reader accepts the
``[analyses]`` keys the registry declares (:mod:`sfuq.study`) and ``sfuq compare`` calls each
analysis's ``compare`` (:mod:`sfuq.compare`): none of them names an analysis.

The report writes two sections at a time (in threads, while worker processes do their heavy
tasks and draw their figures), in the order of the analyses' ``cost_rank``, and assembles them
in report order (``order``). A section writes only its own summary entries; one that reads
another's (as the regional sensitivity reads the Sobol' indices) names it in ``after`` and reads
it with ``ctx.of(name)``, which waits for that section.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence

from . import (  # the built-in analyses: importing a module registers its analysis
    boundaries,
    frontier,
    maps,
    model_form,
    planets,
    regional,
    sensitivity_map,
    shapley,
    sobol,
    spread,
)
from .base import Analysis
from .registry import analyses, get, options, register, unregister

BUILTIN = (spread, sobol, maps, sensitivity_map, boundaries, planets, frontier, regional, shapley,
           model_form)
"""The modules of the built-in analyses."""


class _Registered(Sequence):
    """The registered analyses in report order, read from the registry at each use (so that a
    plug-in registered later is included)."""

    def __getitem__(self, i):
        return analyses()[i]

    def __len__(self) -> int:
        return len(analyses())

    def __iter__(self) -> Iterator[Analysis]:
        return iter(analyses())

    def __repr__(self) -> str:
        return f"ANALYSES{tuple(a.name for a in analyses())}"


ANALYSES: Sequence[Analysis] = _Registered()
"""Every registered analysis, in the order of the report's sections (a live view of
:func:`sfuq.analyses.registry.analyses`)."""


def seed_index() -> dict[str, int]:
    """Analysis name -> the child of the report's ``SeedSequence`` its bootstrap draws from."""
    return {a.name: a.seed_index for a in analyses()}


def summary_builders() -> list:
    """The registered analyses' summary-sentence builders, in the order of the report's
    summary (``summary_order``, then report order)."""
    order = analyses()
    return [a.summary_lines for a in sorted(order, key=lambda a: (a.summary_order,
                                                                   order.index(a)))]


def for_run(run: str) -> list[Analysis]:
    """The analyses that read a run."""
    return [a for a in analyses() if a.run == run]


__all__ = ["ANALYSES", "BUILTIN", "analyses", "for_run", "get", "options", "register",
           "seed_index", "summary_builders", "unregister"]
