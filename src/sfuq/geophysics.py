"""Geophysical screen: mantle Rayleigh and core magnetic Reynolds numbers (paper Sec. 2.2,
Eqs. rayleigh-ucore; docs/model.md "Geophysics", generalized to the mass-radius exponent beta).

Labels: convection "robust" for Ra >= 1e6, "weak" for 1e3 <= Ra < 1e6, "none" below; dynamo
"robust" for Rm >= 100, "weak" for 50 <= Rm < 100, "none" below.

Default parameter values are the nominal ones of :data:`sfuq.params.PARAMETERS`. A power law
evaluated beyond what a double can hold (Ra above about 1.8e308, for masses above about
1e175 Earth masses) is ``inf``, quietly: a number too large to represent, not an error.
"""

from __future__ import annotations

import math

import numpy as np

from .constants import EARTH_RADIUS
from .params import NOMINAL, validate_array

__all__ = [
    "RA_EARTH", "U_CORE_EARTH", "MAGNETIC_DIFFUSIVITY", "MANTLE_DEPTH_EARTH",
    "RA_ROBUST", "RA_ONSET", "RM_ROBUST", "RM_ONSET",
    "RM_EARTH", "LOG_RA_THRESHOLD", "LOG_RM_THRESHOLD",
    "rayleigh_exponent", "rayleigh_number", "core_velocity", "core_radius",
    "magnetic_reynolds_number", "convection_label", "dynamo_label", "geophysics_plausible",
    "dynamo_exponent", "geophysical_floor",
]

RA_EARTH = 7.0e7
"""Earth's mantle Rayleigh number [-] (Eq. rascale)."""
U_CORE_EARTH = 5.0e-4
"""Earth's core convective velocity [m s^-1] (Roberts & Glatzmaier 2000)."""
MAGNETIC_DIFFUSIVITY = 2.0
"""Core magnetic diffusivity eta_mag [m^2 s^-1]."""
MANTLE_DEPTH_EARTH = 2.9e6
"""Earth's mantle thickness d [m]."""
RA_ONSET, RA_ROBUST = 1.0e3, 1.0e6
RM_ONSET, RM_ROBUST = 50.0, 100.0


