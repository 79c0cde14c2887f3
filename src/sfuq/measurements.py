"""Measured planets: a catalog planet's mass and radius drawn from its published errors.

A catalog value with asymmetric errors, ``value +err_plus -err_minus``, is read as a two-piece
(split) normal distribution (John 1982, Commun. Stat. Theory 11, 879; Wallis 2014, Stat. Sci.
29, 106): its mode is the published value, and it is a normal of width err_minus below the mode
and one of width err_plus above, joined with a continuous density,

    f(x) = sqrt(2/pi) / (s_- + s_+) exp(-(x - m)^2 / (2 s^2)),  s = s_- (x < m), s_+ (x >= m).

So P(X < m) = s_- / (s_- + s_+): with unequal errors the median lies on the side of the larger
one, and the published 68% interval is matched only for symmetric errors. The distribution is
truncated to positive values (a mass or a radius is > 0), which matters only for errors of the
order of the value (GJ 667 C c, 3.8 +1.5 -1.2 M_E, has 0.07% of its probability below 0). An
empty error is no measurement error on that side; both empty is an exact value. scipy.stats has
no split normal, so the CDF and its inverse are written here with :func:`scipy.special.ndtr`
and :func:`scipy.special.ndtri`.

Mass and radius are drawn independently: the catalog gives no covariance (the Planetary Systems
Composite Parameters table may even take them from different papers), although a transit fit
correlates them through the stellar radius and mass.

A minimum mass (archive provenance ``Msini``, a radial-velocity planet that does not transit)
becomes the true mass M = m sin i / sin i with an isotropic orbit orientation, cos i uniform on
[0, 1). With no error on m sin i this gives P(M < c) = sqrt(1 - (m sin i / c)^2) for c >= m sin i
(:func:`true_mass_cdf`); the median is 2/sqrt(3) = 1.155 times m sin i and the 95th percentile
3.2 times it. This is the isotropic prior alone: the true-mass posterior also depends on the
planet mass function (Ho & Turner 2011, ApJ 739, 26), and with small planets more common than
large ones it favours sin i near 1 (lower true masses); dynamical stability bounds sin i in some
multi-planet systems. Neither is applied here.

Every sampling function takes points of the unit cube (uniforms in [0, 1], one column per
quantity, :data:`MEASUREMENT_COLUMNS`) instead of a random generator, so that the study engine
draws them with its own samplers (mc, lhs, sobol, saltelli) as extra columns of the sample
matrix; :func:`draw_planet` is the plain Monte Carlo convenience with a SPEC 7 ``rng``.

Composition. The model launches from a solid surface. A planet is flagged as probably volatile-rich
when its published radius exceeds 1.6 Earth radii (Rogers 2015, ApJ 801, 41: most planets larger
than about 1.6 R_E are not rocky) or when it is less dense than an Earth-like rock at one sigma
(:func:`low_density_probability` >= :data:`LOW_DENSITY_PROBABILITY`). The Earth-like radius is
Zeng, Sasselov & Jacobsen (2016, ApJ 819, 127), R = (1.07 - 0.21 CMF) M^(1/3.7) with Earth's
core mass fraction CMF = 0.325 (:func:`earthlike_radius`): R = 1.0018 M^0.2703, within 0.25% of
the model's nominal R = M^0.27 between 0.1 and 10 M_E. Zeng et al. fit 1-8 M_E; below 1 M_E
(Mars, TRAPPIST-1 d and h) the relation is extrapolated. A planet can be less dense than
Earth-like rock without volatiles, if it has less iron: the TRAPPIST-1 planets, 1.5-4.5% larger
than Earth-like rock of their mass with radii measured to 1.2-1.9%, fit either a rock with
21 wt% iron (Earth: 32%) or Earth-like rock with some water (Agol et al. 2021, PSJ 2, 1), and
five of the seven are flagged. The flag does not change any result, it travels with the planet
for the reader: what decides is the composition screen of a ``[planets]`` run, draw by draw
against the pure-silicate radius (:mod:`sfuq.massradius`, :mod:`sfuq.runs.planets`), which a
rock poorer in iron than Earth passes.

The functions that take a ``planet`` take a :class:`sfuq.catalog.Planet` (typed ``Any`` here:
the catalog reads its rows with this module, so this module does not import it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtr, ndtri

from .errors import DomainError
from .massradius import forecaster_radius, rocky_radius
from .sampling import unit_mc

__all__ = [
    "MEASUREMENT_COLUMNS", "RADIUS_RULES", "ROCKY_RADIUS_MAX", "EARTH_CORE_MASS_FRACTION",
    "LOW_DENSITY_PROBABILITY", "Measurement", "split_normal_cdf", "split_normal_ppf",
    "truncated_split_normal_cdf", "truncated_split_normal_ppf", "true_mass", "true_mass_cdf",
    "earthlike_radius", "low_density_probability", "uncertain_columns", "sample_planet",
    "draw_planet",
]

RADIUS_RULES = ("relation", "model")
"""How a planet without a measured radius gets one: drawn from the probabilistic mass-radius
relation of Chen & Kipping (2017) (``relation``), or the model's R = R_E mu^beta (``model``)."""
MEASUREMENT_COLUMNS = ("mass", "radius", "inclination")
"""Unit-cube columns of one planet, in order: the mass draw, the radius draw and cos i."""
ROCKY_RADIUS_MAX = 1.6
"""Radius above which a planet is probably not rocky [Earth radii] (Rogers 2015)."""
EARTH_CORE_MASS_FRACTION = 0.325
"""Earth's core mass fraction [-], for the Earth-like radius of Zeng et al. (2016)."""
LOW_DENSITY_PROBABILITY = float(ndtr(1.0))
"""P(less dense than Earth-like) at which a planet is flagged (0.841, one sigma) [-]."""

