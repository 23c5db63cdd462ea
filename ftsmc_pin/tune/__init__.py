"""Tuning a controller's gains to a specification: an Optuna study, robust over a campaign.

A tuning scenario is a scenario with a ``[tune]`` table (the spec as constraints on metrics,
the objectives to minimize, how many campaign draws score a trial) and usually a
``[campaign]`` table (the uncertainty the gains must hold under). The search space comes from
the law's own gain records: each ``Gain`` field with its valid range and scale.

Modules: ``spec`` (the ``[tune]`` table), ``space`` (the search space and the law's
validation), ``evaluate`` (a trial's runs and its score), ``study`` (the Optuna study:
ask, run on an executor, tell), ``outputs`` (best.toml, summary.json, figures), ``command``
(the ``ftsmc-pin tune`` command).
"""

from __future__ import annotations

from .evaluate import RunOutcome, TrialScore, TrialTask, run_task, score_trial
from .space import Dimension, SearchSpace, build_space, controller_gains
from .spec import TuneSpec, metric_names, parse_tune
from .study import (
    TuneSetup,
    choose,
    evaluate_gains,
    open_study,
    read_setup,
    run_trials,
    setup_from_data,
)

__all__ = [
    "Dimension",
    "RunOutcome",
    "SearchSpace",
    "TrialScore",
    "TrialTask",
    "TuneSetup",
    "TuneSpec",
    "build_space",
    "choose",
    "controller_gains",
    "evaluate_gains",
    "metric_names",
    "open_study",
    "parse_tune",
    "read_setup",
    "run_task",
    "run_trials",
    "score_trial",
    "setup_from_data",
]
