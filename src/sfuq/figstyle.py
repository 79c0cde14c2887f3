"""Shared figure settings: fixed layouts, log axes, PNG output.

Matplotlib's constrained layout measures every text of a figure in an extra drawing pass,
which is a third of a report figure's drawing time. The report's figures have known contents
(axis labels, a title, a colour bar or a legend beside the axes), so they are laid out with
margins given in inches, which keep their size when the figure's size changes.

Log axes (:func:`log_axis`) label their ticks with plain text (``10⁻¹``, ``2×10²``,
``2¹⁰``) instead of math text, whose parser costs tens of milliseconds per new label,
make only the ticks inside the view, and draw the unlabelled minor ticks as one line of tick
markers instead of one tick object each (the same pixels). Figures are written by
:func:`save_png`.
"""

from __future__ import annotations

import math
import weakref
from functools import cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from matplotlib.figure import Figure

#: PNG compression (zlib level, 1-9): level 1 writes a report figure about twice as fast as
#: the default 6, for files about 5 % larger
PNG_COMPRESS_LEVEL = 1

_SUPERSCRIPT = str.maketrans("0123456789-", "⁰¹²³⁴⁵⁶⁷⁸⁹⁻")


@cache
def _log_scale():
    """The log scale class of :func:`log_axis` (built on first use, so that importing this
    module, which the analyses' modules do, imports no matplotlib)."""
    from matplotlib.scale import LogScale
    from matplotlib.ticker import LogFormatterSciNotation, LogLocator

    class _PlainLogFormatter(LogFormatterSciNotation):
        """Matplotlib's log tick labels (math text ``10^{-1}``) as plain text with
        Unicode superscripts (``10⁻¹``, ``2×10²``)."""

        def __call__(self, x, pos=None):
            s = super().__call__(x, pos)
            head, tail = r"$\mathdefault{", "}$"
            if not (s.startswith(head) and s.endswith(tail)):
                return s
            body = s[len(head):-len(tail)].replace(r"\times", "\N{THIN SPACE}×\N{THIN SPACE}")
            mantissa, sep, exponent = body.partition("^{")
            if sep:
                if not exponent.endswith("}") or not exponent[:-1].lstrip("-").isdigit():
                    return s  # a fractional exponent: keep the math text
                mantissa += exponent[:-1].translate(_SUPERSCRIPT)
            return mantissa.replace("-", "\N{MINUS SIGN}")

    class _InViewLogLocator(LogLocator):
        """A :class:`~matplotlib.ticker.LogLocator` returning only the ticks inside the view
        (matplotlib makes a tick object for every location, then draws those in the view)."""

        _last = (None, None)  # (key, locations) of the latest call

        def _key(self):
            """What the ticks depend on: the view and, for an automatic number of decades
            between ticks, the room for tick labels."""
            auto = self.numticks == "auto" and self.axis is not None
            return (*self.axis.get_view_interval(), self.axis.get_tick_space() if auto else 0,
                    self._base, repr(self._subs), self.numticks)

        def __call__(self):
            # matplotlib asks for the ticks several times a draw (tick label sizes for the
            # title's, the axis label's and the figure's places, then the draw)
            key = self._key()
            if self._last[0] != key:
                self._last = (key, self._in_view())
            return list(self._last[1])

        def _in_view(self):
            locs = super().__call__()
            lo, hi = sorted(self.axis.get_view_interval())
            if not (lo > 0 and math.isfinite(hi)):
                return locs
            a, b = math.log(lo), math.log(hi)
            tol = 1e-6 * max(b - a, 1e-12)
            return [v for v in locs if v > 0 and a - tol <= math.log(v) <= b + tol]

    _MinorLocator, _MinorMarks = _minor_ticks(_InViewLogLocator)

    marks_of: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    class _LogScale(LogScale):
        def set_default_locators_and_formatters(self, axis):
            axis.set_major_locator(_InViewLogLocator(self.base))
            axis.set_major_formatter(_PlainLogFormatter(self.base))
            axis.set_minor_locator(_MinorLocator(self.base, self.subs))
            axis.set_minor_formatter(_PlainLogFormatter(self.base,
                                                        labelOnlyBase=self.subs is not None))
            marks = marks_of.get(axis)
            if marks is None or marks not in axis.axes.artists:
                marks_of[axis] = marks = _MinorMarks(axis)
                axis.axes.add_artist(marks)

    return _LogScale


