"""A readable scalar reference of the coupled model: one vehicle at a time, plain Python.

This is the paper's procedure written to be obviously right (Secs. 2.3-2.7): seed the drag loss
at 118 m/s per bar, size every stage count n = 1 .. max_stages top-down with Eq. (mwet), keep the
n that minimizes m0(n) R_s^-n (Eq. nstar; m0(n) alone when idealized), recompute the drag loss
for that vehicle (Eqs. drag-adrag), and repeat until the drag loss changes by less than 1e-6
(relative). Then count engines (Eq. neng) and apply the constraints. The fast kernel in
:mod:`sfuq._kernel` follows the same iteration and is tested against this module.

Units: planet mass [Earth masses], surface pressure [bar], a measured planet radius [Earth
radii], everything else SI as in :class:`sfuq.params.Params` (pump pressure rises in bar).
"""

from __future__ import annotations

import math

from .atmosphere import DRAG_INTEGRAL_PAPER
from .constants import AIR_MOLAR_MASS, BAR, EARTH_MASS, EARTH_RADIUS, G0, GAS_CONSTANT, G
from .planet import gravity_loss

__all__ = ["DRAG_SEED_PER_BAR", "DRAG_RTOL", "MAX_DRAG_ITERATIONS", "solve_one"]

DRAG_SEED_PER_BAR = 118.0
"""Seed of the drag loss, the Space Shuttle's, per bar of surface pressure [m s^-1 bar^-1]."""
DRAG_RTOL = 1.0e-6
"""Convergence of the drag fixed point: relative change of the drag loss [-]."""
CYCLE_PASSES = 8
"""Passes whose stage counts alternate a, b, a, b, ... before the iteration counts as a 2-cycle."""
MAX_DRAG_ITERATIONS = 50
"""Iteration cap of the drag fixed point (it converges in 2-7 passes in practice)."""


MASS_LIMIT = math.exp(709.0)
"""Vehicles heavier than this [kg] (near the float64 limit) count as impossible to build."""


def aitken(x0, x1, x2):
    """Aitken's extrapolation of three fixed-point iterates x1 = F(x0), x2 = F(x1) [m/s].

    Returns x2 when it would not help: a zero denominator, a step longer than the last one
    (the map is not contracting there), or a negative drag.
    """
    d1 = x1 - x0
    d2 = x2 - x1
    den = d2 - d1
    if den == 0.0:
        return x2
    step = d2 * d2 / den
    if abs(step) > abs(d2) or x2 - step < 0.0:
        return x2
    return x2 - step


def _exp_or_inf(x):
    try:
        return math.exp(x)
    except OverflowError:
        return math.inf


def _launch_mass(dv, n, eps, isp_u, isp_l, payload):
    """m0 and m1 [kg] of an n-stage vehicle for total delta-v dv [m/s]; None if not buildable."""
    above = payload
    wet = 0.0
    for k in range(1, n + 1):
        isp = isp_u if k <= 2 else isp_l
        try:
            e = math.exp(dv / n / (isp * G0))
        except OverflowError:
            return None
        if eps * e >= 1.0:
            return None
        wet = above * (e - 1.0) / (1.0 - eps * e)  # Eq. (mwet)
        above = above + wet
        if above > MASS_LIMIT:
            return None
    return above, wet


