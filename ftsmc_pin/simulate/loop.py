"""The Python side of the loop: buffers of one run, the services the kernel requests
(Pinocchio, a Python plant or model, the control law, sampling, progress), the Result."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .. import streaming
from .._jit import CompileTimer, Job, is_cached, warm_up
from ..controllers.base import CompiledController, Controller, IOBuffer
from ..errors import StateError
from ..interfaces import (
    ControlModel,
    FloatArray,
    Measurement,
    NominalTerms,
    Plant,
    Reference,
    ReferenceSample,
)
from ..pendulum import Pendulum
from ..result import Result
from ..robot import PerturbedRobot, Robot
from . import kernel as K
from .options import CHUNK, ProgressCallback, SimulationOptions


def _check_vector(name: str, x: object, nv: int) -> FloatArray:
    arr = np.asarray(x, dtype=float).reshape(-1)
    if arr.shape != (nv,):
        raise StateError(
            f"{name} must have {nv} entries (one per controlled joint), got {arr.size}"
        )
    if not np.all(np.isfinite(arr)):
        raise StateError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def to_compile(controllers: dict[str, Controller]) -> list[str]:
    """What a run of these controllers will compile because the cache does not have it yet:
    "the simulator's loop" and the names of the controllers whose compiled law is missing."""
    out = [] if is_cached(K.advance) else ["the simulator's loop"]
    for name, ctrl in controllers.items():
        if isinstance(ctrl, CompiledController) and not is_cached(type(ctrl).law):
            out.append(f"the law of {name}")
    return out


def law_job(controller: Controller) -> Job | None:
    """What compiles the compiled law of ``controller`` for the simulator's types, or None if
    the simulator runs it in Python (:func:`ftsmc_pin._jit.warm_up`)."""
    if not (isinstance(controller, CompiledController) and controller.runs_compiled()):
        return None
    io = np.zeros(IOBuffer.size(controller.nv))
    return type(controller).law, (controller.law_params, controller.law_state, io)


class _Layout:
    """Regions of the float workspace, allocated in order."""

    def __init__(self) -> None:
        self.size = 0
        self.offsets: dict[int, int] = {}

    def add(self, slot: int, size: int) -> None:
        self.offsets[slot] = self.size
        self.size += int(size)


class _LoopModel:
    """The nominal model as the loop shows a Python controller: ``terms`` at the measured
    state returns the terms the loop already computed there; anything else is the model's."""

    def __init__(self, model: ControlModel, io: IOBuffer) -> None:
        self._model = model
        self._io = io

    @property
    def nv(self) -> int:
        return self._model.nv

    def terms(self, q: FloatArray, v: FloatArray) -> NominalTerms:
        io = self._io
        q_arr = np.asarray(q, dtype=float)
        v_arr = np.asarray(v, dtype=float)
        if (
            q_arr.shape == io.q.shape
            and v_arr.shape == io.v.shape
            and np.array_equal(q_arr, io.q)
            and np.array_equal(v_arr, io.v)
        ):
            return NominalTerms(g=io.g.copy(), h=io.h.copy(), h_inv=io.h_inv.copy())
        return self._model.terms(q, v)

    def __getattr__(self, name: str):
        return getattr(self._model, name)


def _kind_of_terms(model: ControlModel) -> int:
    if type(model) is Robot and type(model).terms is Robot.terms:
        return K.K_PIN
    if type(model) is Pendulum:
        return K.K_PENDULUM
    return K.K_PYTHON


def _kind_of_dynamics(plant: Plant) -> int:
    if type(plant) is PerturbedRobot:
        return K.K_PIN
    if type(plant) is Pendulum:
        return K.K_PENDULUM
    if getattr(plant, "steps_itself", False) is True:  # advance() over a period: mj_step
        return K.K_STEPPING
    return K.K_PYTHON


