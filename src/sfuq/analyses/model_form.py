"""The paper's claims about its own model form, tested (the ``model_form`` run).

The paper sizes its vehicles with a delta-v budget: the gravity loss from a scaling law and
the drag from a vertical ascent. Its Conclusion expects that "refinements to the ascent
trajectory would not be expected to revise the super-Earth envelope". The ``model_form`` run
(:mod:`sfuq.runs.model_form`) solves every draw of the priors under every listed model form
(e.g. the budget and the integrated ascent, :mod:`sfuq.forms`), and this section states each
claim with the number that tests it:

(a) the ceiling at the paper's values (:data:`sfuq.params.NOMINAL`) under each form, at every
    pressure of the run (deterministic, computed here by each form's own function);
(b) the ceiling's spread under the priors per form: median and 5%/95% quantiles with
    percentile-bootstrap intervals (:func:`sfuq.stats.intervals.bootstrap_quantiles`);
(c) the paired shift of each form from the first (the same draw, another model): its median,
    5%/95% quantiles, largest value and its value at the paper's values, set against the
    priors' own 5-95% spread of the first form's ceiling;
(d) P(spacefaring) per form on the run's grid, side by side and averaged with the forms'
    weights;
(e) the share of the ceiling's variance that is model form: the ``model_form`` row of the
    study's Sobol' indices when its Sobol' run has that group, and always the paired
    estimate by the law of total variance (:func:`sfuq.stats.modelform.form_variance_share`).

Reductions: the ceilings of each (draw, form, pressure), placed by their sample index (so a
merge does not depend on the order of the chunks), and per (form, planet mass, pressure) the
count of spacefaring vehicles. Planet mass in Earth masses, pressure in bar.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..figstyle import log_axis
from ..params import Params
from ..stats.intervals import bootstrap_quantiles, censored_quantile, probability_interval
from ..stats.modelform import form_variance_share
from .base import Analysis, ReportContext, chunk_is_empty, grid_index, nonempty_parts
from .common import ceiling_clip, ceiling_search, fmt, nearest_1_bar, side_by_side, sig
from .registry import register
from .spread import REFERENCE_MASSES

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["ModelFormAnalysis", "paper_ceilings", "plot_form_maps", "shift_table",
           "spread_table", "variance_share_table"]

PROBS = (0.05, 0.5, 0.95)
"""Quantile levels of the spread and of the shift."""

_Q = {0.05: "q05", 0.5: "median", 0.95: "q95"}


def labels_of(info: dict[str, Any]) -> list[str]:
    """The run's forms in words (``ascent/staging/dv_split``)."""
    return ["/".join(f[k] for k in ("ascent", "staging", "dv_split")) for f in info["forms"]]


def paper_ceilings(info: dict[str, Any], manifest: dict[str, Any]) -> np.ndarray:
    """The ceiling at the paper's values under every form of the run [Earth masses].

    Returns
    -------
    numpy.ndarray, shape (F, K)
        Form by pressure of the run; by each form's own ceiling function
        (:func:`sfuq.forms.reference_ceiling`) with the run's ceiling search.
    """
    from ..forms import reference_ceiling

    (lo, hi), tol, _ = ceiling_search({"runs": {"ceiling": info}} if info.get(
        "ceiling_search") else manifest)
    kw = {"tol": tol} if tol else {}
    return np.array([[reference_ceiling(float(p), Params(), form, mass_range=(lo, hi), **kw)
                      for p in info["pressures"]] for form in info["forms"]])


def spread_table(state: dict[str, Any], info: dict[str, Any], opts: dict[str, Any], rng
                 ) -> pd.DataFrame:
    """Per form and pressure: the ceiling's median and 5%/95% quantiles over the draws with
    percentile-bootstrap limits, and the share censored above the search bound."""
    rows = []
    c = state["ceiling"]
    for f, label in enumerate(labels_of(info)):
        for k, p in enumerate(state["pressures"]):
            x = c[:, f, k]
            x = x[~np.isnan(x)]
            row: dict[str, Any] = {"form": label, "surface_pressure [bar]": float(p),
                                   "n": int(x.size)}
            est, low, high = bootstrap_quantiles(x, PROBS, n_boot=opts["n_boot"],
                                                 conf_level=opts["conf_level"], rng=rng)
            for q, e, a, b in zip(PROBS, est, low, high, strict=True):
                row[f"{_Q[q]} [Earth masses]"] = e
                row[f"{_Q[q]} low [Earth masses]"] = a
                row[f"{_Q[q]} high [Earth masses]"] = b
            row["censored share [-]"] = float(np.mean(np.isinf(x)))
            rows.append(row)
    return pd.DataFrame(rows)


