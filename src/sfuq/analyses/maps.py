"""Probability-of-spacefaring maps (run ``map``, table ``points``): reduction, merge, section.

Per chunk and grid cell the reduction keeps exact counts (samples, spacefaring samples, feasible
samples), the exact count of each engine number among the feasible samples, and a log-bucket
histogram of the feasible launch masses of relative accuracy :data:`ALPHA`
(:class:`sfuq.stats.sketch.LogHistogram`). The merged map table is that of
:func:`map_table` on the stored points: probabilities and engine medians exact, the
median launch mass within a relative :data:`ALPHA` of the exact median. Its memory is set by the
grid and the spread of launch masses in a cell, not by the number of samples.

When the run also found every sample's ceiling and floor at each map pressure (its ``ceilings``
table, see :class:`sfuq.runs.map.MapRun` ``crossings``), the reduction keeps their summaries
per pressure (:func:`sfuq.analyses.boundaries.crossing_reduction`), from which the map's
contours are drawn as exact quantiles, and counts per cell the (sample, cell) pairs whose stored
``spacefaring`` flag disagrees with floor <= M < ceiling, by kind
(:func:`sfuq.analyses.boundaries.consistency_reduction`). The section fails (the report exits
non-zero) when a disagreement has no explanation.

The in-memory functions on a stored points table are here too: :func:`map_table` (per cell the
probability of being spacefaring and that of a feasible vehicle, each with its standard error and
limits by the report's formula, :func:`cell_intervals`, and the median launch mass [t] and engine
count over the feasible samples),
:func:`envelope_boundaries` (per pressure, the mass where the probability falls through given
levels, interpolated in log mass) and the figures. Planet masses are in Earth masses,
pressures in bar and launch masses in tonnes in the tables (kg in the stored points table).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..constants import TONNE
from ..errors import SfuqError
from ..figstyle import log_axis, margins
from ..params import PARAMETERS
from ..stats.differences import mover_difference
from ..stats.intervals import probability_interval
from ..stats.sketch import (
    HistogramSum,
    LogHistogram,
    PairSum,
    int_histogram_quantile,
    unique_pairs,
)
from .base import Analysis, ReportContext, chunk_is_empty, grid_index, nonempty_parts
from .boundaries import (
    DEFAULT_LEVELS,
    EXAMPLE_FIELDS,
    EXAMPLE_PARAM,
    MAX_EXAMPLES,
    CrossingFold,
    consistency_reduction,
    consistency_table,
    crossing_part,
    crossing_reduction,
    crossing_table,
    replicates_of,
    write_boundary_comparison,
)
from .common import (
    compare_by_model,
    exact_run,
    fmt,
    nearest_1_bar,
    shared_values,
    side_by_side,
    sig,
    with_choice,
)
from .registry import register
from .spread import MODEL_CODE_COLUMNS, replicate_of

if TYPE_CHECKING:
    from matplotlib.figure import Figure

ALPHA = 5.0e-3
"""Relative accuracy of the per-cell median launch mass (0.5%)."""


_MASS = "planet_mass"
_PRESSURE = "surface_pressure"
_REP_KEYS = ("rep.n", "rep.spacefaring", "rep.feasible")


def grids(columns, info) -> tuple[np.ndarray, np.ndarray]:
    """(planet masses [Earth masses], pressures [bar]) of the run's grid."""
    m = info.get("planet_mass")
    p = info.get("surface_pressure")
    if m is None or p is None:
        return (np.unique(np.asarray(columns["planet_mass"], dtype=float)),
                np.unique(np.asarray(columns["surface_pressure"], dtype=float)))
    return np.asarray(m, dtype=float), np.asarray(p, dtype=float)


def cells(columns, masses, pressures) -> np.ndarray:
    """Cell index mass_index * len(pressures) + pressure_index of every row."""
    i = grid_index(columns["planet_mass"], masses, "points table planet_mass")
    j = grid_index(columns["surface_pressure"], pressures, "points table surface_pressure")
    return i.astype(np.int64) * pressures.size + j


def cell_intervals(hits, n, name: str, conf_level: float = 0.95
                   ) -> tuple[dict[str, np.ndarray], str]:
    """Per-cell probabilities with their standard errors and intervals: the one formula of the
    report's ``map_cells`` table and of :func:`map_table`
    (:func:`sfuq.stats.intervals.probability_interval`).

    Parameters
    ----------
    hits, n : numpy.ndarray, shape (R, cells)
        Successes and samples per replicate (R = 1: one pooled count) and cell.
    name : str
        The probability's column, e.g. ``probability``.
    conf_level : float
        Coverage of the intervals.

    Returns
    -------
    (dict, str)
        Columns ``<name>``, ``<name>_se``, ``<name>_low``, ``<name>_high`` [-] and, for
        ``probability``, ``interval`` (``replicates``: the Student-t interval of the
        replicates' spread; ``wilson``: the Wilson score interval of the pooled count, used
        where the replicates agree exactly, as at P = 0 or 1, and for one replicate); and a
        sentence saying how the standard error and the interval are computed.
    """
    hits = np.asarray(hits)
    r = hits.shape[0]
    with np.errstate(invalid="ignore", divide="ignore"):
        res = probability_interval(hits, n, conf_level)
    cols = {name: res["p"], f"{name}_se": res["se"], f"{name}_low": res["low"],
            f"{name}_high": res["high"]}
    if name == "probability":
        cols["interval"] = np.where([m.startswith("Student-t") for m in res["method"]],
                                    "replicates", "wilson")
    cl = f"{100 * conf_level:g}%"
    if r > 1:
        text = (f"standard deviation of the {r} independent replicates' probabilities / "
                f"sqrt({r}) (randomized QMC), with the {cl} Student-t interval of their spread "
                "(`interval` = replicates); where the replicates agree exactly, as they do at "
                "P = 0 or 1, their spread would claim certainty, so the binomial error and the "
                f"{cl} Wilson score interval of the pooled count are given instead "
                "(`interval` = wilson)")
    else:
        text = f"binomial sqrt(p(1-p)/n), with the {cl} Wilson score interval"
    return cols, text


def _chain(first, rest):
    yield first
    yield from rest


