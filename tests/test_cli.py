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


# ---------------------------------------------------------------------------------------------
# Issue 14: options that used to be ignored or accepted silently, and the meshcat child


def test_lock_and_package_dir_without_robot_are_errors(tmp_path, capsys):
    for flag in ("--lock", "--package-dir"):
        assert main(["run", flag, "x", "--out", str(tmp_path / "o")]) == 2
        err = capsys.readouterr().err
        assert f"{flag} applies only with --robot" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    ("option", "value", "match"),
    [
        ("--duration", "0", "--duration: invalid duration = 0.0: must be a finite time > 0"),
        ("--band", "0", "--band must be a finite settling band > 0"),
        ("--band", "-1", "--band must be a finite settling band > 0"),
        ("--n", "0", "n must be >= 1"),
        ("--seed", "-1", "--seed must be an integer >= 0"),
    ],
)
def test_sweep_options_are_checked(tmp_path, capsys, option, value, match):
    """sweep --duration 0 and --band 0 used to be ignored, --band -1 accepted."""
    code = main(["sweep", "paper_example1", option, value, "--out", str(tmp_path / "s")])
    assert code == 2 and match in capsys.readouterr().err
    assert not (tmp_path / "s").exists()


def test_sweep_workers_are_capped_to_the_runs(tmp_path, capsys):
    """--workers 1000 for 2 runs: a note and 2 processes, not 1000."""
    out = tmp_path / "s"
    code = main(["sweep", "paper_example1", "--n", "2", "--controller", "li_cai",
                 "--duration", "0.2", "--workers", "1000", "--out", str(out)])  # fmt: skip
    assert code == 0
    assert "--workers 1000 capped to 2" in capsys.readouterr().out
    assert len((out / "sweep.csv").read_text().splitlines()) == 3


def test_short_sweep_reports_late_settlings_as_inconclusive(tmp_path, capsys):
    """The issue's 4 s sweep: the stand-in enters the band only near the end of every run
    (3.83 s of 4 s); it is counted inconclusive, not converged, no median of nothing is
    printed as nan, and the file count is the files in the folder."""
    import json

    out = tmp_path / "s"
    code = main(["sweep", "paper_example1", "--n", "3", "--controller", "ve_standin",
                 "--duration", "4", "--workers", "1", "--out", str(out), "--quiet"])  # fmt: skip
    assert code == 0
    text = capsys.readouterr().out
    assert "converged 0/3 (3 inconclusive)" in text, text
    assert "nan" not in text
    files = sorted(p.name for p in out.iterdir())
    assert f"wrote {len(files)} files into {out}: {', '.join(files)}" in text, (text, files)
    summary = json.loads((out / "summary.json").read_text())["controllers"]["ve_standin"]
    assert summary["converged"] == 0 and summary["inconclusive"] == 3


def test_absurd_sweep_is_refused_upfront(tmp_path, capsys):
    """--n 100000000 used to grow by 30 MB/s building states: now refused at once."""
    import time

    start = time.perf_counter()
    code = main(["sweep", "paper_example1", "--n", "100000000", "--out", str(tmp_path / "s")])
    assert code == 2 and "too large" in capsys.readouterr().err
    assert time.perf_counter() - start < 20 and not (tmp_path / "s").exists()


def test_resume_of_a_folder_that_is_not_a_sweep(tmp_path, capsys):
    assert main(["sweep", "--resume", str(tmp_path)]) == 2
    assert "no sweep-config.json there" in capsys.readouterr().err
    assert main(["sweep"]) == 2
    assert "give a scenario" in capsys.readouterr().err
    assert main(["sweep", "--resume", str(tmp_path), "--n", "5", "--seed", "3"]) == 2
    assert "leave out --n, --seed" in capsys.readouterr().err


# --------------------------------------------------------------------------------------------
# the sensor and actuator options: one conversion for run, sweep and sweep --resume


class _Stopped(Exception):
    """Raised in place of the simulations: a test looks only at what came before them."""


