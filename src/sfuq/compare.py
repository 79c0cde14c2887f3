"""Comparison of stored studies: what changes when an assumption changes.

:func:`compare_studies` reads two or more results directories (written by ``sfuq run``), each
verified against its manifest under its shared lock like a report, and merges each analysis's
stored per-chunk reductions exactly as ``sfuq report`` does (:func:`sfuq.report._merged_state`),
so studies that kept only their reductions compare as well as those that kept their points.
The first study is the baseline; every other one is set beside it:

* the settings and the prior differences that explain the rest (:mod:`sfuq.scenario`);
* the ceiling quantiles per shared pressure, each with the difference to the baseline and an
  interval for it: for runs of independent draws :func:`quantile_difference` (a bootstrap of
  the difference, or order-statistic intervals combined by Bonferroni), for runs with QMC
  replicates :func:`mover_difference` on each study's own replicate interval;
* P(ceiling < 10) and P(ceiling < 11.5) with the difference and Newcombe's interval for a
  difference of proportions (:func:`proportion_difference`), or MOVER on the replicate
  intervals;
* the Sobol' rankings (total-order indices) of every output the studies share;
* the envelope boundaries of the maps at every shared pressure;
* the ceiling's empirical distribution functions overlaid, one panel per shared pressure.

What the studies do not share (runs, pressures, outputs) is listed as left out.

Intervals treat the studies as independent samples. Studies run with one seed and sampler draw
the same points of the unit hypercube (common random numbers), which correlates their results
positively; the intervals then over-state the uncertainty of a difference (they stay valid,
and conservative). Planet masses are in Earth masses and pressures in bar.
"""

from __future__ import annotations

import math
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from . import __version__, storage
from .analyses.common import nearest_1_bar
from .errors import SfuqError
from .runs import run_kind, run_names
from .storage import REPORT_HTML, REPORT_MD, StoredFileError

__all__ = ["compare_studies", "quantile_difference", "proportion_difference",
           "mover_difference", "plot_ecdf_overlay"]

PROBS = (0.05, 0.25, 0.5, 0.75, 0.95)
"""Quantile levels of the ceiling compared."""

COMPARED = ("spread", "sobol", "map")
"""The analyses whose merged states a comparison reads."""


# --------------------------------------------------------------------------------------------
# Intervals for differences