class Map(Analysis):
    """Per-cell probabilities and medians of the map run."""

    name = "map"
    run = "map"
    order = 30
    summary_order = 40
    seed_index = 3
    cost_rank = 3
    tables = ("points", "ceilings")
    version = 4
    columns = {"points": ("sample", "planet_mass", "surface_pressure", "spacefaring", "feasible",
                          "launch_mass", "engines", *MODEL_CODE_COLUMNS),
               # the parameters, which the check keeps for its unexplained examples (those
               # the table holds: the columns a run's file lacks are skipped)
               "ceilings": ("sample", "surface_pressure", "ceiling", "floor", *PARAMETERS,
                            *MODEL_CODE_COLUMNS)}

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the probability of the map's one planet mass, when
        it has one, and the envelope's boundaries on the map when the study has no ceiling run
        to give them."""
        lines = summary_lines(summary)
        one = [x for x in lines if x.startswith("On the map's one planet mass")][:1]
        lead = [x for x in lines if x.startswith("On the map, the probability")][:1]
        return ([(x, ("map_cells",), (x,)) for x in one]
                + [(x, ("map_transition", "map_probability", "map_boundaries"), (x,))
                   for x in lead])

    def compare(self, ctx) -> bool:
        """See :func:`compare_map`."""
        return compare_map(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        ceilings = columns.get("ceilings")
        columns = columns["points"]
        masses, pressures = grids(columns, info)
        n_cells = masses.size * pressures.size
        c = cells(columns, masses, pressures)
        sf = np.asarray(columns["spacefaring"], dtype=bool)
        feas = np.asarray(columns["feasible"], dtype=bool)
        hist = LogHistogram.from_values(np.asarray(columns["launch_mass"], dtype=float)[feas],
                                        c[feas], n_cells, ALPHA, what="feasible launch mass")
        eng = np.asarray(columns["engines"][feas], dtype=np.int64)  # (NA where no vehicle)
        if eng.size and eng.min() < 0:
            raise SfuqError("map run: a feasible vehicle with a negative engine count")
        g, v, k = unique_pairs(c[feas], eng, np.ones(eng.size, dtype=np.int64))
        reps = int(info.get("replicates") or 1)
        extra = {}
        if reps > 1:  # independent replicates: their spread gives the error bars

            rc = replicate_of(columns["sample"], info) * n_cells + c
            extra = {"rep.n": np.bincount(rc, minlength=reps * n_cells).astype(np.int64),
                     "rep.spacefaring": np.bincount(rc[sf], minlength=reps * n_cells
                                                    ).astype(np.int64),
                     "rep.feasible": np.bincount(rc[feas], minlength=reps * n_cells
                                                 ).astype(np.int64)}
        out = {
            **extra,
            "planet_mass": masses, "surface_pressure": pressures,
            "n": np.bincount(c, minlength=n_cells).astype(np.int64),
            "spacefaring": np.bincount(c[sf], minlength=n_cells).astype(np.int64),
            "feasible": np.bincount(c[feas], minlength=n_cells).astype(np.int64),
            "engines.group": g, "engines.value": v, "engines.count": k,
            **hist.to_arrays("launch_mass"),
        }
        out.update(_model_counts(columns, info, c, sf, n_cells, feas))
        if ceilings is not None and "floor" in ceilings:

            j = grid_index(ceilings["surface_pressure"], pressures,
                           "ceilings table surface_pressure")
            cei = np.asarray(ceilings["ceiling"], dtype=float)
            rep, n_rep = replicates_of(ceilings, info)
            exact = exact_run(info, cei.size // max(pressures.size, 1))
            out.update(crossing_reduction(cei, ceilings["floor"], j, pressures.size, exact,
                                          prefix="crossings.", replicate=rep,
                                          n_replicates=n_rep))
            if exact:  # each crossing's model choice, for the transition per choice
                for _, col, _ in _model_columns(info):
                    if col in ceilings:
                        out[f"{CROSSING_CODES}{col}"] = np.asarray(ceilings[col]).astype(
                            np.int8)
            out.update(consistency_reduction(columns, ceilings, masses, pressures,
                                             _tol(info), c))
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)

        state: dict[str, Any] | None = None
        crossings = CrossingFold("crossings.")
        counts, examples, checked = None, {f: [] for f in EXAMPLE_FIELDS}, []
        params: dict[str, list] = {}
        by_model: dict[str, Any] = {}
        pieces: dict[str, tuple[HistogramSum, PairSum]] = {}
        crossing_codes: dict[str, list] = {}
        for p in parts:
            checked.append("consistency.counts" in p)
            if checked[-1]:
                crossings.add(p)
                for k in p:
                    if k.startswith(CROSSING_CODES):
                        crossing_codes.setdefault(k[len(CROSSING_CODES):], []).append(
                            np.asarray(p[k]))
                c = np.asarray(p["consistency.counts"], dtype=np.int64)
                counts = c if counts is None else counts + c
                for f in EXAMPLE_FIELDS:
                    examples[f].append(np.asarray(p[f"consistency.example_{f}"]))
                for k in p:
                    if k.startswith(EXAMPLE_PARAM):
                        params.setdefault(k[len(EXAMPLE_PARAM):], []).append(np.asarray(p[k]))
            hist = LogHistogram.from_arrays(p, "launch_mass")
            eng = (p["engines.group"], p["engines.value"], p["engines.count"])
            for k in p:
                if k.startswith("model."):  # per model choice: summed like the counts
                    by_model[k] = np.asarray(p[k], dtype=np.int64) + by_model.get(k, 0)
                elif k.startswith(BY_MODEL) and k.endswith(".engines.group"):
                    col = k[len(BY_MODEL):-len(".engines.group")]
                    h, e = pieces.setdefault(col, (HistogramSum(), PairSum()))
                    h.add(LogHistogram.from_arrays(p, f"{BY_MODEL}{col}.launch_mass"))
                    e.add(*(p[f"{BY_MODEL}{col}.engines.{f}"] for f in ("group", "value",
                                                                        "count")))
            if state is None:
                state = {k: np.asarray(p[k]) for k in ("planet_mass", "surface_pressure", "n",
                                                       "spacefaring", "feasible")}
                state["hist"], state["engines"] = HistogramSum(), PairSum()
                state["hist"].add(hist)
                state["engines"].add(*eng)
                for k in _REP_KEYS:
                    if k in p:
                        state[k] = np.asarray(p[k])
                continue
            for k in _REP_KEYS:
                if k in p:
                    state[k] = state[k] + p[k]
            for k in ("planet_mass", "surface_pressure"):
                if not np.array_equal(state[k], p[k]):
                    raise SfuqError("map reductions of different grids cannot merge")
            for k in ("n", "spacefaring", "feasible"):
                state[k] = state[k] + p[k]
            state["hist"].add(hist)
            state["engines"].add(*eng)
        if state is None:
            raise SfuqError("map run: no chunk to merge")
        state["hist"], state["engines"] = state["hist"].result(), state["engines"].result()
        state.update(by_model)
        state["model_pieces"] = {col: (h.result(), e.result()) for col, (h, e) in pieces.items()}
        if all(checked):  # the check and the contours need every chunk's crossings
            state["consistency"] = counts
            state["examples"] = {f: np.concatenate(v) for f, v in examples.items()}
            # the parameters of the examples, where every chunk kept them
            state["example_params"] = {k: np.concatenate(v) for k, v in params.items()
                                       if len(v) == len(examples["sample"])}
            state["crossings"] = crossings.state()
            cross = state["crossings"]
            if cross is not None and "values" in cross:  # the codes where every chunk kept them
                n = cross["values"][0].size
                codes = {k: np.concatenate(v) for k, v in crossing_codes.items()
                         if len(v) == len(checked)}
                cross["model"] = {k: v for k, v in codes.items() if v.size == n}
        return state

    combines = True

    def combine(self, parts, info):
        """See :meth:`Analysis.combine`: the merged state written back as one part (counts,
        histograms and engine pairs summed, crossing values and examples in chunk order)."""
        parts = nonempty_parts(parts)
        first = next(parts, None)
        if first is None:
            return {}
        state = self.merge(_chain(first, parts), info)
        out = {k: state[k] for k in ("planet_mass", "surface_pressure", "n", "spacefaring",
                                     "feasible", *_REP_KEYS) if k in state}
        out.update({k: v for k, v in state.items() if k.startswith("model.")})
        for col, (h, (g, v, k)) in state.get("model_pieces", {}).items():
            out.update({**h.to_arrays(f"{BY_MODEL}{col}.launch_mass"),
                        f"{BY_MODEL}{col}.engines.group": g,
                        f"{BY_MODEL}{col}.engines.value": v,
                        f"{BY_MODEL}{col}.engines.count": k})
        g, v, k = state["engines"]
        out.update({"engines.group": g, "engines.value": v, "engines.count": k,
                    **state["hist"].to_arrays("launch_mass")})
        if "consistency" in state:
            out["consistency.counts"] = state["consistency"]
            out.update({f"consistency.example_{f}": x for f, x in state["examples"].items()})
            out.update({f"{EXAMPLE_PARAM}{k}": x
                        for k, x in state.get("example_params", {}).items()})
            out.update(crossing_part(state["crossings"], "crossings."))
            for k, v in ((state["crossings"] or {}).get("model") or {}).items():
                out[f"{CROSSING_CODES}{k}"] = v
        return out


    @staticmethod
    def map_table(state, conf_level: float = 0.95, iid: bool = True) -> pd.DataFrame:
        """The table of :func:`map_table` from the merged state (the same columns, from the
        same counts by the same formula, :func:`cell_intervals`)."""

        m, p = state["planet_mass"], state["surface_pressure"]
        n_cells = m.size * p.size
        mi, pj = np.divmod(np.arange(n_cells), p.size)
        n = state["n"]
        med_lm = state["hist"].quantile([0.5])[:, 0] / TONNE
        g, v, k = state["engines"]
        dense = np.zeros((n_cells, int(v.max()) + 1 if v.size else 1), dtype=np.int64)
        np.add.at(dense, (g, v), k)
        med_eng = int_histogram_quantile(dense, [0.5])[:, 0]
        if "rep.n" in state:  # randomized QMC: the error bars from the replicates
            r = state["rep.n"].size // n_cells
            rn = state["rep.n"].reshape(r, n_cells)
            hits = state["rep.spacefaring"].reshape(r, n_cells)
            feas = (state["rep.feasible"].reshape(r, n_cells) if "rep.feasible" in state
                    else state["feasible"].reshape(1, n_cells))
            feas_n = rn if "rep.feasible" in state else n.reshape(1, n_cells)
        else:
            rn, hits = n.reshape(1, n_cells), state["spacefaring"].reshape(1, n_cells)
            feas, feas_n = state["feasible"].reshape(1, n_cells), rn
        sf, text = cell_intervals(hits, rn, "probability", conf_level)
        fe, _ = cell_intervals(feas, feas_n, "feasible_probability", conf_level)
        t = pd.DataFrame({
            "planet_mass": m[mi], "surface_pressure": p[pj], "n": n, **sf, **fe,
            "n_feasible": state["feasible"], "median_launch_mass_t": med_lm,
            "median_engines": med_eng,
        })
        if not iid and hits.shape[0] == 1:
            text += (", an iid formula that only approximates the error of this run's QMC "
                     "sample (one replicate)")
        t.attrs["se"] = text
        t.attrs["conf_level"] = conf_level
        t = t[t["n"] > 0]
        attrs = dict(t.attrs)
        t = t.sort_values(["surface_pressure", "planet_mass"]).reset_index(drop=True)
        t.attrs.update(attrs)
        return t

    def section(self, rep, state, ctx: ReportContext) -> None:

        rep.heading("Probability-of-spacefaring maps (run `map`)")
        t = self.map_table(state, ctx.opts.get("conf_level", 0.95), ctx.info.get("iid", True))
        n_masses = t["planet_mass"].nunique()
        # no boundary in mass can be interpolated on one planet mass
        grid_b = envelope_boundaries(t if n_masses >= 2 else t.iloc[:0])
        crossings = state.get("crossings")
        exact_b = (crossing_table(crossings, state["surface_pressure"],
                                  conf_level=ctx.opts["conf_level"])
                   if crossings is not None else None)
        contours = (
            "The contours at 0.95, 0.5 and 0.05 are drawn from each sample's crossing masses, "
            "found at every map pressure: going up in mass, the probability falls through p at "
            "the (1 - p) quantile of the ceilings and rises through p at the p quantile of the "
            "geophysical floors (exact sample quantiles, table `map_boundaries`; a lower "
            "boundary below the smallest grid mass lies off the map)."
            if exact_b is not None else
            "This map run stores no crossing masses (`crossings = false`): the contours are "
            "interpolated between grid cells.")
        se_txt = t.attrs["se"]
        rep.para(
            "Per grid cell: the share of samples that are spacefaring (feasible vehicle, "
            f"Ra >= 1e6 and Rm >= 50) and the share with a feasible vehicle, each with its "
            f"standard error and limits (`_low`, `_high`): {se_txt}. "
            f"{contours} Grid-interpolated boundaries (a cross-check): per pressure, the "
            "planet mass where the cell probability first falls through 0.95, 0.5 and 0.05 "
            "going up in mass, linear in probability against log mass (inf = still above the "
            "level at the largest grid mass, '-' = never reached). Medians of launch mass and "
            "engine count are over the feasible samples of each cell only; the engine medians "
            f"are exact, the launch-mass medians within {100 * ALPHA:g}% of the exact median "
            "(a mergeable log-bucket histogram per cell)."
        )
        by_model = map_by_model(state, ctx.info, ctx.opts.get("conf_level", 0.95))
        if n_masses >= 2:
            rep.table("envelope_boundaries_grid", grid_b, "Envelope boundaries interpolated on "
                      "the map grid [Earth masses] per surface pressure [bar], a cross-check of "
                      "the exact boundaries.")
        else:
            rep.para("The grid has a single planet mass, so no boundary can be interpolated "
                     "between grid masses: the probabilities of that planet are in the table "
                     "below (and, with their intervals, in the summary).")
        if exact_b is not None:
            rep.table("map_boundaries", exact_b, "Envelope boundaries at every map pressure "
                      "[bar] from the map samples' ceilings and floors [Earth masses], with "
                      f"limits ({exact_b.attrs.get('interval', '')}; the contours of the map).",
                      shown=False)
        if by_model is not None:
            rep.para("The model's form is uncertain in this study: the map above averages the "
                     "choices by their weights (every sample drew its own); the table "
                     "`map_cells_by_model` gives each cell's probabilities among the samples "
                     "of each choice (binomial standard errors and Wilson limits of the "
                     "choice's pooled counts), its feasible samples and their median launch "
                     "mass and engine count (computed as for the map, from per-choice "
                     f"histograms: engine medians exact, launch-mass medians within "
                     f"{100 * ALPHA:g}%).")
            rep.table("map_cells_by_model", by_model, "Per-cell probabilities per model "
                      "choice (planet mass [Earth masses], pressure [bar], probabilities [-], "
                      "median launch mass [t], median engines [-]).",
                      shown=False)
            grid_by = envelope_boundaries_by_model(by_model) if n_masses >= 2 else None
            if grid_by is not None:
                rep.table("envelope_boundaries_grid_by_model", grid_by, "Envelope boundaries "
                          "interpolated on the map grid [Earth masses] per model choice and "
                          "surface pressure [bar], from the cell probabilities of that "
                          "choice's samples (`map_cells_by_model`), as the table "
                          "`envelope_boundaries_grid` from all samples; `n_min [-]`: the "
                          "fewest samples of the choice in a cell of the grid at that "
                          "pressure (0 where none reached a cell).",
                          shown=grid_by.drop(columns="model_code").rename(
                              columns={"n_min": "n_min [-]"}))
            ctx.summary["map_by_model"] = by_model
        rep.table("map_cells", t, "Per-cell statistics (planet mass [Earth masses], pressure "
                  "[bar], probabilities with standard errors and "
                  f"{100 * ctx.opts.get('conf_level', 0.95):g}% limits [-], median launch mass "
                  "[t], median engines [-]).",
                  shown=None if len(t) <= 60 else False)
        single = len(t) == 1
        if single:
            rep.para("One grid cell: no map is drawn (it would be a single square).")
        else:
            self._figures(rep, t, exact_b, by_model)
            self._transition(rep, state, ctx)
        if "sensitivity_map" not in ctx.extras.get("runs_present", ()):
            rep.para(
                "Per-cell Sobol' indices of log10 engine demand "
                "(`sfuq.analyses.sensitivity_map.sensitivity_map`) "
                "need a Saltelli design evaluated on a grid (a `[sensitivity_map]` run); this "
                "study stores none, so that map is not drawn."
            )
        self._summary(ctx, state, t, grid_b, exact_b, n_masses)
        self._consistency(rep, state, ctx, t)

    def _figures(self, rep, t, exact_b, by_model=None) -> None:

        rep.figure("map_probability", plot_probability_map, (t,),
                   "Probability of being spacefaring, with its 0.05, 0.5 and 0.95 "
                   + ("boundaries from the samples' crossing masses." if exact_b is not None
                      else "contours interpolated on the grid."), boundaries=exact_b)
        key = None if by_model is None else str(by_model["choice"].iloc[0])
        if key is not None:
            rep.figure("map_probability_by_model", plot_probability_map_by_model,
                       (t, by_model), f"Probability of being spacefaring among the samples "
                       f"of each {key} choice (one panel per choice, the same colour scale "
                       "as the map above), with its 0.05, 0.5 and 0.95 contours "
                       "interpolated on the grid.")
        rep.figure("map_feasible", plot_probability_map, (t,),
                   "Probability that the optimized vehicle satisfies the engine and launch-mass "
                   "limits.", value="feasible_probability",
                   title="Probability that the vehicle is feasible")
        if key is not None and "feasible_probability" in by_model:
            rep.figure("map_feasible_by_model", plot_probability_map_by_model, (t, by_model),
                       f"Probability [-] that the optimized vehicle satisfies the engine and "
                       f"launch-mass limits among the samples of each {key} choice (one panel "
                       "per choice, the colour scale of the map above), with its 0.05, 0.5 and "
                       "0.95 contours interpolated on the grid; planet mass in Earth masses, "
                       "pressure in bar.", value="feasible_probability",
                       title="Probability that the vehicle is feasible, per model choice")
        rep.figure("map_launch_mass", plot_median_map, (t, "median_launch_mass_t"),
                   "Median launch mass over the feasible samples of each cell.",
                   label="median launch mass [t]")
        if key is not None and "median_launch_mass_t" in by_model:
            rep.figure("map_launch_mass_by_model", plot_median_map_by_model,
                       (t, by_model, "median_launch_mass_t"),
                       f"Median launch mass over the feasible samples of each cell and "
                       f"{key} choice (one panel per choice, one colour scale).",
                       label="median launch mass [t]")
        rep.figure("map_engines", plot_median_map, (t, "median_engines"),
                   "Median engine count over the feasible samples of each cell.",
                   label="median first-stage engines [-]")
        if key is not None and "median_engines" in by_model:
            rep.figure("map_engines_by_model", plot_median_map_by_model,
                       (t, by_model, "median_engines"),
                       f"Median engine count [-] over the feasible samples of each cell and "
                       f"{key} choice (one panel per choice, one colour scale; grey: no "
                       "feasible sample); planet mass in Earth masses, pressure in bar.",
                       label="median first-stage engines [-]")

    def _summary(self, ctx, state, t, grid_b, exact_b, n_masses: int) -> None:
        se = t["probability_se"].to_numpy()
        masses = np.sort(t["planet_mass"].unique())
        ratio = masses[1:] / masses[:-1] if masses.size > 1 and masses[0] > 0 else np.array([])
        ctx.summary["map"] = {"grid_boundaries": grid_b, "boundaries": exact_b, "table": t,
                              "max_se": float(np.nanmax(se)) if se.size else float("nan"),
                              "n_min": int(t["n"].min()) if len(t) else 0,
                              "mass_step": float(np.median(ratio)) if ratio.size else None}
        if n_masses < 2:  # one planet: its probabilities with their intervals
            conf = ctx.opts.get("conf_level", 0.95)
            m, p = state["planet_mass"], state["surface_pressure"]
            n_cells = m.size * p.size
            rows = []
            for _, r in t.iterrows():
                i = int(np.flatnonzero(m == r["planet_mass"])[0]) * p.size + int(
                    np.flatnonzero(p == r["surface_pressure"])[0])
                if "rep.n" in state:
                    k = state["rep.spacefaring"].reshape(-1, n_cells)[:, i]
                    n = state["rep.n"].reshape(-1, n_cells)[:, i]
                else:
                    k, n = state["spacefaring"][i], state["n"][i]
                rows.append(probability_interval(k, n, conf, iid=ctx.info.get("iid", True)))
            ctx.summary["map"]["single_mass"] = t.assign(
                low=[r["low"] for r in rows], high=[r["high"] for r in rows],
                interval=[r["method"] for r in rows])
            ctx.summary["map"]["conf_level"] = conf
        ctx.summary.setdefault("diagnostics", []).append(
            f"Map: at least {ctx.summary['map']['n_min']} samples per cell; largest standard "
            f"error {fmt(ctx.summary['map']['max_se'])} ({t.attrs['se'].split(',')[0]}).")

    def _consistency(self, rep, state, ctx: ReportContext, t: pd.DataFrame) -> None:
        """The check that every solved vehicle is spacefaring exactly for floor <= M < ceiling;
        raises SfuqError (after writing its table) on an unexplained disagreement."""

        rep.heading("Consistency of the envelope", 3)
        if "consistency" not in state:
            rep.para("Not checked: this map run stores no ceilings and floors of its samples "
                     "(`crossings = false`).")
            ctx.summary["map"]["consistency"] = None
            return
        counts = state["consistency"]
        n = state["n"]
        k = state["surface_pressure"].size
        se_of = {(float(a), float(b)): float(v) for a, b, v in
                 zip(t["planet_mass"], t["surface_pressure"], t["probability_se"], strict=True)}
        se = np.array([se_of.get((float(state["planet_mass"][i // k]),
                                  float(state["surface_pressure"][i % k])), np.nan)
                       for i in range(n.size)])
        tab = consistency_table(counts, n, state["planet_mass"], state["surface_pressure"], se)
        total = int(n.sum())
        by = dict(zip(tab["kind"], tab["pairs"], strict=True))
        disagree = total - by["agree"]
        tol = _tol(ctx.info)
        rep.para(
            "If each sample's vehicle is feasible exactly below its ceiling, a cell's stored "
            "flag is spacefaring exactly when floor <= M < ceiling, and the boundaries are "
            f"quantiles of floor and ceiling. Of the {total} (sample, cell) pairs of the map, "
            f"{disagree} disagree. Kinds: within {fmt(tol)} Earth masses (the ceiling search's "
            "final bracket) below or above the ceiling; a feasible window above the first "
            "crossing (the engine count's sawtooth brings the vehicle back under the limits; "
            "it raises the cell's probability above P(floor <= M < ceiling) by the cell's "
            "window share, at most `max_cell_share`, so an upper boundary read as a ceiling "
            "quantile lies below the probability's own crossing by about that share divided by "
            "the ceiling's probability density there); rounding at the floor; unexplained (a "
            "model edge case: warned about, listed with its sample's parameters in the table "
            "`map_edge_cases`; `sfuq report --strict` fails on it)."
        )
        rep.table("map_consistency", tab, "Disagreements between the stored spacefaring flag and "
                  "floor <= M < ceiling, by kind: pairs, their share of all pairs, cells touched, "
                  "the largest share of one cell's samples and that cell (planet mass [Earth "
                  "masses], pressure [bar], binomial standard error of its probability [-]).")
        ctx.summary["map"]["consistency"] = {"total": total, "disagree": disagree,
                                             "by_kind": by, "tol": tol, "table": tab}
        ctx.summary.setdefault("diagnostics", []).append(
            f"Envelope consistency (map run): {disagree} of {total} (sample, cell) pairs "
            "disagree with floor <= M < ceiling, "
            f"{by['unexplained']} of them unexplained.")
        bad = by["unexplained"]
        if bad:
            self._edge_cases(rep, state, ctx, bad)

    def _transition(self, rep, state, ctx: ReportContext) -> None:
        """The transition figure and its table (:func:`transition_curves`), where the run kept
        its samples' crossing masses."""
        cl = float(ctx.opts["conf_level"])
        curves = transition_curves(state.get("crossings"), state["surface_pressure"],
                                   conf_level=cl, iid=bool(ctx.info.get("iid", True)))
        if curves is None:
            return
        m = np.sort(np.asarray(state["planet_mass"], dtype=float))
        step = (f": the map's cells are a factor of {fmt((m[-1] / m[0]) ** (1 / (m.size - 1)))} "
                "apart in mass" if m.size > 1 and m[0] > 0 else "")
        rep.table("map_transition", curves, "P(spacefaring) against planet mass [Earth masses] "
                  f"at {curves['surface_pressure'].nunique()} of the map's pressures [bar], "
                  "from the samples' floors and ceilings (no grid), with pointwise "
                  f"{100 * cl:g}% limits ({curves.attrs.get('method', '')}).", shown=False)
        rep.figure("map_transition", plot_transition, (curves,),
                   "The transition where it is: P(spacefaring) = P(floor <= M < ceiling) "
                   "against planet mass at "
                   f"{curves['surface_pressure'].nunique()} of the map's pressures, from the "
                   f"samples' crossing masses (no grid{step}), with pointwise "
                   f"{100 * cl:g}% bands; dotted: the levels of the boundaries.",
                   conf_level=cl)

        by_model = transition_by_model(state.get("crossings"), state["surface_pressure"],
                                       ctx.info, conf_level=cl,
                                       iid=bool(ctx.info.get("iid", True)))
        if by_model is None:
            return
        key = str(by_model["choice"].iloc[0])
        rep.para("The model's form is uncertain in this study: the transition above mixes the "
                 "choices by their weights. The table `map_transition_by_model` gives it among "
                 "the samples of each choice alone (same masses and pressures, same "
                 f"intervals), and the figure draws it per {key} choice, a panel each.")
        rep.table("map_transition_by_model", by_model, "P(spacefaring) against planet mass "
                  "[Earth masses] per model choice and pressure [bar], from the samples' floors "
                  f"and ceilings, with pointwise {100 * cl:g}% limits.", shown=False)
        rep.figure("map_transition_by_model", plot_transition_by_model, (by_model,),
                   f"The transition among the samples of each {key} choice (a panel each, "
                   "the pressures of the figure above), with pointwise "
                   f"{100 * cl:g}% bands; dotted: the levels of the boundaries.",
                   conf_level=cl)

    def _edge_cases(self, rep, state, ctx: ReportContext, bad: int) -> None:
        """The unexplained disagreements: a warning at the top of the report and a table of the
        kept examples with their samples' parameters (a model edge case to reproduce with
        :func:`sfuq.model.solve` and :func:`sfuq.envelope.ceiling`); with the ``strict``
        option the section then fails (the report exits 1)."""
        ex = state["examples"]
        first = (f"sample {int(ex['sample'][0])} at {fmt(float(ex['mass'][0]))} Earth "
                 f"masses and {fmt(float(ex['pressure'][0]))} bar: floor "
                 f"{fmt(float(ex['floor'][0]))}, ceiling {fmt(float(ex['ceiling'][0]))}, "
                 f"stored spacefaring {bool(ex['spacefaring'][0])}, feasible "
                 f"{bool(ex['feasible'][0])}") if ex["sample"].size else "no example kept"
        what = (f"{bad} (sample, cell) pair(s) of the map disagree with floor <= M < ceiling "
                f"in no explained way (first: {first})")
        tab = pd.DataFrame({"sample": ex["sample"].astype(np.int64),
                            "planet_mass": ex["mass"], "surface_pressure": ex["pressure"],
                            "ceiling": ex["ceiling"], "floor": ex["floor"],
                            "spacefaring": ex["spacefaring"].astype(bool),
                            "feasible": ex["feasible"].astype(bool),
                            **state.get("example_params", {})})
        rep.para(
            f"**Warning: a model edge case.** {what}. The envelope boundaries describe this "
            "model only up to these pairs, a share of at most "
            f"{fmt(bad / max(int(state['n'].sum()), 1))} of the map. The table lists them (up "
            f"to {MAX_EXAMPLES} per chunk) with their samples' parameters, to reproduce each "
            "with `sfuq solve --mass M --pressure P --set NAME=VALUE ...` and "
            "`sfuq.envelope.ceiling`; `sfuq report --strict` fails on them.")
        rep.table("map_edge_cases", tab, "Unexplained disagreements kept as examples: sample, "
                  "planet mass [Earth masses], pressure [bar], the sample's ceiling and floor "
                  "[Earth masses], the stored flags and the sample's parameters [units of the "
                  "parameter table].")
        ctx.notes.append(f"Warning: {what}; see the table `map_edge_cases` (a model edge "
                         "case; `--strict` makes the report fail on it).")
        if ctx.opts.get("strict"):
            raise SfuqError(
                f"map run: {what}; the envelope boundaries do not describe this model: see "
                "tables/map_edge_cases.csv (--strict)")


