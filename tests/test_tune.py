"""ftsmc_pin.tune: the [tune] table, the search space from the laws' gain records, the Optuna
study (trial 0, constraints, resume), and the outputs (best.toml reproduces its trial)."""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import optuna
import pytest

from ftsmc_pin.errors import ScenarioError, UsageError
from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared
from ftsmc_pin.scenario.overrides import read_scenario_data
from ftsmc_pin.tune.command import add_parser, run_tune_cli
from ftsmc_pin.tune.evaluate import NOMINAL
from ftsmc_pin.tune.outputs import BEST_NAME, HISTORY_NAME, SUMMARY_NAME, write_outputs
from ftsmc_pin.tune.spec import TuneSpec, metric_names, parse_tune
from ftsmc_pin.tune.study import (
    ATTR_RESULT,
    KEY_NOMINAL,
    KEY_REPAIRED,
    STUDY_FILE,
    choose,
    feasible,
    open_study,
    read_setup,
    run_trials,
    setup_from_data,
    trial_gains,
)

ROOT = Path(__file__).resolve().parents[1]
EX1 = "paper_example1_tune"

#: Example 1's spec (its [tune] table): settle within 1.5 s with a chattering index <= 1000
#: N·m/s. Verified feasible by hand: ν1 = 0.01, ϑ1 = 3, c1 = 0.1 settle at 1.06 s with 551 N·m/s;
#: the printed gains settle at 1.34 s with about 9400 N·m/s.
SPEC_TRIALS = 12


def _raw(name: str) -> tuple[Path, dict]:
    path, raw = read_scenario_data(name)
    return path, copy.deepcopy(raw)


@pytest.fixture(scope="module")
def ex1_study(tmp_path_factory):
    """Example 1's shipped tuning, 12 trials, in this process."""
    out = tmp_path_factory.mktemp("tune-ex1")
    setup = read_setup(EX1, "ftsmc")
    study = open_study(setup, out)
    run_trials(study, setup, SPEC_TRIALS, workers=1)
    return setup, study.record, out


def test_small_study_meets_a_spec_the_papers_gains_miss(ex1_study):
    """Trial 0 is the scenario's printed gains and misses the spec; the 12-trial study finds
    gains that meet it (every margin >= 0 on the nominal run)."""
    setup, study, _ = ex1_study
    trials = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(trials) == SPEC_TRIALS
    first = study.trials[0]
    assert first.params == setup.space.base_point()
    assert first.user_attrs["origin"] == "scenario"
    assert not feasible(first)
    assert first.user_attrs[ATTR_RESULT][KEY_NOMINAL]["chattering"] > 1000.0
    chosen, front = choose(study, setup.spec)
    assert front and feasible(chosen)
    nominal = chosen.user_attrs[ATTR_RESULT][KEY_NOMINAL]
    assert nominal["settling_time_s"] <= 1.5 and nominal["chattering"] <= 1000.0
    assert chosen.values[0] == min(t.values[0] for t in trials if feasible(t))


def test_the_study_is_an_optuna_sqlite_study(ex1_study):
    """optuna.load_study reads DIR/study.db; its constraints are Optuna's, not penalties."""
    setup, study, out = ex1_study
    loaded = optuna.load_study(study_name=setup.study_name, storage=f"sqlite:///{out / STUDY_FILE}")
    assert len(loaded.trials) == len(study.trials)
    for t in loaded.trials:
        names = {k for k in t.system_attrs if k.startswith("constraints:")}
        assert names == {"constraints:settling_time_s", "constraints:chattering",
                         "constraints:diverged_runs"}  # fmt: skip
        assert t.values[0] == pytest.approx(
            t.user_attrs[ATTR_RESULT][KEY_NOMINAL]["chattering"], rel=0, abs=0
        )


def test_every_evaluated_trial_passes_the_laws_validation(ex1_study):
    """The gains each trial ran with are accepted by the law (the controller builds)."""
    setup, study, _ = ex1_study
    for t in study.trials:
        assert setup.space.refusal(trial_gains(t)) is None


