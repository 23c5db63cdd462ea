"""Robustness campaigns (issue 29): dotted-key overrides, distributions against their moments,
draws as pure functions of (seed, k), refused tables, records independent of the executor, the
command's outputs, replay by --set, and (slow) interrupt/resume and a real Dask cluster."""

from __future__ import annotations

import argparse
import copy
import csv
import io
import json
import math
import os
import shlex
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from ftsmc_pin.campaign import (
    campaign_from_data,
    check_campaign,
    draw_values,
    read_campaign,
    run_campaign,
    run_draw,
)
from ftsmc_pin.campaign.command import add_parser, run_campaign_cli
from ftsmc_pin.campaign.runs import DrawTask
from ftsmc_pin.campaign.worst import dumps_toml
from ftsmc_pin.errors import ScenarioError, UsageError
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
from ftsmc_pin.scenario.overrides import (
    apply_overrides,
    format_toml_value,
    load_scenario_with_overrides,
    read_scenario_data,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = "paper_example2_campaign"
SHORT = 0.5  # [s] of Example 2 per run: fast tests, the error has not settled yet
CONTROLLERS = ["ftsmc", "boukattaya"]


@pytest.fixture(scope="module")
def data() -> dict:
    """The shipped campaign scenario's parsed TOML."""
    return read_scenario_data(CAMPAIGN)[1]


def with_table(data: dict, table: dict) -> dict:
    out = copy.deepcopy(data)
    out["campaign"] = table
    return out


def json_lines(records) -> list[str]:
    return [r.to_json() for r in records]


# ------------------------------------------------------------------------------------------
# Overrides
# ------------------------------------------------------------------------------------------


def test_overrides_set_nested_keys_by_name_and_create_tables(data):
    """A dotted key reaches a table, a controller by its name (or type), and creates the
    tables it goes through; the input is not modified."""
    out = apply_overrides(
        data,
        [
            "simulation.noise_q=1e-4",
            "controllers.boukattaya.gains.k1=3.5",
            'controllers.ftsmc_implicit.discretization="explicit"',
            "initial.q=[0.5, 0.25]",
            "system.perturbation.mass_scale.link2=1.15",
        ],
    )
    assert out["simulation"]["noise_q"] == 1e-4
    bouk = next(c for c in out["controllers"] if c["type"] == "boukattaya")
    assert bouk["gains"] == {"k1": 3.5}
    impl = next(c for c in out["controllers"] if c.get("name") == "ftsmc_implicit")
    assert impl["discretization"] == "explicit"
    assert out["initial"]["q"] == [0.5, 0.25]
    assert out["system"]["perturbation"]["mass_scale"] == {"link1": 1.0, "link2": 1.15}
    assert data["simulation"]["noise_q"] == 0.0 and "gains" not in data["controllers"][2]


@pytest.mark.parametrize(
    ("assignment", "message"),
    [
        ("simulation.noise_q", "KEY=VALUE"),
        ("simulation..noise_q=1", "not a dotted key"),
        ("=1", "not a dotted key"),
        ("simulation.noise_q=abc", "not a TOML value"),
        ("duration.x=1", "duration is 5.0, not a table"),
        ("initial.q.x=1", r"initial.q is \[1.0, 0.2\], not a table"),
        ("controllers.nope.preset=1", "no entry named 'nope'; its entries are: ftsmc"),
        ("controllers.ftsmc=1", "names a whole entry"),
    ],
)
def test_a_bad_override_is_one_line_naming_it(data, assignment, message):
    """A malformed assignment, a path through a non-table or a missing entry: one line that
    names the assignment."""
    with pytest.raises(ScenarioError, match=message) as info:
        apply_overrides(data, [assignment])
    assert "\n" not in str(info.value) and assignment in str(info.value)


@pytest.mark.parametrize(
    "value",
    [0.1, 1e-300, -0.0, 1e22, 5e-324, 1 / 3, 2.0, 7, -3, True, "im\"pl\\it\n", [1.5, -2],
     {"a b": 1, "c": [0.25]}, []],
)  # fmt: skip
def test_a_value_written_as_toml_reads_back_equal(value):
    """format_toml_value is read back by TOML to an equal value, floats to the last bit."""
    back = tomllib.loads(f"v = {format_toml_value(value)}")["v"]
    assert back == value and type(back) is type(value)
    if isinstance(value, float):
        assert math.copysign(1.0, back) == math.copysign(1.0, value)


def test_the_validated_reader_names_the_override_that_breaks_it():
    """A bad value set by --set gets the reader's error, with the assignment named."""
    with pytest.raises(ScenarioError, match=r"noise.*with --set simulation.noise_q=-1"):
        load_scenario_with_overrides(CAMPAIGN, ["simulation.noise_q=-1"])
    sc = load_scenario_with_overrides(CAMPAIGN, ["simulation.noise_q=2e-4", "duration=0.5"])
    assert sc.options.noise_q == 2e-4 and sc.duration == 0.5
    assert sc.path == read_scenario_data(CAMPAIGN)[0]


def test_toml_dump_reads_back_to_the_same_data(data):
    """The writer of the worst-run files round-trips the shipped scenarios."""
    for name in (CAMPAIGN, "paper_example2_variants", "paper_example1"):
        raw = read_scenario_data(name)[1]
        assert tomllib.loads(dumps_toml(raw)) == raw


# ------------------------------------------------------------------------------------------
# Distributions and draws
# ------------------------------------------------------------------------------------------

N_MOMENTS = 4000  # draws per moment check: a standard error of 1.6 % of the spread


def draws_of(table: dict, data: dict, n: int = N_MOMENTS, seed: int = 12345) -> dict:
    camp = campaign_from_data(with_table(data, table))
    return {key: np.array([draw_values(camp, seed, k)[key] for k in range(n)]) for key in table}


def check_moments(x: np.ndarray, mean: float, var: float) -> None:
    """The sample mean and variance within 5 standard errors of the exact ones.

    The standard error of the mean is sqrt(var / n); that of the variance
    sqrt((m4 − var²) / n), m4 the sample's fourth central moment. Five of them: a false
    failure has a probability below 1e-6 for any seed (the seed is fixed, so the test is
    deterministic; the margin says it does not hinge on a lucky seed).
    """
    n = x.size
    assert abs(x.mean() - mean) < 5 * math.sqrt(var / n), (x.mean(), mean)
    m4 = np.mean((x - x.mean()) ** 4)
    assert abs(x.var(ddof=1) - var) < 5 * math.sqrt((m4 - var**2) / n), (x.var(), var)


def test_distributions_match_their_moments(data):
    """uniform, log-uniform, normal, truncated normal and integers: mean and variance of
    4000 draws against scipy.stats (an independent implementation of each law)."""
    table = {
        "system.perturbation.payload_mass": {"uniform": [0.0, 2.0]},
        "simulation.noise_q": {"log_uniform": [1e-5, 1e-3]},
        "system.perturbation.coulomb_friction": {"normal": {"mean": 0.2, "std": 0.05}},
        "system.perturbation.viscous_friction": {
            "normal": {"mean": 0.5, "std": 0.4, "min": 0.0, "max": 1.0}
        },
        "simulation.seed": {"integers": [3, 12]},
    }
    x = draws_of(table, data)
    laws = {
        "system.perturbation.payload_mass": stats.uniform(0.0, 2.0),
        "simulation.noise_q": stats.loguniform(1e-5, 1e-3),
        "system.perturbation.coulomb_friction": stats.norm(0.2, 0.05),
        "system.perturbation.viscous_friction": stats.truncnorm(
            (0.0 - 0.5) / 0.4, (1.0 - 0.5) / 0.4, loc=0.5, scale=0.4
        ),
        "simulation.seed": stats.randint(3, 13),
    }
    for key, law in laws.items():
        mean, var = law.stats(moments="mv")
        check_moments(x[key], float(mean), float(var))
        lo, hi = law.support()
        assert x[key].min() >= lo and x[key].max() <= hi, key
    assert x["simulation.seed"].dtype.kind == "i" and set(x["simulation.seed"]) == set(range(3, 13))


def test_choice_is_equally_likely_and_list_cycles(data):
    """choice: each value's frequency within 5 standard errors of 1/m; list: draw k takes
    value k mod m, whatever the seed."""
    table = {
        "controllers.ftsmc_implicit.discretization": {"choice": ["explicit", "implicit"]},
        "simulation.accelerometer": {"list": [True, False, False]},
    }
    x = draws_of(table, data)
    freq = np.mean(x["controllers.ftsmc_implicit.discretization"] == "implicit")
    assert abs(freq - 0.5) < 5 * math.sqrt(0.25 / N_MOMENTS)
    assert list(x["simulation.accelerometer"][:6]) == [True, False, False, True, False, False]


def test_per_joint_draws_are_independent_entries(data):
    """A per-joint normal draws one entry per joint, each with its own mean, uncorrelated."""
    x = draws_of({"initial.q": {"normal": {"mean": [1.0, -2.0], "std": [0.1, 0.3]}}}, data)
    q = x["initial.q"]
    assert q.shape == (N_MOMENTS, 2)
    check_moments(q[:, 0], 1.0, 0.01)
    check_moments(q[:, 1], -2.0, 0.09)
    # the correlation of independent entries: standard error 1/sqrt(n)
    assert abs(np.corrcoef(q[:, 0], q[:, 1])[0, 1]) < 5 / math.sqrt(N_MOMENTS)


def test_a_draw_is_a_pure_function_of_seed_and_index(data):
    """Draw k is the same whatever was drawn before it and from a fresh campaign; other k
    and other seeds differ; adding a variable leaves the draws of the others unchanged."""
    camp = read_campaign(CAMPAIGN)
    forward = [draw_values(camp, 7, k) for k in range(5)]
    backward = [draw_values(read_campaign(CAMPAIGN), 7, k) for k in reversed(range(5))][::-1]
    assert forward == backward
    assert forward[0] != forward[1] and draw_values(camp, 8, 0) != forward[0]
    more = with_table(data, {**data["campaign"], "simulation.noise_v": {"uniform": [0, 1e-3]}})
    extended = campaign_from_data(more)
    for k in range(5):
        values = draw_values(extended, 7, k)
        assert {key: values[key] for key in forward[k]} == forward[k]


# ------------------------------------------------------------------------------------------
# Refused tables
# ------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"simulaton.noise_q": {"uniform": [0, 1]}}, r"unknown key\(s\) 'simulaton'.*'simulation'"),
        ({"simulation.noise": {"uniform": [0, 1]}}, r"unknown key\(s\) 'noise' in \[simulation\]"),
        (
            {"system.perturbation.mass": {"uniform": [0, 1]}},
            r"perturbation key\(s\) 'mass'",
        ),
        ({"controllers.smc.preset": {"choice": ["example2"]}}, "no controllers entry named 'smc'"),
        ({"simulation.seed": {"uniform": [0, 10]}}, "uniform draws a float but simulation.seed"),
        ({"duration": {"uniform": [[1, 2], [3, 4]]}}, "draws a list of floats .* duration takes"),
        ({"simulation.accelerometer": {"choice": [0, 1]}}, r"value 0 is not of the key's type"),
        ({"controllers.ftsmc_implicit.discretization": {"uniform": [0, 1]}}, "draws numbers"),
        ({"simulation.noise_q": {"uniform": [float("nan"), 1]}}, "must be finite"),
        ({"simulation.noise_q": {"normal": {"mean": 0, "std": float("nan")}}}, "must be finite"),
        ({"simulation.noise_q": {"uniform": [2e-3, 1e-3]}}, "lower bound 0.002 > upper"),
        ({"simulation.noise_q": {"log_uniform": [0, 1e-3]}}, "must be > 0"),
        ({"simulation.seed": {"integers": [5, 2]}}, "lower bound 5 > upper bound 2"),
        ({"simulation.noise_q": {"gauss": [0, 1]}}, "exactly one of"),
        ({"simulation.noise_q": {"uniform": [0, 1], "choice": [1]}}, "exactly one of"),
        ({"simulation.noise_q": 0.5}, "give a distribution table"),
        ({"simulation.noise_q": {"choice": []}}, "non-empty list"),
        ({"initial.q": {"uniform": [[0, 0], [1, 1, 1]]}}, "bounds of 2 and 3 entries"),
    ],
)
def test_a_bad_campaign_table_is_refused_in_one_line_naming_the_key(data, table, message):
    """Unknown keys, a distribution that does not match the key's type, NaN, lower > upper:
    one line naming the key."""
    key = next(iter(table))
    with pytest.raises(ScenarioError, match=message) as info:
        campaign_from_data(with_table(data, table))
    text = str(info.value)
    assert "\n" not in text and repr(key) in text, text


