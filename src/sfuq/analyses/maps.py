"""Probability-of-spacefaring maps (run ``map``, table ``points``): reduction, merge, section.

Per chunk and grid cell the reduction keeps exact counts (samples, spacefaring samples, feasible
samples), the exact count of each engine number among the feasible samples, and a log-bucket
histogram of the feasible launch masses of relative accuracy :data:`ALPHA`
(:class:`sfuq.sketch.LogHistogram`). The merged map table is that of
:func:`sfuq.maps.map_table` on the stored points: probabilities and engine medians exact, the
median launch mass within a relative :data:`ALPHA` of the exact median. Its memory is set by the
grid and the spread of launch masses in a cell, not by the number of samples.

When the run also found every sample's ceiling and floor at each map pressure (its ``ceilings``
table, see :class:`sfuq.runs.map.MapRun` ``crossings``), the reduction keeps their summaries
per pressure (:func:`sfuq.analyses.boundaries.crossing_reduction`), from which the map's
contours are drawn as exact quantiles, and counts per cell the (sample, cell) pairs whose stored
``spacefaring`` flag disagrees with floor <= M < ceiling, by kind
(:func:`sfuq.analyses.boundaries.consistency_reduction`). The section fails (the report exits
non-zero) when a disagreement has no explanation.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..sketch import HistogramSum, LogHistogram, PairSum, _unique_pairs, int_histogram_quantile
from .base import Analysis, ReportContext, grid_index
from .common import nearest_1_bar

ALPHA = 5.0e-3
"""Relative accuracy of the per-cell median launch mass (0.5%)."""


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


class Map(Analysis):
    """Per-cell probabilities and medians of the map run."""

    name = "map"
    run = "map"
    tables = ("points", "ceilings")
    version = 2
    columns = {"points": ("sample", "planet_mass", "surface_pressure", "spacefaring", "feasible",
                          "launch_mass", "engines"),
               "ceilings": ("sample", "surface_pressure", "ceiling", "floor")}

    def reduce(self, columns, info):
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
        g, v, k = _unique_pairs(c[feas], eng, np.ones(eng.size, dtype=np.int64))
        reps = int(info.get("replicates") or 1)
        extra = {}
        if reps > 1:  # independent replicates: their spread gives the error bars
            from .spread import replicate_of

            rc = replicate_of(columns["sample"], info) * n_cells + c
            extra = {"rep.n": np.bincount(rc, minlength=reps * n_cells).astype(np.int64),
                     "rep.spacefaring": np.bincount(rc[sf], minlength=reps * n_cells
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
        if ceilings is not None and "floor" in ceilings:
            from .boundaries import consistency_reduction, crossing_reduction, replicates_of
            from .common import exact_run

            j = grid_index(ceilings["surface_pressure"], pressures,
                           "ceilings table surface_pressure")
            cei = np.asarray(ceilings["ceiling"], dtype=float)
            rep, n_rep = replicates_of(ceilings, info)
            out.update(crossing_reduction(cei, ceilings["floor"], j, pressures.size,
                                          exact_run(info, cei.size // max(pressures.size, 1)),
                                          prefix="crossings.", replicate=rep,
                                          n_replicates=n_rep))
            out.update(consistency_reduction(columns, ceilings, masses, pressures,
                                             _tol(info), c))
        return out

    def merge(self, parts, info):
        from .boundaries import EXAMPLE_FIELDS, CrossingFold

        state: dict[str, Any] | None = None
        crossings = CrossingFold("crossings.")
        counts, examples, checked = None, {f: [] for f in EXAMPLE_FIELDS}, []
        for p in parts:
            checked.append("consistency.counts" in p)
            if checked[-1]:
                crossings.add(p)
                c = np.asarray(p["consistency.counts"], dtype=np.int64)
                counts = c if counts is None else counts + c
                for f in EXAMPLE_FIELDS:
                    examples[f].append(np.asarray(p[f"consistency.example_{f}"]))
            hist = LogHistogram.from_arrays(p, "launch_mass")
            eng = (p["engines.group"], p["engines.value"], p["engines.count"])
            if state is None:
                state = {k: np.asarray(p[k]) for k in ("planet_mass", "surface_pressure", "n",
                                                       "spacefaring", "feasible")}
                state["hist"], state["engines"] = HistogramSum(), PairSum()
                state["hist"].add(hist)
                state["engines"].add(*eng)
                for k in ("rep.n", "rep.spacefaring"):
                    if k in p:
                        state[k] = np.asarray(p[k])
                continue
            for k in ("rep.n", "rep.spacefaring"):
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
        if all(checked):  # the check and the contours need every chunk's crossings
            state["consistency"] = counts
            state["examples"] = {f: np.concatenate(v) for f, v in examples.items()}
            state["crossings"] = crossings.state()
        return state

    def map_table(self, state) -> pd.DataFrame:
        """The table of :func:`sfuq.maps.map_table` from the merged state."""
        from ..constants import TONNE

        m, p = state["planet_mass"], state["surface_pressure"]
        n_cells = m.size * p.size
        mi, pj = np.divmod(np.arange(n_cells), p.size)
        n = state["n"]
        with np.errstate(invalid="ignore", divide="ignore"):
            prob = state["spacefaring"] / n
            fprob = state["feasible"] / n
        med_lm = state["hist"].quantile([0.5])[:, 0] / TONNE
        g, v, k = state["engines"]
        dense = np.zeros((n_cells, int(v.max()) + 1 if v.size else 1), dtype=np.int64)
        np.add.at(dense, (g, v), k)
        med_eng = int_histogram_quantile(dense, [0.5])[:, 0]
        t = pd.DataFrame({
            "planet_mass": m[mi], "surface_pressure": p[pj], "n": n,
            "probability": prob, "probability_se": np.sqrt(prob * (1.0 - prob) / n),
            "feasible_probability": fprob, "n_feasible": state["feasible"],
            "median_launch_mass_t": med_lm, "median_engines": med_eng,
        })
        if "rep.n" in state:  # randomized QMC: the standard error from the replicates
            r = state["rep.n"].size // n_cells
            rn = state["rep.n"].reshape(r, n_cells)
            with np.errstate(invalid="ignore", divide="ignore"):
                pr = state["rep.spacefaring"].reshape(r, n_cells) / rn
            t["probability_se"] = pr.std(axis=0, ddof=1) / np.sqrt(r)
            t.attrs["se"] = (f"standard deviation of the {r} independent replicates' "
                             f"probabilities / sqrt({r}) (randomized QMC)")
        else:
            t.attrs["se"] = "binomial sqrt(p(1-p)/n)"
        t = t[t["n"] > 0]
        attrs = dict(t.attrs)
        t = t.sort_values(["surface_pressure", "planet_mass"]).reset_index(drop=True)
        t.attrs.update(attrs)
        return t

    def section(self, rep, state, ctx: ReportContext) -> None:
        from .. import maps
        from .boundaries import crossing_table

        rep.heading("Probability-of-spacefaring maps (run `map`)")
        t = self.map_table(state)
        n_masses = t["planet_mass"].nunique()
        # no boundary in mass can be interpolated on one planet mass
        grid_b = maps.envelope_boundaries(t if n_masses >= 2 else t.iloc[:0])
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
            "This map run stores no crossing masses (`crossings = false`, or results written "
            "before they were stored): the contours are interpolated between grid cells.")
        se_txt = t.attrs.get("se", "binomial sqrt(p(1-p)/n)")
        if se_txt.startswith("binomial") and not ctx.info.get("iid", True):
            se_txt += (", an iid formula that only approximates the error of this run's "
                       "QMC sample (one replicate)")
        rep.para(
            "Per grid cell: the share of samples that are spacefaring (feasible vehicle, "
            f"Ra >= 1e6 and Rm >= 50) with its standard error: {se_txt}. "
            f"{contours} Grid-interpolated boundaries (a cross-check): per pressure, the "
            "planet mass where the cell probability first falls through 0.95, 0.5 and 0.05 "
            "going up in mass, linear in probability against log mass (inf = still above the "
            "level at the largest grid mass, '-' = never reached). Medians of launch mass and "
            "engine count are over the feasible samples of each cell only; the engine medians "
            f"are exact, the launch-mass medians within {100 * ALPHA:g}% of the exact median "
            "(a mergeable log-bucket histogram per cell)."
        )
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
        rep.table("map_cells", t, "Per-cell statistics (planet mass [Earth masses], pressure "
                  "[bar], probabilities [-], median launch mass [t], median engines [-]).",
                  shown=None if len(t) <= 60 else False)
        single = len(t) == 1
        if single:
            rep.para("One grid cell: no map is drawn (it would be a single square).")
        else:
            self._figures(rep, t, exact_b)
        if "sensitivity_map" not in ctx.extras.get("runs_present", ()):
            rep.para(
                "Per-cell Sobol' indices of log10 engine demand (`sfuq.maps.sensitivity_map`) "
                "need a Saltelli design evaluated on a grid (a `[sensitivity_map]` run); this "
                "study stores none, so that map is not drawn."
            )
        self._summary(ctx, state, t, grid_b, exact_b, n_masses)
        self._consistency(rep, state, ctx, t)

    def _figures(self, rep, t, exact_b) -> None:
        from .. import maps

        rep.figure("map_probability", maps.plot_probability_map, (t,),
                   "Probability of being spacefaring, with its 0.05, 0.5 and 0.95 "
                   + ("boundaries from the samples' crossing masses." if exact_b is not None
                      else "contours interpolated on the grid."), boundaries=exact_b)
        rep.figure("map_feasible", maps.plot_probability_map, (t,),
                   "Probability that the optimized vehicle satisfies the engine and launch-mass "
                   "limits.", value="feasible_probability",
                   title="Probability that the vehicle is feasible")
        rep.figure("map_launch_mass", maps.plot_median_map, (t, "median_launch_mass_t"),
                   "Median launch mass over the feasible samples of each cell.",
                   label="median launch mass [t]")
        rep.figure("map_engines", maps.plot_median_map, (t, "median_engines"),
                   "Median engine count over the feasible samples of each cell.",
                   label="median first-stage engines [-]")

    def _summary(self, ctx, state, t, grid_b, exact_b, n_masses: int) -> None:
        from ..probability import probability_interval
        from .common import fmt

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
            f"Map: at least {ctx.summary['map']['n_min']} samples per cell; largest binomial "
            f"standard error {fmt(ctx.summary['map']['max_se'])}.")

    def _consistency(self, rep, state, ctx: ReportContext, t: pd.DataFrame) -> None:
        """The check that every solved vehicle is spacefaring exactly for floor <= M < ceiling;
        raises SfuqError (after writing its table) on an unexplained disagreement."""
        from .boundaries import consistency_table
        from .common import fmt

        rep.heading("Consistency of the envelope", 3)
        if "consistency" not in state:
            rep.para("Not checked: this map run stores no ceilings and floors of its samples "
                     "(`crossings = false`, or results written before they were stored).")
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
            "the ceiling's probability density there); rounding at the floor; unexplained (the "
            "report fails)."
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
            ex = state["examples"]
            first = (f"sample {int(ex['sample'][0])} at {fmt(float(ex['mass'][0]))} Earth "
                     f"masses and {fmt(float(ex['pressure'][0]))} bar: floor "
                     f"{fmt(float(ex['floor'][0]))}, ceiling {fmt(float(ex['ceiling'][0]))}, "
                     f"stored spacefaring {bool(ex['spacefaring'][0])}, feasible "
                     f"{bool(ex['feasible'][0])}") if ex["sample"].size else "no example kept"
            raise SfuqError(
                f"map run: {bad} (sample, cell) pair(s) disagree with floor <= M < ceiling in "
                f"no explained way (first: {first}); the envelope boundaries do not describe "
                "this model: see tables/map_consistency.csv")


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
    import math

    from .common import fmt, sig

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
