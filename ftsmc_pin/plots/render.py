"""Writing a figure as PNG in one pass, with each long line reduced to what its pixels show.

``Figure.savefig`` draws every sample of every line.
[`render_png`][ftsmc_pin.plots.render.render_png] lays the figure out once (with its layout
engine, [`GridLayout`][ftsmc_pin.plots.layout.GridLayout] for the figures of this package),
reduces each long time-series line to at most eight samples per pixel column of its axes
([`pixel_extremes`][ftsmc_pin.plots.render.pixel_extremes]: the first and the last sample
of the column, its lowest and its highest, and the samples next to those two, in their
order), draws once with the Agg canvas and writes the pixels as PNG with a light zlib level
and no row filter ([`write_png`][ftsmc_pin.plots.render.write_png]). In every pixel column
the reduced line reaches exactly the data's lowest and highest value, enters and leaves the
column at the same samples, and draws the segments into and out of each extreme as the full
line does; the topmost and bottommost ink of each column of the picture matches the
full-resolution render's (tests/test_render.py rasterizes both).
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

#: zlib level of the PNG files: 1 encodes several times faster than the default 6, for
#: files about a quarter larger (the pixels are the same).
PNG_COMPRESS_LEVEL = 1
#: The PNG file signature, and the colour types of its header: 8-bit RGB and RGBA.
PNG_SIGNATURE, PNG_RGB, PNG_RGBA = b"\x89PNG\r\n\x1a\n", 2, 6
#: Metres per inch (a PNG states its pixel density per metre).
METRES_PER_INCH = 0.0254

#: A line is reduced only when it has more than this many samples per pixel column of its
#: axes: below, drawing it costs little and the reduction would keep nearly every sample.
REDUCE_ABOVE_PER_COLUMN = 2.0

#: Samples kept per pixel column at most: first, last, lowest, highest, and the lowest's and
#: the highest's neighbours.
KEPT_PER_COLUMN = 8


def pixel_extremes(x_px: np.ndarray, y_px: np.ndarray) -> np.ndarray:
    """Indices of the samples to keep so that a line draws the same per pixel column.

    The samples are cut into groups of consecutive samples that fall in one pixel column
    (``floor(x_px)``) and are all finite or all non-finite (a gap). Of each group of finite
    samples the first, the one with the lowest ``y_px``, the one with the highest, the samples
    next to those two, and the last are kept; of a gap its first and last sample (so the line
    still breaks there). The indices
    come back sorted, so the kept samples are drawn in their original order.

    Args:
        x_px: the samples' x in display pixels, non-decreasing (a time axis).
        y_px: the samples' y in display pixels (NaN or inf where the line has a gap).

    Returns:
        Sorted indices into the samples (all of them when there are fewer than two).
    """
    n = len(x_px)
    if n < 2:
        return np.arange(n)
    column = np.floor(x_px)
    finite = np.isfinite(y_px)
    change = (column[1:] != column[:-1]) | (finite[1:] != finite[:-1])
    starts = np.concatenate(([0], np.flatnonzero(change) + 1))
    ends = np.concatenate((starts[1:], [n])) - 1  # inclusive
    group = np.repeat(np.arange(len(starts)), ends - starts + 1)
    # Within each group, samples ordered by y (non-finite ones last): the first finite one is
    # the lowest, the last finite one the highest.
    y_key = np.where(finite, y_px, np.inf)
    order = np.lexsort((y_key, group))
    lowest = order[starts]
    n_finite = np.add.reduceat(finite.astype(np.int64), starts)
    highest = order[starts + np.maximum(n_finite, 1) - 1]
    # The samples next to each extreme too: the segments into and out of an extreme are then
    # the full line's, so their stroke spills into the neighbouring columns the same way.
    around = np.concatenate((lowest - 1, lowest + 1, highest - 1, highest + 1))
    around = around[(around >= 0) & (around < n)]
    return np.unique(np.concatenate((starts, ends, lowest, highest, around)))


def _reducible(line: Line2D, ax: Axes) -> bool:
    """Whether a line is a plain time series of ``ax``: drawn in its data coordinates, no
    markers, straight segments (steps and markers would be drawn differently if reduced)."""
    return (
        line.get_visible()
        and line.get_transform() == ax.transData
        and line.get_marker() in (None, "None", "none", "", " ")
        and line.get_drawstyle() == "default"
    )


def reduce_lines(fig: Figure) -> int:
    """Reduce every long time-series line of ``fig`` to its pixel extremes (at the figure's
    current layout and dpi; `pixel_extremes`). Returns the number of lines reduced."""
    reduced = 0
    for ax in fig.axes:
        width = max(1.0, ax.get_window_extent().width)
        for line in ax.get_lines():
            x = np.asarray(line.get_xdata(), dtype=float)
            if x.ndim != 1 or len(x) <= REDUCE_ABOVE_PER_COLUMN * width or not _reducible(line, ax):
                continue
            y = np.asarray(line.get_ydata(), dtype=float)
            if y.shape != x.shape or not np.all(np.diff(x) >= 0):
                continue  # not a time series (a path in the plane): left as it is
            ax.get_xlim(), ax.get_ylim()  # the view limits, autoscaled if they are stale
            inside = np.full_like(x, ax.get_ylim()[0])  # a y the axis maps (log: positive)
            with np.errstate(all="ignore"):
                x_px = ax.transData.transform(np.column_stack((x, inside)))[:, 0]
                y_px = ax.transData.transform(np.column_stack((x, y)))[:, 1]
            if not np.all(np.isfinite(x_px)):
                continue
            keep = pixel_extremes(x_px, y_px)
            if len(keep) < len(x):
                line.set_data(x[keep], y[keep])
                reduced += 1
    return reduced


def render_png(fig: Figure, path: Path, dpi: int, *, reduce: bool = True) -> Path:
    """Lay ``fig`` out once, reduce its long lines (unless ``reduce`` is False), draw it with
    the Agg canvas at ``dpi`` and write it as PNG to ``path``; returns ``path``.

    The pixels are those of ``fig.savefig(path, dpi=dpi)`` when ``reduce`` is False; with it,
    the same extremes per pixel column (`pixel_extremes`). The figure keeps the reduced
    lines and no layout engine afterwards (it was made to be written)."""
    canvas = FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    engine = fig.get_layout_engine()
    if engine is not None:
        canvas.get_renderer()  # the layout measures text with the canvas's renderer
        engine.execute(fig)
        fig.set_layout_engine("none")  # laid out: the draw below must not do it again
    if reduce:
        reduce_lines(fig)
    canvas.draw()
    path.parent.mkdir(parents=True, exist_ok=True)
    return write_png(path, np.asarray(canvas.buffer_rgba()), dpi)


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))


def write_png(path: Path, rgba: np.ndarray, dpi: float) -> Path:
    """Write the pixels ``rgba`` (H, W, 4, uint8) as a PNG file of ``dpi`` to ``path``.

    The image is stored as RGB when every pixel is opaque (a figure's white background), as
    RGBA otherwise, each row unfiltered and the whole compressed at zlib level
    `PNG_COMPRESS_LEVEL`. On a figure (large areas of one colour, thin lines) the rows compress
    about as well unfiltered as with the filters a PNG library tries for each row, and the
    file is written several times faster; the pixels are the same either way."""
    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    height, width, _ = rgba.shape
    opaque = bool(np.all(rgba[..., 3] == 255))
    pixels = rgba[..., :3] if opaque else rgba
    rows = np.zeros((height, 1 + pixels.shape[1] * pixels.shape[2]), dtype=np.uint8)
    rows[:, 1:] = pixels.reshape(height, -1)  # column 0: filter type 0 (none) of each row
    density = int(dpi / METRES_PER_INCH + 0.5)
    header = struct.pack(">IIBBBBB", width, height, 8, PNG_RGB if opaque else PNG_RGBA, 0, 0, 0)
    data = b"".join((
        PNG_SIGNATURE,
        _png_chunk(b"IHDR", header),
        _png_chunk(b"pHYs", struct.pack(">IIB", density, density, 1)),  # 1: per metre
        _png_chunk(b"IDAT", zlib.compress(rows.tobytes(), PNG_COMPRESS_LEVEL)),
        _png_chunk(b"IEND", b""),
    ))  # fmt: skip
    path.write_bytes(data)
    return path