def _tables(body: object) -> tuple[np.ndarray, ...]:
    names = ("_simple_q", "_simple_v", "_cont_q", "_cont_v")
    return tuple(np.asarray(getattr(body, n), dtype=np.int64) for n in names)


def _sampler(signal: object) -> Callable[[FloatArray], FloatArray]:
    """Values of τ_d (or the q part of a trajectory) at many times, (m, nv)."""
    if getattr(signal, "is_zero", False):
        nv = signal.nv  # type: ignore[attr-defined]
        return lambda t: np.zeros((t.size, nv))
    many = getattr(signal, "sample_many", None)
    if many is not None:
        return lambda t: np.asarray(many(t)[0], dtype=float)
    value = signal.value  # type: ignore[attr-defined]
    return lambda t: np.array([np.asarray(value(float(x)), dtype=float) for x in t])


def _reference_sampler(reference: Reference) -> Callable[[FloatArray], tuple]:
    many = getattr(reference, "sample_many", None)
    if many is not None:
        return many

    def loop(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        samples = [reference.sample(float(x)) for x in t]
        return tuple(np.array([getattr(s, f) for s in samples], dtype=float) for f in "qva")

    return loop


def _python_terms(terms: NominalTerms, nv: int) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(h⁻¹, g, h) of a model's terms as the kernel takes them."""
    return (
        np.ascontiguousarray(terms.h_inv, dtype=float).reshape(nv, nv),
        np.ascontiguousarray(terms.g, dtype=float).reshape(nv),
        np.ascontiguousarray(terms.h, dtype=float).reshape(nv, nv),
    )


class _Loop:
    """Buffers of one run and the Python side of its loop (module docstring)."""

    def __init__(
        self,
        plant: Plant,
        model: ControlModel,
        controller: Controller,
        reference: Reference,
        tau_d_signal: object,
        q: FloatArray,
        v: FloatArray,
        options: SimulationOptions,
        limit: FloatArray | None,
    ) -> None:
        nv = plant.nv
        self.plant, self.model, self.controller = plant, model, controller
        self.options = options
        self.limit = limit
        self.terms_kind = _kind_of_terms(model)
        self.fd_kind = _kind_of_dynamics(plant)
        if self.terms_kind == K.K_PIN and self.fd_kind == K.K_PIN:
            # One configuration table serves both: the model asks its own terms from Python
            # unless its joints map to Pinocchio coordinates as the plant's do.
            same = model.model.nq == plant.model.nq and all(  # type: ignore[attr-defined]
                np.array_equal(a, b) for a, b in zip(_tables(model), _tables(plant), strict=True)
            )
            if not same:
                self.terms_kind = K.K_PYTHON
        pin_body = (
            plant if self.fd_kind == K.K_PIN else model if self.terms_kind == K.K_PIN else None
        )
        nq = pin_body.model.nq if pin_body is not None else nv  # type: ignore[attr-defined]
        tables = _tables(pin_body) if pin_body is not None else (np.arange(nv),) * 2 + (
            np.zeros(0, dtype=np.int64),
        ) * 2  # fmt: skip
        sub = options.substeps
        n = options.n_steps
        rows = options.n_logged
        self.streams = options.log_every > 1  # a full log holds the metrics already
        chunk = min(CHUNK, n + 1)
        layout = _Layout()
        for slot, size in (
            (K.O_IO, IOBuffer.size(nv)), (K.O_Q, nv), (K.O_V, nv), (K.O_QS, nv), (K.O_VS, nv),
            (K.O_U, nv), (K.O_U_HELD, nv), (K.O_QREQ, max(nq, nv)), (K.O_VREQ, nv),
            (K.O_ACC, 4 * nv),
            (K.O_TAU, nv), (K.O_TAU_CMD, nv), (K.O_A_PREV, nv), (K.O_LIMIT, nv), (K.O_VISCOUS, nv),
            (K.O_COULOMB, nv),
            (K.O_TRUE_G, nv), (K.O_TRUE_H, nv * nv), (K.O_PEND_MODEL, 5), (K.O_PEND_PLANT, 5),
            (K.O_SCALARS, 4),
            (K.O_REF, chunk * 3 * nv), (K.O_TD, chunk * (2 * sub + 1) * nv),
            (K.O_NOISE, chunk * 2 * nv), (K.O_LOG_T, rows), (K.O_LOG, 13 * rows * nv),
            (K.O_STATS, streaming.block_size(nv, n + 1) if self.streams else 0),
            (K.O_RECENT_T, chunk if self.streams else 0),
            (K.O_RECENT, 13 * chunk * nv if self.streams else 0),
        ):  # fmt: skip
            layout.add(slot, size)
        self.ws = ws = np.empty(layout.size)
        ws[: layout.offsets[K.O_LOG_T]] = 0.0
        iv = np.zeros(K.I_TABLES + sum(t.size for t in tables), dtype=np.int64)
        self.iv = iv
        for slot, offset in layout.offsets.items():
            iv[slot] = offset
        friction = isinstance(plant, PerturbedRobot) and bool(plant._has_friction)
        iv[K.I_NV], iv[K.I_NQ], iv[K.I_N], iv[K.I_SUB] = nv, nq, n, sub
        iv[K.I_TERMS_KIND], iv[K.I_FD_KIND] = self.terms_kind, self.fd_kind
        iv[K.I_NOISY] = options.noise_q > 0 or options.noise_v > 0
        iv[K.I_ACCELEROMETER] = options.accelerometer
        iv[K.I_LIMITED] = limit is not None
        iv[K.I_GAIN_CHECK] = options.input_gain_floor is not None
        iv[K.I_LOG_EVERY], iv[K.I_PROGRESS_EVERY] = (
            options.log_every,
            options.progress_every,
        )
        iv[K.I_FRICTION] = friction
        iv[K.I_STREAM] = self.streams
        if self.streams:
            streaming.initialize(
                self._view(K.O_STATS, streaming.block_size(nv, n + 1)), nv, n + 1,
                0.5 * options.duration, float(getattr(controller, "t_obs", None) or 0.0),
                options.band, options.observer_band,
            )  # fmt: skip
        iv[K.I_N_SIMPLE], iv[K.I_N_CONT] = tables[0].size, tables[2].size
        iv[K.I_CHUNK] = chunk
        iv[K.I_CHUNK0] = -chunk  # nothing sampled yet
        iv[K.I_PHASE] = K.P_START
        iv[K.I_TABLES :] = np.concatenate(tables)
        self._view(K.O_Q, nv)[:] = q
        self._view(K.O_V, nv)[:] = v
        if limit is not None:
            self._view(K.O_LIMIT, nv)[:] = limit
        if friction:
            self._view(K.O_VISCOUS, nv)[:] = plant.viscous_friction  # type: ignore[attr-defined]
            self._view(K.O_COULOMB, nv)[:] = plant.coulomb_friction  # type: ignore[attr-defined]
        # The controller's terms come from the model, the dynamics from the plant: each has its
        # own block of constants, whatever the other one is.
        if self.terms_kind == K.K_PENDULUM:
            self._view(K.O_PEND_MODEL, 5)[:] = model.constants  # type: ignore[attr-defined]
        if self.fd_kind == K.K_PENDULUM:
            self._view(K.O_PEND_PLANT, 5)[:] = plant.constants  # type: ignore[attr-defined]
        scalars = self._view(K.O_SCALARS, 4)
        scalars[K.W_DT] = options.dt
        scalars[K.W_H] = options.dt / sub
        scalars[K.W_BLOWUP] = options.blowup
        scalars[K.W_SMOOTHING] = getattr(plant, "coulomb_smoothing", 0.0)
        self.io = IOBuffer(nv, self._view(K.O_IO, IOBuffer.size(nv)))
        self.sample_reference = _reference_sampler(reference)
        self.sample_tau_d = _sampler(tau_d_signal)
        self.rng = np.random.default_rng(options.seed)
        self.low_gain_times: list[float] = []

    def _view(self, slot: int, size: int) -> FloatArray:
        start = int(self.iv[slot])
        return self.ws[start : start + size]

    def _stream(self) -> None:
        """Feed the recent rows to the streamed metrics (before they are overwritten)."""
        iv = self.iv
        count = int(iv[K.I_RECENT])
        if not self.streams or count == 0:
            return
        nv, chunk, at = int(iv[K.I_NV]), int(iv[K.I_CHUNK]), int(iv[K.O_RECENT])
        q, q_des, tau, tau_cmd, d_hat, d_true = (
            at + column * chunk * nv
            for column in (
                K.L_Q,
                K.L_Q_DES,
                K.L_TAU,
                K.L_TAU_CMD,
                K.L_D_HAT,
                K.L_D_TRUE,
            )
        )
        streaming.stream_rows(
            self.ws, int(iv[K.O_STATS]), nv, int(iv[K.I_RECENT_K0]), count,
            int(iv[K.O_RECENT_T]), q, q_des, tau, tau_cmd, d_hat, d_true, int(iv[K.O_LIMIT]),
            self.limit is not None,
        )  # fmt: skip
        iv[K.I_RECENT] = 0

    def _refill(self) -> None:
        """Sample the reference, τ_d and the noise for the next chunk of periods."""
        self._stream()
        iv, nv, opts = self.iv, int(self.iv[K.I_NV]), self.options
        k0 = int(iv[K.I_CHUNK0] + iv[K.I_CHUNK]) if iv[K.I_CHUNK0] >= 0 else 0
        k0 = max(k0, int(iv[K.I_K]))
        m = min(int(iv[K.I_CHUNK]), int(iv[K.I_N]) + 1 - k0)
        sub = int(iv[K.I_SUB])
        times = (k0 + np.arange(m)) * opts.dt
        q_des, v_des, a_des = self.sample_reference(times)
        ref = self._view(K.O_REF, int(iv[K.I_CHUNK]) * 3 * nv).reshape(-1, 3, nv)
        ref[:m, 0], ref[:m, 1], ref[:m, 2] = q_des, v_des, a_des
        width = 2 * sub + 1
        half = 0.5 * opts.dt / sub
        stage_times = (times[:, None] + np.arange(width)[None, :] * half).reshape(-1)
        td = self._view(K.O_TD, int(iv[K.I_CHUNK]) * width * nv).reshape(-1, nv)
        td[: m * width] = self.sample_tau_d(stage_times).reshape(m * width, nv)
        if iv[K.I_NOISY]:
            noise = self._view(K.O_NOISE, int(iv[K.I_CHUNK]) * 2 * nv).reshape(-1, 2, nv)
            noise[:m, 0] = self.rng.normal(0.0, opts.noise_q, (m, nv))
            noise[:m, 1] = self.rng.normal(0.0, opts.noise_v, (m, nv))
        iv[K.I_CHUNK0] = k0

    def _python_control(self) -> None:
        """A controller that is not a compiled law: ``update()`` on copies of the io."""
        io, ctrl = self.io, self.controller
        meas = Measurement(
            t=io.t,
            q=io.q.copy(),
            v=io.v.copy(),
            tau_applied=io.tau_applied.copy(),
            a=io.a_meas.copy() if self.options.accelerometer else None,
        )
        ref = ReferenceSample(q=io.q_des.copy(), v=io.v_des.copy(), a=io.a_des.copy())
        tau = np.asarray(ctrl.update(meas, ref, self._loop_model), dtype=float)
        if tau.shape != (ctrl.nv,):
            raise StateError(
                f"{type(ctrl).__name__}.update returned a torque of shape {tau.shape}; it must "
                f"return one value per joint, shape ({ctrl.nv},)"
            )
        io.tau[:] = tau
        sig = ctrl.signals
        io.s[:], io.d_hat[:], io.obs_error[:] = sig.s, sig.d_hat, sig.obs_error

    def _python_dynamics(self, q: FloatArray, v: FloatArray, u: FloatArray) -> FloatArray:
        """A plant's ``forward_dynamics`` at a requested stage; NaN where it refuses the
        stage (a StateError for a non-finite input: the run then ends 'diverged')."""
        nv = v.size
        try:
            a = self.plant.forward_dynamics(q[:nv].copy(), v.copy(), u.copy())
        except StateError:
            return np.full(nv, np.nan)
        return np.ascontiguousarray(a, dtype=float).reshape(nv)

    def _advance_plant(self) -> None:
        """A plant that advances itself: its state at t_k + dt under the held torque and the
        period's τ_d samples (NaN where it refuses: the run then ends 'diverged')."""
        iv, nv = self.iv, int(self.iv[K.I_NV])
        width = 2 * int(iv[K.I_SUB]) + 1
        start = int(iv[K.O_TD]) + (int(iv[K.I_K]) - int(iv[K.I_CHUNK0])) * width * nv
        q, v = self._view(K.O_Q, nv), self._view(K.O_V, nv)
        tau_d = self.ws[start : start + width * nv].reshape(width, nv).copy()
        try:
            q_new, v_new = self.plant.advance(  # type: ignore[attr-defined]
                q.copy(), v.copy(), self._view(K.O_TAU, nv).copy(), tau_d, self.options.dt
            )
        except StateError:
            q_new = v_new = np.full(nv, np.nan)
        q[:], v[:] = q_new, v_new

    def _check_gain(self) -> None:
        h = self.io.h
        if h.shape == (1, 1):
            gain = abs(float(h[0, 0]))
        else:
            gain = float(np.min(np.abs(np.linalg.eigvals(h))))
        if gain < self.options.input_gain_floor:  # type: ignore[operator]
            self.low_gain_times.append(self.io.t)

    def run(self, progress: ProgressCallback | None, scenario: str, joint_names: tuple) -> Result:
        ws, iv, ctrl, opts = self.ws, self.iv, self.controller, self.options
        nv, n = int(iv[K.I_NV]), int(iv[K.I_N])
        compiled = isinstance(ctrl, CompiledController) and ctrl.runs_compiled()
        law = type(ctrl).law if compiled else None
        self._loop_model = _LoopModel(self.model, self.io)
        pm = getattr(self.plant, "model", None)
        pd = getattr(self.plant, "data", None)
        nm = getattr(self.model, "model", None)
        nd = getattr(self.model, "data", None)
        aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
        decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
        qreq = self._view(K.O_QREQ, int(iv[K.I_NQ]))
        vreq = self._view(K.O_VREQ, nv)
        ureq = self._view(K.O_U, nv)
        io_array = self.io.array
        fd_pin = self.fd_kind == K.K_PIN
        # A plant's own q̈ for the kernel's requests, without copies (the MuJoCo plant's)
        stage_dynamics = getattr(self.plant, "_stage_dynamics", None) if not fd_pin else None
        vreq_nv, qreq_nv = vreq, qreq[:nv]
        terms_pin = self.terms_kind == K.K_PIN
        model = self.model
        none = np.zeros(0)  # no acceleration to hand over
        advance, store_terms = K.advance, K.store_terms  # local names in the hot loop
        ctrl.reset()
        timer = self._warm_up(law)
        status, message = "completed", ""
        start = time.perf_counter()
        with np.errstate(all="ignore"):
            try:
                self._refill()
                code = advance(ws, iv, none)
                # The requests by frequency: four dynamics, one terms, one control per period.
                fd, terms_req, control, gain = (
                    K.R_FD,
                    K.R_TERMS,
                    K.R_CONTROL,
                    K.R_GAIN,
                )
                law_params, law_state = (
                    getattr(ctrl, "law_params", None),
                    getattr(ctrl, "law_state", None),
                )
                while True:
                    if code == fd:
                        if fd_pin:
                            code = advance(ws, iv, aba(pm, pd, qreq, vreq, ureq))
                        elif stage_dynamics is not None:
                            code = advance(ws, iv, stage_dynamics(qreq_nv, vreq_nv, ureq))
                        else:
                            code = advance(ws, iv, self._python_dynamics(qreq, vreq, ureq))
                    elif code == terms_req:
                        if terms_pin:
                            mass = crba(nm, nd, qreq)
                            bias = nle(nm, nd, qreq, vreq)
                            decompose(nm, nd)
                            store_terms(ws, iv, mass, bias, minv(nm, nd))
                        else:
                            terms = model.terms(qreq[:nv].copy(), vreq.copy())
                            store_terms(ws, iv, *_python_terms(terms, nv))
                        code = advance(ws, iv, none)
                    elif code == control or code == gain:
                        if code == gain:
                            self._check_gain()
                        try:
                            if law is not None:
                                failed = law(law_params, law_state, io_array)
                                if failed:
                                    raise StateError(ctrl.error_message(failed))
                            else:
                                self._python_control()
                        except StateError as error:
                            k = int(iv[K.I_K])
                            if k == 0:  # the first update: a bad input, not a divergence
                                raise
                            status = "diverged"  # e.g. G(x) overflowed: keep the run so far
                            message = f"the controller stopped at t = {k * opts.dt:.4f} s: {error}"
                            break
                        code = advance(ws, iv, none)
                    elif code == K.R_ADVANCE:
                        self._advance_plant()
                        code = advance(ws, iv, none)
                    elif code == K.R_PROGRESS:
                        if progress is not None:
                            progress(int(iv[K.I_K]), n)
                        code = advance(ws, iv, none)
                    elif code == K.R_REFILL:
                        self._refill()
                        code = advance(ws, iv, none)
                    else:  # R_DONE
                        break
            except KeyboardInterrupt:
                status = "interrupted"
                message = f"interrupted by the user at t = {int(iv[K.I_K]) * opts.dt:.4f} s"
        self._stream()
        wall = time.perf_counter() - start
        if status == "completed":
            status, message = self._final_status()
        if compiled:
            io = self.io
            ctrl.signals.s, ctrl.signals.d_hat = io.s.copy(), io.d_hat.copy()
            ctrl.signals.obs_error = io.obs_error.copy()
        keep = int(iv[K.I_ROW])
        if progress is not None:
            last = int(iv[K.I_K])
            progress(n if status == "completed" else min(last, n), n)
        return self._result(keep, status, message, wall, timer, scenario, joint_names)

    def _warm_up(self, law: Callable[..., int] | None) -> CompileTimer:
        """Compile (or load from the cache) every kernel the run calls, with the types of the
        run, timing it; nothing of the run is changed. The kernel and the law are independent
        groups: on a cold cache a worker process compiles the kernel meanwhile
        (:func:`ftsmc_pin._jit.warm_up`)."""
        timer = CompileTimer()
        nv = int(self.iv[K.I_NV])
        idle = self.iv.copy()
        idle[K.I_PHASE] = K.P_IDLE
        scratch = (
            self.ws.copy() if self.ws.size < 1 << 16 else self.ws[: int(idle[K.O_LOG_T])].copy()
        )
        kernel: list[Job] = [(K.advance, (scratch, idle, np.zeros(nv)))]
        if self.terms_kind == K.K_PIN:
            m, d = self.model.model, self.model.data  # type: ignore[attr-defined]
            q = pin.neutral(m)
            mass = pin.crba(m, d, q)
            bias = pin.nonLinearEffects(m, d, q, np.zeros(nv))
            pin.cholesky.decompose(m, d)
            kernel.append(
                (K.store_terms, (scratch, idle, mass, bias, pin.cholesky.computeMinv(m, d)))
            )
        elif self.terms_kind == K.K_PYTHON:
            eye = np.eye(nv)
            kernel.append((K.store_terms, (scratch, idle, eye, np.zeros(nv), eye)))
        if self.streams:
            block = np.zeros(streaming.block_size(nv, 1))
            kernel.append((streaming.stream_rows, (block, 0, nv, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                   self.limit is not None)))  # fmt: skip
        job = law_job(self.controller) if law is not None else None
        warm_up([kernel, [job] if job is not None else []], timer)
        return timer

    def _final_status(self) -> tuple[str, str]:
        iv, opts = self.iv, self.options
        code = int(iv[K.I_STATUS])
        t = int(iv[K.I_STATUS_K]) * opts.dt
        if code == K.S_COMPLETED:
            return "completed", ""
        if code == K.S_BAD_TERMS:
            where = "the initial state" if iv[K.I_STATUS_K] == 0 else f"t = {t:.4f} s"
            text = (
                f"the nominal model's g(x), h(x) or h(x)⁻¹ is not finite at {where} (NaN or "
                "inf in the measured state or the model)"
            )
            if iv[K.I_STATUS_K] == 0:
                raise StateError(text + "; check the initial state and the model")
            return "diverged", f"the controller stopped at t = {t:.4f} s: {text}"
        if code == K.S_BAD_COMMAND:
            return "diverged", f"non-finite torque or acceleration at t = {t:.4f} s"
        if code == K.S_NAN_STATE:
            return "diverged", f"state became NaN/inf during the period after t = {t:.4f} s"
        if code == K.S_BLOWUP:
            q = self._view(K.O_Q, int(iv[K.I_NV]))
            v = self._view(K.O_V, int(iv[K.I_NV]))
            return "diverged", (
                f"blow-up after t = {t:.4f} s: |state| exceeded {opts.blowup:g} "
                f"(max |q| = {np.max(np.abs(q)):.3g} rad, max |v| = {np.max(np.abs(v)):.3g} rad/s)"
            )
        return "interrupted", "the loop stopped before its end"

    def _result(
        self, keep: int, status: str, message: str, wall: float, timer: CompileTimer,
        scenario: str, joint_names: tuple,
    ) -> Result:  # fmt: skip
        iv, opts, ctrl = self.iv, self.options, self.controller
        nv = int(iv[K.I_NV])
        rows = opts.n_logged
        t_log = self._view(K.O_LOG_T, rows)
        log = self._view(K.O_LOG, 13 * rows * nv).reshape(13, rows, nv)
        meta = {
            "t_obs": getattr(ctrl, "t_obs", None),
            "controller_label": getattr(ctrl, "label", ctrl.name),
            "duration": opts.duration,
            "substeps": opts.substeps,
            "torque_limit": None if self.limit is None else self.limit.tolist(),
            "noise_q": opts.noise_q,
            "noise_v": opts.noise_v,
            "accelerometer": opts.accelerometer,
            "log_every": opts.log_every,
            "compiled_law": isinstance(ctrl, CompiledController) and ctrl.runs_compiled(),
            "compile_seconds": round(timer.seconds, 3),
        }
        if self.streams:
            block = self._view(K.O_STATS, streaming.block_size(nv, opts.n_steps + 1))
            meta["full_rate"] = streaming.finish(block, nv, opts.dt)
        if opts.input_gain_floor is not None:
            meta["input_gain_floor"] = opts.input_gain_floor
            meta["assumption1_violation_times"] = self.low_gain_times
        meta.update(opts.extra)
        return Result(
            t=t_log[:keep].copy(),
            **{name: log[i, :keep].copy() for i, name in enumerate(K._LOGGED)},
            controller=ctrl.name,
            scenario=scenario,
            joint_names=joint_names,
            dt=opts.dt,
            status=status,
            message=message,
            wall_time=wall,
            meta=meta,
        )
