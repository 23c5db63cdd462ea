"""The Python side of the loop: buffers of one run, the services the kernel requests
(Pinocchio, a plant's or model's Python methods, the control law, sampling, progress), the
Result."""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from .. import streaming
from .._jit import is_cached
from .._warm import CompileTimer, Job, compile_soon, warm_up
from ..controllers.base import CompiledController, Controller, IOBuffer
from ..errors import StateError
from ..interfaces import (
    ControlModel,
    FastPath,
    FastTerms,
    FloatArray,
    Measurement,
    NominalTerms,
    Plant,
    Reference,
    ReferenceSample,
)
from ..result import Result
from . import kernel as K
from .layout import HALVES, LOG_COLUMN, LOGGED, NOISE_ROWS, REFERENCE_ROWS, Dims, I, State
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


def _kernel_jobs(ws: np.ndarray, iv: np.ndarray, nv: int, terms: tuple) -> list[Job]:
    """The kernel's entry points with a run's types: ``ws`` (float64) and ``iv`` (int64), the
    acceleration handed back to [`advance`][ftsmc_pin.simulate.kernel.advance] (float64),
    each one-dimensional and contiguous, and the ``terms`` handed to
    [`store_terms`][ftsmc_pin.simulate.kernel.store_terms] (as the model returns them)."""
    return [(K.advance, (ws, iv, np.zeros(nv))), (K.store_terms, (ws, iv, *terms))]


def compile_kernel_soon() -> None:
    """Start compiling the simulator's kernel in a worker process now, if the cache lacks it
    ([`compile_soon`][ftsmc_pin._warm.compile_soon]): a command calls this first, so that the
    kernel compiles while the command builds its models, and its first run waits for that
    worker instead of starting one. Every run uses the kernel, whatever its plant and law."""
    ws, iv, square = np.zeros(0), np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    compile_soon(_kernel_jobs(ws, iv, 0, (square, ws, square)))  # the terms as Pinocchio's


def law_job(controller: Controller) -> Job | None:
    """What compiles the compiled law of ``controller`` for the simulator's types, or None if
    the simulator runs it in Python ([`warm_up`][ftsmc_pin._warm.warm_up])."""
    if not (isinstance(controller, CompiledController) and controller.runs_compiled()):
        return None
    io = np.zeros(IOBuffer.size(controller.nv))
    return type(controller).law, (controller.law_params, controller.law_state, io)


def plant_path(plant: Plant) -> FastPath:
    """What ``plant`` declares through its optional ``fast_path()`` (the generic path through
    ``forward_dynamics`` when it has none)."""
    declare = getattr(plant, "fast_path", None)
    return declare() if declare is not None else FastPath()


def model_path(model: ControlModel) -> FastTerms:
    """What a model declares for its terms through its optional ``fast_terms()`` (nothing:
    the simulator calls ``terms``)."""
    declare = getattr(model, "fast_terms", None)
    return declare() if declare is not None else FastTerms()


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
        q_arr, v_arr = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        if (
            q_arr.shape == io.q.shape
            and v_arr.shape == io.v.shape
            and (np.array_equal(q_arr, io.q) and np.array_equal(v_arr, io.v))
        ):
            return NominalTerms(g=io.g.copy(), h=io.h.copy(), h_inv=io.h_inv.copy())
        return self._model.terms(q, v)

    def __getattr__(self, name: str):
        return getattr(self._model, name)


