"""Regional sensitivity and moment-independent indices of the ceiling (run ``ceiling``).

No new model runs: everything here reads the ceiling run's samples (the sampled parameters and
the ceiling at each pressure, table ``ceilings``).

**Monte Carlo filtering** (Spear and Hornberger 1980; Hornberger and Spear 1981). For each target
planet mass M (``[analyses] rsa_targets``, default :data:`TARGETS` [Earth masses]) the samples
split into those whose ceiling exceeds M - a planet of mass M is within their envelope, the
ceiling being the first infeasible mass - and those whose ceiling does not. Per parameter the
section compares the two conditional distributions: their empirical CDFs (figures), the
two-sample Kolmogorov-Smirnov distance D between them and its p-value, and a requirements table:
P(ceiling > M) with its binomial standard error and Wilson interval, and the 5/50/95% points of
the parameter among the samples that reach M, beside those of all samples. A censored ceiling
(feasible up to the search bound) reaches every target below the bound.

A target with fewer than :data:`MIN_SIDE` samples on either side is skipped (no distance, no
quantiles of the samples that reach it; the ``status`` column and the report say how many there
are), and under correlated priors the report says that dependence confounds the filtering: a
parameter correlated with one that matters differs between the two groups without any influence
of its own.

SALib's ``rsa`` does not fit this split: it cuts the output into quantile bins and compares the
inputs inside and outside each bin with the Cramer-von Mises statistic. The split at a target
therefore uses :func:`scipy.stats.ks_2samp`, and SALib's binned analysis is reported beside it
(:data:`RSA_BINS` bins of the ceiling at the reference pressure).

**Moment-independent indices** (:func:`SALib.analyze.delta.analyze`, Borgonovo's delta with
Plischke, Borgonovo and Smith's 2013 given-data estimator, and :func:`SALib.analyze.pawn.analyze`,
Pianosi and Wagener's PAWN, the median KS distance over ``pawn_slides`` conditioning slides),
beside the Sobol' indices of the ceiling at the reference pressure (the pressure nearest 1 bar),
because the ceiling's distribution is skewed and a variance ranking need not hold without
variance. A censored ceiling enters them at the value the Sobol' analysis uses
(:func:`sfuq.analyses.common.ceiling_clip`). SALib's delta costs about a millisecond per sample
and bootstrap resample and parameter, so it runs on the first ``delta_samples`` samples (default
:data:`DELTA_SAMPLES`) with ``delta_resamples`` bootstrap resamples, and PAWN on the first
``pawn_samples`` (default :data:`SUBSAMPLE`); the report says how many. The table's last row,
:data:`DUMMY`, is the null baseline: an independent U(0, 1) column, analysed like a parameter with
a seed of its own (drawn after the parameters' seeds, so their rows do not change), and
``above_null`` marks the parameters whose delta exceeds its prediction bound
(:func:`null_threshold`). Delta's limits come from its spread over :data:`DELTA_BLOCKS`
independent blocks of ``delta_samples`` samples where the run holds them
(:func:`delta_blocks`), because SALib's bootstrap half-width understates the spread between
samples; else they are that half-width, with the caveat. The first samples
are a sample of the priors in their own right: for a Sobol' sequence the first 2^k points are
balanced, and a run of several replicates starts with its first replicate.

**Scale.** While the run has at most :data:`sfuq.analyses.common.EXACT_LIMIT` samples the
reduction keeps the sampled values with the ceilings and everything above is exact. Above that
limit each chunk keeps, per parameter, a histogram of its values on :data:`BINS` equal bins over
its prior's support (fixed when the run is planned and recorded in the run's ``regional``
entry), for all samples and for those that reach each target at each pressure (sparse counts,
merged exactly in any order), plus the first :data:`SUBSAMPLE` samples themselves. The KS
distance is then bracketed: ``ks`` is the largest difference of the two ECDFs at the bin edges
(never above the exact D) and ``ks_upper`` bounds the exact D from above (within a bin each ECDF
lies between its values at the two edges); the p-value is Smirnov's asymptotic one
(:data:`scipy.stats.kstwo`, as ``ks_2samp`` uses for large samples) at ``ks``, the conservative
end. Quantiles of a parameter come from its bins, within one bin width; delta, PAWN and SALib's
RSA use the first :data:`SUBSAMPLE` samples.

**Per model choice.** With an uncertain ``[model]`` choice the reduction keeps each sample's
code, and the report repeats every table on the samples of each choice alone
(:func:`regional_by_model`: the filtering, from histograms per choice above the exact limit;
:func:`moments_by_model`: SALib's RSA, delta, PAWN and the null baseline), in
``*_by_model.csv`` tables with ``choice``, ``model_code`` and ``model_value`` first.
"""

from __future__ import annotations

import copy
import functools
import math
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from scipy.stats import t as student_t

from ..errors import InputFileError, SfuqError
from ..figstyle import bar_panels, margins
from ..params import PARAMETERS
from ..stats import rsa_pawn
from ..stats.differences import mover_difference
from ..stats.intervals import binomial_proportion, check_values
from ..stats.sketch import unique_pairs
from .base import Analysis, Option, ReportContext, chunk_is_empty, grid_index, nonempty_parts
from .common import (
    ceiling_clip,
    compare_by_model,
    exact_run,
    fmt,
    nearest_1_bar,
    pm,
    run_pressures,
    same_options_text,
    side_by_side,
    sig,
    with_choice,
)
from .registry import register
from .spread import CHOICE_COLOURS, model_columns

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["OPTIONS", "Regional", "check_options", "ks_from_histograms", "moments_by_model",
           "regional_by_model", "summary_lines"]

TARGETS = (8.0, 10.0, 11.5, 15.0)
"""Default target planet masses [Earth masses]."""

BINS = 1024
"""Bins per parameter of the histograms kept above the exact limit."""

SUBSAMPLE = 1 << 16
"""Samples (the first, by sample index) always kept exactly, for delta, PAWN and SALib's RSA."""

DELTA_SAMPLES = 2048
"""Default number of samples SALib's delta reads."""

RSA_BINS = 10
"""Bins of the ceiling in SALib's output-space RSA (deciles)."""

MIN_SIDE = 50
"""Fewest samples on either side of a target (reaching it and not) for its KS distance and
the quantiles of the samples that reach it: with fewer, the target is skipped and the tables
say why (a split of one sample against thirty thousand gives a KS distance near 1 that
means nothing)."""

DUMMY = "dummy"
"""Name of the null-baseline row of the moment-independent table: an independent U(0, 1)
column the ceiling does not depend on."""

DELTA_BLOCKS = 5
"""Independent blocks of ``delta_samples`` samples (the first one is the reported estimate)
whose spread gives delta's interval, where the run holds that many."""

DELTA_CONF_CAVEAT = (
    "SALib's bootstrap half-width (`delta_conf`) understates the spread of delta between "
    "independent samples: measured on the shipped studies' ceiling, the seed-to-seed spread is "
    "1.6 to 2.9 times wider")
"""The measured caveat on SALib's delta confidence width."""

_PROBS = (0.05, 0.5, 0.95)

OPTIONS: tuple[tuple[str, str, str], ...] = (
    ("rsa_targets", "a non-empty list of numbers > 0",
     "target planet masses of the regional sensitivity [Earth masses] (default 8, 10, 11.5, "
     "15)"),
    ("delta_samples", f"an integer in [64, {SUBSAMPLE}]",
     f"samples SALib's delta reads (default {DELTA_SAMPLES})"),
    ("delta_resamples", "an integer in [2, 10000]", "bootstrap resamples of delta (default 20)"),
    ("pawn_samples", f"an integer in [64, {SUBSAMPLE}]",
     f"samples PAWN reads (default {SUBSAMPLE})"),
    ("pawn_slides", "an integer in [2, 100]", "conditioning slides of PAWN (default 10)"),
)
"""The ``[analyses]`` keys of this analysis: (key, allowed values, meaning)."""

_INT_OPTIONS = {"delta_samples": (64, SUBSAMPLE, DELTA_SAMPLES),
                "delta_resamples": (2, 10000, 20),
                "pawn_samples": (64, SUBSAMPLE, SUBSAMPLE),
                "pawn_slides": (2, 100, 10)}


def check_options(path: str | Path, analyses: dict[str, Any]) -> None:
    """Check this analysis's keys of a study's ``[analyses]`` table (others pass through).

    Raises
    ------
    sfuq.errors.InputFileError
        Naming the file, the key ``analyses.<key>`` and the allowed values.
    """
    if "rsa_targets" in analyses:
        v = analyses["rsa_targets"]
        ok = isinstance(v, list) and v and all(
            not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x)
            and x > 0 for x in v)
        if not ok:
            raise InputFileError(path, "analyses.rsa_targets",
                                 f"expected a non-empty list of planet masses > 0 [Earth "
                                 f"masses], got {v!r}")
    for key, (lo, hi, _) in _INT_OPTIONS.items():
        if key in analyses:
            v = analyses[key]
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise InputFileError(path, f"analyses.{key}",
                                     f"expected an integer in [{lo}, {hi}], got {v!r}")


def _parse_option(key: str):
    """The parser of this analysis's key ``key`` (:class:`sfuq.analyses.base.Option`): the
    value checked by :func:`check_options`, kept as given."""

    def parse(r, runs):
        v = r.get(key)
        check_options(r.path, {key: v})
        return v

    return parse


def _option(analyses: dict[str, Any], key: str) -> int:
    return int(analyses.get(key, _INT_OPTIONS[key][2]))


def targets_of(analyses: dict[str, Any]) -> tuple[float, ...]:
    """The target masses of a study's ``[analyses]`` table, increasing [Earth masses]."""
    return tuple(sorted({float(v) for v in analyses.get("rsa_targets", TARGETS)}))


def _support(prior) -> tuple[float, float]:
    """A finite interval holding the prior's support, up to 1e-9 of its mass in each unbounded
    tail [unit of the parameter]."""
    low, high, _, _ = prior.support
    lo = low if math.isfinite(low) else float(prior.ppf(np.array(1e-9)))
    hi = high if math.isfinite(high) else float(prior.ppf(np.array(1.0 - 1e-9)))
    if not hi > lo:  # a degenerate prior: one bin around its value
        hi = lo + max(abs(lo), 1.0) * 1e-9
    return float(lo), float(hi)


def _bin(x: np.ndarray, lo: float, hi: float, bins: int) -> np.ndarray:
    """Bin of each value: 0 below ``lo``, 1..bins on [lo, hi] (``hi`` in the last), bins + 1
    above ``hi``."""
    w = (hi - lo) / bins
    k = np.floor((x - lo) / w).astype(np.int64)
    k = np.minimum(k, bins - 1)
    return np.where(x < lo, 0, np.where(x > hi, bins + 1, k + 1))


def _edges(lo: float, hi: float, bins: int) -> np.ndarray:
    """Edges of the bins of :func:`_bin`, bins + 3 values from -inf to +inf."""
    return np.concatenate([[-np.inf], np.linspace(lo, hi, bins + 1), [np.inf]])


def _by_sample(c: dict[str, np.ndarray], names: list[str], pressures: np.ndarray,
               codes: tuple[str, ...] = ()):
    """(sample ids, values (n, d), ceilings (n, k), model codes (n, len(codes)) int8) of a
    ceilings table whose rows are one per (sample, pressure); ``codes``: the table's
    ``model_<choice>`` columns to keep."""

    s = np.asarray(c["sample"], dtype=np.int64)
    g = grid_index(c["surface_pressure"], pressures, "ceilings table surface_pressure")
    ceil = check_values(np.asarray(c["ceiling"], dtype=float), "ceiling")
    k = pressures.size
    order = np.lexsort((g, s))
    s, g = s[order], g[order]
    n = s.size // k
    if s.size != n * k or not (np.array_equal(g, np.tile(np.arange(k), n))
                               and np.all(s.reshape(n, k) == s.reshape(n, k)[:, :1])):
        raise SfuqError("ceilings table: expected one row per sample and pressure")
    first = order.reshape(n, k)[:, 0]
    x = np.column_stack([np.asarray(c[m], dtype=float)[first] for m in names]) if names else (
        np.zeros((n, 0)))
    m = np.zeros((n, len(codes)), dtype=np.int8)
    for j, col in enumerate(codes):
        m[:, j] = np.asarray(c[col])[first]
    return s.reshape(n, k)[:, 0], x, ceil[order].reshape(n, k), m