def quantile_difference(a, b, probs=PROBS, *, n_boot: int = 1000, conf_level: float = 0.95,
                        rng=None, method: str = "auto", a_sketch=None, b_sketch=None):
    """Quantiles of two samples, their difference b - a and an interval for it.

    Parameters
    ----------
    a, b : array_like or None
        The two samples (e.g. ceilings at one pressure [Earth masses]); ``+inf`` marks a
        censored value (above the search bound). None when only a sketch is known.
    probs : sequence of float
        Quantile levels in (0, 1).
    n_boot : int
        Bootstrap resamples (method ``bootstrap``).
    conf_level : float
        Coverage of the interval of the difference.
    rng : None, int, SeedSequence or Generator
        Bootstrap randomness (SPEC 7).
    method : {"auto", "bootstrap", "order-statistic"}
        ``bootstrap``: percentile bootstrap of the difference, each sample resampled on its
        own. ``order-statistic``: each quantile's distribution-free order-statistic interval
        at level 1 - (1 - conf_level) / 2, combined as [low_b - high_a, high_b - low_a]; by
        Bonferroni's inequality it covers with probability at least ``conf_level`` whatever
        the dependence between the samples. ``auto``: bootstrap when both samples are known
        exactly and have at most :data:`sfuq.analyses.spread.BOOTSTRAP_LIMIT` values, else
        order-statistic.
    a_sketch, b_sketch : callable, optional
        For a sample known only as a sketch: ``sketch(probs, level) -> (estimate, low, high)``
        (quantiles and their order-statistic limits).

    Returns
    -------
    pandas.DataFrame
        One row per level: ``q``, ``a``, ``b``, ``difference``, ``low``, ``high`` [unit of the
        samples] and ``method``. A difference of two censored quantiles is NaN (undefined).
    """
    from .analyses.spread import BOOTSTRAP_LIMIT
    from .stats.intervals import check_values as _check_values
    from .stats.intervals import order_statistic_limits as _order_statistic_limits
    from .stats.intervals import sorted_quantile as _sorted_quantile

    probs = [float(p) for p in probs]
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    xa = None if a is None else np.sort(_check_values(a, "first sample"))
    xb = None if b is None else np.sort(_check_values(b, "second sample"))
    exact = xa is not None and xb is not None
    if method == "auto":
        method = ("bootstrap" if exact and max(xa.size, xb.size) <= BOOTSTRAP_LIMIT
                  else "order-statistic")
    if method == "bootstrap" and not exact:
        raise SfuqError("a bootstrap of the difference needs both samples")

    def estimate(x, sketch):
        return _sorted_quantile(x, probs) if x is not None else sketch(probs, conf_level)[0]

    qa, qb = estimate(xa, a_sketch), estimate(xb, b_sketch)
    with np.errstate(invalid="ignore"):
        diff = qb - qa
    if method == "bootstrap":
        if int(n_boot) < 2:
            raise SfuqError(f"n_boot must be at least 2, got {n_boot!r}")
        ga, gb = np.random.default_rng(rng).spawn(2)
        boot = np.empty((int(n_boot), len(probs)))
        # resamples drawn as sorted indices into the sorted samples, a batch at a time
        batch = max(1, 4_000_000 // max(xa.size, xb.size))
        for start in range(0, int(n_boot), batch):
            k = min(batch, int(n_boot) - start)
            ia = np.sort(ga.integers(0, xa.size, size=(k, xa.size)), axis=1)
            ib = np.sort(gb.integers(0, xb.size, size=(k, xb.size)), axis=1)
            with np.errstate(invalid="ignore"):
                boot[start:start + k] = (_sorted_quantile(xb[ib], probs)
                                         - _sorted_quantile(xa[ia], probs))
        alpha = 1.0 - conf_level
        with np.errstate(invalid="ignore"):  # NaN (both censored in a resample): undefined
            low = np.quantile(boot, alpha / 2, axis=0)
            high = np.quantile(boot, 1 - alpha / 2, axis=0)
        label = f"percentile bootstrap of the difference, {int(n_boot)} resamples"
    elif method == "order-statistic":
        level = 1.0 - (1.0 - conf_level) / 2.0

        def limits(x, sketch):
            if x is not None:
                return _order_statistic_limits(x, probs, level)
            _, lo, hi = sketch(probs, level)
            return np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)

        la, ha = limits(xa, a_sketch)
        lb, hb = limits(xb, b_sketch)
        with np.errstate(invalid="ignore"):
            low, high = lb - ha, hb - la
        label = (f"order-statistic intervals at {100 * level:g}% combined (Bonferroni, at "
                 f"least {100 * conf_level:g}%)")
    else:
        raise SfuqError(f"method must be auto, bootstrap or order-statistic, got {method!r}")
    undefined = np.isposinf(qa) & np.isposinf(qb)
    diff = np.where(undefined, np.nan, diff)
    low = np.where(undefined, np.nan, low)
    high = np.where(undefined, np.nan, high)
    return pd.DataFrame({"q": probs, "a": qa, "b": qb, "difference": diff, "low": low,
                         "high": high, "method": label})


def mover_difference(a: float, a_low: float, a_high: float, b: float, b_low: float,
                     b_high: float) -> tuple[float, float, float]:
    """b - a of two independent estimates with the MOVER interval built from their own.

    The method of variance estimates recovery (Zou and Donner 2008, Statistics in Medicine 27,
    1693; Newcombe's hybrid score interval for proportions is the case of Wilson limits):
    [d - sqrt((b - l_b)^2 + (u_a - a)^2), d + sqrt((u_b - b)^2 + (a - l_a)^2)], d = b - a. With
    symmetric intervals of half-widths h_a and h_b it is d -/+ sqrt(h_a^2 + h_b^2).

    Returns
    -------
    (difference, low, high) : tuple of float
        [unit of the estimates]; NaN when an estimate or a limit is not finite.
    """
    vals = np.array([a, a_low, a_high, b, b_low, b_high], dtype=float)
    d = b - a
    if not np.all(np.isfinite(vals)):
        return (d if np.isfinite(d) else math.nan), math.nan, math.nan
    low = d - math.sqrt((b - b_low) ** 2 + (a_high - a) ** 2)
    high = d + math.sqrt((b_high - b) ** 2 + (a - a_low) ** 2)
    return d, low, high


