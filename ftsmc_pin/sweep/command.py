"""``ftsmc-pin sweep``: settings, the journal of finished runs (``--resume``), the outputs."""

from __future__ import annotations

import json
import math
from collections.abc import Iterator
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import SweepError, SweepInterrupted
from ..metrics import MIN_DWELL_FRACTION
from ..outputs import (
    OutputLock,
    atomic_move,
    atomic_write_text,
    make_output_dir,
    staging,
    strict_json,
)
from ..progress import Reporter
from ..resume import Journal, SavedSettings
from ..scenario import Prepared, load_scenario, prepare
from ..sensor_options import with_sensor_options
from .runs import (
    CONFIG_NAME,
    JOURNAL_NAME,
    SweepRecord,
    check_sweep_size,
    run_sweep,
    summarize,
    write_records,
)
from .states import (
    DEFAULT_MAX_ERROR,
    DEFAULT_MIN_ERROR,
    InitialState,
    iter_random_initial_states,
    iter_uniform_initial_states,
)


@dataclass(frozen=True)
class SweepSettings(SavedSettings):
    """What determines the runs of a CLI sweep, saved as ``sweep-config.json`` so that
    ``--resume DIR`` continues it with identical results.

    Attributes:
        scenario: the scenario file (absolute path) or shipped name.
        controllers: controller names, in order.
        n: number of random initial states.
        seed: seed of the initial states.
        mode: "log" or "uniform" (resolved from "auto").
        min_error, max_error: error range of the log mode [rad].
        duration: duration override [s] (None: the scenario's).
        band: settling band override [rad] (None: the scenario's).
        delay_periods, encoder_resolution, actuator_time_constant: overrides of the
            scenario's ``[simulation]`` keys of the same names (None: the scenario's).
    """

    scenario: str
    controllers: tuple[str, ...]
    n: int
    seed: int
    mode: str
    min_error: float
    max_error: float
    duration: float | None
    band: float | None
    delay_periods: int | None = None
    encoder_resolution: float | tuple[float, ...] | None = None
    actuator_time_constant: float | tuple[float, ...] | None = None

    KIND = "sweep"


def _record_to_json(record: SweepRecord) -> str:
    """One journal line, strict JSON (`strict_json`, as
    ``metrics.json`` and ``sweep.json``): a non-finite float (NaN: never settled, not
    completed) is written as ``null``, so ``jq`` and ``json.loads(parse_constant=...)`` read
    every line; `_record_from_json` reads ``null`` back as NaN."""
    return strict_json(asdict(record))


def _nan_if_null(value: Any) -> Any:
    if value is None:
        return math.nan
    if isinstance(value, list):
        return tuple(_nan_if_null(x) for x in value)
    return value


def _record_from_json(line: str) -> SweepRecord | None:
    """A record of the journal (``null`` read as NaN; a journal written with bare ``NaN``
    tokens by an older version still reads), or None for a line cut by a crash."""
    try:
        data = {k: _nan_if_null(v) for k, v in json.loads(line).items()}
        data["q0"], data["v0"] = tuple(data["q0"]), tuple(data["v0"])
        return SweepRecord(**data)
    except (ValueError, TypeError, KeyError, AttributeError):
        return None


def run_journal(path: Path) -> Journal[SweepRecord]:
    """``runs.jsonl`` of a sweep: one line per finished run, named by (controller, initial
    state index)."""
    return Journal(path, _record_to_json, _record_from_json, lambda r: (r.controller, r.index))


def _settings_from_args(args: Any) -> tuple[SweepSettings, Any]:
    """Settings of a new sweep from the command line (validated), and the prepared scenario."""
    from ..scenario import resolve_scenario_path

    if args.band is not None and not (args.band > 0 and math.isfinite(args.band)):
        raise SweepError(f"--band must be a finite settling band > 0 rad, got {args.band:g}")
    path = resolve_scenario_path(args.scenario)
    scenario = str(path.resolve())
    prep, sensors = _prepare(scenario, args.controller, args.duration, args.band, args)
    mode = args.mode
    if mode == "auto":
        mode = "log" if prep.system.kind == "pendulum" else "uniform"
    log_only = [
        flag
        for flag, value in (("--min-error", args.min_error), ("--max-error", args.max_error))
        if value is not None
    ]
    if log_only and mode != "log":
        verb = "applies" if len(log_only) == 1 else "apply"
        raise SweepError(
            f"{' and '.join(log_only)} {verb} to --mode log only (the size of a log-mode "
            f"initial error); this sweep draws q(0) uniformly over the joint ranges ({mode}): "
            "leave them out, or give --mode log"
        )
    settings = SweepSettings(
        scenario=scenario,
        controllers=tuple(prep.controllers),
        n=args.n,
        seed=args.seed,
        mode=mode,
        min_error=DEFAULT_MIN_ERROR if args.min_error is None else args.min_error,
        max_error=DEFAULT_MAX_ERROR if args.max_error is None else args.max_error,
        duration=args.duration,
        band=args.band,
        **sensors,
    )
    return settings, prep


