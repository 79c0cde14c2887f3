"""Mass-radius relations of small planets: the rocky curves and a probabilistic relation.

Two published relations, used by the known-planets run (:mod:`sfuq.runs.planets`) to decide
whether a planet has a solid surface at its radius and to give a radius to a planet that has
none measured. Masses in Earth masses, radii in Earth radii (the catalog's units; the model
converts to SI with M_E and R_E of :mod:`sfuq.constants`).

**Rocky planets**: Zeng, Sasselov & Jacobsen (2016, ApJ 819, 127),

    R = (1.07 - 0.21 CMF) M^(1/3.7),

the radius of a planet of iron core and silicate mantle, core mass fraction CMF, fitted to their
interior models for 1-8 M_E and CMF 0-0.4. CMF = 0 is a
pure-silicate (iron-free) planet, R = 1.07 M^0.2703 (:func:`silicate_radius`), the largest radius
a rock without volatiles can have at that mass; Earth's CMF = 0.325 gives the Earth-like curve
R = 1.0018 M^0.2703 (:func:`earthlike_radius`). Outside 1-8 M_E the power law is extrapolated, as
the catalog's planets need (0.1-20 M_E): below 1 M_E the relation stays close to interior models
(Mars, 0.107 M_E and 0.532 R_E, lies 3% below the Earth-like curve's 0.548 R_E); above 8 M_E the
extrapolation overestimates the rocky radius a little (compression flattens the true curves), so
the screen is, if anything, lenient there: a planet it calls not rocky is not rocky.

**Planets without a measured radius**: Chen & Kipping (2017, ApJ 834, 17, "Forecaster", their
Table 1), a broken power law in log10 R with a normal intrinsic scatter,

    log10 R ~ Normal(C_j + S_j log10 M, sigma_j),

continuous at the transitions: Terran worlds up to 2.04 M_E (C = log10 1.008, S = 0.2790,
sigma = 0.0403 dex), Neptunian worlds up to 0.414 M_J = 131.6 M_E (S = 0.589, sigma = 0.146 dex),
Jovian worlds up to 0.080 M_sun = 26,600 M_E (S = -0.044, sigma = 0.0737 dex). The published
best-fit (posterior mean) parameters are used with the intrinsic scatter only; Forecaster's own
code draws its hyper-parameters from their posterior too, which widens the radius distribution a
little more. Above the hydrogen-burning limit (a star: only a minimum mass seen nearly pole-on
draws such a true mass) the Jovian law is continued; such a radius is never rocky, so the
verdict does not depend on it. Chen & Kipping's calibration sample spans dwarf planets to stars,
so the Terran law holds down to the smallest planets of a catalog.

Functions take plain arrays and broadcast; nothing here knows of catalogs or studies.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtr, ndtri

__all__ = ["ZENG2016_MASS_RANGE", "EARTH_CORE_MASS_FRACTION", "FORECASTER_TRANSITIONS",
           "FORECASTER_SLOPES", "FORECASTER_SCATTER", "FORECASTER_TERRAN_RADIUS",
           "rocky_radius", "silicate_radius", "earthlike_radius", "is_rocky",
           "forecaster_log10_radius", "forecaster_scatter", "forecaster_radius",
           "forecaster_rocky_probability"]

ZENG2016_MASS_RANGE = (1.0, 8.0)
"""Masses [Earth masses] over which Zeng et al. (2016) fitted their rocky relation."""
EARTH_CORE_MASS_FRACTION = 0.325
"""Earth's core mass fraction [-] (Zeng et al. 2016)."""

JUPITER_MASS = 317.83
"""Jupiter's mass [Earth masses], for the Jovian transition of Chen & Kipping (2017)."""
SUN_MASS = 332_946.0
"""The Sun's mass [Earth masses], for the hydrogen-burning limit of Chen & Kipping (2017)."""
FORECASTER_TRANSITIONS = (2.04, 0.414 * JUPITER_MASS, 0.080 * SUN_MASS)
"""Masses [Earth masses] where the Terran, Neptunian and Jovian laws meet (Chen & Kipping 2017,
Table 1: 2.04 M_E, 0.414 M_J, 0.080 M_sun)."""
FORECASTER_SLOPES = (0.2790, 0.589, -0.044)
"""Power-law indices S of the Terran, Neptunian and Jovian laws [-] (Table 1)."""
FORECASTER_SCATTER = (0.0403, 0.146, 0.0737)
"""Intrinsic scatter sigma of log10 R of the three laws [dex] (Table 1)."""
FORECASTER_TERRAN_RADIUS = 1.008
"""The Terran law's radius at 1 Earth mass, 10^C [Earth radii] (Table 1: C = 0.00346)."""


