"""FTSMC + FVECDO tracking on any fixed-base robot, beyond the paper's two-link arm.

The default robot scenario (``robot_scenario``, also ``ftsmc-pin run --robot NAME``): the
actuated joints (grippers, fingers and wheels locked) track sums of sinusoids inside the joint
limits; the plant carries a payload and joint friction sized to the robot
(``ftsmc_pin.defaults``) that the controller does not know; torques are
limited to the URDF's efforts. The FTSMC uses Example 2's gains in acceleration units
(multiplied by the nominal inertia M0), so they carry over from the paper's arm. Writes into
--out: one .npz per controller, metrics.json, the figures (PNG) and animation.html (each mesh
file embedded once). ur5_tracking.py and panda_tracking.py run this script for those robots.

    python examples/robot_tracking.py --robot ur5                        # 10 s, FTSMC only
    python examples/robot_tracking.py --robot panda --duration 4 --controller ftsmc \\
        --controller computed_torque
    python examples/robot_tracking.py --robot path/to/arm.urdf --meshcat  # also watch it live
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.runner import format_metrics_table, run_and_write
from ftsmc_pin.scenario import prepare, robot_scenario
from ftsmc_pin.viewer import watch_live


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run the tracking scenario on the robot; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="ur5", help="ur5, panda, a robots/ name or a .urdf")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, help="output folder (default runs/<robot>_tracking)")
    parser.add_argument("--controller", action="append", help="ftsmc (default), computed_torque")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    scenario = robot_scenario(args.robot, duration=args.duration)
    out = args.out or Path("runs") / scenario.name
    prepared = prepare(scenario, controllers=args.controller or ["ftsmc"])
    run = run_and_write(prepared, out, plots=not args.no_plots)
    print(format_metrics_table(run.metrics))
    print(f"wrote {len(run.files)} files into {out}")
    if args.meshcat:
        watch_live(list(run.results.values()), prepared.system.robot, speed=args.speed)
    return run.files


if __name__ == "__main__":
    main()
