"""Sobol' indices of the study's outputs (run ``sobol``): reduction, merge, section.

A Saltelli design needs every design row's output, so the reduction of a chunk is the outputs
themselves: for each output of :data:`sfuq.outputs.SOBOL_OUTPUTS` (one column of the points
or ceilings table read at one evaluation point), one float64 per design row of the chunk - a few
values per row instead of the whole points table. The merge places the chunks' rows in design
order. The section runs SALib's estimators (:func:`sfuq.stats.sobol.salib_sobol_analyze`, the
bootstrap in bounded memory), the indices and their convergence for every output being
independent tasks spread over the report's workers.

The in-memory function on a table of outputs (:func:`sobol_study`: indices and convergence of
every output, one child generator each) and the figures are here too; the outputs are read
from the stored tables by :func:`sfuq.analyses.common.sobol_outputs`, and the estimators are in
:mod:`sfuq.stats.sobol`. Indices are dimensionless.
"""

from __future__ import annotations

import copy
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..figstyle import log_axis, per_output_panels, two_panels
from ..outputs import QUANTITIES, sobol_rule, spec_from_config
from ..sampling import SaltelliDesign
from ..stats.sobol import (
    SobolConvergence,
    SobolResult,
    conditional_design,
    sobol_convergence,
    sobol_indices,
)
from .base import Analysis, ReportContext, chunk_is_empty, nonempty_parts
from .common import (
    OutputFold,
    ceiling_clip,
    compare_by_model,
    fmt,
    leader_lines,
    nonfinite_option,
    out_of_range,
    pm,
    prose,
    reduce_outputs,
    slug,
    with_choice,
)
from .registry import register
from .spread import MODEL_CODE_COLUMNS, model_columns

if TYPE_CHECKING:
    from matplotlib.figure import Figure


def specs_of(info: dict[str, Any]) -> tuple:
    """The outputs of a sobol run: those its manifest record lists (``outputs``)."""
    recs = info.get("outputs")
    if not isinstance(recs, list):
        raise SfuqError("sobol run: the manifest records no outputs (runs.sobol.outputs)")
    return tuple(spec_from_config(r) for r in recs)


