"""The optimal delta-v split (sfuq.dvsplit): closed forms, brute force, the budget model."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import minimize, minimize_scalar

from sfuq.constants import G0
from sfuq.dvsplit import DV_SPLITS, ceiling_optimal, check_dv_split, optimal_split, solve_optimal
from sfuq.envelope import ceiling
from sfuq.errors import DomainError
from sfuq.model import Params, solve
from sfuq.staging import growth_factor, launch_mass

PAY = 1000.0


def _m0(stage_dv, isps, eps):
    """Launch mass [kg] of stages with the given delta-v [m/s] and Isp [s], top first."""
    return PAY * np.prod([growth_factor(d, i, eps) for d, i in zip(stage_dv, isps, strict=True)])


def test_equal_isp_is_the_equal_split():
    """One specific impulse everywhere: the general two-group solver gives the equal split."""
    for eps in (0.05, 0.1, 0.2):
        for dv in (5_000.0, 12_000.0, 28_000.0, 40_000.0):
            n = np.arange(1, 40)
            m0_eq, m1_eq = launch_mass(dv, n, eps, 400.0, 400.0, PAY)
            m0, m1, du, dl = optimal_split(dv, n, eps, 400.0, 400.0, PAY)
            ok = np.isfinite(m0_eq)
            assert ok.sum() > 10
            np.testing.assert_array_equal(np.isfinite(m0), ok)
            np.testing.assert_allclose(m0[ok], m0_eq[ok], rtol=1e-12)
            np.testing.assert_allclose(m1[ok], m1_eq[ok], rtol=1e-11)
            np.testing.assert_allclose(du[ok], dv / n[ok], rtol=1e-12)
            three = ok & (n >= 3)
            np.testing.assert_allclose(dl[three], dv / n[three], rtol=1e-12)


@pytest.mark.parametrize("n", [3, 4, 6, 11])
@pytest.mark.parametrize("dv", [9_000.0, 15_000.0, 28_000.0])
def test_brute_force_group_split(n, dv):
    """The smallest vehicle with two specific impulses has three stages; for it and larger ones
    a 1-D minimization over the upper stages' share gives the same launch mass."""
    eps, isp_u, isp_l = 0.1, 450.0, 350.0
    m0, _m1, du, dl = optimal_split(dv, n, eps, isp_u, isp_l, PAY)
    if not np.isfinite(m0):
        pytest.skip("not buildable")
    d_max = 2 * isp_u * G0 * np.log(1 / eps)

    def log_m0(d_u):
        return np.log(_m0([d_u / 2] * 2 + [(dv - d_u) / (n - 2)] * (n - 2),
                          [isp_u] * 2 + [isp_l] * (n - 2), eps))

    # the search range: every stage buildable
    lo = max(0.0, dv - (n - 2) * isp_l * G0 * np.log(1 / eps)) * (1 + 1e-9)
    res = minimize_scalar(log_m0, bounds=(lo, min(dv, d_max * (1 - 1e-9))), method="bounded",
                          options={"xatol": 1e-6})
    assert float(m0) <= np.exp(res.fun) * (1 + 1e-9)
    assert float(m0) == pytest.approx(np.exp(res.fun), rel=1e-8)
    assert 2 * du + (n - 2) * dl == pytest.approx(dv, rel=1e-12)
    assert du >= dl  # the higher specific impulse burns more


def test_no_free_split_beats_it():
    """Stages of one group may differ in a free n-dimensional minimization: none is lighter."""
    eps, isp_u, isp_l, dv, n = 0.1, 450.0, 350.0, 20_000.0, 5
    isps = [isp_u] * 2 + [isp_l] * (n - 2)
    m0 = float(optimal_split(dv, n, eps, isp_u, isp_l, PAY)[0])

    def f(x):  # x: the first n - 1 stage delta-v, the last takes the rest
        d = np.append(x, dv - x.sum())
        if (d < 0).any():
            return 1e3
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.log(_m0(d, isps, eps))
        return v if np.isfinite(v) else 1e3

    rng = np.random.default_rng(3)
    for _ in range(4):
        # starts around the equal split (buildable)
        x0 = (1.0 + 0.2 * rng.uniform(-1, 1, n - 1)) * dv / n
        assert f(x0) < 1e3
        res = minimize(f, x0, method="Nelder-Mead",
                       options={"xatol": 1e-3, "fatol": 1e-13, "maxiter": 20000})
        assert res.fun < 1e3
        assert np.exp(res.fun) >= m0 * (1 - 1e-9)


def test_never_above_the_equal_split():
    rng = np.random.default_rng(1)
    k = 4000
    dv = rng.uniform(1e3, 4e4, k)
    n = rng.integers(1, 60, k)
    eps = rng.uniform(0.02, 0.3, k)
    isp_u = rng.uniform(200, 500, k)
    isp_l = rng.uniform(200, 500, k)
    m0_eq, _ = launch_mass(dv, n, eps, isp_u, isp_l, PAY)
    m0, _m1, du, dl = optimal_split(dv, n, eps, isp_u, isp_l, PAY)
    ok = np.isfinite(m0_eq)
    assert ok.sum() > 1000
    assert np.isfinite(m0[ok]).all()
    assert (m0[ok] <= m0_eq[ok] * (1 + 1e-12)).all()
    # the split is buildable where the equal one is not, in some cases
    assert (np.isfinite(m0) & ~ok).any()
    many = np.isfinite(m0) & (n >= 3)
    np.testing.assert_allclose((2 * du + (n - 2) * np.nan_to_num(dl))[many], dv[many],
                               rtol=1e-11)


