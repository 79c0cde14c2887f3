"""The mass-radius relations: the rocky curves against the coefficients printed by Zeng et al.
(2016), the probabilistic relation against the parameters printed by Chen & Kipping (2017), and
its draws against its stated scatter with tolerances from the sampling error."""

import math

import numpy as np
import pytest
from scipy import stats

from sfuq import massradius as mr
from sfuq.sampling import unit_mc

N = 200_000
Z = 5.0  # tolerance in standard errors (a false alarm ~ 1e-6 per check)


def test_zeng2016_rocky_radii_at_printed_coefficients():
    # Zeng, Sasselov & Jacobsen 2016, ApJ 819, 127: R = (1.07 - 0.21 CMF) (M / M_E)^(1/3.7)
    # At 1 M_E the radius is the printed prefactor: 1.07 R_E for CMF = 0 (pure silicate) and
    # 1.07 - 0.21 x 0.325 = 1.00175 R_E for Earth's CMF = 0.325, and 0.986 for CMF = 0.40 (the
    # fit's most iron-rich end).
    assert float(mr.silicate_radius(1.0)) == pytest.approx(1.07, abs=1e-12)
    assert float(mr.earthlike_radius(1.0)) == pytest.approx(1.00175, abs=1e-12)
    assert float(mr.rocky_radius(1.0, 0.40)) == pytest.approx(0.986, abs=1e-12)
    # the exponent 1/3.7: doubling the mass multiplies the radius by 2^(1/3.7) = 1.2059
    for m in (1.0, 2.5, 8.0):
        assert float(mr.silicate_radius(2 * m) / mr.silicate_radius(m)) == pytest.approx(
            2.0 ** (1 / 3.7), rel=1e-12)
    # at the fit's upper end, 8 M_E: 1.07 x 8^(1/3.7) = 1.8770 (pure silicate)
    assert float(mr.silicate_radius(8.0)) == pytest.approx(1.8770, abs=5e-5)
    assert mr.ZENG2016_MASS_RANGE == (1.0, 8.0)


def test_rocky_curves_broadcast_and_order():
    m = np.geomspace(0.1, 20, 7)
    grid = mr.rocky_radius(m[:, None], np.array([0.0, 0.2, 0.325])[None, :])
    assert grid.shape == (7, 3)
    assert np.all(np.diff(grid, axis=1) < 0)  # more iron: smaller
    assert np.array_equal(grid[:, 0], mr.silicate_radius(m))
    assert np.array_equal(grid[:, 2], mr.earthlike_radius(m))


def test_is_rocky_at_and_around_the_silicate_curve():
    m = np.array([1.0, 4.0, 6.0, 13.0])
    r = mr.silicate_radius(m)
    assert mr.is_rocky(m, r).all()  # at the curve: rocky (radius <= curve)
    assert not mr.is_rocky(m, r * 1.1).any()
    assert mr.is_rocky(m, r * 0.9).all()
    assert not mr.is_rocky(1.0, np.nan)
    # 6 M_E at 2.5 R_E and 13 M_E at 3 R_E are above the curve (1.74 and 2.02 R_E)
    assert not mr.is_rocky(np.array([6.0, 13.0]), np.array([2.5, 3.0])).any()


def test_chen_kipping_2017_parameters_as_printed():
    # Chen & Kipping 2017, ApJ 834, 17, Table 1: transitions 2.04 M_E, 0.414 M_J, 0.080 M_sun;
    # slopes 0.2790, 0.589, -0.044; scatter 0.0403, 0.146, 0.0737 dex; C = 0.00346 (10^C = 1.008)
    assert mr.FORECASTER_TRANSITIONS[0] == 2.04
    assert mr.FORECASTER_SLOPES == (0.2790, 0.589, -0.044)
    assert mr.FORECASTER_SCATTER == (0.0403, 0.146, 0.0737)
    assert math.log10(mr.FORECASTER_TERRAN_RADIUS) == pytest.approx(0.00346, abs=5e-6)
    assert float(10 ** mr.forecaster_log10_radius(1.0)) == pytest.approx(1.008, rel=1e-12)
    # the Terran law: R = 1.008 M^0.279 below 2.04 M_E
    m = np.array([0.01, 0.3, 1.0, 2.0])
    assert np.allclose(10 ** mr.forecaster_log10_radius(m), 1.008 * m ** 0.279, rtol=1e-12)
    # continuity at the transitions, and the Neptunian slope above 2.04 M_E
    for t in mr.FORECASTER_TRANSITIONS[:2]:
        lo, hi = mr.forecaster_log10_radius(np.array([t * (1 - 1e-9), t * (1 + 1e-9)]))
        assert lo == pytest.approx(hi, abs=1e-8)
    a, b = mr.forecaster_log10_radius(np.array([4.0, 40.0]))
    assert b - a == pytest.approx(0.589, rel=1e-12)
    assert np.array_equal(mr.forecaster_scatter(np.array([1.0, 10.0, 1000.0])),
                          [0.0403, 0.146, 0.0737])


@pytest.mark.parametrize("mass", [1.17, 4.0])
def test_forecaster_draws_have_the_stated_scatter(mass):
    u = unit_mc(N, 1, 12345)[:, 0]
    r = mr.forecaster_radius(mass, u)
    lr = np.log10(r)
    mu, sigma = float(mr.forecaster_log10_radius(mass)), float(mr.forecaster_scatter(mass))
    # the mean of log10 R within Z standard errors sigma / sqrt(N); the sd within Z of its
    # standard error sigma / sqrt(2 (N - 1)) (normal data)
    assert abs(lr.mean() - mu) < Z * sigma / math.sqrt(N)
    assert abs(lr.std(ddof=1) - sigma) < Z * sigma / math.sqrt(2 * (N - 1))
    # and it is normal: Kolmogorov-Smirnov against N(mu, sigma)
    assert stats.kstest(lr, "norm", args=(mu, sigma)).pvalue > 1e-4
    # the share of rocky draws against the closed form Phi(...)
    p = float(mr.forecaster_rocky_probability(mass))
    share = mr.is_rocky(mass, r).mean()
    assert abs(share - p) < Z * math.sqrt(p * (1 - p) / N)