def test_keys_the_reader_refuses_deeper_are_named_before_anything_runs(data):
    """A key whose table is checked when the scenario is built (a controller's gains), or a
    choice value the reader refuses, is named by check_campaign, in one line."""
    bad = [
        ({"controllers.ftsmc.sliding.betta": {"uniform": [1, 2]}}, "sliding.betta"),
        ({"controllers.ftsmc.preset": {"choice": ["example2", "nope"]}}, "'nope' is refused"),
        ({"initial.q": {"uniform": [[0, 0, 0], [1, 1, 1]]}}, "initial.q"),
    ]
    for table, message in bad:
        camp = campaign_from_data(with_table(data, table))
        with pytest.raises(ScenarioError, match=message) as info:
            check_campaign(camp, controllers=["ftsmc"], duration=SHORT)
        assert "\n" not in str(info.value), str(info.value)


def test_the_documented_campaign_table_is_valid(data):
    """The [campaign] example of docs/campaign.md passes every check on the shipped scenario
    (keys, types, draw 0 built with its plant and controllers)."""
    text = (ROOT / "docs" / "campaign.md").read_text(encoding="utf-8")
    table = tomllib.loads(text.split("```toml\n", 1)[1].split("```", 1)[0])["campaign"]
    camp = campaign_from_data(with_table(data, table))
    assert set(camp.keys) == set(table)
    check_campaign(camp, duration=SHORT)


