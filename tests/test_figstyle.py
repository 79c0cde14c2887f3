"""The figures' helpers: log axes drawn as matplotlib draws them."""

import numpy as np
import pytest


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
