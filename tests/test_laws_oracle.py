"""Each compiled law against the NumPy transcription of the paper (tests/_oracle.py).

Both run from the same inputs, period after period, on a coupled 3-joint model whose M0 and
g(x) change at every period; the torques, sliding variables and observer estimates must agree
within ``RTOL`` of their scale. Tolerance: the two compute the same expressions in a different
order, so each result differs by a few units in the last place of its largest term (≈ 1e-16
relative); the observer's recursion and χ(s)^φ(s) (up to ~e^8 here) amplify that by at most
~1e3 over the run, hence 1e-12 relative to the scale of the compared quantity.

A deliberate one-term change of each law (one gain of the compiled record multiplied by 3,
as a researcher editing ``3.0 * alpha5 * s`` would do) must break the agreement: the
comparison can fail.
"""

from __future__ import annotations

import numpy as np
import pytest
from _oracle import (
    OracleBoukattaya,
    OracleComputedTorque,
    OracleFTSMC,
    OracleLiCai,
    OracleStandIn,
    OracleYangYang,
)

from ftsmc_pin import bounds
from ftsmc_pin.controllers.boukattaya import Boukattaya, BoukattayaParams
from ftsmc_pin.controllers.computed_torque import ComputedTorqueParams, ComputedTorquePD
from ftsmc_pin.controllers.ftsmc import FTSMC
from ftsmc_pin.controllers.li_cai import LiCai, LiCaiParams
from ftsmc_pin.controllers.variable_exponent import VariableExponentParams, VariableExponentStandIn
from ftsmc_pin.controllers.yang_yang import YangYang, YangYangParams
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample
from ftsmc_pin.params import ObserverParams, SlidingParams, example2

DT = 1e-3  # [s]
NV = 3
STEPS = 300
RTOL = 1e-12


class RandomModel:
    """A ControlModel with a random SPD M0(q) and drift g(x), smooth in the state."""

    nv = NV

    def __init__(self, seed: int) -> None:
        rng = np.random.default_rng(seed)
        a = rng.normal(size=(NV, NV))
        self.base = a @ a.T + NV * np.eye(NV)
        self.coupling = rng.normal(size=(NV, NV)) * 0.3
        self.w = rng.normal(size=NV)

    def terms(self, q: np.ndarray, v: np.ndarray) -> NominalTerms:
        c = np.cos(q)
        m0 = self.base + np.diag(c) @ (self.coupling @ self.coupling.T) @ np.diag(c)
        g = -9.8 * np.sin(q + self.w) - 0.1 * v * np.abs(v)
        return NominalTerms(g=g, h=np.linalg.inv(m0), h_inv=m0)