def _prepare(
    scenario: str,
    controllers: list[str] | None,
    duration: float | None,
    band: float | None,
    sensors: object,
) -> tuple[Prepared, dict[str, Any]]:
    """The sweep's prepared scenario, and the changes its sensor and actuator options made.

    The overrides are those of ``ftsmc-pin run``, checked alike: ``duration`` is
    ``prepare``'s (None leaves the scenario's), the sensor and actuator options of
    ``sensors`` (the command line, or the saved settings of ``--resume``) go through
    `with_sensor_options`; ``band`` (None: the scenario's) is the sweep's own.
    """
    sc = load_scenario(scenario)
    if band is not None:
        sc = replace(sc, band=float(band))
    sc, changes = with_sensor_options(sc, sensors)
    return prepare(sc, controllers=controllers, duration=duration), changes


def _states_of(settings: SweepSettings, prep: Any) -> Iterator[InitialState]:
    """The initial states of a CLI sweep, generated lazily (identical on every call)."""
    if settings.seed < 0:
        raise SweepError(f"--seed must be an integer >= 0, got {settings.seed}")
    if settings.mode == "log":
        ref0 = prep.system.reference.sample(0.0)
        return iter_random_initial_states(
            ref0.q,
            ref0.v,
            settings.n,
            seed=settings.seed,
            min_error=settings.min_error,
            max_error=settings.max_error,
        )
    lo, hi = (
        prep.system.robot.position_limits
        if prep.system.robot is not None
        else (np.full(1, -np.pi), np.full(1, np.pi))
    )
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    return iter_uniform_initial_states(lo, hi, settings.n, seed=settings.seed)


