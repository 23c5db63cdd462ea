"""A real robot's sensors and actuators on Example 2 (the table of docs/results.md).

Example 2 (two-link arm, 20 s at 1 ms, its default perturbation) with the FTSMC in both
discretizations and Boukattaya et al., under each effect of ``SimulationOptions`` alone:
ideal; a delay of 1 and of 2 control periods; a 17-bit encoder (2π/2¹⁷ rad per count, the
velocity differenced from the counts); a 2 ms first-order actuator lag. For each run it prints
the status, the settling time, the steady RMS error and the chattering that
``ftsmc_pin.metrics.compute_metrics`` reports, as a Markdown table.

    python benchmarks/sensor_study.py [--duration 20] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftsmc_pin.metrics import compute_metrics  # noqa: E402
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared  # noqa: E402

CONTROLLERS = {
    "ftsmc": "FTSMC, explicit",
    "ftsmc_implicit": "FTSMC, implicit",
    "boukattaya": "Boukattaya et al.",
}
EFFECTS = {
    "ideal": {},
    "delay 1 period": {"delay_periods": 1},
    "delay 2 periods": {"delay_periods": 2},
    "17-bit encoder": {"encoder_resolution": 2 * math.pi / 2**17},
    "2 ms actuator lag": {"actuator_time_constant": 2e-3},
}


def _cell(result, metrics) -> str:
    if result.status != "completed":
        return f"diverged at {result.t[-1]:.3f} s | – | –"
    settle = metrics.settling_time_s
    settle_text = "not settled" if settle is None else f"{settle:.3f} s"
    return f"{settle_text} | {metrics.rms_error_rad:.3g} | {metrics.chattering:.3g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="override the 20 s")
    parser.add_argument("--json", type=Path, default=None, help="also write the numbers")
    args = parser.parse_args()
    prep = prepare(load_scenario("paper_example2_variants"), controllers=list(CONTROLLERS),
                   duration=args.duration)  # fmt: skip
    base = prep.options
    rows: dict[str, dict[str, dict]] = {}
    for effect, changes in EFFECTS.items():
        prep.options = replace(base, **changes)
        rows[effect] = {}
        for name in CONTROLLERS:
            result = run_prepared(prep, name)
            metrics = compute_metrics(result)
            rows[effect][name] = {
                "status": result.status,
                "message": result.message,
                "settling_time_s": metrics.settling_time_s,
                "rms_error_rad": metrics.rms_error_rad,
                "chattering": metrics.chattering,
                "cell": _cell(result, metrics),
            }
            print(f"# {effect:18s} {name:15s} {rows[effect][name]['cell']}", file=sys.stderr)
    head = " | ".join(f"{label}: settling | RMS error [rad] | chattering [N·m/s]"
                      for label in CONTROLLERS.values())  # fmt: skip
    print(f"| effect | {head} |")
    print("|---" * (1 + 3 * len(CONTROLLERS)) + "|")
    for effect, cells in rows.items():
        print(f"| {effect} | " + " | ".join(c["cell"] for c in cells.values()) + " |")
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1), encoding="utf-8")


if __name__ == "__main__":
    main()
