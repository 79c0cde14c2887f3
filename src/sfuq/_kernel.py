"""Compiled core of the coupled model (numba). Plain SI floats in, plain arrays out.

The iteration is the reference path's (:mod:`sfuq.reference`); the stage search is smarter.
Working with log masses, an n-stage vehicle has

    phi(n) = log m_pay + min(n, 2) g_u(D/n) + max(n - 2, 0) g_l(D/n) - n log R_s,
    g(x) = log f(x) = x/c + log(1 - eps) - log(1 - eps exp(x/c)),   c = Isp g0,

and n* = argmin phi over n = 1 .. max_stages (ties to the smaller n). Every derivative of g is
positive at 0 (g is a series in eps exp(x/c)), so g is convex, increasing, and g(x) >= x g'(0).

Stopping the scan (:func:`_certified`). For n >= 3 write phi(m) = log m_pay + D (g_l(x) + C)/x
+ 2 kappa(x) with x = D/m, C = -log R_s and kappa = g_u - g_l. When c_u >= c_l, kappa is
concave and decreasing, so kappa'(x) <= kappa'(0) = -delta, delta = (1/c_l - 1/c_u)/(1 - eps).
Then x^2 d phi / dx <= F(x) = D (x g_l' - g_l - C) - 2 delta x^2. F starts at -D C <= 0 and
F'(x) = x (D g_l''(x) - 4 delta) changes sign at most once (g_l'' grows), so F <= 0 on (0, x_n]
as soon as F(x_n) <= 0: then phi is non-decreasing in m on [n, inf) and no larger stage count
can win (strong certificate, usually one or two counts past n*). Otherwise
the linear bound g(x) >= x / (c (1 - eps)) gives phi(m) >= A + min(B/n, 0) + C n for all m >= n,
A = log m_pay + D / (c_l (1 - eps)), B = 2 D (1/c_u - 1/c_l)/(1 - eps) (weak certificate).
Without the reliability penalty (C = 0) neither applies and every n is bounded (below).

Starting the scan (:func:`_phi_lower`). Polynomial lower bounds of phi, with e^u >= T5(u) and
-log(1 - q) >= sum_{i <= 7} q^i / i, cost a quarter of an exact evaluation and are within
3e-5 per stage of phi near the optimum (u <= 0.6, q = eps e^u <= 0.25: the remainder of T5 is
below e^u u^6 / 720). They are taken from the first buildable n to their first rise; exact
terms follow from their minimum upward to a certificate, and below it only where the bound does
not exceed the best by SKIP_MARGIN. About 2.7 exact evaluations instead of 9 in the first pass
on the default priors. The first-pass bounds are computed 12 stage counts at a time in a loop
with no branch, which numba/LLVM vectorizes (AVX2): 8% faster than one at a time. Up to n^
they do not increase with n, so a later pass passes over all of them when the one at n^ - 1
cannot win.

Later drag passes (warm). phi_n is convex in D, so its tangent at the D where it was last
evaluated bounds it below at any other D; only stage counts whose bound can still beat the best
are evaluated again, and the certificate above the scanned range is carried over the same way.
The previous choice is moved to the new D by a sixth-order Taylor series in each stage
(:func:`_taylor_step`: no exp or log, within 1e-14 of a fresh sizing, 2 ulps of phi in the
tests) when the per-stage step is below TAYLOR_STEP and the remainder bound below TAYLOR_ERROR
(in about 90% of the second passes, whose D moved from the seed, and in the last ones), and sized
again otherwise.

Drag fixed point. The reference path's iteration from the 118 m/s-per-bar seed, with Aitken's
extrapolation after two plain passes at the same stage count; when it cycles between stage
counts or finds nothing buildable, every stage count is sized at its own self-consistent drag
(bisection) and the lowest expected mass is kept (:func:`_fallback`).

Input layout: the wrapper passes every input as a 1-D array plus, per input, its element strides
in the broadcast shape (0 along broadcast axes), so no broadcast copy of the inputs is made; the
drivers gather BLOCK elements at a time.

Implementation: numba counts references to arrays with atomic operations whenever an array is
passed to a compiled function that is not inlined, or taken out of a tuple. The helpers below
therefore return tuples of scalars and share one work array per thread (:func:`make_work`),
passed as a borrowed view with no count (:func:`_borrow`): 77 atomic operations per vehicle,
which had taken a third of the time, became none. The vehicle, its drag fixed point and the
stage search are inlined into the drivers (numba-level ``inline='always'``): 9% faster, for
a longer first compilation after an install or an edit (35-50 s instead of 10 s; then cached).
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import compiler
from .atmosphere import DRAG_INTEGRAL_PAPER
from .constants import AIR_MOLAR_MASS, BAR, EARTH_MASS, EARTH_RADIUS, G0, GAS_CONSTANT, G
from .conventions import BINDING_NAMES
from .geophysics import LOG_RA_THRESHOLD, LOG_RM_THRESHOLD
from .planet import gravity_loss
from .reference import CYCLE_PASSES, DRAG_RTOL, DRAG_SEED_PER_BAR, MAX_DRAG_ITERATIONS, aitken

# numba's decorators, or the interpreter's when this source runs as sfuq._jit.interpreted()
nb, intrinsic, types = compiler(__name__)

# Input order of the kernel: planet mass, surface pressure, the Params fields in table order,
# then the measured planet radius (NaN: R = R_E mu^beta, Eq. radius).
INPUT_NAMES = (
    "planet_mass", "surface_pressure",
    "structural_fraction", "isp_upper", "isp_lower", "drag_coefficient", "stage_reliability",
    "thrust_to_weight", "pump_pressure_rise", "mass_radius_exponent", "payload_mass",
    "surface_temperature", "propellant_density", "tank_aspect_ratio", "gravity_loss_earth",
    "engine_mass_flow", "reference_pump_pressure_rise", "pump_efficiency", "max_engines",
    "max_launch_mass", "max_stages", "planet_radius",
)
N_INPUTS = len(INPUT_NAMES)
PARAM_INPUTS = INPUT_NAMES[2:-1]
"""The inputs taken from :class:`sfuq.params.Params`, in kernel order."""
MAX_STAGES_INPUT = INPUT_NAMES.index("max_stages")
RADIUS_INPUT = INPUT_NAMES.index("planet_radius")

# Float outputs, in order (see sfuq.model.Solution).
FLOAT_OUTPUTS = (
    "launch_mass", "first_stage_mass", "engine_demand", "mission_reliability", "expected_mass",
    "delta_v", "escape_velocity", "surface_gravity", "gravity_loss", "drag_loss", "drag_fraction",
)
INT_OUTPUTS = ("stages", "engines", "drag_iterations")
FLAG_OUTPUTS = ("binding_code", "drag_converged", "spacefaring")
"""int8 outputs: the binding constraint's code, and two booleans (as 0/1)."""
N_FLOAT = len(FLOAT_OUTPUTS)
N_INT = len(INT_OUTPUTS)
N_FLAG = len(FLAG_OUTPUTS)

# binding codes: indices in sfuq.conventions.BINDING_NAMES
NONE, ENGINES, LAUNCH_MASS, STAGING = (BINDING_NAMES.index(k)
                                       for k in ("none", "engines", "launch_mass", "staging"))

LOG_MASS_MAX = 709.0
"""A vehicle heavier than exp(709) kg (the float64 limit) counts as one that cannot be built,
as in the reference path, where the stage masses overflow."""
_JIT = dict(cache=True, nogil=True, fastmath=False, error_model="numpy")


# Rows of the work array (one per thread, reused across vehicles): stage-count tangents of the
# warm passes, the search state, the stage counts of the drag passes and (MEMO) the terms of
# the last parameter values seen. The compiled helpers take this one array and return
# scalars, so the loops touch no reference counts.
PHI, SLOPE, DREF, WS, HIST, INV, GLP, UB, EB, MEMO = 0, 1, 2, 3, 4, 5, 6, 7, 8, 9


