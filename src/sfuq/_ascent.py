"""Compiled core of the integrated ascent (numba). Plain SI floats in, tuples of floats out.

The public functions, their units and the physics are in :mod:`sfuq.ascent` (and
docs/ascent.md). This module holds the numerics only:

- :func:`_fly` integrates one sized vehicle: a point mass in the plane of the equator, in
  inertial Cartesian coordinates (x, y, vx, vy) centred on the planet, plus three loss
  accumulators, by the classical fourth-order Runge-Kutta method with ``steps`` equal steps per
  stage. Mass, thrust acceleration and the staging times are closed forms of time (constant
  thrust per stage), so every staging event falls on a step boundary; the steering law
  switches phase only at step boundaries. The step at which the specific orbital energy
  crosses zero is repeated with a shorter length found by regula falsi (Illinois), so that the
  escape time, and with it the delta-v burned, is smooth in the inputs.
- :func:`_integrated_vehicle` finds the delta-v budget at which the vehicle the optimizer sizes
  for it just reaches escape (secant iteration on F(B) - B, B = budget), choosing the stage
  count at every iterate with the same rule and the same certificates as the budget kernel.

Nothing here changes the budget model's kernel (:mod:`sfuq._kernel`); the stage-count scan
(:func:`_choose_n`) is a plain one with the same stopping bounds, written out again here.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

# (numba's on-disk cache of this module does not notice an edit of these two functions: after
# changing them, touch this file or remove its __pycache__ entries)
from ._dvsplit import choose_split, split_terms
from .constants import AIR_MOLAR_MASS, BAR, EARTH_MASS, EARTH_RADIUS, G0, GAS_CONSTANT, G

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")

UPPER_STEP_RATIO = 8
UPPER_MIN_STEPS = 6
"""The stages above the first take steps // UPPER_STEP_RATIO RK4 steps (at least
UPPER_MIN_STEPS): their flight,
above the air and already turned, is smoother than the first stage's."""
DENSITY_CUTOFF = 60.0
"""Above this many scale heights the air density (below exp(-60) = 9e-27 of the surface's) is
taken as zero, which saves the exponential for most of the flight [-]."""
DESCENT_FLOOR = 10.0
"""A flight that descends below this many scale heights (density exp(-10) = 4.5e-5 of the
surface's) after the pitch kick has fallen back [-]."""
ESCAPE_RTOL = 1.0e-12
"""The escape step is shortened until |E| <= ESCAPE_RTOL G M / R [-]."""

# _fly result codes
ESCAPED, BURNOUT, CRASHED = 0, 1, 2

# rows of the stage table passed to _fly: one column per stage, the first stage (lit at
# lift-off) first
ST_TAU, ST_BURN, ST_MASS, ST_C, ST_DV = 0, 1, 2, 3, 4
# and the last flight of :func:`flight`: its budget, stage count and kick, then its results
ST_LAST = 5
N_STAGE_ROWS = 6
LAST_SIZE = 14
"""Columns of row ST_LAST: a stage table has at least this many."""


@nb.njit(inline='always', **_JIT)
def _deriv(x, y, vx, vy, t, tau, c, m_ign, gm, radius, g_flat, rho_s, inv_h, cds, omega,
           phase, sin_k, cos_k):
    """Time derivatives of (x, y, vx, vy) and of the gravity, drag and steering accumulators.

    ``t`` is the time since the stage's ignition [s]; the thrust acceleration is
    c / (tau - t) (constant thrust, mass m_ign (1 - t / tau)). ``g_flat`` > 0 replaces the
    inverse-square gravity by a uniform one of that magnitude, pointing to the centre (a test
    of the closed forms). Steering ``phase``: 0 thrust along the local vertical, 1 at the
    kick angle from it toward the direction of rotation (prograde), 2 along the velocity
    relative to the air (gravity turn).
    """
    # unit vectors by division, not by a reciprocal: a vertical flight keeps thrust, position
    # and velocity exactly parallel (no steering loss)
    r = math.sqrt(x * x + y * y)
    rx = x / r
    ry = y / r
    gmag = g_flat if g_flat > 0.0 else gm / (r * r)
    v = math.sqrt(vx * vx + vy * vy)
    # velocity relative to the air, which turns with the planet at omega
    if omega == 0.0:
        wx = vx
        wy = vy
        w = v
    else:
        wx = vx + omega * y
        wy = vy - omega * x
        w = math.sqrt(wx * wx + wy * wy)
    alt = (r - radius) * inv_h
    kd = 0.0
    if cds > 0.0 and alt < DENSITY_CUTOFF:
        m = m_ign * (1.0 - t / tau)
        kd = 0.5 * rho_s * math.exp(-alt) * cds / m  # drag acceleration / w^2 [m^-1]
    at = c / (tau - t)
    if phase == 0:
        ux = rx
        uy = ry
    elif phase == 1:
        # prograde horizontal: (-ry, rx)
        ux = cos_k * rx - sin_k * ry
        uy = cos_k * ry + sin_k * rx
    else:
        if w > 0.0:
            ux = wx / w
            uy = wy / w
        else:
            ux = rx
            uy = ry
    ax = at * ux - gmag * rx - kd * w * wx
    ay = at * uy - gmag * ry - kd * w * wy
    if v > 0.0:
        ex = vx / v
        ey = vy / v
    else:
        ex = ux
        ey = uy
    dgrav = gmag * (rx * ex + ry * ey)
    ddrag = kd * w * (wx * ex + wy * ey)
    dsteer = at * (1.0 - (ux * ex + uy * ey))
    return vx, vy, ax, ay, dgrav, ddrag, dsteer