def shift_table(state: dict[str, Any], info: dict[str, Any], paper: np.ndarray | None,
                opts: dict[str, Any], rng) -> pd.DataFrame:
    """Per form after the first and pressure: the paired shift of the ceiling (this form's
    minus the first form's, draw by draw) [Earth masses]: median and 5%/95% quantiles with
    bootstrap limits, its largest magnitude (signed), the shift at the paper's values, and the
    priors' own 5-95% width of the first form's ceiling."""
    labels = labels_of(info)
    c = state["ceiling"]
    rows = []
    for f in range(1, len(labels)):
        for k, p in enumerate(state["pressures"]):
            a, b = c[:, 0, k], c[:, f, k]
            ok = np.isfinite(a) & np.isfinite(b)
            d = b[ok] - a[ok]
            base = a[~np.isnan(a)]
            # the priors' own 5-95% width (inf when more than 5% of the ceilings are censored)
            q = censored_quantile(base, [0.05, 0.95]) if base.size else [math.nan] * 2
            width = float(q[1] - q[0]) if np.isfinite(q).all() else math.inf
            row: dict[str, Any] = {"form": labels[f], "baseline": labels[0],
                                   "surface_pressure [bar]": float(p), "n paired": int(d.size),
                                   "n censored": int((~ok & ~(np.isnan(a) | np.isnan(b))
                                                      ).sum())}
            if d.size:
                est, low, high = bootstrap_quantiles(d + 0.0, PROBS, n_boot=opts["n_boot"],
                                                     conf_level=opts["conf_level"], rng=rng)
                for q, e, lo_, hi_ in zip(PROBS, est, low, high, strict=True):
                    row[f"shift {_Q[q]} [Earth masses]"] = e
                    row[f"shift {_Q[q]} low [Earth masses]"] = lo_
                    row[f"shift {_Q[q]} high [Earth masses]"] = hi_
                row["largest shift [Earth masses]"] = float(d[np.argmax(np.abs(d))])
                row["mean shift [Earth masses]"] = float(d.mean())
            row["shift at the paper's values [Earth masses]"] = (
                float(paper[f, k] - paper[0, k]) if paper is not None else math.nan)
            row["priors' 5-95% width of the baseline [Earth masses]"] = width
            rows.append(row)
    return pd.DataFrame(rows)


def variance_share_table(state: dict[str, Any], info: dict[str, Any], clip: float,
                         opts: dict[str, Any], rng, sobol: pd.DataFrame | None) -> pd.DataFrame:
    """The share of the ceiling's variance that is model form [-]: the paired estimate at
    every pressure of the run (censored ceilings set to ``clip`` [Earth masses]) and the
    ``model_form`` rows of the study's Sobol' indices, when there are any (S1 with its
    confidence half-width)."""
    rows = []
    w = np.asarray(info["form_weights"], dtype=float)
    for k, p in enumerate(state["pressures"]):
        y = state["ceiling"][:, :, k]
        y = np.where(np.isinf(y), clip, y)[~np.isnan(y).any(axis=1)]
        try:
            r = form_variance_share(y, w, n_boot=opts["n_boot"],
                                    conf_level=opts["conf_level"], rng=rng)
        except SfuqError:
            r = {"share": math.nan, "low": math.nan, "high": math.nan, "n": int(len(y))}
        rows.append({"source": "paired run (law of total variance)", "output": "ceiling",
                     "surface_pressure [bar]": float(p), "share [-]": r["share"],
                     "low [-]": r["low"], "high [-]": r["high"], "n": r["n"],
                     "interval": f"{100 * opts['conf_level']:g}% percentile bootstrap of the "
                     "draws"})
    if sobol is not None and len(sobol):
        for _, s in sobol[sobol["parameter"] == "model_form"].iterrows():
            rows.append({"source": "Sobol' run (model_form group, S1)",
                         "output": str(s["output"]), "surface_pressure [bar]": math.nan,
                         "share [-]": float(s["S1"]),
                         "low [-]": float(s["S1"] - s["S1_conf"]),
                         "high [-]": float(s["S1"] + s["S1_conf"]), "n": math.nan,
                         "interval": f"S1 ± its {100 * opts['conf_level']:g}% half-width; "
                         f"ST = {fmt(float(s['ST']))} ± {fmt(float(s['ST_conf']))}"})
    return pd.DataFrame(rows)


