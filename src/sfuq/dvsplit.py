"""The optimal delta-v split: the budget model with the stages sharing the budget so as to
minimize the launch mass (docs/model.md, "The optimal delta-v split").

The paper splits the budget equally across the stages (Eq. mwet, ``dv_split = "equal"``, the
default of :func:`sfuq.model.solve`). Under ``dv_split = "optimal"`` every n-stage vehicle takes
the split that minimizes its launch mass, found by Lagrange multipliers: every stage with a
share of the budget has 1 - eps E_k = s / c_k for one s > 0 (c_k = Isp_k g0, E_k its mass
ratio), so the upper (LH2/LOX) stages, with the higher specific impulse, burn more of it. With
one specific impulse in every stage the optimal split is the equal one. Everything else (the
budget, the drag fixed point, the stage-count rule, engines, constraints, the geophysical
screen) is the budget model's; :func:`solve_optimal` and :func:`ceiling_optimal` return what
:func:`sfuq.model.solve` and :func:`sfuq.envelope.ceiling` return.
At the paper's values the ceiling moves from 11.58 to 12.61 Earth masses at 1 bar (the
examples of docs/model.md run as tests).
"""

from __future__ import annotations

import numpy as np

from . import _dvsplit
from .constants import G0
from .envelope import CEILING_TOL, MASS_SEARCH_RANGE, Ceiling, ceiling_with
from .errors import DomainError
from .geophysics import geophysics_plausible
from .model import Params, Solution, solve_with
from .params import NOMINAL

__all__ = ["DV_SPLITS", "check_dv_split", "optimal_split", "stage_wet_masses", "solve_optimal",
           "ceiling_optimal"]

DV_SPLITS: tuple[str, ...] = ("equal", "optimal")
"""How the stages share the delta-v budget: equally (the paper's Eq. mwet, the default) or so as
to minimize the launch mass."""


def check_dv_split(dv_split: str) -> bool:
    """Whether a split is ``optimal`` (else ``equal``), refusing any other.

    Raises
    ------
    sfuq.errors.DomainError
        If ``dv_split`` is not in :data:`DV_SPLITS`.
    """
    if dv_split not in DV_SPLITS:
        raise DomainError(f"dv_split must be one of {DV_SPLITS}, got {dv_split!r}")
    return dv_split == "optimal"


def optimal_split(delta_v, stages, structural_fraction=NOMINAL.structural_fraction,
                  isp_upper=NOMINAL.isp_upper, isp_lower=NOMINAL.isp_lower,
                  payload_mass=NOMINAL.payload_mass):
    """The lightest n-stage vehicle for a fixed total delta-v, and its split.

    Parameters
    ----------
    delta_v : array_like
        Total delta-v [m s^-1].
    stages : array_like of int
        Stage count n >= 1.
    structural_fraction : array_like
        eps [-], in (0, 1).
    isp_upper, isp_lower : array_like
        Specific impulses of the top two stages and of stages 3..n [s]
        (:func:`sfuq.staging.stage_isp`).
    payload_mass : array_like
        [kg].

    Returns
    -------
    m0, m1 : ndarray
        Launch mass and wet mass of the bottom stage with a share of the budget [kg]; ``inf``
        where no split can be built.
    dv_upper, dv_lower : ndarray
        Delta-v of each upper and of each lower stage [m s^-1] (``dv_lower`` NaN for n <= 2);
        2 dv_upper + (n - 2) dv_lower = delta_v. NaN where no split can be built.
    """
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (
        delta_v, stages, structural_fraction, isp_upper, isp_lower, payload_mass)))
    shape = arrays[0].shape
    flat = [a.ravel() for a in arrays]
    out = np.full((4, flat[0].size), np.nan)
    for j in range(flat[0].size):
        dv, n, eps, isp_u, isp_l, pay = (float(a[j]) for a in flat)
        if not (n >= 1 and float(n).is_integer() and 0.0 < eps < 1.0):
            raise DomainError(f"optimal_split: need an integer stage count >= 1 and a structural "
                              f"fraction in (0, 1), got stages={n!r}, structural_fraction={eps!r}")
        cu, cl = isp_u * G0, isp_l * G0
        ok, lm0, share, _s, yu, yl = _dvsplit.split_terms(dv, int(n), eps, cu, cl,
                                                          float(np.log(pay)), 0.0)
        if not ok:
            out[0, j] = out[1, j] = np.inf
            continue
        m0 = float(np.exp(lm0))
        out[:, j] = (m0, m0 * share, yu * cu, yl * cl)
    return tuple(out[i].reshape(shape) for i in range(4))


