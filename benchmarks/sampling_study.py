"""Sampling the fixed-time law: explicit against implicit discretization (docs/sampling.md).

Run from the repository root: ``python benchmarks/sampling_study.py [PART ...]`` with PART in
``example2 pendulum arm observer closed_loop`` (default: all). Prints the numbers of
docs/sampling.md and, for ``example2``, writes its figure
``docs/figures/sampling_example2.png``. Takes about a minute on 2 cores (numba cache filled).
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ftsmc_pin import sampling  # noqa: E402
from ftsmc_pin.metrics import compute_metrics  # noqa: E402
from ftsmc_pin.params import example2  # noqa: E402
from ftsmc_pin.scenario import load_scenario, prepare, run_prepared  # noqa: E402
from ftsmc_pin.sweep import iter_random_initial_states, run_sweep, summarize  # noqa: E402

DT = 1e-3


def _g(x: float | None, fmt: str = ".3g") -> str:
    return "never" if x is None or not math.isfinite(x) else format(x, fmt)


def part_example2() -> None:
    """Example 2 at 1 ms: the four laws of the table and figure of docs/sampling.md."""
    names = {
        "ftsmc": "explicit, as printed",
        "ftsmc_smooth": "explicit, smooth_sign",
        "ftsmc_implicit": "implicit",
        "boukattaya": "Boukattaya et al.",
    }
    prep = prepare(load_scenario("paper_example2_variants"), controllers=list(names))
    results, rows = {}, {}
    for name, label in names.items():
        res = run_prepared(prep, name)
        m = compute_metrics(res)
        results[label] = res
        rows[name] = m
        print(
            f"example2 {label:24s} settling {_g(m.settling_time_s, '.4g')} s | RMS Ξ1 "
            f"{m.rms_error_rad:.3g} | max|Ξ1| {m.max_error_rad:.3g} | max|τ| "
            f"{m.max_torque_nm:.4g} | RMS τ {m.rms_torque_nm:.4g} | chattering "
            f"{m.chattering:.4g} / {m.chattering_steady:.4g} N·m/s",
            flush=True,
        )
    exp, imp = rows["ftsmc"], rows["ftsmc_implicit"]
    print(f"example2 implicit/explicit whole-run chattering {imp.chattering / exp.chattering:.3%}")
    print(f"example2 implicit/explicit settling {imp.settling_time_s / exp.settling_time_s:.4f}")
    for label in ("explicit, as printed", "implicit"):
        tau = results[label].tau[-40:, 0]
        print(f"example2 {label}: last 40 samples of τ1, peak-to-peak {np.ptp(tau):.3g} N·m, "
              f"max |Δτ1| {np.max(np.abs(np.diff(tau))):.3g} N·m")  # fmt: skip
    out = sampling.sampling_figure(results, ROOT / "docs" / "figures" / "sampling_example2.png")
    print(f"example2 figure {out.relative_to(ROOT)}")


def part_pendulum() -> None:
    """The pendulum sweep of Example 1 from large errors, explicit vs implicit."""
    both = [
        {"type": "ftsmc", "name": "explicit", "preset": "example1"},
        {"type": "ftsmc", "name": "implicit", "preset": "example1", "discretization": "implicit"},
    ]
    sc = sampling.scenario_variant("paper_example1", both)
    ref0 = prepare(sc).system.reference.sample(0.0)
    for max_error in (100.0, 300.0):
        states = list(iter_random_initial_states(ref0.q, ref0.v, 60, seed=0, min_error=1.0,
                                                 max_error=max_error))  # fmt: skip
        recs = run_sweep(sc, states, workers=2)
        for name, s in summarize(recs).items():
            rs = [r for r in recs if r.controller == name]
            bad = [r for r in rs if not math.isfinite(r.settling_time_s)]
            first_bad = min((r.initial_position_error for r in bad), default=math.nan)
            big = max((r.max_torque_nm for r in rs if math.isfinite(r.settling_time_s)),
                      default=math.nan)  # fmt: skip
            statuses = sorted({r.status for r in bad})
            a1 = sum(r.assumption1_violations > 0 for r in rs)
            bad_a1 = sum(r.assumption1_violations > 0 for r in bad)
            print(
                f"pendulum max-error {max_error:g}: {name:9s} settled {s['converged']}/{s['runs']}"
                f" | median {_g(s['settling_median_s'])} s max {_g(s['settling_max_s'])} s | "
                f"not settled from |Ξ1(0)| >= {_g(first_bad)} rad ({', '.join(statuses)}) | "
                f"max |u| of settled {big:.3g} N | runs meeting |h| < b: {a1} (of the "
                f"{len(bad)} not settled: {bad_a1}) | not settled from |Ξ1(0)| = "
                f"{sorted(round(r.initial_position_error, 1) for r in bad)}",
                flush=True,
            )


def part_arm() -> None:
    """The two-link arm from q̇(0) = (±V, ±V) rad/s."""
    runs = sampling.arm_far_field()
    for name in ("explicit", "implicit"):
        rs = [r for r in runs if r.controller == name]
        for speed in (50.0, 100.0, 300.0, 1000.0):
            sub = [r for r in rs if abs(r.v0[0]) == speed]
            ok = [r for r in sub if r.settling_time_s is not None]
            st = max((r.settling_time_s for r in ok), default=math.nan)
            tq = max((r.max_torque_nm for r in ok), default=math.nan)
            print(f"arm {name:9s} |q̇(0)| = {speed:6g}: settled {len(ok)}/{len(sub)} | max settling "
                  f"{_g(st)} s | max |τ| {tq:.3g} N·m | statuses "
                  f"{sorted({r.status for r in sub})}", flush=True)  # fmt: skip


def part_observer() -> None:
    """The FVECDO alone, fed the logged signals of Example 2's implicit run."""
    prep = prepare(load_scenario("paper_example2_variants").with_duration(2.0),
                   controllers=["ftsmc_implicit"])  # fmt: skip
    res = run_prepared(prep, "ftsmc_implicit")
    obs, _ = example2()
    ref = sampling.replay_observer(res, prep.system.model, obs, 0.0, "implicit", DT)
    for disc in ("explicit", "implicit"):
        for e0 in (1.0, 12.5, 12.6, 100.0, 1e3, 1e4, -1e4):
            rep = sampling.replay_observer(res, prep.system.model, obs, e0, disc, DT)
            k = rep.periods_to_zero(1e-9)
            near = rep.periods_to_zero(1e-2)
            same = (
                float(np.max(np.abs(rep.d_hat[k + 1:] - ref.d_hat[k + 1:])))
                if k is not None and np.all(np.isfinite(rep.d_hat)) else math.nan
            )  # fmt: skip
            print(f"observer {disc:9s} Θ̃1(0) = {e0:8g}: periods to |Θ̃1| <= 1e-2 "
                  f"{near if near is not None else 'never'}, to <= 1e-9 "
                  f"{k if k is not None else 'never'} | max |D̂a − D̂a(Θ̃1(0)=0)| after "
                  f"{same:.3g} rad/s²", flush=True)  # fmt: skip