def map_table(state: dict[str, Any], info: dict[str, Any], conf_level: float) -> pd.DataFrame:
    """P(spacefaring) per grid cell under every form, with intervals, and averaged over the
    forms with their weights [-]."""
    labels = labels_of(info)
    masses, pressures = info["planet_mass"], info["surface_pressure"]
    hits, n = state["hits"], state["n_points"]
    iid = info.get("sampler") == "mc"
    t = pd.DataFrame({"planet_mass [Earth masses]": np.repeat(masses, len(pressures)),
                      "surface_pressure [bar]": np.tile(pressures, len(masses))})
    avg = np.zeros(len(t))
    w = np.asarray(info["form_weights"], dtype=float)
    for f, label in enumerate(labels):
        r = probability_interval(hits[f].reshape(1, -1), n[f].reshape(1, -1),
                                 conf_level=conf_level, iid=iid)
        t[f"P {label} [-]"] = r["p"]
        t[f"P {label} low [-]"] = r["low"]
        t[f"P {label} high [-]"] = r["high"]
        avg += w[f] * np.asarray(r["p"], dtype=float)
    t["P averaged over forms [-]"] = avg / w.sum()
    return t


def plot_form_maps(t: pd.DataFrame, labels: list[str]) -> Figure:
    """P(spacefaring) against planet mass, one panel per grid pressure: a line per form (with
    its interval) and the weighted average (black, dashed)."""
    from matplotlib.figure import Figure

    pressures = sorted(set(t["surface_pressure [bar]"]))
    fig = Figure(figsize=(max(6.4, 4.4 * len(pressures)), 4.0), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(pressures), squeeze=False)).ravel()
    for ax, p in zip(axes, pressures, strict=True):
        g = t[t["surface_pressure [bar]"] == p]
        m = g["planet_mass [Earth masses]"].to_numpy()
        for label in labels:
            line, = ax.plot(m, g[f"P {label} [-]"], lw=2, marker="o", ms=3, label=label)
            ax.fill_between(m, g[f"P {label} low [-]"], g[f"P {label} high [-]"],
                            color=line.get_color(), alpha=0.15, lw=0)
        ax.plot(m, g["P averaged over forms [-]"], color="k", ls="--", lw=1.5,
                label="weighted average")
        log_axis(ax, "x")
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("planet mass [Earth masses]")
        ax.set_ylabel("P(spacefaring) [-]")
        ax.set_title(f"{p:g} bar", fontsize="medium")
        ax.legend(fontsize="small")
    fig.suptitle("P(spacefaring) per model form, and averaged with the forms' weights",
                 fontsize="medium")
    return fig


def _verdict(med: float, q05: float, q95: float, width: float) -> str:
    """The plain answer: does the paired shift move the ceiling by more than the priors'
    5-95% spread, and is it systematic (90% of the draws on one side of zero)?"""
    ratio = abs(med) / width if width > 0 and math.isfinite(width) else math.nan
    side = ("lower" if q95 < 0 else "higher" if q05 > 0 else "")
    systematic = (f"the shift is systematic (at least 95% of the draws give a {side} "
                  "ceiling)" if side else "the shift changes sign between draws")
    if abs(med) > width:
        return (f"the model form moves the envelope's ceiling by MORE than the priors' spread "
                f"({fmt(ratio)} times it) and {systematic}: the claim does not hold")
    return (f"the model form moves the envelope's ceiling by less than the priors' spread "
            f"(its median shift is {fmt(ratio)} of it) and {systematic}: the claim holds in "
            "that sense, though the shift is not zero")


