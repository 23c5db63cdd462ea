"""The one layout table of the simulator's compiled period.

The kernel ([`ftsmc_pin.simulate.kernel`][ftsmc_pin.simulate.kernel]) works on two arrays:
``iv`` (int64: the run's sizes and counters, where each buffer starts, where each logged
column comes from, the switches, and the Pinocchio configuration's index tables) and the
float workspace ``ws`` (every buffer of the run one after the other, the scalars among them).
The switches are booleans: ``sw = switches(iv)`` is a bool view of their slots. Every slot has
a name from the tables below: the kernel reads ``iv[I.NV]``, ``sw[F.NOISY]``,
``ws[iv[I.AT_Q] + j]``, ``ws[iv[I.AT_SCALARS] + W.DT]``; Python reads and writes the same
slots by name through [`State`][ftsmc_pin.simulate.layout.State]. So

* a size, counter, switch or scalar is one row of [`FIELDS`][ftsmc_pin.simulate.layout.FIELDS],
* a buffer is one row of [`BUFFERS`][ftsmc_pin.simulate.layout.BUFFERS] (its size as a
  function of the run's [`Dims`][ftsmc_pin.simulate.layout.Dims]),
* a logged field is one row of [`LOGGED`][ftsmc_pin.simulate.layout.LOGGED] (the field of
  [`Result`][ftsmc_pin.result.Result] and the buffer it is copied from each period).

The names are folded into namespaces of slot numbers (`I`, `F`, `W`), which numba reads as
constants and the cache key of each compiled function includes. Plain arrays cost the
least per call from Python (a structured record, or one more argument, costs more per call,
and the loop calls the kernel six times a period; docs/speed.md has the measurements).
[`LAYOUT_ID`][ftsmc_pin.simulate.layout.LAYOUT_ID] fingerprints the tables; the kernel reads
it, so that an edit of a table changes the kernel's cache key, and checks that ``iv`` was
laid out by the same tables.
"""

from __future__ import annotations

import sys
import types
import zlib
from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from .._jit import jit
from ..controllers.base import (
    IO_A_DES,
    IO_D_HAT,
    IO_OBS_ERROR,
    IO_Q,
    IO_Q_DES,
    IO_S,
    IO_V_DES,
    IOBuffer,
    io_offsets,
)
from ..result import ARRAY_FIELDS

_B, _I, _F = bool, int, float

#: The run's named slots: (name, kind, meaning); ``int`` in ``iv``, ``bool`` in ``sw``, ``float``
#: in the workspace's ``scalars``. Sizes, switches and scalars are set once by the loop;
#: counters change as the period runs.
FIELDS: tuple[tuple[str, type, str], ...] = (
    # sizes
    ("nv", _I, "joints"),
    ("nq", _I, "Pinocchio configuration size"),
    ("n", _I, "control periods of the run"),
    ("sub", _I, "RK4 steps per period"),
    ("width", _I, "τ_d samples per period: HALVES·sub + 1 half-steps, both ends"),
    ("chunk", _I, "periods sampled ahead (reference, τ_d, noise)"),
    ("rows", _I, "rows of the log"),
    ("log_every", _I, "log every this many periods"),
    ("progress_every", _I, "report progress every this many periods"),
    ("delay", _I, "periods between a measurement and its command reaching the plant"),
    ("n_simple", _I, "joints copied into the Pinocchio configuration"),
    ("n_cont", _I, "continuous joints, (cos, sin) in the configuration"),
    ("logged", _I, "logged columns: len(LOGGED), a run-time count (see kernel._write_row)"),
    # switches
    ("noisy", _B, "measurement noise"),
    ("encoder", _B, "positions quantized to encoder counts"),
    ("exact", _B, "the controller measures the true state (no noise, no encoder)"),
    ("accelerometer", _B, "the controller reads the last period's true q̈"),
    ("limited", _B, "the command is saturated"),
    ("lag", _B, "a first-order actuator lag"),
    ("gain_check", _B, "Python checks h(x) against Assumption 1 each period"),
    ("friction", _B, "the kernel adds the plant's friction (the plant declared it)"),
    ("pin_plant", _B, "the plant's q̈ is pin.aba on the Pinocchio configuration"),
    ("pin_terms", _B, "the model's terms are Pinocchio's, on the same configuration"),
    ("stepping", _B, "the plant advances itself over a period (mj_step)"),
    ("stream", _B, "keep the recent rows for the streamed metrics"),
    # scalars
    ("dt", _F, "control period [s]"),
    ("h", _F, "RK4 step [s]"),
    ("blowup", _F, "bound of |q|, |q̇| [rad, rad/s]"),
    ("smoothing", _F, "ε of the Coulomb friction's tanh [rad/s]"),
    # counters
    ("k", _I, "current period"),
    ("phase", _I, "phase of the state machine"),
    ("stage", _I, "RK4 stage (4: the plant advanced itself)"),
    ("substep", _I, "RK4 step within the period"),
    ("row", _I, "next row of the log"),
    ("chunk0", _I, "first period of the sampled chunk"),
    ("recent_rows", _I, "rows in the recent table"),
    ("recent_k0", _I, "period of the first recent row"),
    ("status", _I, "final status"),
    ("status_k", _I, "period the status refers to"),
    ("layout", _I, "the LAYOUT_ID of the tables that laid out iv"),
)