class Sobol(Analysis):
    """First- and total-order (and second-order) Sobol' indices with convergence."""

    name = "sobol"
    run = "sobol"
    order = 20
    summary_order = 20
    seed_index = 1
    cost_rank = 0
    options = (nonfinite_option(
        "sobol_nonfinite", "sobol", lambda cfg: [o.name for o in cfg.outputs],
        "non-finite rule per Sobol' output, overriding the output's own"),)
    tables = ("points", "ceilings")
    version = 1

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the leading parameter of the ceiling."""
        lines = summary_lines(summary)
        lead = [x for x in lines[:1] if x.startswith("The parameter that matters most")]
        return [(x, ("sobol_indices",), (x,)) for x in lead]

    def compare(self, ctx) -> bool:
        """See :func:`compare_sobol`."""
        return compare_sobol(ctx)

    @property
    def columns(self):  # what any output may read, per table (not the parameters)
        cols: dict[str, set] = {"points": {"sample", "planet_mass", "surface_pressure"},
                                "ceilings": {"sample", "surface_pressure"}}
        for q in QUANTITIES.values():
            cols[q.table].add(q.name)
        for v in cols.values():  # each row's model choice (where the tables hold it)
            v.update(MODEL_CODE_COLUMNS)
        return {k: tuple(sorted(v)) for k, v in cols.items()}

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}
        out = reduce_outputs(columns, specs_of(info), skip_missing=False)
        out.update(row_codes(columns, out["sample"], info))
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)

        design = info.get("design")
        rows = design.get("rows") if isinstance(design, dict) else None
        rows = rows if isinstance(rows, int) else None
        fold = OutputFold("sobol", rows)
        cols = model_columns(info)
        codes = OutputFold("sobol", rows) if cols else None
        for p in parts:
            fold.add(p)
            if codes is not None:
                if all(f"model.{c}" in p for c in cols):
                    codes.add({"sample": p["sample"], "names": np.array(cols),
                               "values": np.column_stack([np.asarray(p[f"model.{c}"], float)
                                                          for c in cols]),
                               "skipped_names": np.array([], dtype=str),
                               "skipped_why": np.array([], dtype=str)})
                else:  # a chunk without its codes: no split by choice
                    codes = None
        outs = fold.frame()
        if codes is not None and codes.names is not None:
            c = codes.frame()
            if c.index.equals(outs.index):
                # the design rows' codes, as bytes (attrs are copied and compared as values)
                outs.attrs["model_codes"] = {k: c[k].to_numpy().astype(np.int8).tobytes()
                                             for k in cols}
        return outs

    def section(self, rep, outs: pd.DataFrame, ctx: ReportContext) -> None:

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
        by_rng = sobol_by_model_rng(ctx.rng, outs)  # before the pooled indices' draws
        results = sobol_study(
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
        rep.figure("sobol_indices", plot_sobol_bars, (ind.drop(columns="description"),),
                   "S1 and ST per output with confidence half-widths.", titles=labels)
        if s2s:
            rep.table("sobol_second_order", pd.concat([r.second_order for r in s2s],
                                                      ignore_index=True),
                      "Second-order indices S2 with confidence half-widths.")
            for r in s2s:
                rep.figure(f"sobol_s2_{slug(r.output)}", plot_s2_heatmap, (r,),
                           f"Second-order indices of {labels.get(r.output, r.output)}.")
        conv_rows = [c.summary() for _, c in convs]
        flag = (out_of_range(ind["S1"], ind["S1_conf"]) | out_of_range(ind["ST"], ind["ST_conf"]))
        got = sobol_by_model_convergence(design, outs, ctx.info, rules, opts, by_rng,
                                         ctx.parallel)
        by_model = None if got is None else got[0]
        if by_model is not None and (len(by_model) or by_model.attrs.get("left_out")):
            if len(by_model):
                by_model.insert(4, "description", by_model["output"].map(labels).fillna(""))
            _by_model_section(rep, by_model, labels, ctx.info)
            ctx.summary["sobol_by_model"] = by_model
            if got[1]:
                ctx.summary["sobol_convergence_by_model"] = got[1]
        ctx.summary["sobol_out_of_range"] = ind[flag]
        ctx.summary["sobol"] = ind
        ctx.summary["sobol_rules"] = pd.DataFrame(rule_rows)
        ctx.summary["sobol_labels"] = labels
        ctx.summary["sobol_clip"] = clip
        ctx.summary["convergence"] = pd.DataFrame(conv_rows)
        ctx.summary["sobol_convergence"] = convs


def row_codes(columns: dict, sample, info: dict[str, Any]) -> dict[str, np.ndarray]:
    """Each design row's code of each uncertain model choice (``model.<column>``, int8, in the
    order of ``sample``), read from the chunk's ceilings or points table; empty for a run with
    no uncertain choice or tables without the codes."""
    out: dict[str, np.ndarray] = {}
    sample = np.asarray(sample, dtype=np.int64)
    for col in model_columns(info):
        for t in ("ceilings", "points"):
            tab = columns.get(t)
            if not tab or col not in tab or "sample" not in tab:
                continue
            s = np.asarray(tab["sample"], dtype=np.int64)
            order = np.argsort(s, kind="stable")
            pos = np.minimum(np.searchsorted(s[order], sample), max(s.size - 1, 0))
            if s.size and np.array_equal(s[order][pos], sample):
                out[f"model.{col}"] = np.asarray(tab[col])[order][pos].astype(np.int8)
                break
    return out


def design_codes(outs: pd.DataFrame) -> dict[str, np.ndarray]:
    """The design rows' model codes a merged Sobol' state carries (column -> int8 array in
    design order); empty when the run has no uncertain choice or kept no codes."""
    return {k: np.frombuffer(v, dtype=np.int8)
            for k, v in (outs.attrs.get("model_codes") or {}).items()}


def _conditional_task(task):
    """One (choice, value, output) of :func:`sobol_by_model`: its indices, and with a
    ``convergence`` entry (the keywords of :func:`sobol_convergence` beyond the indices') also
    their convergence on nested prefixes of the conditional design, whose last row is those
    indices. Returns the indices table, (table, SobolConvergence or the convergence's
    SfuqError: the indices are kept when only the convergence fails), or the indices'
    SfuqError."""
    task = dict(task)
    conv = task.pop("convergence", None)
    try:
        res = sobol_indices(**task)
    except SfuqError as exc:
        return exc
    if conv is None:
        return res.indices
    kw = {k: v for k, v in task.items() if k != "rng"}
    try:
        return res.indices, sobol_convergence(**kw, **conv, full=res)
    except SfuqError as exc:
        return res.indices, exc


MIN_CONDITIONAL_BASE = 4
"""Fewest base samples of a conditional design (blocks whose A and B rows share the choice)
whose indices are computed; below it the choice's rows are left out."""


def sobol_by_model_rng(rng, outs: pd.DataFrame) -> np.random.Generator:
    """The generator the indices per choice (:func:`sobol_by_model_convergence`) of a report's
    Sobol' section receive: a copy of the section's generator ``rng`` past the draws of the
    pooled indices (:func:`sobol_study` of ``outs`` spawns one child per output). ``rng``
    itself is left as it is."""
    gen = copy.deepcopy(np.random.default_rng(rng))
    gen.spawn(len(outs.columns))
    return gen


def sobol_by_model(design, outs: pd.DataFrame, info: dict[str, Any], rules: dict[str, str],
                   opts: dict, rng, parallel=None) -> pd.DataFrame | None:
    """The table of :func:`sobol_by_model_convergence` alone (its indices per choice), without
    the convergence."""
    got = sobol_by_model_convergence(design, outs, info, rules, opts, rng, parallel,
                                     convergence=False)
    return None if got is None else got[0]


def sobol_by_model_convergence(design, outs: pd.DataFrame, info: dict[str, Any],
                               rules: dict[str, str], opts: dict, rng, parallel=None, *,
                               convergence: bool = True, min_base: int = 8
                               ) -> tuple[pd.DataFrame, list] | None:
    """Sobol' indices of the parameters conditional on each value of each uncertain model
    choice: S1, ST and their confidence half-widths from the design's blocks whose A and B rows
    both drew that value (:func:`sfuq.stats.sobol.conditional_design`), SALib's estimators on
    those rows.

    Parameters
    ----------
    design : sfuq.sampling.SaltelliDesign
        The run's design (its ``model_form`` group holding the choices' columns).
    outs : pandas.DataFrame
        The merged outputs, carrying the rows' codes (:func:`design_codes`).
    info : dict
        The run's record (its ``model``).
    rules : dict
        Non-finite rule per output.
    opts : dict
        ``num_resamples`` and ``conf_level``.
    rng : numpy.random.Generator
        One child per (choice, value, output), spawned in that order for every one of them
        (also those left out), so a part's seed does not depend on which others are left out.

    Returns
    -------
    pandas.DataFrame or None
        ``choice``, ``model_code``, ``model_value``, then the columns of
        :attr:`sfuq.stats.sobol.SobolResult.indices` (``output``, ``parameter``, ``S1``,
        ``S1_conf``, ``ST``, ``ST_conf``, ``n_base``: the conditional design's base size);
        None without codes. A factor ``model_form`` remains only when the study has other
        uncertain choices, which it then stands for. ``attrs["left_out"]`` lists, one
        phrase each, the choices' values with fewer than :data:`MIN_CONDITIONAL_BASE` base
        samples and the (value, output) pairs whose indices failed, with their base size N'.

    With ``convergence`` (:func:`sobol_by_model_convergence`) the result is the pair
    (table, convergences): the second a list of (choice, code, value, SobolConvergence), one
    per row block of the table, the indices followed on nested prefixes of the conditional
    design (its first 2^k base samples, k from log2(``min_base``), then all N'), their target
    ``opts["convergence_target"]``, the last prefix being the table's indices themselves.
    Each part's bootstrap generators for the smaller prefixes are the children of its
    indices' generator, so the indices do not depend on whether the convergence is computed.
    """
    codes = design_codes(outs)
    if not codes:
        return None
    problem = analysis_problem(design)
    keys = [(k, c) for k, c in ((info or {}).get("model") or {}).items()
            if isinstance(c, dict) and c.get("column") in codes]
    n_parts = sum(len(c["choices"]) for _, c in keys) * len(outs.columns)
    gens = iter(np.random.default_rng(rng).spawn(n_parts) if n_parts else [])
    tasks, heads, left_out = [], [], []
    for key, c in keys:
        factor, members = _factor_of(design, c["column"])
        for code, value in enumerate(c["choices"]):
            rows, sub, n = conditional_design(
                codes[c["column"]], code, problem=problem, n_base=design.n_base,
                second_order=design.second_order, factor=factor, others=len(members) > 1)
            children = [next(gens) for _ in outs.columns]
            if n < MIN_CONDITIONAL_BASE:
                left_out.append(f"{key} = {value} (N' = {n} base samples, fewer than "
                                f"{MIN_CONDITIONAL_BASE})")
                continue
            for name, child in zip(outs.columns, children, strict=True):
                task = dict(problem=sub, Y=outs[name].to_numpy()[rows], n_base=n,
                            second_order=False, num_resamples=opts["num_resamples"],
                            conf_level=opts["conf_level"], output_name=name,
                            nonfinite=rules.get(name, "error"),
                            labels=outs.index.to_numpy()[rows], rng=child)
                if convergence:  # spawning leaves the child's own draws unchanged
                    task["convergence"] = dict(rng=child.spawn(1)[0], min_base=min_base,
                                               target=opts["convergence_target"])
                tasks.append(task)
                heads.append((key, code, value, name, n))
    done = (parallel or _serial)(_conditional_task, tasks)
    out, convs = [], []
    for (key, code, value, name, n), res in zip(heads, done, strict=True):
        if isinstance(res, SfuqError):
            left_out.append(f"{name} under {key} = {value} (N' = {n}: {res})")
            continue
        if convergence:
            res, conv = res
            if isinstance(conv, SfuqError):  # the indices stand without their convergence
                left_out.append(f"the convergence of {name} under {key} = {value} (N' = {n}: "
                                f"{conv})")
            else:
                convs.append((key, code, value, conv))
        out.append(with_choice(res, key, code, value))
    by = pd.concat(out, ignore_index=True) if out else pd.DataFrame()
    by.attrs["left_out"] = left_out
    return by, convs


def convergence_by_model_tables(convs: list) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The tables ``sobol_convergence_by_model`` (the indices on each nested prefix of each
    choice's conditional design) and ``sobol_convergence_by_model_summary`` (the largest
    half-width at each one's full N' against the target), with ``choice``, ``model_code`` and
    ``model_value`` in front of the pooled tables' columns, from the convergences of
    :func:`sobol_by_model_convergence`."""
    full = pd.concat([with_choice(c.table, k, code, v) for k, code, v, c in convs],
                     ignore_index=True)
    summary = pd.DataFrame([{"choice": k, "model_code": code, "model_value": v, **c.summary()}
                            for k, code, v, c in convs])
    return full, summary


def _factor_of(design, column: str) -> tuple[str, tuple[str, ...]]:
    """The factor of a design that holds ``column`` (its group, e.g. the model form, or the
    column itself) and that factor's columns."""
    for g, members in (design.groups or {}).items():
        if column in members:
            return g, tuple(members)
    return column, (column,)


def _left_out_sentence(by: pd.DataFrame) -> str:
    """The sentence naming the parts of a split by model choice that have no rows (empty
    when none is left out)."""
    left = by.attrs.get("left_out") or []
    return (" Left out (no indices): " + "; ".join(left) + ".") if left else ""


def _by_model_section(rep, by: pd.DataFrame, labels: dict[str, str], info) -> None:
    """The conditional indices' table and figure."""
    rep.para("The model's form is uncertain in this study. Conditional on each model choice, "
             "the blocks of the design whose A and B rows both drew it form a Saltelli design "
             "of the model under that choice (every row of such a block has it): the table "
             "below gives the parameters' S1 and ST under each choice from those blocks alone "
             "(`n_base` of them), with SALib's estimators and bootstrap half-widths. They "
             "answer which parameter matters once the model is known; the `model_form` row "
             "above is the share of the choice itself."
             + _left_out_sentence(by))
    if not len(by):
        return
    rep.table("sobol_indices_by_model", by, "First- and total-order Sobol' indices of the "
              "parameters conditional on each value of each uncertain model choice, with "
              "confidence half-widths (n_base: base samples of the conditional design).")
    fig_ind = by.assign(output=[f"{o} | {k} = {v}" for o, k, v in
                                zip(by["output"], by["choice"], by["model_value"],
                                    strict=True)])
    titles = {o: f"{labels.get(o.split(' | ')[0], o.split(' | ')[0])}\n"
                 f"{o.split(' | ')[1]}" for o in fig_ind["output"].unique()}
    rep.figure("sobol_indices_by_model", plot_sobol_bars,
               (fig_ind[["output", "parameter", "S1", "S1_conf", "ST", "ST_conf"]],),
               "S1 and ST of the parameters under each model choice (one panel per output "
               "and choice) with confidence half-widths.", titles=titles)


def design_of(manifest: dict[str, Any], run: str = "sobol"):
    """The run's Saltelli design from its record in the manifest, with where it came from.

    Returns
    -------
    (sfuq.sampling.SaltelliDesign, str)

    Raises
    ------
    sfuq.errors.SfuqError
        If the run's record holds no design (``runs.<run>.design``): the layout is never
        guessed from the number of outputs.
    """
    rec = (manifest.get("runs") or {}).get(run) or {}
    if not rec.get("design"):
        raise SfuqError(f"{run} run: the manifest records no design (runs.{run}.design)")
    return SaltelliDesign.from_record(rec["design"]), "design record in the manifest"


def analysis_problem(design) -> dict[str, Any]:
    """The SALib analysis problem of a design (names, num_vars, groups as labels)."""
    p = design.salib_problem()
    return {k: v for k, v in p.items() if k != "bounds"}


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the Sobol' indices and their convergence."""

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

    if "convergence" not in summary:
        return
    rep.table("sobol_convergence_summary", summary["convergence"],
              "Largest S1/ST confidence half-width [-] at the full N against the target "
              "[-].")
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
    convergence_by_model_blocks(rep, summary)


def convergence_by_model_blocks(rep, summary: dict) -> None:
    """The convergence of the indices per model choice (:func:`convergence_by_model_tables`)
    and a figure per output and choice, when the study has an uncertain choice."""
    convs = summary.get("sobol_convergence_by_model")
    if not convs:
        return
    full, short = convergence_by_model_tables(convs)
    rep.para("The model's form is uncertain in this study: the indices conditional on each "
             "model choice (table `sobol_indices_by_model`) come from the blocks of the design "
             "whose A and B rows both drew it, N' base samples of a Saltelli design of the "
             "model under that choice. Their convergence is followed on nested prefixes of "
             "those blocks (the first 2^k of them in design order, then all N'), as the pooled "
             "indices' on prefixes of the design; the last prefix is the table's indices.")
    rep.table("sobol_convergence_by_model_summary", short,
              "Largest S1/ST confidence half-width [-] per model choice at its full N' "
              "against the target [-].")
    rep.table("sobol_convergence_by_model", full, "Sobol' indices per model choice on nested "
              "prefixes of its conditional design (first N base samples).", shown=False)
    labels = summary.get("sobol_labels", {})
    for key, _, value, c in convs:
        if not np.isfinite(c.table[["S1", "ST"]].to_numpy(dtype=float)).any():
            continue  # undefined indices (a constant output under the choice)
        label = labels.get(c.output) or c.output
        name = f"sobol_convergence_by_model_{slug(c.output)}_{slug(key)}_{slug(str(value))}"
        rep.figure(name, plot_convergence, (c,),
                   f"Convergence of the Sobol' indices of the {prose(label)} (`{c.output}`) "
                   f"under {key} = {value}, as its conditional design's base sample grows; "
                   "right: the largest half-width against the target.",
                   title=f"{label}, {key} = {value}")


# --------------------------------------------------------------------------------------------
# In-memory indices of every output, and the figures


def sobol_study(
    problem: dict,
    outputs: pd.DataFrame,
    *,
    n_base: int,
    second_order: bool,
    nonfinite: dict[str, str] | None = None,
    num_resamples: int = 100,
    conf_level: float = 0.95,
    target: float = 0.05,
    min_base: int = 8,
    rng=None,
    parallel=None,
) -> dict[str, tuple[SobolResult, SobolConvergence] | SfuqError]:
    """Sobol' indices and convergence for every output column.

    Parameters
    ----------
    problem : dict
        SALib-style problem (names, num_vars, optional groups).
    outputs : pandas.DataFrame
        From :func:`sobol_outputs`: index ``sample`` in design order, one column per output.
    n_base, second_order
        The design's record, as in :func:`sobol_indices`.
    nonfinite : dict, optional
        Rule per output name (see :func:`check_finite`); outputs not listed use "error".
    num_resamples, conf_level, target, min_base
        As in :func:`sobol_convergence`.
    rng : None, int, SeedSequence or Generator
        One child generator per output, in column order (SPEC 7).
    parallel : callable, optional
        ``parallel(fn, tasks) -> list`` mapping ``fn`` over the tasks in order (e.g. on
        worker processes); default a plain loop. The indices and the convergence of each
        output are independent tasks with their own generators, so the results do not depend
        on it.

    Returns
    -------
    dict
        Output name -> (SobolResult, SobolConvergence), or the SfuqError that stopped it (e.g.
        non-finite values under rule "error"), so that one bad output does not hide the others.
    """
    nonfinite = nonfinite or {}
    samples = outputs.index.to_numpy()
    if not np.array_equal(samples, np.arange(samples.size)):
        raise SfuqError(
            "Sobol outputs: samples must be 0..N-1 in design order "
            f"(got {samples.size} samples from {samples.min()} to {samples.max()})"
        )
    children = np.random.default_rng(rng).spawn(len(outputs.columns))
    tasks = []
    for name, child in zip(outputs.columns, children, strict=True):
        a, b = child.spawn(2)
        common = dict(problem=problem, Y=outputs[name].to_numpy(), n_base=n_base,
                      second_order=second_order,
                      num_resamples=num_resamples, conf_level=conf_level, output_name=name,
                      nonfinite=nonfinite.get(name, "error"), labels=samples)
        tasks.append((dict(common, rng=a), dict(common, rng=b, target=target,
                                                min_base=min_base)))
    done = (parallel or _serial)(_sobol_task, tasks)
    return dict(zip(outputs.columns, done, strict=True))


def _serial(fn, tasks):
    return [fn(t) for t in tasks]


def _sobol_task(task):
    """One output of :func:`sobol_study`: its indices, then its convergence, which reuses them
    at the full N (picklable for worker processes). Returns (SobolResult, SobolConvergence) or
    the SfuqError that stopped it."""
    indices_kw, convergence_kw = task
    try:
        res = sobol_indices(**indices_kw)
        return res, sobol_convergence(**convergence_kw, full=res)
    except SfuqError as exc:
        return exc


def plot_sobol_bars(indices: pd.DataFrame, *, ncols: int = 2,
                    titles: dict[str, str] | None = None) -> Figure:
    """Bar chart of S1 and ST with confidence half-widths, one panel per output.

    Parameters
    ----------
    indices : pandas.DataFrame
        Concatenated :attr:`SobolResult.indices` tables (columns ``output``, ``parameter``,
        ``S1``, ``S1_conf``, ``ST``, ``ST_conf``).
    ncols : int
        Panels per row.
    titles : dict, optional
        Panel title per output name (e.g. the output's description with unit); default the
        output name.

    Returns
    -------
    matplotlib.figure.Figure
        A constant output (NaN indices) gets an empty panel marked "indices undefined".
    """
    titles = titles or {}
    fig, panels, x = per_output_panels(indices, ncols)
    for ax, out, t in panels:
        ax.bar(x - 0.2, t["S1"], 0.4, yerr=t["S1_conf"], capsize=2, color="#4c72b0",
               label="first order $S_1$")
        ax.bar(x + 0.2, t["ST"], 0.4, yerr=t["ST_conf"], capsize=2, color="#dd8452",
               label="total order $S_T$")
        ax.set_ylabel("Sobol' index [-]")
        lo = (t["S1"] - t["S1_conf"]).to_numpy(dtype=float)
        hi = (t["ST"] + t["ST_conf"]).to_numpy(dtype=float)
        if np.isfinite(lo).any() and np.isfinite(hi).any():
            ax.set_ylim(min(-0.05, float(np.nanmin(lo)) - 0.02),
                        max(1.05, float(np.nanmax(hi)) + 0.02))
        else:
            ax.set_ylim(-0.05, 1.05)
            ax.text(0.5, 0.5, "indices undefined\n(constant output)", transform=ax.transAxes,
                    ha="center", va="center", color="0.4")
        ax.set_title(titles.get(out, out), fontsize="medium")
    panels[0][0].legend(fontsize="small", loc="upper left")
    fig.suptitle("Sobol' indices with confidence half-widths")
    return fig


def plot_s2_heatmap(result: SobolResult) -> Figure:
    """Heatmap of the second-order indices of one output.

    Parameters
    ----------
    result : SobolResult
        With second-order indices.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import seaborn as sns
    from matplotlib.figure import Figure

    m = result.s2_matrix()
    labels = [n.replace("_", " ") for n in m.index]
    n = len(labels)
    fig = Figure(figsize=(1.0 + 0.75 * n + 2, 0.75 * n + 1.5), layout="constrained")
    ax = fig.subplots()
    vmax = max(0.05, float(np.nanmax(np.abs(m.to_numpy()))) if np.isfinite(m.to_numpy()).any()
               else 0.05)
    sns.heatmap(m, ax=ax, annot=True, fmt=".2f", cmap="vlag", vmin=-vmax, vmax=vmax,
                xticklabels=labels, yticklabels=labels, annot_kws={"fontsize": "small"},
                cbar_kws={"label": "second-order index $S_{ij}$ [-]"})
    ax.set_title(f"Second-order Sobol' indices: {result.output}")
    return fig


def plot_convergence(conv: SobolConvergence, *, title: str | None = None) -> Figure:
    """S1 and ST with confidence bands against the number of base samples, one output.

    Parameters
    ----------
    conv : SobolConvergence
    title : str, optional
        Description of the output for the title (default its name).

    Returns
    -------
    matplotlib.figure.Figure
        Left: indices with bands (the axis shows [-0.2, 1.2]; the noisy estimates of the
        smallest N may leave it); right: the largest half-width against N with the target.
    """
    import seaborn as sns

    t = conv.table
    names = list(dict.fromkeys(t["parameter"]))
    colours = dict(zip(names, sns.color_palette("tab10", len(names)), strict=False))
    fig, ax1, ax2 = two_panels()
    for name in names:
        g = t[t["parameter"] == name]
        c = colours[name]
        ax1.plot(g["n_base"], g["ST"], "-o", ms=3, color=c, label=name.replace("_", " "))
        ax1.fill_between(g["n_base"], g["ST"] - g["ST_conf"], g["ST"] + g["ST_conf"],
                         color=c, alpha=0.15, lw=0)
        ax1.plot(g["n_base"], g["S1"], "--", color=c, lw=1)
    log_axis(ax1, "x", base=2)
    ax1.set_xlabel("base samples N [-]")
    ax1.set_ylabel("Sobol' index [-] (solid $S_T$, dashed $S_1$)")
    ax1.set_ylim(-0.2, 1.2)
    ax1.set_title("indices with confidence bands", fontsize="medium")
    ax1.legend(fontsize="x-small", ncols=2)
    worst = t.groupby("n_base")[["S1_conf", "ST_conf"]].max()
    ax2.plot(worst.index, worst["S1_conf"], "-o", ms=3, label="largest $S_1$ half-width")
    ax2.plot(worst.index, worst["ST_conf"], "-s", ms=3, label="largest $S_T$ half-width")
    ax2.axhline(conv.target, color="k", ls="--", lw=1, label=f"target {conv.target:g}")
    log_axis(ax2, "x", base=2)
    finite = worst.to_numpy(dtype=float)
    if (np.isfinite(finite) & (finite > 0)).any():
        log_axis(ax2, "y")
    else:
        ax2.text(0.5, 0.5, "indices undefined\n(constant output)", transform=ax2.transAxes,
                 ha="center", va="center", color="0.4")
    ax2.set_xlabel("base samples N [-]")
    ax2.set_ylabel(f"confidence half-width at {100 * _conf(t):.0f}% [-]")
    verdict = "met" if conv.met else "not met"
    ax2.set_title(f"largest half-width: target {verdict}", fontsize="medium")
    ax2.legend(fontsize="small")
    ns = t["n_base"].to_numpy(dtype=float)
    lim = (ns.min(), ns.max()) if ns.min() < ns.max() else (ns.min() / 2, ns.max() * 2)
    for ax in (ax1, ax2):  # explicit: an all-NaN (constant) output gives no data limits
        ax.set_xlim(*lim)
    fig.suptitle(f"Convergence of the Sobol' indices: {title or conv.output}")
    return fig


def _conf(t: pd.DataFrame) -> float:
    return float(t.attrs.get("conf_level", 0.95))


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _indices_task(task):
    """Sobol' indices of one output of one study (picklable for the report's workers)."""
    try:
        return sobol_indices(**task)
    except SfuqError as exc:
        return exc


def _shared_outputs(ctx, have) -> list[str]:
    """The Sobol' outputs every study has; the others go to ``ctx.left_out``."""
    outs = {s.label: list(s.states["sobol"].columns) for s in have}
    shared = [n for n in outs[have[0].label] if all(n in outs[s.label] for s in have)]
    for s in have:
        extra = [n for n in outs[s.label] if n not in shared]
        if extra:
            ctx.left_out.append(f"{s.label}: Sobol' output(s) {', '.join(extra)} (not in every "
                                "study)")
    return shared


