"""Figures written in one pass with each line reduced to its pixel extremes: the reduced
picture has the same extremes per pixel column as the full-resolution render of the same
data, and the figures written by worker processes are those written here."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image
from test_plot_layout import synthetic_run

from ftsmc_pin import plots
from ftsmc_pin.errors import PlotError
from ftsmc_pin.plots.parallel import FigureBatch, FigureJob
from ftsmc_pin.plots.render import KEPT_PER_COLUMN, pixel_extremes, reduce_lines, render_png
from ftsmc_pin.plots.writers import figure_jobs


def chattering(n: int = 20000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A decaying period-two chatter on a sine, with noise, a gap (NaN) and one spike."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 20.0, n)
    sign = np.where(np.arange(n) % 2, 1.0, -1.0)
    y = np.sin(t) + 0.3 * sign * np.exp(-t / 5) + 0.05 * rng.standard_normal(n)
    y[n // 4 : n // 4 + 200] = np.nan
    y[3 * n // 5] = 8.0
    return t, y


def test_pixel_extremes_keep_each_columns_first_last_lowest_and_highest():
    """Against a brute-force pass over the columns: in each run of samples sharing a column
    (and finiteness), the kept samples include its first, last, lowest and highest and the
    samples next to those two, at most KEPT_PER_COLUMN are kept, in their original order."""
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(0, 50, 3000))
    y = rng.standard_normal(3000)
    y[100:130] = np.nan
    keep = pixel_extremes(x, y)
    assert np.all(np.diff(keep) > 0)
    kept = set(keep.tolist())
    column, finite = np.floor(x), np.isfinite(y)
    start = 0
    for i in range(1, len(x) + 1):
        if i == len(x) or column[i] != column[start] or finite[i] != finite[start]:
            group = np.arange(start, i)
            mine = [k for k in group if k in kept]
            assert group[0] in kept and group[-1] in kept
            if finite[start]:
                for extreme in (group[np.argmin(y[group])], group[np.argmax(y[group])]):
                    near = {extreme - 1, extreme, extreme + 1} & set(range(len(x)))
                    assert near <= kept
            assert len(mine) <= KEPT_PER_COLUMN
            start = i


def _line_figure(t, y, log: bool) -> Figure:
    fig = Figure(figsize=(6, 3))
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_axis_off()
    (ax.semilogy if log else ax.plot)(t, y, color="k", lw=1.0)
    return fig


def _column_extents(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Topmost and bottommost drawn (non-white) row of each pixel column."""
    drawn = np.asarray(Image.open(path).convert("L")) < 250
    rows = np.arange(drawn.shape[0])[:, None]
    return np.where(drawn, rows, drawn.shape[0]).min(0), np.where(drawn, rows, -1).max(0)


def _reach(extent: np.ndarray, pick) -> np.ndarray:
    """Per column, ``pick`` (np.min or np.max) of the extent over the column and its two
    neighbours."""
    padded = np.pad(extent, 1, mode="edge")
    return pick(np.stack((padded[:-2], padded[1:-1], padded[2:])), axis=0)


def _same_extremes(a: Path, b: Path) -> bool:
    """Whether each column's topmost and bottommost ink of one render is reached by the other
    render in that column or a neighbour, both ways, and the same columns have ink.

    A neighbour counts because a stroke is wider than a pixel: the full line's segments near a
    column's edge spill into the next column, where the reduced line, which keeps only each
    column's first, last and extreme samples (and the extremes' neighbours), may not have them.
    """
    (top_a, bottom_a), (top_b, bottom_b) = _column_extents(a), _column_extents(b)
    height = np.asarray(Image.open(a)).shape[0]
    return bool(
        np.all((top_a == height) == (top_b == height))
        and np.all(top_b >= _reach(top_a, np.min))
        and np.all(top_a >= _reach(top_b, np.min))
        and np.all(bottom_b <= _reach(bottom_a, np.max))
        and np.all(bottom_a <= _reach(bottom_b, np.max))
    )


