"""Plausible ranges: the warnings a study, its priors or a command's values get when a value
lies inside the physical domain but outside the range a study plausibly means.

The physical domain of each parameter (:data:`sfuq.params.PARAMETERS`) is the hard limit: a
value outside it is refused. Inside it, a value far from anything flown or observed is most
often a unit slip (a pressure in Pa labelled bar, an exhaust speed given as a specific
impulse); such a value is used as given, but gets a one-line warning naming the parameter, the
value, the plausible range (:attr:`sfuq.params.ParamSpec.plausible`) and the likely cause.
``sfuq run`` prints the warnings on stderr and records them in the manifest (``warnings``),
and the report shows them at its top; ``sfuq solve`` prints them on stderr.

What is checked:

* a prior: the constant of a ``fixed`` prior, else the 1% and 99% points of the distribution;
* the surface pressures of a study's runs (``pressures``, ``ceiling_pressures``,
  ``surface_pressure`` as a number, a list, a grid or a distribution's ``low`` and ``high``,
  the pressures of ``points``), and the parameter values of a frontier's axes.

Values are in the units of :mod:`sfuq.params` (pressures in bar).
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Iterator
from typing import Any

import numpy as np

from .params import INPUTS, plausibility_warning

__all__ = ["PRIOR_POINTS", "prior_warnings", "config_warnings", "study_warnings",
           "value_warnings", "print_warnings"]

PRIOR_POINTS = (0.01, 0.99)
"""The points of a sampled prior checked against the plausible range [-]."""

_PRESSURE_KEYS = ("pressures", "ceiling_pressures", "surface_pressure")


def value_warnings(values: dict[str, Any], what: str | None = None) -> list[str]:
    """The warnings of named values (parameters or ``surface_pressure``), in the given order.

    Parameters
    ----------
    values : dict of str to array_like
        Name (a key of :data:`sfuq.params.INPUTS`; others are skipped) -> value(s) [unit of
        the parameter].
    what : str, optional
        Where the values come from (``"--set"``), written before each name.
    """
    out = []
    for name, v in values.items():
        if name in INPUTS:
            w = plausibility_warning(name, v, where=what)
            if w:
                out.append(w)
    return out


def prior_warnings(priors) -> list[str]:
    """The warnings of a :class:`sfuq.priors.PriorSet`: a fixed prior's constant, a sampled
    one's 1% and 99% points (:data:`PRIOR_POINTS`)."""
    out = []
    for name, p in priors.priors.items():
        if p.fixed:
            origin = str(priors.origins.get(name, ""))
            w = plausibility_warning(name, p.mean(), where=origin if origin.startswith("--set")
                                     else "fixed by the priors")
        else:
            pts = p.quantile(np.array(PRIOR_POINTS))
            w = plausibility_warning(
                name, pts, where="the prior's "
                + " and ".join(f"{100 * q:g}%" for q in PRIOR_POINTS) + " points")
        if w:
            out.append(w)
    return out


def _numbers(v: Any) -> Iterator[float]:
    """The numbers of a pressure entry: a number, a list, a grid table or a distribution."""
    if isinstance(v, bool):
        return
    if isinstance(v, (int, float)):
        yield float(v)
    elif isinstance(v, (list, tuple)):
        for x in v:
            yield from _numbers(x)
    elif isinstance(v, dict):
        for k in ("start", "stop", "low", "high", "value", "median"):
            if k in v:
                yield from _numbers(v[k])


def _walk(node: Any, where: str) -> Iterator[tuple[str, str, list[float]]]:
    """(where, name, values) of every pressure and frontier axis below ``node``."""
    if isinstance(node, dict):
        if isinstance(node.get("parameter"), str) and "values" in node:
            yield where, node["parameter"], list(_numbers(node["values"]))
        for k, v in node.items():
            here = f"{where}.{k}" if where else str(k)
            if k in _PRESSURE_KEYS:
                yield here, "surface_pressure", list(_numbers(v))
            elif k == "points" and isinstance(v, list):
                yield here, "surface_pressure", [float(p[1]) for p in v
                                                 if isinstance(p, (list, tuple)) and len(p) > 1
                                                 and isinstance(p[1], (int, float))]
            else:
                yield from _walk(v, here)
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _walk(v, f"{where}[{i}]")


def config_warnings(runs: dict[str, Any]) -> list[str]:
    """The warnings of a study's run tables (``Study.config()["runs"]``): surface pressures
    and frontier axes, each named by its key (``ceiling.pressures``)."""
    out = []
    for where, name, values in _walk(runs, ""):
        if values and name in INPUTS:
            w = plausibility_warning(name, values, where=f"study key {where}")
            if w:
                out.append(w)
    return out


def study_warnings(study) -> list[str]:
    """Every warning of a :class:`sfuq.study.Study`: its priors (after ``--set``), then its
    runs' pressures and frontier axes."""
    return [*prior_warnings(study.priors),
            *config_warnings((study.config() or {}).get("runs") or {})]


def print_warnings(warnings: Iterable[str], stream=None) -> None:
    """Print each warning as one line ``sfuq: warning: ...`` on ``stream`` (stderr)."""
    stream = sys.stderr if stream is None else stream
    for w in warnings:
        print(f"sfuq: warning: {w}", file=stream)