def stage_wet_masses(delta_v, stages, structural_fraction=NOMINAL.structural_fraction,
                     isp_upper=NOMINAL.isp_upper, isp_lower=NOMINAL.isp_lower,
                     payload_mass=NOMINAL.payload_mass):
    """Delta-v and wet mass of each stage of one vehicle with the optimal split, top (k = 1)
    first: ([m s^-1], [kg]) lists, as :func:`sfuq.staging.stage_wet_masses` for the equal
    split (Eq. mwet from the top down, m_above,1 = m_pay); scalars in, units as in
    :func:`optimal_split`. Empty lists when no split can be built."""
    n = int(stages)
    m0, _m1, du, dl = (float(v) for v in optimal_split(delta_v, n, structural_fraction,
                                                        isp_upper, isp_lower, payload_mass))
    if not np.isfinite(m0):
        return [], []
    eps = float(structural_fraction)
    above = float(payload_mass)
    dvs, wets = [], []
    for k in range(1, n + 1):
        dvi, isp = (du, isp_upper) if k <= 2 else (dl, isp_lower)
        e = float(np.exp(dvi / (float(isp) * G0)))
        wet = above * (e - 1.0) / (1.0 - eps * e)  # Eq. (mwet)
        dvs.append(dvi)
        wets.append(wet)
        above += wet
    return dvs, wets


def _spacefaring(binding_code, planet_mass, beta):
    """Binding "none" and the geophysical screen (the budget kernel decides it in its compiled
    loop; the optimal split's leaves it here): planet mass [Earth masses], beta [-]."""
    return (binding_code == _dvsplit.NONE) & geophysics_plausible(planet_mass, beta)


def solve_optimal(planet_mass, surface_pressure, params: Params | None = None,
                  staging: str = "reliability", planet_radius=None,
                  workers: int | None = None) -> Solution:
    """Optimize the launch vehicle, the delta-v split included, for every planet, pressure and
    parameter set.

    Parameters
    ----------
    planet_mass : array_like
        Planet mass [Earth masses], > 0.
    surface_pressure : array_like
        Surface pressure [bar], >= 0.
    params : Params, optional
        Model parameters (scalars or arrays); the paper's nominal values by default.
    staging : {"reliability", "idealized"}
        Stage-count rule (:data:`sfuq.model.STAGING_RULES`).
    planet_radius : array_like, optional
        A measured planet radius [Earth radii] (None or NaN: R = R_E mu^beta), as in
        :func:`sfuq.model.solve`.
    workers : int, optional
        Threads (default 1; -1: one per core); results do not depend on it.

    Returns
    -------
    sfuq.model.Solution
        The fields, shapes, units and masks of :func:`sfuq.model.solve`'s result; the launch
        masses are those of the optimal split (never above the equal split's at the same
        budget and stage count).

    Raises
    ------
    sfuq.errors.DomainError
        As :func:`sfuq.model.solve`.
    """
    return solve_with(_dvsplit.solve_flat, planet_mass, surface_pressure, params, staging,
                      workers, planet_radius, spacefaring=_spacefaring)


def ceiling_optimal(surface_pressure, params: Params | None = None, staging: str = "reliability",
                    mass_range: tuple[float, float] = MASS_SEARCH_RANGE,
                    tol: float = CEILING_TOL, workers: int | None = None) -> Ceiling:
    """First planet mass at which the optimized vehicle with the optimal split is infeasible.

    Parameters and result as :func:`sfuq.envelope.ceiling` (pressure [bar], ``mass_range`` and
    ``tol`` [Earth masses]); the search follows one tooth of the engine count's sawtooth at a
    time (:func:`sfuq._dvsplit._ceiling_one`).

    Raises
    ------
    sfuq.errors.DomainError
        For a pressure or parameter outside its domain, a bad ``mass_range``, ``tol``,
        ``staging`` or ``workers``.
    """
    return ceiling_with(_dvsplit.ceiling_flat, surface_pressure, params, staging, mass_range,
                        tol, workers)