def test_infeasible_gains_are_never_sampled(tmp_path):
    """On the FTSMC's whole space (λ1 > p1·μ1, λ2 > p2·μ2, c1 < 1/c4 between gains), the
    sampler proposes points the law refuses; no trial runs them: each trial's gains pass the
    law's validation, and a refused proposal is mapped onto the segment towards trial 0."""
    path, raw = _raw(EX1)
    raw["duration"] = 0.2  # short runs: the test is about the gains, not the metrics
    del raw["tune"]["gains"]
    setup = setup_from_data(raw, path, "ftsmc")
    assert len(setup.space.dimensions) == 25  # every Gain field but L (off: None)
    tuning = open_study(setup, tmp_path)
    run_trials(tuning, setup, 15, workers=1)
    study = tuning.record
    repaired = [t for t in study.trials if t.user_attrs[ATTR_RESULT][KEY_REPAIRED]]
    assert repaired, "the sampler proposed no refused point: the test would not test the repair"
    for t in study.trials:
        assert setup.space.refusal(trial_gains(t)) is None
        assert setup.space.refusal(setup.space.gains(t.params)) is None or t in repaired


def test_a_stop_cancels_the_trials_not_started_and_keeps_the_told_ones(tmp_path):
    """The stop flag set as trial 0 is told, on an executor (2 workers: 4 one-run trials in
    flight): run_trials raises KeyboardInterrupt, the record holds trial 0 alone, every trial
    submitted but not started is cancelled (none runs afterwards), and the study resumes from
    the record."""
    from _held_executor import HeldExecutor

    path, raw = _raw(EX1)
    raw["duration"] = 0.2  # short runs: the test is about the trials in flight
    setup = setup_from_data(raw, path, "ftsmc")
    tuning = open_study(setup, tmp_path)
    told: list[int] = []
    executor = HeldExecutor(run_now=1, release_after_s=120.0)  # a failed stop ends the test
    try:
        with pytest.raises(KeyboardInterrupt):
            run_trials(tuning, setup, 10, executor=executor, workers=2,
                       on_trial=lambda trial, score: told.append(trial.number),
                       stop=lambda: bool(told))  # fmt: skip
    finally:
        executor.shutdown()
    assert told == [0]
    assert len(executor.held) == executor.cancelled() == 3
    assert executor.release() == 0
    assert [t.number for t in tuning.record.trials] == [0]
    again = open_study(setup, tmp_path)
    assert run_trials(again, setup, 2, workers=1) == 1
    assert [t.number for t in again.record.trials] == [0, 1]


def test_a_stop_ends_the_verification_and_cancels_its_runs_not_started():
    """The stop flag (the command's first Ctrl-C) seen when the verification's first results
    arrive, on an executor (2 workers): evaluate_gains raises KeyboardInterrupt and every
    task submitted but not started is cancelled; in this process, a stop set before the first
    run raises before that run."""
    from _held_executor import HeldExecutor

    from ftsmc_pin.tune.study import evaluate_gains

    setup = _example2_setup("ftsmc", duration=0.2)
    executor = HeldExecutor(run_now=1, release_after_s=120.0)
    try:
        with pytest.raises(KeyboardInterrupt):
            evaluate_gains(setup, {}, seed=3, draws=4, executor=executor, workers=2,
                           stop=lambda: True)  # fmt: skip
    finally:
        executor.shutdown()
    assert len(executor.held) == executor.cancelled() >= 1
    assert executor.release() == 0
    asked: list[int] = []
    with pytest.raises(KeyboardInterrupt):
        evaluate_gains(setup, {}, seed=3, draws=1, stop=lambda: not asked.append(1))
    assert len(asked) == 1
    assert len(evaluate_gains(setup, {}, seed=3, draws=1)) == 2  # nominal + one draw


def test_the_repair_is_deterministic_and_keeps_accepted_points():
    """admissible() returns an accepted point as it is, and maps a refused one the same way
    every time, onto an accepted point between it and the scenario's gains."""
    path, raw = _raw(EX1)
    del raw["tune"]["gains"]
    space = setup_from_data(raw, path, "ftsmc").space
    rng = np.random.default_rng(7)
    refused = 0
    for _ in range(20):
        point = {}
        for d in space.dimensions:
            u = rng.random()
            lo, hi = (math.log10(d.low), math.log10(d.high)) if d.log else (d.low, d.high)
            x = lo + u * (hi - lo)
            point[d.name] = 10**x if d.log else x
        fixed, kept, why = space.admissible(point)
        assert space.refusal(space.gains(fixed)) is None
        if why is None:
            assert fixed == point and kept == 1.0
        else:
            refused += 1
            assert 0.0 <= kept < 1.0
            assert space.admissible(point) == (fixed, kept, why)
    assert refused > 0


