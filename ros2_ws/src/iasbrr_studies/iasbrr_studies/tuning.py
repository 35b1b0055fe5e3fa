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
One gain-tuning procedure, applied with the same budget to every controller (ROS-free).

The comparison is only fair if no controller gets more tuning effort than another. Every
controller of `laws.CONTROLLERS` is tuned on itself, estimator and options on, by the same
seeded search over its law's gains (``TUNABLE``, less any gain the controller's own settings
fix, e.g. the residual-sized ``k5`` of ``orfbls_ihsmc_ff``; estimator sizes and learning rates
stay the controller's):

* objective: the mean of ``log(index)`` over the four Table I indexes and the tuning tasks,
  i.e. the log of their geometric mean, so that every cell weighs the same whatever its scale;
  a fall or a non-finite index counts as ``inf``; gains the scenario loader refuses (a vanishing
  IHSMC denominator) are redrawn and cost no evaluation;
* robustness gate (``GATE``): the gains must also pass these robustness cases
  (`robustness.passes`: nobody falls, the final formation error is below
  `robustness.FORMATION_THRESHOLD_M`), else ``inf``: the 12-robot team on p2p (without it the
  search found gains that win the 3-robot tasks and topple deeper trees within 2 s) and sensor
  noise on every task (`cases.NOISE`: without it, gains that live on noise-free differences of
  neighbour velocities); and on the generated cases `DRAWN_GATE`, drawn by the held-out
  generator (`heldout.draw_case`) from its gate seed ``heldout.GATE_SEED``, never the held-out
  family's, nobody may fall where the same controller with the case's shipped gains keeps
  every robot up (`shipped_survivors`): tuned gains no worse than the shipped ones on teams of
  every kind (without it, tuned gains kept the 3-robot tasks and the 12-robot binary tree but
  toppled chains, trees and rings that the shipped gains keep up; docs/studies.md, "The
  tuning gate and the held-out family");
* search: evaluation 0 is the shipped gains; evaluation i > 0 draws every gain log-normally
  around the best set so far with a spread that shrinks geometrically from a factor
  ``SPREAD_START`` to ``SPREAD_END`` over the budget (a (1+1) evolution strategy in log-space);
* budget: the same number of evaluations for every controller: ``rounds`` rounds of
  ``DEFAULT_BUDGET``, each round restarting the spread schedule around the best so far (a
  restart strategy: one round from the shipped gains stalls in a local optimum);
* a changed gate: a round resumed from tuned files whose recorded gate is not today's first
  scores the shipped gains and the resumed gains under today's gate (two evaluations of the
  round's budget) and draws around the better, so that no score of an older gate survives.

The result is a YAML file per controller (``tuned/<controller>.yaml``): the gains section the
scenario loader merges into ``controller``, plus the search record.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from iasbrr_bringup.metrics import NAMES as INDEXES
from iasbrr_bringup.scenario import ScenarioError, load_scenario

from iasbrr_control.laws import CONTROLLERS

from .cases import TASKS, build_case, tuned_space
from .engine import Engine
from .heldout import GATE_SEED, case_scenario, draw_case
from .robustness import passes, report_of

__all__ = ["DEFAULT_BUDGET", "GATE", "DRAWN_DRAWS", "DRAWN_GATE", "Evaluation", "objective",
           "tune", "shipped_survivors", "gate_names", "regated", "load_record", "save_tuned",
           "pooled_starts", "records_markdown"]

DEFAULT_BUDGET = 40
GATE = (("team_12", "p2p"), ("noise", "p2p"), ("noise", "line"), ("noise", "circle"))
# the gate seed's first 30 draws and the later ones on which earlier tuned files fell where
# their shipped gains stay up (docs/studies.md, "The tuning gate and the held-out family")
DRAWN_DRAWS = (*range(30), 30, 38, 39, 41, 46, 54)
DRAWN_GATE = tuple(draw_case(GATE_SEED, k) for k in DRAWN_DRAWS)
SPREAD_START = 3.0
SPREAD_END = 1.1
MAX_REDRAWS = 100


@dataclass
class Evaluation:
    gains: dict[str, float]
    score: float
    metrics: dict[str, dict[str, float]]      # task -> index -> value (empty when refused)
    note: str = ""


def _drawn_description() -> str:
    return (f"{len(DRAWN_GATE)} drawn cases (heldout.draw_case seed {GATE_SEED}, draws "
            f"{', '.join(map(str, DRAWN_DRAWS))}): nobody falls where the shipped gains stay up")


def gate_names() -> list[str]:
    """Return today's gate as the tuned files record it (``tuning.gate``)."""
    return ([f"{case} on {task} passes" for case, task in GATE]
            + ([_drawn_description()] if DRAWN_GATE else []))


_SURVIVORS: dict[tuple[str, tuple[str, ...]], tuple] = {}


def shipped_survivors(controller: str, engine: Engine) -> tuple:
    """
    Return the cases of `DRAWN_GATE` that ``controller`` with the case's shipped gains keeps up.

    They are the drawn cases its tuned gains are held to; each controller's runs happen once
    per process.
    """
    key = (controller, tuple(case.name for case in DRAWN_GATE))
    if key not in _SURVIVORS:
        datas = [case_scenario(case, controller, "shipped").data for case in DRAWN_GATE]
        reports = engine.map(report_of, datas)
        _SURVIVORS[key] = tuple(case for case, report in zip(DRAWN_GATE, reports)
                                if not report["fell"])
    return _SURVIVORS[key]


def regated(record: dict | None) -> bool:
    """Return whether ``record`` (`load_record`) was tuned under a gate other than today's."""
    return record is not None and record["gate"] != gate_names()


def _check(controller: str) -> None:
    if controller not in CONTROLLERS:
        raise ValueError(f"unknown controller {controller!r}; choose one of "
                         f"{', '.join(CONTROLLERS)}")


def _reports(engine: Engine, datas: list[dict]):
    """Yield the reports of ``datas`` in order: as one batch, or one by one when serial."""
    if engine.serial:                       # no run after the first failure
        for data in datas:
            yield from engine.map(report_of, [data])
    else:
        yield from engine.map(report_of, datas)


def objective(controller: str, gains: dict[str, float], tasks=TASKS,
              engine: Engine | None = None) -> Evaluation:
    """
    Run the tasks in-process with these gains; the score is the mean log index.

    The tasks go to ``engine`` (None: serially in this process) as one batch, then the gate as
    another; the verdict is the one of running them in order and stopping at the first
    failure (the runs after it do not count).
    """
    engine = engine or Engine()
    section, _ = tuned_space(controller)
    datas, refused = [], ""
    for task in tasks:
        try:
            sc = load_scenario(task, {"controller": {"name": controller, section: dict(gains)}})
        except ScenarioError as exc:
            refused = str(exc)
            break
        datas.append(sc.data)
    logs, metrics = [], {}
    for task, report in zip(tasks, _reports(engine, datas)):
        m = report["metrics"]
        metrics[task] = {k: float(m[k]) for k in INDEXES}
        if report["fell"]:
            return Evaluation(dict(gains), math.inf, metrics, f"{task}: fell")
        values = [metrics[task][k] for k in INDEXES]
        if not all(math.isfinite(v) and v > 0 for v in values):
            return Evaluation(dict(gains), math.inf, metrics, f"{task}: non-finite index")
        logs.extend(math.log(v) for v in values)
    if refused:
        return Evaluation(dict(gains), math.inf, {}, refused)
    gate = [build_case(case, task, controller, {"controller": {section: dict(gains)}},
                       "shipped").data for case, task in GATE]
    for (case, task), report in zip(GATE, _reports(engine, gate)):
        verdict = passes(report)
        if verdict:
            return Evaluation(dict(gains), math.inf, metrics, f"{case} on {task}: {verdict}")
    held = shipped_survivors(controller, engine)
    drawn = [case_scenario(case, controller, "shipped",
                           {"controller": {section: dict(gains)}}).data for case in held]
    for case, report in zip(held, _reports(engine, drawn)):
        if report["fell"]:
            return Evaluation(dict(gains), math.inf, metrics,
                              f"{case.name}: fell at {report['sim_time_s']:.2f} s")
    return Evaluation(dict(gains), float(np.mean(logs)), metrics)


def _shipped_gains(controller: str, task: str) -> dict[str, float]:
    section, names = tuned_space(controller)
    obj = getattr(load_scenario(task, {"controller": {"name": controller}}).controller, section)
    return {name: float(getattr(obj, name)) for name in names}


def tune(controller: str, *, budget: int = DEFAULT_BUDGET, seed: int = 0, tasks=TASKS,
         rounds: int = 1, resume: dict | None = None, pool: tuple[dict, ...] = (),
         engine: Engine | None = None) -> list[Evaluation]:
    """
    Run the search of the module docstring for one controller; return its evaluations.

    ``rounds`` of ``budget`` evaluations each; every round restarts the spread schedule around
    the best gains so far (round r > 0 draws with the seed ``(seed, r)``). ``resume`` (the
    record of a tuned file, `load_record`) goes on from that file's best gains and rounds
    instead of starting at the shipped gains. ``pool``: more gain sets (`pooled_starts`) the
    next round may start from: each costs one evaluation of the round's budget, and the best
    of them and the resumed gains is where the round's draws begin. The runs of every
    evaluation go to ``engine`` (`objective`); the search does not depend on it. Each
    evaluation is one progress line of the engine.
    """
    _check(controller)
    if budget < 2 or rounds < 1:
        raise ValueError("budget: at least two evaluations per round, rounds: at least one")
    _, names = tuned_space(controller)
    history: list[Evaluation] = []
    if resume is None or regated(resume):
        best = None
    else:
        best = Evaluation(dict(resume["gains"]), float(resume["best_score"]), {})
    first = 0 if resume is None else int(resume["rounds"])

    started = time.perf_counter()

    def record(trial: Evaluation) -> None:
        nonlocal best
        history.append(trial)
        if best is None or trial.score < best.score:
            best = trial
        if engine is not None:
            score = (f"{trial.score:+.4f}" if math.isfinite(trial.score)
                     else f"fell/refused: {trial.note}")
            engine.say(f"{controller} {len(history):3d}/{budget} {'*' if trial is best else ' '}"
                       f" {score}  best {best.score:+.4f}  "
                       f"{time.perf_counter() - started:6.1f} s")

    if resume is None or regated(resume):
        record(objective(controller, _shipped_gains(controller, tasks[0]), tasks, engine))
    if regated(resume):
        record(objective(controller, {n: float(resume["gains"][n]) for n in names}, tasks,
                         engine))
    for gains in pool[:budget - 1]:
        record(objective(controller, {n: float(gains[n]) for n in names}, tasks, engine))
    for r in range(first, first + rounds):
        rng = np.random.default_rng(seed if r == 0 else (seed, r))
        start = 1 if r == 0 else 0
        if r == first:              # the re-scored and pooled starts were its first draws
            start = max(start, len(history))
        for j in range(start, budget):
            spread = SPREAD_START * (SPREAD_END / SPREAD_START) ** (j / (budget - 1))
            for _ in range(MAX_REDRAWS):       # gains the loader refuses cost no evaluation
                step = rng.normal(0.0, math.log(spread), len(names))
                gains = {n: best.gains[n] * math.exp(s) for n, s in zip(names, step)}
                trial = objective(controller, gains, tasks, engine)
                if trial.metrics:
                    break
            record(trial)
    return history


def load_record(controller: str, folder: Path) -> dict:
    """Return what `tune` needs to resume from ``folder/<controller>.yaml``."""
    doc = yaml.safe_load((Path(folder) / f"{controller}.yaml").read_text())
    section, _ = tuned_space(controller)
    rec = doc["tuning"]
    return {"gains": doc[section], "best_score": rec["best_score"],
            "rounds": rec.get("rounds", 1), "budget": rec["budget"],
            "shipped_score": rec["shipped_score"], "fell": rec["fell"],
            "gate": list(rec.get("gate", []))}


def pooled_starts(controller: str, folder: Path) -> tuple[dict, ...]:
    """
    Return the tuned gains in ``folder`` of the other controllers of ``controller``'s law.

    Restricted to the gains ``controller`` searches; files missing or identical are left out.
    A restart from a sibling's optimum is open to every controller alike (`tune`'s ``pool``).
    """
    _, names = tuned_space(controller)
    law = CONTROLLERS[controller].law
    own = Path(folder) / f"{controller}.yaml"
    mine = load_record(controller, folder)["gains"] if own.exists() else {}
    out = []
    for other, spec in CONTROLLERS.items():
        if other == controller or spec.law != law or not (Path(folder) / f"{other}.yaml").exists():
            continue
        rec = load_record(other, folder)
        if not math.isfinite(float(rec["best_score"])):
            continue
        gains = {n: float(rec["gains"][n]) for n in names if n in rec["gains"]}
        if len(gains) == len(names) and gains != {n: mine.get(n) for n in names} \
                and gains not in out:
            out.append(gains)
    return tuple(out)


def save_tuned(controller: str, history: list[Evaluation], folder: Path, *, seed: int,
               tasks=TASKS, rounds: int = 1, resumed: dict | None = None) -> Path:
    """
    Write ``folder/<controller>.yaml``: the best gains as its gains section, plus the record.

    ``resumed``: the record `tune` went on from (its counts add up; its best gains compete
    with their recorded score unless the gate changed, `regated`, and ``history`` re-scored
    them and the shipped gains).
    """
    _check(controller)
    fresh = resumed is None or regated(resumed)
    prior = [] if fresh else [
        Evaluation(dict(resumed["gains"]), float(resumed["best_score"]), {})]
    best = min(prior + history, key=lambda e: e.score)
    section, _ = tuned_space(controller)
    done = 0 if resumed is None else resumed["rounds"]
    doc = {
        section: {k: float(f"{v:.6g}") for k, v in best.gains.items()},
        "tuning": {"procedure": "iasbrr_studies.tuning", "tuned_on": controller,
                   "rounds": done + rounds,
                   "budget": len(history) + (0 if resumed is None else resumed["budget"]),
                   "seed": seed,
                   "tasks": list(tasks), "objective": "mean log(ISE, IAE, ITAE, ITSE) over tasks",
                   "gate": gate_names(),
                   "best_score": float(best.score),
                   "shipped_score": float(history[0].score if fresh
                                          else resumed["shipped_score"]),
                   "fell": sum(1 for e in history if not math.isfinite(e.score))
                   + (0 if resumed is None else resumed["fell"])},
    }
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{controller}.yaml"
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def records_markdown(folder: Path, names) -> str:
    """
    Return a Markdown table of the tuned files of ``names`` in ``folder``: search record, gains.

    Scores are the objective (mean log index; lower is better, ``inf``: nothing passed).
    """
    lines = ["| controller | evaluations (rounds) | shipped score | tuned score | fell or "
             "refused | tuned gains |", "|---|---|---|---|---|---|"]
    for name in names:
        path = Path(folder) / f"{name}.yaml"
        if not path.exists():
            lines.append(f"| {name} | not tuned | | | | |")
            continue
        rec = load_record(name, folder)
        gains = ", ".join(f"{k} {v:.4g}" for k, v in rec["gains"].items())
        lines.append(f"| {name} | {rec['budget']} ({rec['rounds']}) | "
                     f"{rec['shipped_score']:+.3f} | {rec['best_score']:+.3f} | {rec['fell']} | "
                     f"{gains} |")
    lines += ["", "Score: the tuning objective, mean log(ISE, IAE, ITAE, ITSE) over "
              f"{', '.join(TASKS)} (lower is better; inf: the gains fail a task or the gate: "
              + "; ".join(gate_names())
              + ")."]
    return "\n".join(lines) + "\n"