def _minor_ticks(in_view_locator):
    """The minor tick classes of :func:`_log_scale`: a locator giving no ticks when none is
    labelled, and the artist that draws those as one line of markers."""
    from matplotlib.artist import Artist
    from matplotlib.lines import Line2D

    class _MinorLocator(in_view_locator):
        """The minor ticks of :class:`_InViewLogLocator`, none when none of them is labelled:
        those are drawn by the axis' :class:`_MinorMarks` instead."""

        full = False  # while set, the locator gives every minor tick

        def __call__(self):
            locs = super().__call__()
            return locs if self.full or not self.marks() else []

        _last_marks = (None, None)

        def marks(self):
            """The minor ticks' locations in view [data units] when none is labelled (what
            :class:`_MinorMarks` draws), else an empty list."""
            axis = self.axis
            key = (self._key(), id(axis.minor.formatter), id(axis.get_major_locator()),
                   axis.remove_overlapping_locs)
            if self._last_marks[0] != key:
                self._last_marks = (key, self._marks())
            return list(self._last_marks[1])

        def _marks(self):
            axis = self.axis
            self.full = True
            try:  # the minor ticks matplotlib would draw: those not on a major tick
                locs = axis.get_minorticklocs()
            finally:
                self.full = False
            if len(locs) == 0 or any(axis.minor.formatter.format_ticks(locs)):
                return []
            lo, hi = sorted(axis.get_view_interval())  # as matplotlib keeps ticks in view
            a, b = sorted(axis.get_transform().transform([lo, hi]))
            tol = (b - a) * 1e-10
            return [v for v, t in zip(locs, axis.get_transform().transform(locs), strict=True)
                    if a - tol <= t <= b + tol]

    class _MinorMarks(Artist):
        """The unlabelled minor ticks of a log axis as one line of tick markers.

        Matplotlib makes an object of two lines and two texts for every tick, which is most
        of the drawing time of a log axis with its eight minor ticks a decade. These are drawn
        with the marker, size, width, colour and place of the axis' first minor tick (which
        follows :meth:`~matplotlib.axes.Axes.tick_params`), at the same stage of the axes'
        drawing as the axis, so the pixels are those of matplotlib's ticks.
        """

        def __init__(self, axis):
            super().__init__()
            self._axis = axis
            self._line = Line2D([], [])
            self.set_in_layout(False)  # as tick lines: not in the tight bounding box
            self.set_label("_minor_ticks")

        def draw(self, renderer):
            axis, ax = self._axis, self._axis.axes
            locator = axis.get_minor_locator()
            if not (self.get_visible() and ax.axison and axis.get_visible()
                    and isinstance(locator, _MinorLocator)):
                return
            self.set_zorder(axis.get_zorder())
            locs = locator.marks()
            if not locs:
                return
            tick = axis.minorTicks[0]
            for src in (tick.tick1line, tick.tick2line):
                if src.get_visible():
                    self._line.update_from(src)
                    self._line.set_figure(ax.get_figure(root=False))
                    if axis.axis_name == "x":  # the other coordinate: the side [axes]
                        self._line.set_data(locs, [src.get_ydata()[0]] * len(locs))
                    else:
                        self._line.set_data([src.get_xdata()[0]] * len(locs), locs)
                    self._line.draw(renderer)

    return _MinorLocator, _MinorMarks


def log_axis(ax, which: str = "x", base: float = 10) -> None:
    """Put ``ax``'s x (``which="x"``) or y axis on a log scale of ``base``: matplotlib's
    log scale with its tick locations and labels, the labels as plain text."""
    scale = _log_scale()(None, base=base)
    (ax.set_xscale if which == "x" else ax.set_yscale)(scale)