def proportion_difference(k_a, n_a, k_b, n_b, *, conf_level: float = 0.95) -> dict[str, float]:
    """p_b - p_a of two independent binomial proportions with Newcombe's interval.

    Newcombe's hybrid score interval (Newcombe 1998, Statistics in Medicine 17, 873, method
    10): with Wilson limits (l, u) of each proportion, d = p_b - p_a lies in
    [d - sqrt((p_b - l_b)^2 + (u_a - p_a)^2), d + sqrt((u_b - p_b)^2 + (p_a - l_a)^2)]. It
    keeps its coverage at proportions of 0 and 1, where the standard error is 0.

    Returns
    -------
    dict
        ``a``, ``b``, ``difference``, ``se`` (sqrt(se_a^2 + se_b^2)), ``low``, ``high`` [-].
    """
    from .stats.intervals import binomial_proportion

    pa = binomial_proportion(k_a, n_a, conf_level=conf_level)
    pb = binomial_proportion(k_b, n_b, conf_level=conf_level)
    a, b = float(pa["p"]), float(pb["p"])
    d, low, high = mover_difference(a, float(pa["low"]), float(pa["high"]), b, float(pb["low"]),
                                    float(pb["high"]))
    return {"a": a, "b": b, "difference": d,
            "se": math.sqrt(float(pa["se"]) ** 2 + float(pb["se"]) ** 2),
            "low": max(-1.0, low), "high": min(1.0, high)}


# --------------------------------------------------------------------------------------------
# Reading the studies


class _Study:
    """One results directory: its manifest, label and merged analysis states."""

    def __init__(self, directory: Path, manifest: dict):
        self.dir = directory
        self.manifest = manifest
        self.name = ((manifest.get("study") or {}).get("name") or directory.name)
        self.label = self.name
        self.states: dict[str, Any] = {}
        self.errors: dict[str, str] = {}

    def info(self, run: str) -> dict:
        from .report import _run_info

        return _run_info(self.manifest, run)


def _labels(studies: list[_Study], given: list[str] | None) -> None:
    if given:
        if len(given) != len(studies):
            raise SfuqError(f"--labels: {len(given)} labels for {len(studies)} studies")
        if len(set(given)) != len(given):
            raise SfuqError(f"--labels: labels must differ, got {given}")
        for s, lab in zip(studies, given, strict=True):
            s.label = lab
        return
    names = [s.name for s in studies]
    if len(set(names)) == len(names):
        return
    dirs = [s.dir.name for s in studies]
    labels = dirs if len(set(dirs)) == len(dirs) else [f"{n} ({i + 1})"
                                                       for i, n in enumerate(names)]
    for s, lab in zip(studies, labels, strict=True):
        s.label = lab


def _compared_runs() -> list[str]:
    """The runs whose analyses a comparison reads (those of :data:`COMPARED`), in seed order."""
    from .analyses import ANALYSES

    read = {a.run for a in ANALYSES if a.name in COMPARED}
    return [r for r in run_names() if r in read]


def _runs_left_out(studies: list[_Study], compared: list[str]) -> list[str]:
    """One line per kind of run some study holds and the comparison does not read (every
    registered kind, in seed order, then runs of kinds this sfuq does not know)."""
    held = [r for s in studies for r in (s.manifest.get("runs") or {})]
    known = run_names()
    lines = []
    for run in [*known, *sorted(set(held) - set(known))]:
        having = [s.label for s in studies if run in (s.manifest.get("runs") or {})]
        if run in compared or not having:
            continue
        what = run_kind(run).plural if run in known else f"the `{run}` runs"
        lines.append(f"{what} (not compared; see each study's report): " + ", ".join(having))
    return lines


def _read_states(study: _Study) -> None:
    from .analyses import ANALYSES
    from .report import _merged_state

    runs = study.manifest.get("runs") or {}
    for a in ANALYSES:
        if a.name not in COMPARED or (runs.get(a.run) or {}).get("status") != "complete":
            continue
        try:
            # checked against the manifest already, under the lock (verified_studies)
            study.states[a.name], _ = _merged_state(study.dir, study.manifest, a, None, False,
                                                    verified=True)
        except StoredFileError:  # a stored file that cannot be loaded: refuse the study
            raise
        except (SfuqError, OSError, KeyError) as exc:
            study.errors[a.name] = str(exc)


# --------------------------------------------------------------------------------------------
# Sections


def _fmt(v) -> str:
    from .analyses.common import fmt

    return fmt(v)