def test_vehicle_with_equal_isp_is_the_budget_model():
    """Same drag fixed point, stage-count rule, engines: identical vehicles when the split is
    the equal one."""
    mass = np.array([0.3, 1.0, 3.0, 10.0, 20.0])[:, None]
    pressure = np.array([0.0, 1.0, 10.0, 100.0])
    for staging in ("reliability", "idealized"):
        p = Params(isp_upper=380.0, isp_lower=380.0)
        a = solve(mass, pressure, p, staging=staging)
        b = solve_optimal(mass, pressure, p, staging=staging)
        assert b.shape == a.shape == (5, 4)
        np.testing.assert_array_equal(b.stages, a.stages)
        np.testing.assert_array_equal(b.engines, a.engines)
        np.testing.assert_array_equal(b.binding_code, a.binding_code)
        np.testing.assert_array_equal(b.spacefaring, a.spacefaring)
        np.testing.assert_array_equal(b.drag_converged, a.drag_converged)
        for name in ("launch_mass", "first_stage_mass", "delta_v", "drag_loss",
                     "expected_mass"):
            x = np.ma.getdata(getattr(a, name))
            y = np.ma.getdata(getattr(b, name))
            np.testing.assert_allclose(y, x, rtol=1e-10, err_msg=name)


@pytest.mark.parametrize("staging", ["reliability", "idealized"])
def test_stage_count_is_the_global_minimum(staging):
    """n* against a full scan of n = 1..max_stages at the vehicle's own budget."""
    rng = np.random.default_rng(7)
    k = 40
    p = Params(structural_fraction=rng.uniform(0.05, 0.15, k), isp_upper=rng.uniform(380, 470, k),
               isp_lower=rng.uniform(300, 380, k), stage_reliability=rng.uniform(0.9, 0.995, k),
               max_stages=60.0)
    mu = rng.uniform(0.3, 15.0, k)
    sol = solve_optimal(mu, 1.0, p, staging=staging)
    n = np.arange(1, 61)
    for j in range(k):
        dv = float(sol.delta_v[j])
        m0 = optimal_split(dv, n, p.structural_fraction[j], p.isp_upper[j], p.isp_lower[j])[0]
        obj = np.log(m0) - (n * np.log(p.stage_reliability[j]) if staging == "reliability"
                            else 0.0)
        best = obj.min()
        # the first count within rounding of the minimum (ties go to the smaller n)
        assert int(sol.stages[j]) == int(n[np.flatnonzero(obj <= best + 1e-12)[0]])


def test_ceiling_at_the_paper_values():
    """The optimal split lightens every vehicle: the ceiling moves up from 11.58."""
    eq = ceiling([0.1, 1.0, 10.0])
    opt = ceiling_optimal([0.1, 1.0, 10.0])
    assert (opt.mass >= eq.mass).all()
    assert list(opt.binding) == ["engines"] * 3
    assert np.round(opt.mass, 2).tolist() == [12.61, 12.61, 12.59]
    ide = ceiling_optimal(1.0, staging="idealized")
    assert float(ide.mass) >= float(ceiling(1.0, staging="idealized").mass)


@pytest.mark.parametrize("pressure, params", [
    (1.0, Params()),
    (10.0, Params(drag_coefficient=0.9, structural_fraction=0.12)),
    (30.0, Params(stage_reliability=0.95, thrust_to_weight=1.3)),
    (0.1, Params(isp_upper=420.0, isp_lower=330.0, pump_pressure_rise=150.0)),
])
def test_ceiling_is_the_first_infeasible_mass_on_a_grid(pressure, params):
    c = ceiling_optimal(pressure, params, mass_range=(0.1, 40.0))
    m = float(c.mass)
    assert np.isfinite(m)
    grid = np.arange(0.1, m - c.tol, 0.005)
    assert solve_optimal(grid, pressure, params).feasible.all()
    assert not bool(solve_optimal(m, pressure, params).feasible)
    assert bool(solve_optimal(m - c.tol, pressure, params).feasible)


def test_choices_are_refused():
    assert DV_SPLITS == ("equal", "optimal")
    assert check_dv_split("optimal") and not check_dv_split("equal")
    with pytest.raises(DomainError, match="dv_split"):
        check_dv_split("lagrange")
    with pytest.raises(DomainError, match="staging"):
        solve_optimal(1.0, 1.0, staging="best")
    with pytest.raises(DomainError, match="surface_pressure"):
        solve_optimal(1.0, -1.0)
    with pytest.raises(DomainError, match="mass_range"):
        ceiling_optimal(1.0, mass_range=(2.0, 1.0))


