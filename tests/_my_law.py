"""A compiled controller in one file, as docs/controller.md ("Change the controller") shows it.

s = Ξ2 + c Ξ1 and u = −h⁻¹ [G + c Ξ2 + k s + K tanh(s/ε)]: the law, its gains and the class
that the simulator calls. `register` names it ``"my_smc"`` in scenario files.
"""

import math
from dataclasses import dataclass

import numba
import numpy as np

from ftsmc_pin.controllers import base
from ftsmc_pin.scenario import register_controller


@dataclass(frozen=True)
class MyGains:
    """Slope c [1/s], linear gain k [1/s], switching gain K [rad/s²], layer ε [rad/s]."""

    c: float = 5.0
    k: float = 5.0
    K: float = 2.0
    eps: float = 0.01


@numba.njit(cache=True)
def my_step(params, state, io):
    """u = −h⁻¹ [G + c Ξ2 + k s + K tanh(s/ε)] for every joint."""
    nv = params.size
    q, v, q_des, v_des, a_des, g, h, h_inv, tau_applied, a_meas = base.io_inputs(io, nv)
    tau, s, d_hat, obs_error = base.io_outputs(io, nv)
    bracket = np.empty(nv)
    for i in range(nv):
        p = params[i]
        e1, e2 = q[i] - q_des[i], v[i] - v_des[i]
        s[i] = e2 + p.c * e1
        bracket[i] = g[i] - a_des[i] + p.c * e2 + p.k * s[i] + p.K * math.tanh(s[i] / p.eps)
    base.no_observer(d_hat, obs_error)
    base.torque(h_inv, bracket, -1.0, tau)
    return 0


class MySMC(base.StatelessLaw):
    """The law above; ``MySMC(nv, dt, MyGains(c=4.0))``."""

    name, label, law, params_type = "my_smc", "boundary-layer SMC (example)", my_step, MyGains
    dtype = base.float_dtype("c", "k", "K", "eps")


def register() -> None:
    """Make ``type = "my_smc"`` available in scenario files (its options are MyGains')."""
    register_controller(
        "my_smc", lambda spec, nv, dt: MySMC(nv, dt, MyGains(**spec.options), name=spec.name)
    )