def _settings_rows(studies: list[_Study]) -> pd.DataFrame:
    def cfg(s):
        return s.manifest.get("config") or {}

    rows = [("results directory", [str(s.dir) for s in studies]),
            ("study file", [(s.manifest.get("study") or {}).get("path", "-") for s in studies]),
            ("prior file", [(s.manifest.get("priors") or {}).get("path", "-") for s in studies]),
            ("prior overrides (--set)", [", ".join(cfg(s).get("prior_overrides", [])) or "-"
                                         for s in studies]),
            ("seed", [str(s.manifest.get("seed", "-")) for s in studies]),
            ("staging rule", [str(s.manifest.get("staging", "-")) for s in studies])]
    runs = sorted({r for s in studies for r in (cfg(s).get("runs") or {})})
    for run in runs:
        vals = []
        for s in studies:
            rc = (cfg(s).get("runs") or {}).get(run)
            vals.append("-" if rc is None else f"{rc.get('sampler', '-')}, "
                        f"{rc.get('samples', '-')} samples")
        rows.append((f"run {run}", vals))
    return pd.DataFrame([{"setting": k, **{s.label: v for s, v in zip(studies, vals,
                                                                        strict=True)}}
                         for k, vals in rows])


def _shared_pressures(arrays: list[np.ndarray]) -> list[float]:
    shared = set(float(p) for p in arrays[0])
    for a in arrays[1:]:
        shared &= {float(p) for p in a}
    return sorted(shared)


def _spread_sketch(state, k: int):
    from .analyses.spread import ceiling_spread_from_histogram

    def sketch(probs, level):
        t = ceiling_spread_from_histogram(state["hist"], state["pressures"], state["moments"],
                                          state["binding"], state["below"], probs=probs,
                                          thresholds=(), conf_level=level)
        row = t.iloc[k]
        from .analyses.spread import quantile_column as _qname

        names = [_qname(p) for p in probs]
        return (np.array([row[n] for n in names]), np.array([row[f"{n}_low"] for n in names]),
                np.array([row[f"{n}_high"] for n in names]))

    return sketch


def _mover_quantiles(ta, tb) -> pd.DataFrame:
    """Quantile differences from two studies' spread rows, each with its own interval."""
    from .analyses.spread import quantile_column as _qname

    rows = []
    for q in PROBS:
        n = _qname(q)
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