def part_closed_loop() -> None:
    """Example 2 with the observer started wrong (theta1_hat0), explicit vs implicit."""
    for hat0 in (10.0, 12.6, 100.0, 1e3, -1e3):
        tables = [dict(c, theta1_hat0=hat0) for c in sampling.FTSMC_BOTH]
        sc = sampling.scenario_variant("paper_example2", tables, duration=10.0)
        prep = prepare(sc)
        for name in prep.controllers:
            res = run_prepared(prep, name)
            m = compute_metrics(res)
            tilde = np.abs(res.obs_error)
            zero = np.all(tilde <= 1e-9, axis=1)
            k = int(np.argmax(zero)) if zero.any() else None
            print(f"closed loop Θ̂1(0) = {hat0:7g} {name:9s}: {m.status} | settling "
                  f"{_g(m.settling_time_s, '.4g')} s | |Θ̃1| <= 1e-9 from period {k} | max |τ| "
                  f"{_g(m.max_torque_nm, '.4g')} N·m", flush=True)  # fmt: skip


PARTS = {
    "example2": part_example2,
    "pendulum": part_pendulum,
    "arm": part_arm,
    "observer": part_observer,
    "closed_loop": part_closed_loop,
}

if __name__ == "__main__":
    todo = sys.argv[1:] or list(PARTS)
    for part in todo:
        start = time.perf_counter()
        PARTS[part]()
        print(f"[{part}: {time.perf_counter() - start:.0f} s]", flush=True)
