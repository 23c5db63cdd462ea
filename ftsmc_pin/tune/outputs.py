"""The outputs of a tuning: ``best.toml``, ``summary.json``, the figure, the verification.

* ``best.toml``: the scenario with the chosen gains written into the tuned controller's
  entry (its ``[tune]`` table left out; its ``[campaign]`` kept, so ``ftsmc-pin campaign``
  runs it too). ``ftsmc-pin run best.toml`` reproduces the chosen trial's nominal metrics.
* ``history.png`` (one objective: each trial's score, feasible or not, and the best so far) or
  ``pareto.png`` (several: every trial in the plane of the first two objectives, the feasible
  front joined); trial 0, the scenario's own gains, is marked.
* ``summary.json``: the spec, the chosen trial (its gains, scores, constraint margins, nominal
  metrics), the verification of its gains on fresh draws (quantiles of every metric), and the
  law's proven settling-time bound next to the worst settling time measured.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..campaign.worst import dumps_toml
from ..outputs import atomic_write, atomic_write_text, strict_json
from ..scenario.overrides import apply_overrides
from .evaluate import NOMINAL, RunOutcome, score_trial
from .study import (
    ATTR_RESULT,
    KEY_BOUND,
    KEY_MARGINS,
    KEY_NOMINAL,
    TuneSetup,
    feasible,
    trial_gains,
)

#: Resolution of the figures [dots per inch].
DPI = 120

#: Output file names.
BEST_NAME, SUMMARY_NAME = "best.toml", "summary.json"
HISTORY_NAME, PARETO_NAME = "history.png", "pareto.png"

#: Quantiles of the verification (fractions; 1.0 is the worst run).
QUANTILES = {"p50": 0.5, "p95": 0.95, "p99": 0.99, "max": 1.0}


def _absolute_source(data: dict, base: Path | None) -> dict:
    """``[system] source`` made absolute when it is a relative file path (best.toml is
    written elsewhere than the scenario)."""
    system = data.get("system")
    if base is None or not isinstance(system, dict):
        return data
    source = system.get("source")
    if isinstance(source, str) and (source.startswith(".") or Path(source).suffix):
        if not Path(source).expanduser().is_absolute():
            system["source"] = str((base / source).resolve())
    return data


def best_data(setup: TuneSetup, gains: Mapping[str, Any]) -> dict:
    """The raw scenario of ``best.toml``: the scenario with ``gains`` written in, without its
    ``[tune]`` table."""
    data = {k: v for k, v in setup.raw.items() if k != "tune"}
    data = apply_overrides(data, setup.space.assignments(gains))
    data["name"] = f"{setup.name}-tuned-{setup.controller}"
    base = setup.path.resolve().parent if setup.path is not None else None
    return _absolute_source(data, base)


def best_text(setup: TuneSetup, trial_number: int, gains: Mapping[str, Any]) -> str:
    """The text of ``best.toml``: a header saying where the gains come from, the scenario."""
    header = [
        f"# The scenario {setup.name!r} with the gains of controller {setup.controller!r} tuned",
        f"# by ftsmc-pin tune (trial {trial_number} of its study). Run it with",
        f"#   ftsmc-pin run <this file> --controller {setup.controller}",
        "",
    ]
    return "\n".join(header) + dumps_toml(best_data(setup, gains))


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def quantiles(outcomes: Sequence[RunOutcome], metrics: Sequence[str]) -> dict[str, Any]:
    """p50, p95, p99 and max of each metric over runs (None: not reached on some of the runs
    that decide it), and the fraction of runs settled and completed."""
    out: dict[str, Any] = {}
    for name in metrics:
        x = np.asarray([o.metrics[name] for o in outcomes], dtype=float)
        out[name] = {k: _finite(float(np.quantile(x, q, method="higher")))
                     for k, q in QUANTILES.items()}  # fmt: skip
    n = max(len(outcomes), 1)
    out["settled_fraction"] = sum(math.isfinite(o.metrics["settling_time_s"]) for o in outcomes) / n
    out["completed_fraction"] = sum(o.status == "completed" for o in outcomes) / n
    return out


def verification_summary(setup: TuneSetup, outcomes: Sequence[RunOutcome]) -> dict[str, Any]:
    """The verification of the chosen gains on fresh draws (nominal run excluded), with the
    spec checked on them as on the trials, and the proven bound next to the worst settling
    time."""
    draws = [o for o in outcomes if o.index != NOMINAL]
    score = score_trial(setup.spec, outcomes)
    worst = max((o.metrics["settling_time_s"] for o in draws), default=math.nan)
    bound = outcomes[0].t_bound if outcomes else None
    return {
        "seed": setup.spec.verify_seed,
        "draws": len(draws),
        "feasible": score.feasible,
        "scores": dict(zip(setup.spec.objectives, map(_finite, score.objectives), strict=True)),
        "margins": {k: _finite(v) for k, v in score.margins.items()},
        "diverged_runs": score.diverged,
        "quantiles": quantiles(draws, setup.spec.metrics + ("settling_time_s",)) if draws else {},
        "worst_settling_time_s": _finite(worst) if draws else None,
        "proven_bound_s": bound,
        "worst_within_bound": (
            None if bound is None or not draws or not math.isfinite(worst) else bool(worst <= bound)
        ),  # fmt: skip
    }


def _trial_entry(trial) -> dict[str, Any]:
    return {
        "number": trial.number,
        "values": [_finite(v) for v in trial.values],
        "gains": trial_gains(trial),
        "margins": trial.user_attrs[ATTR_RESULT].get(KEY_MARGINS),
        "feasible": feasible(trial),
        "nominal_metrics": trial.user_attrs[ATTR_RESULT].get(KEY_NOMINAL),
    }


def summary_dict(
    setup: TuneSetup,
    study,
    chosen,
    front: Sequence[Any],
    verification: Mapping[str, Any] | None,
) -> dict[str, Any]:
    """Everything ``summary.json`` holds."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    spec = setup.spec
    return {
        "scenario": setup.name,
        "controller": setup.controller,
        "spec": {
            "objectives": list(spec.objectives),
            "constraints": dict(spec.constraints),
            "no_divergence": True,
            "draws": spec.draws,
            "seed": spec.seed,
            "score": spec.score,
        },
        "search_space": [
            {
                "name": d.name,
                "low": d.low,
                "high": d.high,
                "log": d.log,
                "scenario": d.base,
                "valid": str(d.valid),
            }
            for d in setup.space.dimensions
        ],  # fmt: skip
        "frozen": list(setup.space.frozen),
        "trials": len(trials),
        "feasible_trials": sum(feasible(t) for t in trials),
        "met_spec": bool(front),
        "trial0": _trial_entry(study.trials[0]) if study.trials[0].values else None,
        "chosen": _trial_entry(chosen),
        "front": [t.number for t in front],
        "verification": verification,
        "settling_bound": settling_bound(chosen, spec, verification),
    }


