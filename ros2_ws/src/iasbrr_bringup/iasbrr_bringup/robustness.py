"""Robustness study of every controller, ROS-free: plant variations, disturbances, noise, the
paper's gain-sign rule and larger teams.

Each case patches a shipped scenario's data (deep merge) and goes through the strict loader
(`scenario.parse_scenario`), so only keys the loader knows are used:

* ``plant.uncertainty.body_mass`` (relative), ``friction.{b_m, b_k, b_b, c_m, c_k}``,
  ``gyro_momentum``, ``disturbances`` (torque pulses on ball or body), ``plant.sensor_noise``;
* ``controller.gains.sign_policy: switching`` (the paper's literal rule; IHSMC laws only, the
  other controllers get n/a);
* ``robots`` / ``formation: {shape: triangle}`` (the loader's triangular lattice for any n) /
  ``graph`` (a binary spanning tree rooted at the pinned robot_1) for teams of 6 and 12.

A run passes when no robot falls (every ``|theta| < fall_limit`` for the whole run) and the
final formation error (largest distance between a robot and its formation target) is below
`FORMATION_THRESHOLD_M`.
"""

from __future__ import annotations

import copy
import csv
import io
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable

import numpy as np
import yaml

from .compare import TASKS, controllers
from .metrics import METRICS_DEFINITION, NAMES as INDEXES
from .reference import simulate, summary
from .scenario import CONTROLLERS, Scenario, ScenarioError, parse_scenario, scenario_dir
from .tuning import controller_overrides

__all__ = ["FORMATION_THRESHOLD_M", "CASES", "Case", "case_names", "uses_ihsmc_gains",
           "team_data", "binary_tree_edges", "build_case", "study", "rows_markdown",
           "rows_csv", "ROW_KEYS"]

FORMATION_THRESHOLD_M = 0.05     # the shipped circle keeps ~3 cm by design (docs/design.md)
FRICTION_KEYS = ("b_m", "b_k", "b_b", "c_m", "c_k")
ROW_KEYS = ("case", "task", "controller", "applicable", "fell", "fall_time_s", "upright",
            "in_formation", "passed", "max_abs_tilt_rad", "final_formation_error_m", *INDEXES)