def test_best_toml_reproduces_its_trials_nominal_metrics(ex1_study):
    """best.toml, read by the scenario reader and run, gives the chosen trial's nominal
    metrics to 1e-12 (the same gains, written to the last bit)."""
    setup, study, out = ex1_study
    chosen, front = choose(study, setup.spec)
    write_outputs(setup, study, out, chosen, front, None)
    sc = load_scenario(out / BEST_NAME)
    prep = prepare(sc, controllers=["ftsmc"])
    m = compute_metrics(run_prepared(prep, "ftsmc"), sc.band, sc.observer_band)
    expected = chosen.user_attrs[ATTR_RESULT][KEY_NOMINAL]
    for name in metric_names():
        got = getattr(m, name)
        want = expected[name]
        if got is None or want == "inf":
            assert (got is None) == (want == "inf"), name
        else:
            assert got == pytest.approx(want, rel=1e-12, abs=1e-12), name
    summary = json.loads((out / SUMMARY_NAME).read_text())
    assert summary["chosen"]["number"] == chosen.number
    assert summary["met_spec"] is True
    bound = summary["settling_bound"]
    assert bound["proven_bound_s"] == pytest.approx(prep.controllers["ftsmc"].t_bound, rel=1e-12)
    assert bound["worst_settling_time_s"] == pytest.approx(m.settling_time_s, rel=1e-12)
    assert all(v >= 0 for v in summary["chosen"]["margins"].values())
    assert (out / HISTORY_NAME).stat().st_size > 0


def _refusal(raw: dict, path: Path, controller: str = "ftsmc") -> str:
    with pytest.raises(ScenarioError) as info:
        setup_from_data(raw, path, controller)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (lambda t: t.update(objectives=["chatter"]), "chatter"),
        (lambda t: t["constraints"].update(settle=1.0), "settle"),
        (lambda t: t["gains"]["ftsmc"].update({"sliding.theta9": [1.0, 2.0]}), "sliding.theta9"),
        (lambda t: t["gains"]["ftsmc"].update({"sliding.theta1": [2.0, 1.0]}), "sliding.theta1"),
        (lambda t: t["gains"]["ftsmc"].update({"sliding.c1": [0.5, 1.5]}), "sliding.c1"),
        (lambda t: t.update(drawz=3), "drawz"),
        (lambda t: t.update(score=1.5), "score"),
        (lambda t: t["constraints"].update(settling_time_s="fast"), "settling_time_s"),
    ],
)
def test_a_bad_tune_table_is_refused_in_one_line_naming_the_key(edit, key):
    """An unknown metric, key or gain, an empty range or one outside the gain's valid range,
    a bad value: one line that names the key."""
    path, raw = _raw(EX1)
    edit(raw["tune"])
    assert key in _refusal(raw, path)


def test_a_constraint_on_a_metric_the_law_does_not_have_is_refused():
    """Li & Cai has no disturbance observer: a constraint on its convergence is refused."""
    path, raw = _raw(EX1)
    raw["tune"]["constraints"]["observer_convergence_time_s"] = 1.0
    message = _refusal(raw, path, "li_cai")
    assert "observer_convergence_time_s" in message and "observer" in message


def test_scores_worst_and_quantile():
    """ "worst" is the largest value over the runs, a quantile the order statistic above it
    (never an interpolation with a run that did not settle: inf stays inf)."""
    spec = parse_tune({"tune": {"objectives": ["chattering"], "score": 0.5}}, False)
    assert isinstance(spec, TuneSpec)
    assert spec.score_of([1.0, 2.0, 3.0, math.inf]) == 3.0
    worst = parse_tune({"tune": {"objectives": ["chattering"]}}, False)
    assert worst.score_of([1.0, 2.0]) == 2.0
    assert worst.score_of([1.0, math.inf]) == math.inf


def test_another_table_in_the_same_folder_is_refused(ex1_study, tmp_path):
    """A study folder belongs to one [tune] table: another one is refused, not mixed in."""
    setup, _, out = ex1_study
    path, raw = _raw(EX1)
    raw["tune"]["constraints"]["settling_time_s"] = 1.4
    with pytest.raises(UsageError, match="another"):
        open_study(setup_from_data(raw, path, "ftsmc"), out)