def _settle_each_stage_count(v_base, dv_drag, nmax, eps, isp_u, isp_l, payload, rs, reliability,
                             drag_of):
    """The vehicle where the drag fixed point does not converge: every stage count sized at its
    own self-consistent drag, the lowest objective (Eq. (mexp)) kept, ties to the smaller n.

    The drag of stage count n is found by bisection on F(d) = drag_n(v_base + d) - d (>= 0 at
    d = 0, negative where the vehicle grows without bound). The bracket is kept in d, so that a
    drag below the resolution of the budget is still found, and bisected to adjacent floats:
    next to the buildability edge eps E -> 1, where these vehicles often settle, log m0 changes
    by 1 / (c (1 - eps E)) per m/s of budget.

    Parameters
    ----------
    v_base : float
        v_esc + dv_grav [m s^-1] (Eq. (dvbudget) without the drag).
    dv_drag : float
        The drag loss [m s^-1] the fixed point ended at, returned when nothing is buildable.
    nmax : int
        Most stages.
    eps, isp_u, isp_l, payload, rs : float
        Structural fraction [-], upper and lower specific impulse [s], payload [kg], stage
        reliability [-].
    reliability : bool
        Whether the objective counts R_s^-n (the ``reliability`` staging rule).
    drag_of : callable
        (m0, m1) [kg] -> drag loss [m s^-1] of that vehicle (Eq. (drag)).

    Returns
    -------
    (float, tuple or None)
        The drag loss [m s^-1] and (objective, n, m0, m1) of the vehicle kept; ``dv_drag`` and
        None when no stage count is buildable.
    """
    candidates = []
    for n in range(1, nmax + 1):
        sized = _launch_mass(v_base, n, eps, isp_u, isp_l, payload)
        if sized is None:
            continue
        lo, hi = 0.0, drag_of(*sized)
        for _ in range(200 if hi > 0.0 else 0):  # widen until F(hi) < 0 (drag_n may grow)
            s_hi = _launch_mass(v_base + hi, n, eps, isp_u, isp_l, payload)
            if s_hi is None or drag_of(*s_hi) - hi < 0.0:
                break
            lo, hi = hi, 2.0 * hi
        for _ in range(200 if hi > 0.0 else 0):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                break
            s_mid = _launch_mass(v_base + mid, n, eps, isp_u, isp_l, payload)
            if s_mid is not None and drag_of(*s_mid) - mid >= 0.0:
                lo = mid
            else:
                hi = mid
        sized = _launch_mass(v_base + lo, n, eps, isp_u, isp_l, payload)
        if sized is None:
            continue
        objective = math.log(sized[0]) - (n * math.log(rs) if reliability else 0.0)
        candidates.append((objective, n, lo, sized))
    if not candidates:
        return dv_drag, None
    objective, n, dv_drag, sized = min(candidates)
    return dv_drag, (objective, n, sized[0], sized[1])


def _engines_and_binding(m0, g, get, reliability):
    """Engine demand, engine count and binding constraint of a vehicle of launch mass ``m0``
    [kg] at surface gravity ``g`` [m s^-2]: Eqs. (mdot) and (neng); ``get`` reads a scalar
    parameter by name. The engine limit binds only under the ``reliability`` rule."""
    mdot = get("thrust_to_weight") * m0 * g / (get("isp_lower") * G0)  # Eq. (mdot)
    demand = mdot * get("pump_pressure_rise") / (get("engine_mass_flow")
                                                 * get("reference_pump_pressure_rise"))
    engines = math.ceil(demand)  # Eq. (neng)
    if reliability and engines > get("max_engines"):
        binding = "engines"
    elif m0 > get("max_launch_mass"):
        binding = "launch_mass"
    else:
        binding = "none"
    return demand, engines, binding