def _hist_groups(b: np.ndarray, reach: np.ndarray, d: int, t: int, offset: int):
    """(group, bin) of every count of the histograms of samples with bins ``b`` (n, d) and
    ``reach`` (n, k, t): group ``offset + j`` for parameter j among all the samples,
    ``offset + d + (p t + q) d + j`` among those reaching target q at pressure p."""
    i, p, q = np.nonzero(reach)
    groups = np.concatenate([np.tile(np.arange(d), b.shape[0]),
                             (d + ((p * t + q) * d)[:, None] + np.arange(d)).ravel()])
    return groups + offset, np.concatenate([b.ravel(), b[i].ravel()])


def _model_blocks(info: dict[str, Any], codes) -> list[tuple[str, int]]:
    """(code column, code) of each value of each uncertain model choice whose column the
    table holds (``codes``), in the record's order: the blocks of histograms per choice."""
    out = []
    for rec in ((info or {}).get("model") or {}).values():
        if isinstance(rec, dict) and rec.get("column") in codes:
            out += [(rec["column"], code) for code in range(len(rec["choices"]))]
    return out


class Regional(Analysis):
    """Monte Carlo filtering of the ceiling and moment-independent indices."""

    name = "regional"
    after = ("sobol",)  # the Sobol' S_T it sets beside delta and PAWN
    run = "ceiling"
    order = 80
    summary_order = 80
    seed_index = 7
    cost_rank = 1
    options = tuple(Option(k, allowed, meaning, _parse_option(k))
                    for k, allowed, meaning in OPTIONS)
    tables = ("ceilings",)
    version = 1  # the model codes are optional keys: a reduction without them has no split
    columns = None  # the sampled parameters, whatever they are

    compares = True

    def summary_lines(self, summary: dict) -> list[str]:
        """See :meth:`Analysis.summary_lines`."""
        return summary_lines(summary)

    def compare(self, ctx) -> bool:
        """See :func:`compare_regional`."""
        return compare_regional(ctx)

    def plan_info(self, study, run):
        grid = {n: list(_support(study.priors[n])) for n in study.priors.sampled}
        return {"regional": {"targets": list(targets_of(study.analyses)), "bins": BINS,
                             "grid": grid}}

    def reduce(self, columns, info):
        if chunk_is_empty(columns):  # contributes nothing
            return {}

        c = columns["ceilings"]
        names = [n for n in PARAMETERS if n in c]
        pressures = run_pressures(c, info)
        codes = tuple(col for col in model_columns(info) if col in c)
        s, x, ceil, m = _by_sample(c, names, pressures, codes)
        out: dict[str, Any] = {"names": np.array(names, dtype=str), "pressures": pressures,
                               "n": np.array(s.size, dtype=np.int64)}
        if codes:  # each sample's model choices, for the tables per choice
            out["model_columns"] = np.array(codes, dtype=str)
        if exact_run(info, s.size):
            out.update(sample=s, x=x, ceiling=ceil)
            if codes:
                out["model"] = m
            return out
        keep = s < SUBSAMPLE
        out.update(sample=s[keep], x=x[keep], ceiling=ceil[keep])
        if codes:
            out["model"] = m[keep]
        reg = info.get("regional") or {}
        if not reg.get("grid") or any(n not in reg["grid"] for n in names):
            raise SfuqError("ceiling run: above the exact limit the regional sensitivity needs "
                            "the histogram grid recorded when the run was planned (`regional` "
                            "in the run's record); run the study again with this sfuq")
        targets = np.asarray(reg["targets"], dtype=float)
        bins = int(reg["bins"])
        d, t = len(names), targets.size
        b = np.column_stack([_bin(x[:, j], *reg["grid"][n], bins) for j, n in enumerate(names)])
        reach = ceil[:, :, None] > targets[None, None, :]  # (n, k, t)
        groups, bucket = _hist_groups(b, reach, d, t, 0)
        # the same histograms of each model choice's samples, a block of groups each
        blocks = _model_blocks(info, codes)
        size = d * (1 + pressures.size * t)
        for j, (col, code) in enumerate(blocks):
            rows = m[:, codes.index(col)] == code
            gb, bk = _hist_groups(b[rows], reach[rows], d, t, size * (1 + j))
            groups, bucket = np.concatenate([groups, gb]), np.concatenate([bucket, bk])
        if blocks:
            out["hist.model_blocks"] = np.array([f"{col}={code}" for col, code in blocks])
        g, bb, cnt = unique_pairs(groups.astype(np.int64), bucket,
                                   np.ones(bucket.size, dtype=np.int64))
        out.update({"hist.group": g, "hist.bin": bb, "hist.count": cnt, "targets": targets,
                    "bins": np.array(bins), "lo": np.array([reg["grid"][n][0] for n in names]),
                    "hi": np.array([reg["grid"][n][1] for n in names])})
        return out

    def merge(self, parts, info):
        parts = nonempty_parts(parts)
        state: dict[str, Any] | None = None
        kept: dict[str, list] = {"sample": [], "x": [], "ceiling": []}
        hist: list[tuple] = []
        codes: list[np.ndarray] = []
        for p in parts:
            names = [str(v) for v in p["names"]]
            cols = [str(v) for v in p.get("model_columns", ())]
            if state is None:
                state = {"names": names, "pressures": np.asarray(p["pressures"], dtype=float),
                         "n": 0, "model_columns": cols}
                for k in ("targets", "bins", "lo", "hi"):
                    if k in p:
                        state[k] = np.asarray(p[k])
            elif names != state["names"] or not np.array_equal(state["pressures"],
                                                               p["pressures"]):
                raise SfuqError("regional reductions of different parameters or pressures "
                                "cannot merge")
            elif cols != state["model_columns"]:
                raise SfuqError("regional reductions of different model choices cannot merge")
            state["n"] += int(p["n"])
            for k in kept:
                kept[k].append(np.asarray(p[k]))
            if cols:
                codes.append(np.asarray(p["model"]).reshape(-1, len(cols)))
            if "hist.group" in p:
                hist.append((p["hist.group"], p["hist.bin"], p["hist.count"]))
                blocks = [str(v) for v in p.get("hist.model_blocks", ())]
                if state.setdefault("model_blocks", blocks) != blocks:
                    raise SfuqError("regional reductions of different model choices cannot "
                                    "merge")
        if state is None:
            raise SfuqError("ceiling run: no chunk to merge")
        d, k = len(state["names"]), state["pressures"].size
        s = np.concatenate(kept["sample"])
        order = np.argsort(s, kind="stable")
        state["sample"] = s[order]
        sizes = [v.size for v in kept["sample"]]
        state["x"] = np.concatenate([v.reshape(m, d) for v, m in zip(kept["x"], sizes,
                                                                      strict=True)])[order]
        state["ceiling"] = np.concatenate([v.reshape(m, k) for v, m in
                                           zip(kept["ceiling"], sizes, strict=True)])[order]
        if state["model_columns"]:
            state["model"] = np.concatenate(codes)[order]
        state["exact"] = state["sample"].size == state["n"]
        if not state["exact"]:
            if not hist:
                raise SfuqError("ceiling run: the regional reductions hold neither every sample "
                                "nor histograms")
            g, b, c = unique_pairs(*(np.concatenate(a) for a in zip(*hist, strict=True)))
            t = state["targets"].size
            bins = int(state["bins"])
            size = d * (1 + k * t)
            blocks = state.get("model_blocks") or []
            dense = np.zeros((size * (1 + len(blocks)), bins + 2), dtype=np.int64)
            dense[g, b] = c
            state["hist_all"] = dense[:d]                                   # (d, B + 2)
            state["hist_reach"] = dense[d:size].reshape(k, t, d, bins + 2)  # (k, t, d, B + 2)
            state["hist_model"] = {  # the same per model choice: "column=code" -> (all, reach)
                name: (dense[size * (1 + j):size * (1 + j) + d],
                       dense[size * (1 + j) + d:size * (2 + j)].reshape(k, t, d, bins + 2))
                for j, name in enumerate(blocks)}
        return state

    # ------------------------------------------------------------------------------------

    def section(self, rep, state, ctx: ReportContext) -> None:
        rep.heading("Regional sensitivity of the ceiling (run `ceiling`)")
        names = state["names"]
        if not names:
            rep.para("The priors sample no parameter: there is nothing to filter.")
            return
        targets = (targets_of(ctx.analyses) if state["exact"]
                   else tuple(float(v) for v in state["targets"]))
        pressures = state["pressures"]
        ref = _reference(pressures)
        ks, reqs, curves = filtering(state, targets, ctx.opts["conf_level"])
        how = ("every sample" if state["exact"] else
               f"histograms on {int(state['bins'])} equal bins of each prior's support (the run "
               f"has {state['n']} samples): `ks` and `ks_upper` bracket the exact distance")
        rep.para(
            "Monte Carlo filtering (Spear and Hornberger's regional sensitivity analysis): for "
            "each target planet mass the samples split into those whose ceiling exceeds it and "
            "those whose ceiling does not, and each parameter's two conditional distributions "
            "are compared by the two-sample Kolmogorov-Smirnov distance D (scipy's ks_2samp; "
            "SALib's rsa bins the output at its quantiles and uses the Cramer-von Mises "
            "statistic instead, which does not fit a split at a target: it is given below). "
            f"Computed from {how}. A censored ceiling (above the search bound) reaches every "
            "target below the bound. The p-values are those of independent samples; for a "
            "quasi-Monte Carlo sample (sobol, lhs) they are indicative only. A target with "
            f"fewer than {MIN_SIDE} samples on either side is skipped (no distance, no "
            "quantiles of the samples that reach it; `status` says so): a distance between a "
            "handful of samples and all the others is near 1 whatever the parameter."
            + _skipped_text(ks, ref) + _dependence_text(ctx.manifest)
        )
        rep.table("regional_ks", ks, "Kolmogorov-Smirnov distance between the parameter's "
                  "distributions in the samples whose ceiling exceeds the target [Earth masses] "
                  "and in the others, with its p-value, per surface pressure [bar].",
                  shown=ks[ks["surface_pressure"] == ref].drop(columns="surface_pressure"))
        rep.table("regional_requirements", reqs, "Requirements: per target [Earth masses] "
                  "and parameter, the probability that the ceiling exceeds the target (with "
                  "binomial standard error and Wilson interval) and the 5/50/95% points of the "
                  "parameter [its unit] among the samples that reach it, beside those of all "
                  "samples.", shown=_shown_requirements(reqs[reqs["surface_pressure"] == ref]))
        split = bool(choice_parts(state, ctx.info))  # an uncertain model choice
        parts = (filtering_by_model(state, ctx.info, targets, ctx.opts["conf_level"])
                 if split else [])
        _ecdf_figures(rep, state, curves, parts, targets, ref)
        ctx.summary["regional"] = {"ks": ks, "requirements": reqs, "reference": ref,
                                   "targets": targets,
                                   "correlated": bool(correlated_pairs(ctx.manifest))}

        # SALib's output-space RSA and the moment-independent indices, at the reference pressure
        clip = ceiling_clip(ctx.analyses, ctx.manifest)
        j = int(np.flatnonzero(pressures == ref)[0])
        y = np.minimum(state["ceiling"][:, j], clip)
        x = state["x"]
        n_delta = min(_option(ctx.analyses, "delta_samples"), y.size)
        n_pawn = min(_option(ctx.analyses, "pawn_samples"), y.size)
        tasks = [("rsa", names, x[:SUBSAMPLE], y[:SUBSAMPLE], RSA_BINS),
                 ("pawn", names, x[:n_pawn], y[:n_pawn], _option(ctx.analyses, "pawn_slides"))]
        by_rng = moments_by_model_rng(ctx.rng, len(names))  # before the pooled draws
        (rsa, pawn), deltas, null = delta_and_pawn(
            names, x, y, n_delta, n_pawn, _option(ctx.analyses, "delta_resamples"),
            _option(ctx.analyses, "pawn_slides"), ctx.opts["conf_level"], ctx.rng,
            ctx.parallel, replicates=int(ctx.info.get("replicates") or 1),
            samples=int(ctx.info.get("samples") or y.size), first=tasks)
        mom = (moments_by_model(state, ctx.info, ctx.analyses, y, ref, ctx.opts["conf_level"],
                                by_rng, ctx.parallel) if split else None)
        rep.para(
            f"SALib's regional sensitivity analysis in output space, at {fmt(ref)} bar: the "
            f"ceiling is cut into {RSA_BINS} bins at its quantiles (censored ceilings at "
            f"{fmt(clip)} Earth masses) and, per bin, the inputs of the samples in it are "
            "compared with the rest by the Cramer-von Mises statistic (as SALib returns it; "
            f"larger = more different), on the first {min(SUBSAMPLE, y.size)} samples."
        )
        rep.table("regional_rsa_salib", rsa, "SALib rsa (target Y): Cramer-von Mises statistic "
                  "per ceiling quantile bin and parameter.")
        mi = _moment_table(names, deltas, pawn, ctx.of("sobol").get("sobol"), ref, null,
                           ctx.opts["conf_level"])
        n_above = int(mi["above_null"].eq(True).sum())
        rep.para(
            f"Moment-independent indices of the ceiling at {fmt(ref)} bar beside its Sobol' "
            "indices: Borgonovo's delta (SALib's given-data estimator, `delta_raw`, with its "
            f"bootstrap confidence half-width from {_option(ctx.analyses, 'delta_resamples')} "
            f"resamples, on the first {n_delta} samples) and PAWN (median, minimum and maximum "
            f"KS distance over {_option(ctx.analyses, 'pawn_slides')} slides, on the first "
            f"{n_pawn} samples); a censored ceiling enters at {fmt(clip)} Earth masses, as in "
            "the Sobol' analysis. Ranks: 1 = most influential."
            + ("" if "ST" in mi else " The study has no Sobol' index of the ceiling at this "
               "pressure to compare with.")
            + f" Null baseline: the row `{DUMMY}` is an independent U(0, 1) column the ceiling "
            "does not depend on, analysed like the parameters (its own seed; the other rows "
            "are computed exactly as without it). A parameter with no effect scores about as "
            "much, because the estimators are biased upwards on a finite sample; "
            "`above_null` marks the parameters whose delta exceeds what a parameter without "
            f"effect may score, {fmt(mi.attrs['null_upper'])} "
            f"({mi.attrs['null_rule']}): {n_above} of {len(names)}. "
            f"{mi.attrs['delta_interval']}"
        )
        rep.table("moment_independent", mi, "Delta and PAWN indices of the ceiling, with the "
                  "total-order Sobol' index where the study has it, and the three rankings "
                  f"(of the parameters); delta's limits `delta_low`, `delta_high` "
                  f"({mi.attrs['delta_interval_short']}); the null baseline row `{DUMMY}` and "
                  "`above_null` (delta above it).")
        rep.figure("moment_independent", plot_moment_independent, (mi, ref),
                   "Delta, PAWN (median) and Sobol' S_T of the ceiling per parameter, with the "
                   "null baseline: the independent dummy column's row and what a parameter "
                   "without effect may score on delta (dotted).",
                   null_upper=mi.attrs.get("null_upper"))
        if mom is not None and len(mom[1]):
            _moment_figure_by_model(rep, mom[1], ref)
        ctx.summary["moment_independent"] = mi
        if split:
            _by_model_section(rep, state, ctx, regional_by_model(
                state, ctx.info, targets, ctx.opts["conf_level"], parts=parts), mom, ref)
        ctx.summary.setdefault("diagnostics", []).append(
            f"Regional sensitivity: {state['n']} samples"
            + ("" if state["exact"] else " (histograms; KS bracketed by ks and ks_upper)")
            + f"; delta on {n_delta} samples, PAWN on {n_pawn}.")


