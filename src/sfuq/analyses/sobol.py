"""Sobol' indices of the study's outputs (run ``sobol``): reduction, merge, section.

A Saltelli design needs every design row's output, so the reduction of a chunk is the outputs
themselves: for each output of :data:`sfuq.sensitivity.SOBOL_OUTPUTS` (one column of the points
or ceilings table read at one evaluation point), one float64 per design row of the chunk - a few
values per row instead of the whole points table. The merge places the chunks' rows in design
order. The section runs SALib's estimators (:func:`sfuq.sensitivity.salib_sobol_analyze`, the
bootstrap in bounded memory), the indices and their convergence for every output being
independent tasks spread over the report's workers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from .base import Analysis, ReportContext


def specs_of(info: dict[str, Any]) -> tuple:
    """The outputs of a sobol run: those its manifest record lists (``outputs``), else (results
    stored before studies listed their outputs) :data:`sfuq.sensitivity.SOBOL_OUTPUTS`, of
    which the reduction keeps those whose evaluation point was stored."""
    from ..outputs import spec_from_config
    from ..sensitivity import SOBOL_OUTPUTS

    recs = info.get("outputs")
    if recs is None:
        return SOBOL_OUTPUTS
    return tuple(spec_from_config(r) for r in recs)


class Sobol(Analysis):
    """First- and total-order (and second-order) Sobol' indices with convergence."""

    name = "sobol"
    run = "sobol"
    tables = ("points", "ceilings")
    version = 1

    @property
    def columns(self):  # what any output may read, per table (not the parameters)
        from ..outputs import QUANTITIES

        cols: dict[str, set] = {"points": {"sample", "planet_mass", "surface_pressure"},
                                "ceilings": {"sample", "surface_pressure"}}
        for q in QUANTITIES.values():
            cols[q.table].add(q.name)
        return {k: tuple(sorted(v)) for k, v in cols.items()}

    def reduce(self, columns, info):
        from .common import reduce_outputs

        # outputs the study listed must all be there; the default outputs of older results
        # are kept where their evaluation point was stored
        return reduce_outputs(columns, specs_of(info),
                              skip_missing=info.get("outputs") is None)

    def merge(self, parts, info):
        from .common import OutputFold

        design = info.get("design")
        rows = design.get("rows") if isinstance(design, dict) else None
        fold = OutputFold("sobol", rows if isinstance(rows, int) else None)
        for p in parts:
            fold.add(p)
        return fold.frame()

    def section(self, rep, outs: pd.DataFrame, ctx: ReportContext) -> None:
        from .. import sensitivity as sens
        from ..outputs import sobol_rule
        from .common import ceiling_clip, out_of_range, slug

        design, source = design_of(ctx.manifest)
        problem, second = analysis_problem(design), design.second_order
        design.check(len(outs), "sobol run: stored outputs")
        opts = ctx.opts
        rep.heading("Sobol' sensitivity indices (run `sobol`)")
        clip = ceiling_clip(ctx.analyses, ctx.manifest)
        specs = specs_of(ctx.info)
        rules = {spec.name: sobol_rule(spec, clip) for spec in specs}
        rules.update(ctx.analyses.get("sobol_nonfinite") or {})
        factors = design.factors
        rep.para(
            f"Factors ({len(factors)}): {', '.join(factors)}; second order: "
            f"{'yes' if second else 'no'}; N = {design.n_base} base samples, "
            f"{design.rows} design rows "
            f"(from the {source}). Indices from SALib "
            f"(Saltelli 2010 estimators), confidence half-widths at "
            f"{100 * opts['conf_level']:g}% from {opts['num_resamples']} bootstrap resamples. "
            "Non-finite outputs: an output with NaN or infinite values is not analysed (rule "
            "`error`), except a censored ceiling (inf = feasible up to the search bound), which "
            f"is set to the bound, {clip:g} Earth masses (rule `clip`), as the table below "
            "records."
            + (" Outputs listed with `nonfinite = \"clip\"` have +inf replaced by their `clip` "
               "value (in the units of the output after its transform in the table)."
               if any(s.table == "points" and s.nonfinite == "clip" for s in specs) else "")
        )
        for name, why in outs.attrs.get("skipped", {}).items():
            ctx.notes.append(f"Sobol output `{name}` not available: {why}")
        if outs.shape[1] == 0:
            rep.para("No Sobol' output could be built from the stored tables.")
            ctx.failures.append("Sobol' analysis: no output could be built from the stored "
                                "tables")
            return
        results = sens.sobol_study(
            problem, outs, n_base=design.n_base, second_order=second, nonfinite=rules,
            num_resamples=opts["num_resamples"], conf_level=opts["conf_level"],
            target=opts["convergence_target"], rng=ctx.rng, parallel=ctx.parallel,
        )
        labels = {spec.name: spec.label for spec in specs}
        rule_rows, tables, s2s, convs = [], [], [], []
        for name, res in results.items():
            if isinstance(res, SfuqError):
                rule_rows.append({"output": name, "rule": rules.get(name, "error"), "status":
                                  f"not analysed: {res}"})
                hint = (" (give the output nonfinite = \"clip\" and a clip value to analyse "
                        "it with +inf replaced)" if "+inf 0," not in str(res) else "")
                ctx.failures.append(f"Sobol' output {name} not analysed: {res}{hint}")
                continue
            r, c = res
            rec = r.nonfinite
            rule_rows.append({"output": name, "rule": rec["rule"],
                              "status": "constant output: indices undefined" if r.constant
                              else "analysed",
                              "n": rec["n"], "non-finite": rec["n_nonfinite"],
                              "replaced": rec["n_replaced"]})
            tables.append(r.indices)
            convs.append((r, c))
            if r.second_order is not None:
                s2s.append(r)
        rep.table("sobol_nonfinite", pd.DataFrame(rule_rows),
                  "Outputs of the Sobol' study and the rule applied to their non-finite values.")
        if not tables:
            return
        ind = pd.concat(tables, ignore_index=True)
        ind.insert(1, "description", ind["output"].map(labels).fillna(""))
        rep.table("sobol_indices", ind, "First-order (S1) and total-order (ST) Sobol' indices "
                  "with confidence half-widths, per output.")
        rep.figure("sobol_indices", sens.plot_sobol_bars, (ind.drop(columns="description"),),
                   "S1 and ST per output with confidence half-widths.", titles=labels)
        if s2s:
            rep.table("sobol_second_order", pd.concat([r.second_order for r in s2s],
                                                      ignore_index=True),
                      "Second-order indices S2 with confidence half-widths.")
            for r in s2s:
                rep.figure(f"sobol_s2_{slug(r.output)}", sens.plot_s2_heatmap, (r,),
                           f"Second-order indices of {labels.get(r.output, r.output)}.")
        conv_rows = [c.summary() for _, c in convs]
        flag = (out_of_range(ind["S1"], ind["S1_conf"]) | out_of_range(ind["ST"], ind["ST_conf"]))
        ctx.summary["sobol_out_of_range"] = ind[flag]
        ctx.summary["sobol"] = ind
        ctx.summary["sobol_rules"] = pd.DataFrame(rule_rows)
        ctx.summary["sobol_labels"] = labels
        ctx.summary["sobol_clip"] = clip
        ctx.summary["convergence"] = pd.DataFrame(conv_rows)
        ctx.summary["sobol_convergence"] = convs