def run_sweep_cli(args) -> int:
    """``ftsmc-pin sweep SCENARIO`` (or ``--resume DIR``): run, print a summary, write the
    CSV/JSON, ``summary.json`` and the figure.

    Every finished run is appended to ``DIR/runs.jsonl`` at once; on Ctrl-C or SIGTERM the
    partial ``sweep.csv``, ``sweep.json`` and ``summary.json`` are written from the finished
    runs and ``--resume DIR`` runs the others (identical results).
    """
    from datetime import datetime

    from ..outputs import SignalGuard

    resume = getattr(args, "resume", None)
    if resume is not None:
        folder = Path(resume)
        config = folder / CONFIG_NAME
        if not config.is_file():
            raise SweepError(
                f"--resume {resume}: no {CONFIG_NAME} there; give the folder of an earlier "
                "ftsmc-pin sweep"
            )
        settings = SweepSettings.from_json(config.read_text(encoding="utf-8"), str(config))
        if args.scenario is not None and Path(args.scenario).stem != Path(settings.scenario).stem:
            raise SweepError(
                f"--resume {resume} continues the sweep of {settings.scenario}, not "
                f"{args.scenario!r}: leave the scenario out"
            )
        saved = (settings.scenario, list(settings.controllers), settings.duration, settings.band)
        prep, _ = _prepare(*saved, settings)
    else:
        if args.scenario is None:
            raise SweepError("give a scenario (name or .toml path), or --resume DIR")
        settings, prep = _settings_from_args(args)
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        folder = (
            Path(args.out)
            if args.out is not None
            else Path("runs") / f"sweep-{prep.scenario.name}-{stamp}"
        )
        if args.out is not None and not args.out.strip():
            raise SweepError("--out is empty: give the output folder, e.g. --out runs/sweep")
    names = list(settings.controllers)
    runs = settings.n * len(names)
    check_sweep_size(runs, prep.system.model.nv)
    states = _states_of(settings, prep)  # checks n, seed and the ranges before anything runs
    workers = args.workers
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise SweepError(
            f"--workers {workers}: give a number of processes >= 1 (or leave it out: one per CPU)"
        )
    if workers is not None and workers > runs:
        print(f"ftsmc-pin sweep: --workers {workers} capped to {runs} (one per run)")
        workers = runs
    folder = make_output_dir(folder)
    with OutputLock(folder):
        journal = run_journal(folder / JOURNAL_NAME)
        if resume is None:
            stale = ("sweep.csv", "sweep.json", "summary.json", JOURNAL_NAME)
            settings.save(folder / CONFIG_NAME, [folder / name for name in stale])
            previous: list[SweepRecord] = []
        else:
            previous = journal.read()
        journal.open(previous)
        done = {(r.controller, r.index) for r in previous}
        print(
            f"ftsmc-pin sweep: {prep.scenario.name}, {settings.n} initial states "
            f"({settings.mode}) x {len(names)} controllers"
            + (f"; resuming: {len(done)} runs done" if resume is not None else "")
        )
        interrupted = False
        reporter = Reporter(quiet=getattr(args, "quiet", False))
        bar = reporter.sweep_bar(runs - len(done))

        def on_record(record: SweepRecord) -> None:
            journal.append(record)
            bar(record)

        try:
            records = run_sweep(
                prep.scenario,
                states,
                controllers=names,
                workers=workers,
                count=settings.n,
                done=done,
                on_record=on_record,
            )
        except SweepInterrupted as exc:
            records, interrupted = exc.records, True
        finally:
            bar.close()
            journal.close()
        order = {name: k for k, name in enumerate(names)}
        if interrupted:  # the journal holds exactly the runs finished (a run is journaled first)
            records = journal.read()
        else:
            records = [*previous, *records]
        records = sorted(records, key=lambda r: (order[r.controller], r.index))
        if interrupted:
            SignalGuard.silence_active()  # the partial outputs are written whatever comes now
            print(
                f"ftsmc-pin sweep: interrupted; keeping the {len(records)} of {runs} runs "
                f"finished (continue with --resume {folder})"
            )
        written = _write_outputs(
            records, folder, prep, complete=not interrupted, runs=runs, reporter=reporter
        )
    if interrupted:
        return SignalGuard.interrupted_status()
    summary = summarize(records)
    late = False
    for name, s in summary.items():
        line = f"  {name:<16} converged {s['converged']}/{s['runs']}"
        if s["inconclusive"]:
            line += f" ({s['inconclusive']} inconclusive)"
            late = True
        if s["converged"]:
            line += (
                f", settling median {s['settling_median_s']:.3g} s, max {s['settling_max_s']:.3g} s"
            )
        if math.isfinite(s["corr_settling_log_error"]):
            line += f", corr(T, log e0) = {s['corr_settling_log_error']:.2f}"
        print(line)
    if late:
        print(
            f"  inconclusive: in the band only over the last {MIN_DWELL_FRACTION:.0%} of the "
            "run, too short to tell a settling from a passage; give a longer --duration"
        )
    bound = _t_bound(prep)
    if bound is not None:
        print(f"  T' bound of the FTSMC's reaching law (Eq. 24 or Eq. 41 + T'_s): {bound:.3g} s")
    written = [*written, folder / JOURNAL_NAME, folder / CONFIG_NAME]
    names_written = ", ".join(sorted(p.name for p in written))
    print(f"wrote {len(written)} files into {folder}: {names_written}")
    return 0


def _write_outputs(
    records: list[SweepRecord],
    folder: Path,
    prep: Any,
    *,
    complete: bool,
    runs: int,
    reporter: Reporter | None = None,
) -> list[Path]:
    """sweep.csv, sweep.json, summary.json and the figure (when there is a record)."""
    if not records:
        return []
    reporter = reporter if reporter is not None else Reporter(enabled=False)
    with reporter.writing("sweep.csv, sweep.json"):
        written = write_records(records, folder)
    bound = _t_bound(prep)
    summary = {
        "bound_s": bound,
        "complete": complete,
        "runs_done": len(records),
        "runs_total": runs,
        "controllers": summarize(records),
    }
    written.append(atomic_write_text(folder / "summary.json", strict_json(summary, indent=2)))
    if complete:
        from ..plots import plot_sweep

        with reporter.writing("sweep_settling_time.png"), staging(folder) as tmp:
            duration = prep.scenario.options.duration
            for p in plot_sweep([asdict(r) for r in records], tmp, bound=bound, duration=duration):
                written.append(atomic_move(p, folder / p.name))
    return written


def _t_bound(prep) -> float | None:
    for ctrl in prep.controllers.values():
        bound = ctrl.t_bound
        if bound is not None:
            return float(bound)
    return None
