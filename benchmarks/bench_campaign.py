"""What a robustness campaign costs beyond its simulations, how it scales with local workers,
and whether its memory stays flat in the number of draws (issue 29).

Three measurements on the shipped campaign ``paper_example2_campaign`` (Example 2, three
controllers), the numba cache filled first by an untimed draw:

1. overhead: ``--draws`` draws of 5 s run by ``run_campaign`` in this process with each draw
   journaled as the command does (a JSON line, fsynced); the time spent in the simulations
   (``run_prepared``) is added up during the same campaign, and everything else (drawing,
   building each draw through the validated reader, preparing its plant and controllers,
   measuring, journaling) is the campaign's overhead. ``--repeats`` tries, the median. Then
   the costs paid once per campaign (checking draw 0; the table, summary, figures and worst
   runs), against the simulations of 1000 draws.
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
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftsmc_pin.campaign import check_campaign, read_campaign, run_campaign  # noqa: E402
from ftsmc_pin.campaign import runs as campaign_runs  # noqa: E402
from ftsmc_pin.campaign.command import CampaignSettings, write_outputs  # noqa: E402
from ftsmc_pin.campaign.runs import records_to_json  # noqa: E402

CAMPAIGN = "paper_example2_campaign"


def journaled(path: Path):
    """An ``on_draw`` that appends and fsyncs each draw, as the command's journal does."""
    handle = open(path, "a", encoding="utf-8")  # noqa: SIM115

    def on_draw(records) -> None:
        handle.write(records_to_json(records[0].index, records) + "\n")
        handle.flush()
        os.fsync(handle.fileno())

    return on_draw, handle


class SimulationTimer:
    """Wraps the campaign's ``run_prepared`` to add up the time spent in the simulations, so
    that the overhead is measured within the same campaign run (the load of the machine
    changes both alike)."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def __enter__(self) -> SimulationTimer:
        self._original = campaign_runs.run_prepared

        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return self._original(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        campaign_runs.run_prepared = timed
        return self

    def __exit__(self, *exc) -> None:
        campaign_runs.run_prepared = self._original


def overhead(draws: int, repeats: int) -> None:
    campaign = read_campaign(CAMPAIGN)
    duration = 5.0
    run_campaign(campaign, 1, seed=99, workers=1, duration=duration)  # fill the numba cache
    ratios = []
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(repeats):
            on_draw, handle = journaled(Path(tmp) / f"runs{i}.jsonl")
            with SimulationTimer() as timer:
                start = time.perf_counter()
                records = run_campaign(
                    campaign, draws, seed=i, workers=1, duration=duration, on_draw=on_draw
                )
                total = time.perf_counter() - start
            handle.close()
            ratios.append((total - timer.seconds) / timer.seconds)
            print(f"  try {i + 1}: {total:6.2f} s, of which simulations {timer.seconds:6.2f} s: "
                  f"the campaign adds {ratios[-1]:.1%}")  # fmt: skip
        print(f"overhead: {draws} draws x 3 controllers of {duration:g} s, {repeats} tries")
        print(f"  added by the campaign per run: median {statistics.median(ratios):.1%} of the "
              f"simulation time (min {min(ratios):.1%}, max {max(ratios):.1%})")  # fmt: skip
        settings = CampaignSettings(scenario=str(campaign.path), digest=campaign.digest,
                                    n=draws, seed=0, controllers=("ftsmc", "ftsmc_implicit",
                                    "boukattaya"), duration=duration, worst=5)  # fmt: skip
        start = time.perf_counter()
        check_campaign(campaign, 0, None, duration)
        checked = time.perf_counter() - start
        start = time.perf_counter()
        write_outputs(campaign, settings, records, Path(tmp), complete=True)
        written = time.perf_counter() - start
        share = (checked + written) / (1000 * timer.seconds / draws)
        print(f"  once per campaign: checking draw 0 {checked:.2f} s, outputs (table, summary, "
              f"figures, 5 worst runs of each controller re-simulated) {written:.2f} s: "
              f"{share:.1%} of the simulations of 1000 draws")  # fmt: skip


def scaling(draws: int) -> None:
    campaign = read_campaign(CAMPAIGN)
    rates, steady = {}, {}
    for workers in (1, 2):
        arrivals: list[float] = []
        start = time.perf_counter()
        stamp = arrivals.append  # one list per worker count
        records = run_campaign(
            campaign, draws, seed=7, workers=workers, duration=5.0,
            on_draw=lambda rs, stamp=stamp: stamp(time.perf_counter()),
        )  # fmt: skip
        rates[workers] = len(records) / (time.perf_counter() - start)
        # after each worker's first draw (its start-up and cache load): the steady rate
        first = arrivals[workers - 1]
        steady[workers] = (len(arrivals) - workers) * 3 / (arrivals[-1] - first)
    print(f"scaling: {draws} draws x 3 controllers of 5 s")
    for workers in rates:
        print(f"  {workers} worker(s): {rates[workers]:6.2f} runs/s end to end (pool start "
              f"included), {steady[workers]:6.2f} runs/s after the first draws")  # fmt: skip
    print(f"  2 workers / 1 worker: {rates[2] / rates[1]:.2f}x end to end, "
          f"{steady[2] / steady[1]:.2f}x steady (os.cpu_count() = {os.cpu_count()}, "
          f"load average {os.getloadavg()[0]:.1f})")  # fmt: skip


_MEMORY_CHILD = """
import json, resource, sys
sys.path.insert(0, {root!r})
from ftsmc_pin.campaign import read_campaign, run_campaign
from ftsmc_pin.campaign.runs import CampaignRecord
records = run_campaign(read_campaign({name!r}), {n}, seed=1, workers=1, duration=2.0)
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
# the records of a 10 000-draw campaign, as independent objects read back from their JSON
lines = [r.to_json() for r in records]
held = [CampaignRecord.from_dict(json.loads(lines[i % len(lines)]))
        for i in range({target} * len(records) // {n})]
print(json.dumps({{"runs": len(records), "peak_kib": peak, "held": len(held),
                   "with_records_kib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}}))
"""

#: The campaign size whose records the memory check holds [draws].
MEMORY_TARGET = 10_000


def memory(sizes: list[int]) -> None:
    print("memory: peak resident memory of a campaign of N draws of 2 s (fresh process)")
    peaks = []
    for n in sizes:
        code = _MEMORY_CHILD.format(root=str(ROOT), name=CAMPAIGN, n=n, target=MEMORY_TARGET)
        out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True,
                             text=True, cwd=ROOT).stdout  # fmt: skip
        data = json.loads(out.strip().splitlines()[-1])
        peaks.append(data["peak_kib"] / 1024)
        print(f"  N = {n:6d} ({data['runs']:6d} runs): peak {peaks[-1]:7.1f} MiB; holding the "
              f"{data['held']} records of {MEMORY_TARGET} draws as well: "
              f"{data['with_records_kib'] / 1024:7.1f} MiB")  # fmt: skip
    if len(sizes) > 1:
        print(f"  peak from N = {sizes[0]} to {sizes[-1]}: {peaks[-1] - peaks[0]:+.1f} MiB")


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