_SCALAR_NAMES = tuple(name for name, kind, _ in FIELDS if kind is float)

#: Stages of an RK4 step; half-steps of a step (the stages' times are t, t + h/2, t + h).
STAGES, HALVES = 4, 2
#: Rows sampled per period: the reference (y_des, ẏ_des, ÿ_des) and the noise (q, q̇).
REFERENCE_ROWS, NOISE_ROWS = 3, 2


class Dims(NamedTuple):
    """The dimensions that size a run's buffers."""

    nv: int
    nq: int
    chunk: int
    width: int  # τ_d samples per period (the "width" slot)
    rows: int
    delay: int
    stats: int  # floats of the streamed metrics' block (0 when not streamed)
    recent: int  # rows of the recent table (0 when not streamed)


#: The buffers of the workspace, in order: (name, size). Buffer q starts at ``ws[iv[I.AT_Q]]``.
BUFFERS: tuple[tuple[str, Callable[[Dims], int]], ...] = (
    ("io", lambda d: IOBuffer.size(d.nv)),  # the law's inputs and outputs
    ("q", lambda d: d.nv),  # true state [rad, rad/s]
    ("v", lambda d: d.nv),
    ("qs", lambda d: d.nv),  # state of an RK4 stage
    ("vs", lambda d: d.nv),
    ("q_req", lambda d: max(d.nq, d.nv)),  # a request: configuration, velocity, torque
    ("v_req", lambda d: d.nv),
    ("u_req", lambda d: d.nv),
    ("acc", lambda d: STAGES * d.nv),  # q̈ of the RK4 stages [rad/s²]
    ("a_prev", lambda d: d.nv),  # the accelerometer's reading
    ("tau", lambda d: d.nv),  # torque applied at t_k [N·m]
    ("tau_mean", lambda d: d.nv),  # mean applied torque over the last period
    ("tau_cmd", lambda d: d.nv),  # the law's output
    ("target", lambda d: d.nv),  # the command the actuator follows this period
    ("pending", lambda d: (d.delay + 1) * d.nv),  # saturated commands not yet applied
    ("tau_d", lambda d: d.nv),  # τ_d(t_k)
    ("u_at", lambda d: d.width * d.nv),  # applied + τ_d at the period's half-steps
    ("d_true", lambda d: d.nv),  # D_a at t_k
    ("counts", lambda d: d.nv),  # the last quantized positions
    ("limit", lambda d: d.nv),
    ("viscous", lambda d: d.nv),
    ("coulomb", lambda d: d.nv),
    ("resolution", lambda d: d.nv),
    ("time_constant", lambda d: d.nv),
    ("true_g", lambda d: d.nv),  # nominal terms at the true state
    ("true_h", lambda d: d.nv * d.nv),
    ("ref", lambda d: d.chunk * REFERENCE_ROWS * d.nv),  # sampled chunk: reference, τ_d, noise
    ("td", lambda d: d.chunk * d.width * d.nv),
    ("noise", lambda d: d.chunk * NOISE_ROWS * d.nv),
    ("scalars", lambda d: len(_SCALAR_NAMES)),
    ("log_t", lambda d: d.rows),  # the log (not zeroed: it is written before it is read)
    ("log", lambda d: len(LOGGED) * d.rows * d.nv),
    ("stats", lambda d: d.stats),
    ("recent_t", lambda d: d.recent),
    ("recent", lambda d: len(LOGGED) * d.recent * d.nv),
)

#: Buffers up to this one are zeroed when a run starts.
FIRST_UNZEROED = "log_t"

#: The logged fields, in the order of [`ARRAY_FIELDS`][ftsmc_pin.result.ARRAY_FIELDS] after t:
#: (field, buffer it is copied from, io field within that buffer or None).
LOGGED: tuple[tuple[str, str, int | None], ...] = (
    ("q", "q", None),
    ("v", "v", None),
    ("q_des", "io", IO_Q_DES),
    ("v_des", "io", IO_V_DES),
    ("a_des", "io", IO_A_DES),
    ("tau", "tau", None),
    ("tau_cmd", "tau_cmd", None),
    ("tau_d", "tau_d", None),
    ("a", "acc", None),  # the first stage's q̈: at t_k
    ("s", "io", IO_S),
    ("d_hat", "io", IO_D_HAT),
    ("d_true", "d_true", None),
    ("obs_error", "io", IO_OBS_ERROR),
    ("q_meas", "io", IO_Q),  # the position the controller received
)
assert tuple(row[0] for row in LOGGED) == ARRAY_FIELDS[1:], "LOGGED follows ARRAY_FIELDS"

