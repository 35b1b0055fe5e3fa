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
A scenario as the ROS parameters of its nodes, and the params YAML file `ros2 run` loads.

Nodes never read scenario files: the launcher turns the scenario into one standard ROS 2
parameters file (``/robot_1/plant: ros__parameters: ...``), so every node also runs on its own
with ``ros2 run <pkg> <exe> --ros-args -r __ns:=/<robot> --params-file <file>``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from formation_leader.trajectory import TRAJECTORY_TYPES
from iasbrr_control.ihsmc import N_DIAG
from iasbrr_control.uncertainty import slot_weights
from iasbrr_common.params import flatten, to_json
from iasbrr_common.topics import RECORDER_WINDOW, lockstep_topics, node_names, tap_topics
from iasbrr_common.wiring import (controller_inputs, leader_inputs, obstacle_inputs,
                                  plant_inputs, subscriber_counts)
from iasbrr_sim.model import state_to_message
from iasbrr_sim.plant import UNCERTAINTY_JSON

from .scenario import Scenario

__all__ = ["COMPOSABLE", "NodeSpec", "node_specs", "write_params_file"]


# Node name -> "module:class" (as rclcpp component plugins): the module is also the node's
# own executable (``python -m``, ``ros2 run``), the class what a container makes.
COMPOSABLE = {
    "plant": "iasbrr_sim.plant_node:PlantNode",
    "controller": "iasbrr_control.controller_node:ControllerNode",
    "leader": "formation_leader.leader_node:LeaderNode",
    "obstacle_field": "obstacle_field.obstacle_node:ObstacleNode",
}


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of a run: its id, ROS name, Python module and parameters."""

    key: str            # "robot_1/plant", "leader", ...
    fqn: str            # "/robot_1/plant"
    namespace: str      # "/robot_1" or ""
    module: str         # "iasbrr_sim.plant_node"
    params: dict[str, Any]
    service: bool = False   # runs until stopped (the recorder), not until the run's end


def _module(name: str) -> str:
    """Return the module of node ``name``: its executable (``python -m``, ``ros2 run``)."""
    return COMPOSABLE[name].split(":")[0]


def _trajectory_params(sc: Scenario) -> dict[str, Any]:
    """``trajectory.type`` and ``trajectory.<field>`` (floats; vectors as float arrays)."""
    kind = next(k for k, cls in TRAJECTORY_TYPES.items() if isinstance(sc.trajectory, cls))
    fields = {f"trajectory.{k}": [float(x) for x in v] if isinstance(v, tuple) else float(v)
              for k, v in dataclasses.asdict(sc.trajectory).items()}
    return {"trajectory.type": kind, **fields}


def _neighbour_params(sc: Scenario, i: int) -> dict[str, Any]:
    """
    Return the ``in_neighbours.names/weights/offsets`` parameters of robot i.

    None of them without in-neighbours (a parameters file cannot hold an empty array).
    """
    idx, weights = sc.graph.neighbour_weights(i)
    if not len(idx):
        return {}
    return {"in_neighbours.names": [sc.robot_names[j] for j in idx],
            "in_neighbours.weights": [float(w) for w in weights],
            "in_neighbours.offsets": [float(v) for j in idx for v in sc.offsets[j]]}


def _obstacle_dicts(sc: Scenario) -> list[dict[str, Any]]:
    return [{k: list(v) if isinstance(v, tuple) else v
             for k, v in dataclasses.asdict(o).items() if v is not None} for o in sc.obstacles]


def _xi_weight(sc: Scenario, i: int) -> float:
    """
    Return robot i's weight of the ball row in its law's lumped uncertainty.

    The plant publishes xi with it: ``k3 s_ii`` for the distributed IHSMC (with the paper's
    switching signs the sign varies per step; the analysis takes it from the logged S2, e4), 0
    for the BSMC.
    """
    c = sc.controller
    gains = c.gains.as_array() if c.law == "ihsmc" else c.bsmc.as_array()
    upright = np.zeros((1, sc.n, 2, N_DIAG))        # sgn(0) = +1: the fixed-sign weight
    return float(slot_weights(c.law, gains, sc.graph.S, upright)[0, i, 0])


def node_specs(sc: Scenario, mode: str, log_dir: str | Path,
               bag_dir: str | Path | None = None, drop: float = 0.0,
               delay: float = 0.0, rt_priority: int = 0,
               tap: bool = True) -> list[NodeSpec]:
    """
    Return every node of a scenario: a plant and a controller per robot, leader, field, recorder.

    The recorder only with ``bag_dir``; in lockstep it gets the per-period topics through the
    nodes' taps (`iasbrr_common.tap`) unless ``tap`` is false. ``drop``/``delay``: message loss
    and latency injected at every node's inputs (realtime mode only). ``rt_priority``:
    SCHED_FIFO priority of the loop's nodes (not the recorder; 0: normal scheduling, see
    `iasbrr_common.sched`).
    """
    if sc.controller.solve != "distributed":
        raise ValueError("controller.solve: the distributed system runs the distributed form; "
                         "the centralised solve exists in the in-process run only")
    common = {"scenario": sc.name, "control_rate": sc.control_rate, "steps": sc.steps,
              "mode": mode, "fault.drop": float(drop), "fault.delay": float(delay),
              "log_dir": str(log_dir), "rt_priority": int(rt_priority)}
    names = node_names(sc.robot_names)
    specs = []
    graph = sc.graph
    for i, robot in enumerate(sc.robot_names):
        position, velocity = state_to_message(sc.initial_states[i])
        unc = sc.uncertainty
        plant = {
            **common, "robot": robot, "robot_index": i, "seed": sc.seed,
            "preset": sc.nominal_name, "plant_model": sc.plant_model,
            "plant_substeps": sc.plant_substeps, "fall_limit": sc.fall_limit,
            "initial_state": [float(v) for v in (*position, *velocity)],
            "sensor_noise": [float(v) for v in sc.sensor_noise],
            "disturbances": to_json([
                {"plane": d.plane, "target": d.target, "start": d.start,
                 "duration": d.duration, "torque": d.torque}
                for d in unc.disturbances if d.robot == i]),
            **flatten(unc, "uncertainty", skip=UNCERTAINTY_JSON),
            "xi_weight": _xi_weight(sc, i),
        }
        controller = {
            **common, "robot": robot, "robot_index": i, "seed": sc.seed,
            "preset": sc.nominal_name, "controller": sc.controller.name,
            "offset": [float(v) for v in sc.offsets[i]], "pin": float(graph.pin_weight(i)),
            **_neighbour_params(sc, i),
            **flatten(sc.controller.gains, "gains"), **flatten(sc.controller.orfbls, "orfbls"),
            **flatten(sc.controller.bsmc, "bsmc"), **flatten(sc.controller.bls, "bls"),
        }
        specs.append(NodeSpec(f"{robot}/plant", names[f"{robot}/plant"], f"/{robot}",
                              _module("plant"), plant))
        specs.append(NodeSpec(f"{robot}/controller", names[f"{robot}/controller"], f"/{robot}",
                              _module("controller"), controller))
    # Realtime: the leader starts the run once every node listens to /clock (lockstep: every
    # node waits for its own subscribers, `_start_barrier`).
    listeners = 2 * sc.n + 1 + (bag_dir is not None) if mode == "realtime" else 0
    # Lockstep with a recorder: the team never runs more than RECORDER_WINDOW periods ahead of
    # what the recorder holds (loss-free recording, docs/design-distributed.md).
    paced = mode == "lockstep" and bag_dir is not None
    specs.append(NodeSpec("leader", names["leader"], "", _module("leader"), {
        **common, "robots": list(sc.robot_names), **_trajectory_params(sc),
        "start_after": listeners, "recorder_window": RECORDER_WINDOW if paced else 0}))
    field = {**common, "robots": list(sc.robot_names),
             "offsets": [float(v) for v in sc.offsets.ravel()],
             "field_enabled": sc.field is not None, "obstacles": to_json(_obstacle_dicts(sc)),
             "body_radius": sc.nominal.body_radius}
    if sc.field is not None:
        field.update(flatten(sc.field, "field"))
    specs.append(NodeSpec("obstacle_field", names["obstacle_field"], "",
                          _module("obstacle_field"), field))
    for seed, spec in enumerate(specs):         # a different loss pattern for every node
        spec.params["fault.seed"] = sc.seed * 1000 + seed
    truth = any(v > 0 for v in sc.sensor_noise)
    tapped = list(tap_topics(sc.robot_names, truth)) if paced and tap else []
    if mode == "lockstep":
        _start_barrier(sc, specs, recorded=bag_dir is not None, tapped=tapped)
    if bag_dir is not None:
        recorder = {"output": str(bag_dir), "use_sim_time": True, "log_dir": str(log_dir),
                    "custom_data": to_json({"scenario": sc.name, "mode": mode})}
        if paced:
            recorder["lockstep_topics"] = list(lockstep_topics(sc.robot_names, truth))
            recorder["progress_period"] = RECORDER_WINDOW // 4 * sc.dt
        if tapped:      # its sim time from the tapped /clock: no /clock subscription
            recorder.update(tap_topics=list(tapped), use_sim_time=False)
        specs.append(NodeSpec("recorder", "/recorder", "", "iasbrr_recording.recorder_node",
                              recorder, service=True))
    return specs


def _start_barrier(sc: Scenario, specs: list[NodeSpec], recorded: bool,
                   tapped: list[str]) -> None:
    """
    Lockstep: tell every node how many subscribers each of its topics has among the others.

    The counts follow `iasbrr_common.wiring`; the node also learns whether the recorder is one
    more, and which topics it sends the recorder through its tap. A node publishes nothing
    before they are all matched (the per-period topics are volatile).
    """
    graph = sc.graph
    inputs = [plant_inputs(r) for r in sc.robot_names]
    inputs += [controller_inputs(r, [sc.robot_names[j] for j in graph.neighbour_weights(i)[0]],
                                 pinned=graph.pin_weight(i) > 0)
               for i, r in enumerate(sc.robot_names)]
    inputs += [leader_inputs(sc.robot_names), obstacle_inputs(sc.robot_names)]
    counts = subscriber_counts(inputs)
    for spec in specs:
        if not spec.service:
            spec.params["subscribers.topics"] = list(counts)
            spec.params["subscribers.counts"] = list(counts.values())
            spec.params["recorded"] = recorded
            if tapped:
                spec.params["record_tap"] = list(tapped)


def write_params_file(specs: list[NodeSpec], path: str | Path) -> Path:
    """One ROS 2 parameters file for all nodes (nested keys, as ``ros2 param dump`` writes)."""
    doc: dict[str, Any] = {}
    for spec in specs:
        nested: dict[str, Any] = {}
        for key, value in spec.params.items():
            node = nested
            *parents, leaf = key.split(".")
            for part in parents:
                node = node.setdefault(part, {})
            node[leaf] = value
        doc[spec.fqn] = {"ros__parameters": nested}
    path = Path(path)
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return path