def test_a_bad_draw_names_the_draw_and_its_key(data):
    """A distribution whose draws can leave the key's valid range: the draw that does is
    refused with its index, the key and the value."""
    camp = campaign_from_data(
        with_table(data, {"simulation.noise_q": {"normal": {"mean": 0.0, "std": 1e-3}}})
    )
    k = next(k for k in range(50) if draw_values(camp, 0, k)["simulation.noise_q"] < 0)
    with pytest.raises(ScenarioError, match=rf"draw {k} sets simulation.noise_q=-") as info:
        run_draw(DrawTask(camp, 0, k, ("ftsmc",), SHORT))
    assert "\n" not in str(info.value)


# ------------------------------------------------------------------------------------------
# Running
# ------------------------------------------------------------------------------------------


def test_records_do_not_depend_on_the_executor_or_its_order():
    """The same draws run in this process, on a thread pool of 3 (out of order), or with the
    draws done in two halves give identical records."""
    camp = read_campaign(CAMPAIGN)
    args = dict(controllers=CONTROLLERS, duration=SHORT)
    local = run_campaign(camp, 4, seed=3, workers=1, **args)
    with ThreadPoolExecutor(3) as pool:
        threaded = run_campaign(camp, 4, seed=3, executor=pool, **args)
    first = run_campaign(camp, 4, seed=3, workers=1, done={2, 3}, **args)
    second = run_campaign(camp, 4, seed=3, workers=1, done={0, 1}, **args)
    assert json_lines(local) == json_lines(threaded) == json_lines(first + second)
    assert [(r.index, r.controller) for r in local] == [
        (k, c) for k in range(4) for c in CONTROLLERS
    ]
    assert all(r.status == "completed" and r.simulated_time_s == SHORT for r in local)


