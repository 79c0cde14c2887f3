"""What several run kinds share: key descriptions and readers of common keys.

The readers take a :class:`sfuq.reader.TableReader` of the run's table and raise
:class:`sfuq.errors.InputFileError` naming the file and the key. Planet masses are in Earth
masses and pressures in bar.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ..conventions import KeySpec
from ..errors import InputFileError
from ..outputs import QUANTITIES
from ..priors import PriorSet
from ..reader import TableReader, check_values
from ..sampling import SAMPLERS, default_replicates, with_factors

__all__ = ["BAR", "GRID", "GRID_KEYS", "GRID_SAMPLERS", "KEEP_POINTS", "MASSES", "MASS_GRID",
           "NAME_RE", "OUTPUT_CAP", "PRESSURE_GRID", "REPLICATES", "SENSITIVITY_OUTPUTS",
           "check_replicates", "evaluations", "factor_priors", "model_columns", "model_factors",
           "model_record", "with_model", "grid", "grid_config", "keep", "points",
           "refuse_correlated", "replicates", "sampled_info", "samples"]

SENSITIVITY_OUTPUTS = tuple(k for k, q in QUANTITIES.items() if q.table == "points")
"""Columns of the points table that a sensitivity output may name (see
:data:`sfuq.outputs.QUANTITIES`)."""

GRID_SAMPLERS = tuple(k for k in SAMPLERS if k != "saltelli")
"""The samplers of a run that samples the priors directly (not a Saltelli design)."""

NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.\-]*$")
"""A name usable as a file or directory name."""

GRID = "list of numbers, or a grid table"
MASS_GRID = "each > 0"
PRESSURE_GRID = "each >= 0"
MASSES = "Earth masses"
BAR = "bar"
KEEP_POINTS = KeySpec("boolean", "true", "true, false",
                      "store every evaluated point as Parquet; false stores only the per-chunk "
                      "reductions the report needs")
"""The ``keep_points`` key of every run but ``frontier``."""
SAMPLER = KeySpec("string", '"sobol"', ", ".join(GRID_SAMPLERS), "how the priors are sampled")
"""The ``sampler`` key of the runs that sample the priors on their own (``ceiling``, ``map``)."""
SAMPLES = KeySpec("integer", "required", ">= 1", "number of parameter samples", "-")
"""Their ``samples`` key."""
REPLICATES = ("8 for sobol and lhs when samples is a multiple of 8 and >= 64, else 1",
              ">= 1, dividing samples")
"""Default and allowed values of a ``replicates`` key."""
OUTPUT_CAP = ("the output's default cap (sfuq.outputs.QUANTITIES); none for an output without "
              "one")

GRID_KEYS = {
    "start": KeySpec("number", "required", "finite; > 0 with log spacing", "first value",
                     "Earth masses or bar (those of the grid key)"),
    "stop": KeySpec("number", "required", ">= start", "last value",
                    "Earth masses or bar (those of the grid key)"),
    "num": KeySpec("integer", "required", ">= 1", "number of values", "-"),
    "spacing": KeySpec("string", '"linear"', "linear, log", "even steps or even ratios"),
}
"""The keys of a ``{start, stop, num, spacing}`` grid table (section ``grid`` of
:data:`sfuq.study.SECTION_KEYS`)."""


def samples(r: TableReader) -> int:
    """The required ``samples``, checked by the rule of ``--samples``
    (:data:`sfuq.conventions.RULES`)."""
    return r.ruled("samples")


MAX_GRID_CELLS = 1_000_000
"""Most cells a (planet mass x pressure) grid of a ``[map]`` or ``[sensitivity_map]`` may have
(a 1000 x 1000 map): every sample is solved in every cell within one chunk, so a chunk holds at
least one sample's outputs on the whole grid. Checked before the grid is built."""


