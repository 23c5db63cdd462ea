"""Regenerate the gallery of docs/robots.md: the default scenario of ``ftsmc-pin run --robot`` on
every fixed-base robot of example-robot-data (2 s, FTSMC and computed torque).

    python benchmarks/robot_gallery.py [NAME ...] [--duration S] [--json PATH]
    python benchmarks/robot_gallery.py --plant mujoco [--integrator implicitfast] [NAME ...]

With ``--plant mujoco`` each robot runs the FTSMC on both plants (Pinocchio's, then MuJoCo's
built from the same URDF) and the table puts the two settling times side by side.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from ftsmc_pin.gallery import fixed_base_robots, format_engine_rows, format_rows, robot_row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*")
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--json", metavar="PATH")
    parser.add_argument("--plant", choices=["pinocchio", "mujoco"], default="pinocchio")
    parser.add_argument("--integrator", default="rk4", help="with --plant mujoco")
    args = parser.parse_args()
    if args.plant == "mujoco":
        plant = {"engine": "mujoco", "integrator": args.integrator}
        pairs = []
        for name in args.robots or fixed_base_robots():
            pair = [robot_row(name, args.duration, ("ftsmc",), p) for p in (None, plant)]
            pairs.append(pair)
            print(f"# {name}: {pair[1].outcome} ({pair[0].wall:.1f} s, {pair[1].wall:.1f} s)",
                  flush=True)  # fmt: skip
        print(format_engine_rows([p[0] for p in pairs], [p[1] for p in pairs]))
        if args.json:
            with open(args.json, "w", encoding="utf-8") as f:
                json.dump([[asdict(r) for r in p] for p in pairs], f, indent=1, default=str)
        return
    rows = []
    for name in args.robots or fixed_base_robots():
        row = robot_row(name, duration=args.duration)
        rows.append(row)
        print(f"# {name}: {row.outcome} {row.message[:120]} ({row.wall:.1f} s)", flush=True)
    print(format_rows(rows))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump([asdict(r) for r in rows], f, indent=1, default=str)


if __name__ == "__main__":
    main()
