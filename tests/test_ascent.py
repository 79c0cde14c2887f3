"""The integrated ascent (sfuq.ascent) against closed forms, and its fixed point."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from sfuq.ascent import AscentOptions, ceiling_integrated, fly, solve_integrated
from sfuq.atmosphere import drag_loss, surface_density, tank_frontal_area
from sfuq.constants import G0
from sfuq.errors import DomainError
from sfuq.model import Params
from sfuq.staging import optimize_stages

FINE = AscentOptions(kick_angle=0.0, steps=256)  # the closed forms to 1e-8


def test_no_drag_and_high_thrust_leave_only_the_escape_speed():
    # losses -> 0 as the thrust grows: the budget -> v_esc
    losses = []
    for twr in (5.0, 50.0, 500.0, 5000.0):
        s = solve_integrated(1.0, 1.0, Params(drag_coefficient=0.0, thrust_to_weight=twr))
        assert int(s.stages) > 0
        assert float(s.drag_loss) == 0.0
        flown = float(s.gravity_loss + s.steering_loss)  # from the flight itself
        # the budget: the flight's, to the fixed point's tolerance (1e-5 of it)
        assert float(s.delta_v - s.escape_velocity) == pytest.approx(flown, abs=0.15)
        losses.append(flown)
    assert all(b < a for a, b in zip(losses, losses[1:], strict=False))
    assert abs(losses[-1]) < 1.0  # [m/s] of 11.2 km/s: within the integration error
    # a gravity loss of about g t_burn / 2: it falls like 1/TWR
    assert losses[1] / losses[2] == pytest.approx(10.0, rel=0.1)


def test_vertical_uniform_gravity_constant_thrust_closed_form():
    # one stage, no air, uniform g: v = c log(m0/m) - g t, h = c (t - (tau - t) log E) - g t^2/2
    p = Params(drag_coefficient=0.0)
    dv = 6000.0  # [m/s]: burns out before escape
    r = fly(1.0, 0.0, dv, 1, p, FINE, uniform_gravity=True)
    assert r["outcome"] == "burnout"
    g = r["surface_gravity"]
    c = 450.0 * G0
    tau = c / (1.5 * g)
    e = math.exp(dv / c)
    t_b = tau * (1.0 - 1.0 / e)
    assert r["flight_time"] == pytest.approx(t_b, rel=1e-12)
    assert r["final_speed"] == pytest.approx(dv - g * t_b, rel=1e-8)
    h_b = c * (t_b - tau / e * math.log(e)) - 0.5 * g * t_b**2
    radius = r["escape_velocity"] ** 2 / (2.0 * g)  # v_esc^2 = 2 g R
    assert r["final_radius"] - radius == pytest.approx(h_b, rel=1e-8)
    # the gravity loss of a vertical ascent in uniform gravity is g t_burn
    assert r["gravity_integral"] == pytest.approx(g * t_b, rel=1e-8)
    assert r["steering_loss"] == 0.0 and r["drag_loss"] == 0.0


def test_vertical_inverse_square_gravity_loss_identity():
    # inverse-square gravity: d|v|/dt = T/m - g(r), so burned = v_b + integral g dt
    r = fly(1.0, 0.0, 6000.0, 1, Params(drag_coefficient=0.0), FINE)
    assert r["outcome"] == "burnout"
    assert r["burned"] == pytest.approx(r["final_speed"] + r["gravity_integral"], rel=1e-8)
    # and weaker gravity aloft: less loss than in uniform gravity
    flat = fly(1.0, 0.0, 6000.0, 1, Params(drag_coefficient=0.0), FINE,
               uniform_gravity=True)
    assert r["gravity_integral"] < flat["gravity_integral"]


def test_drag_on_the_budget_models_trajectory():
    # a near-constant-mass (huge Isp), constant-acceleration vertical rise in uniform gravity
    # is the budget model's trajectory, V = sqrt(2 a_net h); with a drag too small to slow it,
    # the integrated drag is the budget's integral (mean mass m0/2 there, m0 here: a factor 2)
    p = Params(drag_coefficient=1e-4, isp_upper=1e8)
    r = fly(1.0, 1.0, 30000.0, 1, p, FINE, uniform_gravity=True)
    g = r["surface_gravity"]
    budget = drag_loss(r["launch_mass"], r["first_stage_mass"], 1.0, g, 1e-4, 1.5,
                       method="exact")
    assert r["drag_loss"] * 2.0 == pytest.approx(float(budget), rel=5e-4)


def test_drag_against_quadrature_on_the_same_trajectory():
    # a real stage (mass falls, acceleration grows): the drag integral along the closed-form
    # trajectory, with the budget model's density and frontal area
    cd = 1e-5
    p = Params(drag_coefficient=cd)
    dv = 6000.0
    r = fly(1.0, 1.0, dv, 1, p, FINE, uniform_gravity=True)
    g, h_scale = r["surface_gravity"], r["scale_height"]
    c = 450.0 * G0
    tau = c / (1.5 * g)
    t_b = tau * (1.0 - 1.0 / math.exp(dv / c))
    rho_s = float(surface_density(1.0))
    s = float(tank_frontal_area(r["first_stage_mass"]))
    m0 = r["launch_mass"]

    def integrand(t):
        v = -c * math.log(1.0 - t / tau) - g * t
        h = c * (t + (tau - t) * math.log(1.0 - t / tau)) - 0.5 * g * t * t
        return 0.5 * rho_s * math.exp(-h / h_scale) * v * v * s * cd / (m0 * (1.0 - t / tau))

    expected, _ = quad(integrand, 0.0, t_b, limit=200, epsabs=0.0, epsrel=1e-10)
    assert r["drag_loss"] == pytest.approx(expected, rel=2e-4)


def test_budget_is_a_fixed_point_and_the_losses_add_up():
    s = solve_integrated(1.0, 1.0)
    b, n = float(s.delta_v), int(s.stages)
    assert bool(s.converged) and n >= 1
    r = fly(1.0, 1.0, b, n)
    assert r["outcome"] == "escaped"
    assert r["required"] == pytest.approx(b, rel=1.1e-5)
    parts = float(s.escape_velocity + s.gravity_loss + s.drag_loss + s.steering_loss)
    assert parts == pytest.approx(b, rel=1.1e-5)
    # the gravity loss as the remainder and from its own integral agree
    assert float(s.gravity_loss) == pytest.approx(float(s.gravity_loss_integral), abs=3.0)
    # the optimizer's stage choice at that budget: the budget model's at the same delta-v
    # (with that delta-v as its own budget, i.e. no further loss added)
    assert int(optimize_stages(b)[0]) == n


def test_step_count_converges():
    coarse = solve_integrated(1.0, 1.0, options=AscentOptions(steps=32))
    fine = solve_integrated(1.0, 1.0, options=AscentOptions(steps=256))
    assert float(coarse.delta_v) == pytest.approx(float(fine.delta_v), abs=3.0)


def test_rotation_is_credited():
    still = solve_integrated(1.0, 1.0)
    turning = solve_integrated(1.0, 1.0, options=AscentOptions(rotation_speed=465.0))
    gain = float(still.delta_v - turning.delta_v)
    # an eastward start helps, by less than the site's speed: the early, near-vertical thrust
    # adds to the energy at right angles to it
    assert 100.0 < gain < 465.0
    assert float(turning.rotation_speed) == 465.0


def test_done_when_losses_below_300_m_s():
    s = solve_integrated(1.0, 1.0, Params(drag_coefficient=0.0, thrust_to_weight=50.0))
    losses = float(s.gravity_loss + s.drag_loss + s.steering_loss)
    assert 0.0 < losses < 300.0


def test_arrays_broadcast_and_match_scalars():
    masses = np.array([0.5, 1.0, 3.0])
    s = solve_integrated(masses[:, None], np.array([0.1, 1.0]))
    assert s.delta_v.shape == (3, 2)
    one = solve_integrated(3.0, 1.0)
    assert float(s.delta_v[2, 1]) == float(one.delta_v)
    assert s.to_frame().shape[0] == 6


@pytest.mark.parametrize("options", [dict(kick_angle=-1.0), dict(kick_angle=90.0),
                                     dict(steps=2), dict(rotation_speed=-5.0),
                                     dict(kick_speed=float("nan"))])
def test_bad_options(options):
    with pytest.raises(DomainError, match="ascent option"):
        AscentOptions(**options)


def test_ceiling_integrated_is_a_first_crossing():
    c = ceiling_integrated(1.0, mass_range=(5.0, 20.0), step=0.25, tol=0.01)
    assert 5.0 < c < 20.0
    assert bool(solve_integrated(c, 1.0).feasible) is False
    assert bool(solve_integrated(c - 0.01, 1.0).feasible) is True
