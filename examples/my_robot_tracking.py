"""Your own robot: the FTSMC + FVECDO on a 3-joint arm described by a URDF of your own.

examples/my_robot/my_robot_description/ is a ROS-style package: urdf/my_robot.urdf refers to
its meshes as package://my_robot_description/meshes/*.stl (made by
examples/my_robot/make_meshes.py). ``load_robot`` finds package:// meshes in the URDF's folder
and its parents; when the package lives elsewhere, pass ``package_dirs=[folder that contains
my_robot_description]`` (as done here; the CLI has ``--package-dir``). The run is the
default robot scenario (``robot_scenario``, same as ``ftsmc-pin run --robot
path/to/my_robot.urdf``). Writes into
--out: one .npz per controller, metrics.json, the figures (PNG) and animation.html.

    python examples/my_robot_tracking.py --duration 5
    python examples/my_robot_tracking.py --controller ftsmc --controller computed_torque
    python examples/my_robot_tracking.py --meshcat        # also watch it live
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.robot import load_robot
from ftsmc_pin.runner import format_metrics_table, run_and_write
from ftsmc_pin.scenario import prepare, robot_scenario
from ftsmc_pin.viewer import watch_live

#: The folder that holds the package my_robot_description.
PACKAGE_ROOT = Path(__file__).resolve().parent / "my_robot"
URDF = PACKAGE_ROOT / "my_robot_description" / "urdf" / "my_robot.urdf"


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Load the custom arm, run the tracking scenario on it; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path("runs/my_robot_tracking"))
    parser.add_argument("--controller", action="append", help="ftsmc (default), computed_torque")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    robot = load_robot(URDF, package_dirs=[PACKAGE_ROOT])
    print(
        f"{robot.name}: joints {', '.join(robot.joint_names)}, end effector "
        f"{robot.end_effector_frame!r}, effort limits {robot.effort_limit} N·m"
    )
    scenario = robot_scenario(str(URDF), duration=args.duration, package_dirs=[str(PACKAGE_ROOT)])
    prepared = prepare(scenario, controllers=args.controller or ["ftsmc"])
    run = run_and_write(prepared, args.out, plots=not args.no_plots)
    print(format_metrics_table(run.metrics))
    print(f"wrote {len(run.files)} files into {args.out}")
    if args.meshcat:
        watch_live(list(run.results.values()), prepared.system.robot, speed=args.speed)
    return run.files


if __name__ == "__main__":
    main()