def design_of(manifest: dict[str, Any], run: str = "sobol"):
    """The run's Saltelli design from its record in the manifest, with where it came from.

    Manifests written before designs were recorded give the parameter names, groups, base
    size N (``samples``) and second-order flag of the run's configuration; none of them is
    ever inferred from the number of outputs.

    Returns
    -------
    (sfuq.sampling.SaltelliDesign, str)
    """
    from ..sampling import SaltelliDesign

    rec = (manifest.get("runs") or {}).get(run) or {}
    if rec.get("design"):
        return SaltelliDesign.from_record(rec["design"]), "design record in the manifest"
    cfg = ((manifest.get("config") or {}).get("runs") or {}).get(run) or {}
    names = list((rec.get("problem") or {}).get("names") or
                 (manifest.get("priors") or {}).get("sampled") or
                 (manifest.get("config") or {}).get("sampled") or [])
    if not names:
        raise SfuqError(f"{run} run: the manifest records no sampled parameters")
    n_base = rec.get("samples", cfg.get("samples"))
    second = rec.get("second_order", cfg.get("second_order"))
    if n_base is None or second is None:
        raise SfuqError(f"{run} run: the manifest records neither the design nor its base size "
                        "and second-order flag; the layout is not guessed from the outputs")
    groups = rec.get("groups", cfg.get("groups")) or {}
    design = SaltelliDesign(tuple(names), int(n_base), bool(second),
                            {k: tuple(v) for k, v in groups.items()})
    factors = rec.get("factors")
    if factors and list(factors) != design.factors:
        raise SfuqError(
            f"{run} run: the manifest's factors {list(factors)} differ from the design rebuilt "
            f"from names and groups {design.factors}")
    return design, "run configuration in the manifest"