def test_the_command_registers_and_writes_its_outputs(tmp_path, capsys):
    """add_parser adds ``tune`` with run_tune_cli; a 3-trial run writes best.toml,
    history.png and summary.json, and a larger --trials extends the same study."""
    parser = argparse.ArgumentParser(prog="ftsmc-pin")
    add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "t"
    args = parser.parse_args(
        [
            "tune",
            EX1,
            "--controller",
            "ftsmc",
            "--trials",
            "3",
            "--workers",
            "1",
            "--out",
            str(out),
            "--quiet",
        ]  # fmt: skip
    )
    assert args.func is run_tune_cli
    assert args.func(args) == 0
    for name in (BEST_NAME, HISTORY_NAME, SUMMARY_NAME, STUDY_FILE):
        assert (out / name).is_file()
    assert "optuna-dashboard" in capsys.readouterr().out
    args = parser.parse_args(["tune", EX1, "--controller", "ftsmc", "--trials", "5",
                              "--workers", "1", "--out", str(out), "--quiet"])  # fmt: skip
    assert args.func(args) == 0
    study = optuna.load_study(study_name=f"{EX1}-ftsmc", storage=f"sqlite:///{out / STUDY_FILE}")
    assert len(study.trials) == 5


def test_the_first_ctrl_c_during_the_verification_stops_the_command(tmp_path, monkeypatch, capsys):
    """A Ctrl-C while the chosen gains are verified stops the command at once (exit 130, a
    line saying the trials are kept and a rerun verifies them), and writes no output; the
    verification is handed the command's stop flag (here a stand-in verification receives
    SIGINT and returns as soon as that flag is set)."""
    import dataclasses
    import os
    import signal

    from ftsmc_pin.tune import command

    real_setup = command.read_setup

    def with_verification(*args):
        setup = real_setup(*args)
        return dataclasses.replace(setup, spec=dataclasses.replace(setup.spec, verify_draws=2))

    def interrupted_verification(*args, stop, **kwargs):
        os.kill(os.getpid(), signal.SIGINT)  # the command's handler only sets the flag
        assert stop()
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "read_setup", with_verification)
    monkeypatch.setattr(command, "evaluate_gains", interrupted_verification)
    parser = argparse.ArgumentParser(prog="ftsmc-pin")
    add_parser(parser.add_subparsers(dest="command", required=True))
    out = tmp_path / "t"
    args = parser.parse_args(["tune", EX1, "--controller", "ftsmc", "--trials", "1",
                              "--workers", "1", "--out", str(out), "--quiet"])  # fmt: skip
    assert args.func(args) == 130
    assert "interrupted while verifying the chosen gains" in capsys.readouterr().err
    assert not (out / BEST_NAME).exists() and (out / STUDY_FILE).is_file()
    assert _complete(out) == 1


def _complete(out: Path) -> int:
    study = optuna.load_study(study_name=f"{EX1}-ftsmc", storage=f"sqlite:///{out / STUDY_FILE}")
    return len(study.get_trials(states=(optuna.trial.TrialState.COMPLETE,)))


