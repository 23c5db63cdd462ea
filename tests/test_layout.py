"""The simulator's layout table: every slot and buffer named once, the logged columns those of
Result, the kernel refusing arrays laid out by other tables, and the logged q_meas."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ftsmc_pin.controllers.computed_torque import ComputedTorquePD
from ftsmc_pin.errors import InvalidParameter
from ftsmc_pin.interfaces import NominalTerms, ReferenceSample
from ftsmc_pin.result import ARRAY_FIELDS, Result
from ftsmc_pin.simulate import SimulationOptions, kernel, layout, simulate
from ftsmc_pin.simulate.layout import BUFFERS, FIELDS, LOGGED, Dims, I, State


def _dims(nv: int = 3) -> Dims:
    return Dims(nv=nv, nq=nv + 1, chunk=5, width=3, rows=7, delay=2, stats=11, recent=5)


def test_every_name_is_one_slot_and_the_buffers_tile_the_workspace():
    """Names are unique; State reads back what it was given, in each kind; the buffers are
    consecutive, sized by their rows, and end where the workspace ends."""
    names = [name for name, _, _ in FIELDS] + [name for name, _ in BUFFERS]
    assert len(names) == len(set(names))
    tables = (np.array([0, 2]), np.array([0, 1]), np.array([3]), np.array([2]))
    state = State(_dims(), tables)
    state["k"], state["noisy"], state["dt"] = 42, True, 1e-3
    assert state["k"] == 42 and state["noisy"] is True and state["dt"] == 1e-3
    assert state["encoder"] is False  # switches start off
    assert np.array_equal(state.iv[layout.I_TABLES :], np.concatenate(tables))
    at = 0
    for name, size_of in BUFFERS:
        assert state.at(name) == at, name
        at += size_of(_dims())
    assert at == state.ws.size
    assert state.iv[I.LAYOUT] == layout.LAYOUT_ID


def test_the_logged_columns_are_the_result_fields_and_come_from_their_buffers():
    """One row of LOGGED per array field of Result after t, in order; each column's source is
    the start of its buffer (plus the io field's offset)."""
    assert tuple(name for name, _, _ in LOGGED) == ARRAY_FIELDS[1:]
    result_fields = {f.name for f in dataclasses.fields(Result)}
    assert set(ARRAY_FIELDS) <= result_fields
    state = State(_dims(), ())
    for column, (_, buffer, field) in enumerate(LOGGED):
        source = int(state.iv[I.LOG_FROM + column])
        if field is None:
            assert source == state.at(buffer)
        else:
            assert state.at("io") <= source < state.at("io") + state.view("io", 10**6).size


def test_the_kernel_refuses_arrays_laid_out_by_other_tables():
    """A wrong LAYOUT slot stops the kernel at once with its own status."""
    state = State(_dims(1), ())
    state["layout"] = layout.LAYOUT_ID + 1
    code = kernel.advance(state.ws, state.iv, np.zeros(0))
    assert code == kernel.R_DONE and state["status"] == kernel.S_BAD_LAYOUT


class _Mass:
    nv = 1

    def terms(self, q, v):
        return NominalTerms(g=np.zeros(1), h=np.eye(1), h_inv=np.eye(1))

    def forward_dynamics(self, q, v, tau):
        return np.asarray(tau, dtype=float).copy()


class _Still:
    nv = 1

    def sample(self, t):
        return ReferenceSample(np.zeros(1), np.zeros(1), np.zeros(1))


@pytest.mark.parametrize("noise", [0.0, 1e-3])
def test_q_meas_is_what_the_controller_received(noise):
    """Ideal sensors: q_meas equals q exactly; with noise, q_meas − q is the seeded noise
    (its standard deviation within 10 % over 2001 samples)."""
    plant = _Mass()
    options = SimulationOptions(2.0, noise_q=noise, seed=3)
    res = simulate(plant, plant, ComputedTorquePD(1, 1e-3), _Still(), [0.2], [0.0], options)
    if noise == 0.0:
        assert np.array_equal(res.q_meas, res.q)
    else:
        assert abs(np.std(res.q_meas - res.q) / noise - 1.0) < 0.1
    assert res.info.delay_periods == 0 and res.info.encoder_resolution is None


def test_a_per_joint_option_of_the_wrong_length_is_refused_by_simulate():
    plant = _Mass()
    options = SimulationOptions(0.1, actuator_time_constant=(1e-3, 2e-3))

    with pytest.raises(InvalidParameter, match="actuator_time_constant"):
        simulate(plant, plant, ComputedTorquePD(1, 1e-3), _Still(), [0.0], [0.0], options)