def grid_size(r: TableReader, k: str) -> tuple[int, str]:
    """How many values the grid ``k`` will have, and the key as written that says so
    (``map.planet_mass`` for a list, ``map.planet_mass.num`` for a grid table), read without
    building the grid (0 when the value is malformed: :func:`grid` says why)."""
    v = r.table.get(k)
    if isinstance(v, list):
        return len(v), r.key(k)
    num = v.get("num") if isinstance(v, Mapping) else None
    if isinstance(num, int) and not isinstance(num, bool):
        return num, f"{r.key(k)}.num"
    return 0, r.key(k)


def check_cells(r: TableReader, masses: str, pressures: str) -> None:
    """Refuse a (planet mass x pressure) grid of more than :data:`MAX_GRID_CELLS` cells before
    it is built, naming the key of its larger axis as written in the file."""
    (nm, km), (np_, kp) = grid_size(r, masses), grid_size(r, pressures)
    cells = max(nm, 1) * max(np_, 1)
    if cells > MAX_GRID_CELLS:
        n, key = (nm, km) if nm >= np_ else (np_, kp)
        raise InputFileError(r.path, key, f"{n} values give a grid of {nm} planet masses x "
                             f"{np_} pressures = {cells} cells, more than the {MAX_GRID_CELLS} "
                             "a grid may have (every sample is solved in every cell of a "
                             "chunk): use fewer values")


def replicates(run) -> int:
    """Independent replicates of a run's sample: its ``replicates``, or (0 in the file) the
    sampler's default, :func:`sfuq.sampling.default_replicates`."""
    return run.replicates or default_replicates(run.sampler, run.samples)


def check_replicates(r: TableReader, run) -> None:
    """Refuse ``replicates`` that do not divide ``samples``."""
    if run.replicates and run.samples % run.replicates:
        r.fail("replicates", f"{run.samples} samples cannot be split into {run.replicates} "
               "equal replicates: samples must be a multiple of replicates")


def keep(cfg: dict[str, Any], run) -> dict[str, Any]:
    """A run's configuration with ``keep_points`` recorded when it is not the default, and the
    number of independent replicates of a sampled run when there are several."""
    if not run.keep_points:
        cfg["keep_points"] = False
    if hasattr(run, "replicates") and replicates(run) > 1:
        cfg["replicates"] = replicates(run)
    return cfg


def grid_config(run) -> dict[str, Any]:
    """The sampler, base size and (planet mass x pressure) grid of a gridded run, JSON-ready."""
    return keep({
        "sampler": run.sampler,
        "samples": run.samples,
        "planet_mass": list(run.planet_mass),
        "surface_pressure": list(run.surface_pressure),
    }, run)


def refuse_correlated(path: Path, run: str, priors: PriorSet) -> None:
    """Saltelli designs (and Sobol' indices) are defined for independent inputs only."""
    if priors.correlated:
        pairs = ", ".join(f"{a} ~ {b}" for a, b, r in priors.correlation.pairs if r != 0.0)
        raise InputFileError(
            path, run,
            f"the priors {priors.path.name if priors.path else ''} correlate {pairs}, but a "
            f"Saltelli design and its Sobol' indices assume independent inputs; use a "
            f"[shapley] run (Shapley effects stay valid under dependence), or priors without "
            f"[correlation]",
        )


def grid(r: TableReader, k: str, positive: bool) -> tuple[float, ...]:
    """A grid given as a list or as {start, stop, num, spacing}: planet masses
    (``positive``) [Earth masses] or pressures [bar]."""
    v = r.get(k)
    if isinstance(v, list):
        return r.numbers(k, positive=positive)
    if not isinstance(v, Mapping):
        r.fail(k, f"expected a list or a table {{start, stop, num, spacing}}, got {v!r}")
    g = TableReader(r.path, v, r.key(k), tuple(GRID_KEYS))
    start = g.number("start", g.get("start"))
    stop = g.number("stop", g.get("stop"))
    num = g.integer("num")
    if num < 1:
        g.fail("num", f"grid with no points (num = {num}); need num >= 1")
    spacing = g.string("spacing", "linear", choices=("linear", "log"))
    if stop < start:
        g.fail("stop", f"reversed grid: stop = {stop:g} is below start = {start:g}")
    if spacing == "log":
        if not start > 0:
            g.fail("start", f"log spacing needs start > 0, got {start:g}")
        values = np.geomspace(start, stop, num)
    else:
        values = np.linspace(start, stop, num)
    out = tuple(float(x) for x in values)
    check_values(g, "start", out, positive)
    return out


