"""Tests of the command line (ftsmc_pin.cli)."""

from __future__ import annotations

import json

import pytest

from ftsmc_pin.cli import main
from ftsmc_pin.result import Result

PROMISED_KEYS = {
    "settling_time_s",
    "rms_error_rad",
    "max_error_rad",
    "max_torque_nm",
    "chattering",
    "wall_time_s",
}


def test_run_writes_every_promised_file(tmp_path, capsys):
    """`ftsmc-pin run` (Example 2, shortened) writes metrics.json, one .npz per controller,
    the plots and animation.html, and prints the metrics table."""
    out = tmp_path / "run"
    code = main(["run", "--duration", "1.0", "--out", str(out)])
    assert code == 0
    printed = capsys.readouterr().out
    assert "ftsmc" in printed and "boukattaya" in printed and "settle [s]" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) == {"ftsmc", "boukattaya"}
    for m in metrics.values():
        assert PROMISED_KEYS <= set(m)
    for name in metrics:
        res = Result.load(out / f"{name}.npz")
        assert res.n_samples == 1001 and res.controller == name
    pngs = {p.name for p in out.glob("*.png")}
    assert {"tracking_position.png", "error_position.png", "comparison.png"} <= pngs
    assert "disturbance_ftsmc.png" in pngs and "torque_boukattaya.png" in pngs
    html = out / "animation.html"
    assert html.is_file() and html.stat().st_size > 100_000


def test_run_options_select_controllers_and_skip_outputs(tmp_path):
    """--controller, --no-plots and --no-html do what they say."""
    out = tmp_path / "run"
    code = main(
        [
            "run",
            "--controller",
            "computed_torque",
            "--duration",
            "0.2",
            "--no-plots",
            "--no-html",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert sorted(p.name for p in out.iterdir()) == ["computed_torque.npz", "metrics.json"]


def test_bad_scenario_gives_a_clear_error(tmp_path, capsys):
    """An unknown key makes `run` exit with code 2 and a message, before simulating."""
    bad = tmp_path / "bad.toml"
    bad.write_text(
        'duration = 1.0\nfoo = 2\n[system]\nkind = "pendulum"\n'
        '[reference]\ntype = "paper_example1"\n[[controllers]]\ntype = "li_cai"\n'
    )
    assert main(["run", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "unknown key(s) 'foo'" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("example", ["example1", "example2"])
def test_bounds_json(example, capsys):
    """`ftsmc-pin bounds --json` prints the settling-time report; T_Obs ≈ 4.92 s (Eq. 13)."""
    assert main(["bounds", example, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    t_obs = [v for k, v in report.items() if "obs" in k.lower() and isinstance(v, float)]
    assert any(abs(v - 4.916) < 0.01 for v in t_obs), report