def _tol(info) -> float:
    """The ceiling search's bracket width recorded for the run [Earth masses]."""
    search = info.get("ceiling_search") or {}
    if "tol" in search:
        return float(search["tol"])
    from ..envelope import CEILING_TOL

    return float(CEILING_TOL)


def summary_lines(summary: dict) -> list[str]:
    """The summary sentences of the map: its boundaries (when the ceiling run gives none) and
    the check of the envelope."""

    m = summary.get("map")
    if m is None:
        return []
    lines = []
    if m.get("single_mass") is not None:
        cl = f"{100 * m['conf_level']:g}%"
        parts = [f"{fmt(r['probability'])} at {fmt(r['surface_pressure'])} bar ({cl} interval "
                 f"{fmt(r['low'])}-{fmt(r['high'])}, {r['interval']}; P(feasible vehicle) = "
                 f"{fmt(r['feasible_probability'])}; {int(r['n'])} samples)"
                 for _, r in m["single_mass"].iterrows()]
        mass = m["single_mass"]["planet_mass"].iloc[0]
        lines.append(f"On the map's one planet mass, {fmt(mass)} Earth masses, the probability "
                     "of being spacefaring is " + "; ".join(parts) + ".")
    exact = m.get("boundaries")
    b = m["grid_boundaries"] if exact is None else exact
    if summary.get("boundaries") is None and len(b) and "mass_at_0.5" in b:
        p = b["surface_pressure"].to_numpy()
        i = nearest_1_bar(p)
        row = b.iloc[i]
        pr = fmt(row["surface_pressure"])
        if exact is None:
            step = m.get("mass_step")
            how = (f" (interpolated between grid masses a factor {step:.3g} apart)" if step
                   else "")
        else:
            how = (f" (quantiles of the ceilings of the map's {int(row['n'])} samples, "
                   f"{100 * summary.get('conf_level', 0.95):g}% intervals in the "
                   "`map_boundaries` table)")
        lines.append(
            f"On the map, the probability of being spacefaring at {pr} bar falls below "
            f"0.95 at {sig(row.get('mass_at_0.95', math.nan))}, below 0.5 at "
            f"{sig(row['mass_at_0.5'])} and below 0.05 at "
            f"{sig(row.get('mass_at_0.05', math.nan))} Earth masses{how}.")
    c = m.get("consistency")
    if c:
        by = c["by_kind"]
        kinds = [(k, v) for k, v in by.items() if k != "agree" and v]
        detail = ("; ".join(f"{v} {k.replace('_', ' ')}" for k, v in kinds) if kinds
                  else "none")
        lines.append(
            f"Envelope check on the map run: {c['disagree']} of {c['total']} (sample, cell) "
            f"pairs disagree with floor <= M < ceiling ({detail}).")
    return lines


