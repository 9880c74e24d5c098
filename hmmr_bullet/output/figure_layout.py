"""Writing a figure and laying out its panels: the mechanics every figure of
:mod:`hmmr_bullet.output.figures` shares (the PNG writer, fixed margins, a legend that fits)."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # headless by default: never open a window
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from ..atomic import atomic_write  # noqa: E402


def save_figure(fig, path: str | Path) -> Path:
    """Write ``fig`` as a PNG file and close it: the one writer every figure of
    :mod:`hmmr_bullet.output.figures` goes through.

    The file is written atomically (a reader never sees half a PNG) at a fixed resolution, and
    the number of panels (visible axes with data) goes into the PNG's text chunk ``panels``
    (read back by :func:`panels_of`). A caller that wants the drawn figure itself (tests) can
    wrap this function: the figure's axes, lines and legends stay intact after it is closed.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The drawn figure; it is closed once written.
    path : str or Path
        The PNG file to write (replaced if it exists).

    Returns
    -------
    Path
        The file written.
    """
    buf = io.BytesIO()
    panels = sum(1 for ax in fig.axes if ax.get_visible() and ax.has_data())
    fig.savefig(buf, format="png", dpi=110, metadata={"panels": str(panels)})
    plt.close(fig)
    return atomic_write(path, buf.getvalue())


def fixed_layout(fig, *, left: float, right: float, top: float, bottom: float, wgap: float, hgap: float) -> None:
    """Margins and gaps in inches for a grid of panels (``subplots_adjust`` wants fractions).
    For the figures that ``sim`` and ``reproduce`` draw on every run: constrained layout would
    lay each figure out by drawing it one extra time."""
    w, h = fig.get_size_inches()
    gs = fig.axes[0].get_subplotspec().get_gridspec()
    rows, cols = gs.get_geometry()
    aw = (w - left - right - (cols - 1) * wgap) / cols  # one panel's width
    ah = (h - top - bottom - (rows - 1) * hgap) / rows  # the mean panel height
    fig.subplots_adjust(left=left / w, right=1 - right / w, top=1 - top / h, bottom=bottom / h,
                        wspace=wgap / aw, hspace=hgap / ah)


# a figure of one or two method columns still holds its title and its legend in this width
MIN_WIDTH = 6.5  # in
LEGEND_ENTRY = 1.9  # in: the widest legend entry at 8 pt, its handle included


def legend_grid(n_entries: int, width: float) -> tuple[int, int]:
    """(columns, rows) of a legend of ``n_entries`` below the panels of a figure ``width``
    inches wide: as many columns as fit, so the legend never runs past the edges."""
    ncol = min(n_entries, max(1, int((width - 0.5) // LEGEND_ENTRY)))
    return ncol, -(-n_entries // ncol)


#: methods side by side in a figure with a column per method; more go into another band of rows
#: below: eight columns shrink each panel's ticks below reading size at a page's width
METHODS_PER_ROW = 4
BAND_GAP = 0.75  # in: between bands, the lower panels' tick labels and the next band's titles


def method_bands(n_methods: int) -> tuple[int, int]:
    """(columns, bands) of a figure with a panel (or a column of panels) per method:
    :data:`METHODS_PER_ROW` side by side at most."""
    cols = max(1, min(n_methods, METHODS_PER_ROW))
    return cols, -(-n_methods // cols)


def row_major(handles: list, ncol: int) -> list:
    """``handles`` reordered so that a legend of ``ncol`` columns, which matplotlib fills
    column by column, reads them row by row (a caption may refer to their order)."""
    return [handles[k] for c in range(ncol) for k in range(c, len(handles), ncol)]


def method_grid(n_methods: int, *, column: float, band: float, left: float, right: float, top: float,
                bottom: float, wgap: float, hgap: float, legend_entries: int, height_ratios=(1.0, 1.0)):
    """A figure with a column of panels per method, at most :data:`METHODS_PER_ROW` methods
    side by side; the next ones in bands below. Sizes in inches: ``column`` per method
    column, ``band`` the panels' heights in one band (the gaps apart), the margins and gaps of
    :func:`fixed_layout`; ``bottom`` grows by the rows of a legend of ``legend_entries``.

    Returns
    -------
    fig : matplotlib.figure.Figure
    axs : ndarray of Axes, shape (len(height_ratios), n_methods)
        ``axs[r, c]``: panel ``r`` of method ``c``; the grid's cells no method takes are hidden.
    ncol : int
        The columns of the legend below the panels (:func:`legend_grid`).
    """
    (cols, bands), rows = method_bands(n_methods), len(height_ratios)
    width = max(column * cols + 0.6, MIN_WIDTH)
    ncol, legend_rows = legend_grid(legend_entries, width)
    bottom += 0.2 * legend_rows
    gap = hgap if bands == 1 else max(hgap, BAND_GAP)
    fig, grid = plt.subplots(rows * bands, cols, figsize=(width, top + bottom + bands * band + (rows * bands - 1) * gap),
                             squeeze=False, gridspec_kw={"height_ratios": list(height_ratios) * bands})
    fixed_layout(fig, left=left, right=right, top=top, bottom=bottom, wgap=wgap, hgap=gap)
    axs = np.empty((rows, n_methods), dtype=object)
    for c in range(n_methods):
        for r in range(rows):
            axs[r, c] = grid[rows * (c // cols) + r, c % cols]
    for c in range(n_methods, bands * cols):
        for r in range(rows):
            grid[rows * (c // cols) + r, c % cols].set_visible(False)
    return fig, axs, ncol


def figure_title(fig, text: str) -> None:
    """The figure's title, 0.1 in below its top edge whatever its height (the margins of
    :func:`fixed_layout` are in inches too)."""
    fig.suptitle(text, fontsize=10, y=1 - 0.1 / fig.get_figheight(), va="top")


def first_in_row(c: int) -> bool:
    """Whether method column ``c`` of :func:`method_grid` starts a band: its panels carry the
    y labels."""
    return c % METHODS_PER_ROW == 0


def panels_of(path: str | Path) -> int:
    """The number of panels (axes with data) recorded in a figure written by :func:`save_figure`."""
    with Image.open(path) as im:
        return int(im.info["panels"])