def _ecdf_figures(rep, state, curves, parts, targets, ref: float) -> None:
    """The filtering's ECDF figures at the reference pressure ``ref`` [bar], one per target
    [Earth masses], each followed by its split by model choice when ``parts`` (from
    :func:`filtering_by_model`) holds one."""
    for target in targets:
        name = f"regional_ecdf_{fmt(target).replace('.', 'p')}"
        c = [cv for cv in curves if cv["pressure"] == ref and cv["target"] == target]
        rep.figure(name, plot_regional_ecdfs, (c, target, ref),
                   f"Distribution of each parameter in the samples whose ceiling exceeds "
                   f"{fmt(target)} Earth masses and in the others, at {fmt(ref)} bar.")
        if not parts:
            continue
        by = [(f"{key} = {value}", [cv for cv in cvs if cv["pressure"] == ref
                                    and cv["target"] == target])
              for key, _, value, (_, _, cvs) in parts]
        rep.figure(f"{name}_by_model", plot_regional_ecdfs_by_model, (by, target, ref),
                   "The same split among the samples of each model choice (one colour per "
                   "choice): each parameter's distribution [its unit] in the choice's samples "
                   f"whose ceiling exceeds {fmt(target)} Earth masses (solid) and in its "
                   f"others (dashed), at {fmt(ref)} bar, with each choice's KS distance D [-] "
                   "above the panel"
                   + ("." if state["exact"] else
                      ", from the histograms of each choice's samples."))


def _moment_figure_by_model(rep, mi: pd.DataFrame, ref: float) -> None:
    """The figure of ``moment_independent_by_model`` (``mi``, from :func:`moments_by_model`)
    at the reference pressure ``ref`` [bar]."""
    rep.figure("moment_independent_by_model", plot_moment_independent_by_model, (mi, ref),
               "Delta and PAWN (median) [-] of the ceiling per parameter among the samples "
               f"of each model choice (one panel per choice, at {fmt(ref)} bar), with that "
               "choice's null baseline: its dummy column's row and what a parameter without "
               "effect may score on delta (dotted); no Sobol' index (not split here).",
               null_upper=mi.attrs.get("null_upper"))


# --------------------------------------------------------------------------------------------
# Per model choice


MIN_CHOICE = 64
"""Fewest samples of a model choice for its moment-independent indices (the smallest
``delta_samples``); a choice with fewer is left out of ``moment_independent_by_model``."""


def choice_parts(state: dict[str, Any], info: dict[str, Any]):
    """``(key, code, value, mask)`` per value of each uncertain model choice whose codes the
    state holds, ``mask`` selecting that value's samples among the state's (kept) samples, in
    the record's order; empty without an uncertain choice."""
    cols = list(state.get("model_columns") or ())
    out = []
    for key, rec in ((info or {}).get("model") or {}).items():
        if not isinstance(rec, dict) or rec.get("column") not in cols:
            continue
        codes = np.asarray(state["model"])[:, cols.index(rec["column"])]
        for code, value in enumerate(rec["choices"]):
            mask = codes == code
            if mask.any():
                out.append((str(key), code, str(value), mask))
    return out