_UNBUILDABLE = (False, math.inf, 0.0, math.nan, math.nan, math.inf, math.inf, 0.0)
"""What :func:`_stage_terms` returns for a stage count that cannot be built."""


@nb.njit(**_JIT)
def _stage_terms(dv, n, eps, cu, cl, log_pay, log1m):
    """Exact terms of the n-stage vehicle at total delta-v dv [m/s].

    Returns (ok, log m0 [log kg] (phi without the reliability term), d log m0 / d dv [s/m],
    g_l(x), g_l'(x) (lower-stage log growth and its derivative [s/m], NaN for n <= 2), u and
    exp(u) of the bottom stage (u = dv_i / c [-]), the largest per-stage derivative g'(x)
    [s/m]); ok is False when a stage cannot be built.
    """
    x = dv / n
    uu = x / cu
    eu = math.exp(uu)
    qu = eps * eu
    if qu >= 1.0:
        return _UNBUILDABLE
    # Eq. (mwet) as a log growth factor; log(1 - q) rather than log1p(-q): 1 - q is exact for
    # q >= 1/2 and the absolute error below that is 1e-16, and log is twice as fast
    gu = uu + log1m - math.log(1.0 - qu)
    gup = 1.0 / (cu * (1.0 - qu))
    if n <= 2:
        lm0 = log_pay + n * gu
        if lm0 > LOG_MASS_MAX:
            return _UNBUILDABLE
        return True, lm0, gup, math.nan, math.nan, uu, eu, gup
    ul = x / cl
    el = math.exp(ul)
    ql = eps * el
    if ql >= 1.0:
        return _UNBUILDABLE
    gl = ul + log1m - math.log(1.0 - ql)
    glp = 1.0 / (cl * (1.0 - ql))
    lm0 = log_pay + 2.0 * gu + (n - 2) * gl
    if lm0 > LOG_MASS_MAX:
        return _UNBUILDABLE
    return True, lm0, (2.0 * gup + (n - 2) * glp) / n, gl, glp, ul, el, max(gup, glp)


@nb.njit(**_JIT)
def _bounds(dv, eps, cu, cl, log_pay):
    """Constants (delta, A, B) of :func:`_certified` at total delta-v dv."""
    inv1m = 1.0 / (1.0 - eps)
    delta = (1.0 / cl - 1.0 / cu) * inv1m if cu >= cl else -1.0
    return delta, log_pay + dv / cl * inv1m, 2.0 * dv * (1.0 / cu - 1.0 / cl) * inv1m


@nb.njit(**_JIT)
def _certified(dv, n, lm0, gl, glp, c_rel, best_phi, delta, a_lb, b_lb):
    """A value V <= phi(m) for every m >= n, or -inf when none is proven; lm0, gl, glp are n's
    terms (:func:`_stage_terms`) and delta, a_lb, b_lb the constants of :func:`_bounds` at dv.

    Strong certificate (c_u >= c_l, n >= 3, C > 0): with x = dv/n, if
    dv (x g_l'(x) - g_l(x) - C) <= 2 delta x^2, delta = (1/c_l - 1/c_u)/(1 - eps), then phi is
    non-decreasing in m on [n, inf) (module docstring), so V = phi(n). Weak bound otherwise:
    phi(m) >= A + min(B/n, 0) + C n for all m >= n >= 3, used when it reaches best_phi.
    """
    if n < 3 or c_rel <= 0.0:
        return -math.inf
    if delta >= 0.0:
        x = dv / n
        if dv * (x * glp - gl - c_rel) <= 2.0 * delta * x * x:
            return lm0 + c_rel * n
    lb = a_lb + min(b_lb / n, 0.0) + c_rel * n
    return lb if lb >= best_phi else -math.inf


@nb.njit(**_JIT)
def _first_buildable(dv, cu, cl, log_eps_inv):
    """A stage count below which no vehicle can be built: a stage needs dv/n < c log(1/eps),
    the upper stages always and the lower ones once n >= 3 (which is forced when n_u >= 2)."""
    n = int(dv / (cu * log_eps_inv))
    if n >= 2:
        n = max(n, int(dv / (cl * log_eps_inv)))
    if n < 1:
        n = 1
    return n


SKIP_MARGIN = 1.0e-10
"""A stage count is passed over only when its lower bound beats the best objective by more than
this [log units]: far above the rounding of either, so the choice is the exact argmin's."""
LB_ONLY = -1.0
"""Row SLOPE marker of a stage count known only by its lower bound (:func:`_phi_lower`)."""


_JIT_FMA = dict(_JIT, fastmath={"contract"})
"""The lower bounds may fuse multiply-adds: that only makes them more accurate."""


@nb.njit(inline="always", **_JIT_FMA)
def _lower_q_sum(u, eps):
    """(q_lb, S): q_lb = eps T5(u) <= eps e^u and S = sum_{i <= 7} q_lb^i / i, the pieces of
    :func:`_lower_g`, with no branch (so that :func:`_phi_lower_block` runs on vector lanes)."""
    u2 = u * u
    t = (1.0 + u) + u2 * ((0.5 + u * (1.0 / 6.0)) + u2 * (1.0 / 24.0 + u * (1.0 / 120.0)))
    q = eps * t
    q2 = q * q
    s = q * ((1.0 + q * 0.5) + q2 * ((1.0 / 3.0 + q * 0.25)
                                     + q2 * ((0.2 + q * (1.0 / 6.0)) + q2 * (1.0 / 7.0))))
    return q, s


@nb.njit(**_JIT_FMA)
def _lower_g(u, eps, log1m):
    """Lower bound of g = u + log(1 - eps) - log(1 - eps e^u) for u >= 0 with no
    transcendental function; inf when the stage certainly cannot be built.

    e^u >= T5(u) (Taylor polynomial to u^5, all terms positive) gives q = eps e^u >= q_lb =
    eps T5(u), and -log(1 - q) = sum q^i / i >= sum_{i <= 7} q_lb^i / i. Both polynomials in
    Estrin's form, for a short dependency chain (:func:`_lower_q_sum`).
    """
    q, s = _lower_q_sum(u, eps)
    if q >= 1.0:
        return math.inf
    return u + log1m + s


@nb.njit(**_JIT_FMA)
def _phi_lower(dv, n, inv_n, eps, icu, icl, log_pay, log1m, c_rel):
    """A lower bound of phi(n) = log m0(n) + C n [log kg] at total delta-v dv [m/s] with no
    transcendental function and no division (inv_n = 1/n, icu = 1/c_u, icl = 1/c_l [s/m]);
    inf when a stage certainly cannot be built (:func:`_lower_g`). Within 3e-5 per stage near
    the optimum, where u = dv_i / c is about 0.3-0.6 and q = eps e^u below 0.25.
    """
    x = dv * inv_n
    gu = _lower_g(x * icu, eps, log1m)
    if n <= 2:
        return log_pay + n * gu + c_rel * n
    return log_pay + 2.0 * gu + (n - 2) * _lower_g(x * icl, eps, log1m) + c_rel * n


LB_BLOCK = 12
"""Stage counts whose first-pass lower bounds are computed together (one vectorized loop)."""


@nb.njit(**_JIT_FMA)
def _phi_lower_block(dv, m0, m1, eps, icu, icl, log_pay, log1m, c_rel, phi, slope, dref, inv):
    """:func:`_phi_lower` for n = m0 .. m1-1 into phi (row PHI of the work array), with the
    marker LB_ONLY in slope (row SLOPE) and dv in dref (row DREF); inv is row INV. For n >= 3
    the loop body has no branch (an unbuildable stage is selected away), so that it runs on
    vector lanes: the rows are passed one by one because the vectorizer does not split one 2-D
    array into non-overlapping rows.
    """
    for n in range(m0, min(m1, 3)):
        phi[n] = _phi_lower(dv, n, inv[n], eps, icu, icl, log_pay, log1m, c_rel)
    for n in range(max(m0, 3), m1):
        x = dv * inv[n]
        uu = x * icu
        ul = x * icl
        qu, su = _lower_q_sum(uu, eps)
        ql, sl = _lower_q_sum(ul, eps)
        gu = uu + log1m + su
        gl = ul + log1m + sl
        fn = float(n)
        lb = log_pay + 2.0 * gu + (fn - 2.0) * gl + c_rel * fn
        phi[n] = math.inf if (qu >= 1.0) | (ql >= 1.0) else lb
    for n in range(m0, m1):
        slope[n] = LB_ONLY
        dref[n] = dv


