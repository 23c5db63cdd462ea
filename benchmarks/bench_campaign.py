"""What a robustness campaign costs beyond its simulations, how it scales with local workers,
and whether its memory stays flat in the number of draws (issue 29).

Three measurements on the shipped campaign ``paper_example2_campaign`` (Example 2, three
controllers), the numba cache filled first by an untimed draw:

1. overhead: ``--draws`` draws of 5 s run by ``run_campaign`` in this process with each draw
   journaled as the command does (a JSON line, fsynced), against the time of the simulations
   alone (``run_prepared`` of the same draws, each prepared outside the timer). Everything the
   campaign adds (drawing, building each draw through the validated reader, preparing its
   plant and controllers, measuring, journaling) is the difference. Best of ``--repeats``.
   Also the whole command (``ftsmc-pin campaign --workers 1``, a fresh process: its check of
   draw 0, the summary, the figures and the worst-run files) against the same simulations.
2. scaling: runs per second of 1 and 2 local workers (process pool, end to end, the pool's
   start included) on ``--scale-draws`` draws of 5 s.
3. memory: peak resident memory of a campaign of N draws of 2 s in a fresh process, for a few
   N: flat in N means the records, not the logs, are kept.

On a shared machine the times move with the other jobs: the ratios are what to read.

    python benchmarks/bench_campaign.py [--draws 20] [--repeats 3] [--scale-draws 40]
        [--memory 100 200 400]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftsmc_pin.campaign import draw_values, read_campaign, run_campaign  # noqa: E402
from ftsmc_pin.campaign.runs import records_to_json  # noqa: E402
from ftsmc_pin.campaign.spec import scenario_of_draw  # noqa: E402
from ftsmc_pin.scenario import prepare, run_prepared  # noqa: E402

CAMPAIGN = "paper_example2_campaign"


def journaled(path: Path):
    """An ``on_draw`` that appends and fsyncs each draw, as the command's journal does."""
    handle = open(path, "a", encoding="utf-8")  # noqa: SIM115

    def on_draw(records) -> None:
        handle.write(records_to_json(records[0].index, records) + "\n")
        handle.flush()
        os.fsync(handle.fileno())

    return on_draw, handle


def simulations_only(campaign, n: int, seed: int, duration: float) -> float:
    """Seconds spent in ``run_prepared`` alone for draws 0..n-1 (preparing is not timed)."""
    total = 0.0
    for k in range(n):
        sc = scenario_of_draw(campaign, draw_values(campaign, seed, k), k, duration)
        prep = prepare(sc)
        for name in prep.controllers:
            start = time.perf_counter()
            run_prepared(prep, name)
            total += time.perf_counter() - start
    return total


def overhead(draws: int, repeats: int) -> None:
    campaign = read_campaign(CAMPAIGN)
    duration = 5.0
    run_campaign(campaign, 1, seed=99, workers=1, duration=duration)  # fill the numba cache
    best_campaign, best_sim = float("inf"), float("inf")
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            on_draw, handle = journaled(Path(tmp) / f"runs{i}.jsonl")
            start = time.perf_counter()
            run_campaign(campaign, draws, seed=i, workers=1, duration=duration, on_draw=on_draw)
            best_campaign = min(best_campaign, time.perf_counter() - start)
            handle.close()
            best_sim = min(best_sim, simulations_only(campaign, draws, i, duration))
        print(f"overhead: {draws} draws x 3 controllers of {duration:g} s, best of {repeats}")
        print(f"  simulations alone     {best_sim:7.2f} s")
        print(f"  run_campaign+journal  {best_campaign:7.2f} s")
        print(f"  added by the campaign {best_campaign / best_sim - 1:7.1%} of the simulation time")
        out = Path(tmp) / "cli"
        command = [sys.executable, "-m", "ftsmc_pin.cli", "campaign",
                   CAMPAIGN, "--n", str(draws), "--seed", "0", "--workers", "1", "--duration",
                   str(duration), "--out", str(out), "--quiet"]  # fmt: skip
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, cwd=ROOT)
        wall = time.perf_counter() - start
        sim = simulations_only(campaign, draws, 0, duration)
        print(f"  whole command (fresh process, figures, worst files) {wall:7.2f} s: "
              f"{wall / sim - 1:.0%} over its simulations ({sim:.2f} s)")  # fmt: skip


def scaling(draws: int) -> None:
    campaign = read_campaign(CAMPAIGN)
    rates = {}
    for workers in (1, 2):
        start = time.perf_counter()
        records = run_campaign(campaign, draws, seed=7, workers=workers, duration=5.0)
        rates[workers] = len(records) / (time.perf_counter() - start)
    print(f"scaling: {draws} draws x 3 controllers of 5 s, end to end (pool start included)")
    for workers, rate in rates.items():
        print(f"  {workers} worker(s): {rate:6.2f} runs/s")
    print(f"  2 workers / 1 worker: {rates[2] / rates[1]:.2f}x  (os.cpu_count() = "
          f"{os.cpu_count()}, load average {os.getloadavg()[0]:.1f})")  # fmt: skip


_MEMORY_CHILD = """
import json, resource, sys
sys.path.insert(0, {root!r})
from ftsmc_pin.campaign import read_campaign, run_campaign
records = run_campaign(read_campaign({name!r}), {n}, seed=1, workers=1, duration=2.0)
print(json.dumps({{"runs": len(records),
                   "peak_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""


def memory(sizes: list[int]) -> None:
    print("memory: peak resident memory of a campaign of N draws of 2 s (fresh process)")
    peaks = []
    for n in sizes:
        code = _MEMORY_CHILD.format(root=str(ROOT), name=CAMPAIGN, n=n)
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                             text=True, cwd=ROOT).stdout  # fmt: skip
        data = json.loads(out.strip().splitlines()[-1])
        peaks.append(data["peak_kib"] / 1024)
        print(f"  N = {n:6d} ({data['runs']:6d} runs): peak {peaks[-1]:7.1f} MiB")
    if len(sizes) > 1:
        slope = (peaks[-1] - peaks[0]) / (sizes[-1] - sizes[0])
        print(f"  growth {slope * 1024:.1f} KiB per draw: 10 000 draws would add "
              f"{slope * (10_000 - sizes[-1]):.0f} MiB to {peaks[-1]:.0f} MiB")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--draws", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--scale-draws", type=int, default=40)
    parser.add_argument("--memory", type=int, nargs="*", default=[100, 200, 400])
    parser.add_argument("--only", choices=["overhead", "scaling", "memory"])
    args = parser.parse_args()
    if args.only in (None, "overhead"):
        overhead(args.draws, args.repeats)
    if args.only in (None, "scaling"):
        scaling(args.scale_draws)
    if args.only in (None, "memory") and args.memory:
        memory(args.memory)


if __name__ == "__main__":
    main()
