"""The fixed-time study: settling time over many initial states.

A sweep runs one scenario from a grid or a seeded random set of initial states, for each
controller, through any `concurrent.futures.Executor` (a process pool by default; Dask's
``Client.get_executor()`` or Ray's executor unchanged on a cluster). It keeps each run's
metrics, never its trajectories, so memory stays flat however many runs it holds.

Modules: ``states`` (initial states), ``runs`` (running and recording), ``command`` (the
``ftsmc-pin sweep`` command, its journal and outputs).
"""

from __future__ import annotations

from ..errors import SweepInterrupted
from .command import SweepSettings, run_sweep_cli
from .runs import (
    CONFIG_NAME,
    JOURNAL_NAME,
    MAX_SWEEP_RUNS,
    SweepRecord,
    check_sweep_size,
    run_sweep,
    summarize,
    write_records,
)
from .states import (
    InitialState,
    grid_initial_states,
    iter_random_initial_states,
    iter_uniform_initial_states,
    random_initial_states,
    uniform_initial_states,
)

__all__ = [
    "CONFIG_NAME",
    "InitialState",
    "JOURNAL_NAME",
    "MAX_SWEEP_RUNS",
    "SweepInterrupted",
    "SweepRecord",
    "SweepSettings",
    "check_sweep_size",
    "grid_initial_states",
    "iter_random_initial_states",
    "iter_uniform_initial_states",
    "random_initial_states",
    "run_sweep",
    "run_sweep_cli",
    "summarize",
    "uniform_initial_states",
    "write_records",
]