def analysis_problem(design) -> dict[str, Any]:
    """The SALib analysis problem of a design (names, num_vars, groups as labels)."""
    p = design.salib_problem()
    return {k: v for k, v in p.items() if k != "bounds"}


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the Sobol' indices and their convergence."""
    from .common import fmt, pm, prose

    lines: list[str] = []
    ind = summary.get("sobol")
    if ind is None or not len(ind):
        return lines
    out = "ceiling_1bar" if (ind["output"] == "ceiling_1bar").any() else ind["output"].iloc[0]
    g = ind[ind["output"] == out]
    conv = summary.get("convergence")
    if g["ST"].notna().any():
        g = g.sort_values("ST", ascending=False)
        top, second = g.iloc[0], (g.iloc[1] if len(g) > 1 else None)
        caveat = ""
        if conv is not None and len(conv):
            target = float(conv["target"].iloc[0])
            worst = float(np.nanmax(g[["S1_conf", "ST_conf"]].to_numpy(dtype=float)))
            if worst > target:
                caveat = (f" - indicative only: the largest confidence half-width, "
                          f"{fmt(worst)}, misses the target {fmt(target)}")
        nxt = ""
        if second is not None and np.isfinite(second["ST"]):
            nxt = (f", followed by {second['parameter']} "
                   f"(S_T = {pm(second['ST'], second['ST_conf'])})")
        lines.append(
            f"The parameter that matters most for the "
            f"{prose(top['description'] or out)} is {top['parameter']} "
            f"(S_T = {pm(top['ST'], top['ST_conf'])}, "
            f"S_1 = {pm(top['S1'], top['S1_conf'])}){nxt}{caveat}."
        )
    leads, undefined = [], []
    for name, gg in ind.groupby("output", sort=False):
        desc = prose(gg["description"].iloc[0] or name)
        if not gg["ST"].notna().any():
            undefined.append(desc)
            continue
        if name == out:
            continue
        t = gg.loc[gg["ST"].idxmax()]
        leads.append(f"{desc}: {t['parameter']} (S_T = {pm(t['ST'], t['ST_conf'])})")
    if leads:
        lines.append("Leading parameter of the other outputs: " + "; ".join(leads) + ".")
    if undefined:
        lines.append("Sobol' indices undefined (the output is the same in every sample): "
                     + "; ".join(undefined) + ".")
    bad = summary.get("sobol_out_of_range")
    if bad is not None and len(bad):
        shown = "; ".join(f"{r['output']}: {r['parameter']} (S_1 = {pm(r['S1'], r['S1_conf'])}, "
                          f"S_T = {pm(r['ST'], r['ST_conf'])})" for _, r in bad.head(4).iterrows())
        more = f"; and {len(bad) - 4} more" if len(bad) > 4 else ""
        lines.append(f"Sobol' indices outside [-CI, 1 + CI] (CI the confidence half-width), "
                     f"which their intervals cannot reconcile with [0, 1] and which are not "
                     f"trustworthy (more samples needed): {shown}{more}.")
    if conv is not None and len(conv):
        target = float(conv["target"].iloc[0])
        n = int(ind["n_base"].max()) if "n_base" in ind else int(conv["n_base"].max())
        lead_hw, missed = [], []
        for name, gg in ind.groupby("output", sort=False):
            if not gg["ST"].notna().any():
                continue
            t = gg.loc[gg["ST"].idxmax()]
            lead_hw.append(max(t["ST_conf"], t["S1_conf"]))
            if np.nanmax(gg[["S1_conf", "ST_conf"]].to_numpy(dtype=float)) > target:
                missed.append(name)
        if lead_hw:
            worst_lead = float(np.nanmax(lead_hw))
            worst = float(np.nanmax(ind[["S1_conf", "ST_conf"]].to_numpy(dtype=float)))
            verdict = "meets" if worst_lead <= target else "misses"
            tail = ("every index of every output meets it" if not missed else
                    f"the largest half-width of any index is {fmt(worst)} "
                    f"({len(missed)} of {len(lead_hw)} outputs have an index above the "
                    "target)")
            lines.append(
                f"Convergence (N = {n} base samples, {100 * summary.get('conf_level', 0.95):g}"
                f"% intervals): the leading index of each output has a confidence "
                f"half-width of at most {fmt(worst_lead)}, which {verdict} the target "
                f"{fmt(target)}; {tail}."
            )
    return lines


