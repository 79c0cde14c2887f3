"""Validation missions at 1 Earth mass (paper Sec. 3, Table 2, Appendix A). SI inside.

Delta-v to a 200 km parking orbit, Eq. (dvpark): dv_park = v_circ + dv_grav + dv_drag; escape-
class missions add the departure burn to characteristic energy C3, Eq. (dvdep). docs/model.md takes
dv_drag from the converged nominal 1 M_E, 1 bar escape vehicle (dv_park = 9.34 km/s). The
paper's own validation numbers (Table 2's 12.6 / 13.0 km/s, Table 3's mass ratios 41 and 49)
come out only with the Shuttle seed of the drag iteration, 118 m/s at 1 bar (dv_park = 9.41
km/s, the paper's "about 9.4"), so both are available: ``drag="converged"`` or ``"seed"``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .constants import EARTH_MASS, EARTH_RADIUS, G
from .engines import turbopump_power
from .errors import DomainError
from .model import solve
from .params import NOMINAL
from .planet import circular_velocity, gravity_loss, surface_gravity
from .reference import DRAG_SEED_PER_BAR

__all__ = [
    "PARKING_ALTITUDE", "MOON_DISTANCE", "MARS_ORBIT_RADIUS", "AU", "MU_SUN", "SATURN_V_TLI_C3",
    "Vehicle", "VEHICLES", "parking_delta_v", "departure_delta_v", "c3_lunar_hohmann",
    "c3_mars_hohmann", "mission_delta_v", "f1_turbopump_power", "F1_PUBLISHED_POWER",
]

PARKING_ALTITUDE = 200.0e3
"""Parking-orbit altitude [m]."""
MOON_DISTANCE = 384_400.0e3
"""Lunar orbit radius [m] (Appendix A)."""
AU = 1.496e11
"""Astronomical unit [m] (Appendix A)."""
MARS_ORBIT_RADIUS = 1.524 * AU
"""Mars heliocentric radius [m] (Appendix A)."""
MU_SUN = 1.327e20
"""Solar gravitational parameter [m^3 s^-2] (Appendix A)."""
SATURN_V_TLI_C3 = -1.4e6
"""Saturn V translunar-injection C3 [m^2 s^-2]. The paper uses the mean flown cutoff from Orloff
(2000) without printing it; Apollo TLI energies lie near -1.4 km^2/s^2 (e.g. Apollo 11: 10.83
km/s at 334 km altitude gives -1.47). Any value in [-1.9, -0.6] km^2/s^2 reproduces Table 2's
12.6 km/s and Table 3's ratio 41 with the seed drag."""
F1_PUBLISHED_POWER = 45.0e6
"""Published F-1 turbopump power [W] (Stangeland 1992)."""


@dataclass(frozen=True)
class Vehicle:
    """A flown (or designed) vehicle of Table 2.

    Attributes
    ----------
    name, mission : str
    c3 : float or None
        Characteristic energy [m^2 s^-2]; None for LEO-only vehicles.
    launch_mass : float
        Gross lift-off mass [kg].
    payload_mass : float
        [kg].
    delta_v_table : float
        Mission delta-v printed in Table 2 [m s^-1].
    mass_ratio_table : float
        m0 / m_f printed in Table 2 [-].
    """

    name: str
    mission: str
    c3: float | None
    launch_mass: float
    payload_mass: float
    delta_v_table: float
    mass_ratio_table: float

    @property
    def mass_ratio(self) -> float:
        """GLOM / payload [-]."""
        return self.launch_mass / self.payload_mass


def c3_lunar_hohmann() -> float:
    """C3 of a Hohmann transfer from the parking orbit to the Moon [m^2 s^-2], Eq. (c3moon)."""
    mu = G * EARTH_MASS
    r_park = EARTH_RADIUS + PARKING_ALTITUDE
    a = 0.5 * (r_park + MOON_DISTANCE)
    v_inj = math.sqrt(mu * (2.0 / r_park - 1.0 / a))
    return v_inj**2 - 2.0 * mu / r_park


def c3_mars_hohmann() -> float:
    """C3 of a heliocentric Hohmann transfer from Earth to Mars [m^2 s^-2], Eq. (c3mars)."""
    a = 0.5 * (AU + MARS_ORBIT_RADIUS)
    v_dep = math.sqrt(MU_SUN * (2.0 / AU - 1.0 / a))
    v_inf = v_dep - math.sqrt(MU_SUN / AU)
    return v_inf**2


