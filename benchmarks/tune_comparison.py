"""The fair comparison of docs/tune.md: FTSMC (explicit and implicit) and Boukattaya et al.,
each tuned to the same spec with the same budget, on the shipped ``paper_example2_tune``.

Each law gets an ``ftsmc-pin tune`` study of ``--trials`` trials in ``OUT/<controller>``
(resumable: rerun the same command to finish it), then this script draws the three fronts on
one figure and prints the table of the chosen gains and their verification.

    python benchmarks/tune_comparison.py --trials 100 --workers 2 --out runs/tune-compare
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from types import SimpleNamespace

from ftsmc_pin.tune.command import run_tune_cli
from ftsmc_pin.tune.outputs import SUMMARY_NAME, _save, pareto_figure
from ftsmc_pin.tune.study import choose, open_study, read_setup

SCENARIO = "paper_example2_tune"
LAWS = ("ftsmc", "ftsmc_implicit", "boukattaya")


def main() -> None:
    """Run (or finish) the three studies, then write the figure and print the tables."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="runs/tune-compare")
    ap.add_argument("--figure", default="docs/figures/tune_pareto_example2.png")
    ap.add_argument("--laws", nargs="*", default=list(LAWS))
    args = ap.parse_args()
    out = Path(args.out)
    times = {}
    for law in args.laws:
        start = time.perf_counter()
        cli = SimpleNamespace(scenario=SCENARIO, controller=law, trials=args.trials,
                              workers=args.workers, scheduler=None, out=str(out / law),
                              quiet=True)  # fmt: skip
        run_tune_cli(cli)
        times[law] = time.perf_counter() - start
    studies = []
    for law in args.laws:
        setup = read_setup(SCENARIO, law)
        study = open_study(setup, out / law).record
        chosen, _ = choose(study, setup.spec)
        studies.append((law, study, chosen))
    labels = ["worst max |τ| over 16 draws [N·m]", "worst chattering over 16 draws [N·m/s]"]
    title = "Example 2 tuned to settle ≤ 1.5 s, max |τ| ≤ 200 N·m (16 draws)"
    fig = pareto_figure(studies, labels, title)
    _save(fig, Path(args.figure))
    print(f"figure: {args.figure}")
    for law in args.laws:
        s = json.loads((out / law / SUMMARY_NAME).read_text())
        v = s["verification"]
        c = s["chosen"]
        t0 = s["trial0"]
        print(f"\n## {law}: {s['trials']} trials, {s['feasible_trials']} meet the spec, "
              f"{times.get(law, 0):.0f} s here")  # fmt: skip
        print(f"trial 0 (scenario's gains): scores {t0['values']}, feasible {t0['feasible']}")
        print(f"chosen trial {c['number']}: scores {c['values']}, margins {c['margins']}")
        print("gains: " + ", ".join(f"{k} = {g:.4g}" if isinstance(g, float) else f"{k} = {g}"
                                    for k, g in c["gains"].items()))  # fmt: skip
        print(
            f"verification ({v['draws']} fresh draws, seed {v['seed']}): feasible "
            f"{v['feasible']}, margins {v['margins']}"
        )
        for name, q in v["quantiles"].items():
            print(f"  {name}: {q}")
        print(
            f"  worst settling {v['worst_settling_time_s']} s, proven bound {v['proven_bound_s']} s"
        )


if __name__ == "__main__":
    main()