@nb.njit(**_JIT)
def _rk4(s0, s1, s2, s3, s4, s5, s6, t, h, tau, c, m_ign, gm, radius, g_flat, rho_s, inv_h,
         cds, omega, phase, sin_k, cos_k):
    """One classical RK4 step of length h [s] from time t of the stage."""
    k10, k11, k12, k13, k14, k15, k16 = _deriv(s0, s1, s2, s3, t, tau, c, m_ign, gm, radius,
                                               g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                                               cos_k)
    hh = 0.5 * h
    k20, k21, k22, k23, k24, k25, k26 = _deriv(s0 + hh * k10, s1 + hh * k11, s2 + hh * k12,
                                               s3 + hh * k13, t + hh, tau, c, m_ign, gm, radius,
                                               g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                                               cos_k)
    k30, k31, k32, k33, k34, k35, k36 = _deriv(s0 + hh * k20, s1 + hh * k21, s2 + hh * k22,
                                               s3 + hh * k23, t + hh, tau, c, m_ign, gm, radius,
                                               g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                                               cos_k)
    k40, k41, k42, k43, k44, k45, k46 = _deriv(s0 + h * k30, s1 + h * k31, s2 + h * k32,
                                               s3 + h * k33, t + h, tau, c, m_ign, gm, radius,
                                               g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                                               cos_k)
    h6 = h / 6.0
    return (s0 + h6 * (k10 + 2.0 * (k20 + k30) + k40),
            s1 + h6 * (k11 + 2.0 * (k21 + k31) + k41),
            s2 + h6 * (k12 + 2.0 * (k22 + k32) + k42),
            s3 + h6 * (k13 + 2.0 * (k23 + k33) + k43),
            s4 + h6 * (k14 + 2.0 * (k24 + k34) + k44),
            s5 + h6 * (k15 + 2.0 * (k25 + k35) + k45),
            s6 + h6 * (k16 + 2.0 * (k26 + k36) + k46))


@nb.njit(**_JIT)
def _event(x, y, vx, vy, omega, phase, kick_speed, cos_k):
    """The steering event of ``phase``, crossing zero upward: 0, the air-relative speed reaches
    kick_speed; 1, its angle from the vertical reaches the kick angle."""
    wx = vx + omega * y
    wy = vy - omega * x
    if phase == 0:
        return wx * wx + wy * wy - kick_speed * kick_speed
    w = math.sqrt(wx * wx + wy * wy)
    if w == 0.0:
        return -1.0
    return cos_k - (wx * x + wy * y) / (w * math.sqrt(x * x + y * y))


@nb.njit(**_JIT)
def _crossing_value(kind, x, y, vx, vy, gm, omega, phase, kick_speed, cos_k):
    """The function whose zero :func:`_shorten` locates: the steering event of ``phase``
    (:func:`_event`) for kind EVENT, the specific orbital energy v^2/2 - G M / r [m^2 s^-2] for
    kind ESCAPE."""
    if kind == ESCAPE:
        return 0.5 * (vx * vx + vy * vy) - gm / math.sqrt(x * x + y * y)
    return _event(x, y, vx, vy, omega, phase, kick_speed, cos_k)


EVENT, ESCAPE = 0, 1
"""Kinds of :func:`_crossing_value`."""
EVENT_RTOL = 1.0e-10
"""A steering event is located to this fraction of its step [-]."""
ESCAPE_STEP_RTOL = 1.0e-10
"""The escape point is located to this fraction of its step, or to |E| <= ESCAPE_RTOL G M / R."""