_U_LOW = 2.0**-53
_U_HIGH = 1.0 - 2.0**-53
"""Uniforms are clipped into [2^-53, 1 - 2^-53], as the priors do: no infinite quantile."""
_TINY = np.finfo(float).tiny


@dataclass(frozen=True)
class Measurement:
    """A measured positive quantity with asymmetric errors, ``value +err_plus -err_minus``.

    Attributes
    ----------
    value : float
        The published value, the mode of the split normal [unit of the quantity], > 0.
    err_plus, err_minus : float
        Upper and lower one-sigma errors, both >= 0 (err_minus is a magnitude, unlike the
        archive's negative ``err2``) [unit of the quantity]; 0 means no error on that side.

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) for a value that is not finite and > 0, or an error that is not finite
        and >= 0.
    """

    value: float
    err_plus: float = 0.0
    err_minus: float = 0.0

    def __post_init__(self):
        for name, rule in (("value", "finite and > 0"), ("err_plus", "finite and >= 0"),
                           ("err_minus", "finite and >= 0 (a magnitude)")):
            x = getattr(self, name)
            try:
                ok = math.isfinite(x) and (x > 0.0 if name == "value" else x >= 0.0)
            except TypeError:
                ok = False
            if not ok:
                raise DomainError(f"Measurement {name} must be {rule} [unit of the quantity], "
                                  f"got {x!r}")

    @property
    def exact(self) -> bool:
        """No measurement error on either side."""
        return self.err_plus == 0.0 and self.err_minus == 0.0

    def ppf(self, u) -> np.ndarray:
        """Inverse CDF of the positive-truncated split normal at uniforms ``u`` [unit]."""
        return truncated_split_normal_ppf(u, self.value, self.err_minus, self.err_plus)

    def cdf(self, x) -> np.ndarray:
        """CDF of the positive-truncated split normal at ``x`` [unit] (a step if exact)."""
        return truncated_split_normal_cdf(x, self.value, self.err_minus, self.err_plus)


def _phi(x, mode, s):
    """Phi((x - mode) / s) for a side of width s > 0; the step x >= mode for a zero width."""
    if s > 0.0:
        return ndtr((x - mode) / s)
    return (x >= mode).astype(float)


def split_normal_cdf(x, mode, sigma_minus, sigma_plus) -> np.ndarray:
    """CDF of the split normal [-] at ``x`` [unit of the quantity].

    Parameters
    ----------
    x : array_like
        Where to evaluate it [unit of the quantity].
    mode : float
        The published value [unit].
    sigma_minus, sigma_plus : float
        Widths below and above the mode, >= 0 [unit]; both 0 is a point mass at the mode.

    Returns
    -------
    ndarray
        F(x) = 2 s_- / S Phi((x - m)/s_-) below the mode and (s_- - s_+)/S + 2 s_+ / S
        Phi((x - m)/s_+) above it, S = s_- + s_+.
    """
    x = np.asarray(x, dtype=float)
    sm, sp = float(sigma_minus), float(sigma_plus)
    total = sm + sp
    if total == 0.0:
        return (x >= mode).astype(float)
    below = 2.0 * sm / total * _phi(x, mode, sm)
    above = (sm - sp) / total + 2.0 * sp / total * _phi(x, mode, sp)
    return np.where(x < mode, below, above)


