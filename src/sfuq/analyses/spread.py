"""The spread of the ceiling (run ``ceiling``, table ``ceilings``): reduction, merge, section.

Per chunk and surface pressure the reduction keeps: the number of ceilings, the censored count,
the moments of the uncensored ceilings (count, mean, M2, merged with Chan et al.'s pairwise
update), the count of each binding constraint, and a log-bucket histogram of the ceilings of
relative accuracy :data:`ALPHA` (:class:`sfuq.stats.sketch.LogHistogram`). While the run has at
most :data:`sfuq.analyses.common.EXACT_LIMIT` samples it also keeps the ceilings themselves, and
the report is then exactly :func:`ceiling_spread` of the stored table (percentile bootstrap up to
:data:`BOOTSTRAP_LIMIT` samples per pressure, order-statistic intervals above).
Above that limit the quantiles come from the histogram (within a relative
:data:`ALPHA`) with order-statistic intervals, in bounded memory whatever the number of samples.
A run with uncertain model choices (its record's ``model``) then also keeps the same summaries
of the rows of each value of each choice (keys ``by_model.<column>.<code>.<name>``), from which
``ceiling_spread_by_model`` is built as the pooled table is; a run that keeps its ceilings
splits them by the stored codes instead, and a run without uncertain choices stores nothing
more.

The in-memory functions on a "ceilings" table (:func:`ceiling_spread`, :func:`ceiling_quantiles`)
and the figures (:func:`plot_ceiling_distribution`, :func:`plot_ceiling_ecdf`) live here too; the
estimators they call are in :mod:`sfuq.stats.intervals`. How censored ceilings (``+inf``,
feasible up to the search bound) enter each statistic:

* quantiles keep them, sorted above every finite value; a quantile that touches one is ``inf``
  ("above the search bound"), the quantiles below it are exact, and so are their limits;
* mean and standard deviation are over the uncensored samples only (``mean_uncensored``,
  ``std_uncensored``), reported next to the censored share; with a non-zero censored share they
  understate the true mean;
* P(ceiling < threshold) counts a censored sample as "not below", exact as long as the
  threshold lies below the search bound.

Every pressure gets its own child generator (SPEC 7), so the interval at one pressure does not
depend on which other pressures are present. Planet masses are in Earth masses and pressures in
bar, as in the stored tables.
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..conventions import BINDING_NAMES, MODEL_CHOICES
from ..errors import SfuqError
from ..figstyle import margins
from ..params import PARAMETERS
from ..priors import parse_priors
from ..stats.differences import (
    BOOTSTRAP_LIMIT,
    PROBS,
    mover_difference,
    proportion_difference,
    quantile_difference,
)
from ..stats.intervals import (
    DEFAULT_PROBS,
    binomial_proportion,
    bootstrap_quantiles,
    censored_quantile,
    check_values,
    order_statistic_interval,
    order_statistic_limits,
    probability_interval,
    replicate_interval,
    sorted_quantile,
)
from ..stats.sketch import HistogramSum, LogHistogram
from .base import (
    Analysis,
    ReportContext,
    binding_codes,
    chunk_is_empty,
    grid_index,
    nonempty_parts,
)
from .common import (
    ceiling_search,
    compare_by_model,
    deterministic_ceilings,
    exact_run,
    fmt,
    nearest_1_bar,
    pm,
    run_pressures,
    shared_values,
    sig,
    with_choice,
)
from .registry import register

if TYPE_CHECKING:
    from matplotlib.figure import Figure

ALPHA = 1.0e-4
"""Relative accuracy of the sketched ceiling quantiles (0.001 Earth masses at 10 Earth masses,
the width of the ceiling search's final bracket)."""


REFERENCE_MASSES: dict[float, str] = {
    10.0: "Hippke (2018): 10 M$_\\oplus$",
    11.5: "Som (paper): 11.5 M$_\\oplus$",
}
"""Published ceilings [Earth masses] marked on figures and used as exceedance thresholds."""


BINDING_CATEGORIES: tuple[str, ...] = BINDING_NAMES
"""Values of ``ceiling_binding``, in code order (:data:`sfuq.conventions.BINDING_NAMES`); "none"
goes with a censored (infinite) ceiling."""


# BOOTSTRAP_LIMIT (:data:`sfuq.stats.differences.BOOTSTRAP_LIMIT`, which the comparison of
# studies shares): the largest number of samples per pressure whose quantile intervals are
# percentile-bootstrap intervals (n_boot resamples of n values each); above it the
# distribution-free order-statistic interval of :func:`order_statistic_interval` is used, whose
# cost does not grow with n.


MODEL_CODE_COLUMNS = tuple(f"model_{key}" for key in MODEL_CHOICES)
"""The code columns an uncertain model choice may give a table (:mod:`sfuq.forms`): read with
a run's tables so that a report recomputed from them splits by choice too (a table without
them is read without them)."""


def quantile_column(p: float) -> str:
    """The column of the p-quantile in the spread tables: ``q05`` for 0.05, ``q2.5`` for
    0.025."""
    return f"q{round(100 * p):02d}" if abs(100 * p - round(100 * p)) < 1e-9 else f"q{100 * p:g}"


def threshold_column(t: float) -> str:
    """The column of P(ceiling < t) in the spread tables, t [Earth masses]: ``p_below_10``."""
    return f"p_below_{t:g}"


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
    order = 10
    summary_order = 10
    seed_index = 0
    cost_rank = 4
    rounded = (("moments", "mean"), ("moments", "m2"), ("rep", "moments", "mean"),
               ("rep", "moments", "m2"),  # Chan's update: exact to rounding only
               ("by_model",))  # the same per model choice (with their counts)
    tables = ("ceilings",)
    version = 1
    columns = {"ceilings": ("sample", "surface_pressure", "ceiling", "ceiling_binding",
                            *MODEL_CODE_COLUMNS)}

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the censoring (when more than 1%), the ceiling's
        range at 1 bar and where the paper's ceiling lies in it, and the shift."""
        return findings(summary)

    def compare(self, ctx) -> bool:
        """See :func:`compare_spread`."""
        return compare_spread(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        columns = columns["ceilings"]

        thresholds = np.array(sorted(REFERENCE_MASSES), dtype=float)
        # a ceiling at the lower end of the search: infeasible already there (censored below)
        lower = float(((info.get("ceiling_search") or {}).get("mass_range") or [0.0])[0])
        pressures = run_pressures(columns, info)
        k = pressures.size
        c = check_values(np.asarray(columns["ceiling"], dtype=float), "ceiling")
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
        exact = exact_run(info, c.size)
        if not exact and model_columns(info):  # a summary per value of each model choice
            out.update(self._by_model(columns, info))
        if exact:
            out["values"] = c
            out["groups"] = g.astype(np.int32)
            out["binding_codes"] = b.astype(np.int8)
            if reps > 1:
                out["replicate"] = rep.astype(np.int32)
            for col in model_columns(info):  # each row's model choice, for the split by form
                if col in columns:
                    out[f"model.{col}"] = np.asarray(columns[col]).astype(np.int8)
        return out

    def _by_model(self, columns, info) -> dict[str, Any]:
        """The reduction of the rows of each value (code) of each uncertain model choice
        whose column the chunk holds (a run too large to keep its ceilings), under
        ``by_model.<column>.<code>.``; ``by_model.<column>`` marks the choices the chunk
        split (a code without a row in the chunk contributes nothing, as an empty chunk)."""
        out: dict[str, Any] = {}
        plain = {k: v for k, v in info.items() if k != "model"}
        for c in ((info or {}).get("model") or {}).values():
            if not isinstance(c, dict) or c.get("column") not in columns:
                continue
            col = c["column"]
            codes = np.asarray(columns[col], dtype=np.int64)
            out[f"{BY_MODEL}{col}"] = np.array(len(c["choices"]))
            for code in range(len(c["choices"])):
                m = codes == code
                if m.any():
                    sub = {k: np.asarray(v)[m] for k, v in columns.items()}
                    part = self.reduce({"ceilings": sub}, plain)
                    out.update({f"{BY_MODEL}{col}.{code}.{k}": v for k, v in part.items()})
        return out

    def merge(self, parts, info):
        split: dict[str, list] = {}
        marked: dict[str, int] = {}
        count = 0

        def pooled():
            nonlocal count
            for p in nonempty_parts(parts):
                count += 1
                subs: dict[str, dict] = {}
                for key, v in p.items():
                    if key.startswith(BY_MODEL):
                        col, *rest = key[len(BY_MODEL):].split(".", 2)
                        if not rest:  # the chunk split this choice
                            marked[col] = marked.get(col, 0) + 1
                        else:
                            subs.setdefault(f"{col}.{rest[0]}", {})[rest[1]] = v
                for k, sub in subs.items():
                    split.setdefault(k, []).append(sub)
                yield p

        state = self._fold(pooled())
        # a choice's summaries stand for its rows only if every chunk split that choice
        by_model = {k: self._fold(iter(v)) for k, v in sorted(split.items())
                    if marked.get(k.split(".")[0]) == count}
        if by_model:
            state["by_model"] = by_model
        return state

    def _fold(self, parts):
        """The state of the parts of :meth:`reduce`, given in chunk order."""
        parts = nonempty_parts(parts)
        state: dict[str, Any] | None = None
        values, groups, codes, replicates = [], [], [], []
        forms: dict[str, list] = {}
        for p in parts:
            for k in p:
                if k.startswith("model."):
                    forms.setdefault(k, []).append(p[k])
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
            for k, v in forms.items():
                if len(v) == len(values):
                    state[k] = np.concatenate(v)
        return state

    # ------------------------------------------------------------------------------------

    @staticmethod
    def table_of(state) -> pd.DataFrame | None:
        """The ceilings table (surface_pressure, ceiling, ceiling_binding) when kept exactly."""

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
        for k in state:
            if k.startswith("model."):
                t[k[len("model."):]] = state[k]
        return t

    def spread_table(self, state, opts, rng, parallel=None) -> pd.DataFrame:

        t = self.table_of(state)
        if t is not None:
            return ceiling_spread(t, n_boot=opts["n_boot"], conf_level=opts["conf_level"],
                                         rng=rng, parallel=parallel,
                                         lower_bound=state.get("lower_bound"))
        s = ceiling_spread_from_histogram(
            state["hist"], state["pressures"], state["moments"], state["binding"],
            state["below"], thresholds=tuple(float(t) for t in state["thresholds"]),
            conf_level=opts["conf_level"])
        s["n_censored_below"] = state["censored_below"]
        s["censored_below_share"] = state["censored_below"] / s["n"].to_numpy()
        if state.get("rep") is not None:
            _replicate_errors(s, state, opts["conf_level"])
        return s

    def spread_by_model(self, state, info, conf_level: float) -> pd.DataFrame:
        """:meth:`spread_table` of the merged summaries of each value of each uncertain model
        choice (a run too large to keep its ceilings: quantiles from each choice's
        histogram), the columns of :func:`spread_by_model`; empty when the state holds
        none."""
        out = []
        for key, c in ((info or {}).get("model") or {}).items():
            if not isinstance(c, dict) or "column" not in c:
                continue
            for code, value in enumerate(c["choices"]):
                sub = (state.get("by_model") or {}).get(f"{c['column']}.{code}")
                if sub is None or not int(np.sum(sub["n"])):
                    continue
                t = self.spread_table(sub, {"conf_level": conf_level, "n_boot": 0}, None)
                out.append(with_choice(t, key, code, value))
        return pd.concat(out, ignore_index=True) if out else pd.DataFrame()

    def section(self, rep, state, ctx: ReportContext) -> None:

        opts = ctx.opts
        rep.heading("Spread of the ceiling (run `ceiling`)")
        by_rng = (spread_by_model_rng(ctx.rng, state)  # before the pooled table's draws
                  if model_columns(ctx.info) else None)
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
            if q in s:  # a quantile at a search bound is shown as that bound, not a value
                shown[f"{q} [M_E]"] = [v if not _at_bound(v, (lo, hi)) else
                                       quantile_text(v, (lo, hi)).replace(" Earth masses", "")
                                       for v in s[q]]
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
        if data is not None and model_columns(ctx.info):
            _by_model(rep, ctx, spread_by_model(
                data, ctx.info, n_boot=opts["n_boot"], conf_level=opts["conf_level"],
                rng=by_rng, lower_bound=state.get("lower_bound")))
        elif data is None and state.get("by_model"):
            _by_model(rep, ctx, self.spread_by_model(state, ctx.info, opts["conf_level"]))
        exact = data is not None
        data, splits, by_choice = ecdf_inputs(state, ctx.info, data)
        rep.figure("ceiling_distribution", plot_ceiling_distribution, (data,),
                   "Histogram and kernel density of the ceiling per pressure (uncensored "
                   "samples), with Hippke's 10 and the paper's 11.5 Earth masses marked.")
        if splits:
            rep.figure("ceiling_distribution_by_model", plot_ceiling_distribution_by_model,
                       (data, splits),
                       "Histogram and kernel density of the ceiling [Earth masses] among the "
                       "samples of each model choice (one colour per choice, each normalized "
                       "to its own uncensored samples) beside that of all samples (grey), one "
                       "panel per surface pressure [bar]; density in 1 / Earth mass"
                       + ("." if exact else ", each choice from its own histogram."),
                       **({"by_choice": by_choice} if by_choice else {}))
        rep.figure("ceiling_ecdf", plot_ceiling_ecdf, (data,),
                   "Empirical distribution of the ceiling; a line ending below 1 has censored "
                   "samples."
                   + (" Thick lines: all samples (the choices mixed by their weights); thin "
                      "lines of the same colour: the samples of each model choice, one line "
                      "style per choice"
                      + ("." if exact else ", each from that choice's own histogram.")
                      if splits else ""),
                   **({"splits": splits} if splits else {}),
                   **({"by_choice": by_choice} if by_choice else {}))
        p = s["surface_pressure"].to_numpy()
        i = nearest_1_bar(p)
        shift_section(rep, ctx, data, p, spread=s)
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


BY_MODEL = "by_model."
"""Prefix of the reductions of the rows of one value of one uncertain model choice:
``by_model.<column>.<code>.<name>``, ``<name>`` one of the pooled reduction's."""


def model_columns(info: dict[str, Any]) -> list[str]:
    """The ``model_<choice>`` columns of a run's uncertain model choices (its record's
    ``model``, :mod:`sfuq.forms`), in the record's order."""
    rec = (info or {}).get("model") or {}
    return [c["column"] for c in rec.values() if isinstance(c, dict) and "column" in c]


def ecdf_splits(data, info: dict[str, Any]) -> list[tuple[str, str, int]]:
    """The curves of each model choice for :func:`plot_ceiling_ecdf`: ``(label, column,
    code)`` per value of each uncertain choice whose column ``data`` (a table or a set of
    column names) holds (e.g.
    ``("ascent = integrated", "model_ascent", 1)``); empty without one."""
    out = []
    for key, c in ((info or {}).get("model") or {}).items():
        if isinstance(c, dict) and c.get("column") in data:
            out += [(f"{key} = {v}", c["column"], j) for j, v in enumerate(c["choices"])]
    return out


def ecdf_inputs(state: dict[str, Any], info: dict[str, Any],
                table: pd.DataFrame | None = None):
    """What :func:`plot_ceiling_ecdf` draws of a merged state: ``(ceilings, splits,
    by_choice)``. A run that keeps its ceilings gives its table (:meth:`Spread.table_of`), the
    splits of its code columns and no ``by_choice``; a larger one the weighted rows of its
    histogram (:func:`histogram_frame`) and, where it kept a summary per model choice, the
    splits of those choices with the weighted rows of each value's own histogram, keyed
    ``<column>.<code>``. ``table``: the state's table when already built."""
    data = table if table is not None else Spread.table_of(state)
    if data is not None:
        return data, ecdf_splits(data, info), None
    pressures = state["pressures"]
    data = histogram_frame(state["hist"], pressures)
    subs = state.get("by_model") or {}
    splits = ecdf_splits({k.split(".")[0] for k in subs}, info)
    by_choice = {f"{col}.{code}": histogram_frame(subs[f"{col}.{code}"]["hist"], pressures)
                 for _, col, code in splits if f"{col}.{code}" in subs}
    return data, splits, by_choice


def spread_by_model_rng(rng, state) -> np.random.Generator:
    """The generator the per-choice table (:func:`spread_by_model`) of a report's spread
    section receives: a copy of the section's generator ``rng`` past the draws of the pooled
    table (:meth:`Spread.spread_table` of ``state``: :func:`ceiling_spread` spawns one child
    per pressure of the stored ceilings, whatever ``n_boot``; the histograms draw nothing).
    ``rng`` itself is left as it is."""
    gen = copy.deepcopy(np.random.default_rng(rng))
    t = Spread.table_of(state)
    if t is not None:
        gen.spawn(len(list(_groups(t, "surface_pressure", "ceiling"))))
    return gen


def spread_by_model(data: pd.DataFrame, info: dict[str, Any], *, n_boot: int,
                    conf_level: float, rng=None, lower_bound=None) -> pd.DataFrame:
    """:func:`ceiling_spread` of the rows of each value of each uncertain model choice: one
    row per (choice, value, pressure), with ``choice`` (the key), ``model_code`` and
    ``model_value`` first.

    Parameters
    ----------
    data : pandas.DataFrame
        The ceilings (``surface_pressure``, ``ceiling``, ``ceiling_binding``, the
        ``model_<choice>`` codes, optionally ``replicate``).
    info : dict
        The run's record (its ``model``).
    """
    rec = info.get("model") or {}
    gen = np.random.default_rng(rng)
    out = []
    for key, c in rec.items():
        if not isinstance(c, dict) or "column" not in c or c["column"] not in data:
            continue
        for code, value in enumerate(c["choices"]):
            part = data[data[c["column"]] == code].drop(columns=model_columns(info),
                                                        errors="ignore")
            if part.empty:
                continue
            s = ceiling_spread(part.reset_index(drop=True), n_boot=n_boot,
                               conf_level=conf_level, rng=gen, lower_bound=lower_bound)
            out.append(with_choice(s, key, code, value))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def _by_model(rep, ctx: ReportContext, s: pd.DataFrame) -> None:
    """The spread table split by the uncertain model choices (``s``: from
    :func:`spread_by_model` or :meth:`Spread.spread_by_model`)."""
    cl = f"{100 * ctx.opts['conf_level']:g}%"
    if s.empty:
        return
    shown = pd.DataFrame({"choice": s["choice"], "value": s["model_value"],
                          "pressure [bar]": s["surface_pressure"], "n": s["n"],
                          "censored": s["censored_share"], "mean [M_E]": s["mean_uncensored"],
                          "std [M_E]": s["std_uncensored"]})
    for q in ("q05", "q50", "q95"):
        if q in s:
            shown[f"{q} [M_E]"] = s[q]
            shown[f"{q} {cl} CI"] = [f"{fmt(a)} - {fmt(b)}" for a, b in
                                     zip(s[f"{q}_low"], s[f"{q}_high"], strict=True)]
    rep.para("The model's form is uncertain in this study: every sample drew its "
             + ", ".join(f"{k} ({' or '.join(c['choices'])})" for k, c in
                         (ctx.info.get("model") or {}).items() if "column" in c)
             + " with the study's weights, and the table below gives the spread of the "
               "ceiling among the samples of each choice (one row per choice and pressure; "
               "the table above mixes them by their weights).")
    rep.table("ceiling_spread_by_model", s, "Ceiling distribution per model choice and "
              "surface pressure (full columns in the CSV).", shown=shown)
    ctx.summary["spread_by_model"] = s


# --------------------------------------------------------------------------------------------
# Shift and spread: where the priors sit against the paper's values


def manifest_priors(manifest: dict[str, Any]):
    """The resolved priors recorded in the manifest (a :class:`sfuq.priors.PriorSet`), or None
    when there are none or they cannot be read."""
    rec = manifest.get("priors") or {}
    if not rec.get("resolved"):
        return None
    try:
        return parse_priors(rec["resolved"], rec.get("path") or "<manifest>")
    except Exception:  # noqa: BLE001 - the manifest may come from anyone
        return None


def prior_medians(priors) -> dict[str, float]:
    """Each prior's median (a fixed prior's value) [the parameter's unit], in prior order."""
    return {n: (float(p.mean()) if p.fixed else float(p.quantile(np.array([0.5]))[0]))
            for n, p in priors.priors.items()}


def shift_table(priors, pressures, manifest: dict[str, Any], form: dict[str, str] | None = None
                ) -> pd.DataFrame:
    """The ceiling as the parameters move one at a time from the paper's values to their
    priors' medians.

    Row 0 of each pressure is the paper's values (every parameter nominal); then, for each
    parameter whose prior median differs from the paper's value (in prior order), the ceiling
    with that one moved alone and the ceiling after it and every earlier one have moved. The
    last row's ``ceiling_after_moves`` is the ceiling at the priors' medians.

    Parameters
    ----------
    priors : sfuq.priors.PriorSet
    pressures : array_like
        Surface pressures [bar].
    manifest : dict
        The study's manifest (staging rule and ceiling search).
    form : dict, optional
        A model form (``ascent``, ``staging``, ``dv_split``, :mod:`sfuq.forms`): the ceilings
        under it, by :func:`sfuq.forms.ceiling_rows`; default the study's staging rule with
        the paper's budget ascent.

    Returns
    -------
    pandas.DataFrame
        ``surface_pressure`` [bar], ``step``, ``parameter`` ("" for the paper's values),
        ``unit``, ``paper_value``, ``prior_median`` [the parameter's unit],
        ``ceiling_moved_alone``, ``ceiling_after_moves`` and ``change`` (the step's change of
        ``ceiling_after_moves``) [Earth masses].
    """
    med = prior_medians(priors)
    moves = [n for n, v in med.items() if v != PARAMETERS[n].nominal]
    k = 1 + 2 * len(moves)
    values = {n: np.full(k, PARAMETERS[n].nominal) for n in moves}
    for i, n in enumerate(moves):
        values[n][1 + i] = med[n]  # alone
        for m in moves[:i + 1]:
            values[m][1 + len(moves) + i] = med[m]  # after the moves so far
    pressures = np.asarray(pressures, dtype=float)
    c = (deterministic_ceilings(values, pressures, manifest) if form is None else
         form_ceilings(values, k, pressures, manifest, form))
    rows = []
    for j, p in enumerate(pressures):
        rows.append({"surface_pressure": float(p), "step": 0, "parameter": "", "unit": "",
                     "paper_value": math.nan, "prior_median": math.nan,
                     "ceiling_moved_alone": c[j, 0], "ceiling_after_moves": c[j, 0],
                     "change": 0.0})
        for i, n in enumerate(moves):
            after = c[j, 1 + len(moves) + i]
            before = rows[-1]["ceiling_after_moves"]
            rows.append({"surface_pressure": float(p), "step": i + 1, "parameter": n,
                         "unit": PARAMETERS[n].unit, "paper_value": PARAMETERS[n].nominal,
                         "prior_median": med[n], "ceiling_moved_alone": c[j, 1 + i],
                         "ceiling_after_moves": after,
                         "change": after - before if np.isfinite(after - before) else math.nan})
    return pd.DataFrame(rows)


def form_ceilings(values: dict[str, np.ndarray], k: int, pressures, manifest: dict[str, Any],
                  form: dict[str, Any]) -> np.ndarray:
    """The ceilings of ``k`` parameter sets under one model form, shape (P, k) [Earth masses]
    (``inf`` above the search bound): :func:`sfuq.forms.ceiling_rows` with the study's ceiling
    search, every choice fixed at the form's value (``ceiling_step``: the integrated
    ascent's scan step, when given)."""
    from ..forms import ceiling_rows
    from ..model import Params

    (lo, hi), tol, _ = ceiling_search(manifest)
    record = {key: {"choices": [form[key]]} for key in ("ascent", "staging", "dv_split")}
    if form.get("ceiling_step") is not None:
        record["ascent"]["ceiling_step"] = float(form["ceiling_step"])
    params = Params(**{n: np.asarray(v, dtype=float)[:, None] for n, v in values.items()})
    c = ceiling_rows(np.asarray(pressures, dtype=float), params, np.zeros((k, 0)), record,
                     form["staging"], mass_range=(lo, hi), tol=tol or None)
    return c.mass.T


def choice_forms(info: dict[str, Any], manifest: dict[str, Any]):
    """``(key, code, value, form)`` per value of each uncertain model choice of a run (its
    record's ``model``): the form with that choice at that value and every other choice at
    its fixed value, or at its first value where it is uncertain too."""
    rec = (info or {}).get("model") or {}
    base = {}
    for key in ("ascent", "staging", "dv_split"):
        c = rec.get(key) or {}
        choices = c.get("choices") or ([manifest.get("staging") or "reliability"]
                                       if key == "staging" else
                                       ["budget"] if key == "ascent" else ["equal"])
        base[key] = str(choices[0])
    step = (rec.get("ascent") or {}).get("ceiling_step")
    out = []
    for key, c in rec.items():
        if isinstance(c, dict) and "column" in c:
            for code, value in enumerate(c["choices"]):
                out.append((key, code, str(value),
                            {**base, key: str(value), "ceiling_step": step}))
    return out


def shift_by_model(priors, pressures, manifest: dict[str, Any], info: dict[str, Any]
                   ) -> pd.DataFrame:
    """:func:`shift_table` under each value of each uncertain model choice
    (:func:`choice_forms`), one block per (choice, value) with ``choice``, ``model_code`` and
    ``model_value`` first; empty without an uncertain choice."""
    out = []
    for key, code, value, form in choice_forms(info, manifest):
        t = shift_table(priors, pressures, manifest, form=form)
        out.append(with_choice(t, key, code, value))
    return pd.concat(out, ignore_index=True) if out else pd.DataFrame()


def share_below(data: pd.DataFrame, p: float, value: float) -> float:
    """The share of the ceilings at pressure ``p`` below ``value`` (weighted rows of a
    histogram too; a censored ceiling is not below) [-]."""
    g = data[data["surface_pressure"] == p]
    x = g["ceiling"].to_numpy(dtype=float)
    w = g["weight"].to_numpy(dtype=float) if "weight" in g else np.ones(x.size)
    return float(w[x < value].sum() / w.sum()) if w.sum() else math.nan


def shift_section(rep, ctx: ReportContext, data: pd.DataFrame, pressures,
                  spread: pd.DataFrame | None = None) -> None:
    """The subsection on where the priors sit: the ceiling at the paper's values and at the
    priors' medians, the share of the sampled ceilings below the paper's, the table of
    one-at-a-time moves (``ceiling_shift``) and its figure beside the sampled ceilings' 5, 50
    and 95% quantiles (rows of ``spread``, the table ``ceiling_spread``); entries ``shift`` of
    the summary."""
    priors = manifest_priors(ctx.manifest)
    if priors is None:
        return
    shown_p = sorted({*map(float, pressures), 1.0})
    t = shift_table(priors, shown_p, ctx.manifest)
    rep.heading("Where the priors sit: the paper's values against the priors' medians", 3)
    quant = {float(p): share_below(data, float(p), float(g["ceiling_after_moves"].iloc[0]))
             for p, g in t.groupby("surface_pressure") if float(p) in set(map(float, pressures))}
    rep.para(
        "The priors need not be centred on the paper's values, so the sampled ceilings differ "
        "from the paper's ceiling both by a shift (where the priors sit) and by a spread (how "
        "wide they are). The table gives the ceiling [Earth masses] at the paper's values "
        "(step 0), then moves the parameters one at a time to their priors' medians: "
        "`ceiling_moved_alone` with only that parameter moved, `ceiling_after_moves` with it "
        "and every earlier one moved (the last row is the ceiling at the priors' medians), "
        "`change` the step's change of the latter. Computed here with the model's ceiling "
        "search (sfuq.envelope, the study's staging rule and search range): deterministic, a "
        "few vehicles per pressure. "
        + _percentile_text(quant))
    shown = t[t["surface_pressure"] == shown_p[nearest_1_bar(np.array(shown_p))]]
    rep.table("ceiling_shift", t, "The ceiling as the parameters move one at a time from the "
              "paper's values to their priors' medians (one block per pressure in the CSV; "
              "shown at the pressure nearest 1 bar).",
              shown=pd.DataFrame({
                  "step": shown["step"],
                  "moved": ["(paper's values)" if not n else n for n in shown["parameter"]],
                  "paper value": shown["paper_value"], "prior median": shown["prior_median"],
                  "unit": shown["unit"],
                  "ceiling, moved alone [M_E]": shown["ceiling_moved_alone"],
                  "ceiling after the moves [M_E]": shown["ceiling_after_moves"],
                  "change [M_E]": shown["change"]}))
    p_shown = float(shown["surface_pressure"].iloc[0]) if len(shown) else math.nan
    band = None
    if spread is not None and len(shown):
        row = spread[spread["surface_pressure"] == p_shown]
        if len(row):
            band = tuple(float(row[q].iloc[0]) for q in ("q05", "q50", "q95"))
    if len(shown):
        rep.figure("ceiling_shift", plot_ceiling_shift, (shown.copy(), p_shown, band),
                   f"The ceiling at {fmt(p_shown)} bar as the parameters move one at a time "
                   "from the paper's values (top) to their priors' medians (bottom), each "
                   "row with the moves above it made (filled) and alone (open), against the "
                   "sampled ceilings' median and 90% range (shaded): the shift of the priors "
                   "beside their spread.")
    ctx.summary["shift"] = {"table": t, "quantile": quant}
    if choice_forms(ctx.info, ctx.manifest):
        _shift_by_model(rep, ctx, priors, shown_p, data, pressures)


def _shift_by_model(rep, ctx: ReportContext, priors, shown_p, data: pd.DataFrame,
                    pressures) -> None:
    """The shift table under each model choice (``ceiling_shift_by_model``) and its figure,
    against each choice's sampled quantiles (the summary's ``spread_by_model``)."""
    t = shift_by_model(priors, shown_p, ctx.manifest, ctx.info)
    if t.empty:
        return
    ran = set(map(float, pressures))
    parts = []
    for (key, code, value), g in t.groupby(["choice", "model_code", "model_value"],
                                           sort=False):
        col = (ctx.info["model"][key] or {}).get("column")
        sub = data[data[col] == code] if col in data else data.iloc[:0]
        quant = {float(p): share_below(sub, float(p), float(gp["ceiling_after_moves"].iloc[0]))
                 for p, gp in g.groupby("surface_pressure") if float(p) in ran and len(sub)}
        text = _percentile_text(quant)
        if text:
            parts.append(f"{key} = {value}: "
                         + text.replace("The paper's ceiling lies above ", "").rstrip("."))
    rep.para(
        "The model's form is uncertain in this study: the table above is computed with the "
        "paper's model form (its staging rule, the budget ascent). The table "
        "`ceiling_shift_by_model` repeats the one-at-a-time moves under each model choice "
        "(every other choice at its fixed value, or at its first value where it is uncertain "
        "too), so that the shift of the priors can be read under every form. "
        + ("The paper's values under each form give a ceiling above this share of that "
           "form's sampled ceilings: " + "; ".join(parts) + "." if parts else ""))
    p0 = shown_p[nearest_1_bar(np.array(shown_p))]
    shown = t[t["surface_pressure"] == p0]
    rep.table("ceiling_shift_by_model", t, "The ceiling as the parameters move one at a time "
              "from the paper's values to their priors' medians, under each model choice "
              "[Earth masses] (one block per choice and pressure in the CSV; shown at the "
              "pressure nearest 1 bar).",
              shown=pd.DataFrame({
                  "choice": shown["choice"], "value": shown["model_value"],
                  "step": shown["step"],
                  "moved": ["(paper's values)" if not n else n for n in shown["parameter"]],
                  "ceiling, moved alone [M_E]": shown["ceiling_moved_alone"],
                  "ceiling after the moves [M_E]": shown["ceiling_after_moves"],
                  "change [M_E]": shown["change"]}))
    bands = {}
    by = ctx.summary.get("spread_by_model")
    if by is not None and len(by):
        for r in by[by["surface_pressure"] == p0].to_dict("records"):
            bands[(r["choice"], int(r["model_code"]))] = (r["q05"], r["q50"], r["q95"])
    if len(shown):
        rep.figure("ceiling_shift_by_model", plot_ceiling_shift_by_model,
                   (shown.copy(), float(p0), bands),
                   f"The ceiling at {fmt(float(p0))} bar as the parameters move one at a time "
                   "from the paper's values (top) to their priors' medians (bottom), a line "
                   "per model choice (filled: after the moves so far; open: moved alone), "
                   "with each choice's sampled median (dashed) and 90% range (tick marks at "
                   "the top) in its colour.")


def _percentile_text(quant: dict[float, float]) -> str:
    """``The paper's ceiling lies above 90.4%, 90.4% and 90.1% of the sampled ceilings at 0.1,
    1 and 10 bar.`` (empty when none is known)."""
    known = {p: q for p, q in quant.items() if math.isfinite(q)}
    if not known:
        return ""

    def join(xs):
        xs = list(xs)
        return xs[0] if len(xs) == 1 else ", ".join(xs[:-1]) + " and " + xs[-1]

    return ("The paper's ceiling lies above "
            + join(_percent(q) for q in known.values())
            + " of the sampled ceilings at " + join(fmt(p) for p in known) + " bar.")


def _percent(q: float) -> str:
    """A share as a percentage to three significant digits: ``90.3%``."""
    return f"{100 * q:.3g}%"


def _shift_rows(summary: dict):
    """The ``ceiling_shift`` rows at the summary's pressure (nearest 1 bar), or None."""
    sh, s = summary.get("shift"), summary.get("spread")
    if not sh or not s:
        return None
    t = sh["table"][sh["table"]["surface_pressure"] == float(s["surface_pressure"])]
    return t if len(t) else None


def paper_clause(summary: dict) -> str:
    """`` The paper's values give 11.58 Earth masses, above 90.3% of the sampled ceilings
    (their 0.903 quantile).`` (empty without a shift table)."""
    t = _shift_rows(summary)
    if t is None:
        return ""
    p = float(summary["spread"]["surface_pressure"])
    paper = float(t["ceiling_after_moves"].iloc[0])
    q = summary["shift"]["quantile"].get(p, math.nan)
    where = (f", above {_percent(q)} of the sampled ceilings (their {q:.3g} quantile)"
             if math.isfinite(q) else "")
    bounds = summary.get("ceiling_search")
    value = quantile_text(paper, bounds, digits=4)
    return (f" The paper's values give {value}"
            + ("" if value.endswith("masses") else " Earth masses") + f"{where}.")


def shift_sentence(summary: dict) -> str | None:
    """The summary's sentence on the ceiling at the priors' medians against the paper's (at
    the pressure nearest 1 bar): the largest one-parameter step and how much of the gap
    between the sampled median and the paper's ceiling is where the priors sit."""
    t = _shift_rows(summary)
    if t is None:
        return None
    s = summary["spread"]
    paper = float(t["ceiling_after_moves"].iloc[0])
    medians = float(t["ceiling_after_moves"].iloc[-1])
    moves = t.iloc[1:]
    big = ""
    if len(moves) and moves["change"].abs().max() > 0:
        r = moves.loc[moves["change"].abs().idxmax()]
        big = (f"; the largest of the one-at-a-time moves is {r['parameter']} from the "
               f"paper's {fmt(r['paper_value'])} to its prior median {fmt(r['prior_median'])}"
               + ("" if r["unit"] in ("", "-") else f" {r['unit']}")
               + f" ({'+' if r['change'] > 0 else ''}{sig(r['change'])} Earth masses)")
    med = s.get("q50")
    tail = ""
    bounds = summary.get("ceiling_search")
    if (med is not None and all(math.isfinite(v) for v in (med, medians, paper))
            and not any(_at_bound(v, bounds) for v in (med, medians, paper))):
        gap, shift = abs(paper - med), abs(paper - medians)
        tail = (f". The sampled median, {sig(med)}, lies {sig(gap)} "
                f"{'below' if med < paper else 'above'} the paper's ceiling, and moving the "
                f"parameters to the priors' medians accounts for {sig(shift)} of that: "
                + ("the difference is mostly where the priors sit, not their spread"
                   if shift >= 0.5 * gap else "the spread of the priors matters more than "
                   "where they sit"))
    return (f"At {fmt(float(s['surface_pressure']))} bar the ceiling at the priors' medians is "
            f"{quantile_text(medians, summary.get('ceiling_search'), digits=4)} Earth masses "
            f"against the paper's {quantile_text(paper, summary.get('ceiling_search'), 4)}"
            f"{big}{tail}.").replace("Earth masses Earth masses", "Earth masses")


def replicate_of(sample, info) -> np.ndarray:
    """The replicate of each sample: rows [r m, (r + 1) m) of a run's sample matrix are
    replicate r (m = samples / replicates, :func:`sfuq.sampling.sample_replicated`)."""
    reps = int(info.get("replicates") or 1)
    m = int(info["samples"]) // reps
    return np.asarray(sample, dtype=np.int64) // m


def _replicate_errors(s: pd.DataFrame, state: dict, conf_level: float) -> None:
    """Replace the iid error bars of a sketched spread table by those of the replicates."""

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
            name = quantile_column(level)
            est = s.loc[i, name]
            shift = est - q[:, i, j].mean() if np.isfinite(est) else 0.0
            s.loc[i, f"{name}_se"] = se
            s.loc[i, f"{name}_low"], s.loc[i, f"{name}_high"] = (
                (a + shift, b + shift) if np.isfinite(se) else (np.nan, np.inf))
        for j, t in enumerate(s.attrs["thresholds"]):
            pi = probability_interval(below[:, i, j], n[:, i], conf_level)
            name = threshold_column(t)
            s.loc[i, f"{name}_se"] = pi["se"]
            s.loc[i, f"{name}_low"], s.loc[i, f"{name}_high"] = pi["low"], pi["high"]
    s.attrs["replicates"] = r_count
    s.attrs["interval"] = (f"randomized QMC: Student-t intervals from the spread of the "
                           f"estimates across {r_count} independent replicates, on the "
                           "sketched order statistics")


CENSORED_SHARE = 0.01
"""Share of a pressure's ceilings censored at one end of the search above which the summary
says so before any quantile [-]."""


def quantile_text(v, bounds=None, digits: int = 3) -> str:
    """A ceiling quantile [Earth masses] for running text: ``at or below 0.1 Earth masses`` at
    the lower search bound (infeasible already there), ``at or above 100 Earth masses`` when
    censored above (``inf``), else its value to ``digits`` significant digits (without the
    unit)."""
    lo, hi = bounds if bounds is not None else (None, None)
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return "-"
    if math.isinf(v) and v > 0:
        return (f"at or above {fmt(hi)} Earth masses" if hi is not None
                else "above the search bound")
    if lo is not None and v <= lo:
        return f"at or below {fmt(lo)} Earth masses"
    return sig(v, digits)


def _at_bound(v, bounds) -> bool:
    return v is not None and (math.isinf(v) or (bounds is not None and bounds[0] is not None
                                                and v <= bounds[0]))


def spread_sentence(row: dict, first: bool, bounds=None) -> str:
    """One sentence (or clause) of the summary on the ceiling at one pressure; ``bounds``:
    the ceiling search's (low, high) [Earth masses], so that a quantile at a bound reads "at
    or below" / "at or above" it."""

    p, n = fmt(row["surface_pressure"]), int(row["n"])
    lo, hi, med = row.get("q05"), row.get("q95"), row.get("q50")
    if degenerate(row) and not _at_bound(lo, bounds):  # a deterministic value: all its digits
        if not first:
            return f"{fmt(lo)} at {p} bar"
        return (f"At {p} bar the ceiling is {fmt(lo)} Earth masses in all {n} samples (a "
                "degenerate distribution: no sampled parameter moves it).")
    cens = row.get("censored_share", 0.0)
    cens_txt = f"; {100 * cens:.1f}% censored" if cens else ""
    below = row.get("censored_below_share", 0.0) or 0.0
    cens_txt += f"; {100 * below:.1f}% at the lower bound" if below else ""
    q = {k: quantile_text(row.get(k), bounds) for k in ("q05", "q50", "q95")}
    if bounds is not None and any(_at_bound(row.get(k), bounds) for k in q):
        # a quantile at a bound is written as such, never as a value
        if first:
            return (f"At {p} bar the 5%, 50% and 95% quantiles of the ceiling are {q['q05']}, "
                    f"{q['q50']} and {q['q95']}" + ("" if q["q95"].endswith("masses") else
                                                      " Earth masses")
                    + f" ({n} samples{cens_txt}).")
        return f"5%, 50%, 95% quantiles {q['q05']}, {q['q50']}, {q['q95']} at {p} bar"
    hi_txt = "above the search bound" if hi is not None and math.isinf(hi) else sig(hi)
    if first:
        return (f"At {p} bar the ceiling lies between {sig(lo)} and {hi_txt} Earth masses "
                f"with 90% probability (5% and 95% quantiles; median {sig(med)}; {n} "
                f"samples{cens_txt}).")
    return f"{sig(lo)}-{hi_txt} Earth masses at {p} bar (median {sig(med)}{cens_txt})"


def degenerate(row: dict) -> bool:
    lo, hi = row.get("q05"), row.get("q95")
    return (lo is not None and hi is not None and math.isfinite(lo) and lo == hi
            and not row.get("std_uncensored", 0.0))


def censoring_sentence(summary: dict) -> str | None:
    """The summary's first sentence when more than :data:`CENSORED_SHARE` of a pressure's
    ceilings are censored at either end of the search range, else None."""
    allp = summary.get("spread_all")
    if allp is None or not len(allp):
        return None
    lo, hi = summary.get("ceiling_search") or (None, None)
    parts = []
    for r in allp.to_dict("records"):
        below = float(r.get("censored_below_share", 0.0) or 0.0)
        above = float(r.get("censored_share", 0.0) or 0.0)
        side = []
        if below > CENSORED_SHARE:
            side.append(f"{100 * below:.1f}% at or below the lower bound of the search, "
                        f"{fmt(lo)} Earth masses (infeasible already there)")
        if above > CENSORED_SHARE:
            side.append(f"{100 * above:.1f}% at or above its upper bound, {fmt(hi)} Earth "
                        "masses (feasible up to it)")
        if side:
            parts.append(f"at {fmt(r['surface_pressure'])} bar " + " and ".join(side))
    if not parts:
        return None
    return ("Censored ceilings: of the ceilings of the `ceiling` run, " + "; ".join(parts)
            + ". These are bounds, not located ceilings: a quantile among them is written as "
            "'at or below' or 'at or above' the bound, and the mean and standard deviation "
            "leave them out. Values far outside the plausible ranges (see the warnings, if "
            "any) are the usual cause.")


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the ceiling's spread: the censoring first (when more than 1% of
    a pressure's ceilings are censored), then the quantiles, the paper's ceiling among them
    and the exceedance probabilities."""

    lines: list[str] = []
    s = summary.get("spread")
    if not s:
        return lines
    cens = censoring_sentence(summary)
    if cens:
        lines.append(cens)
    bounds = summary.get("ceiling_search")
    lines.append(spread_sentence(s, first=True, bounds=bounds) + paper_clause(summary))
    shift = shift_sentence(summary)
    if shift:
        lines.append(shift)
    allp = summary.get("spread_all")
    if allp is not None and len(allp) > 1:
        rest = [r for r in allp.to_dict("records")
                if r["surface_pressure"] != s["surface_pressure"]]
        others = [spread_sentence(r, first=False, bounds=bounds) for r in rest]
        if others and all(degenerate(r) and not _at_bound(r.get("q05"), bounds)
                          for r in rest):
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


def findings(summary: dict) -> list[tuple[str, tuple[str, ...], tuple[str, ...]]]:
    """The spread's main findings (:meth:`Analysis.findings`): the censoring when more than
    :data:`CENSORED_SHARE` of a pressure's ceilings lie at a bound; the ceiling's 90% range at
    the pressure nearest 1 bar with the paper's ceiling placed in it; and how much of the gap
    between the sampled median and the paper's ceiling is where the priors sit."""
    s = summary.get("spread")
    if not s:
        return []
    out = []
    cens = censoring_sentence(summary)
    if cens:
        out.append((cens, ("ceiling_ecdf", "ceiling_spread"), (cens,)))
    bounds = summary.get("ceiling_search")
    first = spread_sentence(s, first=True, bounds=bounds) + paper_clause(summary)
    shift = shift_sentence(summary)
    out.append((first, ("ceiling_ecdf", "ceiling_spread"), (first,)))
    if shift:
        out.append((shift, ("ceiling_shift",), (shift,)))  # figure and table
    return out


def _groups(ceilings: pd.DataFrame, pressure_col: str, ceiling_col: str):
    for col in (pressure_col, ceiling_col):
        if col not in ceilings.columns:
            raise SfuqError(
                f"ceilings table: column {col!r} missing (has {list(ceilings.columns)})"
            )
    pressures = np.sort(ceilings[pressure_col].unique())
    for p in pressures:
        yield float(p), ceilings[ceilings[pressure_col] == p]


def ceiling_quantiles(
    ceilings: pd.DataFrame,
    probs=DEFAULT_PROBS,
    *,
    n_boot: int = 1000,
    conf_level: float = 0.95,
    rng=None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
) -> pd.DataFrame:
    """Ceiling quantiles per surface pressure with bootstrap confidence intervals (long form).

    Parameters
    ----------
    ceilings : pandas.DataFrame
        The "ceilings" table: ``surface_pressure`` [bar] and ``ceiling`` [Earth masses]
        (``inf`` = censored).
    probs : sequence of float
        Quantile levels.
    n_boot, conf_level, rng
        As in :func:`bootstrap_quantiles`; one child generator per pressure.
    pressure_col, ceiling_col : str
        Column names.

    Returns
    -------
    pandas.DataFrame
        Columns ``surface_pressure`` [bar], ``prob`` [-], ``quantile``, ``ci_low``, ``ci_high``
        [Earth masses] and ``censored`` (the quantile lies above the search bound).
    """
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    children = np.random.default_rng(rng).spawn(len(groups))
    rows = []
    for (p, g), child in zip(groups, children, strict=True):
        est, lo, hi = bootstrap_quantiles(
            g[ceiling_col].to_numpy(), probs, n_boot=n_boot, conf_level=conf_level, rng=child
        )
        for q, e, a, b in zip(probs, est, lo, hi, strict=True):
            rows.append(
                {
                    pressure_col: p, "prob": float(q), "quantile": e,
                    "ci_low": a, "ci_high": b, "censored": bool(np.isinf(e)),
                }
            )
    return pd.DataFrame(rows)


def _spread_row(p, g: pd.DataFrame, x: np.ndarray, est, lo, hi, *, probs, thresholds,
                conf_level: float, n_rep: int, lower_bound, categories, pressure_col: str,
                binding_col: str, replicate_col: str) -> dict[str, float]:
    """One row of :func:`ceiling_spread`: the ceilings ``x`` at pressure ``p`` (their rows
    ``g``), with the quantile estimates and limits ``est``, ``lo``, ``hi``."""
    n = x.size
    reps = ([x[(g[replicate_col] == r).to_numpy()] for r in sorted(g[replicate_col].unique())]
            if n_rep > 1 else [])
    cens = np.isposinf(x)
    fin = x[~cens]
    row: dict[str, float] = {pressure_col: p, "n": n, "n_censored": int(cens.sum())}
    if lower_bound is not None:
        below = int(np.count_nonzero(x <= lower_bound))
        row["n_censored_below"] = below
        row["censored_below_share"] = below / n
    row["censored_share"] = cens.mean()
    row["mean_uncensored"] = fin.mean() if fin.size else math.nan
    row["std_uncensored"] = fin.std(ddof=1) if fin.size > 1 else math.nan
    row["mean_uncensored_se"] = (
        row["std_uncensored"] / math.sqrt(fin.size) if fin.size > 1 else math.nan
    )
    if reps:
        fins = [r[np.isfinite(r)] for r in reps]
        se, _, _ = replicate_interval([f.mean() if f.size else math.nan for f in fins],
                                      conf_level)
        row["mean_uncensored_se"] = se
        q_r = np.array([censored_quantile(r, probs) for r in reps])
        for i, q in enumerate(probs):
            se, a, b = replicate_interval(q_r[:, i], conf_level)
            shift = est[i] - q_r[:, i].mean() if np.isfinite(est[i]) else 0.0
            lo[i], hi[i] = ((a + shift, b + shift) if np.isfinite(se)
                            else (math.nan, math.inf))
            row[f"{quantile_column(q)}_se"] = se
    for q, e, a, b in zip(probs, est, lo, hi, strict=True):
        name = quantile_column(q)
        row[name], row[f"{name}_low"], row[f"{name}_high"] = e, a, b
    for t in thresholds:
        bp = binomial_proportion(np.count_nonzero(x < t), n, conf_level=conf_level)
        name = threshold_column(t)
        row[name] = float(bp["p"])
        if reps:  # the replicates' spread, or the pooled count where they agree
            pi = probability_interval([np.count_nonzero(r < t) for r in reps],
                                      [r.size for r in reps], conf_level)
            bp = {"p": bp["p"], "se": pi["se"], "low": pi["low"], "high": pi["high"]}
        row[f"{name}_se"] = float(bp["se"])
        row[f"{name}_low"] = float(bp["low"])
        row[f"{name}_high"] = float(bp["high"])
    if binding_col in g.columns:
        b = g[binding_col].astype(str)
        for c in categories:
            row[f"share_{c}"] = float((b == c).mean())
    return row


def ceiling_spread(
    ceilings: pd.DataFrame,
    *,
    probs=DEFAULT_PROBS,
    thresholds=tuple(REFERENCE_MASSES),
    n_boot: int = 1000,
    conf_level: float = 0.95,
    rng=None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
    binding_col: str = "ceiling_binding",
    parallel=None,
    replicate_col: str = "replicate",
    lower_bound: float | None = None,
) -> pd.DataFrame:
    """Summary of the ceiling's distribution, one row per surface pressure.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        The "ceilings" table: ``surface_pressure`` [bar], ``ceiling`` [Earth masses] (``inf`` =
        feasible up to the search bound) and, optionally, ``ceiling_binding`` (the constraint
        that ends feasibility: "engines", "launch_mass", "staging"; "none" if censored).
    probs : sequence of float
        Quantile levels (default 5, 25, 50, 75, 95 %).
    thresholds : sequence of float
        Masses [Earth masses] for P(ceiling < threshold); default Hippke's 10 and the paper's 11.5.
    n_boot : int
        Bootstrap resamples for the quantile intervals.
    conf_level : float
        Coverage of the bootstrap and Wilson intervals.
    rng : None, int, SeedSequence or Generator
        Bootstrap randomness (SPEC 7); one child generator per pressure, in pressure order.
    pressure_col, ceiling_col, binding_col : str
        Column names.
    parallel : callable, optional
        ``parallel(fn, tasks) -> list`` in task order (e.g. on worker processes); the
        pressures are independent tasks with their own generators, so the result does not
        depend on it.
    replicate_col : str
        Column naming each sample's independent replicate (randomized QMC). With two or more
        replicates the standard errors and intervals of the quantiles, the exceedance
        probabilities and the mean come from the spread across replicates
        (:func:`replicate_interval`) instead of the iid formulas (bootstrap, binomial,
        Wilson), which do not hold for the points of a QMC sample.
    lower_bound : float, optional
        The lower end of the ceiling search [Earth masses]: a ceiling equal to it means the
        vehicle was already infeasible there (censored below: the true ceiling is at most the
        bound). Such samples are counted in ``n_censored_below`` and ``censored_below_share``;
        they sort first, so a quantile equal to the bound reads "at most the bound".

    Returns
    -------
    pandas.DataFrame
        Per pressure: ``surface_pressure`` [bar]; ``n``; ``n_censored`` and ``censored_share``
        [-]; ``mean_uncensored``, ``std_uncensored`` (ddof = 1) and ``mean_uncensored_se``
        [Earth masses] over the uncensored samples; for each level, ``qNN`` with ``qNN_low`` and
        ``qNN_high`` [Earth masses] (``inf`` = above the search bound); for each threshold t,
        ``p_below_t``, ``p_below_t_se`` (binomial), ``p_below_t_low``, ``p_below_t_high``
        (Wilson) [-]; and ``share_<binding>`` [-] for each binding constraint. The settings are in
        ``DataFrame.attrs``.

    Notes
    -----
    How censored values enter each statistic is set out in the module docstring.
    """
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    children = np.random.default_rng(rng).spawn(len(groups))
    categories = list(BINDING_CATEGORIES)
    if binding_col in ceilings.columns:
        extra = sorted(set(ceilings[binding_col].astype(str)) - set(categories))
        categories += extra
    values = [check_values(g[ceiling_col].to_numpy(), f"ceiling at {p:g} bar")
              for p, g in groups]
    n_rep = (int(ceilings[replicate_col].nunique()) if replicate_col in ceilings.columns
             else 1)
    tasks = [(x, probs, n_boot if n_rep == 1 else 0, conf_level, child)
             for x, child in zip(values, children, strict=True)]
    intervals = (parallel or _serial)(_quantile_task, tasks)
    rows = [_spread_row(p, g, x, est, lo, hi, probs=probs, thresholds=thresholds,
                        conf_level=conf_level, n_rep=n_rep, lower_bound=lower_bound,
                        categories=categories, pressure_col=pressure_col,
                        binding_col=binding_col, replicate_col=replicate_col)
            for (p, g), x, (est, lo, hi) in zip(groups, values, intervals, strict=True)]
    out = pd.DataFrame(rows)
    n_max = int(out["n"].max()) if len(out) else 0
    out.attrs.update(
        probs=list(map(float, probs)), thresholds=list(map(float, thresholds)),
        n_boot=int(n_boot), conf_level=float(conf_level),
        replicates=n_rep,
        interval=(f"randomized QMC: Student-t intervals from the spread of the estimates "
                  f"across {n_rep} independent replicates (centred on the pooled estimate)"
                  if n_rep > 1 else
                  f"percentile bootstrap, {int(n_boot)} resamples" if n_max <= BOOTSTRAP_LIMIT
                  else "distribution-free order-statistic (binomial) interval, used above "
                  f"{BOOTSTRAP_LIMIT} samples per pressure"),
        censoring="quantiles keep +inf (reported as inf = above the search bound); "
        "mean/std over uncensored samples",
    )
    return out


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


def _quantile_task(task):
    """Quantiles of one pressure's ceilings with their interval (picklable for workers)."""
    x, probs, n_boot, conf_level, rng = task
    if n_boot == 0:  # the intervals come from elsewhere (replicates): the estimate only
        est = censored_quantile(x, probs)
        return est, np.full(est.shape, np.nan), np.full(est.shape, np.nan)
    if x.size <= BOOTSTRAP_LIMIT:
        return bootstrap_quantiles(x, probs, n_boot=n_boot, conf_level=conf_level, rng=rng)
    xs = np.sort(x)
    return (sorted_quantile(xs, probs), *order_statistic_limits(xs, probs, conf_level))


def ceiling_spread_from_histogram(
    hist,
    pressures,
    moments: dict[str, np.ndarray],
    binding: np.ndarray,
    below: np.ndarray | None = None,
    *,
    probs=DEFAULT_PROBS,
    thresholds=tuple(REFERENCE_MASSES),
    conf_level: float = 0.95,
    pressure_col: str = "surface_pressure",
) -> pd.DataFrame:
    """:func:`ceiling_spread` from merged reductions instead of the ceilings themselves.

    Parameters
    ----------
    hist : sfuq.stats.sketch.LogHistogram
        Ceilings per pressure (one group per pressure, ``+inf`` = censored) [Earth masses].
    pressures : array_like
        Surface pressure of each group [bar].
    moments : dict
        ``count``, ``mean``, ``m2`` of the uncensored ceilings per pressure [Earth masses].
    binding : numpy.ndarray, shape (k, len(BINDING_NAMES))
        Count of each binding constraint per pressure.
    below : numpy.ndarray, shape (k, len(thresholds)), optional
        Exact counts of ceilings below each threshold; default: from the histogram (within a
        bucket of the threshold).
    probs, thresholds, conf_level
        As in :func:`ceiling_spread`.

    Returns
    -------
    pandas.DataFrame
        The columns of :func:`ceiling_spread`. Quantiles and their limits are within the
        histogram's relative accuracy of the exact ones; the limits are the order-statistic
        interval of :func:`order_statistic_interval`.
    """

    pressures = np.asarray(pressures, dtype=float)
    n = hist.n
    q = hist.quantile(probs)
    rows = []
    for k, p in enumerate(pressures):
        nk = int(n[k])
        row: dict[str, float] = {pressure_col: float(p), "n": nk,
                                 "n_censored": int(hist.n_inf[k])}
        row["censored_share"] = hist.n_inf[k] / nk if nk else math.nan
        c = int(moments["count"][k])
        row["mean_uncensored"] = float(moments["mean"][k]) if c else math.nan
        row["std_uncensored"] = (math.sqrt(moments["m2"][k] / (c - 1)) if c > 1 else math.nan)
        row["mean_uncensored_se"] = (row["std_uncensored"] / math.sqrt(c) if c > 1
                                     else math.nan)
        for i, level in enumerate(probs):
            name = quantile_column(level)
            row[name] = float(q[k, i])
            if 0.0 < level < 1.0 and nk:
                lo, hi = order_statistic_interval(nk, float(level), conf_level)
                ranks = np.array([[lo - 1, min(hi, nk) - 1]])
                vals = hist.rank_value(np.repeat(ranks, hist.n_groups, axis=0))[k]
                row[f"{name}_low"] = float(vals[0])
                row[f"{name}_high"] = float(vals[1]) if hi <= nk else math.inf
            else:
                row[f"{name}_low"] = row[f"{name}_high"] = float(q[k, i])
        for j, t in enumerate(thresholds):
            if below is not None:
                kb = int(below[k, j])
            else:
                lo_edge, hi_edge = hist.bucket_edges()
                sel = (hist.group == k) & (hi_edge < t)
                kb = int(hist.count[sel].sum())
            bp = binomial_proportion(kb, nk, conf_level=conf_level)
            name = threshold_column(t)
            row[name] = float(bp["p"])
            row[f"{name}_se"] = float(bp["se"])
            row[f"{name}_low"] = float(bp["low"])
            row[f"{name}_high"] = float(bp["high"])
        counts = np.asarray(binding[k], dtype=float)
        for c_name in BINDING_CATEGORIES:
            idx = list(BINDING_NAMES).index(c_name)
            row[f"share_{c_name}"] = counts[idx] / nk if nk else math.nan
        rows.append(row)
    out = pd.DataFrame(rows)
    out.attrs.update(
        probs=list(map(float, probs)), thresholds=list(map(float, thresholds)),
        conf_level=float(conf_level),
        interval="distribution-free order-statistic (binomial) interval on the sketched "
        "order statistics",
        censoring="quantiles keep +inf (reported as inf = above the search bound); "
        "mean/std over uncensored samples",
    )
    return out


def histogram_frame(hist, pressures, pressure_col: str = "surface_pressure",
                    ceiling_col: str = "ceiling") -> pd.DataFrame:
    """The ceilings of a histogram as weighted rows (one per occupied bucket at its
    representative value, plus the censored count at ``inf``), for the figures."""
    pressures = np.asarray(pressures, dtype=float)
    reps = hist.representatives()
    df = pd.DataFrame({pressure_col: pressures[hist.group], ceiling_col: reps,
                       "weight": hist.count.astype(float)})
    inf = pd.DataFrame({pressure_col: pressures, ceiling_col: np.inf,
                        "weight": hist.n_inf.astype(float)})
    return pd.concat([df, inf[inf["weight"] > 0]], ignore_index=True)


def _pressure_colours(pressures):
    import seaborn as sns

    return dict(zip(pressures, sns.color_palette("viridis", len(pressures)), strict=True))


def _mark_references(ax, marks) -> None:
    styles = ["--", ":", "-."]
    for i, (m, label) in enumerate(sorted(marks.items())):
        ax.axvline(m, color="0.25", ls=styles[i % len(styles)], lw=1.2, label=label)


def plot_ceiling_distribution(
    ceilings: pd.DataFrame,
    *,
    marks: dict[float, str] | None = None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
) -> Figure:
    """Histogram with kernel density estimate of the ceiling, one colour per surface pressure.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        ``surface_pressure`` [bar] and ``ceiling`` [Earth masses].
    marks : dict, optional
        Reference masses [Earth masses] to mark, with labels; default :data:`REFERENCE_MASSES`.
    pressure_col, ceiling_col : str
        Column names.

    Returns
    -------
    matplotlib.figure.Figure
        Density of the uncensored ceilings (each pressure normalized to its own uncensored
        samples); the legend gives each pressure's censored share. A pressure whose ceiling is
        the same in every sample (a degenerate distribution, e.g. fixed priors) is drawn as a
        vertical line at that value.
    """
    import seaborn as sns
    from matplotlib.figure import Figure

    marks = REFERENCE_MASSES if marks is None else marks
    fig = Figure(figsize=(7.5, 4.5))
    margins(fig, left=0.8, right=0.2, bottom=0.6, top=0.4)
    ax = fig.subplots()
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    colours = _pressure_colours([p for p, _ in groups])
    n_point_masses = 0
    for k, (p, g) in enumerate(groups):
        x = g[ceiling_col].to_numpy(dtype=float)
        w = g["weight"].to_numpy(dtype=float) if "weight" in g else np.ones(x.size)
        finite = np.isfinite(x)
        fin, wfin = x[finite], w[finite]
        total = w.sum()
        label = (f"{p:g} bar (n = {total:.0f}, "
                 f"{(w[np.isposinf(x)].sum() / total if total else 0):.0%} censored)")
        if fin.size == 0:
            ax.plot([], [], color=colours[p], label=label + ", all censored")
            continue
        if np.ptp(fin) == 0:  # a point mass: no density to draw
            ax.axvline(fin[0], color=colours[p], lw=2.5, ls=("-", "--", "-.", ":")[k % 4],
                       label=f"{label}: all at {fin[0]:.4g}")
            n_point_masses += 1
            continue
        sns.histplot(
            x=fin, weights=None if "weight" not in g else wfin, stat="density", kde=False,
            element="step", fill=False, color=colours[p], label=label, ax=ax,
            bins="auto" if "weight" not in g else 60,
        )
        curve = density_curve(fin, wfin)  # weights: a large run's histogram counts
        if curve is not None:
            line, = ax.plot(*curve, color=colours[p], lw=2)
            line.sticky_edges.y[:] = (0, np.inf)
    _mark_references(ax, marks)
    ax.set_xlabel("ceiling: smallest infeasible planet mass [Earth masses]")
    if n_point_masses == len(groups):
        ax.set_ylabel("degenerate distribution (all samples equal)")
        ax.set_yticks([])
    else:
        ax.set_ylabel("probability density [1 / Earth mass]")
    ax.set_title("Spread of the spacefaring ceiling (uncensored samples)")
    ax.legend(fontsize="small", title="surface pressure")
    return fig


DENSITY_POINTS = 200
"""Points of a kernel density curve (:func:`density_curve`)."""

DENSITY_BINS = 2000
"""Above this many ceilings a density curve is the kernel estimate of their histogram on as
many equal bins (each bin's weight at its centre): a bin is then much narrower than the
kernel's bandwidth, and the cost of a curve does not grow with the number of samples."""

CHOICE_COLOURS = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown", "tab:olive"]
"""Colours of the values of a model choice in the per-choice figures (all samples: grey)."""


def _weighted(g: pd.DataFrame, ceiling_col: str) -> tuple[np.ndarray, np.ndarray]:
    """(ceilings, weights) of the rows ``g`` (weights 1 without a ``weight`` column)."""
    x = g[ceiling_col].to_numpy(dtype=float)
    w = g["weight"].to_numpy(dtype=float) if "weight" in g else np.ones(x.size)
    return x, w


def density_curve(x, w=None, *, points: int = DENSITY_POINTS
                  ) -> tuple[np.ndarray, np.ndarray] | None:
    """A Gaussian kernel density estimate of the finite values ``x`` [Earth masses] (the
    others, with their weights, are left out), each counted ``w`` times (default once;
    frequency weights, as the counts of a histogram's buckets), with Scott's bandwidth
    h = s n^(-1/5) (n the total count, s the values' standard deviation with n - 1): with unit
    weights :class:`scipy.stats.gaussian_kde`'s default estimate.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
        ``points`` masses [Earth masses] from three bandwidths below the smallest value to
        three above the largest, and the density there [1 / Earth mass], which integrates to
        1 over the masses up to the kernels' tails beyond three bandwidths. None with fewer
        than three values or all of them equal (no density). Above :data:`DENSITY_BINS`
        values, the estimate of their histogram on as many equal bins (each bin's count at its
        centre), with the bandwidth of the values themselves.
    """
    x = np.asarray(x, dtype=float)
    w = np.ones(x.size) if w is None else np.asarray(w, dtype=float)
    finite = np.isfinite(x)
    if not finite.all():  # the non-finite values and their weights are left out
        x, w = x[finite], w[finite]
    n = float(w.sum())
    if x.size < 3 or np.ptp(x) == 0 or n < 3:
        return None
    mean = float(w @ x) / n
    h = math.sqrt(float(w @ (x - mean) ** 2) / (n - 1.0)) * n ** -0.2
    grid = np.linspace(x.min() - 3.0 * h, x.max() + 3.0 * h, points)
    if x.size > DENSITY_BINS:
        counts, edges = np.histogram(x, bins=DENSITY_BINS, weights=w)
        keep = counts > 0
        x, w = (0.5 * (edges[:-1] + edges[1:]))[keep], counts[keep]
    z = (grid[:, None] - x[None, :]) / h
    return grid, np.exp(-0.5 * z * z) @ w / (n * h * math.sqrt(2.0 * math.pi))


def _choice_groups(splits) -> list[tuple[str, list[tuple[str, str, int]]]]:
    """The splits of :func:`ecdf_splits` grouped by choice, in order: ``(key, [(value, code
    column, code), ...])``."""
    out: dict[str, list] = {}
    for label, col, code in splits:
        key, _, value = label.partition(" = ")
        out.setdefault(key, []).append((value, col, code))
    return list(out.items())


DISTRIBUTION_BINS = 40
"""Most bins of a panel's histograms in :func:`plot_ceiling_distribution_by_model` (numpy's
"auto" rule on all the panel's samples, at most this many; equal bins for weighted rows)."""


def _panel_edges(g: pd.DataFrame, ceiling_col: str) -> np.ndarray | None:
    """The bin edges [Earth masses] of the histograms of one panel: from its finite ceilings,
    common to the curves so that the steps compare; None without two distinct values."""
    x, _ = _weighted(g, ceiling_col)
    x = x[np.isfinite(x)]
    if x.size < 2 or np.ptp(x) == 0:
        return None
    if "weight" not in g:
        edges = np.histogram_bin_edges(x, bins="auto")
        if edges.size - 1 <= DISTRIBUTION_BINS:
            return edges
    return np.linspace(x.min(), x.max(), DISTRIBUTION_BINS + 1)


def _density_panel(ax, curves, edges) -> None:
    """Draw the curves ``(label, colour, ceilings, weights, line width, histogram)`` of one
    panel of :func:`plot_ceiling_distribution_by_model`, each labelled with its samples and
    censored share; the density line's ``gid`` is ``density:<label>``, the histogram's
    ``histogram:<label>``."""
    for label, colour, x, w, lw, steps in curves:
        total = float(w.sum())
        fin = np.isfinite(x)
        text = (f"{label} (n = {total:.0f}, "
                f"{(w[~fin].sum() / total if total else 0.0):.0%} censored)")
        if not fin.any():
            ax.plot([], [], color=colour, lw=lw,
                    label=text + (": all censored" if total else ": no sample"))
            continue
        if np.ptp(x[fin]) == 0:  # a point mass: no density to draw
            ax.axvline(x[fin][0], color=colour, lw=lw, gid=f"density:{label}",
                       label=f"{text}: all at {x[fin][0]:.4g}")
            continue
        if steps and edges is not None:
            h, _ = np.histogram(x[fin], bins=edges, weights=w[fin], density=True)
            ax.stairs(h, edges, color=colour, lw=0.8, alpha=0.6, gid=f"histogram:{label}")
        d = density_curve(x[fin], w[fin])
        if d is None:
            ax.plot([], [], color=colour, lw=lw, label=text + ": too few for a density")
        else:
            ax.plot(*d, color=colour, lw=lw, label=text, gid=f"density:{label}")


def plot_ceiling_distribution_by_model(
    ceilings: pd.DataFrame,
    splits: list[tuple[str, str, int]],
    *,
    by_choice: dict[str, pd.DataFrame] | None = None,
    marks: dict[float, str] | None = None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
) -> Figure:
    """The density of the ceiling among the samples of each value of each uncertain model
    choice: one panel per surface pressure (a row of at most three panels, and rows per
    choice), in each a histogram (thin steps, on the panel's common bins) and a kernel density
    (:func:`density_curve`) per value in a colour of its own, beside the density of all
    samples (grey, thick), each normalized to its own uncensored samples; the published
    ceilings are marked.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        ``surface_pressure`` [bar] and ``ceiling`` [Earth masses] of all samples, optionally
        ``weight`` (rows of a histogram, :func:`histogram_frame`) and the code columns.
    splits : list of (str, str, int)
        ``(label, code column, code)`` of each value of each uncertain choice
        (:func:`ecdf_splits`).
    by_choice : dict, optional
        The ceilings of each value, keyed ``<code column>.<code>`` (weighted rows of that
        value's histogram, :func:`ecdf_inputs`); default the rows of ``ceilings`` whose code
        column holds the code.
    marks : dict, optional
        Reference masses [Earth masses] to mark; default :data:`REFERENCE_MASSES`.
    pressure_col, ceiling_col : str
        Column names.

    Returns
    -------
    matplotlib.figure.Figure
        The legend under each panel gives each curve's samples and censored share (a
        censored ceiling, above the search bound, is in no density); a curve whose ceilings
        at a pressure are all equal is a vertical line at that value.
    """
    from matplotlib.figure import Figure

    marks = REFERENCE_MASSES if marks is None else marks
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    choices = _choice_groups(splits) or [("", [])]
    ncols = min(3, max(1, len(groups)))
    per_choice = max(1, math.ceil(len(groups) / ncols))
    nrows = per_choice * len(choices)
    n_values = max(len(v) for _, v in choices)
    panel_w, panel_h, gap = 3.7, 2.6, 0.6  # [inch]
    legend_h = 0.95 + 0.19 * (1 + n_values + len(marks))  # tick labels, x label, legend
    fig = Figure(figsize=(0.8 + ncols * panel_w + (ncols - 1) * gap + 0.2,
                          0.8 + nrows * (panel_h + legend_h)))
    margins(fig, left=0.8, right=0.2, bottom=legend_h, top=0.8, wspace=gap / panel_w,
            hspace=legend_h / panel_h)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    styles = ["--", ":", "-."]
    for r, (key, values) in enumerate(choices):
        for k, (p, g) in enumerate(groups):
            ax = axes[r * per_choice + k // ncols, k % ncols]
            x_all, w_all = _weighted(g, ceiling_col)
            curves = [("all samples", "0.55", x_all, w_all, 2.6, False)]
            for j, (value, col, code) in enumerate(values):
                if by_choice is None:
                    part = g[g[col] == code] if col in g else g.iloc[:0]
                else:
                    part = by_choice.get(f"{col}.{code}", g.iloc[:0])
                    part = part[part[pressure_col] == p]
                curves.append((value, CHOICE_COLOURS[j % len(CHOICE_COLOURS)],
                               *_weighted(part, ceiling_col), 1.6, True))
            _density_panel(ax, curves, _panel_edges(g, ceiling_col))
            for i, (m, mark) in enumerate(sorted(marks.items())):
                ax.axvline(m, color="0.2", ls=styles[i % len(styles)], lw=1.0, label=mark)
            ax.set_ylim(bottom=0)
            ax.set_title(f"{p:g} bar" + (f", by {key}" if key else ""), fontsize="medium")
            ax.set_xlabel("ceiling [Earth masses]")
            if k % ncols == 0:
                ax.set_ylabel("density [1 / Earth mass]")
            # under the tick labels and the axis label
            ax.legend(fontsize="x-small", loc="upper center", borderaxespad=0.0,
                      bbox_to_anchor=(0.5, -0.62 / panel_h), title=key or None,
                      title_fontsize="x-small")
        for k in range(len(groups), per_choice * ncols):
            axes[r * per_choice + k // ncols, k % ncols].set_visible(False)
    fig.suptitle("Spread of the ceiling per model choice (uncensored samples)")
    return fig


def plot_ceiling_shift(rows: pd.DataFrame, pressure: float,
                       band: tuple[float, float, float] | None = None) -> Figure:
    """The one-at-a-time moves from the paper's values to the priors' medians (rows of the
    ``ceiling_shift`` table at one pressure [bar]): per step the ceiling after the moves so far
    (filled, joined) and with that parameter moved alone (open) [Earth masses], and the sampled
    ceilings' 5, 50 and 95% quantiles ``band`` (the 90% range shaded, the median dashed)."""
    from matplotlib.figure import Figure

    rows = rows.reset_index(drop=True)
    labels = _shift_labels(rows)
    y = np.arange(len(rows))
    fig = Figure(figsize=(7.5, 1.4 + 0.42 * len(rows)))
    margins(fig, left=2.9, right=0.2, bottom=0.6, top=0.4)
    ax = fig.subplots()
    if band is not None and all(math.isfinite(v) for v in band):
        ax.axvspan(band[0], band[2], color="tab:blue", alpha=0.12,
                   label="sampled ceilings: 90% range")
        ax.axvline(band[1], color="tab:blue", ls="--", lw=1.2, label="sampled median")
    after = rows["ceiling_after_moves"].to_numpy(dtype=float)
    alone = rows["ceiling_moved_alone"].to_numpy(dtype=float)
    ax.plot(after, y, "-o", color="black", lw=1.2, ms=6, label="after the moves so far")
    ax.plot(alone[1:], y[1:], "o", mfc="none", color="tab:red", ms=7, label="moved alone")
    ax.set_yticks(y, labels, fontsize="small")
    ax.invert_yaxis()
    ax.set_xlabel("ceiling [Earth masses]")
    ax.set_title(f"Where the priors sit, {fmt(pressure)} bar")
    ax.legend(fontsize="x-small", loc="lower left")
    return fig


def _shift_labels(rows: pd.DataFrame) -> list[str]:
    """The y labels of a shift figure: each move's parameter with its paper's value, its
    priors' median and its unit (``paper's values`` for the first row)."""
    return ["paper's values" if not isinstance(n, str) or not n else
            f"{n}: {fmt(a)} to {fmt(b)}" + ("" if u in ("-", "") else f" {u}")
            for n, a, b, u in zip(rows["parameter"], rows["paper_value"],
                                  rows["prior_median"], rows["unit"].fillna(""), strict=True)]


def plot_ceiling_shift_by_model(rows: pd.DataFrame, pressure: float,
                                bands: dict | None = None) -> Figure:
    """The one-at-a-time moves under each model choice (rows of ``ceiling_shift_by_model`` at
    one pressure [bar]): per choice, the ceiling after the moves so far (filled, joined) and
    moved alone (open) [Earth masses] in the choice's colour, and its sampled ceilings' median
    (dashed) and 5-95% range (a bar above the steps) from ``bands`` ({(choice, code): (q05,
    q50, q95)})."""
    from matplotlib.figure import Figure

    groups = list(rows.groupby(["choice", "model_code", "model_value"], sort=False))
    first = groups[0][1].reset_index(drop=True)
    labels = _shift_labels(first)
    y = np.arange(len(first))
    height, bottom, top = 2.4 + 0.42 * len(first), 1.2, 0.4  # [inch]
    fig = Figure(figsize=(7.5, height))
    margins(fig, left=2.9, right=0.2, bottom=bottom, top=top)
    ax = fig.subplots()
    colours = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:brown"]
    for i, ((key, code, value), g) in enumerate(groups):
        col = colours[i % len(colours)]
        g = g.reset_index(drop=True)
        after = g["ceiling_after_moves"].to_numpy(dtype=float)
        alone = g["ceiling_moved_alone"].to_numpy(dtype=float)
        ax.plot(after, y, "-o", color=col, lw=1.2, ms=5, label=f"{key} = {value}")
        ax.plot(alone[1:], y[1:], "o", mfc="none", color=col, ms=7)
        band = (bands or {}).get((key, int(code)))
        if band is not None and all(math.isfinite(float(v)) for v in band):
            ax.axvline(float(band[1]), color=col, ls="--", lw=1.0)
            ax.plot([band[0], band[2]], [-0.8 - 0.25 * i] * 2, color=col, lw=4, alpha=0.5,
                    solid_capstyle="butt")
    ax.set_yticks(y, labels, fontsize="small")
    ax.set_ylim(len(first) - 0.5, -1.0 - 0.25 * len(groups))
    ax.set_xlabel("ceiling [Earth masses]")
    ax.set_title(f"Where the priors sit under each model choice, {fmt(pressure)} bar")
    from matplotlib.lines import Line2D

    handles = ax.get_legend_handles_labels()[0]
    handles += [Line2D([], [], color="0.4", ls="none", marker="o", mfc="none", ms=7,
                       label="moved alone"),
                Line2D([], [], color="0.4", ls="--", lw=1.0, label="sampled median"),
                Line2D([], [], color="0.4", lw=4, alpha=0.5, label="sampled 5-95% (top)")]
    ax.legend(handles=handles, fontsize="x-small", loc="upper center", ncol=3,
              # 0.6 inch under the axes, below the tick labels and the axis label
              bbox_to_anchor=(0.5, -0.6 / (height - bottom - top)), borderaxespad=0.0)
    return fig


def plot_ceiling_ecdf(
    ceilings: pd.DataFrame,
    *,
    marks: dict[float, str] | None = None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
    splits: list[tuple[str, str, int]] | None = None,
    by_choice: dict[str, pd.DataFrame] | None = None,
) -> Figure:
    """Empirical distribution function of the ceiling, one line per surface pressure.

    Censored samples count in the denominator but never step the curve, so each line ends at
    1 - censored share: the gap to 1 is the probability that the ceiling lies above the search
    bound. With ``splits`` each pressure also gets a thinner line per model choice, the ECDF of
    the samples that drew it (its own censored share in its own denominator), in the
    pressure's colour with one line style per choice; the published ceilings are then solid
    vertical lines in colours of their own, and three legends say which line is which
    (pressures, model choices, published ceilings).

    Parameters
    ----------
    ceilings : pandas.DataFrame
        ``surface_pressure`` [bar] and ``ceiling`` [Earth masses].
    marks : dict, optional
        Reference masses [Earth masses] to mark; default :data:`REFERENCE_MASSES`.
    pressure_col, ceiling_col : str
        Column names.
    splits : list of (str, str, int), optional
        ``(label, code column, code)`` of each model choice (:func:`ecdf_splits`).
    by_choice : dict, optional
        The ceilings of each model choice, keyed ``<code column>.<code>`` (e.g. weighted rows
        of that choice's histogram, :func:`ecdf_inputs`); default the rows of ``ceilings``
        whose code column holds the code.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    marks = REFERENCE_MASSES if marks is None else marks
    # the choices' legend goes right of the axes, which keep their size
    fig = Figure(figsize=(7.5 + 2.0 * bool(splits), 4.5))
    margins(fig, left=0.8, right=0.2 + 2.0 * bool(splits), bottom=0.6, top=0.4)
    ax = fig.subplots()
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    colours = _pressure_colours([p for p, _ in groups])
    for p, g in groups:
        _ecdf_step(ax, g, ceiling_col, color=colours[p], lw=2, label=f"{p:g} bar")
        for j, (_, column, code) in enumerate(splits or ()):
            if by_choice is None:
                part = g[g[column] == code]
            else:
                part = by_choice.get(f"{column}.{code}", g.iloc[:0])
                part = part[part[pressure_col] == p]
            if len(part):
                _ecdf_step(ax, part, ceiling_col, color=colours[p], lw=1.1,
                           ls=_SPLIT_STYLES[j % len(_SPLIT_STYLES)])
    if not splits:
        _mark_references(ax, marks)
    else:  # the published ceilings in their own colours, apart from the choices' styles
        for i, (m, label) in enumerate(sorted(marks.items())):
            ax.axvline(m, color=_REFERENCE_COLOURS[i % len(_REFERENCE_COLOURS)], ls="-",
                       lw=1.0, alpha=0.85, label=label)
    ax.axhline(0.5, color="0.7", lw=0.8)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("planet mass M [Earth masses]")
    ax.set_ylabel("P(ceiling ≤ M) [-]")
    ax.set_title("Cumulative distribution of the ceiling")
    if not splits:
        ax.legend(fontsize="small", title="surface pressure")
        return fig
    from matplotlib.lines import Line2D

    handles, labels = ax.get_legend_handles_labels()
    refs = {label for label in marks.values()}
    curves = [(h, lb) for h, lb in zip(handles, labels, strict=True) if lb not in refs]
    marked = [(h, lb) for h, lb in zip(handles, labels, strict=True) if lb in refs]
    first = ax.legend(*zip(*curves, strict=True), fontsize="small", loc="upper left",
                      title="surface pressure\n(thick: all samples)", title_fontsize="small",
                      bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    ax.add_artist(first)
    proxies = [Line2D([], [], color="0.35", lw=1.1, ls=_SPLIT_STYLES[j % len(_SPLIT_STYLES)],
                      label=label) for j, (label, _, _) in enumerate(splits)]
    second = ax.legend(handles=proxies, fontsize="small", loc="center left",
                       title="model choice (thin lines,\nin each pressure's colour)",
                       title_fontsize="small", bbox_to_anchor=(1.01, 0.5), borderaxespad=0.0)
    ax.add_artist(second)
    ax.legend(*zip(*marked, strict=True), fontsize="small", loc="lower left",
              title="published ceilings\n(vertical lines)", title_fontsize="small",
              bbox_to_anchor=(1.01, 0.0), borderaxespad=0.0)
    return fig


_SPLIT_STYLES = ["--", ":", "-.", (0, (6, 2, 1, 2, 1, 2))]
"""Line styles of the model choices' curves in :func:`plot_ceiling_ecdf` (the published
ceilings are then solid vertical lines in :data:`_REFERENCE_COLOURS`)."""

_REFERENCE_COLOURS = ["tab:red", "tab:orange", "tab:pink"]
"""Colours of the published ceilings' vertical lines in :func:`plot_ceiling_ecdf` when it
draws the model choices' curves (the pressures use viridis, the choices their styles)."""


def _ecdf_step(ax, g: pd.DataFrame, ceiling_col: str, **style) -> None:
    """One ECDF of the ceilings of ``g`` (weighted by its ``weight`` column when present;
    censored values count in the denominator only)."""
    order = np.argsort(g[ceiling_col].to_numpy(dtype=float), kind="stable")
    x = g[ceiling_col].to_numpy(dtype=float)[order]
    w = (g["weight"].to_numpy(dtype=float)[order] if "weight" in g else np.ones(x.size))
    finite = np.isfinite(x)
    fin = x[finite]
    y = np.cumsum(w[finite]) / w.sum()
    ax.step(np.r_[fin[:1], fin], np.r_[0.0, y], where="post", **style)


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _spread_sketch(state, k: int):
    """``sketch(probs, level) -> (estimate, low, high)`` of the ceilings at pressure index
    ``k`` of a merged state known as a histogram."""

    def sketch(probs, level):
        t = ceiling_spread_from_histogram(state["hist"], state["pressures"], state["moments"],
                                          state["binding"], state["below"], probs=probs,
                                          thresholds=(), conf_level=level)
        row = t.iloc[k]
        names = [quantile_column(p) for p in probs]
        return (np.array([row[n] for n in names]), np.array([row[f"{n}_low"] for n in names]),
                np.array([row[f"{n}_high"] for n in names]))

    return sketch


def _mover_quantiles(ta, tb) -> pd.DataFrame:
    """Quantile differences from two studies' spread rows, each with its own interval."""
    rows = []
    for q in PROBS:
        n = quantile_column(q)
        d, lo, hi = mover_difference(ta[n], ta[f"{n}_low"], ta[f"{n}_high"], tb[n],
                                     tb[f"{n}_low"], tb[f"{n}_high"])
        if np.isposinf(ta[n]) and np.isposinf(tb[n]):
            d = math.nan
        rows.append({"q": q, "a": ta[n], "b": tb[n], "difference": d, "low": lo, "high": hi,
                     "method": "MOVER (Zou and Donner 2008) on each study's own quantile "
                     "interval (replicate Student-t intervals for randomized QMC runs)"})
    return pd.DataFrame(rows)


def _ceiling_values(state, k: int):
    if "values" not in state:
        return None
    return np.asarray(state["values"])[np.asarray(state["groups"]) == k]


def _probability_difference(ta, tb, key: str, replicated: bool, cl: float):
    """(difference record, method) of P(ceiling < threshold) between two spread rows."""
    if replicated:
        diff, lo, hi = mover_difference(ta[key], ta[f"{key}_low"], ta[f"{key}_high"], tb[key],
                                        tb[f"{key}_low"], tb[f"{key}_high"])
        return ({"a": float(ta[key]), "b": float(tb[key]), "difference": diff,
                 "se": math.hypot(ta[f"{key}_se"], tb[f"{key}_se"]),
                 "low": max(-1.0, lo), "high": min(1.0, hi)},
                "MOVER on each study's replicate Student-t interval (Zou and Donner 2008)")
    k_a, k_b = round(ta[key] * ta["n"]), round(tb[key] * tb["n"])
    return (proportion_difference(k_a, int(ta["n"]), k_b, int(tb["n"]), conf_level=cl),
            "Newcombe's hybrid score interval (the Wilson limits of each proportion combined; "
            "valid at 0 and 1)")


def _difference_rows(have, tables, pressures, opts, rng):
    """The quantile and probability rows of the comparison, and the methods used."""
    base = have[0]
    cl = opts["conf_level"]
    rows, prob_rows = [], []
    methods, prob_methods = set(), set()
    gens = iter(rng.spawn(len(pressures) * len(have)))
    for p in pressures:
        idx = {s.label: int(np.flatnonzero(np.asarray(s.states["spread"]["pressures"],
                                                      dtype=float) == p)[0]) for s in have}
        a_vals = _ceiling_values(base.states["spread"], idx[base.label])
        ta = tables[base.label].set_index("surface_pressure").loc[p]
        for other in have[1:]:
            tb = tables[other.label].set_index("surface_pressure").loc[p]
            replicated = any(tables[x.label].attrs.get("replicates", 1) > 1
                             for x in (base, other))
            if replicated:  # QMC replicates: combine the intervals the studies' reports give
                d = _mover_quantiles(ta, tb)
            else:
                b_vals = _ceiling_values(other.states["spread"], idx[other.label])
                d = quantile_difference(
                    a_vals, b_vals, PROBS, n_boot=opts["n_boot"], conf_level=cl,
                    rng=next(gens),
                    a_sketch=_spread_sketch(base.states["spread"], idx[base.label]),
                    b_sketch=_spread_sketch(other.states["spread"], idx[other.label]))
            methods.add(d["method"].iloc[0])
            for r in d.itertuples(index=False):
                rows.append({"surface_pressure": p, "quantile": r.q, base.label: r.a,
                             "study": other.label, "value": r.b, "difference": r.difference,
                             "low": r.low, "high": r.high})
            for t in (10.0, 11.5):
                pd_, method = _probability_difference(ta, tb, f"p_below_{t:g}", replicated, cl)
                prob_methods.add(method)
                prob_rows.append({"surface_pressure": p, "threshold": t, base.label: pd_["a"],
                                  "study": other.label, "value": pd_["b"],
                                  "difference": pd_["difference"], "se": pd_["se"],
                                  "low": pd_["low"], "high": pd_["high"]})
    return pd.DataFrame(rows), pd.DataFrame(prob_rows), methods, prob_methods


def _interval_texts(low, high) -> list[str]:
    return [f"{fmt(a)} - {fmt(b)}" for a, b in zip(low, high, strict=True)]


def _write_differences(rep, base: str, q, pr, methods, prob_methods, cl: float) -> None:
    """The quantile and probability tables of the comparison."""
    rep.para(
        f"Quantiles of the ceiling [Earth masses] per shared surface pressure [bar], "
        f"{base} (the baseline) beside each other study, with the difference (study - "
        f"baseline) and a {100 * cl:g}% interval for it: " + "; ".join(sorted(methods))
        + ". A quantile reported as inf lies above the search bound; the difference of two "
        "such quantiles is undefined ('-'). The intervals treat the studies as independent; "
        "studies sharing a seed and sampler are positively correlated, which makes them "
        "conservative.")
    shown = pd.DataFrame({
        "pressure [bar]": q["surface_pressure"], "quantile": [f"q{round(100 * v):02d}"
                                                              for v in q["quantile"]],
        f"{base} [M_E]": q[base], "study": q["study"], "value [M_E]": q["value"],
        "difference [M_E]": q["difference"],
        f"{100 * cl:g}% interval": _interval_texts(q["low"], q["high"])})
    rep.table("ceiling_quantiles", q, "Ceiling quantiles side by side with the difference to "
              "the baseline and its interval.", shown=shown)
    rep.para(
        "P(ceiling < 10 Earth masses) (Hippke's 2018 limit) and P(ceiling < 11.5) (the paper's "
        "deterministic ceiling) per shared pressure, with the difference (study - baseline), "
        f"its standard error sqrt(se_a^2 + se_b^2) and a {100 * cl:g}% interval for it: "
        + "; ".join(sorted(prob_methods)) + ".")
    shown = pd.DataFrame({
        "pressure [bar]": pr["surface_pressure"],
        "P(ceiling <)": [f"{t:g} M_E" for t in pr["threshold"]],
        base: pr[base], "study": pr["study"], "value": pr["value"],
        "difference": pr["difference"],
        f"{100 * cl:g}% interval": _interval_texts(pr["low"], pr["high"])})
    rep.table("ceiling_probabilities", pr, "P(ceiling < 10) and P(ceiling < 11.5) side by "
              "side.", shown=shown)


def _shared_pressures_of(ctx, have) -> list[float]:
    """The pressures every study's ceiling run has; the others go to ``ctx.left_out``."""
    pressures = shared_values([s.states["spread"]["pressures"] for s in have])
    for s in have:
        extra = sorted(set(map(float, s.states["spread"]["pressures"])) - set(pressures))
        if extra:
            ctx.left_out.append(f"{s.label}: ceilings at {', '.join(fmt(p) for p in extra)} "
                                "bar (not in every study)")
    return pressures


def compare_spread(ctx) -> bool:
    """The comparison of the ceiling spreads (:meth:`Spread.compare`): quantiles and
    P(ceiling < 10, 11.5) per shared pressure with the differences to the baseline and their
    intervals, and the distribution functions overlaid."""
    studies, opts, rep = ctx.studies, ctx.opts, ctx.rep
    have = ctx.holding("spread")
    rep.heading("Ceiling")
    if len(have) < 2:
        rep.para("Fewer than two studies hold a `ceiling` run: the ceilings are not compared.")
        if have or any("spread" in s.errors for s in studies):
            ctx.left_out.append("the ceiling spread (a `ceiling` run in only "
                                + ", ".join(s.label for s in have) + ")" if have else
                                "the ceiling spread (no study holds a usable `ceiling` run)")
        return False
    for s in studies:
        if s not in have:
            ctx.left_out.append(f"{s.label}: no `ceiling` run" + (
                f" ({s.errors['spread']})" if "spread" in s.errors else ""))
    pressures = _shared_pressures_of(ctx, have)
    if not pressures:
        rep.para("The studies share no surface pressure of their `ceiling` runs.")
        return False
    # the quantile intervals of these tables are read only when a study has QMC replicates
    # (combined by MOVER); otherwise the differences take their own bootstrap below, and the
    # tables' percentile bootstrap would be thrown away (n_boot 0)
    any_replicates = any(s.states["spread"].get("rep") is not None for s in have)
    n_boot = opts["n_boot"] if any_replicates else 0
    tables = {s.label: Spread().spread_table(s.states["spread"], dict(opts, n_boot=n_boot),
                                             ctx.rng.spawn(1)[0])
              for s in have}
    q, pr, methods, prob_methods = _difference_rows(have, tables, pressures, opts, ctx.rng)
    _write_differences(rep, have[0].label, q, pr, methods, prob_methods, opts["conf_level"])
    data = {}
    for s in have:
        st = s.states["spread"]
        t = Spread().table_of(st)
        data[s.label] = t if t is not None else histogram_frame(st["hist"], st["pressures"])
    rep.figure("ceiling_ecdf_overlay", plot_ecdf_overlay, (data, pressures),
               "Empirical distribution functions of the ceiling, one line per study, one panel "
               "per shared pressure (a line ending below 1 has censored samples).")
    ctx.summary.extend(_compare_summary(studies[0].label, q, pr, opts["conf_level"]))
    _compare_by_model(ctx, have, pressures)
    return True


def study_spread_by_model(study, opts: dict) -> pd.DataFrame | None:
    """The table ``ceiling_spread_by_model`` of a study's own report: :func:`spread_by_model`
    of its stored ceilings with the generator its report gives it
    (:func:`spread_by_model_rng`), or
    :meth:`Spread.spread_by_model` of its histograms; None without a split. ``opts``:
    ``n_boot`` and ``conf_level``."""
    state, info = study.states["spread"], study.info("ceiling")
    data = Spread.table_of(state)
    if data is not None and model_columns(info):
        t = spread_by_model(data, info, n_boot=opts["n_boot"], conf_level=opts["conf_level"],
                            rng=spread_by_model_rng(study.report_rng(Spread), state),
                            lower_bound=state.get("lower_bound"))
    elif data is None and state.get("by_model"):
        t = Spread().spread_by_model(state, info, opts["conf_level"])
    else:
        return None
    return t if len(t) else None


def _compare_by_model(ctx, have, pressures) -> bool:
    """The ceiling spread per model choice (``ceiling_spread_by_model`` of each study's
    report) at the shared pressures, side by side (part of :func:`compare_spread`)."""
    tables = {}
    for s in have:
        t = study_spread_by_model(s, ctx.opts)
        tables[s.label] = None if t is None else t[t["surface_pressure"].isin(pressures)]
    qs = [c for c in ("q05", "q50", "q95") if all(
        t is None or c in t for t in tables.values())]
    ps = [c for c in ("p_below_10", "p_below_11.5") if all(
        t is None or c in t for t in tables.values())]
    ests = [qs[len(qs) // 2], *(c for c in qs if c != qs[len(qs) // 2]), *ps] if qs else ps
    return compare_by_model(
        ctx, tables, name="ceiling_spread_by_model_comparison", what="the ceiling spread",
        keys=["surface_pressure"],
        values=["n", "censored_share", "mean_uncensored",
                *(f"{c}{x}" for c in ests for x in ("", "_low", "_high"))],
        differences=ests, movers=tuple((c, f"{c}_low", f"{c}_high") for c in ests),
        shown=[c for c in ests if c != "p_below_11.5"],
        intro="Per surface pressure [bar]: the quantiles of the ceiling [Earth masses] with "
              "their limits and P(ceiling < 10) and P(ceiling < 11.5) [-] with their Wilson "
              "(or replicate) limits, `n` the choice's samples (inf = above the search bound, "
              "NaN differences then).")


def _compare_summary(base: str, q, pr, conf_level: float) -> list[str]:
    """The comparison's summary sentences of the ceiling quantiles and probabilities."""
    lines = []
    cl = f"{100 * conf_level:g}%"
    if len(q):
        p = q["surface_pressure"].to_numpy(dtype=float)
        p0 = p[nearest_1_bar(p)]
        for other, g in q[q["surface_pressure"] == p0].groupby("study", sort=False):
            med = g[g["quantile"] == 0.5].iloc[0]
            lines.append(
                f"At {fmt(p0)} bar the median ceiling is {fmt(med['value'])} Earth masses in "
                f"{other} against {fmt(med[base])} in {base}: a difference of "
                f"{fmt(med['difference'])} ({cl} interval {fmt(med['low'])} to "
                f"{fmt(med['high'])}).")
    if len(pr):
        p = pr["surface_pressure"].to_numpy(dtype=float)
        p0 = p[nearest_1_bar(p)]
        for other, g in pr[pr["surface_pressure"] == p0].groupby("study", sort=False):
            parts = [f"P(ceiling < {r['threshold']:g}) {fmt(r[base])} -> {fmt(r['value'])} "
                     f"({cl} interval of the change {fmt(r['low'])} to {fmt(r['high'])})"
                     for _, r in g.iterrows()]
            lines.append(f"At {fmt(p0)} bar, from {base} to {other}: " + "; ".join(parts) + ".")
    return lines


def plot_ecdf_overlay(data: dict[str, pd.DataFrame], pressures) -> Figure:
    """Empirical distribution functions of the ceiling, one line per study.

    Parameters
    ----------
    data : dict of str to pandas.DataFrame
        Per study label: ``surface_pressure`` [bar], ``ceiling`` [Earth masses] and optionally
        ``weight`` (a sketch's buckets).
    pressures : sequence of float
        The panels [bar].

    Returns
    -------
    matplotlib.figure.Figure
        Censored samples count in the denominator, so a line ends at 1 - censored share.
    """
    from matplotlib.figure import Figure

    pressures = list(pressures)
    fig = Figure(figsize=(4.6 * len(pressures), 4.2), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(pressures), squeeze=False)).ravel()
    styles = ["-", "--", "-.", ":"]
    for ax, p in zip(axes, pressures, strict=True):
        for i, (label, df) in enumerate(data.items()):
            g = df[df["surface_pressure"] == p]
            x = g["ceiling"].to_numpy(dtype=float)
            w = g["weight"].to_numpy(dtype=float) if "weight" in g else np.ones(x.size)
            order = np.argsort(x, kind="stable")
            x, w = x[order], w[order]
            fin = np.isfinite(x)
            y = np.cumsum(w[fin]) / w.sum()
            ax.step(np.r_[x[fin][:1], x[fin]], np.r_[0.0, y], where="post", lw=2,
                    ls=styles[i % len(styles)], label=label)
        for m in sorted(REFERENCE_MASSES):
            ax.axvline(m, color="0.5", lw=0.8, ls=":")
        ax.set_ylim(0, 1.02)
        ax.set_xlabel("planet mass M [Earth masses]")
        ax.set_ylabel("P(ceiling ≤ M) [-]")
        ax.set_title(f"{p:g} bar", fontsize="medium")
        ax.legend(fontsize="small")
    fig.suptitle("Cumulative distribution of the ceiling (dotted: 10 and 11.5 Earth masses)")
    return fig


register(Spread())
