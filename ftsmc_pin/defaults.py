"""The default robot scenario, scaled to the robot (``ftsmc-pin run --robot NAME``).

One fixed scenario (a 1 kg payload, 0.5 N·m·s/rad of friction, 0.3 rad of motion) does not fit
a finger and a 30 kg arm alike. `robot_defaults` chooses every value from the robot's own
model and says why, so the run is reproducible from what it prints:

* **locked joints**: grippers, fingers, wheels, casters and suspensions (by joint name) when
  the robot has other joints, and joints that carry no mass (a singular M(q));
* **joint ranges**: the URDF's limits; a joint without limits (continuous, or a URDF with
  lower = upper = 0, the reading ``robot/urdf_data`` states) gets home ± `FREE_RANGE`;
* **payload**: `PAYLOAD_FRACTION` of the mass of the last moving link of the controlled
  chain (the deepest joint's body, locked joints merged), at that link's centre of mass, so it
  adds mass and inertia in proportion; reduced until λ_max(M0⁻¹M) ≤ `MAX_INERTIA_RATIO`;
* **friction**: viscous 0.5 N·m·s/rad and Coulomb 0.2 N·m (tanh(q̇/0.05)), scaled down per
  joint where its damping rate (viscous + Coulomb/ε)·(M⁻¹)_ii exceeds `FRICTION_RATE`,
  then all together until λ_max(M⁻¹D) ≤ `FRICTION_RATE` at home (on a 1e-4 kg·m² wrist
  the fixed values would stop the joint in 20 µs, which no real joint does);
* **home**: the middle of the ranges or the neutral configuration moved inside them, the one
  that needs less torque at rest; when both need more than `TORQUE_FRACTION` of an
  effort limit, a search of the ranges (`_search_home`: local minima of the gravity
  torque over the effort limits from `HOME_STARTS` starts, the one whose reference needs
  the least torque);
* **reference**: sinusoids of amplitude 0.3 rad around home, scaled down until the plant's
  inverse dynamics (RNEA with payload and friction) along the whole reference stays within
  `TORQUE_FRACTION` of the URDF effort limits.

When the reference cannot be made feasible (the torque at rest at the best home found already
exceeds the limit), `InfeasibleReference` names the joint, the needed
and the available torque and how to proceed.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import InfeasibleReference, UrdfError
from .reference import UNBOUNDED_LIMIT, default_home, sinusoids_within_limits
from .robot import Perturbation, Robot, load_robot

#: Joint names locked by default when the robot has other joints (grippers, hands, wheels).
LOCK_PATTERN = re.compile(
    r"finger|gripper|hand_|thumb|knuckle|wheel|caster|suspension", re.IGNORECASE
)
#: Range given to a joint without limits around its home [rad or m].
FREE_RANGE = math.pi
#: Payload as a fraction of the mass of the last moving link.
PAYLOAD_FRACTION = 0.5
#: Largest eigenvalue of M0⁻¹M (plant over model) the default payload may cause.
MAX_INERTIA_RATIO = 1.5
#: Largest damping rate λ_max(M⁻¹D) the default friction may have at home [1/s]: a fifth of
#: the 1 kHz control rate, so the friction the controller does not know varies slowly
#: against its sampling.
FRICTION_RATE = 200.0
#: Viscous [N·m·s/rad] and Coulomb [N·m] friction of a heavy joint, and ε of tanh(q̇/ε) [rad/s].
VISCOUS, COULOMB, SMOOTHING = 0.5, 0.2, 0.05
#: Fraction of the URDF effort limit the reference's inverse dynamics may use.
TORQUE_FRACTION = 0.8
#: Requested reference amplitude [rad or m] and periods [s].
AMPLITUDE, PERIODS, MARGIN = 0.3, (8.0, 3.0), 0.05
#: Limit given to a joint the URDF gives no positive effort limit, when others have one [N·m].
NO_EFFORT_LIMIT = 1e12
#: limit_note of a URDF that gives some joints a positive effort limit and others 0 N·m: the
#: scenario asks for the URDF's limits and building it says which joints are at 0.
ZERO_EFFORT = "the URDF's effort limits, some of them 0 N·m"
#: Starts of the home search (the middle, the neutral configuration and seeded uniform ones).
HOME_STARTS = 8
#: Samples of the reference checked against the effort limits.
REFERENCE_SAMPLES = 801


@dataclass(frozen=True)
class RobotDefaults:
    """What the default scenario chose for one robot (every value of the scenario it builds).

    Attributes:
        robot: robot name; joints: the controlled joints; locked: joints locked by default.
        free_joints: joints without limits (given home ± FREE_RANGE).
        home, lower, upper: centre (home_label: which candidate) and range of the reference
            per joint [rad or m].
        amplitude: reference amplitude per joint [rad or m]; amplitude_scale the factor
            applied to fit the effort limits (1: none needed).
        payload_mass [kg], payload_frame, payload_offset [m]: the plant's payload.
        inertia_ratio: λ_max(M0⁻¹M) at home with the payload.
        viscous, coulomb: friction per joint [N·m·s/rad], [N·m]; coulomb_smoothing ε [rad/s].
        torque_limit: per joint [N·m] or None (unlimited); limit_note says which source.
        peak_torque: max over the reference of |RNEA|/limit per joint (None: unlimited).
        min_inertia: λ_min(M) of the plant at home [kg·m²].
        readings: how the URDF was read where not literally, and each inertia repair
            (``Robot.readings``); repair_inertia: whether the repair was asked for;
            repaired_links: the links whose inertia it changed.
    """

    robot: str
    joints: tuple[str, ...]
    locked: tuple[str, ...]
    free_joints: tuple[str, ...]
    home: tuple[float, ...]
    home_label: str
    lower: tuple[float, ...]
    upper: tuple[float, ...]
    amplitude: tuple[float, ...]
    amplitude_scale: float
    payload_mass: float
    payload_frame: str
    payload_offset: tuple[float, float, float]
    inertia_ratio: float
    viscous: tuple[float, ...]
    coulomb: tuple[float, ...]
    coulomb_smoothing: float
    torque_limit: tuple[float, ...] | None
    limit_note: str
    peak_torque: tuple[float, ...] | None
    min_inertia: float
    readings: tuple[str, ...] = ()
    repair_inertia: bool = False
    repaired_links: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready (inf written as the string "inf")."""

        def clean(x: Any) -> Any:
            if isinstance(x, float) and not math.isfinite(x):
                return str(x)
            if isinstance(x, (list, tuple)):
                return [clean(y) for y in x]
            return x

        return {k: clean(v) for k, v in asdict(self).items()}

    def lines(self) -> list[str]:
        """One line per choice, as ``ftsmc-pin run --robot`` prints them."""
        out = [f"default scenario for {self.robot}: {len(self.joints)} joints controlled"]
        out += [f"  {line}" for line in self.readings]
        if self.locked:
            out.append(
                f"  locked (grippers, hands, wheels, massless, <mimic>): {', '.join(self.locked)}"
            )
        if self.free_joints:
            out.append(
                f"  joints without limits, given home ± {FREE_RANGE:.3g}: "
                f"{', '.join(self.free_joints)}"
            )
        out.append(
            f"  payload {self.payload_mass:.4g} kg on {self.payload_frame} "
            f"({PAYLOAD_FRACTION:g} × that link's mass, at its centre of mass); "
            f"λ_max(M0⁻¹M) = {self.inertia_ratio:.3g}"
        )
        out.append(
            f"  friction: viscous {_span(self.viscous)} N·m·s/rad, Coulomb {_span(self.coulomb)} "
            f"N·m (ε = {self.coulomb_smoothing:g} rad/s; scaled down where the damping rate "
            f"exceeds {FRICTION_RATE:g} 1/s)"
        )
        scale = "" if self.amplitude_scale == 1.0 else f", scaled by {self.amplitude_scale:.3g}"
        out.append(
            f"  reference: sinusoids of amplitude {_span(self.amplitude)} rad around the "
            f"{self.home_label}{scale}"
        )
        out.append(f"  home: {', '.join(f'{x:.3g}' for x in self.home)} rad (or m)")
        if self.torque_limit is None:
            out.append(f"  torques unlimited ({self.limit_note})")
        else:
            peak = max(self.peak_torque or (0.0,))
            out.append(
                f"  torque limits: {self.limit_note}; the reference needs at most "
                f"{peak:.0%} of them (target ≤ {TORQUE_FRACTION:.0%})"
            )
        return out