@pytest.mark.parametrize("log", [False, True])
def test_reduced_render_has_the_full_renders_extremes_in_every_pixel_column(tmp_path, log):
    """A 20 000-sample chattering line with a gap and a spike, rasterized by Agg in full and
    reduced to about 7 samples per column of 600: each column's topmost and bottommost ink
    agree (`_same_extremes`, no pixel of tolerance), and the reduced line has exactly the
    raw data's minimum and maximum per pixel column. Keeping every 5th sample instead (as
    many samples) fails the same check: the test sees a lost extreme."""
    t, y = chattering()
    if log:
        y = np.abs(y) + 1e-6
    full = render_png(_line_figure(t, y, log), tmp_path / "full.png", 100, reduce=False)
    fig = _line_figure(t, y, log)
    reduced = render_png(fig, tmp_path / "reduced.png", 100)
    line = fig.axes[0].get_lines()[0]
    assert len(line.get_xdata()) <= 8 * 600 < len(t)
    assert _same_extremes(full, reduced)
    ax = fig.axes[0]
    kept_t, kept_y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
    columns = np.floor(ax.transData.transform(np.column_stack((t, np.ones_like(t))))[:, 0])
    kept_columns = np.floor(
        ax.transData.transform(np.column_stack((kept_t, np.ones_like(kept_t))))[:, 0]
    )
    for c in np.unique(columns[np.isfinite(y)]):
        raw, mine = y[(columns == c) & np.isfinite(y)], kept_y[kept_columns == c]
        assert np.nanmin(mine) == raw.min() and np.nanmax(mine) == raw.max()
    naive = render_png(_line_figure(t[::5], y[::5], log), tmp_path / "naive.png", 100)
    assert not _same_extremes(full, naive)


def test_unreduced_render_is_savefig_pixel_for_pixel(tmp_path):
    """Without the reduction the one-pass render is matplotlib's savefig, pixel for pixel
    (the layout is the figure's layout engine, run once instead of at each draw)."""
    runs = [synthetic_run(2, "ftsmc", True, 1), synthetic_run(2, "computed_torque", False, 2)]
    buffer = io.BytesIO()
    plots.error_figure(runs, "position").savefig(buffer, dpi=120, format="png")
    mine = render_png(plots.error_figure(runs, "position"), tmp_path / "e.png", 120, reduce=False)
    with Image.open(mine) as written, Image.open(buffer) as theirs:
        assert written.mode == "RGB" and theirs.mode == "RGBA"  # opaque: stored without alpha
        assert written.info["dpi"] == pytest.approx((120, 120), abs=0.0254)  # whole px/m
        np.testing.assert_array_equal(np.asarray(written.convert("RGBA")), np.asarray(theirs))


def test_write_png_stores_the_pixels_it_is_given(tmp_path):
    """A PNG of `write_png` decodes to exactly its pixels: RGB when all are opaque, RGBA when
    some are not (a transparent figure), with the given density."""
    from ftsmc_pin.plots.render import write_png

    rng = np.random.default_rng(7)
    pixels = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    opaque = pixels.copy()
    opaque[..., 3] = 255
    for name, image, mode in (("a.png", pixels, "RGBA"), ("b.png", opaque, "RGB")):
        path = write_png(tmp_path / name, image, 150)
        with Image.open(path) as read:
            assert read.mode == mode and read.size == (53, 37)
            assert read.info["dpi"] == pytest.approx((150, 150), abs=0.0254)  # whole px/m
            np.testing.assert_array_equal(np.asarray(read.convert("RGBA")), image)


def test_markers_paths_and_short_lines_are_left_as_they_are():
    """Only long time series are reduced: a line with markers, a path that goes back in x,
    and a line with fewer samples than two per pixel column keep all their samples."""
    t, y = chattering(4000)
    fig = Figure(figsize=(4, 2))
    ax = fig.add_subplot()
    ax.plot(t, y, "o-", ms=1)
    ax.plot(np.cos(t), np.sin(t))
    ax.plot(t[:300], y[:300])
    ax.plot(t, y)
    fig.canvas.draw()
    assert reduce_lines(fig) == 1
    assert [len(ln.get_xdata()) for ln in ax.get_lines()[:3]] == [4000, 4000, 300]


def test_figures_written_by_workers_are_those_written_here(tmp_path):
    """plot_all with two worker processes writes the same files, byte for byte, as without
    workers (Agg is deterministic)."""
    runs = [synthetic_run(2, "ftsmc", True, 1), synthetic_run(2, "computed_torque", False, 2)]
    here = plots.plot_all(runs, tmp_path / "here", workers=0)
    there = plots.plot_all(runs, tmp_path / "there", workers=2)
    assert [p.name for p in here] == [p.name for p in there]
    for a, b in zip(here, there, strict=True):
        assert a.read_bytes() == b.read_bytes(), a.name


def _broken() -> Figure:
    raise PlotError("this figure cannot be drawn")


def test_a_figure_that_fails_in_a_worker_raises_its_error_here(tmp_path):
    """The error of a failing figure is raised in the calling process, as without workers;
    the other figures were written."""
    runs = [synthetic_run(2, "ftsmc", True, 1)]
    jobs = figure_jobs(runs, tmp_path)
    jobs.insert(1, FigureJob(_broken, tmp_path / "broken.png", jobs[0].write))
    with pytest.raises(PlotError, match="cannot be drawn"):
        with FigureBatch(jobs, workers=2) as batch:
            batch.wait()
    assert (tmp_path / "tracking_position.png").is_file()
    assert not (tmp_path / "broken.png").exists()
