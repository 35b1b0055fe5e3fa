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
Who listens to whom: the inputs of every node kind, ``{input name: topic}`` (ROS-free).

The nodes subscribe to exactly these, and the launcher counts them (`subscriber_counts`) to
tell every lockstep node how many subscribers each of its topics must have before it may
publish (the start barrier of `ros_io.IasbrrNode`): with volatile per-period topics, a message
sent before a subscriber is matched would never reach it.
"""

from __future__ import annotations

from collections import Counter
from typing import Iterable

from .topics import (LEADER_SHIFT_TOPIC, REFERENCE_TOPIC, cmd_topic, correction_topic,
                     state_topic)

__all__ = ["plant_inputs", "controller_inputs", "leader_inputs", "obstacle_inputs",
           "subscriber_counts"]


def plant_inputs(robot: str) -> dict[str, str]:
    """Return the plant's inputs: it integrates its robot's command."""
    return {"cmd": cmd_topic(robot)}


def controller_inputs(robot: str, neighbours: Iterable[str], pinned: bool) -> dict[str, str]:
    """
    Return the controller's inputs.

    Its own state and field correction, those of its in-neighbours in the communication graph,
    and, when pinned to the leader, the reference and its shift.
    """
    inputs = {"state": state_topic(robot), "correction": correction_topic(robot)}
    for name in neighbours:
        inputs[f"state:{name}"] = state_topic(name)
        inputs[f"correction:{name}"] = correction_topic(name)
    if pinned:
        inputs.update(reference=REFERENCE_TOPIC, leader_shift=LEADER_SHIFT_TOPIC)
    return inputs


def leader_inputs(robots: Iterable[str]) -> dict[str, str]:
    """Return the leader's inputs (lockstep): every robot's state marks the team's period."""
    return {robot: state_topic(robot) for robot in robots}


def obstacle_inputs(robots: Iterable[str]) -> dict[str, str]:
    """Return the obstacle node's inputs: every robot's state and the reference."""
    return {**{robot: state_topic(robot) for robot in robots}, "reference": REFERENCE_TOPIC}


def subscriber_counts(inputs: Iterable[dict[str, str]]) -> dict[str, int]:
    """How many of the given nodes' inputs subscribe to each topic."""
    return dict(Counter(topic for node in inputs for topic in node.values()))
