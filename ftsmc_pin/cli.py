"""Command line: ``ftsmc-pin run | bounds | view | sweep``."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from .errors import FtsmcError, UsageError
from .outputs import SignalGuard, critical, exit_status_of


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import format_metrics_table, run_and_write
    from .scenario import check_log_every, load_scenario, prepare

    if args.robot is not None:
        from .scenario import robot_scenario

        sc = robot_scenario(
            args.robot, lock=args.lock, package_dirs=args.package_dir,
            torque_limit=args.torque_limit or "urdf", circle=args.circle,
            circle_period=args.circle_period, repair_inertia=args.repair_inertia,
        )  # fmt: skip
        lines = sc.defaults.lines()
        if args.circle is not None:
            from .scenario.robot_default import circle_lines

            lines = circle_lines(lines, args.circle)
        print("\n".join(lines))
    else:
        for flag, value in (
            ("--lock", args.lock), ("--package-dir", args.package_dir),
            ("--torque-limit", args.torque_limit), ("--circle", args.circle),
            ("--repair-inertia", args.repair_inertia or None),
        ):  # fmt: skip
            if value is not None:
                raise UsageError(
                    f"{flag} applies only with --robot (it would be ignored for scenario "
                    f"{args.scenario!r}); give --robot NAME, or set [system] lock / "
                    "package_dirs / repair_inertia / [reference] type = 'circle' in the "
                    "scenario file"
                )
        sc = load_scenario(args.scenario)
    sc = _with_plant(sc, args)
    _check_out(args.out)
    log_every = None if args.log_every is None else check_log_every(args.log_every, "--log-every")
    prep = prepare(
        sc, controllers=args.controller or None, duration=args.duration, log_every=log_every
    )
    sc = prep.scenario
    ik_seconds = getattr(prep.system.reference, "ik_seconds", None)
    if ik_seconds is not None:  # a task-space reference: what the IK did before the run
        print(f"  {prep.system.reference.describe()}; IK in {ik_seconds:.1f} s")
    robot = getattr(prep.system, "robot", None)
    if args.robot is None and robot is not None:  # --robot printed them with its choices
        for line in robot.readings:
            print(f"  {line}")
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}-{stamp}"
    print(
        f"ftsmc-pin: scenario {sc.name!r}, {sc.options.duration:g} s at dt = "
        f"{sc.options.dt * 1e3:g} ms, controllers: {', '.join(prep.controllers)}"
    )
    from .simulate.loop import to_compile

    pending = to_compile(prep.controllers)
    if pending:  # the first line after the scenario's: what compiles, and that it is once
        print(
            f"  numba: compiling {', '.join(pending)} (once: the compiled code is cached for "
            "the next runs until its source changes)"
        )
    plant = prep.system.plant
    if getattr(plant, "engine", None) == "mujoco":
        print(f"  plant: MuJoCo ({plant.source}), {plant.integrator}")
    print(f"  output: {out}")
    run = run_and_write(
        prep, out, plots=not args.no_plots, html=not args.no_html, progress=not args.quiet
    )
    compile_seconds = sum(r.info.compile_seconds for r in run.results.values())
    if compile_seconds > 0.5:
        print(
            f"  numba: compiled or loaded the control laws and the loop in {compile_seconds:.1f} s "
            "(cached for the next runs)"
        )
    print()
    print(format_metrics_table(run.metrics, "N" if prep.system.kind == "pendulum" else "N·m"))
    print()
    if sc.defaults is not None:  # what the robot's default scenario chose, to reproduce it
        import json

        from .outputs import atomic_write_text

        text = json.dumps(sc.defaults.as_dict(), indent=1)
        atomic_write_text(out / "default_scenario.json", text)
    print(f"wrote {len(run.files)} files into {out}")
    if run.interrupted:
        return _interrupted_status()
    if args.meshcat:
        from .runner import task_space_target
        from .viewer import MeshcatViewer, watch_live

        with critical():  # a signal during the server's start-up waits for it to be owned
            viewer = MeshcatViewer(zmq_url=args.zmq_url)
        try:
            watch_live(
                list(run.results.values()),
                prep.system.robot,
                speed=args.speed,
                kind=prep.system.kind,
                viewer=viewer,
                target=task_space_target(prep, list(run.results.values())),
            )
        finally:
            viewer.close()  # always stops the server child
    return 0


def _with_plant(sc, args: argparse.Namespace):
    """The scenario with the plant engine of ``--plant``, ``--integrator`` and ``--mjcf``."""
    if args.plant is None and args.integrator is None and args.mjcf is None:
        return sc
    from dataclasses import replace

    from .mujoco.options import plant_options

    if args.plant == "pinocchio" and (args.integrator or args.mjcf):
        raise UsageError("--integrator and --mjcf apply to --plant mujoco only")
    if args.plant is None:
        raise UsageError("--integrator and --mjcf need --plant mujoco")
    if sc.system.get("kind", "robot") != "robot":
        raise UsageError(f"--plant applies to robots; scenario {sc.name!r} is a pendulum")
    table: dict = {"engine": args.plant}
    if args.integrator:
        table["integrator"] = args.integrator
    if args.mjcf:
        table["mjcf"] = str(Path(args.mjcf).resolve())
    plant_options(table)
    return replace(sc, system={**sc.system, "plant": table})


def _check_out(out: str | None) -> None:
    """``--out ''`` is an error (it would write into the current folder)."""
    if out is not None and not out.strip():
        raise UsageError("--out is empty: give the output folder, e.g. --out runs/test")


def _interrupted_status(kept: str = "the results finished so far are kept") -> int:
    """Exit status after an interruption: 143 after SIGTERM, 130 after SIGINT (Ctrl-C); the
    message ends with ``kept``, what is left (a run's results; for ``view``, nothing)."""
    guard = SignalGuard.active
    status = guard.exit_status if guard is not None else 130
    what = "terminated (SIGTERM)" if status == 143 else "interrupted"
    print(f"ftsmc-pin: {what}; {kept}", file=sys.stderr)
    return status


def _cmd_bounds(args: argparse.Namespace) -> int:
    from . import params
    from .bounds import gains_label, settling_time_report
    from .outputs import strict_json

    presets = {"example1": params.example1, "example2": params.example2}
    obs, sld = presets[args.example]()
    report = settling_time_report(obs, sld)
    if args.json:
        print(strict_json(report.as_dict(), indent=2))
    else:
        print(gains_label(args.example))
        print(report.format())
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from .robot import load_robot
    from .viewer import MeshcatViewer, show

    robot = load_robot(args.source, lock=args.lock)
    with critical():  # a signal during the server's start-up waits for it to be owned
        viewer = MeshcatViewer(zmq_url=args.zmq_url)
    try:
        show(viewer, robot)
        print(f"meshcat viewer: {viewer.url}", flush=True)
        if not args.no_block:
            print("press Ctrl-C to stop the viewer", flush=True)
            try:
                while True:
                    time.sleep(1.0)
            except KeyboardInterrupt:  # Ctrl-C or SIGTERM: stop the server, exit 130 / 143
                return _interrupted_status("the viewer is stopped")
    finally:
        viewer.close()  # always stops the server child
    return 0


#: Defaults of the sweep options that fix its runs (``--resume`` refuses other values).
_SWEEP_DEFAULTS: dict[str, object] = {
    "n": 200,
    "seed": 0,
    "mode": "auto",
    "min_error": 1e-2,
    "max_error": 10.0,
    "controller": None,
    "duration": None,
    "band": None,
    "out": None,
}


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep_cli

    if args.resume is not None:
        given = [
            "--" + key.replace("_", "-")
            for key, default in _SWEEP_DEFAULTS.items()
            if getattr(args, key) != default
        ]
        if given:
            raise UsageError(
                f"--resume continues a sweep with its own settings (DIR/sweep-config.json): "
                f"leave out {', '.join(given)} (only --workers may be given)"
            )

    return run_sweep_cli(args)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``ftsmc-pin``."""
    parser = argparse.ArgumentParser(
        prog="ftsmc-pin",
        description="Fixed-time sliding mode control with a fixed-time disturbance observer "
        "(FTSMC + FVECDO) on any URDF robot.",
    )
    sub = parser.add_subparsers(dest="command", required=True)

    run = sub.add_parser("run", help="simulate a scenario (default: the paper's Example 2)")
    run.add_argument(
        "scenario",
        nargs="?",
        default="paper_example2",
        help="a shipped scenario name (paper_example2, paper_example1, ...) or a .toml path",
    )
    run.add_argument(
        "--robot",
        help="run the default scenario on a robot: ur5, panda, a robots/ "
        "folder name or a .urdf path (ignores SCENARIO)",
    )
    run.add_argument(
        "--lock",
        action="append",
        default=None,
        metavar="JOINT",
        help="joint to lock at its neutral position (repeatable; with --robot)",
    )
    run.add_argument(
        "--torque-limit",
        choices=["urdf", "none"],
        default=None,
        help="with --robot: limit torques to the URDF's effort limits (default) or not at all",
    )
    run.add_argument(
        "--repair-inertia",
        action="store_true",
        help="with --robot: make a URDF link inertia that violates the triangle inequality "
        "physical (its two smallest principal moments raised just enough; each change printed) "
        "instead of refusing the robot",
    )
    run.add_argument(
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="folder holding a package:// package of the URDF (repeatable; with --robot)",
    )
    run.add_argument(
        "--circle",
        type=float,
        metavar="RADIUS",
        help="with --robot: track an end-effector circle of this radius [m] in the world xy "
        "plane (inverse kinematics by pink) instead of the joint sinusoids",
    )
    run.add_argument(
        "--circle-period",
        type=float,
        default=4.0,
        metavar="S",
        help="with --circle: one turn in S seconds (default 4)",
    )
    run.add_argument(
        "--plant",
        choices=["pinocchio", "mujoco"],
        default=None,
        help="the engine of the true plant (default: the scenario's, normally pinocchio); the "
        "controller's nominal model stays Pinocchio's",
    )
    run.add_argument(
        "--integrator",
        choices=["rk4", "implicitfast", "implicit", "euler", "mj_rk4"],
        default=None,
        help="with --plant mujoco: rk4 (the simulator's RK4 on MuJoCo's q̈, default) or "
        "MuJoCo's own mj_step integrator, one step per control period",
    )
    run.add_argument(
        "--mjcf",
        metavar="PATH",
        help="with --plant mujoco: an MJCF file as the plant, joints matched to the URDF's by name",
    )
    run.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller (repeatable)",
    )
    run.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    run.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario>-<time>)")
    run.add_argument(
        "--log-every",
        type=int,
        metavar="K",
        help="record every K-th control period (long runs; metrics stay exact); default: the "
        "scenario's [simulation] log_every, normally 1",
    )
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    run.add_argument("--no-html", action="store_true", help="do not write animation.html")
    run.add_argument("--meshcat", action="store_true", help="play the run live in meshcat")
    run.add_argument("--zmq-url", help="connect to this meshcat server instead of starting one")
    run.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    run.add_argument("--quiet", action="store_true", help="no progress bars (off unless a tty)")
    run.set_defaults(func=_cmd_run)

    bounds = sub.add_parser("bounds", help="print the paper's settling-time bounds")
    bounds.add_argument("example", nargs="?", default="example2", choices=["example1", "example2"])
    bounds.add_argument("--json", action="store_true", help="machine-readable output")
    bounds.set_defaults(func=_cmd_bounds)

    view = sub.add_parser("view", help="show a robot at its neutral configuration in meshcat")
    view.add_argument("source", help="robots/ folder name, .urdf path or example-robot-data name")
    view.add_argument("--lock", action="append", default=None, metavar="JOINT")
    view.add_argument("--zmq-url", help="connect to this meshcat server instead of starting one")
    view.add_argument("--no-block", action="store_true", help="return at once (for scripts)")
    view.set_defaults(func=_cmd_view)

    sweep = sub.add_parser("sweep", help="settling time over many initial states")
    sweep.add_argument(
        "scenario", nargs="?", help="scenario name or .toml path (left out with --resume)"
    )
    sweep.add_argument(
        "--n", type=int, default=_SWEEP_DEFAULTS["n"], help="number of random initial states"
    )
    sweep.add_argument("--seed", type=int, default=_SWEEP_DEFAULTS["seed"])
    sweep.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    sweep.add_argument("--controller", action="append", metavar="NAME")
    sweep.add_argument("--duration", type=float, metavar="S")
    sweep.add_argument(
        "--mode",
        choices=["auto", "log", "uniform"],
        default=_SWEEP_DEFAULTS["mode"],
        help="log: error size log-uniform (pendulum default); uniform: q(0) "
        "uniform over the joint range (robot default)",
    )
    sweep.add_argument("--band", type=float, help="settling band [rad] (default: scenario's)")
    sweep.add_argument(
        "--min-error", type=float, default=_SWEEP_DEFAULTS["min_error"], help="[rad] (log mode)"
    )
    sweep.add_argument(
        "--max-error", type=float, default=_SWEEP_DEFAULTS["max_error"], help="[rad] (log mode)"
    )
    sweep.add_argument("--out", metavar="DIR")
    sweep.add_argument(
        "--resume",
        metavar="DIR",
        help="continue the interrupted sweep in DIR (its settings are read from "
        "DIR/sweep-config.json; only --workers may be given again)",
    )
    sweep.add_argument("--quiet", action="store_true", help="no progress bar (off unless a tty)")
    sweep.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftsmc-pin`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    with SignalGuard(restore=argv is not None) as guard:  # the console script exits next
        try:
            code = args.func(args)
            if args.command == "run" and code == 0:
                print(f"done in {time.perf_counter() - start:.1f} s")
        except FtsmcError as exc:
            guard.silence()
            print(f"ftsmc-pin: error: {exc}", file=sys.stderr)
            return 2
        except KeyboardInterrupt as exc:
            guard.silence()
            status = exit_status_of(exc)
            what = "terminated (SIGTERM)" if status == 143 else "interrupted"
            kept = (
                "the viewer is stopped"  # view shows a robot: it has no results
                if args.command == "view"
                else "the results finished so far are kept"
            )
            print(f"ftsmc-pin: {what}; {kept}", file=sys.stderr)
            return status
        except MemoryError:
            print(
                "ftsmc-pin: error: out of memory: shorten the run, or record fewer samples "
                "with --log-every K ([simulation] log_every = K)",
                file=sys.stderr,
            )
            return 2
    if code in (130, 143) and guard.received is not None:
        return guard.exit_status
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