def _ceiling_sections(rep, studies, opts, rng, left_out, summary) -> None:
    from .analyses.spread import Spread, histogram_frame

    have = [s for s in studies if "spread" in s.states]
    rep.heading("Ceiling")
    if len(have) < 2:
        rep.para("Fewer than two studies hold a `ceiling` run: the ceilings are not compared.")
        if have or any("spread" in s.errors for s in studies):
            left_out.append("the ceiling spread (a `ceiling` run in only "
                            + ", ".join(s.label for s in have) + ")" if have else
                            "the ceiling spread (no study holds a usable `ceiling` run)")
        return
    for s in studies:
        if s not in have:
            left_out.append(f"{s.label}: no `ceiling` run" + (
                f" ({s.errors['spread']})" if "spread" in s.errors else ""))
    base = have[0]
    pressures = _shared_pressures([s.states["spread"]["pressures"] for s in have])
    for s in have:
        extra = sorted(set(map(float, s.states["spread"]["pressures"])) - set(pressures))
        if extra:
            left_out.append(f"{s.label}: ceilings at {', '.join(_fmt(p) for p in extra)} bar "
                            "(not in every study)")
    if not pressures:
        rep.para("The studies share no surface pressure of their `ceiling` runs.")
        return
    cl = opts["conf_level"]
    # the quantile intervals of these tables are read only when a study has QMC replicates
    # (combined by MOVER); otherwise the differences take their own bootstrap below, and the
    # tables' percentile bootstrap would be thrown away (n_boot 0)
    any_replicates = any(s.states["spread"].get("rep") is not None for s in have)
    n_boot = opts["n_boot"] if any_replicates else 0
    tables = {s.label: Spread().spread_table(s.states["spread"], dict(opts, n_boot=n_boot),
                                             rng.spawn(1)[0])
              for s in have}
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
                key = f"p_below_{t:g}"
                if replicated:
                    diff, lo, hi = mover_difference(ta[key], ta[f"{key}_low"],
                                                    ta[f"{key}_high"], tb[key],
                                                    tb[f"{key}_low"], tb[f"{key}_high"])
                    pd_ = {"a": float(ta[key]), "b": float(tb[key]), "difference": diff,
                           "se": math.hypot(ta[f"{key}_se"], tb[f"{key}_se"]),
                           "low": max(-1.0, lo), "high": min(1.0, hi)}
                    prob_methods.add("MOVER on each study's replicate Student-t interval "
                                     "(Zou and Donner 2008)")
                else:
                    k_a, k_b = round(ta[key] * ta["n"]), round(tb[key] * tb["n"])
                    pd_ = proportion_difference(k_a, int(ta["n"]), k_b, int(tb["n"]),
                                                conf_level=cl)
                    prob_methods.add("Newcombe's hybrid score interval (the Wilson limits of "
                                     "each proportion combined; valid at 0 and 1)")
                prob_rows.append({"surface_pressure": p, "threshold": t, base.label: pd_["a"],
                                  "study": other.label, "value": pd_["b"],
                                  "difference": pd_["difference"], "se": pd_["se"],
                                  "low": pd_["low"], "high": pd_["high"]})
    q = pd.DataFrame(rows)
    rep.para(
        f"Quantiles of the ceiling [Earth masses] per shared surface pressure [bar], "
        f"{base.label} (the baseline) beside each other study, with the difference (study - "
        f"baseline) and a {100 * cl:g}% interval for it: " + "; ".join(sorted(methods))
        + ". A quantile reported as inf lies above the search bound; the difference of two "
        "such quantiles is undefined ('-'). The intervals treat the studies as independent; "
        "studies sharing a seed and sampler are positively correlated, which makes them "
        "conservative.")
    shown = pd.DataFrame({
        "pressure [bar]": q["surface_pressure"], "quantile": [f"q{round(100 * v):02d}"
                                                              for v in q["quantile"]],
        f"{base.label} [M_E]": q[base.label], "study": q["study"], "value [M_E]": q["value"],
        "difference [M_E]": q["difference"],
        f"{100 * cl:g}% interval": [f"{_fmt(a)} - {_fmt(b)}" for a, b in zip(q["low"], q["high"],
                                                                             strict=True)]})
    rep.table("ceiling_quantiles", q, "Ceiling quantiles side by side with the difference to "
              "the baseline and its interval.", shown=shown)
    pr = pd.DataFrame(prob_rows)
    rep.para(
        "P(ceiling < 10 Earth masses) (Hippke's 2018 limit) and P(ceiling < 11.5) (the paper's "
        "deterministic ceiling) per shared pressure, with the difference (study - baseline), "
        f"its standard error sqrt(se_a^2 + se_b^2) and a {100 * cl:g}% interval for it: "
        + "; ".join(sorted(prob_methods)) + ".")
    shown = pd.DataFrame({
        "pressure [bar]": pr["surface_pressure"],
        "P(ceiling <)": [f"{t:g} M_E" for t in pr["threshold"]],
        base.label: pr[base.label], "study": pr["study"], "value": pr["value"],
        "difference": pr["difference"],
        f"{100 * cl:g}% interval": [f"{_fmt(a)} - {_fmt(b)}" for a, b in zip(pr["low"],
                                                                             pr["high"],
                                                                             strict=True)]})
    rep.table("ceiling_probabilities", pr, "P(ceiling < 10) and P(ceiling < 11.5) side by "
              "side.", shown=shown)
    data = {}
    for s in have:
        st = s.states["spread"]
        t = Spread().table_of(st)
        data[s.label] = t if t is not None else histogram_frame(st["hist"], st["pressures"])
    rep.figure("ceiling_ecdf_overlay", plot_ecdf_overlay, (data, pressures),
               "Empirical distribution functions of the ceiling, one line per study, one panel "
               "per shared pressure (a line ending below 1 has censored samples).")
    summary["quantiles"] = q
    summary["probabilities"] = pr


def _indices_task(task):
    """Sobol' indices of one output of one study (picklable for the report's workers)."""
    from .stats.sobol import sobol_indices

    try:
        return sobol_indices(**task)
    except SfuqError as exc:
        return exc