@nb.njit(**_JIT)
def _shorten(kind, s0, s1, s2, s3, s4, s5, s6, t, h, fb, n0, n1, n2, n3, n4, n5, n6, tau, c,
             m_ign, gm, radius, g_flat, rho_s, inv_h, cds, omega, phase, sin_k, cos_k,
             kick_speed, limit, rtol):
    """The step length sb in (0, h] [s] at which the function of ``kind`` (:func:`_crossing_value`)
    crosses zero upward, and the RK4 state there: Illinois regula falsi on RK4 steps of length s
    from the step's start (state s*), the function being fb >= 0 at s = h (state n*).

    Stops when the bracket is narrower than rtol h or the function within ``limit`` of zero;
    returns the end of the bracket where it is >= 0, or the last iterate when it is within
    ``limit`` below zero.
    """
    a = 0.0
    fa = _crossing_value(kind, s0, s1, s2, s3, gm, omega, phase, kick_speed, cos_k)
    b = h
    side = 0
    sb = h
    r0, r1, r2, r3, r4, r5, r6 = n0, n1, n2, n3, n4, n5, n6
    q0, q1, q2, q3, q4, q5, q6 = n0, n1, n2, n3, n4, n5, n6
    sm = h
    fm = fb
    for _ in range(60):
        if fb - fa <= 0.0:
            break
        sm = b - fb * (b - a) / (fb - fa)
        if not (a < sm < b):
            sm = 0.5 * (a + b)
        q0, q1, q2, q3, q4, q5, q6 = _rk4(s0, s1, s2, s3, s4, s5, s6, t, sm, tau, c, m_ign, gm,
                                          radius, g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                                          cos_k)
        fm = _crossing_value(kind, q0, q1, q2, q3, gm, omega, phase, kick_speed, cos_k)
        if fm >= 0.0:
            b = sm
            fb = fm
            sb = sm
            r0, r1, r2, r3, r4, r5, r6 = q0, q1, q2, q3, q4, q5, q6
            if side == 1:
                fa *= 0.5
            side = 1
        else:
            a = sm
            fa = fm
            if side == -1:
                fb *= 0.5
            side = -1
        if abs(fm) <= limit or b - a <= rtol * h + 1e-300:
            break
    if abs(fm) <= limit and fm < 0.0:
        sb = sm
        r0, r1, r2, r3, r4, r5, r6 = q0, q1, q2, q3, q4, q5, q6
    return sb, r0, r1, r2, r3, r4, r5, r6