def save_png(fig: Figure, file, dpi: float) -> None:
    """Write ``fig`` as an opaque (RGB) PNG of ``dpi`` dots per inch to ``file`` (a path or
    a binary file object), compressed at :data:`PNG_COMPRESS_LEVEL`."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from PIL import Image

    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    canvas.draw()
    image = Image.frombuffer("RGBA", canvas.get_width_height(), canvas.buffer_rgba(),
                             "raw", "RGBA", 0, 1).convert("RGB")
    image.save(file, format="png", compress_level=PNG_COMPRESS_LEVEL,
               dpi=(round(dpi), round(dpi)))


def margins(fig: Figure, *, left: float = 0.8, right: float = 0.25, bottom: float = 0.6,
            top: float = 0.45, wspace: float | None = None,
            hspace: float | None = None) -> Figure:
    """Place the subplots of ``fig`` with fixed margins.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure without a layout engine.
    left, right, bottom, top : float
        Margins [inch] between the figure's edges and the subplots' area (room for tick
        labels, axis labels, titles, a colour bar beside the axes).
    wspace, hspace : float, optional
        Space between subplots as a fraction of the mean subplot width or height [-].

    Returns
    -------
    matplotlib.figure.Figure
        ``fig``.
    """
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h,
                        top=1.0 - top / h, wspace=wspace, hspace=hspace)
    return fig


def bar_panels(n: int, ncols: int, width: float, height: float):
    """A figure of ``n`` bar-chart panels with slanted parameter names under each.

    Parameters
    ----------
    n : int
        Panels (one per output); the unused places of the last row are hidden.
    ncols : int
        Panels per row (at most ``n``).
    width, height : float
        Size of one panel's place [inch].

    Returns
    -------
    (Figure, numpy.ndarray of Axes)
        The axes in reading order.
    """
    import numpy as np
    from matplotlib.figure import Figure

    ncols = max(1, min(ncols, n))
    nrows = math.ceil(n / ncols)
    fig = Figure(figsize=(width * ncols, height * nrows))
    # rows 1.65 inch apart: the slanted names and the next panel's title
    gap, bottom, top = 1.65, 1.25, 0.65
    axes_height = (height * nrows - bottom - top - (nrows - 1) * gap) / nrows
    margins(fig, left=0.85, right=0.15, bottom=bottom, top=top, wspace=0.3,
            hspace=gap / axes_height)
    axes = np.atleast_1d(fig.subplots(nrows, ncols, squeeze=False)).ravel()
    for ax in axes[n:]:
        ax.set_visible(False)
    return fig, axes


def two_panels(width: float = 11.0, height: float = 4.2):
    """A figure of two side-by-side panels with a title above (convergence figures).

    Returns
    -------
    (Figure, Axes, Axes)
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height))
    margins(fig, left=0.75, right=0.15, bottom=0.6, top=0.7, wspace=0.22)
    ax1, ax2 = fig.subplots(1, 2)
    return fig, ax1, ax2


def per_output_panels(table, ncols: int, *, per_name: float = 0.55, min_width: float = 4.5,
                      height: float = 3.4):
    """Bar-chart panels of a long table of indices, one per output.

    Parameters
    ----------
    table : pandas.DataFrame
        Columns ``output`` and ``parameter`` (and the indices to draw), one row per pair.
    ncols : int
        Panels per row.
    per_name, min_width, height : float
        A panel is ``max(min_width, per_name * parameters + 1.5)`` inches wide and ``height``
        inches tall.

    Returns
    -------
    (Figure, list of (Axes, str, DataFrame), numpy.ndarray)
        The figure; per output its axes, its name and its rows indexed by parameter in
        first-seen order (the axes' x order, names slanted under each panel); the bar
        positions. Call ``axes[0].legend`` and ``fig.suptitle`` on the result.
    """
    import numpy as np

    outputs = list(dict.fromkeys(table["output"]))
    names = list(dict.fromkeys(table["parameter"]))
    fig, axes = bar_panels(len(outputs), ncols, max(min_width, per_name * len(names) + 1.5),
                           height)
    x = np.arange(len(names))
    labels = [n.replace("_", " ") for n in names]
    panels = []
    for ax, out in zip(axes, outputs, strict=False):
        ax.set_xticks(x, labels, rotation=35, ha="right", fontsize="small")
        ax.axhline(0, color="0.3", lw=0.8)
        panels.append((ax, out, table[table["output"] == out].set_index("parameter")
                       .reindex(names)))
    return fig, panels, x
