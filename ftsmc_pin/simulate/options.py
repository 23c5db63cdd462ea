"""The options of a run, the plant's automatic RK4 substeps and the size of a log."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import InvalidParameter
from ..interfaces import (
    FloatArray,
    Plant,
    Reference,
)
from ..result import ARRAY_FIELDS
from ..validation import is_real

#: A progress callback ``(k, n)``: called every few hundred steps with the step index and count.
ProgressCallback = Callable[[int, int], None]

#: Periods sampled ahead (reference, τ_d, noise) per chunk.
CHUNK = 2048


class _ZeroSignal:
    """τ_d(t) = 0."""

    is_zero = True

    def __init__(self, nv: int) -> None:
        self.nv = nv
        self._zero = np.zeros(nv)

    def value(self, t: float) -> FloatArray:
        return self._zero


def check_duration(duration: float) -> float:
    """A run's duration [s]: a finite time > 0 (what `SimulationOptions` checks, and what a
    command checks of its ``--duration`` before it reads a scenario).

    Raises:
        InvalidParameter: not a finite time > 0.
    """
    if not (duration > 0 and math.isfinite(duration)):
        raise InvalidParameter("duration", duration, "must be a finite time > 0 s")
    return duration


@dataclass(frozen=True)
class SimulationOptions:
    """Options of a closed-loop run.

    Attributes:
        duration: simulated time [s].
        dt: control period [s] (the paper: 1 ms).
        substeps: RK4 steps per control period (1 = the paper's fixed 1 ms step), or "auto":
            the fewest steps that keep h·rate ≤ `AUTO_STEP_RATE` for the plant's fastest
            friction mode along the run (`auto_substeps`; 1 for Examples 1 and 2).
        torque_limit: symmetric actuator limit per joint [N·m] (scalar or (nv,)); None = none.
            It saturates the command, before the delay and the lag.
        noise_q: standard deviation of the position measurement noise [rad].
        noise_v: standard deviation of the velocity measurement noise [rad/s].
        seed: seed of the measurement-noise generator.
        accelerometer: hand the controller the true acceleration at the end of the previous
            period (an ideal accelerometer; the algebraic loop is broken by that one-period
            delay) instead of nothing (the observer then differences the measured velocity).
        blowup: a state component beyond this magnitude counts as a blow-up [rad, rad/s].
        input_gain_floor: b of Assumption 1; when set, the run records the instants where
            the smallest |eigenvalue| of h(x) falls below it (the pendulum's cos x1 → 0).
        progress_every: call the progress callback every this many steps.
        log_every: record every this many control periods (1: every period; the loop still
            runs at every period). With k > 1 the loop also keeps the metrics of every period
            (``Result.meta["full_rate"]``, see `ftsmc_pin.streaming`), so that
            [`compute_metrics`][ftsmc_pin.metrics.compute_metrics] stays exact.
        band: settling band of the tracking error for those full-rate metrics [rad].
        observer_band: relative settling band of the disturbance estimate, likewise.
        delay_periods: whole control periods d between a measurement and the command computed
            from it reaching the plant: the command of t_k is applied over [t_{k+d}, t_{k+d+1})
            and the torque applied before t_d is zero. 0 = ideal (no latency).
        encoder_resolution: one encoder count [rad, or m for a prismatic joint], a scalar or
            one per joint: the controller sees each position rounded to the nearest count
            (after ``noise_q`` is added), and, there being no separate velocity sensor, the
            backward difference of those counts over the period as its velocity (plus
            ``noise_v``; the true velocity at t_0). None = ideal (exact positions).
        actuator_time_constant: T of a first-order actuator lag [s], a scalar or one per joint:
            the applied torque follows the command (saturated, then delayed) through
            dτ/dt = (u − τ)/T, integrated exactly for the held command within the RK4 stages,
            from τ = 0 at t_0. None = ideal (the command is applied at once).
        extra: facts copied into ``Result.meta``.
    """

    duration: float
    dt: float = 1e-3
    substeps: int | str = "auto"
    torque_limit: float | tuple[float, ...] | None = None
    noise_q: float = 0.0
    noise_v: float = 0.0
    seed: int = 0
    accelerometer: bool = False
    blowup: float = 1e6
    input_gain_floor: float | None = None
    progress_every: int = 200
    log_every: int = 1
    band: float = 1e-3
    observer_band: float = 5e-2
    delay_periods: int = 0
    encoder_resolution: float | tuple[float, ...] | None = None
    actuator_time_constant: float | tuple[float, ...] | None = None
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_duration(self.duration)
        if not (self.dt > 0 and self.dt <= self.duration):
            raise InvalidParameter(
                "dt", self.dt, f"the control period must be > 0 and <= duration ({self.duration} s)"
            )
        if self.substeps != "auto":
            if (
                isinstance(self.substeps, (str, bool))
                or int(self.substeps) != self.substeps
                or self.substeps < 1
            ):
                raise InvalidParameter(
                    "substeps", self.substeps, 'must be an integer >= 1 or "auto"'
                )
            object.__setattr__(self, "substeps", int(self.substeps))  # 2.0 → 2
        if self.noise_q < 0 or self.noise_v < 0:
            raise InvalidParameter(
                "noise", (self.noise_q, self.noise_v), "noise standard deviations must be >= 0"
            )
        if self.torque_limit is not None:
            lim = np.atleast_1d(np.asarray(self.torque_limit, dtype=float))
            if np.any(~(lim > 0)):
                raise InvalidParameter(
                    "torque_limit", self.torque_limit, "every torque limit must be > 0 N·m"
                )
        if not self.blowup > 0:
            raise InvalidParameter("blowup", self.blowup, "must be > 0")
        for name in ("band", "observer_band"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InvalidParameter(name, value, "a settling band must be a finite number > 0")
        for name in ("progress_every", "log_every"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value < 1:
                raise InvalidParameter(name, value, "must be an integer >= 1 (periods)")
            object.__setattr__(self, name, int(value))
        d = self.delay_periods
        whole = isinstance(d, (int, np.integer, float)) and not isinstance(d, bool)
        if not (whole and math.isfinite(d) and int(d) == d and d >= 0):
            raise InvalidParameter(
                "delay_periods", d, "must be an integer >= 0 (control periods of latency; 0 = none)"
            )
        object.__setattr__(self, "delay_periods", int(d))
        for name, unit in (
            ("encoder_resolution", "rad (or m) per count"),
            ("actuator_time_constant", "s"),
        ):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _positive_per_joint(name, value, unit))

    def per_joint(self, name: str, nv: int) -> FloatArray | None:
        """The option ``name`` (``encoder_resolution`` or ``actuator_time_constant``) as one
        value per joint, shape (nv,), or None when it is ideal.

        Raises:
            InvalidParameter: it gives a tuple whose length is not ``nv``.
        """
        value = getattr(self, name)
        if value is None:
            return None
        array = np.atleast_1d(np.asarray(value, dtype=float))
        if array.size == 1:
            return np.full(nv, float(array[0]))
        if array.size != nv:
            raise InvalidParameter(
                name, value, f"give one value, or one per joint ({nv} joints), not {array.size}"
            )
        return array.copy()

    @property
    def n_steps(self) -> int:
        """Number of control periods."""
        return int(round(self.duration / self.dt))

    @property
    def n_logged(self) -> int:
        """Number of logged samples (every ``log_every``-th instant, the first included)."""
        return self.n_steps // self.log_every + 1


def _positive_per_joint(name: str, value: object, unit: str) -> float | tuple[float, ...]:
    """A scalar or a tuple of finite numbers > 0 (a float, or a tuple of floats)."""
    entries = value if isinstance(value, list | tuple | np.ndarray) else [value]
    array = None
    if all(is_real(x) for x in np.ravel(np.asarray(entries, dtype=object))):
        array = np.asarray(value, dtype=float)
    if array is None or array.ndim > 1 or array.size == 0:
        raise InvalidParameter(
            name, value, f"must be a number > 0 [{unit}] or a list of one per joint; None = ideal"
        )
    if not np.all(np.isfinite(array) & (array > 0)):
        raise InvalidParameter(
            name, value, f"every value must be a finite number > 0 [{unit}]; None = ideal"
        )
    if array.ndim == 0:
        return float(array)
    return tuple(float(x) for x in array)


#: h·rate that ``substeps = "auto"`` keeps for the plant's fastest friction mode (RK4's
#: real-axis stability limit is 2.785: the margin covers states off the sampled path).
AUTO_STEP_RATE = 1.0
#: Most RK4 steps per period ``substeps = "auto"`` takes before it refuses the plant.
MAX_AUTO_SUBSTEPS = 1000
#: Configurations sampled along the reference by `auto_substeps`.
AUTO_SAMPLES = 64


def auto_substeps(
    plant: Plant, reference: Reference, q0: FloatArray, options: SimulationOptions
) -> tuple[int, float]:
    """RK4 steps per control period for ``substeps = "auto"``, and the rate they resolve [1/s].

    The stiff part of a robot plant is its dissipation: viscous plus smoothed Coulomb friction
    damp q̇ near zero speed at the rate λ_max(M⁻¹·diag(viscous + coulomb/ε))
    ([`friction_rate`][ftsmc_pin.robot.models.PerturbedRobot.friction_rate]), which reaches 10⁴ s⁻¹
    on a light
    wrist. The rate is evaluated at q(0) and at `AUTO_SAMPLES` configurations of the
    reference over the run; the step h = dt/substeps keeps h·rate ≤ `AUTO_STEP_RATE`.
    A plant without ``friction_rate`` (the pendulum, a user's plant) gets 1 step.

    Raises:
        InvalidParameter: the rate is infinite (Coulomb friction with exact sign, ε = 0) or
            needs more than `MAX_AUTO_SUBSTEPS` steps; give ``substeps`` explicitly.
    """
    rate_of = getattr(plant, "friction_rate", None)
    if rate_of is None:
        return 1, 0.0
    times = np.linspace(0.0, options.duration, AUTO_SAMPLES)
    many = getattr(reference, "sample_many", None)
    if many is not None:
        path = np.asarray(many(times)[0], dtype=float)
    else:
        path = np.array([reference.sample(float(t)).q for t in times], dtype=float)
    rate = max(float(rate_of(q)) for q in (q0, *path))
    if not math.isfinite(rate):
        raise InvalidParameter(
            "substeps",
            "auto",
            "the plant's Coulomb friction uses the exact sign (ε = 0), an "
            "infinitely stiff term: give coulomb_smoothing > 0 or an explicit substeps",
        )
    need = max(1, math.ceil(options.dt * rate / AUTO_STEP_RATE))
    if need > MAX_AUTO_SUBSTEPS:
        raise InvalidParameter(
            "substeps",
            "auto",
            f"the plant's friction damps at {rate:.3g} 1/s, which needs "
            f"{need} RK4 steps per {options.dt:g} s period (more than {MAX_AUTO_SUBSTEPS}): "
            "the friction is not physical for links this light; reduce it or give substeps",
        )
    return need, rate


def log_bytes(nv: int, samples: int) -> int:
    """Memory of a run's log [bytes]: every logged sample holds t and 13 vectors of nv."""
    return 8 * samples * ((len(ARRAY_FIELDS) - 1) * nv + 1)