def _index_tasks(ctx, have, shared):
    """One task of :func:`_indices_task` per (study, shared output), with the keys."""
    opts = ctx.opts
    tasks, keys = [], []
    gens = iter(ctx.rng.spawn(len(shared) * len(have)))
    for s in have:
        design, _ = design_of(s.manifest)
        problem, second = analysis_problem(design), design.second_order
        specs = {sp.name: sp for sp in specs_of(s.info("sobol"))}
        analyses = dict(s.manifest.get("analyses") or {})
        clip = ceiling_clip(analyses, s.manifest)
        rules = {n: sobol_rule(sp, clip) for n, sp in specs.items()}
        rules.update(analyses.get("sobol_nonfinite") or {})
        frame = s.states["sobol"]
        for name in shared:
            tasks.append(dict(problem=problem, Y=frame[name].to_numpy(), n_base=design.n_base,
                              second_order=second,
                              num_resamples=opts["num_resamples"], conf_level=opts["conf_level"],
                              rng=next(gens), output_name=name,
                              nonfinite=rules.get(name, "error"),
                              labels=frame.index.to_numpy()))
            keys.append((s.label, name))
    return tasks, keys


def _ranking_rows(ctx, have, shared, by) -> pd.DataFrame:
    """S_T, its half-width and rank per (output, parameter), one column group per study."""
    rows = []
    for name in shared:
        params: list[str] = []
        for s in have:
            r = by[(s.label, name)]
            if not isinstance(r, SfuqError):
                params += [p for p in r.indices["parameter"] if p not in params]
        for p in params:
            row = {"output": name, "parameter": p}
            for s in have:
                r = by[(s.label, name)]
                if isinstance(r, SfuqError):
                    row[f"{s.label} ST"] = np.nan
                    row[f"{s.label} ST_conf"] = np.nan
                    row[f"{s.label} rank"] = np.nan
                    continue
                t = r.indices.set_index("parameter")
                order = t["ST"].rank(ascending=False, method="min")
                row[f"{s.label} ST"] = t["ST"].get(p, np.nan)
                row[f"{s.label} ST_conf"] = t["ST_conf"].get(p, np.nan)
                row[f"{s.label} rank"] = order.get(p, np.nan)
            rows.append(row)
        for s in have:
            r = by[(s.label, name)]
            if isinstance(r, SfuqError):
                ctx.left_out.append(f"{s.label}: Sobol' output {name} not analysed ({r})")
    t = pd.DataFrame(rows)
    base = have[0].label
    t["_order"] = t["output"].map({n: i for i, n in enumerate(shared)})
    t = t.sort_values(["_order", f"{base} rank"], kind="stable").drop(columns="_order")
    return t.reset_index(drop=True)


