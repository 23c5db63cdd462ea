"""Your own robot: the FTSMC + FVECDO on a 3-joint arm described by a URDF of your own.

examples/my_robot/my_robot_description/ is a ROS-style package: urdf/my_robot.urdf refers to
its meshes as package://my_robot_description/meshes/*.stl (made by
examples/my_robot/make_meshes.py). ``load_robot`` finds package:// meshes in the URDF's folder
and its parents; when the package lives elsewhere, pass ``package_dirs=[folder that contains
my_robot_description]`` (as done here). The run is the default robot scenario
(``robot_scenario``, same as ``ftsmc-pin run --robot path/to/my_robot.urdf``). Writes into
--out: one .npz per controller, metrics.json, the figures (PNG) and animation.html.

    python examples/my_robot_tracking.py --duration 5
    python examples/my_robot_tracking.py --controller ftsmc --controller computed_torque
    python examples/my_robot_tracking.py --meshcat        # also watch it live
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.cli import format_metrics_table
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.plots import plot_all
from ftsmc_pin.robot import load_robot
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared
from ftsmc_pin.viewer import export_animation, watch_live

#: The folder that holds the package my_robot_description.
PACKAGE_ROOT = Path(__file__).resolve().parent / "my_robot"
URDF = PACKAGE_ROOT / "my_robot_description" / "urdf" / "my_robot.urdf"


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Load the custom arm, run the tracking scenario on it; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("runs/my_robot_tracking"))
    parser.add_argument(
        "--controller",
        action="append",
        help="ftsmc (default) and/or computed_torque; repeat to compare",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    robot = load_robot(URDF, package_dirs=[PACKAGE_ROOT])
    print(
        f"{robot.name}: joints {', '.join(robot.joint_names)}, end effector "
        f"{robot.end_effector_frame!r}, effort limits {robot.effort_limit} N·m"
    )
    scenario = robot_scenario(str(URDF), duration=args.duration)
    # robot_scenario has no package_dirs argument: set the scenario's [system] package_dirs
    scenario = dataclasses.replace(
        scenario, system={**scenario.system, "package_dirs": [str(PACKAGE_ROOT)]}
    )
    prepared = prepare(scenario, controllers=args.controller or ["ftsmc"])
    args.out.mkdir(parents=True, exist_ok=True)
    results, metrics, written = [], {}, []
    for name in prepared.controllers:
        result = run_prepared(prepared, name)
        written.append(result.save(args.out / f"{name}.npz"))
        results.append(result)
        metrics[name] = compute_metrics(result, band=scenario.band).as_dict()
    print(format_metrics_table(metrics))
    (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    written.append(args.out / "metrics.json")
    if not args.no_plots:
        written += plot_all(results, args.out, kind="arm", band=scenario.band)
    written.append(export_animation(results, prepared.system.robot, args.out / "animation.html"))
    print(f"wrote {len(written)} files into {args.out}")
    if args.meshcat:
        watch_live(results, prepared.system.robot, speed=args.speed)
    return written


if __name__ == "__main__":
    main()
