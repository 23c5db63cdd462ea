"""Cost of one simulated control period against Pinocchio's own cost, for every controller.

For each robot (the two-link arm of Example 2, UR5 and Panda with its fingers locked), all in
one process, and for every library controller (the FTSMC with its FVECDO, Boukattaya et al.,
Li & Cai, Yang & Yang, the variable-exponent stand-in and computed torque):

* floor: only the Pinocchio calls one period needs — four ``pin.aba`` of the perturbed plant
  (the RK4 stages) and the nominal terms of the controller once (``crba`` +
  ``nonLinearEffects`` + Cholesky ``decompose`` + ``computeMinv``);
* full: the closed loop with logging through the normal ``simulate()`` path
  (``scenario.prepare`` / ``run_prepared``);

floor and full measured in turn within each repeat, in CPU time of the process (so that the
other jobs of a shared machine do not count; the fresh-process commands below are timed on
the wall clock); printed: µs per period and full/floor (the median of the per-repeat
ratios, 9 repeats by default, so that one reading decides; the
smallest and largest ratio in brackets show how noisy the machine was). Also printed:

* the pendulum of Example 1 (no Pinocchio: the whole period but the law is compiled), µs per
  period, and with ``--baseline PATH`` (a checkout of the NumPy-loop implementation, commit
  86620ef) the same period in that checkout's NumPy loop, measured in a subprocess, and the
  speed-up;
* ``FTSMC.update`` called from Python on the two-link arm (nominal terms included);
* the implicit discretization's cost (issue 17): the compiled implicit step (reaching law and
  observer correction, `implicit_sliding` and
  `implicit_error_step`) against the explicit terms it replaces, per
  joint and period, on the values of s and Θ̃1 of a recorded Example 2 run and on |x| log-uniform
  in [1e-6, 1e6]; and Example 2's closed loop with each discretization;
* the first ``ftsmc-pin run`` (the default command, figures and HTML included) in a fresh
  process with the numba cache empty: the compile time the run prints and its wall time; then
  the same command with the cache filled (and, with ``--baseline``, the baseline's warm
  command).

    python benchmarks/bench_sim.py [--out benchmarks/results.json] [--baseline [../old]]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pinocchio as pin

from ftsmc_pin._jit import jit
from ftsmc_pin.controllers.boukattaya import Boukattaya
from ftsmc_pin.controllers.computed_torque import ComputedTorquePD
from ftsmc_pin.controllers.ftsmc import FTSMC, implicit_sliding, reaching_term
from ftsmc_pin.controllers.li_cai import LiCai
from ftsmc_pin.controllers.variable_exponent import VariableExponentStandIn
from ftsmc_pin.controllers.yang_yang import YangYang
from ftsmc_pin.interfaces import Measurement, ReferenceSample
from ftsmc_pin.observer import error_rate_scalar, implicit_error_step
from ftsmc_pin.scenario import load_scenario, prepare, robot_scenario, run_prepared

HERE = Path(__file__).resolve().parent
#: The previous implementation (a NumPy loop), the default of ``--baseline``.
BASELINE_COMMIT = "86620ef"

#: Every library controller, built for nv joints at dt.
CONTROLLERS = {
    "ftsmc": lambda nv, dt: FTSMC.from_preset("example2", nv, dt),
    "boukattaya": lambda nv, dt: Boukattaya(nv, dt),
    "li_cai": lambda nv, dt: LiCai(nv, dt),
    "yang_yang": lambda nv, dt: YangYang(nv, dt),
    "ve_standin": lambda nv, dt: VariableExponentStandIn(nv, dt),
    "computed_torque": lambda nv, dt: ComputedTorquePD(nv, dt),
}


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
    if plant.fast_path().friction is not None:  # the kernel adds it before each pin.aba
        tau = tau + plant.friction_torque(v)
    pm, pd = plant.model, plant.data
    nm, nd = model.model, model.data
    aba, crba, nle = pin.aba, pin.crba, pin.nonLinearEffects
    decompose, minv = pin.cholesky.decompose, pin.cholesky.computeMinv
    out = []
    for _ in range(repeats):
        start = time.process_time()
        for _ in range(n_steps):
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            aba(pm, pd, qp, v, tau)
            crba(nm, nd, qn)
            nle(nm, nd, qn, v)
            decompose(nm, nd)
            minv(nm, nd)
        out.append((time.process_time() - start) / n_steps)
    return out


def _prepared(source: str | None, duration: float):
    """The two-link arm of Example 2 (``source`` None) or the default robot scenario, with
    every library controller."""
    if source is None:
        prep = prepare(load_scenario("paper_example2"), controllers=["ftsmc"], duration=duration)
    else:
        prep = prepare(robot_scenario(source, duration=duration), controllers=["ftsmc"])
    nv, dt = prep.system.model.nv, prep.options.dt
    prep.controllers.clear()
    for name, make in CONTROLLERS.items():
        prep.controllers[name] = make(nv, dt)
    return prep


def bench_full(prep, name: str) -> tuple[float, object]:
    """Seconds per period of the closed loop through ``run_prepared``; also the Result."""
    start = time.process_time()
    res = run_prepared(prep, name)
    return (time.process_time() - start) / len(res.t), res


def bench_update(prep, repeats: int, n: int = 2000) -> float:
    """Seconds per ``FTSMC.update`` from Python (nominal terms included) along a recorded run."""
    ctrl = prep.controllers["ftsmc"]
    res = run_prepared(prep, "ftsmc")
    model = prep.system.model
    k = min(n, len(res.t))
    inputs = [
        (
            Measurement(t=res.t[i], q=res.q[i], v=res.v[i], tau_applied=res.tau[i - 1] if i else
                        np.zeros(res.nv)),
            ReferenceSample(q=res.q_des[i], v=res.v_des[i], a=res.a_des[i]),
        )
        for i in range(k)
    ]  # fmt: skip
    runs = []
    for _ in range(repeats):
        ctrl.reset()
        start = time.process_time()
        for meas, ref in inputs:
            ctrl.update(meas, ref, model)
        runs.append((time.process_time() - start) / k)
    return statistics.median(runs)


@jit
def _steps(values, alpha6, p, law, implicit):
    """Sum of the reaching and observer steps over ``values`` (so nothing is optimized out)."""
    acc = 0.0
    dt = law.dt
    for x in values:
        if implicit:
            acc += implicit_sliding(x, alpha6, p, law) + implicit_error_step(x, p, dt)
        else:
            acc += reaching_term(x, alpha6, p, law) + dt * error_rate_scalar(x, p)
    return acc


def bench_implicit(repeats: int) -> dict:
    """µs per joint and period that the implicit step adds (see the module docstring)."""
    prep = prepare(load_scenario("paper_example2_variants"),
                   controllers=["ftsmc", "ftsmc_implicit"])  # fmt: skip
    ctrl = prep.controllers["ftsmc_implicit"]
    rec, law = ctrl.law_gains[0], ctrl.law_options[0]
    res = run_prepared(prep, "ftsmc_implicit")
    recorded = np.ascontiguousarray(np.concatenate([res.s.ravel(), res.obs_error.ravel()]))
    rng = np.random.default_rng(0)
    far = 10.0 ** rng.uniform(-6, 6, recorded.size) * rng.choice([-1.0, 1.0], recorded.size)
    out: dict = {}
    for label, values in (("recorded", recorded), ("log_uniform_1e-6_1e6", far)):
        cost = {}
        for implicit in (False, True):
            _steps(values[:10], 2.6, rec, law, implicit)  # compile
            runs = []
            for _ in range(repeats):
                start = time.process_time()
                _steps(values, 2.6, rec, law, implicit)
                runs.append((time.process_time() - start) / values.size)
            cost[implicit] = min(runs)  # the least disturbed repeat (shared machine)
        out[label] = {"explicit_us": cost[False] * 1e6, "implicit_us": cost[True] * 1e6,
                      "added_us": (cost[True] - cost[False]) * 1e6}  # fmt: skip
    loops = {}
    for name in ("ftsmc", "ftsmc_implicit"):
        runs = []
        for _ in range(repeats):
            start = time.process_time()
            r = run_prepared(prep, name)
            runs.append((time.process_time() - start) / len(r.t))
        loops[name] = min(runs) * 1e6
    out["example2_loop_us"] = loops
    out["example2_loop_added_per_joint_us"] = (loops["ftsmc_implicit"] - loops["ftsmc"]) / res.nv
    return out


PENDULUM_CODE = """
import time, statistics
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
prep = prepare(load_scenario("paper_example1"), duration={duration})
extra = {extra}
if extra:
    import dataclasses
    prep = dataclasses.replace(prep, options=dataclasses.replace(prep.options, **extra))