def _scenario_prepared(monkeypatch, argv: list[str]):
    """The scenario ``ftsmc-pin ARGV`` prepares (with the real ``prepare``, so a sweep saves
    its settings); the command is stopped where its simulations would start."""
    import ftsmc_pin.runner
    import ftsmc_pin.scenario
    import ftsmc_pin.sweep.command

    real = ftsmc_pin.scenario.prepare
    seen = []

    def record(*args, **kwargs):
        prep = real(*args, **kwargs)
        seen.append(prep.scenario)
        return prep

    def stop(*args, **kwargs):
        raise _Stopped

    monkeypatch.setattr(ftsmc_pin.scenario, "prepare", record)
    monkeypatch.setattr(ftsmc_pin.sweep.command, "prepare", record)
    monkeypatch.setattr(ftsmc_pin.runner, "run_and_write", stop)
    monkeypatch.setattr(ftsmc_pin.sweep.command, "run_sweep", stop)
    with pytest.raises(_Stopped):
        main(argv)
    assert len(seen) == 1
    return seen[0]


@pytest.mark.parametrize(
    ("flags", "changes"),
    [
        ([], {}),
        (["--delay-periods", "2"], {"delay_periods": 2}),
        (["--encoder-resolution", "1e-4"], {"encoder_resolution": 1e-4}),
        (
            ["--encoder-resolution", "1e-4", "2e-4", "--actuator-time-constant", "0.002"],
            {"encoder_resolution": (1e-4, 2e-4), "actuator_time_constant": 0.002},
        ),
        (
            ["--delay-periods", "0", "--actuator-time-constant", "0.002", "0.003"],
            {"delay_periods": 0, "actuator_time_constant": (0.002, 0.003)},
        ),
        (["--duration", "0.5", "--delay-periods", "1"], {"duration": 0.5, "delay_periods": 1}),
    ],
)
def test_run_sweep_and_resume_give_the_sensor_options_the_same_settings(
    monkeypatch, tmp_path, flags, changes
):
    """The same sensor and actuator options (and ``--duration``) give ``run``, ``sweep`` and
    that sweep's ``--resume`` the same ``[simulation]`` settings: the scenario's, with
    exactly the flags' values (one value: a number for every joint; several: one per
    joint). The sweep saves the sensor values, and only those, to be resumed with."""
    from dataclasses import replace

    from ftsmc_pin.scenario import load_scenario
    from ftsmc_pin.sensor_options import SENSOR_KEYS

    expected = replace(load_scenario("paper_example2").options, **changes)
    run = _scenario_prepared(monkeypatch, ["run", "paper_example2", *flags, "--out",
                                           str(tmp_path / "run")])  # fmt: skip
    folder = tmp_path / "sweep"
    sweep = _scenario_prepared(monkeypatch, ["sweep", "paper_example2", *flags, "--n", "1",
                                             "--out", str(folder)])  # fmt: skip
    resumed = _scenario_prepared(monkeypatch, ["sweep", "--resume", str(folder)])
    assert run.options == sweep.options == resumed.options == expected
    saved = json.loads((folder / "sweep-config.json").read_text())
    assert {key: saved[key] for key in SENSOR_KEYS} == {
        key: list(value) if isinstance(value, tuple) else value
        for key, value in {**dict.fromkeys(SENSOR_KEYS), **changes}.items()
        if key in SENSOR_KEYS
    }


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--delay-periods", "-1"], "--delay-periods -1: give an integer >= 0"),
        (["--delay-periods", "-3"], "--delay-periods -3: give an integer >= 0"),
        (["--encoder-resolution", "1e-3", "2e-3", "3e-3"], "encoder_resolution has 3 entries"),
        (["--actuator-time-constant", "1", "2", "3"], "actuator_time_constant has 3 entries"),
        (["--duration", "0"], "--duration: invalid duration = 0.0: must be a finite time > 0"),
        (["--duration", "nan"], "--duration: invalid duration = nan"),
        (["--duration", "0.0105"], "is not a whole number of control periods"),
    ],
)
def test_run_and_sweep_refuse_a_bad_override_alike(tmp_path, capsys, flags, message):
    """A sensor or actuator option (or ``--duration``) that the parser takes but the
    scenario refuses gets one and the same error from ``run`` and from ``sweep``, and
    neither writes anything."""
    assert main(["run", "paper_example2", *flags, "--out", str(tmp_path / "r")]) == 2
    run = capsys.readouterr().err
    assert main(["sweep", "paper_example2", *flags, "--out", str(tmp_path / "s")]) == 2
    sweep = capsys.readouterr().err
    assert message in run and run == sweep
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("duration", ["0", "-1", "nan", "inf"])
def test_run_and_campaign_refuse_a_bad_duration_alike(tmp_path, capsys, duration):
    """``--duration`` that is not a finite time > 0 gets the same one-line error from
    ``campaign`` (which checks it before it reads its scenario) as from ``run``, and
    neither writes anything."""
    assert main(["run", "paper_example2", "--duration", duration, "--out",
                 str(tmp_path / "r")]) == 2  # fmt: skip
    run = capsys.readouterr().err
    assert main(["campaign", "paper_example2_campaign", "--n", "2", "--duration", duration,
                 "--out", str(tmp_path / "c")]) == 2  # fmt: skip
    campaign = capsys.readouterr().err
    assert "--duration: invalid duration" in run and run == campaign
    assert list(tmp_path.iterdir()) == []