@nb.njit(inline="always", **_JIT)
def _record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb):
    """Keep phi(n) [log kg], its slope d phi / d dv [s/m], g_l' and the bottom stage's u and
    E, taken at dv [m/s], in the work array (inf and 0 when n cannot be built); return phi(n)."""
    w[DREF, n] = dv
    if ok:
        phi = lm0 + c_rel * n
        w[PHI, n] = phi
        w[SLOPE, n] = slope
        w[GLP, n] = glp if n > 2 else 0.0
        w[UB, n] = ub
        w[EB, n] = eb
        return phi
    w[PHI, n] = math.inf
    w[SLOPE, n] = 0.0
    return math.inf


TAYLOR_STEP = 2.0e-2
"""Largest per-stage step b = |d dv| / (n c) [-] over which a stored stage count is moved by
:func:`_taylor_step` instead of sized again; the step is taken only where its remainder bound
is below TAYLOR_ERROR."""
TAYLOR_ERROR = 1.0e-15
"""Largest bound of the remainder of :func:`_taylor_step`, summed over the stages [log units]."""


@nb.njit(**_JIT_FMA)
def _stage_series(r, b):
    """One stage moved by b = d u (u = dv_i / c [-]), from r = 1/(1 - q), q = eps e^u: returns
    (the change of g [-] to sixth order, e^b - 1 to seventh order, the bound of the seventh-order
    term over the step).

    With g = u + log(1 - eps) - log(1 - eps e^u) and t = r (r - 1) = q r^2, the derivatives in
    u are g1 = r, g2 = t, g3 = t (2r - 1), g4 = t (6t + 1), g5 = t (2r - 1)(12t + 1),
    g6 = t (120 t^2 + 30 t + 1), g7 = t (2r - 1)(360 t^2 + 60 t + 1) (each derivative of
    -log(1 - q) is a polylogarithm of q: rational in q, polynomial in r). The bound takes g7 at
    r (1 + 2|b| r), above r all along the step (dr/du = t < r^2).
    """
    t = r * (r - 1.0)
    s = 2.0 * r - 1.0
    c3 = t * s * (1.0 / 6.0)
    c4 = t * (6.0 * t + 1.0) * (1.0 / 24.0)
    c5 = t * s * (12.0 * t + 1.0) * (1.0 / 120.0)
    c6 = t * (t * (120.0 * t + 30.0) + 1.0) * (1.0 / 720.0)
    dg = b * (r + b * (0.5 * t + b * (c3 + b * (c4 + b * (c5 + b * c6)))))
    em1 = b * (1.0 + b * (0.5 + b * (1.0 / 6.0 + b * (1.0 / 24.0 + b * (
        1.0 / 120.0 + b * (1.0 / 720.0 + b * (1.0 / 5040.0)))))))
    rm = r * (1.0 + 2.0 * abs(b) * r)
    tm = rm * (rm - 1.0)
    b2 = b * b
    rem = (tm * (2.0 * rm - 1.0) * (tm * (360.0 * tm + 60.0) + 1.0) * (b2 * b2 * b2 * abs(b))
           * (1.0 / 5040.0))
    return dg, em1, rem


@nb.njit(inline="always", **_JIT)
def _taylor_step(w, n, dv, cu, cl, icu, icl, c_rel):
    """phi(n), log m0, u and E of the bottom stage moved from the stored dv to dv [m/s] by a
    sixth-order Taylor step in each stage (:func:`_stage_series`), or ok = False when the step
    is longer than TAYLOR_STEP per stage or its remainder bound exceeds TAYLOR_ERROR.

    r = 1/(1 - q) of each stage is c g' from the stored slopes (g_u' = (n s - (n-2) g_l')/2),
    and the new one r / (1 - (r - 1)(e^b - 1)); the moved entry is stored like a fresh sizing,
    so it can be moved again. No exp and no log: the second drag pass moves the previous choice
    from the seed's budget this way (per-stage steps of about 0.004), the last pass by about
    1e-6.
    """
    dd = dv - w[DREF, n]
    s1 = w[SLOPE, n]
    glp = w[GLP, n]
    if w[PHI, n] == math.inf or s1 <= 0.0:
        return False, 0.0, 0.0, 0.0, 0.0
    step = dd * w[INV, n]
    bu = step * icu
    if n <= 2:
        ru = cu * s1
        dgu, eu1, remu = _stage_series(ru, bu)
        if abs(bu) > TAYLOR_STEP or n * remu > TAYLOR_ERROR:
            return False, 0.0, 0.0, 0.0, 0.0
        dlm0 = n * dgu
        slope1 = ru / (1.0 - (ru - 1.0) * eu1) * icu
        glp1 = 0.0
        db, e_db = bu, eu1
    else:
        bl = step * icl
        ru = cu * (0.5 * (n * s1 - (n - 2) * glp))
        rl = cl * glp
        dgu, eu1, remu = _stage_series(ru, bu)
        dgl, el1, reml = _stage_series(rl, bl)
        if (max(abs(bu), abs(bl)) > TAYLOR_STEP or ru < 1.0
                or 2.0 * remu + (n - 2) * reml > TAYLOR_ERROR):
            return False, 0.0, 0.0, 0.0, 0.0
        dlm0 = 2.0 * dgu + (n - 2) * dgl
        gup1 = ru / (1.0 - (ru - 1.0) * eu1) * icu
        glp1 = rl / (1.0 - (rl - 1.0) * el1) * icl
        slope1 = (2.0 * gup1 + (n - 2) * glp1) * w[INV, n]
        db, e_db = bl, el1
    phi = w[PHI, n] + dlm0
    ub = w[UB, n] + db
    eb = w[EB, n] + w[EB, n] * e_db
    w[DREF, n] = dv
    w[PHI, n] = phi
    w[SLOPE, n] = slope1
    w[GLP, n] = glp1
    w[UB, n] = ub
    w[EB, n] = eb
    return True, phi, phi - c_rel * n, ub, eb


@nb.njit(inline="always", **_JIT)
def _keep_certificate(w, value, slope_bound, dv):
    """Keep the certified lower bound above the scanned range, its slope bound and its dv."""
    w[WS, 5] = value
    w[WS, 6] = slope_bound
    w[WS, 7] = dv


