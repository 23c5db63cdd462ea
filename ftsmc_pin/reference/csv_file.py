"""A recorded trajectory read from a CSV file, interpolated by a C2 cubic spline."""

from __future__ import annotations

import bisect
import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidParameter, TrajectoryError, TrajectoryFileNotFound
from ..interfaces import FloatArray, ReferenceSample
from ..validation import is_real, real_array
from .base import MIN_CSV_ROWS, Trajectory, _column_names, _fmt

# --------------------------------------------------------------------------------------------
# CSV trajectory


class CsvTrajectory(Trajectory):
    r"""A sampled trajectory, interpolated by a C2 cubic spline per joint.

    y(t) is the cubic spline through the nodes (t_j, y_j) (``scipy.interpolate.CubicSpline``,
    not-a-knot by default); ẏ and ÿ are its exact derivatives, continuous on [t_0, t_N]. The
    spline passes through the nodes exactly; between them the interpolation error of a smooth
    trajectory is O(h⁴) in position (h = node spacing).

    Outside [t_0, t_N], ``outside="hold"`` holds the end position with zero velocity and
    acceleration (continuous in position only, unless the recording starts and ends at rest:
    use ``bc_type="clamped"`` for zero end velocity); ``outside="extrapolate"`` continues the
    end cubics.

    Args:
        times: node times, strictly increasing, shape (N,) [s], N ≥ 4.
        positions: node positions, shape (N, nv) [rad or m].
        joint_names: column names (for `describe` and `to_csv`).
        bc_type: spline end condition: "not-a-knot", "natural" (ÿ = 0 at the ends) or
            "clamped" (ẏ = 0 at the ends).
        outside: "hold" or "extrapolate".
        source: where the data came from (for `describe`).

    Raises:
        TrajectoryError: too few rows, non-increasing times, NaN, wrong shapes, bad option.
    """

    BC_TYPES = ("not-a-knot", "natural", "clamped")
    OUTSIDE = ("hold", "extrapolate")

    def __init__(
        self,
        times: ArrayLike,
        positions: ArrayLike,
        joint_names: Sequence[str] | None = None,
        bc_type: str = "not-a-knot",
        outside: str = "hold",
        source: str = "arrays",
    ) -> None:
        try:  # NaN and inf are reported below with their rows
            t = real_array("times", times, finite=None)
            flat = isinstance(positions, np.ndarray) and positions.ndim == 1
            flat = flat or (isinstance(positions, (list, tuple)) and all(map(is_real, positions)))
            y = real_array("positions", positions, ndim=1 if flat else 2, finite=None)
        except InvalidParameter as exc:
            raise TrajectoryError(f"{source}: {exc}") from None
        if y.ndim == 1:
            y = y[:, None]
        if y.ndim != 2 or y.shape[0] != t.size or y.shape[1] < 1:
            raise TrajectoryError(
                f"{source}: positions must have shape (len(times), nv) = ({t.size}, nv), "
                f"got {y.shape}"
            )
        if t.size < MIN_CSV_ROWS:
            raise TrajectoryError(
                f"{source}: too few rows ({t.size}); a C2 spline trajectory needs at least "
                f"{MIN_CSV_ROWS} samples"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
            bad = sorted(
                set(np.flatnonzero(~np.isfinite(t)).tolist())
                | set(np.flatnonzero(~np.all(np.isfinite(y), axis=1)).tolist())
            )
            raise TrajectoryError(f"{source}: NaN or inf in data rows {bad[:10]} (0-based)")
        steps = np.diff(t)
        if np.any(steps <= 0.0):
            k = int(np.flatnonzero(steps <= 0.0)[0])
            raise TrajectoryError(
                f"{source}: time must be strictly increasing, but t[{k}] = {float(t[k])!r} >= "
                f"t[{k + 1}] = {float(t[k + 1])!r} (data rows {k} and {k + 1}, 0-based)"
            )
        if bc_type not in self.BC_TYPES:
            raise TrajectoryError(f"bc_type = {bc_type!r}: use one of {', '.join(self.BC_TYPES)}")
        if outside not in self.OUTSIDE:
            raise TrajectoryError(f"outside = {outside!r}: use one of {', '.join(self.OUTSIDE)}")
        self.joint_names = tuple(_column_names(joint_names, y.shape[1]))
        self.times = t
        self.positions = y
        self.bc_type = bc_type
        self.outside = outside
        self.source = source
        from scipy.interpolate import CubicSpline  # here, not at import: it takes a while to load

        self.spline = CubicSpline(t, y, axis=0, bc_type=bc_type, extrapolate=True)
        # c[m, k, j] multiplies (t − t_k)^(3−m) on segment k.
        self._c = np.ascontiguousarray(self.spline.c)
        # Per segment (4, nv) blocks, contiguous, so sample() slices one row of this array.
        self._c_seg = np.ascontiguousarray(self._c.transpose(1, 0, 2))
        self._last = self._c.shape[1] - 1
        self._times_list = t.tolist()  # bisect on a list beats np.searchsorted for one scalar
        for arr in (self.times, self.positions, self._c, self._c_seg):
            arr.setflags(write=False)
        self._zeros = np.zeros(self.nv)
        self._zeros.setflags(write=False)

    @property
    def nv(self) -> int:
        return int(self.positions.shape[1])

    def sample(self, t: float) -> ReferenceSample:
        times = self.times
        if self.outside == "hold":
            if t < times[0]:
                return ReferenceSample(
                    self.positions[0].copy(), self._zeros.copy(), self._zeros.copy()
                )
            if t > times[-1]:
                return ReferenceSample(
                    self.positions[-1].copy(), self._zeros.copy(), self._zeros.copy()
                )
        k = min(max(bisect.bisect_right(self._times_list, t) - 1, 0), self._last)
        h = t - self._times_list[k]
        h2 = h * h
        # Rows: d^n/dh^n of [h³, h², h, 1] for n = 0, 1, 2; one (3, 4) @ (4, nv) product.
        powers = np.array(
            [[h2 * h, h2, h, 1.0], [3.0 * h2, 2.0 * h, 1.0, 0.0], [6.0 * h, 2.0, 0.0, 0.0]]
        )
        out = powers @ self._c_seg[k]
        if t == self._times_list[-1]:
            out[0] = self.positions[-1]  # the last node exactly, not via rounding
        return ReferenceSample(out[0], out[1], out[2])

    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        t = np.asarray(t, dtype=float).reshape(-1)
        k = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, self._last)
        h = (t - self.times[k])[:, None]
        c0, c1, c2, c3 = self._c[:, k, :]
        q = ((c0 * h + c1) * h + c2) * h + c3
        v = (3.0 * c0 * h + 2.0 * c1) * h + c2
        a = 6.0 * c0 * h + 2.0 * c1
        q[t == self.times[-1]] = self.positions[-1]  # the last node exactly, not via rounding
        if self.outside == "hold":
            before = t < self.times[0]
            after = t > self.times[-1]
            q[before] = self.positions[0]
            q[after] = self.positions[-1]
            v[before | after] = 0.0
            a[before | after] = 0.0
        return q, v, a

    def describe(self) -> str:
        return (
            f"CsvTrajectory({self.source}: nv={self.nv} [{', '.join(self.joint_names)}], "
            f"{self.times.size} samples over [{_fmt(self.times[0])}, {_fmt(self.times[-1])}] s, "
            f"cubic spline {self.bc_type}, {self.outside} outside)"
        )

    @classmethod
    def from_csv(
        cls,
        path: str | Path,
        joint_names: Sequence[str] | None = None,
        nv: int | None = None,
        bc_type: str = "not-a-knot",
        outside: str = "hold",
    ) -> CsvTrajectory:
        """Read a CSV file: a header row ``t,<name>,<name>,...`` then one row per sample.

        Blank lines and lines starting with ``#`` are skipped. The first header cell must be
        ``t`` (or ``time``); the other names are free.

        Args:
            path: the CSV file.
            joint_names: if given, the columns to use, in this order (others are ignored).
            nv: if given, the number of joint columns the file must have (without
                ``joint_names``) or the number of names (with them).
            bc_type: the spline's end conditions, see `CsvTrajectory`.
            outside: what happens beyond the file's times, see `CsvTrajectory`.

        Raises:
            TrajectoryFileNotFound: the file does not exist.
            TrajectoryError: missing header, wrong column count, unknown joint name,
                non-numeric cell, NaN, non-monotonic time, too few rows.
        """
        path = Path(path)
        if not path.is_file():
            raise TrajectoryFileNotFound(
                f"trajectory file {str(path)!r} not found (absolute: {path.absolute()}); "
                "relative paths in a scenario are resolved from the scenario's folder"
            )
        with path.open(newline="") as f:
            rows = [
                (lineno, [cell.strip() for cell in row])
                for lineno, row in enumerate(csv.reader(f), start=1)
                if row and any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
            ]
        if not rows:
            raise TrajectoryError(f"{path}: empty file; expected a header row 't,<joint>,...'")
        header_line, header = rows[0]
        if header[0].lower() not in ("t", "time"):
            raise TrajectoryError(
                f"{path}:{header_line}: the first row must be a header whose first column is "
                f"'t' (then one column per joint), got {header!r}"
            )
        names = header[1:]
        if not names:
            raise TrajectoryError(f"{path}: no joint columns after 't' in the header")
        if len(set(names)) != len(names):
            raise TrajectoryError(f"{path}: duplicate column names in header {names!r}")
        if joint_names is not None:
            wanted = [str(n) for n in joint_names]
            missing = [n for n in wanted if n not in names]
            if missing:
                raise TrajectoryError(
                    f"{path}: joint column(s) {missing!r} not in the header; columns are: "
                    f"{', '.join(names)}"
                )
            columns = [names.index(n) + 1 for n in wanted]
        else:
            wanted = names
            columns = list(range(1, len(names) + 1))
        if nv is not None and len(wanted) != nv:
            raise TrajectoryError(
                f"{path}: wrong column count: {len(wanted)} joint column(s) "
                f"{wanted!r} but the robot has nv = {nv}"
            )
        data = np.empty((len(rows) - 1, len(header)))
        for r, (lineno, row) in enumerate(rows[1:]):
            if len(row) != len(header):
                raise TrajectoryError(
                    f"{path}:{lineno}: wrong column count: {len(row)} value(s), the header has "
                    f"{len(header)}"
                )
            try:
                data[r] = [float(c) for c in row]
            except ValueError as exc:
                raise TrajectoryError(f"{path}:{lineno}: non-numeric value ({exc})") from exc
        nan_rows = np.flatnonzero(~np.all(np.isfinite(data[:, [0, *columns]]), axis=1))
        if nan_rows.size:
            lines = [rows[1 + i][0] for i in nan_rows[:10]]
            raise TrajectoryError(f"{path}: NaN or inf on line(s) {lines}")
        steps = np.diff(data[:, 0])
        if np.any(steps <= 0.0):
            i = int(np.flatnonzero(steps <= 0.0)[0])
            raise TrajectoryError(
                f"{path}:{rows[2 + i][0]}: time must be strictly increasing, but "
                f"t = {float(data[i + 1, 0])!r} follows t = {float(data[i, 0])!r} "
                f"(line {rows[1 + i][0]})"
            )
        return cls(
            data[:, 0],
            data[:, columns],
            joint_names=wanted,
            bc_type=bc_type,
            outside=outside,
            source=str(path),
        )
