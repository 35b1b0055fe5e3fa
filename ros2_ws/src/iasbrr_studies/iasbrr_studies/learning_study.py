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
The learning study: when does the ORFBLs term help, and why (ROS-free).

Grid (`GRID`): learning-rate scale x switching-gain scale x uncertainty x task, for the ORFBLs
law (``orfbls_ihsmc``) against the same gains without estimator (``ihsmc``, which does not
depend on the learning rate, so it runs once per switching-gain scale).

* base settings: the ``<task>_learning`` scenarios (normalised inputs, an initialisation that
  gives every parameter group a gradient, a bounded adaptation signal, the lean reference with
  lean-based neighbour accelerations, bounded surfaces and a switching gain that starts at the
  paper's 5.5; docs/design.md). ``rate_scale`` multiplies the learning rates of W_o, W_sub,
  W_out, beta and alpha relative to the paper's 0.05 (the learning scenarios use x1000); the
  rule centres and widths keep 0.05. ``k5_scale`` multiplies the paper's k5 = 5.5 to give the
  gain the schedule shrinks to (the learning scenarios use x0.001).
* the paper's literal settings (``setup: paper``: shipped scenario, rates 0.05, k5 = 5.5,
  theta* = 0) run once per task and uncertainty as the reference row.
* uncertainties (`UNCERTAINTIES`): shipped (body mass +15 %, ball +5 %, COM +8 %, inertia
  +10 %, friction, gyro); body mass +50 %; friction x5; a slope (a constant -0.5 N m on every
  ball, x plane); a constant +1 N m on every body (x plane); all of them together.

Each case reports ITAE, chattering, ``r2_mean`` of the estimate (``nan`` without one) and
whether a robot fell; `summarise_cases` turns them into ratios against the estimator-free run.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from iasbrr_bringup.inprocess import simulate, summary
from .cases import FIGURE_DPI, FRICTION_KEYS, TASKS, merge, scenario_data
from .engine import Engine
from iasbrr_bringup.scenario import parse_scenario

__all__ = ["GRID", "UNCERTAINTIES", "CASE_KEYS", "study_cases", "run_case", "run_study",
           "plot_heatmaps", "table_markdown"]

RATE_SCALES = (1.0, 100.0, 1000.0)
K5_SCALES = (1.0, 0.1, 0.001)
PAPER_RATE = 0.05
PAPER_K5 = 5.5
LEARNED_GROUPS = ("W_o", "W_sub", "W_out", "beta", "alpha")
CASE_KEYS = ("task", "controller", "setup", "rate_scale", "k5_scale", "uncertainty", "ITAE",
             "chattering", "r2", "fell")


def _friction_x5(data: dict) -> dict:
    fr = data["plant"]["uncertainty"].get("friction", {})
    return {"plant": {"uncertainty": {"friction": {**fr, **{k: 5.0 * fr.get(k, 0.0)
                                                            for k in FRICTION_KEYS}}}}}


def _constant_torque(target: str, torque: float) -> Callable[[dict], dict]:
    def patch(data: dict) -> dict:
        pulses = [{"robot": r["name"], "plane": "x", "target": target, "start": 0.0,
                   "duration": float(data["duration"]) + 1.0, "torque": torque}
                  for r in data["robots"]]
        return {"plant": {"uncertainty": {"disturbances": pulses}}}
    return patch


def _all(data: dict) -> dict:
    out: dict = {}
    for name in ("mass_+50", "friction_x5"):
        out = merge(out, UNCERTAINTIES[name](data))
    slope = _constant_torque("ball", -0.5)(data)["plant"]["uncertainty"]["disturbances"]
    body = _constant_torque("body", 1.0)(data)["plant"]["uncertainty"]["disturbances"]
    return merge(out, {"plant": {"uncertainty": {"disturbances": slope + body}}})


UNCERTAINTIES: dict[str, Callable[[dict], dict]] = {
    "shipped": lambda data: {},
    "mass_+50": lambda data: {"plant": {"uncertainty": {"body_mass": 0.5}}},
    "friction_x5": _friction_x5,
    "slope": _constant_torque("ball", -0.5),
    "body_torque": _constant_torque("body", 1.0),
    "all": _all,
}


@dataclass(frozen=True)
class Case:
    task: str
    controller: str          # orfbls_ihsmc or ihsmc
    setup: str               # "learning" (the *_learning scenario) or "paper" (shipped)
    rate_scale: float
    k5_scale: float
    uncertainty: str
    plant: str = "planar"    # the plant backend (`iasbrr_sim.backend.PLANT_MODELS`)