@nb.njit(inline='always', **_JIT)
def _choose_stages(dv, dv_floor, eps, lei, log1m, cu, cl, log_pay, c_rel, nmax, warm, w):
    """Global argmin over n = 1..nmax of phi(n) = log m0(n) + C n (Eq. nstar in logs).

    dv and dv_floor (the drag-free delta-v, <= dv in every pass) are in m/s. Cold (warm =
    False): the cheap lower bounds of :func:`_phi_lower`, taken at dv_floor so that they hold
    in every later pass, run upward from the first buildable n to their first rise; from their
    minimum n^ the exact terms are taken
    upward until a certificate (:func:`_certified`) shows that no larger n can win, then
    downward only where the lower bound does not already exceed the best by SKIP_MARGIN.
    phi(n) and d phi / d dv (or the lower bound and the marker LB_ONLY) are kept in rows PHI and
    SLOPE of the work array ``w`` with the dv they were taken at in row DREF; row WS = [cold dv,
    lo, hi, last n, (fixed-n drag seed), certified value above hi, its slope bound, its dv,
    smallest bound below n^, n^]. The first-pass bounds are computed LB_BLOCK at a time
    (:func:`_phi_lower_block`, on vector lanes).
    Warm: phi_n is convex and increasing in dv, so phi_n(dv) >= phi_n(dref_n) + (dv - dref_n)
    slope_n, and a lower bound taken at dref_n <= dv still holds; only stage counts whose
    bound can beat the best are evaluated again; the certificate above the range is carried
    over the same way and renewed if it fails.

    Returns (n*, log m0, m1/m0 of the bottom stage); n* = 0 when no n can be built.
    """
    best_phi = math.inf
    best_n = 0
    best_lm0 = math.inf
    best_ub = math.inf
    best_eb = math.inf
    delta, a_lb, b_lb = _bounds(dv, eps, cu, cl, log_pay)
    icu = 1.0 / cu
    icl = 1.0 / cl
    # d phi_n / d dv >= 1 / (c_max (1 - eps)) for every n (each g' >= 1/(c (1 - eps))), so a
    # bound taken at dv_floor <= dv rises by at least (dv - dv_floor) s_lo
    s_lo = 1.0 / (max(cu, cl) * (1.0 - eps))
    if not warm:
        nfb = _first_buildable(dv, cu, cl, lei)
        w[WS, 0] = dv
        w[WS, 5] = -math.inf  # no certificate above the scanned range (yet)
        w[WS, 1] = nfb
        # 1. lower bounds up to their first rise past a finite minimum
        n_hat = 0
        lb_min = math.inf
        m = nfb
        rising = False
        while m <= nmax and not rising:
            m_end = min(m + LB_BLOCK, nmax + 1)
            _phi_lower_block(dv_floor, m, m_end, eps, icu, icl, log_pay, log1m, c_rel, w[PHI],
                             w[SLOPE], w[DREF], w[INV])
            while m < m_end:
                lb = w[PHI, m]
                if lb < lb_min:
                    lb_min = lb
                    n_hat = m
                elif lb > lb_min:
                    rising = True
                    break
                m += 1
        if n_hat == 0:
            # every stage count certainly has an unbuildable stage
            w[WS, 2] = min(m, nmax)
            w[WS, 3] = 0
            w[WS, 8] = -math.inf
            return 0, math.inf, math.inf
        # the bounds below n^ do not increase with n: the one at n^ - 1 is their minimum, and
        # while it exceeds the best by SKIP_MARGIN a warm pass can pass over them all at once
        w[WS, 8] = w[PHI, n_hat - 1] if n_hat > nfb else math.inf
        w[WS, 9] = n_hat
        # 2. exact terms from n^ upward to a certificate
        n = n_hat
        top = n
        prev_phi = -math.inf  # n^ is near the optimum: test the certificate there already
        while n <= nmax:
            if c_rel <= 0.0 and n > n_hat:
                # no certificate without the reliability penalty: bound before sizing
                lb = _phi_lower(dv, n, w[INV, n], eps, icu, icl, log_pay, log1m, c_rel)
                if lb > best_phi + SKIP_MARGIN:
                    w[PHI, n] = lb
                    w[SLOPE, n] = LB_ONLY
                    w[DREF, n] = dv
                    top = n
                    n += 1
                    continue
            ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, n, eps, cu, cl, log_pay, log1m)
            top = n
            phi = _record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb)
            if ok:
                falling_fast = phi - prev_phi <= -c_rel
                prev_phi = phi
                if phi < best_phi:
                    best_phi, best_n, best_lm0, best_ub, best_eb = phi, n, lm0, ub, eb
                # while phi still falls by more than C per stage count the optimum lies further
                # on: skip the test there (skipping can only lengthen the scan, never end it)
                if not falling_fast:
                    cert = _certified(dv, n, lm0, gl, glp, c_rel, best_phi, delta, a_lb, b_lb)
                    if cert != -math.inf:
                        _keep_certificate(w, cert, gmax, dv)
                        break
            n += 1
        w[WS, 2] = top
        # 3. below n^: exact terms only where the lower bound could still win
        for m in range(n_hat - 1, nfb - 1, -1):
            if w[PHI, m] + (dv - dv_floor) * s_lo > best_phi + SKIP_MARGIN:
                continue
            if (_phi_lower(dv, m, w[INV, m], eps, icu, icl, log_pay, log1m, c_rel)
                    > best_phi + SKIP_MARGIN):
                continue
            ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, m, eps, cu, cl, log_pay, log1m)
            phi = _record(w, m, dv, ok, lm0, slope, c_rel, glp, ub, eb)
            w[WS, 8] = -math.inf  # an exact entry below n^: no skipping them all at once
            if ok and phi <= best_phi:  # ties to the smaller n
                best_phi, best_n, best_lm0, best_ub, best_eb = phi, m, lm0, ub, eb
    else:
        lo = int(w[WS, 1])
        hi = int(w[WS, 2])
        d = dv - w[WS, 0]  # against the cold scan, below whose range nothing was buildable
        # the previous choice first, to set a good bound
        nprev = int(w[WS, 3])
        if nprev > 0:
            # a short step (the last pass): Taylor; otherwise sized again
            ok, phi, lm0, ub, eb = _taylor_step(w, nprev, dv, cu, cl, icu, icl, c_rel)
            if not ok:
                ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, nprev, eps, cu, cl,
                                                                 log_pay, log1m)
                phi = _record(w, nprev, dv, ok, lm0, slope, c_rel, glp, ub, eb)
            if ok:
                best_phi, best_n, best_lm0, best_ub, best_eb = phi, nprev, lm0, ub, eb
        # below the stored range: only if dv fell, smaller n may have become buildable
        if d < 0.0:
            for n in range(_first_buildable(dv, cu, cl, lei), lo):
                if (_phi_lower(dv, n, w[INV, n], eps, icu, icl, log_pay, log1m, c_rel)
                        > best_phi + SKIP_MARGIN):
                    continue
                ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, n, eps, cu, cl, log_pay,
                                                                 log1m)
                # recorded: if it wins, the next pass moves it from this entry (an entry left
                # from an earlier vehicle must never be taken for it)
                phi = _record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb)
                if ok and (phi < best_phi or (phi == best_phi and n < best_n)):
                    best_phi, best_n, best_lm0, best_ub, best_eb = phi, n, lm0, ub, eb
        # the bounds below the cold scan's n^ (row WS, 8 their minimum) can all be passed over
        # when even their minimum, taken at dv_floor <= dv, exceeds the best
        start = lo
        if w[WS, 8] > best_phi + SKIP_MARGIN:
            start = int(w[WS, 9])
        for n in range(start, hi + 1):
            if n == nprev:
                continue
            s = w[SLOPE, n]
            if s == LB_ONLY:
                # taken at dref <= dv (dv_floor in the first pass): it rises by at least
                # (dv - dref) s_lo; when that is not enough, the bound at this dv is tighter
                dd = dv - w[DREF, n]
                if dd >= 0.0 and w[PHI, n] + dd * s_lo > best_phi + SKIP_MARGIN:
                    continue
                if (_phi_lower(dv, n, w[INV, n], eps, icu, icl, log_pay, log1m, c_rel)
                        > best_phi + SKIP_MARGIN):
                    continue
            elif w[PHI, n] == math.inf:
                if dv >= w[DREF, n]:
                    continue
            elif w[PHI, n] + (dv - w[DREF, n]) * s > best_phi:
                continue
            ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, n, eps, cu, cl, log_pay, log1m)
            phi = _record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb)
            if n < w[WS, 9]:
                w[WS, 8] = -math.inf
            if ok and (phi < best_phi or (phi == best_phi and n < best_n)):
                best_phi, best_n, best_lm0, best_ub, best_eb = phi, n, lm0, ub, eb
        # above the scanned range: phi_m(dv_c) >= V for all m >= hi at the certificate's dv_c;
        # by convexity in dv and g' increasing, phi_m(dv) >= V + (dv - dv_c) s with s the
        # largest per-stage derivative at hi when dv < dv_c and the smallest, 1/(c_max (1 -
        # eps)), when dv > dv_c. Only when that bound fails is the scan extended.
        if w[WS, 5] > -math.inf and hi < nmax:
            dc = dv - w[WS, 7]
            if dc < 0.0:
                bound = w[WS, 5] + dc * w[WS, 6]
            else:
                bound = w[WS, 5] + dc / (max(cu, cl) * (1.0 - eps))
            if bound <= best_phi:
                w[WS, 5] = -math.inf
                n = hi + 1
                while n <= nmax:
                    ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, n, eps, cu, cl,
                                                                         log_pay, log1m)
                    phi = _record(w, n, dv, ok, lm0, slope, c_rel, glp, ub, eb)
                    w[WS, 2] = n
                    if ok:
                        if phi < best_phi or (phi == best_phi and n < best_n):
                            best_phi, best_n, best_lm0, best_ub, best_eb = phi, n, lm0, ub, eb
                        cert = _certified(dv, n, lm0, gl, glp, c_rel, best_phi, delta, a_lb,
                                          b_lb)
                        if cert != -math.inf:
                            _keep_certificate(w, cert, gmax, dv)
                            break
                    n += 1
    w[WS, 3] = best_n
    if best_n == 0:
        return 0, math.inf, math.inf
    return best_n, best_lm0, _bottom_share(best_ub, best_eb, eps)


