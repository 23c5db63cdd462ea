"""Performance metrics of one run, computed from a [`Result`][ftsmc_pin.result.Result] only."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass

import numpy as np

from .errors import MetricsError
from .interfaces import FloatArray
from .result import Result


@dataclass(frozen=True)
class Metrics:
    """Metrics of one controller on one run (JSON-friendly: NaN becomes ``None``).

    Attributes:
        status: ``completed``, ``diverged`` or ``interrupted``.
        settling_time_s: first time after which max_j |Ξ1_j| stays below ``band_rad`` until the
            end [s], provided it then stays there for at least `MIN_DWELL_FRACTION` of
            the run; None if it never does, or too late to tell (see
            ``settling_inconclusive_s``).
        band_rad: the settling band [rad].
        rms_error_rad: RMS of Ξ1 over all joints for t ≥ T/2 [rad].
        max_error_rad: max |Ξ1| over all joints for t ≥ T/2 [rad].
        rms_error_per_joint_rad: RMS of Ξ1 per joint for t ≥ T/2 [rad].
        max_torque_nm: max |τ| applied [N·m].
        rms_torque_nm: RMS of τ over all joints and the whole run [N·m].
        chattering: total variation of τ per second, summed over joints, whole run [N·m/s].
        chattering_steady: the same over t ≥ T/2 [N·m/s].
        saturated_fraction: fraction of samples where some joint's command exceeded its limit.
        observer_convergence_time_s: first time after which, on every joint, the estimate
            D̂a[k] stays within ``observer_band`` × RMS(D_a) of D_a[k−1], the instant its
            finite-difference acceleration signal refers to [s]; None without an observer or
            if it never does.
        dhat_rms_error: RMS of D̂a − D_a at the same instant, per joint, for t ≥ T_Obs [rad/s²].
        dhat_rms_error_lagged: RMS of D̂a[k] − D_a[k−1] (the instant the finite-difference
            acceleration refers to), per joint, for t ≥ T_Obs [rad/s²].
        d_true_rms: RMS of D_a per joint for t ≥ T_Obs [rad/s²] (the scale of the two above).
        assumption1_violations: number of samples where |h(x)| < b (when monitored).
        assumption1_first_time_s: first such instant [s].
        wall_time_s: wall-clock time of the simulation [s].
        simulated_time_s: simulated time reached [s].
        settling_inconclusive_s: when the error entered the band for good only in the last
            `MIN_DWELL_FRACTION` of the run, that instant [s] (``settling_time_s`` is
            then None: a run this short cannot tell a settling from a passage through the
            band); None otherwise.
        ee_rms_error_mm: for a task-space reference, the RMS distance between the end
            effector and its path over t ≥ T/2 [mm] (None otherwise; see
            `task_space_fields`).
        ee_max_error_mm: the largest such distance over t ≥ T/2 [mm].
    """

    status: str
    settling_time_s: float | None
    band_rad: float
    rms_error_rad: float | None
    max_error_rad: float | None
    rms_error_per_joint_rad: list[float | None]
    max_torque_nm: float | None
    rms_torque_nm: float | None
    chattering: float | None
    chattering_steady: float | None
    saturated_fraction: float
    observer_convergence_time_s: float | None
    dhat_rms_error: list[float | None] | None
    dhat_rms_error_lagged: list[float | None] | None
    d_true_rms: list[float | None] | None
    assumption1_violations: int | None
    assumption1_first_time_s: float | None
    wall_time_s: float
    simulated_time_s: float
    settling_inconclusive_s: float | None = None
    ee_rms_error_mm: float | None = None
    ee_max_error_mm: float | None = None

    def as_dict(self) -> dict:
        """A JSON-serializable dict."""
        return asdict(self)


@dataclass(frozen=True)
class NotMeasured:
    """The metrics entry of a run that stopped before its first sample: nothing to measure.

    Attributes:
        status: the run's status (``interrupted``, ``diverged``).
        message: why it stopped.
        samples: the samples it holds (0).
    """

    status: str
    message: str
    samples: int = 0

    def as_dict(self) -> dict:
        """A JSON-serializable dict."""
        return asdict(self)


def metrics_or_not(result: Result, band: float = 1e-3, observer_band: float = 5e-2):
    """[`compute_metrics`][ftsmc_pin.metrics.compute_metrics] of a run, or
    [`NotMeasured`][ftsmc_pin.metrics.NotMeasured] for a run without samples."""
    if result.n_samples == 0:
        return NotMeasured(status=result.status, message=result.message)
    return compute_metrics(result, band=band, observer_band=observer_band)


def task_space_fields(result: Result) -> dict[str, float | None]:
    """The end-effector error of a task-space run [mm], from ``meta["task_space"]`` (which
    [`run_prepared`][ftsmc_pin.scenario.run_prepared] writes from the recorded samples and the path,
    see [`run_summary`][ftsmc_pin.reference.task_space.TaskSpaceReference.run_summary]); None for
    other runs and
    for a run that did not complete."""
    summary = result.meta.get("task_space")
    if not isinstance(summary, Mapping) or not result.completed:
        return {"ee_rms_error_mm": None, "ee_max_error_mm": None}
    return {
        key: (None if summary.get(key) is None else _num(summary[key]))
        for key in ("ee_rms_error_mm", "ee_max_error_mm")
    }


def _num(x: float) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def _nums(x: FloatArray) -> list[float | None]:
    return [_num(v) for v in np.asarray(x).ravel()]


#: The error must stay in the band for at least this fraction of the run after its settling
#: time, else the settling is inconclusive: an entry into the band in the last tenth of a run
#: is as likely a passage through it (a 4 s sweep run "settling" at 3.83 s with an RMS error
#: above the band) as a settling.
MIN_DWELL_FRACTION = 0.1


def conclusive_settling(
    settling: float | None, t_start: float, t_end: float
) -> tuple[float | None, float | None]:
    """(settling time, inconclusive entry time) of a run from ``t_start`` to ``t_end`` [s].

    A settling time ``settling`` [s] (None or NaN: never) is kept when the error then stays in
    the band for at least `MIN_DWELL_FRACTION` of the run; otherwise it is returned as
    the second value, the first being None.
    """
    if settling is None or not math.isfinite(settling):
        return None, None
    if t_end - settling < MIN_DWELL_FRACTION * (t_end - t_start):
        return None, float(settling)
    return float(settling), None


def settling_time(t: FloatArray, error: FloatArray, band: float) -> float:
    """First time after which max over joints of |error| stays below ``band`` [s].

    NaN if the last sample is outside the band (or the arrays are empty).
    """
    if len(t) == 0:
        return math.nan
    worst = np.max(np.abs(error), axis=1) if error.ndim == 2 else np.abs(error)
    outside = ~(worst < band)  # NaN counts as outside
    if outside[-1]:
        return math.nan
    idx = np.flatnonzero(outside)
    return float(t[0] if idx.size == 0 else t[idx[-1] + 1])


def compute_metrics(result: Result, band: float = 1e-3, observer_band: float = 5e-2) -> Metrics:
    """All metrics of a run.

    A run recorded every k-th period (``log_every`` > 1) carries the metrics of every period,
    accumulated while it ran (``meta["full_rate"]``, see `ftsmc_pin.streaming`); they are
    used when their bands are the ones asked for, so the metrics do not depend on how often
    the run was recorded. Otherwise (other bands, an older file) they come from the recorded
    samples.

    Args:
        result: the run.
        band: settling band of the tracking error [rad].
        observer_band: relative settling band of the disturbance estimate (fraction of the
            RMS of D_a on each joint).
    """
    for what, value in (("band", band), ("observer_band", observer_band)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise MetricsError(f"{what} = {value!r} must be a finite number > 0")
    full = result.meta.get("full_rate")
    if full and full.get("band") == band and full.get("observer_band") == observer_band:
        return _from_full_rate(result, full)
    t = result.t
    info = result.info
    duration = info.duration if info.duration is not None else (t[-1] if len(t) else 0.0)
    steady = t >= 0.5 * duration
    err = result.error
    if len(t) == 0:
        raise MetricsError(
            "the result holds no sample (the run stopped before its first period): nothing to "
            "measure; run it again, or check its status and message"
        )
    completed_steady = steady.any() and result.completed
    e_s = err[steady] if completed_steady else np.full((1, result.nv), np.nan)

    tau = result.tau
    span = float(t[-1] - t[0]) if len(t) > 1 else math.nan
    tv = np.sum(np.abs(np.diff(tau, axis=0)))
    tau_s = tau[steady]
    span_s = float(t[steady][-1] - t[steady][0]) if np.count_nonzero(steady) > 1 else math.nan
    tv_s = np.sum(np.abs(np.diff(tau_s, axis=0))) if tau_s.shape[0] > 1 else math.nan

    limit = info.torque_limit
    if limit is None:
        saturated = 0.0
    else:
        lim = np.asarray(limit, dtype=float)
        saturated = float(np.mean(np.any(np.abs(result.tau_cmd) > lim, axis=1)))

    has_observer = bool(np.any(np.isfinite(result.d_hat)))
    obs_time = None
    dhat_err = dhat_lag = d_rms = None
    if has_observer:
        if len(t) > 1:
            obs_time = _num(_observer_time_from_samples(result, observer_band))
        t_obs = info.t_obs or 0.0
        after = t >= t_obs
        if np.count_nonzero(after) > 1:
            diff = result.d_hat[after] - result.d_true[after]
            dhat_err = _nums(np.sqrt(np.mean(diff**2, axis=0)))
            idx = np.flatnonzero(after)
            idx = idx[idx >= 1]
            lag = result.d_hat[idx] - result.d_true[idx - 1]
            dhat_lag = _nums(np.sqrt(np.mean(lag**2, axis=0)))
            d_rms = _nums(np.sqrt(np.mean(result.d_true[after] ** 2, axis=0)))

    a1_times = info.assumption1_violation_times
    settled, inconclusive = (
        conclusive_settling(_num(settling_time(t, err, band)), float(t[0]), float(t[-1]))
        if result.completed
        else (None, None)
    )
    return Metrics(
        status=result.status,
        settling_time_s=settled,
        settling_inconclusive_s=inconclusive,
        band_rad=band,
        rms_error_rad=_num(np.sqrt(np.mean(e_s**2))),
        max_error_rad=_num(np.max(np.abs(e_s))),
        rms_error_per_joint_rad=_nums(np.sqrt(np.mean(e_s**2, axis=0))),
        max_torque_nm=_num(np.max(np.abs(tau))),
        rms_torque_nm=_num(np.sqrt(np.mean(tau**2))),
        chattering=_num(tv / span) if span > 0 else None,
        chattering_steady=_num(tv_s / span_s) if span_s > 0 else None,
        saturated_fraction=saturated,
        observer_convergence_time_s=obs_time,
        dhat_rms_error=dhat_err,
        dhat_rms_error_lagged=dhat_lag,
        d_true_rms=d_rms,
        assumption1_violations=None if a1_times is None else len(a1_times),
        assumption1_first_time_s=(float(a1_times[0]) if a1_times else None),
        wall_time_s=float(result.wall_time),
        simulated_time_s=float(t[-1]),
        **task_space_fields(result),
    )


def _from_full_rate(result: Result, full: dict) -> Metrics:
    """The metrics of a run from the quantities its loop accumulated at every period."""
    completed = result.completed
    steady = completed and full["steady_samples"] > 0

    def value(key: str) -> float | None:  # a saved file holds null for NaN
        x = full[key]
        return None if x is None else _num(x)

    has_observer = bool(full["has_observer"])
    obs_time = value("observer_convergence_time_s")
    if has_observer and full["observer_stack_overflow"]:  # not known: from the samples
        obs_time = _num(_observer_time_from_samples(result, full["observer_band"]))
    a1_times = result.info.assumption1_violation_times
    settled, inconclusive = (
        conclusive_settling(value("settling_time_s"), 0.0, float(full["simulated_time_s"]))
        if completed
        else (None, None)
    )

    def lists(key: str) -> list[float | None] | None:
        value = full.get(key)
        return _nums(np.array(value, dtype=float)) if has_observer and value is not None else None

    return Metrics(
        status=result.status,
        settling_time_s=settled,
        settling_inconclusive_s=inconclusive,
        band_rad=full["band"],
        rms_error_rad=value("rms_error_rad") if steady else None,
        max_error_rad=value("max_error_rad") if steady else None,
        rms_error_per_joint_rad=_nums(np.array(full["rms_error_per_joint_rad"], dtype=float))
        if steady
        else [None] * result.nv,
        max_torque_nm=value("max_torque_nm"),
        rms_torque_nm=value("rms_torque_nm"),
        chattering=value("chattering"),
        chattering_steady=value("chattering_steady"),
        saturated_fraction=float(full["saturated_fraction"]),
        observer_convergence_time_s=obs_time if has_observer else None,
        dhat_rms_error=lists("dhat_rms_error"),
        dhat_rms_error_lagged=lists("dhat_rms_error_lagged"),
        d_true_rms=lists("d_true_rms"),
        assumption1_violations=None if a1_times is None else len(a1_times),
        assumption1_first_time_s=(float(a1_times[0]) if a1_times else None),
        wall_time_s=float(result.wall_time),
        simulated_time_s=float(full["simulated_time_s"]),
        **task_space_fields(result),
    )


def _observer_time_from_samples(result: Result, observer_band: float) -> float:
    t = result.t
    if len(t) < 2:
        return math.nan
    scale = np.sqrt(np.mean(result.d_true**2, axis=0))
    scale = np.where(scale > 0, scale, 1.0)
    rel = (result.d_hat[1:] - result.d_true[:-1]) / scale
    return settling_time(t[1:], rel, observer_band)


# --------------------------------------------------------------------------------------------
# Conventions of every table and JSON file the toolkit writes
# --------------------------------------------------------------------------------------------

#: What a table shows for a time that was never reached (a run that never settles, an
#: observer that never converges). JSON holds ``null`` for it.
NEVER = "never"

#: What a table shows for a settling time too late in the run to tell (see
#: `MIN_DWELL_FRACTION`). JSON holds ``null`` for ``settling_time_s`` and the instant in
#: ``settling_inconclusive_s``.
INCONCLUSIVE = "inconclusive"

#: What a table shows for a value that does not apply (no observer, a run that did not
#: complete) or was not measured. JSON holds ``null`` for it too.
NOT_APPLICABLE = "—"


def _cell(m: dict, key: str, spec: str = ".3g") -> str:
    """One table cell, with the conventions `NEVER` and `NOT_APPLICABLE`."""
    x = m.get(key)
    if x is None:
        if key == "settling_time_s" and m.get("settling_inconclusive_s") is not None:
            return INCONCLUSIVE
        if key == "settling_time_s" and m.get("status") == "completed":
            return NEVER
        if key == "observer_convergence_time_s" and m.get("dhat_rms_error") is not None:
            return NEVER  # an observer ran and its estimate never stayed in the band
        return NOT_APPLICABLE
    if isinstance(x, float):
        return format(x, spec)
    return str(x)


def format_metrics_table(
    metrics: Mapping[str, Metrics | NotMeasured | Mapping], effort_unit: str = "N·m"
) -> str:
    """A plain-text table of the main metrics, one row per controller, with a legend.

    "never" marks a time never reached (settling, observer convergence), "—" a value that
    does not apply (no observer, a run that did not complete). The headers name the windows:
    errors are over the second half of the run (t ≥ T/2), the torque over the whole run. The
    last line explains every column shown (``saturated``, ``|h|<b samples`` and the
    end-effector columns appear only when a run has them).

    Args:
        metrics: metrics per controller ([`Metrics`][ftsmc_pin.metrics.Metrics] records, or their
            dicts as
            ``metrics.json`` holds them).
        effort_unit: unit of the control input (N·m for a robot, N for the pendulum's force).
    """
    u = effort_unit
    metrics = {k: (m.as_dict() if hasattr(m, "as_dict") else dict(m)) for k, m in metrics.items()}
    bands = sorted({m["band_rad"] for m in metrics.values() if m.get("band_rad") is not None})
    band = " or ".join(f"{b:g}" for b in bands) or "the band"
    cols = [
        ("controller", None),
        ("status", "status"),
        ("settle [s]", "settling_time_s"),
        ("RMS err t≥T/2 [rad]", "rms_error_rad"),
        ("max err t≥T/2 [rad]", "max_error_rad"),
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
    if any(m.get("ee_rms_error_mm") is not None for m in metrics.values()):  # task space
        cols.insert(5, ("EE max t≥T/2 [mm]", "ee_max_error_mm"))
        cols.insert(5, ("EE RMS t≥T/2 [mm]", "ee_rms_error_mm"))
    rows = [[c for c, _ in cols]]
    for name, m in metrics.items():
        rows.append([name] + [_cell(m, key) for _, key in cols[1:]])
    widths = [max(len(r[i]) for r in rows) for i in range(len(cols))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    headers = {c for c, _ in cols}
    notes = [
        "status: completed, diverged or interrupted (a run that stopped early keeps its "
        "samples up to there)",
        f"settle: max|Ξ1| below {band} rad from then on",
        "RMS err, max err: Ξ1 over all joints, second half of the run (rad; m for a "
        "prismatic joint)",
    ]
    if "EE RMS t≥T/2 [mm]" in headers:
        notes.append("EE RMS, EE max: distance between the end effector and its task-space path")
    notes += [
        f"max|u|, RMS u: the applied input over all joints, whole run ({u}"
        + ("; N for a prismatic joint)" if u == "N·m" else ")"),
        "TV u: total variation of u per second, whole run (chattering index)",
        "D̂a conv: D̂a[k] within the observer band of D_a[k-1] from then on",
    ]
    if "|h|<b samples" in headers:
        notes.append("|h|<b samples: samples where |h(x)| < b (Assumption 1 fails)")
    if "saturated" in headers:
        notes.append(
            "saturated: fraction of the samples where some joint's commanded input exceeded "
            "its limit (the applied input was clipped to it; 0 = never)"
        )
    notes += [
        "wall: wall-clock time of the simulation",
        f'"{NEVER}": not reached by the end of the run',
        f'"{INCONCLUSIVE}": in the band only over the last {MIN_DWELL_FRACTION:.0%} of the '
        "run, too short to tell",
        f'"{NOT_APPLICABLE}": does not apply.',
    ]
    lines.append("; ".join(notes))
    return "\n".join(lines)
