"""Confidence intervals and quantiles of samples that may be censored above (``+inf``).

Estimators on plain arrays, with no knowledge of studies or stored tables:

* :func:`order_statistic_interval` and :func:`order_statistic_limits` - the distribution-free
  interval of a quantile (a binomial count of the values below it);
* :func:`sorted_quantile`, :func:`censored_quantile` - type-7 quantiles (numpy's default) that
  keep right-censored values;
* :func:`bootstrap_quantiles` - percentile-bootstrap intervals of those quantiles;
* :func:`crossing_quantiles` - quantiles with order-statistic limits at checked levels;
* :func:`binomial_proportion` - a proportion with its binomial standard error and Wilson or
  Clopper-Pearson interval;
* :func:`replicate_interval`, :func:`replicate_limits` - Student-t intervals from the spread of
  independent replicates (randomized quasi-Monte Carlo);
* :func:`probability_interval` - a probability from its replicates' spread or, where they
  agree (at 0 or 1), the binomial interval of the pooled count: never of zero width (the
  one rule for the probabilities of every table: map cells, planets, P(ceiling < M),
  ``sfuq solve --priors``);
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
from functools import lru_cache
from typing import Any

import numpy as np
from scipy.stats import beta, binom, norm
from scipy.stats import t as student_t

from ..errors import SfuqError


@lru_cache(maxsize=1024)
def _normal_quantile(q: float):
    """``scipy.stats.norm.ppf(q)``, once per level (the same value each time; scipy's call
    costs far more than the arithmetic of the intervals that read it)."""
    return norm.ppf(q)


@lru_cache(maxsize=1024)
def _student_quantile(q: float, dof):
    """``scipy.stats.t.ppf(q, dof)``, once per level and degrees of freedom."""
    return student_t.ppf(q, dof)


@lru_cache(maxsize=4096)
def _binomial_quantile(q: float, n, p: float):
    """``scipy.stats.binom.ppf(q, n, p)``, once per level, size and probability."""
    return binom.ppf(q, n, p)

__all__ = [
    "BINOMIAL_METHODS",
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
    lo = int(_binomial_quantile(a / 2.0, n, p))
    hi = int(_binomial_quantile(1.0 - a / 2.0, n, p)) + 1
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


BINOMIAL_METHODS = ("wilson", "clopper-pearson")
"""Intervals of a binomial proportion :func:`binomial_proportion` computes."""


def binomial_proportion(successes, n, *, conf_level: float = 0.95,
                        method: str = "wilson") -> dict[str, np.ndarray]:
    """A proportion with its binomial standard error and Wilson or Clopper-Pearson interval.

    Parameters
    ----------
    successes : array_like of int
        Number of samples with the property.
    n : array_like of int
        Number of samples.
    conf_level : float
        Coverage of the interval, in (0, 1).
    method : {"wilson", "clopper-pearson"}
        Wilson's score interval (the default) or the Clopper-Pearson ("exact") interval.

    Returns
    -------
    dict
        ``p`` = successes / n [-], ``se`` = sqrt(p (1 - p) / n) [-], and the limits ``low``
        and ``high`` [-], which stay informative when p is 0 or 1, where se is 0: for n >= 1
        the interval always has a positive width. NaN where n is 0.

    Notes
    -----
    Wilson (1927): the p0 with |p - p0| <= z sqrt(p0 (1 - p0) / n), z the normal quantile of
    (1 + conf_level) / 2; at k = 0 it is [0, z^2 / (n + z^2)]. Clopper and Pearson (1934): the
    beta quantiles B((1 - c)/2; k, n - k + 1) and B((1 + c)/2; k + 1, n - k), with 0 at k = 0
    and 1 at k = n; at k = 0 the upper limit is 1 - ((1 - c)/2)^(1/n). Both are what
    :meth:`scipy.stats.binomtest`'s ``proportion_ci`` gives ("wilson", "exact").
    """
    if method not in BINOMIAL_METHODS:
        raise SfuqError(f"binomial interval method must be one of {list(BINOMIAL_METHODS)}, "
                        f"got {method!r}")
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    k = np.asarray(successes, dtype=float)
    n = np.asarray(n, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        p = k / n
        se = np.sqrt(p * (1.0 - p) / n)
        if method == "wilson":
            z = _normal_quantile(0.5 + conf_level / 2.0)
            denom = 1.0 + z**2 / n
            centre = (p + z**2 / (2.0 * n)) / denom
            half = z * np.sqrt(p * (1.0 - p) / n + z**2 / (4.0 * n**2)) / denom
            low, high = centre - half, centre + half
        else:
            a = 1.0 - conf_level
            low = np.where(k > 0, beta.ppf(a / 2.0, k, n - k + 1.0), 0.0)
            high = np.where(k < n, beta.ppf(1.0 - a / 2.0, k + 1.0, n - k), 1.0)
    # the limits bracket p exactly (rounding could put them a hair inside at p = 0 or 1)
    low = np.clip(np.minimum(low, p), 0.0, 1.0)
    high = np.clip(np.maximum(high, p), 0.0, 1.0)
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
    half = float(_student_quantile(0.5 + conf_level / 2.0, r - 1)) * se
    return se, mean - half, mean + half


def probability_interval(hits, n, conf_level: float = 0.95, *, iid: bool = True,
                         method: str = "wilson") -> dict[str, Any]:
    """A probability with its standard error and an interval that never has zero width: the
    spread of its independent replicates, or a binomial interval on the pooled count.

    The one rule for every probability sfuq tables: the map's cells, the planets, P(ceiling <
    M) and ``sfuq solve --priors``.

    Parameters
    ----------
    hits, n : int or array_like of int
        Successes and samples. Shape (R,): the R independent replicates of one probability
        (R = 1, or scalars: a pooled count). Shape (R, k): k probabilities at once, replicates
        down the first axis.
    conf_level : float
        Coverage of the interval, in (0, 1).
    iid : bool
        Whether the samples are independent draws (``mc``); else the binomial interval of a
        single QMC replicate is labelled as an approximation.
    method : {"wilson", "clopper-pearson"}
        The binomial interval used on the pooled count (:func:`binomial_proportion`).

    Returns
    -------
    dict
        ``p`` (pooled, sum of hits / sum of n), ``se``, ``low``, ``high`` [-] and ``method``
        (a sentence), each a float for shape (R,) and an array of length k (``method`` a list)
        for shape (R, k). NaN where no sample was drawn.

    Notes
    -----
    With R >= 2 replicates whose probabilities differ, the replicate standard error and
    Student-t interval (:func:`replicate_interval`, clipped to [0, 1]); its width is positive
    because the replicates differ. Otherwise - one replicate, or replicates that agree exactly,
    as they do at P = 0 or 1, where their spread would claim certainty - the binomial standard
    error and interval of the pooled count, whose width is positive for any n >= 1 (at k = n,
    Wilson's lower limit is n / (n + z^2)). The (R, k) form reduces along the first axis for
    all k columns at once, so its replicate statistics can differ from the (R,) form's in the
    last bit.
    """
    k = np.asarray(hits, dtype=float)
    m = np.asarray(n, dtype=float)
    if k.shape != m.shape:
        k, m = np.broadcast_arrays(k, m)
    if k.ndim > 2:
        raise SfuqError(f"probability_interval: hits of shape {k.shape}; expected (R,) or "
                        "(R, k)")
    one = k.ndim < 2
    k2 = k.reshape(-1, 1) if one else k
    m2 = m.reshape(-1, 1) if one else m
    r = k2.shape[0]
    kk, nn = k2.sum(axis=0), m2.sum(axis=0)
    bp = binomial_proportion(kk, nn, conf_level=conf_level, method=method)
    p, se = np.asarray(bp["p"], dtype=float), np.asarray(bp["se"], dtype=float)
    low, high = np.asarray(bp["low"], dtype=float), np.asarray(bp["high"], dtype=float)
    name = "Wilson score interval" if method == "wilson" else "Clopper-Pearson interval"
    texts = [name] * p.size
    if r > 1:
        texts = [f"{name} (the {r} replicates agree exactly, so their spread gives "
                 "none)"] * p.size
        with np.errstate(invalid="ignore", divide="ignore"):
            pr = k2 / m2
        if one:
            s_r, a, b = replicate_interval(pr[:, 0], conf_level)
            s_r, a, b = np.array([s_r]), np.array([a]), np.array([b])
        else:  # the same formula, reduced along the replicates' axis for every column at once
            with np.errstate(invalid="ignore"):
                s_r = pr.std(axis=0, ddof=1) / np.sqrt(r)
                half = float(_student_quantile(0.5 + conf_level / 2.0, r - 1)) * s_r
                mean = pr.mean(axis=0)
            a, b = mean - half, mean + half
        spread = np.isfinite(s_r) & (s_r > 0)
        se[spread] = s_r[spread]
        low[spread] = np.maximum(0.0, a[spread])
        high[spread] = np.minimum(1.0, b[spread])
        for j in np.flatnonzero(spread):
            texts[j] = f"Student-t interval from {r} independent replicates"
    elif not iid:
        texts = [f"{name} (an iid formula: it only approximates the error of one QMC "
                 "replicate)"] * p.size
    if one:
        return {"p": float(p[0]), "se": float(se[0]), "low": float(low[0]),
                "high": float(high[0]), "method": texts[0]}
    return {"p": p, "se": se, "low": low, "high": high, "method": texts}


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
