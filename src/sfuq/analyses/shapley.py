"""Shapley effects of the study's outputs (run ``shapley``): design, reduction, merge, section.

The run evaluates a Shapley design (:func:`sfuq.stats.shapley.shapley_design`) of the study's
priors, correlated or not: first ``n_var`` independent draws of the joint prior, then the
nested blocks of Song, Nelson and Staum's (2016) estimator, each block drawing a subset J of the
parameters from the Gaussian copula's conditional given the others. Every row is solved at the run's
``points`` and its ceiling found at the run's ``ceiling_pressures``.

The outputs (:func:`output_specs`) are the ceiling at each pressure
(``ceiling_<p>bar`` [Earth masses]), log10 of the launch mass at each point
(``log10_launch_mass_<m>ME_<p>bar`` [log10 kg]) and those outputs of the Sobol' study
(:data:`sfuq.outputs.SOBOL_OUTPUTS`) whose evaluation point the run holds, under the same
names, so that a Shapley effect and the Sobol' indices of one output can be set side by side.

The design is stored in the run's record in the manifest (``design``) without its orderings,
which can be many: the orderings come from a generator of their own, whose seed
(``orderings.entropy``, ``orderings.spawn_key``) and SHA-256 the record keeps, and
:func:`sfuq.runs.shapley.design_layout` draws them again and checks them against that hash.

The reduction of a chunk is, like the Sobol' one, one float64 per design row and output with the
row's index, plus the parameter values of the rows among the ``n_var`` independent draws (for
the rank correlations the sample realizes); the merge places the rows in design order. The
section estimates the effects and their bootstrap intervals (:func:`sfuq.stats.shapley.
shapley_effects`) and their convergence with the number of orderings
(:func:`sfuq.stats.shapley.shapley_convergence`) for every output, independent tasks on the report's
workers, and shows the correlation matrix used, the realized rank correlations, and, under
independent priors, the first-order and total Sobol' indices of a ``sobol`` run of the same
study next to the effects. An effect whose interval lies below zero is flagged
(:func:`flag_negative`): a Shapley effect cannot be negative.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..errors import SfuqError
from ..figstyle import log_axis, per_output_panels, two_panels
from ..outputs import SOBOL_OUTPUTS, OutputSpec
from ..runs.shapley import design_layout
from ..stats.shapley import (
    shapley_convergence,
    shapley_effects,
)
from .base import Analysis, ReportContext, chunk_is_empty, nonempty_parts
from .common import (
    OutputFold,
    ceiling_clip,
    fmt,
    leader_lines,
    nonfinite_option,
    prose,
    reduce_outputs,
    slug,
    with_choice,
)
from .registry import register

if TYPE_CHECKING:
    from matplotlib.figure import Figure

_METHOD = {"spearman": "Spearman", "kendall": "Kendall"}

CONVERGENCE_BOOT = 200
"""Bootstrap replicates per step of the convergence table (at most the report's ``n_boot``)."""


# --------------------------------------------------------------------------------------------
# Outputs


def _mass_label(m: float) -> str:
    return f"{m:g} Earth mass" + ("" if m == 1 else "es")


def output_specs(info: dict[str, Any]):
    """The outputs of a ``shapley`` run (see the module docstring), in report order.

    Parameters
    ----------
    info : dict
        The run's record: ``ceiling_pressures`` [bar] and ``points`` ((planet mass [Earth
        masses], pressure [bar]) pairs).

    Returns
    -------
    tuple of sfuq.outputs.OutputSpec
    """
    pressures = [float(p) for p in info.get("ceiling_pressures") or []]
    points = [(float(m), float(p)) for m, p in info.get("points") or []]
    known = {s.name: s for s in SOBOL_OUTPUTS}
    specs: dict[str, OutputSpec] = {}
    for p in pressures:
        name = f"ceiling_{p:g}bar"
        specs[name] = known.get(name) or OutputSpec(
            name, "ceilings", "ceiling", p, None, False, f"ceiling at {p:g} bar [Earth masses]")
    for m, p in points:
        name = f"log10_launch_mass_{m:g}ME_{p:g}bar"
        specs[name] = known.get(name) or OutputSpec(
            name, "points", "launch_mass", p, m, True,
            f"log10 launch mass at {_mass_label(m)}, {p:g} bar [log10 kg]")

    def close(a, b):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=0.0)

    for s in SOBOL_OUTPUTS:
        if s.name in specs:
            continue
        if s.table == "ceilings":
            held = any(close(s.surface_pressure, p) for p in pressures)
        else:
            held = any(close(s.planet_mass, m) and close(s.surface_pressure, p)
                       for m, p in points)
        if held:
            specs[s.name] = s
    return tuple(specs.values())


# --------------------------------------------------------------------------------------------
# The analysis


@dataclass
class ShapleyState:
    """The merged reductions of a ``shapley`` run.

    Attributes
    ----------
    outputs : pandas.DataFrame
        Index ``sample`` (design row, 0 .. rows - 1), one column per output [unit of the output].
    draws : pandas.DataFrame
        The ``n_var`` independent draws of the joint prior: index ``sample``, one column per
        sampled parameter [units of the parameters].
    skipped : dict
        Output name -> why it could not be built.
    by_model : list of (dict, pandas.DataFrame)
        With an uncertain model choice: per (choice, value) design of the run's record
        ``design_by_model`` (:func:`sfuq.runs.shapley.by_model_designs`) its record and its
        outputs (index ``sample``, 0 .. its rows - 1, the columns of ``outputs``).
    """

    outputs: pd.DataFrame
    draws: pd.DataFrame
    skipped: dict = field(default_factory=dict)
    by_model: list = field(default_factory=list)