def rayleigh_exponent(mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Exponent a of Ra = Ra_E mu^a [-]: a = 0.2 + 0.5 + 0.84 + c, c = 0.75 (1 - 2 beta) - 0.175.

    ``c`` is the mantle temperature-contrast exponent (Eq. dT with q_tot ~ M / R^2); at
    beta = 0.27, c = 0.17 and a = 1.71 (Eq. rascale).
    """
    beta = np.asarray(mass_radius_exponent, dtype=float)
    c = 0.75 * (1.0 - 2.0 * beta) - 0.175
    return 0.2 + 0.5 + 0.84 + c


def rayleigh_number(planet_mass, mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Mantle Rayleigh number Ra [-] for planet mass [Earth masses] and beta [-] (Eq. rascale)."""
    mu = np.asarray(planet_mass, dtype=float)
    with np.errstate(over="ignore"):  # inf beyond a double's range (module docstring)
        return RA_EARTH * mu ** rayleigh_exponent(mass_radius_exponent)


def core_velocity(planet_mass, mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Core convective velocity U = U_E mu^((0.5 + 2 beta) / 3) [m s^-1] (Eq. ucore)."""
    mu = np.asarray(planet_mass, dtype=float)
    beta = np.asarray(mass_radius_exponent, dtype=float)
    with np.errstate(over="ignore"):
        return U_CORE_EARTH * mu ** ((0.5 + 2.0 * beta) / 3.0)


def core_radius(planet_mass, mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Core radius R_core = (R_E - 2900 km) mu^beta [m] (Eq. rm)."""
    mu = np.asarray(planet_mass, dtype=float)
    with np.errstate(over="ignore"):
        return ((EARTH_RADIUS - MANTLE_DEPTH_EARTH)
                * mu ** np.asarray(mass_radius_exponent, dtype=float))


def magnetic_reynolds_number(planet_mass, mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Core magnetic Reynolds number Rm = U R_core / eta_mag [-] (Eq. rm)."""
    with np.errstate(over="ignore"):
        return (core_velocity(planet_mass, mass_radius_exponent)
                * core_radius(planet_mass, mass_radius_exponent) / MAGNETIC_DIFFUSIVITY)


def _label(x, onset, robust):
    x = np.asarray(x, dtype=float)
    return np.where(x >= robust, "robust", np.where(x >= onset, "weak", "none"))


def convection_label(rayleigh):
    """"robust" (Ra >= 1e6), "weak" (1e3 <= Ra < 1e6) or "none" for Rayleigh numbers [-]."""
    return _label(rayleigh, RA_ONSET, RA_ROBUST)


def dynamo_label(reynolds):
    """"robust" (Rm >= 100), "weak" (50 <= Rm < 100) or "none" for magnetic Reynolds numbers."""
    return _label(reynolds, RM_ONSET, RM_ROBUST)


RM_EARTH = U_CORE_EARTH * (EARTH_RADIUS - MANTLE_DEPTH_EARTH) / MAGNETIC_DIFFUSIVITY
"""Rm at one Earth mass, U_E R_core,E / eta_mag [-] (Eq. rm)."""
LOG_RA_THRESHOLD = math.log(RA_ROBUST / RA_EARTH)
"""log(1e6 / Ra_E): robust convection needs a log(mu) >= this [-]."""
LOG_RM_THRESHOLD = math.log(RM_ONSET / RM_EARTH)
"""log(50 / Rm_E): an active dynamo needs b log(mu) >= this [-]."""


def geophysics_plausible(planet_mass, mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Whether convection is robust (Ra >= 1e6) and a dynamo active (Rm >= 50) [bool].

    The geophysical half of docs/model.md's "spacefaring" definition. Both numbers are power laws of
    the planet mass [Earth masses], so the tests are taken on log(mu) (one vectorized log per
    element instead of three powers): Ra_E mu^a >= 1e6 and Rm_E mu^b >= 50, with a from
    :func:`rayleigh_exponent` and b = (0.5 + 2 beta)/3 + beta (Eqs. ucore, rm). The compiled
    kernel applies the same tests to every vehicle it solves.
    """
    mu = np.asarray(planet_mass, dtype=float)
    beta = np.asarray(mass_radius_exponent, dtype=float)
    with np.errstate(divide="ignore"):
        log_mu = np.log(mu)
    convects = rayleigh_exponent(beta) * log_mu >= LOG_RA_THRESHOLD
    dynamo = dynamo_exponent(beta) * log_mu >= LOG_RM_THRESHOLD
    return convects & dynamo


def dynamo_exponent(mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Exponent b of Rm = Rm_E mu^b [-]: b = (0.5 + 2 beta)/3 + beta (Eqs. ucore, rm: U grows
    as mu^((0.5 + 2 beta)/3) and R_core as mu^beta); 0.6167 at beta = 0.27."""
    beta = np.asarray(mass_radius_exponent, dtype=float)
    return (0.5 + 2.0 * beta) / 3.0 + beta


def geophysical_floor(mass_radius_exponent=NOMINAL.mass_radius_exponent):
    """Smallest planet mass that passes the geophysical screen [Earth masses].

    Both numbers of the screen are power laws of the planet mass with positive exponents for
    every mass-radius exponent in the parameter's domain (0, 0.5): a = 2.115 - 1.5 beta > 1.36
    and b = 1/6 + 5 beta / 3 > 1/6. The screen :func:`geophysics_plausible` therefore passes
    exactly for mu >= mu_floor with

        mu_floor = max(exp(LOG_RA_THRESHOLD / a), exp(LOG_RM_THRESHOLD / b))

    (Ra = 1e6 and Rm = 50; Eqs. rascale, ucore, rm). At beta = 0.27 the Rayleigh condition binds:
    mu_floor = 0.0834 (Ra = 1e6 there, Rm = 191). The closed form is then moved by at most a
    few units in the last place so that the returned value is the smallest double that
    :func:`geophysics_plausible` accepts: the screen passes at the floor and fails at the
    next smaller double.

    Parameters
    ----------
    mass_radius_exponent : array_like
        beta [-], in (0, 0.5).

    Returns
    -------
    numpy.ndarray
        mu_floor [Earth masses], the shape of ``mass_radius_exponent``.

    Raises
    ------
    ValueError
        If an exponent lies outside (0, 0.5).
    """
    beta = validate_array("mass_radius_exponent", mass_radius_exponent)
    a = rayleigh_exponent(beta)
    b = dynamo_exponent(beta)
    mu = np.maximum(np.exp(LOG_RA_THRESHOLD / a), np.exp(LOG_RM_THRESHOLD / b))
    # rounding of exp, log and the products: a few ulps at most; step to the exact edge
    for _ in range(64):
        fails = ~geophysics_plausible(mu, beta)
        if not fails.any():
            break
        mu = np.where(fails, np.nextafter(mu, np.inf), mu)
    for _ in range(64):
        below = np.nextafter(mu, 0.0)
        passes = geophysics_plausible(below, beta)
        if not passes.any():
            break
        mu = np.where(passes, below, mu)
    return mu