def subset_state(state: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """The merged state of the samples ``mask`` selects alone, as :meth:`Regional.merge` gives
    it for a run of those samples (exact: every statistic is computed from them)."""
    return {"names": state["names"], "pressures": state["pressures"],
            "n": int(np.count_nonzero(mask)), "sample": state["sample"][mask],
            "x": state["x"][mask], "ceiling": state["ceiling"][mask], "exact": True,
            "model_columns": []}


def filtering_by_model(state: dict[str, Any], info: dict[str, Any], targets,
                       conf_level: float = 0.95) -> list[tuple[str, int, str, tuple]]:
    """:func:`filtering` of the samples of each value of each uncertain model choice:
    ``(key, code, value, (ks, requirements, curves))`` per value, in the record's order (from
    the histograms of each choice's samples above the exact limit, :func:`histogram_subset`);
    empty when the run has no uncertain choice (or its reductions hold no codes)."""
    if state["exact"]:
        parts = [(key, code, value, subset_state(state, mask))
                 for key, code, value, mask in choice_parts(state, info)]
    else:
        parts = [(key, code, value, histogram_subset(state, rec["column"], code))
                 for key, rec in ((info or {}).get("model") or {}).items()
                 if isinstance(rec, dict) and "column" in rec
                 for code, value in enumerate(rec["choices"])]
        parts = [p for p in parts if p[3] is not None]
    return [(key, code, value, filtering(sub, targets, conf_level))
            for key, code, value, sub in parts]


def regional_by_model(state: dict[str, Any], info: dict[str, Any], targets,
                      conf_level: float = 0.95, *, parts=None
                      ) -> tuple[pd.DataFrame, pd.DataFrame] | None:
    """The tables ``regional_ks`` and ``regional_requirements`` (:func:`filtering`) of the
    samples of each value of each uncertain model choice, each with ``choice`` (the key),
    ``model_code`` and ``model_value`` first: one block per (choice, value).

    Above :data:`sfuq.analyses.common.EXACT_LIMIT` samples they come from the histograms of
    each choice's samples (:func:`histogram_subset`), bracketing the distances as the pooled
    tables do. None when the run has no uncertain choice (or its reductions hold no codes).
    ``parts``: the result of :func:`filtering_by_model` when already computed.
    """
    if parts is None:
        parts = filtering_by_model(state, info, targets, conf_level)
    if not parts:
        return None
    ks = [with_choice(k, key, code, value) for key, code, value, (k, _, _) in parts]
    reqs = [with_choice(r, key, code, value) for key, code, value, (_, r, _) in parts]
    return pd.concat(ks, ignore_index=True), pd.concat(reqs, ignore_index=True)


def histogram_subset(state: dict[str, Any], column: str, code: int) -> dict[str, Any] | None:
    """The merged histogram state (a run above the exact limit) of the samples of one model
    choice, as :meth:`Regional.merge` gives it for a run of those samples alone; None when the
    reductions hold no histograms of that choice (or it has no sample)."""
    got = (state.get("hist_model") or {}).get(f"{column}={code}")
    if got is None or not got[0][:1].sum():
        return None
    sub = {k: state[k] for k in ("names", "pressures", "targets", "bins", "lo", "hi")}
    sub.update(exact=False, n=int(got[0][0].sum()), hist_all=got[0], hist_reach=got[1],
               x=state["x"][:0], ceiling=state["ceiling"][:0], sample=state["sample"][:0],
               model_columns=[])
    return sub


def moments_by_model(state: dict[str, Any], info: dict[str, Any], analyses: dict[str, Any],
                     y: np.ndarray, ref: float, conf_level: float, rng, parallel
                     ) -> tuple[pd.DataFrame, pd.DataFrame, list[str]] | None:
    """SALib's output-space RSA and the moment-independent table (delta with its limits,
    PAWN, the null baseline row and ``above_null``) of the samples of each value of each
    uncertain model choice, computed as the pooled tables are (:func:`delta_and_pawn`,
    :func:`_moment_table`) on that value's samples alone, in sample order.

    Parameters
    ----------
    state : dict
        From :meth:`Regional.merge` (its kept samples and their codes).
    info : dict
        The run's record (its ``model``).
    analyses : dict
        The study's ``[analyses]`` (delta and PAWN options).
    y : numpy.ndarray
        The clipped ceiling of the kept samples at the reference pressure [Earth masses].
    ref : float
        The reference pressure [bar].
    rng : numpy.random.Generator
        Spawns one child per (choice, value), in order, each seeding that part as the
        section's generator seeds the pooled table.
    parallel : callable
        ``parallel(fn, tasks)``.

    Returns
    -------
    (pandas.DataFrame, pandas.DataFrame, list of str) or None
        The RSA and moment tables with ``choice``, ``model_code``, ``model_value`` first, and
        the parts left out (fewer than :data:`MIN_CHOICE` samples); None without an uncertain
        choice. The moment table's ``attrs["null_upper"]`` holds each part's bound on the delta
        of a parameter without effect [-] (:func:`null_threshold`), keyed ``(key, code)``.
    """
    parts = choice_parts(state, info)
    if not parts:
        return None
    names = state["names"]
    children = np.random.default_rng(rng).spawn(len(parts))
    slides = _option(analyses, "pawn_slides")
    rsa_out, mi_out, skipped = [], [], []
    null_upper: dict[tuple[str, int], float] = {}
    for (key, code, value, mask), child in zip(parts, children, strict=True):
        xs, ys = state["x"][mask], y[mask]
        if ys.size < MIN_CHOICE:
            skipped.append(f"{key} = {value} ({ys.size} samples)")
            continue
        n_delta = min(_option(analyses, "delta_samples"), ys.size)
        n_pawn = min(_option(analyses, "pawn_samples"), ys.size)
        tasks = [("rsa", names, xs[:SUBSAMPLE], ys[:SUBSAMPLE], RSA_BINS),
                 ("pawn", names, xs[:n_pawn], ys[:n_pawn], slides)]
        (rsa, pawn), deltas, null = delta_and_pawn(
            names, xs, ys, n_delta, n_pawn, _option(analyses, "delta_resamples"), slides,
            conf_level, child, parallel, replicates=1, samples=ys.size, first=tasks)
        mi = _moment_table(names, deltas, pawn, None, ref, null, conf_level)
        null_upper[(key, code)] = float(mi.attrs.get("null_upper", math.nan))
        mi = with_choice(mi, key, code, value).assign(n_delta=n_delta, n_pawn=n_pawn)
        rsa_out.append(with_choice(rsa, key, code, value))
        mi_out.append(mi)
    if not mi_out:
        return pd.DataFrame(), pd.DataFrame(), skipped
    mi = pd.concat(mi_out, ignore_index=True)
    mi.attrs = {"null_upper": null_upper}  # [-] per (key, code), for the figure
    return pd.concat(rsa_out, ignore_index=True), mi, skipped


def _by_model_section(rep, state, ctx: ReportContext, filt, mom, ref: float) -> None:
    """The regional tables per model choice, when the run has an uncertain choice: ``filt``
    from :func:`regional_by_model`, ``mom`` from :func:`moments_by_model`; ``ref`` the
    reference pressure [bar]."""
    choices = ", ".join(f"{k} ({' or '.join(c['choices'])})" for k, c in
                        (ctx.info.get("model") or {}).items() if "column" in c)
    rep.para(
        f"The model's form is uncertain in this study ({choices}): the tables above mix the "
        "choices by their weights. The tables `regional_ks_by_model` and "
        "`regional_requirements_by_model` repeat the filtering on the samples of each choice "
        "alone (one block per choice: the distances, P(ceiling > target) and the parameter's "
        "points among that choice's samples), `regional_rsa_salib_by_model` and "
        "`moment_independent_by_model` SALib's RSA, delta, PAWN and the null baseline on them "
        f"(delta on the first {_option(ctx.analyses, 'delta_samples')} of each choice's "
        "samples at most, `n_delta` and `n_pawn` per block; no Sobol' column: the Sobol' "
        "indices are not split here)."
        + ("" if state["exact"] else " The run holds too many samples to keep every one: "
           "the filtering per choice comes from the histograms of each choice's samples "
           "(`ks` and `ks_upper` bracket the distance), the moment-independent indices from "
           "the kept first samples of each choice.")
        + ("" if filt is not None else " Its reductions hold no histograms per choice, so "
           "the filtering is not split.")
        + (f" Left out (fewer than {MIN_CHOICE} samples): " + "; ".join(mom[2]) + "."
           if mom and mom[2] else ""))
    if filt is not None:
        rep.table("regional_ks_by_model", filt[0], "Kolmogorov-Smirnov distances per model "
                  "choice, target [Earth masses], parameter and surface pressure [bar].",
                  shown=False)
        rep.table("regional_requirements_by_model", filt[1], "Requirements per model choice: "
                  "P(ceiling > target) with its limits and the parameter's 5/50/95% points "
                  "[its unit] among that choice's samples that reach the target.", shown=False)
        ctx.summary["regional_by_model"] = {"ks": filt[0], "requirements": filt[1]}
    if mom is not None and len(mom[1]):
        rep.table("regional_rsa_salib_by_model", mom[0], "SALib rsa per model choice: "
                  "Cramer-von Mises statistic per ceiling quantile bin and parameter.",
                  shown=False)
        mi = mom[1]
        shown = pd.DataFrame({
            "choice": mi["choice"], "value": mi["model_value"], "parameter": mi["parameter"],
            "delta": mi["delta"],
            "delta limits": [f"{fmt(a)} - {fmt(b)}" for a, b in
                             zip(mi["delta_low"], mi["delta_high"], strict=True)],
            "PAWN": mi["pawn_median"],
            "above_null": ["-" if pd.isna(v) else ("yes" if v else "no")
                           for v in mi["above_null"]]})
        rep.table("moment_independent_by_model", mi, f"Delta and PAWN of the ceiling at "
                  f"{fmt(ref)} bar per model choice, with the null baseline row `{DUMMY}` of "
                  "each choice and `above_null` against it.", shown=shown)
        ctx.summary["moment_independent_by_model"] = mi


def _reference(pressures: np.ndarray) -> float:
    """The pressure nearest 1 bar [bar]."""
    p = np.asarray(pressures, dtype=float)
    return float(p[nearest_1_bar(p)])


# --------------------------------------------------------------------------------------------
# Filtering


def ks_from_histograms(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """Bracket of the two-sample KS distance from counts of the two samples on common bins.

    Parameters
    ----------
    a, b : numpy.ndarray
        Counts per bin of the two samples (same bins, in increasing order).

    Returns
    -------
    (float, float)
        ``(low, high)``: ``low`` is the largest difference of the two empirical CDFs at the bin
        edges (never above the exact D), ``high`` bounds D from above (within a bin each ECDF
        lies between its values at the bin's two edges). NaN if a sample is empty.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    na, nb = a.sum(), b.sum()
    if na == 0 or nb == 0:
        return math.nan, math.nan
    fa = np.concatenate([[0.0], np.cumsum(a) / na])
    fb = np.concatenate([[0.0], np.cumsum(b) / nb])
    low = float(np.max(np.abs(fa - fb)))
    high = float(max(np.max(fa[1:] - fb[:-1]), np.max(fb[1:] - fa[:-1])))
    return low, max(low, high)


def _hist_quantiles(counts: np.ndarray, edges: np.ndarray, probs) -> np.ndarray:
    """Type-7 quantiles from counts on bins, each order statistic placed by its rank within its
    bin (within one bin width; the open-ended first and last bins at their finite edge)."""
    n = int(counts.sum())
    if n == 0:
        return np.full(len(probs), np.nan)
    cum = np.cumsum(counts)
    lo_e = np.where(np.isfinite(edges[:-1]), edges[:-1], edges[1:])
    hi_e = np.where(np.isfinite(edges[1:]), edges[1:], edges[:-1])

    def order_stat(r):  # r-th smallest, 0-based
        i = int(np.searchsorted(cum, r + 1, side="left"))
        before = cum[i] - counts[i]
        return lo_e[i] + (r - before + 0.5) / counts[i] * (hi_e[i] - lo_e[i])

    out = []
    for p in probs:
        h = (n - 1) * p
        j = int(math.floor(h))
        lo = order_stat(j)
        hi = order_stat(min(j + 1, n - 1))
        out.append(lo + (hi - lo) * (h - j))
    return np.array(out)


def filtering(state: dict[str, Any], targets, conf_level: float = 0.95):
    """The KS table, the requirements table and the ECDF curves of the filtering.

    Parameters
    ----------
    state : dict
        From :meth:`Regional.merge`.
    targets : sequence of float
        Target planet masses [Earth masses].
    conf_level : float
        Coverage of the Wilson interval of P(ceiling > target).

    Returns
    -------
    (pandas.DataFrame, pandas.DataFrame, list of dict)
    """
    from scipy import stats


    names, pressures = state["names"], state["pressures"]
    exact = state["exact"]
    if not exact:
        bins = int(state["bins"])
        recorded = [float(v) for v in state["targets"]]
    ks_rows, req_rows, curves = [], [], []
    x = state["x"]
    if exact:  # per parameter, once: its sorted values, quantiles and ECDF grid
        orders = [np.argsort(x[:, i], kind="stable") for i in range(len(names))]
        x_sorted = [x[o, i] for i, o in enumerate(orders)]
        q_alls = [np.quantile(x[:, i], _PROBS) for i in range(len(names))]
        grids = [np.linspace(x[:, i].min(), x[:, i].max(), 256) for i in range(len(names))]
    for j, p in enumerate(pressures):
        c = state["ceiling"][:, j]
        for target in targets:
            if exact:
                reach = c > target
                n_reach, n = int(reach.sum()), c.size
            else:
                ti = recorded.index(float(target))
                n = int(state["n"])
                n_reach = int(state["hist_reach"][j, ti, 0].sum())
            prop = binomial_proportion(n_reach, n, conf_level=conf_level)
            for i, name in enumerate(names):
                row = {"surface_pressure": float(p), "target": float(target), "parameter": name}
                if exact:
                    xa = x[reach, i]
                    at = reach[orders[i]]
                    sa, sb = x_sorted[i][at], x_sorted[i][~at]  # the two samples, sorted
                    if sa.size and sb.size:
                        d, pv = ks_2samp_sorted(sa, sb)
                        d_hi = d
                    else:
                        d = d_hi = pv = math.nan
                    q = (np.quantile(xa, _PROBS) if xa.size else np.full(3, np.nan))
                    q_all, grid = q_alls[i], grids[i]
                    fa = np.searchsorted(sa, grid, side="right") / max(sa.size, 1)
                    fb = np.searchsorted(sb, grid, side="right") / max(sb.size, 1)
                else:
                    ha = state["hist_reach"][j, ti, i]
                    hb = state["hist_all"][i] - ha
                    d, d_hi = ks_from_histograms(ha, hb)
                    na, nb = int(ha.sum()), int(hb.sum())
                    pv = (float(stats.kstwo.sf(d, round(na * nb / (na + nb))))
                          if na and nb else math.nan)
                    edges = _edges(float(state["lo"][i]), float(state["hi"][i]), bins)
                    q = _hist_quantiles(ha, edges, _PROBS)
                    q_all = _hist_quantiles(state["hist_all"][i], edges, _PROBS)
                    grid = edges[1:-1]
                    fa = np.cumsum(ha)[:-1] / max(na, 1)
                    fb = np.cumsum(hb)[:-1] / max(nb, 1)
                status = ("all samples reach the target" if n_reach == n else
                          "no sample reaches the target" if n_reach == 0 else "")
                thin = not status and min(n_reach, n - n_reach) < MIN_SIDE
                if thin:  # skipped: too few samples on one side for a distance to mean much
                    status = (f"skipped: {n_reach} sample(s) reach the target and "
                              f"{n - n_reach} do not, fewer than {MIN_SIDE} on one side")
                    d = d_hi = pv = math.nan
                    if n_reach < MIN_SIDE:
                        q = np.full(3, np.nan)
                ks_rows.append({**row, "n_reach": n_reach, "n_miss": n - n_reach, "ks": d,
                                "ks_upper": d_hi, "p_value": pv, "status": status})
                req_rows.append({**row, "unit": PARAMETERS[name].unit, "n": n,
                                 "n_reach": n_reach, "p_reach": float(prop["p"]),
                                 "p_reach_se": float(prop["se"]),
                                 "p_reach_low": float(prop["low"]),
                                 "p_reach_high": float(prop["high"]),
                                 "q05": q[0], "q50": q[1], "q95": q[2],
                                 "q05_all": q_all[0], "q50_all": q_all[1], "q95_all": q_all[2]})
                curves.append({"pressure": float(p), "target": float(target), "parameter": name,
                               "unit": PARAMETERS[name].unit, "grid": grid, "reach": fa,
                               "miss": fb, "ks": d, "n_reach": n_reach, "n_miss": n - n_reach,
                               "skipped": thin})
    return pd.DataFrame(ks_rows), pd.DataFrame(req_rows), curves


KS_EXACT_LIMIT = 10000
"""Largest sample on either side for which scipy's ``ks_2samp`` (method "auto") computes an
exact p-value; above it, the asymptotic one that :func:`ks_2samp_sorted` computes itself."""


def ks_2samp_sorted(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """``scipy.stats.ks_2samp(a, b)`` (two-sided, method "auto") of two sorted samples: the
    distance D and its p-value, the same numbers.

    With more than :data:`KS_EXACT_LIMIT` values on one side scipy's p-value is the
    asymptotic one, the Kolmogorov distribution's survival function at D for
    ``round(m n / (m + n))`` samples: computed here from the same operations on the sorted
    samples, without scipy's argument handling and sorts; else (or with a non-finite value)
    scipy's own function."""
    from scipy import stats

    n1, n2 = a.size, b.size
    if max(n1, n2) <= KS_EXACT_LIMIT or not (np.isfinite(a).all() and np.isfinite(b).all()):
        r = stats.ks_2samp(a, b)
        return float(r.statistic), float(r.pvalue)
    both = np.concatenate([a, b])
    cddiffs = (np.searchsorted(a, both, side="right") / n1
               - np.searchsorted(b, both, side="right") / n2)
    low = np.clip(-cddiffs[np.argmin(cddiffs)], 0, 1)
    high = cddiffs[np.argmax(cddiffs)]
    d = low if low > high else high
    m, n = sorted([float(n1), float(n2)], reverse=True)
    en = m * n / (m + n)
    return float(d), float(np.clip(stats.kstwo.sf(d, np.round(en)), 0, 1))


def _shown_requirements(r: pd.DataFrame) -> pd.DataFrame:
    return pd.DataFrame({
        "target [M_E]": r["target"], "parameter": r["parameter"], "unit": r["unit"],
        "P(ceiling > target)": [pm(a, b) for a, b in zip(r["p_reach"], r["p_reach_se"],
                                                          strict=True)],
        "q05 reach": r["q05"], "q50 reach": r["q50"], "q95 reach": r["q95"],
        "q05 all": r["q05_all"], "q50 all": r["q50_all"], "q95 all": r["q95_all"],
        "surface pressure [bar]": [fmt(v) for v in r["surface_pressure"]],
    })


# --------------------------------------------------------------------------------------------
# SALib (on the report's workers)


def _salib_task(task):
    """One SALib analysis: ``("rsa" | "pawn" | "delta", names, X, Y, options)``; delta's
    options are ``(resamples, conf_level, seed)``, and a fourth, False, where only its value
    and half-width are read (its note then leaves out the balanced variant's comparison)."""
    kind, names, x, y, opt = task
    problem = {"num_vars": len(names), "names": list(names),
               "bounds": [[float(np.min(x[:, i])), float(np.max(x[:, i]))]
                          for i in range(len(names))]}
    # SALib's delta seeds numpy's global generator: leave it as it was found
    fmt_before, state = warnings.formatwarning, np.random.get_state()  # noqa: NPY002
    try:
        # SALib resets the warning filters and prints; one BLAS thread, because the tiny
        # triangular solves of scipy's gaussian_kde in delta run twenty times slower with
        # OpenBLAS's threads on a busy machine
        with warnings.catch_warnings(record=True), _one_blas_thread():
            if kind == "rsa":
                from SALib.analyze import rsa

                # SALib's statistics, bit for bit, each part ranked once where the faster path
                # is known to give them in this process (else SALib itself)
                fast = rsa_pawn.rsa_statistics(x, y, opt) if rsa_pawn.fast_path_holds() else None
                res = (rsa.analyze(problem, x, y, bins=opt, target="Y") if fast is None
                       else {n: fast[:, i] for i, n in enumerate(names)})
                edges = np.round(np.linspace(0.0, 1.0, opt + 1), 6)
                out = pd.DataFrame({"ceiling_quantiles": [f"{a:g}-{b:g}" for a, b in
                                                          zip(edges[:-1], edges[1:],
                                                              strict=True)]})
                for n in names:
                    out[n] = np.asarray(res[n], dtype=float)
                return out
            if kind == "pawn":
                from SALib.analyze import pawn

                res = rsa_pawn.pawn_statistics(x, y, opt) if rsa_pawn.fast_path_holds() else None
                if res is None:
                    res = pawn.analyze(problem, x, y, S=opt)
                return {k: np.asarray(res[k], dtype=float) for k in ("median", "minimum",
                                                                      "maximum")}
            from SALib.analyze import delta

            from ..stats import delta as fast

            resamples, conf, seed, *noted = opt
            # SALib's numbers, bit for bit, without its per-class overhead where the faster
            # path is known to give them in this process (else SALib itself); without the note
            # (a block's estimate) its balanced variant is drawn but not computed
            res = (fast.delta_analyze(x, y, resamples, conf, seed, names[0],
                                      compare=bool(noted[0]) if noted else True)
                   if fast.fast_path_holds() else None)
            try:
                if res is None:
                    res = delta.analyze(problem, x, y, num_resamples=resamples,
                                        conf_level=conf, seed=seed, method="delta")
            except (ValueError, RuntimeError) as exc:
                return {"delta": math.nan, "delta_conf": math.nan, "note": str(exc)}
            # the notes of SALib's "step" variant (X <= 0 against X > 0) do not apply here
            note = "; ".join(n.strip() for n in str((res.get("notes") or [""])[0]).split(";")
                             if n.strip() and not n.strip().startswith("Step:"))
            return {"delta": float(res["delta_raw"][0]),
                    "delta_conf": float(res["delta_raw_conf"][0]), "note": note}
    finally:
        warnings.formatwarning = fmt_before
        np.random.set_state(state)  # noqa: NPY002


@functools.cache
def _blas_controller():
    """threadpoolctl's view of the process's BLAS libraries (finding them reads every loaded
    library: once per process, not once per task)."""
    from threadpoolctl import ThreadpoolController

    return ThreadpoolController()


def _one_blas_thread():
    """A context in which BLAS runs one thread (``threadpool_limits(limits=1)``)."""
    return _blas_controller().limit(limits=1)


def warm_delta() -> None:
    """Load the compiled delta estimator and check it, and the faster RSA and PAWN
    statistics, against SALib in this process (a report's worker processes forked afterwards
    inherit the checks)."""
    from ..stats import delta as fast

    with _one_blas_thread():
        fast.fast_path_holds()
        rsa_pawn.fast_path_holds()


def correlated_pairs(manifest: dict) -> list[tuple[str, str, float]]:
    """The correlated pairs (a, b, r != 0) of the study's priors, from its manifest."""
    corr = (((manifest or {}).get("priors") or {}).get("resolved") or {}).get("correlation")
    return [(str(a), str(b), float(r)) for a, b, r in (corr or {}).get("pairs", [])
            if float(r) != 0.0]


def _dependence_text(manifest: dict) -> str:
    pairs = correlated_pairs(manifest)
    if not pairs:
        return ""
    listed = ", ".join(f"{a} ~ {b} ({r:g})" for a, b, r in pairs)
    return (f" The priors are correlated ({listed}): under dependence a parameter's two "
            "conditional distributions differ also when it only moves with a parameter that "
            "matters, so here a KS distance (and delta and PAWN below) measures the "
            "parameter's association with reaching the target, not its influence: dependence "
            "confounds the filtering. The Shapley effects apportion the influence under "
            "dependence.")


def _skipped_text(ks: pd.DataFrame, ref: float) -> str:
    k = ks[(ks["surface_pressure"] == ref) & ks["status"].str.startswith("skipped")]
    k = k.drop_duplicates("target")
    if not len(k):
        return ""
    parts = [f"{fmt(r['target'])} Earth masses ({int(r['n_reach'])} of "
             f"{int(r['n_reach'] + r['n_miss'])} samples reach it)" for _, r in k.iterrows()]
    return f" Skipped at {fmt(ref)} bar: " + "; ".join(parts) + "."


def delta_blocks(n_delta: int, n_kept: int, replicates: int, samples: int
                 ) -> tuple[list[int], str]:
    """Starts of the blocks of ``n_delta`` samples whose delta spread gives its interval.

    The first block is the reported estimate's (samples 0 to n_delta - 1). With at least
    :data:`DELTA_BLOCKS` independent replicates of at least ``n_delta`` samples each, the
    first ``n_delta`` samples of each of the first :data:`DELTA_BLOCKS` replicates; else
    :data:`DELTA_BLOCKS` consecutive blocks when the ``n_kept`` samples hold them; else the
    first block alone (``[0]``, no spread). Returns the starts and a phrase describing them.
    """
    m = samples // replicates if replicates > 1 else 0
    if (replicates >= DELTA_BLOCKS and m >= n_delta
            and (DELTA_BLOCKS - 1) * m + n_delta <= n_kept):
        return ([r * m for r in range(DELTA_BLOCKS)],
                f"the first {n_delta} samples of each of the first {DELTA_BLOCKS} independent "
                "replicates")
    if DELTA_BLOCKS * n_delta <= n_kept:
        indep = ("independent draws" if replicates <= 1 else
                 "one replicate, so not strictly independent")
        return ([b * n_delta for b in range(DELTA_BLOCKS)],
                f"{DELTA_BLOCKS} consecutive blocks of {n_delta} samples ({indep})")
    return [0], ""


def moments_by_model_rng(rng, n_names: int) -> np.random.Generator:
    """The generator the moment-independent indices per choice (:func:`moments_by_model`) of a
    report's regional section receive: a copy of the section's generator ``rng`` past the
    pooled indices' draws (:func:`delta_and_pawn` of ``n_names`` parameters: their seeds,
    then one draw). ``rng`` itself is left as it is."""
    gen = copy.deepcopy(np.random.default_rng(rng))
    gen.integers(1, 2**31 - 1, size=n_names)
    gen.integers(1, 2**63 - 1)
    return gen


def delta_and_pawn(names, x, y, n_delta: int, n_pawn: int, resamples: int, slides: int,
                   conf_level: float, rng, parallel, *, replicates: int = 1,
                   samples: int | None = None, first=()):
    """SALib's delta of each parameter, and the null baseline and the independent blocks that
    qualify it, on the report's workers.

    Parameters
    ----------
    names : list of str
        The sampled parameters, the columns of ``x``.
    x : numpy.ndarray, shape (n, d)
        Their values, in sample order.
    y : numpy.ndarray, shape (n,)
        The output (the clipped ceiling at the reference pressure) [Earth masses].
    n_delta, n_pawn : int
        Samples delta and PAWN read (the first).
    resamples, slides : int
        Delta's bootstrap resamples; PAWN's slides.
    conf_level : float
        Coverage of delta's bootstrap and block intervals.
    rng : numpy.random.Generator
        The section's generator: first the parameters' delta seeds (one draw of ``d``
        integers, so their values do not depend on what follows), then one draw that seeds
        the dummy column, its delta and the blocks.
    parallel : callable
        ``parallel(fn, tasks)``.
    replicates, samples : int
        The run's independent replicates and samples (:func:`delta_blocks`).
    first : sequence
        Tasks run in the same batch before the delta tasks (their results come first).

    Returns
    -------
    (list, list of dict, dict)
        The results of ``first``; per parameter ``delta``, ``delta_conf``, ``note``; and the
        null entry: ``delta`` (the dummy's result), ``pawn`` (PAWN of the dummy), ``blocks``
        (array (B - 1, d + 1) of delta on the further blocks, the dummy last) and ``text``.
    """
    d = len(names)
    seeds = rng.integers(1, 2**31 - 1, size=d)
    more = np.random.default_rng(int(rng.integers(1, 2**63 - 1)))
    starts, text = delta_blocks(n_delta, y.size, replicates, samples or y.size)
    u = more.random(y.size)  # the dummy: independent of every parameter and of the ceiling
    dummy_seed = int(more.integers(1, 2**31 - 1))
    block_seeds = more.integers(1, 2**31 - 1, size=(max(len(starts) - 1, 0), d + 1))
    opt = (resamples, conf_level)
    tasks = list(first)
    tasks += [("delta", [n], x[:n_delta, [i]], y[:n_delta], (*opt, int(seeds[i])))
              for i, n in enumerate(names)]
    tasks += [("delta", [DUMMY], u[:n_delta, None], y[:n_delta], (*opt, dummy_seed)),
              ("pawn", [DUMMY], u[:n_pawn, None], y[:n_pawn], slides)]
    cols = [x[:, [i]] for i in range(d)] + [u[:, None]]
    for b, st in enumerate(starts[1:]):  # only their estimates are read (no note)
        tasks += [("delta", [n], cols[i][st:st + n_delta], y[st:st + n_delta],
                   (*opt, int(block_seeds[b, i]), False))
                  for i, n in enumerate([*names, DUMMY])]
    res = parallel(_salib_task, tasks)
    k = len(first)
    head, deltas = res[:k], res[k:k + d]
    blocks = np.array([[r["delta"] for r in res[k + d + 2 + b * (d + 1):
                                                k + d + 2 + (b + 1) * (d + 1)]]
                       for b in range(len(starts) - 1)], dtype=float).reshape(-1, d + 1)
    null = {"delta": res[k + d], "pawn": res[k + d + 1], "blocks": blocks, "text": text}
    return head, deltas, null


def delta_limits(main: np.ndarray, conf: np.ndarray, blocks: np.ndarray | None,
                 conf_level: float = 0.95) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Limits of delta per column: the Student-t interval of one block's estimate from the
    spread over the blocks (``main`` and the rows of ``blocks``), or, with fewer than three
    blocks, SALib's bootstrap half-width ``conf`` around ``main``.

    Returns (low, high, sd), ``sd`` the blocks' standard deviation (NaN without blocks).
    """
    main = np.asarray(main, dtype=float)
    if blocks is None or blocks.shape[0] < 2:
        return main - conf, main + conf, np.full(main.shape, np.nan)
    e = np.vstack([main, blocks])
    sd = e.std(axis=0, ddof=1)
    half = float(student_t.ppf(0.5 + conf_level / 2.0, e.shape[0] - 1)) * sd
    return main - half, main + half, sd


def _ratio_text(sd: np.ndarray, conf: np.ndarray, conf_level: float) -> str:
    """'; here ...': the blocks' standard deviation of delta over SALib's bootstrap standard
    error (its half-width over z), smallest and largest over the rows."""
    z = float(student_t.ppf(0.5 + conf_level / 2.0, 1e9))
    with np.errstate(invalid="ignore", divide="ignore"):
        r = sd / (conf / z)
    r = r[np.isfinite(r)]
    if not r.size:
        return ""
    return (f" (here the blocks' standard deviation is {r.min():.2g} to {r.max():.2g} times "
            "SALib's bootstrap standard error)")


def null_threshold(dummy: float, dummy_conf: float, dummy_blocks: np.ndarray | None,
                   conf_level: float = 0.95) -> float:
    """What a parameter without effect may score: the upper limit of the two-sided
    ``conf_level`` prediction interval of one more estimate of the dummy's delta, from its B
    block estimates, mean + t_(B-1) sd sqrt(1 + 1/B); with fewer than three blocks, the
    dummy's delta plus SALib's bootstrap half-width (too narrow: see the module's caveat)."""
    if dummy_blocks is None or np.asarray(dummy_blocks).size < 2:
        return float(dummy + dummy_conf)
    e = np.concatenate([[dummy], np.asarray(dummy_blocks, dtype=float)])
    b = e.size
    return float(e.mean() + student_t.ppf(0.5 + conf_level / 2.0, b - 1)
                 * e.std(ddof=1) * math.sqrt(1.0 + 1.0 / b))


def _moment_table(names, deltas, pawn, sobol: pd.DataFrame | None, ref: float,
                  null: dict | None = None, conf_level: float = 0.95) -> pd.DataFrame:
    t = pd.DataFrame({"parameter": names,
                      "delta": [d["delta"] for d in deltas],
                      "delta_conf": [d["delta_conf"] for d in deltas],
                      "pawn_median": pawn["median"], "pawn_min": pawn["minimum"],
                      "pawn_max": pawn["maximum"]})
    if sobol is not None and ref == 1.0 and (sobol["output"] == "ceiling_1bar").any():
        s = sobol[sobol["output"] == "ceiling_1bar"].set_index("parameter")
        t["ST"] = t["parameter"].map(s["ST"])
        t["ST_conf"] = t["parameter"].map(s["ST_conf"])
    for col in ("delta", "pawn_median", "ST"):
        if col in t:
            t[f"rank_{col.split('_')[0]}"] = t[col].rank(ascending=False, method="min")
    notes = [d.get("note", "") for d in deltas]
    if any(notes) or (null is not None and null["delta"].get("note")):
        t["delta_note"] = notes
    if null is None:
        return t
    dum = null["delta"]
    row = {"parameter": DUMMY, "delta": dum["delta"], "delta_conf": dum["delta_conf"],
           "pawn_median": float(null["pawn"]["median"][0]),
           "pawn_min": float(null["pawn"]["minimum"][0]),
           "pawn_max": float(null["pawn"]["maximum"][0])}
    if "delta_note" in t:
        row["delta_note"] = dum.get("note", "")
    t = pd.concat([t, pd.DataFrame([row])], ignore_index=True)
    blocks = null["blocks"]
    spread = blocks.shape[0] >= 2 and np.isfinite(blocks).all()
    low, high, sd = delta_limits(t["delta"].to_numpy(dtype=float),
                                 t["delta_conf"].to_numpy(dtype=float),
                                 blocks if spread else None, conf_level)
    t["delta_low"], t["delta_high"] = low, high
    cut = null_threshold(t["delta"].iloc[-1], t["delta_conf"].iloc[-1],
                         blocks[:, -1] if spread else None, conf_level)
    above = [bool(v > cut) if np.isfinite(v) and np.isfinite(cut) else pd.NA
             for v in t["delta"].iloc[:-1]]
    t["above_null"] = pd.array([*above, pd.NA], dtype="boolean")
    t.attrs["null_upper"] = cut
    cl = f"{100 * conf_level:g}%"
    if spread:
        t.attrs["delta_interval"] = (
            f"Delta's {cl} limits come from its spread over {blocks.shape[0] + 1} blocks of "
            f"samples ({null['text']}; the first is the reported estimate): a Student-t "
            f"interval of one block's estimate, because {DELTA_CONF_CAVEAT}"
            + _ratio_text(sd, t["delta_conf"].to_numpy(dtype=float), conf_level) + ".")
        t.attrs["delta_interval_short"] = (f"{cl} Student-t from the spread over "
                                           f"{blocks.shape[0] + 1} blocks of samples")
        t.attrs["null_rule"] = (f"the upper limit of the {cl} prediction interval of the "
                                f"dummy's delta from its {blocks.shape[0] + 1} block estimates")
    else:
        t.attrs["delta_interval"] = (
            "The run holds too few samples for independent blocks of that size, so delta's "
            f"limits are SALib's bootstrap half-width around it; {DELTA_CONF_CAVEAT}, so "
            "`above_null` is optimistic here.")
        t.attrs["delta_interval_short"] = ("SALib's bootstrap half-width, narrower than the "
                                           "spread between samples")
        t.attrs["null_rule"] = "the dummy's delta plus its bootstrap half-width"
    return t


# --------------------------------------------------------------------------------------------
# Figures


def plot_regional_ecdfs(curves: list[dict], target: float, pressure: float) -> Figure:
    """ECDFs of each parameter in the samples that reach a target and in the others.

    Parameters
    ----------
    curves : list of dict
        From :func:`filtering` (one per parameter): ``grid`` [unit of the parameter], ``reach``
        and ``miss`` (the two ECDFs on it [-]), ``ks``, ``n_reach``, ``n_miss``.
    target : float
        [Earth masses].
    pressure : float
        [bar].

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.figure import Figure

    ncols = min(4, max(1, len(curves)))
    nrows = math.ceil(len(curves) / ncols)
    # a fixed layout (the panels are alike): constrained layout would double the drawing time
    fig = Figure(figsize=(3.4 * ncols, 2.9 * nrows + 0.4))
    fig.subplots_adjust(left=0.06, right=0.99, bottom=0.09 + 0.02 * (2 - min(nrows, 2)),
                        top=1 - 0.5 / (2.9 * nrows + 0.4), wspace=0.25, hspace=0.45)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False, sharey=True)).ravel()
    for ax, cv in zip(axes, curves, strict=False):
        if cv["n_reach"]:
            ax.step(cv["grid"], cv["reach"], where="post", color="tab:blue",
                    label=f"ceiling > {target:g} (n = {cv['n_reach']})")
        if cv["n_miss"]:
            ax.step(cv["grid"], cv["miss"], where="post", color="tab:red", ls="--",
                    label=f"ceiling <= {target:g} (n = {cv['n_miss']})")
        unit = "" if cv["unit"] == "-" else f" [{cv['unit']}]"
        ax.set_xlabel(cv["parameter"] + unit)
        ax.set_ylim(-0.02, 1.02)
        title = (f"KS D = {cv['ks']:.3f}" if math.isfinite(cv["ks"]) else
                 f"skipped (< {MIN_SIDE} samples on a side)" if cv.get("skipped") else
                 "KS undefined")
        ax.set_title(title, fontsize="medium")
    for ax in axes[len(curves):]:
        ax.set_visible(False)
    for ax in axes[::ncols]:
        ax.set_ylabel("empirical CDF [-]")
    axes[0].legend(fontsize="x-small", loc="lower right")
    fig.suptitle(f"Monte Carlo filtering at {target:g} Earth masses, {pressure:g} bar")
    return fig


def plot_moment_independent(table: pd.DataFrame, pressure: float,
                            null_upper: float | None = None) -> Figure:
    """Grouped bars of delta, PAWN median and (where present) Sobol' S_T per parameter, with
    delta's limits, and a dotted line at ``null_upper`` (what a parameter without effect may
    score on delta, :func:`null_threshold`) [-]."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(max(5.0, 0.8 * len(table) + 2.0), 3.8))
    margins(fig, left=0.7, right=0.15, bottom=1.3, top=0.4)  # room for the slanted names
    ax = fig.subplots()
    _moment_bars(ax, table, null_upper)
    ax.set_title(f"Sensitivity of the ceiling at {pressure:g} bar, with and without variance")
    ax.legend(fontsize="small")
    return fig


def plot_regional_ecdfs_by_model(parts: list[tuple[str, list[dict]]], target: float,
                                 pressure: float) -> Figure:
    """The ECDFs of :func:`plot_regional_ecdfs` among the samples of each model choice: per
    parameter a panel, in it per choice (a colour each) the ECDF of the parameter in the
    choice's samples that reach the target (solid) and in its others (dashed), with each
    choice's KS distance above the panel.

    Parameters
    ----------
    parts : list of (str, list of dict)
        ``(label, curves)`` per choice value (e.g. ``"ascent = budget"``), the curves those of
        :func:`filtering` on that value's samples at ``target`` and ``pressure``, one per
        parameter in the same order for every value.
    target : float
        [Earth masses].
    pressure : float
        [bar].

    Returns
    -------
    matplotlib.figure.Figure
        The legend under the panels names each choice's lines with its numbers of samples
        on each side.
    """
    from matplotlib.figure import Figure

    n_par = max((len(c) for _, c in parts), default=0)
    ncols = min(4, max(1, n_par))
    nrows = max(1, math.ceil(n_par / ncols))
    panel_w, panel_h = 3.4, 2.3  # [inch]
    title_h = 0.17 * len(parts) + 0.1  # a line of D per choice
    gap = title_h + 0.55  # the x label and the next row's title
    legend_h = 0.35 + 0.19 * 2  # two lines per choice, the choices side by side
    top, bottom = 0.45 + title_h, 0.55 + legend_h
    fig = Figure(figsize=(0.65 + ncols * panel_w + (ncols - 1) * 0.35 + 0.15,
                          top + bottom + nrows * panel_h + (nrows - 1) * gap))
    margins(fig, left=0.65, right=0.15, bottom=bottom, top=top, wspace=0.35 / panel_w,
            hspace=gap / panel_h)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False, sharey=True)).ravel()
    for i, ax in enumerate(axes[:n_par]):
        lines = []
        for j, (label, curves) in enumerate(parts):
            col = CHOICE_COLOURS[j % len(CHOICE_COLOURS)]
            cv = curves[i]
            value = label.partition(" = ")[2] or label
            if cv["n_reach"]:
                ax.step(cv["grid"], cv["reach"], where="post", color=col, lw=1.4,
                        gid=f"reach:{label}")
            if cv["n_miss"]:
                ax.step(cv["grid"], cv["miss"], where="post", color=col, ls="--", lw=1.4,
                        gid=f"miss:{label}")
            lines.append(f"{value}: D = {cv['ks']:.3f}" if math.isfinite(cv["ks"]) else
                         f"{value}: skipped (< {MIN_SIDE} on a side)" if cv.get("skipped")
                         else f"{value}: D undefined")
            unit = "" if cv["unit"] == "-" else f" [{cv['unit']}]"
            ax.set_xlabel(cv["parameter"] + unit)
        ax.set_ylim(-0.02, 1.02)
        ax.set_title("\n".join(lines), fontsize="small")
    for ax in axes[n_par:]:
        ax.set_visible(False)
    for ax in axes[::ncols]:
        ax.set_ylabel("empirical CDF [-]")
    from matplotlib.lines import Line2D

    handles = []  # the counts are a choice's, the same in every panel
    for j, (label, curves) in enumerate(parts):
        col = CHOICE_COLOURS[j % len(CHOICE_COLOURS)]
        cv = curves[0] if curves else {"n_reach": 0, "n_miss": 0}
        handles += [Line2D([], [], color=col, lw=1.4,
                           label=f"{label}: ceiling > {target:g} (n = {cv['n_reach']})"),
                    Line2D([], [], color=col, lw=1.4, ls="--",
                           label=f"{label}: ceiling <= {target:g} (n = {cv['n_miss']})")]
    if handles:
        fig.legend(handles=handles, loc="lower center", ncol=len(parts), fontsize="x-small",
                   bbox_to_anchor=(0.5, 0.1 / fig.get_figheight()), borderaxespad=0.0)
    fig.suptitle(f"Monte Carlo filtering at {target:g} Earth masses, {pressure:g} bar, per "
                 "model choice")
    return fig