def settling_bound(chosen, spec, verification: Mapping[str, Any] | None) -> dict[str, Any]:
    """The law's proven settling-time bound for the chosen gains next to the worst settling
    time measured with them: on the verification's draws, else on the trial's runs (the
    score of ``settling_time_s`` when the study scored it, else the nominal run)."""
    result = chosen.user_attrs[ATTR_RESULT]
    bound = result.get(KEY_BOUND)
    if verification and verification.get("draws"):
        worst, where = verification["worst_settling_time_s"], "verification draws"
    elif "settling_time_s" in spec.objectives:
        worst = _finite(chosen.values[spec.objectives.index("settling_time_s")])
        where = "the trial's runs (its score)"
    elif "settling_time_s" in spec.constraints:
        margin = float(result[KEY_MARGINS]["settling_time_s"])
        worst = _finite(float(spec.constraints["settling_time_s"]) - margin)
        where = "the trial's runs (its score)"
    else:
        value = result[KEY_NOMINAL]["settling_time_s"]
        worst, where = (None if value == "inf" else value), "the nominal run"
    return {
        "proven_bound_s": bound,
        "worst_settling_time_s": worst,
        "measured_on": where,
        "within_bound": None if bound is None or worst is None else bool(worst <= bound),
    }


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)

    def write(f) -> None:
        fig.savefig(f, dpi=DPI, format="png")

    return atomic_write(path, write)


def _plot_value(v: float, cap: float) -> float:
    return v if math.isfinite(v) else cap