def _inputs(seed: int, scale: float):
    """Measurements, references and applied torques of a run (random, smooth in time)."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS) * DT
    phase = rng.uniform(0, 2 * np.pi, NV)
    ref_q = 0.5 * np.sin(2 * t[:, None] + phase)
    ref_v = np.cos(2 * t[:, None] + phase)
    ref_a = -2 * np.sin(2 * t[:, None] + phase)
    q = ref_q + scale * (0.3 * np.cos(5 * t[:, None] + phase) + 0.05 * rng.normal(size=(STEPS, NV)))
    v = ref_v + scale * (0.8 * np.sin(3 * t[:, None]) + 0.1 * rng.normal(size=(STEPS, NV)))
    tau = 5 * rng.normal(size=(STEPS, NV))
    a = rng.normal(size=(STEPS, NV))
    return t, q, v, ref_q, ref_v, ref_a, tau, a


def _compare(ctrl, oracle, seed: int, scale: float = 1.0, accelerometer: bool = False) -> None:
    model = RandomModel(seed)
    t, q, v, ref_q, ref_v, ref_a, tau, a = _inputs(seed + 1, scale)
    ctrl.reset()
    for k in range(STEPS):
        applied = tau[k - 1] if k else np.zeros(NV)
        meas_a = a[k] if accelerometer else None
        meas = Measurement(t=t[k], q=q[k], v=v[k], tau_applied=applied, a=meas_a)
        ref = ReferenceSample(q=ref_q[k], v=ref_v[k], a=ref_a[k])
        got = ctrl.update(meas, ref, model)
        terms = model.terms(q[k], v[k])
        want = oracle.update(
            t[k], q[k], v[k], ref_q[k], ref_v[k], ref_a[k], terms.g, terms.h, terms.h_inv,
            applied, meas_a,
        )  # fmt: skip
        scale_tau = np.max(np.abs(want)) + 1.0
        np.testing.assert_allclose(got, want, rtol=0, atol=RTOL * scale_tau, err_msg=f"τ at k={k}")
        if not np.all(np.isnan(ctrl.signals.s)):
            np.testing.assert_allclose(
                ctrl.signals.s, oracle.s, rtol=0, atol=RTOL * (np.max(np.abs(oracle.s)) + 1.0)
            )
        obs = getattr(oracle, "obs", None)
        if obs is not None:
            d_scale = np.max(np.abs(obs.d_hat)) + 1.0
            np.testing.assert_allclose(ctrl.signals.d_hat, obs.d_hat, rtol=0, atol=RTOL * d_scale)
            np.testing.assert_allclose(
                ctrl.signals.obs_error, obs.theta1_tilde, rtol=0, atol=RTOL * d_scale
            )


def _ftsmc_pair(sliding: SlidingParams, observer: ObserverParams, accel: str = "finite_difference",
                theta1_hat0=None):  # fmt: skip
    ctrl = FTSMC(NV, DT, observer=observer, sliding=sliding, acceleration=accel, t_obs=0.15,
                 theta1_hat0=theta1_hat0)  # fmt: skip
    hat0 = None if theta1_hat0 is None else np.full(NV, float(theta1_hat0))
    oracle = OracleFTSMC(
        observer.broadcast(NV), sliding.broadcast(NV), sliding, DT, 0.15,
        measured=accel == "measured", theta1_hat0=hat0,
    )  # fmt: skip
    return ctrl, oracle


OBSERVER, SLIDING2 = example2()
FTSMC_CASES = {
    "eq30": (SLIDING2, {}),
    "eq30-example1": (SlidingParams(), {}),
    "eq22": (SLIDING2.with_overrides(reaching_law="eq22", alpha4=1.3), {}),
    "smooth_sign": (SLIDING2.with_overrides(smooth_sign=True), {}),
    "high_degree_limit": (SLIDING2.with_overrides(high_degree_limit=3.0), {}),
    "per_joint_gains": (SLIDING2.with_overrides(alpha5=(1.0, 2.0, 0.5), eta=(2.0, 1.0, 0.0)), {}),
    "measured_acceleration": (SLIDING2, {"accel": "measured"}),
    "observer_error": (SLIDING2, {"theta1_hat0": 0.7}),
}


#: Non-default gains, different in every joint (each within the paper's constraints).
SLIDING_PER_JOINT = SLIDING2.with_overrides(
    theta1=(1.2, 1.5, 2.0), theta2=(0.2, 0.3, 0.45), omega=(1.1, 1.2, 1.4),
    nu1=(0.002, 0.001, 0.01),
    alpha5=(0.7, 1.0, 1.9), alpha6_star=(0.4, 0.6, 1.1), p2=(1.1, 1.25, 1.5),
    lambda2=(0.2, 0.25, 0.4), mu2=(0.08, 0.1, 0.2), c1=(0.3, 0.4, 0.5), c2=(3.0, 5.0, 8.0),
    c3=(0.4, 0.5, 0.8), c4=(1.2, 1.5, 1.9), eta=(1.0, 2.0, 3.0),
)  # fmt: skip
OBSERVER_PER_JOINT = OBSERVER.with_overrides(
    l1=(0.02, 0.03, 0.05), l2=(10.0, 12.0, 15.0), l3=(18.0, 21.0, 25.0), alpha1=(0.8, 1.0, 1.6),
    alpha2=(0.5, 1.0, 2.0), alpha3=(0.7, 1.0, 1.4), p1=(1.2, 1.3, 1.5), lambda1=(0.3, 0.4, 0.6),
    mu1=(0.08, 0.1, 0.12), upsilon=(0.5, 0.6, 0.75),
)  # fmt: skip


@pytest.mark.parametrize("law", ["eq30", "eq22"])
def test_ftsmc_matches_with_per_joint_gains_everywhere(law: str) -> None:
    """Every sliding and observer gain non-default and different per joint (observer started
    off, Θ̂1(0) = 0.6): each joint's gains reach that joint's law."""
    sliding = SLIDING_PER_JOINT.with_overrides(reaching_law=law, alpha4=(1.3, 0.9, 2.0))
    ctrl, oracle = _ftsmc_pair(sliding, OBSERVER_PER_JOINT, theta1_hat0=0.6)
    _compare(ctrl, oracle, seed=7, scale=2.0)


@pytest.mark.parametrize("case", sorted(FTSMC_CASES))
def test_ftsmc_matches_the_paper_equations(case: str) -> None:
    """FTSMC + FVECDO (Eq. 8–10, 16–22, 30), every option, against the NumPy transcription."""
    sliding, extra = FTSMC_CASES[case]
    ctrl, oracle = _ftsmc_pair(sliding, OBSERVER, **extra)
    _compare(ctrl, oracle, seed=11, accelerometer=extra.get("accel") == "measured")


def test_ftsmc_observer_per_joint_gains() -> None:
    """Per-joint observer gains reach their own joint."""
    observer = OBSERVER.with_overrides(alpha1=(1.0, 3.0, 0.5), l3=(21.0, 15.0, 30.0))
    ctrl, oracle = _ftsmc_pair(SLIDING2, observer, theta1_hat0=0.4)
    _compare(ctrl, oracle, seed=5)


BASELINES = {
    "boukattaya": (
        lambda: Boukattaya(NV, DT),
        lambda: OracleBoukattaya(BoukattayaParams(), NV, DT),
    ),
    "boukattaya-sign": (
        lambda: Boukattaya(NV, DT, BoukattayaParams(boundary_layer=0.0, b1_init=0.5)),
        lambda: OracleBoukattaya(BoukattayaParams(boundary_layer=0.0, b1_init=0.5), NV, DT),
    ),
    "li_cai": (lambda: LiCai(NV, DT), lambda: OracleLiCai(LiCaiParams())),
    "yang_yang": (lambda: YangYang(NV, DT), lambda: OracleYangYang(YangYangParams())),
    "yang_yang-as_printed": (
        lambda: YangYang(NV, DT, YangYangParams(variant="as_printed")),
        lambda: OracleYangYang(YangYangParams(variant="as_printed")),
    ),
    "yang_yang-sign_fixed": (
        lambda: YangYang(NV, DT, YangYangParams(variant="sign_fixed")),
        lambda: OracleYangYang(YangYangParams(variant="sign_fixed")),
    ),
    "ve_standin": (
        lambda: VariableExponentStandIn(NV, DT),
        lambda: OracleStandIn(VariableExponentParams()),
    ),
    "computed_torque": (
        lambda: ComputedTorquePD(NV, DT, ComputedTorqueParams(omega_n=(5.0, 10.0, 20.0))),
        lambda: OracleComputedTorque(np.array([25.0, 100.0, 400.0]), np.array([10.0, 20.0, 40.0])),
    ),
}


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_baseline_matches_the_printed_equations(name: str) -> None:
    """Boukattaya (Eq. 55–57), Li & Cai (43–45), Yang & Yang (46–47), the stand-in and computed
    torque against their NumPy transcriptions."""
    make_ctrl, make_oracle = BASELINES[name]
    _compare(make_ctrl(), make_oracle(), seed=3, scale=0.5)


#: (controller factory, oracle factory, gain of the compiled record tripled)
EDITS = {
    "ftsmc": (lambda: _ftsmc_pair(SLIDING2, OBSERVER), "alpha5"),
    "ftsmc-observer": (lambda: _ftsmc_pair(SLIDING2, OBSERVER, theta1_hat0=0.5), "alpha3"),
    "boukattaya": (lambda: (BASELINES["boukattaya"][0](), BASELINES["boukattaya"][1]()), "k"),
    "li_cai": (lambda: (BASELINES["li_cai"][0](), BASELINES["li_cai"][1]()), "c2"),
    "yang_yang": (lambda: (BASELINES["yang_yang"][0](), BASELINES["yang_yang"][1]()), "c1"),
    "ve_standin": (lambda: (BASELINES["ve_standin"][0](), BASELINES["ve_standin"][1]()), "k2"),
    "computed_torque": (
        lambda: (BASELINES["computed_torque"][0](), BASELINES["computed_torque"][1]()),
        "zeta",  # K_d = 2ζω_n triples
    ),
}


@pytest.mark.parametrize("name", sorted(EDITS))
def test_a_one_term_change_of_the_law_is_caught(name: str) -> None:
    """Tripling one gain inside the compiled law (a one-term edit) breaks the comparison."""
    factory, gain = EDITS[name]
    ctrl, oracle = factory()
    getattr(ctrl, "law_gains", ctrl.law_params)[gain] *= 3.0  # the FTSMC's gains: law_gains
    with pytest.raises(AssertionError):
        _compare(ctrl, oracle, seed=11)


def test_t_obs_default_is_eq13() -> None:
    """The oracle comparison above uses T_Obs = 0.15 s; by default the law switches α6 at
    T_Obs of Eq. 13 (4.92 s for the printed gains), for other observer gains too."""
    for observer in (ObserverParams(), ObserverParams(alpha1=3.0, p1=1.6, upsilon=0.4)):
        t_obs = bounds.t_obs(observer)
        ctrl = FTSMC(1, DT, observer=observer)
        assert ctrl.t_obs == pytest.approx(t_obs, rel=1e-15)
        assert ctrl.law_options["t_obs"][0] == pytest.approx(t_obs, rel=1e-15)  # what the law reads
    assert bounds.t_obs(ObserverParams()) == pytest.approx(4.92, abs=0.005)  # PAPER-NOTES
    assert bounds.t_obs(ObserverParams(alpha1=3.0)) < bounds.t_obs(ObserverParams())