GRID = {"tasks": TASKS, "rate_scale": RATE_SCALES, "k5_scale": K5_SCALES,
        "uncertainty": tuple(UNCERTAINTIES)}


def study_cases(tasks=TASKS, rate_scales=RATE_SCALES, k5_scales=K5_SCALES,
                uncertainties=tuple(UNCERTAINTIES), plant: str = "planar") -> list[Case]:
    cases = []
    for task, unc in itertools.product(tasks, uncertainties):
        cases += [Case(task, c, "paper", 1.0, 1.0, unc, plant)
                  for c in ("orfbls_ihsmc", "ihsmc")]
        for k5 in k5_scales:
            cases.append(Case(task, "ihsmc", "learning", math.nan, k5, unc, plant))
            cases += [Case(task, "orfbls_ihsmc", "learning", r, k5, unc, plant)
                      for r in rate_scales]
    return cases


def case_scenario(case: Case, duration: float | None = None):
    """Return the scenario of a case: its base scenario deep-merged with the case's patches."""
    base = case.task if case.setup == "paper" else f"{case.task}_learning"
    data = scenario_data(base)
    data = merge(data, UNCERTAINTIES[case.uncertainty](data))
    patch: dict = {"controller": {"name": case.controller}, "plant": {"model": case.plant}}
    if case.setup == "learning":
        rate = PAPER_RATE * case.rate_scale if math.isfinite(case.rate_scale) else PAPER_RATE
        patch["controller"]["gains"] = {"k5": PAPER_K5 * case.k5_scale}
        patch["controller"]["orfbls"] = {"learning_rates": {g: rate for g in LEARNED_GROUPS}}
    data = merge(data, patch)
    if duration is not None:
        data["duration"] = duration
    return parse_scenario(data, name=f"{base}")


def run_case(case: Case, duration: float | None = None) -> dict:
    report = summary(simulate(case_scenario(case, duration)))
    est = report["estimation"]
    return {"task": case.task, "controller": case.controller, "setup": case.setup,
            "rate_scale": case.rate_scale, "k5_scale": case.k5_scale,
            "uncertainty": case.uncertainty, "plant_model": case.plant,
            "ITAE": report["metrics"]["ITAE"],
            "chattering": report["metrics"]["chattering"],
            "r2": est["r2_mean"] if case.controller != "ihsmc" else math.nan,
            "nrmse": float(np.mean([r[p]["nrmse"] for r in est["robots"] for p in "xy"])),
            "fell": bool(report["fell"])}


def _describe(case: Case, row: dict) -> str:
    return (f"{row['task']} {row['uncertainty']} {row['setup']} {row['controller']} "
            f"rate x{row['rate_scale']:g} k5 x{row['k5_scale']:g}: ITAE {row['ITAE']:.3f}, "
            f"chattering {row['chattering']:.1f}, R2 {row['r2']:.3f}"
            + (", FELL" if row["fell"] else ""))


def run_study(cases: list[Case], duration: float | None = None,
              engine: Engine | None = None) -> list[dict]:
    """
    Every case in-process on ``engine`` (None: serially here), rows in the order given.

    A case's cache key is the case and its resolved scenario data.
    """
    engine = engine or Engine()
    return engine.map(functools.partial(run_case, duration=duration), cases,
                      key=lambda c: {"case": dataclasses.asdict(c),
                                     "scenario": case_scenario(c, duration).data},
                      describe=_describe)


def _baseline(rows: list[dict], row: dict) -> dict | None:
    """Return the estimator-free run with the same task, setup, k5 and uncertainty."""
    for r in rows:
        if (r["controller"] == "ihsmc" and r["task"] == row["task"] and r["setup"] == row["setup"]
                and r["k5_scale"] == row["k5_scale"] and r["uncertainty"] == row["uncertainty"]):
            return r
    return None


def with_ratios(rows: list[dict]) -> list[dict]:
    """Return the ORFBLs rows, with ``itae_ratio`` and ``chattering_ratio`` to their baseline."""
    out = []
    for r in rows:
        if r["controller"] != "orfbls_ihsmc":
            continue
        b = _baseline(rows, r)
        out.append({**r, "itae_ratio": r["ITAE"] / b["ITAE"] if b else math.nan,
                    "chattering_ratio": r["chattering"] / b["chattering"] if b else math.nan,
                    "baseline_fell": bool(b["fell"]) if b else False})
    return out


