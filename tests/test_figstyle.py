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


def _pixels(fig):
    import io

    from PIL import Image

    from sfuq.figstyle import save_png

    buf = io.BytesIO()
    save_png(fig, buf, 100)
    return np.asarray(Image.open(buf))


def _log_panels(x_span, y_span, native: bool, style=None, sharex=False):
    from matplotlib.figure import Figure
    from matplotlib.ticker import LogLocator

    from sfuq.figstyle import log_axis, margins

    fig = Figure(figsize=(6.0, 3.0))
    margins(fig, left=0.9, right=0.3, bottom=0.7, top=0.3, wspace=0.4)
    axes = fig.subplots(1, 2, sharex=sharex)
    for ax in axes:
        ax.plot(x_span, y_span, "o-")
        log_axis(ax, "x")
        log_axis(ax, "y")
        if style:
            ax.tick_params(which="minor", **style)
        if native:  # matplotlib's own minor ticks at the same places
            ax.xaxis.set_minor_locator(LogLocator(10, subs=None))
            ax.yaxis.set_minor_locator(LogLocator(10, subs=None))
    return fig


@pytest.mark.parametrize(("x_span", "style", "sharex"), [
    ((0.03, 40.0), None, False),  # unlabelled minor ticks: drawn as one line of markers
    ((0.03, 40.0), {"direction": "in", "length": 6, "width": 1.5, "color": "red",
                    "top": True, "right": True}, True),
    ((2.0, 9.0), None, False),  # less than a decade: labelled minor ticks, matplotlib's
])
def test_log_axis_minor_ticks_are_drawn_as_matplotlib_draws_them(x_span, style, sharex):
    """The unlabelled minor ticks of a log axis drawn as one line of markers give the pixels
    of matplotlib's ticks at the same places, with their style (direction, size, colour,
    both sides) and on shared axes; labelled ones are matplotlib's."""
    fast = _log_panels(x_span, (0.3, 70.0), False, style, sharex)
    native = _log_panels(x_span, (0.3, 70.0), True, style, sharex)
    a, b = _pixels(fast), _pixels(native)
    assert a.shape == b.shape
    np.testing.assert_array_equal(a, b)
    plain = _pixels(_log_panels(x_span, (0.3, 70.0), True, {"length": 0, "width": 0}, sharex))
    assert (plain != b).any()  # the minor ticks are drawn at all


def test_log_axis_minor_ticks_stay_out_of_legends_and_lines():
    from matplotlib.figure import Figure

    from sfuq.figstyle import log_axis

    ax = Figure().subplots()
    ax.plot([1, 100], [1, 2], label="data")
    log_axis(ax, "x")
    log_axis(ax, "x")  # a second call adds no second set of marks
    assert len(ax.lines) == 1 and len(ax.artists) == 1
    assert [t.get_text() for t in ax.legend().get_texts()] == ["data"]
