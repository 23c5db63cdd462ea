"""Helper of test_robustness: `ftsmc-pin run`, interrupted at random instants.

Run as ``python tests/_signal_stress.py OUT_ROOT N SEED``. The process imports ftsmc_pin and
warms the compiled loop once, times one uninterrupted run, then forks N children that each run
``ftsmc_pin.cli.main([...])`` into OUT_ROOT/<i> (as ``ftsmc-pin run`` would, with its own
stdout/stderr files) and sends each SIGINT or SIGTERM (alternately) after a random delay,
uniform over the whole run (before, during and after the writes). Prints one JSON line per
child: index, signal, delay [s], exit status.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import time
from pathlib import Path


def child_args(out: Path, plots: bool) -> list[str]:
    """The command line of every run: Example 2, 10 s, both controllers (10 000 periods each:
    long enough that the simulations take a good part of the run, so that random instants
    hit them)."""
    args = ["run", "--duration", "10.0", "--no-html", "--out", str(out)]
    return args if plots else [*args, "--no-plots"]


def run_child(out: Path, plots: bool) -> int:
    """Fork a child running the CLI into ``out``; returns its PID."""
    pid = os.fork()
    if pid == 0:  # the child: stdout/stderr to files, run, exit without cleanup of the parent
        code = 70
        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            for fd, name in ((1, "stdout"), (2, "stderr")):
                f = os.open(f"{out}.{name}", os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
                os.dup2(f, fd)
                os.close(f)
            signal.signal(signal.SIGINT, signal.default_int_handler)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            from ftsmc_pin.cli import main

            sys.argv = ["ftsmc-pin", *child_args(out, plots)]
            code = main()  # as the console script calls it
            sys.stdout.flush()
            sys.stderr.flush()
        finally:
            os._exit(code)
    return pid


def main() -> None:
    root, n, seed = Path(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
    rng = random.Random(seed)
    from ftsmc_pin.cli import main as cli_main

    cli_main(child_args(root / "warm", plots=False))  # compiles / loads the numba cache
    start = time.perf_counter()
    pid = run_child(root / "timed", plots=False)
    os.waitpid(pid, 0)
    span = time.perf_counter() - start
    for i in range(n):
        plots = i % 10 == 9  # a few runs with the figures: signals during the staged writes
        sig = signal.SIGINT if i % 2 == 0 else signal.SIGTERM
        delay = rng.uniform(0.0, 1.1 * span * (4.0 if plots else 1.0))
        pid = run_child(root / str(i), plots)
        time.sleep(delay)
        try:
            os.kill(pid, sig)
        except ProcessLookupError:
            pass
        _, status = os.waitpid(pid, 0)
        code = os.waitstatus_to_exitcode(status)
        print(json.dumps({"index": i, "signal": int(sig), "delay": delay, "code": code}))
    print(json.dumps({"span": span}))


if __name__ == "__main__":
    main()