def _merge(base: dict, patch: dict) -> dict:
    out = dict(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


def scenario_data(task: str) -> dict:
    """The plain data of a shipped scenario (what the loader parses)."""
    return yaml.safe_load((scenario_dir() / f"{task}.yaml").read_text())


def uses_ihsmc_gains(controller: str) -> bool:
    """True for controllers built on the IHSMC law (the ones ``sign_policy`` applies to)."""
    return CONTROLLERS[controller].law == "ihsmc"


def binary_tree_edges(names: list[str]) -> list[list[str]]:
    """``[source, target]`` edges of a balanced binary spanning tree: robot k (0-based, k > 0)
    receives from robot (k - 1) // 2; robot 0 is the one pinned to the leader. Depth
    ``floor(log2 n)``, every robot has one in-neighbour (s_ii = 1)."""
    return [[names[(k - 1) // 2], names[k]] for k in range(1, len(names))]


def team_data(data: dict, n: int, side: float = 1.0, spread: float = 0.2) -> dict:
    """``data`` with ``n`` robots on the loader's triangular lattice (spacing ``side``), each
    starting ``spread`` m from its formation target in a fixed direction (golden-angle spiral),
    with small tilts, and a binary spanning-tree graph pinned at robot_1."""
    from formation_leader.trajectory import trajectory_from_dict, triangle_offsets
    names = [f"robot_{k + 1}" for k in range(n)]
    offsets = triangle_offsets(n, side=side)
    start = trajectory_from_dict(data["trajectory"]).sample(np.zeros(1))[0][0]
    robots = []
    for k, name in enumerate(names):
        ang = 2.399963 * k + 0.7
        pos = start + offsets[k] + spread * np.array([math.cos(ang), math.sin(ang)])
        tilt = [0.015 * math.cos(1.3 * k + 0.4), 0.015 * math.sin(1.3 * k + 0.4)]
        robots.append({"name": name, "initial": {"position": [float(pos[0]), float(pos[1])],
                                                 "tilt": tilt}})
    out = dict(data)
    out["robots"] = robots
    out["formation"] = {"shape": "triangle", "side": side, "heading": 0.0}
    out["graph"] = {"edges": binary_tree_edges(names), "pinned": [names[0]]}
    return out


def _friction_x3(data: dict) -> dict:
    fr = data["plant"]["uncertainty"].get("friction", {})
    return {"plant": {"uncertainty": {"friction": {**fr, **{k: 3.0 * fr.get(k, 0.0)
                                                             for k in FRICTION_KEYS}}}}}


PULSES = [   # [N m] on body or ball, in the middle of every task (all last >= 20 s); for scale:
    # the ihsmc robots fall at about 30 N m on the body / 15 N m on the ball for 0.2 s
    {"robot": "robot_1", "plane": "x", "target": "body", "start": 4.0, "duration": 0.2,
     "torque": 10.0},
    {"robot": "robot_2", "plane": "y", "target": "body", "start": 7.0, "duration": 0.2,
     "torque": -10.0},
    {"robot": "robot_3", "plane": "x", "target": "ball", "start": 10.0, "duration": 0.2,
     "torque": 8.0},
]
NOISE = {"x": 0.001, "theta": 0.001, "v": 0.005, "omega": 0.005}   # std [m, rad, m/s, rad/s]


@dataclass(frozen=True)
class Case:
    name: str
    description: str
    patch: Callable[[dict], dict]        # scenario data -> patch to deep-merge
    ihsmc_only: bool = False


def _unc(**kw: Any) -> Callable[[dict], dict]:
    return lambda data: {"plant": {"uncertainty": kw}}


CASES = (
    Case("nominal", "shipped uncertainties (body mass +15 %, ball +5 %, COM +8 %, inertia "
         "+10 %, friction, gyro 0.3 N m s), 3 robots", lambda data: {}),
    Case("mass_+30", "body mass +30 % (nominal model unchanged)", _unc(body_mass=0.30)),
    Case("mass_-30", "body mass -30 %", _unc(body_mass=-0.30)),
    Case("friction_x3", "every viscous and Coulomb friction coefficient x3", _friction_x3),
    Case("gyro_off", "gyro flywheel off (h = 0: the planes decouple)", _unc(gyro_momentum=0.0)),
    Case("gyro_x3", "gyro flywheel h = 0.9 N m s (3x the shipped coupling)",
         _unc(gyro_momentum=0.9)),
    Case("pulses", "torque pulses of 0.2 s: 10 N m on robot_1's body (x, at 4 s), -10 N m on "
         "robot_2's body (y, 7 s), 8 N m on robot_3's ball (x, 10 s)",
         _unc(disturbances=PULSES)),
    Case("noise", "sensor noise, std x 1 mm, theta 1 mrad, v 5 mm/s, omega 5 mrad/s",
         lambda data: {"plant": {"sensor_noise": dict(NOISE)}}),
    Case("noise_x2", "sensor noise twice that: x 2 mm, theta 2 mrad, v 10 mm/s, omega "
         "10 mrad/s", lambda data: {"plant": {"sensor_noise": {k: 2 * v for k, v in
                                                                NOISE.items()}}}),
    Case("sign_switching", "the paper's gain-sign rule k2 = k2_bar sgn(S1 e3), "
         "k3 = k3_bar sgn(S2 e4)", lambda data: {"controller": {"gains": {
             "sign_policy": "switching"}}}, ihsmc_only=True),
    Case("team_6", "6 robots, triangular lattice (1 m), binary spanning tree",
         lambda data: {"__team__": 6}),
    Case("team_12", "12 robots, triangular lattice (1 m), binary spanning tree",
         lambda data: {"__team__": 12}),
)


def case_names() -> tuple[str, ...]:
    return tuple(c.name for c in CASES)


def _case(name: str) -> Case:
    for c in CASES:
        if c.name == name:
            return c
    raise ScenarioError(f"--cases: unknown case {name!r}; choose from {', '.join(case_names())}")


def build_case(case: str, task: str, controller: str, overrides: dict | None = None,
               gains: str = "tuned") -> Scenario | None:
    """The scenario of ``case`` on the shipped ``task`` for ``controller`` with the ``gains``
    set (`tuning.controller_overrides`); None when the case does not apply to the controller
    (``sign_switching`` on a non-IHSMC law). ``overrides`` deep-merge last (e.g.
    ``{"duration": 2.0}``)."""
    c = _case(case)
    if c.ihsmc_only and not uses_ihsmc_gains(controller):
        return None
    data = scenario_data(task)
    patch = copy.deepcopy(c.patch(data))
    team = patch.pop("__team__", None)
    if team is not None:
        data = team_data(data, team)
    data = _merge(data, patch)
    try:
        section = controller_overrides(controller, gains)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    data = _merge(data, {"controller": section, "name": f"{task}_{case}"})
    data = _merge(data, overrides or {})
    return parse_scenario(data, name=f"{task}_{case}")


def _row(case: str, task: str, controller: str, report: dict | None,
         threshold: float) -> dict:
    if report is None:
        return {"case": case, "task": task, "controller": controller, "applicable": False,
                **{k: None for k in ROW_KEYS[4:]}}
    fell = bool(report["fell"])
    err = float(report["final_formation_error_m"])
    in_formation = (not fell) and err < threshold
    return {"case": case, "task": task, "controller": controller, "applicable": True,
            "fell": fell, "fall_time_s": report["sim_time_s"] if fell else None,
            "upright": not fell, "in_formation": in_formation,
            "passed": (not fell) and in_formation,
            "max_abs_tilt_rad": float(report["max_abs_tilt_rad"]),
            "final_formation_error_m": err,
            **{k: float(report["metrics"][k]) for k in INDEXES}}


def study(names: Iterable[str] | None = None, tasks: Iterable[str] = ("line",),
          cases: Iterable[str] | None = None, *, overrides: dict | None = None,
          threshold: float = FORMATION_THRESHOLD_M, gains: str = "tuned",
          progress: Callable[[str], None] | None = None) -> list[dict]:
    """One row per case, task and controller (`ROW_KEYS`); metrics None when n/a."""
    names = tuple(names) if names is not None else controllers()
    cases = tuple(cases) if cases is not None else case_names()
    for c in cases:
        _case(c)
    rows = []
    for task in tasks:
        if task not in TASKS:
            raise ScenarioError(f"--tasks: unknown name {task!r}; choose from {', '.join(TASKS)}")
        for case in cases:
            for name in names:
                sc = build_case(case, task, name, overrides, gains)
                report = None if sc is None else summary(simulate(sc))
                row = _row(case, task, name, report, threshold)
                rows.append(row)
                if progress:
                    state = "n/a" if sc is None else (
                        "PASS" if row["passed"] else
                        f"FAIL (fell at {row['fall_time_s']:.2f} s)" if row["fell"] else
                        f"FAIL (final error {100 * row['final_formation_error_m']:.1f} cm)")
                    progress(f"{task:<7} {case:<15} {name:<14} {state}")
    return rows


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