def solve_one(planet_mass, surface_pressure, p, staging="reliability", planet_radius=None):
    """Solve one vehicle.

    Parameters
    ----------
    planet_mass : float
        [Earth masses].
    surface_pressure : float
        [bar].
    p : mapping or Params
        Scalar parameters by :class:`~sfuq.params.Params` field name.
    staging : {"reliability", "idealized"}
        Stage-count rule (docs/model.md "Staging").
    planet_radius : float, optional
        A measured planet radius [Earth radii]; None or NaN means R = R_E mu^beta
        (Eq. radius). The radius sets g and v_esc; the mass-radius exponent is not used then
        (the geophysical screen is not part of this path; see :func:`sfuq.model.solve`).

    Returns
    -------
    dict
        The fields of :class:`sfuq.model.Solution` for this vehicle (floats, ints, bool, str).
    """
    get = (lambda k: float(p[k])) if isinstance(p, dict) else (lambda k: float(getattr(p, k)))
    eps = get("structural_fraction")
    isp_u, isp_l = get("isp_upper"), get("isp_lower")
    rs = get("stage_reliability")
    twr = get("thrust_to_weight")
    beta = get("mass_radius_exponent")
    payload = get("payload_mass")
    temp = get("surface_temperature")
    rho_f = get("propellant_density")
    nmax = int(get("max_stages"))
    reliability = staging == "reliability"

    mass = planet_mass * EARTH_MASS
    if planet_radius is not None and not math.isnan(planet_radius):
        radius = planet_radius * EARTH_RADIUS  # measured
    else:
        radius = EARTH_RADIUS * planet_mass**beta  # Eq. (radius)
    g = G * mass / radius**2
    v_esc = math.sqrt(2.0 * G * mass / radius)  # Eq. (dvbudget)
    dv_grav = float(gravity_loss(g, twr, get("gravity_loss_earth")))  # Eq. (dvbudget)
    rho_s = surface_pressure * BAR * AIR_MOLAR_MASS / (GAS_CONSTANT * temp)
    scale_height = GAS_CONSTANT * temp / (AIR_MOLAR_MASS * g)  # Eq. (expatmo)
    a_net = (twr - 1.0) * g

    def size(dv, n_range):
        """(objective, n, m0, m1) of the best buildable n in n_range, or None."""
        best = None
        for n in n_range:
            sized = _launch_mass(dv, n, eps, isp_u, isp_l, payload)
            if sized is None:
                continue
            m0, m1 = sized
            # Eq. (mexp), compared in logs: R_s^-n overflows for small R_s and large n
            objective = math.log(m0) - (n * math.log(rs) if reliability else 0.0)
            if best is None or objective < best[0]:
                best = (objective, n, m0, m1)
        return best

    def drag_of(m0, m1):
        tank_volume = m1 * (1.0 - eps) / rho_f
        d = (4.0 * tank_volume / (get("tank_aspect_ratio") * math.pi)) ** (1.0 / 3.0)
        area = math.pi * d * d / 4.0
        return (rho_s * area * get("drag_coefficient") / m0 * math.sqrt(2.0 * a_net)
                * scale_height**1.5 * DRAG_INTEGRAL_PAPER)

    def fixed_point(n_range):
        dv_drag = DRAG_SEED_PER_BAR * surface_pressure
        history = []
        previous, plain = dv_drag, False
        for iterations in range(1, MAX_DRAG_ITERATIONS + 1):
            best = size(v_esc + dv_grav + dv_drag, n_range)
            if best is None:
                # nothing buildable at this iterate: settle it with the fallback below
                return dv_drag, None, iterations, False, history
            history.append(best[1])
            recent = history[-CYCLE_PASSES:]
            if (len(recent) == CYCLE_PASSES and recent[-1] != recent[-2]
                    and all(recent[k] == recent[k + 2] for k in range(CYCLE_PASSES - 2))):
                # the stage count alternates a, b, a, b, ...: a 2-cycle that cannot converge
                return dv_drag, best, iterations, False, history
            new_drag = drag_of(best[2], best[3])
            if abs(new_drag - dv_drag) <= DRAG_RTOL * abs(new_drag):
                return dv_drag, best, iterations, True, history
            # the next drag: a plain step, or Aitken's extrapolation when the last two passes
            # kept the stage count and were linked by a plain step (same fixed point, one pass
            # fewer)
            following = new_drag
            if plain and len(history) >= 2 and history[-1] == history[-2]:
                following = aitken(previous, dv_drag, new_drag)
            plain = following == new_drag
            previous, dv_drag = dv_drag, following
        return dv_drag, best, iterations, False, history

    dv_drag, best, iterations, converged, history = fixed_point(range(1, nmax + 1))
    if not converged:
        # the iteration cycles between stage counts (near a switch) or oscillates (drag losses of
        # several km/s): size every stage count at its own self-consistent drag
        dv_drag, best = _settle_each_stage_count(v_esc + dv_grav, dv_drag, nmax, eps, isp_u,
                                                 isp_l, payload, rs, reliability, drag_of)

    dv = v_esc + dv_grav + dv_drag
    out = dict(escape_velocity=v_esc, surface_gravity=g, gravity_loss=dv_grav, drag_loss=dv_drag,
               delta_v=dv, drag_fraction=dv_drag / dv, drag_iterations=iterations,
               drag_converged=converged)
    if best is None:
        out.update(launch_mass=math.inf, first_stage_mass=math.inf, stages=0, engines=-1,
                   engine_demand=math.inf, mission_reliability=0.0, expected_mass=math.inf,
                   feasible=False, binding="staging")
        return out
    _, n, m0, m1 = best
    demand, engines, binding = _engines_and_binding(m0, g, get, reliability)
    out.update(launch_mass=m0, first_stage_mass=m1, stages=n, engines=engines,
               engine_demand=demand, mission_reliability=rs**n,
               expected_mass=_exp_or_inf(math.log(m0) - n * math.log(rs)),
               feasible=binding == "none", binding=binding)
    return out