@pytest.mark.slow
def test_resume_after_sigint_keeps_the_done_trials_and_reaches_the_total(tmp_path):
    """Ctrl-C stops the study with its finished trials in study.db (exit 130, nothing half
    written); the same command then finishes it: the trials done before keep their values, the
    total is N."""
    out = tmp_path / "t"
    total = 30
    cmd = [sys.executable, str(ROOT / "tests" / "_tune_cli.py"), "tune", EX1, "--controller",
           "ftsmc", "--trials", str(total), "--workers", "1", "--out", str(out)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    # the command prints a line per trial told; the database is left alone while it runs
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    told, lines = 0, []
    while told < 3:
        line = proc.stderr.readline().decode()
        if not line:
            break
        lines.append(line)
        told += line.startswith("trial ")
    assert told == 3 and proc.poll() is None, "".join(lines)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err.decode()
    done = _complete(out)
    assert 3 <= done < total
    study = optuna.load_study(study_name=f"{EX1}-ftsmc", storage=f"sqlite:///{out / STUDY_FILE}")
    before = {t.number: t.values for t in study.trials if t.values is not None}
    assert all(t.state == optuna.trial.TrialState.COMPLETE for t in study.trials)
    again = subprocess.run([*cmd, "--quiet"], env=env, capture_output=True, timeout=600)
    assert again.returncode == 0, again.stderr.decode()
    study = optuna.load_study(study_name=f"{EX1}-ftsmc", storage=f"sqlite:///{out / STUDY_FILE}")
    complete = study.get_trials(states=(optuna.trial.TrialState.COMPLETE,))
    assert len(complete) == total
    assert {t.number: t.values for t in complete if t.number in before} == before
    assert study.trials[0].user_attrs["origin"] == "scenario"


@pytest.mark.slow
def test_example2_on_a_campaign_with_two_workers(tmp_path):
    """Example 2 on 2 campaign draws, trials run by a pool of 2 processes: every trial holds
    its nominal run and draws, best.toml (which keeps [campaign]) reproduces the nominal
    metrics to 1e-12, and the verification runs on fresh draws."""
    path, raw = _raw("paper_example2_tune")
    raw["duration"] = 1.0
    raw["tune"].update(draws=2, verify_draws=2)
    raw["tune"]["constraints"] = {"max_torque_nm": 200.0}
    raw["tune"]["gains"]["boukattaya"] = {"others": "frozen", "k": [0.5, 8.0], "xi": [0.5, 8.0]}
    setup = setup_from_data(raw, path, "boukattaya")
    assert [d.name for d in setup.space.dimensions] == ["k", "xi"]
    tuning = open_study(setup, tmp_path)
    run_trials(tuning, setup, 4, workers=2)
    study = tuning.record
    assert len(study.trials) == 4
    chosen, front = choose(study, setup.spec)
    from ftsmc_pin.tune.study import evaluate_gains

    ver = evaluate_gains(setup, trial_gains(chosen), setup.spec.verify_seed, 2, workers=2)
    assert [o.index for o in ver] == [NOMINAL, 0, 1]
    write_outputs(setup, study, tmp_path, chosen, front, ver)
    sc = load_scenario(tmp_path / BEST_NAME)
    m = compute_metrics(run_prepared(prepare(sc, controllers=["boukattaya"]), "boukattaya"),
                        sc.band, sc.observer_band)  # fmt: skip
    want = chosen.user_attrs[ATTR_RESULT][KEY_NOMINAL]
    assert m.max_torque_nm == pytest.approx(want["max_torque_nm"], rel=1e-12)
    assert m.chattering == pytest.approx(want["chattering"], rel=1e-12)
    summary = json.loads((tmp_path / SUMMARY_NAME).read_text())
    assert summary["verification"]["draws"] == 2
    assert summary["verification"]["seed"] == 1


def test_a_torque_limit_constraint_needs_a_limit_and_reads_the_command():
    """``max_torque_nm = "limit"`` is refused on a scenario without a torque limit; with one,
    its constraint is the commanded torque's largest excess over the limit, joint by joint."""
    path, raw = _raw(EX1)
    raw["tune"]["constraints"]["max_torque_nm"] = "limit"
    assert "torque limit" in _refusal(raw, path)
    from ftsmc_pin.tune.evaluate import RunOutcome, limit_excess

    def outcome(peak, limit):
        return RunOutcome(0, NOMINAL, "completed", "", {}, peak, limit, 0.0, 0.0, None)

    runs = [outcome((90.0, 10.0), (100.0, 5.0)), outcome((120.0, 1.0), (100.0, 5.0))]
    assert limit_excess(runs, "max_torque_nm") == 20.0
    assert limit_excess(runs[:1], "max_torque_nm") == 5.0


@pytest.mark.slow
def test_trials_run_on_a_dask_cluster(tmp_path):
    """With a Dask cluster's executor (two worker processes on 127.0.0.1) the study runs to its
    total, and trial 0 (the scenario's gains, the same in both) scores as in this process: a
    run is a pure function of its task (1e-12: the same code on the same CPU)."""
    distributed = pytest.importorskip("distributed")
    path, raw = _raw(EX1)
    raw["duration"] = 1.0
    setup = setup_from_data(raw, path, "ftsmc")
    here = open_study(setup, tmp_path / "here")
    run_trials(here, setup, 3, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as cluster:  # fmt: skip
        with distributed.Client(cluster) as client:
            there = open_study(setup, tmp_path / "there")
            run_trials(there, setup, 3, executor=client.get_executor(), workers=2)
    a, b = here.record.trials, there.record.trials
    assert trial_gains(a[0]) == trial_gains(b[0])
    assert b[0].values == pytest.approx(a[0].values, rel=1e-12)
    assert len(b) == 3 and all(t.values is not None for t in b)


def test_default_search_intervals_follow_the_gain_ranges():
    """One decade either side of the value on a log scale (clipped to the range), the range
    itself when both ends are finite (open ends excluded), ten times the distance from the
    lower end when there is no upper one, ten times max(|value|, 1) either side without any."""
    from ftsmc_pin.gains import GainRange
    from ftsmc_pin.tune.space import GainInfo, default_interval

    def interval(r: GainRange, base: float) -> tuple[float, float]:
        return default_interval(GainInfo("g", "", "g", r, base), base)

    assert interval(GainRange.positive(), 2.0) == (0.2, 20.0)
    low, high = interval(GainRange.between(0.0, 1.0, log=True), 0.5)
    assert (low, high) == (0.05, math.nextafter(1.0, 0.0))
    low, high = interval(GainRange.between(0.0, 1.0), 0.6)
    assert low == math.nextafter(0.0, 1.0) and high == math.nextafter(1.0, 0.0)
    low, high = interval(GainRange.above(1.0), 1.2)
    assert low == math.nextafter(1.0, 2.0) and high == pytest.approx(3.0, rel=1e-15)
    assert interval(GainRange(), 0.5) == (-9.5, 10.5)


def _example2_setup(controller: str, duration: float = 0.5, draws: int = 3):
    path, raw = _raw("paper_example2_tune")
    raw["duration"] = duration
    raw["tune"]["draws"] = draws
    return setup_from_data(raw, path, controller)


@pytest.mark.parametrize("controller", ["ftsmc", "ftsmc_implicit", "boukattaya"])
def test_a_trials_runs_match_runs_built_afresh_from_the_scenario(controller):
    """A task reuses each draw's prepared system and builds its controller once for all its
    runs: every run's metrics equal (exactly: the same code on the same inputs) those of the
    run built from scratch, the trial's gains written into the scenario file's data and the
    draw applied, whether the trial is one task or one task per run."""
    from dataclasses import replace as dc_replace

    from ftsmc_pin.campaign.spec import draw_values, scenario_of_draw
    from ftsmc_pin.metrics import metrics_or_not
    from ftsmc_pin.scenario.overrides import apply_overrides, parse_overridden
    from ftsmc_pin.tune.evaluate import run_task

    setup = _example2_setup(controller)
    rng = np.random.default_rng(3)
    point = {d.name: d.from_unit(d.to_unit(d.base) + 0.1 * rng.standard_normal())
             for d in setup.space.dimensions}  # fmt: skip
    point, _, _ = setup.space.admissible(point)
    gains = setup.space.gains(point)
    data = apply_overrides(setup.data, setup.space.assignments(gains))
    campaign = dc_replace(setup.campaign, data=data)
    expected = {}
    for index in [NOMINAL, *range(setup.spec.draws)]:
        if index == NOMINAL:
            sc = parse_overridden(data, setup.path, [])
        else:
            values = draw_values(campaign, setup.spec.seed, index)
            sc = scenario_of_draw(campaign, values, index)
        result = run_prepared(prepare(sc, controllers=[controller]), controller)
        m = metrics_or_not(result, sc.band, sc.observer_band)
        expected[index] = {n: math.inf if getattr(m, n) is None else float(getattr(m, n))
                           for n in metric_names()}  # fmt: skip
    whole = run_task(setup.tasks(5, gains)[0])
    per_run = [o for t in setup.tasks(5, gains, parts=setup.spec.draws + 1) for o in run_task(t)]
    for outcomes in (whole, per_run):
        assert [o.index for o in outcomes] == [NOMINAL, *range(setup.spec.draws)]
        for o in outcomes:
            assert o.trial == 5 and o.status == "completed"
            assert o.metrics == expected[o.index], o.index


def test_trial_tasks_split_a_trials_runs_in_order():
    """``parts`` tasks of nearly equal size that hold every run once, in order."""
    from ftsmc_pin.tune.evaluate import split

    assert split([-1, 0, 1, 2, 3, 4, 5, 6, 7], 2) == [(-1, 0, 1, 2, 3), (4, 5, 6, 7)]
    assert split([-1, 0, 1], 8) == [(-1,), (0,), (1,)]
    assert split([-1, 0, 1], 1) == [(-1, 0, 1)]


def _ftsmc_space(spec_type: str):
    from ftsmc_pin.scenario import ControllerSpec, build_controller
    from ftsmc_pin.tune.space import build_space

    spec = ControllerSpec(spec_type, "c", {"preset": "example2"})
    return build_space(spec, build_controller(spec, 2, 1e-3), 2, 1e-3, None)


def test_a_subclass_or_a_wrapper_of_a_law_gets_its_search_space(monkeypatch):
    """The search space comes from the records a controller declares (gain_records): a
    subclass of the FTSMC registered under another type, and a controller wrapping an FTSMC,
    are searched over the FTSMC's own gains, ranges and scales, and the repair validates them
    with their own builders; a controller that declares no gains is refused in one line."""
    from ftsmc_pin.controllers.base import Controller
    from ftsmc_pin.controllers.ftsmc import FTSMC
    from ftsmc_pin.scenario import ControllerSpec, build_controller
    from ftsmc_pin.scenario.registry import CONTROLLERS
    from ftsmc_pin.tune.space import build_space

    class SubFTSMC(FTSMC):
        pass

    class Wrapper(Controller):
        def __init__(self, inner: Controller) -> None:
            super().__init__(inner.nv, inner.dt, name=inner.name)
            self.inner = inner

        def gain_records(self):
            return self.inner.gain_records()

        def reset(self) -> None:
            self.inner.reset()

        def update(self, measurement, reference, model):
            return self.inner.update(measurement, reference, model)

    class Bare(Wrapper):
        def gain_records(self):
            return ()

    ftsmc = CONTROLLERS["ftsmc"]

    def sub(spec, nv, dt):
        c = ftsmc(spec, nv, dt)
        return SubFTSMC(nv, dt, observer=c.observer_params, sliding=c.sliding_params,
                        name=spec.name)  # fmt: skip

    monkeypatch.setitem(CONTROLLERS, "sub_ftsmc", sub)
    monkeypatch.setitem(CONTROLLERS, "wrapped_ftsmc", lambda s, nv, dt: Wrapper(ftsmc(s, nv, dt)))
    monkeypatch.setitem(CONTROLLERS, "bare", lambda s, nv, dt: Bare(ftsmc(s, nv, dt)))
    reference = _ftsmc_space("ftsmc")
    assert len(reference.dimensions) > 20
    assert any(d.table == "observer" for d in reference.dimensions)
    for kind in ("sub_ftsmc", "wrapped_ftsmc"):
        space = _ftsmc_space(kind)
        assert space.dimensions == reference.dimensions, kind
        assert space.frozen == reference.frozen
        refused = {d.name: d.high for d in space.dimensions}  # every gain at its upper end
        assert (space.refusal(space.gains(refused)) is None) == (
            reference.refusal(reference.gains(refused)) is None
        )
        assert space.admissible(refused) == reference.admissible(refused)
    spec = ControllerSpec("bare", "c", {"preset": "example2"})
    with pytest.raises(ScenarioError, match="declares no gains") as info:
        build_space(spec, build_controller(spec, 2, 1e-3), 2, 1e-3, None)
    assert "\n" not in str(info.value)


def test_a_draw_is_prepared_once_per_thread():
    """A thread reuses the draw it prepared (every trial runs on the same draws); another
    thread (a Dask worker's) prepares its own, since a run writes into its plant's data."""
    import threading

    from ftsmc_pin.tune.evaluate import prepared_run

    setup = _example2_setup("boukattaya", duration=0.05, draws=1)
    here = prepared_run(setup.runs, setup.spec.seed, 0)
    assert prepared_run(setup.runs, setup.spec.seed, 0) is here
    assert prepared_run(setup.runs, setup.spec.seed, NOMINAL) is not here
    other: list = []
    thread = threading.Thread(
        target=lambda: other.append(prepared_run(setup.runs, setup.spec.seed, 0))
    )
    thread.start()
    thread.join()
    assert other[0] is not here and other[0].system is not here.system