def _crossed(a: float, b: float) -> str:
    """The published ceilings (:data:`sfuq.analyses.spread.REFERENCE_MASSES`) that lie between
    two ceilings [Earth masses], as a clause."""
    lo, hi = sorted((a, b))
    crossed = [m for m in sorted(REFERENCE_MASSES) if lo < m < hi]
    if not crossed:
        return ""
    return (", across the published ceiling" + ("s " if len(crossed) > 1 else " ")
            + " and ".join(f"{m:g}" for m in crossed) + " Earth masses")


def claim_sentence(shift: pd.DataFrame, paper: np.ndarray, labels: list[str],
                   pressures, conf_level: float) -> str | None:
    """The answer to the Conclusion's claim at the pressure nearest 1 bar, from the shift table
    (None without a paired shift there)."""
    k = nearest_1_bar(pressures)
    p = float(pressures[k])
    g = shift[shift["surface_pressure [bar]"] == p]
    if g.empty or "shift median [Earth masses]" not in g:
        return None
    parts = []
    for f, (_, r) in enumerate(g.iterrows(), start=1):
        med, width = r["shift median [Earth masses]"], r[
            "priors' 5-95% width of the baseline [Earth masses]"]
        q05, q95 = r["shift q05 [Earth masses]"], r["shift q95 [Earth masses]"]
        at_paper = fmt(r["shift at the paper's values [Earth masses]"])
        parts.append(
            f"under the {labels[f]} form the ceiling at {p:g} bar is {sig(paper[f, k])} Earth "
            f"masses at the paper's values (against {sig(paper[0, k])}, a shift of "
            f"{at_paper}, {fmt(100 * (paper[f, k] / paper[0, k] - 1))}%"
            f"{_crossed(paper[0, k], paper[f, k])}); over the priors the paired shift has "
            f"median {fmt(med)} Earth masses ({100 * conf_level:g}% interval "
            f"{fmt(r['shift median low [Earth masses]'])} to "
            f"{fmt(r['shift median high [Earth masses]'])}), 90% of the draws between "
            f"{fmt(q05)} and {fmt(q95)}, the largest {fmt(r['largest shift [Earth masses]'])}, "
            f"against a 5-95% spread of {fmt(width)} Earth masses of the {labels[0]} ceiling "
            f"under the priors alone: {_verdict(med, q05, q95, width)}")
    return ("The paper's Conclusion expects that \"refinements to the ascent trajectory would "
            "not be expected to revise the super-Earth envelope\": " + "; ".join(parts) + ".")


