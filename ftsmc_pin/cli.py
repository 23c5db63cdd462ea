"""Command line: ``ftsmc-pin run | bounds | view | sweep``."""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

from .errors import FtsmcError


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import format_metrics_table, run_and_write
    from .scenario import load_scenario, prepare

    if args.robot is not None:
        from .scenario import robot_scenario

        sc = robot_scenario(args.robot, lock=args.lock, package_dirs=args.package_dir)
    else:
        sc = load_scenario(args.scenario)
    prep = prepare(sc, controllers=args.controller or None, duration=args.duration)
    if args.backend is not None:
        options = dataclasses.replace(prep.options, backend=args.backend)
        prep = dataclasses.replace(prep, options=options)
    sc = prep.scenario
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}-{stamp}"
    print(
        f"ftsmc-pin: scenario {sc.name!r}, {sc.options.duration:g} s at dt = "
        f"{sc.options.dt * 1e3:g} ms, controllers: {', '.join(prep.controllers)}"
    )
    print(f"  output: {out}")
    if prep.options.backend != "numpy" and prep.system.kind == "robot":
        from . import fastloop

        if not fastloop.check() and fastloop.compile_seconds() > 2.0:
            print(
                f"  compiled the simulation loop in {fastloop.compile_seconds():.1f} s "
                "(numba caches it for the next runs)"
            )
    run = run_and_write(
        prep, out, plots=not args.no_plots, html=not args.no_html, progress=not args.quiet
    )
    print()
    print(format_metrics_table(run.metrics, "N" if prep.system.kind == "pendulum" else "N·m"))
    print()
    print(f"wrote {len(run.files)} files into {out}")
    if args.meshcat and not run.interrupted:
        from .viewer import watch_live

        watch_live(
            list(run.results.values()),
            prep.system.robot,
            speed=args.speed,
            zmq_url=args.zmq_url,
            kind=prep.system.kind,
        )
    return 130 if run.interrupted else 0


def _cmd_bounds(args: argparse.Namespace) -> int:
    from . import params
    from .bounds import gains_label, settling_time_report
    from .metrics import strict_json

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
    from .viewer import view_robot

    robot = load_robot(args.source, lock=args.lock)
    view_robot(robot, zmq_url=args.zmq_url, block=not args.no_block)
    return 0


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep_cli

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
        "--package-dir",
        action="append",
        default=None,
        metavar="DIR",
        help="folder holding a package:// package of the URDF (repeatable; with --robot)",
    )
    run.add_argument(
        "--controller",
        action="append",
        metavar="NAME",
        help="run only this controller (repeatable)",
    )
    run.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    run.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario>-<time>)")
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    run.add_argument("--no-html", action="store_true", help="do not write animation.html")
    run.add_argument("--meshcat", action="store_true", help="play the run live in meshcat")
    run.add_argument("--zmq-url", help="connect to this meshcat server instead of starting one")
    run.add_argument("--speed", type=float, default=1.0, help="playback speed (1 = real time)")
    run.add_argument(
        "--backend",
        choices=["auto", "numpy", "compiled"],
        help="simulation loop: compiled (numba; FTSMC on a robot), numpy, or auto (default: "
        "the scenario's, normally auto); both give the same results bit for bit",
    )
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
    sweep.add_argument("scenario", help="scenario name or .toml path")
    sweep.add_argument("--n", type=int, default=200, help="number of random initial states")
    sweep.add_argument("--seed", type=int, default=0)
    sweep.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    sweep.add_argument("--controller", action="append", metavar="NAME")
    sweep.add_argument("--duration", type=float, metavar="S")
    sweep.add_argument(
        "--mode",
        choices=["auto", "log", "uniform"],
        default="auto",
        help="log: error size log-uniform (pendulum default); uniform: q(0) "
        "uniform over the joint range (robot default)",
    )
    sweep.add_argument("--band", type=float, help="settling band [rad] (default: scenario's)")
    sweep.add_argument("--min-error", type=float, default=1e-2, help="[rad] (log mode)")
    sweep.add_argument("--max-error", type=float, default=10.0, help="[rad] (log mode)")
    sweep.add_argument("--out", metavar="DIR")
    sweep.add_argument("--quiet", action="store_true", help="no progress bar (off unless a tty)")
    sweep.set_defaults(func=_cmd_sweep)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftsmc-pin`` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        code = args.func(args)
    except FtsmcError as exc:
        print(f"ftsmc-pin: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("ftsmc-pin: interrupted", file=sys.stderr)
        return 130
    if args.command == "run":
        print(f"done in {time.perf_counter() - start:.1f} s")
    return code


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
