"""The robot gallery: the default scenario on every fixed-base robot of example-robot-data.

``python benchmarks/robot_gallery.py`` (or `gallery_rows`) runs ``robot_scenario(NAME)``
for each robot, both controllers, and tabulates what the default scenario chose and how the
controllers did; a robot the default scenario refuses gets its one-line reason.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from dataclasses import dataclass

import numpy as np

from .errors import FtsmcError
from .metrics import compute_metrics

#: Settling band [rad] and the steady window start [s] of the gallery's verdict.
BAND, STEADY_FROM = 1e-3, 1.0

#: Robots whose URDF gives a link an inertia that violates the triangle inequality: the
#: gallery runs them with the explicit repair (``repair_inertia=True``, ``--repair-inertia``)
#: and its table says so; without it they are refused (NonPhysicalInertia).
NEEDS_INERTIA_REPAIR = ("alex_psyonic_hands", "allegro_left_hand", "allegro_right_hand")


@dataclass
class GalleryRow:
    """One robot: what the default scenario chose and each controller's metrics (or why not)."""

    robot: str
    outcome: str  # "ran" or the error class name
    repaired: tuple[str, ...] = ()  # links whose inertia the repair changed
    message: str = ""
    joints: int = 0
    min_inertia: float = float("nan")
    payload: str = ""
    amplitude: str = ""
    integration: str = ""
    metrics: dict | None = None  # controller -> dict
    wall: float = 0.0


def robot_row(
    name: str, duration: float = 2.0, controllers=("ftsmc", "computed_torque"), plant=None
):
    """Run the default scenario of one robot; never raises an FtsmcError (it is the row).

    ``plant``: the scenario's ``[system] plant`` (None: Pinocchio; "mujoco", or a table such as
    ``{"engine": "mujoco", "integrator": "implicitfast"}``)."""
    from dataclasses import replace

    from .scenario import prepare, robot_scenario, run_prepared

    start = time.perf_counter()
    try:
        with contextlib.redirect_stderr(io.StringIO()):
            sc = robot_scenario(
                name, duration=duration, repair_inertia=name in NEEDS_INERTIA_REPAIR
            )
            if plant is not None:
                sc = replace(sc, system={**sc.system, "plant": plant})
            prep = prepare(sc, controllers=list(controllers))
    except FtsmcError as error:
        return GalleryRow(name, type(error).__name__, str(error), wall=time.perf_counter() - start)
    chosen = sc.defaults
    row = GalleryRow(
        name, "ran", repaired=chosen.repaired_links, joints=len(chosen.joints),
        min_inertia=chosen.min_inertia,
        payload=f"{chosen.payload_mass:.3g} kg", metrics={},
        amplitude=f"{min(chosen.amplitude):.2g}–{max(chosen.amplitude):.2g}"
        if not math.isclose(min(chosen.amplitude), max(chosen.amplitude))
        else f"{chosen.amplitude[0]:.2g}",
    )  # fmt: skip
    for ctrl in controllers:
        res = run_prepared(prep, ctrl)
        integrator = res.info.plant_integrator
        row.integration = (
            f"RK4 × {res.meta['substeps']}" if integrator in (None, "rk4") else integrator
        )
        row.metrics[ctrl] = steady_metrics(res, prep.options.torque_limit)
    row.wall = time.perf_counter() - start
    return row


def steady_metrics(res, torque_limit) -> dict:
    """Settling time to `BAND`, RMS error from `STEADY_FROM`, max |τ|/limit,
    saturated fraction and wall time of one result."""
    m = compute_metrics(res, band=BAND)
    err = res.q - res.q_des
    late = res.t >= STEADY_FROM
    rms = float(np.sqrt(np.mean(err[late] ** 2))) if res.status == "completed" else float("nan")
    if torque_limit is None:
        ratio = float("nan")
    else:
        lim = np.broadcast_to(np.asarray(torque_limit, dtype=float), (res.tau.shape[1],))
        ratio = float(np.max(np.abs(res.tau) / lim))
    return {
        "status": res.status,
        "settling_s": m.settling_time_s,
        "rms_rad": rms,
        "tau_ratio": ratio,
        "saturated": m.saturated_fraction,
        "wall_s": float(res.wall_time),
    }


