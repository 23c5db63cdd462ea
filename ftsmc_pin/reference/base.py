"""The trajectory interface and the helpers its implementations share (vector checks, keys)."""

from __future__ import annotations

import csv
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

from ..errors import InvalidParameter
from ..interfaces import FloatArray, ReferenceSample
from ..validation import real_array, reject_unknown_keys

#: A joint limit whose magnitude is at least this is treated as absent [rad or m]. Pinocchio
#: stores "no limit" (continuous joints, free models) as ±numeric_limits<double>::max().
UNBOUNDED_LIMIT = 1e10

#: Fewest rows a CSV trajectory must have: with fewer, the not-a-knot cubic spline degenerates
#: to a single polynomial of degree < 3 and cannot describe a varying acceleration.
MIN_CSV_ROWS = 4


# --------------------------------------------------------------------------------------------
# helpers


def _float_vector(name: str, value: ArrayLike, nv: int | None = None) -> FloatArray:
    """``value`` as a finite 1-D float array (of length ``nv`` if given), else InvalidParameter
    (a boolean or a string is not a number: [`real_array`][ftsmc_pin.validation.real_array])."""
    return real_array(name, value, size=nv)


def _broadcast_per_joint(name: str, value: ArrayLike, nv: int) -> FloatArray:
    """A scalar or a per-joint list as an array of shape (nv,)."""
    arr = real_array(name, value)
    if np.ndim(value) == 0:
        arr = np.full(nv, arr[0])
    return _float_vector(name, arr, nv)


def _check_keys(where: str, d: Mapping[str, object], valid: Sequence[str]) -> None:
    """Raise ScenarioError if ``d`` has a key outside ``valid``, listing the valid ones."""
    reject_unknown_keys("", d, valid, where=where)


def _fmt(x: float) -> str:
    return f"{x:.6g}"


# --------------------------------------------------------------------------------------------
# base


class Trajectory(ABC):
    """Base of every reference here: the `Reference` protocol
    (``nv``, ``sample``) plus ``sample_many`` (plots, the viewer's ghost), ``describe`` and
    ``to_csv``."""

    @property
    @abstractmethod
    def nv(self) -> int:
        """Number of joints it drives."""

    @abstractmethod
    def sample(self, t: float) -> ReferenceSample:
        """y_des, ẏ_des, ÿ_des at time ``t`` [s], each of shape (nv,)."""

    @abstractmethod
    def sample_many(self, t: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(q, v, a) at the times ``t`` [s], each of shape (N, nv), vectorized."""

    @abstractmethod
    def describe(self) -> str:
        """One human-readable line saying what the trajectory is."""

    def __repr__(self) -> str:
        return self.describe()

    def to_csv(
        self, path: str | Path, t: ArrayLike, joint_names: Sequence[str] | None = None
    ) -> Path:
        """Write the positions sampled at times ``t`` [s] to a CSV file readable by
        `CsvTrajectory.from_csv`.

        The header is ``t`` then one column per joint (``joint_names`` or ``q0, q1, ...``);
        numbers are written as Python float repr (shortest exact form), so reading it back gives the
        same nodes bit for bit.

        Returns:
            The path written.
        """
        t = np.asarray(t, dtype=float).reshape(-1)
        names = _column_names(joint_names, self.nv)
        q, _, _ = self.sample_many(t)
        path = Path(path)
        with path.open("w", newline="") as f:
            writer = csv.writer(f)
            writer.writerow(["t", *names])
            for ti, qi in zip(t, q, strict=True):
                writer.writerow([repr(float(ti)), *(repr(float(x)) for x in qi)])
        return path


def _column_names(joint_names: Sequence[str] | None, nv: int) -> list[str]:
    if joint_names is None:
        return [f"q{i}" for i in range(nv)]
    names = [str(n) for n in joint_names]
    if len(names) != nv:
        raise InvalidParameter("joint_names", joint_names, f"needs one name per joint ({nv})")
    return names