def _moment_bars(ax, table: pd.DataFrame, null_upper: float | None) -> None:
    """The grouped bars of :func:`plot_moment_independent` on ``ax``."""
    cols = [c for c in ("delta", "pawn_median", "ST") if c in table]
    labels = {"delta": "delta (Borgonovo)", "pawn_median": "PAWN (median KS)",
              "ST": "Sobol' S_T"}
    errs = {"delta": "delta_conf", "ST": "ST_conf"}
    x = np.arange(len(table))
    w = 0.8 / len(cols)
    for k, c in enumerate(cols):
        v = table[c].to_numpy(dtype=float)
        if c == "delta" and "delta_low" in table:  # its limits (from the blocks' spread)
            e = np.clip(np.vstack([v - table["delta_low"].to_numpy(dtype=float),
                                   table["delta_high"].to_numpy(dtype=float) - v]), 0, None)
        else:
            e = table[errs[c]].to_numpy(dtype=float) if c in errs else None
        ax.bar(x + (k - (len(cols) - 1) / 2) * w, v, w, yerr=e, capsize=2, label=labels[c])
    if null_upper is not None and np.isfinite(null_upper):
        ax.axhline(float(null_upper), color="0.3", ls=":", lw=1,
                   label="delta of no effect (null baseline)")
    ax.set_xticks(x, table["parameter"], rotation=30, ha="right")
    ax.set_ylabel("index [-]")


