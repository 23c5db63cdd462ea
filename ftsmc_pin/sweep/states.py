"""Initial states of a sweep: a grid, or seeded random sets, built lazily and checked."""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import SweepError

#: Smallest and largest initial error of the log mode's random states [rad].
DEFAULT_MIN_ERROR = 1e-2
DEFAULT_MAX_ERROR = 10.0


@dataclass(frozen=True)
class InitialState:
    """One initial state of a sweep: q(0) [rad], q̇(0) [rad/s]."""

    q: tuple[float, ...]
    v: tuple[float, ...]


def _validate_state(i: int, st: InitialState, nv: int) -> InitialState:
    q = np.asarray(st.q, dtype=float)
    v = np.asarray(st.v, dtype=float)
    if q.shape != (nv,) or v.shape != (nv,):
        raise SweepError(
            f"initial state #{i} has q of {q.size} and v of {v.size} entries; the system "
            f"has {nv} joints"
        )
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
        raise SweepError(f"initial state #{i} is not finite: q = {st.q}, v = {st.v}")
    return st


def _check_count(n: int) -> int:
    """``n`` as the number of states (an integer >= 1)."""
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise SweepError(f"n must be >= 1, got {n}")
    return int(n)


def _check_random_args(n: int, min_error: float, max_error: float) -> None:
    _check_count(n)
    if not (0 < min_error <= max_error) or not math.isfinite(max_error):
        raise SweepError(
            f"need 0 < min_error <= max_error < inf, got min_error={min_error}, "
            f"max_error={max_error}"
        )


def iter_random_initial_states(
    q_des0: np.ndarray,
    v_des0: np.ndarray,
    n: int,
    seed: int = 0,
    min_error: float = DEFAULT_MIN_ERROR,
    max_error: float = DEFAULT_MAX_ERROR,
    velocity_ratio: float = 0.5,
) -> Iterator[InitialState]:
    """The states of `random_initial_states`, one at a time (memory stays flat for
    any ``n``); the arguments are checked at the call, before the first state."""
    _check_random_args(n, min_error, max_error)
    rng = np.random.default_rng(seed)
    nv = len(q_des0)

    def states() -> Iterator[InitialState]:
        for _ in range(int(n)):
            mags = np.exp(rng.uniform(np.log(min_error), np.log(max_error), 2))
            dq = rng.normal(size=nv)
            dv = rng.normal(size=nv)
            dq *= mags[0] / np.linalg.norm(dq)
            dv *= velocity_ratio * mags[1] / np.linalg.norm(dv)
            yield InitialState(tuple(q_des0 + dq), tuple(v_des0 + dv))

    return states()


def random_initial_states(
    q_des0: np.ndarray,
    v_des0: np.ndarray,
    n: int,
    seed: int = 0,
    min_error: float = DEFAULT_MIN_ERROR,
    max_error: float = DEFAULT_MAX_ERROR,
    velocity_ratio: float = 0.5,
) -> list[InitialState]:
    """Seeded random initial states whose error size is log-uniform in [min_error, max_error].

    The position error has a random direction and a log-uniform magnitude [rad]; the velocity
    error is ``velocity_ratio`` times a magnitude drawn the same way, in its own random direction.
    """
    return list(
        iter_random_initial_states(
            q_des0, v_des0, n, seed, min_error, max_error, velocity_ratio=velocity_ratio
        )
    )


def iter_uniform_initial_states(
    lower: Sequence[float], upper: Sequence[float], n: int, seed: int = 0
) -> Iterator[InitialState]:
    """The states of `uniform_initial_states`, one at a time; arguments checked first."""
    lo = np.asarray(lower, dtype=float)
    hi = np.asarray(upper, dtype=float)
    count = _check_count(n)
    if lo.shape != hi.shape or np.any(~(hi > lo)) or not np.all(np.isfinite(lo + hi)):
        raise SweepError(f"need finite lower < upper of equal length, got {lower} and {upper}")
    rng = np.random.default_rng(seed)
    rest = tuple(np.zeros(lo.size))
    return (InitialState(tuple(rng.uniform(lo, hi)), rest) for _ in range(count))


def uniform_initial_states(
    lower: Sequence[float], upper: Sequence[float], n: int, seed: int = 0
) -> list[InitialState]:
    """Seeded q(0) uniform in the box [lower, upper] [rad], q̇(0) = 0."""
    return list(iter_uniform_initial_states(lower, upper, n, seed))


def grid_initial_states(q_values: Sequence[Sequence[float]], v_values: Sequence[Sequence[float]]):
    """The Cartesian product of per-state q and v lists (each a list of full vectors)."""
    if not q_values or not v_values:
        raise SweepError("a grid needs at least one q and one v vector")
    return [
        InitialState(tuple(map(float, q)), tuple(map(float, v))) for q in q_values for v in v_values
    ]
