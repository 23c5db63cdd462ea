"""What the figures and the animation add to a run: ``ftsmc-pin run`` against the same run
with ``--no-plots --no-html``, for Example 2 (the default scenario, 20 s at 1 ms) and for
tiago (``--robot tiago --duration 3``).

Each command runs in a fresh process, with the numba cache already filled (one untimed run of
each first), the two variants in turn, ``--repeats`` times each (default 2). Printed per case:
the best wall time of each variant [s], their ratio (best over best: the figure of issue 31,
which asks for at most 1.6), the median ratio of the pairs run back to back, and the CPU
time (user + system) of the best run of each. On a shared machine the wall times move with
the other jobs: read the best and the median together, and the CPU times, which move less.

    python benchmarks/bench_run.py [--repeats 3] [--case example2|tiago] [--baseline DIR]

``--baseline DIR`` measures the same ratios with the ``ftsmc_pin`` package found in DIR (an
older checkout, e.g. ``git archive <commit> ftsmc_pin | tar -x -C DIR``) first.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: The cases: name -> arguments of ``ftsmc-pin run``.
CASES = {
    "example2": [],
    "tiago": ["--robot", "tiago", "--duration", "3"],
}
#: What the figures and the animation are measured against.
BARE = ["--no-plots", "--no-html"]


def run_once(args: list[str], out: Path, package: Path | None = None) -> tuple[float, float]:
    """Wall time and CPU time (user + system, the process and its children) [s] of one
    ``ftsmc-pin run`` in a fresh process (with the ``ftsmc_pin`` of folder ``package``)."""
    command = [sys.executable, "-m", "ftsmc_pin.cli", "run", *args, "--out", str(out)]
    env = dict(os.environ)
    if package is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(package), env.get("PYTHONPATH", "")])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        cwd=out.parent,
    )  # fmt: skip
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu


def measure(name: str, repeats: int, folder: Path, package: Path | None = None) -> dict[str, float]:
    """Time both variants of case ``name``, ``repeats`` times each, in turn."""
    args = CASES[name]
    run_once(args + BARE, folder / f"{name}-warm-bare", package)  # fills the cache: not timed
    run_once(args, folder / f"{name}-warm-full", package)
    full, bare = [], []
    for i in range(repeats):
        bare.append(run_once(args + BARE, folder / f"{name}-bare-{i}", package))
        full.append(run_once(args, folder / f"{name}-full-{i}", package))
    best_full, best_bare = min(full), min(bare)
    pairs = [f[0] / b[0] for f, b in zip(full, bare, strict=True)]
    return {
        "full_s": best_full[0],
        "bare_s": best_bare[0],
        "ratio": best_full[0] / best_bare[0],
        "median_pair_ratio": statistics.median(pairs),
        "full_cpu_s": best_full[1],
        "bare_cpu_s": best_bare[1],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=2, help="runs of each variant (2)")
    parser.add_argument("--case", choices=sorted(CASES), action="append", help="default: all")
    parser.add_argument(
        "--baseline", type=Path, help="a folder holding an older ftsmc_pin to measure first"
    )
    args = parser.parse_args()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    print(f"{cores} cores, load average {load:.2f} at the start")
    versions = [("baseline", args.baseline.resolve())] if args.baseline else []
    versions.append(("this", None))
    with tempfile.TemporaryDirectory() as tmp:
        for (version, package), name in (
            (v, n) for n in (args.case or list(CASES)) for v in versions
        ):
            m = measure(name, args.repeats, Path(tmp), package)
            print(
                f"{version:8s} {name:9s} full {m['full_s']:.2f} s, --no-plots --no-html "
                f"{m['bare_s']:.2f} s: "
                f"ratio {m['ratio']:.2f} (median of pairs {m['median_pair_ratio']:.2f}); "
                f"CPU {m['full_cpu_s']:.2f} s vs {m['bare_cpu_s']:.2f} s",
                flush=True,
            )


if __name__ == "__main__":
    main()
