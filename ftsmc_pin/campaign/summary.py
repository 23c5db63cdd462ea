"""A campaign's table and summary: ``campaign.csv``, the quantiles per controller, the variable
that explains most of a metric's spread, and the worst runs."""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy.stats import rankdata

from .runs import METRIC_FIELDS, CampaignRecord

#: Quantiles of ``summary.json`` [-].
QUANTILES = {"p50": 0.50, "p95": 0.95, "p99": 0.99, "max": 1.0}

#: Metrics whose quantiles ``summary.json`` gives, over the completed runs (settling time:
#: over every run, a run that never settles counting as later than any that does).
SUMMARY_METRICS = ("settling_time_s", "max_torque_nm", "rms_error_rad", "chattering")


def value_columns(records: Sequence[CampaignRecord]) -> list[tuple[str, str, int | None]]:
    """The CSV columns of the drawn values: (column, key, entry) with entry None for a scalar;
    a per-joint value gets one column per entry, ``key[j]``."""
    columns: list[tuple[str, str, int | None]] = []
    if not records:
        return columns
    for key, value in records[0].values.items():
        if isinstance(value, list) and all(isinstance(v, (int, float)) for v in value):
            columns.extend((f"{key}[{j}]", key, j) for j in range(len(value)))
        else:
            columns.append((key, key, None))
    return columns


def _cell(value: Any) -> Any:
    if isinstance(value, float) and math.isnan(value):
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, dict)):
        from ..scenario.overrides import format_toml_value

        return format_toml_value(value)
    return value


def csv_text(records: Sequence[CampaignRecord]) -> str:
    """``campaign.csv``: one row per draw and controller, the drawn values then the metrics
    (an empty cell: NaN, never reached or does not apply)."""
    columns = value_columns(records)
    header = ["index", "controller", *(c for c, _, _ in columns), "status", *METRIC_FIELDS,
              "within_bound"]  # fmt: skip
    text = io.StringIO(newline="")
    writer = csv.writer(text)
    writer.writerow(header)
    for r in records:
        drawn = [_cell(r.values[key] if j is None else r.values[key][j]) for _, key, j in columns]
        metrics = [_cell(getattr(r, f)) for f in METRIC_FIELDS]
        within = "" if r.within_bound is None else _cell(r.within_bound)
        writer.writerow([r.index, r.controller, *drawn, r.status, *metrics, within])
    return text.getvalue()


def _quantiles(values: np.ndarray) -> dict[str, float | None]:
    """Empirical quantiles (an observed value each, no interpolation); None for none or +inf
    (a quantile that falls on a run that never settled)."""
    if values.size == 0:
        return dict.fromkeys(QUANTILES)
    out: dict[str, float | None] = {}
    for name, q in QUANTILES.items():
        x = float(np.quantile(values, q, method="inverted_cdf"))
        out[name] = x if math.isfinite(x) else None
    return out


def _column(records: Sequence[CampaignRecord], key: str, j: int | None) -> np.ndarray | None:
    """A drawn variable as floats (None when it is not numeric)."""
    out = []
    for r in records:
        v = r.values.get(key)
        v = v[j] if j is not None else v
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            return None
        out.append(float(v))
    return np.asarray(out)


def settling_or_never(records: Sequence[CampaignRecord]) -> np.ndarray:
    """Settling times [s], +inf for a run that never settled (or did not complete)."""
    return np.array([r.settling_time_s if r.settled else math.inf for r in records])


def most_influential(
    records: Sequence[CampaignRecord], metric: str = "settling_time_s"
) -> tuple[str, float] | None:
    """The drawn numeric variable whose rank correlation with ``metric`` is the largest in
    magnitude (Spearman's ρ: monotone effects, a never-settled run ranked last), and ρ.

    None when no variable varies or the metric is constant."""
    y = (
        settling_or_never(records)
        if metric == "settling_time_s"
        else np.array([getattr(r, metric) for r in records])
    )
    keep = ~np.isnan(y)
    if keep.sum() < 3:
        return None
    ry = rankdata(y[keep])
    if np.ptp(ry) == 0:
        return None
    best: tuple[str, float] | None = None
    for column, key, j in value_columns(records):
        x = _column(records, key, j)
        if x is None:
            continue
        rx = rankdata(x[keep])
        if np.ptp(rx) == 0:
            continue
        rho = float(np.corrcoef(rx, ry)[0, 1])
        if best is None or abs(rho) > abs(best[1]):
            best = (column, rho)
    return best


