"""The figures' layout engine: a grid of axes laid out from one measurement of its texts.

Matplotlib's constrained layout measures every axes' tick labels, labels and titles twice
and solves a general constraint system; on a figure of tens of axes it costs as much as
drawing the figure. The figures of this package are simpler: their axes fill the cells of
one `GridSpec`, with a title at the top of the figure and a legend at its bottom.
[`GridLayout`][ftsmc_pin.plots.layout.GridLayout] lays such a figure out directly:

1. each axes is placed where it would be with typical margins (the first guess);
2. each axes' decorations (tick labels, axis labels, title) are measured once, as the
   overhang of its tight box beyond its frame, on each side;
3. each grid column gets the widest left and right overhang of its axes, each grid row the
   tallest top and bottom overhang, and the cells share what is left of the figure in the
   grid's width and height ratios;
4. when an axis has changed length so much that it gets other ticks, the decorations are
   measured once more at the new sizes (rare: the first guess is close).

The figure title (a figure text anchored at its top) is placed a pad below the top edge,
the figure legend (``loc="lower center"``) sits on the bottom edge, and the grid fills the
space between them. A figure whose axes do not all sit in one grid is laid out by
matplotlib's constrained layout instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg
from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec
from matplotlib.layout_engine import ConstrainedLayoutEngine, LayoutEngine
from matplotlib.transforms import Bbox

#: Space between the figure's edge and what is drawn next to it [in] (constrained layout's
#: default pad).
EDGE_PAD = 3.0 / 72.0
#: Space between the decorations of two neighbouring grid cells [in].
CELL_GAP = 6.0 / 72.0
#: The first guess of an axes' overhangs [in]: left (y tick labels and label), right, top
#: (a one-line title), bottom (none: shared x axes hide their tick labels), and the bottom
#: of the last row (x tick labels and label).
GUESS_LEFT, GUESS_RIGHT, GUESS_TOP, GUESS_BOTTOM, GUESS_LAST_BOTTOM = 0.65, 0.0, 0.19, 0.05, 0.43
#: Measurements at most: the first, and those of the axes whose ticks the new sizes change.
MEASURES = 3
#: The smallest share of the figure's width or height left to the axes (a figure too small
#: for its texts is drawn with overlapping texts rather than with negative sizes).
MIN_AXES_SHARE = 0.1


@dataclass
class _Margins:
    """Per grid column the left and right overhang, per grid row the top and bottom one [in]."""

    left: np.ndarray
    right: np.ndarray
    top: np.ndarray
    bottom: np.ndarray

    @classmethod
    def guess(cls, nrows: int, ncols: int) -> _Margins:
        bottom = np.full(nrows, GUESS_BOTTOM)
        bottom[-1] = GUESS_LAST_BOTTOM
        return cls(
            np.full(ncols, GUESS_LEFT), np.full(ncols, GUESS_RIGHT),
            np.full(nrows, GUESS_TOP), bottom,
        )  # fmt: skip


def _one_grid(axes: Sequence[Axes]) -> GridSpec | None:
    """The one GridSpec all ``axes`` sit in (None if some axes has none, or they differ)."""
    grids = set()
    for ax in axes:
        spec = ax.get_subplotspec()
        if spec is None:
            return None
        grids.add(spec.get_gridspec())
    return grids.pop() if len(grids) == 1 else None


def _ticks(ax: Axes) -> list[np.ndarray]:
    """Where the axes' axis put their major and minor ticks (the locators depend on the
    axes' size, and the tick labels on them)."""
    return [
        np.asarray(locator(), dtype=float)
        for axis in (ax.xaxis, ax.yaxis)
        for locator in (axis.get_major_locator(), axis.get_minor_locator())
    ]