def rocky_radius(mass, core_mass_fraction=EARTH_CORE_MASS_FRACTION) -> np.ndarray:
    """Radius of a rocky planet (iron core, silicate mantle) [Earth radii].

    Parameters
    ----------
    mass : array_like
        Planet mass [Earth masses], > 0.
    core_mass_fraction : array_like
        Iron core mass fraction CMF [-]: 0 (no core) to 0.4 in the fit.

    Returns
    -------
    ndarray
        R = (1.07 - 0.21 CMF) M^(1/3.7) [Earth radii].

    References
    ----------
    Zeng, Sasselov & Jacobsen 2016, ApJ 819, 127; fitted for 1-8 M_E, extrapolated
    outside (see the module docstring).
    """
    m = np.asarray(mass, dtype=float)
    return (1.07 - 0.21 * np.asarray(core_mass_fraction, dtype=float)) * m ** (1.0 / 3.7)


def silicate_radius(mass) -> np.ndarray:
    """Radius of a pure-silicate (iron-free, CMF = 0) planet [Earth radii] of ``mass`` [Earth
    masses]: 1.07 M^(1/3.7), the largest radius of a rock without volatiles."""
    return rocky_radius(mass, 0.0)


def earthlike_radius(mass) -> np.ndarray:
    """Radius of an Earth-like rocky planet (CMF = 0.325) [Earth radii] of ``mass`` [Earth
    masses]: 1.0018 M^(1/3.7)."""
    return rocky_radius(mass, EARTH_CORE_MASS_FRACTION)


def is_rocky(mass, radius) -> np.ndarray:
    """Whether a planet of ``mass`` [Earth masses] and ``radius`` [Earth radii] can be a rock
    without volatiles: radius <= :func:`silicate_radius` (mass). Boolean array; a NaN radius is
    False."""
    r = np.asarray(radius, dtype=float)
    with np.errstate(invalid="ignore"):
        return r <= silicate_radius(mass)


def _regime(log_m: np.ndarray) -> np.ndarray:
    """Index of the Chen & Kipping law (0 Terran, 1 Neptunian, 2 Jovian and beyond)."""
    edges = np.log10(np.asarray(FORECASTER_TRANSITIONS[:2]))
    return np.searchsorted(edges, log_m, side="right")


def forecaster_log10_radius(mass) -> np.ndarray:
    """Mean of log10 R [log10 Earth radii] at ``mass`` [Earth masses] under Chen & Kipping
    (2017): the continuous broken power law of the module docstring."""
    log_m = np.log10(np.asarray(mass, dtype=float))
    s = np.asarray(FORECASTER_SLOPES)
    t = np.log10(np.asarray(FORECASTER_TRANSITIONS[:2]))
    # the law's value at each transition, from the Terran normalization C = log10 1.008
    at = np.empty(3)
    at[0] = np.log10(FORECASTER_TERRAN_RADIUS)
    knots = np.array([0.0, t[0], t[1]])
    at[1] = at[0] + s[0] * (t[0] - 0.0)
    at[2] = at[1] + s[1] * (t[1] - t[0])
    j = _regime(log_m)
    return at[j] + s[j] * (log_m - knots[j])


def forecaster_scatter(mass) -> np.ndarray:
    """Intrinsic scatter of log10 R [dex] at ``mass`` [Earth masses] (Chen & Kipping 2017)."""
    log_m = np.log10(np.asarray(mass, dtype=float))
    return np.asarray(FORECASTER_SCATTER)[_regime(log_m)]


def forecaster_radius(mass, u) -> np.ndarray:
    """Radius [Earth radii] drawn from Chen & Kipping (2017) at ``mass`` [Earth masses].

    Parameters
    ----------
    mass : array_like
        Planet mass [Earth masses], > 0.
    u : array_like
        Uniforms in [0, 1] (clipped into [2^-53, 1 - 2^-53]), broadcast with ``mass``: the
        radius is the u-quantile of the relation's log-normal at that mass.

    Returns
    -------
    ndarray
        R = 10^(mu(M) + sigma(M) Phi^-1(u)) [Earth radii].
    """
    u = np.clip(np.asarray(u, dtype=float), 2.0**-53, 1.0 - 2.0**-53)
    return 10.0 ** (forecaster_log10_radius(mass) + forecaster_scatter(mass) * ndtri(u))


def forecaster_rocky_probability(mass) -> np.ndarray:
    """P(R <= pure-silicate radius | M) [-] under Chen & Kipping (2017) at ``mass`` [Earth
    masses]: Phi((log10 R_silicate(M) - mu(M)) / sigma(M)), the chance that a planet of that
    mass, radius unmeasured, is rocky."""
    z = (np.log10(silicate_radius(mass)) - forecaster_log10_radius(mass)) / \
        forecaster_scatter(mass)
    return ndtr(z)