def points(r: TableReader) -> list[tuple[float, float]]:
    """``points``: (planet mass [Earth masses], pressure [bar]) pairs of a design run."""
    raw_points = r.get("points", [])
    if not isinstance(raw_points, list):
        r.fail("points", f"expected a list of [planet mass, pressure] pairs, got {raw_points!r}")
    out = []
    for p in raw_points:
        if not (isinstance(p, list) and len(p) == 2):
            r.fail("points", f"expected [planet mass, pressure] pairs, got {p!r}")
        m, pr = r.number("points", p[0]), r.number("points", p[1])
        check_values(r, "points", (m,), True)
        check_values(r, "points", (pr,), False)
        out.append((m, pr))
    return out


def evaluations(r: TableReader) -> tuple[tuple[float, ...], tuple[tuple[float, float], ...]]:
    """``ceiling_pressures`` [bar] and ``points`` ((planet mass [Earth masses], pressure
    [bar]) pairs) of a design run; at least one of them must be non-empty."""
    cps = r.numbers("ceiling_pressures", [1.0], allow_empty=True)
    pts = points(r)
    if not cps and not pts:
        r.fail("points", "nothing to evaluate: give ceiling_pressures or points")
    return cps, tuple(pts)


def sampled_info(run, iid_replicates: bool = False) -> dict[str, Any]:
    """The start of a run's record: ``sampler`` and ``samples``, and with ``iid_replicates``
    the number of independent ``replicates`` (whose spread is the error bar) and whether the
    draws are independent (``iid``: the ``mc`` sampler)."""
    info: dict[str, Any] = {"sampler": run.sampler, "samples": run.samples}
    if iid_replicates:
        info["replicates"] = run.n_replicates
        info["iid"] = run.sampler == "mc"
    return info


def model_factors(study) -> list[tuple[str, tuple[float, ...]]]:
    """The study's uncertain model choices as discrete factors: (column ``model_<choice>``,
    weights), in the order of :data:`sfuq.conventions.MODEL_CHOICES`; empty for a study
    whose model choices are all fixed."""
    model = getattr(study, "model", None)
    return [] if model is None else [(c.column, c.weights) for c in model.uncertain]


def factor_priors(study):
    """What a run samples: the priors, with the uncertain model choices as discrete factors
    after the sampled parameters (:class:`sfuq.sampling.FactorPriors`); the priors themselves
    when every choice is fixed, so that such a study samples exactly as before."""
    return with_factors(study.priors, model_factors(study))


def model_record(study, first: int) -> dict[str, Any] | None:
    """The model record of a run (:mod:`sfuq.forms`), whose uncertain choices are the
    columns ``first``, ``first + 1``, ... of its sample matrix; None for the paper's model
    (the engine then solves as it always did)."""
    model = getattr(study, "model", None)
    if model is None or model.default:
        return None
    rec = model.record()
    k = first
    for c in model.uncertain:
        rec[c.key]["index"] = k
        k += 1
    return rec


def with_model(study, info: dict[str, Any], first: int) -> dict[str, Any]:
    """``info`` with the run's model record under ``model`` (:func:`model_record`), when the
    model is not the paper's."""
    rec = model_record(study, first)
    if rec is not None:
        info["model"] = rec
    return info


def model_columns(study) -> list[str]:
    """The ``model_<choice>`` columns of the uncertain choices."""
    return [c for c, _ in model_factors(study)]
