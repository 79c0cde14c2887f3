"""Compiled core of the optimal delta-v split (numba). Plain SI floats in, plain arrays out.

The vehicle model is the budget model's (:mod:`sfuq._kernel`, docs/model.md): the same budget,
drag fixed point, stage-count rule, engines and constraints, with one change: the n stages
share the budget D not equally but so as to minimize the launch mass (docs/model.md, "The
optimal delta-v split"). With y_k = dv_k / c_k (c_k = Isp_k g0) and
g(y) = y + log(1 - eps) - log(1 - eps e^y) the log growth factor of a stage (Eq. mwet),

    minimize  sum_k g(y_k)  subject to  sum_k c_k y_k = D,  y_k >= 0.

g is strictly convex, so the stationary point of the Lagrangian is the unique minimum:
g'(y_k) = 1 / (1 - eps E_k) = lambda c_k, i.e. 1 - eps E_k = s / c_k with s = 1 / lambda, for
every stage with dv_k > 0, and g'(0) = 1 / (1 - eps) >= lambda c_k for a stage left empty.
All stages of one specific impulse get the same share; with two groups (n_u = min(n, 2) upper
stages, n_l = max(n - 2, 0) lower ones) only s is unknown: the budget

    D(s) = sum_groups n_k c_k (log(1 - s / c_k) - log eps),   0 < s <= c_min (1 - eps),

is decreasing and concave in s, and D(s) = D is solved by a safeguarded Newton iteration. The
group with the smaller c is empty when D <= D(c_min (1 - eps)). Then
log m0 = log m_pay + sum n_k g_k with g_k = y_k + log(1 - eps) - log(s / c_k) (no cancellation
in 1 - eps E_k).

Stage count. phi(n) = log m0(n) + C n, C = -log R_s (0 under idealized staging), minimized
over n = 1 .. max_stages, ties to the smaller n. Bound for the scan: g(y) >= y / (1 - eps)
(convex, g(0) = 0), so for any m >= 3 and any split log m0(m) >= log m_pay + L_inf,
L_inf = min over D_u of 2 g(D_u / (2 c_u)) + (D - D_u) / (c_l (1 - eps)) (the lower stages
priced at their infinite-stage limit); the scan stops once log m_pay + L_inf + C n reaches the
best phi. Without the penalty (C = 0) log m0(n) does not increase with n (the m-stage optimal
split, its lower group spread over one stage more, is lighter or as light, strictly so when the
lower group is not empty; and buildability only grows with n), so n* = max_stages, or 2 (the
smaller count of a tie) when the lower stages are left empty; tested against a full scan.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from ._kernel import INPUT_NAMES, MAX_STAGES_INPUT, N_INPUTS, RADIUS_INPUT
from .atmosphere import DRAG_INTEGRAL_PAPER
from .constants import AIR_MOLAR_MASS, BAR, EARTH_MASS, EARTH_RADIUS, G0, GAS_CONSTANT, G
from .planet import gravity_loss
from .reference import CYCLE_PASSES, DRAG_RTOL, DRAG_SEED_PER_BAR, MAX_DRAG_ITERATIONS, aitken

__all__ = ["INPUT_NAMES", "split_terms", "choose_split", "solve_flat", "ceiling_flat"]

_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")
_aitken = nb.njit(**_JIT)(aitken)
_gravity_loss = nb.njit(**_JIT)(gravity_loss)

LOG_MASS_MAX = 709.0
"""A vehicle heavier than exp(709) kg cannot be built, as in the budget kernel."""
NONE, ENGINES, LAUNCH_MASS, STAGING = 0, 1, 2, 3
NEWTON_ITERATIONS = 100

# split_terms result: ok, log m0, m1 / m0, s [m/s], y_u, y_l (dv_k / c_k of an upper and a lower
# stage [-], y_l NaN for n <= 2)
_UNBUILDABLE = (False, math.inf, math.nan, math.nan, math.nan, math.nan)


@nb.njit(**_JIT)
def _log_growth(y, eps, log1m):
    """(g, 1 - eps e^y): log growth factor of a stage at y = dv_k / c_k (Eq. mwet)."""
    q = eps * math.exp(y)
    if q >= 1.0:
        return math.inf, 0.0
    return y + log1m - math.log(1.0 - q), 1.0 - q


@nb.njit(**_JIT)
def _share(y, eps):
    """m_wet / (m_above + m_wet) of a stage at y = dv_k / c_k: (1 - 1/E) / (1 - eps)."""
    return -math.expm1(-y) / (1.0 - eps)


@nb.njit(**_JIT)
def split_terms(dv, n, eps, cu, cl, log_pay, s_guess):
    """The n-stage vehicle at total delta-v dv [m/s] with the optimal split.

    Returns (ok, log m0 [log kg], m1 / m0 [-], s [m/s], y_u, y_l): ok False when it cannot be
    built; s = 1 / lambda (NaN for n <= 2 and where the smaller-c group is empty); y_k =
    dv_k / c_k of an upper and a lower stage (y_l NaN for n <= 2). ``s_guess`` > 0 starts the
    Newton iteration (the s of a neighbouring stage count).
    """
    log1m = math.log1p(-eps)
    log_eps = math.log(eps)
    if n <= 2:
        # one group: the symmetric convex problem's minimum is the equal split
        y = dv / (n * cu)
        gu, _r = _log_growth(y, eps, log1m)
        lm0 = log_pay + n * gu
        if not lm0 <= LOG_MASS_MAX:
            return _UNBUILDABLE
        return True, lm0, _share(y, eps), math.nan, y, math.nan
    nl = n - 2
    # buildable only below D(0) = sum n_k c_k log(1/eps)
    if dv >= (2.0 * cu + nl * cl) * (-log_eps):
        return _UNBUILDABLE
    if cu >= cl:
        c_big, n_big, c_small = cu, 2.0, cl
    else:
        c_big, n_big, c_small = cl, float(nl), cu
    s_star = c_small * (1.0 - eps)
    d_star = n_big * c_big * (math.log1p(-s_star / c_big) - log_eps)
    if dv <= d_star:
        # the smaller-c group is empty: the larger-c stages share dv equally
        y = dv / (n_big * c_big)
        gb, _r = _log_growth(y, eps, log1m)
        lm0 = log_pay + n_big * gb
        if not lm0 <= LOG_MASS_MAX:
            return _UNBUILDABLE
        if cu >= cl:
            return True, lm0, _share(y, eps), math.nan, y, 0.0
        return True, lm0, _share(y, eps), math.nan, 0.0, y
    # both groups: D(s) = dv on (0, s_star), D decreasing and concave
    lo = 0.0
    hi = s_star
    s = s_guess if 0.0 < s_guess < s_star else s_star
    for _ in range(NEWTON_ITERATIONS):
        f = (2.0 * cu * (math.log1p(-s / cu) - log_eps)
             + nl * cl * (math.log1p(-s / cl) - log_eps) - dv)
        if f > 0.0:
            lo = s
        elif f < 0.0:
            hi = s
        else:
            break
        fp = -2.0 * cu / (cu - s) - nl * cl / (cl - s)
        step = f / fp
        s_new = s - step
        if abs(step) <= 1e-9 * s:
            # Newton's error after a step d is about d^2 / (2 (c_l - s)): far below the
            # rounding of s
            s = s_new
            break
        if not (lo < s_new < hi):
            s_new = 0.5 * (lo + hi)
        if hi - lo <= 1e-15 * hi:
            s = s_new
            break
        s = s_new
    yu = math.log1p(-s / cu) - log_eps
    yl = math.log1p(-s / cl) - log_eps
    lm0 = (log_pay + 2.0 * (yu + log1m - math.log(s / cu))
           + nl * (yl + log1m - math.log(s / cl)))
    if not lm0 <= LOG_MASS_MAX:
        return _UNBUILDABLE
    return True, lm0, _share(yl, eps), s, yu, yl


@nb.njit(**_JIT)
def _limit_bound(dv, eps, cu, cl):
    """L_inf [log units]: a lower bound of log(m0 / m_pay) of every vehicle of 3 or more stages
    with any split (module docstring)."""
    log1m = math.log1p(-eps)
    k = 1.0 / (cl * (1.0 - eps))
    if cu <= cl:
        return dv * k
    # 2 g(y_u) + (dv - 2 c_u y_u) k is minimal where g'(y_u) = c_u k: eps e^y = 1 - 1/(c_u k)
    e = (1.0 - 1.0 / (cu * k)) / eps
    yu = math.log(e) if e > 1.0 else 0.0
    yu = min(yu, dv / (2.0 * cu))
    gu, _r = _log_growth(yu, eps, log1m)
    return 2.0 * gu + (dv - 2.0 * cu * yu) * k


@nb.njit(**_JIT)
def choose_split(dv, eps, cu, cl, log_pay, c_rel, nmax):
    """(n*, log m0, m1/m0) at total delta-v dv [m/s]; n* = 0 when nothing can be built."""
    if c_rel <= 0.0:
        # no penalty: log m0 does not increase with n (module docstring)
        n = nmax
        ok, lm0, share, s, yu, yl = split_terms(dv, n, eps, cu, cl, log_pay, 0.0)
        if not ok:
            return 0, math.inf, math.nan
        if n >= 3 and yl == 0.0:
            # the lower stages are empty: the two-stage vehicle, the smaller count of the tie
            ok2, lm2, sh2, _s, _u, _l = split_terms(dv, 2, eps, cu, cl, log_pay, 0.0)
            return 2, lm2, sh2
        return n, lm0, share
    bound = log_pay + _limit_bound(dv, eps, cu, cl)
    best = math.inf
    best_n = 0
    best_lm0 = math.inf
    best_share = math.nan
    s_prev = 0.0
    s_prev2 = 0.0
    for n in range(1, nmax + 1):
        # s grows with n: the Newton iteration starts from the last two counts' s, extrapolated
        guess = 2.0 * s_prev - s_prev2 if s_prev2 > 0.0 else s_prev
        ok, lm0, share, s, yu, yl = split_terms(dv, n, eps, cu, cl, log_pay, guess)
        if s == s:
            s_prev2 = s_prev
            s_prev = s
        if ok:
            phi = lm0 + c_rel * n
            if phi < best:
                best, best_n, best_lm0, best_share = phi, n, lm0, share
        if n >= 3 and best_n > 0 and bound + c_rel * (n + 1) >= best:
            break
    return best_n, best_lm0, best_share


@nb.njit(**_JIT)
def _drag_of(q_drag, lm0, share):
    """dv_drag = q m1^(2/3) / m0 [m/s] with m1 = share m0 (Eqs. drag, adrag)."""
    if q_drag == 0.0:
        return 0.0
    return q_drag * math.exp((2.0 * math.log(share) - lm0) / 3.0)


@nb.njit(**_JIT)
def _terms(dv, eps, cu, cl, log_pay, c_rel, nmax, fixed_n):
    """(n, log m0, m1/m0) of the chosen (or the fixed) stage count at dv."""
    if fixed_n > 0:
        ok, lm0, share, _s, _u, _l = split_terms(dv, fixed_n, eps, cu, cl, log_pay, 0.0)
        if ok:
            return fixed_n, lm0, share
        return 0, math.inf, math.nan
    return choose_split(dv, eps, cu, cl, log_pay, c_rel, nmax)


@nb.njit(**_JIT)
def _fixed_point(v_base, q_drag, pbar, eps, cu, cl, log_pay, c_rel, nmax, fixed_n, hist):
    """The drag fixed point of the budget kernel (:func:`sfuq._kernel._fixed_point`, the same
    seed, Aitken steps, cycle test and 1e-6 stop): (dv_drag, iterations, converged, n, log m0,
    m1/m0)."""
    dv_drag = DRAG_SEED_PER_BAR * pbar
    prev = dv_drag
    plain = False
    n = 0
    lm0 = math.inf
    share = math.nan
    it = 0
    for it in range(1, MAX_DRAG_ITERATIONS + 1):
        n, lm0, share = _terms(v_base + dv_drag, eps, cu, cl, log_pay, c_rel, nmax, fixed_n)
        hist[it - 1] = n
        if it >= CYCLE_PASSES and hist[it - 1] != hist[it - 2]:
            cycle = True
            for k in range(it - CYCLE_PASSES, it - 2):
                if hist[k] != hist[k + 2]:
                    cycle = False
                    break
            if cycle:
                return dv_drag, it, False, n, lm0, share
        if n == 0:
            return dv_drag, it, False, n, lm0, share
        new_drag = _drag_of(q_drag, lm0, share)
        if abs(new_drag - dv_drag) <= DRAG_RTOL * abs(new_drag):
            return dv_drag, it, True, n, lm0, share
        nxt = new_drag
        if plain and it >= 2 and hist[it - 1] == hist[it - 2]:
            nxt = _aitken(prev, dv_drag, new_drag)
        plain = nxt == new_drag
        prev = dv_drag
        dv_drag = nxt
    return dv_drag, it, False, n, lm0, share


@nb.njit(**_JIT)
def _own_fixed_point(n, v_base, q_drag, eps, cu, cl, log_pay):
    """Self-consistent drag of the n-stage vehicle, d = drag_n(v_base + d), by bisection (as
    :func:`sfuq._kernel._own_fixed_point`); -1 when it cannot be built without drag."""
    ok, lm0, share, _s, _u, _l = split_terms(v_base, n, eps, cu, cl, log_pay, 0.0)
    if not ok:
        return -1.0
    lo = 0.0
    hi = _drag_of(q_drag, lm0, share)
    if hi == 0.0:
        return 0.0
    for _ in range(200):
        ok, lm0, share, _s, _u, _l = split_terms(v_base + hi, n, eps, cu, cl, log_pay, 0.0)
        if not ok:
            break
        if _drag_of(q_drag, lm0, share) - hi < 0.0:
            break
        lo = hi
        hi = 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        ok, lm0, share, _s, _u, _l = split_terms(v_base + mid, n, eps, cu, cl, log_pay, 0.0)
        if ok and _drag_of(q_drag, lm0, share) - mid >= 0.0:
            lo = mid
        else:
            hi = mid
    return lo


@nb.njit(**_JIT)
def _fallback(v_base, q_drag, eps, cu, cl, log_pay, c_rel, nmax, fixed_n, low):
    """Every stage count sized at its own self-consistent drag, the lowest m0 R_s^-n kept (ties
    to the smaller n), as :func:`sfuq._kernel._fallback`: stage counts in order of their
    objective without drag (a lower bound, kept in ``low``), until it reaches the best.
    Returns (drag loss [m/s], n, log m0, m1/m0), n = 0 when nothing can be built."""
    best = math.inf
    best_drag = 0.0
    best_n = 0
    best_lm0 = math.inf
    best_share = math.nan
    n_lo = fixed_n if fixed_n > 0 else 1
    n_hi = fixed_n if fixed_n > 0 else nmax
    for n in range(n_lo, n_hi + 1):
        ok, lm0, _sh, _s, _u, _l = split_terms(v_base, n, eps, cu, cl, log_pay, 0.0)
        low[n] = lm0 + c_rel * n if ok else math.inf
    while True:
        n = 0
        lowest = math.inf
        for k in range(n_lo, n_hi + 1):
            if low[k] < lowest:
                lowest = low[k]
                n = k
        if n == 0 or lowest > best:
            break
        low[n] = math.inf
        d = _own_fixed_point(n, v_base, q_drag, eps, cu, cl, log_pay)
        if d < 0.0:
            continue
        ok, lm0, share, _s, _u, _l = split_terms(v_base + d, n, eps, cu, cl, log_pay, 0.0)
        if not ok:
            continue
        obj = lm0 + c_rel * n
        if obj < best or (obj == best and n < best_n):
            best = obj
            best_drag = d
            best_n, best_lm0, best_share = n, lm0, share
    return best_drag, best_n, best_lm0, best_share


@nb.njit(**_JIT)
def _vehicle(v, mu, radius_re, reliability, fixed_n, work):
    """One vehicle from its input row v (order of :data:`INPUT_NAMES`, planet mass mu [Earth
    masses] and measured radius [Earth radii, NaN: Eq. radius] given apart): the kernel's
    FLOAT_OUTPUTS then INT_OUTPUTS then (binding code, converged)."""
    pbar, eps, isp_u, isp_l, cd, rs, twr, dp, beta, pay = (v[1], v[2], v[3], v[4], v[5], v[6],
                                                          v[7], v[8], v[9], v[10])
    temp, rho_f, ar, lg, mdot_f1, dp0 = v[11], v[12], v[13], v[14], v[15], v[16]
    n_max_eng, m0_max, n_max = v[18], v[19], v[20]
    mass = mu * EARTH_MASS
    if radius_re > 0.0:
        radius = radius_re * EARTH_RADIUS
    else:
        radius = EARTH_RADIUS * math.exp(beta * math.log(mu))  # Eq. (radius)
    g = G * mass / (radius * radius)
    v_esc = math.sqrt(2.0 * G * mass / radius)
    dv_grav = _gravity_loss(g, twr, lg)
    rho_s = pbar * BAR * AIR_MOLAR_MASS / (GAS_CONSTANT * temp)
    h = GAS_CONSTANT * temp / (AIR_MOLAR_MASS * g)  # Eq. (expatmo)
    a_net = (twr - 1.0) * g
    area_coef = math.pi / 4.0 * math.exp((2.0 / 3.0) * (math.log(4.0 / (rho_f * ar * math.pi))
                                                        + math.log1p(-eps)))
    q_drag = (rho_s * area_coef * cd * math.sqrt(2.0 * a_net) * h * math.sqrt(h)
              * DRAG_INTEGRAL_PAPER)
    cu = isp_u * G0
    cl = isp_l * G0
    log_rs = math.log(rs)
    c_rel = -log_rs if reliability else 0.0
    nmax = int(n_max)
    log_pay = math.log(pay)
    v_base = v_esc + dv_grav
    dv_drag, it, converged, n, lm0, share = _fixed_point(v_base, q_drag, pbar, eps, cu, cl,
                                                         log_pay, c_rel, nmax, fixed_n, work)
    if not converged:
        dv_drag, n, lm0, share = _fallback(v_base, q_drag, eps, cu, cl, log_pay, c_rel, nmax,
                                           fixed_n, work)
    dv = v_base + dv_drag
    conv = 1 if converged else 0
    if n == 0:
        return (math.inf, math.inf, math.inf, 0.0, math.inf, dv, v_esc, g, dv_grav, dv_drag,
                dv_drag / dv, 0, -1, it, STAGING, conv)
    m0 = math.exp(lm0)
    demand = twr * m0 * g / (isp_l * G0) * dp / (mdot_f1 * dp0)  # Eqs. (mdot), (neng)
    if demand < 9.0e18:
        engines = int(math.ceil(demand))
    else:
        engines = 9_000_000_000_000_000_000
    if reliability and engines > n_max_eng:
        code = ENGINES
    elif m0 > m0_max:
        code = LAUNCH_MASS
    else:
        code = NONE
    r_mission = math.exp(n * log_rs)
    return (m0, m0 * share, demand, r_mission, m0 / r_mission,
            dv, v_esc, g, dv_grav, dv_drag, dv_drag / dv, n, engines, it, code, conv)


@nb.njit(**_JIT)
def _gather(inputs, shape, strides, j, idx, row):
    """Inputs of flat element j of the broadcast grid (C order) into row."""
    nd = shape.shape[0]
    rem = j
    for d in range(nd - 1, -1, -1):
        idx[d] = rem % shape[d]
        rem //= shape[d]
    for i in range(N_INPUTS):
        o = 0
        for d in range(nd):
            o += idx[d] * strides[i, d]
        row[i] = inputs[i][o]


@nb.njit(**_JIT)
def _work(inputs):
    """Scratch of one thread: MAX_DRAG_ITERATIONS + 1 and max_stages + 2 entries."""
    return np.zeros(max(int(inputs[MAX_STAGES_INPUT].max()) + 2, MAX_DRAG_ITERATIONS + 1))


@nb.njit(**_JIT)
def solve_flat(inputs, shape, strides, reliability, start, stop, fout, iout, bout):
    """Elements start..stop-1 of the broadcast grid into fout, iout and bout (the layout of
    :func:`sfuq._kernel.solve_flat`; bout row 2, the geophysical screen, is left to the
    caller)."""
    work = _work(inputs)
    idx = np.empty(shape.shape[0], dtype=np.int64)
    row = np.empty(N_INPUTS)
    for j in range(start, stop):
        _gather(inputs, shape, strides, j, idx, row)
        r = _vehicle(row, row[0], row[RADIUS_INPUT], reliability, 0, work)
        c = j - start
        fout[0, c] = r[0]
        fout[1, c] = r[1]
        fout[2, c] = r[2]
        fout[3, c] = r[3]
        fout[4, c] = r[4]
        fout[5, c] = r[5]
        fout[6, c] = r[6]
        fout[7, c] = r[7]
        fout[8, c] = r[8]
        fout[9, c] = r[9]
        fout[10, c] = r[10]
        iout[0, c] = r[11]
        iout[1, c] = r[12]
        iout[2, c] = r[13]
        bout[0, c] = r[14]
        bout[1, c] = r[15]
        bout[2, c] = 0


# ----------------------------------------------------------------------------------------------
# Ceiling: the first planet mass at which the optimized vehicle is infeasible.

@nb.njit(**_JIT)
def _margin(v, mu, reliability, fixed_n, work):
    """(margin [log units], n, binding code) at planet mass mu on the model's mass-radius
    relation: min(log(floor(N_max) / demand), log(m0_max / m0)), < 0 infeasible, -inf when no
    vehicle exists; ``fixed_n`` > 0 holds the stage count."""
    r = _vehicle(v, mu, math.nan, reliability, fixed_n, work)
    if r[14] == STAGING:
        return -math.inf, r[11], r[14]
    m = math.log(v[19] / r[0])
    if reliability:
        cap = math.floor(v[18])
        if cap <= 0.0:
            return -math.inf, r[11], r[14]
        me = math.log(cap / r[2])
        if me < m:
            m = me
    return m, r[11], r[14]


@nb.njit(**_JIT)
def _bracket(v, reliability, mu, n, m_hi, work):
    """Steps of factor 1.5 from mu, where V_n (n stages held) is feasible: (g, f_g, b, f_b), the
    last step where V_n is feasible and the next one, with V_n's margins; b = inf when V_n is
    feasible up to m_hi (g = m_hi then)."""
    g = mu
    fg = _margin(v, g, reliability, n, work)[0]
    while g < m_hi:
        b = min(g * 1.5, m_hi)
        fb = _margin(v, b, reliability, n, work)[0]
        if fb < 0.0:
            return g, fg, b, fb
        g, fg = b, fb
    return g, fg, math.inf, fg


@nb.njit(**_JIT)
def _refine(v, reliability, a, fa, b, fb, n, tol, work):
    """V_n's crossing between a (feasible, margin fa) and b (infeasible, fb) to a bracket
    narrower than tol: Illinois regula falsi, bisection where a margin is infinite."""
    side = 0
    while b - a > tol:
        if fb == -math.inf or fa == math.inf:
            c = 0.5 * (a + b)
        else:
            c = b - fb * (b - a) / (fb - fa)
            c = min(max(c, a + 0.1 * tol), b - 0.1 * tol)
        fc = _margin(v, c, reliability, n, work)[0]
        if fc >= 0.0:
            a, fa = c, fc
            if side == 1:
                fb *= 0.5
            side = 1
        else:
            b, fb = c, fc
            if side == -1:
                fa *= 0.5
            side = -1
    return a, b


@nb.njit(**_JIT)
def _check(v, reliability, mu, x, n, tol, work):
    """The optimized vehicle at x > mu, where V_n is feasible from mu on. Returns (action,
    mass, n, code): action 0, n* = n and feasible at x (go on); 1, the next tooth starts at
    ``mass`` with ``n``; 2, ``mass`` is the ceiling with binding ``code``."""
    fx, nx, cx = _margin(v, x, reliability, 0, work)
    if fx >= 0.0 and nx > n:
        # more stages: lighter than V_n where V_n is feasible (m0 R_s^-n* <= m0_n R_s^-n)
        return 1, x, nx, cx
    if nx != n and nx > 0:
        # fewer stages somewhere in (mu, x]: where n* leaves n, bisected
        lo = mu
        hi = x
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            if _margin(v, mid, reliability, 0, work)[1] != n:
                hi = mid
            else:
                lo = mid
        ft, nt, ct = _margin(v, hi, reliability, 0, work)
        if ft < 0.0:
            return 2, hi, nt, ct
        return 1, hi, nt, ct
    if fx < 0.0:
        # infeasible where V_n is not (the two drag iterations straddle the edge)
        lo = mu
        hi = x
        code = cx
        while hi - lo > tol:
            mid = 0.5 * (lo + hi)
            fm, nm, cm = _margin(v, mid, reliability, 0, work)
            if fm < 0.0:
                hi, code = mid, cm
            else:
                lo = mid
        return 2, hi, nx, code
    return 0, x, n, cx


@nb.njit(**_JIT)
def _ceiling_one(v, reliability, m_lo, m_hi, tol, work):
    """Ceiling [Earth masses] and binding code for one parameter set and pressure.

    One tooth of the sawtooth at a time, from m_lo up (as :func:`sfuq._kernel._ceiling_one`).
    At a feasible mass mu with n* = n, the n-stage vehicle V_n is followed by steps of factor
    1.5 to the last feasible step g and then, by regula falsi, to its crossing [a, b] (width
    tol). Where n* = n the optimized vehicle is V_n; where n* > n it is lighter
    (m0 R_s^-n* <= m0_n R_s^-n), so feasible wherever V_n is. The optimized vehicle is solved at
    g, at a and at b (:func:`_check`):

    - more stages and feasible at g or a: the next tooth starts there;
    - fewer stages: the mass t where n* leaves n is bisected to tol; infeasible at t, t is the
      ceiling, else the next tooth starts at t;
    - infeasible at g or a with n stages: the first infeasible mass above mu is bisected;
    - infeasible at b: b is the ceiling;
    - feasible at b with more stages: n* stepped up inside the bracket, which is bisected for a
      mass where the n-stage optimum is infeasible (a tooth narrower than tol), else the next
      tooth starts at b.

    Assumes that V_n's margin falls with mass and that n* does not leave n and return between
    two masses where it is n, checked against brute-force grids in the tests. Returns (inf, 0)
    when feasible up to m_hi, (m_lo, code) when infeasible at m_lo.
    """
    f0, n, code = _margin(v, m_lo, reliability, 0, work)
    if f0 < 0.0:
        return m_lo, code
    mu = m_lo
    for _ in range(10000):
        g, fg, b, fb = _bracket(v, reliability, mu, n, m_hi, work)
        if g > mu:
            act, mass, n2, c2 = _check(v, reliability, mu, g, n, tol, work)
            if act == 2:
                return mass, c2
            if act == 1:
                mu, n = mass, n2
                continue
        if b == math.inf:
            return math.inf, NONE
        a, b = _refine(v, reliability, g, fg, b, fb, n, tol, work)
        if a > g:
            act, mass, n2, c2 = _check(v, reliability, mu, a, n, tol, work)
            if act == 2:
                return mass, c2
            if act == 1:
                mu, n = mass, n2
                continue
        fb, nb_, cb = _margin(v, b, reliability, 0, work)
        if fb < 0.0:
            return b, cb
        if nb_ > n:
            lo = a
            hi = b
            while hi - lo > 1e-3 * tol:
                mid = 0.5 * (lo + hi)
                fm, nm, cm = _margin(v, mid, reliability, 0, work)
                if nm > n:
                    hi = mid
                elif fm < 0.0:
                    return mid, cm
                else:
                    lo = mid
        elif nb_ == n:
            # V_n infeasible at b, the optimized n-stage vehicle not: the two drag iterations
            # straddle the edge
            b = b + tol
            fb, nb_, cb = _margin(v, b, reliability, 0, work)
            if fb < 0.0:
                return b, cb
        if nb_ <= 0:
            return math.nan, STAGING
        mu = b
        n = nb_
    return math.nan, STAGING


@nb.njit(**_JIT)
def ceiling_flat(inputs, shape, strides, reliability, m_lo, m_hi, tol, start, stop, mass_out,
                 code_out):
    """Ceilings for elements start..stop-1 of the broadcast grid (planet mass input ignored)."""
    work = _work(inputs)
    idx = np.empty(shape.shape[0], dtype=np.int64)
    row = np.empty(N_INPUTS)
    for j in range(start, stop):
        _gather(inputs, shape, strides, j, idx, row)
        c = j - start
        mass_out[c], code_out[c] = _ceiling_one(row, reliability, m_lo, m_hi, tol, work)
