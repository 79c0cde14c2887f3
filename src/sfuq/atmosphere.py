"""Isothermal atmosphere and ascent drag (paper Secs. 2.4-2.5; docs/model.md "Drag"). SI inside.

The drag loss of a vertical, constant-acceleration ascent through an exponential atmosphere is

    dv_drag = (rho_s S C_d / m0) sqrt(2 a_net) H^(3/2) K,

with K = integral_0^10 exp(-x) x^(1/2) dx. The paper evaluates K with steps dh = 0.01 H
(:data:`DRAG_INTEGRAL_PAPER`); the closed form is gamma(3/2) P(3/2, 10)
(:data:`DRAG_INTEGRAL_EXACT`). They differ by 0.024%, and the paper's sum is the default because
it reproduces Table 4 to every printed digit (with the closed form, 11571 t and 19140 t at 10 bar
round up by one tonne: both sit within 0.001 t of a rounding edge).

Default parameter values are the nominal ones of :data:`sfuq.params.PARAMETERS`.
"""

from __future__ import annotations

import math

import numpy as np

from .constants import AIR_MOLAR_MASS, BAR, GAS_CONSTANT
from .errors import DomainError
from .params import NOMINAL

__all__ = [
    "DRAG_INTEGRAL_EXACT",
    "DRAG_INTEGRAL_PAPER",
    "DRAG_INTEGRAL_TOP",
    "drag_integral",
    "surface_density",
    "scale_height",
    "tank_frontal_area",
    "drag_loss",
]

DRAG_INTEGRAL_TOP = 10.0
"""Top of the integration in scale heights (density there is below 0.1% of the surface's)."""

DRAG_INTEGRAL_EXACT = (0.5 * math.sqrt(math.pi) * math.erf(math.sqrt(DRAG_INTEGRAL_TOP))
                       - math.sqrt(DRAG_INTEGRAL_TOP) * math.exp(-DRAG_INTEGRAL_TOP))
"""Closed form of integral_0^10 exp(-x) x^(1/2) dx [-]: the lower incomplete gamma function
gamma(3/2, x) = (sqrt(pi) / 2) erf(sqrt(x)) - sqrt(x) exp(-x) at x = 10 (in the standard
library, so that the model does not import scipy)."""


def _paper_sum(step: float = 0.01, top: float = DRAG_INTEGRAL_TOP) -> float:
    # left Riemann sum with dh = 0.01 H, h = 0 .. 10 H (Sec. 2.5, "Ascent integration")
    x = np.arange(int(round(top / step))) * step
    return float(np.sum(np.exp(-x) * np.sqrt(x)) * step)


DRAG_INTEGRAL_PAPER = _paper_sum()
"""The paper's sum of exp(-x) x^(1/2) with dx = 0.01 from 0 to 10 [-]."""


def drag_integral(method: str = "paper") -> float:
    """The dimensionless drag integral K [-] by ``method``: ``"paper"`` (dh = 0.01 H sum) or
    ``"exact"`` (closed form)."""
    if method == "paper":
        return DRAG_INTEGRAL_PAPER
    if method == "exact":
        return DRAG_INTEGRAL_EXACT
    raise DomainError(f"drag integral method must be 'paper' or 'exact', got {method!r}")


def surface_density(surface_pressure, surface_temperature=NOMINAL.surface_temperature):
    """Surface air density rho_s = P mu_air / (R T) [kg m^-3].

    Parameters
    ----------
    surface_pressure : array_like
        Surface pressure [bar].
    surface_temperature : array_like
        Surface temperature [K].
    """
    p = np.asarray(surface_pressure, dtype=float) * BAR
    return p * AIR_MOLAR_MASS / (GAS_CONSTANT * np.asarray(surface_temperature, dtype=float))


def scale_height(surface_gravity, surface_temperature=NOMINAL.surface_temperature):
    """Isothermal scale height H = R T / (mu_air g) [m], Eq. (expatmo).

    Parameters
    ----------
    surface_gravity : array_like
        [m s^-2].
    surface_temperature : array_like
        [K].
    """
    return GAS_CONSTANT * np.asarray(surface_temperature, dtype=float) / (
        AIR_MOLAR_MASS * np.asarray(surface_gravity, dtype=float)
    )


def tank_frontal_area(first_stage_mass, structural_fraction=NOMINAL.structural_fraction,
                      propellant_density=NOMINAL.propellant_density,
                      tank_aspect_ratio=NOMINAL.tank_aspect_ratio):
    """Frontal area of the first-stage propellant tank, a cylinder of height AR d [m^2].

    Parameters
    ----------
    first_stage_mass : array_like
        Wet mass of the bottom stage m1 [kg].
    structural_fraction : array_like
        eps [-]; the propellant is (1 - eps) m1.
    propellant_density : array_like
        [kg m^-3].
    tank_aspect_ratio : array_like
        Height / diameter [-].

    Notes
    -----
    V_t = m1 (1 - eps) / rho_f, d = (4 V_t / (AR pi))^(1/3), S = pi d^2 / 4 (Sec. 2.5).
    """
    vt = np.asarray(first_stage_mass, dtype=float) * (1.0 - np.asarray(structural_fraction)) / (
        np.asarray(propellant_density, dtype=float)
    )
    d = np.cbrt(4.0 * vt / (np.asarray(tank_aspect_ratio, dtype=float) * math.pi))
    return math.pi * d**2 / 4.0


def drag_loss(launch_mass, first_stage_mass, surface_pressure, surface_gravity,
              drag_coefficient=NOMINAL.drag_coefficient, thrust_to_weight=NOMINAL.thrust_to_weight,
              structural_fraction=NOMINAL.structural_fraction,
              surface_temperature=NOMINAL.surface_temperature,
              propellant_density=NOMINAL.propellant_density,
              tank_aspect_ratio=NOMINAL.tank_aspect_ratio, method="paper"):
    """Drag loss of the vertical ascent [m s^-1].

    Parameters
    ----------
    launch_mass : array_like
        Gross lift-off mass m0 [kg]; the mean mass during ascent is m0 / 2 (Eq. adrag).
    first_stage_mass : array_like
        Bottom-stage wet mass m1 [kg] (sets the frontal area).
    surface_pressure : array_like
        [bar].
    surface_gravity : array_like
        [m s^-2].
    drag_coefficient, thrust_to_weight, structural_fraction : array_like
        C_d [-], TWR [-], eps [-].
    surface_temperature : array_like
        [K].
    propellant_density : array_like
        [kg m^-3].
    tank_aspect_ratio : array_like
        [-].
    method : {"paper", "exact"}
        How the height integral is evaluated (see :func:`drag_integral`).

    Notes
    -----
    F_d = rho V^2 S C_d / 2 (Eq. drag), rho = rho_s exp(-h/H) (Eq. expatmo), V = sqrt(2 a_net h),
    a_net = (TWR - 1) g, a_d = 2 F_d / m0 (Eq. adrag); integrating a_d dt = a_d dh / V from 0 to
    10 H gives the expression in the module docstring.
    """
    g = np.asarray(surface_gravity, dtype=float)
    rho_s = surface_density(surface_pressure, surface_temperature)
    h = scale_height(g, surface_temperature)
    s = tank_frontal_area(first_stage_mass, structural_fraction, propellant_density,
                          tank_aspect_ratio)
    a_net = (np.asarray(thrust_to_weight, dtype=float) - 1.0) * g
    k = drag_integral(method)
    return (rho_s * s * np.asarray(drag_coefficient) / np.asarray(launch_mass, dtype=float)
            * np.sqrt(2.0 * a_net) * h**1.5 * k)