def plot_moment_independent_by_model(table: pd.DataFrame, pressure: float,
                                     null_upper: dict | None = None) -> Figure:
    """The bars of :func:`plot_moment_independent` per model choice (rows of
    ``moment_independent_by_model``): a panel per (choice, value), delta with its limits and
    PAWN's median per parameter and the dummy's row [-], with the dotted bound of that
    choice's null baseline ``null_upper[(key, code)]`` [-] (:func:`moments_by_model`)."""
    groups = list(table.groupby(["choice", "model_code", "model_value"], sort=False))
    n_names = max(len(g) for _, g in groups)
    ncols = 1 if n_names > 10 else min(2, len(groups))
    fig, axes = bar_panels(len(groups), ncols, max(5.0, 0.55 * n_names + 1.6), 4.4)
    top = float(np.nanmax([np.nanmax(g[["delta_high" if "delta_high" in g else "delta",
                                        "pawn_median"]].to_numpy(dtype=float))
                           for _, g in groups] + [0.0]))
    for ax, ((key, code, value), g) in zip(axes, groups, strict=False):
        _moment_bars(ax, g.reset_index(drop=True), (null_upper or {}).get((key, int(code))))
        ax.set_ylim(0, 1.45 * top if top > 0 else 1.0)  # the top quarter for the legend
        ax.set_title(f"{key} = {value} (delta on {int(g['n_delta'].iloc[0])} samples)"
                     if "n_delta" in g else f"{key} = {value}", fontsize="medium")
    axes[0].legend(fontsize="x-small", loc="upper right")
    fig.suptitle(f"Sensitivity of the ceiling at {pressure:g} bar per model choice")
    return fig