def split_normal_ppf(p, mode, sigma_minus, sigma_plus, upper=None) -> np.ndarray:
    """Inverse CDF of the split normal [unit of the quantity] at probabilities ``p`` in [0, 1].

    Below p0 = s_- / S: m + s_- Phi^-1(p S / (2 s_-)); above: m - s_+ Phi^-1((1 - p) S /
    (2 s_+)), S = s_- + s_+ (see :func:`split_normal_cdf`). Both arguments of Phi^-1 lie in
    [0, 1/2], where it is accurate; ``upper``, if given, is 1 - p computed without the rounding
    of 1 - p near 1 (so that the far upper tail stays finite).
    """
    p = np.asarray(p, dtype=float)
    upper = 1.0 - p if upper is None else np.asarray(upper, dtype=float)
    sm, sp = float(sigma_minus), float(sigma_plus)
    total = sm + sp
    if total == 0.0:
        return np.full(np.broadcast(p, upper).shape, float(mode))
    left = p < sm / total
    x = np.full(left.shape, float(mode))
    if sm > 0.0:
        x = np.where(left, mode + sm * ndtri(np.where(left, p, 0.0) * (total / (2.0 * sm))), x)
    if sp > 0.0:
        tail = np.clip(upper * (total / (2.0 * sp)), 0.0, 0.5)
        x = np.where(left, x, mode - sp * ndtri(np.where(left, 0.5, tail)))
    return x


def truncated_split_normal_cdf(x, mode, sigma_minus, sigma_plus) -> np.ndarray:
    """CDF [-] of the split normal truncated to (0, inf): (F(x) - F(0)) / (1 - F(0)) for x > 0."""
    x = np.asarray(x, dtype=float)
    f0 = float(split_normal_cdf(0.0, mode, sigma_minus, sigma_plus))
    g = (split_normal_cdf(x, mode, sigma_minus, sigma_plus) - f0) / (1.0 - f0)
    return np.where(x > 0.0, np.clip(g, 0.0, 1.0), 0.0)


def truncated_split_normal_ppf(u, mode, sigma_minus, sigma_plus) -> np.ndarray:
    """Inverse CDF of the split normal truncated to (0, inf) at uniforms ``u`` [unit].

    ``u`` is clipped into [2^-53, 1 - 2^-53] and mapped to p = F(0) + u (1 - F(0)). A value
    that rounds to 0 or below (possible only for u within about 1e-16 of 0) becomes the
    smallest positive double, so that a mass or a radius stays > 0.
    """
    u = np.clip(np.asarray(u, dtype=float), _U_LOW, _U_HIGH)
    f0 = float(split_normal_cdf(0.0, mode, sigma_minus, sigma_plus))
    x = split_normal_ppf(f0 + u * (1.0 - f0), mode, sigma_minus, sigma_plus,
                         upper=(1.0 - u) * (1.0 - f0))
    return np.where(x > 0.0, x, _TINY)


def true_mass(minimum_mass, u) -> np.ndarray:
    """True mass M = m sin i / sin i [Earth masses] with cos i = ``u`` (uniform: isotropic).

    Parameters
    ----------
    minimum_mass : array_like
        m sin i [Earth masses].
    u : array_like
        cos i, uniforms clipped into [0, 1 - 2^-53] (sin i >= 1.5e-8, so M stays finite).
    """
    cos_i = np.clip(np.asarray(u, dtype=float), 0.0, _U_HIGH)
    return np.asarray(minimum_mass, dtype=float) / np.sqrt((1.0 - cos_i) * (1.0 + cos_i))


def true_mass_cdf(c, minimum_mass) -> np.ndarray:
    """P(M < c) [-] for an exact minimum mass and an isotropic orientation: sqrt(1 - (m/c)^2)
    for c >= m [Earth masses], 0 below."""
    c = np.asarray(c, dtype=float)
    m = float(minimum_mass)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(c > m, np.sqrt(np.clip(1.0 - (m / c) ** 2, 0.0, 1.0)), 0.0)


def earthlike_radius(mass, core_mass_fraction=EARTH_CORE_MASS_FRACTION) -> np.ndarray:
    """Radius of a rocky planet [Earth radii] of ``mass`` [Earth masses].

    Zeng, Sasselov & Jacobsen (2016, ApJ 819, 127): R = (1.07 - 0.21 CMF) M^(1/3.7), fitted for
    1-8 M_E and CMF 0-0.4 and extrapolated outside; CMF = 0.325 (Earth's) by default, 0 for a
    rock with no iron core (the least dense rock of the relation).
    """
    return rocky_radius(mass, core_mass_fraction)


