"""Where the first run's compile time goes, per compiled function.

Runs ``ftsmc-pin run`` (default: ``--no-plots --no-html --duration 1``, the FTSMC and
Boukattaya et al. on the two-link arm) in this process with an empty numba cache (a fresh
temporary folder), timing every numba compilation, and prints for each compiled function of
the package its own CPU time (its compilation without the functions it calls, which numba
compiles first and then compiles again into it) and its total, then the process's wall and
CPU time. CPU time is the reading to trust on a shared machine: wall time grows with the load.
Everything compiles in this process (``FTSMC_PIN_COMPILE_WORKER=0``), so that every compile is
timed; a real cold start shares the work with a compile worker (docs/compile-cache.md).

    python benchmarks/compile_profile.py [-- ARGS OF ftsmc-pin run]
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path


def main(argv: list[str]) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        os.environ["FTSMC_PIN_CACHE_DIR"] = str(Path(tmp) / "cache")
        os.environ["FTSMC_PIN_COMPILE_WORKER"] = "0"  # every compile in this process, timed
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        from numba.core import dispatcher

        records: list[tuple[float, float, str]] = []
        stack: list[float] = []
        original = dispatcher.Dispatcher.compile

        def timed(self, sig):  # a compile's own time: its total minus its callees' compiles
            start = time.process_time()
            stack.append(0.0)
            try:
                return original(self, sig)
            finally:
                total = time.process_time() - start
                inner = stack.pop()
                if stack:
                    stack[-1] += total
                records.append((total - inner, total, f"{self.py_func.__module__}."
                                f"{self.py_func.__qualname__}"))  # fmt: skip

        dispatcher.Dispatcher.compile = timed
        from ftsmc_pin.cli import main as cli

        args = argv or ["--no-plots", "--no-html", "--duration", "1"]
        status = cli(["run", *args, "--out", str(Path(tmp) / "out")])
        wall, cpu = time.perf_counter() - start_wall, time.process_time() - start_cpu
        from ftsmc_pin import _jit

        count = len(_jit.compiled_here())
    per: dict[str, list[float]] = {}
    for own, total, name in records:
        entry = per.setdefault(name, [0.0, 0.0])
        entry[0] += own
        entry[1] = max(entry[1], total)
    print(f"\n{'own CPU s':>10}{'total s':>9}  compiled function")
    for name, (own, total) in sorted(per.items(), key=lambda kv: -kv[1][0]):
        if own >= 0.05:
            print(f"{own:>10.2f}{total:>9.2f}  {name}")
    print(
        f"{sum(v[0] for v in per.values()):>10.2f}           all compilations ({count} functions)"
    )
    print(f"process: wall {wall:.1f} s, CPU {cpu:.1f} s (imports included)")
    return status


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
