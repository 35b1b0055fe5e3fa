# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
One gain-tuning procedure, applied with the same budget to every control law (ROS-free).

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

from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.metrics import NAMES as INDEXES
from iasbrr_bringup.scenario import ScenarioError, load_scenario

from iasbrr_control.laws import CONTROLLERS

from .cases import TASKS, TUNABLE, build_case

__all__ = ["TUNED_ON", "DEFAULT_BUDGET", "Evaluation",
           "objective", "tune", "save_tuned"]

TUNED_ON = {"ihsmc": "ihsmc", "bsmc": "bsmc"}       # law -> the controller the search runs
DEFAULT_BUDGET = 40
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


def objective(controller: str, gains: dict[str, float], tasks=TASKS) -> Evaluation:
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


def tune(law: str, *, budget: int = DEFAULT_BUDGET, seed: int = 0, tasks=TASKS,
         progress: Callable[[int, Evaluation, Evaluation], None] | None = None
         ) -> list[Evaluation]:
    """Run the search of the module docstring for one law; return every evaluation in order."""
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


def save_tuned(law: str, history: list[Evaluation], folder: Path, *, seed: int,
               tasks=TASKS) -> Path:
    """``folder/<law>.yaml``: the best gains as the law's gains section, plus the record."""
    _check_law(law)
    best = min(history, key=lambda e: e.score)
    section, _ = TUNABLE[law]
    doc = {
        section: {k: float(f"{v:.6g}") for k, v in best.gains.items()},
        "tuning": {"procedure": "iasbrr_studies.tuning", "tuned_on": TUNED_ON[law],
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
