"""Tests of Boukattaya et al.'s controller (Eq. 55–57) on the Eq. 49 two-link arm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from scipy.optimize import brentq

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.controllers.boukattaya import Boukattaya, BoukattayaParams
from ftsmc_pin.errors import InvalidParameter, ScenarioError
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample

# ---------------------------------------------------------------------------------------------
# Test system: the two-link arm of Eq. 49 in closed form (point masses at the link ends,
# J1, J2 on the diagonal, angles from the horizontal, gravity 9.8 m/s²), the disturbance of
# Eq. 50, the reference of Eq. 51 and a sampled loop: controller every dt, torque held over the
# period, RK4 plant with the same step.
# ---------------------------------------------------------------------------------------------

DT = 1e-3  # control period and RK4 step [s], as in the paper's simulations
Q0 = (1.0, 0.2)  # initial joint positions of Example 2 [rad]


@dataclass(frozen=True)
class TwoLinkArm:
    """Eq. 49 arm; as a ControlModel (terms) and as a Plant (forward dynamics).

    Attributes:
        m1, m2: masses at the link ends [kg]; l1, l2: link lengths [m];
        j1, j2: joint armature [kg·m²]; friction: viscous joint friction [N·m·s/rad].
    """

    m1: float = 0.5
    m2: float = 1.5
    l1: float = 1.0
    l2: float = 0.8
    j1: float = 5.0
    j2: float = 5.0
    friction: float = 0.0
    gravity: float = 9.8
    nv: int = 2

    def mcg(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """M(q), Z(q, q̇) and G(q) of Eq. 49."""
        m1, m2, l1, l2 = self.m1, self.m2, self.l1, self.l2
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        m12 = m2 * l2**2 + m2 * l1 * l2 * c2
        mass = np.array(
            [
                [(m1 + m2) * l1**2 + m2 * l2**2 + 2 * m2 * l1 * l2 * c2 + self.j1, m12],
                [m12, m2 * l2**2 + self.j2],
            ]
        )
        h = m2 * l1 * l2 * s2
        coriolis = np.array([[-h * v[1], -h * (v[0] + v[1])], [h * v[0], 0.0]])
        c1, c12 = np.cos(q[0]), np.cos(q[0] + q[1])
        g = self.gravity
        gravity = np.array([(m1 + m2) * g * l1 * c1 + m2 * g * l2 * c12, m2 * g * l2 * c12])
        return mass, coriolis, gravity

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        """g = M⁻¹(−Z q̇ − G), h = M⁻¹, h⁻¹ = M (friction is not part of the nominal model)."""
        mass, coriolis, gravity = self.mcg(q, v)
        mass_inv = np.linalg.inv(mass)
        return NominalTerms(g=mass_inv @ (-coriolis @ v - gravity), h=mass_inv, h_inv=mass)

    def forward_dynamics(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """q̈ = M⁻¹(τ − Z q̇ − G − friction·q̇)."""
        mass, coriolis, gravity = self.mcg(q, v)
        return np.linalg.solve(mass, tau - coriolis @ v - gravity - self.friction * v)


NOMINAL = TwoLinkArm()
#: Our perturbed plant (the paper gives no ΔM, ΔZ, ΔG): second mass +20 %, viscous friction.
PERTURBED = TwoLinkArm(m2=1.8, friction=0.5)


def tau_d(t: float) -> np.ndarray:
    """External disturbance of Eq. 50 [N·m]."""
    return np.array(
        [6 * np.sin(2 * t) + 2 * np.cos(np.pi * t), 5 * np.cos(2 * t) + np.sin(np.pi * t)]
    )


def reference(t: float) -> ReferenceSample:
    """y_des of Eq. 51 and its first two derivatives."""
    a, b = 0.7 * t, 0.5 * t - 0.2
    return ReferenceSample(
        q=np.array([0.2 * np.cos(a) + 0.2 * np.cos(b), 0.2 * np.cos(b) - 0.2 * np.cos(a)]),
        v=np.array([-0.14 * np.sin(a) - 0.1 * np.sin(b), 0.14 * np.sin(a) - 0.1 * np.sin(b)]),
        a=np.array([-0.098 * np.cos(a) - 0.05 * np.cos(b), 0.098 * np.cos(a) - 0.05 * np.cos(b)]),
    )


@dataclass
class Run:
    """Samples of one closed-loop run at the control instants."""

    t: np.ndarray  # [s], (N,)
    e: np.ndarray  # Ξ1 = q − y_des [rad], (N, 2)
    tau: np.ndarray  # control torque [N·m], (N, 2)
    s: np.ndarray  # controller's sliding variable, (N, 2)
    d_a: np.ndarray  # lumped disturbance D_a = q̈ − g − h·τ [rad/s²], (N, 2)

    def settling_time(self, tol: float) -> float:
        """First instant after which max_i |e_i| stays <= tol [s] (inf if never)."""
        above = np.nonzero(np.abs(self.e).max(axis=1) > tol)[0]
        if above.size == 0:
            return 0.0
        return float(self.t[above[-1] + 1]) if above[-1] + 1 < self.t.size else np.inf


def simulate(
    controller: Controller,
    plant: TwoLinkArm,
    t_end: float,
    dt: float = DT,
    disturbance: bool = True,
) -> Run:
    """Sampled loop from q(0) = Q0, q̇(0) = 0 on ``plant``, controller given the nominal model."""
    external = tau_d if disturbance else (lambda t: np.zeros(2))

    def f(t: float, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return np.concatenate([x[2:], plant.forward_dynamics(x[:2], x[2:], tau + external(t))])

    n = int(round(t_end / dt)) + 1
    t = np.arange(n) * dt
    e, taus, s, d_a = (np.empty((n, 2)) for _ in range(4))
    x = np.array([*Q0, 0.0, 0.0])
    tau_prev = np.zeros(2)
    controller.reset()
    for k in range(n):
        ref = reference(t[k])
        meas = Measurement(t=t[k], q=x[:2].copy(), v=x[2:].copy(), tau_applied=tau_prev)
        tau = controller.update(meas, ref, NOMINAL)
        k1 = f(t[k], x, tau)
        nominal_terms = NOMINAL.terms(x[:2], x[2:])
        e[k], taus[k], s[k] = x[:2] - ref.q, tau, controller.signals.s
        d_a[k] = k1[2:] - nominal_terms.g - nominal_terms.h @ tau
        k2 = f(t[k] + dt / 2, x + dt / 2 * k1, tau)
        k3 = f(t[k] + dt / 2, x + dt / 2 * k2, tau)
        k4 = f(t[k] + dt, x + dt * k3, tau)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tau_prev = tau
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"closed loop diverged at t = {t[k]:.3f} s")
    return Run(t=t, e=e, tau=taus, s=s, d_a=d_a)


# ---------------------------------------------------------------------------------------------
# Instantaneous properties
# ---------------------------------------------------------------------------------------------


def _random_state(rng: np.random.Generator) -> tuple[float, np.ndarray, np.ndarray]:
    t = float(rng.uniform(0.0, 20.0))
    return t, rng.uniform(-1.5, 1.5, 2), rng.uniform(-2.0, 2.0, 2)


@pytest.mark.parametrize("eps", [0.0, 1e-3, 0.1])
def test_closed_loop_gives_the_reaching_law(eps: float) -> None:
    """Eq. 56 on Eq. 48 gives ṡ = b'2β'|q'2|^(β'−1)(−k's − K·tanh(s/ε) + D_a) (sign if ε = 0)."""
    rng = np.random.default_rng(0)
    p = BoukattayaParams(boundary_layer=eps, b0_init=0.3, b1_init=0.2, b2_init=0.1)
    for _ in range(20):
        ctrl = Boukattaya(2, DT, p)
        t, q, v = _random_state(rng)
        ref = reference(t)
        tau = ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), ref, NOMINAL)
        accel = PERTURBED.forward_dynamics(q, v, tau + tau_d(t))
        terms = NOMINAL.terms(q, v)
        d_a = accel - terms.g - terms.h @ tau
        e, e_dot, e_ddot = q - ref.q, v - ref.v, accel - ref.a
        s = (
            e
            + p.b1 * np.abs(e) ** p.alpha * np.sign(e)
            + p.b2 * np.abs(e_dot) ** p.beta * np.sign(e_dot)
        )
        # ṡ by the chain rule on Eq. 55.
        s_dot = e_dot * (1 + p.b1 * p.alpha * np.abs(e) ** (p.alpha - 1)) + (
            p.b2 * p.beta * np.abs(e_dot) ** (p.beta - 1) * e_ddot
        )
        gain = 0.3 + 0.2 * np.linalg.norm(q) + 0.1 * (v @ v) + p.xi
        switch = np.tanh(s / eps) if eps > 0 else np.sign(s)
        expected = p.b2 * p.beta * np.abs(e_dot) ** (p.beta - 1) * (-p.k * s - gain * switch + d_a)
        np.testing.assert_allclose(ctrl.signals.s, s, rtol=1e-12, atol=1e-15)
        # 1e-9: rounding of M⁻¹ and the solve on O(10) torques; a sign error would be O(1).
        np.testing.assert_allclose(s_dot, expected, rtol=1e-9, atol=1e-9)


