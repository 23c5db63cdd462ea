"""``ftsmc-pin campaign``: its options, settings file, journal (``--resume``) and outputs."""

from __future__ import annotations

import math
import shutil
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from ..errors import FtsmcError, InvalidParameter, OutputError, ScenarioError, UsageError
from ..outputs import (
    OutputLock,
    atomic_move,
    atomic_write_text,
    critical,
    make_output_dir,
    output_error,
    staging,
    strict_json,
)
from ..pool import add_executor_arguments, dask_executor
from ..progress import Reporter
from ..resume import Journal, SavedSettings
from ..scenario.prepare import duration_error
from ..simulate.options import check_duration
from .runs import (
    CampaignInterrupted,
    CampaignRecord,
    check_draw_count,
    records_from_json,
    records_to_json,
    run_campaign,
    sort_records,
)
from .spec import Campaign, check_campaign, read_campaign

#: Files of a campaign folder: its settings, and one JSON line per finished draw.
CONFIG_NAME, JOURNAL_NAME = "campaign-config.json", "runs.jsonl"

#: Outputs rewritten from the journal at the end (or at an interruption).
CSV_NAME, SUMMARY_NAME, WORST_DIR = "campaign.csv", "summary.json", "worst"

#: Worst runs exported by default.
DEFAULT_WORST = 5

#: Progress lines printed when stderr is not a terminal (no bar): one per this fraction.
PROGRESS_STEP = 0.1


@dataclass(frozen=True)
class CampaignSettings(SavedSettings):
    """What determines the runs of a campaign, saved as ``campaign-config.json``; ``--resume``
    continues only a campaign with the same settings (and an unchanged scenario file).

    Attributes:
        scenario: the scenario file (absolute path).
        digest: SHA-256 of the scenario file.
        n: number of draws.
        seed: the campaign's seed.
        controllers: controller names, in order.
        duration: duration override [s] (None: the scenario's).
        worst: worst runs exported per controller.
    """

    scenario: str
    digest: str
    n: int
    seed: int
    controllers: tuple[str, ...]
    duration: float | None
    worst: int

    KIND = "campaign"


def draw_journal(path: Path) -> Journal[tuple[int, list[CampaignRecord]]]:
    """``runs.jsonl`` of a campaign: one line per finished draw, (its index, its records);
    a draw journaled twice counts once."""
    return Journal(path, lambda draw: records_to_json(*draw), records_from_json, lambda d: d[0])