@nb.njit(**_JIT)
def _fly(stages, n, gm, radius, g_flat, rho_s, scale_height, cds, omega, kick_speed,
         kick_angle, steps):
    """Integrate one vehicle from lift-off until E = v^2/2 - G M / r reaches 0 or the last stage
    burns out.

    Parameters
    ----------
    stages : 2-D float array
        Rows ST_TAU (c / (TWR g) [s]), ST_BURN (burn time [s]), ST_MASS (ignition mass [kg]),
        ST_C (Isp g0 [m/s]), ST_DV (ideal delta-v of the stage [m/s]); columns 0..n-1, the
        first stage (lit at lift-off) first.
    n : int
        Stages.
    gm, radius : float
        G M [m^3 s^-2], surface radius [m].
    g_flat : float
        0 for inverse-square gravity, else a uniform gravity [m s^-2] (tests).
    rho_s, scale_height, cds : float
        Surface density [kg m^-3], scale height [m], drag coefficient times frontal area [m^2].
    omega : float
        Rotation rate of the planet and its air [rad/s]; the launch is eastward at the equator.
    kick_speed, kick_angle : float
        Speed relative to the air at which the vertical rise ends [m/s] and the pitch kick from
        the vertical [rad]; kick_angle = 0 keeps the ascent vertical.
    steps : int
        RK4 steps per stage.

    Returns
    -------
    tuple
        (code ESCAPED/BURNOUT/CRASHED, delta-v burned [m/s], gravity, drag and steering
        accumulators [m/s], final speed [m/s], final radius [m], flight time [s]).
    """
    inv_h = 1.0 / scale_height if scale_height > 0.0 else 0.0
    sin_k = math.sin(kick_angle)
    cos_k = math.cos(kick_angle)
    s0 = radius
    s1 = 0.0
    s2 = 0.0
    s3 = omega * radius
    s4 = 0.0
    s5 = 0.0
    s6 = 0.0
    phase = 0
    burned = 0.0
    elapsed = 0.0
    limit = ESCAPE_RTOL * gm / radius
    for k in range(n):
        tau = stages[ST_TAU, k]
        burn = stages[ST_BURN, k]
        m_ign = stages[ST_MASS, k]
        c = stages[ST_C, k]
        ns = steps if k == 0 else max(UPPER_MIN_STEPS, steps // UPPER_STEP_RATIO)
        h = burn / ns
        t = 0.0
        for i in range(ns):
            # the first stage's steps grow as (i / steps)^2: short where the vehicle is slow
            # and in the thick air, and where the pitch-over sets the whole gravity turn
            if k == 0:
                t = burn * (i / steps) ** 2
                hs = burn * ((i + 1) / steps) ** 2 - t
            else:
                t = i * h
                hs = h
            stepped = False
            # steering events inside the step (kick, end of the pitch-over): located and the
            # step split there, so that the trajectory is smooth in the inputs
            while phase < 2 and kick_angle > 0.0:
                if _event(s0, s1, s2, s3, omega, phase, kick_speed, cos_k) >= 0.0:
                    phase += 1
                    continue
                n0, n1, n2, n3, n4, n5, n6 = _rk4(s0, s1, s2, s3, s4, s5, s6, t, hs, tau, c,
                                                  m_ign, gm, radius, g_flat, rho_s, inv_h, cds,
                                                  omega, phase, sin_k, cos_k)
                fe = _event(n0, n1, n2, n3, omega, phase, kick_speed, cos_k)
                if fe < 0.0:
                    stepped = True
                    break
                se, s0, s1, s2, s3, s4, s5, s6 = _shorten(
                    EVENT, s0, s1, s2, s3, s4, s5, s6, t, hs, fe, n0, n1, n2, n3, n4, n5, n6,
                    tau, c, m_ign, gm, radius, g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                    cos_k, kick_speed, 0.0, EVENT_RTOL)
                t += se
                hs -= se
                phase += 1
            h_step = hs
            if not stepped:
                n0, n1, n2, n3, n4, n5, n6 = _rk4(s0, s1, s2, s3, s4, s5, s6, t, h_step, tau, c,
                                                  m_ign, gm, radius, g_flat, rho_s, inv_h, cds,
                                                  omega, phase, sin_k, cos_k)
            r_new = math.sqrt(n0 * n0 + n1 * n1)
            e_new = 0.5 * (n2 * n2 + n3 * n3) - gm / r_new
            if e_new >= 0.0:
                sb, m0_, m1_, m2_, m3_, m4_, m5_, m6_ = _shorten(
                    ESCAPE, s0, s1, s2, s3, s4, s5, s6, t, h_step, e_new, n0, n1, n2, n3, n4, n5,
                    n6, tau, c, m_ign, gm, radius, g_flat, rho_s, inv_h, cds, omega, phase, sin_k,
                    cos_k, kick_speed, limit, ESCAPE_STEP_RTOL)
                te = t + sb
                burned += c * math.log(tau / (tau - te))
                return (ESCAPED, burned, m4_, m5_, m6_, math.sqrt(m2_ * m2_ + m3_ * m3_),
                        math.sqrt(m0_ * m0_ + m1_ * m1_), elapsed + te)
            # falling back: below the surface, or descending inside the air (which a flight
            # that turned over too early does, and where RK4 steps cannot follow its drag)
            if phase > 0 and (r_new < radius or (
                    (r_new - radius) * inv_h < DESCENT_FLOOR and n0 * n2 + n1 * n3 < 0.0)):
                return (CRASHED, burned, n4, n5, n6, math.sqrt(n2 * n2 + n3 * n3), r_new,
                        elapsed + t + h_step)
            s0, s1, s2, s3, s4, s5, s6 = n0, n1, n2, n3, n4, n5, n6
        burned += stages[ST_DV, k]
        elapsed += burn
    return (BURNOUT, burned, s4, s5, s6, math.sqrt(s2 * s2 + s3 * s3),
            math.sqrt(s0 * s0 + s1 * s1), elapsed)


@nb.njit(**_JIT)
def _size(budget, n, eps, isp_u, isp_l, pay, twr, g, optimal, stages):
    """Size the n-stage vehicle for ``budget`` [m/s] (Eq. mwet; the equal split, or with
    ``optimal`` the split of least launch mass, :func:`sfuq._dvsplit.split_terms`) into
    ``stages`` (first stage first, see :func:`_fly`); returns (ok, m0, m1) [kg]."""
    dv_u = budget / n
    dv_l = dv_u
    if optimal and n >= 3:
        ok, _lm0, _share, _s, yu, yl = split_terms(budget, n, eps, isp_u * G0, isp_l * G0,
                                                   math.log(pay), 0.0)
        if not ok:
            return False, math.inf, math.inf
        dv_u = yu * isp_u * G0
        dv_l = yl * isp_l * G0
    above = pay
    m1 = 0.0
    # top (k = 1) down; column n - k holds stage k
    for k in range(1, n + 1):
        isp = isp_u if k <= 2 else isp_l
        dvi = dv_u if k <= 2 else dv_l
        c = isp * G0
        e = math.exp(dvi / c)
        if eps * e >= 1.0:
            return False, math.inf, math.inf
        wet = above * (e - 1.0) / (1.0 - eps * e)
        if wet > 0.0:
            m1 = wet  # the bottom stage with a share of the budget (an empty one has none)
        m_ign = above + wet
        j = n - k
        tau = c / (twr * g)
        stages[ST_TAU, j] = tau
        stages[ST_BURN, j] = tau * (1.0 - 1.0 / e)
        stages[ST_MASS, j] = m_ign
        stages[ST_C, j] = c
        stages[ST_DV, j] = dvi
        above = m_ign
        if not above < math.exp(LOG_MASS_MAX):
            return False, math.inf, math.inf
    return True, above, m1


LOG_MASS_MAX = 709.0
"""A vehicle heavier than exp(709) kg (the float64 limit) cannot be built, as in the budget
model."""


@nb.njit(**_JIT)
def _log_growth(x, c, eps):
    """(g, g') of one stage: g(x) = log f, the log growth factor at stage delta-v x [m/s]
    (Eq. mwet), and its derivative [s/m]; g = inf when eps exp(x / c) >= 1."""
    q = eps * math.exp(x / c)
    if q >= 1.0:
        return math.inf, math.inf
    return x / c + math.log(1.0 - eps) - math.log(1.0 - q), 1.0 / (c * (1.0 - q))


@nb.njit(**_JIT)
def _choose_n(budget, eps, isp_u, isp_l, pay, rs, reliability, nmax, optimal):
    """Global argmin of phi(n) = log m0(n) + C n, C = -log R_s (C = 0 when not
    ``reliability``), over n = 1..nmax at total delta-v ``budget`` [m/s], ties to the smaller n;
    (0, inf) when none can be built.

    g is convex with g(0) = 0 and g'(0) = 1/(c (1 - eps)), so g(x) >= x / (c (1 - eps)) and,
    for m >= n >= 3, phi(m) >= A + min(B / n, 0) + C n with A = log m_pay + D / (c_l (1 - eps)),
    B = 2 D (1/c_u - 1/c_l) / (1 - eps): the scan stops once that bound reaches the best. With
    c_u >= c_l it also stops where phi is non-decreasing from n on, which holds when
    D (x g_l'(x) - g_l(x) - C) <= 2 delta x^2 at x = D / n, delta = (1/c_l - 1/c_u)/(1 - eps)
    (the bound of the budget model's kernel, docs/checked.md). With ``optimal``, the optimal
    split's choice (:func:`sfuq._dvsplit.choose_split`).
    """
    cu = isp_u * G0
    cl = isp_l * G0
    log_pay = math.log(pay)
    c_rel = -math.log(rs) if reliability else 0.0
    if optimal:
        n_opt, lm0_opt, _share = choose_split(budget, eps, cu, cl, log_pay, c_rel, nmax)
        return n_opt, lm0_opt + c_rel * n_opt
    inv1m = 1.0 / (1.0 - eps)
    a_lb = log_pay + budget / cl * inv1m
    b_lb = 2.0 * budget * (1.0 / cu - 1.0 / cl) * inv1m
    delta = (1.0 / cl - 1.0 / cu) * inv1m
    best_phi = math.inf
    best_n = 0
    gl = 0.0
    glp = 0.0
    for n in range(1, nmax + 1):
        x = budget / n
        gu, _gup = _log_growth(x, cu, eps)
        if n <= 2:
            lm0 = log_pay + n * gu
        else:
            gl, glp = _log_growth(x, cl, eps)
            lm0 = log_pay + 2.0 * gu + (n - 2) * gl
        if lm0 <= LOG_MASS_MAX:
            phi = lm0 + c_rel * n
            if phi < best_phi:
                best_phi = phi
                best_n = n
        if n < 3 or c_rel <= 0.0 or best_n == 0:
            continue
        if a_lb + min(b_lb / n, 0.0) + c_rel * n >= best_phi:
            break
        strong = budget * (x * glp - gl - c_rel) <= 2.0 * delta * x * x
        if cu >= cl and lm0 <= LOG_MASS_MAX and strong:
            break
    return best_n, best_phi


@nb.njit(**_JIT)
def flight(budget, n, eps, isp_u, isp_l, pay, twr, g, gm, radius, g_flat, rho_s, h_scale,
           cd, rho_f, ar, omega, kick_speed, kick_angle, steps, optimal, stages):
    """F(B): the delta-v the n-stage vehicle sized for B burns up to escape [m/s], or, when it
    burns out first, B plus the impulsive burn that would still take it from burnout to escape
    (sqrt(2 G M / r) - v). Returns F, the :func:`_fly` tuple, m0 and m1 [kg]; code -1 where no
    stage can be built."""
    ok, m0, m1 = _size(budget, n, eps, isp_u, isp_l, pay, twr, g, optimal, stages)
    if not ok:
        return math.inf, -1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, m0, m1
    vt = m1 * (1.0 - eps) / rho_f
    d = (4.0 * vt / (ar * math.pi)) ** (1.0 / 3.0)
    cds = cd * math.pi * d * d / 4.0
    code, burned, lg, ld, ls, vf, rf, tf = _fly(stages, n, gm, radius, g_flat, rho_s, h_scale,
                                                cds, omega, kick_speed, kick_angle, steps)
    if code == ESCAPED:
        f = burned
    elif code == BURNOUT:
        f = budget + max(math.sqrt(2.0 * gm / rf) - vf, 0.0)
    else:
        f = math.inf
    w = stages[ST_LAST]
    w[0], w[1], w[2], w[3], w[4], w[5], w[6] = budget, n, kick_angle, f, code, burned, lg
    w[7], w[8], w[9], w[10], w[11], w[12], w[13] = ld, ls, vf, rf, tf, m0, m1
    return f, code, burned, lg, ld, ls, vf, rf, tf, m0, m1


FELL_BACK = -1
"""Stage count :func:`_residual` and :func:`_root` give when the flight fell back to the ground."""
KICK_HALVINGS = 4
"""A pitch kick under which the vehicle falls back is halved up to this many times, then the
ascent is flown vertically (which cannot fall back while the thrust exceeds the weight)."""
ENGINES_CAP = 9.0e18
"""Engine counts beyond this (int64's range) are reported as it, as by the budget kernel."""
MAX_ITERATIONS = 60
"""Cap of the evaluations of F in the budget fixed point (bracketing and regula falsi)."""
BUDGET_RTOL = 1.0e-5
"""The fixed point stops when |F(B) - B| <= BUDGET_RTOL B, or its bracket is narrower [-]."""
N_OUT = 17
"""Floats returned per vehicle by :func:`_integrated_vehicle` (see :data:`sfuq.ascent.OUTPUTS`)."""


@nb.njit(**_JIT)
def _residual(b, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax, twr, g, gm, radius,
              g_flat, rho_s, h_scale, cd, rho_f, ar, omega, kick_speed, kick_angle, steps,
              optimal, stages):
    """(G(B) = F(B) - B [m/s], n): n = fixed_n, or n*(B) when fixed_n is 0; G = +inf when no
    vehicle can be built (more budget is then tried); n = FELL_BACK when the vehicle falls back
    to the ground."""
    n = fixed_n
    if n == 0:
        n = _choose_n(b, eps, isp_u, isp_l, pay, rs, reliability, nmax, optimal)[0]
        if n == 0:
            return math.inf, 0
    f, code, _b, _g, _d, _s, _v, _r, _t, _m0, _m1 = flight(
        b, n, eps, isp_u, isp_l, pay, twr, g, gm, radius, g_flat, rho_s, h_scale, cd, rho_f, ar,
        omega, kick_speed, kick_angle, steps, optimal, stages)
    if code == CRASHED:
        return math.inf, FELL_BACK
    return f - b, n


@nb.njit(**_JIT)
def _root(seed, b_max, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax, twr, g, gm,
          radius, g_flat, rho_s, h_scale, cd, rho_f, ar, omega, kick_speed, kick_angle, steps,
          optimal, stages):
    """The budget B with G(B) = F(B) - B = 0, G > 0 below it (the vehicle falls short) and
    G <= 0 above (it escapes with propellant left); the B returned has -tol <= G <= 0, so its
    vehicle reaches escape.

    Bracketed from ``seed``: a first step of the residual itself (the plain fixed-point step,
    B -> F(B), which stops short of the nearest root or just past it: F changes slowly with the
    budget), then secant steps through the last two points, aimed
    half a tolerance past their root toward the escaping side (doubling where the secant does
    not apply), then Illinois regula falsi aimed the same way; any iterate with
    -tol <= G <= 0 is the answer. Returns (B, converged, evaluations, n at the low end, n at
    the high end, B low, B high): converged is False where the bracket closed on a jump of G
    (the stage count switches there) or no bracket was found below ``b_max``.
    """
    evals = 1
    b = seed
    gb, nb_ = _residual(b, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax, twr, g, gm,
                        radius, g_flat, rho_s, h_scale, cd, rho_f, ar, omega, kick_speed,
                        kick_angle, steps, optimal, stages)
    if nb_ == FELL_BACK:
        return b, False, evals, FELL_BACK, FELL_BACK, b, b
    tol = BUDGET_RTOL * seed
    if -tol <= gb <= 0.0:
        return b, True, evals, nb_, nb_, b, b
    if gb > 0.0:
        lo, g_lo, n_lo = b, gb, nb_
        step = gb if gb < math.inf else 0.05 * b
        hi, g_hi, n_hi = lo, gb, nb_
        while evals < MAX_ITERATIONS:
            hi = lo + max(step, tol)
            if hi > b_max:
                return lo, False, evals, n_lo, 0, lo, hi
            g_hi, n_hi = _residual(hi, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax,
                                   twr, g, gm, radius, g_flat, rho_s, h_scale, cd, rho_f, ar,
                                   omega, kick_speed, kick_angle, steps, optimal, stages)
            evals += 1
            if n_hi == FELL_BACK:
                return hi, False, evals, FELL_BACK, FELL_BACK, lo, hi
            if -tol <= g_hi <= 0.0:
                return hi, True, evals, n_hi, n_hi, hi, hi
            if g_hi <= 0.0:
                break
            nxt = 2.0 * step
            if g_lo < math.inf and g_lo > g_hi:
                # the secant's root lies g_hi (hi - lo) / (g_lo - g_hi) above hi
                nxt = min(g_hi * (hi - lo) / (g_lo - g_hi) + 0.5 * tol, 4.0 * step)
            lo, g_lo, n_lo = hi, g_hi, n_hi
            step = nxt
    else:
        hi, g_hi, n_hi = b, gb, nb_
        step = -gb
        lo, g_lo, n_lo = hi, gb, nb_
        while evals < MAX_ITERATIONS:
            lo = max(hi - max(step, tol), 0.5 * hi)
            g_lo, n_lo = _residual(lo, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax,
                                   twr, g, gm, radius, g_flat, rho_s, h_scale, cd, rho_f, ar,
                                   omega, kick_speed, kick_angle, steps, optimal, stages)
            evals += 1
            if n_lo == FELL_BACK:
                return lo, False, evals, FELL_BACK, FELL_BACK, lo, hi
            if -tol <= g_lo <= 0.0:
                return lo, True, evals, n_lo, n_lo, lo, lo
            if g_lo > 0.0:
                break
            nxt = 2.0 * step
            if g_hi < g_lo:
                # the secant's root lies g_lo (hi - lo) / (g_hi - g_lo) below lo
                nxt = min(g_lo * (hi - lo) / (g_hi - g_lo) - 0.5 * tol, 4.0 * step)
            hi, g_hi, n_hi = lo, g_lo, n_lo
            step = nxt
    if not (g_lo > 0.0 and g_hi <= 0.0):
        return hi, False, evals, n_lo, n_hi, lo, hi
    side = 0
    while evals < MAX_ITERATIONS:
        if hi - lo <= tol:
            break
        if g_lo < math.inf:
            m = hi - g_hi * (hi - lo) / (g_hi - g_lo) + 0.5 * tol
            if not (lo < m < hi):
                m = 0.5 * (lo + hi)
        else:
            m = 0.5 * (lo + hi)
        gm_, nm = _residual(m, fixed_n, eps, isp_u, isp_l, pay, rs, reliability, nmax, twr, g,
                            gm, radius, g_flat, rho_s, h_scale, cd, rho_f, ar, omega,
                            kick_speed, kick_angle, steps, optimal, stages)
        evals += 1
        if nm == FELL_BACK:
            return m, False, evals, FELL_BACK, FELL_BACK, lo, hi
        if -tol <= gm_ <= 0.0:
            # accepted only on the escaping side: the vehicle of the budget returned escapes
            return m, True, evals, nm, nm, m, m
        if gm_ > 0.0:
            lo, g_lo, n_lo = m, gm_, nm
            if side == 1:
                g_hi *= 0.5
            side = 1
        else:
            hi, g_hi, n_hi = m, gm_, nm
            if side == -1:
                g_lo *= 0.5
            side = -1
    # a bracket narrower than tol: a root if both ends have the same vehicle and G is small
    ok = n_lo == n_hi and -g_hi <= 1e3 * tol and g_lo <= 1e3 * tol
    return hi, ok, evals, n_lo, n_hi, lo, hi


@nb.njit(**_JIT)
def _integrated_vehicle(mu, radius_re, pbar, eps, isp_u, isp_l, cd, rs, twr, dp, beta, pay,
                        temp, rho_f, ar, mdot_f1, dp0, nmax_engines, m0_max, nmax, reliability,
                        seed_budget, rotation_speed, kick_speed, kick_angle, steps, flat, optimal,
                        stages, out):
    """One vehicle under the integrated ascent, written to ``out`` (N_OUT floats, order of
    :data:`sfuq.ascent.OUTPUTS`)."""
    mass = mu * EARTH_MASS
    radius = radius_re * EARTH_RADIUS if radius_re == radius_re else EARTH_RADIUS * mu ** beta
    gm = G * mass
    g = gm / (radius * radius)
    v_esc = math.sqrt(2.0 * gm / radius)
    rho_s = pbar * BAR * AIR_MOLAR_MASS / (GAS_CONSTANT * temp)
    h_scale = GAS_CONSTANT * temp / (AIR_MOLAR_MASS * g)
    omega = rotation_speed / radius
    g_flat = g if flat else 0.0
    seed = seed_budget if seed_budget > 0.0 else v_esc
    # no stage of any count is buildable beyond nmax stages of c log(1/eps) each
    b_max = nmax * max(isp_u, isp_l) * G0 * math.log(1.0 / eps) if eps > 0.0 else 1e3 * seed
    # the pitch kick: halved while the vehicle falls back, vertical after KICK_HALVINGS
    kick = kick_angle
    evals = 0
    for attempt in range(KICK_HALVINGS + 2):
        if attempt == KICK_HALVINGS + 1:
            kick = 0.0
        b, converged, ev, n_lo, n_hi, b_lo, b_hi = _root(
            seed, b_max, 0, eps, isp_u, isp_l, pay, rs, reliability, nmax, twr, g, gm, radius,
            g_flat, rho_s, h_scale, cd, rho_f, ar, omega, kick_speed, kick, steps, optimal,
            stages)
        evals += ev
        if n_lo != FELL_BACK or kick == 0.0:
            break
        kick *= 0.5
    kick_angle = kick
    n = n_hi if converged else 0
    if not converged and n_lo > 0 and n_hi > 0 and n_lo != n_hi:
        # G jumps across zero where the stage count switches: no budget is a fixed point with
        # its own optimal count. Each count is settled with the count held, the lower
        # objective (Eq. mexp) kept.
        best_obj = math.inf
        for cand, start in ((n_lo, b_lo), (n_hi, b_hi)):
            bc, ok, ev, _a, _b, _c, _d = _root(start, b_max, cand, eps, isp_u, isp_l, pay, rs,
                                               reliability, nmax, twr, g, gm, radius, g_flat,
                                               rho_s, h_scale, cd, rho_f, ar, omega, kick_speed,
                                               kick_angle, steps, optimal, stages)
            evals += ev
            if not ok:
                continue
            okm, m0c, _m1c = _size(bc, cand, eps, isp_u, isp_l, pay, twr, g, optimal, stages)
            if not okm:
                continue
            obj = math.log(m0c) - (cand * math.log(rs) if reliability else 0.0)
            if obj < best_obj:
                best_obj = obj
                b = bc
                n = cand
    for i in range(N_OUT):
        out[i] = math.nan
    out[0] = b
    out[1] = v_esc
    out[2] = rotation_speed
    out[14] = evals
    out[15] = 1.0 if converged else 0.0
    out[16] = kick
    if n <= 0:
        n = 0
        out[3] = 0.0
        out[11] = 3.0  # binding: staging (no vehicle)
        return
    if stages[ST_LAST, 0] == b and stages[ST_LAST, 1] == n and stages[ST_LAST, 2] == kick_angle:
        # the root's last flight: the same vehicle, flown already
        f, code, burned, lg, ld, ls, vf, _rf, tf, m0, m1 = (
            stages[ST_LAST, 3], stages[ST_LAST, 4], stages[ST_LAST, 5], stages[ST_LAST, 6],
            stages[ST_LAST, 7], stages[ST_LAST, 8], stages[ST_LAST, 9], stages[ST_LAST, 10],
            stages[ST_LAST, 11], stages[ST_LAST, 12], stages[ST_LAST, 13])
    else:
        f, code, burned, lg, ld, ls, vf, _rf, tf, m0, m1 = flight(
            b, n, eps, isp_u, isp_l, pay, twr, g, gm, radius, g_flat, rho_s, h_scale, cd, rho_f,
            ar, omega, kick_speed, kick_angle, steps, optimal, stages)
    out[3] = n
    out[4] = f - (v_esc - rotation_speed) - ld - ls  # gravity loss (the remainder)
    out[5] = ld
    out[6] = ls
    out[7] = m0
    out[8] = m1
    demand = twr * m0 * g / (isp_l * G0) * dp / (mdot_f1 * dp0)
    engines = math.ceil(demand) if demand < ENGINES_CAP else ENGINES_CAP
    out[9] = demand
    out[10] = engines
    if reliability and engines > nmax_engines:
        out[11] = 1.0
    elif m0 > m0_max:
        out[11] = 2.0
    else:
        out[11] = 0.0
    out[12] = tf
    out[13] = lg + vf - v_esc  # gravity loss from its own integral (a check of the remainder)


@nb.njit(nogil=True, cache=True)
def solve_many(cols, reliability, rotation_speed, kick_speed, kick_angle, steps, flat, optimal,
               start, stop, out):
    """Vehicles start..stop of the column table ``cols`` (rows: the inputs of
    :data:`sfuq.ascent.INPUTS`, one column per vehicle) into ``out[:, start:stop]``."""
    buf = np.empty(N_OUT)
    nmax = 1
    for j in range(start, stop):
        nmax = max(nmax, int(cols[19, j]))
    stages = np.empty((N_STAGE_ROWS, max(nmax, LAST_SIZE)))
    stages[ST_LAST, 0] = math.nan
    for j in range(start, stop):
        _integrated_vehicle(cols[0, j], cols[1, j], cols[2, j], cols[3, j], cols[4, j],
                            cols[5, j], cols[6, j], cols[7, j], cols[8, j], cols[9, j],
                            cols[10, j], cols[11, j], cols[12, j], cols[13, j], cols[14, j],
                            cols[15, j], cols[16, j], cols[17, j], cols[18, j],
                            int(cols[19, j]), reliability, cols[20, j], rotation_speed,
                            kick_speed, kick_angle, steps, flat, optimal, stages, buf)
        for i in range(N_OUT):
            out[i, j] = buf[i]
