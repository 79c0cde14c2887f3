"""The spread of the ceiling: how far the uncertain parameters move the highest spacefaring mass.

Pure functions on the "ceilings" table of a study (one row per sample and surface pressure, see
:func:`sfuq.results.load_run`) and the figures drawn from it. Planet masses are in Earth masses
and pressures in bar, as in the stored tables.

Censored values
---------------
A ceiling of ``+inf`` means the vehicle stayed feasible up to the upper bound of the mass search:
the true ceiling lies above the bound (right-censored). The rules used throughout this module:

* Quantiles keep the censored values, sorted above every finite value. A quantile whose
  interpolation touches a censored order statistic is reported as ``inf`` ("above the search
  bound"); the quantiles below it are exact, because censoring only hides the top of the
  distribution. The same rule applies to their bootstrap confidence limits.
* Mean and standard deviation are taken over the uncensored samples only (``mean_uncensored``,
  ``std_uncensored``) and are reported next to the censored share; with a non-zero censored share
  they understate the true mean.
* Exceedance probabilities P(ceiling < threshold) count a censored sample as "not below", which
  is exact as long as the threshold lies below the search bound.

Random numbers follow SPEC 7: the ``rng`` argument (None, int, SeedSequence or Generator) is
normalized once with :func:`numpy.random.default_rng`, and every pressure gets its own child
generator, so the interval at one pressure does not depend on which other pressures are present.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.stats import norm

from .conventions import BINDING_NAMES
from .errors import SfuqError
from .figstyle import margins

__all__ = [
    "DEFAULT_PROBS",
    "REFERENCE_MASSES",
    "BINDING_CATEGORIES",
    "censored_quantile",
    "bootstrap_quantiles",
    "binomial_proportion",
    "ceiling_quantiles",
    "ceiling_spread",
    "ceiling_spread_from_histogram",
    "histogram_frame",
    "order_statistic_interval",
    "BOOTSTRAP_LIMIT",
    "plot_ceiling_distribution",
    "plot_ceiling_ecdf",
]

DEFAULT_PROBS: tuple[float, ...] = (0.05, 0.25, 0.50, 0.75, 0.95)
"""Quantile levels reported for the ceiling."""

REFERENCE_MASSES: dict[float, str] = {
    10.0: "Hippke (2018): 10 M$_\\oplus$",
    11.5: "Som (paper): 11.5 M$_\\oplus$",
}
"""Published ceilings [Earth masses] marked on figures and used as exceedance thresholds."""

BINDING_CATEGORIES: tuple[str, ...] = BINDING_NAMES
"""Values of ``ceiling_binding``, in code order (:data:`sfuq.conventions.BINDING_NAMES`); "none"
goes with a censored (infinite) ceiling."""

BOOTSTRAP_LIMIT = 1 << 16
"""Largest number of samples per pressure whose quantile intervals are percentile-bootstrap
intervals (n_boot resamples of n values each); above it the distribution-free order-statistic
interval of :func:`order_statistic_interval` is used, whose cost does not grow with n."""


def order_statistic_interval(n: int, p: float, conf_level: float = 0.95) -> tuple[int, int]:
    """Ranks of the distribution-free confidence interval of the p-quantile.

    Parameters
    ----------
    n : int
        Sample size.
    p : float
        Quantile level in (0, 1).
    conf_level : float
        Coverage, in (0, 1).

    Returns
    -------
    (l, u) : tuple of int
        1-based ranks: [x_(l), x_(u)] covers the p-quantile of a continuous distribution with
        probability F(u - 1) - F(l - 1) >= conf_level, F the Binomial(n, p) CDF. ``l`` is at
        least 1; ``u = n + 1`` means the upper limit is unbounded (reported as inf).

    Notes
    -----
    X_(r) <= q_p exactly when at least r of the n values are <= q_p, a Binomial(n, p) event, so
    the coverage needs no assumption on the distribution (e.g. David and Nagaraja 2003, Order
    Statistics, Sec. 7.1). l is the smallest r with F(r) >= (1 - conf)/2 and u - 1 the smallest
    r with F(r) >= (1 + conf)/2.
    """
    from scipy.stats import binom

    a = 1.0 - conf_level
    lo = int(binom.ppf(a / 2.0, n, p))
    hi = int(binom.ppf(1.0 - a / 2.0, n, p)) + 1
    return max(lo, 1), min(hi, n + 1)


def _order_statistic_limits(x_sorted: np.ndarray, probs, conf_level: float):
    n = x_sorted.size
    lows, highs = [], []
    for q in probs:
        if n == 0 or not 0.0 < q < 1.0:
            v = _sorted_quantile(x_sorted, [q])[0] if n else math.nan
            lows.append(v)
            highs.append(v)
            continue
        lo, hi = order_statistic_interval(n, float(q), conf_level)
        lows.append(x_sorted[lo - 1])
        highs.append(x_sorted[hi - 1] if hi <= n else math.inf)
    return np.array(lows, dtype=float), np.array(highs, dtype=float)


def _check_values(values, name: str = "ceiling") -> np.ndarray:
    x = np.asarray(values, dtype=float).ravel()
    bad = np.isnan(x) | np.isneginf(x)
    if bad.any():
        where = np.flatnonzero(bad)[:10].tolist()
        raise SfuqError(
            f"{name}: {int(bad.sum())} NaN or -inf value(s) at positions {where}; "
            "only +inf (censored above the search bound) is allowed"
        )
    if x.size == 0:
        raise SfuqError(f"{name}: no values")
    return x


def _sorted_quantile(s: np.ndarray, probs) -> np.ndarray:
    """Linear-interpolation quantiles (numpy's default) of arrays sorted along the last axis.

    ``+inf`` may occupy the top of each row; a quantile that interpolates towards an infinite
    order statistic with non-zero weight is ``inf``. Returns shape ``s.shape[:-1] + (len(probs),)``.
    """
    probs = np.asarray(probs, dtype=float)
    n = s.shape[-1]
    h = (n - 1) * probs
    j = np.floor(h).astype(int)
    frac = h - j
    j_hi = np.minimum(j + 1, n - 1)
    lo = s[..., j]
    hi = s[..., j_hi]
    with np.errstate(invalid="ignore"):
        val = lo + (hi - lo) * frac
    val = np.where(frac == 0.0, lo, val)
    return np.where(np.isposinf(hi) & (frac > 0.0), np.inf, val)


def censored_quantile(values, probs=DEFAULT_PROBS) -> np.ndarray:
    """Quantiles of a sample that may contain right-censored values (``+inf``).

    Parameters
    ----------
    values : array_like
        The sample, e.g. ceilings [Earth masses]; ``+inf`` marks a censored value.
    probs : sequence of float
        Quantile levels in [0, 1].

    Returns
    -------
    numpy.ndarray
        One quantile per level [unit of ``values``]; ``inf`` where the quantile lies in the
        censored part.

    Notes
    -----
    Without censored values this is :func:`numpy.quantile` with the default "linear" method
    (Hyndman and Fan type 7): the value at position h = (n - 1) p of the sorted sample,
    interpolated between its neighbours.
    """
    x = np.sort(_check_values(values, "values"))
    return _sorted_quantile(x, probs)


def bootstrap_quantiles(
    values,
    probs=DEFAULT_PROBS,
    *,
    n_boot: int = 1000,
    conf_level: float = 0.95,
    rng=None,
    max_elements: int = 4_000_000,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Quantiles with percentile-bootstrap confidence intervals.

    Parameters
    ----------
    values : array_like
        The sample [any unit]; ``+inf`` marks a censored value (see the module docstring).
    probs : sequence of float
        Quantile levels in [0, 1].
    n_boot : int
        Number of bootstrap resamples.
    conf_level : float
        Coverage of the interval, in (0, 1).
    rng : None, int, numpy.random.SeedSequence or numpy.random.Generator
        Source of the resampling indices (SPEC 7).
    max_elements : int
        Largest number of resampled values held in memory at once.

    Returns
    -------
    estimate, low, high : numpy.ndarray
        Sample quantiles and the lower and upper confidence limits [unit of ``values``].

    Notes
    -----
    Percentile bootstrap: each resample draws n values with replacement; the limits are the
    (1 - conf_level)/2 and (1 + conf_level)/2 quantiles of the resampled quantiles. Drawing
    sorted indices into the sorted sample gives each resample already sorted.
    """
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    if int(n_boot) < 2:
        raise SfuqError(f"n_boot must be at least 2, got {n_boot!r}")
    n_boot = int(n_boot)
    gen = np.random.default_rng(rng)
    x = np.sort(_check_values(values, "values"))
    n = x.size
    estimate = _sorted_quantile(x, probs)
    boot = np.empty((n_boot, len(estimate)))
    batch = max(1, int(max_elements) // n)
    for start in range(0, n_boot, batch):
        b = min(batch, n_boot - start)
        idx = gen.integers(0, n, size=(b, n))
        idx.sort(axis=1)
        boot[start : start + b] = _sorted_quantile(x[idx], probs)
    alpha = 1.0 - conf_level
    limits = _sorted_quantile(np.sort(boot, axis=0).T, [alpha / 2, 1.0 - alpha / 2])
    return estimate, limits[:, 0], limits[:, 1]


def binomial_proportion(successes, n, *, conf_level: float = 0.95) -> dict[str, np.ndarray]:
    """A proportion with its binomial standard error and Wilson score interval.

    Parameters
    ----------
    successes : array_like of int
        Number of samples with the property.
    n : array_like of int
        Number of samples.
    conf_level : float
        Coverage of the Wilson interval.

    Returns
    -------
    dict
        ``p`` = successes / n [-], ``se`` = sqrt(p (1 - p) / n) [-], and the Wilson limits
        ``low`` and ``high`` [-] (which stay informative when p is 0 or 1, where se is 0).
    """
    k = np.asarray(successes, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        se = np.sqrt(p * (1.0 - p) / n)
        z = norm.ppf(0.5 + conf_level / 2.0)
        denom = 1.0 + z**2 / n
        centre = (p + z**2 / (2.0 * n)) / denom
        half = z * np.sqrt(p * (1.0 - p) / n + z**2 / (4.0 * n**2)) / denom
    # the limits bracket p exactly (rounding could put them a hair inside at p = 0 or 1)
    low = np.clip(np.minimum(centre - half, p), 0.0, 1.0)
    high = np.clip(np.maximum(centre + half, p), 0.0, 1.0)
    return {"p": p, "se": se, "low": low, "high": high}


def _qname(p: float) -> str:
    return f"q{round(100 * p):02d}" if abs(100 * p - round(100 * p)) < 1e-9 else f"q{100 * p:g}"


def _tname(t: float) -> str:
    return f"p_below_{t:g}"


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
    values = [_check_values(g[ceiling_col].to_numpy(), f"ceiling at {p:g} bar")
              for p, g in groups]
    n_rep = (int(ceilings[replicate_col].nunique()) if replicate_col in ceilings.columns
             else 1)
    tasks = [(x, probs, n_boot if n_rep == 1 else 0, conf_level, child)
             for x, child in zip(values, children, strict=True)]
    intervals = (parallel or _serial)(_quantile_task, tasks)
    rows = []
    for (p, g), x, (est, lo, hi) in zip(groups, values, intervals, strict=True):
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
                row[f"{_qname(q)}_se"] = se
        for q, e, a, b in zip(probs, est, lo, hi, strict=True):
            name = _qname(q)
            row[name], row[f"{name}_low"], row[f"{name}_high"] = e, a, b
        for t in thresholds:
            bp = binomial_proportion(np.count_nonzero(x < t), n, conf_level=conf_level)
            name = _tname(t)
            row[name] = float(bp["p"])
            if reps:
                se, a, b = replicate_interval([np.mean(r < t) for r in reps], conf_level)
                bp = {"p": bp["p"], "se": se, "low": max(0.0, a), "high": min(1.0, b)}
            row[f"{name}_se"] = float(bp["se"])
            row[f"{name}_low"] = float(bp["low"])
            row[f"{name}_high"] = float(bp["high"])
        if binding_col in g.columns:
            b = g[binding_col].astype(str)
            for c in categories:
                row[f"share_{c}"] = float((b == c).mean())
        rows.append(row)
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


def replicate_interval(estimates, conf_level: float = 0.95) -> tuple[float, float, float]:
    """Standard error and Student-t interval from independent replicate estimates.

    Parameters
    ----------
    estimates : array_like, shape (R,)
        The same statistic computed on each of R independent replicates (e.g. independently
        scrambled Sobol' samples of equal size) [unit of the statistic].
    conf_level : float
        Coverage of the interval.

    Returns
    -------
    (se, low, high) : tuple of float
        se = sd / sqrt(R) (ddof = 1) of the replicate mean, and mean -/+ t_(R-1) se. ``inf`` or
        NaN estimates give NaN (an infinite estimate in one replicate: the interval is
        unbounded and reported as such by the caller).

    Notes
    -----
    Randomized quasi-Monte Carlo (Owen 1997; L'Ecuyer and Lemieux 2002): each replicate is an
    unbiased estimate, independent of the others, so their spread estimates the error whatever
    the dependence between the points of one replicate.
    """
    from scipy.stats import t as student_t

    e = np.asarray(estimates, dtype=float)
    r = e.size
    if r < 2 or not np.all(np.isfinite(e)):
        return math.nan, math.nan, math.nan
    mean = float(e.mean())
    se = float(e.std(ddof=1) / math.sqrt(r))
    half = float(student_t.ppf(0.5 + conf_level / 2.0, r - 1)) * se
    return se, mean - half, mean + half


def _quantile_task(task):
    """Quantiles of one pressure's ceilings with their interval (picklable for workers)."""
    x, probs, n_boot, conf_level, rng = task
    if n_boot == 0:  # the intervals come from elsewhere (replicates): the estimate only
        est = censored_quantile(x, probs)
        return est, np.full(est.shape, np.nan), np.full(est.shape, np.nan)
    if x.size <= BOOTSTRAP_LIMIT:
        return bootstrap_quantiles(x, probs, n_boot=n_boot, conf_level=conf_level, rng=rng)
    xs = np.sort(x)
    return (_sorted_quantile(xs, probs), *_order_statistic_limits(xs, probs, conf_level))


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
    hist : sfuq.sketch.LogHistogram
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
    from .model import BINDING_NAMES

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
            name = _qname(level)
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
            name = _tname(t)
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


# --------------------------------------------------------------------------------------------
# Figures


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
        kde = fin.size > 2 and np.ptp(fin) > 0
        sns.histplot(
            x=fin, weights=None if "weight" not in g else wfin, stat="density", kde=kde,
            element="step", fill=False, color=colours[p], label=label, ax=ax,
            line_kws={"lw": 2}, bins="auto" if "weight" not in g else 60,
        )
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


def plot_ceiling_ecdf(
    ceilings: pd.DataFrame,
    *,
    marks: dict[float, str] | None = None,
    pressure_col: str = "surface_pressure",
    ceiling_col: str = "ceiling",
) -> Figure:
    """Empirical distribution function of the ceiling, one line per surface pressure.

    Censored samples count in the denominator but never step the curve, so each line ends at
    1 - censored share: the gap to 1 is the probability that the ceiling lies above the search
    bound.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        ``surface_pressure`` [bar] and ``ceiling`` [Earth masses].
    marks : dict, optional
        Reference masses [Earth masses] to mark; default :data:`REFERENCE_MASSES`.
    pressure_col, ceiling_col : str
        Column names.

    Returns
    -------
    matplotlib.figure.Figure
    """
    marks = REFERENCE_MASSES if marks is None else marks
    fig = Figure(figsize=(7.5, 4.5))
    margins(fig, left=0.8, right=0.2, bottom=0.6, top=0.4)
    ax = fig.subplots()
    groups = list(_groups(ceilings, pressure_col, ceiling_col))
    colours = _pressure_colours([p for p, _ in groups])
    for p, g in groups:
        order = np.argsort(g[ceiling_col].to_numpy(dtype=float), kind="stable")
        x = g[ceiling_col].to_numpy(dtype=float)[order]
        w = (g["weight"].to_numpy(dtype=float)[order] if "weight" in g else np.ones(x.size))
        finite = np.isfinite(x)
        fin = x[finite]
        y = np.cumsum(w[finite]) / w.sum()
        ax.step(np.r_[fin[:1], fin], np.r_[0.0, y], where="post", color=colours[p], lw=2,
                label=f"{p:g} bar")
    _mark_references(ax, marks)
    ax.axhline(0.5, color="0.7", lw=0.8)
    ax.set_ylim(0, 1.02)
    ax.set_xlabel("planet mass M [Earth masses]")
    ax.set_ylabel("P(ceiling ≤ M) [-]")
    ax.set_title("Cumulative distribution of the ceiling")
    ax.legend(fontsize="small", title="surface pressure")
    return fig