def _sobol_sections(rep, studies, opts, rng, parallel, left_out, summary) -> None:
    from .analyses.common import ceiling_clip
    from .analyses.sobol import analysis_problem, design_of, specs_of
    from .outputs import sobol_rule

    have = [s for s in studies if "sobol" in s.states]
    rep.heading("Sobol' rankings")
    if len(have) < 2:
        rep.para("Fewer than two studies hold a `sobol` run: the rankings are not compared.")
        if have:
            left_out.append("the Sobol' rankings (a `sobol` run in only "
                            + ", ".join(s.label for s in have) + ")")
        return
    outs = {s.label: list(s.states["sobol"].columns) for s in have}
    shared = [n for n in outs[have[0].label] if all(n in outs[s.label] for s in have)]
    for s in have:
        extra = [n for n in outs[s.label] if n not in shared]
        if extra:
            left_out.append(f"{s.label}: Sobol' output(s) {', '.join(extra)} (not in every "
                            "study)")
    if not shared:
        rep.para("The studies share no Sobol' output.")
        return
    tasks, keys = [], []
    gens = iter(rng.spawn(len(shared) * len(have)))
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
    done = parallel(_indices_task, tasks)
    rows = []
    by = {k: r for k, r in zip(keys, done, strict=True)}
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
                left_out.append(f"{s.label}: Sobol' output {name} not analysed ({r})")
    t = pd.DataFrame(rows)
    base = have[0].label
    t["_order"] = t["output"].map({n: i for i, n in enumerate(shared)})
    t = t.sort_values(["_order", f"{base} rank"], kind="stable").drop(columns="_order")
    t = t.reset_index(drop=True)
    rep.para(
        f"Total-order Sobol' indices S_T (SALib, {100 * opts['conf_level']:g}% confidence "
        f"half-widths from {opts['num_resamples']} bootstrap resamples) and the rank of each "
        "parameter (1 = largest S_T) for every output the studies share, ordered by the "
        "baseline's ranking. The indices of each study are recomputed from its merged "
        "reductions, with the non-finite rules of its own report.")
    shown = pd.DataFrame({"output": t["output"], "parameter": t["parameter"]})
    from .analyses.common import pm

    for s in have:
        shown[f"{s.label} S_T"] = [pm(a, b) for a, b in zip(t[f"{s.label} ST"],
                                                         t[f"{s.label} ST_conf"], strict=True)]
        shown[f"{s.label} rank"] = t[f"{s.label} rank"].map(
            lambda v: "-" if not np.isfinite(v) else str(int(v)))
    rep.table("sobol_rankings", t, "Sobol' rankings side by side.", shown=shown)
    summary["rankings"] = t


def _map_sections(rep, studies, left_out, summary) -> None:
    from .analyses.maps import Map, envelope_boundaries

    have = [s for s in studies if "map" in s.states]
    rep.heading("Envelope boundaries")
    if len(have) < 2:
        rep.para("Fewer than two studies hold a `map` run: the envelopes are not compared.")
        if have:
            left_out.append("the envelope boundaries (a `map` run in only "
                            + ", ".join(s.label for s in have) + ")")
        return
    tables = {s.label: Map().map_table(s.states["map"]) for s in have}
    usable = [s for s in have if tables[s.label]["planet_mass"].nunique() >= 2]
    for s in have:
        if s not in usable:
            left_out.append(f"{s.label}: the map has one planet mass (no boundary in mass)")
    if len(usable) < 2:
        rep.para("Fewer than two maps span more than one planet mass.")
        return
    bounds = {s.label: envelope_boundaries(tables[s.label]).set_index("surface_pressure")
              for s in usable}
    pressures = _shared_pressures([np.asarray(b.index) for b in bounds.values()])
    for s in usable:
        extra = sorted(set(map(float, bounds[s.label].index)) - set(pressures))
        if extra:
            left_out.append(f"{s.label}: map pressures {', '.join(_fmt(p) for p in extra)} bar "
                            "(not in every study)")
    if not pressures:
        rep.para("The maps share no surface pressure.")
        return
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
    t = pd.DataFrame(rows)
    grids = {s.label: tuple(np.unique(tables[s.label]["planet_mass"])) for s in usable}
    same = len(set(grids.values())) == 1
    rep.para(
        "Planet mass [Earth masses] where the probability of being spacefaring first falls "
        "through each level going up in mass, per shared pressure [bar] (as in each study's "
        "report: interpolated in log mass between grid masses; inf = above the grid, '-' = "
        "never reached), with the difference to the baseline."
        + ("" if same else " The maps' mass grids differ, so part of a difference can come "
           "from the interpolation."))
    rep.table("envelope_boundaries", t, "Envelope boundaries side by side [Earth masses].")
    summary["boundaries"] = t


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
    from .analyses.spread import REFERENCE_MASSES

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


# --------------------------------------------------------------------------------------------
# Entry point


