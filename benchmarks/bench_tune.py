"""What a tuning trial costs beyond its simulations, and the time of a study.

Runs a study of one law on the shipped ``paper_example2_tune`` scenario (Example 2 on its
campaign) with ``--draws`` draws of ``--duration`` s per trial (each trial also runs the
nominal scenario), after a warm-up trial that compiles or loads the law and the kernel.

**The overhead, by wall time** (``--workers 1``): the trials run in this process, one thing at
a time, so their wall times add up. The simulations are the simulator's stepping loops (each
run's ``Result.wall_time``, from its first period to its last); the overhead is

    (wall time of the trials - the simulations' wall time) / the simulations' wall time,

everything a trial adds to its loops. It is split into

* the driver: the sampler's ask; the repair (the law's validation of the sampled gains,
  bisected when it refuses them); scoring and the sampler's tell; writing the trial to the
  SQLite study (Optuna's RDB storage, one transaction per trial);
* the runs beyond their loops: looking up the draw's prepared system (built by the first
  trial), building the controller from the gains, the simulator's own set-up of each run and
  its log, the metrics.

On a loaded machine the process waits for a core now and then, in its loops and in the rest
alike; the ratio is what to compare (the CPU time over the wall time is printed).

**The overhead, by CPU time** (any ``--workers``): the CPU time of every process (the driver,
and each run measured where it ran) beyond the CPU time of the simulator's calls, over the
latter. It is robust to the load, but counts the simulator's set-up of each run as simulation
(about 1 ms a run), so it reads a little lower than the wall-time overhead.

**The study's time** (``--workers W > 1``): the same study on a local pool of W processes
(its start and the workers' loading of the compiled code included): the wall time and the
speed-up over the simulations run one after the other.

    python benchmarks/bench_tune.py --trials 30 --draws 8 --duration 5 --workers 1
    python benchmarks/bench_tune.py --trials 200 --draws 8 --duration 5 --workers 2

The sampler's ask takes longer as the study grows (multivariate TPE over every finished
trial): a 30-trial run shows the start of a study. Timings depend on the machine and its
load; compare ratios.
"""

from __future__ import annotations

import argparse
import copy
import os
import tempfile
import time
from pathlib import Path

from ftsmc_pin.scenario.overrides import read_scenario_data
from ftsmc_pin.tune.study import (
    ATTR_RESULT,
    KEY_RUN_CPU,
    KEY_RUN_WALL,
    KEY_SIM_CPU,
    KEY_SIM_WALL,
    open_study,
    run_trials,
    setup_from_data,
)

#: The driver's phases, as `TuneStudy.seconds` names them, and what the report calls them.
PHASES = {
    "sample": "the sampler's ask",
    "repair": "the law's validation of the sampled gains (repair)",
    "tell": "scoring and the sampler's tell",
    "record": "writing the trial to study.db",
}


def main() -> None:
    """Run the benchmark and print its lines."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--controller", default="ftsmc")
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--draws", type=int, default=8)
    ap.add_argument("--duration", type=float, default=5.0, help="[s] of each run")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args()
    path, raw = read_scenario_data("paper_example2_tune")
    raw = copy.deepcopy(raw)
    raw["duration"] = args.duration
    raw["tune"]["draws"] = args.draws
    setup = setup_from_data(raw, path, args.controller)
    # warm-up: one trial's runs compile (or load) the law and the kernel in this process
    with tempfile.TemporaryDirectory() as warm:
        run_trials(open_study(setup, Path(warm)), setup, 1, workers=1)
    with tempfile.TemporaryDirectory() as folder:
        study = open_study(setup, Path(folder))
        cpu, start = time.process_time(), time.perf_counter()
        run_trials(study, setup, args.trials, workers=args.workers)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        results = [t.user_attrs[ATTR_RESULT] for t in study.record.trials]
    sims, runs_wall = (sum(r[k] for r in results) for k in (KEY_SIM_WALL, KEY_RUN_WALL))
    sims_cpu, runs_cpu = (sum(r[k] for r in results) for k in (KEY_SIM_CPU, KEY_RUN_CPU))
    # the driver's own CPU: with 1 worker the runs ran in this process
    driver_cpu = cpu - runs_cpu if args.workers == 1 else cpu
    runs = args.trials * (args.draws + 1)
    print(
        f"{args.controller} on paper_example2_tune: {args.trials} trials x ({args.draws} draws "
        f"+ nominal) of {args.duration:g} s = {runs} runs, {args.workers} worker(s); load "
        f"average {os.getloadavg()[0]:.1f}"
    )
    print(f"  wall time {wall:.1f} s ({wall / args.trials:.3f} s per trial)")
    print(f"  simulations {sims:.1f} s ({sims / runs * 1e3:.1f} ms per run)")

    def share(seconds: float, of: float = sims) -> str:
        return f"{100 * seconds / of:.1f} %"

    if args.workers == 1:
        print(f"  CPU time of this process {cpu:.1f} s ({100 * cpu / wall:.0f} % of the wall time)")
        print(f"  overhead beyond the simulations (wall time): {share(wall - sims)}")
        driver = wall - runs_wall
        print(f"    the driver: {share(driver)}")
        for key, label in PHASES.items():
            print(f"      {label}: {share(study.seconds[key])}")
        print(f"      the rest of the driver: {share(driver - sum(study.seconds.values()))}")
        print(f"    the runs beyond their loops: {share(runs_wall - sims)}")
    else:
        print(f"  speed-up over the simulations run one after the other: {sims / wall:.2f}x")
        print("  the driver's phases (wall time, while the workers run):")
        for key, label in PHASES.items():
            print(f"      {label}: {share(study.seconds[key])}")
    beyond = driver_cpu + runs_cpu - sims_cpu
    print(
        f"  overhead beyond the simulator's calls (CPU time): {share(beyond, sims_cpu)} (the "
        f"driver {share(driver_cpu, sims_cpu)}, the runs {share(runs_cpu - sims_cpu, sims_cpu)})"
    )
    print(f"  projected for 200 trials: {200 * wall / args.trials / 60:.1f} min")


if __name__ == "__main__":
    main()
