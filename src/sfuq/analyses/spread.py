"""The spread of the ceiling (run ``ceiling``, table ``ceilings``): reduction, merge, section.

Per chunk and surface pressure the reduction keeps: the number of ceilings, the censored count,
the moments of the uncensored ceilings (count, mean, M2, merged with Chan et al.'s pairwise
update), the count of each binding constraint, and a log-bucket histogram of the ceilings of
relative accuracy :data:`ALPHA` (:class:`sfuq.stats.sketch.LogHistogram`). While the run has at most
:data:`EXACT_LIMIT` samples it also keeps the ceilings themselves, and the report is then exactly
:func:`sfuq.spread.ceiling_spread` of the stored table (percentile bootstrap up to
:data:`sfuq.spread.BOOTSTRAP_LIMIT` samples per pressure, order-statistic intervals above).
Above :data:`EXACT_LIMIT` the quantiles come from the histogram (within a relative
:data:`ALPHA`) with order-statistic intervals, in bounded memory whatever the number of samples.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..stats.sketch import HistogramSum, LogHistogram
from .base import Analysis, ReportContext, binding_codes, grid_index
from .common import exact_run, nearest_1_bar, run_pressures

EXACT_LIMIT = 1 << 20
"""Largest number of samples of a ceiling run whose ceilings the reductions keep exactly."""

ALPHA = 1.0e-4
"""Relative accuracy of the sketched ceiling quantiles (0.001 Earth masses at 10 Earth masses,
the width of the ceiling search's final bracket)."""


def chan_merge(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Merge per-group (count, mean, M2) moments (Chan, Golub and LeVeque 1979)."""
    na, nb = a["count"].astype(float), b["count"].astype(float)
    n = na + nb
    with np.errstate(invalid="ignore", divide="ignore"):
        delta = b["mean"] - a["mean"]
        mean = np.where(n > 0, a["mean"] + delta * np.where(n > 0, nb / n, 0.0), 0.0)
        m2 = a["m2"] + b["m2"] + np.where(n > 0, delta**2 * na * nb / n, 0.0)
    return {"count": a["count"] + b["count"], "mean": mean, "m2": m2}


def group_moments(x: np.ndarray, g: np.ndarray, n_groups: int) -> dict[str, np.ndarray]:
    """(count, mean, M2) of ``x`` per group ``g``."""
    count = np.bincount(g, minlength=n_groups).astype(np.int64)
    s = np.bincount(g, weights=x, minlength=n_groups)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, s / np.maximum(count, 1), 0.0)
    m2 = np.bincount(g, weights=(x - mean[g]) ** 2, minlength=n_groups)
    return {"count": count, "mean": mean, "m2": m2}


class Spread(Analysis):
    """Quantiles, moments, exceedance probabilities and binding shares of the ceiling."""

    name = "spread"
    run = "ceiling"
    tables = ("ceilings",)
    version = 1
    columns = {"ceilings": ("sample", "surface_pressure", "ceiling", "ceiling_binding")}

    def reduce(self, columns, info):
        columns = columns["ceilings"]
        from ..model import BINDING_NAMES
        from ..spread import REFERENCE_MASSES, _check_values

        thresholds = np.array(sorted(REFERENCE_MASSES), dtype=float)
        # a ceiling at the lower end of the search: infeasible already there (censored below)
        lower = float(((info.get("ceiling_search") or {}).get("mass_range") or [0.0])[0])
        pressures = run_pressures(columns, info)
        k = pressures.size
        c = _check_values(np.asarray(columns["ceiling"], dtype=float), "ceiling")
        g = grid_index(columns["surface_pressure"], pressures, "ceilings table surface_pressure")
        b = binding_codes(columns["ceiling_binding"]).astype(np.int64)
        nb = len(BINDING_NAMES)
        fin = np.isfinite(c)
        mom = group_moments(c[fin], g[fin], k)
        hist = LogHistogram.from_values(c, g, k, ALPHA, what="ceiling")
        out: dict[str, Any] = {
            "pressures": pressures,
            "n": np.bincount(g, minlength=k).astype(np.int64),
            "binding": np.bincount(g * nb + b, minlength=k * nb).reshape(k, nb).astype(np.int64),
            "moments.count": mom["count"], "moments.mean": mom["mean"], "moments.m2": mom["m2"],
            "thresholds": thresholds,
            "below": np.stack([np.bincount(g[c < t], minlength=k) for t in thresholds],
                              axis=1).astype(np.int64),
            "lower_bound": np.array(lower),
            "censored_below": np.bincount(g[c <= lower], minlength=k).astype(np.int64),
            **hist.to_arrays("hist"),
        }
        reps = int(info.get("replicates") or 1)
        if reps > 1:  # independent replicates: their spread gives the error bars
            rep = replicate_of(columns["sample"], info)
            rg = rep * k + g
            rmom = group_moments(c[fin], rg[fin], reps * k)
            out.update({
                "rep.n": np.bincount(rg, minlength=reps * k).astype(np.int64),
                "rep.below": np.stack([np.bincount(rg[c < t], minlength=reps * k)
                                       for t in thresholds], axis=1).astype(np.int64),
                "rep.moments.count": rmom["count"], "rep.moments.mean": rmom["mean"],
                "rep.moments.m2": rmom["m2"],
                **LogHistogram.from_values(c, rg, reps * k, ALPHA, what="ceiling"
                                           ).to_arrays("rep.hist"),
            })
        if exact_run(info, c.size):
            out["values"] = c
            out["groups"] = g.astype(np.int32)
            out["binding_codes"] = b.astype(np.int8)
            if reps > 1:
                out["replicate"] = rep.astype(np.int32)
        return out

    def merge(self, parts, info):
        state: dict[str, Any] | None = None
        values, groups, codes, replicates = [], [], [], []
        for p in parts:
            hist = LogHistogram.from_arrays(p, "hist")
            mom = {"count": p["moments.count"], "mean": p["moments.mean"],
                   "m2": p["moments.m2"]}
            if "values" in p:
                values.append(p["values"])
                groups.append(p["groups"])
                codes.append(p["binding_codes"])
                if "replicate" in p:
                    replicates.append(p["replicate"])
            rep = None
            if "rep.n" in p:
                rep = {"n": p["rep.n"], "below": p["rep.below"],
                       "moments": {"count": p["rep.moments.count"],
                                   "mean": p["rep.moments.mean"], "m2": p["rep.moments.m2"]},
                       "hist": LogHistogram.from_arrays(p, "rep.hist")}
            if rep is not None:
                rep_hist, rep["hist"] = rep["hist"], None
            if state is None:
                state = {"pressures": np.asarray(p["pressures"], dtype=float), "n": p["n"],
                         "binding": p["binding"], "moments": mom, "hist": HistogramSum(),
                         "thresholds": np.asarray(p["thresholds"]), "below": p["below"],
                         "rep": rep, "lower_bound": float(p["lower_bound"]),
                         "censored_below": p["censored_below"]}
                state["hist"].add(hist)
                if rep is not None:
                    rep["hist"] = HistogramSum()
                    rep["hist"].add(rep_hist)
                continue
            state["below"] = state["below"] + p["below"]
            state["censored_below"] = state["censored_below"] + p["censored_below"]
            if rep is not None:
                r0 = state["rep"]
                r0["hist"].add(rep_hist)
                state["rep"] = {"n": r0["n"] + rep["n"], "below": r0["below"] + rep["below"],
                                "moments": chan_merge(r0["moments"], rep["moments"]),
                                "hist": r0["hist"]}
            if not np.array_equal(state["pressures"], p["pressures"]):
                raise SfuqError("ceiling reductions of different pressure grids cannot merge")
            state["n"] = state["n"] + p["n"]
            state["binding"] = state["binding"] + p["binding"]
            state["moments"] = chan_merge(state["moments"], mom)
            state["hist"].add(hist)
        if state is None:
            raise SfuqError("ceiling run: no chunk to merge")
        state["hist"] = state["hist"].result()
        if state["rep"] is not None:
            state["rep"]["hist"] = state["rep"]["hist"].result()
        if values and sum(v.size for v in values) == int(state["n"].sum()):
            state["values"] = np.concatenate(values)
            state["groups"] = np.concatenate(groups)
            state["binding_codes"] = np.concatenate(codes)
            if replicates:
                state["replicate"] = np.concatenate(replicates)
        return state

    # ------------------------------------------------------------------------------------

    def table_of(self, state) -> pd.DataFrame | None:
        """The ceilings table (surface_pressure, ceiling, ceiling_binding) when kept exactly."""
        from ..model import BINDING_NAMES

        if "values" not in state:
            return None
        t = pd.DataFrame({
            "surface_pressure": state["pressures"][state["groups"]],
            "ceiling": state["values"],
            "ceiling_binding": pd.Categorical.from_codes(state["binding_codes"],
                                                         categories=list(BINDING_NAMES)),
        })
        if "replicate" in state:
            t["replicate"] = state["replicate"]
        return t

    def spread_table(self, state, opts, rng, parallel=None) -> pd.DataFrame:
        from .. import spread

        t = self.table_of(state)
        if t is not None:
            return spread.ceiling_spread(t, n_boot=opts["n_boot"], conf_level=opts["conf_level"],
                                         rng=rng, parallel=parallel,
                                         lower_bound=state.get("lower_bound"))
        s = spread.ceiling_spread_from_histogram(
            state["hist"], state["pressures"], state["moments"], state["binding"],
            state["below"], thresholds=tuple(float(t) for t in state["thresholds"]),
            conf_level=opts["conf_level"])
        s["n_censored_below"] = state["censored_below"]
        s["censored_below_share"] = state["censored_below"] / s["n"].to_numpy()
        if state.get("rep") is not None:
            _replicate_errors(s, state, opts["conf_level"])
        return s

    def section(self, rep, state, ctx: ReportContext) -> None:
        from .. import spread
        from .common import ceiling_search, fmt, pm

        opts = ctx.opts
        rep.heading("Spread of the ceiling (run `ceiling`)")
        s = self.spread_table(state, opts, ctx.rng, parallel=ctx.parallel)
        cl = f"{100 * opts['conf_level']:g}%"
        (lo, hi), tol, source = ceiling_search(ctx.manifest)
        tol_txt = f", located to a bracket of {fmt(tol)} Earth masses" if tol else ""
        method = s.attrs.get("interval", "")
        if "values" in state:
            how = ("Quantiles are exact order statistics of the stored ceilings. ")
        else:
            how = (f"Quantiles come from a log-bucket histogram of the ceilings (relative "
                   f"accuracy {ALPHA:g}, i.e. within {ALPHA:g} x the value of the exact sample "
                   "quantile), the run being too large to keep every ceiling. ")
        rep.para(
            "The ceiling is the smallest planet mass [Earth masses] at which the optimized "
            f"vehicle is infeasible, searched upward from {fmt(lo)} to {fmt(hi)} Earth "
            f"masses{tol_txt} (search range from {source}). A sample feasible up to {fmt(hi)} "
            "Earth masses is censored (stored as inf): quantiles keep censored values on top, so "
            "a quantile reported as inf lies above the search bound; mean and standard deviation "
            f"are over uncensored samples only. {how}Quantile intervals: {method}, {cl}. "
            + ("P(ceiling < M) and the mean: standard errors and Student-t intervals from the "
               "same replicates (the points of one QMC replicate are not independent draws, "
               "so iid formulas would not describe their error)."
               if s.attrs.get("replicates", 1) > 1 else
               "P(ceiling < M): binomial standard error sqrt(p(1-p)/n) and Wilson interval"
               + (" (iid formulas: this run's sampler is not plain Monte Carlo and it has one "
                  "replicate, so they only approximate its error)."
                  if not ctx.info.get("iid", True) else "."))
        )
        below = int(s["n_censored_below"].sum()) if "n_censored_below" in s else 0
        if below:
            rep.para(
                f"{below} ceiling(s) lie at the lower end of the search, {fmt(lo)} Earth "
                "masses: those vehicles are infeasible already there, so their ceiling is at "
                "most the bound (censored below; `n_censored_below` per pressure in the CSV). "
                "They sort first, so a quantile equal to the bound reads 'at most the bound'.")
        shown = pd.DataFrame({"pressure [bar]": s["surface_pressure"], "n": s["n"],
                              "censored": s["censored_share"],
                              "mean [M_E]": s["mean_uncensored"],
                              "std [M_E]": s["std_uncensored"]})
        for q in ("q05", "q50", "q95"):
            if q in s:
                shown[f"{q} [M_E]"] = s[q]
                shown[f"{q} {cl} CI"] = [f"{fmt(a)} - {fmt(b)}" for a, b in
                                         zip(s[f"{q}_low"], s[f"{q}_high"], strict=True)]
        for t in s.attrs.get("thresholds", []):
            c = f"p_below_{t:g}"
            shown[f"P(< {t:g})"] = [pm(a, b) for a, b in zip(s[c], s[f"{c}_se"], strict=True)]
        for c in s.columns:
            if c.startswith("share_"):
                shown[f"binding {c[6:]}"] = s[c]
        rep.table("ceiling_spread", s, "Ceiling distribution per surface pressure (full columns "
                  "in the CSV: all quantiles with intervals, Wilson limits).", shown=shown)
        data = self.table_of(state)
        if data is None:
            data = spread.histogram_frame(state["hist"], state["pressures"])
        rep.figure("ceiling_distribution", spread.plot_ceiling_distribution, (data,),
                   "Histogram and kernel density of the ceiling per pressure (uncensored "
                   "samples), with Hippke's 10 and the paper's 11.5 Earth masses marked.")
        rep.figure("ceiling_ecdf", spread.plot_ceiling_ecdf, (data,),
                   "Empirical distribution of the ceiling; a line ending below 1 has censored "
                   "samples.")
        p = s["surface_pressure"].to_numpy()
        i = nearest_1_bar(p)
        ctx.summary["spread"] = s.iloc[i].to_dict()
        ctx.summary["spread_all"] = s
        ctx.summary["ceiling_search"] = (lo, hi)
        ctx.summary.setdefault("diagnostics", []).append(
            f"Ceiling: {int(s['n'].iloc[i])} samples per pressure; standard error of the mean "
            f"(uncensored) {fmt(s['mean_uncensored_se'].iloc[i])} Earth masses at "
            f"{fmt(s['surface_pressure'].iloc[i])} bar; quantile intervals in the spread table.")
        ctx.summary.setdefault("rules", []).append(
            "ceiling spread: a ceiling above the search bound"
            + (f" ({fmt(hi)} Earth masses)" if hi else "")
            + " is kept as inf in the quantiles and left out of mean and std")


def replicate_of(sample, info) -> np.ndarray:
    """The replicate of each sample: rows [r m, (r + 1) m) of a run's sample matrix are
    replicate r (m = samples / replicates, :func:`sfuq.sampling.sample_replicated`)."""
    reps = int(info.get("replicates") or 1)
    m = int(info["samples"]) // reps
    return np.asarray(sample, dtype=np.int64) // m


def _replicate_errors(s: pd.DataFrame, state: dict, conf_level: float) -> None:
    """Replace the iid error bars of a sketched spread table by those of the replicates."""
    from ..spread import _qname, _tname, replicate_interval

    rep = state["rep"]
    k = state["pressures"].size
    r_count = rep["n"].size // k
    probs = s.attrs["probs"]
    q = rep["hist"].quantile(probs).reshape(r_count, k, len(probs))
    n = rep["n"].reshape(r_count, k)
    below = rep["below"].reshape(r_count, k, -1)
    means = rep["moments"]["mean"].reshape(r_count, k)
    for i in range(k):
        s.loc[i, "mean_uncensored_se"] = replicate_interval(means[:, i], conf_level)[0]
        for j, level in enumerate(probs):
            se, a, b = replicate_interval(q[:, i, j], conf_level)
            name = _qname(level)
            est = s.loc[i, name]
            shift = est - q[:, i, j].mean() if np.isfinite(est) else 0.0
            s.loc[i, f"{name}_se"] = se
            s.loc[i, f"{name}_low"], s.loc[i, f"{name}_high"] = (
                (a + shift, b + shift) if np.isfinite(se) else (np.nan, np.inf))
        for j, t in enumerate(s.attrs["thresholds"]):
            se, a, b = replicate_interval(below[:, i, j] / n[:, i], conf_level)
            name = _tname(t)
            s.loc[i, f"{name}_se"] = se
            s.loc[i, f"{name}_low"], s.loc[i, f"{name}_high"] = max(0.0, a), min(1.0, b)
    s.attrs["replicates"] = r_count
    s.attrs["interval"] = (f"randomized QMC: Student-t intervals from the spread of the "
                           f"estimates across {r_count} independent replicates, on the "
                           "sketched order statistics")


def spread_sentence(row: dict, first: bool) -> str:
    """One sentence (or clause) of the summary on the ceiling at one pressure."""
    from .common import fmt, sig

    p, n = fmt(row["surface_pressure"]), int(row["n"])
    lo, hi, med = row.get("q05"), row.get("q95"), row.get("q50")
    if degenerate(row):  # a deterministic value: all its digits
        if not first:
            return f"{fmt(lo)} at {p} bar"
        return (f"At {p} bar the ceiling is {fmt(lo)} Earth masses in all {n} samples (a "
                "degenerate distribution: no sampled parameter moves it).")
    hi_txt = "above the search bound" if hi is not None and math.isinf(hi) else sig(hi)
    cens = row.get("censored_share", 0.0)
    cens_txt = f"; {100 * cens:.1f}% censored" if cens else ""
    if first:
        return (f"At {p} bar the ceiling lies between {sig(lo)} and {hi_txt} Earth masses "
                f"with 90% probability (5% and 95% quantiles; median {sig(med)}; {n} "
                f"samples{cens_txt}).")
    return f"{sig(lo)}-{hi_txt} Earth masses at {p} bar (median {sig(med)}{cens_txt})"


def degenerate(row: dict) -> bool:
    lo, hi = row.get("q05"), row.get("q95")
    return (lo is not None and hi is not None and math.isfinite(lo) and lo == hi
            and not row.get("std_uncensored", 0.0))


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the ceiling's spread."""
    from .common import fmt, pm

    lines: list[str] = []
    s = summary.get("spread")
    if not s:
        return lines
    lines.append(spread_sentence(s, first=True))
    allp = summary.get("spread_all")
    if allp is not None and len(allp) > 1:
        rest = [r for r in allp.to_dict("records")
                if r["surface_pressure"] != s["surface_pressure"]]
        others = [spread_sentence(r, first=False) for r in rest]
        if others and all(degenerate(r) for r in rest):
            lines.append("At the other pressures it is equally fixed: "
                         + ", and ".join(others) + " [Earth masses].")
        elif others:
            lines.append("The 90% range is " + ", and ".join(others) + ".")
    parts = []
    cl = summary.get("conf_level", 0.95)
    for key, label in (("p_below_10", "10 M_E"), ("p_below_11.5", "11.5 M_E")):
        if key not in s:
            continue
        if s[key] in (0.0, 1.0) and f"{key}_high" in s:  # the standard error is 0 here
            lim = (f"{100 * cl:g}% Wilson upper limit {fmt(s[key + '_high'])}"
                   if s[key] == 0.0 else
                   f"{100 * cl:g}% Wilson lower limit {fmt(s[key + '_low'])}")
            parts.append(f"P(ceiling < {label}) = {fmt(s[key])} ({lim})")
        else:
            parts.append(f"P(ceiling < {label}) = {pm(s[key], s[key + '_se'])}")
    if parts:
        se = "± binomial standard error; " if any("±" in x for x in parts) else ""
        lines.append(
            f"At {fmt(s['surface_pressure'])} bar, " + " and ".join(parts)
            + f" ({se}10 Earth masses is Hippke's 2018 limit, 11.5 the paper's "
            "deterministic ceiling)."
        )
    return lines