# --------------------------------------------------------------------------------------------
# In-memory map of a stored points table, and its figures


def require_columns(df: pd.DataFrame, cols, what: str) -> None:
    """Raise :class:`~sfuq.errors.SfuqError` naming the columns of ``cols`` that ``df`` lacks
    (``what`` names the table)."""
    missing = [c for c in cols if c not in df.columns]
    if missing:
        raise SfuqError(f"{what}: column(s) {missing} missing (has {list(df.columns)})")


def map_table(points: pd.DataFrame, *, column: str = "spacefaring", info=None,
              conf_level: float = 0.95) -> pd.DataFrame:
    """Per-cell statistics of the map run.

    Parameters
    ----------
    points : pandas.DataFrame
        The "map" run's points table: ``planet_mass`` [Earth masses], ``surface_pressure``
        [bar], ``spacefaring`` (bool) and, if present, ``feasible`` (bool), ``launch_mass`` [kg]
        and ``engines`` [-]; with ``info``, ``sample`` too.
    column : str
        Boolean column whose probability is mapped.
    info : dict, optional
        The run's record in the manifest (``samples``, ``replicates``). With R > 1 independent
        replicates (the ``sobol`` and ``lhs`` samplers' default) the error bars come from
        their spread, as in the report; without it the samples are taken as one replicate.
    conf_level : float
        Coverage of the intervals.

    Returns
    -------
    pandas.DataFrame
        One row per (planet_mass, surface_pressure), sorted by pressure then mass: ``n``,
        ``probability`` = k / n [-] with ``probability_se``, ``probability_low`` and
        ``probability_high`` [-] and ``interval`` (:func:`cell_intervals`: the same formula
        and the same numbers as the report's ``map_cells`` table), and when the columns exist
        ``feasible_probability`` with its ``_se``, ``_low``, ``_high`` [-], ``n_feasible``,
        ``median_launch_mass_t`` [t] and ``median_engines`` [-]. The medians are over the
        feasible samples of the cell only (NaN if none is feasible), so they describe the
        vehicles that can be built. ``attrs["se"]`` says how the errors are computed.
    """
    require_columns(points, [_MASS, _PRESSURE, column], "map points table")
    reps = int((info or {}).get("replicates") or 1)
    if reps > 1:
        require_columns(points, ["sample"], "map points table (with replicates)")
    df = points.copy()
    df["_hit"] = df[column].astype(bool)
    keys = [_PRESSURE, _MASS]
    g = df.groupby(keys, sort=True)
    out = g.size().rename("n").reset_index()
    n_cells = len(out)
    cell = g.ngroup().to_numpy(dtype=np.int64)
    rep = (replicate_of(df["sample"], info) if reps > 1
           else np.zeros(len(df), dtype=np.int64))
    idx = rep * n_cells + cell

    def counts(mask=None):
        sel = idx if mask is None else idx[np.asarray(mask, dtype=bool)]
        return np.bincount(sel, minlength=reps * n_cells).reshape(reps, n_cells)

    n_rep = counts()
    cols, text = cell_intervals(counts(df["_hit"]), n_rep, "probability", conf_level)
    for c, v in cols.items():
        out[c] = v
    attrs = {"se": text, "conf_level": conf_level}
    if "feasible" in df.columns:
        df["_feasible"] = df["feasible"].astype(bool)
        feas = df[df["_feasible"]]
        cols, _ = cell_intervals(counts(df["_feasible"]), n_rep, "feasible_probability",
                                 conf_level)
        for c, v in cols.items():
            out[c] = v
        out["n_feasible"] = df.groupby(keys, sort=True)["_feasible"].sum().astype(int
                                                                                   ).to_numpy()
        for src, dst, scale in (("launch_mass", "median_launch_mass_t", 1.0 / TONNE),
                                ("engines", "median_engines", 1.0)):
            if src in df.columns:
                # (float: a nullable count's median would be a nullable float)
                med = feas.groupby(keys, sort=True)[src].median().astype(float) * scale
                out = out.merge(med.rename(dst).reset_index(), on=keys, how="left")
    out = out[[_MASS, _PRESSURE] + [c for c in out.columns if c not in (_MASS, _PRESSURE)]]
    out.attrs.update(attrs)
    return out