#: Where a logged column is: ``LOG_COLUMN["tau"]`` is its index in the log.
LOG_COLUMN = {name: i for i, (name, _, _) in enumerate(LOGGED)}


def _slots(name: str, names: list[str], doc: str) -> types.ModuleType:
    """A namespace of consecutive slot numbers (``I.NV == 0``...). A module, not an
    ``IntEnum``: numba freezes a module's int attributes into compiled code as it does an
    enum's, and the cache key of a compiled function ([`ftsmc_pin._jit`][ftsmc_pin._jit]) holds
    the value of each module attribute it reads, so that a changed table recompiles every
    function that reads a moved slot."""
    namespace = types.ModuleType(f"{__name__}.{name}", doc)
    for number, slot in enumerate(names):
        setattr(namespace, slot, number)
    namespace.NAMES = tuple(names)  # type: ignore[attr-defined]
    sys.modules[namespace.__name__] = namespace
    return namespace


#: The names of each kind of slot.
_INTS = tuple(name for name, kind, _ in FIELDS if kind is int)
_FLAGS = tuple(name for name, kind, _ in FIELDS if kind is bool)
#: Slots of ``iv``: the int fields, ``AT_<buffer>`` for each buffer, ``LOG_FROM`` (one per
#: logged column, in order), then the switches and the configuration's index tables.
I = _slots(
    "I",
    [n.upper() for n in _INTS] + ["AT_" + name.upper() for name, _ in BUFFERS] + ["LOG_FROM"],
    "Slots of iv: the int fields, AT_<buffer>, then LOG_FROM (one per logged column).",
)
#: Slots of the switches (in ``sw``, a bool view of these ``iv`` slots).
F = _slots("F", [n.upper() for n in _FLAGS], "Slots of the switches.")
#: Where the switches' slots start in ``iv`` (after the logged columns' sources), and how many.
I_SWITCHES = I.LOG_FROM + len(LOGGED)
SWITCH_SLOTS = -(-len(_FLAGS) // np.dtype(np.int64).itemsize)
#: Where the configuration's index tables start in ``iv``.
I_TABLES = I_SWITCHES + SWITCH_SLOTS
#: Slots of the ``scalars`` buffer of ``ws``.
W = _slots("W", [n.upper() for n in _SCALAR_NAMES], "Slots of the scalars buffer.")


@jit
def switches(iv):
    """The run's switches: a bool view of their slots of ``iv`` (``switches(iv)[F.NOISY]``)."""
    return iv[I_SWITCHES : I_SWITCHES + SWITCH_SLOTS].view(np.bool_)


#: The tables' fingerprint (see the module docstring).
LAYOUT_ID = zlib.crc32(repr((FIELDS, [name for name, _ in BUFFERS], LOGGED)).encode()) & 0x7FFFFFFF


class State:
    """The run's slots by name, over the arrays the kernel reads: ``state["k"]``,
    ``state["noisy"] = True``, ``state.at("q")`` (where buffer q starts in ``ws``)."""

    def __init__(self, dims: Dims, tables: tuple[np.ndarray, ...]) -> None:
        self.iv = np.zeros(I_TABLES + sum(t.size for t in tables), dtype=np.int64)
        self.sw = self.iv[I_SWITCHES : I_SWITCHES + SWITCH_SLOTS].view(np.bool_)
        size = 0
        for name, size_of in BUFFERS:
            self.iv[getattr(I, "AT_" + name.upper())] = size
            size += int(size_of(dims))
        self.ws = np.empty(size)
        self.ws[: self.at(FIRST_UNZEROED)] = 0.0
        io = io_offsets.py_func(dims.nv)
        for column, (_, buffer, field) in enumerate(LOGGED):
            self.iv[I.LOG_FROM + column] = self.at(buffer) + (0 if field is None else io[field])
        if tables:
            self.iv[I_TABLES:] = np.concatenate(tables)
        self.iv[I.LOGGED] = len(LOGGED)
        self.iv[I.LAYOUT] = LAYOUT_ID

    def at(self, buffer: str) -> int:
        """Where ``buffer`` starts in ``ws``."""
        return int(self.iv[getattr(I, "AT_" + buffer.upper())])

    def view(self, buffer: str, size: int) -> np.ndarray:
        """The first ``size`` floats of ``buffer``."""
        start = self.at(buffer)
        return self.ws[start : start + size]

    def __getitem__(self, name: str) -> int | bool | float:
        key = name.upper()
        if key in F.NAMES:
            return bool(self.sw[getattr(F, key)])
        if key in W.NAMES:
            return float(self.ws[self.at("scalars") + getattr(W, key)])
        return int(self.iv[getattr(I, key)])

    def __setitem__(self, name: str, value: object) -> None:
        key = name.upper()
        if key in F.NAMES:
            self.sw[getattr(F, key)] = bool(value)
        elif key in W.NAMES:
            self.ws[self.at("scalars") + getattr(W, key)] = float(value)  # type: ignore[arg-type]
        else:
            self.iv[getattr(I, key)] = int(value)  # type: ignore[call-overload]
