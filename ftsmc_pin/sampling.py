r"""Sampling the fixed-time law: the paper's explicit scheme against the implicit one.

The FTSMC and the FVECDO are continuous-time laws; at the 1 ms control period the paper
evaluates them explicitly (Eq. 30 at s_k, the observer's correction by explicit Euler). The
implicit scheme (``discretization="implicit"``, `ftsmc_pin.controllers.ftsmc`) computes
the reaching term from the state it produces instead. This module holds the studies that
compare the two, run by ``benchmarks/sampling_study.py`` for docs/sampling.md, and its figure:

* `scenario_variant`: a shipped scenario with other controllers (e.g. the FTSMC in both
  discretizations) and another initial state;
* `replay_observer`: the FVECDO alone, fed the logged signals of a
  [`Result`][ftsmc_pin.result.Result], from
  a chosen initial observer error Θ̃1(0);
* `arm_far_field`: the two-link arm of Example 2 from large joint velocities;
* `sampling_figure`: tracking error (log scale) and torque, with a zoom on the last
  samples where the explicit law alternates every period.

The control laws are not here: each exists once, in its compiled module.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InvalidParameter
from .interfaces import FloatArray
from .observer import FVECDO, Discretization
from .params import ObserverParams
from .result import Result
from .scenario import Scenario, parse_scenario, resolve_scenario_path
from .scenario.file import tomllib


def scenario_variant(
    name: str,
    controllers: Sequence[Mapping[str, Any]],
    *,
    duration: float | None = None,
    q0: Sequence[float] | None = None,
    v0: Sequence[float] | None = None,
) -> Scenario:
    """A shipped (or given) scenario file with its ``[[controllers]]`` replaced.

    Args:
        name: scenario name or path (as for
            [`ftsmc_pin.scenario.load_scenario`][ftsmc_pin.scenario.load_scenario]).
        controllers: the ``[[controllers]]`` tables, e.g.
            ``[{"type": "ftsmc", "name": "implicit", "discretization": "implicit"}]``.
        duration: another duration [s].
        q0, v0: another initial state [rad], [rad/s] (both or neither).
    """
    path = resolve_scenario_path(name)
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    data["controllers"] = [dict(c) for c in controllers]
    data.pop("initial_conditions", None)
    if duration is not None:
        data["duration"] = float(duration)
    if (q0 is None) != (v0 is None):
        raise InvalidParameter("q0/v0", (q0, v0), "give both initial q and v, or neither")
    if q0 is not None and v0 is not None:
        data["initial"] = {"q": [float(x) for x in q0], "v": [float(x) for x in v0]}
    return parse_scenario(data, default_name=path.stem)


@dataclass(frozen=True)
class ObserverReplay:
    """The FVECDO run alone on a logged run (arrays (N, nv), one row per control instant).

    Attributes:
        theta1_tilde: observer error Θ̃1 [rad/s].
        d_hat: disturbance estimate D̂a [rad/s²].
    """

    theta1_tilde: FloatArray
    d_hat: FloatArray

    def periods_to_zero(self, tol: float = 0.0) -> int | None:
        """First instant after which max_j |Θ̃1| ≤ ``tol`` until the end (None if never)."""
        inside = np.all(np.abs(self.theta1_tilde) <= tol, axis=1)
        if not inside[-1]:
            return None
        outside = np.flatnonzero(~inside)
        return 0 if outside.size == 0 else int(outside[-1] + 1)


def replay_observer(
    result: Result,
    model: Any,
    observer: ObserverParams,
    theta1_tilde0: float | Sequence[float],
    discretization: Discretization,
    dt: float,
) -> ObserverReplay:
    """Feed the FVECDO the logged signals of ``result``, started with the error Θ̃1(0).

    At instant k the observer gets Ξ2 = q̇ − ẏ_des, G = g(x) − ÿ_des and h(x) of the nominal
    ``model`` at the logged state, and the torque applied over the previous period (the
    finite-difference acceleration source), exactly as inside the closed loop.

    Args:
        result: a run logged at every period (``log_every = 1``).
        model: the nominal model of that run (``terms(q, v) -> (g, h, h⁻¹)``).
        observer: the observer gains.
        theta1_tilde0: initial observer error Θ̃1(0) [rad/s] (Θ̂1(0) = −Θ̃1(0), Ξ̂2(0) = Ξ2(0)).
        discretization: ``"explicit"`` or ``"implicit"``.
        dt: control period of the run [s].
    """
    nv = result.nv
    obs = FVECDO(nv, dt, observer, "finite_difference", discretization)
    obs.reset(theta1_hat0=-np.broadcast_to(np.asarray(theta1_tilde0, dtype=float), (nv,)))
    n = result.t.size
    tilde = np.empty((n, nv))
    d_hat = np.empty((n, nv))
    prev_tau = np.zeros(nv)
    for k in range(n):
        terms = model.terms(result.q[k], result.v[k])
        out = obs.update(result.v[k] - result.v_des[k], terms.g - result.a_des[k], terms.h,
                         prev_tau)  # fmt: skip
        tilde[k], d_hat[k] = out.theta1_tilde, out.d_hat
        prev_tau = result.tau[k]
    return ObserverReplay(tilde, d_hat)


#: The FTSMC of Example 2 in the two discretizations, as ``[[controllers]]`` tables.
FTSMC_BOTH: tuple[dict[str, Any], ...] = (
    {"type": "ftsmc", "name": "explicit", "preset": "example2"},
    {"type": "ftsmc", "name": "implicit", "preset": "example2", "discretization": "implicit"},
)


@dataclass(frozen=True)
class FarFieldRun:
    """One far-field run: controller, initial joint velocity, status and metrics."""

    controller: str
    v0: tuple[float, ...]
    status: str
    settling_time_s: float | None
    max_torque_nm: float | None


def arm_far_field(
    speeds: Sequence[float] = (50.0, 100.0, 300.0, 1000.0),
    duration: float = 10.0,
    controllers: Sequence[Mapping[str, Any]] = FTSMC_BOTH,
) -> list[FarFieldRun]:
    """Example 2's arm (its scenario, q(0) = (1, 0.2) rad) from q̇(0) = (±V, ±V) rad/s.

    Every sign pattern of each speed V; the settling time is to the scenario's 1e-3 rad band.
    """
    from .metrics import compute_metrics
    from .scenario import prepare, run_prepared

    prep = prepare(scenario_variant("paper_example2", controllers, duration=duration))
    runs = []
    for speed in speeds:
        for signs in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            v0 = np.array(signs, dtype=float) * float(speed)
            for name in prep.controllers:
                res = run_prepared(prep, name, v0=v0)
                m = compute_metrics(res)
                runs.append(FarFieldRun(name, tuple(v0), m.status, m.settling_time_s,
                                        m.max_torque_nm))  # fmt: skip
    return runs


def sampling_figure(
    results: Mapping[str, Result], path: str | Path, zoom: float = 0.04, joint: int = 0
) -> Path:
    """Tracking error max_j |Ξ1| on a log scale and the torque of ``joint``, one line per
    controller, with an inset on the last ``zoom`` seconds (the period-two chatter).

    Args:
        results: label → Result (same scenario).
        path: the PNG to write.
        zoom: length of the zoomed window at the end of the run [s].
        joint: the joint whose torque is drawn.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_e, ax_t) = plt.subplots(1, 2, figsize=(12, 4.4))
    inset = ax_t.inset_axes([0.4, 0.06, 0.57, 0.36])
    peaks = []
    for label, res in results.items():
        top = 3 if "implicit" in label else 2  # the implicit law's lines over the others
        err = np.max(np.abs(res.q - res.q_des), axis=1)
        ax_e.semilogy(res.t, np.maximum(err, 1e-16), lw=0.9, label=label, zorder=top)
        line = ax_t.plot(res.t, res.tau[:, joint], lw=0.7, label=label, zorder=top)[0]
        end = res.t >= res.t[-1] - zoom
        inset.plot(res.t[end], res.tau[end, joint], lw=0.9, marker=".", ms=2.5,
                   color=line.get_color(), zorder=top)  # fmt: skip
        peaks.append(float(np.percentile(np.abs(res.tau[:, joint]), 99.5)))
    ax_e.set_xlabel("t [s]")
    ax_e.set_ylabel("max over joints |Ξ1| [rad]")
    ax_e.set_ylim(1e-12, 10)
    ax_e.grid(True, which="major", alpha=0.3)
    ax_e.legend(fontsize=8, loc="upper right")
    ax_e.set_title("tracking error")
    lim = 1.15 * max(peaks) if peaks and math.isfinite(max(peaks)) else None
    if lim:
        ax_t.set_ylim(-lim, lim)
    ax_t.set_xlabel("t [s]")
    ax_t.set_ylabel(f"τ{joint + 1} [N·m]")
    ax_t.set_title(f"torque of joint {joint + 1} (peaks beyond the 99.5th percentile cut)")
    ax_t.grid(True, alpha=0.3)
    inset.set_title(f"last {zoom * 1e3:g} ms", fontsize=8)
    inset.tick_params(labelsize=7)
    inset.xaxis.set_major_locator(plt.MaxNLocator(4))
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


__all__ = [
    "FTSMC_BOTH",
    "FarFieldRun",
    "ObserverReplay",
    "arm_far_field",
    "replay_observer",
    "sampling_figure",
    "scenario_variant",
]