def _sampler(signal: object) -> Callable[[FloatArray], FloatArray]:
    """Values of τ_d at many times, (m, nv)."""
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
        self, plant: Plant, model: ControlModel, controller: Controller, reference: Reference,
        tau_d_signal: object, q: FloatArray, v: FloatArray, options: SimulationOptions,
        limit: FloatArray | None, path: FastPath,
    ) -> None:  # fmt: skip
        nv = plant.nv
        self.plant, self.model, self.controller = plant, model, controller
        self.options, self.limit, self.path = options, limit, path
        self.pin_plant = path.pinocchio
        terms_path = model_path(model)
        self.pin_model, self.fast_terms = terms_path.pinocchio, terms_path.terms
        if self.pin_plant is not None and self.pin_model is not None:
            # One configuration table serves both: the model asks its own terms from Python
            # unless its joints map to Pinocchio coordinates as the plant's do.
            if self.pin_model.nq != self.pin_plant.nq or not all(
                np.array_equal(a, b)
                for a, b in zip(self.pin_model.tables, self.pin_plant.tables, strict=True)
            ):
                self.pin_model = None
        body = self.pin_plant or self.pin_model
        sub, n, chunk = options.substeps, options.n_steps, min(CHUNK, options.n_steps + 1)
        self.streams = options.log_every > 1  # a full log holds the metrics already
        stats = streaming.block_size(nv, n + 1) if self.streams else 0
        self.dims = Dims(
            nv=nv, nq=body.nq if body else nv, chunk=chunk, width=HALVES * sub + 1,
            rows=options.n_logged, delay=options.delay_periods, stats=stats,
            recent=chunk if self.streams else 0,
        )  # fmt: skip
        self.state = s = State(self.dims, body.tables if body else ())
        self.ws = s.ws
        resolution = options.per_joint("encoder_resolution", nv)
        lag = options.per_joint("actuator_time_constant", nv)
        for name, value in dict(
            nv=nv, nq=self.dims.nq, n=n, sub=sub, width=self.dims.width, chunk=chunk,
            rows=options.n_logged, log_every=options.log_every,
            progress_every=options.progress_every, delay=options.delay_periods,
            n_simple=body.tables[0].size if body else 0,
            n_cont=body.tables[2].size if body else 0,
            noisy=options.noise_q > 0 or options.noise_v > 0, encoder=resolution is not None,
            accelerometer=options.accelerometer, limited=limit is not None, lag=lag is not None,
            gain_check=options.input_gain_floor is not None, friction=path.friction is not None,
            pin_plant=self.pin_plant is not None, pin_terms=self.pin_model is not None,
            stepping=path.steps_itself, stream=self.streams, dt=options.dt, h=options.dt / sub,
            blowup=options.blowup, chunk0=-chunk, phase=K.P_START,
            smoothing=path.friction.smoothing if path.friction else 0.0,
        ).items():  # fmt: skip
            s[name] = value
        s["exact"] = not (s["noisy"] or s["encoder"])
        for name, value in (
            ("q", q), ("v", v), ("limit", limit), ("resolution", resolution),
            ("time_constant", lag), ("viscous", path.friction and path.friction.viscous),
            ("coulomb", path.friction and path.friction.coulomb),
        ):  # fmt: skip
            if value is not None:
                self._view(name, nv)[:] = value
        if self.streams:
            streaming.initialize(
                self._view("stats", stats), nv, n + 1, 0.5 * options.duration,
                float(getattr(controller, "t_obs", None) or 0.0), options.band,
                options.observer_band,
            )  # fmt: skip
        self.io = IOBuffer(nv, self._view("io", IOBuffer.size(nv)))
        self.sample_reference = _reference_sampler(reference)
        self.sample_tau_d = _sampler(tau_d_signal)
        self.rng = np.random.default_rng(options.seed)
        self.low_gain_times: list[float] = []

    def _view(self, name: str, size: int) -> FloatArray:
        return self.state.view(name, size)

    def _stream(self) -> None:
        """Feed the recent rows to the streamed metrics (before they are overwritten)."""
        s = self.state
        count = s["recent_rows"]
        if not self.streams or count == 0:
            return
        nv, chunk, at = self.dims.nv, self.dims.chunk, s.at("recent")
        column = {name: at + LOG_COLUMN[name] * chunk * nv for name in LOG_COLUMN}
        streaming.stream_rows(
            self.ws, s.at("stats"), nv, s["recent_k0"], count, s.at("recent_t"), column["q"],
            column["q_des"], column["tau"], column["tau_cmd"], column["d_hat"],
            column["d_true"], s.at("limit"), self.limit is not None,
        )  # fmt: skip
        s["recent_rows"] = 0

    def _refill(self) -> None:
        """Sample the reference, τ_d and the noise for the next chunk of periods."""
        self._stream()
        s, d, opts = self.state, self.dims, self.options
        k0 = max(s["chunk0"] + d.chunk if s["chunk0"] >= 0 else 0, s["k"])
        m = min(d.chunk, opts.n_steps + 1 - k0)
        times = (k0 + np.arange(m)) * opts.dt
        ref = self._view("ref", d.chunk * REFERENCE_ROWS * d.nv).reshape(-1, REFERENCE_ROWS, d.nv)
        ref[:m, 0], ref[:m, 1], ref[:m, 2] = self.sample_reference(times)
        half = 0.5 * opts.dt / opts.substeps
        stage_times = (times[:, None] + np.arange(d.width)[None, :] * half).reshape(-1)
        td = self._view("td", d.chunk * d.width * d.nv).reshape(-1, d.nv)
        td[: m * d.width] = self.sample_tau_d(stage_times).reshape(m * d.width, d.nv)
        if s["noisy"]:
            noise = self._view("noise", d.chunk * NOISE_ROWS * d.nv).reshape(-1, NOISE_ROWS, d.nv)
            noise[:m, 0] = self.rng.normal(0.0, opts.noise_q, (m, d.nv))
            noise[:m, 1] = self.rng.normal(0.0, opts.noise_v, (m, d.nv))
        s["chunk0"] = k0

    def _python_control(self) -> None:
        """A controller that is not a compiled law: ``update()`` on copies of the io."""
        io, ctrl = self.io, self.controller
        meas = Measurement(
            t=io.t, q=io.q.copy(), v=io.v.copy(), tau_applied=io.tau_applied.copy(),
            a=io.a_meas.copy() if self.options.accelerometer else None,
        )  # fmt: skip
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
        try:
            a = self.plant.forward_dynamics(q.copy(), v.copy(), u.copy())
        except StateError:
            return np.full(v.size, np.nan)
        return np.ascontiguousarray(a, dtype=float).reshape(v.size)

    def _advance_plant(self) -> None:
        """A plant that advances itself: its state at t_k + dt under the period's torques
        (NaN where it refuses: the run then ends 'diverged'). Without a lag the applied torque
        is held and τ_d sampled; with one, the samples hold the applied torque too."""
        s, d = self.state, self.dims
        q, v = self._view("q", d.nv), self._view("v", d.nv)
        if s["lag"]:
            held, samples = np.zeros(d.nv), self._view("u_at", d.width * d.nv)
        else:
            start = s.at("td") + (s["k"] - s["chunk0"]) * d.width * d.nv
            held, samples = self._view("tau", d.nv), self.ws[start : start + d.width * d.nv]
        try:
            q_new, v_new = self.plant.advance(  # type: ignore[attr-defined]
                q.copy(), v.copy(), held.copy(), samples.reshape(d.width, d.nv).copy(),
                self.options.dt,
            )  # fmt: skip
        except StateError:
            q_new = v_new = np.full(d.nv, np.nan)
        q[:], v[:] = q_new, v_new

    def _check_gain(self) -> None:
        h = self.io.h
        gain = abs(float(h[0, 0])) if h.shape == (1, 1) else float(
            np.min(np.abs(np.linalg.eigvals(h)))
        )  # fmt: skip
        if gain < self.options.input_gain_floor:  # type: ignore[operator]
            self.low_gain_times.append(self.io.t)

    def _slow_control(self, failed: int) -> str:
        """A Python controller's command into io, or the compiled law's error ``failed``;
        a message if the controller stopped."""
        ctrl = self.controller
        try:
            if failed:
                raise StateError(ctrl.error_message(failed))  # type: ignore[attr-defined]
            self._python_control()
        except StateError as error:
            k = self.state["k"]
            if k == 0:  # the first update: a bad input, not a divergence
                raise
            return f"the controller stopped at t = {k * self.options.dt:.4f} s: {error}"
        return ""

    def run(self, progress: ProgressCallback | None, scenario: str, joint_names: tuple) -> Result:
        ws, iv, ctrl = self.ws, self.state.iv, self.controller
        nv, n = self.dims.nv, self.options.n_steps
        compiled = isinstance(ctrl, CompiledController) and ctrl.runs_compiled()
        law = type(ctrl).law if compiled else None
        self._loop_model = _LoopModel(self.model, self.io)
        qreq, vreq = self._view("q_req", self.dims.nq), self._view("v_req", nv)
        ureq, qreq_nv = self._view("u_req", nv), self._view("q_req", nv)
        pin_plant, pin_model, model = self.pin_plant, self.pin_model, self.model
        fast_terms = self.fast_terms
        aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
        decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
        pm, pd = (pin_plant.model, pin_plant.data) if pin_plant else (None, None)
        nm, nd = (pin_model.model, pin_model.data) if pin_model else (None, None)
        dynamics = self.path.dynamics or self._python_dynamics
        params, law_state = getattr(ctrl, "law_params", None), getattr(ctrl, "law_state", None)
        io_array = self.io.array
        none = np.zeros(0)  # no acceleration to hand over
        advance, store_terms = K.advance, K.store_terms  # local names in the hot loop
        fd, terms_req, control, gain = K.R_FD, K.R_TERMS, K.R_CONTROL, K.R_GAIN
        ctrl.reset()
        timer = self._warm_up(law)
        status, message = "completed", ""
        start = time.perf_counter()
        with np.errstate(all="ignore"):
            try:
                self._refill()
                code = advance(ws, iv, none)
                while True:  # the requests by frequency: four dynamics, one terms, one control
                    if code == fd:
                        if pin_plant is not None:
                            code = advance(ws, iv, aba(pm, pd, qreq, vreq, ureq))
                        else:
                            code = advance(ws, iv, dynamics(qreq_nv, vreq, ureq))
                    elif code == terms_req:  # storing them returns the next request
                        if pin_model is not None:
                            mass = crba(nm, nd, qreq)
                            bias = nle(nm, nd, qreq, vreq)
                            decompose(nm, nd)
                            code = store_terms(ws, iv, mass, bias, minv(nm, nd))
                        elif fast_terms is not None:
                            code = store_terms(ws, iv, *fast_terms(qreq_nv, vreq))
                        else:
                            terms = model.terms(qreq_nv.copy(), vreq.copy())
                            code = store_terms(ws, iv, *_python_terms(terms, nv))
                    elif code == control or code == gain:
                        if code == gain:
                            self._check_gain()
                        failed = law(params, law_state, io_array) if law is not None else 0
                        if law is None or failed:
                            message = self._slow_control(failed)
                            if message:
                                status = "diverged"  # e.g. G(x) overflowed: keep the run
                                break
                        code = advance(ws, iv, none)
                    elif code == K.R_ADVANCE:
                        self._advance_plant()
                        code = advance(ws, iv, none)
                    elif code == K.R_PROGRESS:
                        if progress is not None:
                            progress(self.state["k"], n)
                        code = advance(ws, iv, none)
                    elif code == K.R_REFILL:
                        self._refill()
                        code = advance(ws, iv, none)
                    else:  # R_DONE
                        break
            except KeyboardInterrupt:
                status = "interrupted"
                message = f"interrupted by the user at t = {self._time():.4f} s"
        self._stream()
        wall = time.perf_counter() - start
        if status == "completed":
            status, message = self._final_status()
        if compiled:
            io = self.io
            ctrl.signals.s, ctrl.signals.d_hat = io.s.copy(), io.d_hat.copy()
            ctrl.signals.obs_error = io.obs_error.copy()
        if progress is not None:
            progress(n if status == "completed" else min(self.state["k"], n), n)
        return self._result(status, message, wall, timer, scenario, joint_names)

    def _time(self) -> float:
        return self.state["k"] * self.options.dt

    def _warm_up(self, law: Callable[..., int] | None) -> CompileTimer:
        """Compile (or load from the cache) every kernel the run calls, with the types of the
        run, timing it; nothing of the run is changed. The kernel and the law are independent
        groups: on a cold cache a worker process compiles the kernel meanwhile
        ([`warm_up`][ftsmc_pin._warm.warm_up])."""
        timer = CompileTimer()
        nv = self.dims.nv
        idle = self.state.iv.copy()
        idle[I.PHASE] = K.P_IDLE
        scratch = self.ws[: self.state.at("log_t")].copy()
        if self.pin_model is not None:  # the types (and memory orders) Pinocchio returns
            m, d = self.pin_model.model, self.pin_model.data
            q = pin.neutral(m)
            mass, bias = pin.crba(m, d, q), pin.nonLinearEffects(m, d, q, np.zeros(nv))
            pin.cholesky.decompose(m, d)
            terms = (mass, bias, pin.cholesky.computeMinv(m, d))
        else:
            terms = (np.eye(nv), np.zeros(nv), np.eye(nv))
        kernel = _kernel_jobs(scratch, idle, nv, terms)
        streams: list[Job] = []
        if self.streams:
            block = np.zeros(streaming.block_size(nv, 1))
            streams.append((streaming.stream_rows, (block, 0, nv, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0,
                                                    self.limit is not None)))  # fmt: skip
        job = law_job(self.controller) if law is not None else None
        # A worker compiles the kernel (started ahead by compile_kernel_soon, or now), this
        # process the law and the streamed metrics.
        warm_up([kernel, [job] if job is not None else [], streams], timer)
        return timer

    def _final_status(self) -> tuple[str, str]:
        s, opts = self.state, self.options
        code, at_start = s["status"], s["status_k"] == 0
        t = s["status_k"] * opts.dt
        if code == K.S_COMPLETED:
            return "completed", ""
        if code == K.S_BAD_LAYOUT:
            raise StateError(
                "the compiled kernel was built for other layout tables than "
                "ftsmc_pin/simulate/layout.py has now: delete the numba cache folder "
                "(ftsmc_pin._jit.CACHE_DIR) and run again"
            )
        if code == K.S_BAD_TERMS:
            where = "the initial state" if at_start else f"t = {t:.4f} s"
            text = (
                f"the nominal model's g(x), h(x) or h(x)⁻¹ is not finite at {where} (NaN or "
                "inf in the measured state or the model)"
            )
            if at_start:
                raise StateError(text + "; check the initial state and the model")
            return "diverged", f"the controller stopped at t = {t:.4f} s: {text}"
        if code == K.S_BAD_COMMAND:
            return "diverged", f"non-finite torque or acceleration at t = {t:.4f} s"
        if code == K.S_NAN_STATE:
            return "diverged", f"state became NaN/inf during the period after t = {t:.4f} s"
        if code == K.S_BLOWUP:
            q, v = np.abs(self._view("q", self.dims.nv)), np.abs(self._view("v", self.dims.nv))
            return "diverged", (
                f"blow-up after t = {t:.4f} s: |state| exceeded {opts.blowup:g} "
                f"(max |q| = {np.max(q):.3g} rad, max |v| = {np.max(v):.3g} rad/s)"
            )
        return "interrupted", "the loop stopped before its end"

    def _result(
        self, status: str, message: str, wall: float, timer: CompileTimer, scenario: str,
        joint_names: tuple,
    ) -> Result:  # fmt: skip
        opts, ctrl, d = self.options, self.controller, self.dims
        keep = self.state["row"]
        t_log = self._view("log_t", d.rows)
        log = self._view("log", len(LOGGED) * d.rows * d.nv).reshape(len(LOGGED), d.rows, d.nv)
        meta = {
            "t_obs": getattr(ctrl, "t_obs", None),
            "controller_label": getattr(ctrl, "label", ctrl.name),
            "duration": opts.duration,
            "substeps": opts.substeps,
            "torque_limit": None if self.limit is None else self.limit.tolist(),
            "noise_q": opts.noise_q,
            "noise_v": opts.noise_v,
            "accelerometer": opts.accelerometer,
            "delay_periods": opts.delay_periods,
            "encoder_resolution": opts.encoder_resolution,
            "actuator_time_constant": opts.actuator_time_constant,
            "log_every": opts.log_every,
            "compiled_law": isinstance(ctrl, CompiledController) and ctrl.runs_compiled(),
            "compile_seconds": round(timer.seconds, 3),
        }
        if self.streams:
            block = self._view("stats", d.stats)
            meta["full_rate"] = streaming.finish(block, d.nv, opts.dt)
        if opts.input_gain_floor is not None:
            meta["input_gain_floor"] = opts.input_gain_floor
            meta["assumption1_violation_times"] = self.low_gain_times
        meta.update(opts.extra)
        return Result(
            t=t_log[:keep].copy(),
            **{name: log[i, :keep].copy() for i, (name, _, _) in enumerate(LOGGED)},
            controller=ctrl.name, scenario=scenario, joint_names=joint_names, dt=opts.dt,
            status=status, message=message, wall_time=wall, meta=meta,
        )  # fmt: skip
