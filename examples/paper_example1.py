"""The paper's Example 1 (§4.1, Eq. 42-47, Figures 2-8) through the Python API.

The single inverted pendulum of Eq. 42 tracks y_des = sin(πt/2) under D_a = sin(10 x1) +
cos(x2), from IV1 = (1 rad, 0.5 rad/s), with four controllers: the FTSMC with the FVECDO,
Li & Cai (Eq. 43-45), Yang & Yang (Eq. 46-47) and a variable-exponent stand-in (the paper
does not give Moulay et al.'s law, PAPER-NOTES item 5). Then the FTSMC alone from the three
initial values IV1-IV3 (Figures 7-8); IV2 and IV3 cross |x1| = π/2 where h(x) = 0, so
Assumption 1 fails there (PAPER-NOTES item 2). Writes into --out: one .npz per run,
metrics.json, the figures (PNG) and animation.html (the pendulum as a cart and a pole).

    python examples/paper_example1.py                 # 10 s, as in the paper
    python examples/paper_example1.py --duration 3 --out runs/ex1
    python examples/paper_example1.py --meshcat       # also watch the four runs live
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from ftsmc_pin.runner import format_metrics_table, run_and_write
from ftsmc_pin.scenario import load_scenario, prepare
from ftsmc_pin.viewer import watch_live


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Run Example 1 and the IV1-IV3 cases; returns the files written."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, help="simulated time [s] (default: 10)")
    parser.add_argument("--out", type=Path, default=Path("runs/paper_example1"))
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--meshcat", action="store_true", help="play the runs live in meshcat")
    parser.add_argument("--speed", type=float, default=1.0, help="live playback rate")
    args = parser.parse_args(argv)

    # ftsmc, li_cai, yang_yang, ve_standin from IV1; then the FTSMC from IV1, IV2, IV3
    # ([[initial_conditions]] of examples/scenarios/paper_example1.toml, Figures 7-8)
    prepared = prepare(load_scenario("paper_example1"), duration=args.duration)
    run = run_and_write(prepared, args.out, plots=not args.no_plots)
    print(format_metrics_table(run.metrics, effort_unit="N"))  # u is a force on the cart
    print(f"wrote {len(run.files)} files into {args.out}")
    if args.meshcat:
        watch_live(list(run.results.values()), None, speed=args.speed, kind="pendulum")
    return run.files


if __name__ == "__main__":
    main()
