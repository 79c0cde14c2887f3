"""The figures' helpers: the density curve of the ceiling's histogram."""

import math

import numpy as np
import pytest
from scipy.stats import gaussian_kde

from sfuq.figstyle import density_curve


@pytest.mark.parametrize("weighted", [False, True])
def test_density_curve_is_scipys_gaussian_kde_within_the_binning_error(weighted):
    """On a two-humped sample, weighted or not, the binned curve is scipy's Gaussian KDE
    (Scott's bandwidth) on the same points, within the bound of linear binning: splitting a
    point between bins ``d`` apart moves each kernel by at most ``d**2 / 8`` times its largest
    second derivative, ``phi(0) / h**3`` for a bandwidth ``h``."""
    rng = np.random.default_rng(7)
    x = np.concatenate([rng.lognormal(1.0, 0.5, 3000), rng.normal(9.0, 1.0, 2000)])
    w = rng.uniform(0.1, 3.0, x.size) if weighted else None
    bins = 512  # coarse: a bound well above rounding, that a wrong bandwidth would break
    grid, density = density_curve(x, w, gridsize=150, bins=bins)
    kde = gaussian_kde(x, weights=w)
    h = math.sqrt(kde.covariance[0, 0])
    np.testing.assert_array_equal(grid, np.linspace(x.min(), x.max(), 150))
    d = (x.max() - x.min()) / (bins - 1)
    bound = d ** 2 / 8 / (math.sqrt(2 * math.pi) * h ** 3)
    err = np.abs(density - kde(grid))
    assert err.max() <= bound
    assert err.max() > 0  # binned, not the direct sum: the test is of the bound


def test_density_curve_of_two_points_is_two_kernels():
    """Two values: the KDE is two Gaussians of standard deviation ``h = s * 2**(-1/5)`` (the
    sample's unbiased standard deviation s) on the values, exactly (the values are bin
    centres)."""
    grid, density = density_curve([1.0, 3.0], gridsize=5, bins=3)
    h = math.sqrt(2.0) * 2 ** (-0.2)
    expected = sum(np.exp(-0.5 * ((grid - m) / h) ** 2) for m in (1.0, 3.0)) / (
        2 * h * math.sqrt(2 * math.pi))
    np.testing.assert_allclose(density, expected, rtol=1e-13)
