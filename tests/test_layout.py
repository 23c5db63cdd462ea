"""The figures' layout engine (ftsmc_pin.plots.layout.GridLayout): every text inside the
figure, the grid's cells in order and aligned, the same layout whatever the first guess, and
matplotlib's constrained layout for a figure that is not one grid."""

from __future__ import annotations

import itertools
from unittest import mock

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.text import Text
from test_plot_layout import FIGURES, synthetic_run

from ftsmc_pin.plots import layout
from ftsmc_pin.plots.layout import GridLayout


def _runs(nv: int):
    return [synthetic_run(nv, "ftsmc", True, 1), synthetic_run(nv, "computed_torque", False, 2)]


def _drawn_text_boxes(fig: Figure) -> list[tuple[str, object]]:
    """The boxes [px] of the texts the renderer draws on ``fig`` (one Agg draw)."""
    drawn: dict[int, Text] = {}
    original = Text.draw

    def recording_draw(self, renderer):
        original(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn[id(self)] = self

    canvas = FigureCanvasAgg(fig)
    with mock.patch.object(Text, "draw", recording_draw):
        canvas.draw()
    renderer = canvas.get_renderer()
    return [(t.get_text(), t.get_window_extent(renderer)) for t in drawn.values()]


def _positions(fig: Figure) -> np.ndarray:
    return np.array([ax.get_position().extents for ax in fig.axes])


@pytest.mark.parametrize("nv", [2, 7])
def test_every_text_lies_inside_the_figure(nv):
    """No tick label, axis label, title or legend entry of any figure of a run is cut by the
    figure's edge (half a pixel of anti-aliasing allowed)."""
    outside = {}
    for name, make in FIGURES.items():
        fig = make(_runs(nv))
        width, height = fig.bbox.size
        for text, box in _drawn_text_boxes(fig):
            if box.x0 < -0.5 or box.y0 < -0.5 or box.x1 > width + 0.5 or box.y1 > height + 0.5:
                outside.setdefault(name, []).append((text, box.extents.round(1)))
    assert not outside, outside


def test_grid_cells_are_aligned_ordered_and_apart():
    """The error figure of 7 joints (7 rows, linear and log columns): the axes of a column
    share their left and right edges, those of a row their top and bottom; rows go down the
    figure and columns across it; no two axes' tight boxes (frames with their tick labels,
    labels and titles) overlap."""
    fig = FIGURES["error_position"](_runs(7))
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    grid = np.array([ax.get_position().extents for ax in fig.axes]).reshape(7, 2, 4)
    np.testing.assert_allclose(grid[:, :, 0], grid[:1, :, 0].repeat(7, axis=0))  # x0 by column
    np.testing.assert_allclose(grid[:, :, 2], grid[:1, :, 2].repeat(7, axis=0))  # x1 by column
    np.testing.assert_allclose(grid[:, :, 1], grid[:, :1, 1].repeat(2, axis=1))  # y0 by row
    assert np.all(np.diff(grid[:, 0, 1]) < 0)  # rows go down
    assert np.all(grid[:, 0, 2] < grid[:, 1, 0])  # the log column is right of the linear one
    boxes = [ax.get_tightbbox(renderer).padded(-0.5) for ax in fig.axes]
    overlaps = [(i, j) for (i, a), (j, b) in itertools.combinations(enumerate(boxes), 2)
                if a.overlaps(b)]  # fmt: skip
    assert not overlaps


def test_layout_does_not_depend_on_its_first_guess(monkeypatch):
    """The first guess only places the axes to measure them: guessing margins twice as wide
    gives the same layout (the axes whose ticks the new sizes change are measured again),
    and laying out again changes nothing. Within half a pixel: a text's box is measured where
    its anchor falls, which the renderer snaps to whole pixels, so an overhang measured at
    another position of the axes can differ by a fraction of a pixel."""

    def layout_of(fig: Figure) -> np.ndarray:
        FigureCanvasAgg(fig).draw()
        return _positions(fig) * fig.bbox.size[[0, 1, 0, 1]]

    runs = _runs(7)
    for name in ("error_position", "torque_ftsmc", "disturbance_ftsmc"):
        reference = layout_of(FIGURES[name](runs))
        fig = FIGURES[name](runs)
        with monkeypatch.context() as patch:
            for key in ("GUESS_LEFT", "GUESS_TOP", "GUESS_BOTTOM", "GUESS_LAST_BOTTOM"):
                patch.setattr(layout, key, 2.0 * getattr(layout, key))
            patch.setattr(layout, "GUESS_RIGHT", 0.3)
            np.testing.assert_allclose(layout_of(fig), reference, atol=0.5, err_msg=name)
        again = layout_of(fig)
        np.testing.assert_allclose(again, reference, atol=0.5, err_msg=name)


def test_a_figure_that_is_not_one_grid_gets_the_constrained_layout():
    """Axes of two GridSpecs: the engine hands the figure to matplotlib's constrained layout
    (the positions are those it gives)."""

    def two_grids(engine) -> Figure:
        fig = Figure(figsize=(6, 4), layout=engine)
        top, bottom = fig.add_gridspec(2, 1)[0], fig.add_gridspec(2, 2)[1, 1]
        fig.add_subplot(top).set_ylabel("y [rad]")
        fig.add_subplot(bottom).set_title("a title")
        FigureCanvasAgg(fig).draw()
        return fig

    np.testing.assert_allclose(
        _positions(two_grids(GridLayout())), _positions(two_grids("constrained"))
    )


@pytest.mark.parametrize("scale", ["linear", "log"])
def test_axes_build_only_the_ticks_they_draw(scale):
    """InViewLocator keeps exactly the wrapped locator's ticks that lie in the view, ends
    included (a view from -0.1 to 2.1: the ticks from 0 to 2 stay), and the figure's pixels are
    those the wrapped locator gives (matplotlib never draws the others)."""
    from matplotlib.ticker import AutoLocator, LogLocator

    from ftsmc_pin.plots.style import InViewLocator

    def figure(wrap: bool):
        fig = Figure(figsize=(4, 3), layout=GridLayout())
        ax = fig.add_subplot()
        ax.set_yscale(scale)
        ax.plot([0.0, 2.0], [1e-3, 1.0] if scale == "log" else [0.0, 2.0])
        ax.set_xlim(-0.1, 2.1)
        if wrap:
            for axis in (ax.xaxis, ax.yaxis):
                axis.set_major_locator(InViewLocator(axis.get_major_locator()))
        canvas = FigureCanvasAgg(fig)
        canvas.draw()
        return fig, np.asarray(canvas.buffer_rgba()).copy()

    (plain, plain_px), (wrapped, wrapped_px) = figure(False), figure(True)
    base = plain.axes[0].xaxis.get_major_locator()
    assert isinstance(base, AutoLocator)
    assert len(base()) > len(wrapped.axes[0].xaxis.get_majorticklocs())  # one beyond each end
    np.testing.assert_allclose(wrapped.axes[0].xaxis.get_majorticklocs(), np.arange(0.0, 2.01, 0.5))
    if scale == "log":
        assert isinstance(plain.axes[0].yaxis.get_major_locator(), LogLocator)
    lo, hi = wrapped.axes[0].get_ylim()
    kept = wrapped.axes[0].yaxis.get_majorticklocs()
    assert np.all((kept >= lo * (1 - 1e-9)) & (kept <= hi * (1 + 1e-9)))
    np.testing.assert_array_equal(wrapped_px, plain_px)


def test_locator_params_reach_the_wrapped_locator():
    """ax.locator_params on a figure of the package sets the wrapped locator's parameters,
    and the ticks follow at once (no stale cached ticks)."""
    fig = FIGURES["tracking_position"](_runs(2))
    ax = fig.axes[0]
    FigureCanvasAgg(fig).draw()
    before = ax.yaxis.get_majorticklocs()
    ax.locator_params(axis="y", nbins=2)
    after = ax.yaxis.get_majorticklocs()
    assert 1 <= len(after) < len(before)