def to_grid(table: pd.DataFrame, value: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A per-cell column as a 2-D array.

    Parameters
    ----------
    table : pandas.DataFrame
        Per-cell table with ``planet_mass`` and ``surface_pressure``.
    value : str
        Column to lay out.

    Returns
    -------
    planet_mass : numpy.ndarray, shape (m,)
        Sorted grid masses [Earth masses].
    surface_pressure : numpy.ndarray, shape (p,)
        Sorted grid pressures [bar].
    values : numpy.ndarray, shape (p, m)
        ``values[i, j]`` at pressure i and mass j; NaN for a missing cell.
    """
    require_columns(table, [_MASS, _PRESSURE, value], "map table")
    wide = table.pivot_table(index=_PRESSURE, columns=_MASS, values=value, aggfunc="first",
                             dropna=False).sort_index().sort_index(axis=1)
    return (wide.columns.to_numpy(dtype=float), wide.index.to_numpy(dtype=float),
            wide.to_numpy(dtype=float))


def _first_fall(logm: np.ndarray, p: np.ndarray, level: float) -> float:
    """log mass of the first downward crossing of ``level``; +inf if never below after reaching
    it, NaN if never reached."""
    above = p >= level
    if not above.any():
        return np.nan
    for i in range(p.size - 1):
        if above[i] and not above[i + 1]:
            t = (p[i] - level) / (p[i] - p[i + 1])
            return logm[i] + t * (logm[i + 1] - logm[i])
    return np.inf


def envelope_boundaries(
    table: pd.DataFrame, levels=DEFAULT_LEVELS, *, value: str = "probability"
) -> pd.DataFrame:
    """Planet mass where the probability of being spacefaring falls through each level.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    levels : sequence of float
        Probability levels in (0, 1).
    value : str
        Probability column.

    Returns
    -------
    pandas.DataFrame
        One row per pressure: ``surface_pressure`` [bar] and ``mass_at_<level>`` [Earth masses]
        for each level.

    Notes
    -----
    Masses are scanned upward; the boundary is the first interval where the probability goes
    from >= level to < level, interpolated linearly in probability against log mass. ``inf``:
    the probability is still >= level at the largest grid mass (boundary above the grid).
    NaN: the probability never reaches the level at this pressure. A probability that climbs
    at low mass (geophysics) and then falls is handled, since only downward crossings count.
    Missing cells (NaN probability) are skipped.
    """
    require_columns(table, [_MASS, _PRESSURE, value], "map table")
    rows = []
    for pressure, g in table.groupby(_PRESSURE, sort=True):
        g = g.sort_values(_MASS)
        g = g[np.isfinite(g[value].to_numpy(dtype=float))]
        logm = np.log(g[_MASS].to_numpy(dtype=float))
        p = g[value].to_numpy(dtype=float)
        row = {_PRESSURE: float(pressure)}
        for level in levels:
            row[f"mass_at_{level:g}"] = float(np.exp(_first_fall(logm, p, float(level))))
        rows.append(row)
    return pd.DataFrame(rows)


def cell_edges(x: np.ndarray, log: bool) -> np.ndarray:
    """Cell edges around sorted centres (geometric midpoints on a log axis)."""
    x = np.asarray(x, dtype=float)
    if x.size == 1:
        return np.array([x[0] / 1.5, x[0] * 1.5]) if log else np.array([x[0] - 0.5, x[0] + 0.5])
    t = np.log(x) if log else x
    mid = 0.5 * (t[1:] + t[:-1])
    e = np.r_[t[0] - (mid[0] - t[0]), mid, t[-1] + (t[-1] - mid[-1])]
    return np.exp(e) if log else e


def log_spaced(x: np.ndarray) -> bool:
    """Whether a grid axis is drawn on a log scale (every value positive)."""
    return bool(np.all(x > 0))


def grid_axes_labels(ax, mlog: bool, plog: bool) -> None:
    """Label a map's axes (planet mass [Earth masses], surface pressure [bar]) and set their
    scales (log where ``mlog``/``plog``)."""
    if mlog:
        log_axis(ax, "x")
    if plog:
        log_axis(ax, "y")
    ax.set_xlabel("planet mass [Earth masses]")
    ax.set_ylabel("surface pressure [bar]")


def plot_probability_map(
    table: pd.DataFrame,
    *,
    value: str = "probability",
    levels=DEFAULT_LEVELS,
    title: str = "Probability of being spacefaring",
    boundaries: pd.DataFrame | None = None,
) -> Figure:
    """Map of a probability on log mass and log pressure axes with labelled contours.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    value : str
        Probability column.
    levels : sequence of float
        Contour levels [-].
    title : str
        Figure title.
    boundaries : pandas.DataFrame, optional
        Boundaries per pressure from :func:`sfuq.analyses.boundaries.exact_boundaries`
        (``surface_pressure`` [bar], ``mass_at_<p>`` and ``lower_mass_at_<p>`` [Earth masses]):
        the contours are then these lines, drawn through the boundary at each pressure, instead
        of contours interpolated between grid cells.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    m, p, z = to_grid(table, value)
    mlog, plog = log_spaced(m), log_spaced(p)
    fig = Figure(figsize=(7.5, 5))
    margins(fig, left=0.8, right=0.3, bottom=0.6, top=0.4)  # the colour bar takes its share
    ax = fig.subplots()
    mesh = ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), z, cmap="viridis", vmin=0,
                         vmax=1, shading="flat")
    names = {"probability": "P(spacefaring)", "feasible_probability": "P(feasible vehicle)"}
    fig.colorbar(mesh, ax=ax, label=f"{names.get(value, value.replace('_', ' '))} [-]")
    lv = sorted(float(v) for v in levels)
    styles = [("--", "-", ":")[k % 3] for k in range(len(lv))]
    # dark lines on the bright (high-probability) end of viridis, white elsewhere
    colours = ["k" if v > 0.7 else "w" for v in lv]
    if boundaries is not None and len(boundaries):
        b = boundaries.sort_values(_PRESSURE)
        bp = b[_PRESSURE].to_numpy(dtype=float)
        xlim = cell_edges(m, mlog)[[0, -1]]
        for v, ls, col in zip(lv, styles, colours, strict=True):
            for side in ("mass_at", "lower_mass_at"):
                name = f"{side}_{v:g}"
                if name not in b:
                    continue
                x = b[name].to_numpy(dtype=float)
                ok = np.isfinite(x)
                if not ok.any():
                    continue
                ax.plot(x[ok], bp[ok], color=col, ls=ls, lw=1.6, marker="." if ok.sum() < 3
                        else None, label=f"P = {v:g}" if side == "mass_at" else None)
        ax.set_xlim(*xlim)
        leg = ax.legend(fontsize="small", loc="lower left", facecolor="0.55", framealpha=0.8,
                        labelcolor="w", title="boundary (sample quantiles)",
                        title_fontsize="small")
        leg.get_title().set_color("w")
    elif m.size > 1 and p.size > 1 and np.isfinite(z).any():
        cs = ax.contour(m, p, z, levels=lv, colors=colours, linewidths=1.6, linestyles=styles)
        ax.clabel(cs, fmt=lambda v: f"{v:g}", fontsize="small")
    grid_axes_labels(ax, mlog, plog)
    ax.set_title(title)
    return fig


def _first_choice(by_model: pd.DataFrame):
    """The first uncertain choice of a per-choice table (what the per-choice figures draw, a
    panel per value): its key, its rows and its values in code order (one row per code)."""
    key = by_model["choice"].iloc[0]
    first = by_model[by_model["choice"] == key]
    return key, first, first.drop_duplicates("model_code").sort_values("model_code")