def history_figure(study, chosen, label: str) -> Figure:
    """One objective: each trial's score (filled: met the spec), the best feasible so far,
    trial 0 and the chosen trial marked."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    fig = Figure(figsize=(7.0, 4.2), layout="constrained")
    ax = fig.add_subplot()
    finite = [t.values[0] for t in trials if math.isfinite(t.values[0])]
    cap = max(finite) * 1.1 if finite else 1.0
    ok = [t for t in trials if feasible(t)]
    bad = [t for t in trials if not feasible(t)]
    ax.scatter([t.number for t in bad], [_plot_value(t.values[0], cap) for t in bad],
               facecolors="none", edgecolors="C7", label="misses the spec")  # fmt: skip
    ax.scatter([t.number for t in ok], [t.values[0] for t in ok], color="C0",
               label="meets the spec")  # fmt: skip
    best, xs, ys = math.inf, [], []
    for t in sorted(trials, key=lambda t: t.number):
        if feasible(t):
            best = min(best, t.values[0])
        if math.isfinite(best):
            xs.append(t.number)
            ys.append(best)
    if xs:
        ax.step(xs, ys, where="post", color="C1", label="best so far")
    t0 = study.trials[0]
    if t0.values:
        ax.scatter([0], [_plot_value(t0.values[0], cap)], marker="s", s=80, facecolors="none",
                   edgecolors="C3", linewidths=2, label="trial 0 (scenario's gains)")  # fmt: skip
    ax.scatter([chosen.number], [_plot_value(chosen.values[0], cap)], marker="*", s=160,
               color="C2", label=f"chosen (trial {chosen.number})")  # fmt: skip
    ax.set_xlabel("trial")
    ax.set_ylabel(label)
    ax.set_yscale("log" if finite and min(finite) > 0 else "linear")
    ax.legend(fontsize="small")
    ax.grid(True, alpha=0.3)
    return fig


def pareto_axes(ax, study, chosen, name: str, color: str, labels: Sequence[str]) -> None:
    """Draw one study in the plane of its first two objectives: every trial (open: misses
    the spec), the feasible front joined, trial 0 and the chosen trial marked."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    ok = [t for t in trials if feasible(t) and all(map(math.isfinite, t.values[:2]))]
    bad = [t for t in trials if t not in ok and all(map(math.isfinite, t.values[:2]))]
    ax.scatter([t.values[0] for t in bad], [t.values[1] for t in bad], s=10, facecolors="none",
               edgecolors=color, alpha=0.35)  # fmt: skip
    ax.scatter([t.values[0] for t in ok], [t.values[1] for t in ok], s=14, color=color,
               alpha=0.6)  # fmt: skip
    front = sorted((t for t in study.best_trials if feasible(t)), key=lambda t: t.values[0])
    if front:
        ax.plot([t.values[0] for t in front], [t.values[1] for t in front], "-o", color=color,
                ms=4, label=f"{name}: front ({len(front)} points)")  # fmt: skip
    else:
        ax.plot([], [], "-o", color=color, label=f"{name}: no trial meets the spec")
    t0 = study.trials[0]
    if t0.values and all(map(math.isfinite, t0.values[:2])):
        ax.scatter([t0.values[0]], [t0.values[1]], marker="s", s=70, facecolors="none",
                   edgecolors=color, linewidths=2,
                   label=f"{name}: trial 0 (scenario's gains)")  # fmt: skip
    if chosen is not None and all(map(math.isfinite, chosen.values[:2])):
        ax.scatter([chosen.values[0]], [chosen.values[1]], marker="*", s=180, color=color,
                   edgecolors="black", label=f"{name}: chosen (trial {chosen.number})")  # fmt: skip
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])


def pareto_figure(
    studies: Sequence[tuple[str, Any, Any]], labels: Sequence[str], title: str = ""
) -> Figure:
    """Several studies' trials and fronts on one figure: ``(name, study, chosen)`` each."""
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    for i, (name, study, chosen) in enumerate(studies):
        pareto_axes(ax, study, chosen, name, f"C{i}", labels)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="medium")
    return fig


def write_outputs(
    setup: TuneSetup,
    study,
    out: Path,
    chosen,
    front: Sequence[Any],
    verification: Sequence[RunOutcome] | None,
) -> dict[str, Path]:
    """Write ``best.toml``, the figure and ``summary.json`` into ``out`` (atomically)."""
    paths = {
        "best": atomic_write_text(
            out / BEST_NAME, best_text(setup, chosen.number, trial_gains(chosen))
        )
    }
    objectives = setup.spec.objectives
    if len(objectives) == 1:
        paths["figure"] = _save(history_figure(study, chosen, objectives[0]), out / HISTORY_NAME)
    else:
        fig = pareto_figure([(setup.controller, study, chosen)], objectives[:2],
                            f"{setup.name}: {setup.controller}")  # fmt: skip
        paths["figure"] = _save(fig, out / PARETO_NAME)
    ver = verification_summary(setup, verification) if verification else None
    paths["summary"] = atomic_write_text(
        out / SUMMARY_NAME,
        strict_json(summary_dict(setup, study, chosen, front, ver), indent=1) + "\n",
    )
    return paths
