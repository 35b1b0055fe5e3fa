"""One gain-tuning procedure, applied with the same budget to every control law (ROS-free).

The comparison is only fair if no controller gets more tuning effort than another. Each law's
gains (``TUNABLE``; estimator sizes and learning rates stay at their shared values) are tuned by
the same seeded search, run on the law without its estimator (``ihsmc``, ``bsmc``): at the
shared learning rate the estimators change the indexes in the fourth digit or less, and every
controller of a law then uses that law's gains (``orfbls_ihsmc`` those of ``ihsmc``,
``bls_bsmc`` and ``orbls_bsmc`` those of ``bsmc``). The search:

* objective: the mean of ``log(index)`` over the four Table I indexes and the tuning tasks,
  i.e. the log of their geometric mean, so that every cell weighs the same whatever its scale;
  a fall or a non-finite index counts as ``inf``; gains the scenario loader refuses (a vanishing
  IHSMC denominator) are redrawn and cost no evaluation;
* robustness gate (``GATE``): the gains must also keep the robustness study's 12-robot team
  upright on p2p (`robustness.build_case`), else ``inf``. Without it the search finds gains that
  win the 3-robot tasks and topple deeper trees within 2 s;
* search: evaluation 0 is the shipped gains; evaluation i > 0 draws every gain log-normally
  around the best set so far with a spread that shrinks geometrically from a factor
  ``SPREAD_START`` to ``SPREAD_END`` over the budget (a (1+1) evolution strategy in log-space);
* budget: the same number of evaluations for every controller (``DEFAULT_BUDGET``).

The result is a YAML file per law (``tuned/<law>.yaml``): the gains section the scenario loader
merges into ``controller``, plus the search record.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from iasbrr_control.laws import CONTROLLERS

from .metrics import NAMES as INDEXES
from .reference import simulate, summary
from .scenario import ScenarioError, load_scenario

__all__ = ["TUNABLE", "TUNED_ON", "GAIN_SETS", "DEFAULT_BUDGET", "DEFAULT_TASKS", "Evaluation",
           "objective", "tune", "save_tuned", "load_tuned", "tuned_dir", "controller_overrides"]

# law -> (controller section holding its gains, the gains searched)
TUNABLE = {
    "ihsmc": ("gains", ("k1", "k2", "k3", "k4", "k5")),
    "bsmc": ("bsmc", ("c1", "c2", "c3", "k4", "k5", "tilt_max", "filter_omega")),
}
TUNED_ON = {"ihsmc": "ihsmc", "bsmc": "bsmc"}       # law -> the controller the search runs
GAIN_SETS = ("tuned", "shipped")
DEFAULT_BUDGET = 40
DEFAULT_TASKS = ("p2p", "line", "circle")
GATE = ("team_12", "p2p")         # (robustness case, task) the tuned gains must survive
SPREAD_START = 3.0
SPREAD_END = 1.1
MAX_REDRAWS = 100


@dataclass
class Evaluation:
    gains: dict[str, float]
    score: float
    metrics: dict[str, dict[str, float]]      # task -> index -> value (empty when refused)
    note: str = ""


def _section(controller: str) -> tuple[str, tuple[str, ...]]:
    return TUNABLE[CONTROLLERS[controller].law]


def _check_law(law: str) -> None:
    if law not in TUNABLE:
        raise ValueError(f"unknown law {law!r}; choose one of {', '.join(TUNABLE)}")


def objective(controller: str, gains: dict[str, float], tasks=DEFAULT_TASKS) -> Evaluation:
    """Run the tasks in-process with these gains; the score is the mean log index."""
    section, _ = _section(controller)
    logs, metrics = [], {}
    for task in tasks:
        try:
            sc = load_scenario(task, {"controller": {"name": controller, section: dict(gains)}})
        except ScenarioError as exc:
            return Evaluation(dict(gains), math.inf, {}, str(exc))
        result = simulate(sc)
        m = summary(result)["metrics"]
        metrics[task] = {k: float(m[k]) for k in INDEXES}
        if result.fell:
            return Evaluation(dict(gains), math.inf, metrics, f"{task}: fell")
        values = [metrics[task][k] for k in INDEXES]
        if not all(math.isfinite(v) and v > 0 for v in values):
            return Evaluation(dict(gains), math.inf, metrics, f"{task}: non-finite index")
        logs.extend(math.log(v) for v in values)
    from .robustness import build_case     # robustness builds on compare, which uses tuning
    case, task = GATE
    gate = build_case(case, task, controller, {"controller": {section: dict(gains)}}, "shipped")
    if simulate(gate).fell:
        return Evaluation(dict(gains), math.inf, metrics, f"{case} on {task}: fell")
    return Evaluation(dict(gains), float(np.mean(logs)), metrics)


def _shipped_gains(controller: str, task: str) -> dict[str, float]:
    section, names = _section(controller)
    sc = load_scenario(task, {"controller": {"name": controller}})
    obj = sc.controller.gains if section == "gains" else sc.controller.bsmc
    return {name: float(getattr(obj, name)) for name in names}


def tune(law: str, *, budget: int = DEFAULT_BUDGET, seed: int = 0, tasks=DEFAULT_TASKS,
         progress: Callable[[int, Evaluation, Evaluation], None] | None = None
         ) -> list[Evaluation]:
    """The search of the module docstring for one law; returns every evaluation in order."""
    _check_law(law)
    controller = TUNED_ON[law]
    if budget < 1:
        raise ValueError("budget: at least one evaluation")
    rng = np.random.default_rng(seed)
    _, names = _section(controller)
    best = objective(controller, _shipped_gains(controller, tasks[0]), tasks)
    history = [best]
    if progress:
        progress(0, best, best)
    for i in range(1, budget):
        spread = SPREAD_START * (SPREAD_END / SPREAD_START) ** (i / max(1, budget - 1))
        for _ in range(MAX_REDRAWS):       # gains the loader refuses cost no evaluation
            step = rng.normal(0.0, math.log(spread), len(names))
            gains = {n: best.gains[n] * math.exp(s) for n, s in zip(names, step)}
            trial = objective(controller, gains, tasks)
            if trial.metrics:
                break
        history.append(trial)
        if trial.score < best.score:
            best = trial
        if progress:
            progress(i, trial, best)
    return history


def tuned_dir() -> Path:
    from .scenario import scenario_dir
    return scenario_dir().parent / "tuned"


def save_tuned(law: str, history: list[Evaluation], folder: Path, *, seed: int,
               tasks=DEFAULT_TASKS) -> Path:
    """``folder/<law>.yaml``: the best gains as the law's gains section, plus the record."""
    _check_law(law)
    best = min(history, key=lambda e: e.score)
    section, _ = TUNABLE[law]
    doc = {
        section: {k: float(f"{v:.6g}") for k, v in best.gains.items()},
        "tuning": {"procedure": "iasbrr_bringup.tuning", "tuned_on": TUNED_ON[law],
                   "budget": len(history), "seed": seed,
                   "tasks": list(tasks), "objective": "mean log(ISE, IAE, ITAE, ITSE) over tasks",
                   "gate": f"{GATE[0]} on {GATE[1]} stays upright",
                   "best_score": float(best.score), "shipped_score": float(history[0].score),
                   "fell": sum(1 for e in history if not math.isfinite(e.score))},
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{law}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def load_tuned(controller: str, folder: Path | None = None) -> dict | None:
    """The ``controller`` override section that gives ``controller`` its law's tuned gains, or
    None when that law has no tuned file."""
    law = CONTROLLERS[controller].law
    path = (folder or tuned_dir()) / f"{law}.yaml"
    if not path.exists():
        return None
    section, _ = TUNABLE[law]
    return {"name": controller, section: yaml.safe_load(path.read_text())[section]}


def controller_overrides(controller: str, gains: str = "tuned") -> dict:
    """The ``controller`` section that runs ``controller`` with the ``gains`` set: ``tuned``
    (its law's tuned file, when there is one) or ``shipped`` (the scenario's gains)."""
    if gains not in GAIN_SETS:
        raise ValueError(f"--gains: unknown gain set {gains!r}; choose from {', '.join(GAIN_SETS)}")
    tuned = load_tuned(controller) if gains == "tuned" else None
    return tuned or {"name": controller}
