"""The paper's Example 2 (§4.2, Eq. 48-57, Figures 9-14) through the Python API.

A two-link arm (Eq. 48-49) tracks y_des of Eq. 51 under the external torque of Eq. 50; the
FTSMC with the FVECDO (Eq. 8-9, 20-21) is compared with Boukattaya et al.'s controller
(Eq. 55-57). The scenario is examples/scenarios/paper_example2.toml (Ω = 1.2 instead of the
printed 0.4, PAPER-NOTES item 1). Writes into --out: one .npz per controller, metrics.json,
the figures (PNG) and animation.html (open it in a browser; no server needed).

    python examples/paper_example2.py                       # 20 s, as in the paper
    python examples/paper_example2.py --duration 5 --out runs/ex2
    python examples/paper_example2.py --meshcat --speed 0.5  # also watch it live
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.runner import format_metrics_table, run_and_write
from ftsmc_pin.scenario import load_scenario, prepare
from ftsmc_pin.viewer import watch_live


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run Example 2; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, help="simulated time [s] (default: 20)")
    parser.add_argument("--out", type=Path, default=Path("runs/paper_example2"))
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    scenario = load_scenario("paper_example2")  # examples/scenarios/paper_example2.toml
    prepared = prepare(scenario, duration=args.duration)  # builds and validates everything
    # one .npz per controller ("ftsmc", "boukattaya"), metrics.json, figures, animation.html
    run = run_and_write(prepared, args.out, plots=not args.no_plots)
    print(format_metrics_table(run.metrics))
    print(f"wrote {len(run.files)} files into {args.out}")
    if args.meshcat:
        watch_live(list(run.results.values()), prepared.system.robot, speed=args.speed)
    return run.files


if __name__ == "__main__":
    main()
