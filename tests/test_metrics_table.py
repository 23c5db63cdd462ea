"""The metrics table explains each of its columns in its last line, the optional ones too."""

from __future__ import annotations

import numpy as np

from ftsmc_pin.metrics import compute_metrics, format_metrics_table
from ftsmc_pin.result import Result


def _run(limit: float | None) -> Result:
    """A one-joint run whose command exceeds ``limit`` on a quarter of the samples."""
    n, dt = 400, 1e-3
    t = dt * np.arange(n)
    tau_cmd = np.where(np.arange(n) % 4 == 0, 5.0, 1.0)[:, None]
    tau = np.clip(tau_cmd, -limit, limit) if limit is not None else tau_cmd
    zeros = np.zeros((n, 1))
    return Result(
        t=t, q=zeros + 1e-4, v=zeros.copy(), q_des=zeros.copy(), v_des=zeros.copy(),
        a_des=zeros.copy(), tau=tau, tau_cmd=tau_cmd, tau_d=zeros.copy(), a=zeros.copy(),
        s=zeros.copy(), d_hat=np.full((n, 1), np.nan), d_true=zeros.copy(),
        obs_error=zeros.copy(), controller="c", scenario="table", joint_names=("j",), dt=dt,
        status="completed", meta={} if limit is None else {"torque_limit": [limit]},
    )  # fmt: skip


def test_the_saturated_column_is_explained_when_shown():
    """With a torque limit that clips a quarter of the commands the table has a 'saturated'
    column reading 0.25, and its last line says what that fraction counts; without it, no
    column and no explanation."""
    limited = compute_metrics(_run(2.0))
    assert limited.saturated_fraction == 0.25
    table = format_metrics_table({"c": limited})
    header, row, legend = table.splitlines()[0], table.splitlines()[2], table.splitlines()[-1]
    assert "saturated" in header
    assert row[header.index("saturated") :].split()[0] == "0.25"
    assert "saturated: fraction of the samples where some joint's commanded input exceeded" in (
        legend
    )
    plain = format_metrics_table({"c": compute_metrics(_run(None))})
    assert "saturated" not in plain


def test_every_column_header_is_explained():
    """Each header of the table (but 'controller') has its explanation in the last line."""
    table = format_metrics_table({"c": compute_metrics(_run(2.0))})
    legend = table.splitlines()[-1]
    for explained in (
        "status:", "settle:", "RMS err, max err:", "max|u|, RMS u:", "TV u:", "D̂a conv:",
        "saturated:", "wall:",
    ):  # fmt: skip
        assert explained in legend, explained
    assert "m for a prismatic joint" in legend and "N for a prismatic joint" in legend
    force = format_metrics_table({"c": compute_metrics(_run(2.0))}, effort_unit="N")
    assert "N for a prismatic joint" not in force.splitlines()[-1]
