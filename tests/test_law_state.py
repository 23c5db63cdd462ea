"""The laws' states are read by name: records with boolean flags, no positional layout."""

from __future__ import annotations

import numpy as np

from ftsmc_pin.controllers.boukattaya import B_HAT_DTYPE, Boukattaya
from ftsmc_pin.controllers.ftsmc import FTSMC, JOINT_DTYPE, STATUS_DTYPE, ftsmc_state_size
from ftsmc_pin.interfaces import Measurement, NominalTerms, ReferenceSample
from ftsmc_pin.observer import (
    FVECDO,
    OBSERVER_JOINT_DTYPE,
    OBSERVER_STATUS_DTYPE,
    ObserverState,
)
from ftsmc_pin.params import ObserverParams

NV = 2
DT = 1e-3


class _Model:
    nv = NV

    def terms(self, q, v):
        return NominalTerms(g=-np.sin(q), h=np.eye(NV) * 0.5, h_inv=np.eye(NV) * 2.0)


def _update(ctrl, k: int) -> None:
    t = k * DT
    meas = Measurement(t=t, q=np.array([0.3, -0.2]) + 0.01 * k, v=np.array([0.1, 0.2]),
                       tau_applied=np.array([1.0, -1.0]))  # fmt: skip
    ctrl.update(meas, ReferenceSample(q=np.zeros(NV), v=np.zeros(NV), a=np.zeros(NV)), _Model())


def test_flags_are_booleans_and_every_field_has_a_name() -> None:
    for dtype in (STATUS_DTYPE, OBSERVER_STATUS_DTYPE):
        flags = [n for n in dtype.names if n not in ("t0",)]
        assert all(dtype.fields[n][0] == np.bool_ for n in flags), dtype
    assert set(OBSERVER_JOINT_DTYPE.names) <= set(JOINT_DTYPE.names)  # the observer reads them
    assert B_HAT_DTYPE.names == ("b0_hat", "b1_hat", "b2_hat")


def test_the_ftsmc_state_is_one_array_seen_by_name() -> None:
    """FTSMC.state's records are views of law_state (what the compiled law is given), and its
    observer shows the same memory: the properties read what the law wrote."""
    ctrl = FTSMC(NV, DT, theta1_hat0=0.5)
    assert ctrl.law_state.dtype == np.float64 and ctrl.law_state.size == ftsmc_state_size(NV)
    assert not ctrl.state.status["clock_started"][0]
    assert np.all(np.isnan(ctrl.alpha6))
    for k in range(3):
        _update(ctrl, k)
    status = ctrl.state.status[0]
    assert status["clock_started"] and status["started"] and status["t0"] == 0.0
    np.testing.assert_array_equal(ctrl.u_a, ctrl.state.joints["u_a"])
    np.testing.assert_array_equal(ctrl.observer.d_hat, ctrl.state.joints["d_hat"])
    np.testing.assert_array_equal(ctrl.signals.obs_error, ctrl.observer.theta1_tilde)
    assert np.shares_memory(ctrl.state.joints, ctrl.law_state)
    ctrl.reset()
    assert not ctrl.state.status["clock_started"][0] and not ctrl.state.status["started"][0]
    np.testing.assert_array_equal(ctrl.state.joints["theta1_hat"], 0.5)


def test_a_standalone_observer_has_the_same_parts() -> None:
    obs = FVECDO(NV, DT, ObserverParams())
    assert isinstance(obs.parts, ObserverState)
    assert not obs.parts.status["started"][0]
    obs.update(np.array([0.1, 0.2]), np.zeros(NV), np.eye(NV), np.zeros(NV))
    assert obs.parts.status["started"][0]
    np.testing.assert_array_equal(obs.theta1, obs.parts.joints["theta1"])
    assert np.shares_memory(obs.parts.joints, obs.state)


def test_boukattaya_b_hat_by_name() -> None:
    ctrl = Boukattaya(NV, DT)
    assert ctrl.law_state.dtype == B_HAT_DTYPE
    for k in range(3):
        _update(ctrl, k)
    np.testing.assert_array_equal(ctrl.adaptive_gains[0], ctrl.law_state["b0_hat"])
    assert np.all(ctrl.law_state["b0_hat"] > 0)


def test_a_copied_or_pickled_controller_keeps_one_state() -> None:
    """The named views are made from the state array at each access, so a copy (or a pickle
    sent to a worker) reads and steps its own array, not a detached leftover."""
    import copy
    import pickle

    for ctrl in (copy.deepcopy(FTSMC(NV, DT)), pickle.loads(pickle.dumps(FTSMC(NV, DT)))):
        _update(ctrl, 0)
        _update(ctrl, 1)
        assert np.shares_memory(ctrl.state.joints, ctrl.law_state)
        assert np.shares_memory(ctrl.observer.parts.joints, ctrl.law_state)
        assert ctrl.state.status["clock_started"][0]
        np.testing.assert_array_equal(ctrl.observer.theta1, ctrl.state.joints["theta1"])
