"""Cost of one simulated control period against Pinocchio's own cost (issue 7).

For each robot (the two-link arm of Example 2, UR5, Panda with its fingers locked and a
generated serial chain of ``--chain`` revolute joints), all in one process:

* floor: only the Pinocchio calls one period needs — four ``pin.aba`` of the perturbed plant
  (the RK4 stages; the joint torque, friction included, is precomputed) and the nominal terms
  of the controller once (``crba`` + ``nonLinearEffects`` + Cholesky ``decompose`` +
  ``computeMinv``);
* full: the closed loop FTSMC + FVECDO with logging, through the normal ``simulate()`` path
  (``scenario.prepare`` / ``run_prepared``);
* controller: ``FTSMC.update`` alone (nominal terms included), replayed on the measurements
  and reference samples recorded during a full run.

Each figure is the median over ``--repeats`` runs of ``--duration`` simulated seconds at
dt = 1 ms. Printed: µs per period, real-time factor (simulated / wall time) and full/floor.

    /work/venv/bin/python benchmarks/bench_sim.py [--out benchmarks/results.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftsmc_pin.scenario import load_scenario, prepare, robot_scenario, run_prepared

HERE = Path(__file__).resolve().parent


def chain_urdf(n: int, folder: Path) -> Path:
    """A serial chain of ``n`` revolute joints (axes z, y, y, z, y, y, ...), 0.2 m links of
    1 kg, limits ±2.5 rad, 200 N·m effort; written to ``folder/chain{n}.urdf``."""
    axes = ("0 0 1", "0 1 0", "0 1 0")
    links = ['<link name="base"/>']
    joints = []
    parent = "base"
    for i in range(n):
        name = f"link{i + 1}"
        links.append(
            f'<link name="{name}"><inertial><origin xyz="0 0 0.1"/><mass value="1.0"/>'
            '<inertia ixx="0.004" iyy="0.004" izz="0.001" ixy="0" ixz="0" iyz="0"/>'
            "</inertial></link>"
        )
        offset = "0 0 0.05" if i == 0 else "0 0 0.2"
        joints.append(
            f'<joint name="joint{i + 1}" type="revolute"><parent link="{parent}"/>'
            f'<child link="{name}"/><origin xyz="{offset}"/><axis xyz="{axes[i % 3]}"/>'
            '<limit lower="-2.5" upper="2.5" effort="200" velocity="10"/></joint>'
        )
        parent = name
    links.append('<link name="tool"/>')
    joints.append(
        f'<joint name="tool_joint" type="fixed"><parent link="{parent}"/><child link="tool"/>'
        '<origin xyz="0 0 0.2"/></joint>'
    )
    path = folder / f"chain{n}.urdf"
    path.write_text(f'<robot name="chain{n}">' + "".join(links + joints) + "</robot>")
    return path


def _prepared(label: str, source: str | None, duration: float):
    if source is None:
        return prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=duration)
    return prepare(robot_scenario(source, duration=duration), controllers=["ftsmc"])


def _state(prep):
    """A representative state: the initial one of the scenario, 0.1 rad/s on every joint."""
    system = prep.system
    q = np.asarray(system.q0, dtype=float)
    v = np.full(q.size, 0.1)
    return q, v


def bench_floor(prep, n_steps: int, repeats: int) -> list[float]:
    """Seconds per period of the Pinocchio calls alone (see the module docstring)."""
    plant, model = prep.system.plant, prep.system.model
    q, v = _state(prep)
    qp = plant.configuration(q)
    qn = model.configuration(q)
    tau = np.full(q.size, 1.0)
    if getattr(plant, "_has_friction", False):
        tau = tau + plant.friction_torque(v)
    pm, pd = plant.model, plant.data
    nm, nd = model.model, model.data
    aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
    decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
    out = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n_steps):
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            crba(nm, nd, qn)
            nle(nm, nd, qn, v)
            decompose(nm, nd)
            minv(nm, nd)
        out.append((time.perf_counter() - start) / n_steps)
    return out


def bench_full(prep, repeats: int) -> tuple[list[float], object]:
    """Seconds per period of the closed loop through ``run_prepared``; also the last Result."""
    out = []
    res = None
    for _ in range(repeats):
        start = time.perf_counter()
        res = run_prepared(prep, "ftsmc")
        wall = time.perf_counter() - start
        out.append(wall / len(res.t))
    return out, res


def bench_controller(prep, repeats: int) -> list[float]:
    """Seconds per ``FTSMC.update`` replayed on the inputs recorded from one closed loop."""
    ctrl = prep.controllers["ftsmc"]
    model = prep.system.model
    recorded = []
    original = ctrl.update

    def recording(measurement, reference, model_):
        recorded.append((measurement, reference))
        return original(measurement, reference, model_)

    ctrl.update = recording
    try:
        run_prepared(prep, "ftsmc")
    finally:
        del ctrl.update
    out = []
    update = ctrl.update
    for _ in range(repeats):
        ctrl.reset()
        start = time.perf_counter()
        for measurement, reference in recorded:
            update(measurement, reference, model)
        out.append((time.perf_counter() - start) / len(recorded))
    return out


def run(duration: float, repeats: int, chain: int) -> dict:
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        systems = [
            ("two_link_arm", None),
            ("ur5", "ur5"),
            ("panda", "panda"),
            (f"chain{chain}", str(chain_urdf(chain, Path(tmp)))),
        ]
        for label, source in systems:
            prep = _prepared(label, source, duration)
            nv = prep.system.model.nv
            n_steps = int(round(duration / prep.options.dt)) + 1
            floor = statistics.median(bench_floor(prep, n_steps, repeats))
            full_runs, res = bench_full(prep, repeats)
            full = statistics.median(full_runs)
            ctrl = statistics.median(bench_controller(prep, repeats))
            dt = prep.options.dt
            results[label] = {
                "nv": nv,
                "status": res.status,
                "floor_us": floor * 1e6,
                "full_us": full * 1e6,
                "controller_us": ctrl * 1e6,
                "ratio_full_floor": full / floor,
                "rtf_full": dt / full,
                "rtf_floor": dt / floor,
                "max_abs_error_end_rad": float(np.max(np.abs(res.q[-1] - res.q_des[-1]))),
            }
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "results.json", help="JSON output")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="repeats (median reported)")
    parser.add_argument("--chain", type=int, default=12, help="joints of the generated chain")
    args = parser.parse_args(argv)
    results = run(args.duration, args.repeats, args.chain)
    header = (
        f"{'system':<14}{'nv':>3}{'floor µs':>10}{'full µs':>10}{'ctrl µs':>10}"
        f"{'full/floor':>11}{'RTF full':>10}{'status':>11}"
    )
    print(header)
    for label, r in results.items():
        print(
            f"{label:<14}{r['nv']:>3}{r['floor_us']:>10.1f}{r['full_us']:>10.1f}"
            f"{r['controller_us']:>10.1f}{r['ratio_full_floor']:>11.2f}{r['rtf_full']:>10.1f}"
            f"{r['status']:>11}"
        )
    payload = {
        "duration_s": args.duration,
        "repeats": args.repeats,
        "dt_s": 1e-3,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "machine": platform.machine(),
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
