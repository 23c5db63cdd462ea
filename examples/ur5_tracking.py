"""FTSMC + FVECDO tracking on the UR5 (example-robot-data), beyond the paper's 2-link arm.

The default robot scenario (``robot_scenario``, also ``ftsmc-pin run --robot ur5``): all six
joints track sums of sinusoids inside the joint limits; the plant carries a 1 kg payload and
joint friction the controller does not know; torques are limited to the URDF's efforts. The
FTSMC uses Example 2's gains in acceleration units (multiplied by the nominal inertia M0), so
they carry over from the paper's arm. Writes into --out: one .npz per controller,
metrics.json, the figures (PNG) and animation.html (each mesh file embedded once).

    python examples/ur5_tracking.py                                   # 10 s, FTSMC only
    python examples/ur5_tracking.py --duration 4 --controller ftsmc --controller computed_torque
    python examples/ur5_tracking.py --meshcat                         # also watch it live
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.cli import format_metrics_table
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.plots import plot_all
from ftsmc_pin.scenario import prepare, robot_scenario, run_prepared
from ftsmc_pin.viewer import export_animation, watch_live

ROBOT = "ur5"


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run the tracking scenario on the UR5; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--out", type=Path, default=Path(f"runs/{ROBOT}_tracking"))
    parser.add_argument(
        "--controller",
        action="append",
        help="ftsmc (default) and/or computed_torque; repeat to compare",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    scenario = robot_scenario(ROBOT, duration=args.duration)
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
    robot = prepared.system.robot
    written.append(export_animation(results, robot, args.out / "animation.html"))
    print(f"wrote {len(written)} files into {args.out}")
    if args.meshcat:
        watch_live(results, robot, speed=args.speed)
    return written


if __name__ == "__main__":
    main()
