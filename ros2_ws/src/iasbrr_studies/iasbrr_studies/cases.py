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
What the studies share: tasks, controllers, gain sets and scenario cases (ROS-free).

The tasks, the controllers, the gain sets (shipped or tuned) and the scenario cases built from
the shipped scenarios.

The robustness cases patch a shipped scenario's data (deep merge) and go through the strict
loader (`scenario.parse_scenario`), so only keys the loader knows are used:

* ``plant.uncertainty.body_mass`` (relative), ``friction.{b_m, b_k, b_b, c_m, c_k}``,
  ``gyro_momentum``, ``disturbances`` (torque pulses on ball or body), ``plant.sensor_noise``;
* ``controller.gains.sign_policy: switching`` (the paper's literal rule; IHSMC laws only, the
  other controllers get n/a);
* ``robots`` / ``formation: {shape: triangle}`` (the loader's triangular lattice for any n) /
  ``graph`` (a binary spanning tree rooted at the pinned robot_1) for teams of 6 and 12.

Tuned gains are one YAML file per controller in this package's ``config/tuned`` (`tuning`).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np
import yaml

from formation_leader.trajectory import trajectory_from_dict, triangle_offsets
from iasbrr_bringup.scenario import (CONTROLLERS, Scenario, ScenarioError, parse_scenario,
                                     scenario_dir)

__all__ = ["TASKS", "controllers", "parse_list", "duration_overrides", "TUNABLE", "tuned_space",
           "GAIN_SETS",
           "tuned_dir", "load_tuned", "controller_overrides", "FRICTION_KEYS", "merge",
           "scenario_data", "uses_ihsmc_gains", "binary_tree_edges", "team_data", "PULSES",
           "NOISE", "Case", "CASES", "case_names", "find_case", "build_case"]


TASKS = ("p2p", "line", "circle")
FIGURE_DPI = 150       # of every saved study figure: 1200-2400 px wide


def controllers() -> tuple[str, ...]:
    """Return the controller names the scenario loader accepts, in its order."""
    return tuple(CONTROLLERS)


def parse_list(text: str | None, allowed: Iterable[str], what: str) -> tuple[str, ...]:
    """
    Split ``"a,b"`` into ``("a", "b")``, checked against ``allowed`` (None: all of them).

    An unknown name raises `ScenarioError` (one line, exit 2 in the commands).
    """
    allowed = tuple(allowed)
    if text is None:
        return allowed
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        raise ScenarioError(f"--{what}: empty list; choose from {', '.join(allowed)}")
    for name in names:
        if name not in allowed:
            raise ScenarioError(f"--{what}: unknown name {name!r}; choose from "
                                f"{', '.join(allowed)}")
    if len(set(names)) != len(names):
        raise ScenarioError(f"--{what}: a name is listed twice: {text!r}")
    return names


def plant_overrides(plant: str | None) -> dict:
    """``{"plant": {"model": m}}`` for ``--plant`` (empty when not given)."""
    return {} if plant is None else {"plant": {"model": plant}}


def duration_overrides(duration: float | None) -> dict:
    """``{"duration": s}`` for ``--duration`` (empty when not given); refuses non-positive."""
    if duration is None:
        return {}
    if not (math.isfinite(duration) and duration > 0):
        raise ScenarioError(f"--duration: must be a positive number, got {duration}")
    return {"duration": duration}


# law -> (controller section holding its gains, the gains searched)
TUNABLE = {
    "ihsmc": ("gains", ("k1", "k2", "k3", "k4", "k5")),
    "bsmc": ("bsmc", ("c1", "c2", "c3", "k4", "k5", "tilt_max", "filter_omega")),
}


def tuned_space(controller: str) -> tuple[str, tuple[str, ...]]:
    """
    Return (gains section, gains searched) of ``controller``.

    Its law's `TUNABLE` space less the gains the controller's own settings fix
    (`laws.Controller.settings`, e.g. a residual-sized ``k5``): those are part of its design.
    """
    spec = CONTROLLERS[controller]
    section, names = TUNABLE[spec.law]
    fixed = spec.settings.get(section, {})
    return section, tuple(n for n in names if n not in fixed)


GAIN_SETS = ("tuned", "shipped")


def tuned_dir() -> Path:
    """Return the folder of the shipped tuned gains (this package's config/tuned)."""
    return Path(__file__).resolve().parent.parent / "config" / "tuned"


def load_tuned(controller: str, folder: Path | None = None) -> dict | None:
    """
    Return the ``controller`` override section that gives ``controller`` its tuned gains.

    None when it has no tuned file (``<controller>.yaml``).
    """
    path = (folder or tuned_dir()) / f"{controller}.yaml"
    if not path.exists():
        return None
    section, _ = tuned_space(controller)
    return {"name": controller, section: yaml.safe_load(path.read_text())[section]}


def controller_overrides(controller: str, gains: str = "tuned") -> dict:
    """
    Return the ``controller`` section that runs ``controller`` with the ``gains`` set.

    The set is ``tuned`` (its tuned file, when there is one) or ``shipped`` (the
    scenario's gains).
    """
    if gains not in GAIN_SETS:
        raise ValueError(f"--gains: unknown gain set {gains!r}; "
                         f"choose from {', '.join(GAIN_SETS)}")
    tuned = load_tuned(controller) if gains == "tuned" else None
    return tuned or {"name": controller}


FRICTION_KEYS = ("b_m", "b_k", "b_b", "c_m", "c_k")


def merge(base: dict, patch: dict) -> dict:
    """Return ``base`` with ``patch`` deep-merged into it (dicts merge, anything else replaces)."""
    out = dict(base)
    for key, value in patch.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def scenario_data(task: str) -> dict:
    """Return the plain data of a shipped scenario (what the loader parses)."""
    return yaml.safe_load((scenario_dir() / f"{task}.yaml").read_text())


def uses_ihsmc_gains(controller: str) -> bool:
    """Return True for controllers built on the IHSMC law (the ones ``sign_policy`` applies to)."""
    return CONTROLLERS[controller].law == "ihsmc"


def binary_tree_edges(names: list[str]) -> list[list[str]]:
    """
    Return the ``[source, target]`` edges of a balanced binary spanning tree.

    Robot k (0-based, k > 0) receives from robot (k - 1) // 2; robot 0 is the one pinned to the
    leader. Depth ``floor(log2 n)``, every robot has one in-neighbour (s_ii = 1).
    """
    return [[names[(k - 1) // 2], names[k]] for k in range(1, len(names))]


def team_data(data: dict, n: int, side: float = 1.0, spread: float = 0.2) -> dict:
    """
    Return ``data`` with ``n`` robots on the loader's triangular lattice (spacing ``side``).

    Each robot starts ``spread`` m from its formation target in a fixed direction (golden-angle
    spiral), with small tilts; the graph is a binary spanning tree pinned at robot_1.
    """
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


def find_case(name: str) -> Case:
    """Return the case called ``name``; an unknown name is a `ScenarioError` listing the cases."""
    for c in CASES:
        if c.name == name:
            return c
    raise ScenarioError(f"--cases: unknown case {name!r}; choose from {', '.join(case_names())}")


def build_case(case: str, task: str, controller: str, overrides: dict | None = None,
               gains: str = "tuned") -> Scenario | None:
    """
    Return the scenario of ``case`` on the shipped ``task`` for ``controller``, or None.

    With the ``gains`` set (`controller_overrides`); None when the case does not apply to the
    controller (``sign_switching`` on a non-IHSMC law). ``overrides`` deep-merge last (e.g.
    ``{"duration": 2.0}``).
    """
    c = find_case(case)
    if c.ihsmc_only and not uses_ihsmc_gains(controller):
        return None
    data = scenario_data(task)
    patch = copy.deepcopy(c.patch(data))
    team = patch.pop("__team__", None)
    if team is not None:
        data = team_data(data, team)
    data = merge(data, patch)
    try:
        section = controller_overrides(controller, gains)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    data = merge(data, {"controller": section, "name": f"{task}_{case}"})
    data = merge(data, overrides or {})
    return parse_scenario(data, name=f"{task}_{case}")
