"""Envelope boundaries (run ``ceiling``, table ``ceilings``): reduction, merge, section.

The mass where the probability of being spacefaring falls through a level p going up in mass is
the (1 - p) quantile of the ceiling, and the mass where it rises through p is the p quantile of
the geophysical floor (see below). Per chunk and surface pressure the reduction
keeps the number of samples and log-bucket histograms of the ceilings and of the floors, of
relative accuracy :data:`ALPHA` (:class:`sfuq.stats.sketch.LogHistogram`), and per (replicate,
pressure) for a run of independent replicates; while the run has at most
:data:`sfuq.analyses.common.EXACT_LIMIT` samples it also keeps the values themselves, and the
boundaries are then exactly :func:`exact_boundaries` of the stored table. Each
boundary has a confidence interval: distribution-free order statistics for independent draws,
the spread of the replicate quantiles for a randomized QMC run of several replicates.

The same crossing summaries serve the map run (:mod:`sfuq.analyses.maps`), whose chunks also find
every sample's ceiling and floor at each map pressure: there they give the map's contours, and
:func:`consistency_reduction` counts the (sample, cell) pairs whose stored ``spacefaring`` flag
disagrees with floor <= M < ceiling, by kind (:data:`ENVELOPE_KINDS`).

The section writes ``tables/envelope_boundaries.csv``: per pressure of the ceiling run, the
upper boundaries ``mass_at_<p>`` and the lower ones ``lower_mass_at_<p>`` with their ``_low`` and
``_high`` limits [Earth masses], and, as a cross-check, the map grid's linear interpolation
``mass_at_<p>_grid`` and its difference from the exact value ``mass_at_<p>_grid_diff``
(grid - exact) at the pressures the map grid shares.
When the ceiling run has an uncertain model choice (its record's ``model``),
``tables/envelope_boundaries_by_model.csv`` holds the same columns from the samples of each value
of each uncertain choice alone, after ``choice``, ``model_code`` and ``model_value``
(:func:`boundaries_by_model`): exact from the values the run keeps, or, for a run too large to
keep them, from crossing summaries the reduction keeps per value of each choice
(``by_model.<column>.<code>.*``, histograms of the same accuracy :data:`ALPHA`).

The in-memory boundaries of a stored table (:func:`exact_boundaries`) and of merged
histograms (:func:`exact_boundaries_from_histograms`), and the check of the envelope on a map
(:func:`classify_envelope`), are here too; their estimators are in :mod:`sfuq.stats.intervals`.

Envelope boundaries from each sample's crossing masses: exact quantiles with intervals.

Per sample and surface pressure the spacefaring envelope is an interval in planet mass,
``floor <= M < ceiling``: the floor is the smallest mass that passes the geophysical screen
(:func:`sfuq.envelope.floor`, a closed form in the mass-radius exponent) and the ceiling the
first mass at which the optimized vehicle is infeasible (:func:`sfuq.envelope.ceiling`). If every
sample's vehicle is feasible exactly below its ceiling, then

    P(spacefaring at M) = P(floor <= M < ceiling).

On the upper side, where every floor lies below M, this is P(ceiling > M): it falls through a
level p at the (1 - p) quantile of the ceiling. On the lower side, where every ceiling lies above
M, it is P(floor <= M), which rises through p at the p quantile of the floor. So the boundaries
are quantiles of two per-sample numbers, read off the sample without interpolating between grid
masses, and they carry confidence intervals. For independent draws (plain Monte Carlo) these are
the distribution-free order statistics [x_(l), x_(u)] of
:func:`sfuq.stats.intervals.order_statistic_interval`, which cover the true quantile with
probability at least ``conf_level`` whatever the distribution (a binomial count of the values
below it). The points of a randomized quasi-Monte Carlo sample are not independent draws; a
run of R >= 2 independent replicates (:func:`sfuq.sampling.sample_replicated`) takes its
intervals from the spread of the R replicate quantiles instead
(:func:`sfuq.stats.intervals.replicate_interval`, Student-t, centred on the pooled quantile),
as the ceiling spread does.

The tables report the largest floor and the smallest ceiling beside the boundaries, so that a
reader sees that the two sides are separated (the reading above is then exact); where they are
not, the quantile misses the crossing of P(floor <= M < ceiling) by at most
P(floor > M) (upper side) or P(ceiling <= M) (lower side).

Censored ceilings (``inf``, feasible up to the search bound) sort above every finite value, as in
:mod:`sfuq.analyses.spread`: a boundary or limit that reaches them is reported as ``inf`` (above the
search bound).

:func:`classify_envelope` checks the assumption on a grid of solved vehicles (the map run): each
(sample, cell) whose stored ``spacefaring`` flag disagrees with floor <= M < ceiling is given one
of :data:`ENVELOPE_KINDS`, so that the disagreements the ceiling search allows (its final bracket
of width ``tol``) are told apart from a feasible window above the first crossing and from
anything unexplained.

Planet masses are in Earth masses and pressures in bar, as in the stored tables.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..params import PARAMETERS
from ..stats.differences import mover_difference
from ..stats.intervals import (
    censored_quantile,
    check_levels,
    check_values,
    crossing_quantiles,
    order_statistic_interval,
    replicate_limits,
)
from ..stats.sketch import HistogramSum, LogHistogram
from .base import Analysis, ReportContext, chunk_is_empty, grid_index, nonempty_parts
from .common import (
    compare_by_model,
    exact_run,
    fmt,
    nearest_1_bar,
    run_pressures,
    shared_values,
    sig,
    with_choice,
)
from .registry import register
from .spread import BY_MODEL, MODEL_CODE_COLUMNS, model_columns, replicate_of

DEFAULT_LEVELS: tuple[float, ...] = (0.95, 0.5, 0.05)
"""Probability levels of the boundaries and of the map's contours [-]."""

ENVELOPE_KINDS: tuple[str, ...] = (
    "agree",
    "infeasible_within_tol_below_ceiling",
    "feasible_within_tol_above_ceiling",
    "feasible_window_above_ceiling",
    "at_floor_rounding",
    "unexplained",
)
"""Codes of :func:`classify_envelope`, in code order:

* ``agree``: the stored flag is floor <= M < ceiling;
* ``infeasible_within_tol_below_ceiling``: predicted spacefaring, but the vehicle is infeasible
  at a mass less than ``tol`` below the reported ceiling: the true first crossing lies in the
  search's final bracket, which the reported ceiling closes from above;
* ``feasible_within_tol_above_ceiling``: spacefaring at a mass at most ``tol`` above the
  ceiling (the search's infeasible bracket end and the solver disagree within the bracket);
* ``feasible_window_above_ceiling``: spacefaring more than ``tol`` above the first crossing: the
  engine count's sawtooth has brought the vehicle back under the limits (a window);
* ``at_floor_rounding``: a geophysical disagreement within a relative :data:`FLOOR_RTOL` of the
  floor (the screen's logarithms rounded differently);
* ``unexplained``: anything else, e.g. an infeasible vehicle well below the ceiling.
"""

EXPLAINED_KINDS: tuple[str, ...] = ENVELOPE_KINDS[1:-1]
"""The disagreements that have an explanation (every kind but ``agree`` and ``unexplained``)."""

FLOOR_RTOL = 1.0e-9
"""Relative distance from the floor within which a geophysical disagreement is rounding [-]."""