def low_density_probability(mass: Measurement, radius: Measurement, nodes: int = 4096,
                            core_mass_fraction=EARTH_CORE_MASS_FRACTION) -> float:
    """P(R > R_Earth-like(M)) [-]: the probability that the planet is less dense than an
    Earth-like rock, under the same measurement model as the sampling (independent,
    positive-truncated split normals).

    The expectation over M of 1 - F_R(R_Earth-like(M)) is taken on ``nodes`` midpoints of the
    mass quantiles (deterministic; the integrand is smooth, so the error is far below 1e-4).
    """
    u = (np.arange(nodes) + 0.5) / nodes
    m = mass.ppf(u) if not mass.exact else np.full(1, mass.value)
    return float(np.mean(1.0 - radius.cdf(earthlike_radius(m, core_mass_fraction))))


def uncertain_columns(planet: Any, radius_rule: str = "model") -> tuple[str, ...]:
    """The entries of :data:`MEASUREMENT_COLUMNS` that change this planet's draws: "mass" if
    its mass has an error, "radius" if its measured radius has one or if it has none and
    ``radius_rule`` is ``"relation"`` (the radius is drawn from the mass-radius relation's
    scatter), "inclination" if its mass is a minimum mass. The other columns are read but have
    no effect (for a Sobol' group "planet", these are its members)."""
    out = []
    if not planet.mass.exact:
        out.append("mass")
    if planet.radius is not None and not planet.radius.exact:
        out.append("radius")
    elif planet.radius is None and radius_rule == "relation":
        out.append("radius")
    if planet.minimum_mass:
        out.append("inclination")
    return tuple(out)


def sample_planet(planet: Any, unit, radius_rule: str = "model"
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Mass and radius of ``planet`` at points of the unit cube.

    Parameters
    ----------
    planet : sfuq.catalog.Planet
        A catalog planet.
    unit : array_like, shape (n, 3)
        Uniforms in [0, 1], columns :data:`MEASUREMENT_COLUMNS` (mass, radius, cos i); a
        column the planet does not need is ignored.
    radius_rule : {"model", "relation"}
        For a planet without a measured radius: ``"model"``, no radius (NaN: the model's
        R = R_E mu^beta applies); ``"relation"``, a radius drawn at the drawn mass from the
        probabilistic relation of Chen & Kipping (2017,
        :func:`sfuq.massradius.forecaster_radius`) with the radius column as its uniform.

    Returns
    -------
    mass : ndarray, shape (n,)
        Planet mass [Earth masses]: the truncated split normal of the catalog mass, divided by
        sin i for a minimum mass (cos i = the third column).
    radius : ndarray, shape (n,)
        Planet radius [Earth radii]: measured, drawn from the relation, or NaN for a planet
        without a measured radius under ``"model"`` (the model's R = R_E mu^beta applies: pass
        it on as ``planet_radius`` to :func:`sfuq.model.solve`).

    Raises
    ------
    sfuq.errors.DomainError
        (a ValueError) if ``unit`` is not of shape (n, 3) or ``radius_rule`` is unknown.
    """
    if radius_rule not in RADIUS_RULES:
        raise DomainError(f"radius_rule must be one of {', '.join(RADIUS_RULES)}, got "
                          f"{radius_rule!r}")
    unit = np.asarray(unit, dtype=float)
    if unit.ndim != 2 or unit.shape[1] != len(MEASUREMENT_COLUMNS):
        raise DomainError(f"unit: expected unit-cube points of shape (n, "
                          f"{len(MEASUREMENT_COLUMNS)}) (columns "
                          f"{', '.join(MEASUREMENT_COLUMNS)}), got {unit.shape}")
    mass = planet.mass.ppf(unit[:, 0])
    if planet.minimum_mass:
        mass = true_mass(mass, unit[:, 2])
    if planet.radius is None and radius_rule == "relation":
        radius = forecaster_radius(mass, unit[:, 1])
    elif planet.radius is None:
        radius = np.full(unit.shape[0], np.nan)
    else:
        radius = planet.radius.ppf(unit[:, 1])
    return mass, radius


def draw_planet(planet: Any, n: int, rng=None, radius_rule: str = "model"
                ) -> tuple[np.ndarray, np.ndarray]:
    """:func:`sample_planet` at ``n`` plain Monte Carlo points; ``rng`` follows SPEC 7 (None,
    an int, a SeedSequence or a Generator). Returns (mass [Earth masses], radius [Earth radii])."""
    return sample_planet(planet, unit_mc(n, len(MEASUREMENT_COLUMNS), rng), radius_rule)
