"""Fixed figure layouts: margins in inches instead of a layout engine.

Matplotlib's constrained layout measures every text of a figure in an extra drawing pass,
which is a third of a report figure's drawing time. The report's figures have known contents
(axis labels, a title, a colour bar or a legend beside the axes), so they are laid out with
margins given in inches, which keep their size when the figure's size changes.
"""

from __future__ import annotations

from matplotlib.figure import Figure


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
    import math

    import numpy as np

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
