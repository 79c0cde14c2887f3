"""The registry of analyses: each analysis module registers an instance of its
:class:`sfuq.analyses.base.Analysis` subclass here, and the engine, the study reader, the report
and the comparison loop over :func:`analyses`.

A plug-in defined outside :mod:`sfuq.analyses` registers the same way. The engine reduces chunks
in worker processes, which import :mod:`sfuq.analyses` (the built-in analyses) and nothing of
the caller's: a plug-in that must reduce in loky or Dask workers is registered by a module the
workers import, named by the analysis's ``module`` attribute (see
:func:`ensure_registered`).
"""

from __future__ import annotations

import importlib

from ..errors import SfuqError
from .base import COMMON_OPTIONS, Analysis, Option

__all__ = ["register", "unregister", "analyses", "get", "options", "ensure_registered"]

_REGISTRY: dict[str, Analysis] = {}


def register(analysis: Analysis) -> Analysis:
    """Add ``analysis`` (an instance) to the registry and return it.

    Raises
    ------
    SfuqError
        If it has no name or run, if its name, seed index or one of its ``[analyses]`` keys is
        taken by a registered analysis (or a common option), or if its seed index is negative.
    """
    if not isinstance(analysis, Analysis):
        raise SfuqError(f"register expects an Analysis instance, got {analysis!r}")
    name = analysis.name
    if not name or not analysis.run:
        raise SfuqError(f"analysis {type(analysis).__name__}: name and run are required")
    if name in _REGISTRY:
        raise SfuqError(f"an analysis named {name!r} is already registered")
    if not isinstance(analysis.seed_index, int) or analysis.seed_index < 0:
        raise SfuqError(f"analysis {name!r}: seed_index must be an integer >= 0, got "
                        f"{analysis.seed_index!r}")
    for other in _REGISTRY.values():
        if other.seed_index == analysis.seed_index:
            raise SfuqError(f"analysis {name!r}: seed index {analysis.seed_index} is already "
                            f"used by {other.name!r}")
    taken = {o.name: "the common options" for o in COMMON_OPTIONS}
    for other in _REGISTRY.values():
        taken.update({o.name: repr(other.name) for o in other.options})
    for opt in analysis.options:
        if opt.name in taken:
            raise SfuqError(f"analysis {name!r}: [analyses] key {opt.name!r} is already "
                            f"declared by {taken[opt.name]}")
    _REGISTRY[name] = analysis
    return analysis


def unregister(name: str) -> Analysis:
    """Remove the analysis ``name`` from the registry (for tests and notebooks) and return it.

    Raises
    ------
    SfuqError
        If no analysis of that name is registered.
    """
    if name not in _REGISTRY:
        raise SfuqError(f"no analysis {name!r} is registered")
    return _REGISTRY.pop(name)


def analyses() -> tuple[Analysis, ...]:
    """The registered analyses in report order (``order``, then name)."""
    return tuple(sorted(_REGISTRY.values(), key=lambda a: (a.order, a.name)))


def get(name: str) -> Analysis:
    """The registered analysis ``name``.

    Raises
    ------
    SfuqError
        If none is registered under that name.
    """
    try:
        return _REGISTRY[name]
    except KeyError:
        raise SfuqError(f"no analysis {name!r} is registered") from None


def options() -> tuple[Option, ...]:
    """Every ``[analyses]`` key: the common ones, then each analysis's own in report order."""
    return COMMON_OPTIONS + tuple(o for a in analyses() for o in a.options)


def ensure_registered(names, modules=()) -> None:
    """Import ``modules`` (the ``module`` of plug-in analyses) where any of ``names`` is not
    registered, as a worker process does before reducing a chunk.

    Raises
    ------
    SfuqError
        If an analysis of ``names`` is still not registered: its reductions would silently be
        missing.
    """
    if all(n in _REGISTRY for n in names):
        return
    for m in modules:
        importlib.import_module(m)
    missing = [n for n in names if n not in _REGISTRY]
    if missing:
        raise SfuqError(f"analyses {missing} are not registered in this process: a plug-in "
                        "analysis that reduces in worker processes must be registered by an "
                        "importable module named by its `module` attribute")