# --------------------------------------------------------------------------------------------
# Summary


def summary_lines(summary: dict) -> list[str]:
    """Summary sentences: which parameter separates reaching each target, what it takes, and
    whether the ranking holds without variance."""
    reg = summary.get("regional")
    lines: list[str] = []
    if reg:
        ks, req, ref = reg["ks"], reg["requirements"], reg["reference"]
        parts = []
        for target in reg["targets"]:
            k = ks[(ks["surface_pressure"] == ref) & (ks["target"] == target)]
            k = k[np.isfinite(k["ks"])]
            if not len(k):
                continue
            top = k.loc[k["ks"].idxmax()]
            r = req[(req["surface_pressure"] == ref) & (req["target"] == target)
                    & (req["parameter"] == top["parameter"])].iloc[0]
            unit = "" if r["unit"] == "-" else f" {r['unit']}"
            parts.append(
                f"{fmt(target)} Earth masses (P = {pm(r['p_reach'], r['p_reach_se'])}): "
                f"{top['parameter']} (KS D = {top['ks']:.2f}; median {sig(r['q50'])}{unit} "
                f"among the samples that reach it, 90% between {sig(r['q05'])} and "
                f"{sig(r['q95'])}, against {sig(r['q50_all'])} overall)")
        if parts:
            lines.append(f"Monte Carlo filtering at {fmt(ref)} bar - the parameter that best "
                         "separates samples whose ceiling exceeds a target from the others: "
                         + "; ".join(parts) + "."
                         + (" The priors are correlated, so these distances measure "
                            "association, not influence (dependence confounds the "
                            "filtering)." if reg.get("correlated") else ""))
        skipped = ks[(ks["surface_pressure"] == ref)
                     & ks["status"].str.startswith("skipped")]["target"].unique()
        if len(skipped):
            lines.append(f"Monte Carlo filtering skipped at {fmt(ref)} bar for "
                         + ", ".join(fmt(t) for t in skipped) + " Earth masses: fewer than "
                         f"{MIN_SIDE} samples on one side of the split.")
    mi = summary.get("moment_independent")
    if mi is not None and len(mi):
        params = mi[mi["parameter"] != DUMMY]
        above = (params[params["above_null"].eq(True)] if "above_null" in params
                 else params)

        def order(col, rows=params):
            return ", ".join(rows.sort_values(col, ascending=False)["parameter"].head(3))

        ranks = [f"delta: {order('delta', above)}" + (
            f" (only {len(above)} above the null baseline)" if len(above) < min(
                3, len(params)) else ""), f"PAWN: {order('pawn_median')}"]
        same = order("delta", above) == order("pawn_median")
        if "ST" in mi and mi["ST"].notna().any():
            ranks.append(f"Sobol' S_T: {order('ST')}")
            same = same and order("delta", above) == order("ST")
        lines.append("Ranking of the ceiling's leading three parameters without variance ("
                     + "; ".join(ranks) + "): "
                     + ("the same order by every index." if same else
                        "the orders differ (see the moment-independent table)."))
    return lines


# --------------------------------------------------------------------------------------------
# Comparison of studies (sfuq compare)


def _ks_table(study) -> pd.DataFrame:
    """The table ``regional_ks`` of a study's own report."""
    state = study.states["regional"]
    targets = (targets_of(dict(study.manifest.get("analyses") or {})) if state["exact"]
               else tuple(float(v) for v in state["targets"]))
    return filtering(state, targets)[0]


def _moments_of(study, conf_level: float, parallel) -> tuple[pd.DataFrame, float]:
    """The table ``moment_independent`` of a study's own report, computed as its section does
    (the same samples, options and generator: :meth:`sfuq.compare.StudyView.report_rng`),
    without the Sobol' columns (the Sobol' comparison has them), and its pressure [bar]."""
    state = study.states["regional"]
    names = state["names"]
    analyses = dict(study.manifest.get("analyses") or {})
    pressures = state["pressures"]
    ref = _reference(pressures)
    clip = ceiling_clip(analyses, study.manifest)
    y = np.minimum(state["ceiling"][:, int(np.flatnonzero(pressures == ref)[0])], clip)
    x = state["x"]
    info = study.info(REGIONAL.run)
    n_delta = min(_option(analyses, "delta_samples"), y.size)
    n_pawn = min(_option(analyses, "pawn_samples"), y.size)
    slides = _option(analyses, "pawn_slides")
    (pawn,), deltas, null = delta_and_pawn(
        names, x, y, n_delta, n_pawn, _option(analyses, "delta_resamples"), slides,
        conf_level, study.report_rng(REGIONAL), parallel,
        replicates=int(info.get("replicates") or 1), samples=int(info.get("samples") or y.size),
        first=[("pawn", names, x[:n_pawn], y[:n_pawn], slides)])
    return _moment_table(names, deltas, pawn, None, ref, null, conf_level), ref


