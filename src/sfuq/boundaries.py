"""Envelope boundaries from each sample's crossing masses: exact quantiles with intervals.

Per sample and surface pressure the spacefaring envelope is an interval in planet mass,
``floor <= M < ceiling``: the floor is the smallest mass that passes the geophysical screen
(:func:`sfuq.envelope.floor`, a closed form in the mass-radius exponent) and the ceiling the
first mass at which the optimized vehicle is infeasible (:func:`sfuq.envelope.ceiling`). If every
sample's vehicle is feasible exactly below its ceiling, then

    P(spacefaring at M) = P(floor <= M < ceiling).

On the upper side, where every floor lies below M, this is P(ceiling > M): it falls through a
level p at the (1 - p) quantile of the ceiling. On the lower side, where every ceiling lies above
M, it is P(floor <= M), which rises through p at the p quantile of the floor. So the boundaries
are quantiles of two per-sample numbers, read off the sample without interpolating between grid
masses, and they carry confidence intervals. For independent draws (plain Monte Carlo) these are
the distribution-free order statistics [x_(l), x_(u)] of
:func:`sfuq.spread.order_statistic_interval`, which cover the true quantile with probability at
least ``conf_level`` whatever the distribution (a binomial count of the values below it). The
points of a randomized quasi-Monte Carlo sample are not independent draws; a run of R >= 2
independent replicates (:func:`sfuq.sampling.sample_replicated`) takes its intervals from the
spread of the R replicate quantiles instead (:func:`sfuq.spread.replicate_interval`, Student-t,
centred on the pooled quantile), as the ceiling spread does.

The tables report the largest floor and the smallest ceiling beside the boundaries, so that a
reader sees that the two sides are separated (the reading above is then exact); where they are
not, the quantile misses the crossing of P(floor <= M < ceiling) by at most
P(floor > M) (upper side) or P(ceiling <= M) (lower side).

Censored ceilings (``inf``, feasible up to the search bound) sort above every finite value, as in
:mod:`sfuq.spread`: a boundary or limit that reaches them is reported as ``inf`` (above the
search bound).

:func:`classify_envelope` checks the assumption on a grid of solved vehicles (the map run): each
(sample, cell) whose stored ``spacefaring`` flag disagrees with floor <= M < ceiling is given one
of :data:`ENVELOPE_KINDS`, so that the disagreements the ceiling search allows (its final bracket
of width ``tol``) are told apart from a feasible window above the first crossing and from
anything unexplained.

Planet masses are in Earth masses and pressures in bar, as in the stored tables.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .errors import SfuqError
from .spread import (
    _check_values,
    _order_statistic_limits,
    _sorted_quantile,
    censored_quantile,
    replicate_interval,
)

__all__ = [
    "DEFAULT_LEVELS",
    "ENVELOPE_KINDS",
    "EXPLAINED_KINDS",
    "FLOOR_RTOL",
    "boundary_columns",
    "crossing_quantiles",
    "exact_boundaries",
    "exact_boundaries_from_histograms",
    "replicate_limits",
    "classify_envelope",
]

DEFAULT_LEVELS: tuple[float, ...] = (0.95, 0.5, 0.05)
"""Probability levels of the boundaries [-] (those of :data:`sfuq.maps.DEFAULT_LEVELS`)."""

ENVELOPE_KINDS: tuple[str, ...] = (
    "agree",
    "infeasible_within_tol_below_ceiling",
    "feasible_within_tol_above_ceiling",
    "feasible_window_above_ceiling",
    "at_floor_rounding",
    "unexplained",
)
"""Codes of :func:`classify_envelope`, in code order:

* ``agree``: the stored flag is floor <= M < ceiling;
* ``infeasible_within_tol_below_ceiling``: predicted spacefaring, but the vehicle is infeasible
  at a mass less than ``tol`` below the reported ceiling: the true first crossing lies in the
  search's final bracket, which the reported ceiling closes from above;