_aitken = nb.njit(**_JIT)(aitken)
_gravity_loss = nb.njit(**_JIT)(gravity_loss)


@nb.njit(**_JIT)
def _period_two(w, it, passes):
    """Whether the last ``passes`` stage counts (row HIST of w) alternate a, b, a, b, ..."""
    for k in range(it - passes, it - 2):
        if w[HIST, k] != w[HIST, k + 2]:
            return False
    return True


@nb.njit(inline='always', **_JIT)
def _fixed_point(v_base, q_drag, pbar, eps, lei, log1m, cu, cl, log_pay, c_rel, nmax, fixed_n,
                 w):
    """The drag fixed point (Sec. 2.5).

    Returns (dv_drag [m/s], iterations, converged, n*, log m0, m1/m0) of the
    last vehicle sized; w[HIST, k] receives the stage count chosen at pass k + 1. With a fixed
    stage count the iteration starts from w[WS, 4] when it is set (>= 0): the ceiling search
    solves the same stage count at nearby masses, and the fixed point does not depend on where
    the iteration starts. When the last two passes kept the stage count and were linked by a
    plain step, the next drag is Aitken's extrapolation of the three iterates
    (:func:`sfuq.reference.aitken`): the iteration converges to the same fixed point and the
    same 1e-6 test, in one pass fewer.
    """
    dv_drag = DRAG_SEED_PER_BAR * pbar
    if fixed_n > 0 and w[WS, 4] >= 0.0:
        dv_drag = w[WS, 4]
    it = 0
    prev = dv_drag
    plain = False
    n = 0
    lm0 = math.inf
    share = math.inf
    for it in range(1, MAX_DRAG_ITERATIONS + 1):
        dv = v_base + dv_drag
        if fixed_n > 0:
            ok, lm0_f, slope, gl, glp, ub, eb, gmax = _stage_terms(dv, fixed_n, eps, cu, cl,
                                                                 log_pay, log1m)
            if ok:
                n, lm0, share = fixed_n, lm0_f, _bottom_share(ub, eb, eps)
            else:
                n = 0
                w[WS, 4] = -1.0
        else:
            n, lm0, share = _choose_stages(dv, v_base, eps, lei, log1m, cu, cl, log_pay, c_rel,
                                           nmax, it > 1, w)
        w[HIST, it - 1] = n
        if (it >= CYCLE_PASSES and w[HIST, it - 1] != w[HIST, it - 2]
                and _period_two(w, it, CYCLE_PASSES)):
            # the stage count alternates between two values: a 2-cycle that cannot converge
            return dv_drag, it, False, n, lm0, share
        if n == 0:
            # nothing can be built at this iterate (the seed or an overshoot may be far above
            # the self-consistent drag): settle it with the fallback
            return dv_drag, it, False, n, lm0, share
        new_drag = _drag_of(q_drag, lm0, share)
        if abs(new_drag - dv_drag) <= DRAG_RTOL * abs(new_drag):
            if fixed_n > 0:
                w[WS, 4] = dv_drag
            return dv_drag, it, True, n, lm0, share
        nxt = new_drag
        if plain and it >= 2 and w[HIST, it - 1] == w[HIST, it - 2]:
            nxt = _aitken(prev, dv_drag, new_drag)
        plain = nxt == new_drag
        prev = dv_drag
        dv_drag = nxt
    return dv_drag, it, False, n, lm0, share


@nb.njit(**_JIT)
def _bottom_share(ub, eb, eps):
    """m1 / m0 [-] from u = dv_i / c of the bottom stage and eb = exp(u).

    m1 = m_above (E - 1)/(1 - eps E) and m0 = m_above + m1 (Eq. mwet) give
    m1 / m0 = (1 - 1/E)/(1 - eps); expm1 where 1 - 1/E would lose digits.
    """
    if ub > 0.125:
        return (eb - 1.0) / (eb * (1.0 - eps))
    return -math.expm1(-ub) / (1.0 - eps)


@nb.njit(**_JIT)
def _drag_of(q_drag, lm0, share):
    """dv_drag = q m1^(2/3) / m0 [m/s] with m1 = share m0 (Eqs. drag, adrag)."""
    if q_drag == 0.0:
        return 0.0
    return q_drag * math.exp((2.0 * math.log(share) - lm0) / 3.0)


@nb.njit(**_JIT)
def _own_fixed_point(n, v_base, q_drag, eps, cu, cl, log_pay):
    """Self-consistent drag of the n-stage vehicle by bisection: d = drag_n(v_base + d).

    F(d) = drag_n(v_base + d) - d is >= 0 at d = 0 and negative near the largest buildable
    budget (m0 diverges there and the drag per unit mass vanishes); the bracket is widened from
    [0, drag_n(v_base)] by doubling until F < 0 at its top, then bisected until its ends are
    adjacent floats. The bracket is kept in d, not in the budget v_base + d, so that a drag below
    the resolution of the budget is still found (a 1e72 kg vehicle has a drag of 1e-19 m/s on a
    40 km/s budget). Nothing coarser will do next to the buildability edge, where the drag-
    dominated vehicles of small planets under hundreds of bar settle: log m0 changes by
    1 / (c (1 - eps E)) per m/s of budget there, and a stop at 1e-13 of d had left a vehicle
    with 1 - eps E = 7e-16 at its own drag 47 times too light (and chosen over a lighter one).
    Returns the drag loss [m/s], or -1 when the n-stage vehicle cannot be built without drag.
    """
    log1m = math.log1p(-eps)
    ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(v_base, n, eps, cu, cl, log_pay, log1m)
    if not ok:
        return -1.0
    lo = 0.0
    hi = _drag_of(q_drag, lm0, _bottom_share(ub, eb, eps))
    if hi == 0.0:
        return 0.0
    # drag_n can grow with the budget for many small stages (m1/m0 grows), so widen the bracket
    # until F(hi) < 0
    for _ in range(200):
        ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(v_base + hi, n, eps, cu, cl, log_pay,
                                                             log1m)
        if not ok:
            break
        if _drag_of(q_drag, lm0, _bottom_share(ub, eb, eps)) - hi < 0.0:
            break
        lo = hi
        hi = 2.0 * hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid <= lo or mid >= hi:
            break
        ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(v_base + mid, n, eps, cu, cl,
                                                             log_pay, log1m)
        if ok and _drag_of(q_drag, lm0, _bottom_share(ub, eb, eps)) - mid >= 0.0:
            lo = mid
        else:
            hi = mid
    return lo