def add_parser(subparsers: Any) -> None:
    """Add the ``campaign`` command to the subparsers of ``ftsmc-pin``."""
    p = subparsers.add_parser(
        "campaign",
        help="robustness campaign: N runs with scenario keys drawn from [campaign]",
        description="Run draw 0 ... N-1 of a campaign scenario (a scenario with a [campaign] "
        "table of distributions) for each controller, on local processes or a Dask cluster; "
        "write campaign.csv, summary.json, the figures and worst/.",
    )
    p.add_argument("scenario", help="campaign scenario (shipped name or .toml path)")
    p.add_argument("--n", type=int, required=True, help="number of draws")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default 0)")
    add_executor_arguments(p)
    p.add_argument("--controller", action="append", metavar="NAME",
                   help="run only this controller (repeatable)")  # fmt: skip
    p.add_argument("--duration", type=float, metavar="S", help="duration of every run [s]")
    p.add_argument(
        "--worst",
        type=int,
        default=DEFAULT_WORST,
        metavar="K",
        help=f"worst runs of each controller exported to DIR/worst (default {DEFAULT_WORST})",
    )
    p.add_argument("--out", metavar="DIR", help="output folder (default runs/campaign-NAME-TIME)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="finish the interrupted campaign in --out DIR (same scenario and settings)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress (bar or lines)")
    p.set_defaults(func=run_campaign_cli)


def _settings(args: Any, campaign: Campaign, controllers: Sequence[str]) -> CampaignSettings:
    return CampaignSettings(
        scenario=str(campaign.path.resolve()) if campaign.path is not None else campaign.name,
        digest=campaign.digest,
        n=args.n,
        seed=args.seed,
        controllers=tuple(controllers),
        duration=args.duration,
        worst=args.worst,
    )


def _check_args(args: Any) -> None:
    check_draw_count(args.n)
    if isinstance(args.seed, bool) or not isinstance(args.seed, int) or args.seed < 0:
        raise UsageError(f"--seed must be an integer >= 0, got {args.seed!r}")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be an integer >= 1, got {args.workers}")
    if args.duration is not None:
        try:
            check_duration(args.duration)
        except InvalidParameter as exc:  # as run and sweep say it (through prepare)
            raise duration_error(exc) from None
    if args.worst < 0:
        raise UsageError(f"--worst must be an integer >= 0, got {args.worst}")
    if args.out is not None and not args.out.strip():
        raise UsageError("--out is empty: give the output folder, e.g. --out runs/campaign")
    if args.resume and args.out is None:
        raise UsageError("--resume needs --out DIR, the folder of the campaign to finish")


class _Progress:
    """Runs done, runs per second and the ETA: a bar on a terminal, else a line every
    ``PROGRESS_STEP`` of the runs."""

    def __init__(self, reporter: Reporter, total: int, quiet: bool) -> None:
        self.bar = reporter.sweep_bar(total)
        self.lines = not reporter.enabled and not quiet
        self.total = total
        self.done = 0
        self.start = time.perf_counter()
        self.next = PROGRESS_STEP

    def __call__(self, record: CampaignRecord) -> None:
        self.bar(record)
        self.done += 1
        if self.lines and self.total and self.done / self.total >= self.next - 1e-12:
            self.next += PROGRESS_STEP
            elapsed = time.perf_counter() - self.start
            rate = self.done / elapsed if elapsed > 0 else math.inf
            eta = (self.total - self.done) / rate if rate > 0 else math.inf
            print(
                f"  campaign: {self.done}/{self.total} runs, {rate:.2f} runs/s, ETA {eta:.0f} s",
                file=sys.stderr,
                flush=True,
            )

    def close(self) -> None:
        self.bar.close()


def _resimulate(campaign: Campaign, record: CampaignRecord, duration: float | None):
    """The full result of one run of the campaign (for the figure of the worst runs), and its
    settling band [rad]."""
    from ..scenario import prepare, run_prepared
    from .spec import scenario_of_draw

    sc = scenario_of_draw(campaign, record.values, record.index, duration)
    prep = prepare(sc, controllers=[record.controller])
    return run_prepared(prep, record.controller), sc.band


def write_outputs(
    campaign: Campaign,
    settings: CampaignSettings,
    records: list[CampaignRecord],
    folder: Path,
    *,
    complete: bool,
    elapsed_s: float | None = None,
    reporter: Reporter | None = None,
) -> list[Path]:
    """``campaign.csv`` and ``summary.json`` (always), the figures and ``worst/`` (when the
    campaign is complete); returns the files written."""
    from .figures import write_figures
    from .summary import csv_text, summarize, worst_records
    from .worst import write_worst

    reporter = reporter if reporter is not None else Reporter(enabled=False)
    written = [atomic_write_text(folder / CSV_NAME, csv_text(records))]
    worst_entries: list[dict[str, Any]] = []
    if complete and records:
        worst = worst_records(records, settings.worst)
        worst_dir = folder / WORST_DIR
        with critical():
            shutil.rmtree(worst_dir, ignore_errors=True)
        if worst:
            worst_dir.mkdir(exist_ok=True)
            for (path, replay), r in zip(
                write_worst(campaign, worst, worst_dir, settings.duration), worst, strict=True
            ):
                written.append(path)
                worst_entries.append(
                    {
                        "index": r.index,
                        "controller": r.controller,
                        "file": f"{WORST_DIR}/{path.name}",
                        "replay": replay,
                    }
                )
        with reporter.writing("figures"), staging(folder) as tmp:
            runs = [_resimulate(campaign, r, settings.duration) for r in worst]
            strip = [(r, result) for r, (result, _) in zip(worst, runs, strict=True)]
            band = runs[0][1] if runs else None
            ends = [r.simulated_time_s for r in records if math.isfinite(r.simulated_time_s)]
            duration = max(ends) if ends else None
            for p in write_figures(records, tmp, duration=duration, worst=strip, band=band):
                written.append(atomic_move(p, folder / p.name))
    summary = {
        "scenario": settings.scenario,
        "n": settings.n,
        "seed": settings.seed,
        "complete": complete,
        "draws_done": len({r.index for r in records}),
        "runs_done": len(records),
        "wall_time_s": elapsed_s,
        "controllers": summarize(records),
        "worst": worst_entries,
    }
    written.append(atomic_write_text(folder / SUMMARY_NAME, strict_json(summary, indent=2)))
    return written


def _resume_settings(folder: Path, fresh: CampaignSettings) -> CampaignSettings:
    config = folder / CONFIG_NAME
    if not config.is_file():
        raise UsageError(
            f"--resume --out {folder}: no {CONFIG_NAME} there; give the folder of an earlier "
            "ftsmc-pin campaign"
        )
    saved = CampaignSettings.from_json(config.read_text(encoding="utf-8"), str(config))
    diff = [f.name for f in fields(saved) if getattr(saved, f.name) != getattr(fresh, f.name)]
    if diff:
        what = ", ".join(
            f"{name} {getattr(fresh, name)!r} (was {getattr(saved, name)!r})"
            if name != "digest"
            else "the scenario file changed"
            for name in diff
        )
        raise UsageError(
            f"--resume continues the campaign in {folder} with its own settings; these differ: "
            f"{what}; give the same scenario and options, or a new --out"
        )
    return saved


def run_campaign_cli(args: Any) -> int:
    """``ftsmc-pin campaign SCENARIO --n N``: check the campaign, run its draws (journaling
    each as it ends), print the summary, write the outputs. Returns the exit status.

    On Ctrl-C or SIGTERM the partial ``campaign.csv`` and ``summary.json`` are written from
    the journaled draws, and the same command with ``--resume`` runs the others (the records
    then equal an uninterrupted campaign's).
    """
    from datetime import datetime

    from ..outputs import SignalGuard

    _check_args(args)
    campaign = read_campaign(args.scenario)
    prep0 = check_campaign(campaign, args.seed, args.controller, args.duration)
    names = list(prep0.controllers)
    settings = _settings(args, campaign, names)
    if args.out is not None:
        folder = Path(args.out)
    else:
        stamp = datetime.now().strftime("%Y%m%d-%H%M%S")
        folder = Path("runs") / f"campaign-{campaign.name}-{stamp}"
    if args.resume:
        if not (folder / CONFIG_NAME).is_file():
            _resume_settings(folder, settings)  # raises: nothing to resume
    folder = make_output_dir(folder)
    client = None
    with OutputLock(folder):
        journal = draw_journal(folder / JOURNAL_NAME)
        if args.resume:
            _resume_settings(folder, settings)
            previous = {k: rs for k, rs in journal.read() if k < settings.n}
        else:
            stale = (CSV_NAME, SUMMARY_NAME, JOURNAL_NAME, WORST_DIR, "settling_cdf.png",
                     "settling_driver.png", "worst_runs.png")  # fmt: skip
            settings.save(folder / CONFIG_NAME, [folder / name for name in stale])
            previous = {}
        journal.open(sorted(previous.items()))
        executor = None
        where = f"{args.workers or 'all'} local workers"
        if args.scheduler is not None:
            client, executor = dask_executor(args.scheduler)
            where = f"Dask scheduler {args.scheduler}"
        todo = settings.n - len(previous)
        print(
            f"ftsmc-pin campaign: {campaign.name}, {settings.n} draws of "
            f"{len(campaign.variables)} variables x {len(names)} controllers "
            f"({', '.join(names)}), seed {settings.seed}, on {where}"
            + (f"; resuming: {len(previous)} draws done" if args.resume else "")
        )
        reporter = Reporter(quiet=args.quiet)
        progress = _Progress(reporter, todo * len(names), args.quiet)

        def on_draw(records: list[CampaignRecord]) -> None:
            if journal.append((records[0].index, records)):
                for r in records:
                    progress(r)

        interrupted = False
        start = time.perf_counter()
        try:
            run_campaign(
                campaign,
                settings.n,
                settings.seed,
                controllers=names,
                executor=executor,
                workers=args.workers,
                duration=settings.duration,
                done=set(previous),
                on_draw=on_draw,
            )
        except CampaignInterrupted:
            interrupted = True
        except FtsmcError:  # a bad draw: the finished draws are written, then the error
            progress.close()
            journal.close()
            kept = sort_records([r for _, rs in journal.read() for r in rs])
            write_outputs(campaign, settings, kept, folder, complete=False)
            raise
        finally:
            progress.close()
            journal.close()
            if client is not None:
                client.close()
        elapsed = time.perf_counter() - start
        records = sort_records([r for _, rs in journal.read() for r in rs])
        records = [r for r in records if r.index < settings.n]
        done = len({r.index for r in records})
        if interrupted:
            SignalGuard.silence_active()  # the partial outputs are written whatever comes now
            print(
                f"ftsmc-pin campaign: interrupted; keeping the {done} of {settings.n} draws "
                f"finished (finish with the same command and --resume --out {folder})"
            )
        complete = done == settings.n
        try:
            written = write_outputs(
                campaign, settings, records, folder, complete=complete,
                elapsed_s=None if args.resume else elapsed, reporter=reporter,
            )  # fmt: skip
        except OSError as exc:
            if isinstance(exc, OutputError):
                raise
            raise output_error(exc, folder) from None
    if interrupted:
        return SignalGuard.interrupted_status()
    if not complete:  # pragma: no cover - every draw either ends journaled or raises
        raise ScenarioError(f"the campaign ended with {done} of {settings.n} draws")
    from .summary import format_summary, summarize

    print(format_summary(summarize(records)))
    ran = todo * len(names)
    rate = ran / max(elapsed, 1e-9)
    print(f"  ran {todo} draws ({ran} runs) in {elapsed:.1f} s ({rate:.2f} runs/s)")
    written = [*written, folder / JOURNAL_NAME, folder / CONFIG_NAME]
    print(f"wrote {len(written)} files into {folder}")
    return 0
