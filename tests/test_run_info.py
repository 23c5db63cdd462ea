"""Result.info: the run's facts as a typed record, the same before and after a save."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import ftsmc_pin as fp


@pytest.fixture(scope="module")
def run():
    prep = fp.prepare(fp.load_scenario("paper_example2"), controllers=["ftsmc"], duration=0.2)
    prep.options = dataclasses.replace(prep.options, torque_limit=np.array([math.inf, 50.0]))
    return prep, fp.run_prepared(prep, "ftsmc")


def test_info_holds_the_run_facts_typed(run):
    prep, res = run
    info = res.info
    assert isinstance(info, fp.RunInfo)
    assert info.duration == 0.2 and info.log_every == 1 and info.substeps >= 1
    assert info.t_bound == prep.controllers["ftsmc"].t_bound > 0
    assert info.t_obs == pytest.approx(fp.bounds.t_obs(prep.controllers["ftsmc"].observer_params))
    assert info.torque_limit == (math.inf, 50.0)
    assert info.controller_label == prep.controllers["ftsmc"].label
    assert info.kind == "robot" and info.compiled_law is True


def test_info_survives_a_save_and_a_load(run, tmp_path):
    _, res = run
    again = fp.Result.load(res.save(tmp_path / "r.npz"))
    assert again.info == res.info  # the infinite limit comes back as inf, not null


def test_metrics_read_the_limit_through_info(run):
    """The saturated fraction counts only the joint that has a finite limit."""
    _, res = run
    m = fp.compute_metrics(res)
    expected = np.mean(np.abs(res.tau_cmd[:, 1]) > 50.0)
    assert m.saturated_fraction == pytest.approx(expected, abs=0)


def test_an_old_or_foreign_meta_gets_defaults():
    info = fp.RunInfo.from_meta({"duration": 3.0, "something_else": 1})
    assert info.duration == 3.0 and info.t_bound is None and info.torque_limit is None


def test_run_metrics_are_typed_records(tmp_path):
    """run_and_write keeps Metrics records (NotMeasured for a run without samples) and writes
    their dicts to metrics.json."""
    import json

    prep = fp.prepare(fp.load_scenario("paper_example2"), controllers=["ftsmc"], duration=0.2)
    run = fp.run_and_write(prep, tmp_path / "o", plots=False, html=False, progress=False)
    m = run.metrics["ftsmc"]
    assert isinstance(m, fp.Metrics) and m.status == "completed"
    written = json.loads((tmp_path / "o" / "metrics.json").read_text(encoding="utf-8"))
    assert written["ftsmc"]["max_torque_nm"] == pytest.approx(m.max_torque_nm, rel=1e-15)
    assert "ftsmc" in fp.format_metrics_table(run.metrics)
    empty = fp.NotMeasured(status="interrupted", message="stopped before its first period")
    assert empty.as_dict()["samples"] == 0
    assert "interrupted" in fp.format_metrics_table({"x": empty})