def compare_studies(study_dirs, out=None, *, labels: list[str] | None = None, rng=None,
                    n_boot: int | None = None, num_resamples: int | None = None,
                    conf_level: float | None = None, figures: bool = True, dpi: int = 110,
                    n_jobs: int | None = None, partial: bool = False) -> dict[str, Any]:
    """Write a report comparing stored studies (the first is the baseline).

    Parameters
    ----------
    study_dirs : sequence of path-like
        Two or more results directories (``reports/<study>``).
    out : path-like, optional
        Output directory; default ``reports/compare/<first>-vs-<second>[...]``. It must not
        be one of the studies' directories.
    labels : list of str, optional
        Names of the studies in the report (default their study names, made unique).
    rng : None, int, SeedSequence or Generator
        Bootstrap randomness (SPEC 7); default 0, so the comparison is reproducible.
    n_boot, num_resamples, conf_level : optional
        Bootstrap resamples of the quantile differences and of the Sobol' half-widths, and the
        coverage of every interval; default those of :func:`sfuq.report.build_report` (1000,
        100 and 0.95; a comparison does not read the studies' ``[analyses]`` tables).
    figures, dpi, n_jobs
        As for :func:`sfuq.report.build_report`.
    partial : bool
        Accept studies that did not complete (their complete runs are compared).

    Returns
    -------
    dict
        ``markdown``, ``html`` (paths), ``tables``, ``figures`` (directories), ``left_out``
        (what the studies do not share) and ``failures`` (comparisons that could not be made;
        all of them when the studies share nothing).

    Raises
    ------
    SfuqError
        Fewer than two directories, an output directory that is one of them, or a study that
        cannot be read (damaged, being written, incomplete without ``partial``).
    """
    from .integrity import verified_studies
    from .report import _DEFAULTS, Report, make_parallel
    from .scenario import prior_differences, priors_of

    dirs = [Path(d) for d in study_dirs]
    if len(dirs) < 2:
        raise SfuqError("compare needs at least two results directories")
    if len({d.resolve() for d in dirs}) != len(dirs):
        raise SfuqError("compare: a results directory is given twice")
    opts = {k: cast(_DEFAULTS[k] if v is None else v) for k, v, cast in (
        ("n_boot", n_boot, int), ("num_resamples", num_resamples, int),
        ("conf_level", conf_level, float))}
    if not 0.0 < opts["conf_level"] < 1.0:
        raise SfuqError(f"--conf-level must lie in (0, 1), got {conf_level!r}")
    gen = np.random.default_rng(0 if rng is None else rng)
    parallel = make_parallel(n_jobs)
    parallel.warm()  # before the locks are taken: the workers must not hold them
    try:
        with verified_studies(dirs, partial=partial) as banners:
            studies = []
            for d in dirs:
                studies.append(_Study(d, storage.read_manifest(d)))
            _labels(studies, labels)
            if out is None:  # one folder named after the studies, whatever their labels
                out = Path("reports") / "compare" / "-vs-".join(
                    storage.sanitized_name(s.label) for s in studies)
            out = Path(out)
            if out.resolve() in {d.resolve() for d in dirs}:
                raise SfuqError(f"{out}: the comparison would overwrite a study's report; give "
                                "another --out")
            for s in studies:
                _read_states(s)
            out.mkdir(parents=True, exist_ok=True)
            for target in (REPORT_MD, REPORT_HTML, storage.TABLES_DIR, storage.FIGURES_DIR):
                storage.refuse_link(out / target)  # before writing any
            rep = Report(out, dpi=dpi, figures=figures)
            body = Report(out, dpi=dpi, figures=figures)
            left_out: list[str] = []
            failures: list[str] = []
            summary: dict[str, Any] = {}
            children = gen.spawn(3)
            _ceiling_sections(body, studies, opts, children[0], left_out, summary)
            _sobol_sections(body, studies, opts, children[1], parallel, left_out, summary)
            _map_sections(body, studies, left_out, summary)
            compared = _compared_runs()
            left_out += _runs_left_out(studies, compared)
            for s in studies:
                for name, err in s.errors.items():
                    failures.append(f"{s.label}: {name} not read: {err}")
            if not any(k in summary for k in ("quantiles", "rankings", "boundaries")):
                failures.append("the studies share no run that can be compared ("
                                + ", ".join(compared[:-1]) + f" or {compared[-1]})")

            title = "sfuq comparison: " + " vs ".join(s.label for s in studies)
            for b in banners:
                if b:
                    rep.para(b)
            rep.heading(title, 1)
            generated = datetime.now(UTC).isoformat(timespec="seconds")
            rep.para(f"Built {generated} by sfuq {__version__} from the stored results of "
                     + ", ".join(f"{s.label} (`{s.dir}`)" for s in studies)
                     + f" (no model run); baseline: {studies[0].label}.")
            rep.heading("Summary")
            rep.bullets(_summary_lines(studies, summary, opts) or
                        ["Nothing could be compared; see what was left out."])
            if left_out or failures:
                rep.heading("Left out", 3)
                rep.bullets([*left_out, *failures])
            rep.heading("What differs")
            pri = [priors_of(s.manifest)[0] for s in studies]
            diff = prior_differences(pri, [s.label for s in studies])
            rep.para("The priors that differ between the studies (distributions as written, in the "
                     "parameter's unit; `nominal` = not sampled), which explain the differences "
                     "below, and the settings of each study."
                     + (" The studies have the same priors." if diff.empty else ""))
            if not diff.empty:
                rep.table("prior_differences", diff, "Prior differences.")
            rep.table("settings", _settings_rows(studies), "Settings of each study.")
            rep.extend(body)
            rep.render(parallel)
        md_path = storage.write_file(out / REPORT_MD, rep.markdown(), fsync=False)
        html_path = storage.write_file(out / REPORT_HTML, rep.html(title), fsync=False)
        return {"markdown": md_path, "html": html_path, "tables": out / "tables",
                "figures": out / "figures", "left_out": left_out, "failures": failures}
    finally:
        parallel.close()


