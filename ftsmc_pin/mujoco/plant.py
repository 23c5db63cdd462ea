"""The true plant on MuJoCo: a [`Plant`][ftsmc_pin.interfaces.Plant] whose q̈ is MuJoCo's
(``mj_forward``), integrated by the simulator's RK4 or advancing itself with ``mj_step``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from .._jit import jit
from ..errors import InvalidParameter, PerturbationError, ScenarioError, StateError
from ..friction import add_friction
from ..functions import smooth_sign
from ..interfaces import FastPath, FloatArray, uses_own
from ..robot.perturbation import Perturbation
from .model import BuiltModel, build_model
from .options import MujocoOptions
from .perturb import perturb

if TYPE_CHECKING:
    from ..robot import Robot

_INTEGRATOR = {
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "euler": mujoco.mjtIntegrator.mjINT_EULER,
    "mj_rk4": mujoco.mjtIntegrator.mjINT_RK4,
}
_D = mujoco.mjtDisableBit
#: What the RK4 mode turns off: every constraint (contacts, joint limits, equalities,
#: frictionloss), the actuators (torques enter as qfrc_applied) and the sensors.
_PURE_DYNAMICS = int(
    _D.mjDSBL_CONSTRAINT | _D.mjDSBL_CONTACT | _D.mjDSBL_ACTUATION | _D.mjDSBL_SENSOR
)
#: MuJoCo resets the state on a NaN; the simulator must see the NaN to stop the run instead.
_NO_RESET = int(_D.mjDSBL_AUTORESET)


@jit
def _load(q, v, tau, coulomb, smoothing, qpos, qvel, force):
    """qpos = q, qvel = v, force = τ − coulomb·tanh(q̇/ε) (ε = ``smoothing``; the law of
    `ftsmc_pin.friction.add_friction` with no viscous term, which MuJoCo's dof_damping
    holds); False if an input is not finite."""
    finite = True
    for i in range(q.size):
        qpos[i] = q[i]
        qvel[i] = v[i]
        force[i] = tau[i] - coulomb[i] * smooth_sign(v[i], smoothing)
        if not (np.isfinite(q[i]) and np.isfinite(v[i]) and np.isfinite(tau[i])):
            finite = False
    return finite


def actuator_limits(model: mujoco.MjModel, dof: np.ndarray) -> FloatArray:
    """Largest symmetric torque per controlled joint that the MJCF's actuators and joint
    ``actuatorfrcrange`` allow [N·m or N]; inf where nothing limits it.

    A joint-transmission actuator of gear g with ``forcerange`` [lo, hi] gives |g|·min(|lo|, |hi|);
    a motor (fixed gain k, no bias) with ``ctrlrange`` [lo, hi] gives |g·k|·min(|lo|, |hi|);
    several actuators on one joint add up.
    """
    limit = np.full(dof.size, np.inf)
    joint_of_dof = {int(model.dof_jntid[d]): i for i, d in enumerate(dof)}
    per_joint: dict[int, float] = {}
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        jid = int(model.actuator_trnid[a, 0])
        if jid not in joint_of_dof:
            continue
        gear = abs(float(model.actuator_gear[a, 0]))
        best = np.inf
        if model.actuator_forcelimited[a]:
            best = gear * float(np.min(np.abs(model.actuator_forcerange[a])))
        motor = int(model.actuator_gaintype[a]) == int(mujoco.mjtGain.mjGAIN_FIXED) and int(
            model.actuator_biastype[a]
        ) == int(mujoco.mjtBias.mjBIAS_NONE)
        if model.actuator_ctrllimited[a] and motor:
            gain = abs(float(model.actuator_gainprm[a, 0]))
            best = min(best, gear * gain * float(np.min(np.abs(model.actuator_ctrlrange[a]))))
        per_joint[jid] = per_joint.get(jid, 0.0) + best
    for jid, i in joint_of_dof.items():
        if jid in per_joint:
            limit[i] = per_joint[jid]
        if model.jnt_actfrclimited[jid]:
            limit[i] = min(limit[i], float(np.min(np.abs(model.jnt_actfrcrange[jid]))))
    return limit


def _full_mass(model: mujoco.MjModel, data: mujoco.MjData) -> FloatArray:
    """MuJoCo's dense joint-space inertia matrix M(q) at ``data``'s state (armature included)."""
    mass = np.zeros((model.nv, model.nv))
    try:
        mujoco.mj_fullM(model, data, mass)  # MuJoCo 4
    except TypeError:  # pragma: no cover - MuJoCo 3: mj_fullM(m, dst, qM)
        mujoco.mj_fullM(model, mass, data.qM)
    return mass


class MujocoPlant:
    """The true system on MuJoCo: implements [`Plant`][ftsmc_pin.interfaces.Plant].

    Build it with [`mujoco_plant`][ftsmc_pin.mujoco.plant.mujoco_plant]. ``forward_dynamics`` is
    MuJoCo's q̈ (``mj_forward``
    with q, q̇ and the generalized force τ + τ_f set); with an ``mj_step`` integrator the
    simulator also calls [`advance`][ftsmc_pin.mujoco.plant.MujocoPlant.advance] once per control
    period.

    Attributes:
        engine: ``"mujoco"``.
        integrator: what integrates it
            ([`MujocoOptions.label`][ftsmc_pin.mujoco.options.MujocoOptions.label]).
        options: the [`MujocoOptions`][ftsmc_pin.mujoco.options.MujocoOptions].
        nv, joint_names: the controlled joints, in the robot's order.
        model, data: the perturbed ``mujoco.MjModel`` and its ``MjData``.
        coulomb_friction: Coulomb coefficients of the toolkit's tanh law [N·m] (zeros with
            MuJoCo's frictionloss); coulomb_smoothing: its ε [rad/s].
        actuator_limit: the MJCF's actuator torque limits (`actuator_limits`), inf where
            none; the simulator applies the stricter of these and its own torque limit.
        source: ``"urdf"`` or the MJCF path; perturbation: the
            [`Perturbation`][ftsmc_pin.robot.perturbation.Perturbation] applied.
    """

    engine = "mujoco"

    def __init__(
        self, built: BuiltModel, joint_names: tuple[str, ...], options: MujocoOptions,
        coulomb: FloatArray, smoothing: float, perturbation: Perturbation,
    ) -> None:  # fmt: skip
        model = built.model
        self.options = options
        self.integrator = options.label
        self.joint_names = tuple(joint_names)
        self.model = model
        self.source = built.source
        self.perturbation = perturbation
        model.opt.disableflags = int(model.opt.disableflags) | _NO_RESET
        if options.steps_itself:
            model.opt.integrator = _INTEGRATOR[options.integrator]
            model.opt.disableflags = int(model.opt.disableflags) | int(_D.mjDSBL_ACTUATION)
        else:
            model.opt.disableflags = int(model.opt.disableflags) | _PURE_DYNAMICS
            frictionloss = [n for n, d in zip(joint_names, built.dof, strict=True)
                            if model.dof_frictionloss[d] > 0]  # fmt: skip
            if frictionloss:
                raise PerturbationError(
                    f"joint(s) {', '.join(frictionloss)} have MuJoCo frictionloss, a "
                    "constraint that integrator = 'rk4' disables: use an mj_step integrator "
                    "(e.g. 'implicitfast') or remove frictionloss from the MJCF"
                )
        self.data = mujoco.MjData(model)
        self._qpos_index, self._dof_index = built.qpos, built.dof
        n = len(joint_names)
        self._direct = bool(
            model.nq == n and model.nv == n
            and np.array_equal(built.qpos, np.arange(n))
            and np.array_equal(built.dof, np.arange(n))
        )  # fmt: skip
        data = self.data
        self._qpos, self._qvel = data.qpos, data.qvel
        self._force, self._qacc = data.qfrc_applied, data.qacc
        self.coulomb_friction = np.asarray(coulomb, dtype=float)
        self.coulomb_smoothing = float(smoothing)
        self._tanh = bool(np.any(self.coulomb_friction))
        self._zero = np.zeros(n)
        self._total = np.empty(n)
        self.actuator_limit = actuator_limits(model, built.dof)
        self._forward = mujoco.mj_forward

    def __repr__(self) -> str:
        return f"MujocoPlant({self.source!r}, nv={self.nv}, integrator={self.integrator!r})"

    @property
    def nv(self) -> int:
        """Number of controlled joints."""
        return len(self.joint_names)

    @property
    def steps_itself(self) -> bool:
        """True with an mj_step integrator: the simulator then calls
        [`advance`][ftsmc_pin.mujoco.plant.MujocoPlant.advance] once per
        control period instead of integrating RK4 stages."""
        return self.options.steps_itself

    def fast_path(self) -> FastPath:
        """The simulator's path (see `ftsmc_pin.interfaces.FastPath`): MuJoCo's
        q̈ without copies; the plant owns its friction (MuJoCo's damping and this plant's
        tanh law); mj_step when [`steps_itself`][ftsmc_pin.mujoco.plant.MujocoPlant.steps_itself];
        the MJCF's actuator limits. A subclass
        that overrides [`forward_dynamics`][ftsmc_pin.mujoco.plant.MujocoPlant.forward_dynamics]
        gets its override called instead."""
        own = uses_own(self, MujocoPlant, "forward_dynamics")
        return FastPath(
            dynamics=self._stage_dynamics if own else None, steps_itself=self.steps_itself,
            actuator_limit=self.actuator_limit, engine=self.engine,
        )  # fmt: skip

    def _stage_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """[`forward_dynamics`][ftsmc_pin.mujoco.plant.MujocoPlant.forward_dynamics] for the
        simulator's requests: no copy, NaN (which stops
        the run) for a non-finite input; returns MuJoCo's own qacc (read it before the next
        call)."""
        if not self._direct:
            try:
                return self.forward_dynamics(q, v, tau)
            except StateError:
                return np.full(self.nv, np.nan)
        if not _load(q, v, tau, self.coulomb_friction, self.coulomb_smoothing, self._qpos,
                     self._qvel, self._force):  # fmt: skip
            return np.full(self.nv, np.nan)
        self._forward(self.model, self.data)
        return self._qacc

    def _set(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> None:
        """qpos, qvel and qfrc_applied = τ + τ_f (the tanh law of `ftsmc_pin.friction`)."""
        if self._tanh:
            add_friction(tau, v, self._zero, self.coulomb_friction, self.coulomb_smoothing,
                         self._total)  # fmt: skip
            tau = self._total
        if self._direct:
            self._qpos[:] = q
            self._qvel[:] = v
            self._force[:] = tau
        else:
            self._qpos[self._qpos_index] = q
            self._qvel[self._dof_index] = v
            self._force[self._dof_index] = tau

    def forward_dynamics(self, q: FloatArray, v: FloatArray, tau: FloatArray) -> FloatArray:
        """MuJoCo's q̈ at (q, q̇) under the joint torque ``tau`` (control + τ_d) [rad/s²]:
        ``mj_forward`` with τ − coulomb·tanh(q̇/ε) as ``qfrc_applied``; MuJoCo adds its own
        passive forces (``dof_damping``: the viscous friction, springs) and, with an mj_step
        integrator, its constraint forces at that state."""
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v)) and np.all(np.isfinite(tau))):
            raise StateError("the MuJoCo plant was given a non-finite state or torque")
        self._set(q, v, tau)
        self._forward(self.model, self.data)
        if self._direct:
            return self._qacc.copy()
        return self._qacc[self._dof_index].copy()

    def advance(
        self, q: FloatArray, v: FloatArray, tau: FloatArray, tau_d: FloatArray, dt: float
    ) -> tuple[FloatArray, FloatArray]:
        """The state at t + dt from (q, q̇) at t by ``mj_step`` (MuJoCo's integrator and
        constraints), the control torque ``tau`` held [N·m] and τ_d linearly interpolated
        between its samples ``tau_d`` (m, nv) at m equally spaced instants of [t, t + dt]."""
        step = self.options.timestep or dt
        count = int(round(dt / step))
        if count < 1 or abs(count * step - dt) > 1e-9 * dt:
            raise InvalidParameter(
                "timestep", step, f"MuJoCo's step must divide the control period dt = {dt:g} s"
            )
        self.model.opt.timestep = dt / count
        qpos, qvel = self._qpos, self._qvel
        self._set(q, v, tau)
        samples = np.asarray(tau_d, dtype=float)
        where = np.linspace(0.0, 1.0, samples.shape[0])
        for i in range(count):
            fraction = i / count
            k = min(int(np.searchsorted(where, fraction, side="right")) - 1, len(where) - 2)
            w = (fraction - where[k]) / (where[k + 1] - where[k])
            torque = tau + (1.0 - w) * samples[k] + w * samples[k + 1]
            velocity = qvel if self._direct else qvel[self._dof_index]
            if self._tanh:
                add_friction(torque, velocity, self._zero, self.coulomb_friction,
                             self.coulomb_smoothing, self._total)  # fmt: skip
                torque = self._total
            if self._direct:
                self._force[:] = torque
            else:
                self._force[self._dof_index] = torque
            mujoco.mj_step(self.model, self.data)
        if self._direct:
            return qpos.copy(), qvel.copy()
        return qpos[self._qpos_index].copy(), qvel[self._dof_index].copy()

    def friction_rate(self, q: FloatArray) -> float:
        """λ_max(M⁻¹·diag(damping + coulomb/ε)) at ``q`` [1/s] with MuJoCo's M (the RK4
        stiffness that ``substeps = "auto"`` resolves); 0 when mj_step advances the plant."""
        if self.options.steps_itself:
            return 0.0
        with np.errstate(divide="ignore", invalid="ignore"):
            coulomb = np.where(self.coulomb_friction > 0,
                               self.coulomb_friction / self.coulomb_smoothing, 0.0)  # fmt: skip
        damping = self.model.dof_damping[self._dof_index] + coulomb
        if not np.all(np.isfinite(damping)):
            return float("inf")
        self._set(np.asarray(q, dtype=float), self._zero, self._zero)
        mujoco.mj_forward(self.model, self.data)
        mass = _full_mass(self.model, self.data)[np.ix_(self._dof_index, self._dof_index)]
        root = np.sqrt(damping)
        symmetric = root[:, None] * np.linalg.inv(mass) * root[None, :]
        return float(np.linalg.eigvalsh(symmetric)[-1])


def mujoco_plant(
    robot: Robot,
    perturbation: Perturbation | str | None = None,
    options: MujocoOptions | None = None,
    locked_configuration: Mapping[str, float] | None = None,
) -> MujocoPlant:
    """The true plant of ``robot`` on MuJoCo, with ``perturbation`` applied to MuJoCo's fields.

    Args:
        robot: the nominal [`Robot`][ftsmc_pin.robot.Robot] (the controller's model).
        perturbation: as for `Robot.perturbed <ftsmc_pin.robot.Robot.perturbed>`: a
            [`Perturbation`][ftsmc_pin.robot.perturbation.Perturbation], a name of
            ``robot.perturbations``, or ``None``.
        options: integrator, timestep, Coulomb model and an optional MJCF file
            ([`MujocoOptions`][ftsmc_pin.mujoco.options.MujocoOptions]; default: RK4 on MuJoCo's
            q̈, the model built from the URDF).
        locked_configuration: values of the joints the robot locks [rad or m], for an MJCF
            that has them (default 0).

    The perturbation is first checked exactly as the Pinocchio plant checks it.
    """
    options = options or MujocoOptions()
    reference = robot.perturbed(perturbation)  # the same checks, the same named perturbation
    applied = reference.perturbation
    built = build_model(robot, options.mjcf, locked_configuration)
    coulomb = perturb(built, robot, applied, options.coulomb)
    mujoco.mj_setConst(built.model, mujoco.MjData(built.model))
    return MujocoPlant(built, robot.joint_names, options, coulomb, applied.coulomb_smoothing,
                       applied)  # fmt: skip


def check_timestep(options: MujocoOptions, dt: float) -> None:
    """The mj_step timestep must divide the control period ``dt`` [s].

    Raises:
        ScenarioError: it does not (names the nearest steps that do).
    """
    if options.timestep is None:
        return
    ratio = dt / options.timestep
    if abs(ratio - round(ratio)) > 1e-9 * max(ratio, 1.0) or round(ratio) < 1:
        below = dt / max(1, int(np.ceil(ratio)))
        raise ScenarioError(
            f"MuJoCo timestep = {options.timestep:g} s does not divide the control period "
            f"dt = {dt:g} s: give e.g. {below:g} s ({max(1, int(np.ceil(ratio)))} steps per "
            "period)"
        )