def _span(values: tuple[float, ...]) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:.3g}" if math.isclose(lo, hi) else f"{lo:.3g}–{hi:.3g}"


def default_lock(robot: Robot) -> list[str]:
    """Joints the default scenario locks: names of `LOCK_PATTERN` (unless that would
    lock every joint), and joints whose subtree has no mass."""
    names = list(robot.joint_names)
    by_name = [n for n in names if LOCK_PATTERN.search(n)]
    lock = by_name if len(by_name) < len(names) else []
    massless = robot.massless_joints()
    if len(massless) == len(names):
        raise UrdfError(
            f"robot {robot.name!r}: every joint moves no mass (M(q) = 0 at the neutral "
            "configuration: the links after the joints have no <inertial> mass), so there is "
            "nothing to control; give the links their <inertial> mass and inertia"
        )
    for name in massless:
        if name not in lock:
            lock.append(name)
    return lock


def _limits(robot: Robot) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Joint ranges; a joint without limits (continuous, lower = upper = 0 read as no limit by
    ``Robot.position_limits``) gets ±FREE_RANGE. Any other empty range is refused (a URDF's is
    refused at load already; this guards hand-built models)."""
    lower, upper = (np.array(x, dtype=float) for x in robot.position_limits)
    free = ~(np.isfinite(lower) & np.isfinite(upper))
    free |= (np.abs(lower) >= UNBOUNDED_LIMIT) | (np.abs(upper) >= UNBOUNDED_LIMIT)
    empty = ~free & (upper <= lower)
    if np.any(empty):
        i = int(np.flatnonzero(empty)[0])
        raise UrdfError(
            f"{robot.name}: joint {robot.joint_names[i]!r} has the range lower = {lower[i]:g}, "
            f"upper = {upper[i]:g}, in which it cannot move; give it a range or lock it"
        )
    lower[free] = -FREE_RANGE
    upper[free] = FREE_RANGE
    return lower, upper, [n for n, f in zip(robot.joint_names, free, strict=True) if f]


def _deepest_body(robot: Robot) -> tuple[str, int]:
    """The body frame of the deepest joint (the last moving link of the controlled chain)."""
    model = robot.model
    depth = [len(model.supports[j]) for j in range(model.njoints)]
    joint = max(range(1, model.njoints), key=lambda j: (depth[j], j))
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint == joint:
            return frame.name, joint
    return model.frames[-1].name, joint  # pragma: no cover - every joint has a body


def _effort(robot: Robot) -> tuple[np.ndarray | None, str]:
    effort = np.array(robot.effort_limit, dtype=float)
    usable = np.isfinite(effort) & (effort > 0.0)
    if not np.any(usable):
        return None, "the URDF gives no positive effort limit"
    if np.any(effort == 0.0):  # some joints limited, some at 0: the URDF's call, refused
        return None, ZERO_EFFORT
    if np.all(usable):
        return effort, "the URDF's effort limits"
    missing = [n for n, u in zip(robot.joint_names, usable, strict=True) if not u]
    effort = np.where(usable, effort, NO_EFFORT_LIMIT)
    return effort, f"the URDF's effort limits (none on {', '.join(missing)})"


def robot_defaults(
    source: str,
    lock: list[str] | None = None,
    package_dirs: list[str] | None = None,
    torque_limit: str = "urdf",
    amplitude: float = AMPLITUDE,
    repair_inertia: bool = False,
) -> RobotDefaults:
    """Choose the default scenario of a robot (module docstring).

    Args:
        source: robots/ folder, URDF path or example-robot-data name.
        lock: joints to lock (default: `default_lock`).
        package_dirs: folders holding the URDF's ``package://`` packages.
        torque_limit: "urdf" (the URDF's effort limits) or "none".
        amplitude: requested reference amplitude [rad or m].
        repair_inertia: make non-physical link inertias physical (``load_robot``).

    Raises:
        InfeasibleReference: the reference at rest already needs more than the effort limit.
    """
    if lock is None:
        full = load_robot(source, lock=[] if str(source).lower() != "panda" else None,
                          package_dirs=package_dirs, repair_inertia=repair_inertia,
                          lock_mimics=True)  # fmt: skip
        lock = sorted(set(default_lock(full)) | set(_default_locked(source)) | _mimics(full))
    else:  # the joints given, and the <mimic> joints (which cannot be controlled on their own)
        full = load_robot(source, lock=lock, package_dirs=package_dirs,
                          repair_inertia=repair_inertia, lock_mimics=True)  # fmt: skip
        lock = sorted(set(lock) | _mimics(full))
    robot = load_robot(source, lock=lock, package_dirs=package_dirs, repair_inertia=repair_inertia)
    nv = robot.nv
    lower, upper, free = _limits(robot)
    middle = default_home(lower, upper, amplitude=amplitude, margin=MARGIN)
    q_home = middle
    # payload on the last moving link, at its centre of mass
    frame, joint = _deepest_body(robot)
    link = robot._links.get(frame)
    offset = tuple(float(x) for x in link.inertia.lever) if link is not None else (0.0, 0.0, 0.0)
    distal = float(link.inertia.mass) if link is not None and link.inertia.mass > 0 else 0.0
    if distal <= 0.0:
        distal = float(robot.model.inertias[joint].mass)
    mass0 = robot.mass_matrix(q_home)
    # friction scaled to the joints' inertia: the damping rate D_i·(M⁻¹)_ii of each joint
    # (D_i = viscous + Coulomb/ε near q̇ = 0), then λ_max(M⁻¹D) of all, at most FRICTION_RATE
    damping = VISCOUS + COULOMB / SMOOTHING
    inverse = np.linalg.inv(mass0)
    scale = np.minimum(1.0, FRICTION_RATE / (damping * np.diag(inverse)))
    root = np.sqrt(damping * scale)
    rate = float(np.linalg.eigvalsh(root[:, None] * inverse * root[None, :])[-1])
    scale = scale * min(1.0, FRICTION_RATE / rate)
    viscous = VISCOUS * scale
    coulomb = COULOMB * scale

    def plant_for(payload: float):
        pert = Perturbation(
            payload_mass=payload, payload_frame=frame, payload_offset=offset,
            viscous_friction=tuple(viscous), coulomb_friction=tuple(coulomb),
            coulomb_smoothing=SMOOTHING,
        )  # fmt: skip
        return pert, robot.perturbed(pert)

    payload = PAYLOAD_FRACTION * distal
    for _ in range(60):
        pert, plant = plant_for(payload)
        ratio = _inertia_ratio(mass0, plant.mass_matrix(q_home))
        if ratio <= MAX_INERTIA_RATIO or payload < 1e-9:
            break
        payload *= 0.7
    effort, note = _effort(robot) if torque_limit == "urdf" else (None, "--torque-limit none")
    amp = np.full(nv, float(amplitude))
    amp_scale, peak = 1.0, None
    home = middle
    if effort is not None:
        # two homes: the middle of the ranges, and the neutral configuration moved inside them
        inner_lo, inner_hi = lower + MARGIN + amp, upper - MARGIN - amp
        wide = inner_lo <= inner_hi
        neutral = robot.joint_coordinates(pin.neutral(robot.model))
        neutral = np.where(wide, np.clip(neutral, inner_lo, inner_hi), middle)
        at_rest = {}
        for label, candidate in (("middle of the range", middle), ("neutral", neutral)):
            at_rest[label] = (candidate, _peak_torque(plant, candidate, lower, upper, amp, 0.0))
        label = min(at_rest, key=lambda k: float(np.max(at_rest[k][1] / effort)))
        home, needed = at_rest[label]
        if np.any(needed > TORQUE_FRACTION * effort):  # search a home that needs less
            i = int(np.argmax(needed / effort))
            found = _search_home(plant, [c for c, _ in at_rest.values()],
                                 (inner_lo, inner_hi, wide), middle, (lower, upper), amp,
                                 effort)  # fmt: skip
            found_needed = _peak_torque(plant, found, lower, upper, amp, 0.0)
            if np.max(found_needed / effort) < np.max(needed / effort):
                label = (
                    f"home found by a search of the joint ranges (local minima of the gravity "
                    f"torque over the effort limits from {HOME_STARTS} starts, the one whose "
                    f"reference needs the least torque): it needs "
                    f"{np.max(found_needed / effort):.0%} of a limit at rest, where the {label} "
                    f"needed {needed[i] / effort[i]:.0%} at {robot.joint_names[i]!r}"
                )
                home, needed = found, found_needed
        if np.any(needed > TORQUE_FRACTION * effort):  # at rest at home: no amplitude helps
            i = int(np.argmax(needed / effort))
            raise InfeasibleReference(
                f"{robot.name}: holding the reference at rest needs {needed[i]:.3g} N·m at "
                f"joint {robot.joint_names[i]!r} (at the best home found, the "
                f"{label.split(':')[0]}), and its "
                f"effort limit is {effort[i]:.3g} N·m, of which the default reference may use "
                f"{TORQUE_FRACTION:.0%}; run with --torque-limit none "
                "(robot_scenario(..., torque_limit='none')) or write a scenario with another "
                "home and a smaller amplitude"
            )
        low, high = 0.0, 1.0
        if np.any(_peak_torque(plant, home, lower, upper, amp, 1.0) > TORQUE_FRACTION * effort):
            for _ in range(20):
                mid = 0.5 * (low + high)
                over = _peak_torque(plant, home, lower, upper, amp, mid) > TORQUE_FRACTION * effort
                low, high = (low, mid) if np.any(over) else (mid, high)
            amp_scale = low
        peak = tuple(float(x) for x in
                     _peak_torque(plant, home, lower, upper, amp, amp_scale) / effort)  # fmt: skip
        home_label = label
    else:
        home_label = "middle of the range"
    ref = sinusoids_within_limits(home, lower, upper, amp * amp_scale, PERIODS, MARGIN)
    actual = np.array([sum(abs(t.amplitude) for t in terms) for terms in ref.terms])
    return RobotDefaults(
        robot=robot.name,
        joints=tuple(robot.joint_names),
        locked=tuple(lock),
        free_joints=tuple(free),
        home=tuple(float(x) for x in home),
        home_label=home_label,
        lower=tuple(float(x) for x in lower),
        upper=tuple(float(x) for x in upper),
        amplitude=tuple(float(x) for x in actual),
        amplitude_scale=float(amp_scale),
        payload_mass=float(pert.payload_mass),
        payload_frame=frame,
        payload_offset=offset,  # type: ignore[arg-type]
        inertia_ratio=float(ratio),
        viscous=tuple(float(x) for x in viscous),
        coulomb=tuple(float(x) for x in coulomb),
        coulomb_smoothing=float(pert.coulomb_smoothing),
        torque_limit=None if effort is None else tuple(float(x) for x in effort),
        limit_note=note,
        peak_torque=peak,
        min_inertia=float(np.linalg.eigvalsh(plant.mass_matrix(q_home))[0]),
        readings=robot.readings,
        repair_inertia=repair_inertia,
        repaired_links=tuple(r.link for r in robot.inertia_repairs),
    )


def _mimics(robot: Robot) -> set[str]:
    """The ``<mimic>`` joints of the robot's URDF (the default scenario locks them)."""
    if robot.urdf_path is None:
        return set()
    import xml.etree.ElementTree as ET

    from .robot.urdf_data import mimic_joints_xml

    return set(mimic_joints_xml(ET.parse(robot.urdf_path).getroot()))


def _default_locked(source: str) -> tuple[str, ...]:
    from .robot import DEFAULT_LOCKED_JOINTS

    return tuple(DEFAULT_LOCKED_JOINTS.get(str(source), ()))


def _search_home(plant, starts, box, middle, ranges, amp, effort) -> np.ndarray:
    """A home in ``box`` = (inner_lo, inner_hi, wide) (joints whose box is empty stay at
    ``middle``) that needs little torque: local minima of the gravity torque relative to the
    effort limits, ‖G(q)/τ_max‖_8 (a smooth stand-in for the max), by L-BFGS-B from the given
    starts and HOME_STARTS − len(starts) seeded uniform ones; of the minima that hold at rest
    within TORQUE_FRACTION of the limits, the one whose full-amplitude reference needs the
    least peak torque (max over joints and time of |RNEA|/τ_max) wins, else the least at rest.
    ``ranges`` = (lower, upper) of the reference."""
    from scipy.optimize import minimize

    inner_lo, inner_hi, wide = box
    zero = np.zeros(plant.nv)
    free = np.flatnonzero(wide)
    if free.size == 0:  # no joint's range holds the reference: nothing to search
        return np.array(middle, dtype=float)

    def configuration(x: np.ndarray) -> np.ndarray:
        q = np.array(middle, dtype=float)
        q[free] = x
        return q

    def cost(x: np.ndarray) -> float:
        ratio = plant.rnea(configuration(x), zero, zero) / effort
        return float(np.sum(ratio**8) ** 0.125)

    rng = np.random.default_rng(0)
    lo, hi = inner_lo[free], inner_hi[free]
    guesses = [np.clip(np.asarray(c, dtype=float)[free], lo, hi) for c in starts]
    guesses += [rng.uniform(lo, hi) for _ in range(max(HOME_STARTS - len(guesses), 0))]
    best, best_key = None, (True, math.inf)
    for x0 in guesses:
        found = minimize(cost, x0, method="L-BFGS-B", bounds=list(zip(lo, hi, strict=True)))
        q = configuration(np.clip(found.x, lo, hi))
        rest = float(np.max(np.abs(plant.rnea(q, zero, zero)) / effort))
        if rest > TORQUE_FRACTION:
            key = (True, rest)
        else:
            key = (False, float(np.max(_peak_torque(plant, q, *ranges, amp, 1.0) / effort)))
        if best is None or key < best_key:
            best, best_key = q, key
    return best


def _inertia_ratio(nominal: np.ndarray, true: np.ndarray) -> float:
    """λ_max(M0⁻¹M): the largest factor by which the plant is heavier than the model."""
    chol = np.linalg.cholesky(nominal)
    inv = np.linalg.inv(chol)
    return float(np.linalg.eigvalsh(inv @ true @ inv.T)[-1])


def _peak_torque(plant, home, lower, upper, amp, scale: float) -> np.ndarray:
    """max over the reference of |M q̈ + C q̇ + G − τ_f(q̇)| per joint [N·m] (the torque the
    plant needs to follow it exactly), sampled over max(PERIODS)·detuned cycles."""
    ref = sinusoids_within_limits(home, lower, upper, amp * scale, PERIODS, MARGIN)
    t = np.linspace(0.0, 2.0 * max(PERIODS), REFERENCE_SAMPLES)
    q, v, a = ref.sample_many(t)
    peak = np.zeros(plant.nv)
    for k in range(t.size):
        tau = plant.rnea(q[k], v[k], a[k]) - plant.friction_torque(v[k])
        peak = np.maximum(peak, np.abs(tau))
    return peak


__all__ = ["RobotDefaults", "default_lock", "robot_defaults"]