def plot_probability_map_by_model(table: pd.DataFrame, by_model: pd.DataFrame, *,
                                  levels=DEFAULT_LEVELS, value: str = "p_spacefaring",
                                  title: str = "") -> Figure:
    """P(spacefaring) (or another probability, ``value``) per cell among the samples of each
    value of the first uncertain model choice: one panel per value, the colour scale and
    contour style of :func:`plot_probability_map` (contours interpolated on the grid).

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table` (its cells: ``planet_mass`` [Earth masses] and
        ``surface_pressure`` [bar]).
    by_model : pandas.DataFrame
        From :func:`map_by_model` (``choice``, ``model_code``, ``model_value``, the cell and
        ``value`` [-]); a cell no sample of a value reached is left blank.
    levels : sequence of float
        Contour levels [-].
    value : str
        Probability column of ``by_model``: ``p_spacefaring`` or ``feasible_probability``.
    title : str
        Figure title (above the panels); default none.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    key, first, values = _first_choice(by_model)
    cells = table[[_MASS, _PRESSURE]].drop_duplicates()
    lv = sorted(float(v) for v in levels)
    styles = [("--", "-", ":")[k % 3] for k in range(len(lv))]
    colours = ["k" if v > 0.7 else "w" for v in lv]
    k = len(values)
    top = 0.75 if title else 0.4  # [inch]: the title above the panels' own
    fig = Figure(figsize=(4.2 * k + 1.2, 4.2 + top))
    margins(fig, left=1.0, right=0.3, bottom=0.6, top=top, wspace=0.08)
    axes = np.atleast_1d(fig.subplots(1, k, sharey=True))
    mesh = None
    for ax, (code, val) in zip(axes, zip(values["model_code"], values["model_value"],
                                         strict=True), strict=True):
        sub = first[first["model_code"] == code][[_MASS, _PRESSURE, value]]
        m, p, z = to_grid(cells.merge(sub, how="left", on=[_MASS, _PRESSURE]), value)
        mlog, plog = log_spaced(m), log_spaced(p)
        mesh = ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), z, cmap="viridis",
                             vmin=0, vmax=1, shading="flat")
        if m.size > 1 and p.size > 1 and np.isfinite(z).any():
            cs = ax.contour(m, p, np.ma.masked_invalid(z), levels=lv, colors=colours,
                            linewidths=1.6, linestyles=styles)
            ax.clabel(cs, fmt=lambda v: f"{v:g}", fontsize="small")
        grid_axes_labels(ax, mlog, plog)
        if ax is not axes[0]:
            ax.set_ylabel("")
        ax.set_title(f"{key} = {val}")
    names = {"p_spacefaring": "P(spacefaring)", "feasible_probability": "P(feasible vehicle)"}
    fig.colorbar(mesh, ax=list(axes), label=f"{names.get(value, value.replace('_', ' '))} [-]")
    if title:
        fig.suptitle(title)
    return fig


def plot_median_map(
    table: pd.DataFrame, value: str, *, label: str, log_colour: bool = True, title: str = ""
) -> Figure:
    """Map of a per-cell median (over feasible samples), e.g. launch mass or engine count.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table`.
    value : str
        Column, e.g. ``median_launch_mass_t`` or ``median_engines``.
    label : str
        Colour-bar label with unit, e.g. "median launch mass [t]".
    log_colour : bool
        Logarithmic colour scale.
    title : str
        Figure title.

    Returns
    -------
    matplotlib.figure.Figure
        Cells with no feasible sample are left blank (grey).
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure

    m, p, z = to_grid(table, value)
    mlog, plog = log_spaced(m), log_spaced(p)
    fig = Figure(figsize=(7.5, 5))
    margins(fig, left=0.8, right=0.3, bottom=0.6, top=0.4)  # the colour bar takes its share
    ax = fig.subplots()
    ax.set_facecolor("0.85")
    finite = z[np.isfinite(z) & (z > 0)]
    norm = LogNorm(finite.min(), finite.max()) if log_colour and finite.size else None
    mesh = ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), np.ma.masked_invalid(z),
                         cmap="magma", norm=norm, shading="flat")
    fig.colorbar(mesh, ax=ax, label=label)
    grid_axes_labels(ax, mlog, plog)
    ax.set_title(title or f"{label} (feasible samples; grey: none feasible)")
    return fig


def plot_median_map_by_model(table: pd.DataFrame, by_model: pd.DataFrame, value: str, *,
                             label: str) -> Figure:
    """A per-cell median among the feasible samples of each value of the first uncertain model
    choice: one panel per value, as :func:`plot_median_map` with one logarithmic colour scale
    shared by the panels.

    Parameters
    ----------
    table : pandas.DataFrame
        From :func:`map_table` (its cells: ``planet_mass`` [Earth masses] and
        ``surface_pressure`` [bar]).
    by_model : pandas.DataFrame
        From :func:`map_by_model` (``choice``, ``model_code``, ``model_value``, the cell and
        ``value``); a cell with no feasible sample of a value is left blank (grey).
    value : str
        Column, e.g. ``median_launch_mass_t``.
    label : str
        Colour-bar label with unit, e.g. "median launch mass [t]".

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.colors import LogNorm
    from matplotlib.figure import Figure
    key, first, values = _first_choice(by_model)
    cells = table[[_MASS, _PRESSURE]].drop_duplicates()
    z_all = first[value].to_numpy(dtype=float)
    finite = z_all[np.isfinite(z_all) & (z_all > 0)]
    norm = LogNorm(finite.min(), finite.max()) if finite.size else None
    k = len(values)
    fig = Figure(figsize=(4.2 * k + 1.2, 4.6))
    margins(fig, left=1.0, right=0.3, bottom=0.6, top=0.4, wspace=0.08)
    axes = np.atleast_1d(fig.subplots(1, k, sharey=True))
    mesh = None
    for ax, (code, val) in zip(axes, zip(values["model_code"], values["model_value"],
                                         strict=True), strict=True):
        sub = first[first["model_code"] == code][[_MASS, _PRESSURE, value]]
        m, p, z = to_grid(cells.merge(sub, how="left", on=[_MASS, _PRESSURE]), value)
        mlog, plog = log_spaced(m), log_spaced(p)
        ax.set_facecolor("0.85")
        mesh = ax.pcolormesh(cell_edges(m, mlog), cell_edges(p, plog), np.ma.masked_invalid(z),
                             cmap="magma", norm=norm, shading="flat")
        grid_axes_labels(ax, mlog, plog)
        if ax is not axes[0]:
            ax.set_ylabel("")
        ax.set_title(f"{key} = {val}")
    fig.colorbar(mesh, ax=list(axes), label=label)
    return fig


# --------------------------------------------------------------------------------------------
# The transition from the samples' crossing masses (no grid)

TRANSITION_CURVES = 5
"""Pressures of the map drawn in the transition figure (spread evenly over the map's)."""


def transition_curves(state: dict[str, Any], pressures, *, conf_level: float = 0.95,
                      n_masses: int = 241, iid: bool = True) -> pd.DataFrame | None:
    """P(spacefaring) against planet mass at some of the map's pressures, from each sample's
    floor and ceiling: P(M, p) = P(floor <= M < ceiling(p)), with pointwise intervals.

    The transition of the flagship map (from 6 to 13 Earth masses) spans a few cells of its grid;
    the crossing masses resolve it at any mass without one.

    Parameters
    ----------
    state : dict
        A merged crossing state (:class:`sfuq.analyses.boundaries.CrossingFold`) that kept the
        values (a run of at most :data:`sfuq.analyses.common.EXACT_LIMIT` samples).
    pressures : array_like
        The map's pressures [bar] (the groups of the state).
    conf_level : float
        Coverage of the pointwise intervals.
    n_masses : int
        Planet masses of each curve, evenly spaced over the transition: from the 0.5% quantile
        of the ceilings of the drawn pressures to their 99.5% quantile, widened by 5% [Earth
        masses].
    iid : bool
        Whether the samples are independent draws (else a single QMC replicate's Wilson
        interval is an approximation, as in the map's cells).

    Returns
    -------
    pandas.DataFrame or None
        ``surface_pressure`` [bar], ``planet_mass`` [Earth masses], ``probability``, ``low``
        and ``high`` [-] (:func:`sfuq.stats.intervals.probability_interval` of the pooled count,
        or of the replicates' when the run has independent replicates); None when the state
        kept no values or every ceiling is censored.
    """
    if state is None or "values" not in state:
        return None
    c, f, g = state["values"]
    pressures = np.asarray(pressures, dtype=float)
    rep = state.get("replicate")
    pick = np.unique(np.round(np.linspace(0, pressures.size - 1,
                                          min(TRANSITION_CURVES, pressures.size))).astype(int))
    fin = np.isfinite(c) & np.isin(g, pick)
    if not fin.any():
        return None
    lo, hi = np.quantile(c[fin], [0.005, 0.995])
    pad = 0.05 * max(hi - lo, 1e-3 * max(abs(hi), 1.0))
    masses = np.linspace(max(lo - pad, 0.0), hi + pad, n_masses)
    return _curves_at(c, f, g, rep, pressures, pick, masses, conf_level, iid)


CROSSING_CODES = "crossings.model."
"""Prefix of the reduction keys holding each kept crossing's model code (per code column)."""


def transition_by_model(state: dict[str, Any] | None, pressures, info: dict[str, Any], *,
                        conf_level: float = 0.95, n_masses: int = 241, iid: bool = True
                        ) -> pd.DataFrame | None:
    """:func:`transition_curves` of the samples of each value of each uncertain model choice,
    on the pooled curves' masses (so that the curves can be set side by side), one block per
    (choice, value) with ``choice``, ``model_code`` and ``model_value`` first.

    Parameters
    ----------
    state : dict
        A merged crossing state that kept the values and their codes (``model``: column ->
        codes, :meth:`Map.merge`).
    pressures : array_like
        The map's pressures [bar].
    info : dict
        The run's record (its ``model``).

    Returns
    -------
    pandas.DataFrame or None
        None without an uncertain choice, kept codes or a pooled transition.
    """
    pooled = transition_curves(state, pressures, conf_level=conf_level, n_masses=n_masses,
                               iid=iid)
    codes = (state or {}).get("model") or {}
    if pooled is None or not codes:
        return None
    c, f, g = state["values"]
    rep = state.get("replicate")
    masses = np.unique(pooled["planet_mass"].to_numpy(dtype=float))
    pressures = np.asarray(pressures, dtype=float)
    pick = [int(np.flatnonzero(pressures == p)[0])
            for p in dict.fromkeys(pooled["surface_pressure"])]
    out = []
    for key, col, choices in _model_columns(info):
        if col not in codes:
            continue
        for code, value in enumerate(choices):
            keep = codes[col] == code
            if not keep.any():
                continue
            t = _curves_at(c[keep], None if f is None else f[keep], g[keep],
                           None if rep is None else rep[keep], pressures, pick, masses,
                           conf_level, iid, with_n=True)
            out.append(with_choice(t, key, code, value))
    return pd.concat(out, ignore_index=True) if out else None


def _curves_at(c, f, g, rep, pressures, pick, masses, conf_level: float, iid: bool, *,
               with_n: bool = False) -> pd.DataFrame:
    """P(floor <= M < ceiling) of the samples ``c`` (ceilings), ``f`` (floors, None: zero) and
    ``g`` (pressure groups) [Earth masses] at the pressures ``pick`` (indices into
    ``pressures`` [bar]) and the planet masses ``masses`` [Earth masses], the rule of
    :func:`transition_curves`.

    With replicates ``rep`` (None: one) and at least two of them at a pressure, the interval of
    the replicates' counts, else of the pooled count (:func:`probability_interval`). With
    ``with_n``, a column ``n`` (the samples at the pressure) and no rows for a pressure without
    samples; without it such a pressure gives rows of NaN. The frame's ``attrs["method"]`` holds
    the interval's method (of the last row).
    """
    rows, method = [], None
    for j in pick:
        at = g == j
        cj, fj = c[at], (np.zeros(at.sum()) if f is None else f[at])
        if with_n and cj.size == 0:
            continue
        rj = None if rep is None else rep[at]
        inside = (fj[None, :] <= masses[:, None]) & (masses[:, None] < cj[None, :])
        r = None if rj is None else np.unique(rj)
        if r is None or r.size < 2:
            hits_at, n_at = inside.sum(axis=1), int(cj.size)
        else:  # per replicate: its hits at every mass, its samples
            members = [rj == x for x in r]
            hits_at = np.stack([inside[:, mk].sum(axis=1) for mk in members], axis=1)
            n_at = np.array([mk.sum() for mk in members])
        for i, m in enumerate(masses):
            hits = int(hits_at[i]) if np.ndim(n_at) == 0 else hits_at[i]
            pi = probability_interval(hits, n_at, conf_level, iid=iid)
            row = {"surface_pressure": float(pressures[j]), "planet_mass": float(m)}
            if with_n:
                row["n"] = int(np.sum(n_at))
            rows.append({**row, "probability": pi["p"], "low": pi["low"], "high": pi["high"]})
            method = pi["method"]
    out = pd.DataFrame(rows)
    out.attrs["method"] = method
    return out


def plot_transition_by_model(curves: pd.DataFrame, *, levels=DEFAULT_LEVELS,
                             conf_level: float = 0.95) -> Figure:
    """The transition per value of the first uncertain choice of ``curves``
    (:func:`transition_by_model`), a panel each with a line and band per pressure, the same
    axes throughout.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    key = curves["choice"].iloc[0]
    first = curves[curves["choice"] == key]
    values = list(dict.fromkeys(first["model_value"]))
    fig = Figure(figsize=(5.0 * len(values) + 0.5, 4.5))
    margins(fig, left=0.8, right=0.25, bottom=0.6, top=0.75, wspace=0.25)
    axes = np.atleast_1d(fig.subplots(1, len(values), squeeze=False, sharey=True)[0])
    ps = sorted(first["surface_pressure"].unique())
    cmap = colormaps["viridis"]
    for ax, value in zip(axes, values, strict=True):
        part = first[first["model_value"] == value]
        for k, p in enumerate(ps):
            d = part[part["surface_pressure"] == p]
            col = cmap(0.9 * k / max(len(ps) - 1, 1))
            ax.fill_between(d["planet_mass"], d["low"], d["high"], color=col, alpha=0.3, lw=0)
            ax.plot(d["planet_mass"], d["probability"], color=col, lw=1.0,
                    label=f"{fmt(p)} bar")
        for v in levels:
            ax.axhline(v, color="0.5", lw=0.8, ls=":")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlim(first["planet_mass"].min(), first["planet_mass"].max())
        ax.set_xlabel("planet mass [Earth masses]")
        ax.set_title(f"{key} = {value}", fontsize="medium")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("P(spacefaring) [-]")
    axes[0].legend(fontsize="small", loc="lower left", title="surface pressure",
                   title_fontsize="small")
    fig.suptitle(f"The transition per {key} choice ({100 * conf_level:g}% bands)")
    return fig


def plot_transition(curves: pd.DataFrame, *, levels=DEFAULT_LEVELS,
                    conf_level: float = 0.95) -> Figure:
    """P(spacefaring) against planet mass at each pressure of ``curves``
    (:func:`transition_curves`), each with its pointwise interval band, and the levels of the
    map's boundaries as dotted lines.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7.5, 4.2))
    margins(fig, left=0.8, right=0.25, bottom=0.6, top=0.4)
    ax = fig.subplots()
    ps = sorted(curves["surface_pressure"].unique())
    cmap = colormaps["viridis"]
    for k, p in enumerate(ps):
        d = curves[curves["surface_pressure"] == p]
        col = cmap(0.9 * k / max(len(ps) - 1, 1))
        ax.fill_between(d["planet_mass"], d["low"], d["high"], color=col, alpha=0.3, lw=0)
        ax.plot(d["planet_mass"], d["probability"], color=col, lw=1.0, label=f"{fmt(p)} bar")
    for v in levels:
        ax.axhline(v, color="0.5", lw=0.8, ls=":")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlim(curves["planet_mass"].min(), curves["planet_mass"].max())
    ax.set_xlabel("planet mass [Earth masses]")
    ax.set_ylabel("P(spacefaring) [-]")
    ax.set_title(f"The transition, from the samples' ceilings ({100 * conf_level:g}% bands)")
    ax.legend(fontsize="small", loc="lower left", title="surface pressure",
              title_fontsize="small")
    ax.grid(alpha=0.3)
    return fig


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _boundary_rows(bounds, usable, pressures) -> pd.DataFrame:
    base = usable[0].label
    rows = []
    for p in pressures:
        for col in bounds[base].columns:
            level = float(col.rsplit("_", 1)[1])
            row = {"surface_pressure": p, "level": level}
            for s in usable:
                row[s.label] = float(bounds[s.label].loc[p, col])
            for s in usable[1:]:
                with np.errstate(invalid="ignore"):
                    row[f"{s.label} - {base}"] = row[s.label] - row[base]
            rows.append(row)
    return pd.DataFrame(rows)


def compare_map(ctx) -> bool:
    """The comparison of the maps (:meth:`Map.compare`): the envelope boundaries at every
    shared pressure, with the differences to the baseline. Maps that found their samples'
    crossing masses (``crossings = true``) are compared on the exact boundaries with their
    limits, the table ``map_boundaries`` of each study's report
    (:func:`sfuq.analyses.boundaries.write_boundary_comparison`); otherwise on the boundaries
    interpolated between grid masses."""
    rep = ctx.rep
    rep.heading("Envelope boundaries (run `map`)")
    have = ctx.comparable("map", "map", "the envelope boundaries", "envelopes")
    if have is None:
        return False
    if all(s.states["map"].get("crossings") is not None for s in have):
        cl = float(ctx.opts["conf_level"])
        exact = {s.label: crossing_table(s.states["map"]["crossings"],
                                         s.states["map"]["surface_pressure"], conf_level=cl)
                 for s in have}
        done = write_boundary_comparison(ctx, have, exact, name="map_boundaries",
                                         source="the map runs' crossing masses")
    else:
        done = _compare_grid_boundaries(ctx, have)
    return _compare_cells(ctx, have) or done


def _compare_cells(ctx, have) -> bool:
    """The cells of the maps (part of :func:`compare_map`): P(spacefaring) of every cell the
    maps share, with its limits, as in each study's own report (table ``map_cells``), and the
    difference to the baseline with the MOVER interval built from the two studies' limits."""
    rep = ctx.rep
    rep.heading("Cells of the map", 3)
    cl = float(ctx.opts["conf_level"])
    tables = {s.label: Map().map_table(s.states["map"], cl, s.info("map").get("iid", True))
              for s in have}
    cols = ["probability", "probability_low", "probability_high"]
    t = side_by_side(ctx, tables, [_MASS, _PRESSURE], ["n", *cols], ["probability"],
                     "map cell(s)")
    if t.empty:
        rep.para("The maps share no cell (planet mass and surface pressure).")
        return False
    base = have[0].label
    order = None
    for s in have[1:]:
        d = f"{s.label} - {base}"
        mv = [mover_difference(*r) for r in zip(*(t[f"{base} {c}"] for c in cols),
                                                 *(t[f"{s.label} {c}"] for c in cols),
                                                 strict=True)]
        t[f"{d} probability_low"] = [v[1] for v in mv]
        t[f"{d} probability_high"] = [v[2] for v in mv]
        if order is None:
            order = t[f"{d} probability"].abs().to_numpy(dtype=float)
    top = t.iloc[np.argsort(-np.nan_to_num(order, nan=-1.0), kind="stable")[:10]]
    shown = pd.DataFrame({"planet mass [M_E]": top[_MASS], "pressure [bar]": top[_PRESSURE]})
    for s in have:
        shown[s.label] = [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]"
                          for v, a, b in zip(*(top[f"{s.label} {c}"] for c in cols),
                                             strict=True)]
    for s in have[1:]:
        d = f"{s.label} - {base}"
        shown[d] = [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]" for v, a, b in zip(
            top[f"{d} probability"], top[f"{d} probability_low"], top[f"{d} probability_high"],
            strict=True)]
    rep.para(
        f"P(spacefaring) [-] of every cell the maps share (planet mass [Earth masses], surface "
        f"pressure [bar]) with its {100 * cl:g}% limits, as in each study's own report (table "
        f"`map_cells`), and the difference to {base} with the MOVER interval built from the "
        f"two studies' limits. Shown: the {len(top)} cells where it changes most (against "
        f"{have[1].label}); the CSV has all {len(t)}.")
    rep.table("map_cells_comparison", t, "P(spacefaring) per map cell side by side.",
              shown=shown)
    for s in have[1:]:
        d = t[f"{s.label} - {base} probability"].abs()
        if d.notna().any():
            i = int(np.nanargmax(d.to_numpy(dtype=float)))
            r = t.iloc[i]
            ctx.summary.append(
                f"On the map, P(spacefaring) changes most at {fmt(r[_MASS])} Earth masses and "
                f"{fmt(r[_PRESSURE])} bar: {fmt(r[f'{base} probability'])} in {base}, "
                f"{fmt(r[f'{s.label} probability'])} in {s.label} (difference "
                f"{fmt(r[f'{s.label} - {base} probability'])}, {100 * cl:g}% interval "
                f"{fmt(r[f'{s.label} - {base} probability_low'])} to "
                f"{fmt(r[f'{s.label} - {base} probability_high'])}).")
    split = {s.label: map_by_model(s.states["map"], s.info("map"), cl) for s in have}
    ests = [c for c in ("p_spacefaring", "feasible_probability")
            if all(v is None or c in v for v in split.values())]
    compare_by_model(
        ctx, split,
        name="map_cells_by_model_comparison", what="the map cells",
        keys=[_MASS, _PRESSURE],
        values=["n", *(f"{c}{x}" for c in ests for x in ("", "_low", "_high"))],
        differences=list(ests), movers=tuple((c, f"{c}_low", f"{c}_high") for c in ests),
        intro="Per cell (planet mass [Earth masses], surface pressure [bar]): P(spacefaring) "
              "and P(feasible) [-] among the choice's samples (`n` of them) with their Wilson "
              "limits.", max_shown=10)
    return True


def _compare_grid_boundaries(ctx, have) -> bool:
    """:func:`compare_map` of maps some of which store no crossing masses: the boundaries
    interpolated on each map's grid."""
    rep = ctx.rep
    tables = {s.label: Map().map_table(s.states["map"]) for s in have}
    usable = [s for s in have if tables[s.label]["planet_mass"].nunique() >= 2]
    for s in have:
        if s not in usable:
            ctx.left_out.append(f"{s.label}: the map has one planet mass (no boundary in mass)")
    if len(usable) < 2:
        rep.para("Fewer than two maps span more than one planet mass.")
        return False
    bounds = {s.label: envelope_boundaries(tables[s.label]).set_index("surface_pressure")
              for s in usable}
    pressures = shared_values([np.asarray(b.index) for b in bounds.values()])
    for s in usable:
        extra = sorted(set(map(float, bounds[s.label].index)) - set(pressures))
        if extra:
            ctx.left_out.append(f"{s.label}: map pressures {', '.join(fmt(p) for p in extra)} "
                                "bar (not in every study)")
    if not pressures:
        rep.para("The maps share no surface pressure.")
        return False
    t = _boundary_rows(bounds, usable, pressures)
    grids = {s.label: tuple(np.unique(tables[s.label]["planet_mass"])) for s in usable}
    same = len(set(grids.values())) == 1
    without = [s.label for s in have if s.states["map"].get("crossings") is None]
    rep.para(
        "Planet mass [Earth masses] where the probability of being spacefaring first falls "
        "through each level going up in mass, per shared pressure [bar], interpolated in log "
        "mass between grid masses (inf = above the grid, '-' = never reached), with the "
        "difference to the baseline: the map run of " + ", ".join(without) + " stores no "
        "crossing masses (`crossings = false`), so the exact boundaries with limits cannot be "
        "set beside each other."
        + ("" if same else " The maps' mass grids differ, so part of a difference can come "
           "from the interpolation."))
    rep.table("envelope_boundaries_grid", t, "Envelope boundaries interpolated on the map "
              "grids side by side [Earth masses].")
    p = t["surface_pressure"].to_numpy(dtype=float)
    p0 = p[nearest_1_bar(p)]
    row = t[(t["surface_pressure"] == p0) & (t["level"] == 0.5)]
    if len(row):
        r = row.iloc[0]
        ctx.summary.append(
            f"On the maps at {fmt(p0)} bar (grid interpolation), the probability of being "
            "spacefaring falls below 0.5 at "
            + ", ".join(f"{fmt(r[s.label])} Earth masses in {s.label}"
                        for s in ctx.studies if s.label in r) + ".")
    return True


register(Map())


def _model_columns(info: dict[str, Any]) -> list[tuple[str, str, list]]:
    """(key, column, choices) of a run's uncertain model choices (its record's ``model``)."""
    rec = (info or {}).get("model") or {}
    return [(k, c["column"], list(c["choices"])) for k, c in rec.items()
            if isinstance(c, dict) and "column" in c]


SPLIT_COLUMNS = ("feasible_probability", "feasible_probability_se", "feasible_probability_low",
                 "feasible_probability_high", "n_feasible", "median_launch_mass_t",
                 "median_engines")
"""The columns of :meth:`Map.map_table` that :func:`map_by_model` adds per choice."""

BY_MODEL = "by_model."
"""Prefix of the per-choice launch-mass histograms and engine pairs of the reduction."""


def _model_counts(columns, info, cells_of, sf, n_cells: int, feas) -> dict[str, np.ndarray]:
    """Per uncertain model choice, the samples, the spacefaring ones and the feasible ones of
    each (code, cell), shape (codes * cells,): ``model.<column>.n``,
    ``model.<column>.spacefaring`` and ``model.<column>.feasible``; and the pieces of the
    pooled medians with the groups code * cells + cell: the feasible launch masses' histogram
    (``by_model.<column>.launch_mass.*``, accuracy :data:`ALPHA`) and the engine pairs
    (``by_model.<column>.engines.*``)."""
    out = {}
    for _, col, choices in _model_columns(info):
        if col not in columns:
            continue
        k = len(choices)
        g = np.asarray(columns[col], dtype=np.int64) * n_cells + cells_of
        out[f"model.{col}.n"] = np.bincount(g, minlength=k * n_cells).astype(np.int64)
        out[f"model.{col}.spacefaring"] = np.bincount(g[sf], minlength=k * n_cells
                                                      ).astype(np.int64)
        out[f"model.{col}.feasible"] = np.bincount(g[feas], minlength=k * n_cells
                                                   ).astype(np.int64)
        out.update(LogHistogram.from_values(
            np.asarray(columns["launch_mass"], dtype=float)[feas], g[feas], k * n_cells, ALPHA,
            what="feasible launch mass").to_arrays(f"{BY_MODEL}{col}.launch_mass"))
        eng = np.asarray(columns["engines"][feas], dtype=np.int64)
        for f, x in zip(("group", "value", "count"),
                        unique_pairs(g[feas], eng, np.ones(eng.size, dtype=np.int64)),
                        strict=True):
            out[f"{BY_MODEL}{col}.engines.{f}"] = x
    return out


def _code_state(state, col: str, code: int, n_cells: int) -> dict[str, Any] | None:
    """The merged state of the samples of one code of choice ``col``, in the form
    :meth:`Map.map_table` reads (pooled counts, launch-mass histogram and engine pairs of its
    cells); None when the reductions hold no per-choice pieces."""
    if f"model.{col}.feasible" not in state or col not in state.get("model_pieces", {}):
        return None
    lo, hi = code * n_cells, (code + 1) * n_cells
    hist, (g, v, k) = state["model_pieces"][col]
    sel = (hist.group >= lo) & (hist.group < hi)
    sub = LogHistogram(hist.alpha, n_cells, hist.group[sel] - lo, hist.bucket[sel],
                       hist.count[sel], hist.n_inf[lo:hi])
    at = (g >= lo) & (g < hi)
    return {"planet_mass": state["planet_mass"], "surface_pressure": state["surface_pressure"],
            **{f: np.asarray(state[f"model.{col}.{f}"])[lo:hi]
               for f in ("n", "spacefaring", "feasible")},
            "hist": sub, "engines": (g[at] - lo, v[at], k[at])}


def map_by_model(state, info, conf_level: float = 0.95) -> pd.DataFrame | None:
    """P(spacefaring) per cell and model choice: one row per (choice, value, cell), with the
    standard error and limits of :func:`sfuq.stats.intervals.probability_interval` on the
    pooled count [-] (binomial, Wilson); then the columns ``feasible_probability`` (with
    ``_se``, ``_low``, ``_high`` [-]), ``n_feasible``, ``median_launch_mass_t`` [t] and
    ``median_engines`` [-] of :meth:`Map.map_table` on the state of that choice's samples
    (pooled counts: binomial, Wilson; the launch-mass median within :data:`ALPHA`, the engine
    median exact). None when the run has no uncertain choice (or kept no codes)."""
    masses, pressures = np.asarray(state["planet_mass"]), np.asarray(state["surface_pressure"])
    n_cells = masses.size * pressures.size
    mm, pp = np.meshgrid(masses, pressures, indexing="ij")
    rows = []
    for key, col, choices in _model_columns(info):
        if f"model.{col}.n" not in state:
            continue
        n = np.asarray(state[f"model.{col}.n"]).reshape(len(choices), n_cells)
        hits = np.asarray(state[f"model.{col}.spacefaring"]).reshape(len(choices), n_cells)
        for code, value in enumerate(choices):
            ok = n[code] > 0
            iv = probability_interval(hits[code][ok][None, :], n[code][ok][None, :], conf_level)
            rows.append(pd.DataFrame({
                "choice": key, "model_code": code, "model_value": value,
                "planet_mass": mm.ravel()[ok], "surface_pressure": pp.ravel()[ok],
                "n": n[code][ok], "p_spacefaring": iv["p"], "p_spacefaring_se": iv["se"],
                "p_spacefaring_low": iv["low"], "p_spacefaring_high": iv["high"]}))
            sub = _code_state(state, col, code, n_cells)
            if sub is not None:
                t = Map.map_table(sub, conf_level)
                keep = [_MASS, _PRESSURE, *SPLIT_COLUMNS]
                rows[-1] = rows[-1].merge(t[keep], how="left", on=[_MASS, _PRESSURE])
    return pd.concat(rows, ignore_index=True) if rows else None


def envelope_boundaries_by_model(by_model: pd.DataFrame | None, levels=DEFAULT_LEVELS
                                 ) -> pd.DataFrame | None:
    """The grid-interpolated envelope boundaries (:func:`envelope_boundaries`) of each value of
    each uncertain model choice, from its cells' P(spacefaring) (``p_spacefaring`` of
    :func:`map_by_model`): one row per (choice, value, pressure) with ``choice``,
    ``model_code`` and ``model_value`` first, then ``surface_pressure`` [bar], ``n_min`` (the
    fewest samples [-] of that value in a cell of the grid at that pressure: 0 where no sample
    of the value reached a cell, which :func:`map_by_model` leaves out) and
    ``mass_at_<level>`` [Earth masses] as in ``envelope_boundaries_grid``. The grid: the
    planet masses [Earth masses] of every cell of ``by_model``. None without a per-choice
    table, or when no value has two planet masses at a pressure."""
    if by_model is None or not len(by_model):
        return None
    masses = np.unique(by_model[_MASS].to_numpy())
    out = []
    for (key, code, value), g in by_model.groupby(["choice", "model_code", "model_value"],
                                                  sort=False):
        if g.groupby(_PRESSURE)[_MASS].nunique().max() < 2:
            continue
        b = envelope_boundaries(g[[_MASS, _PRESSURE, "p_spacefaring"]], levels,
                                value="p_spacefaring")
        grid = pd.MultiIndex.from_product([masses, np.unique(g[_PRESSURE].to_numpy())],
                                          names=[_MASS, _PRESSURE])
        n = g.set_index([_MASS, _PRESSURE])["n"].reindex(grid, fill_value=0)
        fewest = n.groupby(level=_PRESSURE).min()
        b.insert(b.columns.get_loc(_PRESSURE) + 1, "n_min",
                 fewest.reindex(b[_PRESSURE]).to_numpy(dtype=np.int64))
        out.append(with_choice(b, key, code, value))
    return pd.concat(out, ignore_index=True) if out else None
