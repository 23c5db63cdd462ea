"""What a tuning trial costs beyond its simulations, and the time of a study.

Runs a study of one law on the shipped ``paper_example2_tune`` scenario (Example 2 on its
campaign) with ``--draws`` draws of ``--duration`` s per trial, then prints:

* the overhead of a trial beyond its simulations: (wall time of the trials − the wall time
  of their simulations) / the simulations' time, measured in this process (``--workers 1``,
  where the two are comparable: nothing else runs meanwhile). It holds everything a trial adds:
  Optuna's ask and tell with the SQLite storage, the law's validation of the sampled gains,
  building each run's scenario, plant and controller, and the metrics;
* with ``--workers W > 1``, the wall time of the same study on a local pool of W processes.

    python benchmarks/bench_tune.py --trials 30 --draws 8 --duration 5 --workers 1
    python benchmarks/bench_tune.py --trials 30 --draws 8 --duration 5 --workers 2

Timings depend on the machine and its load; compare ratios.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

from ftsmc_pin.scenario.overrides import read_scenario_data
from ftsmc_pin.tune.study import (
    ATTR_RESULT,
    KEY_RUN_WALL,
    KEY_SIM_WALL,
    open_study,
    run_trials,
    setup_from_data,
)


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
        start = time.perf_counter()
        run_trials(study, setup, args.trials, workers=args.workers)
        wall = time.perf_counter() - start
        trials = study.record.trials
        sims = sum(t.user_attrs[ATTR_RESULT][KEY_SIM_WALL] for t in trials)
        whole = sum(t.user_attrs[ATTR_RESULT][KEY_RUN_WALL] for t in trials)
    runs = args.trials * (args.draws + 1)
    print(
        f"{args.controller} on paper_example2_tune: {args.trials} trials x ({args.draws} draws "
        f"+ nominal) of {args.duration:g} s = {runs} runs, {args.workers} worker(s)"
    )
    print(f"  wall time {wall:.1f} s ({wall / args.trials:.3f} s per trial)")
    print(f"  simulations {sims:.1f} s ({sims / runs * 1e3:.1f} ms per run)")
    print(f"  runs, each with its scenario, plant and controller built: {whole:.1f} s")
    if args.workers == 1:
        print(f"  overhead beyond the simulations: {100 * (wall - sims) / sims:.1f} %")
        print(
            f"    of which the study (ask, validation, tell): {100 * (wall - whole) / sims:.1f} %"
        )
        print(f"    and building each run: {100 * (whole - sims) / sims:.1f} %")
    else:
        print(f"  speed-up over the simulations run one after the other: {sims / wall:.2f}x")
    print(f"  projected for 200 trials: {200 * wall / args.trials / 60:.1f} min")


if __name__ == "__main__":
    main()