_PRESSURE = "surface_pressure"
"""The pressure column of the stored tables [bar]."""


ALPHA = 1.0e-4
"""Relative accuracy of the sketched boundaries (0.001 Earth masses at 10 Earth masses, the
ceiling search's bracket; that of the ceiling spread)."""

MAX_EXAMPLES = 5
"""Unexplained (sample, cell) pairs each chunk keeps as examples for the report."""


# --------------------------------------------------------------------------------------------
# Crossing summaries: ceilings and floors per group (a pressure)


def crossing_reduction(ceiling, floor, groups, n_groups: int, exact: bool,
                       prefix: str = "", replicate=None, n_replicates: int = 1
                       ) -> dict[str, Any]:
    """Per-group summary of crossing masses for one chunk.

    Parameters
    ----------
    ceiling : numpy.ndarray
        Ceilings [Earth masses; ``inf`` = censored].
    floor : numpy.ndarray or None
        Floors [Earth masses] (None: not stored).
    groups : numpy.ndarray of int
        Group (pressure index) of each value.
    n_groups : int
    exact : bool
        Keep the values too (a run of at most ``EXACT_LIMIT`` samples).
    prefix : str
        Prepended to every key.
    replicate : numpy.ndarray of int, optional
        Independent replicate of each value (randomized QMC), in [0, n_replicates).
    n_replicates : int
        With two or more, histograms per (replicate, group) are kept too (``rep.*``), and the
        replicates with the values when exact, for the replicates' error bars.

    Returns
    -------
    dict of arrays
        ``n``, the histograms ``ceiling_hist.*`` (and ``floor_hist.*``) and, when exact,
        ``ceiling``, ``floor`` and ``groups``.
    """

    c = check_values(np.asarray(ceiling, dtype=float), "ceiling")
    g = np.asarray(groups, dtype=np.int64)
    out: dict[str, Any] = {
        "n": np.bincount(g, minlength=n_groups).astype(np.int64),
        **LogHistogram.from_values(c, g, n_groups, ALPHA, what="ceiling").to_arrays(
            "ceiling_hist"),
    }
    if floor is not None:
        f = np.asarray(floor, dtype=float)
        out.update(LogHistogram.from_values(f, g, n_groups, ALPHA, what="floor").to_arrays(
            "floor_hist"))
        if not np.all(np.isfinite(f)):
            raise SfuqError("floor: infinite values stored; a floor is a finite mass")
    if n_replicates > 1:
        rg = np.asarray(replicate, dtype=np.int64) * n_groups + g
        n_rg = n_replicates * n_groups
        out.update(LogHistogram.from_values(c, rg, n_rg, ALPHA, what="ceiling").to_arrays(
            "rep.ceiling_hist"))
        if floor is not None:
            out.update(LogHistogram.from_values(f, rg, n_rg, ALPHA, what="floor").to_arrays(
                "rep.floor_hist"))
    if exact:
        out["ceiling"] = c
        out["groups"] = g.astype(np.int32)
        if floor is not None:
            out["floor"] = np.asarray(floor, dtype=float)
        if n_replicates > 1:
            out["replicate"] = np.asarray(replicate, dtype=np.int32)
    return {f"{prefix}{k}": v for k, v in out.items()}


class CrossingFold:
    """Merges :func:`crossing_reduction` parts given in chunk order (histograms add exactly;
    values are concatenated in chunk order and kept only if every part kept them)."""

    def __init__(self, prefix: str = ""):
        self.prefix = prefix
        self.n: np.ndarray | None = None
        self.hist: dict[str, HistogramSum | None] = {}
        self.values: dict[str, list] = {"ceiling": [], "floor": [], "groups": [],
                                        "replicate": []}
        self.exact = True
        self.parts = 0

    def add(self, part: dict[str, Any]) -> None:
        p = self.prefix
        n = np.asarray(part[f"{p}n"], dtype=np.int64)
        self.n = n if self.n is None else self.n + n
        for name in ("ceiling_hist", "floor_hist", "rep.ceiling_hist", "rep.floor_hist"):
            h = (LogHistogram.from_arrays(part, f"{p}{name}") if f"{p}{name}.alpha" in part
                 else None)
            if self.parts == 0:
                self.hist[name] = None if h is None else HistogramSum()
            elif (h is None) != (self.hist[name] is None):
                self.hist[name] = None  # some chunks lack floors: the side is unknown
                if name == "floor_hist":
                    self.values["floor"] = []
            if h is not None and self.hist[name] is not None:
                self.hist[name].add(h)
        if f"{p}ceiling" in part:
            for k in ("ceiling", "floor", "groups", "replicate"):
                if f"{p}{k}" in part:
                    self.values[k].append(np.asarray(part[f"{p}{k}"]))
        else:
            self.exact = False
        self.parts += 1

    def state(self) -> dict[str, Any] | None:
        """``n``, ``ceiling_hist``, ``floor_hist`` (or None), ``replicate_hists`` (per
        replicate and group: ceilings, floors or None; or None without replicates) and, when
        every part was exact, ``values``: (ceiling, floor or None, groups) and ``replicate``
        (or None); None if no part was added."""
        if self.n is None:
            return None
        h = {k: (None if v is None else v.result()) for k, v in self.hist.items()}
        out: dict[str, Any] = {
            "n": self.n, "ceiling_hist": h["ceiling_hist"], "floor_hist": h["floor_hist"],
            "replicate_hists": ((h["rep.ceiling_hist"], h["rep.floor_hist"])
                                if h["rep.ceiling_hist"] is not None else None)}
        v = self.values
        if self.exact and len(v["ceiling"]) == self.parts:
            floors = (np.concatenate(v["floor"]) if out["floor_hist"] is not None
                      and len(v["floor"]) == self.parts else None)
            out["values"] = (np.concatenate(v["ceiling"]), floors, np.concatenate(v["groups"]))
            out["replicate"] = (np.concatenate(v["replicate"])
                                if len(v["replicate"]) == self.parts else None)
        return out


def crossing_part(state: dict[str, Any] | None, prefix: str = "") -> dict[str, Any]:
    """A :meth:`CrossingFold.state` written back as one :func:`crossing_reduction` part, which
    :class:`CrossingFold` folds into the same state (the engine's merged reductions, see
    :meth:`sfuq.analyses.base.Analysis.combine`); ``{}`` for no state."""
    if state is None:
        return {}
    out: dict[str, Any] = {"n": state["n"]}
    reps = state.get("replicate_hists") or (None, None)
    for name, h in (("ceiling_hist", state["ceiling_hist"]), ("floor_hist", state["floor_hist"]),
                    ("rep.ceiling_hist", reps[0]), ("rep.floor_hist", reps[1])):
        if h is not None:
            out.update(h.to_arrays(name))
    if "values" in state:
        ceiling, floor, groups = state["values"]
        out.update(ceiling=ceiling, groups=groups)
        if floor is not None:
            out["floor"] = floor
        if state.get("replicate") is not None:
            out["replicate"] = state["replicate"]
    return {f"{prefix}{k}": v for k, v in out.items()}


