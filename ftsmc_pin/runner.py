"""Run a prepared scenario and write everything a run promises, in one place.

``ftsmc-pin run`` and the example scripts call :func:`run_and_write`: one ``.npz`` per
controller (saved as soon as it is computed, so an interrupted or diverged run keeps what it
has), the extra initial-condition cases, ``metrics.json``, the figures and ``animation.html``.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

import numpy as np

from .errors import FtsmcError
from .metrics import compute_metrics
from .result import Result
from .scenario import Prepared, run_prepared


class ProgressBar:
    """A minimal progress bar: a redrawn bar on a terminal, a few lines in a log file.

    Args:
        label: what is running.
        width: bar width [characters].
        stream: where to write (default stderr).
    """

    def __init__(self, label: str, width: int = 30, stream: TextIO | None = None) -> None:
        self.label = label
        self.width = width
        self.stream = stream if stream is not None else sys.stderr
        self._last = -1.0
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())

    def __call__(self, k: int, n: int) -> None:
        frac = 1.0 if n <= 0 else min(max(k / n, 0.0), 1.0)
        step = 0.01 if self._tty else 0.25
        if frac - self._last < step and frac < 1.0:
            return
        self._last = frac
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        lead = "\r" if self._tty else ""
        self.stream.write(f"{lead}  {self.label:<18} [{bar}] {100 * frac:5.1f}%")
        if frac >= 1.0 or not self._tty:
            self.stream.write("\n")
        self.stream.flush()


def _fmt(x: object, spec: str = ".3g") -> str:
    if x is None:
        return "—"
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def format_metrics_table(metrics: dict[str, dict], effort_unit: str = "N·m") -> str:
    """A plain-text table of the main metrics, one row per controller.

    Args:
        metrics: metrics per controller (``Metrics.as_dict()``).
        effort_unit: unit of the control input (N·m for a robot, N for the pendulum's force).
    """
    u = effort_unit
    cols = [
        ("controller", None),
        ("status", "status"),
        ("settle [s]", "settling_time_s"),
        ("RMS err [rad]", "rms_error_rad"),
        ("max err [rad]", "max_error_rad"),
        (f"max|u| [{u}]", "max_torque_nm"),
        (f"RMS u [{u}]", "rms_torque_nm"),
        (f"TV u [{u}/s]", "chattering"),
        ("D̂a conv [s]", "observer_convergence_time_s"),
        ("wall [s]", "wall_time_s"),
    ]
    if any(m.get("assumption1_violations") is not None for m in metrics.values()):
        cols.insert(-1, ("|h|<b samples", "assumption1_violations"))
    if any(m.get("saturated_fraction") for m in metrics.values()):
        cols.insert(-1, ("saturated", "saturated_fraction"))
    rows = [[c for c, _ in cols]]
    for name, m in metrics.items():
        rows.append([name] + [_fmt(m.get(key)) for _, key in cols[1:]])
    widths = [max(len(r[i]) for r in rows) for i in range(len(cols))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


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
        progress: show a progress bar per run on stderr.
        log: where warnings go (default stderr).
    """
    log = log if log is not None else sys.stderr
    sc = prep.scenario
    run = RunOutput(out=Path(out))
    run.out.mkdir(parents=True, exist_ok=True)

    def simulate_one(name: str, label: str, **initial: np.ndarray) -> Result:
        res = run_prepared(prep, name, progress=ProgressBar(label) if progress else None, **initial)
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
    metrics_path.write_text(json.dumps(run.metrics, indent=2))
    run.files.append(metrics_path)
    results = list(run.results.values())
    kind = prep.system.kind
    if plots:
        from .plots import plot_all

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
            run.files.append(
                export_animation(results, prep.system.robot, run.out / "animation.html", kind=kind)
            )
        except FtsmcError as exc:
            print(f"animation not written: {exc}", file=log)
    return run