def plot_heatmaps(rows: list[dict], out_dir) -> list:
    """
    Plot one PNG per quantity (ITAE ratio, chattering ratio, R^2, falls).

    A panel per task and uncertainty, k5 scale x rate scale, for the learning setup.
    """
    from pathlib import Path

    from matplotlib.figure import Figure
    ratios = [r for r in with_ratios(rows) if r["setup"] == "learning"]
    tasks = list(dict.fromkeys(r["task"] for r in ratios))
    uncs = list(dict.fromkeys(r["uncertainty"] for r in ratios))
    rates = sorted({r["rate_scale"] for r in ratios})
    k5s = sorted({r["k5_scale"] for r in ratios}, reverse=True)
    specs = (("itae_ratio", "ITAE / ITAE without estimator", "RdYlGn_r", (0.0, 2.0)),
             ("chattering_ratio", "chattering / chattering without estimator", "RdYlGn_r",
              (0.0, 2.0)),
             ("r2", "R² of ξ̂ against ξ (team mean)", "RdYlGn", (-1.0, 1.0)),
             ("fell", "a robot fell (1) with the estimator", "Reds", (0.0, 1.0)))
    files = []
    for key, title, cmap, (lo, hi) in specs:
        fig = Figure(figsize=(3.4 * len(tasks) + 1.2, 2.3 * len(uncs) + 0.8),
                     layout="constrained")
        axes = fig.subplots(len(uncs), len(tasks), squeeze=False)
        im = None
        for (i, unc), (j, task) in itertools.product(enumerate(uncs), enumerate(tasks)):
            ax = axes[i, j]
            grid = np.full((len(k5s), len(rates)), np.nan)
            for r in ratios:
                if r["task"] == task and r["uncertainty"] == unc:
                    grid[k5s.index(r["k5_scale"]), rates.index(r["rate_scale"])] = float(r[key])
            im = ax.imshow(np.clip(grid, lo, hi), cmap=cmap, vmin=lo, vmax=hi, aspect="auto")
            for a, b in itertools.product(range(len(k5s)), range(len(rates))):
                v = grid[a, b]
                ax.text(b, a, "–" if not np.isfinite(v) else (f"{v:.0f}" if key == "fell"
                                                              else f"{v:.2f}"),
                        ha="center", va="center", fontsize=8)
            ax.set_xticks(range(len(rates)), [f"×{r:g}" for r in rates], fontsize=7)
            ax.set_yticks(range(len(k5s)), [f"×{k:g}" for k in k5s], fontsize=7)
            if i == 0:
                ax.set_title(task)
            if j == 0:
                ax.set_ylabel(f"{unc}\nk5 scale", fontsize=8)
            if i == len(uncs) - 1:
                ax.set_xlabel("learning-rate scale", fontsize=8)
        fig.colorbar(im, ax=axes, shrink=0.6)
        fig.suptitle(f"learning study: {title}")
        path = Path(out_dir) / f"learning_{key}.png"
        fig.savefig(path, dpi=FIGURE_DPI)
        files.append(path)
    return files


def table_markdown(rows: list[dict], rate_scale: float, k5_scale: float) -> str:
    """
    Return the Markdown table of the study, a row per task and uncertainty.

    A row holds the paper's settings and the learning setup at one grid point, each against its
    estimator-free run.
    """
    ratios = with_ratios(rows)
    lines = ["| task | uncertainty | paper: ITAE ihsmc → orfbls (ratio) | R² | "
             f"learning (rates ×{rate_scale:g}, k5 ×{k5_scale:g}): ITAE ihsmc → orfbls "
             "(ratio) | chattering ihsmc → orfbls | R² | nrmse | fell |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in ratios:
        if r["setup"] != "learning" or r["rate_scale"] != rate_scale or r["k5_scale"] != k5_scale:
            continue
        p = next(x for x in ratios if x["setup"] == "paper" and x["task"] == r["task"]
                 and x["uncertainty"] == r["uncertainty"])
        pb, b = _baseline(rows, p), _baseline(rows, r)
        fell = "yes" if r["fell"] else ("baseline" if b["fell"] else "no")
        lines.append(
            f"| {r['task']} | {r['uncertainty']} | {pb['ITAE']:.2f} → {p['ITAE']:.2f} "
            f"({p['itae_ratio']:.3f}) | {p['r2']:.2f} | {b['ITAE']:.2f} → {r['ITAE']:.2f} "
            f"({r['itae_ratio']:.3f}) | {b['chattering']:.1f} → {r['chattering']:.1f} | "
            f"{r['r2']:.3f} | {r['nrmse']:.3f} | {fell} |")
    return "\n".join(lines) + "\n"