def parse_and_run(argv: list[str]) -> int:
    """``ftsmc-pin campaign ARGV`` through the command's own parser, in this process."""
    parser = argparse.ArgumentParser(prog="ftsmc-pin")
    add_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["campaign", *argv])
    assert args.func is run_campaign_cli
    return args.func(args)


def read_csv(path: Path) -> list[dict]:
    return list(csv.DictReader(io.StringIO(path.read_text())))


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    """A small campaign run by the command in this process (4 draws of 0.5 s)."""
    out = tmp_path_factory.mktemp("campaign") / "out"
    argv = [CAMPAIGN, "--n", "4", "--seed", "5", "--workers", "1", "--duration", str(SHORT),
            "--worst", "2", "--out", str(out), "--quiet"]  # fmt: skip
    for name in CONTROLLERS:
        argv += ["--controller", name]
    assert parse_and_run(argv) == 0
    return out


def test_the_command_writes_the_table_the_summary_the_figures_and_the_worst(finished):
    """campaign.csv has a row per draw and controller with every drawn value; summary.json
    the fractions and quantiles per controller; the three figures; worst/ the two worst runs
    of each controller as scenario files, each with its replay line; the journal one line per
    draw."""
    rows = read_csv(finished / "campaign.csv")
    assert [(int(r["index"]), r["controller"]) for r in rows] == [
        (k, c) for k in range(4) for c in CONTROLLERS
    ]
    camp = read_campaign(CAMPAIGN)
    values = draw_values(camp, 5, 2)
    row = rows[4]
    assert float(row["simulation.noise_q"]) == values["simulation.noise_q"]
    assert float(row["initial.q[1]"]) == values["initial.q"][1]
    summary = json.loads((finished / "summary.json").read_text())
    assert summary["complete"] and summary["draws_done"] == 4
    ftsmc = summary["controllers"]["ftsmc"]
    assert ftsmc["runs"] == 4 and ftsmc["completed"] == 1.0
    assert set(ftsmc["quantiles"]) == {"settling_time_s", "max_torque_nm", "rms_error_rad",
                                       "chattering"}  # fmt: skip
    assert set(ftsmc["quantiles"]["max_torque_nm"]) == {"p50", "p95", "p99", "max"}
    torques = sorted(float(r["max_torque_nm"]) for r in rows if r["controller"] == "ftsmc")
    assert ftsmc["quantiles"]["max_torque_nm"]["max"] == torques[-1]
    assert ftsmc["quantiles"]["max_torque_nm"]["p50"] == torques[1]  # inverted CDF: 2nd of 4
    assert "bound_s" in ftsmc and "bound_s" not in summary["controllers"]["boukattaya"]
    for name in ("settling_cdf.png", "settling_driver.png", "worst_runs.png"):
        assert (finished / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    worst = summary["worst"]
    assert [w["controller"] for w in worst] == ["ftsmc", "ftsmc", "boukattaya", "boukattaya"]
    assert len(list((finished / "worst").glob("*.toml"))) == 4
    for entry in worst:
        text = (finished / entry["file"]).read_text()
        assert entry["replay"] in text and entry["replay"].startswith("ftsmc-pin run ")
    journal = (finished / "runs.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["index"] for line in journal) == [0, 1, 2, 3]


def metrics_of_replay(command: str) -> dict:
    """Run a replay line's scenario, --set, --controller and --duration the way
    ``ftsmc-pin run`` reads them, and return the run's metrics."""
    from ftsmc_pin.metrics import compute_metrics

    words = shlex.split(command)
    assert words[:2] == ["ftsmc-pin", "run"]
    sets = [words[i + 1] for i, w in enumerate(words) if w == "--set"]
    controller = words[words.index("--controller") + 1]
    duration = float(words[words.index("--duration") + 1])
    sc = load_scenario_with_overrides(words[2], sets)
    prep = prepare(sc, controllers=[controller], duration=duration)
    res = run_prepared(prep, controller)
    return compute_metrics(res, sc.band, sc.observer_band).as_dict()


def metrics_of_command(command: str, out: Path) -> dict:
    """Run a replay line itself (``ftsmc-pin run ... --set ...``, in this process) and return
    the metrics.json entry of its controller."""
    from ftsmc_pin.cli import main

    words = shlex.split(command)
    controller = words[words.index("--controller") + 1]
    code = main([*words[1:], "--out", str(out), "--no-plots", "--no-html", "--quiet"])
    assert code == 0
    return json.loads((out / "metrics.json").read_text())[controller]


def test_a_replay_of_a_campaign_row_reproduces_its_metrics_exactly(finished, tmp_path):
    """The replay line of a worst run (run as a command, and read the way the command reads
    it), and its scenario file, give exactly the row's metrics (the same reader, the same
    draw, the same deterministic run)."""
    summary = json.loads((finished / "summary.json").read_text())
    rows = {(int(r["index"]), r["controller"]): r for r in read_csv(finished / "campaign.csv")}
    for i, entry in enumerate(summary["worst"]):
        row = rows[(entry["index"], entry["controller"])]
        for m in (
            metrics_of_command(entry["replay"], tmp_path / f"replay{i}"),
            metrics_of_replay(entry["replay"]),
            _metrics_of_file(finished / entry["file"], entry["controller"]),
        ):
            for key in ("rms_error_rad", "max_error_rad", "max_torque_nm", "chattering"):
                assert float(row[key]) == m[key], key
            assert (row["settling_time_s"] or None) == (
                None if m["settling_time_s"] is None else repr(m["settling_time_s"])
            )


def _metrics_of_file(path: Path, controller: str) -> dict:
    from ftsmc_pin.metrics import compute_metrics

    sc = load_scenario(path)
    prep = prepare(sc, controllers=[controller])
    res = run_prepared(prep, controller)
    return compute_metrics(res, sc.band, sc.observer_band).as_dict()


def test_resume_refuses_other_settings_and_a_finished_campaign_resumes_to_the_same(finished):
    """--resume with another seed is refused, naming it; --resume of a finished campaign
    runs nothing and rewrites the same table."""
    before = (finished / "campaign.csv").read_text()
    base = [CAMPAIGN, "--n", "4", "--workers", "1", "--duration", str(SHORT), "--worst", "2",
            "--out", str(finished), "--quiet", "--resume", "--controller", "ftsmc",
            "--controller", "boukattaya"]  # fmt: skip
    with pytest.raises(UsageError, match=r"seed 6 \(was 5\)"):
        parse_and_run([*base, "--seed", "6"])
    assert parse_and_run([*base, "--seed", "5"]) == 0
    assert (finished / "campaign.csv").read_text() == before


def test_a_bad_draw_stops_the_command_keeping_the_draws_before_it(data, tmp_path):
    """The command stops at a bad draw with its one-line error, and writes campaign.csv and
    summary.json (not complete) from the draws that ran."""
    path = tmp_path / "noisy.toml"
    table = {"simulation.noise_q": {"normal": {"mean": 0.0, "std": 1e-3}}}
    path.write_text(dumps_toml(with_table(data, table)))
    camp = read_campaign(path)
    bad = next(k for k in range(50) if draw_values(camp, 0, k)["simulation.noise_q"] < 0)
    check = next(k for k in range(50) if draw_values(camp, 0, k)["simulation.noise_q"] >= 0)
    assert check == 0  # draw 0 passes the checks made before anything runs
    out = tmp_path / "out"
    argv = [str(path), "--n", str(bad + 1), "--workers", "1", "--duration", str(SHORT),
            "--controller", "ftsmc", "--out", str(out), "--quiet"]  # fmt: skip
    with pytest.raises(ScenarioError, match=rf"draw {bad} sets simulation.noise_q=-"):
        parse_and_run(argv)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] is False and summary["draws_done"] == bad
    assert [int(r["index"]) for r in read_csv(out / "campaign.csv")] == list(range(bad))


def test_scheduler_without_dask_says_which_extra_to_install(monkeypatch):
    """--scheduler without dask[distributed]: a UsageError naming ftsmc_pin[campaign]."""
    from ftsmc_pin.pool import dask_executor

    monkeypatch.setitem(sys.modules, "distributed", None)
    with pytest.raises(UsageError, match=r"ftsmc_pin\[campaign\]"):
        dask_executor("tcp://127.0.0.1:1")


# ------------------------------------------------------------------------------------------
# Interrupt and resume, a real Dask cluster (slow: separate processes, each compiling)
# ------------------------------------------------------------------------------------------

# 8 draws of 20 s: a draw takes a worker about half a second, so that the signal (or the kill)
# that follows the second journaled draw finds draws in flight and draws still to run
SLOW_ARGS = ("--n", "8", "--seed", "2", "--duration", "20", "--controller", "ftsmc",
             "--controller", "boukattaya", "--worst", "1", "--quiet")  # fmt: skip


def campaign_process(*args: str, **kw) -> subprocess.Popen:
    """``ftsmc-pin campaign ARGS`` of this checkout, in a new process."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.Popen(
        [sys.executable, "-m", "ftsmc_pin.cli", "campaign", *args],
        cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw,
    )  # fmt: skip


def journal_lines(out: Path) -> int:
    path = out / "runs.jsonl"
    return path.read_text().count("\n") if path.exists() else 0


@pytest.fixture(scope="module")
def reference_campaign(tmp_path_factory) -> Path:
    """The uninterrupted campaign of the slow tests, on 2 local workers."""
    out = tmp_path_factory.mktemp("reference") / "out"
    proc = campaign_process(CAMPAIGN, *SLOW_ARGS, "--workers", "2", "--out", str(out))
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 0, err
    return out


@pytest.mark.slow
def test_sigint_then_resume_gives_the_records_of_an_uninterrupted_campaign(
    reference_campaign, tmp_path
):
    """Ctrl-C (SIGINT to the process group) after two journaled draws: exit 130, partial
    outputs from the finished draws; the same command with --resume completes it, and its
    campaign.csv equals the uninterrupted campaign's."""
    cut = tmp_path / "cut"
    args = (CAMPAIGN, *SLOW_ARGS, "--workers", "2", "--out", str(cut))
    proc = campaign_process(*args, start_new_session=True)
    deadline = time.monotonic() + 600
    while time.monotonic() < deadline and journal_lines(cut) < 2 and proc.poll() is None:
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, (out, err)
    assert "Traceback" not in err
    summary = json.loads((cut / "summary.json").read_text())
    assert summary["complete"] is False and 2 <= summary["draws_done"] < 8
    assert len(read_csv(cut / "campaign.csv")) == 2 * summary["draws_done"]
    resumed = campaign_process(*args, "--resume")
    out, err = resumed.communicate(timeout=900)
    assert resumed.returncode == 0, err
    assert "resuming" in out
    assert (cut / "campaign.csv").read_text() == (reference_campaign / "campaign.csv").read_text()
    lines = (cut / "runs.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["index"] for line in lines) == list(range(8))


@pytest.mark.slow
def test_a_local_worker_killed_mid_campaign_costs_only_the_draws_it_held():
    """SIGKILL of one worker of the local pool after the first draw: the pool is started
    again, the draws it held are run again, every draw is handed over exactly once, and the
    records equal those of a campaign run in this process."""
    import multiprocessing

    camp = read_campaign(CAMPAIGN)
    args = dict(controllers=CONTROLLERS, duration=5.0)
    reference = run_campaign(camp, 6, seed=4, workers=1, **args)
    seen: list[int] = []
    killed: list[int] = []

    def on_draw(records) -> None:
        seen.append(records[0].index)
        if not killed:
            victim = multiprocessing.active_children()[0]
            os.kill(victim.pid, signal.SIGKILL)
            killed.append(victim.pid)

    records = run_campaign(camp, 6, seed=4, workers=2, on_draw=on_draw, **args)
    assert killed and sorted(seen) == list(range(6))
    assert json_lines(records) == json_lines(reference)


class DaskCluster:
    """A Dask scheduler and two single-threaded workers on 127.0.0.1 (their own process
    groups, so that one worker can be killed whole: its nanny with it)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.procs: list[subprocess.Popen] = []
        self.address = ""

    def _start(self, *args: str) -> subprocess.Popen:
        env = {**os.environ, "PYTHONPATH": str(ROOT), "FTSMC_PIN_COMPILE_WORKER": "0"}
        log = open(self.folder / f"dask-{len(self.procs)}.log", "w")  # noqa: SIM115
        proc = subprocess.Popen(
            [str(Path(sys.executable).with_name("dask")), *args],
            cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
        )  # fmt: skip
        self.procs.append(proc)
        return proc

    def start(self) -> str:
        info = self.folder / "scheduler.json"
        self._start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                    "--scheduler-file", str(info))  # fmt: skip
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not info.exists():
            time.sleep(0.1)
        time.sleep(0.2)
        self.address = json.loads(info.read_text())["address"]
        for _ in range(2):
            self._start("worker", self.address, "--host", "127.0.0.1", "--nworkers", "1",
                        "--nthreads", "1", "--no-dashboard")  # fmt: skip
        from distributed import Client

        with Client(self.address, timeout=60) as client:
            client.wait_for_workers(2, timeout=120)
        return self.address

    def kill_worker(self, i: int) -> None:
        """SIGKILL worker ``i`` (0 or 1) and its nanny."""
        os.killpg(self.procs[1 + i].pid, signal.SIGKILL)

    def stop(self) -> None:
        for proc in reversed(self.procs):
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGTERM)
                except ProcessLookupError:
                    continue
        for proc in self.procs:
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait(timeout=30)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_records_and_survives_a_killed_worker(
    reference_campaign, tmp_path
):
    """On a 2-worker loopback Dask cluster the campaign's records equal the local pool's; a
    second campaign with one worker killed (SIGKILL) after two draws still completes, with
    every draw journaled exactly once and the same records."""
    pytest.importorskip("distributed")
    cluster = DaskCluster(tmp_path)
    try:
        address = cluster.start()
        whole = tmp_path / "dask"
        proc = campaign_process(CAMPAIGN, *SLOW_ARGS, "--scheduler", address, "--out", str(whole))
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
        expected = (reference_campaign / "campaign.csv").read_text()
        assert (whole / "campaign.csv").read_text() == expected

        killed = tmp_path / "killed"
        proc = campaign_process(CAMPAIGN, *SLOW_ARGS, "--scheduler", address, "--out", str(killed))
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline and journal_lines(killed) < 2 and proc.poll() is None:
            time.sleep(0.02)
        cluster.kill_worker(0)
        assert journal_lines(killed) < 8  # killed mid-campaign
        _, err = proc.communicate(timeout=900)
        assert proc.returncode == 0, err
        lines = (killed / "runs.jsonl").read_text().splitlines()
        assert sorted(json.loads(line)["index"] for line in lines) == list(range(8))
        assert (killed / "campaign.csv").read_text() == expected
    finally:
        cluster.stop()
