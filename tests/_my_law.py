"""A controller written the way docs/controller.md ("Change the controller") says: one file.

A boundary-layer sliding mode law, s = Ξ2 + c Ξ1, u = −h⁻¹ [G + c Ξ2 + k s + K tanh(s/ε)],
written once as a compiled function over (gains record, state, io) and wrapped in a
:class:`~ftsmc_pin.controllers.base.CompiledController`. Nothing outside this file is edited;
:func:`register` adds it to the scenario files' controller types.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ftsmc_pin.controllers.base import (
    CompiledController,
    float_dtype,
    io_inputs,
    io_outputs,
    no_observer,
    record,
    torque,
)
from ftsmc_pin.scenario import register_controller

#: Gains of one joint: slope c [1/s], linear gain k [1/s], switching gain K [rad/s²], layer ε.
MY_DTYPE = float_dtype("c", "k", "K", "eps")


@numba.njit(cache=True)
def my_step(params, state, io):
    """u = −h⁻¹ [G + c Ξ2 + k s + K tanh(s/ε)] for every joint."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = io_inputs(io, nv)
    tau, s_out, d_hat, obs_error = io_outputs(io, nv)
    bracket = np.empty(nv)
    for i in range(nv):
        p = params[i]
        e1, e2 = q[i] - q_des[i], v[i] - v_des[i]
        s = e2 + p.c * e1
        bracket[i] = g[i] - a_des[i] + p.c * e2 + p.k * s + p.K * math.tanh(s / p.eps)
        s_out[i] = s
    no_observer(d_hat, obs_error)
    torque(h_inv, bracket, -1.0, tau)
    return 0


class MySMC(CompiledController):
    """The law above for ``nv`` joints at period ``dt`` [s]."""

    name = "my_smc"
    label = "boundary-layer SMC (example)"
    law = my_step

    def __init__(self, nv: int, dt: float, c=5.0, k=5.0, K=2.0, eps=0.01, name=None) -> None:
        super().__init__(nv, dt, name=name)
        self.law_params = record(MY_DTYPE, self.nv, c=c, k=k, K=K, eps=eps)
        self.law_state = np.zeros(0)

    def reset(self) -> None:
        """Stateless."""


def register() -> None:
    """Make ``type = "my_smc"`` available in scenario files."""
    register_controller(
        "my_smc", lambda spec, nv, dt: MySMC(nv, dt, **dict(spec.options), name=spec.name)
    )