def compare_sobol(ctx) -> bool:
    """The comparison of the Sobol' rankings (:meth:`Sobol.compare`): the total-order indices
    and ranks of every output the studies share, recomputed from each study's merged
    reductions."""
    rep, opts = ctx.rep, ctx.opts
    rep.heading("Sobol' rankings")
    have = ctx.comparable("sobol", "sobol", "the Sobol' rankings", "rankings")
    if have is None:
        return False
    shared = _shared_outputs(ctx, have)
    if not shared:
        rep.para("The studies share no Sobol' output.")
        return False
    tasks, keys = _index_tasks(ctx, have, shared)
    done = ctx.parallel(_indices_task, tasks)
    t = _ranking_rows(ctx, have, shared, dict(zip(keys, done, strict=True)))
    rep.para(
        f"Total-order Sobol' indices S_T (SALib, {100 * opts['conf_level']:g}% confidence "
        f"half-widths from {opts['num_resamples']} bootstrap resamples) and the rank of each "
        "parameter (1 = largest S_T) for every output the studies share, ordered by the "
        "baseline's ranking. The indices of each study are recomputed from its merged "
        "reductions, with the non-finite rules of its own report.")
    shown = pd.DataFrame({"output": t["output"], "parameter": t["parameter"]})
    for s in have:
        shown[f"{s.label} S_T"] = [pm(a, b) for a, b in zip(t[f"{s.label} ST"],
                                                         t[f"{s.label} ST_conf"], strict=True)]
        shown[f"{s.label} rank"] = t[f"{s.label} rank"].map(
            lambda v: "-" if not np.isfinite(v) else str(int(v)))
    rep.table("sobol_rankings", t, "Sobol' rankings side by side.", shown=shown)
    ctx.summary.extend(leader_lines(t, [s.label for s in ctx.studies], "S_T"))
    _compare_by_model(ctx, have, shared)
    return True