@nb.njit(**_JIT)
def _fallback(v_base, q_drag, eps, cu, cl, log_pay, c_rel, nmax, fixed_n, w):
    """When the drag iteration does not converge (it cycles between stage counts near a switch,
    or oscillates when the drag loss exceeds a few km/s), size every stage count at its own
    self-consistent drag and keep the lowest m0 R_s^-n (ties to the smaller n); with fixed_n,
    only that count. Same rule as :func:`sfuq.reference.solve_one`.

    Returns (drag loss [m/s], n, log m0, m1/m0 of the bottom stage), n = 0 when nothing can be
    built. phi_n grows with the drag, so phi_n without drag is a lower bound of phi_n at its own
    drag (kept in row PHI of w): stage counts are bisected in order of that bound, and the
    search stops when the bound reaches the best objective found.
    """
    log1m = math.log1p(-eps)
    best = math.inf
    best_drag = 0.0
    best_n = 0
    best_lm0 = math.inf
    best_share = math.inf
    n_lo = fixed_n if fixed_n > 0 else 1
    n_hi = fixed_n if fixed_n > 0 else nmax
    for n in range(n_lo, n_hi + 1):
        ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(v_base, n, eps, cu, cl, log_pay, log1m)
        w[PHI, n] = lm0 + c_rel * n if ok else math.inf
    while True:
        n = 0
        low = math.inf
        for k in range(n_lo, n_hi + 1):
            if w[PHI, k] < low:
                low = w[PHI, k]
                n = k
        if n == 0 or low > best:
            break
        w[PHI, n] = math.inf
        d = _own_fixed_point(n, v_base, q_drag, eps, cu, cl, log_pay)
        if d < 0.0:
            continue
        ok, lm0, slope, gl, glp, ub, eb, gmax = _stage_terms(v_base + d, n, eps, cu, cl, log_pay,
                                                         log1m)
        if not ok:
            continue
        obj = lm0 + c_rel * n
        if obj < best or (obj == best and n < best_n):
            best = obj
            best_drag = d
            best_n, best_lm0, best_share = n, lm0, _bottom_share(ub, eb, eps)
    return best_drag, best_n, best_lm0, best_share


@nb.njit(inline='always', **_JIT)
def _vehicle(mu, log_mu, radius_re, pbar, eps, isp_u, isp_l, cd, rs, twr, dp, beta, pay, temp,
             rho_f, ar, lg, mdot_f1, dp0, eta, n_max_eng, m0_max, n_max, reliability, fixed_n, w):
    """Solve one vehicle: returns the FLOAT_OUTPUTS then the INT_OUTPUTS, in order.

    ``log_mu`` is log(mu) (the driver shares it with the geophysical screen). ``radius_re`` is a
    measured planet radius [Earth radii], or NaN for the model's R = R_E mu^beta (Eq. radius);
    gravity, escape speed and everything after them take whichever radius applies. The terms that
    depend on the parameters alone (logs of the payload, R_s and eps, the tank cross-section)
    are kept in row MEMO of ``w`` with the values they came from, and taken from there when the
    next vehicle has the same ones: the ceiling search solves one parameter set at many masses,
    and a fixed payload is shared by every vehicle of a study.

    ``fixed_n > 0`` sizes that stage count instead of optimizing (used by the ceiling search).
    If the drag iteration cycles between stage counts (about 1 vehicle in 10^4 near a switch),
    each stage count is sized at its own self-consistent drag and the lowest m0 R_s^-n is kept
    (the same rule as :func:`sfuq.reference.solve_one`); drag_converged says whether the
    paper's iteration converged (1) or the fallback settled the vehicle (0). ``w`` is the work
    array of :func:`make_work`.
    """
    mass = mu * EARTH_MASS
    if radius_re > 0.0:  # a measured radius (NaN compares False: the model's)
        radius = radius_re * EARTH_RADIUS
    else:
        radius = EARTH_RADIUS * math.exp(beta * log_mu)  # Eq. (radius)
    g = G * mass / (radius * radius)
    v_esc = math.sqrt(2.0 * G * mass / radius)  # Eq. (dvbudget)
    dv_grav = _gravity_loss(g, twr, lg)  # Eq. (dvbudget), sfuq.planet.gravity_loss
    rho_s = pbar * BAR * AIR_MOLAR_MASS / (GAS_CONSTANT * temp)
    h = GAS_CONSTANT * temp / (AIR_MOLAR_MASS * g)  # Eq. (expatmo)
    a_net = (twr - 1.0) * g
    if pay != w[MEMO, 0]:
        w[MEMO, 0] = pay
        w[MEMO, 1] = math.log(pay)
    if rs != w[MEMO, 2]:
        w[MEMO, 2] = rs
        w[MEMO, 3] = math.log(rs)
    if rho_f != w[MEMO, 5] or ar != w[MEMO, 6]:
        w[MEMO, 5] = rho_f
        w[MEMO, 6] = ar
        w[MEMO, 10] = math.log(4.0 / (rho_f * ar * math.pi))
        w[MEMO, 4] = math.nan  # the area below depends on them too
    if eps != w[MEMO, 4]:
        w[MEMO, 4] = eps
        w[MEMO, 7] = math.log1p(-eps)
        w[MEMO, 8] = -math.log(eps)
        # dv_drag = q_drag m1^(2/3) / m0 (Eqs. drag, adrag and the tank geometry of Sec. 2.5):
        # the cross-section per kg^(2/3) of the bottom stage is pi/4 d^2 with the tank width
        # d = (4 (1 - eps) / (rho_f AR pi))^(1/3) [m kg^-1/3]
        w[MEMO, 9] = math.pi / 4.0 * math.exp((2.0 / 3.0) * (w[MEMO, 10] + w[MEMO, 7]))
    log_pay = w[MEMO, 1]
    log_rs = w[MEMO, 3]
    log1m = w[MEMO, 7]
    lei = w[MEMO, 8]
    area_coef = w[MEMO, 9]
    q_drag = (rho_s * area_coef * cd * math.sqrt(2.0 * a_net) * h * math.sqrt(h)
              * DRAG_INTEGRAL_PAPER)
    cu = isp_u * G0
    cl = isp_l * G0
    c_rel = -log_rs if reliability else 0.0
    nmax = int(n_max)
    v_base = v_esc + dv_grav

    dv_drag, it, converged, n, lm0, share = _fixed_point(v_base, q_drag, pbar, eps, lei, log1m,
                                                      cu, cl, log_pay, c_rel, nmax, fixed_n, w)
    if not converged:
        dv_drag, n, lm0, share = _fallback(v_base, q_drag, eps, cu, cl, log_pay, c_rel, nmax,
                                        fixed_n, w)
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


@intrinsic
def _as_f64_pointer(typingctx, address):
    """The float64 pointer at an integer address (for :func:`_borrow`)."""
    sig = types.CPointer(types.float64)(types.intp)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


@nb.njit(**_JIT)
def _borrow(w):
    """A view of the 2-D work array w with no reference count of its own.

    numba counts references to an array with atomic operations each time it is passed to a
    compiled function; a view made by ``carray`` from a bare pointer has no count, so passing it
    costs nothing. The caller keeps ``w`` alive (and uses it after the last use of the view).
    """
    return nb.carray(_as_f64_pointer(w.ctypes.data), w.shape)


@nb.njit(**_JIT)
def make_work(nmax):
    """The work array of one thread for stage counts up to nmax (rows PHI .. MEMO).

    Row WS holds the search state (see :func:`_choose_stages`, 10 entries); row MEMO the last
    parameter values seen and their terms (:func:`_vehicle`): payload, its log, R_s, its log,
    eps, rho_f, AR, log(1 - eps), -log(eps), the cross-section per kg^(2/3), log(4/(rho_f AR
    pi)) (11 entries).
    """
    w = np.zeros((10, max(nmax + 2, MAX_DRAG_ITERATIONS + 1, 11)))
    for n in range(1, nmax + 2):
        w[INV, n] = 1.0 / n
    w[WS, 4] = -1.0
    w[MEMO, :] = math.nan  # no parameter seen yet (inputs are never NaN)
    return w


BLOCK = 256
"""Elements gathered from the inputs and written to the outputs together by the drivers."""