def _summary_lines(studies, summary, opts) -> list[str]:
    from .analyses.common import fmt

    lines = []
    base = studies[0].label
    cl = f"{100 * opts['conf_level']:g}%"
    q = summary.get("quantiles")
    if q is not None and len(q):
        p = q["surface_pressure"].to_numpy(dtype=float)
        p0 = p[nearest_1_bar(p)]
        for other, g in q[q["surface_pressure"] == p0].groupby("study", sort=False):
            med = g[g["quantile"] == 0.5].iloc[0]
            lines.append(
                f"At {fmt(p0)} bar the median ceiling is {fmt(med['value'])} Earth masses in "
                f"{other} against {fmt(med[base])} in {base}: a difference of "
                f"{fmt(med['difference'])} ({cl} interval {fmt(med['low'])} to "
                f"{fmt(med['high'])}).")
    pr = summary.get("probabilities")
    if pr is not None and len(pr):
        p = pr["surface_pressure"].to_numpy(dtype=float)
        p0 = p[nearest_1_bar(p)]
        for other, g in pr[pr["surface_pressure"] == p0].groupby("study", sort=False):
            parts = [f"P(ceiling < {r['threshold']:g}) {fmt(r[base])} -> {fmt(r['value'])} "
                     f"({cl} interval of the change {fmt(r['low'])} to {fmt(r['high'])})"
                     for _, r in g.iterrows()]
            lines.append(f"At {fmt(p0)} bar, from {base} to {other}: " + "; ".join(parts) + ".")
    t = summary.get("rankings")
    if t is not None and len(t):
        same, changed = [], []
        for out, g in t.groupby("output", sort=False):
            tops = {}
            for s in studies:
                col = f"{s.label} rank"
                if col in g and (g[col] == 1).any():
                    tops[s.label] = g.loc[g[col] == 1, "parameter"].iloc[0]
            if len(tops) == len(studies) and len(set(tops.values())) == 1:
                same.append(f"{out} ({next(iter(tops.values()))})")
            elif tops:
                changed.append(f"{out}: " + ", ".join(f"{p} in {lab}" for lab, p in
                                                      tops.items()))
        if changed:
            lines.append("The leading parameter (largest S_T) changes for " + "; ".join(changed)
                         + ".")
        if same:
            lines.append("The leading parameter is the same in every study for "
                         + ", ".join(same) + ".")
    b = summary.get("boundaries")
    if b is not None and len(b):
        p = b["surface_pressure"].to_numpy(dtype=float)
        p0 = p[nearest_1_bar(p)]
        row = b[(b["surface_pressure"] == p0) & (b["level"] == 0.5)]
        if len(row):
            r = row.iloc[0]
            lines.append(f"On the maps at {fmt(p0)} bar, the probability of being spacefaring "
                         "falls below 0.5 at " + ", ".join(f"{fmt(r[s.label])} Earth masses in "
                                                          f"{s.label}" for s in studies
                                                          if s.label in r) + ".")
    return lines