def test_adaptive_gains_never_decrease_and_reset_restores_them() -> None:
    """b̂0, b̂1, b̂2 are non-decreasing along a run, grow off the surface, reset() restores them."""
    p = BoukattayaParams(b0_init=0.5, b1_init=0.25, b2_init=0.125)
    ctrl = Boukattaya(2, DT, p)
    initial = ctrl.adaptive_gains
    np.testing.assert_array_equal(initial, np.repeat([[0.5], [0.25], [0.125]], 2, axis=1))
    history = [initial]
    for k in range(500):
        t = k * DT
        q = np.array(Q0) + 0.1 * np.sin(3 * t)
        v = np.array([0.3, -0.2]) * np.cos(3 * t)
        ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), reference(t), NOMINAL)
        history.append(ctrl.adaptive_gains)
    steps = np.diff(np.array(history), axis=0)
    assert np.all(steps >= 0.0)
    assert np.all(history[-1] > initial)  # the errors are far from zero here
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.adaptive_gains, initial)
    assert np.all(np.isnan(ctrl.signals.s))


def test_adaptive_gain_step_is_forward_euler_of_eq_57() -> None:
    """One update advances b̂ by dt·λ·|s|·|q'2|^(β'−1)·(1, ‖q‖, ‖q̇‖²)."""
    p = BoukattayaParams(lambda0=2.0, lambda1=3.0, lambda2=4.0)
    ctrl = Boukattaya(2, DT, p)
    t, q, v = 0.7, np.array([0.4, -0.3]), np.array([0.5, 1.2])
    ctrl.update(Measurement(t=t, q=q, v=v, tau_applied=np.zeros(2)), reference(t), NOMINAL)
    e_dot = v - reference(t).v
    rate = DT * np.abs(ctrl.signals.s) * np.abs(e_dot) ** (p.beta - 1)
    expected = np.array([2.0 * rate, 3.0 * rate * np.linalg.norm(q), 4.0 * rate * (v @ v)])
    np.testing.assert_allclose(ctrl.adaptive_gains, expected, rtol=1e-13)