@nb.njit(**_JIT)
def _gather(inputs, shape, strides, j0, m, idx, buf):
    """Inputs of flat elements j0 .. j0+m-1 of the broadcast grid (C order) into buf[:m, :]."""
    nd = shape.shape[0]
    if nd == 1:
        for i in range(N_INPUTS):
            a = inputs[i]
            s = strides[i, 0]
            for k in range(m):
                buf[k, i] = a[(j0 + k) * s]
        return
    for k in range(m):
        rem = j0 + k
        for d in range(nd - 1, -1, -1):
            idx[k, d] = rem % shape[d]
            rem //= shape[d]
    for i in range(N_INPUTS):
        a = inputs[i]
        for k in range(m):
            o = 0
            for d in range(nd):
                o += idx[k, d] * strides[i, d]
            buf[k, i] = a[o]


def empty_outputs(size):
    """The output arrays of :func:`solve_flat` for ``size`` elements: (fout, iout, bout)."""
    return (np.empty((N_FLOAT, size)), np.empty((N_INT, size), dtype=np.int64),
            np.empty((N_FLAG, size), dtype=np.int8))


@nb.njit(**_JIT)
def _scratch(inputs, shape):
    """One thread's work array (:func:`make_work`), and the index and input blocks of
    :func:`_gather`."""
    return (make_work(int(inputs[MAX_STAGES_INPUT].max())),
            np.empty((BLOCK, shape.shape[0]), dtype=np.int64), np.empty((BLOCK, N_INPUTS)))


@nb.njit(**_JIT)
def _geophysics_plausible(log_mu, beta):
    """Robust convection and an active dynamo at planet mass exp(log_mu) [Earth masses] and
    mass-radius exponent beta [-]: :func:`sfuq.geophysics.geophysics_plausible`, same tests."""
    a = 0.2 + 0.5 + 0.84 + (0.75 * (1.0 - 2.0 * beta) - 0.175)
    b = (0.5 + 2.0 * beta) / 3.0 + beta
    return a * log_mu >= LOG_RA_THRESHOLD and b * log_mu >= LOG_RM_THRESHOLD


@nb.njit(**_JIT)
def solve_flat(inputs, shape, strides, reliability, start, stop, fout, iout, bout):
    """Solve elements start..stop-1 of the broadcast grid into fout[:, k] (FLOAT_OUTPUTS),
    iout[:, k] (INT_OUTPUTS, int64) and bout[:, k] (FLAG_OUTPUTS, int8)."""
    w_owner, idx, v = _scratch(inputs, shape)
    w = _borrow(w_owner)
    for j0 in range(start, stop, BLOCK):
        m = min(BLOCK, stop - j0)
        _gather(inputs, shape, strides, j0, m, idx, v)
        for k in range(m):
            log_mu = math.log(v[k, 0])
            r = _vehicle(v[k, 0], log_mu, v[k, RADIUS_INPUT], v[k, 1], v[k, 2], v[k, 3],
                         v[k, 4], v[k, 5], v[k, 6], v[k, 7], v[k, 8], v[k, 9], v[k, 10],
                         v[k, 11], v[k, 12], v[k, 13], v[k, 14], v[k, 15], v[k, 16], v[k, 17],
                         v[k, 18], v[k, 19], v[k, 20], reliability, 0, w)
            c = j0 - start + k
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
            # the screen scales with mass and beta even where the radius is measured
            bout[2, c] = 1 if r[14] == NONE and _geophysics_plausible(log_mu, v[k, 9]) else 0
    w_owner[WS, 0] = 0.0  # w_owner outlives its borrowed view w


# ----------------------------------------------------------------------------------------------
# Ceiling: the first planet mass at which the optimized vehicle is infeasible.

@nb.njit(**_JIT)
def _margin(v, mu, reliability, fixed_n, w):
    """Feasibility margin of a vehicle at planet mass mu [log units]; < 0 means infeasible.

    Returns (margin, stage count, binding code) with margin = min(log(floor(N_max) / demand),
    log(m0_max / m0)), -inf when no vehicle exists. With ``fixed_n`` the stage count is held
    fixed; otherwise it is optimized.
    """
    # the ceiling is a mass on the model's mass-radius relation: no measured radius
    r = _vehicle(mu, math.log(mu), math.nan, v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8],
                 v[9], v[10], v[11], v[12], v[13], v[14], v[15], v[16], v[17], v[18], v[19],
                 v[20], reliability, fixed_n, w)
    if r[14] == STAGING:
        return -math.inf, r[11], r[14]
    m = math.log(v[19] / r[0])
    if reliability:
        cap = np.floor(v[18])
        if cap <= 0.0:
            return -math.inf, r[11], r[14]
        me = math.log(cap / r[2])
        if me < m:
            m = me
    return m, r[11], r[14]


@nb.njit(inline="always", **_JIT)
def _geometric_bracket(v, reliability, mu, n, m_hi, w):
    """Steps of factor 1.5 from planet mass mu [Earth masses], where the n-stage vehicle V_n is
    feasible: returns (g, f_g, b, f_b), the last step where V_n is feasible and the next one,
    with V_n's margins [log units]; b = g = m_hi when V_n is feasible up to m_hi."""
    g = mu
    fg = _margin(v, g, reliability, n, w)[0]
    while g < m_hi:
        b = min(g * 1.5, m_hi)
        fb = _margin(v, b, reliability, n, w)[0]
        if fb < 0.0:
            return g, fg, b, fb
        g, fg = b, fb
    return g, fg, g, fg


@nb.njit(inline="always", **_JIT)
def _regula_falsi(v, reliability, a, fa, b, fb, n, tol, w):
    """The crossing of V_n between a (feasible, margin fa) and b (infeasible, fb) to ``tol``:
    regula falsi (Illinois), bisection when a side is -inf. Returns (a, b), b - a <= tol."""
    side = 0
    while b - a > tol:
        if fb == -math.inf or fa == math.inf:
            c = 0.5 * (a + b)
        else:
            c = b - fb * (b - a) / (fb - fa)
            lo_c = a + 0.1 * tol
            hi_c = b - 0.1 * tol
            if c < lo_c:
                c = lo_c
            elif c > hi_c:
                c = hi_c
        fc = _margin(v, c, reliability, n, w)[0]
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


@nb.njit(inline="always", **_JIT)
def _fewer_stages(v, reliability, mu, n, n_seen, at, tol, w):
    """n* = n_seen < n was found at mass ``at`` above mu, where V_n is feasible from mu to
    about ``at``: V_n is no certificate where n* < n. Returns (found, mass, code, mu, n): the
    tooth is tracked again from mu with n_seen when that vehicle is feasible at mu; otherwise
    the mass where n* first falls below n is bisected to ``tol``, and is the ceiling (found)
    if the optimized vehicle is infeasible there, or the new start of the search."""
    w[WS, 4] = -1.0  # the fixed-n drag seed of another stage count
    if _margin(v, mu, reliability, n_seen, w)[0] >= 0.0:
        return False, 0.0, NONE, mu, n_seen
    lo = mu
    hi = at
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        if _margin(v, mid, reliability, 0, w)[1] < n:
            hi = mid
        else:
            lo = mid
    fo, n_opt, code = _margin(v, hi, reliability, 0, w)
    w[WS, 4] = -1.0
    return fo < 0.0, hi, code, hi, n_opt


@nb.njit(inline="always", **_JIT)
def _first_infeasible(v, reliability, lo, hi, tol, w):
    """Bisection to ``tol`` of the optimized vehicle's feasibility between planet masses lo
    (feasible) and hi (infeasible) [Earth masses], for the rare mass where it is infeasible
    although the tracked fixed-count vehicle is not: returns (the infeasible end, binding
    code)."""
    fo, n_opt, code = _margin(v, hi, reliability, 0, w)
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        fm, nm, cm = _margin(v, mid, reliability, 0, w)
        if fm < 0.0:
            hi, code = mid, cm
        else:
            lo = mid
    return hi, code


