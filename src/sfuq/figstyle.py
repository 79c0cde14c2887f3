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
