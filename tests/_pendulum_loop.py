"""Sampled-data loop on the Example 1 pendulum, shared by the pendulum-controller tests.

Not a test module (pytest collects only ``test_*.py``); imported by name as
``from _pendulum_loop import ...``, which works because ``tests/`` has no ``__init__.py``
and pytest's default ("prepend") import mode puts it on ``sys.path``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ftsmc_pin.controllers.base import Controller
from ftsmc_pin.controllers.li_cai import LiCai
from ftsmc_pin.controllers.yang_yang import YangYang
from ftsmc_pin.interfaces import Measurement, ReferenceSample
from ftsmc_pin.pendulum import Pendulum

DT = 1e-3  # the paper's control period and RK4 step [s]


def reference(t: float) -> ReferenceSample:
    """y_des = sin(πt/2) of Example 1 and its derivatives."""
    w = math.pi / 2
    return ReferenceSample(
        q=np.array([math.sin(w * t)]),
        v=np.array([w * math.cos(w * t)]),
        a=np.array([-w * w * math.sin(w * t)]),
    )


@dataclass
class Trace:
    """Samples of a closed-loop run at the control instants."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    xi1: np.ndarray
    u: np.ndarray
    diverged: bool


def closed_loop(
    controller: Controller, plant: Pendulum, x0: tuple[float, float], duration: float
) -> Trace:
    """Sampled-data loop: control every DT, force held, one RK4 step of DT (paper's setting)."""
    n = round(duration / DT)
    t = np.arange(n + 1) * DT
    q, v, xi1 = np.full(n + 1, np.nan), np.full(n + 1, np.nan), np.full(n + 1, np.nan)
    u = np.full(n, np.nan)
    x = np.array([x0[0], x0[1]], dtype=float)
    tau = np.zeros(1)
    controller.reset()

    def f(y: np.ndarray, force: np.ndarray) -> np.ndarray:
        return np.array([y[1], plant.forward_dynamics(y[:1], y[1:], force)[0]])

    for k in range(n + 1):
        ref = reference(t[k])
        q[k], v[k], xi1[k] = x[0], x[1], x[0] - ref.q[0]
        if k == n:
            break
        meas = Measurement(t=t[k], q=x[:1].copy(), v=x[1:].copy(), tau_applied=tau)
        tau = controller.update(meas, ref, plant)
        u[k] = tau[0]
        if not np.all(np.isfinite(tau)) or np.max(np.abs(x)) > 1e6:
            return Trace(t, q, v, xi1, u, diverged=True)
        k1 = f(x, tau)
        k2 = f(x + 0.5 * DT * k1, tau)
        k3 = f(x + 0.5 * DT * k2, tau)
        k4 = f(x + DT * k3, tau)
        x = x + DT / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        if not np.all(np.isfinite(x)):
            return Trace(t, q, v, xi1, u, diverged=True)
    return Trace(t, q, v, xi1, u, diverged=False)


def settling_time(trace: Trace, band: float) -> float:
    """First instant after which |Ξ1| stays below ``band`` [s]; inf if it never does."""
    outside = np.nonzero(np.abs(trace.xi1) >= band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1] + 1
    return float(trace.t[last]) if last < trace.t.size else math.inf


def s_dot_along_closed_loop(
    ctrl: LiCai | YangYang, plant: Pendulum, t: float, x1: float, x2: float, eps: float
) -> tuple[float, float, float, float, float]:
    """(ṡ by central difference along the true vector field, Ξ1, Ξ2, s, D_a) at one state.

    One ``ctrl.update`` at (t, x1 [rad], x2 [rad/s]) gives u; ṡ is the central difference of
    ``ctrl.sliding_variable`` along (Ξ̇1, Ξ̇2) = (Ξ2, q̈(u) − ÿ_des) with step ``eps`` [s].
    """
    ref = reference(t)
    meas = Measurement(t=t, q=np.array([x1]), v=np.array([x2]), tau_applied=np.zeros(1))
    u = ctrl.update(meas, ref, plant)
    xi1, xi2 = x1 - ref.q[0], x2 - ref.v[0]
    xi2_dot = plant.forward_dynamics(meas.q, meas.v, u)[0] - ref.a[0]

    def s_of(e1: float, e2: float) -> float:
        return float(ctrl.sliding_variable(np.array([e1]), np.array([e2]))[0])

    fd = (
        s_of(xi1 + eps * xi2, xi2 + eps * xi2_dot) - s_of(xi1 - eps * xi2, xi2 - eps * xi2_dot)
    ) / (2 * eps)
    return fd, xi1, xi2, s_of(xi1, xi2), plant.lumped_disturbance(meas.q, meas.v)[0]