class ModelFormAnalysis(Analysis):
    """The paper's claims tested on a paired model-form run."""

    name = "model_form"
    run = "model_form"
    tables = ("ceilings", "points")
    version = 1
    columns = {"ceilings": ("sample", "surface_pressure", "ceiling", "ceiling_binding"),
               "points": ("sample", "planet_mass", "surface_pressure", "spacefaring")}
    after = ("sobol",)
    order = 95
    summary_order = 95
    seed_index = 9
    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """The answer to the paper's claim about the ascent model."""
        line = summary.get("model_form_claim")
        return [line] if line else []

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the ceiling at the paper's values under each form
        and the model form's share of the ceiling's variance, with its interval."""
        paper, share = summary.get("model_form_paper"), summary.get("model_form_share")
        if not paper:
            return []
        p = paper[0][1]
        text = (f"At the paper's values the ceiling at {p:g} bar is "
                + ", ".join(f"{sig(c, 4)} Earth masses under the {lab} form"
                            for lab, _, c in paper) + ".")
        if share is not None and len(share):
            r = share[share["surface_pressure [bar]"] == p]
            r = r.iloc[0] if len(r) else share.iloc[0]
            text += (f" Model form explains {fmt(r['share [-]'])} of the ceiling's variance "
                     f"there (paired run; interval {fmt(r['low [-]'])} to "
                     f"{fmt(r['high [-]'])}).")
        return [(text, ("model_form_map", "model_form_paper_values",
                        "model_form_variance_share"), ())]

    def reduce(self, columns, info):
        if chunk_is_empty(columns):
            return {}
        out: dict[str, Any] = {}
        c = columns.get("ceilings")
        if c is not None:
            out["sample"] = np.asarray(c["sample"], dtype=np.int64)
            out["pressure"] = grid_index(c["surface_pressure"], info["pressures"],
                                         "ceilings table surface_pressure").astype(np.int32)
            out["ceiling"] = np.asarray(c["ceiling"], dtype=float)
        pts = columns.get("points")
        if pts is not None and "planet_mass" in info:
            nf, nm, npr = (len(info["forms"]), len(info["planet_mass"]),
                           len(info["surface_pressure"]))
            f = np.asarray(pts["sample"], dtype=np.int64) % nf
            im = grid_index(pts["planet_mass"], info["planet_mass"], "points planet_mass")
            ip = grid_index(pts["surface_pressure"], info["surface_pressure"],
                            "points surface_pressure")
            idx = (f * nm + im) * npr + ip
            sf = np.asarray(pts["spacefaring"], dtype=bool)
            out["hits"] = np.bincount(idx[sf], minlength=nf * nm * npr).astype(np.int64)
            out["n_points"] = np.bincount(idx, minlength=nf * nm * npr).astype(np.int64)
        return out

    def merge(self, parts, info):
        nf, k, n = len(info["forms"]), len(info["pressures"]), int(info["samples"])
        ceiling = np.full((n, nf, k), np.nan)
        shape = (nf, len(info.get("planet_mass", ())), len(info.get("surface_pressure", ())))
        hits = np.zeros(shape, dtype=np.int64)
        count = np.zeros(shape, dtype=np.int64)
        for p in nonempty_parts(parts):
            if "sample" in p:
                s = np.asarray(p["sample"], dtype=np.int64)
                ceiling[s // nf, s % nf, np.asarray(p["pressure"], dtype=np.int64)] = p[
                    "ceiling"]
            if "hits" in p:
                hits += np.asarray(p["hits"]).reshape(shape)
                count += np.asarray(p["n_points"]).reshape(shape)
        state = {"pressures": np.asarray(info["pressures"], dtype=float), "ceiling": ceiling}
        if "planet_mass" in info:
            state.update(hits=hits, n_points=count)
        return state

    def section(self, rep, state, ctx: ReportContext) -> None:
        info, opts = ctx.info, ctx.opts
        labels = labels_of(info)
        rep.heading("The paper's claims tested: the model's form (run `model_form`)")
        missing = int(np.isnan(state["ceiling"]).any(axis=(1, 2)).sum())
        rep.para(
            f"Every one of the {info['samples']} draws of the priors ({info['sampler']} "
            f"sampler) is solved under each of {len(labels)} model forms ({', '.join(labels)}: "
            "ascent/staging/delta-v split), so that the forms are compared on the same "
            f"parameters. Weights of the forms ({info.get('weights_source', '')}): "
            + ", ".join(f"{lab} {fmt(w)}" for lab, w in zip(labels, info["form_weights"],
                                                           strict=True)) + "."
            + (f" {missing} draws lack a ceiling and are left out." if missing else ""))
        paper = paper_ceilings(info, ctx.manifest)
        rows = [{"form": lab, "surface_pressure [bar]": float(p),
                 "ceiling at the paper's values [Earth masses]": paper[f, k]}
                for f, lab in enumerate(labels) for k, p in enumerate(info["pressures"])]
        rep.table("model_form_paper_values", pd.DataFrame(rows),
                  "(a) The ceiling at the paper's values (sfuq.params.NOMINAL) under each "
                  "model form [Earth masses].")
        spread = spread_table(state, info, opts, ctx.rng)
        rep.table("model_form_spread", spread,
                  f"(b) The ceiling's spread under the priors per form: median and 5%/95% "
                  f"quantiles with {100 * opts['conf_level']:g}% percentile-bootstrap limits "
                  "[Earth masses].")
        shift = shift_table(state, info, paper, opts, ctx.rng)
        rep.table("model_form_shift", shift,
                  f"(c) The paired shift of the ceiling from the {labels[0]} form (the same "
                  "draw under each form) [Earth masses], with the priors' own 5-95% width of "
                  f"the {labels[0]} ceiling.")
        claim = claim_sentence(shift, paper, labels, info["pressures"], opts["conf_level"])
        if claim:  # the section's lead paragraph (summary_lines)
            ctx.summary["model_form_claim"] = claim
        k = nearest_1_bar(info["pressures"])
        ctx.summary["model_form_paper"] = [
            (lab, float(info["pressures"][k]), float(paper[f, k]))
            for f, lab in enumerate(labels)]
        if "hits" in state:
            t = map_table(state, info, opts["conf_level"])
            rep.table("model_form_map", t, "(d) P(spacefaring) per form on the grid, with "
                      "intervals, and averaged with the forms' weights [-].")
            rep.figure("model_form_map", plot_form_maps, (t, labels),
                       "(d) P(spacefaring) against planet mass per form and their weighted "
                       "average, one panel per grid pressure.")
        self._variance(rep, state, ctx)

    def _variance(self, rep, state, ctx: ReportContext) -> None:
        """(e): the model-form share of the ceiling's variance."""
        info, opts = ctx.info, ctx.opts
        sobol = ctx.of("sobol").get("sobol")
        clip = ceiling_clip(ctx.analyses, ctx.manifest)
        t = variance_share_table(state, info, clip, opts, ctx.rng, sobol)
        rep.table("model_form_variance_share", t,
                  "(e) The share of the ceiling's variance that is model form [-]: the paired "
                  f"estimate (censored ceilings set to {fmt(clip)} Earth masses) and the "
                  "Sobol' index of the model_form group where the study's Sobol' run has it.")
        k = nearest_1_bar(info["pressures"])
        r = t.iloc[k]
        text = (f"At {fmt(r['surface_pressure [bar]'])} bar, model form explains "
                f"{fmt(r['share [-]'])} of the ceiling's variance by the paired run "
                f"({100 * opts['conf_level']:g}% interval {fmt(r['low [-]'])} to "
                f"{fmt(r['high [-]'])}), the parameters the rest.")
        sob = t[t["source"].str.startswith("Sobol")]
        sob = sob[sob["output"].str.startswith("ceiling")] if (
            sob["output"].str.startswith("ceiling").any()) else sob
        if len(sob):
            s = sob.iloc[0]
            text += (f" The Sobol' run's model_form group has S1 = {fmt(s['share [-]'])} "
                     f"(interval {fmt(s['low [-]'])} to {fmt(s['high [-]'])}) for output "
                     f"{s['output']}.")
        rep.para(text)
        ctx.summary["model_form_share"] = t

    def compare(self, ctx) -> bool:
        """The spread per form and the paired shift of every study side by side, with the
        differences to the baseline study."""
        have = ctx.comparable(self.name, self.run, "the model-form claims", "model forms")
        rep = ctx.rep
        rep.heading("Model form")
        if have is None:
            return False
        spreads, shifts, shares = {}, {}, {}
        for s in have:
            info = s.info(self.run)
            spreads[s.label] = spread_table(s.states[self.name], info, ctx.opts, ctx.rng)
            shifts[s.label] = shift_table(s.states[self.name], info, None, ctx.opts, ctx.rng)
            shares[s.label] = variance_share_table(
                s.states[self.name], info, ceiling_clip(s.manifest.get("analyses") or {},
                                                        s.manifest), ctx.opts, ctx.rng, None)
        keys = ["form", "surface_pressure [bar]"]
        vals = ["median [Earth masses]", "q05 [Earth masses]", "q95 [Earth masses]"]
        rep.table("compare_model_form_spread",
                  side_by_side(ctx, spreads, keys, vals, vals, "form and pressure rows"),
                  "The ceiling's spread per model form in every study, with the differences "
                  "to the baseline [Earth masses].")
        sv = [v for v in ("shift median [Earth masses]", "largest shift [Earth masses]")
              if all(v in t for t in shifts.values())]
        if sv and all(len(t) for t in shifts.values()):
            rep.table("compare_model_form_shift",
                      side_by_side(ctx, shifts, keys, sv, sv, "shift rows"),
                      "The paired shift of the ceiling from the first form in every study "
                      "[Earth masses].")
        rep.table("compare_model_form_variance_share",
                  side_by_side(ctx, shares, ["surface_pressure [bar]"],
                               ["share [-]", "low [-]", "high [-]"], ["share [-]"],
                               "variance-share rows"),
                  "The share of the ceiling's variance that is model form (paired estimate) in "
                  "every study, with its interval [-].")
        return True


register(ModelFormAnalysis())
