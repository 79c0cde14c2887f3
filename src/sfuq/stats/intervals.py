"""Confidence intervals and quantiles of samples that may be censored above (``+inf``).

Estimators on plain arrays, with no knowledge of studies or stored tables:

* :func:`order_statistic_interval` and :func:`order_statistic_limits` - the distribution-free
  interval of a quantile (a binomial count of the values below it);
* :func:`sorted_quantile`, :func:`censored_quantile` - type-7 quantiles (numpy's default) that
  keep right-censored values;
* :func:`bootstrap_quantiles` - percentile-bootstrap intervals of those quantiles;
* :func:`crossing_quantiles` - quantiles with order-statistic limits at checked levels;
* :func:`binomial_proportion` - a proportion with its binomial standard error and Wilson interval;
* :func:`replicate_interval`, :func:`replicate_limits` - Student-t intervals from the spread of
  independent replicates (randomized quasi-Monte Carlo);
* :func:`probability_interval` - a probability from its replicates' spread or, failing that,
  Wilson's interval (the map's and ``sfuq solve --priors``' probabilities);
* :func:`check_values`, :func:`check_levels` - the checks of samples and levels they share.

Censored values: ``+inf`` marks a value known only to lie above a bound (e.g. a ceiling
feasible up to the upper bound of the mass search). Quantiles keep the censored values, sorted
above every finite value; a quantile whose interpolation touches a censored order statistic is
reported as ``inf``, and the quantiles below it are exact, because censoring only hides the top
of the distribution. The same rule applies to the confidence limits. NaN and ``-inf`` are
refused.

Random numbers follow SPEC 7: ``rng`` (None, int, SeedSequence or Generator) is normalized once
with :func:`numpy.random.default_rng`.

Depends on numpy, scipy and :mod:`sfuq.errors`. Every result is in the unit of the values
passed in (Earth masses for the ceilings and floors of sfuq).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scipy.stats import binom, norm
from scipy.stats import t as student_t

from ..errors import SfuqError

__all__ = [
    "DEFAULT_PROBS",
    "binomial_proportion",
    "bootstrap_quantiles",
    "censored_quantile",
    "check_levels",
    "check_values",
    "crossing_quantiles",
    "order_statistic_interval",
    "order_statistic_limits",
    "probability_interval",
    "replicate_interval",
    "replicate_limits",
    "sorted_quantile",
]

DEFAULT_PROBS: tuple[float, ...] = (0.05, 0.25, 0.50, 0.75, 0.95)
"""Quantile levels reported for the ceiling."""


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
    a = 1.0 - conf_level
    lo = int(binom.ppf(a / 2.0, n, p))
    hi = int(binom.ppf(1.0 - a / 2.0, n, p)) + 1
    return max(lo, 1), min(hi, n + 1)


def order_statistic_limits(x_sorted: np.ndarray, probs, conf_level: float):
    """The order-statistic confidence limits of the quantiles of a sorted sample.

    Parameters
    ----------
    x_sorted : numpy.ndarray
        The sample sorted ascending, ``+inf`` (censored) at the top [any unit].
    probs : sequence of float
        Quantile levels; a level of 0 or 1 (or an empty sample) gets the quantile itself as
        both limits (NaN for an empty sample).
    conf_level : float
        Coverage, in (0, 1).

    Returns
    -------
    (low, high) : tuple of numpy.ndarray
        x_(l) and x_(u) of :func:`order_statistic_interval` per level [unit of the sample];
        ``inf`` where u lies beyond the sample.
    """
    n = x_sorted.size
    lows, highs = [], []
    for q in probs:
        if n == 0 or not 0.0 < q < 1.0:
            v = sorted_quantile(x_sorted, [q])[0] if n else math.nan
            lows.append(v)
            highs.append(v)
            continue
        lo, hi = order_statistic_interval(n, float(q), conf_level)
        lows.append(x_sorted[lo - 1])
        highs.append(x_sorted[hi - 1] if hi <= n else math.inf)
    return np.array(lows, dtype=float), np.array(highs, dtype=float)


def check_values(values, name: str = "ceiling") -> np.ndarray:
    """The values as a flat float array, refusing NaN, ``-inf`` and an empty sample.

    ``+inf`` (censored above the search bound) is allowed. ``name`` names the values in the
    :class:`~sfuq.errors.SfuqError` raised.
    """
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


def sorted_quantile(s: np.ndarray, probs) -> np.ndarray:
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
    x = np.sort(check_values(values, "values"))
    return sorted_quantile(x, probs)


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
    x = np.sort(check_values(values, "values"))
    n = x.size
    estimate = sorted_quantile(x, probs)
    boot = np.empty((n_boot, len(estimate)))
    batch = max(1, int(max_elements) // n)
    for start in range(0, n_boot, batch):
        b = min(batch, n_boot - start)
        idx = gen.integers(0, n, size=(b, n))
        idx.sort(axis=1)
        boot[start : start + b] = sorted_quantile(x[idx], probs)
    alpha = 1.0 - conf_level
    limits = sorted_quantile(np.sort(boot, axis=0).T, [alpha / 2, 1.0 - alpha / 2])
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
    e = np.asarray(estimates, dtype=float)
    r = e.size
    if r < 2 or not np.all(np.isfinite(e)):
        return math.nan, math.nan, math.nan
    mean = float(e.mean())
    se = float(e.std(ddof=1) / math.sqrt(r))
    half = float(student_t.ppf(0.5 + conf_level / 2.0, r - 1)) * se
    return se, mean - half, mean + half


def probability_interval(hits, n, conf_level: float = 0.95, *, iid: bool = True
                         ) -> dict[str, Any]:
    """A probability with its standard error and interval (a binomial proportion, or the
    spread of its independent replicates), as the map's report gives them.

    Parameters
    ----------
    hits, n : int or array_like of int
        Successes and samples, per independent replicate (arrays of length R) or pooled.
    conf_level : float
        Coverage of the interval.
    iid : bool
        Whether the samples are independent draws (``mc``); else the Wilson interval of a
        single QMC replicate is labelled as an approximation.

    Returns
    -------
    dict
        ``p`` (pooled), ``se``, ``low``, ``high`` [-] and ``method``: with R >= 2 replicates
        whose probabilities differ, the replicate standard error and Student-t interval
        (:func:`replicate_interval`, clipped to [0, 1]); otherwise the binomial
        standard error and the Wilson score interval (informative at 0 and 1).
    """
    k = np.atleast_1d(np.asarray(hits, dtype=float))
    m = np.atleast_1d(np.asarray(n, dtype=float))
    p = float(k.sum() / m.sum())
    if k.size > 1:
        se, lo, hi = replicate_interval(k / m, conf_level)
        if np.isfinite(se) and se > 0:
            return {"p": p, "se": se, "low": max(0.0, lo), "high": min(1.0, hi),
                    "method": f"Student-t interval from {k.size} independent replicates"}
    bp = binomial_proportion(k.sum(), m.sum(), conf_level=conf_level)
    method = "Wilson score interval"
    if k.size > 1:
        method += f" (the {k.size} replicates agree exactly, so their spread gives none)"
    elif not iid:
        method += " (an iid formula: it only approximates the error of one QMC replicate)"
    return {"p": p, "se": float(bp["se"]), "low": float(bp["low"]), "high": float(bp["high"]),
            "method": method}


def check_levels(levels) -> tuple[float, ...]:
    """Probability levels as a tuple of floats, each in (0, 1) (else :class:`SfuqError`)."""
    lv = tuple(float(v) for v in levels)
    if not lv or not all(0.0 < v < 1.0 for v in lv):
        raise SfuqError(f"boundary levels must lie in (0, 1), got {list(lv)}")
    return lv


def crossing_quantiles(values, probs, conf_level: float = 0.95):
    """Sample quantiles with distribution-free confidence limits.

    Parameters
    ----------
    values : array_like
        One crossing mass per sample [Earth masses]; ``inf`` marks a censored ceiling.
    probs : sequence of float
        Quantile levels in (0, 1).
    conf_level : float
        Coverage of each interval, in (0, 1).

    Returns
    -------
    (estimate, low, high) : tuple of numpy.ndarray
        Per level: the type-7 sample quantile (:func:`numpy.quantile`'s default) and the order
        statistics [x_(l), x_(u)] of :func:`order_statistic_interval` [Earth masses];
        ``inf`` where they fall among the censored values or beyond the sample.
    """
    probs = check_levels(probs)
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    x = np.sort(check_values(values, "crossing masses"))
    est = sorted_quantile(x, probs)
    low, high = order_statistic_limits(x, probs, conf_level)
    return est, low, high


def replicate_limits(estimate, replicate_estimates, conf_level: float = 0.95):
    """Confidence limits of pooled quantiles from independent replicates.

    Parameters
    ----------
    estimate : array_like, shape (k,)
        The quantiles of the pooled sample [Earth masses].
    replicate_estimates : array_like, shape (R, k)
        The same quantiles computed on each of R independent replicates.
    conf_level : float

    Returns
    -------
    (low, high) : tuple of numpy.ndarray
        The Student-t interval of :func:`replicate_interval`, shifted to centre on
        the pooled estimate; (NaN, inf) where a replicate's quantile is infinite (censored) or
        there are fewer than two replicates.
    """
    est = np.asarray(estimate, dtype=float)
    q = np.asarray(replicate_estimates, dtype=float)
    low, high = np.full(est.shape, math.nan), np.full(est.shape, math.inf)
    for i in range(est.size):
        se, a, b = replicate_interval(q[:, i], conf_level)
        if math.isfinite(se) and math.isfinite(est[i]):
            shift = est[i] - float(q[:, i].mean())
            low[i], high[i] = a + shift, b + shift
    return low, high