out = {{}}
for name in prep.controllers:
    run_prepared(prep, name)
    runs = []
    for _ in range({repeats}):
        t = time.process_time(); r = run_prepared(prep, name)
        runs.append((time.process_time() - t) / len(r.t))
    out[name] = statistics.median(runs)
print(out)
"""


def bench_pendulum(duration: float, repeats: int, baseline: Path | None) -> dict:
    """µs per period of Example 1 for each controller, here and in the baseline checkout."""
    out: dict = {}
    for label, path, extra in (("here", None, {}), ("baseline", baseline, {"backend": "numpy"})):
        if label == "baseline" and path is None:
            continue
        env = dict(os.environ)
        if path is not None:
            env["PYTHONPATH"] = str(path)
        code = PENDULUM_CODE.format(duration=duration, repeats=repeats, extra=extra)
        done = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True,
            cwd=str(path) if path is not None else None,
        )  # fmt: skip
        out[label] = {k: v * 1e6 for k, v in eval(done.stdout.strip().splitlines()[-1]).items()}
    return out


def bench_command(baseline: Path | None) -> dict:
    """The default ``ftsmc-pin run`` in fresh processes: numba cache empty, then filled."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        env = {**os.environ, "FTSMC_PIN_CACHE_DIR": str(Path(tmp) / "cache")}
        for label in ("cold", "warm"):
            start = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-m", "ftsmc_pin.cli", "run", "--out", str(Path(tmp) / label)],
                env=env, capture_output=True, text=True, check=True, cwd=tmp,
            )  # fmt: skip
            wall = time.perf_counter() - start
            found = re.search(r"in ([0-9.]+) s \(cached", done.stdout)
            out[label] = {"wall_s": wall, "compile_s": float(found.group(1)) if found else 0.0}
        if baseline is not None:
            env = {**os.environ, "PYTHONPATH": str(baseline)}
            walls = []
            for i in range(2):  # the first fills the baseline's own numba cache
                start = time.perf_counter()
                subprocess.run(
                    [sys.executable, "-m", "ftsmc_pin.cli", "run", "--out",
                     str(Path(tmp) / f"baseline{i}")],
                    env=env, capture_output=True, text=True, check=True, cwd=str(baseline),
                )  # fmt: skip
                walls.append(time.perf_counter() - start)
            out["baseline_warm"] = {"wall_s": walls[-1]}
    return out