def _compare_moments(ctx, have) -> bool:
    """The moment-independent part of :func:`compare_regional`: delta with its limits, PAWN
    and ``above_null`` per parameter (and the null baseline row), as in each study's own
    report (table ``moment_independent``), each difference of delta with the MOVER interval
    built from the two studies' limits."""
    rep = ctx.rep
    rep.heading("Moment-independent indices of the ceiling", 3)
    cl = float(ctx.opts["conf_level"])
    got = {s.label: _moments_of(s, cl, ctx.parallel) for s in have}
    refs = {r for _, r in got.values()}
    if len(refs) > 1:
        rep.para("The studies compute their moment-independent indices at different "
                 "pressures (" + ", ".join(f"{k} {fmt(r)} bar" for k, (_, r) in got.items())
                 + "): they are not compared.")
        ctx.left_out.append("the moment-independent indices (computed at different pressures)")
        return False
    cols = ["delta", "delta_low", "delta_high", "pawn_median", "pawn_min", "pawn_max",
            "above_null", "rank_delta", "rank_pawn"]
    t = side_by_side(ctx, {k: m for k, (m, _) in got.items()}, ["parameter"], cols,
                     ["delta", "pawn_median"], "moment-independent parameter row(s)")
    if t.empty:
        rep.para("The studies share no parameter.")
        return False
    base = have[0].label
    lims = ["delta", "delta_low", "delta_high"]
    shown = pd.DataFrame({"parameter": t["parameter"]})
    for s in have:
        k = s.label
        shown[f"{k} delta"] = [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]"
                               for v, a, b in zip(*(t[f"{k} {c}"] for c in lims), strict=True)]
        shown[f"{k} PAWN"] = t[f"{k} pawn_median"]
        shown[f"{k} above_null"] = ["-" if pd.isna(v) else ("yes" if v else "no")
                                    for v in t[f"{k} above_null"]]
    for s in have[1:]:
        k, d = s.label, f"{s.label} - {base}"
        mv = [mover_difference(*r) for r in zip(*(t[f"{base} {c}"] for c in lims),
                                                 *(t[f"{k} {c}"] for c in lims), strict=True)]
        t[f"{d} delta_low"] = [v[1] for v in mv]
        t[f"{d} delta_high"] = [v[2] for v in mv]
        shown[f"{d} delta"] = [f"{fmt(v)} [{fmt(a)}, {fmt(b)}]" for v, a, b in zip(
            t[f"{d} delta"], t[f"{d} delta_low"], t[f"{d} delta_high"], strict=True)]
        shown[f"{d} PAWN"] = t[f"{d} pawn_median"]
    rep.para(
        f"Borgonovo's delta [-] of the ceiling at {fmt(next(iter(refs)))} bar with its "
        f"{100 * cl:g}% limits, PAWN (median KS distance over the slides [-]) and `above_null` "
        "(delta above what a parameter without effect may score) of every parameter the "
        "studies share, and the null baseline row `" + DUMMY + "`, as in each study's own "
        "report (table `moment_independent`: the same samples and random seeds"
        + same_options_text(ctx) + f"), with the difference to {base}; delta's difference "
        "with the MOVER interval built from the two studies' limits.")
    rep.table("moment_independent_comparison", t, "Delta and PAWN of the ceiling side by "
              "side.", shown=shown)
    real = t["parameter"] != DUMMY
    for s in have[1:]:
        d = t[f"{s.label} - {base} delta"].where(real).abs()
        if d.notna().any():
            i = int(np.nanargmax(d.to_numpy(dtype=float)))  # skipped rows are NaN
            r = t.iloc[i]
            ctx.summary.append(
                f"Delta of the ceiling changes most for {r['parameter']}: "
                f"{fmt(r[f'{base} delta'])} in {base}, {fmt(r[f'{s.label} delta'])} in "
                f"{s.label} (difference {fmt(r[f'{s.label} - {base} delta'])}, "
                f"{100 * cl:g}% interval {fmt(r[f'{s.label} - {base} delta_low'])} to "
                f"{fmt(r[f'{s.label} - {base} delta_high'])}).")
    return True


def compare_regional(ctx) -> bool:
    """The comparison of the regional sensitivity (:meth:`Regional.compare`): the
    Kolmogorov-Smirnov distance of every parameter, target and pressure the studies share (the
    table ``regional_ks`` of each study's own report) and its difference to the baseline, the
    requirements (the probability of reaching each target, table ``regional_requirements``)
    and the moment-independent indices (:func:`_compare_moments`)."""
    rep = ctx.rep
    rep.heading("Regional sensitivity of the ceiling")
    have = ctx.comparable("regional", "ceiling", "the regional sensitivity",
                          "regional sensitivities")
    if have is None:
        return False
    tables = {s.label: _ks_table(s) for s in have}
    if any(t.empty for t in tables.values()):
        rep.para("A study samples no parameter: there is nothing to compare.")
        return False
    keys = ["surface_pressure", "target", "parameter"]
    t = side_by_side(ctx, tables, keys, ["n_reach", "ks", "ks_upper", "p_value"], ["ks"],
                     "regional (pressure, target, parameter) row(s)")
    if t.empty:
        rep.para("The studies share no pressure, target and parameter.")
        return False
    base = have[0].label
    rep.para(
        "Kolmogorov-Smirnov distance D [-] between each parameter's distributions in the "
        "samples whose ceiling exceeds the target [Earth masses] and in the others, per "
        "surface pressure [bar], for every row the studies share, as in each study's own "
        f"report (table `regional_ks`, with `ks_upper` and the p-value), and its difference to "
        f"{base} (NaN where a target is skipped in a study: fewer than {MIN_SIDE} samples on "
        "one side; `n_reach` the samples that reach it)."
        + ("" if np.isfinite(t[[f"{s.label} ks" for s in have]].to_numpy(float)).any() else
           " Every target is skipped in every study: there is no distance to compare."))
    ref = _reference(np.asarray(t["surface_pressure"], dtype=float))
    shown = t[t["surface_pressure"] == ref]
    cols = ["target", "parameter", *(c for c in shown.columns if c.endswith((" ks", "n_reach")))]
    rep.table("regional_ks_comparison", t, f"KS distances side by side (shown at {fmt(ref)} "
              "bar; the CSV has every pressure).", shown=shown[cols])
    for s in have[1:]:
        d = t[f"{s.label} - {base} ks"].abs()
        if d.notna().any():
            i = int(np.nanargmax(d.to_numpy(dtype=float)))  # skipped rows are NaN
            r = t.iloc[i]
            ctx.summary.append(
                f"The KS distance changes most for {r['parameter']} (target "
                f"{fmt(r['target'])} Earth masses, {fmt(r['surface_pressure'])} bar): "
                f"{fmt(r[f'{base} ks'])} in {base}, {fmt(r[f'{s.label} ks'])} in {s.label}.")
    _compare_requirements(ctx, have)
    _compare_moments(ctx, have)
    _compare_by_model(ctx, have)
    return True


def study_regional_by_model(study, conf_level: float, parallel=None) -> dict[str, Any]:
    """The regional tables per model choice of a study's own report: ``ks`` and
    ``requirements`` (:func:`regional_by_model`) and ``moments``
    (:func:`moments_by_model`, the table ``moment_independent_by_model``, with the generator its
    report gives it, :func:`moments_by_model_rng`), each None when
    the study has no split; and ``reference``, the pressure of the moments [bar]."""
    state, info = study.states["regional"], study.info(REGIONAL.run)
    out: dict[str, Any] = {"ks": None, "requirements": None, "moments": None,
                           "reference": None}
    if not state.get("names") or not choice_parts(state, info):
        return out
    analyses = dict(study.manifest.get("analyses") or {})
    targets = (targets_of(analyses) if state["exact"]
               else tuple(float(v) for v in state["targets"]))
    filt = regional_by_model(state, info, targets, conf_level)
    if filt is not None:
        out["ks"], out["requirements"] = filt
    pressures = state["pressures"]
    ref = _reference(pressures)
    clip = ceiling_clip(analyses, study.manifest)
    y = np.minimum(state["ceiling"][:, int(np.flatnonzero(pressures == ref)[0])], clip)
    gen = moments_by_model_rng(study.report_rng(REGIONAL), len(state["names"]))
    mom = moments_by_model(state, info, analyses, y, ref, conf_level, gen, parallel)
    if mom is not None and len(mom[1]):
        out["moments"] = mom[1]
    out["reference"] = ref
    return out


def _compare_by_model(ctx, have) -> None:
    """The regional tables per model choice side by side (part of :func:`compare_regional`):
    ``regional_ks_by_model``, ``regional_requirements_by_model`` and
    ``moment_independent_by_model`` of each study's report."""
    cl = float(ctx.opts["conf_level"])
    got = {s.label: study_regional_by_model(s, cl, ctx.parallel) for s in have}
    keys = ["surface_pressure", "target", "parameter"]
    compare_by_model(
        ctx, {k: g["ks"] for k, g in got.items()}, name="regional_ks_by_model_comparison",
        what="the KS distances of the regional sensitivity", keys=keys,
        values=["n_reach", "ks", "ks_upper", "p_value"], differences=["ks"], max_shown=24,
        intro="Per surface pressure [bar], target [Earth masses] and parameter: the "
              "Kolmogorov-Smirnov distance D [-] between the parameter's distributions in the "
              "choice's samples that reach the target and in its others (NaN where a target "
              f"is skipped: fewer than {MIN_SIDE} samples on one side). The pooled "
              "comparison gives no interval for a difference of distances, nor does this one.")
    compare_by_model(
        ctx, {k: g["requirements"] for k, g in got.items()},
        name="regional_requirements_by_model_comparison",
        what="the requirements of the regional sensitivity", keys=keys,
        values=["n", "p_reach", "p_reach_low", "p_reach_high", "q50", "q50_all"],
        differences=["p_reach", "q50"], movers=(("p_reach", "p_reach_low", "p_reach_high"),),
        max_shown=24,
        intro="Per surface pressure [bar], target [Earth masses] and parameter: P(ceiling > "
              "target) [-] among the choice's samples with its Wilson limits, and the median "
              "of the parameter [its unit] among those that reach the target (`q50`; "
              "`q50_all` over all of the choice's samples).")
    moments = {k: g["moments"] for k, g in got.items()}
    refs = {g["reference"] for k, g in got.items() if moments[k] is not None}
    if len(refs) > 1:
        ctx.rep.heading("The moment-independent indices per model choice", 3)
        ctx.rep.para("The studies compute their moment-independent indices at different "
                     "pressures: their splits by model choice are not compared.")
        ctx.left_out.append("the moment-independent indices per model choice (computed at "
                            "different pressures)")
        return
    compare_by_model(
        ctx, moments, name="moment_independent_by_model_comparison",
        what="the moment-independent indices", keys=["parameter"],
        values=["n_delta", "n_pawn", "delta", "delta_low", "delta_high", "pawn_median",
                "above_null"],
        differences=["delta", "pawn_median"], movers=(("delta", "delta_low", "delta_high"),),
        intro=(f"Borgonovo's delta [-] of the ceiling at {fmt(next(iter(refs)))} bar with its "
               "limits, PAWN (`pawn_median` [-]) and `above_null` of every parameter and the "
               f"null baseline row `{DUMMY}`, on the choice's samples (`n_delta`, `n_pawn` "
               "of them)." if refs else ""))


def _requirements_table(study) -> pd.DataFrame:
    """The table ``regional_requirements`` of a study's own report."""
    state = study.states["regional"]
    targets = (targets_of(dict(study.manifest.get("analyses") or {})) if state["exact"]
               else tuple(float(v) for v in state["targets"]))
    return filtering(state, targets)[1]


def _compare_requirements(ctx, have) -> None:
    """The requirements part of :func:`compare_regional`: P(ceiling > target) with its limits
    and the median of each parameter among the samples that reach the target, per shared
    pressure, target and parameter (table ``regional_requirements`` of each report)."""
    rep = ctx.rep
    tables = {s.label: _requirements_table(s) for s in have}
    keys = ["surface_pressure", "target", "parameter"]
    t = side_by_side(ctx, tables, keys, ["p_reach", "p_reach_low", "p_reach_high", "q50",
                                         "q50_all"], ["p_reach", "q50"],
                     "regional requirement row(s)")
    if t.empty:
        return
    base = have[0].label
    lims = ["p_reach", "p_reach_low", "p_reach_high"]
    for s in have[1:]:
        d = f"{s.label} - {base}"
        mv = [mover_difference(*r) for r in zip(*(t[f"{base} {c}"] for c in lims),
                                                 *(t[f"{s.label} {c}"] for c in lims),
                                                 strict=True)]
        t[f"{d} p_reach_low"] = [v[1] for v in mv]
        t[f"{d} p_reach_high"] = [v[2] for v in mv]
    ref = _reference(np.asarray(t["surface_pressure"], dtype=float))
    shown = t[t["surface_pressure"] == ref]
    cols = ["target", "parameter", *(c for c in shown.columns
                                     if c.endswith((" p_reach", " q50", " q50_all")))]
    rep.para(
        "Requirements side by side: per target [Earth masses], P(ceiling > target) [-] with "
        "its limits and the median of each parameter [its unit] among the samples that reach "
        "the target (`q50`; `q50_all` over every sample), as in each study's own report (table "
        f"`regional_requirements`), with the difference to {base} (P's with the MOVER "
        "interval built from the two studies' limits).")
    rep.table("regional_requirements_comparison", t, f"Requirements side by side (shown at "
              f"{fmt(ref)} bar; the CSV has every pressure).", shown=shown[cols])


REGIONAL = Regional()
register(REGIONAL)
