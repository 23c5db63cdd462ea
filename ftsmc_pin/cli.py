"""Command line: ``ftsmc-pin run | bounds | view | sweep``."""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path

import numpy as np

from .errors import FtsmcError


class _ProgressBar:
    """A minimal progress bar on stderr (no dependency)."""

    def __init__(self, label: str, width: int = 30, stream=None) -> None:
        self.label = label
        self.width = width
        self.stream = stream if stream is not None else sys.stderr
        self._last = -1.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, k: int, n: int) -> None:
        frac = 1.0 if n <= 0 else min(max(k / n, 0.0), 1.0)
        step = 0.01 if self._tty else 0.25  # a log file gets a few lines, a terminal a bar
        if frac - self._last < step and frac < 1.0:
            return
        self._last = frac
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        lead = "\r" if self._tty else ""
        self.stream.write(f"{lead}  {self.label:<18} [{bar}] {100 * frac:5.1f}%")
        if frac >= 1.0 or not self._tty:
            self.stream.write("\n")
        self.stream.flush()


def _fmt(x: object, spec: str = ".3g") -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def format_metrics_table(metrics: dict[str, dict]) -> str:
    """A plain-text table of the main metrics, one row per controller."""
    cols = [
        ("controller", None),
        ("status", "status"),
        ("settle [s]", "settling_time_s"),
        ("RMS err [rad]", "rms_error_rad"),
        ("max err [rad]", "max_error_rad"),
        ("max|τ| [N·m]", "max_torque_nm"),
        ("RMS τ [N·m]", "rms_torque_nm"),
        ("TV τ [N·m/s]", "chattering"),
        ("obs conv [s]", "observer_convergence_time_s"),
        ("wall [s]", "wall_time_s"),
    ]
    if any(m.get("assumption1_violations") is not None for m in metrics.values()):
        cols.insert(-1, ("|h|<b samples", "assumption1_violations"))
    if any(m.get("saturated_fraction") for m in metrics.values()):
        cols.insert(-1, ("saturated", "saturated_fraction"))
    rows = [[c for c, _ in cols]]
    for name, m in metrics.items():
        rows.append([name] + [_fmt(m.get(key)) for _, key in cols[1:]])
    widths = [max(len(r[i]) for r in rows) for i in range(len(cols))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def _cmd_run(args: argparse.Namespace) -> int:
    from .metrics import compute_metrics
    from .scenario import load_scenario, prepare, run_prepared

    if args.robot is not None:
        from .scenario import robot_scenario

        sc = robot_scenario(args.robot, lock=args.lock, package_dirs=args.package_dir)
    else:
        sc = load_scenario(args.scenario)
    prep = prepare(sc, controllers=args.controller or None, duration=args.duration)
    sc = prep.scenario
    stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
    out = Path(args.out) if args.out else Path("runs") / f"{sc.name}-{stamp}"
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"ftsmc-pin: scenario {sc.name!r}, {sc.options.duration:g} s at dt = "
        f"{sc.options.dt * 1e3:g} ms, controllers: {', '.join(prep.controllers)}"
    )
    print(f"  output: {out}")
    results = {}
    metrics: dict[str, dict] = {}
    interrupted = False
    for name in prep.controllers:
        res = run_prepared(prep, name, progress=_ProgressBar(name))
        res.save(out / f"{name}.npz")
        results[name] = res
        metrics[name] = compute_metrics(res, band=sc.band, observer_band=sc.observer_band).as_dict()
        if res.status != "completed":
            print(f"  {name}: {res.status}: {res.message} (partial result saved)", file=sys.stderr)
        if res.status == "interrupted":
            interrupted = True
            break
    cases = _run_initial_conditions(prep, out, metrics) if not interrupted else {}
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print()
    print(format_metrics_table(metrics))
    print()
    written = [out / "metrics.json", *(out / f"{n}.npz" for n in results)]
    if not args.no_plots:
        from .plots import plot_all

        markers = _markers(results)
        kind = "pendulum" if prep.system.kind == "pendulum" else "arm"
        written += plot_all(
            list(results.values()),
            out,
            kind=kind,
            markers=markers,
            band=sc.band,
            initial_conditions=cases or None,
        )
    if not args.no_html:
        from .viewer import export_animation

        try:
            written.append(
                export_animation(
                    list(results.values()),
                    prep.system.robot,
                    out / "animation.html",
                    kind=prep.system.kind,
                )
            )
        except FtsmcError as exc:
            print(f"ftsmc-pin: animation not written: {exc}", file=sys.stderr)
    print(f"wrote {len(written)} files into {out}")
    if args.meshcat and not interrupted:
        from .viewer import watch_live

        watch_live(
            list(results.values()),
            prep.system.robot,
            speed=args.speed,
            zmq_url=args.zmq_url,
            kind=prep.system.kind,
        )
    return 130 if interrupted else 0


def _run_initial_conditions(prep, out: Path, metrics: dict[str, dict]) -> dict:
    """Run the first controller from each extra initial condition of the scenario (the
    paper's IV1-IV3, Figures 7-8); their metrics go into ``metrics`` as ``name@label``."""
    from .metrics import compute_metrics
    from .scenario import run_prepared

    sc = prep.scenario
    if not sc.initial_conditions:
        return {}
    name = next(iter(prep.controllers))
    cases = {}
    for label, q0, v0 in sc.initial_conditions:
        res = run_prepared(
            prep, name, progress=_ProgressBar(f"{name}@{label}"), q0=np.array(q0), v0=np.array(v0)
        )
        res.meta["initial_condition"] = label
        res.save(out / f"{name}@{label}.npz")
        metrics[f"{name}@{label}"] = compute_metrics(
            res, band=sc.band, observer_band=sc.observer_band
        ).as_dict()
        cases[f"{label}: q(0) = {list(q0)}, v(0) = {list(v0)}"] = res
    return cases


def _markers(results: dict) -> dict[str, float]:
    markers: dict[str, float] = {}
    for res in results.values():
        t_obs = res.meta.get("t_obs")
        if t_obs:
            markers["T_Obs (Eq. 13)"] = float(t_obs)
        t_bound = res.meta.get("t_bound")
        if t_bound:
            markers["T' bound"] = float(t_bound)
    return markers


def _cmd_bounds(args: argparse.Namespace) -> int:
    from . import params
    from .bounds import settling_time_report

    presets = {"example1": params.example1, "example2": params.example2}
    obs, sld = presets[args.example]()
    report = settling_time_report(obs, sld)
    if args.json:
        print(json.dumps(report.as_dict(), indent=2))
    else:
        print(f"Settling-time bounds for the paper's {args.example} gains")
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
