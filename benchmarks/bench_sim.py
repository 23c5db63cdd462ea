"""Cost of one simulated control period against Pinocchio's own cost (issue 7).

For each robot (the two-link arm of Example 2, UR5, Panda with its fingers locked and a
generated serial chain of ``--chain`` revolute joints), all in one process:

* floor: only the Pinocchio calls one period needs — four ``pin.aba`` of the perturbed plant
  (the RK4 stages; the joint torque, friction included, is precomputed) and the nominal terms
  of the controller once (``crba`` + ``nonLinearEffects`` + Cholesky ``decompose`` +
  ``computeMinv``);
* full: the closed loop FTSMC + FVECDO with logging, through the normal ``simulate()`` path
  (``scenario.prepare`` / ``run_prepared``) with the default backend, i.e. the compiled loop
  of ``ftsmc_pin.fastloop`` (it also checks that the run equals the NumPy loop's, bit for bit);
* numpy: the same closed loop with ``backend="numpy"`` (the loop of ``simulate.py``);
* controller: ``FTSMC.update`` alone (nominal terms included, NumPy), replayed on the
  measurements and reference samples recorded during a NumPy run.

Each figure is the median over ``--repeats`` runs of ``--duration`` simulated seconds at
dt = 1 ms, floor, full and NumPy loop measured in turn within each repeat. Printed: µs per
period, real-time factor (simulated / wall time) and full/floor (the median of the
per-repeat ratios).
Also printed: the one-off cost of the compiled loop in a fresh process, with numba's cache
empty (compilation) and filled (loading), measured in subprocesses.

    /work/venv/bin/python benchmarks/bench_sim.py [--out benchmarks/results.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftsmc_pin import fastloop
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


def _with_backend(prep, backend: str):
    return dataclasses.replace(prep, options=dataclasses.replace(prep.options, backend=backend))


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
        run_prepared(_with_backend(prep, "numpy"), "ftsmc")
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


def _identical(a, b) -> bool:
    """Two Results are the same: status, message, and every logged array bit for bit (the
    float64 bits themselves, so −0.0 differs from +0.0 and NaNs must match)."""
    from ftsmc_pin.result import ARRAY_FIELDS

    if (a.status, a.message) != (b.status, b.message):
        return False
    for f in ARRAY_FIELDS:
        x, y = np.asarray(getattr(a, f)), np.asarray(getattr(b, f))
        if x.shape != y.shape or not np.array_equal(
            np.ascontiguousarray(x, dtype=np.float64).view(np.uint64),
            np.ascontiguousarray(y, dtype=np.float64).view(np.uint64),
        ):
            return False
    return True


def compile_cost() -> dict:
    """Seconds for a fresh process to make the compiled loop ready: numba's cache empty (the
    kernels are compiled), then filled (they are loaded). Import of numba included."""
    code = (
        "import time; t = time.perf_counter(); from ftsmc_pin import fastloop; "
        "r = fastloop.check(); print(time.perf_counter() - t); assert not r, r"
    )
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for label in ("cold_s", "warm_s"):
            done = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
            )
            out[label] = float(done.stdout.strip().splitlines()[-1])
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
            # Floor, full and NumPy loop are measured in turn within each repeat, and the
            # ratios are medians of the per-repeat ratios: a burst of load on the shared
            # machine then slows a numerator and its denominator alike.
            floor_runs, full_runs, numpy_runs = [], [], []
            for _ in range(repeats):
                floor_runs += bench_floor(prep, n_steps, 1)
                full_run, res = bench_full(_with_backend(prep, "auto"), 1)
                numpy_run, res_numpy = bench_full(_with_backend(prep, "numpy"), 1)
                full_runs += full_run
                numpy_runs += numpy_run
            floor = statistics.median(floor_runs)
            full = statistics.median(full_runs)
            full_numpy = statistics.median(numpy_runs)
            ratio = statistics.median(f / b for f, b in zip(full_runs, floor_runs, strict=True))
            ratio_numpy = statistics.median(
                f / b for f, b in zip(numpy_runs, floor_runs, strict=True)
            )
            ctrl = statistics.median(bench_controller(prep, repeats))
            dt = prep.options.dt
            results[label] = {
                "nv": nv,
                "status": res.status,
                "backend": "compiled" if not fastloop.check() else "numpy",
                "identical_to_numpy": _identical(res, res_numpy),
                "floor_us": floor * 1e6,
                "full_us": full * 1e6,
                "numpy_us": full_numpy * 1e6,
                "controller_us": ctrl * 1e6,
                "ratio_full_floor": ratio,
                "ratio_numpy_floor": ratio_numpy,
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
    compile_s = compile_cost() if not fastloop.check() else {}
    header = (
        f"{'system':<14}{'nv':>3}{'floor µs':>10}{'full µs':>10}{'full/floor':>11}"
        f"{'RTF full':>10}{'numpy µs':>10}{'numpy/floor':>12}{'ctrl µs':>9}{'same bits':>10}"
    )
    print(header)
    for label, r in results.items():
        print(
            f"{label:<14}{r['nv']:>3}{r['floor_us']:>10.1f}{r['full_us']:>10.1f}"
            f"{r['ratio_full_floor']:>11.2f}{r['rtf_full']:>10.1f}{r['numpy_us']:>10.1f}"
            f"{r['ratio_numpy_floor']:>12.2f}{r['controller_us']:>9.1f}"
            f"{str(r['identical_to_numpy']):>10}"
        )
    if compile_s:
        print(
            f"compiled loop, fresh process: {compile_s['cold_s']:.1f} s with numba's cache "
            f"empty (compilation), {compile_s['warm_s']:.2f} s with it filled (loading)"
        )
    else:
        print(f"compiled loop unavailable: {fastloop.check()}")
    payload = {
        "duration_s": args.duration,
        "repeats": args.repeats,
        "dt_s": 1e-3,
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        "pinocchio": pin.__version__,
        "machine": platform.machine(),
        "compiled_loop": fastloop.check() or "available",
        "compile_s": compile_s,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