VEHICLES: tuple[Vehicle, ...] = (
    Vehicle("Saturn V", "TLI", SATURN_V_TLI_C3, 2936e3, 49_800.0, 12.6e3, 59.0),
    Vehicle("Falcon Heavy (exp.)", "Mars transfer", c3_mars_hohmann(), 1421e3, 16_800.0, 13.0e3,
            84.6),
    Vehicle("SLS Block 1", "TLI", c3_lunar_hohmann(), 2608e3, 27_000.0, 12.5e3, 96.6),
    Vehicle("Atlas V 551", "Escape (C3=0)", 0.0, 587e3, 6330.0, 12.6e3, 92.7),
    Vehicle("N1 (1964)", "LEO (design)", None, 2750e3, 95_000.0, 9.4e3, 28.9),
    Vehicle("Electron", "LEO", None, 13e3, 300.0, 9.4e3, 43.3),
)
"""Table 2 of the paper (GLOM, payload, printed delta-v and mass ratio)."""


def _nominal_drag(drag: str) -> float:
    if drag == "seed":
        return DRAG_SEED_PER_BAR * 1.0
    if drag == "converged":
        return float(solve(1.0, 1.0).drag_loss)
    raise DomainError(f"drag must be 'converged' or 'seed', got {drag!r}")


def parking_delta_v(drag: str = "converged",
                    gravity_loss_earth: float = NOMINAL.gravity_loss_earth,
                    thrust_to_weight: float = NOMINAL.thrust_to_weight) -> float:
    """Delta-v from the surface of Earth to the 200 km parking orbit [m s^-1], Eq. (dvpark).

    Parameters
    ----------
    drag : {"converged", "seed"}
        Drag loss of the nominal 1 M_E, 1 bar vehicle (docs/model.md, 9.34 km/s in all) or the
        118 m/s seed (the paper's validation scripts, 9.41 km/s).
    gravity_loss_earth : float
        L_g [m s^-1]; default the nominal of :data:`sfuq.params.PARAMETERS`.
    thrust_to_weight : float
        Liftoff TWR [-] of the gravity loss (:func:`sfuq.planet.gravity_loss`); default the
        nominal. The drag term is the nominal vehicle's whatever the TWR.
    """
    r_park = EARTH_RADIUS + PARKING_ALTITUDE
    v_circ = float(circular_velocity(1.0, r_park))
    g = float(surface_gravity(1.0))
    dv_grav = float(gravity_loss(g, thrust_to_weight, gravity_loss_earth))  # Eq. (dvbudget)
    return v_circ + dv_grav + _nominal_drag(drag)


def departure_delta_v(c3: float) -> float:
    """Prograde burn [m s^-1] from the parking orbit to characteristic energy c3 [m^2 s^-2],
    Eq. (dvdep)."""
    mu = G * EARTH_MASS
    r_park = EARTH_RADIUS + PARKING_ALTITUDE
    return math.sqrt(2.0 * mu / r_park + c3) - float(circular_velocity(1.0, r_park))


def mission_delta_v(vehicle: Vehicle, drag: str = "converged") -> float:
    """Mission delta-v of a Table 2 vehicle [m s^-1]: dv_park, plus dv_dep where C3 is given."""
    dv = parking_delta_v(drag)
    if vehicle.c3 is not None:
        dv += departure_delta_v(vehicle.c3)
    return dv


def f1_turbopump_power(engine_mass_flow: float = NOMINAL.engine_mass_flow,
                       pump_pressure_rise: float = NOMINAL.reference_pump_pressure_rise,
                       pump_efficiency: float = NOMINAL.pump_efficiency,
                       propellant_density: float = NOMINAL.propellant_density) -> float:
    """Turbopump power of the model's F-1 reference engine [W], Eq. (turbo) (37.1 MW).

    ``engine_mass_flow`` [kg s^-1], ``pump_pressure_rise`` [bar] (default the F-1's reference
    pump pressure rise), ``pump_efficiency`` [-], ``propellant_density`` [kg m^-3]; defaults
    are the nominal values of :data:`sfuq.params.PARAMETERS`.
    """
    return float(turbopump_power(engine_mass_flow, pump_pressure_rise, pump_efficiency,
                                 propellant_density))
