"""Examples 1 and 2 against the implementation the compiled laws replaced.

``tests/data/examples_reference.json`` holds what the plain NumPy loop and NumPy laws computed
before the laws were compiled (see ``tests/data/make_examples_reference.py``). The compiled
laws evaluate the same expressions in another order and with another libm, so results may
differ in the last bits; what users read must not move:

* the status is the same; the settling time within 2 control periods;
* the steady RMS error (t ≥ T/2) within 5 % (it is ~1e-8 rad for the FTSMC: rounding-level
  differences of the period-two chatter move it by percents, not the trajectory);
* max |τ|, RMS τ and the chattering index (total variation of τ per second) within 1 %;
* q at every 100th instant within 1e-8 rad.

Runs that diverge are compared up to their divergence only through their status.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "examples_reference.json").read_text(encoding="utf-8")
)
DT = 1e-3  # [s]


def _run(key: str, prepared: dict, edit: tuple[str, float] | None = None):
    scenario, name = key.split("/")
    label = None
    if "@" in name:
        name, label = name.split("@")
    if scenario not in prepared:
        prepared[scenario] = prepare(load_scenario(scenario))
    prep = prepared[scenario]
    initial = {"IV2": ([3.0], [0.0]), "IV3": ([5.0], [1.0])}.get(label)
    kwargs = {} if initial is None else {"q0": np.array(initial[0]), "v0": np.array(initial[1])}
    if edit is not None:
        ctrl = prep.controllers[name]
        record = getattr(ctrl, "law_gains", ctrl.law_params)  # the FTSMC's: law_gains
        saved = record[edit[0]].copy()
        record[edit[0]] *= edit[1]
        try:
            return run_prepared(prep, name, **kwargs)
        finally:
            record[edit[0]] = saved
    return run_prepared(prep, name, **kwargs)


def _agrees(result, ref: dict) -> list[str]:
    """What differs beyond the tolerances of the module docstring."""
    metrics = compute_metrics(result).as_dict()
    problems = []
    if metrics["status"] != ref["status"]:
        problems.append(f"status {metrics['status']} != {ref['status']}")
        return problems
    if ref["status"] != "completed":
        return problems
    # The instant the error entered the band for good, conclusive or not: the stand-in enters
    # it at 9.688 s of 10 s, too late for the metrics to call it settled (MIN_DWELL_FRACTION),
    # and that instant is still the dynamics' to reproduce.
    st = metrics["settling_time_s"]
    st = metrics["settling_inconclusive_s"] if st is None else st
    st_ref = ref["settling_time_s"]
    if (st is None) != (st_ref is None) or (st is not None and abs(st - st_ref) > 2 * DT + 1e-12):
        problems.append(f"settling time {st} != {st_ref}")
    for key, rel in (
        ("rms_error_rad", 0.05),
        ("max_torque_nm", 0.01),
        ("rms_torque_nm", 0.01),
        ("chattering", 0.01),
        ("chattering_steady", 0.01),
    ):
        got, want = metrics[key], ref[key]
        if want is None or got is None:
            if want != got:
                problems.append(f"{key} {got} != {want}")
            continue
        if abs(got - want) > rel * abs(want):
            problems.append(f"{key} {got:.6g} != {want:.6g} (beyond {rel:.0%})")
    q = result.q[::100]
    q_ref = np.array(ref["q"])
    if q.shape != q_ref.shape:
        problems.append(f"{q.shape[0]} samples of q != {q_ref.shape[0]}")
    else:
        dq = float(np.max(np.abs(q - q_ref)))
        if dq > 1e-8:
            problems.append(f"max |Δq| = {dq:.3g} rad > 1e-8")
    return problems


@pytest.fixture(scope="module")
def prepared() -> dict:
    return {}


@pytest.mark.parametrize("key", sorted(REFERENCE))
def test_example_reproduces_the_numpy_implementation(key: str, prepared: dict) -> None:
    """Status, settling time, RMS error, torque metrics and q as the NumPy loop gave them."""
    problems = _agrees(_run(key, prepared), REFERENCE[key])
    assert not problems, f"{key}: " + "; ".join(problems)


@pytest.mark.parametrize(
    "key, edit",
    [
        ("paper_example2/ftsmc", ("alpha5", 3.0)),
        ("paper_example2/boukattaya", ("k", 3.0)),
        ("paper_example1/li_cai", ("c1", 3.0)),
    ],
)
def test_a_one_term_change_of_a_law_moves_the_metrics(key, edit, prepared: dict) -> None:
    """A researcher's one-term edit of the law (a gain tripled inside the compiled law) is
    detected by the regression."""
    assert _agrees(_run(key, prepared, edit), REFERENCE[key])