# ----------------------------------------------------------------------------------------------
# The integrated ascent with the optimal split, and sfuq solve --dv-split


def test_integrated_ascent_flies_the_optimal_split():
    from sfuq.ascent import fly, solve_integrated

    eq = solve_integrated(10.0, 1.0)
    opt = solve_integrated(10.0, 1.0, dv_split="optimal")
    assert opt.dv_split == "optimal" and eq.dv_split == "equal"
    b, n = float(opt.delta_v), int(opt.stages)
    r = fly(10.0, 1.0, b, n, dv_split="optimal")
    assert r["outcome"] == "escaped"
    assert r["required"] == pytest.approx(b, rel=1.1e-5)
    # the vehicle flown is the optimal split's for that budget and count
    assert r["launch_mass"] == pytest.approx(float(optimal_split(b, n)[0]), rel=1e-12)
    assert float(opt.launch_mass) == pytest.approx(r["launch_mass"], rel=1e-12)
    parts = float(opt.escape_velocity + opt.gravity_loss + opt.drag_loss + opt.steering_loss)
    assert parts == pytest.approx(b, rel=1.1e-5)
    # lighter vehicles: fewer engines than the equal split's at the paper's values
    assert int(opt.engines) < int(eq.engines)
    # at one specific impulse the two splits fly the same vehicle
    p = Params(isp_upper=400.0, isp_lower=400.0)
    a = solve_integrated(3.0, 1.0, p)
    c = solve_integrated(3.0, 1.0, p, dv_split="optimal")
    assert int(a.stages) == int(c.stages)
    assert float(c.delta_v) == pytest.approx(float(a.delta_v), rel=1e-9)
    with pytest.raises(DomainError, match="dv_split"):
        solve_integrated(1.0, 1.0, dv_split="best")


def _cli(capsys, *argv):
    from sfuq.cli import main

    status = main(["solve", *argv])
    out, err = capsys.readouterr()
    return status, out, err


def test_cli_dv_split(capsys):
    import json

    from sfuq.commands.solve_command import DV_SPLIT_CHOICES

    assert DV_SPLIT_CHOICES == DV_SPLITS
    status, out, err = _cli(capsys, "--mass", "10", "--pressure", "1", "--dv-split", "optimal",
                            "--json")
    assert status == 0 and err == ""
    d = json.loads(out)
    sol = solve_optimal(10.0, 1.0)
    assert d["dv_split"] == "optimal"
    assert d["n_stages"] == int(sol.stages)
    assert d["launch_mass_t"] == pytest.approx(float(sol.launch_mass) / 1e3, rel=1e-12)
    assert d["engines"]["count"] == int(sol.engines)
    dvs = [s["delta_v_kms"] for s in d["stages"]]
    assert sum(dvs) == pytest.approx(float(sol.delta_v) / 1e3, rel=1e-12)
    assert dvs[0] > dvs[-1]  # the upper stages take more of the budget
    # the stage masses add up to the launch mass
    total = d["payload_t"] + sum(s["wet_t"] for s in d["stages"])
    assert total == pytest.approx(d["launch_mass_t"], rel=1e-12)
    status, out, err = _cli(capsys, "--mass", "10", "--dv-split", "optimal", "--staging",
                            "idealized")
    assert status == 0 and "staging idealized, optimal delta-v split" in out
    ide = solve_optimal(10.0, 1.0, staging="idealized")
    assert f"Vehicle: {int(ide.stages)} stages" in out
    status, out, err = _cli(capsys, "--mass", "1", "--dv-split", "optimal", "--ascent",
                            "integrated")
    assert status == 0 and "integrated" in out and "optimal delta-v split" in out


def test_cli_dv_split_refusals(capsys):
    for extra in (["--priors", "priors/default.toml"], ["--radius", "1.0"]):
        status, out, err = _cli(capsys, "--mass", "1", "--dv-split", "optimal", *extra)
        assert status == 2 and "--dv-split optimal" in err


@pytest.mark.parametrize("pressure", [1.0, 10.0])
def test_ceilings_of_prior_draws_against_a_grid(pressure):
    """Draws of the default priors: every grid mass below the ceiling is feasible, the ceiling
    is not, and the optimal split's ceiling is never below the equal split's by more than tol."""
    from pathlib import Path

    from sfuq.priors import load_priors
    from sfuq.sampling import sample

    pr = load_priors(Path(__file__).resolve().parents[1] / "priors" / "default.toml")
    x = sample(pr, 6, "mc", rng=np.random.default_rng(11))
    params = pr.params(x)
    c = ceiling_optimal(pressure, params, mass_range=(0.1, 40.0))
    eq = ceiling(pressure, params, mass_range=(0.1, 40.0))
    assert (c.mass >= eq.mass - c.tol).all()
    for j in range(6):
        pj = pr.params(x[j:j + 1])
        m = float(c.mass[j])
        if not np.isfinite(m) or m == 0.1:
            continue
        grid = np.arange(0.1, m - c.tol, 0.01)
        assert solve_optimal(grid, pressure, pj).feasible.all()
        assert not bool(np.ravel(solve_optimal(m, pressure, pj).feasible)[0])