# ---------------------------------------------------------------------------------------------
# Closed loop on the arm (Eq. 49–51)
# ---------------------------------------------------------------------------------------------


def _ultimate_bound(p: BoukattayaParams, d_sup: float) -> float:
    """s* solving k's + ξ·tanh(s/ε) = sup|D_a|: V̇ < 0 for |s| > s* since K >= ξ (b̂ >= 0).

    Inside |s| <= s*, Eq. 55 gives sign(q'2) = −sign(q'1) whenever |q'1| > s*, so |q'1|
    ultimately satisfies |q'1| + b'1|q'1|^α' <= s*, hence |q'1| <= s* as well.
    """
    return brentq(lambda s: p.k * s + p.xi * np.tanh(s / p.boundary_layer) - d_sup, 0.0, 1e3)


@pytest.mark.parametrize("eps", [1e-3, 1e-2])
def test_converges_within_the_boundary_layer_bound_on_the_perturbed_arm(eps: float) -> None:
    """With m2 +20 %, friction and Eq. 50, |s| and |e| end below s*(ε, sup|D_a|), per joint."""
    p = BoukattayaParams(boundary_layer=eps)
    run = simulate(Boukattaya(2, DT, p), PERTURBED, 20.0)
    tail = run.t >= 10.0
    # sup of D_a over t >= 5 s: the lumped disturbance the loop faces once the transient
    # (where ΔM·q̈ is large) is over; the bound then holds from t = 10 s on.
    d_sup = np.abs(run.d_a[run.t >= 5.0]).max(axis=0)
    bound = np.array([_ultimate_bound(p, d) for d in d_sup])
    # No margin: the bound already drops k's and b̂ >= 0 (both shrink it); measured 0.85–0.91.
    assert np.all(np.abs(run.s[tail]).max(axis=0) <= bound)
    assert np.all(np.abs(run.e[tail]).max(axis=0) <= bound)
    if eps == 1e-3:  # s* ≈ 8e-4 < 1e-3: the error must settle to 1e-3 and stay there
        assert run.settling_time(1e-3) < 10.0


