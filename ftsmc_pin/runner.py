"""Run a prepared scenario and write everything a run promises, in one place.

``ftsmc-pin run`` and the example scripts call :func:`run_and_write`: one ``.npz`` per
controller (saved as soon as it is computed, so an interrupted or diverged run keeps what it
has), the extra initial-condition cases, ``metrics.json``, the figures and ``animation.html``.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from .errors import FtsmcError
from .metrics import (
    compute_metrics,
    format_metrics_table,  # noqa: F401  (re-exported: examples import it here)
    strict_json,
)
from .progress import Reporter
from .result import Result
from .scenario import Prepared, run_prepared


@dataclass
class RunOutput:
    """What :func:`run_and_write` produced.

    Attributes:
        out: the output folder.
        results: one result per controller, in the scenario's order.
        metrics: metrics per controller (and per ``controller@case``), as written.
        cases: results of the extra initial conditions, keyed by their legend label.
        files: every file written.
        interrupted: whether a run was interrupted (Ctrl-C); later runs were skipped.
    """

    out: Path
    results: dict[str, Result] = field(default_factory=dict)
    metrics: dict[str, dict] = field(default_factory=dict)
    cases: dict[str, Result] = field(default_factory=dict)
    files: list[Path] = field(default_factory=list)
    interrupted: bool = False


def _markers(results: dict[str, Result]) -> dict[str, float]:
    """Vertical lines for the figures: T_Obs and the proven bound of the FTSMC run, when
    they fall inside the simulated time (a bound past the end would only stretch the axes)."""
    markers: dict[str, float] = {}
    for res in results.values():
        end = float(res.t[-1]) if res.n_samples else 0.0
        for key, label in (("t_obs", "T_Obs (Eq. 13)"), ("t_bound", "T' bound")):
            value = res.meta.get(key)
            if value and float(value) <= end:
                markers[label] = float(value)
    return markers


def run_and_write(
    prep: Prepared,
    out: str | Path,
    *,
    plots: bool = True,
    html: bool = True,
    progress: bool = True,
    log: TextIO | None = None,
) -> RunOutput:
    """Simulate every controller of a prepared scenario and write all outputs into ``out``.

    Args:
        prep: the prepared (validated) scenario.
        out: output folder (created).
        plots: write the PNG figures.
        html: write ``animation.html``.
        progress: show a progress bar per run and a line per output on stderr (only when it
            is a terminal, see :class:`~ftsmc_pin.progress.Reporter`).
        log: where warnings go (default stderr).
    """
    log = log if log is not None else sys.stderr
    sc = prep.scenario
    run = RunOutput(out=Path(out))
    run.out.mkdir(parents=True, exist_ok=True)
    reporter = Reporter(quiet=not progress)

    def simulate_one(name: str, label: str, **initial: np.ndarray) -> Result:
        bar = reporter.run_bar(label)
        try:
            res = run_prepared(prep, name, progress=bar, **initial)
        finally:
            bar.close()
        if initial:
            res.meta["initial_condition"] = label
        run.files.append(res.save(run.out / f"{label}.npz"))
        run.metrics[label] = compute_metrics(
            res, band=sc.band, observer_band=sc.observer_band
        ).as_dict()
        if res.status != "completed":
            print(f"  {label}: {res.status}: {res.message} (partial result saved)", file=log)
        run.interrupted = res.status == "interrupted"
        return res

    for name in prep.controllers:
        run.results[name] = simulate_one(name, name)
        if run.interrupted:
            break
    if sc.initial_conditions and not run.interrupted:
        first = next(iter(prep.controllers))  # Figures 7-8 show the proposed controller
        for label, q0, v0 in sc.initial_conditions:
            res = simulate_one(first, f"{first}@{label}", q0=np.array(q0), v0=np.array(v0))
            # the figure appends q(0) to the label itself
            run.cases[f"{label} (v(0) = {', '.join(f'{x:g}' for x in v0)})"] = res
            if run.interrupted:
                break
    metrics_path = run.out / "metrics.json"
    metrics_path.write_text(strict_json(run.metrics, indent=2))
    run.files.append(metrics_path)
    results = list(run.results.values())
    kind = prep.system.kind
    if plots:
        from .plots import plot_all

        with reporter.writing("figures"):
            run.files += plot_all(
                results,
                run.out,
                kind="pendulum" if kind == "pendulum" else "arm",
                markers=_markers(run.results),
                band=sc.band,
                initial_conditions=run.cases or None,
            )
    if html:
        from .viewer import export_animation

        try:
            with reporter.writing("animation.html"):
                html_path = run.out / "animation.html"
                run.files.append(export_animation(results, prep.system.robot, html_path, kind=kind))
        except FtsmcError as exc:
            print(f"animation not written: {exc}", file=log)
    return run