def crossing_table(state: dict[str, Any], pressures, levels=None, *,
                   conf_level: float = 0.95) -> pd.DataFrame:
    """The boundaries of a merged crossing state (:func:`exact_boundaries` on
    the values when kept, else from the histograms)."""

    levels = DEFAULT_LEVELS if levels is None else levels
    pressures = np.asarray(pressures, dtype=float)
    if "values" in state:
        c, f, g = state["values"]
        df = pd.DataFrame({"surface_pressure": pressures[g], "ceiling": c})
        if f is not None:
            df["floor"] = f
        if state.get("replicate") is not None:
            df["replicate"] = state["replicate"]
        return exact_boundaries(df, levels, conf_level=conf_level)
    return exact_boundaries_from_histograms(state["ceiling_hist"], state["floor_hist"],
                                            pressures, levels, conf_level=conf_level,
                                            replicate_hists=state.get("replicate_hists"))


def replicates_of(columns, info) -> tuple[np.ndarray | None, int]:
    """(replicate of each row, number of replicates) of a run's table: rows of replicate r
    are the samples [r m, (r + 1) m), m = samples / replicates (:mod:`sfuq.analyses.spread`);
    (None, 1) for a run of one replicate."""

    reps = int(info.get("replicates") or 1)
    if reps <= 1 or "sample" not in columns:
        return None, 1
    return replicate_of(columns["sample"], info), reps


# --------------------------------------------------------------------------------------------
# The map run's consistency check


def consistency_reduction(points: dict[str, np.ndarray], ceilings: dict[str, np.ndarray],
                          masses: np.ndarray, pressures: np.ndarray, tol: float,
                          cells: np.ndarray) -> dict[str, Any]:
    """Count the (sample, cell) pairs of one map chunk by :func:`classify_envelope` kind.

    Parameters
    ----------
    points : dict
        The chunk's points columns ``sample``, ``planet_mass`` [Earth masses],
        ``surface_pressure`` [bar], ``spacefaring``, ``feasible``.
    ceilings : dict
        The chunk's ceilings columns ``sample``, ``surface_pressure`` [bar], ``ceiling`` and
        ``floor`` [Earth masses].
    masses, pressures : numpy.ndarray
        The map grid [Earth masses], [bar].
    tol : float
        The ceiling search's bracket width [Earth masses].
    cells : numpy.ndarray of int
        Cell index of every points row (mass index * len(pressures) + pressure index).

    Returns
    -------
    dict of arrays
        ``consistency.counts``, shape (len(ENVELOPE_KINDS), n_cells), and up to
        :data:`MAX_EXAMPLES` unexplained pairs as ``consistency.example_*`` (sample, planet mass,
        pressure, ceiling, floor, spacefaring, feasible).

    Raises
    ------
    SfuqError
        If a points row has no ceiling row of the same sample and pressure.
    """

    k = pressures.size
    cs = np.asarray(ceilings["sample"], dtype=np.int64)
    cj = grid_index(ceilings["surface_pressure"], pressures, "ceilings table surface_pressure")
    ps = np.asarray(points["sample"], dtype=np.int64)
    pj = np.asarray(cells, dtype=np.int64) % k
    s0 = int(min(cs.min(initial=0), ps.min(initial=0)))
    span = int(max(cs.max(initial=0), ps.max(initial=0))) - s0 + 1
    at = np.full(span * k, -1, dtype=np.int64)
    at[(cs - s0) * k + cj] = np.arange(cs.size)
    row = at[(ps - s0) * k + pj] if ps.size else np.zeros(0, dtype=np.int64)
    if (row < 0).any():
        i = int(np.flatnonzero(row < 0)[0])
        raise SfuqError(f"map run: no ceiling for sample {int(ps[i])} at "
                        f"{float(pressures[pj[i]]):g} bar")
    c = np.asarray(ceilings["ceiling"], dtype=float)[row]
    f = np.asarray(ceilings["floor"], dtype=float)[row]
    m = np.asarray(points["planet_mass"], dtype=float)
    sf = np.asarray(points["spacefaring"], dtype=bool)
    feas = np.asarray(points["feasible"], dtype=bool)
    kind = classify_envelope(m, sf, feas, c, f, tol).astype(np.int64)
    n_cells = masses.size * k
    counts = np.bincount(kind * n_cells + cells, minlength=len(ENVELOPE_KINDS) * n_cells)
    bad = np.flatnonzero(kind == ENVELOPE_KINDS.index("unexplained"))[:MAX_EXAMPLES]
    # the sample's parameters, where the ceilings table holds them (as the run writes it), so
    # that the report can list the model's edge cases with what reproduces them
    params = {f"{EXAMPLE_PARAM}{k}": np.asarray(ceilings[k], dtype=float)[row[bad]]
              for k in ceilings if k in PARAMETERS}
    return {
        "consistency.counts": counts.reshape(len(ENVELOPE_KINDS), n_cells).astype(np.int64),
        "consistency.example_sample": ps[bad], "consistency.example_mass": m[bad],
        "consistency.example_pressure": np.asarray(points["surface_pressure"], float)[bad],
        "consistency.example_ceiling": c[bad], "consistency.example_floor": f[bad],
        "consistency.example_spacefaring": sf[bad], "consistency.example_feasible": feas[bad],
        **params,
    }


EXAMPLE_FIELDS = ("sample", "mass", "pressure", "ceiling", "floor", "spacefaring", "feasible")
EXAMPLE_PARAM = "consistency.example_param."
"""Key prefix of the kept examples' parameters [units of :data:`sfuq.params.PARAMETERS`]."""


def consistency_table(counts: np.ndarray, n: np.ndarray, masses: np.ndarray,
                      pressures: np.ndarray, se: np.ndarray) -> pd.DataFrame:
    """One row per disagreement kind: pairs, share of all pairs, cells touched, and the largest
    share of a cell's samples [-] with that cell's planet mass, pressure and binomial standard
    error of its probability."""

    total = int(n.sum())
    rows = []
    mi, pj = np.divmod(np.arange(n.size), pressures.size)
    for i, kind in enumerate(ENVELOPE_KINDS):
        cnt = counts[i]
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(n > 0, cnt / np.maximum(n, 1), 0.0)
        j = int(np.argmax(share))
        hit = cnt[j] > 0
        rows.append({"kind": kind, "pairs": int(cnt.sum()),
                     "share": cnt.sum() / total if total else math.nan,
                     "cells": int(np.count_nonzero(cnt)),
                     "max_cell_share": float(share[j]),
                     "max_cell_planet_mass": float(masses[mi[j]]) if hit else math.nan,
                     "max_cell_surface_pressure": float(pressures[pj[j]]) if hit else math.nan,
                     "max_cell_probability_se": float(se[j]) if hit else math.nan})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# The analysis


def grid_crosscheck(b: pd.DataFrame, grid: pd.DataFrame | None, levels) -> pd.DataFrame:
    """Add ``mass_at_<p>_grid`` (the map grid's interpolation, :func:`sfuq.analyses.maps.
    envelope_boundaries`) and ``mass_at_<p>_grid_diff`` (grid - exact) [Earth masses] to a
    boundary table; NaN at a pressure the grid does not have (matched to a relative 1e-9)."""
    b = b.copy()
    gp = (np.asarray(grid["surface_pressure"], dtype=float) if grid is not None and len(grid)
          else np.zeros(0))
    idx = []
    for p in b["surface_pressure"].to_numpy(dtype=float):
        hit = np.flatnonzero(np.abs(gp - p) <= 1e-9 * abs(p))
        idx.append(int(hit[0]) if hit.size else -1)
    idx = np.array(idx, dtype=np.int64)
    for p in levels:
        name = f"mass_at_{p:g}"
        vals = (np.asarray(grid[name], dtype=float) if grid is not None and name in grid
                else np.full(gp.size, math.nan))
        g = np.where(idx >= 0, vals[np.maximum(idx, 0)] if vals.size else math.nan, math.nan)
        b[f"{name}_grid"] = g
        with np.errstate(invalid="ignore"):
            b[f"{name}_grid_diff"] = g - b[name].to_numpy(dtype=float)
    return b