def _same_ticks(a: list[np.ndarray], b: list[np.ndarray]) -> bool:
    return all(x.shape == y.shape and np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def _overhangs(ax: Axes, renderer) -> tuple[float, float, float, float]:
    """How far the axes' decorations reach beyond its frame [in]: left, right, top, bottom.

    The decorations are the tick labels, the axis labels, the titles and the texts of the
    axes (notes written at its edge); its lines and patches are clipped to its frame, and its
    spines' tick marks lie under the tick labels, so they are not measured."""
    frame = ax.get_window_extent(renderer)
    texts = [text for text in ax.texts if text.get_visible()]
    tight = ax.get_tightbbox(renderer, for_layout_only=True, bbox_extra_artists=texts)
    if tight is None:
        return 0.0, 0.0, 0.0, 0.0
    dpi = ax.get_figure(root=True).dpi
    return (
        (frame.x0 - tight.x0) / dpi, (tight.x1 - frame.x1) / dpi,
        (tight.y1 - frame.y1) / dpi, (frame.y0 - tight.y0) / dpi,
    )  # fmt: skip


def _margins(grid: GridSpec, overhangs: dict[Axes, tuple[float, float, float, float]]) -> _Margins:
    """The widest overhang of each grid column's axes on each side, the tallest of each row's."""
    nrows, ncols = grid.get_geometry()
    margins = _Margins(np.zeros(ncols), np.zeros(ncols), np.zeros(nrows), np.zeros(nrows))
    for ax, (left, right, top, bottom) in overhangs.items():
        spec = ax.get_subplotspec()
        rows, cols = spec.rowspan, spec.colspan
        margins.left[cols.start] = max(margins.left[cols.start], left)
        margins.right[cols.stop - 1] = max(margins.right[cols.stop - 1], right)
        margins.top[rows.start] = max(margins.top[rows.start], top)
        margins.bottom[rows.stop - 1] = max(margins.bottom[rows.stop - 1], bottom)
    return margins


def _renderer(fig: Figure):
    """The renderer that measures the texts: the figure's Agg canvas's (the one that draws
    it), or, for a figure printed by another backend, an Agg renderer of the same size."""
    if isinstance(fig.canvas, FigureCanvasAgg):
        return fig.canvas.get_renderer()
    width, height = fig.bbox.size
    return RendererAgg(int(width), int(height), fig.dpi)


class GridLayout(LayoutEngine):
    """The layout engine of every figure of this package (see the module's description).

    Args:
        edge_pad: space between the figure's edge and the texts next to it [in].
        cell_gap: space between the decorations of neighbouring cells [in].
    """

    _adjust_compatible = False
    _colorbar_gridspec = False

    def __init__(self, *, edge_pad: float = EDGE_PAD, cell_gap: float = CELL_GAP) -> None:
        super().__init__()
        self._params = {"edge_pad": float(edge_pad), "cell_gap": float(cell_gap)}

    def set(self, *, edge_pad: float | None = None, cell_gap: float | None = None) -> None:
        """Change the pads [in]."""
        for key, value in (("edge_pad", edge_pad), ("cell_gap", cell_gap)):
            if value is not None:
                self._params[key] = float(value)

    def execute(self, fig: Figure) -> None:
        """Lay ``fig`` out: place its title, legend and axes."""
        axes = [ax for ax in fig.axes if ax.get_visible()]
        grid = _one_grid(axes)
        if grid is None:
            ConstrainedLayoutEngine().execute(fig)
            return
        renderer = _renderer(fig)
        nrows, ncols = grid.get_geometry()
        top, bottom = self._place_title_and_legend(fig, renderer)
        self._place(fig, grid, axes, _Margins.guess(nrows, ncols), top, bottom)
        overhangs = {}
        for _ in range(MEASURES):
            ticks = {ax: _ticks(ax) for ax in axes}
            overhangs.update({ax: _overhangs(ax, renderer) for ax in axes if ax not in overhangs})
            self._place(fig, grid, axes, _margins(grid, overhangs), top, bottom)
            # an axis whose length now gives it other ticks: measured again at its new size
            moved = [ax for ax in axes if not _same_ticks(ticks[ax], _ticks(ax))]
            if not moved:
                break
            for ax in moved:
                del overhangs[ax]

    def _place_title_and_legend(self, fig: Figure, renderer) -> tuple[float, float]:
        """Put the figure's top-anchored texts a pad below its top edge; return the heights
        [in] the texts take at the top and the figure legends at the bottom (pads included)."""
        pad = self._params["edge_pad"]
        width, height = fig.get_size_inches()
        dpi = fig.dpi
        top = 0.0
        for text in fig.texts:
            if not (text.get_visible() and text.get_text() and text.get_va() == "top"):
                continue
            text.set_y(1.0 - pad / height)
            extent = text.get_window_extent(renderer)
            top = max(top, height - extent.y0 / dpi)
        bottom = 0.0
        for legend in fig.legends:
            if legend.get_visible():
                bottom = max(bottom, legend.get_window_extent(renderer).y1 / dpi)
        return top + (pad if top else 0.0), bottom + (pad if bottom else 0.0)

    def _place(
        self,
        fig: Figure,
        grid: GridSpec,
        axes: Sequence[Axes],
        margins: _Margins,
        top: float,
        bottom: float,
    ) -> None:
        """Place every axes in its cells for these margins [in]."""
        pad, gap = self._params["edge_pad"], self._params["cell_gap"]
        width, height = fig.get_size_inches()
        nrows, ncols = grid.get_geometry()
        ratios_w = np.asarray(grid.get_width_ratios() or np.ones(ncols), dtype=float)
        ratios_h = np.asarray(grid.get_height_ratios() or np.ones(nrows), dtype=float)
        fixed_w = 2 * pad + margins.left.sum() + margins.right.sum() + (ncols - 1) * gap
        fixed_h = top + bottom + 2 * pad + margins.top.sum() + margins.bottom.sum()
        fixed_h += (nrows - 1) * gap
        cell_w = max(width - fixed_w, MIN_AXES_SHARE * width) * ratios_w / ratios_w.sum()
        cell_h = max(height - fixed_h, MIN_AXES_SHARE * height) * ratios_h / ratios_h.sum()
        lefts = (
            pad
            + np.cumsum(margins.left + cell_w + margins.right + gap)
            - (cell_w + margins.right + gap)
        )
        tops = (
            height
            - top
            - pad
            - np.cumsum(margins.top + cell_h + margins.bottom + gap)
            + (cell_h + margins.bottom + gap)
        )
        for ax in axes:
            spec = ax.get_subplotspec()
            rows, cols = spec.rowspan, spec.colspan
            x0 = lefts[cols.start]
            x1 = lefts[cols.stop - 1] + cell_w[cols.stop - 1]
            y1 = tops[rows.start]
            y0 = tops[rows.stop - 1] - cell_h[rows.stop - 1]
            box = Bbox.from_extents(x0 / width, y0 / height, x1 / width, y1 / height)
            ax.set_position(box)
            ax.set_in_layout(True)  # set_position takes an axes out of layouts: it stays in
