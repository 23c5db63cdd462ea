r"""The controller interface shared by the FTSMC and every baseline.

A controller sees only a [`Measurement`][ftsmc_pin.interfaces.Measurement], a
[`ReferenceSample`][ftsmc_pin.interfaces.ReferenceSample] and the nominal
[`ControlModel`][ftsmc_pin.interfaces.ControlModel]; it never sees the simulator or the true plant,
so the same object can run on a simulated plant, a recorded log or a real robot.

Two ways to write one:

* a plain Python subclass of [`Controller`][ftsmc_pin.controllers.base.Controller] with a NumPy
  ``update()`` — it runs in the
  simulator's loop as it is, only slower;
* a [`CompiledController`][ftsmc_pin.controllers.base.CompiledController]: the law is one compiled
  function
  ``law(params, state, io) -> int`` (see `ftsmc_pin._jit.jit`) over

  - ``params``: a structured array of shape (nv,), one record of gains per joint (read by
    name: ``params[i].alpha5``), or a tuple (options, gains) for a law with options that hold
    for every joint (the FTSMC: which reaching law, implicit or explicit, T_Obs...), options
    being a structured array of one typed record (bool and integer fields);
  - ``state``: a float64 array, the law's internal state (observer, adaptive gains, clock);
  - ``io``: a float64 array laid out by `IOBuffer`: inputs t, q, q̇, y_des, ẏ_des,
    ÿ_des, g(x), h(x), h(x)⁻¹, the torque applied over the last period and (when available)
    the measured acceleration; outputs τ, s, D̂a, Θ̃1;

  it returns 0, or a non-zero code that `CompiledController.errors` explains.
  ``update()`` fills ``io`` and calls the law; the simulator fills its own ``io`` and calls
  the same law, so the law a reader edits is the law that runs. Every library controller is
  written this way.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike

from .._jit import jit
from ..errors import InvalidParameter, StateError
from ..interfaces import ControlModel, FloatArray, Measurement, ReferenceSample
from ..outputs import safe_name
from ..validation import broadcast


@dataclass
class ControllerSignals:
    """Internal signals a controller exposes for logging after each
    [`Controller.update`][ftsmc_pin.controllers.base.Controller.update].

    Arrays have shape (nv,); a signal a controller does not have is all NaN.

    Attributes:
        s: sliding variable (Eq. 16 for the FTSMC).
        d_hat: estimate of the lumped disturbance D̂a (Eq. 10) [rad/s²].
        obs_error: observer error Θ̃1 = Θ1 − Θ̂1 (Eq. 10) [rad/s].
    """

    s: FloatArray
    d_hat: FloatArray
    obs_error: FloatArray

    @classmethod
    def empty(cls, nv: int) -> ControllerSignals:
        """All-NaN signals for ``nv`` joints."""
        nan = np.full(nv, np.nan)
        return cls(s=nan.copy(), d_hat=nan.copy(), obs_error=nan.copy())


class Controller(ABC):
    """Base class: ``reset()`` then one ``update()`` per control period.

    Subclasses set the class attribute `name` (their default name) and fill
    `signals` in [`update`][ftsmc_pin.controllers.base.Controller.update].

    Args:
        nv: number of controlled joints.
        dt: control period [s].
        name: a short identifier of this instance, used in file names and metrics (letters,
            digits, ``_ . + -``: it names the run's ``.npz`` file); the class's default name if
            omitted.

    Attributes:
        name: the instance's name.
        label: the legend label of its figures.
        t_bound: the settling-time bound the law proves for its gains [s], or None when it
            states none (every baseline); figures mark it and sweeps compare against it.
    """

    name: str = "controller"
    label: str = "controller"
    t_bound: float | None = None

    def __init__(self, nv: int, dt: float, *, name: str | None = None) -> None:
        if isinstance(nv, bool) or not isinstance(nv, (int, np.integer)) or nv < 1:
            raise InvalidParameter("nv", nv, "the number of joints must be an integer >= 1")
        if not (isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0):
            raise InvalidParameter("dt", dt, "the control period must be a finite time > 0 s")
        if name is not None:
            self.name = safe_name(name, "controller name")  # it names the run's .npz file
        self.nv = int(nv)
        self.dt = float(dt)
        self.signals = ControllerSignals.empty(self.nv)

    def gain_records(self) -> tuple[tuple[str, Any], ...]:
        """Where this controller's gains live: (sub-table, record) pairs.

        Each record is a parameter dataclass whose ``Gain`` fields are the controller's gains
        (`ftsmc_pin.gains.gain_fields`); the sub-table is where the record's fields sit in the
        controller's scenario entry (``"observer"`` gives the keys
        ``[controllers.observer] l1 = ...``; ``""`` the keys of the entry itself). The tuner
        builds its search space from these records, so a subclass inherits its parent's space
        and a wrapper returns the records of the controller it wraps.

        Returns:
            By default one record, the ``params`` attribute (the convention of every
            baseline), with its fields at the entry's top level; ``()`` when the controller
            has no ``params`` and does not override this method (no gains to tune).
        """
        params = getattr(self, "params", None)
        return () if params is None else (("", params),)

    @abstractmethod
    def reset(self) -> None:
        """Return to the initial internal state (observer states, adaptive gains...)."""

    @abstractmethod
    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """Compute the joint torque command for this control period.

        Args:
            measurement: measured state at time ``measurement.t``.
            reference: desired motion at the same instant.
            model: the nominal model (g(x), h(x)).

        Returns:
            Torque command, shape (nv,) [N·m].
        """


# --------------------------------------------------------------------------------------------
# The io array of a compiled law


#: The io array's two scalars, before its fields: the time t [s], and 1.0 when q̈_meas holds
#: a measured acceleration (else 0.0).
IO_TIME, IO_HAS_ACCELERATION = 0, 1


@jit
def io_offsets(nv):
    """Where each field of an io array starts: (q, q̇, y_des, ẏ_des, ÿ_des, g, τ_applied,
    q̈_meas, h, h⁻¹, τ, s, D̂a, Θ̃1), after the scalars `IO_TIME` and
    `IO_HAS_ACCELERATION`; h and h⁻¹ are nv × nv, row by row."""
    q = IO_HAS_ACCELERATION + 1
    h = q + 8 * nv
    tau = h + 2 * nv * nv
    return (q, q + nv, q + 2 * nv, q + 3 * nv, q + 4 * nv, q + 5 * nv, q + 6 * nv, q + 7 * nv,
            h, h + nv * nv, tau, tau + nv, tau + 2 * nv, tau + 3 * nv)  # fmt: skip


#: Names of the fields of `io_offsets`, in its order: ``io_offsets(nv)[IO_G]`` is where g
#: starts.
(IO_Q, IO_V, IO_Q_DES, IO_V_DES, IO_A_DES, IO_G, IO_TAU_APPLIED, IO_A_MEAS, IO_H, IO_H_INV,
 IO_TAU, IO_S, IO_D_HAT, IO_OBS_ERROR) = range(14)  # fmt: skip


@jit
def has_acceleration(io):
    """Whether q̈_meas of an io array holds a measured acceleration (its slot
    ``IO_HAS_ACCELERATION`` is 1.0; 0.0 when there is none)."""
    return io[IO_HAS_ACCELERATION] != 0.0


@jit
def io_inputs(io, nv):
    """Views (q, q̇, y_des, ẏ_des, ÿ_des, g, h, h⁻¹, τ_applied, q̈_meas) of an io array."""
    o = io_offsets(nv)
    m = nv * nv
    return (io[o[IO_Q] : o[IO_Q] + nv], io[o[IO_V] : o[IO_V] + nv],
            io[o[IO_Q_DES] : o[IO_Q_DES] + nv], io[o[IO_V_DES] : o[IO_V_DES] + nv],
            io[o[IO_A_DES] : o[IO_A_DES] + nv], io[o[IO_G] : o[IO_G] + nv],
            io[o[IO_H] : o[IO_H] + m].reshape((nv, nv)),
            io[o[IO_H_INV] : o[IO_H_INV] + m].reshape((nv, nv)),
            io[o[IO_TAU_APPLIED] : o[IO_TAU_APPLIED] + nv],
            io[o[IO_A_MEAS] : o[IO_A_MEAS] + nv])  # fmt: skip


@jit
def io_outputs(io, nv):
    """Views (τ, s, D̂a, Θ̃1) of an io array: what a law writes."""
    o = io_offsets(nv)
    return (io[o[IO_TAU] : o[IO_TAU] + nv], io[o[IO_S] : o[IO_S] + nv],
            io[o[IO_D_HAT] : o[IO_D_HAT] + nv],
            io[o[IO_OBS_ERROR] : o[IO_OBS_ERROR] + nv])  # fmt: skip


@jit
def torque(h_inv, accel, sign, tau):
    """τ = sign · h(x)⁻¹ · accel for every joint [N·m] (Eq. 20 is sign = −1): a plain loop, no
    BLAS, so the same result on every CPU."""
    n = accel.size
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc += h_inv[i, j] * accel[j]
        tau[i] = sign * acc


@jit
def no_observer(d_hat, obs_error):
    """Log D̂a and Θ̃1 as NaN: the law has no disturbance observer."""
    for i in range(d_hat.size):
        d_hat[i] = np.nan
        obs_error[i] = np.nan


class IOBuffer:
    """A law's io array and named NumPy views of it (see the module docstring).

    Args:
        nv: number of joints.
        array: an existing float64 array of `size` elements to view (default: a new one).
    """

    def __init__(self, nv: int, array: FloatArray | None = None) -> None:
        self.nv = nv
        self.array = np.zeros(self.size(nv)) if array is None else array
        a, n = self.array, nv
        o = io_offsets.py_func(n)
        (self.q, self.v, self.q_des, self.v_des, self.a_des, self.g, self.tau_applied,
         self.a_meas) = (a[o[i] : o[i] + n] for i in range(8))  # fmt: skip
        self.h = a[o[8] : o[8] + n * n].reshape(n, n)
        self.h_inv = a[o[9] : o[9] + n * n].reshape(n, n)
        self.tau, self.s, self.d_hat, self.obs_error = (a[o[i] : o[i] + n] for i in range(10, 14))

    @property
    def t(self) -> float:
        """The time of the inputs [s]."""
        return float(self.array[IO_TIME])

    @staticmethod
    def size(nv: int) -> int:
        """Number of float64 elements of the io array for ``nv`` joints."""
        return io_offsets.py_func(nv)[IO_OBS_ERROR] + nv

    def load(self, measurement: Measurement, reference: ReferenceSample, model: ControlModel):
        """Fill the inputs from one control instant; the nominal terms come from ``model``."""
        terms = model.terms(self.q_view(measurement.q), self.v_view(measurement.v))
        self.array[IO_TIME] = float(measurement.t)
        self.q_des[:] = reference.q
        self.v_des[:] = reference.v
        self.a_des[:] = reference.a
        self.g[:] = terms.g
        self.h[:] = np.asarray(terms.h, dtype=float).reshape(self.nv, self.nv)
        self.h_inv[:] = np.asarray(terms.h_inv, dtype=float).reshape(self.nv, self.nv)
        self.tau_applied[:] = measurement.tau_applied
        if measurement.a is None:
            self.array[IO_HAS_ACCELERATION] = 0.0
            self.a_meas[:] = np.nan
        else:
            self.array[IO_HAS_ACCELERATION] = 1.0
            self.a_meas[:] = measurement.a

    def q_view(self, q: object) -> FloatArray:
        """Store the measured q [rad] (shape-checked) and return its view."""
        self.q[:] = _joint_vector("measurement q", q, self.nv)
        return self.q

    def v_view(self, v: object) -> FloatArray:
        """Store the measured q̇ [rad/s] (shape-checked) and return its view."""
        self.v[:] = _joint_vector("measurement v", v, self.nv)
        return self.v


def _joint_vector(name: str, x: object, nv: int) -> FloatArray:
    arr = np.asarray(x, dtype=float)
    if arr.shape != (nv,):
        if arr.size == nv and arr.ndim <= 1:
            return arr.reshape(nv)
        raise StateError(f"{name} must have shape ({nv},), got {arr.shape}")
    return arr


class CompiledController(Controller):
    """A controller whose law is one compiled function (see the module docstring).

    Subclasses set `law`, build `law_params` (a structured array of shape (nv,),
    or a tuple (options, gains): see the module docstring) and `law_state` in
    ``__init__``, and write [`reset`][ftsmc_pin.controllers.base.Controller.reset].

    Attributes:
        law_params: the parameters as the law reads them.
        law_state: the law's internal state.
    """

    #: The compiled law ``law(params, state, io) -> int``.
    law: ClassVar[Callable[..., int]]
    #: Messages of the law's non-zero return codes.
    errors: ClassVar[dict[int, str]] = {}

    def __init__(self, nv: int, dt: float, *, name: str | None = None) -> None:
        super().__init__(nv, dt, name=name)
        self.io = IOBuffer(self.nv)
        self.law_params: np.ndarray
        self.law_state: FloatArray

    def update(
        self, measurement: Measurement, reference: ReferenceSample, model: ControlModel
    ) -> FloatArray:
        """Torque command of the compiled law at this control instant [N·m]."""
        io = self.io
        io.load(measurement, reference, model)
        code = type(self).law(self.law_params, self.law_state, io.array)
        if code:
            raise StateError(self.error_message(code))
        self.signals.s = io.s.copy()
        self.signals.d_hat = io.d_hat.copy()
        self.signals.obs_error = io.obs_error.copy()
        return io.tau.copy()

    def error_message(self, code: int) -> str:
        """What a non-zero return code of the law means."""
        return self.errors.get(int(code), f"the control law returned error code {code}")

    def runs_compiled(self) -> bool:
        """Whether the simulator may call `law` directly: ``update`` is the one of this
        class (a subclass that overrides ``update`` in Python runs through it instead)."""
        return type(self).update is CompiledController.update


class StatelessLaw(CompiledController):
    """A compiled law without internal state, whose gains are one parameter dataclass.

    Subclasses set `law`, `params_type` (its defaults are the default gains) and
    `dtype` (the record the law reads; its fields are read from the parameters by
    [`record_fields`][ftsmc_pin.controllers.base.StatelessLaw.record_fields]).

    Args:
        nv: number of controlled joints.
        dt: control period [s] (the law is static; dt is kept for the common interface).
        params: gains; ``params_type()`` by default.
        name: the instance's name (see [`Controller`][ftsmc_pin.controllers.base.Controller]).
    """

    params_type: ClassVar[type]
    dtype: ClassVar[np.dtype]

    def __init__(
        self, nv: int, dt: float, params: Any | None = None, *, name: str | None = None
    ) -> None:
        super().__init__(nv, dt, name=name)
        self.params = params if params is not None else self.params_type()
        self.law_params = record(self.dtype, self.nv, **self.record_fields())
        self.law_state = np.zeros(0)

    def record_fields(self) -> dict[str, Any]:
        """The values of the record's fields (default: the parameters' fields of that name)."""
        return {name: getattr(self.params, name) for name in self.dtype.names}

    def reset(self) -> None:
        """No internal state: only clears the logged signals."""
        self.signals.s[:] = np.nan


def record(dtype: np.dtype, nv: int, **fields: Any) -> np.ndarray:
    """A structured array of ``nv`` records of ``dtype`` with the given fields (each a scalar
    or one value per joint); every field of the dtype must be given."""
    missing = set(dtype.names or ()) - set(fields)
    if missing:
        raise InvalidParameter("record", sorted(missing), "fields missing from the gains")
    out = np.zeros(nv, dtype=dtype)
    for name, value in fields.items():
        out[name] = broadcast(name, value, nv)
    return out


def float_dtype(*names: str) -> np.dtype:
    """A structured dtype of float64 fields (one module-level object per law: numba types a
    call by its dtype, and an equal but new dtype object costs a lookup every call)."""
    return np.dtype([(name, np.float64) for name in names])


#: Bytes of one element of a law's state array (float64).
WORD = np.dtype(np.float64).itemsize


def word_dtype(fields: list[tuple[str, Any]]) -> np.dtype:
    """An aligned record dtype padded to a whole number of float64 words, so that records of
    it can live in a law's float64 state array as a named view (``state[a:b].view(dtype)``,
    in compiled code too). A law's state stays one float64 array, the cheapest argument for
    numba to dispatch on, and the law reads it by name."""
    d = np.dtype(fields, align=True)
    return np.dtype({
        "names": list(d.names), "formats": [d.fields[n][0] for n in d.names],
        "offsets": [d.fields[n][1] for n in d.names], "itemsize": -(-d.itemsize // WORD) * WORD,
    })  # fmt: skip


def words(dtype: np.dtype) -> int:
    """Number of float64 words one record of ``dtype`` (a `word_dtype`) takes."""
    return dtype.itemsize // WORD


def per_joint(fn: Callable[..., float], params: np.ndarray, *values: ArrayLike) -> FloatArray:
    """``fn(x_i, ..., params[i])`` for every joint i, from Python: a compiled one-joint piece
    of a law applied to arrays of shape (nv,) (scalars are broadcast)."""
    nv = params.size
    arrays = [np.broadcast_to(np.asarray(x, dtype=float), (nv,)) for x in values]
    return np.array([fn(*(float(a[i]) for a in arrays), params[i]) for i in range(nv)])
