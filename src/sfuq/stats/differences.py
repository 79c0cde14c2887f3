"""Differences of two independent estimates and intervals for them: quantiles of two samples
(bootstrap or order-statistic intervals combined by Bonferroni), any two estimates with their
own intervals (MOVER) and two binomial proportions (Newcombe). ``sfuq compare`` sets studies
beside each other with them (each analysis's comparison, :mod:`sfuq.analyses`).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..errors import SfuqError
from .intervals import binomial_proportion, check_values, order_statistic_limits, sorted_quantile

__all__ = ["BOOTSTRAP_LIMIT", "PROBS", "quantile_difference", "mover_difference",
           "proportion_difference"]

PROBS = (0.05, 0.25, 0.5, 0.75, 0.95)
"""Quantile levels of the ceiling compared."""

BOOTSTRAP_LIMIT = 1 << 16
"""Largest sample (per pressure) whose quantiles are bootstrapped; larger ones, or samples known
only as a sketch, get order-statistic intervals."""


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
        exactly and have at most :data:`BOOTSTRAP_LIMIT` values, else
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
    probs = [float(p) for p in probs]
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    xa = None if a is None else np.sort(check_values(a, "first sample"))
    xb = None if b is None else np.sort(check_values(b, "second sample"))
    exact = xa is not None and xb is not None
    if method == "auto":
        method = ("bootstrap" if exact and max(xa.size, xb.size) <= BOOTSTRAP_LIMIT
                  else "order-statistic")
    if method == "bootstrap" and not exact:
        raise SfuqError("a bootstrap of the difference needs both samples")

    def estimate(x, sketch):
        return sorted_quantile(x, probs) if x is not None else sketch(probs, conf_level)[0]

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
                boot[start:start + k] = (sorted_quantile(xb[ib], probs)
                                         - sorted_quantile(xa[ia], probs))
        alpha = 1.0 - conf_level
        with np.errstate(invalid="ignore"):  # NaN (both censored in a resample): undefined
            low = np.quantile(boot, alpha / 2, axis=0)
            high = np.quantile(boot, 1 - alpha / 2, axis=0)
        label = f"percentile bootstrap of the difference, {int(n_boot)} resamples"
    elif method == "order-statistic":
        level = 1.0 - (1.0 - conf_level) / 2.0

        def limits(x, sketch):
            if x is not None:
                return order_statistic_limits(x, probs, level)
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
    pa = binomial_proportion(k_a, n_a, conf_level=conf_level)
    pb = binomial_proportion(k_b, n_b, conf_level=conf_level)
    a, b = float(pa["p"]), float(pb["p"])
    d, low, high = mover_difference(a, float(pa["low"]), float(pa["high"]), b, float(pb["low"]),
                                    float(pb["high"]))
    return {"a": a, "b": b, "difference": d,
            "se": math.sqrt(float(pa["se"]) ** 2 + float(pb["se"]) ** 2),
            "low": max(-1.0, low), "high": min(1.0, high)}
