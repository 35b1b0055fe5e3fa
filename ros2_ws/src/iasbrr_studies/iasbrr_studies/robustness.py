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
Robustness study of every controller, ROS-free.

Plant variations, disturbances, noise, the paper's gain-sign rule and larger teams (the cases
are `cases.CASES`).

A run passes when no robot falls (every ``|theta| < fall_limit`` for the whole run) and the
final formation error (largest distance between a robot and its formation target) is below
`FORMATION_THRESHOLD_M`.
"""

from __future__ import annotations

import csv
import io
from typing import Iterable

from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.metrics import METRICS_DEFINITION, NAMES as INDEXES
from iasbrr_bringup.scenario import ScenarioError, parse_scenario

from .cases import CASES, TASKS, build_case, case_names, controllers, find_case
from .engine import Engine

__all__ = ["FORMATION_THRESHOLD_M", "passes", "report_of", "study", "rows_markdown", "rows_csv",
           "ROW_KEYS"]

FORMATION_THRESHOLD_M = 0.05     # the shipped circle keeps ~3 cm by design (docs/design.md)
ROW_KEYS = ("case", "task", "controller", "applicable", "fell", "fall_time_s", "upright",
            "in_formation", "passed", "max_abs_tilt_rad", "final_formation_error_m", *INDEXES)


def passes(report: dict, threshold: float = FORMATION_THRESHOLD_M) -> str:
    """Return why a run's `inprocess.summary` report fails the pass rule ("" when it passes)."""
    if report["fell"]:
        return f"fell at {report['sim_time_s']:.2f} s"
    err = float(report["final_formation_error_m"])
    if not err < threshold:
        return f"final formation error {100 * err:.1f} cm"
    return ""


def report_of(data: dict) -> dict:
    """
    Run the scenario given as resolved data (``Scenario.data``) in-process; return its report.

    The `inprocess.summary` report; the run function the studies map over an `Engine`.
    """
    return summary(simulate(parse_scenario(data, name=data["name"])))


def _row(case: str, task: str, controller: str, report: dict | None,
         threshold: float) -> dict:
    if report is None:
        return {"case": case, "task": task, "controller": controller, "applicable": False,
                **{k: None for k in ROW_KEYS[4:]}}
    fell = bool(report["fell"])
    passed = not passes(report, threshold)
    return {"case": case, "task": task, "controller": controller, "applicable": True,
            "fell": fell, "fall_time_s": report["sim_time_s"] if fell else None,
            "upright": not fell, "in_formation": passed,
            "passed": passed,
            "max_abs_tilt_rad": float(report["max_abs_tilt_rad"]),
            "final_formation_error_m": float(report["final_formation_error_m"]),
            **{k: float(report["metrics"][k]) for k in INDEXES}}


def _state(row: dict) -> str:
    return ("PASS" if row["passed"] else
            f"FAIL (fell at {row['fall_time_s']:.2f} s)" if row["fell"] else
            f"FAIL (final error {100 * row['final_formation_error_m']:.1f} cm)")


def study(names: Iterable[str] | None = None, tasks: Iterable[str] = ("line",),
          cases: Iterable[str] | None = None, *, overrides: dict | None = None,
          threshold: float = FORMATION_THRESHOLD_M, gains: str = "tuned",
          engine: Engine | None = None) -> list[dict]:
    """
    One row per case, task and controller (`ROW_KEYS`); metrics None when n/a.

    The runs go to ``engine`` (None: serially in this process).
    """
    names = tuple(names) if names is not None else controllers()
    cases = tuple(cases) if cases is not None else case_names()
    for c in cases:
        find_case(c)
    plan = []
    for task in tasks:
        if task not in TASKS:
            raise ScenarioError(f"--tasks: unknown name {task!r}; choose from {', '.join(TASKS)}")
        plan += [(case, task, name, build_case(case, task, name, overrides, gains))
                 for case in cases for name in names]

    def describe(data: dict, report: dict) -> str:
        row = _row("", "", "", report, threshold)
        return f"{data['name']:<22} {data['controller']['name']:<14} {_state(row)}"

    engine = engine or Engine()
    reports = iter(engine.map(report_of, [sc.data for *_, sc in plan if sc is not None],
                              describe=describe))
    return [_row(case, task, name, None if sc is None else next(reports), threshold)
            for case, task, name, sc in plan]


def _cell(r: dict) -> str:
    if not r["applicable"]:
        return "n/a"
    if r["fell"]:
        return f"✗ fell at {r['fall_time_s']:.2f} s"
    mark = "✓" if r["passed"] else "✗"
    return f"{mark} {100 * r['final_formation_error_m']:.2f} cm"


def rows_markdown(rows: list[dict], threshold: float = FORMATION_THRESHOLD_M) -> str:
    """Per task: a pass/fail matrix (cases x controllers) and the full table."""
    lines = [f"Pass (✓): no robot falls (|θ| stays below the fall limit, 0.5 rad) and the final "
             f"formation error is below {100 * threshold:g} cm. Cell: final formation error "
             "(largest robot distance to its formation target at the end).", ""]
    descr = {c.name: c.description for c in CASES}
    for task in dict.fromkeys(r["task"] for r in rows):
        trows = [r for r in rows if r["task"] == task]
        names = list(dict.fromkeys(r["controller"] for r in trows))
        cases = list(dict.fromkeys(r["case"] for r in trows))
        lines += [f"### {task}", "", "| case | " + " | ".join(names) + " |",
                  "|---|" + "---|" * len(names)]
        for case in cases:
            cells = [_cell(next(r for r in trows if r["case"] == case and r["controller"] == n))
                     for n in names]
            lines.append(f"| {case} | " + " | ".join(cells) + " |")
        lines += ["", "| case | controller | max \\|tilt\\| [rad] | final error [cm] | "
                  + " | ".join(INDEXES) + " |", "|---|---|---|---|" + "---|" * len(INDEXES)]
        for r in trows:
            if not r["applicable"]:
                lines.append(f"| {r['case']} | {r['controller']} | n/a | n/a | "
                             + " | ".join("n/a" for _ in INDEXES) + " |")
                continue
            fell = f" (fell {r['fall_time_s']:.2f} s)" if r["fell"] else ""
            lines.append(f"| {r['case']} | {r['controller']} | {r['max_abs_tilt_rad']:.3f}"
                         f"{fell} | {100 * r['final_formation_error_m']:.2f} | "
                         + " | ".join(f"{r[k]:.6g}" for k in INDEXES) + " |")
        lines.append("")
    lines += ["Cases:", ""] + [f"* `{c}`: {descr[c]}" for c in
                               dict.fromkeys(r["case"] for r in rows)]
    lines += ["", f"Indexes: {METRICS_DEFINITION}. A run that falls stops at the fall, so its "
              "integrals are over a shorter horizon and not comparable."]
    return "\n".join(lines) + "\n"


def rows_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(ROW_KEYS)
    for r in rows:
        writer.writerow(["" if r[k] is None else r[k] for k in ROW_KEYS])
    return buf.getvalue()
