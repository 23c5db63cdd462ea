"""Sampled-data closed-loop simulation, as on a real robot.

Every control period ``dt`` the controller reads the measured state (optionally noisy), its
torque is saturated and held (zero-order hold) while the true plant plus the external torque
τ_d(t) is integrated by fixed-step RK4 (``substeps`` steps per period; one step of 1 ms is the
paper's setting). The simulator owns time, hold, integration, noise, saturation, the NaN and
blow-up guard and logging; it knows nothing of the paper's mathematics.

A run that produces NaN, blows up or is interrupted (Ctrl-C) stops early and returns what it
computed so far, with ``Result.status`` saying why.

Two loops implement this with the same results, bit for bit (``SimulationOptions.backend``):
the NumPy loop below, for every plant and controller, and the compiled loop of
:mod:`ftsmc_pin.fastloop` (numba), about ten times faster, which ``"auto"`` picks for the FTSMC
and Boukattaya et al.'s controller on a Pinocchio robot. ``Result.meta["backend"]`` says which
one ran.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from . import fastloop
from .controllers.base import Controller
from .errors import InvalidParameter, StateError
from .interfaces import ControlModel, FloatArray, Measurement, Plant, Reference
from .result import ARRAY_FIELDS, Result

#: Values of ``SimulationOptions.backend``.
BACKENDS = ("auto", "numpy", "compiled")

#: A progress callback ``(k, n)``: called every few hundred steps with the step index and count.
ProgressCallback = Callable[[int, int], None]


class _ZeroSignal:
    """τ_d(t) = 0."""

    is_zero = True

    def __init__(self, nv: int) -> None:
        self._zero = np.zeros(nv)

    def value(self, t: float) -> FloatArray:
        return self._zero


@dataclass(frozen=True)
class SimulationOptions:
    """Options of a closed-loop run.

    Attributes:
        duration: simulated time [s].
        dt: control period [s] (the paper: 1 ms).
        substeps: RK4 steps per control period (1 = the paper's fixed 1 ms step).
        torque_limit: symmetric actuator limit per joint [N·m] (scalar or (nv,)); None = none.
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
        backend: ``"auto"`` (default) runs the compiled loop of :mod:`ftsmc_pin.fastloop`
            where it applies (FTSMC on a Pinocchio robot) and the NumPy loop elsewhere;
            ``"numpy"`` always the NumPy loop; ``"compiled"`` the compiled loop or an error
            saying why it cannot. Both give the same results, bit for bit.
    """

    duration: float
    dt: float = 1e-3
    substeps: int = 1
    torque_limit: float | tuple[float, ...] | None = None
    noise_q: float = 0.0
    noise_v: float = 0.0
    seed: int = 0
    accelerometer: bool = False
    blowup: float = 1e6
    input_gain_floor: float | None = None
    progress_every: int = 200
    backend: str = "auto"
    extra: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not (self.duration > 0 and math.isfinite(self.duration)):
            raise InvalidParameter("duration", self.duration, "must be a finite time > 0 s")
        if not (self.dt > 0 and self.dt <= self.duration):
            raise InvalidParameter(
                "dt", self.dt, f"the control period must be > 0 and <= duration ({self.duration} s)"
            )
        if int(self.substeps) != self.substeps or self.substeps < 1:
            raise InvalidParameter("substeps", self.substeps, "must be an integer >= 1")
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
        if self.backend not in BACKENDS:
            raise InvalidParameter(
                "backend", self.backend, "must be one of " + ", ".join(map(repr, BACKENDS))
            )

    @property
    def n_steps(self) -> int:
        """Number of control periods."""
        return int(round(self.duration / self.dt))


def _check_vector(name: str, x: object, nv: int) -> FloatArray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (nv,):
        raise StateError(
            f"{name} must have {nv} entries (one per controlled joint), got {arr.size}"
        )
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def simulate(
    plant: Plant,
    model: ControlModel,
    controller: Controller,
    reference: Reference,
    q0: FloatArray,
    v0: FloatArray,
    options: SimulationOptions,
    disturbance: object | None = None,
    progress: ProgressCallback | None = None,
    scenario: str = "",
    joint_names: tuple[str, ...] = (),
) -> Result:
    """Run one closed loop and log it.

    Args:
        plant: the true system (perturbed robot or analytic plant).
        model: the nominal model the controller believes (also used to compute the exact D_a).
        controller: the controller; it is reset before the run.
        reference: the desired trajectory.
        q0: initial joint positions [rad].
        v0: initial joint velocities [rad/s].
        options: timing, noise, saturation.
        disturbance: external torque τ_d(t) with a ``value(t) -> (nv,)`` method [N·m];
            None = zero.
        progress: optional progress callback.
        scenario: scenario name stored in the result.
        joint_names: joint names stored in the result.

    Returns:
        The :class:`~ftsmc_pin.result.Result`; ``status`` is ``"completed"``, ``"diverged"``
        (NaN or blow-up: ``message`` says when and what) or ``"interrupted"``.
    """
    nv = plant.nv
    if model.nv != nv or controller.nv != nv or reference.nv != nv:
        raise StateError(
            f"dimension mismatch: plant has {nv} joints, model {model.nv}, controller "
            f"{controller.nv}, reference {reference.nv}"
        )
    channels = getattr(disturbance, "nv", nv)
    if channels != nv:
        raise StateError(
            f"dimension mismatch: the disturbance τ_d has {channels} channels, the plant {nv} "
            "joints; give one channel per joint"
        )
    if abs(controller.dt - options.dt) > 1e-12:
        raise InvalidParameter(
            "dt", options.dt, f"the controller was built for dt = {controller.dt} s"
        )
    q = _check_vector("initial q", q0, nv).copy()
    v = _check_vector("initial v", v0, nv).copy()
    tau_d_signal = disturbance if disturbance is not None else _ZeroSignal(nv)
    if options.torque_limit is None:
        limit = None
    else:
        limit = np.broadcast_to(np.asarray(options.torque_limit, dtype=float), (nv,)).copy()
    rng = np.random.default_rng(options.seed)
    noisy = options.noise_q > 0 or options.noise_v > 0

    n = options.n_steps
    dt = options.dt
    h_sub = dt / options.substeps
    block = np.full((len(_LOGGED), n + 1, nv), np.nan)  # one allocation for every log
    log = {name: block[i] for i, name in enumerate(_LOGGED)}
    t_log = np.arange(n + 1) * dt
    gain_floor = options.input_gain_floor
    low_gain_times: list[float] = []

    use_compiled = False
    if options.backend != "numpy":
        reason = fastloop.why_not(plant, model, controller, options, reference, disturbance)
        if reason and options.backend == "compiled":
            raise InvalidParameter("backend", "compiled", reason)
        use_compiled = not reason
    controller.reset()
    tau_applied = np.zeros(nv)
    a_prev: FloatArray | None = None
    if options.accelerometer:  # what the accelerometer reads before the first command
        a_prev = plant.forward_dynamics(q, v, tau_applied + tau_d_signal.value(0.0))
    status, message = "completed", ""
    last = -1
    # Speed (issue 7), without changing a single bit of the results: the controller and the
    # logger share one evaluation of the nominal terms when they ask at the same state; the
    # plant's unchecked forward dynamics is used where the loop knows its inputs are finite
    # (the checked one for plants without it, or inputs of the wrong shape); cheap
    # sufficient finiteness / blow-up tests fall back to the exact ones.
    cached = _TermsCache(model)
    terms_at = cached.terms
    fd_checked = plant.forward_dynamics
    fd_fast = getattr(plant, "_forward_dynamics_unchecked", None)
    value = tau_d_signal.value
    sample = reference.sample
    update = controller.update
    accelerometer = options.accelerometer
    substeps = options.substeps
    blowup = options.blowup
    bound2 = blowup * blowup * (1.0 - 1e-9)  # |x|² ≤ this ⇒ every |x_i| < blowup
    fast_bound = math.isfinite(bound2)
    (log_q, log_v, log_q_des, log_v_des, log_a_des, log_tau, log_tau_cmd, log_tau_d, log_a,
     log_s, log_d_hat, log_d_true, log_obs_error) = (log[name] for name in _LOGGED)  # fmt: skip
    progress_every = options.progress_every
    next_t = math.nan  # the RK4's last stage evaluated τ_d at this time...
    next_tau_d: FloatArray | None = None  # ...with this value
    start = time.perf_counter()
    outcome = None
    if use_compiled:
        reported = [-1]  # the last step the compiled loop reported to ``progress``
        tracked = progress
        if progress is not None:

            def tracked(k: int, n: int) -> None:
                reported[0] = k
                progress(k, n)

        with np.errstate(all="ignore"):
            outcome = fastloop.run(
                plant, model, controller, reference, tau_d_signal, q, v, options, limit, block,
                tracked,
            )  # fmt: skip
        if outcome is None:  # something unusual happened: the NumPy loop decides what
            block.fill(np.nan)
            controller.reset()
            if progress is not None:  # the replay reports only the steps not reported yet
                user_progress = progress

                def progress(k: int, n: int) -> None:
                    if k > reported[0]:
                        user_progress(k, n)

    if outcome is not None:
        last, status, message = outcome
    else:
        with np.errstate(all="ignore"):
            try:
                for k in range(n + 1):
                    t = k * dt
                    if noisy:
                        q_meas = q + rng.normal(0.0, options.noise_q, nv)
                        v_meas = v + rng.normal(0.0, options.noise_v, nv)
                    else:
                        q_meas, v_meas = q, v
                    ref = sample(t)
                    meas = Measurement(
                        t=t,
                        q=q_meas,
                        v=v_meas,
                        tau_applied=tau_applied,
                        a=a_prev if accelerometer else None,
                    )
                    try:
                        tau_cmd = np.asarray(update(meas, ref, cached), dtype=float)
                    except StateError as error:
                        if k == 0:  # the first update: a bad input, not a divergence
                            raise
                        status = "diverged"  # e.g. G(x) overflowed: keep the run so far
                        message = f"the controller stopped at t = {t:.4f} s: {error}"
                        break
                    tau = tau_cmd if limit is None else np.clip(tau_cmd, -limit, limit)
                    tau_d = next_tau_d if t == next_t else value(t)
                    u = tau + tau_d
                    if u.shape == (nv,) and not _finite(u):
                        a = np.full(nv, np.nan)  # the command diverged: logged, then stop
                    elif fd_fast is not None and u.shape == (nv,):
                        a = fd_fast(q, v, u)
                    else:
                        a = fd_checked(q, v, u)
                    terms = terms_at(q, v)
                    sig = controller.signals
                    log_q[k] = q
                    log_v[k] = v
                    log_q_des[k] = ref.q
                    log_v_des[k] = ref.v
                    log_a_des[k] = ref.a
                    log_tau[k] = tau
                    log_tau_cmd[k] = tau_cmd
                    log_tau_d[k] = tau_d
                    log_a[k] = a
                    log_d_true[k] = a - terms.g - terms.h @ tau
                    log_s[k] = sig.s
                    log_d_hat[k] = sig.d_hat
                    log_obs_error[k] = sig.obs_error
                    last = k
                    if gain_floor is not None and _min_gain(terms.h) < gain_floor:
                        low_gain_times.append(t)
                    if not (_finite(tau) and _finite(a)):
                        status = "diverged"
                        message = f"non-finite torque or acceleration at t = {t:.4f} s"
                        break
                    if k == n:
                        break
                    fd = fd_fast if fd_fast is not None and u.shape == (nv,) else fd_checked
                    try:  # a non-finite stage gives a non-finite state: "diverged" below
                        q, v, next_t, next_tau_d = _rk4_hold(
                            fd, value, q, v, tau, t, h_sub, substeps, a
                        )
                    except StateError:  # the checked dynamics refused a non-finite stage
                        q = v = np.full(nv, np.nan)
                    if not (fast_bound and q.dot(q) <= bound2 and v.dot(v) <= bound2):
                        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
                            status = "diverged"
                            message = f"state became NaN/inf during the period after t = {t:.4f} s"
                            break
                        if np.max(np.abs(q)) > blowup or np.max(np.abs(v)) > blowup:
                            status = "diverged"
                            message = (
                                f"blow-up after t = {t:.4f} s: |state| exceeded {blowup:g} "
                                f"(max |q| = {np.max(np.abs(q)):.3g} rad, max |v| = "
                                f"{np.max(np.abs(v)):.3g} rad/s)"
                            )
                            break
                    if accelerometer:
                        a_prev = plant.forward_dynamics(q, v, tau + tau_d_signal.value(t + dt))
                    tau_applied = tau
                    if progress is not None and k % progress_every == 0:
                        progress(k, n)
            except KeyboardInterrupt:
                status = "interrupted"
                message = f"interrupted by the user at t = {(last + 1) * dt:.4f} s"
    wall = time.perf_counter() - start
    if progress is not None:
        progress(last if status != "completed" else n, n)
    keep = last + 1
    meta = {
        "t_obs": getattr(controller, "t_obs", None),
        "controller_label": getattr(controller, "label", controller.name),
        "duration": options.duration,
        "substeps": options.substeps,
        "torque_limit": None if limit is None else limit.tolist(),
        "noise_q": options.noise_q,
        "noise_v": options.noise_v,
        "accelerometer": options.accelerometer,
        "backend": "compiled" if outcome is not None else "numpy",
    }
    if gain_floor is not None:
        meta["input_gain_floor"] = gain_floor
        meta["assumption1_violation_times"] = low_gain_times
    meta.update(options.extra)
    return Result(
        t=t_log[:keep],
        **{name: arr[:keep] for name, arr in log.items()},
        controller=controller.name,
        scenario=scenario,
        joint_names=tuple(joint_names),
        dt=dt,
        status=status,
        message=message,
        wall_time=wall,
        meta=meta,
    )


#: The per-sample arrays the loop fills: every array of a Result but the time.
_LOGGED = ARRAY_FIELDS[1:]


class _TermsCache:
    """The nominal model as the loop shows it to the controller and the logger: a second
    ``terms(q, v)`` at bitwise the same float64 ``q`` and ``v`` as the previous call returns
    the previous result (the controller asks at the measured state, the logger at the true
    one: the same state without noise). Every other attribute is the model's."""

    def __init__(self, model: ControlModel) -> None:
        self._model = model
        self._compute = model.terms
        self._key: tuple[bytes, bytes] | None = None
        self._value = None

    @property
    def nv(self) -> int:
        return self._model.nv

    def terms(self, q: FloatArray, v: FloatArray):
        if (
            type(q) is np.ndarray
            and type(v) is np.ndarray
            and q.dtype == np.float64
            and v.dtype == np.float64
        ):
            key = (q.tobytes(), v.tobytes())
            if key == self._key:
                return self._value
            value = self._compute(q, v)
            self._key, self._value = key, value
            return value
        return self._compute(q, v)

    def __getattr__(self, name: str):
        return getattr(self._model, name)


def _finite(x: FloatArray) -> bool:
    """Every entry of ``x`` is finite (x·x finite is sufficient; the exact test otherwise)."""
    if x.ndim == 1 and math.isfinite(x.dot(x)):
        return True
    return bool(np.all(np.isfinite(x)))


def _rk4_hold(
    fd: Callable[[FloatArray, FloatArray, FloatArray], FloatArray],
    value: Callable[[float], FloatArray],
    q: FloatArray,
    v: FloatArray,
    tau: FloatArray,
    t: float,
    h: float,
    substeps: int,
    a0: FloatArray,
) -> tuple[FloatArray, FloatArray, float, FloatArray]:
    """Classical RK4 over one control period with the torque held, on the dynamics ``fd``
    (the plant's checked or unchecked forward dynamics); τ_d at the midpoint is evaluated
    once. Also returns the last stage's time and τ_d (the next period's first τ_d when the
    times agree bitwise)."""
    half = 0.5 * h
    sixth = h / 6.0
    t_end = t
    tau_d_end = None
    for i in range(substeps):
        ti = t + i * h
        a1 = a0 if i == 0 else fd(q, v, tau + value(ti))
        u_mid = tau + value(ti + half)
        q2 = q + half * v
        v2 = v + half * a1
        a2 = fd(q2, v2, u_mid)
        q3 = q + half * v2
        v3 = v + half * a2
        a3 = fd(q3, v3, u_mid)
        q4 = q + h * v3
        v4 = v + h * a3
        t_end = ti + h
        tau_d_end = value(t_end)
        a4 = fd(q4, v4, tau + tau_d_end)
        q = q + sixth * (v + 2.0 * v2 + 2.0 * v3 + v4)
        v = v + sixth * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
    return q, v, t_end, tau_d_end


def _min_gain(h: FloatArray) -> float:
    """Smallest |eigenvalue| of the input gain h(x) (|h| for one joint)."""
    if h.shape == (1, 1):
        return abs(float(h[0, 0]))
    return float(np.min(np.abs(np.linalg.eigvals(h))))