def _fmt_settle(x) -> str:
    return "never" if x is None else f"{x:.2f}"


def format_rows(rows: list[GalleryRow]) -> str:
    """The Markdown table of the robot gallery (docs/robots.md)."""
    head = (
        "| robot | joints | λ_min(M) [kg·m²] | payload | amplitude [rad] | plant integration "
        "| FTSMC settling [s] | CT settling [s] | FTSMC RMS, t ≥ 1 s [rad] | CT RMS, t ≥ 1 s [rad] "
        "| FTSMC max \\|τ\\|/limit | FTSMC saturated | wall, both runs [s] |\n|" + "---|" * 13
    )
    lines = [head]
    refused = []
    for r in rows:
        if r.outcome != "ran":
            lines.append(f"| {r.robot} | refused: `{r.outcome}` (below) |" + " |" * 11)
            refused.append(f"- **{r.robot}**: {r.message}")
            continue
        f, c = r.metrics["ftsmc"], r.metrics["computed_torque"]
        ratio = "—" if np.isnan(f["tau_ratio"]) else f"{f['tau_ratio']:.2f}"
        mark = f" (inertia repaired: {len(r.repaired)} links)" if r.repaired else ""
        lines.append(
            f"| {r.robot}{mark} | {r.joints} | {r.min_inertia:.2g} | {r.payload} | {r.amplitude} "
            f"| {r.integration} | {_fmt_settle(f['settling_s'])} | {_fmt_settle(c['settling_s'])} "
            f"| {f['rms_rad']:.1e} | {c['rms_rad']:.1e} | {ratio} | {f['saturated']:.0%} "
            f"| {r.wall:.1f} |"
        )
    return "\n".join(lines + ([""] + refused if refused else []))


def format_engine_rows(pinocchio: list[GalleryRow], mujoco: list[GalleryRow]) -> str:
    """The FTSMC's settling time on each engine, side by side (Markdown)."""
    lines = [
        "| robot | joints | Pinocchio plant: settling [s] | MuJoCo plant: settling [s] "
        "| MuJoCo plant integration | MuJoCo: RMS error, t ≥ 1 s [rad] |",
        "|---|---|---|---|---|---|",
    ]
    for a, b in zip(pinocchio, mujoco, strict=True):
        if a.outcome != "ran":
            lines.append(f"| {a.robot} | refused: `{a.outcome}` | | | | |")
            continue
        if b.outcome != "ran":
            settle = _fmt_settle(a.metrics["ftsmc"]["settling_s"])
            lines.append(f"| {a.robot} | {a.joints} | {settle} | refused: `{b.outcome}` | | |")
            continue
        fa, fb = a.metrics["ftsmc"], b.metrics["ftsmc"]
        mark = f" (inertia repaired: {len(a.repaired)} links)" if a.repaired else ""
        lines.append(
            f"| {a.robot}{mark} | {a.joints} | {_fmt_settle(fa['settling_s'])} "
            f"| {_fmt_settle(fb['settling_s'])} | {b.integration} | {fb['rms_rad']:.1e} |"
        )
    return "\n".join(lines)


def fixed_base_robots() -> tuple[str, ...]:
    """Every fixed-base robot of example-robot-data."""
    from .robot.loading import _fixed_base_example_names

    return _fixed_base_example_names()


__all__ = [
    "NEEDS_INERTIA_REPAIR",
    "GalleryRow",
    "fixed_base_robots",
    "format_engine_rows",
    "format_rows",
    "robot_row",
    "steady_metrics",
]