def summarize(records: Sequence[CampaignRecord]) -> dict[str, dict[str, Any]]:
    """Per controller: runs, the fractions that completed, diverged and settled, the
    quantiles of the metrics, the fraction within the proven bound (where the law proves one:
    over the runs that tell, ``bound_undecided`` counting those that ended unsettled before
    the bound) and the drawn variable that explains most of the settling time's spread."""
    out: dict[str, dict[str, Any]] = {}
    for name in dict.fromkeys(r.controller for r in records):
        rs = [r for r in records if r.controller == name]
        n = len(rs)
        completed = [r for r in rs if r.status == "completed"]
        entry: dict[str, Any] = {
            "runs": n,
            "completed": len(completed) / n,
            "diverged": sum(r.status == "diverged" for r in rs) / n,
            "settled": sum(r.settled for r in rs) / n,
        }
        quantiles = {"settling_time_s": _quantiles(settling_or_never(rs))}
        for metric in SUMMARY_METRICS[1:]:
            values = np.array([getattr(r, metric) for r in completed])
            quantiles[metric] = _quantiles(values[np.isfinite(values)])
        entry["quantiles"] = quantiles
        bounds = [r.t_bound_s for r in rs if math.isfinite(r.t_bound_s)]
        if bounds:
            within = [r.within_bound for r in rs if r.within_bound is not None]
            entry["bound_s"] = {"min": min(bounds), "max": max(bounds)}
            entry["within_bound"] = sum(within) / len(within) if within else None
            entry["bound_undecided"] = sum(r.within_bound is None for r in rs)
        best = most_influential(rs)
        entry["settling_time_driver"] = (
            None if best is None else {"variable": best[0], "spearman_rho": best[1]}
        )
        out[name] = entry
    return out


def badness(record: CampaignRecord) -> tuple[float, float, float]:
    """Sort key of the worst runs, worst first when sorted descending: diverged, then never
    settled (larger RMS error worse), then later settling."""
    rms = record.rms_error_rad if math.isfinite(record.rms_error_rad) else math.inf
    if record.status != "completed":
        return (2.0, rms, 0.0)
    if not record.settled:
        return (1.0, rms, 0.0)
    return (0.0, record.settling_time_s, rms)


def worst_records(records: Sequence[CampaignRecord], k: int) -> list[CampaignRecord]:
    """The ``k`` worst runs of each controller (see
    `badness`; ties by draw index), controller by
    controller in their order, worst first."""
    out: list[CampaignRecord] = []
    for name in dict.fromkeys(r.controller for r in records):
        rs = [r for r in records if r.controller == name]
        ranked = sorted(rs, key=lambda r: (tuple(-x for x in badness(r)), r.index))
        out.extend(ranked[: max(0, k)])
    return out


def _fraction(x: float | None) -> str:
    return "undecided" if x is None else f"{x:.1%}"


def format_summary(summary: Mapping[str, Mapping[str, Any]]) -> str:
    """A plain-text table of the summary: one row per controller."""

    def t(x: float | None) -> str:
        return "never" if x is None else f"{x:.3g}"

    head = ["controller", "runs", "completed", "settled", "T p50 [s]", "T p95 [s]",
            "T p99 [s]", "T max [s]", "max|tau| p95 [N·m]", "RMS err p95 [rad]",
            "in bound"]  # fmt: skip
    rows = [head]
    for name, s in summary.items():
        q = s["quantiles"]
        st = q["settling_time_s"]
        rows.append([
            name, str(s["runs"]), f"{s['completed']:.1%}", f"{s['settled']:.1%}",
            t(st["p50"]), t(st["p95"]), t(st["p99"]), t(st["max"]),
            t(q["max_torque_nm"]["p95"]), t(q["rms_error_rad"]["p95"]),
            _fraction(s.get("within_bound")) if "bound_s" in s else "—",
        ])  # fmt: skip
    widths = [max(len(r[i]) for r in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)
