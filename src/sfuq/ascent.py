"""The integrated ascent: a second vehicle model beside the paper's loss budget (docs/ascent.md).

The budget model (:func:`sfuq.model.solve`) prices the ascent with two closed forms: a gravity
loss scaled from Earth's 1500 m/s and the drag of a vertical, constant-acceleration rise. Here
the vehicle the optimizer sized is flown instead, and its losses come from the flight:

- a point mass over a spherical planet of the model's radius and gravity (inverse-square),
  non-rotating by default, or turning with an equatorial surface speed ``rotation_speed`` (an
  eastward launch from the equator, the air turning with the planet);
- the same isothermal atmosphere, rho = rho_s exp(-h / H), and drag law,
  F_d = rho w^2 S C_d / 2 on the air-relative speed w, with the first-stage tank's frontal area
  S of the budget model, on the vehicle's actual mass;
- the stages the optimizer sized (equal delta-v split, Eq. mwet, or with ``dv_split =
  "optimal"`` the split of least launch mass, :mod:`sfuq.dvsplit`): stage k burns at constant
  thrust TWR m_ign,k g (each stage lights at the thrust-to-weight ratio of the lift-off), with
  its own specific impulse, and drops its structure eps m_wet,k when its propellant is gone;
- steering: a vertical rise until the air-relative speed reaches ``kick_speed``, a pitch-over
  at a fixed thrust angle ``kick_angle`` from the vertical (prograde) until the air-relative
  velocity has turned as far, then a gravity turn (thrust along the air-relative velocity); a
  kick under which the vehicle falls back (to the surface, or descending below 10 scale
  heights) is halved, up to four times, then the ascent is flown vertically;
- integrated (RK4, :data:`STEPS` steps in the first stage, an eighth as many, at least 6, in each
  stage above) until the specific orbital energy E = v^2/2 - G M / r reaches zero: escape.

The losses are the terms of d|v|/dt along the inertial velocity: drag
integral (D/m) cos(angle(D, -v)) dt, steering integral (T/m)(1 - cos(angle(T, v))) dt, and
gravity the rest of the delta-v burned up to escape,

    dv_burned = v_esc - v_rot + dv_grav + dv_drag + dv_steer,

so that a vehicle with infinite thrust and no air has no losses and burns v_esc - v_rot. The
delta-v budget B is the fixed point B = F(B), F(B) the delta-v the vehicle sized for B burns
up to escape: the vehicle carries just enough propellant to escape. It is found by a secant
iteration from the budget model's delta-v, the stage count chosen at every iterate by the same
rule (reliability or idealized) as the budget model.

Everything inside is SI; planet mass in Earth masses, surface pressure in bar, a measured
radius in Earth radii at this edge, as in :func:`sfuq.model.solve`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd

from . import _ascent
from .atmosphere import scale_height, surface_density
from .constants import EARTH_MASS, G
from .conventions import BINDING_NAMES
from .dvsplit import check_dv_split, solve_optimal
from .errors import DomainError
from .model import Params, check_staging, run_parallel, solve, validate_radius
from .planet import radius as planet_radius_of

__all__ = ["ASCENT_MODELS", "STEPS", "KICK_SPEED", "KICK_ANGLE", "AscentOptions",
           "IntegratedSolution", "solve_integrated", "fly", "ceiling_integrated"]

ASCENT_MODELS: tuple[str, ...] = ("budget", "integrated")
"""The ascent models: the paper's loss budget (the default) and this module's integration."""

STEPS = 32
"""RK4 steps of the first stage (the stages above take STEPS // 8, at least 6). The budget at
1 Earth mass and 1 bar is within 3 m/s of a 256-step integration (tested)."""
KICK_SPEED = 50.0
"""Air-relative speed at which the vertical rise ends and the pitch-over starts [m s^-1]."""
KICK_ANGLE = 1.0
"""Pitch kick: the thrust angle from the vertical during the pitch-over [degrees]."""

INPUTS = ("planet_mass", "planet_radius", "surface_pressure", "structural_fraction",
          "isp_upper", "isp_lower", "drag_coefficient", "stage_reliability", "thrust_to_weight",
          "pump_pressure_rise", "mass_radius_exponent", "payload_mass", "surface_temperature",
          "propellant_density", "tank_aspect_ratio", "engine_mass_flow",
          "reference_pump_pressure_rise", "max_engines", "max_launch_mass", "max_stages",
          "seed_budget")
"""Rows of the compiled driver's input table (:func:`sfuq._ascent.solve_many`)."""

OUTPUTS = ("delta_v", "escape_velocity", "rotation_speed", "stages", "gravity_loss",
           "drag_loss", "steering_loss", "launch_mass", "first_stage_mass", "engine_demand",
           "engines", "binding_code", "flight_time", "gravity_loss_integral", "iterations",
           "converged", "kick_angle")
"""Rows of the compiled driver's output table, the fields of :class:`IntegratedSolution`."""


@dataclass(frozen=True)
class AscentOptions:
    """How the integrated ascent flies (not uncertain parameters: choices of the steering law).

    Attributes
    ----------
    kick_speed : float
        Air-relative speed ending the vertical rise [m s^-1], >= 0.
    kick_angle : float
        Thrust angle from the vertical in the pitch-over [degrees], in [0, 90); 0 keeps the
        whole ascent vertical.
    rotation_speed : float
        Eastward speed of the launch site, an equatorial site of a rotating planet [m s^-1],
        >= 0 (0: non-rotating, the budget model's assumption).
    steps : int
        RK4 steps of the first stage, >= 4 (the stages above take steps // 8, at least 6).
    """

    kick_speed: float = KICK_SPEED
    kick_angle: float = KICK_ANGLE
    rotation_speed: float = 0.0
    steps: int = STEPS

    def __post_init__(self):
        checks = (("kick_speed", self.kick_speed, lambda v: 0.0 <= v < math.inf, "[0, inf)"),
                  ("kick_angle", self.kick_angle, lambda v: 0.0 <= v < 90.0, "[0, 90)"),
                  ("rotation_speed", self.rotation_speed, lambda v: 0.0 <= v < math.inf,
                   "[0, inf)"),
                  ("steps", self.steps, lambda v: v >= 4 and float(v).is_integer(),
                   "an integer >= 4"))
        for name, value, ok, allowed in checks:
            try:
                good = bool(ok(float(value)))
            except (TypeError, ValueError):
                good = False
            if not good:
                raise DomainError(f"ascent option {name} must be in {allowed}, got {value!r}")


@dataclass(frozen=True)
class IntegratedSolution:
    """Vehicles under the integrated ascent; arrays of the broadcast shape.

    Attributes
    ----------
    delta_v : ndarray
        The budget B at which the sized vehicle just reaches escape [m s^-1].
    escape_velocity : ndarray
        Surface escape speed [m s^-1].
    rotation_speed : ndarray
        The launch site's eastward speed credited [m s^-1].
    stages : ndarray of int
        Stage count n* (0: no vehicle can be built).
    gravity_loss, drag_loss, steering_loss : ndarray
        The losses of the flight [m s^-1]: delta_v = escape_velocity - rotation_speed +
        gravity_loss + drag_loss + steering_loss.
    launch_mass, first_stage_mass : ndarray
        m0 and m1 [kg].
    engine_demand : ndarray
        P_tot / P_eng [-] (Eqs. mdot, neng).
    engines : ndarray of int
        ceil(engine_demand).
    binding_code : ndarray of int8
        As :attr:`sfuq.model.Solution.binding_code`.
    flight_time : ndarray
        Lift-off to escape [s].
    gravity_loss_integral : ndarray
        The gravity loss from its own integral, v_f - v_esc + integral g cos(angle(r, v)) dt
        [m s^-1]: equal to ``gravity_loss`` up to the integration error.
    iterations : ndarray of int
        Passes of the budget fixed point.
    converged : ndarray of bool
        The fixed point converged with the stage count free; False where the count flipped
        between two values and each was settled with its count held (the lower expected mass
        kept).
    kick_angle : ndarray
        The pitch kick flown [degrees]: the option's, halved while the vehicle fell back to the
        ground (up to :data:`sfuq._ascent.KICK_HALVINGS` times, then 0: a vertical ascent).
    staging : str
    options : AscentOptions
    dv_split : str
        How the stages share the budget (:data:`sfuq.dvsplit.DV_SPLITS`).
    """

    delta_v: np.ndarray
    escape_velocity: np.ndarray
    rotation_speed: np.ndarray
    stages: np.ndarray
    gravity_loss: np.ndarray
    drag_loss: np.ndarray
    steering_loss: np.ndarray
    launch_mass: np.ndarray
    first_stage_mass: np.ndarray
    engine_demand: np.ndarray
    engines: np.ndarray
    binding_code: np.ndarray
    flight_time: np.ndarray
    gravity_loss_integral: np.ndarray
    iterations: np.ndarray
    converged: np.ndarray
    kick_angle: np.ndarray
    staging: str = "reliability"
    options: AscentOptions = AscentOptions()
    dv_split: str = "equal"

    @property
    def feasible(self) -> np.ndarray:
        """A vehicle exists and passes every constraint [bool]."""
        return self.binding_code == 0

    @property
    def binding(self) -> np.ndarray:
        """Name of the failing constraint (:data:`sfuq.conventions.BINDING_NAMES`)."""
        return np.asarray(np.asarray(BINDING_NAMES, dtype=object)[self.binding_code])

    def to_frame(self) -> pd.DataFrame:
        """One row per vehicle (C order), one column per output, in the attributes' units."""
        cols = {f.name: np.ravel(getattr(self, f.name)) for f in fields(self)
                if f.name not in ("staging", "options", "dv_split")}
        cols["binding"] = np.ravel(self.binding)
        return pd.DataFrame(cols)


def _table(planet_mass, surface_pressure, params: Params, planet_radius, seed):
    # validated by the budget model's solve before
    arrays = {"planet_mass": np.asarray(planet_mass, dtype=float),
              "surface_pressure": np.asarray(surface_pressure, dtype=float),
              "planet_radius": validate_radius(planet_radius),
              "seed_budget": np.asarray(seed, dtype=float)}
    for name in INPUTS:
        if name not in arrays:
            arrays[name] = np.asarray(getattr(params, name), dtype=float)
    shape = np.broadcast_shapes(*(a.shape for a in arrays.values()))
    cols = np.empty((len(INPUTS), int(np.prod(shape, dtype=np.int64))))
    for i, name in enumerate(INPUTS):
        cols[i] = np.broadcast_to(arrays[name], shape).ravel()
    return cols, shape


def solve_integrated(planet_mass, surface_pressure, params: Params | None = None,
                     staging: str = "reliability", options: AscentOptions | None = None,
                     planet_radius=None, workers: int | None = None,
                     _uniform_gravity: bool = False, dv_split: str = "equal"
                     ) -> IntegratedSolution:
    """Optimize the launch vehicle with the integrated ascent for every planet and parameter set.

    Parameters
    ----------
    planet_mass, surface_pressure, params, staging, planet_radius, workers
        As in :func:`sfuq.model.solve` ([Earth masses], [bar], [Earth radii]).
    options : AscentOptions, optional
        The steering law, rotation and step count (defaults: :data:`KICK_SPEED`,
        :data:`KICK_ANGLE`, no rotation, :data:`STEPS`).
    dv_split : {"equal", "optimal"}
        How the stages share the budget: the paper's equal split (Eq. mwet) or the split of
        least launch mass (:mod:`sfuq.dvsplit`), for the vehicle flown and the seed alike.

    Returns
    -------
    IntegratedSolution

    Raises
    ------
    sfuq.errors.DomainError
        For an input outside its domain (as :func:`sfuq.model.solve`), a bad option or
        ``dv_split``.

    Notes
    -----
    The budget model's solution (with the same split) seeds the fixed point (its delta-v);
    where it has no vehicle the seed is the escape speed. The budget model's parameter
    ``gravity_loss_earth`` is not used: the gravity loss comes from the flight.
    """
    params = Params() if params is None else params
    options = AscentOptions() if options is None else options
    reliability = check_staging(staging)
    optimal = check_dv_split(dv_split)
    seeder = solve_optimal if optimal else solve
    budget = seeder(planet_mass, surface_pressure, params, staging=staging,
                    planet_radius=planet_radius, workers=workers)
    seed = np.where(budget.buildable, np.ma.getdata(budget.delta_v), 0.0)
    cols, shape = _table(planet_mass, surface_pressure, params, planet_radius, seed)
    size = cols.shape[1]
    out = np.empty((len(OUTPUTS), size))
    run_parallel(lambda a, b: _ascent.solve_many(
        cols, reliability, float(options.rotation_speed), float(options.kick_speed),
        math.radians(float(options.kick_angle)), int(options.steps), bool(_uniform_gravity),
        optimal, a, b, out), size, workers)
    res = {name: out[i].reshape(shape) for i, name in enumerate(OUTPUTS)}
    for name in ("stages", "engines", "iterations"):
        res[name] = np.where(np.isfinite(res[name]), res[name], -1).astype(np.int64)
    res["binding_code"] = res["binding_code"].astype(np.int8)
    res["converged"] = res["converged"] > 0.5
    res["kick_angle"] = np.degrees(res["kick_angle"])
    return IntegratedSolution(staging=staging, options=options, dv_split=dv_split, **res)


def fly(planet_mass, surface_pressure, delta_v, stages, params: Params | None = None,
        options: AscentOptions | None = None, planet_radius=None,
        uniform_gravity: bool = False, dv_split: str = "equal") -> dict:
    """Fly one vehicle sized for a given budget and stage count, without the fixed point.

    Parameters
    ----------
    planet_mass : float
        [Earth masses].
    surface_pressure : float
        [bar].
    delta_v : float
        The budget the vehicle is sized for (Eq. mwet, split by ``dv_split``) [m s^-1].
    stages : int
        Stage count.
    params : Params, optional
        Scalar parameters.
    options : AscentOptions, optional
    planet_radius : float, optional
        [Earth radii].
    uniform_gravity : bool
        Replace the inverse-square gravity by the surface gravity everywhere (for tests against
        the closed forms of a flat-Earth ascent).
    dv_split : {"equal", "optimal"}
        How the stages share ``delta_v``.

    Returns
    -------
    dict
        ``outcome`` ("escaped", "burnout" or "crashed"), ``burned`` (delta-v burned up to the
        end [m s^-1]), ``required`` (F(B): burned at escape, or B plus the impulsive burn still
        needed at burnout [m s^-1]), ``gravity_integral``, ``drag_loss``, ``steering_loss`` (the
        accumulators [m s^-1]), ``final_speed`` [m s^-1], ``flight_time`` [s], ``launch_mass``,
        ``first_stage_mass`` [kg], and the planet's ``escape_velocity`` [m s^-1],
        ``surface_gravity`` [m s^-2], ``scale_height`` [m].
    """
    params = Params() if params is None else params
    options = AscentOptions() if options is None else options
    optimal = check_dv_split(dv_split)
    p = {name: float(np.asarray(getattr(params, name))) for name in Params.names()}
    mu = float(planet_mass)
    r = float(planet_radius_of(mu, p["mass_radius_exponent"], planet_radius))
    gm = G * mu * EARTH_MASS
    g = gm / r**2
    h = float(scale_height(g, p["surface_temperature"]))
    rho_s = float(surface_density(surface_pressure, p["surface_temperature"]))
    table = np.empty((_ascent.N_STAGE_ROWS, max(int(stages), _ascent.LAST_SIZE)))
    f, code, burned, lg, ld, ls, vf, rf, tf, m0, m1 = _ascent.flight(
        float(delta_v), int(stages), p["structural_fraction"], p["isp_upper"], p["isp_lower"],
        p["payload_mass"], p["thrust_to_weight"], g, gm, r, g if uniform_gravity else 0.0, rho_s,
        h, p["drag_coefficient"], p["propellant_density"], p["tank_aspect_ratio"],
        float(options.rotation_speed) / r, float(options.kick_speed),
        math.radians(float(options.kick_angle)), int(options.steps), optimal, table)
    if code < 0:
        raise DomainError(f"a {int(stages)}-stage vehicle cannot be built for a delta-v of "
                          f"{float(delta_v):g} m/s")
    return dict(outcome=("escaped", "burnout", "crashed")[code], burned=burned, required=f,
                gravity_integral=lg, drag_loss=ld, steering_loss=ls, final_speed=vf,
                final_radius=rf,
                flight_time=tf, launch_mass=m0, first_stage_mass=m1,
                escape_velocity=math.sqrt(2.0 * gm / r), surface_gravity=g, scale_height=h)


def ceiling_integrated(surface_pressure, params: Params | None = None,
                       staging: str = "reliability", options: AscentOptions | None = None,
                       mass_range=(0.1, 100.0), step: float = 0.05, tol: float = 1e-3,
                       workers: int | None = None, dv_split: str = "equal") -> float:
    """The first planet mass at which the integrated-ascent vehicle is infeasible [Earth masses].

    A scan of the mass range with ``step``, then bisection of the first infeasible step to
    ``tol``: an infeasible window narrower than ``step`` below it would be missed (the engine
    count's sawtooth teeth are about 3% of the mass wide, above the default step from 1.7
    Earth masses up). ``inf`` when feasible over the whole range; the lower bound when
    infeasible there.

    Parameters
    ----------
    surface_pressure : float
        [bar].
    params : Params, optional
        Scalar parameters.
    staging : {"reliability", "idealized"}
    options : AscentOptions, optional
    mass_range : (float, float)
        [Earth masses].
    step, tol : float
        Scan step and final bracket width [Earth masses].
    workers : int, optional
        Threads.
    dv_split : {"equal", "optimal"}
        How the stages share the budget.
    """
    lo, hi = (float(v) for v in mass_range)
    if not (0.0 < lo < hi and step > 0.0 and tol > 0.0):
        raise DomainError(f"ceiling_integrated: need 0 < low < high, step > 0 and tol > 0, got "
                          f"mass_range={mass_range!r}, step={step!r}, tol={tol!r}")
    masses = np.append(np.arange(lo, hi, step), hi)

    def feasible(m):
        return solve_integrated(m, surface_pressure, params, staging, options,
                                workers=workers, dv_split=dv_split).feasible

    ok = feasible(masses)
    bad = np.flatnonzero(~ok)
    if bad.size == 0:
        return math.inf
    k = int(bad[0])
    if k == 0:
        return lo
    a, b = float(masses[k - 1]), float(masses[k])
    while b - a > tol:
        mid = 0.5 * (a + b)
        if bool(feasible(mid)):
            a = mid
        else:
            b = mid
    return b