@nb.njit(inline="always", **_JIT)
def _fewer_stage_crossings(v, reliability, mu_r, g, m_hi, best, code, n, tol, w):
    """Crossings of vehicles with fewer stages than the tracked count n, below ``best``, once
    a tooth was searched again with a smaller count (:func:`_fewer_stages`).

    The count the search then tracks is n* at one mass only; between mu_r (where it started
    again) and ``best`` n* can dip below it (on small planets at high pressure it falls from
    about 12 at 0.1 Earth masses to 4 and climbs back, tooth by tooth), where V_n is no
    certificate. The tooth whose crossing is missed is then one of n - 1 stages whose own
    crossing falls just before n* steps up to n. For k = n - 1, n - 2, ... V_k's crossing is
    located (from g, the last step of the last tooth, when V_k is feasible there: it is then
    feasible below g too; else from mu_r) and the optimized vehicle solved at its infeasible
    end b: infeasible there and more than ``tol`` below ``best``, b is the new ceiling and
    the next smaller count is tried; with more than k stages optimal at b the k-stage tooth is
    not where the optimum is, and the check stops, as it does when V_k is feasible up to
    ``best``. Returns (ceiling, binding code)."""
    k = n - 1
    while k >= 1:
        w[WS, 4] = -1.0  # the fixed-n drag seed of another stage count
        fk = _margin(v, g, reliability, k, w)[0]
        start = g
        if fk < 0.0:
            start = mu_r
            if _margin(v, mu_r, reliability, k, w)[0] < 0.0:
                break
        top = best if best < m_hi else m_hi
        if start >= top:
            break
        gk, fgk, bk, fbk = _geometric_bracket(v, reliability, start, k, top, w)
        if fbk >= 0.0:
            break
        a, b = _regula_falsi(v, reliability, gk, fgk, bk, fbk, k, tol, w)
        fo, n_opt, c = _margin(v, b, reliability, 0, w)
        if fo < 0.0 and b < best - tol:
            best, code = b, c
        if n_opt > k or fo >= 0.0:
            break
        k -= 1
    w[WS, 4] = -1.0
    return best, code


@nb.njit(**_JIT)
def _ceiling_one(v, reliability, m_lo, m_hi, tol, w):
    """Ceiling [Earth masses] and binding code for one parameter set and pressure.

    From the lower bound upward, one tooth of the sawtooth at a time. At a feasible mass M the
    vehicle with n stages held fixed (V_n) stays feasible up to its own crossing c_n. Wherever
    the optimized vehicle has n* >= n stages it is at least as light as V_n (m0 R_s^-n* <=
    m0_n R_s^-n with R_s <= 1), so it is feasible there too; where n* < n, V_n, with more
    stages than the optimum, can be lighter and proves nothing (drag-dominated small planets
    at high pressure: n* can start near 20 at 0.1 Earth masses and fall to 12 before it rises
    again). V_n is followed by steps of factor 1.5 to the last feasible step g, and its
    crossing is then located by regula falsi to a bracket [a, b] of width ``tol``; the
    optimized vehicle is solved at g (when above M), at a and, if it still has n stages there,
    at b:

    - n* < n at any of them: the tooth is searched again with the smaller count
      (:func:`_fewer_stages`);
    - infeasible at g or a, where V_n is not (the two drag iterations straddle the edge): the
      crossing below is bisected (:func:`_first_infeasible`);
    - n* > n at g or a: n* stepped up before V_n's crossing, and the next tooth starts there;
    - n stages at a, infeasible at b: b is the ceiling;
    - n stages at a, more and feasible at b: n* stepped up inside the bracket, possibly after
      V_n crossed: the bracket is bisected for a mass where the n-stage optimum is infeasible
      (a tooth narrower than ``tol``), else the next tooth starts at b.

    Once a tooth was searched again with fewer stages, the ceiling found is checked against
    the crossings of vehicles with fewer stages still (:func:`_fewer_stage_crossings`): n* may
    have dipped below the tracked count between the masses where it was solved.

    Returns (inf, 0) when feasible up to ``m_hi``, (m_lo, code) when already infeasible at
    ``m_lo``. Assumes that V_n's margin falls with mass and that n* does not dip below n
    between two masses where it is at least n (checked against brute-force grids in the tests).
    """
    mu = m_lo
    w[WS, 4] = -1.0  # no fixed-n drag to start from yet
    f0, n, code = _margin(v, mu, reliability, 0, w)
    if f0 < 0.0:
        return m_lo, code
    mass = math.nan
    done = False  # mass and code hold the ceiling
    restarted = False  # a tooth was searched again with fewer stages (first from mu_r)
    mu_r = mu
    g = mu
    for _ in range(10000):
        g, fg, b, fb = _geometric_bracket(v, reliability, mu, n, m_hi, w)
        if g > mu:
            fo, n_opt, code = _margin(v, g, reliability, 0, w)
            if 0 < n_opt < n:
                found, mass, code, mu, n = _fewer_stages(v, reliability, mu, n, n_opt, g, tol, w)
                mu_r = mu if not restarted else mu_r
                restarted = True
                if found:
                    done = True
                    break
                continue
            if fo < 0.0:
                mass, code = _first_infeasible(v, reliability, mu, g, tol, w)
                done = True
                break
            if n_opt > n:
                mu, n = g, n_opt
                continue
        if fb >= 0.0:  # V_n, and the optimized vehicle with it, feasible up to m_hi
            mass, code = math.inf, NONE
            done = True
            break
        a, b = _regula_falsi(v, reliability, g, fg, b, fb, n, tol, w)
        if a > g:
            fo, n_opt, code = _margin(v, a, reliability, 0, w)
            if 0 < n_opt < n:
                found, mass, code, mu, n = _fewer_stages(v, reliability, mu, n, n_opt, a, tol, w)
                mu_r = mu if not restarted else mu_r
                restarted = True
                if found:
                    done = True
                    break
                continue
            if fo < 0.0:
                mass, code = _first_infeasible(v, reliability, g, a, tol, w)
                done = True
                break
            if n_opt > n:
                mu, n = a, n_opt
                continue
        # n stages at a (or a is g, seen above, or mu): the optimized vehicle is V_n there
        fo, n_opt, code = _margin(v, b, reliability, 0, w)
        if 0 < n_opt < n:
            found, mass, code, mu, n = _fewer_stages(v, reliability, mu, n, n_opt, b, tol, w)
            mu_r = mu if not restarted else mu_r
            restarted = True
            if found:
                done = True
                break
            continue
        if fo < 0.0:
            mass, done = b, True
            break
        if n_opt > n:
            # n* stepped up inside the bracket: a tooth narrower than tol may lie between V_n's
            # crossing and the step
            lo = a
            hi = b
            while hi - lo > 1e-3 * tol:
                mid = 0.5 * (lo + hi)
                fm, nm, cm = _margin(v, mid, reliability, 0, w)
                if nm > n:
                    hi = mid
                elif fm < 0.0:
                    mass, code, done = mid, cm, True
                    break
                else:
                    lo = mid
            if done:  # a tooth inside the bracket
                break
        else:
            # same stage count yet feasible: the two drag iterations straddle the edge
            b = b + tol
            fo, n_opt, code = _margin(v, b, reliability, 0, w)
            if fo < 0.0:
                mass, done = b, True
                break
        mu = b
        n = n_opt
    if not done:
        return math.nan, STAGING
    if restarted:
        return _fewer_stage_crossings(v, reliability, mu_r, g, m_hi, mass, code, n, tol, w)
    return mass, code


@nb.njit(**_JIT)
def ceiling_flat(inputs, shape, strides, reliability, m_lo, m_hi, tol, start, stop, mass_out,
                 code_out):
    """Ceilings for elements start..stop-1 of the broadcast grid (planet mass input ignored)."""
    w_owner, idx, buf = _scratch(inputs, shape)
    w = _borrow(w_owner)
    for j0 in range(start, stop, BLOCK):
        m = min(BLOCK, stop - j0)
        _gather(inputs, shape, strides, j0, m, idx, buf)
        for k in range(m):
            c = j0 - start + k
            mass_out[c], code_out[c] = _ceiling_one(buf[k], reliability, m_lo, m_hi, tol, w)
    w_owner[WS, 0] = 0.0  # w_owner outlives its borrowed view w
