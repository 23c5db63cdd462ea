"""Command line: ``ftsmc-pin run | bounds | view | sweep | campaign | tune``.

Long module: the parsers of every command, their help texts and the checks of option
combinations (an option given without the one it needs, an empty path) are kept together so
that the whole command line is read and checked in one place.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from contextlib import nullcontext
from datetime import datetime
from pathlib import Path
from typing import Any

from .errors import FtsmcError, UsageError
from .outputs import SignalGuard, critical, exit_status_of
from .sensor_options import SENSOR_KEYS, with_sensor_options


def _cmd_run(args: argparse.Namespace) -> int:
    from .runner import format_metrics_table, run_and_write, start_figure_workers

    _check_dependent_options(args, RUN_NEEDS)
    if args.robot is not None and args.scenario is not None:
        raise UsageError(
            f"--robot runs the default scenario of the robot, so scenario {args.scenario!r} "
            "would be ignored: give either a scenario or --robot NAME"
        )
    if args.robot is None and args.scenario is None:
        args.scenario = DEFAULT_SCENARIO
    from .simulate.loop import compile_kernel_soon

    compile_kernel_soon()  # on a cold cache, while the scenario and its models are built
    # The figures' worker processes are forked now, before the scenario is read and its models
    # built: they import matplotlib and warm up meanwhile, on a core this process leaves free.
    with nullcontext() if args.no_plots else start_figure_workers() as workers:
        prep, sc, out = _prepare_run(args)
        run = run_and_write(
            prep, out, plots=not args.no_plots, html=not args.no_html, progress=not args.quiet,
            figure_workers=workers,
        )  # fmt: skip
    compile_seconds = sum(r.info.compile_seconds for r in run.results.values())
    if compile_seconds > 0.5:
        print(
            f"  numba: compiled or loaded the control laws and the loop in {compile_seconds:.1f} s "
            "(cached for the next runs)"
        )
    print()
    print(format_metrics_table(run.metrics, "N" if prep.system.kind == "pendulum" else "N·m"))
    print()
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
                speed=1.0 if args.speed is None else args.speed,
                kind=prep.system.kind,
                viewer=viewer,
                target=task_space_target(prep, list(run.results.values())),
            )
        finally:
            viewer.close()  # always stops the server child
    return 0


def _prepare_run(args: argparse.Namespace) -> tuple[Any, Any, Path]:
    """The prepared scenario of ``ftsmc-pin run``, the scenario and the output folder, with
    the header lines printed (what the run is and what it chose)."""
    from .scenario import check_log_every, load_scenario, prepare

    if args.robot is not None:
        from .scenario import robot_scenario

        if args.set:
            raise UsageError(
                "--set overrides keys of a scenario file, and --robot reads none (it would be "
                "ignored): run a scenario file, or leave --set out"
            )
        sc = robot_scenario(
            args.robot, lock=args.lock, package_dirs=args.package_dir,
            torque_limit=args.torque_limit or "urdf", circle=args.circle,
            circle_period=4.0 if args.circle_period is None else args.circle_period,
            repair_inertia=args.repair_inertia,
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
        if args.set:
            from .scenario.overrides import load_scenario_with_overrides

            sc = load_scenario_with_overrides(args.scenario, args.set)
        else:
            sc = load_scenario(args.scenario)
    sc = _with_plant(sc, args)
    sc, _ = with_sensor_options(sc, args)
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
    if prep.system.plant_note is not None:  # the model error the run has, or why it has none
        print(f"  {prep.system.plant_note}")
    sensors = _sensor_line(prep.options)
    if sensors:
        print(f"  {sensors}")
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
    return prep, sc, out


#: The scenario ``ftsmc-pin run`` runs when given none (and no --robot).
DEFAULT_SCENARIO = "paper_example2"

#: Options of ``run`` that apply only with another one: option -> (the option it needs, a
#: test of ``args`` saying whether that one is given). A dependent option's parser default
#: is None, so that giving it alone is seen and refused (never silently ignored).
RUN_NEEDS: dict[str, tuple[str, object]] = {
    "--circle-period": ("--circle", lambda a: a.circle is not None),
    "--speed": ("--meshcat", lambda a: a.meshcat),
    "--zmq-url": ("--meshcat", lambda a: a.meshcat),
}


def _check_dependent_options(args: argparse.Namespace, needs: dict) -> None:
    """Refuse an option given without the option it applies with (``needs``: see
    `RUN_NEEDS`)."""
    for flag, (other, given) in needs.items():
        if getattr(args, flag.lstrip("-").replace("-", "_")) is not None and not given(args):
            raise UsageError(
                f"{flag} applies only with {other} (it would be ignored): give {other}"
            )


def add_sensor_arguments(parser: argparse.ArgumentParser) -> None:
    """``--delay-periods``, ``--encoder-resolution``, ``--actuator-time-constant``: the
    ``[simulation]`` keys of the same names (default: the scenario's, normally ideal)."""
    parser.add_argument(
        "--delay-periods",
        type=int,
        metavar="D",
        help="control periods between a measurement and its command reaching the plant "
        "(the command of t_k applied from t_(k+D), zero torque before); default: the "
        "scenario's [simulation] delay_periods, normally 0",
    )
    parser.add_argument(
        "--encoder-resolution",
        type=_positive_float,
        nargs="+",
        metavar="RHO",
        help="one encoder count [rad, or m for a prismatic joint]: one value for every joint "
        "or one per joint; the controller sees positions rounded to the count (default: the "
        "scenario's, normally exact)",
    )
    parser.add_argument(
        "--actuator-time-constant",
        type=_positive_float,
        nargs="+",
        metavar="T",
        help="first-order actuator lag [s]: one value for every joint or one per joint; the "
        "applied torque follows the command (default: the scenario's, normally none)",
    )


def _sensor_line(options) -> str:
    """The run header's line on non-ideal sensors and actuators ("" when all are ideal)."""

    def values(value, unit: str) -> str:
        if isinstance(value, tuple):
            return "[" + ", ".join(f"{x:.3g}" for x in value) + f"] {unit}"
        return f"{value:.3g} {unit}"

    parts = []
    if options.delay_periods:
        s = "s" if options.delay_periods > 1 else ""
        parts.append(f"delay {options.delay_periods} period{s}")
    if options.encoder_resolution is not None:
        parts.append(f"encoder counts of {values(options.encoder_resolution, 'rad (m)')}")
    if options.actuator_time_constant is not None:
        parts.append(f"actuator lag {values(options.actuator_time_constant, 's')}")
    return "sensors and actuators: " + ", ".join(parts) if parts else ""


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
    status = SignalGuard.interrupted_status()
    what = "terminated (SIGTERM)" if status == 143 else "interrupted"
    print(f"ftsmc-pin: {what}; {kept}", file=sys.stderr)
    return status


def _cmd_bounds(args: argparse.Namespace) -> int:
    from . import params
    from .bounds import gains_label
    from .outputs import strict_json
    from .settling import settling_time_report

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

    if args.source is None:
        raise UsageError(
            "view needs a robot: give a robots/ folder name, a .urdf or MJCF .xml path or an "
            "example-robot-data name, e.g. `ftsmc-pin view ur5` or `ftsmc-pin view "
            "two_link_arm`"
        )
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


#: Defaults of the sweep options that fix its runs. Their parser defaults are None, so that
#: ``--resume`` refuses any of them given (it continues with the saved settings); these are
#: applied when they are not given. ``min_error`` and ``max_error`` (None here) apply to the
#: log mode only: the sweep refuses them in uniform mode and gives them their defaults
#: (``ftsmc_pin.sweep.states.DEFAULT_MIN_ERROR``, ``DEFAULT_MAX_ERROR``) in log mode.
SWEEP_DEFAULTS: dict[str, object] = {
    "n": 200,
    "seed": 0,
    "mode": "auto",
    "min_error": None,
    "max_error": None,
    "controller": None,
    "duration": None,
    "band": None,
    "out": None,
    **dict.fromkeys(SENSOR_KEYS),
}


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .sweep import run_sweep_cli

    if args.resume is not None:
        given = [
            "--" + key.replace("_", "-") for key in SWEEP_DEFAULTS if getattr(args, key) is not None
        ]
        if given:
            raise UsageError(
                f"--resume continues a sweep with its own settings (DIR/sweep-config.json): "
                f"leave out {', '.join(given)} (only --workers may be given)"
            )
    for key, default in SWEEP_DEFAULTS.items():
        if getattr(args, key) is None:
            setattr(args, key, default)

    return run_sweep_cli(args)


def _path_type(what: str):
    """An argparse ``type`` refusing an empty path (``--mjcf ""`` would be dropped or read as
    the current folder); ``what`` says what to give instead."""

    def parse(text: str) -> str:
        if not text.strip():
            raise argparse.ArgumentTypeError(f"empty: give {what}")
        return text

    return parse


def _positive_float(text: str) -> float:
    """An argparse ``type``: a finite number > 0 (``nan``, ``inf``, 0 and negatives refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text} must be a finite number > 0")
    return value


def _add_repeated(
    parser: argparse.ArgumentParser, flag: str, metavar: str, what: str, help: str
) -> None:
    """A repeatable option (a list of its values; None when not given) refusing an empty
    value (`_path_type`: ``what`` says what to give)."""
    parser.add_argument(
        flag, action="append", default=None, metavar=metavar, type=_path_type(what), help=help
    )


def _add_lock(parser: argparse.ArgumentParser, note: str = "") -> None:
    """``--lock JOINT`` (repeatable); ``note`` ends its help (what it goes with)."""
    _add_repeated(parser, "--lock", "JOINT", "a joint name",
                  f"joint to lock at its neutral position (repeatable{note})")  # fmt: skip


def _add_controller(parser: argparse.ArgumentParser, help: str) -> None:
    """``--controller NAME`` (repeatable): a controller of the scenario, or a type."""
    _add_repeated(parser, "--controller", "NAME", "a controller name or type", help)


def _add_zmq_url(parser: argparse.ArgumentParser, when: str = "") -> None:
    """``--zmq-url``: the meshcat server to connect to; ``when`` starts its help."""
    parser.add_argument(
        "--zmq-url",
        type=_path_type("the ZMQ address of a meshcat server, e.g. tcp://127.0.0.1:6000"),
        help=f"{when}connect to this meshcat server instead of starting one",
    )


def add_robot_arguments(parser: argparse.ArgumentParser) -> None:
    """``--robot`` and the options that go with it: ``--lock``, ``--torque-limit``,
    ``--repair-inertia``, ``--package-dir``, ``--circle`` and ``--circle-period``."""
    parser.add_argument(
        "--robot",
        type=_path_type("a robot: ur5, panda, a robots/ folder name, a .urdf or an MJCF .xml path"),
        help="run the default scenario on a robot: ur5, panda, a robots/ "
        "folder name, a .urdf or an MJCF .xml path (instead of a SCENARIO)",
    )
    _add_lock(parser, "; with --robot")
    parser.add_argument(
        "--torque-limit",
        choices=["urdf", "none"],
        default=None,
        help="with --robot: limit torques to the URDF's effort limits (default) or not at all",
    )
    parser.add_argument(
        "--repair-inertia",
        action="store_true",
        help="with --robot: make a URDF link inertia that violates the triangle inequality "
        "physical (its two smallest principal moments raised just enough; each change printed) "
        "instead of refusing the robot",
    )
    _add_repeated(
        parser,
        "--package-dir",
        "DIR",
        "a folder holding a package:// package",
        "folder holding a package:// package of the URDF (repeatable; with --robot)",
    )
    parser.add_argument(
        "--circle",
        type=_positive_float,
        metavar="RADIUS",
        help="with --robot: track an end-effector circle of this radius [m] in the world xy "
        "plane (inverse kinematics by pink) instead of the joint sinusoids",
    )
    parser.add_argument(
        "--circle-period",
        type=_positive_float,
        default=None,
        metavar="S",
        help="with --circle: one turn in S seconds (default 4)",
    )


#: The commands whose parser is built here.
COMMANDS = ("run", "bounds", "view", "sweep")

#: The commands whose parser their package builds (``add_parser(subparsers)`` of the module),
#: with a one-line help: the package is imported only when its command (or the full help)
#: is asked for, so that the other commands start as fast as before.
PACKAGE_COMMANDS: dict[str, tuple[str, str]] = {
    "campaign": ("ftsmc_pin.campaign.command", "robustness campaign over drawn scenario keys"),
    "tune": ("ftsmc_pin.tune.command", "tune gains against a [tune] spec (Optuna)"),
}


def build_parser(packages: bool | str = True) -> argparse.ArgumentParser:
    """The argument parser of ``ftsmc-pin``.

    Args:
        packages: True: build every command's full parser (importing the packages of
            `PACKAGE_COMMANDS`); the name of one of them: that one only; False: list them
            only (for a run of a command of `COMMANDS`).
    """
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
        default=None,
        type=_path_type("a shipped scenario name or a .toml path"),
        help="a shipped scenario name (paper_example2, the default; paper_example1, ...) or a "
        ".toml path; not with --robot",
    )
    add_robot_arguments(run)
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
        type=_path_type("the path of an MJCF file (.xml)"),
        help="with --plant mujoco: an MJCF file as the plant, joints matched to the URDF's by name",
    )
    run.add_argument(
        "--set",
        action="append",
        default=None,
        metavar="KEY=VALUE",
        help="override a key of the scenario by its dotted path, VALUE in TOML (repeatable), "
        "e.g. --set simulation.noise_q=1e-4 --set controllers.ftsmc.sliding.beta=2.0",
    )
    _add_controller(run, "run only this controller (repeatable)")
    run.add_argument("--duration", type=float, metavar="S", help="simulated time [s]")
    run.add_argument("--out", metavar="DIR", help="output folder (default runs/<scenario>-<time>)")
    run.add_argument(
        "--log-every",
        type=int,
        metavar="K",
        help="record every K-th control period (long runs; metrics stay exact); default: the "
        "scenario's [simulation] log_every, normally 1",
    )
    add_sensor_arguments(run)
    run.add_argument("--no-plots", action="store_true", help="do not write the PNG figures")
    run.add_argument("--no-html", action="store_true", help="do not write animation.html")
    run.add_argument("--meshcat", action="store_true", help="play the run live in meshcat")
    _add_zmq_url(run, "with --meshcat: ")
    run.add_argument(
        "--speed",
        type=_positive_float,
        default=None,
        help="with --meshcat: playback speed (1 = real time, the default)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress bars (off unless a tty)")
    run.set_defaults(func=_cmd_run)

    bounds = sub.add_parser("bounds", help="print the paper's settling-time bounds")
    bounds.add_argument(
        "example",
        nargs="?",
        default="example2",
        choices=["example1", "example2"],
        help="whose gains: the paper's Example 1 (pendulum) or Example 2 (two-link arm, default)",
    )
    bounds.add_argument("--json", action="store_true", help="machine-readable output")
    bounds.set_defaults(func=_cmd_bounds)

    view = sub.add_parser("view", help="show a robot at its neutral configuration in meshcat")
    view.add_argument(
        "source",
        nargs="?",
        type=_path_type(
            "a robots/ folder name, a .urdf or MJCF .xml path or an example-robot-data name"
        ),
        help="robots/ folder name, .urdf or MJCF .xml path, or example-robot-data name (e.g. ur5)",
    )
    _add_lock(view)
    _add_zmq_url(view)
    view.add_argument("--no-block", action="store_true", help="return at once (for scripts)")
    view.set_defaults(func=_cmd_view)

    sweep = sub.add_parser("sweep", help="settling time over many initial states")
    sweep.add_argument(
        "scenario",
        nargs="?",
        type=_path_type("a shipped scenario name or a .toml path"),
        help="scenario name or .toml path (left out with --resume)",
    )
    sweep.add_argument(
        "--n",
        type=int,
        default=None,
        help=f"number of random initial states (default {SWEEP_DEFAULTS['n']})",
    )
    sweep.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the random initial states: the same seed gives the same states "
        f"(an integer >= 0, default {SWEEP_DEFAULTS['seed']})",
    )
    sweep.add_argument("--workers", type=int, default=None, help="processes (default: CPUs)")
    _add_controller(
        sweep,
        "sweep only this controller of the scenario, or a controller type "
        "(repeatable; default: every controller of the scenario)",
    )
    sweep.add_argument(
        "--duration",
        type=float,
        metavar="S",
        help="simulated time of each run [s] (default: the scenario's)",
    )
    sweep.add_argument(
        "--mode",
        choices=["auto", "log", "uniform"],
        default=None,
        help="log: error size log-uniform (pendulum default); uniform: q(0) "
        "uniform over the joint range (robot default); auto (default): by the system",
    )
    sweep.add_argument("--band", type=float, help="settling band [rad] (default: scenario's)")
    sweep.add_argument(
        "--min-error",
        type=float,
        default=None,
        help="smallest initial error [rad] (log mode only; default 0.01)",
    )
    sweep.add_argument(
        "--max-error",
        type=float,
        default=None,
        help="largest initial error [rad] (log mode only; default 10)",
    )
    sweep.add_argument(
        "--out",
        metavar="DIR",
        help="output folder (default runs/sweep-<scenario>-<time>)",
    )
    sweep.add_argument(
        "--resume",
        metavar="DIR",
        type=_path_type("the folder of an interrupted sweep"),
        help="continue the interrupted sweep in DIR (its settings are read from "
        "DIR/sweep-config.json; only --workers may be given again)",
    )
    add_sensor_arguments(sweep)
    sweep.add_argument("--quiet", action="store_true", help="no progress bar (off unless a tty)")
    sweep.set_defaults(func=_cmd_sweep)
    import importlib

    for name, (module, summary) in PACKAGE_COMMANDS.items():
        if packages is True or packages == name:
            importlib.import_module(module).add_parser(sub)
        else:  # listed; its parser is built when it is the command given
            sub.add_parser(name, help=f"{summary} (ftsmc-pin {name} --help)")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftsmc-pin`` console script."""
    words = list(sys.argv[1:] if argv is None else argv)
    command = next((w for w in words if not w.startswith("-")), None)
    parser = build_parser(
        False if command in COMMANDS else command if command in PACKAGE_COMMANDS else True
    )
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse's own error (usage and one line) or --help
        return exc.code if isinstance(exc.code, int) else 2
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