class Boundaries(Analysis):
    """Upper and lower envelope boundaries as quantiles of the ceiling and the floor."""

    name = "boundaries"
    after = ("map",)  # the grid boundaries it cross-checks
    run = "ceiling"
    order = 50
    summary_order = 30
    seed_index = 4
    cost_rank = 5
    tables = ("ceilings",)
    version = 1
    columns = {"ceilings": ("sample", "surface_pressure", "ceiling", "floor",
                            *MODEL_CODE_COLUMNS)}

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the envelope's boundaries at 1 bar."""
        lines = summary_lines(summary)
        return [(x, ("map_probability", "envelope_boundaries"), (x,)) for x in lines[:1]]

    compares = True

    def compare(self, ctx) -> bool:
        """See :func:`compare_boundaries`."""
        return compare_boundaries(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        columns = columns["ceilings"]
        pressures = run_pressures(columns, info)
        g = grid_index(columns["surface_pressure"], pressures, "ceilings table surface_pressure")
        floor = columns.get("floor")
        c = np.asarray(columns["ceiling"], dtype=float)
        rep, n_rep = replicates_of(columns, info)
        exact = exact_run(info, c.size)
        out = {"pressures": pressures,
               **crossing_reduction(c, floor, g, pressures.size, exact,
                                    replicate=rep, n_replicates=n_rep)}
        if exact:
            for col in model_columns(info):  # each row's model choice, for the split by form
                if col in columns:
                    out[f"model.{col}"] = np.asarray(columns[col]).astype(np.int8)
        else:  # the values are not kept: the crossing summaries of each model choice's rows
            for col, n_codes in _model_codes(info):
                if col not in columns:
                    continue
                codes = np.asarray(columns[col], dtype=np.int64)
                for code in range(n_codes):
                    m = codes == code
                    if not m.any():  # no row of this choice in the chunk: zero counts
                        out.update(_empty_crossings(pressures.size, floor is not None, n_rep,
                                                    f"{BY_MODEL}{col}.{code}."))
                        continue
                    out.update(crossing_reduction(
                        c[m], None if floor is None else np.asarray(floor)[m], g[m],
                        pressures.size, False, prefix=f"{BY_MODEL}{col}.{code}.",
                        replicate=None if rep is None else rep[m], n_replicates=n_rep))
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        fold = CrossingFold()
        pressures = None
        forms: dict[str, list] = {}
        split = {f"{col}.{code}": CrossingFold(f"{BY_MODEL}{col}.{code}.")
                 for col, n_codes in _model_codes(info) for code in range(n_codes)}
        for p in parts:
            for k in p:
                if k.startswith("model."):
                    forms.setdefault(k, []).append(np.asarray(p[k]))
            for f in split.values():
                if f"{f.prefix}n" in p:
                    f.add(p)
            if pressures is None:
                pressures = np.asarray(p["pressures"], dtype=float)
            elif not np.array_equal(pressures, p["pressures"]):
                raise SfuqError("ceiling reductions of different pressure grids cannot merge")
            fold.add(p)
        state = fold.state()
        if state is None:
            raise SfuqError("ceiling run: no chunk to merge")
        state["pressures"] = pressures
        if "values" in state:
            for k, v in forms.items():
                if len(v) == fold.parts:
                    state[k] = np.concatenate(v)
        # a model choice's summaries count only if every chunk kept them
        by_model = {k: f.state() for k, f in split.items() if f.parts == fold.parts}
        if by_model:
            state["by_model"] = by_model
        return state

    def section(self, rep, state, ctx: ReportContext) -> None:

        levels = DEFAULT_LEVELS
        if state["floor_hist"] is None:  # every ceiling table of this format stores floors
            raise SfuqError(f"run {self.run!r}: the stored ceilings hold no floors")
        cl = ctx.opts["conf_level"]
        cls = f"{100 * cl:g}%"
        b = crossing_table(state, state["pressures"], levels, conf_level=cl)
        m = ctx.of("map").get("map") or {}
        grid = m.get("grid_boundaries")
        b = grid_crosscheck(b, grid, levels)
        rep.heading("Envelope boundaries (run `ceiling`)")
        how = ("exact order statistics of the stored values" if "values" in state else
               f"log-bucket histograms of relative accuracy {ALPHA:g} (the run is too large "
               "to keep every value)")
        rep.para(
            "Each sample's envelope at a pressure is the mass interval floor <= M < ceiling: "
            "the floor is the smallest mass with robust convection (Ra >= 1e6) and an active "
            "dynamo (Rm >= 50), a closed form in the mass-radius exponent, and the ceiling the "
            "first mass at which the optimized vehicle is infeasible. Going up in mass, the "
            "probability of being spacefaring falls through a level p at the (1 - p) quantile "
            "of the ceiling (`mass_at_<p>`) and, at the low end, rises through p at the p "
            "quantile of the floor (`lower_mass_at_<p>`) [Earth masses]. Quantiles come from "
            f"{how}; {cls} intervals: {_interval_text(b, ctx.info)}. "
            "`mass_at_<p>_grid` is the map's linear interpolation between grid masses, kept as a "
            "cross-check, and `_grid_diff` its difference from the quantile (grid - exact)."
        )
        rows = []
        for r in b.to_dict("records"):
            for side, label in (("mass_at", "falls through"), ("lower_mass_at", "rises through")):
                for p in levels:
                    name = f"{side}_{p:g}"
                    gv = r.get(f"{name}_grid", math.nan)
                    rows.append({
                        "pressure [bar]": r["surface_pressure"], "n": r["n"],
                        "P(spacefaring)": f"{label} {p:g}",
                        "mass [M_E]": r[name],
                        f"{cls} CI [M_E]": f"{fmt(r[name + '_low'])} - {fmt(r[name + '_high'])}",
                        "map grid (diff)": ("-" if gv is None or not math.isfinite(gv) else
                                            f"{fmt(gv)} ({r[name + '_grid_diff']:+.3g})"),
                    })
        rep.table("envelope_boundaries", b, "Envelope boundaries [Earth masses] per surface "
                  "pressure [bar]: where P(spacefaring) falls through each level going up in "
                  "mass (quantiles of the ceiling) and rises through it at the low end "
                  "(quantiles of the floor), with the map grid's interpolation as a "
                  "cross-check.", shown=pd.DataFrame(rows))
        sep = _separation(b, levels)
        if sep is not None:
            rep.para(sep["text"])
        split = boundaries_by_model(state, ctx.info, levels, conf_level=cl)
        if not split.empty:
            rep.para("The model's form is uncertain in this study: the table below gives the "
                     "same boundaries from the samples of each model choice alone (one block "
                     "per value of each uncertain choice; the table above mixes them by "
                     "their weights).")
            rep.table("envelope_boundaries_by_model", split, "Envelope boundaries [Earth "
                      "masses] per model choice and surface pressure [bar] (full columns in "
                      "the CSV).", shown=split[["choice", "model_value", "surface_pressure",
                                                "n"] + [f"mass_at_{p:g}" for p in levels]])
            ctx.summary["boundaries_by_model"] = split
        p_all = b["surface_pressure"].to_numpy(dtype=float)
        i = nearest_1_bar(p_all) if len(b) else 0
        ctx.summary["boundaries"] = {"table": b, "row": b.iloc[i].to_dict() if len(b) else None,
                                     "conf_level": cl, "levels": levels,
                                     "interval": b.attrs.get("interval", ""),
                                     "exact": "values" in state, "separated": sep,
                                     "mass_step": m.get("mass_step")}
        if len(b):
            r = b.iloc[i]
            widths = ", ".join(fmt(r[f"mass_at_{p:g}_high"] - r[f"mass_at_{p:g}_low"])
                               for p in levels)
            ctx.summary.setdefault("diagnostics", []).append(
                f"Envelope boundaries: {int(r['n'])} samples per pressure; at "
                f"{fmt(r['surface_pressure'])} bar the {cls} intervals of the upper boundaries "
                f"at {', '.join(f'{p:g}' for p in levels)} are {widths} Earth masses wide.")


def boundaries_by_model(state: dict[str, Any], info: dict[str, Any], levels=DEFAULT_LEVELS, *,
                        conf_level: float = 0.95) -> pd.DataFrame:
    """:func:`crossing_table` of the samples of each value of each uncertain model choice.

    Parameters
    ----------
    state : dict
        A merged boundaries state that kept the values and the ``model.<column>`` codes (a run
        of at most ``EXACT_LIMIT`` samples).
    info : dict
        The run's record (its ``model``: the choices of each ``model_<choice>`` column).
    levels : sequence of float
        Probability levels p in (0, 1).
    conf_level : float
        Coverage of the intervals.

    Returns
    -------
    pandas.DataFrame
        ``choice`` (the key, e.g. ``staging``), ``model_code``, ``model_value``, then the
        columns of :func:`exact_boundaries` [bar, Earth masses], one row per (choice, value,
        pressure); empty when the state holds no codes.
    """
    if "values" not in state:
        return _by_model_from_summaries(state, info, levels, conf_level)
    c, f, g = state["values"]
    reps = state.get("replicate")
    out = []
    for key, rec in ((info or {}).get("model") or {}).items():
        if not isinstance(rec, dict) or f"model.{rec.get('column')}" not in state:
            continue
        codes = np.asarray(state[f"model.{rec['column']}"])
        if codes.size != c.size:
            raise SfuqError(f"boundaries: {codes.size} codes of {rec['column']!r} for "
                            f"{c.size} ceilings")
        for code, value in enumerate(rec["choices"]):
            keep = codes == code
            if not keep.any():
                continue
            sub = {"values": (c[keep], None if f is None else f[keep], g[keep]),
                   "replicate": None if reps is None else reps[keep]}
            b = crossing_table(sub, state["pressures"], levels, conf_level=conf_level)
            out.append(with_choice(b, key, code, value))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def _empty_crossings(n_groups: int, floors: bool, n_replicates: int, prefix: str
                     ) -> dict[str, Any]:
    """The :func:`crossing_reduction` of no value (not exact): zero counts, empty
    histograms."""
    out: dict[str, Any] = {"n": np.zeros(n_groups, dtype=np.int64)}
    names = ["ceiling_hist"] + (["floor_hist"] if floors else [])
    for name in names:
        out.update(LogHistogram.empty(n_groups, ALPHA).to_arrays(name))
        if n_replicates > 1:
            out.update(LogHistogram.empty(n_replicates * n_groups, ALPHA).to_arrays(
                f"rep.{name}"))
    return {f"{prefix}{k}": v for k, v in out.items()}


def _model_codes(info: dict[str, Any]) -> list[tuple[str, int]]:
    """(column, number of codes) of each uncertain model choice of a run's record."""
    return [(c["column"], len(c["choices"])) for c in ((info or {}).get("model") or {}).values()
            if isinstance(c, dict) and "column" in c]


def _by_model_from_summaries(state: dict[str, Any], info: dict[str, Any], levels,
                             conf_level: float) -> pd.DataFrame:
    """:func:`boundaries_by_model` of a run too large to keep its values: the boundaries of
    each choice's merged histograms (``state["by_model"]``), within a relative :data:`ALPHA`
    of the exact quantiles of that choice's rows."""
    split = state.get("by_model") or {}
    out = []
    for key, rec in ((info or {}).get("model") or {}).items():
        if not isinstance(rec, dict) or "column" not in rec:
            continue
        for code, value in enumerate(rec["choices"]):
            sub = split.get(f"{rec['column']}.{code}")
            if sub is None or not int(np.sum(sub["n"])):
                continue
            b = crossing_table(sub, state["pressures"], levels, conf_level=conf_level)
            out.append(with_choice(b, key, code, value))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def _interval_text(b: pd.DataFrame, info) -> str:
    """How the limits of a boundary table were made, for the report."""
    if b.attrs.get("replicates", 1) > 1:
        return (f"Student-t intervals from the spread of the quantiles of the run's "
                f"{b.attrs['replicates']} independent replicates, centred on the pooled "
                "quantile (the points of one QMC replicate are not independent draws)")
    text = ("distribution-free order-statistic intervals (ranks from the binomial "
            "distribution of the number of samples below the quantile)")
    if not info.get("iid", True):
        text += (", which assume independent draws: this run's sampler is not plain Monte "
                 "Carlo and it has one replicate, so they only approximate its error")
    return text


def _separation(b: pd.DataFrame, levels) -> dict[str, Any]:
    """Whether every floor lies below the upper boundaries and every ceiling above the lower
    ones, at every pressure (the two sides are then read exactly; see the module docstring)."""

    up = b[[f"mass_at_{p:g}" for p in levels]].to_numpy(dtype=float).min(axis=1)
    lo = b[[f"lower_mass_at_{p:g}" for p in levels]].to_numpy(dtype=float).max(axis=1)
    fmax = b["floor_max"].to_numpy(dtype=float)
    cmin = b["ceiling_min"].to_numpy(dtype=float)
    ok = bool(np.all(fmax < up) and np.all(cmin > lo))
    if ok:
        text = (f"The two sides are separated at every pressure: the largest floor "
                f"({fmt(float(fmax.max()))} Earth masses) lies below every upper boundary and "
                f"the smallest ceiling ({fmt(float(cmin.min()))}) above every lower one, so "
                "each boundary is exactly where the probability crosses its level in the "
                "sample.")
    else:
        text = ("The two sides overlap at some pressure (a floor above an upper boundary or a "
                "ceiling below a lower one): there the quantile misses the crossing of "
                "P(floor <= M < ceiling) by at most the probability of the overlap; compare "
                "`floor_max` and `ceiling_min` with the boundaries in the CSV.")
    return {"ok": ok, "text": text}


def summary_lines(summary: dict) -> list[str]:
    """The summary sentence on the envelope boundaries (exact quantiles with intervals)."""

    s = summary.get("boundaries")
    if not s or s.get("row") is None:
        return []
    r, levels = s["row"], s["levels"]
    cl = f"{100 * s['conf_level']:g}%"

    bottom = (summary.get("ceiling_search") or (None, None))[0]

    def val(name):
        v, lo, hi = r[name], r[f"{name}_low"], r[f"{name}_high"]
        if not math.isfinite(v):
            return "above the search bound" if v > 0 else "-"
        if bottom is not None and v <= bottom:  # censored below: a bound, not a value
            return f"at or below {fmt(bottom)}"
        if not math.isfinite(hi):
            return (f"{sig(v, 4)} (at least {sig(lo, 4)})" if math.isfinite(lo)
                    else f"{sig(v, 4)} (interval unbounded)")
        return f"{sig(v, 4)} ({sig(lo, 4)}-{sig(hi, 4)})"

    falls = ", ".join(f"{p:g} at {val(f'mass_at_{p:g}')}" for p in levels)
    qs = ", ".join(f"{100 * (1 - p):g}%" for p in levels)
    line = (f"At {fmt(r['surface_pressure'])} bar the probability of being spacefaring falls "
            f"through {falls} Earth masses: the {qs} quantiles of the ceiling over "
            f"{int(r['n'])} samples ({cl} intervals in parentheses: "
            + ("from the spread of independent replicates" if "replicates" in s["interval"]
               else "order statistics") + ")")
    if math.isfinite(r.get("lower_mass_at_0.5", math.nan)):
        line += (f"; it rises through 0.5 at the median geophysical floor, "
                 f"{sig(r['lower_mass_at_0.5'], 4)} Earth masses")
    line += "."
    grid = [(p, r.get(f"mass_at_{p:g}_grid"), r.get(f"mass_at_{p:g}_grid_diff"))
            for p in levels]
    if all(g is not None and math.isfinite(g) for _, g, _ in grid):
        step = s.get("mass_step")
        step_txt = f" between grid masses a factor {step:.3g} apart" if step else ""
        line += (" The map grid's linear interpolation" + step_txt + " gives "
                 + ", ".join(f"{sig(g, 4)}" for _, g, _ in grid)
                 + " (off by " + ", ".join(f"{d:+.2g}" for *_, d in grid) + ").")
    return [line]


# --------------------------------------------------------------------------------------------
# In-memory boundaries of a stored table, and the envelope check


def boundary_columns(levels=DEFAULT_LEVELS) -> list[str]:
    """The boundary columns of :func:`exact_boundaries`, in order (without the pressure, counts
    and separation columns): ``mass_at_<p>`` (upper side), ``lower_mass_at_<p>``, each followed
    by its ``_low`` and ``_high`` limits."""
    out = []
    for side in ("mass_at", "lower_mass_at"):
        for p in check_levels(levels):
            out += [f"{side}_{p:g}", f"{side}_{p:g}_low", f"{side}_{p:g}_high"]
    return out


def _with_replicates(x, reps, probs, conf_level):
    """(estimate, low, high) of ``x``: order-statistic limits, or replicate limits when
    ``reps`` (the replicate of each value) names two or more replicates."""
    est, low, high = crossing_quantiles(x, probs, conf_level)
    if reps is not None and np.unique(reps).size > 1:
        q_r = np.array([censored_quantile(x[reps == r], probs) for r in np.unique(reps)])
        low, high = replicate_limits(est, q_r, conf_level)
    return est, low, high


def _row(pressure: float, n: int, n_censored: int, levels, upper, lower,
         floor_max: float, ceiling_min: float) -> dict:
    """One table row; ``upper``/``lower``: (estimate, low, high) at the quantile levels
    1 - p and p, or None (lower side unknown: no floors)."""
    row: dict = {_PRESSURE: float(pressure), "n": int(n), "n_censored": int(n_censored)}
    for side, q in (("mass_at", upper), ("lower_mass_at", lower)):
        for i, p in enumerate(levels):
            name = f"{side}_{p:g}"
            if q is None:
                row[name] = row[f"{name}_low"] = row[f"{name}_high"] = math.nan
            else:
                row[name], row[f"{name}_low"], row[f"{name}_high"] = (float(q[0][i]),
                                                                      float(q[1][i]),
                                                                      float(q[2][i]))
    row["floor_max"] = float(floor_max)
    row["ceiling_min"] = float(ceiling_min)
    return row


def _attrs(df: pd.DataFrame, levels, conf_level: float, method: str,
           replicates: int = 1) -> pd.DataFrame:
    df.attrs.update(
        levels=list(levels), conf_level=float(conf_level), method=method,
        replicates=int(replicates),
        interval=(f"Student-t interval from the spread of the quantiles of {replicates} "
                  "independent replicates, centred on the pooled quantile" if replicates > 1
                  else "distribution-free order-statistic (binomial) interval"))
    return df


def exact_boundaries(
    ceilings: pd.DataFrame,
    levels=DEFAULT_LEVELS,
    *,
    conf_level: float = 0.95,
    pressure_col: str = _PRESSURE,
    ceiling_col: str = "ceiling",
    floor_col: str = "floor",
    replicate_col: str = "replicate",
) -> pd.DataFrame:
    """Envelope boundaries per surface pressure from each sample's ceiling and floor.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        The "ceilings" table of a run: ``surface_pressure`` [bar], ``ceiling`` [Earth masses;
        ``inf`` = censored] and, when stored, ``floor`` [Earth masses].
    levels : sequence of float
        Probability levels p in (0, 1).
    conf_level : float
        Coverage of the intervals.
    pressure_col, ceiling_col, floor_col : str
        Column names.
    replicate_col : str
        Column naming each sample's independent replicate (randomized QMC); with two or more
        replicates the limits come from the spread of the replicate quantiles
        (:func:`replicate_limits`) instead of the order statistics.

    Returns
    -------
    pandas.DataFrame
        One row per pressure: ``surface_pressure`` [bar], ``n``, ``n_censored``; for each
        level p, ``mass_at_<p>`` = the (1 - p) quantile of the ceiling (the mass where
        P(spacefaring) falls through p going up in mass) and ``lower_mass_at_<p>`` = the p
        quantile of the floor (where it rises through p), each with ``_low`` and ``_high``
        confidence limits [Earth masses] (NaN on the lower side without floors); ``floor_max``
        and ``ceiling_min`` [Earth masses], the largest floor and the smallest ceiling (the
        separation of the two sides, see the module docstring). Settings in ``attrs``.
    """
    levels = check_levels(levels)
    for col in (pressure_col, ceiling_col):
        if col not in ceilings.columns:
            raise SfuqError(f"ceilings table: column {col!r} missing (has "
                            f"{list(ceilings.columns)})")
    has_floor = floor_col in ceilings.columns
    n_rep = (int(ceilings[replicate_col].nunique()) if replicate_col in ceilings.columns
             else 1)
    rows = []
    for p, g in ceilings.groupby(pressure_col, sort=True):
        c = check_values(g[ceiling_col].to_numpy(dtype=float), f"ceiling at {p:g} bar")
        reps = g[replicate_col].to_numpy() if n_rep > 1 else None
        upper = _with_replicates(c, reps, [1.0 - v for v in levels], conf_level)
        lower, fmax = None, math.nan
        if has_floor:
            f = check_values(g[floor_col].to_numpy(dtype=float), f"floor at {p:g} bar")
            if not np.all(np.isfinite(f) & (f > 0)):
                raise SfuqError(f"floor at {p:g} bar: values must be finite and > 0 [Earth "
                                "masses]")
            lower = _with_replicates(f, reps, list(levels), conf_level)
            fmax = float(f.max())
        rows.append(_row(float(p), c.size, int(np.isposinf(c).sum()), levels, upper, lower,
                         fmax, float(c.min())))
    return _attrs(pd.DataFrame(rows), levels, conf_level,
                  "exact sample quantiles (type 7) of the stored ceilings and floors", n_rep)


def exact_boundaries_from_histograms(
    ceiling_hist,
    floor_hist,
    pressures,
    levels=DEFAULT_LEVELS,
    *,
    conf_level: float = 0.95,
    replicate_hists: tuple | None = None,
) -> pd.DataFrame:
    """:func:`exact_boundaries` from mergeable log-bucket histograms instead of the values.

    Parameters
    ----------
    ceiling_hist : sfuq.stats.sketch.LogHistogram
        Ceilings, one group per pressure [Earth masses; ``inf`` = censored].
    floor_hist : sfuq.stats.sketch.LogHistogram or None
        Floors, one group per pressure [Earth masses] (None: lower side unknown).
    pressures : array_like
        Surface pressure of each group [bar].
    levels, conf_level
        As in :func:`exact_boundaries`.
    replicate_hists : (LogHistogram, LogHistogram or None), optional
        Ceilings and floors per (replicate, pressure), group ``r * len(pressures) + k``: the
        limits then come from the spread of the replicate quantiles (:func:`replicate_limits`).

    Returns
    -------
    pandas.DataFrame
        The columns of :func:`exact_boundaries`; every value (boundaries, limits, floor_max,
        ceiling_min) is within the histograms' relative accuracy ``alpha`` of the exact one on
        the same samples (the order-statistic limits at the same ranks).
    """
    levels = check_levels(levels)
    pressures = np.asarray(pressures, dtype=float)

    def side(hist, n, est, k: int, probs):
        nk = int(n[k])
        lows, highs = [], []
        for q in probs:
            lo, hi = order_statistic_interval(nk, float(q), conf_level)
            ranks = np.zeros((hist.n_groups, 2), dtype=np.int64)
            ranks[k] = (lo - 1, min(hi, nk) - 1)
            v = hist.rank_value(ranks)[k]
            lows.append(float(v[0]))
            highs.append(float(v[1]) if hi <= nk else math.inf)
        return est[k], np.array(lows), np.array(highs)

    def extreme(hist, k: int, rank: int) -> float:
        ranks = np.zeros((hist.n_groups, 1), dtype=np.int64)
        ranks[k] = rank
        return float(hist.rank_value(ranks)[k, 0])

    n_p = pressures.size
    n_rep = 1
    if replicate_hists is not None:
        n_rep = replicate_hists[0].n_groups // max(n_p, 1)

    def by_replicate(hist, probs):  # (replicate, pressure, level)
        return hist.quantile(probs).reshape(n_rep, n_p, len(probs))

    # every group's quantiles and counts at once, then read per pressure
    up_probs = [1.0 - v for v in levels]
    n_c, q_c = ceiling_hist.n, ceiling_hist.quantile(up_probs)
    if floor_hist is not None:
        n_f, q_f = floor_hist.n, floor_hist.quantile(list(levels))
    if n_rep > 1:
        rq_c = by_replicate(replicate_hists[0], up_probs)
        rq_f = (by_replicate(replicate_hists[1], list(levels))
                if replicate_hists[1] is not None else None)
    rows = []
    for k, p in enumerate(pressures):
        nk = int(n_c[k])
        if nk == 0:
            continue
        upper = side(ceiling_hist, n_c, q_c, k, up_probs)
        if n_rep > 1:
            upper = (upper[0], *replicate_limits(upper[0], rq_c[:, k, :], conf_level))
        lower, fmax = None, math.nan
        if floor_hist is not None and int(n_f[k]):
            lower = side(floor_hist, n_f, q_f, k, list(levels))
            if n_rep > 1 and rq_f is not None:
                lower = (lower[0], *replicate_limits(lower[0], rq_f[:, k, :], conf_level))
            fmax = extreme(floor_hist, k, int(n_f[k]) - 1)
        rows.append(_row(float(p), nk, int(ceiling_hist.n_inf[k]), levels, upper, lower, fmax,
                         extreme(ceiling_hist, k, 0)))
    return _attrs(pd.DataFrame(rows), levels, conf_level,
                  f"quantiles of log-bucket histograms (relative accuracy "
                  f"{ceiling_hist.alpha:g})", n_rep)


def classify_envelope(planet_mass, spacefaring, feasible, ceiling, floor, tol: float, *,
                      floor_rtol: float = FLOOR_RTOL) -> np.ndarray:
    """Compare solved vehicles with the envelope floor <= M < ceiling of their sample.

    Parameters
    ----------
    planet_mass : array_like
        M [Earth masses].
    spacefaring, feasible : array_like of bool
        The stored flags of the vehicle solved at M.
    ceiling, floor : array_like
        The sample's ceiling at the cell's pressure (``inf`` = censored) and floor [Earth
        masses].
    tol : float
        Width of the ceiling search's final bracket [Earth masses].
    floor_rtol : float
        Relative distance from the floor counted as rounding [-].

    Returns
    -------
    numpy.ndarray of int8
        Codes into :data:`ENVELOPE_KINDS` (0 = agree), broadcast shape of the inputs.
    """
    m, c, f = (np.asarray(v, dtype=float) for v in (planet_mass, ceiling, floor))
    sf = np.asarray(spacefaring, dtype=bool)
    feas = np.asarray(feasible, dtype=bool)
    m, c, f, sf, feas = np.broadcast_arrays(m, c, f, sf, feas)
    geo_pred = m >= f
    feas_pred = m < c
    pred = geo_pred & feas_pred
    near_floor = np.abs(m - f) <= floor_rtol * f
    with np.errstate(invalid="ignore"):
        above = m - c  # > 0 above the ceiling; -inf when censored
    kind = np.zeros(m.shape, dtype=np.int8)
    unexplained = ENVELOPE_KINDS.index("unexplained")
    # spacefaring where the envelope says not: above the ceiling, or below the floor
    extra = sf & ~pred
    geo_bad = extra & ~geo_pred
    kind[geo_bad] = np.where(near_floor[geo_bad], ENVELOPE_KINDS.index("at_floor_rounding"),
                             unexplained)
    over = extra & geo_pred & ~feas_pred
    kind[over] = np.where(above[over] <= tol,
                          ENVELOPE_KINDS.index("feasible_within_tol_above_ceiling"),
                          ENVELOPE_KINDS.index("feasible_window_above_ceiling"))
    # not spacefaring inside the envelope: an infeasible vehicle, or a failed screen
    missing = ~sf & pred
    infeasible = missing & ~feas
    kind[infeasible] = np.where(-above[infeasible] <= tol,
                                ENVELOPE_KINDS.index("infeasible_within_tol_below_ceiling"),
                                unexplained)
    screen = missing & feas
    kind[screen] = np.where(near_floor[screen], ENVELOPE_KINDS.index("at_floor_rounding"),
                            unexplained)
    return kind


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def boundary_comparison(tables: dict, levels=DEFAULT_LEVELS) -> tuple[pd.DataFrame, list]:
    """Exact boundary tables of several studies side by side, at the pressures all share.

    Parameters
    ----------
    tables : dict
        Study label -> :func:`exact_boundaries` table (the baseline first).
    levels : sequence of float
        Probability levels [-].

    Returns
    -------
    (pandas.DataFrame, list of float)
        One row per shared pressure, side (``upper``: ``mass_at_<p>``, a quantile of the
        ceiling; ``lower``: ``lower_mass_at_<p>``, of the floor) and level: per study its
        boundary with its ``low`` and ``high`` limits [Earth masses], as in its own report;
        per other study the difference to the baseline with the MOVER interval built from the
        two studies' limits (:func:`sfuq.stats.differences.mover_difference`; NaN where a
        value is censored). And the shared pressures [bar].
    """
    labels = list(tables)
    base = labels[0]
    by = {k: t.set_index(_PRESSURE) for k, t in tables.items()}
    pressures = shared_values([np.asarray(t.index, dtype=float) for t in by.values()])
    rows = []
    for p in pressures:
        for side, col in (("upper", "mass_at"), ("lower", "lower_mass_at")):
            for v in check_levels(levels):
                name = f"{col}_{v:g}"
                row: dict[str, Any] = {_PRESSURE: p, "boundary": side, "level": v}
                vals = {}
                for k in labels:
                    r = by[k].loc[p]
                    vals[k] = tuple(float(r[f"{name}{x}"]) for x in ("", "_low", "_high"))
                    row[k], row[f"{k} low"], row[f"{k} high"] = vals[k]
                for k in labels[1:]:
                    with np.errstate(invalid="ignore"):
                        d = mover_difference(*vals[base], *vals[k])
                    row[f"{k} - {base}"], row[f"{k} - {base} low"], row[f"{k} - {base} high"] = d
                rows.append(row)
    return pd.DataFrame(rows), pressures


def write_boundary_comparison(ctx, have: list, tables: dict, *, name: str, source: str
                              ) -> bool:
    """Write the table of :func:`boundary_comparison` of ``tables`` (label -> exact boundary
    table of each study in ``have``) into ``ctx.rep`` as ``name``, with what ``source`` the
    boundaries come from, the pressures left out and a summary sentence; return whether a
    pressure was shared."""
    rep = ctx.rep
    t, pressures = boundary_comparison(tables)
    for s in have:
        extra = sorted(set(map(float, tables[s.label][_PRESSURE])) - set(pressures))
        if extra:
            ctx.left_out.append(f"{s.label}: {source} at {', '.join(fmt(p) for p in extra)} "
                                "bar (not in every study)")
    if not pressures:
        rep.para("The studies share no surface pressure.")
        return False
    cl = f"{100 * float(ctx.opts['conf_level']):g}%"
    base = have[0].label
    methods = sorted({str(tables[s.label].attrs.get("interval", "")) for s in have} - {""})
    rep.para(
        f"Envelope boundaries from {source} [Earth masses] at every shared pressure [bar], as "
        "in each study's own report: going up in mass, P(spacefaring) falls through each "
        "level at the (1 - level) quantile of the ceilings (`upper`) and rises through it at "
        "the level quantile of the geophysical floors (`lower`), exact sample quantiles with "
        f"{cl} limits ({'; '.join(methods) or 'see each report'}); beside them the difference "
        f"to {base} with its MOVER interval from the two studies' limits (inf = censored above "
        "the search range, NaN differences then).")
    shown = pd.DataFrame({"pressure [bar]": t[_PRESSURE], "boundary": [
        f"{'falls' if b == 'upper' else 'rises'} through {v:g}"
        for b, v in zip(t["boundary"], t["level"], strict=True)]})
    for s in have:
        k = s.label
        shown[k] = [f"{fmt(a)} ({fmt(lo)} - {fmt(hi)})" for a, lo, hi in
                    zip(t[k], t[f"{k} low"], t[f"{k} high"], strict=True)]
    for s in have[1:]:
        d = f"{s.label} - {base}"
        shown[d] = [f"{fmt(a)} ({fmt(lo)} - {fmt(hi)})" for a, lo, hi in
                    zip(t[d], t[f"{d} low"], t[f"{d} high"], strict=True)]
    rep.table(name, t, f"Envelope boundaries from {source} side by side [Earth masses], "
              f"with {cl} limits and the differences to the baseline.", shown=shown)
    p = np.asarray(pressures, dtype=float)
    p0 = float(p[nearest_1_bar(p)])
    row = t[(t[_PRESSURE] == p0) & (t["boundary"] == "upper") & (t["level"] == 0.05)]
    if len(row):
        r = row.iloc[0]
        ctx.summary.append(
            f"Envelope boundaries from {source} at {fmt(p0)} bar: P(spacefaring) falls below "
            "0.05 at " + ", ".join(f"{fmt(r[s.label])} [{fmt(r[s.label + ' low'])}, "
                                   f"{fmt(r[s.label + ' high'])}] Earth masses in {s.label}"
                                   for s in have) + ".")
    return True


def compare_boundaries(ctx) -> bool:
    """The comparison of the ceiling runs' envelope boundaries (:meth:`Boundaries.compare`):
    each study's exact boundaries with their limits (the table of its own report) at every
    shared pressure, and the differences to the baseline with intervals."""
    ctx.rep.heading("Envelope boundaries (run `ceiling`)")
    have = ctx.comparable("boundaries", "ceiling", "the envelope boundaries of the ceiling "
                          "runs", "boundaries")
    if have is None:
        return False
    usable = [s for s in have if s.states["boundaries"].get("floor_hist") is not None]
    for s in have:
        if s not in usable:
            ctx.left_out.append(f"{s.label}: the ceiling run stores no floors (no boundaries)")
    if len(usable) < 2:
        ctx.rep.para("Fewer than two ceiling runs store floors: no boundaries are compared.")
        return False
    cl = float(ctx.opts["conf_level"])
    tables = {s.label: crossing_table(s.states["boundaries"], s.states["boundaries"]["pressures"],
                                      conf_level=cl) for s in usable}
    done = write_boundary_comparison(ctx, usable, tables, name="envelope_boundaries",
                                     source="the ceiling runs")
    if done:
        pressures = shared_values([np.asarray(t[_PRESSURE], dtype=float)
                                   for t in tables.values()])
        split = {s.label: boundaries_by_model(s.states["boundaries"], s.info("ceiling"),
                                              conf_level=cl) for s in usable}
        ests = [f"{c}_{v:g}" for c in ("mass_at", "lower_mass_at") for v in DEFAULT_LEVELS]
        compare_by_model(
            ctx, {k: t[t[_PRESSURE].isin(pressures)] if len(t) else None
                  for k, t in split.items()},
            name="envelope_boundaries_by_model_comparison",
            what="the envelope boundaries of the ceiling runs", keys=[_PRESSURE],
            values=["n", *(f"{c}{x}" for c in ests for x in ("", "_low", "_high"))],
            differences=ests, movers=tuple((c, f"{c}_low", f"{c}_high") for c in ests),
            shown=[c for c in ests if c.startswith("mass_at")],
            intro="Per surface pressure [bar], the planet masses [Earth masses] where "
                  "P(spacefaring) falls through each level going up in mass (`mass_at_<p>`, "
                  "quantiles of the ceiling) and rises through it at the low end "
                  "(`lower_mass_at_<p>`, of the floor), with their limits (inf = censored "
                  "above the search range, NaN differences then).")
    return done


register(Boundaries())
