"""The figures of a campaign: the settling-time distribution of each controller, the settling
time against the drawn variable that explains most of its spread, and a strip of the worst
runs. Matplotlib's object API (no pyplot state), PNG through Agg."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .runs import CampaignRecord
from .summary import _column, most_influential, settling_or_never, value_columns

#: Resolution of the figures [dots per inch].
DPI = 120

#: The figure files a campaign writes.
CDF_NAME, DRIVER_NAME, WORST_NAME = "settling_cdf.png", "settling_driver.png", "worst_runs.png"


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=DPI, format="png")
    return path


def _by_controller(records: Sequence[CampaignRecord]) -> dict[str, list[CampaignRecord]]:
    out: dict[str, list[CampaignRecord]] = {}
    for r in records:
        out.setdefault(r.controller, []).append(r)
    return out


def settling_cdf_figure(records: Sequence[CampaignRecord], duration: float | None = None) -> Figure:
    """The empirical distribution function of the settling time of each controller, on one
    plot: F(t) = fraction of the runs settled by t; a curve that ends below 1 holds runs that
    never settled. The proven bound of a law is a dotted line of its colour."""
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    colors = [f"C{i}" for i in range(10)]
    for i, (name, rs) in enumerate(_by_controller(records).items()):
        t = np.sort(settling_or_never(rs))
        finite = t[np.isfinite(t)]
        n = len(t)
        y = np.arange(1, finite.size + 1) / n
        color = colors[i % len(colors)]
        label = f"{name} ({finite.size / n:.0%} settled)"
        if finite.size:
            end = duration if duration is not None else float(finite[-1])
            ax.step(np.r_[0.0, finite, end], np.r_[0.0, y, y[-1]], where="post", color=color,
                    label=label)  # fmt: skip
        else:
            ax.plot([], [], color=color, label=label)
        bounds = {r.t_bound_s for r in rs if math.isfinite(r.t_bound_s)}
        for b in sorted(bounds)[:1]:
            if duration is None or b <= duration:
                ax.axvline(b, color=color, linestyle=":", linewidth=1.0)
    ax.set_xlabel("settling time [s]")
    ax.set_ylabel("fraction of runs settled")
    ax.set_ylim(0.0, 1.02)
    ax.set_xlim(left=0.0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="lower right", fontsize="small", frameon=False)
    ax.set_title(f"Settling time over {len(records) // max(len(_by_controller(records)), 1)} draws")
    return fig


def driver_figure(records: Sequence[CampaignRecord], duration: float | None = None) -> Figure:
    """Per controller, the settling time against the drawn variable whose rank correlation
    with it is the largest (see `most_influential`);
    runs that never settled are crosses at the top."""
    groups = _by_controller(records)
    fig = Figure(figsize=(4.0 * len(groups), 3.6), layout="constrained")
    axes = fig.subplots(1, len(groups), squeeze=False)[0]
    for ax, (name, rs) in zip(axes, groups.items(), strict=True):
        best = most_influential(rs)
        ax.set_title(name, fontsize="medium")
        ax.set_ylabel("settling time [s]")
        ax.grid(True, alpha=0.3)
        if best is None:
            ax.text(0.5, 0.5, "no drawn variable explains it", ha="center", transform=ax.transAxes)
            continue
        column, rho = best
        key, j = next((k, j) for c, k, j in value_columns(rs) if c == column)
        x = _column(rs, key, j)
        t = settling_or_never(rs)
        ok = np.isfinite(t)
        ax.scatter(x[ok], t[ok], s=8, alpha=0.6)
        top = duration if duration is not None else (float(t[ok].max()) if ok.any() else 1.0)
        if (~ok).any():
            ax.scatter(x[~ok], np.full((~ok).sum(), top), marker="x", color="C3", s=14,
                       label="never settled")  # fmt: skip
            ax.legend(fontsize="small", frameon=False)
        ax.set_xlabel(f"{column}\n(Spearman ρ = {rho:+.2f})")
    return fig


def worst_figure(worst: Sequence[tuple[CampaignRecord, Any]], band: float | None = None) -> Figure:
    """A strip of the worst runs, one row per controller: max over joints of |Ξ1| against
    time, one panel each (the results are re-simulated from their draws)."""
    rows: dict[str, list[tuple[CampaignRecord, Any]]] = {}
    for record, result in worst:
        rows.setdefault(record.controller, []).append((record, result))
    n_cols = max((len(v) for v in rows.values()), default=1)
    fig = Figure(figsize=(3.0 * n_cols, 2.6 * max(len(rows), 1)), layout="constrained")
    axes = fig.subplots(max(len(rows), 1), n_cols, squeeze=False, sharey=True)
    for i, runs in enumerate(rows.values()):
        for j in range(n_cols):
            ax = axes[i][j]
            if j >= len(runs):
                ax.set_visible(False)
                continue
            record, result = runs[j]
            err = np.max(np.abs(result.error), axis=1)
            ax.semilogy(result.t, np.maximum(err, 1e-12), linewidth=0.9)
            if band is not None:
                ax.axhline(band, color="k", linestyle="--", linewidth=0.8)
            if record.status != "completed":
                state = record.status
            elif record.settled:
                state = f"T = {record.settling_time_s:.3g} s"
            else:
                state = "never settled"
            ax.set_title(f"{record.controller}, draw {record.index}: {state}", fontsize="small")
            ax.grid(True, alpha=0.3)
            if i == len(rows) - 1:
                ax.set_xlabel("t [s]")
        axes[i][0].set_ylabel("max |Ξ1| [rad]")
    return fig


def write_figures(
    records: Sequence[CampaignRecord],
    folder: Path,
    *,
    duration: float | None = None,
    worst: Sequence[tuple[CampaignRecord, Any]] = (),
    band: float | None = None,
) -> list[Path]:
    """Write the figures into ``folder`` (an existing, private folder: the caller moves them
    into place atomically); returns their paths."""
    paths = [
        _save(settling_cdf_figure(records, duration), folder / CDF_NAME),
        _save(driver_figure(records, duration), folder / DRIVER_NAME),
    ]
    if worst:
        paths.append(_save(worst_figure(worst, band), folder / WORST_NAME))
    return paths