def test_resume_refuses_a_bad_saved_sensor_value_as_run_refuses_the_option(
    monkeypatch, tmp_path, capsys
):
    """A ``sweep-config.json`` edited to ``delay_periods = -1`` is refused by ``--resume``
    with the error ``run --delay-periods -1`` gets; the options are refused next to
    ``--resume`` (the saved ones apply)."""
    folder = tmp_path / "sweep"
    _scenario_prepared(monkeypatch, ["sweep", "paper_example1", "--n", "1", "--out",
                                     str(folder)])  # fmt: skip
    config = folder / "sweep-config.json"
    config.write_text(json.dumps({**json.loads(config.read_text()), "delay_periods": -1}))
    monkeypatch.undo()
    assert main(["sweep", "--resume", str(folder)]) == 2
    resumed = capsys.readouterr().err
    assert main(["run", "paper_example1", "--delay-periods", "-1"]) == 2
    assert resumed == capsys.readouterr().err
    assert "--delay-periods -1: give an integer >= 0" in resumed
    assert main(["sweep", "--resume", str(folder), "--delay-periods", "1",
                 "--encoder-resolution", "1e-3"]) == 2  # fmt: skip
    assert "leave out --delay-periods, --encoder-resolution" in capsys.readouterr().err


def test_the_sensor_keys_are_the_options_declared():
    """`SENSOR_KEYS`, what the commands convert, is what `add_sensor_arguments` declares: an
    option added to one and not the other fails here."""
    import argparse

    from ftsmc_pin.cli import add_sensor_arguments
    from ftsmc_pin.sensor_options import SENSOR_KEYS

    parser = argparse.ArgumentParser()
    add_sensor_arguments(parser)
    assert sorted(vars(parser.parse_args([]))) == sorted(SENSOR_KEYS)


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(x) for x in f.read().split()]
    except OSError:
        return []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.parametrize(
    ("command", "signum"),
    [("view", 15), ("view", 2), ("run", 15)],
    ids=["view-SIGTERM", "view-SIGINT", "run-meshcat-SIGTERM"],
)
def test_meshcat_server_is_stopped_on_a_signal(tmp_path, command, signum):
    """`ftsmc-pin view` or `run --meshcat` sent SIGTERM (or SIGINT): exit 143 (130), no
    traceback, and the meshcat server it started is stopped (SIGTERM used to leave it
    listening)."""
    import os
    import subprocess
    import sys
    import time
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    args = ["view", "two_link_arm"]
    ready = "press Ctrl-C"
    if command == "run":
        args = ["run", "--duration", "0.1", "--no-plots", "--no-html", "--meshcat", "--out",
                str(tmp_path / "o")]  # fmt: skip
        ready = "waiting for a browser"
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", "ftsmc_pin.cli", *args],
        cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    for line in proc.stdout:
        if ready in line or time.monotonic() > deadline:
            break
    servers = _children(proc.pid)
    assert servers, "the meshcat server child was not found"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signum, err
    assert "Traceback" not in err
    if command == "view":  # view shows a robot: no results to keep
        assert "the viewer is stopped" in err and "results" not in err, err
    time.sleep(0.2)
    assert not any(_alive(pid) for pid in servers)
