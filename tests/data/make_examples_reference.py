"""Write ``examples_reference.json``: Examples 1 and 2 as the NumPy loop computed them.

The file was generated once with the plain NumPy simulator loop and NumPy control laws of
ftsmc_pin 0.1.0 before the laws were compiled (git commit 86620ef, ``backend="numpy"``), to
check the compiled laws and the single loop against the implementation they replaced
(tests/test_examples_regression.py). Run it from a checkout of that commit:

    PYTHONPATH=. python tests/data/make_examples_reference.py tests/data/examples_reference.json

For every controller of the two shipped paper scenarios (and Example 1's FTSMC from IV2 and
IV3) it stores the status, the metrics users read and q, τ at every 100th control instant.
"""

from __future__ import annotations

import dataclasses
import json
import sys

import numpy as np

from ftsmc_pin.metrics import compute_metrics
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared

STRIDE = 100  # keep every 100th sample of q and τ
KEYS = (
    "status",
    "settling_time_s",
    "rms_error_rad",
    "max_error_rad",
    "max_torque_nm",
    "rms_torque_nm",
    "chattering",
    "chattering_steady",
    "observer_convergence_time_s",
)


def _record(result) -> dict:
    metrics = compute_metrics(result).as_dict()
    out = {k: metrics[k] for k in KEYS}
    out["n_samples"] = int(result.t.size)
    out["t"] = result.t[::STRIDE].tolist()
    out["q"] = result.q[::STRIDE].tolist()
    out["tau"] = result.tau[::STRIDE].tolist()
    return out


def main(path: str) -> None:
    data: dict[str, dict] = {}
    for scenario in ("paper_example1", "paper_example2"):
        prep = prepare(load_scenario(scenario))
        options = prep.options
        if "backend" in {f.name for f in dataclasses.fields(options)}:
            prep = dataclasses.replace(prep, options=dataclasses.replace(options, backend="numpy"))
        for name in prep.controllers:
            data[f"{scenario}/{name}"] = _record(run_prepared(prep, name))
        if scenario == "paper_example1":
            first = next(iter(prep.controllers))
            for label, q0, v0 in (("IV2", [3.0], [0.0]), ("IV3", [5.0], [1.0])):
                result = run_prepared(prep, first, q0=np.array(q0), v0=np.array(v0))
                data[f"{scenario}/{first}@{label}"] = _record(result)
    with open(path, "w") as f:
        json.dump(data, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1])
