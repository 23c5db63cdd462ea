"""The typed result of one closed-loop run, saved as one ``.npz`` per controller.

Metrics, plots and the viewer read a [`Result`][ftsmc_pin.result.Result], never the simulator's
internals, so a
saved run can be re-plotted or re-animated later.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from .errors import StateError
from .interfaces import FloatArray

#: Names of the per-sample arrays, each of shape (N,) for ``t`` and (N, nv) otherwise.
ARRAY_FIELDS = (
    "t",
    "q",
    "v",
    "q_des",
    "v_des",
    "a_des",
    "tau",
    "tau_cmd",
    "tau_d",
    "a",
    "s",
    "d_hat",
    "d_true",
    "obs_error",
    "q_meas",
)

#: Fields of `ARRAY_FIELDS` that a result may lack (a file saved before they existed,
#: a result built by hand): they are then all NaN.
OPTIONAL_FIELDS = ("q_meas",)


@dataclass(frozen=True)
class RunInfo:
    """The typed facts of one run, read from `Result.meta` (see
    [`Result.info`][ftsmc_pin.result.Result.info]).

    A fact the run did not record (an older file, a plain Python plant) has its default.

    Attributes:
        controller_label: legend label of the controller.
        duration: requested simulated time [s] (the run may have stopped earlier).
        t_obs: switching time of Eq. 19 [s] (FTSMC only).
        t_bound: settling-time bound the controller proves [s], if it states one.
        torque_limit: symmetric torque limit per joint [N·m], None if unlimited.
        substeps: RK4 substeps of the plant per control period.
        noise_q, noise_v: standard deviations of the measurement noise [rad], [rad/s].
        accelerometer: whether the controller measured the acceleration.
        delay_periods: control periods between a measurement and its command reaching the
            plant (0: none).
        encoder_resolution: the encoder's count [rad or m], one value or one per joint; None:
            exact positions.
        actuator_time_constant: the actuator lag's T [s], one value or one per joint; None:
            none.
        log_every: every how many periods a sample was recorded.
        compiled_law: whether the simulator called the compiled law directly.
        compile_seconds: time spent compiling or loading compiled code in this run [s].
        input_gain_floor: the b of Assumption 1 that was monitored (pendulum), if any.
        assumption1_violation_times: times where |h(x)| < b [s], None if not monitored.
        kind: ``"robot"`` or ``"pendulum"`` (runs from a scenario).
        robot: the robot's name (robot runs from a scenario).
        scenario_path: the scenario file the run came from.
        initial_condition: the label of an extra initial condition, if the run is one.
        plant_engine: what computed the plant's dynamics: ``"pinocchio"``, ``"mujoco"``,
            ``"analytic"`` (the pendulum) or a user plant's class name.
        plant_integrator: what integrated it: ``"rk4"`` (the simulator's, ``substeps`` steps
            per period) or the plant's own (e.g. ``"mj_step implicitfast (...)"``).
        plant_note: one line saying what the plant is against the controller's model (which
            perturbation, or that the robot declares none and the plant is the model).
    """

    controller_label: str = ""
    duration: float | None = None
    t_obs: float | None = None
    t_bound: float | None = None
    torque_limit: tuple[float, ...] | None = None
    substeps: int = 1
    noise_q: float = 0.0
    noise_v: float = 0.0
    accelerometer: bool = False
    delay_periods: int = 0
    encoder_resolution: float | tuple[float, ...] | None = None
    actuator_time_constant: float | tuple[float, ...] | None = None
    log_every: int = 1
    compiled_law: bool = False
    compile_seconds: float = 0.0
    input_gain_floor: float | None = None
    assumption1_violation_times: tuple[float, ...] | None = None
    kind: str | None = None
    robot: str | None = None
    scenario_path: str | None = None
    initial_condition: str | None = None
    plant_engine: str | None = None
    plant_integrator: str | None = None
    plant_note: str | None = None

    @classmethod
    def from_meta(cls, meta: dict) -> RunInfo:
        """The typed view of a ``meta`` dict (unknown keys are ignored, missing ones default)."""
        known = {f.name: f for f in fields(cls)}
        values = {}
        for key, value in meta.items():
            if key not in known or value is None:
                continue
            if key in ("torque_limit", "assumption1_violation_times"):
                # a saved file holds null for an infinite limit (strict JSON)
                value = tuple(np.inf if x is None else float(x) for x in np.ravel(value))
            elif isinstance(value, list):  # a tuple saved as JSON
                value = tuple(value)
            values[key] = value
        return cls(**values)


@dataclass
class Result:
    """Logged signals of one run, sampled at every control instant.

    Attributes:
        t: sample times [s], shape (N,).
        q, v: true joint positions [rad] and velocities [rad/s] of the plant, (N, nv).
        q_des, v_des, a_des: reference y_des, ẏ_des, ÿ_des, (N, nv).
        tau: torque applied to the plant at the sample instant [N·m], (N, nv): the command
            after saturation, delay and actuator lag.
        tau_cmd: torque commanded by the controller (the law's output, before saturation)
            [N·m], (N, nv).
        tau_d: external disturbance torque τ_d(t) [N·m], (N, nv).
        a: true joint acceleration q̈ at the sample instant [rad/s²], (N, nv).
        s: sliding variable (NaN for controllers without one), (N, nv).
        d_hat: observer estimate D̂a [rad/s²] (NaN without an observer), (N, nv).
        d_true: exact lumped disturbance D_a = q̈ − g(x) − h(x)τ [rad/s²], (N, nv).
        obs_error: observer error Θ̃1 [rad/s] (NaN without an observer), (N, nv).
        q_meas: the joint positions the controller received [rad], (N, nv): q plus the
            measurement noise, rounded to the encoder's counts (NaN where not recorded).
        controller: controller name.
        scenario: scenario name.
        joint_names: names of the controlled joints.
        dt: control period [s].
        status: ``"completed"``, ``"diverged"`` or ``"interrupted"``.
        message: why a run stopped early (empty when completed).
        wall_time: wall-clock time of the simulation [s].
        meta: free-form JSON-serializable facts about the run (robot source, options...).
    """

    t: FloatArray
    q: FloatArray
    v: FloatArray
    q_des: FloatArray
    v_des: FloatArray
    a_des: FloatArray
    tau: FloatArray
    tau_cmd: FloatArray
    tau_d: FloatArray
    a: FloatArray
    s: FloatArray
    d_hat: FloatArray
    d_true: FloatArray
    obs_error: FloatArray
    q_meas: FloatArray | None = None
    controller: str = ""
    scenario: str = ""
    joint_names: tuple[str, ...] = ()
    dt: float = 0.0
    status: str = "completed"
    message: str = ""
    wall_time: float = 0.0
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        if self.q_meas is None:
            self.q_meas = np.full(np.shape(self.q), np.nan)
        for name in ARRAY_FIELDS[1:]:
            arr = getattr(self, name)
            if arr.ndim != 2 or arr.shape[0] != n:
                raise StateError(f"Result.{name} must have shape (N={n}, nv), got {arr.shape}")

    @property
    def info(self) -> RunInfo:
        """The run's facts as a typed record (read from `meta`)."""
        return RunInfo.from_meta(self.meta)

    @property
    def nv(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def n_samples(self) -> int:
        """Number of logged control instants."""
        return int(len(self.t))

    @property
    def error(self) -> FloatArray:
        """Tracking error Ξ1 = y − y_des [rad], (N, nv)."""
        return self.q - self.q_des

    @property
    def error_rate(self) -> FloatArray:
        """Tracking error rate Ξ2 = ẏ − ẏ_des [rad/s], (N, nv)."""
        return self.v - self.v_des

    @property
    def completed(self) -> bool:
        """Whether the run reached its final time."""
        return self.status == "completed"

    def save(self, path: str | Path) -> Path:
        """Write the result to ``path`` (``.npz``) atomically; returns the path written.

        The file is written under a temporary name in the same folder and renamed into place,
        so a reader (or an interrupted or concurrent run) never sees a partial file.

        Raises:
            OutputError: the file cannot be written (disk full, read-only folder); no partial
                file is left.
        """
        from .outputs import atomic_write, output_error

        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise output_error(exc, path.parent) from None
        header = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ARRAY_FIELDS}
        header["joint_names"] = list(self.joint_names)
        arrays = {name: getattr(self, name) for name in ARRAY_FIELDS}
        from .outputs import strict_json  # strict JSON (NaN -> null)

        text = np.array(strict_json(header))
        return atomic_write(path, lambda f: np.savez_compressed(f, header=text, **arrays))

    @classmethod
    def load(cls, path: str | Path) -> Result:
        """Read a result written by [`save`][ftsmc_pin.result.Result.save]."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"result file {path} does not exist")
        with np.load(path, allow_pickle=False) as data:
            header = json.loads(str(data["header"]))
            arrays = {
                name: np.array(data[name])
                for name in ARRAY_FIELDS
                if name in data.files or name not in OPTIONAL_FIELDS
            }
        header["joint_names"] = tuple(header.get("joint_names", ()))
        return cls(**arrays, **header)