def test_converges_to_zero_on_the_exact_nominal_arm() -> None:
    """With D_a = 0 the continuous-time error reaches 0; the sampled loop ends below 1e-6 rad."""
    run = simulate(Boukattaya(2, DT, BoukattayaParams()), NOMINAL, 10.0, disturbance=False)
    # 1e-6 rad: 1000× below the 1e-3 settling threshold and 1000× below s* of the perturbed
    # run, while the sampled residual measured is ~3e-8 rad.
    assert np.abs(run.e[run.t >= 8.0]).max() < 1e-6
    assert np.abs(run.d_a).max() < 1e-12  # the test model really is exact


# ---------------------------------------------------------------------------------------------
# Parameters and interface
# ---------------------------------------------------------------------------------------------


def test_defaults_are_example_2_values_and_identity() -> None:
    """Default gains are those printed after Eq. 57; name and label are fixed."""
    p = BoukattayaParams()
    assert (p.alpha, p.beta, p.xi, p.b1, p.b2, p.k) == (2.0, 5.0 / 3.0, 2.0, 1.0, 1.0, 2.0)
    assert (p.lambda0, p.lambda1, p.lambda2) == (1.0, 1.0, 1.0)
    assert (p.b0_init, p.b1_init, p.b2_init) == (0.0, 0.0, 0.0)
    ctrl = Boukattaya(2, DT, p)
    assert (ctrl.name, ctrl.label) == ("boukattaya", "Boukattaya et al.")
    np.testing.assert_array_equal(ctrl.adaptive_gains, np.zeros((3, 2)))


@pytest.mark.parametrize(
    ("changes", "match"),
    [
        ({"beta": 2.0}, r"1 < β' < 2"),
        ({"beta": 1.0}, r"1 < β' < 2"),
        ({"alpha": 1.5}, r"α' > β'"),
        ({"k": 0.0}, r"invalid k = 0.0: must be > 0"),
        ({"xi": -1.0}, r"invalid xi"),
        ({"b2": 0.0}, r"invalid b2"),
        ({"lambda1": -0.1}, r"invalid lambda1 .* >= 0"),
        ({"b0_init": -1.0}, r"invalid b0_init"),
        ({"boundary_layer": -1e-3}, r"invalid boundary_layer .* >= 0"),
        ({"k": float("nan")}, r"must be finite"),
        ({"k": "2"}, r"must be a real number"),
        ({"xi": True}, r"must be a real number"),
    ],
)
def test_invalid_parameters_raise(changes: dict, match: str) -> None:
    """Each violated constraint raises InvalidParameter naming it."""
    with pytest.raises(InvalidParameter, match=match):
        BoukattayaParams(**changes)


def test_from_dict_builds_and_rejects_unknown_keys() -> None:
    """from_dict accepts parameter names and lists the valid ones for an unknown key."""
    assert BoukattayaParams.from_dict({"k": 3, "boundary_layer": 0}) == BoukattayaParams(
        k=3.0, boundary_layer=0.0
    )
    with pytest.raises(ScenarioError, match=r"'gamma'.*valid keys are: alpha, beta"):
        BoukattayaParams.from_dict({"gamma": 1.0})
    with pytest.raises(ValueError, match="α' > β'"):  # InvalidParameter is a ValueError
        BoukattayaParams.from_dict({"alpha": 1.2})