def rules_lines(summary: dict) -> list[str]:
    """The non-finite rules the Sobol' analysis applied, for the summary."""
    from .common import fmt

    rules = []
    sr = summary.get("sobol_rules")
    if sr is not None and len(sr):
        clip = summary.get("sobol_clip")
        rep_ = sr[sr["rule"].astype(str).str.startswith("clip")]
        n_rep = int(rep_["replaced"].fillna(0).sum()) if "replaced" in rep_ else 0
        if len(rep_) and n_rep:
            rules.append(f"a censored ceiling (feasible up to the search bound) enters the "
                         f"Sobol' analysis as {fmt(clip)} Earth masses ({n_rep} value(s))")
        elif len(rep_):
            rules.append(f"no ceiling of the Sobol' design was censored (one would enter as "
                         f"{fmt(clip)} Earth masses, the search bound)")
        bad = sr[sr["status"].astype(str).str.startswith("not analysed")]
        rules.append("other Sobol' outputs with NaN or inf are not analysed"
                     + (f" ({', '.join(bad['output'])})" if len(bad) else " (none had any)"))
    return rules


def convergence_blocks(rep, summary: dict) -> None:
    """The convergence tables and figures (in the report's diagnostics section)."""
    from ..sensitivity import plot_convergence
    from .common import prose, slug

    if "convergence" not in summary:
        return
    rep.table("sobol_convergence_summary", summary["convergence"],
              "Largest S1/ST confidence half-width at the full N against the target.")
    full = pd.concat([c.table for _, c in summary["sobol_convergence"]], ignore_index=True)
    rep.table("sobol_convergence", full, "Sobol' indices on nested prefixes of the design "
              "(first N base samples).", shown=False)
    for r, c in summary["sobol_convergence"]:
        if r.constant:  # undefined indices: nothing converges
            continue
        title = summary.get("sobol_labels", {}).get(c.output)
        rep.figure(f"sobol_convergence_{slug(c.output)}", plot_convergence, (c,),
                   f"Convergence of the Sobol' indices of the {prose(title or c.output)} "
                   f"(`{c.output}`) as the base sample grows; right: the largest half-width "
                   "against the target.", title=title)
