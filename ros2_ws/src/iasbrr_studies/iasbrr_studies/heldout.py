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
The held-out family: generated scenarios that check gains on teams they were not tuned on.

Tuned gains are only as good as the cases they were checked on. `family` draws, from a fixed
seed (`SEED`), `N_CASES` complete scenario documents (the schema of the shipped scenarios, so
``scripts/simulate.py FILE`` runs one), and `validate` runs every controller on them with its
tuned gains, the scenario's shipped gains or the ``*_learning`` scenarios' settings.

Case ``k`` of a seed is drawn from ``numpy.random.default_rng([seed, k])`` alone (the first
cases of a family do not depend on how many are drawn). Its task, graph and formation cycle
through every combination (``TASKS[k % 3]``, ``GRAPHS[(k // 3) % 3]``,
``FORMATIONS[(k // 9) % 4]``); the rest is drawn:

* team: 4 to 12 robots (`N_ROBOTS`) named ``robot_1..robot_n``, ``robot_1`` pinned, the
  longest path from the leader at most `MAX_DEPTH` robots (so chains and rings have 4 or 5:
  from rest, with the leader setting off, the IHSMC controllers topple chains of 6 to 8 robots,
  the paper's gains already 6, so a deeper graph tests the graph's string stability, not the
  gains);
* graph: ``chain`` (leader -> robot_1 -> robot_2 -> ...), ``tree`` (robot k > 1 receives from
  one earlier robot less than `MAX_DEPTH` deep, drawn uniformly: stars, binary trees and short
  chains alike) or ``ring`` (the directed ring robot_k -> robot_k+1, robot_n -> robot_1, with
  robot_1 pinned); every
  robot's weights (neighbours and leader) sum to 1, so ``s_ii = 1`` as on the shipped trees
  (with the ring's ``s_11 = 2`` the IHSMC's denominator ``k3 s_ii b_x + b_theta`` of the
  paper's gains vanishes, and the loader refuses the case);
* formation (written as explicit offsets, centroid at the leader, turned by a drawn heading,
  spacing `SPACING`): ``line`` (abreast), ``v`` (apex robot_1, arms at 30-60 deg),
  ``wedge`` (rows of 1, 3, 5, ... robots on a square grid) or ``offsets`` (random points at
  least the spacing apart);
* trajectory: ``p2p`` to a goal 2-5 m away in any direction in 6-12 s, ``line`` at 0.15-0.45
  m/s in any direction, ``circle`` of radius 1-4 m at 0.1-0.35 m/s either way round, from
  any phase (ranges in `TRAJECTORY`);
* initial state: a start severity ``s = u**2`` (``u`` uniform in [0, 1]) per case, then each
  robot up to ``s`` x `MAX_START_OFFSET_M` from its target (distance uniform, any direction)
  and tilted up to ``s`` x `TILT_FRACTION` of the fall limit (magnitude uniform, any
  direction). The bounds are reached, and half of the cases start within a fifth of them (the
  shipped starts are 0.3 m and 0.02 rad off): the IHSMC controllers recover a four-robot tree
  from 0.3 m and 0.05 rad but not from 0.75 m and 0.1 rad, so a family at the bounds alone
  would only say that every IHSMC falls;
* uncertainty (one draw per case: the scenario schema gives the whole team one plant): body
  mass +-40 %, COM height +-15 %, every friction coefficient x0-5 of the shipped ones, gyro
  momentum x0-2 of the shipped 0.3 N m s (ranges in `UNCERTAINTY`); ball mass and body inertia
  as shipped; sensor noise (`cases.NOISE`) on in half of the cases, drawn.

Disjoint from the tuning objective and gate (`tuning`): those run the shipped p2p, line and
circle (three robots, triangle), the robustness study's 12-robot triangular lattice on p2p and
the shipped tasks with sensor noise. Every held-out case has at least four robots and an
explicit non-lattice formation (``formation.shape: offsets``), so none of them is a tuning or a
gate case; gate cases drawn from this generator (`GATE_SEED`) use another seed, so the family
stays unseen.
"""

from __future__ import annotations

import copy
import math
import statistics
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from formation_leader.graph import CommunicationGraph, chain, ring_with_pin
from formation_leader.trajectory import trajectory_from_dict
from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import Scenario, ScenarioError, parse_scenario

from .cases import (FRICTION_KEYS, GAIN_SETS as SCENARIO_GAIN_SETS, NOISE, TASKS,
                    controller_overrides, merge, scenario_data)
from .engine import EngineConfig, map_runs
from .robustness import passes

__all__ = ["SEED", "GATE_SEED", "N_CASES", "GRAPHS", "FORMATIONS", "N_ROBOTS", "MAX_DEPTH",
           "SPACING",
           "MAX_START_OFFSET_M", "TILT_FRACTION", "TRAJECTORY", "UNCERTAINTY", "GAIN_SETS",
           "HeldoutCase", "draw_case", "family", "write_family", "gain_section",
           "case_scenario", "run_case", "validate", "summarise", "result_json",
           "table_markdown"]

SEED = 4127                 # the held-out family
GATE_SEED = 9311            # gate cases drawn from the same generator (never the family's seed)
N_CASES = 60
PREFIXES = {SEED: "heldout", GATE_SEED: "gate"}    # case names: <prefix>_<k>_<what was drawn>
GRAPHS = ("chain", "tree", "ring")
FORMATIONS = ("line", "v", "wedge", "offsets")
N_ROBOTS = (4, 12)                      # inclusive
MAX_DEPTH = 5                           # robots on the longest path from the leader
SPACING = (0.8, 1.3)                    # [m] between neighbouring formation slots
MAX_START_OFFSET_M = 1.5
TILT_FRACTION = 0.5                     # largest initial tilt / fall limit
TRAJECTORY = {   # durations: long enough to settle, short enough for 1300 runs on one machine
    "p2p": {"distance": (2.0, 5.0), "T": (6.0, 12.0), "settle": 5.0},  # [m], [s], [s] after T
    "line": {"speed": (0.15, 0.45), "ramp": (2.0, 4.0), "duration": 15.0},
    "circle": {"radius": (1.0, 4.0), "speed": (0.1, 0.35), "ramp": (3.0, 5.0), "duration": 20.0},
}
UNCERTAINTY = {"body_mass": (-0.40, 0.40), "com_height": (-0.15, 0.15),
               "friction_scale": (0.0, 5.0), "gyro_scale": (0.0, 2.0), "noise_share": 0.5}
T0 = 1.0                                # [s] the leader starts moving
GAIN_SETS = SCENARIO_GAIN_SETS + ("learning",)


@dataclass(frozen=True)
class HeldoutCase:
    """One generated scenario: its name, what was drawn, and the scenario document."""

    name: str
    task: str
    graph: str
    formation: str
    n: int
    noise: bool
    severity: float         # the start's offsets and tilts as a fraction of their bounds
    data: dict

    @property
    def description(self) -> str:
        return (f"{self.task}, {self.n} robots, {self.graph} graph, {self.formation} formation, "
                f"sensor noise {'on' if self.noise else 'off'}, start severity "
                f"{self.severity:.2f}")


# --------------------------------------------------------------------------- drawing

def _rotated(points: np.ndarray, heading: float) -> np.ndarray:
    c, s = math.cos(heading), math.sin(heading)
    return points @ np.array([[c, s], [-s, c]])


def _shape(formation: str, n: int, d: float, rng: np.random.Generator) -> np.ndarray:
    """Return ``n`` formation slots of ``formation`` with spacing ``d`` (not yet centred)."""
    if formation == "line":
        return np.array([[0.0, (j - (n - 1) / 2) * d] for j in range(n)])
    if formation == "v":
        half = math.radians(rng.uniform(30.0, 60.0))
        return np.array([[-((j + 1) // 2) * d * math.cos(half),
                          (1 if j % 2 else -1) * ((j + 1) // 2) * d * math.sin(half)]
                         for j in range(n)])
    if formation == "wedge":
        slots = [(-r * d, c * d) for r in range(n) for c in sorted(range(-r, r + 1), key=abs)]
        return np.array(slots[:n], dtype=float)
    if formation == "offsets":
        radius = 0.6 * d * math.sqrt(n)
        points: list[np.ndarray] = []
        while len(points) < n:
            for _ in range(200):
                p = radius * math.sqrt(rng.uniform()) * np.array(
                    _unit(rng.uniform(-math.pi, math.pi)))
                if all(np.hypot(*(p - q)) >= d for q in points):
                    points.append(p)
                    break
            else:
                radius *= 1.1               # crowded: widen the disc and go on
        return np.array(points)
    raise ValueError(f"unknown formation {formation!r}")


def _unit(angle: float) -> tuple[float, float]:
    return math.cos(angle), math.sin(angle)


def _graph(kind: str, names: list[str], rng: np.random.Generator) -> dict:
    """Return the ``graph`` section of ``kind`` over ``names`` (robot_1 pinned)."""
    if kind == "chain":
        g = chain(names)
    elif kind == "ring":
        g = ring_with_pin(names)
    elif kind == "tree":
        depth, edges = [1], []
        for k in range(1, len(names)):
            parent = int(rng.choice([j for j in range(k) if depth[j] < MAX_DEPTH]))
            depth.append(depth[parent] + 1)
            edges.append((names[parent], names[k]))
        g = CommunicationGraph.from_edges(names, edges, [names[0]])
    else:
        raise ValueError(f"unknown graph {kind!r}")
    total = g.A.sum(axis=1) + g.b             # s_ii: every robot's weights sum to 1
    edges = [[g.names[j], g.names[i], float(g.A[i, j] / total[i])]
             for i, j in np.argwhere(g.A > 0)]
    return {"edges": edges,
            "pinned": {g.names[i]: float(g.b[i] / total[i]) for i in np.flatnonzero(g.b > 0)}}


def _trajectory(task: str, rng: np.random.Generator) -> tuple[dict, float]:
    """Return (trajectory section, duration [s]) of a drawn ``task``."""
    spec = TRAJECTORY[task]
    if task == "p2p":
        goal = rng.uniform(*spec["distance"]) * np.array(_unit(rng.uniform(-math.pi, math.pi)))
        T = rng.uniform(*spec["T"])
        return ({"type": "p2p", "start": [0.0, 0.0], "goal": goal.tolist(), "t0": T0,
                 "T": float(T)}, float(round(T0 + T + spec["settle"])))
    if task == "line":
        v = rng.uniform(*spec["speed"]) * np.array(_unit(rng.uniform(-math.pi, math.pi)))
        return ({"type": "line", "start": [0.0, 0.0], "velocity": v.tolist(), "t0": T0,
                 "ramp": float(rng.uniform(*spec["ramp"]))}, spec["duration"])
    if task == "circle":
        radius = rng.uniform(*spec["radius"])
        omega = rng.uniform(*spec["speed"]) / radius * rng.choice((-1.0, 1.0))
        phase = rng.uniform(-math.pi, math.pi)
        center = -radius * np.array(_unit(phase))          # the leader starts at the origin
        return ({"type": "circle", "center": center.tolist(), "radius": float(radius),
                 "angular_speed": float(omega), "phase0": float(phase), "t0": T0,
                 "ramp": float(rng.uniform(*spec["ramp"]))}, spec["duration"])
    raise ValueError(f"unknown task {task!r}")


def _plant(base: dict, rng: np.random.Generator) -> tuple[dict, bool]:
    """Return (plant section, noise on) of a drawn case: the shipped plant, varied."""
    plant = copy.deepcopy(base["plant"])
    unc = plant["uncertainty"]
    unc["body_mass"] = float(rng.uniform(*UNCERTAINTY["body_mass"]))
    unc["com_height"] = float(rng.uniform(*UNCERTAINTY["com_height"]))
    scale = float(rng.uniform(*UNCERTAINTY["friction_scale"]))
    unc["friction"] = {**unc["friction"], **{k: scale * unc["friction"].get(k, 0.0)
                                             for k in FRICTION_KEYS}}
    unc["gyro_momentum"] = float(rng.uniform(*UNCERTAINTY["gyro_scale"]) * unc["gyro_momentum"])
    noise = bool(rng.uniform() < UNCERTAINTY["noise_share"])
    plant["sensor_noise"] = dict(NOISE) if noise else {k: 0.0 for k in NOISE}
    return plant, noise


def draw_case(seed: int, k: int) -> HeldoutCase:
    """Return case ``k`` of the family of ``seed`` (see the module docstring)."""
    rng = np.random.default_rng([seed, k])
    task, graph, formation = TASKS[k % 3], GRAPHS[(k // 3) % 3], FORMATIONS[(k // 9) % 4]
    base = scenario_data(task)
    most = N_ROBOTS[1] if graph == "tree" else MAX_DEPTH
    n = int(rng.integers(N_ROBOTS[0], most + 1))
    names = [f"robot_{j + 1}" for j in range(n)]
    slots = _shape(formation, n, float(rng.uniform(*SPACING)), rng)
    offsets = _rotated(slots - slots.mean(axis=0), float(rng.uniform(-math.pi, math.pi)))
    trajectory, duration = _trajectory(task, rng)
    start = trajectory_from_dict(trajectory).sample(np.zeros(1))[0][0]
    severity = float(rng.uniform()) ** 2
    max_offset = severity * MAX_START_OFFSET_M
    max_tilt = severity * TILT_FRACTION * float(base["fall_limit"])
    robots = []
    for name, f in zip(names, offsets):
        pos = start + f + rng.uniform(0.0, max_offset) * np.array(
            _unit(rng.uniform(-math.pi, math.pi)))
        tilt = rng.uniform(0.0, max_tilt) * np.array(_unit(rng.uniform(-math.pi, math.pi)))
        robots.append({"name": name, "initial": {"position": pos.tolist(),
                                                 "tilt": tilt.tolist()}})
    plant, noise = _plant(base, rng)
    name = f"{PREFIXES.get(seed, f'seed{seed}')}_{k:02d}_{task}_{graph}_{formation}_{n}"
    data = {"fileversion": base["fileversion"], "name": name, "seed": k,
            "duration": duration, "control_rate": base["control_rate"],
            "plant_substeps": base["plant_substeps"], "fall_limit": base["fall_limit"],
            "robots": robots,
            "formation": {"shape": "offsets",
                          "offsets": {nm: f.tolist() for nm, f in zip(names, offsets)}},
            "graph": _graph(graph, names, rng), "trajectory": trajectory, "plant": plant,
            "controller": copy.deepcopy(base["controller"])}
    return HeldoutCase(name, task, graph, formation, n, noise, severity, data)


def family(seed: int = SEED, count: int = N_CASES) -> tuple[HeldoutCase, ...]:
    """Return the first ``count`` cases of the family of ``seed`` (default: the held-out one)."""
    return tuple(draw_case(seed, k) for k in range(count))


def write_family(cases, folder: str | Path) -> list[Path]:
    """Write each case as ``folder/<name>.yaml``, a scenario ``scripts/simulate.py`` runs."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for case in cases:
        path = folder / f"{case.name}.yaml"
        path.write_text(f"# Held-out case (iasbrr_studies.heldout): {case.description}.\n"
                        "# The controller section is the shipped scenarios'; run another one "
                        "with simulate.py --controller NAME.\n"
                        + yaml.safe_dump(case.data, sort_keys=False))
        paths.append(path)
    return paths


# --------------------------------------------------------------------------- runs

def gain_section(controller: str, gains: str, task: str) -> dict:
    """
    Return the ``controller`` section that runs ``controller`` with the ``gains`` set.

    ``tuned`` and ``shipped`` as `cases.controller_overrides` (merged into the case's own
    section); ``learning``: the whole controller section of the shipped ``<task>_learning``
    scenario (its gains, lean reference and learner settings) under ``controller``'s name.
    """
    if gains == "learning":
        return {**scenario_data(f"{task}_learning")["controller"], "name": controller}
    try:
        return controller_overrides(controller, gains)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def case_scenario(case: HeldoutCase, controller: str, gains: str = "tuned",
                  overrides: dict | None = None) -> Scenario:
    """Return the scenario of ``case`` for ``controller`` with the ``gains`` set."""
    data = copy.deepcopy(case.data)
    section = gain_section(controller, gains, case.task)
    data["controller"] = section if gains == "learning" else merge(data["controller"], section)
    return parse_scenario(merge(data, overrides or {}), name=case.name)


def run_case(args: tuple) -> dict:
    """
    Run one ``(case, controller, gains, overrides)``; return its row.

    ``{"case", "controller", "fell", "fall_time_s", "ITAE", "final_formation_error_m",
    "in_formation"}``; a case the loader refuses for these gains (e.g. a vanishing IHSMC
    denominator on the case's graph) is a row with ``"refused"`` holding the reason and the
    run counted as a fall.
    """
    case, controller, gains, overrides = args
    row = {"case": case.name, "controller": controller}
    try:
        sc = case_scenario(case, controller, gains, overrides)
    except ScenarioError as exc:
        return {**row, "fell": True, "fall_time_s": 0.0, "ITAE": math.nan,
                "final_formation_error_m": math.nan, "in_formation": False,
                "refused": str(exc)}
    report = summary(simulate(sc))
    fell = bool(report["fell"])
    return {**row, "fell": fell, "fall_time_s": float(report["sim_time_s"]) if fell else None,
            "ITAE": float(report["metrics"]["ITAE"]),
            "final_formation_error_m": float(report["final_formation_error_m"]),
            "in_formation": not passes(report)}


def run_key(args: tuple) -> dict:
    """Return what the run of ``(case, controller, gains, overrides)`` depends on: its key."""
    case, controller, gains, overrides = args
    return {"case": case.name, "document": case.data, "controller": controller, "gains": gains,
            "overrides": overrides}


def describe_row(_item, row: dict) -> str:
    """Return the progress line of one validation run."""
    state = (f"refused: {row['refused']}" if "refused" in row else
             f"FELL at {row['fall_time_s']:.2f} s" if row["fell"] else
             f"ITAE {row['ITAE']:.4g}, final error "
             f"{100 * row['final_formation_error_m']:.1f} cm")
    return f"{row['case']} {row['controller']}: {state}"


def validate(controllers, cases, gains: str = "tuned", *, overrides: dict | None = None,
             config: EngineConfig | None = None) -> list[dict]:
    """Run every controller on every case on the engine ``config``; rows case-major, in order."""
    if gains not in GAIN_SETS:
        raise ScenarioError(f"--gains: unknown gain set {gains!r}; choose from "
                            f"{', '.join(GAIN_SETS)}")
    items = [(case, name, gains, overrides) for case in cases for name in controllers]
    return map_runs(run_case, items, config=config, key=run_key, describe=describe_row)


# --------------------------------------------------------------------------- summaries

BASELINE = "ihsmc"          # the estimator-free IHSMC that `summarise` compares ITAE with


def summarise(rows: list[dict]) -> list[dict]:
    """
    Return one summary per controller, in the order of the rows.

    ``falls`` and ``in_formation`` (no fall, final formation error below
    `robustness.FORMATION_THRESHOLD_M`) count cases; ``ITAE_median`` is over the cases where
    no robot fell (None if there are none); ``ITAE_below_ihsmc`` is the share of cases where
    the controller kept its robots up with an ITAE below `BASELINE`'s on the same case and gain
    set, or `BASELINE` fell while it did not (None when `BASELINE` did not run).
    """
    names = list(dict.fromkeys(r["controller"] for r in rows))
    base = {r["case"]: r for r in rows if r["controller"] == BASELINE}
    out = []
    for name in names:
        mine = [r for r in rows if r["controller"] == name]
        upright = [r["ITAE"] for r in mine if not r["fell"]]
        below = None
        if base and name != BASELINE:
            wins = sum(1 for r in mine if r["case"] in base and not r["fell"]
                       and (base[r["case"]]["fell"] or r["ITAE"] < base[r["case"]]["ITAE"]))
            below = wins / len(mine)
        out.append({"controller": name, "cases": len(mine),
                    "falls": sum(1 for r in mine if r["fell"]),
                    "in_formation": sum(1 for r in mine if r["in_formation"]),
                    "ITAE_median": statistics.median(upright) if upright else None,
                    "ITAE_below_ihsmc": below})
    return out


def result_json(gains: str, rows: list[dict]) -> dict:
    """Return the ``--json`` object of `scripts/validate_gains.py`: gains, cases, summary."""
    return {"gains": gains, "cases": rows, "summary": summarise(rows)}


def _fmt(value, spec: str) -> str:
    return "–" if value is None else format(value, spec)


def table_markdown(results: list[dict]) -> str:
    """
    Return the "Held out" Markdown table of one or more `result_json` objects.

    A row per controller and gain set; with both ``tuned`` and ``shipped`` results, the cases
    where the tuned gains fell and the shipped gains did not (a defect of the tuning).
    """
    by_gains = {res["gains"]: res for res in results}
    lines = ["| controller | gains | cases | falls | in formation | median ITAE (upright) | "
             "ITAE below ihsmc | tuned falls, shipped up |",
             "|---|---|---|---|---|---|---|---|"]
    names = list(dict.fromkeys(s["controller"] for res in results for s in res["summary"]))
    for name in names:
        for gains, res in by_gains.items():
            s = next((x for x in res["summary"] if x["controller"] == name), None)
            if s is None:
                continue
            worse = "–"
            if gains == "tuned" and "shipped" in by_gains:
                worse = ", ".join(_defects(res["cases"], by_gains["shipped"]["cases"], name)) \
                    or "none"
            lines.append(f"| {name} | {gains} | {s['cases']} | {s['falls']} | "
                         f"{s['in_formation']} | {_fmt(s['ITAE_median'], '.4g')} | "
                         f"{_fmt(s['ITAE_below_ihsmc'], '.0%')} | {worse} |")
    return "\n".join(lines) + "\n"


def _defects(tuned: list[dict], shipped: list[dict], name: str) -> list[str]:
    """Return the cases where ``name`` fell with its tuned gains but not with the shipped ones."""
    up = {r["case"] for r in shipped if r["controller"] == name and not r["fell"]}
    return [r["case"].split("_")[1] for r in tuned
            if r["controller"] == name and r["fell"] and r["case"] in up]
