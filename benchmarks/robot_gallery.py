"""Regenerate the gallery of docs/robots.md: the default scenario of ``ftsmc-pin run --robot`` on
every fixed-base robot of example-robot-data (2 s, FTSMC and computed torque).

    python benchmarks/robot_gallery.py [NAME ...] [--duration S] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from ftsmc_pin.gallery import fixed_base_robots, format_rows, robot_row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*")
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--json", metavar="PATH")
    args = parser.parse_args()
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