* ``feasible_within_tol_above_ceiling``: spacefaring at a mass at most ``tol`` above the
  ceiling (the search's infeasible bracket end and the solver disagree within the bracket);
* ``feasible_window_above_ceiling``: spacefaring more than ``tol`` above the first crossing: the
  engine count's sawtooth has brought the vehicle back under the limits (a window);
* ``at_floor_rounding``: a geophysical disagreement within a relative :data:`FLOOR_RTOL` of the
  floor (the screen's logarithms rounded differently);
* ``unexplained``: anything else, e.g. an infeasible vehicle well below the ceiling.
"""

EXPLAINED_KINDS: tuple[str, ...] = ENVELOPE_KINDS[1:-1]
"""The disagreements that have an explanation (every kind but ``agree`` and ``unexplained``)."""

FLOOR_RTOL = 1.0e-9
"""Relative distance from the floor within which a geophysical disagreement is rounding [-]."""

_PRESSURE = "surface_pressure"


def _check_levels(levels) -> tuple[float, ...]:
    lv = tuple(float(v) for v in levels)
    if not lv or not all(0.0 < v < 1.0 for v in lv):
        raise SfuqError(f"boundary levels must lie in (0, 1), got {list(lv)}")
    return lv


def boundary_columns(levels=DEFAULT_LEVELS) -> list[str]:
    """The boundary columns of :func:`exact_boundaries`, in order (without the pressure, counts
    and separation columns): ``mass_at_<p>`` (upper side), ``lower_mass_at_<p>``, each followed
    by its ``_low`` and ``_high`` limits."""
    out = []
    for side in ("mass_at", "lower_mass_at"):
        for p in _check_levels(levels):
            out += [f"{side}_{p:g}", f"{side}_{p:g}_low", f"{side}_{p:g}_high"]
    return out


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
        statistics [x_(l), x_(u)] of :func:`sfuq.spread.order_statistic_interval` [Earth masses];
        ``inf`` where they fall among the censored values or beyond the sample.
    """
    probs = _check_levels(probs)
    if not 0.0 < conf_level < 1.0:
        raise SfuqError(f"conf_level must lie in (0, 1), got {conf_level!r}")
    x = np.sort(_check_values(values, "crossing masses"))
    est = _sorted_quantile(x, probs)
    low, high = _order_statistic_limits(x, probs, conf_level)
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
        The Student-t interval of :func:`sfuq.spread.replicate_interval`, shifted to centre on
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


def _with_replicates(x, reps, probs, conf_level):
    """(estimate, low, high) of ``x``: order-statistic limits, or replicate limits when
    ``reps`` (the replicate of each value) names two or more replicates."""
    est, low, high = crossing_quantiles(x, probs, conf_level)
    if reps is not None and np.unique(reps).size > 1:
        q_r = np.array([censored_quantile(x[reps == r], probs) for r in np.unique(reps)])
        low, high = replicate_limits(est, q_r, conf_level)
    return est, low, high


def _row(pressure: float, n: int, n_censored: int, levels, upper, lower,
         floor_max: float, ceiling_min: float) -> dict:
    """One table row; ``upper``/``lower``: (estimate, low, high) at the quantile levels
    1 - p and p, or None (lower side unknown: no floors)."""
    row: dict = {_PRESSURE: float(pressure), "n": int(n), "n_censored": int(n_censored)}
    for side, q in (("mass_at", upper), ("lower_mass_at", lower)):
        for i, p in enumerate(levels):
            name = f"{side}_{p:g}"
            if q is None:
                row[name] = row[f"{name}_low"] = row[f"{name}_high"] = math.nan
            else:
                row[name], row[f"{name}_low"], row[f"{name}_high"] = (float(q[0][i]),
                                                                      float(q[1][i]),
                                                                      float(q[2][i]))
    row["floor_max"] = float(floor_max)
    row["ceiling_min"] = float(ceiling_min)
    return row


def _attrs(df: pd.DataFrame, levels, conf_level: float, method: str,
           replicates: int = 1) -> pd.DataFrame:
    df.attrs.update(
        levels=list(levels), conf_level=float(conf_level), method=method,
        replicates=int(replicates),
        interval=(f"Student-t interval from the spread of the quantiles of {replicates} "
                  "independent replicates, centred on the pooled quantile" if replicates > 1
                  else "distribution-free order-statistic (binomial) interval"))
    return df


def exact_boundaries(
    ceilings: pd.DataFrame,
    levels=DEFAULT_LEVELS,
    *,
    conf_level: float = 0.95,
    pressure_col: str = _PRESSURE,
    ceiling_col: str = "ceiling",
    floor_col: str = "floor",
    replicate_col: str = "replicate",
) -> pd.DataFrame:
    """Envelope boundaries per surface pressure from each sample's ceiling and floor.

    Parameters
    ----------
    ceilings : pandas.DataFrame
        The "ceilings" table of a run: ``surface_pressure`` [bar], ``ceiling`` [Earth masses;
        ``inf`` = censored] and, when stored, ``floor`` [Earth masses].
    levels : sequence of float
        Probability levels p in (0, 1).
    conf_level : float
        Coverage of the intervals.
    pressure_col, ceiling_col, floor_col : str
        Column names.
    replicate_col : str
        Column naming each sample's independent replicate (randomized QMC); with two or more
        replicates the limits come from the spread of the replicate quantiles
        (:func:`replicate_limits`) instead of the order statistics.

    Returns
    -------
    pandas.DataFrame
        One row per pressure: ``surface_pressure`` [bar], ``n``, ``n_censored``; for each
        level p, ``mass_at_<p>`` = the (1 - p) quantile of the ceiling (the mass where
        P(spacefaring) falls through p going up in mass) and ``lower_mass_at_<p>`` = the p
        quantile of the floor (where it rises through p), each with ``_low`` and ``_high``
        confidence limits [Earth masses] (NaN on the lower side without floors); ``floor_max``
        and ``ceiling_min`` [Earth masses], the largest floor and the smallest ceiling (the
        separation of the two sides, see the module docstring). Settings in ``attrs``.
    """
    levels = _check_levels(levels)
    for col in (pressure_col, ceiling_col):
        if col not in ceilings.columns:
            raise SfuqError(f"ceilings table: column {col!r} missing (has "
                            f"{list(ceilings.columns)})")
    has_floor = floor_col in ceilings.columns
    n_rep = (int(ceilings[replicate_col].nunique()) if replicate_col in ceilings.columns
             else 1)
    rows = []
    for p, g in ceilings.groupby(pressure_col, sort=True):
        c = _check_values(g[ceiling_col].to_numpy(dtype=float), f"ceiling at {p:g} bar")
        reps = g[replicate_col].to_numpy() if n_rep > 1 else None
        upper = _with_replicates(c, reps, [1.0 - v for v in levels], conf_level)
        lower, fmax = None, math.nan
        if has_floor:
            f = _check_values(g[floor_col].to_numpy(dtype=float), f"floor at {p:g} bar")
            if not np.all(np.isfinite(f) & (f > 0)):
                raise SfuqError(f"floor at {p:g} bar: values must be finite and > 0 [Earth "
                                "masses]")
            lower = _with_replicates(f, reps, list(levels), conf_level)
            fmax = float(f.max())
        rows.append(_row(float(p), c.size, int(np.isposinf(c).sum()), levels, upper, lower,
                         fmax, float(c.min())))
    return _attrs(pd.DataFrame(rows), levels, conf_level,
                  "exact sample quantiles (type 7) of the stored ceilings and floors", n_rep)


def exact_boundaries_from_histograms(
    ceiling_hist,
    floor_hist,
    pressures,
    levels=DEFAULT_LEVELS,
    *,
    conf_level: float = 0.95,
    replicate_hists: tuple | None = None,
) -> pd.DataFrame:
    """:func:`exact_boundaries` from mergeable log-bucket histograms instead of the values.

    Parameters
    ----------
    ceiling_hist : sfuq.sketch.LogHistogram
        Ceilings, one group per pressure [Earth masses; ``inf`` = censored].
    floor_hist : sfuq.sketch.LogHistogram or None
        Floors, one group per pressure [Earth masses] (None: lower side unknown).
    pressures : array_like
        Surface pressure of each group [bar].
    levels, conf_level
        As in :func:`exact_boundaries`.
    replicate_hists : (LogHistogram, LogHistogram or None), optional
        Ceilings and floors per (replicate, pressure), group ``r * len(pressures) + k``: the
        limits then come from the spread of the replicate quantiles (:func:`replicate_limits`).

    Returns
    -------
    pandas.DataFrame
        The columns of :func:`exact_boundaries`; every value (boundaries, limits, floor_max,
        ceiling_min) is within the histograms' relative accuracy ``alpha`` of the exact one on
        the same samples (the order-statistic limits at the same ranks).
    """
    from .spread import order_statistic_interval

    levels = _check_levels(levels)
    pressures = np.asarray(pressures, dtype=float)

    def side(hist, n, est, k: int, probs):
        nk = int(n[k])
        lows, highs = [], []
        for q in probs:
            lo, hi = order_statistic_interval(nk, float(q), conf_level)
            ranks = np.zeros((hist.n_groups, 2), dtype=np.int64)
            ranks[k] = (lo - 1, min(hi, nk) - 1)
            v = hist.rank_value(ranks)[k]
            lows.append(float(v[0]))
            highs.append(float(v[1]) if hi <= nk else math.inf)
        return est[k], np.array(lows), np.array(highs)

    def extreme(hist, k: int, rank: int) -> float:
        ranks = np.zeros((hist.n_groups, 1), dtype=np.int64)
        ranks[k] = rank
        return float(hist.rank_value(ranks)[k, 0])

    n_p = pressures.size
    n_rep = 1
    if replicate_hists is not None:
        n_rep = replicate_hists[0].n_groups // max(n_p, 1)

    def by_replicate(hist, probs):  # (replicate, pressure, level)
        return hist.quantile(probs).reshape(n_rep, n_p, len(probs))

    # every group's quantiles and counts at once, then read per pressure
    up_probs = [1.0 - v for v in levels]
    n_c, q_c = ceiling_hist.n, ceiling_hist.quantile(up_probs)
    if floor_hist is not None:
        n_f, q_f = floor_hist.n, floor_hist.quantile(list(levels))
    if n_rep > 1:
        rq_c = by_replicate(replicate_hists[0], up_probs)
        rq_f = (by_replicate(replicate_hists[1], list(levels))
                if replicate_hists[1] is not None else None)
    rows = []
    for k, p in enumerate(pressures):
        nk = int(n_c[k])
        if nk == 0:
            continue
        upper = side(ceiling_hist, n_c, q_c, k, up_probs)
        if n_rep > 1:
            upper = (upper[0], *replicate_limits(upper[0], rq_c[:, k, :], conf_level))
        lower, fmax = None, math.nan
        if floor_hist is not None and int(n_f[k]):
            lower = side(floor_hist, n_f, q_f, k, list(levels))
            if n_rep > 1 and rq_f is not None:
                lower = (lower[0], *replicate_limits(lower[0], rq_f[:, k, :], conf_level))
            fmax = extreme(floor_hist, k, int(n_f[k]) - 1)
        rows.append(_row(float(p), nk, int(ceiling_hist.n_inf[k]), levels, upper, lower, fmax,
                         extreme(ceiling_hist, k, 0)))
    return _attrs(pd.DataFrame(rows), levels, conf_level,
                  f"quantiles of log-bucket histograms (relative accuracy "
                  f"{ceiling_hist.alpha:g})", n_rep)


def classify_envelope(planet_mass, spacefaring, feasible, ceiling, floor, tol: float, *,
                      floor_rtol: float = FLOOR_RTOL) -> np.ndarray:
    """Compare solved vehicles with the envelope floor <= M < ceiling of their sample.

    Parameters
    ----------
    planet_mass : array_like
        M [Earth masses].
    spacefaring, feasible : array_like of bool
        The stored flags of the vehicle solved at M.
    ceiling, floor : array_like
        The sample's ceiling at the cell's pressure (``inf`` = censored) and floor [Earth
        masses].
    tol : float
        Width of the ceiling search's final bracket [Earth masses].
    floor_rtol : float
        Relative distance from the floor counted as rounding [-].

    Returns
    -------
    numpy.ndarray of int8
        Codes into :data:`ENVELOPE_KINDS` (0 = agree), broadcast shape of the inputs.
    """
    m, c, f = (np.asarray(v, dtype=float) for v in (planet_mass, ceiling, floor))
    sf = np.asarray(spacefaring, dtype=bool)
    feas = np.asarray(feasible, dtype=bool)
    m, c, f, sf, feas = np.broadcast_arrays(m, c, f, sf, feas)
    geo_pred = m >= f
    feas_pred = m < c
    pred = geo_pred & feas_pred
    near_floor = np.abs(m - f) <= floor_rtol * f
    with np.errstate(invalid="ignore"):
        above = m - c  # > 0 above the ceiling; -inf when censored
    kind = np.zeros(m.shape, dtype=np.int8)
    unexplained = ENVELOPE_KINDS.index("unexplained")
    # spacefaring where the envelope says not: above the ceiling, or below the floor
    extra = sf & ~pred
    geo_bad = extra & ~geo_pred
    kind[geo_bad] = np.where(near_floor[geo_bad], ENVELOPE_KINDS.index("at_floor_rounding"),
                             unexplained)
    over = extra & geo_pred & ~feas_pred
    kind[over] = np.where(above[over] <= tol,
                          ENVELOPE_KINDS.index("feasible_within_tol_above_ceiling"),
                          ENVELOPE_KINDS.index("feasible_window_above_ceiling"))
    # not spacefaring inside the envelope: an infeasible vehicle, or a failed screen
    missing = ~sf & pred
    infeasible = missing & ~feas
    kind[infeasible] = np.where(-above[infeasible] <= tol,
                                ENVELOPE_KINDS.index("infeasible_within_tol_below_ceiling"),
                                unexplained)
    screen = missing & feas
    kind[screen] = np.where(near_floor[screen], ENVELOPE_KINDS.index("at_floor_rounding"),
                            unexplained)
    return kind