def study_sobol_by_model(study, opts: dict, parallel=None) -> pd.DataFrame | None:
    """The table ``sobol_indices_by_model`` of a study's own report (:func:`sobol_by_model`
    of its merged outputs with its non-finite rules and the generator its report gives it,
    :func:`sobol_by_model_rng`), with ``rank`` (1 = largest S_T of the output
    under the choice value) added; None without a split. ``opts``: ``num_resamples`` and
    ``conf_level``."""
    design, _ = design_of(study.manifest)
    frame = study.states["sobol"]
    specs = {sp.name: sp for sp in specs_of(study.info("sobol"))}
    analyses = dict(study.manifest.get("analyses") or {})
    clip = ceiling_clip(analyses, study.manifest)
    rules = {n: sobol_rule(sp, clip) for n, sp in specs.items()}
    rules.update(analyses.get("sobol_nonfinite") or {})
    by = sobol_by_model(design, frame, study.info("sobol"), rules, opts,
                        sobol_by_model_rng(study.report_rng(Sobol), frame), parallel)
    if by is None or not len(by):
        return None
    by = by.copy()
    by["rank"] = by.groupby(["choice", "model_value", "output"], sort=False)["ST"].rank(
        ascending=False, method="min")
    return by


def _compare_by_model(ctx, have, shared) -> bool:
    """The Sobol' indices per model choice (``sobol_indices_by_model`` of each study's report)
    of the shared outputs, side by side (part of :func:`compare_sobol`)."""
    tables = {}
    for s in have:
        by = study_sobol_by_model(s, ctx.opts, ctx.parallel)
        tables[s.label] = None if by is None else by[by["output"].isin(shared)]
    return compare_by_model(
        ctx, tables, name="sobol_indices_by_model_comparison",
        what="the Sobol' indices", keys=["output", "parameter"],
        values=["n_base", "S1", "S1_conf", "ST", "ST_conf", "rank"], differences=["ST", "S1"],
        also=["rank"],
        intro="S1 and ST [-] with their confidence half-widths (`_conf`, SALib's bootstrap), "
              "`n_base` the base samples of the choice's conditional design (blocks whose A "
              "and B rows drew it), `rank` 1 for the largest ST of the output under the "
              "choice. The pooled comparison above gives no interval for a difference of "
              "indices, nor does this one.")


register(Sobol())