def run(duration: float, repeats: int) -> dict:
    results: dict = {}
    for label, source in (("two_link_arm", None), ("ur5", "ur5"), ("panda", "panda")):
        prep = _prepared(source, duration)
        n_steps = int(round(duration / prep.options.dt)) + 1
        per: dict = {}
        floors: list[float] = []
        for name in CONTROLLERS:
            run_prepared(prep, name)  # compile (or load) before timing
            fulls, ratios = [], []
            res = None
            for _ in range(repeats):
                floor = bench_floor(prep, n_steps, 1)[0]
                full, res = bench_full(prep, name)
                floors.append(floor)
                fulls.append(full)
                ratios.append(full / floor)
            per[name] = {
                "status": res.status,
                "full_us": statistics.median(fulls) * 1e6,
                "ratio_full_floor": statistics.median(ratios),
                "ratio_min_max": [min(ratios), max(ratios)],
            }
        results[label] = {
            "nv": prep.system.model.nv,
            "floor_us": statistics.median(floors) * 1e6,
            "controllers": per,
        }
        if label == "two_link_arm":
            results[label]["ftsmc_update_us"] = bench_update(prep, repeats) * 1e6
    return results


def bench_plants(duration: float, repeats: int) -> dict:
    """``--plant mujoco``: µs per control period of the FTSMC's closed loop on the Pinocchio
    plant and on the MuJoCo plant with the simulator's RK4 (``ftsmc_pin.mujoco``), the two-link
    arm of Example 2 and the Panda's default scenario; the runs alternate, and the ratio is
    the median of the per-repeat ratios."""
    from ftsmc_pin.mujoco import MujocoOptions, mujoco_plant

    out: dict = {}
    for label, source in (("two_link_arm", None), ("panda", "panda")):
        prep = _prepared(source, duration)
        robot = prep.system.robot
        plants = {
            "pinocchio": prep.system.plant,
            "mujoco_rk4": mujoco_plant(robot, prep.system.plant.perturbation, MujocoOptions()),
        }
        times: dict = {name: [] for name in plants}
        ratios = []
        for plant in plants.values():  # compile (or load) before timing
            prep.system.plant = plant
            run_prepared(prep, "ftsmc")
        for _ in range(repeats):
            for name, plant in plants.items():
                prep.system.plant = plant
                times[name].append(bench_full(prep, "ftsmc")[0])
            ratios.append(times["mujoco_rk4"][-1] / times["pinocchio"][-1])
        out[label] = {
            **{f"{name}_us": statistics.median(t) * 1e6 for name, t in times.items()},
            "ratio_mujoco_pinocchio": statistics.median(ratios),
        }
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE / "results.json", help="JSON output")
    parser.add_argument("--duration", type=float, default=2.0, help="simulated s per repeat")
    parser.add_argument("--repeats", type=int, default=9, help="repeats (median reported)")
    parser.add_argument(
        "--baseline", nargs="?", const=BASELINE_COMMIT,
        help="checkout of the NumPy-loop implementation to compare with (without a path: "
        f"commit {BASELINE_COMMIT} of this repository, exported to a temporary folder)",
    )  # fmt: skip
    parser.add_argument("--no-command", action="store_true", help="skip the fresh-process runs")
    parser.add_argument(
        "--plant", choices=["mujoco"], help="only the MuJoCo plant's cost against Pinocchio's"
    )
    args = parser.parse_args(argv)
    if args.plant == "mujoco":
        plants = bench_plants(args.duration, args.repeats)
        for label, r in plants.items():
            print(
                f"{label}: FTSMC closed loop, Pinocchio plant {r['pinocchio_us']:.1f} µs, MuJoCo "
                f"plant (RK4) {r['mujoco_rk4_us']:.1f} µs per period: "
                f"{r['ratio_mujoco_pinocchio']:.2f}×"
            )
        out = args.out if args.out != HERE / "results.json" else HERE / "results_mujoco.json"
        payload = {"duration_s": args.duration, "repeats": args.repeats,
                   "mujoco": __import__("mujoco").__version__, "pinocchio": pin.__version__,
                   "results": plants}  # fmt: skip
        out.write_text(json.dumps(payload, indent=2) + "\n")
        print(f"wrote {out}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        if args.baseline == BASELINE_COMMIT:
            args.baseline = _export(BASELINE_COMMIT, Path(tmp))
        elif args.baseline is not None:
            args.baseline = Path(args.baseline)
        return _main(args)


def _export(commit: str, folder: Path) -> Path:
    """The files of ``commit`` of this repository in ``folder`` (``git archive``)."""
    archive = subprocess.run(
        ["git", "-C", str(HERE.parent), "archive", commit], capture_output=True, check=True
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive, check=True)
    return folder


def _main(args: argparse.Namespace) -> int:
    results = run(args.duration, args.repeats)
    print(f"{'system':<14}{'nv':>3}{'floor µs':>10}  full/floor per controller (µs per period)")
    for label, r in results.items():
        cells = "  ".join(
            f"{n} {c['ratio_full_floor']:.2f} [{c['ratio_min_max'][0]:.2f}–"
            f"{c['ratio_min_max'][1]:.2f}] ({c['full_us']:.1f})"
            for n, c in r["controllers"].items()
        )
        print(f"{label:<14}{r['nv']:>3}{r['floor_us']:>10.1f}  {cells}")
    update_us = results["two_link_arm"]["ftsmc_update_us"]
    print(f"FTSMC.update from Python, two-link arm: {update_us:.1f} µs")
    implicit = bench_implicit(args.repeats)
    for label in ("recorded", "log_uniform_1e-6_1e6"):
        c = implicit[label]
        print(
            f"implicit step, {label} s and Θ̃1: {c['implicit_us']:.3f} µs per joint and "
            f"period against {c['explicit_us']:.3f} µs explicit: +{c['added_us']:.3f} µs"
        )
    loops = implicit["example2_loop_us"]
    print(
        f"Example 2 closed loop: explicit {loops['ftsmc']:.1f} µs, implicit "
        f"{loops['ftsmc_implicit']:.1f} µs per period "
        f"({implicit['example2_loop_added_per_joint_us']:+.2f} µs per joint)"
    )
    pendulum = bench_pendulum(10.0, args.repeats, args.baseline)
    for name, us in pendulum["here"].items():
        line = f"pendulum {name}: {us:.2f} µs per period"
        if "baseline" in pendulum and name in pendulum["baseline"]:
            base = pendulum["baseline"][name]
            line += f", baseline NumPy loop {base:.1f} µs: {base / us:.0f}× faster"
        print(line)
    command = {} if args.no_command else bench_command(args.baseline)
    if command:
        print(
            f"default `ftsmc-pin run`, fresh process: cache empty {command['cold']['wall_s']:.1f} s"
            f" (compile printed: {command['cold']['compile_s']:.1f} s), cache filled "
            f"{command['warm']['wall_s']:.1f} s"
            + (
                f"; baseline warm {command['baseline_warm']['wall_s']:.1f} s"
                if "baseline_warm" in command
                else ""
            )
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
        "implicit_step": implicit,
        "pendulum_us": pendulum,
        "command": command,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
