"""``ftsmc-pin tune SCENARIO --controller NAME --trials N [--workers W | --scheduler ADDRESS]
[--out DIR]``: gains from the scenario's ``[tune]`` table, with an Optuna study in DIR."""

from __future__ import annotations

import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any

from ..errors import UsageError
from ..pool import add_executor_arguments, dask_executor
from .outputs import write_outputs
from .study import (
    STUDY_FILE,
    check_workers,
    choose,
    completed,
    default_workers,
    evaluate_gains,
    open_study,
    read_setup,
    run_trials,
    trial_gains,
)


def add_parser(subparsers: Any) -> None:
    """Add the ``tune`` command to the subparsers of ``ftsmc-pin``."""
    p = subparsers.add_parser(
        "tune",
        help="tune a controller's gains to the scenario's [tune] spec (Optuna study)",
        description="Tune the gains of one controller to the spec of the scenario's [tune] "
        "table, robustly over its [campaign] draws, with an Optuna study in DIR/study.db "
        "(resumable: the same command finishes an interrupted study, a larger --trials extends "
        "it); write best.toml, summary.json and history.png or pareto.png.",
    )
    p.add_argument("scenario", help="tuning scenario (shipped name or .toml path)")
    p.add_argument("--controller", required=True, metavar="NAME", help="the controller to tune")
    p.add_argument("--trials", type=int, required=True, metavar="N",
                   help="the study's total of finished trials")  # fmt: skip
    add_executor_arguments(p)
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/tune-NAME-CONTROLLER)")
    p.add_argument("--quiet", action="store_true", help="no line per trial")
    p.set_defaults(func=run_tune_cli)


def _line(trial, score, objectives, start: float, done: int, total: int) -> str:
    values = ", ".join(f"{n} {v:.4g}" for n, v in zip(objectives, score.objectives, strict=True))
    state = "meets the spec" if score.feasible else "misses the spec"
    rate = (time.perf_counter() - start) / max(done, 1)
    return (f"trial {trial.number}: {values}; {state} ({done}/{total} done, "
            f"{rate:.2f} s per trial)")  # fmt: skip


def run_tune_cli(args: Any) -> int:
    """Run ``ftsmc-pin tune``; returns the exit code (0 done, 130 interrupted)."""
    if isinstance(args.trials, bool) or not isinstance(args.trials, int) or args.trials < 1:
        raise UsageError(f"--trials must be an integer >= 1, got {args.trials!r}")
    setup = read_setup(args.scenario, args.controller)
    out = Path(args.out) if args.out else Path("runs") / f"tune-{setup.name}-{setup.controller}"
    client = executor = None
    workers = default_workers() if args.workers is None else check_workers(args.workers)
    if getattr(args, "scheduler", None):
        client, executor = dask_executor(args.scheduler)
        workers = max(1, len(client.scheduler_info().get("workers", {})))
    study = open_study(setup, out)
    before = completed(study)
    quiet = getattr(args, "quiet", False)
    print(
        f"tune {setup.name}: controller {setup.controller}, {len(setup.space.dimensions)} gains "
        f"searched, {setup.spec.draws} draws per trial, {before} of {args.trials} trials done "
        f"({out / STUDY_FILE})",
        file=sys.stderr,
    )
    start = time.perf_counter()
    count = 0

    def report(trial, score) -> None:
        nonlocal count
        count += 1
        if not quiet:
            line = _line(trial, score, setup.spec.objectives, start, count, args.trials - before)
            print(line, file=sys.stderr)

    interrupted = threading.Event()

    def on_sigint(signum, frame) -> None:
        if interrupted.is_set():  # a second Ctrl-C: at once
            raise KeyboardInterrupt
        interrupted.set()

    previous = signal.signal(signal.SIGINT, on_sigint)
    try:
        try:
            run_trials(study, setup, args.trials, executor=executor, workers=workers,
                       on_trial=report, stop=interrupted.is_set)  # fmt: skip
        except KeyboardInterrupt:
            print(
                f"interrupted: {completed(study)} of {args.trials} trials are in "
                f"{out / STUDY_FILE}; run the same command again to finish the study",
                file=sys.stderr,
            )
            return 130
        chosen, front = choose(study.record, setup.spec)
        verification = None
        if setup.spec.verify_draws:
            try:
                verification = evaluate_gains(
                    setup, trial_gains(chosen), setup.spec.verify_seed,
                    setup.spec.verify_draws, executor=executor, workers=workers,
                    stop=interrupted.is_set,
                )  # fmt: skip
            except KeyboardInterrupt:
                print(
                    f"interrupted while verifying the chosen gains: the {completed(study)} "
                    f"trials are in {out / STUDY_FILE}; run the same command again to verify "
                    "them and write the outputs",
                    file=sys.stderr,
                )
                return 130
        paths = write_outputs(setup, study.record, out, chosen, front, verification)
    finally:
        signal.signal(signal.SIGINT, previous)
        if client is not None:
            client.close()
    met = "meets the spec" if front else "NO trial meets the spec: the least violating one"
    values = ", ".join(f"{n} {v:.4g}" for n, v in zip(setup.spec.objectives, chosen.values,
                                                       strict=True))  # fmt: skip
    print(f"chosen: trial {chosen.number} ({values}; {met})")
    for key in ("best", "figure", "summary"):
        print(f"  {paths[key]}")
    print(f"  inspect the study: optuna-dashboard {out / STUDY_FILE}")
    return 0