class Shapley(Analysis):
    """Shapley effects with bootstrap intervals and their convergence."""

    name = "shapley"
    after = ("sobol",)  # the Sobol' indices it compares with
    run = "shapley"
    order = 90
    summary_order = 90
    seed_index = 8
    cost_rank = 7
    options = (nonfinite_option(
        "shapley_nonfinite", "shapley",
        lambda cfg: [o.name for o in output_specs({"ceiling_pressures": cfg.ceiling_pressures,
                                                   "points": cfg.points})],
        "non-finite rule per Shapley output, overriding the output's own (a ceiling is "
        "clipped at `ceiling_clip`, a point output is refused)"),)
    tables = ("points", "ceilings")
    version = 1
    columns = None  # the outputs and the sampled parameters (named in the run's record)

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def findings(self, summary: dict):
        """See :meth:`Analysis.findings`: the Shapley effects of the ceiling, when no Sobol'
        indices (summary entry ``sobol``) say what drives it."""
        if summary.get("sobol") is not None:
            return []
        lead = [x for x in summary_lines(summary) if x.startswith("Shapley effects of the "
                                                                  "ceiling")][:1]
        return [(x, ("shapley_effects",), (x,)) for x in lead]

    def compare(self, ctx) -> bool:
        """See :func:`compare_shapley`."""
        return compare_shapley(ctx)

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}

        design = info.get("design")
        if not isinstance(design, dict):
            raise SfuqError("shapley run: the run's record holds no design")
        out = reduce_outputs(columns, output_specs(info), skip_missing=True)
        names = list(design.get("columns") or design["names"])  # the stored columns
        src = columns.get("ceilings") or columns.get("points")
        if src is None:
            raise SfuqError("shapley run: a chunk holds neither points nor ceilings")
        s = np.asarray(src["sample"], dtype=np.int64)
        first_rows = np.unique(s, return_index=True)[1]
        first_rows = first_rows[s[first_rows] < int(design["n_var"])]
        missing = [n for n in names if n not in src]
        if missing:
            raise SfuqError(f"shapley run: parameter column(s) {missing} missing")
        x = np.column_stack([np.asarray(src[n], dtype=float)[first_rows] for n in names]
                            ).reshape(first_rows.size, len(names))
        return {**out, "draw_sample": s[first_rows], "draws": x}

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        design = info.get("design")
        if not isinstance(design, dict):
            raise SfuqError("shapley run: the run's record holds no design")
        params = design.get("columns") or design.get("names")
        if not isinstance(params, list) or not all(isinstance(p, str) for p in params):
            raise SfuqError("shapley run: the run's record design.names is not a list of "
                            "parameter names (run the study again)")
        params = list(params)
        splits = info.get("design_by_model") or []
        if not isinstance(splits, list):
            raise SfuqError("shapley run: the run's record design_by_model is not a list of "
                            "per-choice designs (run the study again)")
        rows, n_var = (design.get(k) for k in ("rows", "n_var"))
        for k, v in (("rows", rows), ("n_var", n_var)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise SfuqError(f"shapley run: the run's record design.{k} is not a count of "
                                "rows (run the study again)")
        total = rows
        for i, rec in enumerate(splits):
            sub = rec.get("design") if isinstance(rec, dict) else None
            n = sub.get("rows") if isinstance(sub, dict) else None
            if (not isinstance(sub, dict) or isinstance(n, bool) or not isinstance(n, int)
                    or n < 1):
                raise SfuqError(f"shapley run: the run's record design_by_model[{i}].design."
                                "rows is not a count of rows (run the study again)")
            if rec.get("offset") != total or isinstance(rec.get("offset"), bool):
                raise SfuqError(f"shapley run: the run's record design_by_model[{i}].offset: "
                                "the per-choice designs do not follow the run's design row "
                                "after row (run the study again)")
            total += n
        fold, dsamples, draws = OutputFold("shapley", total), [], []
        for p in parts:
            fold.add(p)
            dsamples.append(np.asarray(p["draw_sample"], dtype=np.int64))
            draws.append(np.asarray(p["draws"], dtype=float).reshape(-1, len(params)))
        outs = fold.frame()
        names, skipped = fold.names, fold.skipped
        if names and not np.array_equal(outs.index.to_numpy(), np.arange(total)):
            raise SfuqError(f"shapley run: the chunks hold {len(outs)} distinct rows of a "
                            f"design of {total} (rows 0 .. {total - 1} each once are needed)")
        by_model = []
        if splits:
            for rec in splits:
                start = int(rec["offset"])
                part = outs.iloc[start: start + int(rec["design"]["rows"])]
                by_model.append((rec, part.set_index(pd.RangeIndex(len(part), name="sample"))))
            outs = outs.iloc[:rows]
        x = pd.DataFrame(np.concatenate(draws), index=pd.Index(np.concatenate(dsamples),
                                                               name="sample"),
                         columns=params).sort_index()
        if not np.array_equal(x.index.to_numpy(), np.arange(n_var)):
            raise SfuqError(f"shapley run: the chunks hold {len(x)} of the {n_var} independent "
                            "draws")
        return ShapleyState(outs, x, skipped, by_model)

    def section(self, rep, state: ShapleyState, ctx: ReportContext) -> None:
        _section(rep, state, ctx)


# --------------------------------------------------------------------------------------------
# Rank correlations of the independent draws


def rank_matrix(x: np.ndarray, method: str = "spearman") -> np.ndarray:
    """Rank correlation matrix of the columns of ``x`` [-] (Spearman's rho or Kendall's tau)."""
    from scipy import stats

    x = np.asarray(x, dtype=float)
    d = x.shape[1]
    out = np.eye(d)
    for i in range(d):
        for j in range(i + 1, d):
            if method == "kendall":
                r = stats.kendalltau(x[:, i], x[:, j]).statistic
            else:
                r = stats.spearmanr(x[:, i], x[:, j]).statistic
            out[i, j] = out[j, i] = r
    return out


def rank_sd(r, n: int, method: str = "spearman"):
    """Approximate sampling sd of atanh of a rank correlation r from n draws [-].

    Spearman: sqrt((1 + r^2 / 2) / (n - 3)) (Bonett and Wright 2000, Psychometrika 65, 23);
    Kendall: sqrt(0.437 / (n - 4)) (Fieller, Hartley and Pearson 1957, Biometrika 44, 470).
    """
    r = np.asarray(r, dtype=float)
    if method == "kendall":
        return np.full(r.shape, math.sqrt(0.437 / max(n - 4, 1)))
    return np.sqrt((1.0 + r**2 / 2.0) / max(n - 3, 1))


def rank_correlation_table(draws: pd.DataFrame, correlation: dict[str, Any] | None,
                           pearson: np.ndarray, conf_level: float) -> pd.DataFrame:
    """Requested against realized rank correlations of every pair of sampled parameters.

    Parameters
    ----------
    draws : pandas.DataFrame
        The independent draws, one column per parameter [units of the parameters].
    correlation : dict or None
        The prior file's ``[correlation]`` table as recorded (``method``, ``pairs``); None for
        independent priors.
    pearson : numpy.ndarray, shape (d, d)
        The copula's correlation matrix used [-].
    conf_level : float
        Level of the interval around the requested value.

    Returns
    -------
    pandas.DataFrame
        One row per pair: ``parameter_1``, ``parameter_2``, ``method``, ``requested`` (0 for a
        pair the file does not list), ``pearson`` (the copula's), ``realized`` (of the
        ``n`` draws), ``low`` and ``high`` (the range a sample of that size realizes with
        probability ``conf_level`` if the requested value holds, from the sd of atanh of
        :func:`rank_sd`), ``z`` (the realized value's distance from the requested one in those
        sds) and ``listed`` (whether the file names the pair) [-].
    """
    from scipy import stats

    names = list(draws.columns)
    method = (correlation or {}).get("method", "spearman")
    want = np.eye(len(names))
    listed = np.zeros((len(names), len(names)), dtype=bool)
    for a, b, r in (correlation or {}).get("pairs", []):
        i, j = names.index(a), names.index(b)
        want[i, j] = want[j, i] = float(r)
        listed[i, j] = listed[j, i] = True
    n = len(draws)
    got = rank_matrix(draws.to_numpy(dtype=float), method)
    zq = float(stats.norm.ppf(0.5 + conf_level / 2.0))
    rows = []
    for i in range(len(names)):
        for j in range(i + 1, len(names)):
            sd = float(rank_sd(want[i, j], n, method))
            centre = math.atanh(want[i, j])
            z = (math.atanh(float(np.clip(got[i, j], -1 + 1e-15, 1 - 1e-15))) - centre) / sd
            rows.append({"parameter_1": names[i], "parameter_2": names[j], "method": method,
                         "requested": want[i, j], "pearson": float(pearson[i, j]),
                         "realized": float(got[i, j]), "low": math.tanh(centre - zq * sd),
                         "high": math.tanh(centre + zq * sd), "z": z,
                         "listed": bool(listed[i, j]), "n": n})
    return pd.DataFrame(rows)


# --------------------------------------------------------------------------------------------
# The section


def _task(task):
    """One independent piece of the section (picklable for the report's workers)."""
    kind, kw = task
    try:
        if kind == "effects":
            return shapley_effects(**kw)
        return shapley_convergence(**kw)
    except SfuqError as exc:
        return exc


def _rules(ctx: ReportContext, specs) -> dict[str, str]:
    return rules_of(ctx.analyses, ctx.manifest, specs)


def rules_of(analyses: dict, manifest: dict, specs) -> dict[str, str]:
    """The non-finite rule of each Shapley output of a study: a ceiling clipped at
    ``ceiling_clip``, a point output refused, unless ``[analyses] shapley_nonfinite`` says
    otherwise."""
    clip = ceiling_clip(analyses, manifest)
    rules = {s.name: (f"clip:{clip:g}" if s.table == "ceilings" else "error") for s in specs}
    rules.update(analyses.get("shapley_nonfinite") or {})
    return rules


def _design_text(rep, layout: dict, conf: float, n_boot: int) -> None:
    """The section's heading and its description of the design and the intervals."""
    names = list(layout["names"])
    d = len(names)
    exact = layout["variant"] == "exact"
    rep.heading("Shapley effects (run `shapley`)")
    orderings = (f"all {d}! = {layout['n_perm']} orderings of the {d} parameters, through "
                 f"the {layout['n_blocks']} subsets costed once each" if exact else
                 f"{layout['n_perm']} random orderings of the {d} parameters")
    rep.para(
        f"Shapley effects (Owen 2014) rank the {d} sampled parameters ({', '.join(names)}) "
        "by the share of each output's variance they account for, and stay defined when the "
        "priors are dependent, unlike Sobol' indices. Estimator of Song, Nelson and Staum "
        f"(2016) with the cost E[Var(Y | X_-J)]: {orderings}; each subset J costed from "
        f"{layout['n_outer']} outer draw(s) of the other parameters with {layout['n_inner']} "
        "draws of J each from the Gaussian copula's closed-form conditional; Var(Y) from "
        f"{layout['n_var']} independent draws; {layout['rows']} model evaluations in all. "
        f"Intervals: {100 * conf:g}% bootstrap percentile intervals from {n_boot} replicates "
        f"(resampling the {'outer draws of every subset' if exact else 'orderings'} together "
        "with the Var(Y) draws). The effects sum to one by construction: the last increment "
        "of every ordering uses the same Var(Y) estimate that normalizes them, so every "
        "estimate and every bootstrap replicate sums to one up to rounding, and the sums "
        "below check the arithmetic, not the convergence."
    )
    grouped = [(n, [layout["columns"][j] for j in p]) for n, p in
               zip(names, layout.get("players") or [], strict=False) if len(p) > 1]
    for name, members in grouped:
        rep.para(f"The uncertain model choices ({', '.join(members)}) are one player, "
                 f"`{name}`: they are resampled together, so its effect is the share of each "
                 "output's variance that is model form, against the parameters.")


def _dependence_block(rep, state: ShapleyState, ctx: ReportContext, layout: dict,
                      conf: float) -> None:
    """The dependence of the priors: the copula's correlation used by the design and the rank
    correlations its independent draws realize."""
    info = ctx.info
    names = list(layout.get("columns") or layout["names"])  # the copula's variables
    correlation = info.get("correlation")
    correlated = bool(info.get("correlated"))
    rep.heading("Dependence of the priors", 3)
    pearson = np.asarray(layout["correlation"], dtype=float)
    if correlated:
        pairs = "; ".join(f"{a} ~ {b}: {r:g}" for a, b, r in correlation["pairs"])
        rep.para(
            f"The priors correlate {len(correlation['pairs'])} pair(s) of parameters "
            f"({_METHOD.get(correlation['method'], correlation['method'])} rank correlations "
            f"{pairs}), realized through a "
            f"Gaussian copula whose correlation of the normal scores is "
            f"{correlation.get('conversion', '')} (Kruskal 1958); every marginal is the prior "
            "itself. Under dependence a parameter's effect includes the share of the variance "
            "it carries through its correlated partners (Owen and Prieur 2017): a parameter "
            "with little influence of its own can get a clear effect, and two parameters that "
            "push an output in opposite directions and rise together shrink its variance and "
            "each other's effects.")
    else:
        rep.para("The priors are independent (the copula's correlation matrix is the "
                 "identity).")
    rep.table("shapley_correlation_matrix",
              pd.DataFrame(pearson, columns=names).assign(parameter=names)[["parameter",
                                                                            *names]],
              "Correlation matrix of the Gaussian copula used by the design (Pearson "
              "correlation of the normal scores) [-].")
    ranks = rank_correlation_table(state.draws, correlation if correlated else None, pearson,
                                   conf)
    if len(ranks):
        inside = (ranks["realized"] >= ranks["low"]) & (ranks["realized"] <= ranks["high"])
        shown = ranks[ranks["listed"]] if ranks["listed"].any() else None
        which = ("the pairs the prior file lists (the CSV holds every pair, the others "
                 "requested as 0)" if shown is not None else
                 "every pair, all requested as 0 (in the CSV)")
        rep.table("shapley_rank_correlations", ranks,
                  f"Requested and realized {_METHOD[ranks['method'].iloc[0]]} rank "
                  f"correlations of the {len(state.draws)} independent draws of the design, "
                  f"{which}; low/high: the {100 * conf:g}% range of a sample of that size "
                  "around the requested value [-].",
                  shown=shown if shown is not None else False)
        rep.para(f"{int(inside.sum())} of {len(ranks)} pairs realize a rank correlation within "
                 f"the {100 * conf:g}% range around the requested one (largest distance "
                 f"{fmt(float(np.abs(ranks['z']).max()))} sampling sds).")
        ctx.summary["shapley_ranks"] = ranks
    method = (correlation or {}).get("method", "spearman") if correlated else "spearman"
    realized = rank_matrix(state.draws.to_numpy(dtype=float), method)
    rep.figure("shapley_correlation", plot_correlation,
               (names, pearson, realized, len(state.draws)),
               "Left: the copula's correlation matrix used by the design; right: the rank "
               "correlations realized by its independent draws.")


def _output_tasks(outs: pd.DataFrame, layout: dict, rules: dict, conf: float, n_boot: int,
                  gens) -> list:
    """The tasks of :func:`_output_results` for the outputs ``outs`` of the design ``layout``:
    per column its effects and its convergence, from its pair of generators of ``gens``
    (effects, convergence)."""
    tasks = []
    for col, (a, b) in zip(outs.columns, gens, strict=True):
        common = dict(Y=outs[col].to_numpy(), layout=layout, conf_level=conf, output_name=col,
                      nonfinite=rules.get(col, "error"))
        tasks.append(("effects", dict(common, n_boot=n_boot, rng=a)))
        tasks.append(("convergence", dict(common, n_boot=min(n_boot, CONVERGENCE_BOOT),
                                          rng=b)))
    return tasks


def _output_results(outs: pd.DataFrame, rules: dict, done: list):
    """The rows of the non-finite table, the effects tables, the rows of the sums and the
    convergences of the outputs ``outs`` from the results ``done`` of their
    :func:`_output_tasks`."""
    rule_rows, tables, sums, convs = [], [], [], []
    for k, col in enumerate(outs.columns):
        res, conv = done[2 * k], done[2 * k + 1]
        if isinstance(res, SfuqError):
            rule_rows.append({"output": col, "rule": rules.get(col, "error"),
                              "status": f"not analysed: {res}"})
            continue
        rec = res.nonfinite
        rule_rows.append({"output": col, "rule": rec["rule"],
                          "status": "constant output: effects undefined" if res.constant
                          else "analysed", "n": rec["n"], "non-finite": rec["n_nonfinite"],
                          "replaced": rec["n_replaced"]})
        tables.append(res.table)
        sums.append({"output": col, "sum": res.total, "sum_low": res.total_interval[0],
                     "sum_high": res.total_interval[1], "sum_minus_1": res.total - 1.0,
                     "variance": res.variance, "variant": res.variant, "n_perm": res.n_perm,
                     "rows": res.rows})
        if not isinstance(conv, SfuqError) and not res.constant:
            convs.append((col, conv))
    return rule_rows, tables, sums, convs


def shapley_outputs(outs: pd.DataFrame, layout: dict, rules: dict, conf: float, n_boot: int,
                    gens, parallel):
    """The effects and convergence of every output of one design, computed on the report's
    workers ``parallel``: the rows of the non-finite table, the effects tables, the rows of
    the sums and the convergences (the pooled section's, and each model choice value's on its
    own design).

    Parameters
    ----------
    outs : pandas.DataFrame
        The design's outputs, one column per output, index 0 .. rows - 1.
    layout : dict
        Its :func:`sfuq.runs.shapley.design_layout`.
    rules : dict
        Non-finite rule per output name.
    conf, n_boot :
        Interval level and bootstrap replicates (the convergence uses at most
        ``CONVERGENCE_BOOT``).
    gens : sequence of (Generator, Generator)
        Per output the generators of its effects and of its convergence.
    """
    return _output_results(outs, rules, parallel(
        _task, _output_tasks(outs, layout, rules, conf, n_boot, gens)))


def _effects_of(ctx: ReportContext, outs: pd.DataFrame, layout: dict, rules: dict,
                conf: float, n_boot: int):
    """:func:`shapley_outputs` of the pooled design, each output's two generators spawned
    from a child of the section's."""
    gens = [child.spawn(2) for child in ctx.rng.spawn(outs.shape[1])]
    return shapley_outputs(outs, layout, rules, conf, n_boot, gens, ctx.parallel)


def _negative_effects(rep, eff: pd.DataFrame, ctx: ReportContext) -> None:
    """The paragraph and the diagnostic on the effects :func:`flag_negative` flagged."""
    bad = eff[eff["flag"] != ""]
    if not len(bad):
        return
    rep.para(
        "A Shapley effect is a share of the output's variance and cannot be negative. "
        f"{len(bad)} effect(s) have an interval that lies wholly below zero ("
        + "; ".join(f"{r.parameter} on `{r.output}`: {r.Sh:.3g} [{r.Sh_low:.3g}, "
                    f"{r.Sh_high:.3g}]" for r in bad.itertuples())
        + "): the estimator's error there is larger than its bootstrap interval says. "
        "Read these effects as indistinguishable from zero, and the other intervals as "
        "possibly as narrow.")
    ctx.summary.setdefault("diagnostics", []).append(
        f"Shapley effects: {len(bad)} interval(s) lie below zero (flagged in the "
        "`shapley_effects` table; a Shapley effect cannot be negative).")


def _section(rep, state: ShapleyState, ctx: ReportContext) -> None:

    info = ctx.info
    layout = design_layout(info.get("design"))
    opts = ctx.opts
    conf = float(opts["conf_level"])
    n_boot = int(opts["n_boot"])
    specs = output_specs(info)
    labels = {s.name: s.label for s in specs}
    correlated = bool(info.get("correlated"))
    exact = layout["variant"] == "exact"

    _design_text(rep, layout, conf, n_boot)
    _dependence_block(rep, state, ctx, layout, conf)

    # the effects
    for name, why in state.skipped.items():
        ctx.notes.append(f"Shapley output `{name}` not available: {why}")
    outs = state.outputs
    if outs.shape[1] == 0:
        rep.para("No Shapley output could be built from the stored tables.")
        ctx.failures.append("Shapley effects: no output could be built from the stored tables")
        return
    rules = _rules(ctx, specs)
    rule_rows, tables, sums, convs = _effects_of(ctx, outs, layout, rules, conf, n_boot)
    clip = ceiling_clip(ctx.analyses, ctx.manifest)
    rep.table("shapley_nonfinite", pd.DataFrame(rule_rows),
              "Outputs of the Shapley study and the rule applied to their non-finite values "
              f"(a censored ceiling enters as the search bound, {clip:g} Earth masses; other "
              "outputs with NaN or inf are not analysed).")
    if not tables:
        ctx.failures.append("Shapley effects: no output could be analysed")
        return
    eff = flag_negative(pd.concat(tables, ignore_index=True))
    eff.insert(1, "description", eff["output"].map(labels).fillna(""))
    rep.table("shapley_effects", eff,
              f"Shapley effects Sh [-] with {100 * conf:g}% bootstrap intervals "
              "(Sh_low, Sh_high) and bootstrap standard errors, per output; `flag`: an "
              "interval that lies below zero.")
    _negative_effects(rep, eff, ctx)
    rep.figure("shapley_effects", plot_shapley_bars, (eff.drop(columns="description"),),
               f"Shapley effects per output with {100 * conf:g}% bootstrap intervals.",
               titles=labels)
    parts = (_by_model_block(rep, state, ctx, rules, conf, n_boot, labels) if state.by_model
             else [])
    if parts:
        rep.table("shapley_nonfinite_by_model", shapley_nonfinite_by_model(parts),
                  "The rule of each output and the non-finite values it met and replaced in "
                  "the design of each value of each uncertain model choice.", shown=False)
    sums = pd.DataFrame(sums)
    rep.table("shapley_sums", sums,
              "Sum of the effects per output with its bootstrap interval, and Var(Y) [unit of "
              "the output squared]; one by construction of the estimator (see above).")
    worst = float(np.nanmax(np.abs(sums["sum_minus_1"].to_numpy(dtype=float)))) if len(
        sums) else math.nan
    rep.para(f"The effects of every output sum to one within {fmt(worst)} (rounding), and so "
             "does every bootstrap replicate: this holds by construction and cannot fail, so "
             "the sum says nothing about how well the effects have converged; the intervals "
             "and the convergence below do.")
    if parts:
        _by_model_sums(rep, parts, ctx)

    # next to the Sobol' indices
    sobol = ctx.of("sobol").get("sobol")
    if correlated:
        rep.para("Sobol' indices are not shown: they assume independent inputs, and these "
                 "priors are correlated.")
    elif sobol is None or not len(sobol):
        rep.para("Under independent priors each Shapley effect lies between the first-order "
                 "and total Sobol' indices, S1 <= Sh <= S_T; this study has no (analysed) "
                 "`sobol` run, so S1 and S_T are not shown: add a [sobol] run with the same "
                 "ceiling pressures and points to see all three side by side.")
    else:
        side = shapley_vs_sobol(eff, sobol)
        have = side["S1"].notna() & side["ST"].notna() & side["Sh"].notna()
        rep.table("shapley_vs_sobol", side,
                  "Under independent priors: first-order S1, Shapley Sh and total S_T of each "
                  "parameter, from the `sobol` run (half-widths) and this run (intervals); "
                  "`between`: whether S1 <= Sh <= S_T holds within them.")
        if have.any():
            rep.figure("shapley_vs_sobol", plot_shapley_sobol, (side[have].copy(),),
                       "S1, Sh and S_T side by side (independent priors).", titles=labels)
            n_ok = int(side.loc[have, "between"].astype(bool).sum())
            rep.para(f"S1 <= Sh <= S_T holds within the intervals for {n_ok} of "
                     f"{int(have.sum())} (output, parameter) pairs.")
            ctx.summary["shapley_between"] = (n_ok, int(have.sum()))
        unmatched = sorted(set(side.loc[~have, "output"]))
        if unmatched:
            rep.para("No Sobol' index for some rows (outputs or factors the `sobol` run does "
                     f"not hold): {', '.join(unmatched)}.")
        by_sobol = ctx.of("sobol").get("sobol_by_model")
        by_shapley = ctx.summary.get("shapley_by_model")
        if parts and by_sobol is not None and by_shapley is not None:
            _by_model_vs_sobol(rep, by_shapley, by_sobol, ctx, labels)

    # convergence
    unit = "outer draws per subset (all orderings every time)" if exact else "random orderings"
    if convs:
        full = pd.concat([c for _, c in convs], ignore_index=True)
        rep.table("shapley_convergence", full,
                  f"Shapley effects on growing prefixes of the design (the first k {unit}; "
                  "the Var(Y) draws always all used).", shown=False)
        for col, c in convs:
            rep.figure(f"shapley_convergence_{slug(col)}", plot_shapley_convergence, (c,),
                       f"Convergence of the Shapley effects of the "
                       f"{prose(labels.get(col, col))} (`{col}`) with the number of {unit}.",
                       title=labels.get(col))
        last = full[full["units"] == full["units"].max()]
        hw = float(np.nanmax((last["Sh_high"] - last["Sh_low"]).to_numpy(dtype=float)) / 2)
        ctx.summary.setdefault("diagnostics", []).append(
            f"Shapley effects: at the full design ({int(full['units'].max())} {unit}) the "
            f"widest {100 * conf:g}% interval of any effect has a half-width of {fmt(hw)}.")
    if parts:
        _by_model_convergence(rep, parts, ctx, unit, labels)
    ctx.summary["shapley"] = eff
    ctx.summary["shapley_sums"] = sums
    ctx.summary["shapley_labels"] = labels
    ctx.summary["shapley_correlated"] = correlated
    ctx.summary["shapley_rules"] = pd.DataFrame(rule_rows)


def shapley_by_model(state: ShapleyState, ctx: ReportContext, rules: dict, conf: float,
                     n_boot: int, parts: list | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The Shapley effects of every output under each value of each uncertain model choice.

    Each (choice, value) has a design of its own in the run (:func:`sfuq.runs.shapley.
    by_model_designs`: the run's orderings count, ``n_outer``, ``n_inner`` and ``n_var``, the
    choice held at the value); its effects are computed like the pooled ones
    (:func:`sfuq.stats.shapley.shapley_effects`, same non-finite rules, level and bootstrap
    replicates), from generators spawned from the report's after the pooled effects', so
    that those stay what they are without the split.

    Returns
    -------
    table : pandas.DataFrame
        One row per (choice, value, output, player): ``choice``, ``model_code``,
        ``model_value``, ``output``, ``parameter``, ``Sh``, ``Sh_low``, ``Sh_high``,
        ``Sh_se`` [-], ``variance`` (Var(Y) under that value [unit of the output squared]),
        ``rows`` (model evaluations of its design).
    problems : list of str
        The (choice, value, output) whose effects could not be computed, with why.

    ``parts``: the designs' :func:`shapley_by_model_parts` if already computed.
    """
    table, problems = pd.DataFrame(), []
    frames = []
    if parts is None:
        parts = shapley_by_model_parts(state, ctx, rules, conf, n_boot)
    for rec, (rule_rows, tables, sums, _) in parts:
        got = {t["output"].iloc[0]: t for t in tables}
        for row, summed in zip([r for r in rule_rows if r["output"] in got], sums,
                               strict=True):
            if row["status"].startswith("constant"):
                problems.append(f"{rec['choice']} = {rec['model_value']}, `{row['output']}`: "
                                "constant output, effects undefined")
            t = got[row["output"]].assign(variance=summed["variance"], rows=summed["rows"])
            frames.append(_with_choice(rec, t))
        problems.extend(f"{rec['choice']} = {rec['model_value']}, `{r['output']}`: "
                        f"{r['status'].removeprefix('not analysed: ')}"
                        for r in rule_rows if r["output"] not in got)
    if frames:
        table = pd.concat(frames, ignore_index=True)
    return table, problems


def shapley_by_model_rngs(rng, n_designs: int, n_outputs: int) -> list:
    """The generators of the per-choice designs of a report's Shapley section: from ``rng``
    (the section's, past the pooled effects' children) one child per (design, output) for the
    effects, then one per (design, output) for the convergences. Returns per design the list
    of its outputs' (effects, convergence) pairs. ``rng`` is advanced by the spawns."""
    effects = rng.spawn(n_designs * n_outputs)
    convergence = rng.spawn(n_designs * n_outputs)
    pairs = list(zip(effects, convergence, strict=True))
    return [pairs[k * n_outputs: (k + 1) * n_outputs] for k in range(n_designs)]


def shapley_by_model_parts(state: ShapleyState, ctx: ReportContext, rules: dict, conf: float,
                           n_boot: int) -> list:
    """:func:`shapley_outputs` of each per-choice design of ``state.by_model``, on the
    report's workers at once, with the generators of :func:`shapley_by_model_rngs`.

    Returns
    -------
    list of (dict, tuple)
        Per design its record and the (non-finite rows, effects tables, sums rows,
        convergences) of :func:`shapley_outputs`.
    """
    gens = shapley_by_model_rngs(ctx.rng, len(state.by_model), state.outputs.shape[1])
    tasks, sizes = [], []
    for (rec, outs), g in zip(state.by_model, gens, strict=True):
        outs = outs[state.outputs.columns]
        tasks.extend(_output_tasks(outs, design_layout(rec["design"]), rules, conf, n_boot, g))
        sizes.append(2 * outs.shape[1])
    done = ctx.parallel(_task, tasks)
    parts, start = [], 0
    for (rec, outs), size in zip(state.by_model, sizes, strict=True):
        parts.append((rec, _output_results(outs[state.outputs.columns], rules,
                                           done[start: start + size])))
        start += size
    return parts


def _by_model_block(rep, state: ShapleyState, ctx: ReportContext, rules: dict, conf: float,
                    n_boot: int, labels: dict) -> list:
    """The table (and figure) of the Shapley effects per model choice value; returns the
    designs' :func:`shapley_by_model_parts` for the diagnostics per choice."""
    parts = shapley_by_model_parts(state, ctx, rules, conf, n_boot)
    table, problems = shapley_by_model(state, ctx, rules, conf, n_boot, parts)
    recs = [rec for rec, _ in state.by_model]
    lay = recs[0]["design"]
    rows = sum(int(r["design"]["rows"]) for r in recs)
    names = [list(r["design"]["names"]) for r in recs]
    players = (", ".join(names[0]) if all(n == names[0] for n in names) else
               "the sampled parameters and the study's other uncertain choices (one "
               "player of their own, or the model form together)")
    rep.para(
        "Per model choice: for every value of every uncertain choice the run also evaluates "
        "the same Shapley design with the choice held at that value "
        f"({lay['n_perm']} {'orderings' if lay['variant'] == 'random' else 'exact orderings'}"
        f", {lay['n_outer']} outer and {lay['n_inner']} inner draw(s), {lay['n_var']} "
        f"draws for Var(Y)), {len(recs)} designs of {rows} model evaluations in all beside the "
        f"pooled design's; its players are {players}. The table "
        "`shapley_by_model` gives the effects of the model under each value, with the "
        "intervals of the pooled table; unlike the pooled effects they say nothing of the "
        "model form's own share, only how the parameters share the variance once the form "
        "is fixed.")
    for p in problems:
        ctx.notes.append(f"Shapley effects per model choice, {p}")
    if table.empty:
        rep.para("No output's effects could be computed under any value of the choice.")
        return parts
    table = flag_negative(table)
    table.insert(4, "description", table["output"].map(labels).fillna(""))
    rep.table("shapley_by_model", table,
              f"Shapley effects Sh [-] with {100 * conf:g}% bootstrap intervals (Sh_low, "
              "Sh_high) and bootstrap standard errors under each value of each uncertain "
              "model choice (its own design, the choice held at the value), per output and "
              "player; variance: Var(Y) under the value [unit of the output squared]; rows: "
              "model evaluations of its design; `flag`: an interval that lies below zero.")
    rep.figure("shapley_by_model", plot_shapley_by_model, (table.drop(columns="description"),),
               f"Shapley effects per output under each value of each uncertain model choice, "
               f"with {100 * conf:g}% bootstrap intervals.", titles=labels)
    ctx.summary["shapley_by_model"] = table
    return parts


def _with_choice(rec: dict, frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with the columns ``choice``, ``model_code``, ``model_value`` of the design
    record ``rec`` in front."""
    return with_choice(frame, rec["choice"], int(rec["model_code"]), rec["model_value"])


def shapley_sums_by_model(parts: list) -> pd.DataFrame:
    """The table ``shapley_sums`` of each per-choice design (:func:`shapley_by_model_parts`),
    the choice and value in front: sum of the effects [-] and Var(Y) under the value [unit of
    the output squared], per output."""
    frames = [_with_choice(rec, pd.DataFrame(sums)) for rec, (_, _, sums, _) in parts if sums]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def shapley_nonfinite_by_model(parts: list) -> pd.DataFrame:
    """The table ``shapley_nonfinite`` of each per-choice design
    (:func:`shapley_by_model_parts`), the choice and value in front: the rule and the
    non-finite values it met and replaced, per output."""
    frames = [_with_choice(rec, pd.DataFrame(rows)) for rec, (rows, _, _, _) in parts if rows]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def shapley_convergence_by_model(parts: list) -> pd.DataFrame:
    """The table ``shapley_convergence`` of each per-choice design
    (:func:`shapley_by_model_parts`), the choice and value in front [-]."""
    frames = [_with_choice(rec, c) for rec, (_, _, _, convs) in parts for _, c in convs]
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def shapley_vs_sobol(eff: pd.DataFrame, sobol: pd.DataFrame) -> pd.DataFrame:
    """The Shapley effects ``eff`` (the ``shapley_effects`` table) next to the Sobol' indices
    ``sobol`` (the ``sobol_indices`` table) of the same (output, parameter): ``S1``,
    ``S1_conf``, ``Sh``, ``Sh_low``, ``Sh_high``, ``ST``, ``ST_conf`` [-] and ``between``
    (whether S1 <= Sh <= S_T holds within the half-widths and the interval; NA where an
    index is missing)."""
    side = eff.merge(sobol[["output", "parameter", "S1", "S1_conf", "ST", "ST_conf"]],
                     on=["output", "parameter"], how="left")
    side = side[["output", "description", "parameter", "S1", "S1_conf", "Sh", "Sh_low",
                 "Sh_high", "ST", "ST_conf"]]
    have = side["S1"].notna() & side["ST"].notna() & side["Sh"].notna()
    side["between"] = np.where(
        have, (side["Sh_high"] >= side["S1"] - side["S1_conf"])
        & (side["Sh_low"] <= side["ST"] + side["ST_conf"]), pd.NA)
    return side


def shapley_vs_sobol_by_model(by_shapley: pd.DataFrame, by_sobol: pd.DataFrame
                              ) -> pd.DataFrame:
    """:func:`shapley_vs_sobol` of each (choice, value) of the table ``shapley_by_model``
    against the rows of the same (choice, value) of ``sobol_indices_by_model``, the choice
    and value in front [-]; the values the Sobol' table does not hold have S1 and S_T NA."""
    frames = []
    for (choice, value), eff in by_shapley.groupby(["choice", "model_value"], sort=False):
        sob = by_sobol[(by_sobol["choice"] == choice) & (by_sobol["model_value"] == value)]
        rec = {"choice": choice, "model_value": value, "model_code": eff["model_code"].iloc[0]}
        frames.append(_with_choice(rec, shapley_vs_sobol(eff.reset_index(drop=True), sob)))
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _by_model_vs_sobol(rep, by_shapley: pd.DataFrame, by_sobol: pd.DataFrame,
                       ctx: ReportContext, labels: dict) -> None:
    """The table and the figures of S1, Sh and S_T per model choice value."""
    side = shapley_vs_sobol_by_model(by_shapley, by_sobol)
    if not len(side):
        return
    have = side["S1"].notna() & side["ST"].notna() & side["Sh"].notna()
    rep.table("shapley_vs_sobol_by_model", side,
              "Under independent priors and each value of each uncertain model choice: S1, "
              "Sh and S_T of each parameter, from the `sobol` run's indices per choice "
              "(`sobol_indices_by_model`, half-widths) and this run's design of the value "
              "(intervals); `between`: whether S1 <= Sh <= S_T holds within them.",
              shown=False)
    for (choice, value), g in side[have].groupby(["choice", "model_value"], sort=False):
        rep.figure(f"shapley_vs_sobol_by_model_{slug(choice)}_{slug(str(value))}",
                   plot_shapley_sobol, (g.drop(columns=["choice", "model_code",
                                                        "model_value"]),),
                   f"S1, Sh and S_T side by side under {choice} = {value} (independent "
                   "priors).", titles={k: f"{v}, {choice} = {value}" for k, v in
                                       labels.items()})
    if have.any():
        n_ok = int(side.loc[have, "between"].astype(bool).sum())
        rep.para(f"Per model choice value, S1 <= Sh <= S_T holds within the intervals for "
                 f"{n_ok} of {int(have.sum())} (choice value, output, parameter) triples "
                 "(`shapley_vs_sobol_by_model`).")
    ctx.summary["shapley_vs_sobol_by_model"] = side


def _by_model_sums(rep, parts: list, ctx: ReportContext) -> None:
    """The table of the sums per model choice value."""
    sums = shapley_sums_by_model(parts)
    if not len(sums):
        return
    rep.table("shapley_sums_by_model", sums,
              "Sum of the effects per output with its bootstrap interval, and Var(Y) [unit of "
              "the output squared], under each value of each uncertain model choice (its own "
              "design); one by construction, as the pooled sums.", shown=False)
    ctx.summary["shapley_sums_by_model"] = sums


def _by_model_convergence(rep, parts: list, ctx: ReportContext, unit: str,
                          labels: dict) -> None:
    """The table and the figures of the convergence per model choice value."""
    conv = shapley_convergence_by_model(parts)
    if not len(conv):
        return
    rep.table("shapley_convergence_by_model", conv,
              f"Shapley effects on growing prefixes of each per-choice design (the first k "
              f"{unit} of the design of each value of each uncertain model choice; the Var(Y) "
              "draws always all used).", shown=False)
    for rec, (_, _, _, convs) in parts:
        for col, c in convs:
            what = f"{rec['choice']} = {rec['model_value']}"
            rep.figure(f"shapley_convergence_by_model_{slug(col)}_{slug(rec['choice'])}_"
                       f"{slug(str(rec['model_value']))}", plot_shapley_convergence, (c,),
                       f"Convergence of the Shapley effects of the "
                       f"{prose(labels.get(col, col))} (`{col}`) under {what} with the number "
                       f"of {unit} of its design.",
                       title=f"{labels.get(col, col)}, {what}")


NEGATIVE_FLAG = "interval below zero (a Shapley effect cannot be negative)"
"""The ``flag`` of a Shapley effect whose upper limit lies below zero."""


def flag_negative(eff: pd.DataFrame) -> pd.DataFrame:
    """The effects table with a ``flag`` column: :data:`NEGATIVE_FLAG` where ``Sh_high`` < 0,
    else empty. Shapley effects of a variance decomposition lie in [0, 1] (Song, Nelson and
    Staum 2016), so an interval wholly below zero says the estimator's error exceeds its
    bootstrap interval."""
    out = eff.copy()
    high = out["Sh_high"].to_numpy(dtype=float)
    with np.errstate(invalid="ignore"):
        out["flag"] = np.where(high < 0.0, NEGATIVE_FLAG, "")
    return out


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences on the Shapley effects."""

    eff = summary.get("shapley")
    if eff is None or not len(eff):
        return []
    out = "ceiling_1bar" if (eff["output"] == "ceiling_1bar").any() else eff["output"].iloc[0]
    g = eff[eff["output"] == out]
    lines = []
    prior = "correlated" if summary.get("shapley_correlated") else "independent"
    if g["Sh"].notna().any():
        g = g.sort_values("Sh", ascending=False)
        ranked = ", ".join(f"{r.parameter} (Sh = {r.Sh:.3f} [{r.Sh_low:.3f}, {r.Sh_high:.3f}])"
                           for r in g.head(3).itertuples())
        lines.append(f"Shapley effects of the {prose(g['description'].iloc[0] or out)} under "
                     f"the {prior} priors, largest first: {ranked}.")
    else:
        lines.append(f"Shapley effects of {out} undefined (constant output).")
    sums = summary.get("shapley_sums")
    if sums is not None and len(sums):
        worst = float(np.nanmax(np.abs(sums["sum_minus_1"].to_numpy(dtype=float))))
        lines.append(f"The Shapley effects of each output sum to one within {fmt(worst)}, as "
                     "they must by construction of the estimator (not a test of convergence).")
    between = summary.get("shapley_between")
    if between:
        lines.append(f"Independent priors: S1 <= Sh <= S_T holds within the intervals for "
                     f"{between[0]} of {between[1]} (output, parameter) pairs.")
    return lines


# --------------------------------------------------------------------------------------------
# Figures


def _sh_err(t: pd.DataFrame) -> np.ndarray:
    """Error bars (below, above) of the Shapley effects from their interval [-]."""
    sh = t["Sh"].to_numpy(dtype=float)
    return np.clip(np.vstack([sh - t["Sh_low"].to_numpy(dtype=float),
                              t["Sh_high"].to_numpy(dtype=float) - sh]), 0, None)


def plot_shapley_bars(effects: pd.DataFrame, *, ncols: int = 2,
                      titles: dict[str, str] | None = None) -> Figure:
    """Bar chart of the Shapley effects with their intervals, one panel per output.

    Parameters
    ----------
    effects : pandas.DataFrame
        Concatenated :attr:`sfuq.stats.shapley.ShapleyResult.table` tables (``output``,
        ``parameter``, ``Sh``, ``Sh_low``, ``Sh_high``) [-].
    ncols : int
        Panels per row.
    titles : dict, optional
        Panel title per output name (default the name).

    Returns
    -------
    matplotlib.figure.Figure
    """
    titles = titles or {}
    fig, panels, x = per_output_panels(effects, ncols)
    for ax, out, t in panels:
        sh = t["Sh"].to_numpy(dtype=float)
        ax.bar(x, sh, 0.6, yerr=_sh_err(t), capsize=2, color="#55a868")
        ax.set_ylabel("Shapley effect Sh [-]")
        if not np.isfinite(sh).any():
            ax.text(0.5, 0.5, "effects undefined\n(constant output)", transform=ax.transAxes,
                    ha="center", va="center", color="0.4")
            ax.set_ylim(-0.05, 1.05)
        ax.set_title(titles.get(out, out), fontsize="medium")
    fig.suptitle("Shapley effects with bootstrap intervals")
    return fig


def plot_shapley_by_model(table: pd.DataFrame, *, ncols: int = 2,
                          titles: dict[str, str] | None = None) -> Figure:
    """Bar chart of the Shapley effects under each model choice value, one panel per output.

    Parameters
    ----------
    table : pandas.DataFrame
        The :func:`shapley_by_model` table (``choice``, ``model_value``, ``output``,
        ``parameter``, ``Sh``, ``Sh_low``, ``Sh_high``) [-].
    ncols : int
        Panels per row.
    titles : dict, optional
        Panel title per output name (default the name).

    Returns
    -------
    matplotlib.figure.Figure
        One bar per (player, choice value), grouped by player.
    """
    import seaborn as sns

    titles = titles or {}
    blocks = list(dict.fromkeys(zip(table["choice"], table["model_value"], strict=True)))
    colours = sns.color_palette("tab10", len(blocks))
    width = 0.8 / max(len(blocks), 1)
    layout = table.drop_duplicates(["output", "parameter"])
    fig, panels, x = per_output_panels(layout, ncols, per_name=0.3 + 0.2 * len(blocks))
    for ax, out, _ in panels:
        for b, ((choice, value), c) in enumerate(zip(blocks, colours, strict=True)):
            t = table[(table["output"] == out) & (table["choice"] == choice)
                      & (table["model_value"] == value)].set_index("parameter")
            t = t.reindex(list(dict.fromkeys(layout["parameter"])))
            ax.bar(x + (b - (len(blocks) - 1) / 2) * width, t["Sh"].to_numpy(dtype=float),
                   width, yerr=_sh_err(t), capsize=2, color=c, label=f"{choice} = {value}")
        ax.set_ylabel("Shapley effect Sh [-]")
        ax.set_title(titles.get(out, out), fontsize="medium")
    panels[0][0].legend(fontsize="small")
    fig.suptitle("Shapley effects per model choice with bootstrap intervals")
    return fig


def plot_shapley_sobol(side: pd.DataFrame, *, ncols: int = 2,
                       titles: dict[str, str] | None = None) -> Figure:
    """S1, Sh and S_T side by side, one panel per output (independent priors).

    Parameters
    ----------
    side : pandas.DataFrame
        Columns ``output``, ``parameter``, ``S1``, ``S1_conf``, ``Sh``, ``Sh_low``,
        ``Sh_high``, ``ST``, ``ST_conf`` [-].
    ncols : int
        Panels per row.
    titles : dict, optional
        Panel title per output name.

    Returns
    -------
    matplotlib.figure.Figure
    """
    titles = titles or {}
    fig, panels, x = per_output_panels(side, ncols, per_name=0.75, min_width=5.0, height=3.6)
    for ax, out, t in panels:
        ax.bar(x - 0.27, t["S1"], 0.27, yerr=t["S1_conf"], capsize=2, color="#4c72b0",
               label="first order $S_1$")
        ax.bar(x, t["Sh"].to_numpy(dtype=float), 0.27, yerr=_sh_err(t), capsize=2,
               color="#55a868", label="Shapley $Sh$")
        ax.bar(x + 0.27, t["ST"], 0.27, yerr=t["ST_conf"], capsize=2, color="#dd8452",
               label="total order $S_T$")
        ax.set_ylabel("index [-]")
        ax.set_title(titles.get(out, out), fontsize="medium")
    panels[0][0].legend(fontsize="small", loc="upper left")
    fig.suptitle("First-order, Shapley and total indices (independent priors)")
    return fig


def plot_correlation(names, used: np.ndarray, realized: np.ndarray, n: int) -> Figure:
    """Heatmaps of the copula's correlation matrix and of the realized rank correlations.

    Parameters
    ----------
    names : sequence of str
        Parameters, in matrix order.
    used : numpy.ndarray, shape (d, d)
        The copula's Pearson correlation of the normal scores [-].
    realized : numpy.ndarray, shape (d, d)
        Rank correlations of the design's independent draws [-].
    n : int
        Number of those draws.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import seaborn as sns
    from matplotlib.figure import Figure

    labels = [s.replace("_", " ") for s in names]
    k = len(labels)
    fig = Figure(figsize=(2 * (0.7 * k + 2.5), 0.7 * k + 2.0), layout="constrained")
    axes = fig.subplots(1, 2)
    for ax, m, title in ((axes[0], used, "copula correlation used (normal scores)"),
                         (axes[1], realized, f"realized rank correlation (n = {n})")):
        sns.heatmap(pd.DataFrame(m, index=labels, columns=labels), ax=ax, annot=True,
                    fmt=".2f", cmap="vlag", vmin=-1, vmax=1, square=True,
                    annot_kws={"fontsize": "x-small"}, cbar_kws={"label": "correlation [-]"})
        ax.set_title(title, fontsize="medium")
    fig.suptitle("Dependence of the priors")
    return fig


def plot_shapley_convergence(conv: pd.DataFrame, *, title: str | None = None) -> Figure:
    """Shapley effects with their intervals against the number of orderings (or outer draws).

    Parameters
    ----------
    conv : pandas.DataFrame
        From :func:`sfuq.stats.shapley.shapley_convergence` (``units``, ``unit``, ``parameter``,
        ``Sh``, ``Sh_low``, ``Sh_high``) [-].
    title : str, optional
        Description of the output (default its name).

    Returns
    -------
    matplotlib.figure.Figure
        Left: effects with bands; right: the widest interval's half-width, with the
        1 / sqrt(k) slope through its last point for reference.
    """
    import seaborn as sns

    names = list(dict.fromkeys(conv["parameter"]))
    colours = dict(zip(names, sns.color_palette("tab10", len(names)), strict=False))
    fig, ax1, ax2 = two_panels()
    for name in names:
        g = conv[conv["parameter"] == name]
        c = colours[name]
        ax1.plot(g["units"], g["Sh"], "-o", ms=3, color=c, label=name.replace("_", " "))
        ax1.fill_between(g["units"], g["Sh_low"], g["Sh_high"], color=c, alpha=0.15, lw=0)
    unit = str(conv["unit"].iloc[0]) if len(conv) else "permutations"
    xlabel = "random orderings [-]" if unit == "permutations" else "outer draws per subset [-]"
    for ax in (ax1, ax2):
        log_axis(ax, "x", base=2)
        ax.set_xlabel(xlabel)
    ax1.set_ylabel("Shapley effect Sh [-]")
    ax1.set_title("effects with bootstrap intervals", fontsize="medium")
    ax1.legend(fontsize="x-small", ncols=2)
    half = (conv["Sh_high"] - conv["Sh_low"]).groupby(conv["units"]).max() / 2
    ax2.plot(half.index, half.to_numpy(), "-o", ms=3, label="widest half-width")
    if len(half) and np.isfinite(half.iloc[-1]) and half.iloc[-1] > 0:
        k = half.index.to_numpy(dtype=float)
        ax2.plot(k, half.iloc[-1] * np.sqrt(k[-1] / k), "k--", lw=1, label=r"$\propto 1/\sqrt{k}$")
        log_axis(ax2, "y")
    ax2.set_ylabel("interval half-width [-]")
    ax2.set_title("widest interval", fontsize="medium")
    ax2.legend(fontsize="small")
    units = conv["units"].to_numpy(dtype=float)
    if units.size:
        lim = (units.min(), units.max()) if units.min() < units.max() else (units.min() / 2,
                                                                            units.max() * 2)
        for ax in (ax1, ax2):
            ax.set_xlim(*lim)
    fig.suptitle(f"Convergence of the Shapley effects: {title or conv['output'].iloc[0]}")
    return fig


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _effect_tasks(ctx, have, shared):
    """One ``effects`` task of :func:`_task` per (study, shared output), with the keys."""
    tasks, keys = [], []
    gens = iter(ctx.rng.spawn(len(shared) * len(have)))
    for s in have:
        info = s.info("shapley")
        layout = design_layout(info.get("design"))
        rules = rules_of(dict(s.manifest.get("analyses") or {}), s.manifest, output_specs(info))
        outs = s.states["shapley"].outputs
        for name in shared:
            tasks.append(("effects", dict(Y=outs[name].to_numpy(), layout=layout,
                                          conf_level=float(ctx.opts["conf_level"]),
                                          output_name=name, nonfinite=rules.get(name, "error"),
                                          n_boot=int(ctx.opts["n_boot"]), rng=next(gens))))
            keys.append((s.label, name))
    return tasks, keys


def _effect_rows(ctx, have, shared, by) -> pd.DataFrame:
    """Sh, its interval and rank per (output, parameter), one column group per study."""
    rows = []
    for name in shared:
        tables = {}
        for s in have:
            r = by[(s.label, name)]
            if isinstance(r, SfuqError):
                ctx.left_out.append(f"{s.label}: Shapley output {name} not analysed ({r})")
            else:
                tables[s.label] = r.table.set_index("parameter")
        params: list[str] = []
        for t in tables.values():
            params += [p for p in t.index if p not in params]
        for p in params:
            row = {"output": name, "parameter": p}
            for s in have:
                t = tables.get(s.label)
                for col in ("Sh", "Sh_low", "Sh_high"):
                    row[f"{s.label} {col}"] = np.nan if t is None else t[col].get(p, np.nan)
                rank = (np.nan if t is None else
                        t["Sh"].rank(ascending=False, method="min").get(p, np.nan))
                row[f"{s.label} rank"] = rank
            rows.append(row)
    t = pd.DataFrame(rows)
    if t.empty:
        return t
    base = have[0].label
    t["_order"] = t["output"].map({n: i for i, n in enumerate(shared)})
    t = t.sort_values(["_order", f"{base} rank"], kind="stable").drop(columns="_order")
    return t.reset_index(drop=True)


def compare_shapley(ctx) -> bool:
    """The comparison of the Shapley effects (:meth:`Shapley.compare`): the effects, their
    bootstrap intervals and ranks for every output the studies share, recomputed from each
    study's merged reductions with the non-finite rules of its own report."""
    rep, opts = ctx.rep, ctx.opts
    rep.heading("Shapley effects")
    have = ctx.comparable("shapley", "shapley", "the Shapley effects", "effects")
    if have is None:
        return False
    outs = {s.label: list(s.states["shapley"].outputs.columns) for s in have}
    shared = [n for n in outs[have[0].label] if all(n in outs[s.label] for s in have)]
    for s in have:
        extra = [n for n in outs[s.label] if n not in shared]
        if extra:
            ctx.left_out.append(f"{s.label}: Shapley output(s) {', '.join(extra)} (not in "
                                "every study)")
    if not shared:
        rep.para("The studies share no Shapley output.")
        return False
    tasks, keys = _effect_tasks(ctx, have, shared)
    t = _effect_rows(ctx, have, shared, dict(zip(keys, ctx.parallel(_task, tasks), strict=True)))
    if t.empty:
        rep.para("No shared Shapley output could be analysed in every study.")
        return False
    cl = 100 * float(opts["conf_level"])
    rep.para(
        f"Shapley effects Sh [-] with {cl:g}% bootstrap intervals ({int(opts['n_boot'])} "
        "resamples) and the rank of each parameter (1 = largest effect) for every output the "
        "studies share, ordered by the baseline's ranking. The effects of each study are "
        "recomputed from its merged reductions, with the non-finite rules of its own report.")
    shown = pd.DataFrame({"output": t["output"], "parameter": t["parameter"]})
    for s in have:
        shown[f"{s.label} Sh"] = t[f"{s.label} Sh"]
        shown[f"{s.label} {cl:g}% interval"] = [
            f"{fmt(a)} - {fmt(b)}" for a, b in zip(t[f"{s.label} Sh_low"],
                                                   t[f"{s.label} Sh_high"], strict=True)]
        shown[f"{s.label} rank"] = t[f"{s.label} rank"].map(
            lambda v: "-" if not np.isfinite(v) else str(int(v)))
    rep.table("shapley_rankings", t, "Shapley effects side by side.", shown=shown)
    ctx.summary.extend(leader_lines(t, [s.label for s in ctx.studies], "Shapley effect"))
    return True


register(Shapley())
