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
The scenario reference: every key the loader reads, with its type, unit, default, limit, meaning.

Nothing here restates a key: the loader's own keys are collected by parsing covering scenarios
with `scenario._Node.trace` on (each read carries its meaning and unit), the config sections
come from their dataclasses' field metadata (`iasbrr_common.params.setting`), the trajectory
and obstacle keys from `formation_leader.trajectory.TRAJECTORY_TYPES` and
`obstacle_field.potential.Obstacle`, and the limits from `iasbrr_common.validate.LIMITS`.
`scripts/scenario_reference.py` writes the page ``docs/scenario-reference.md``.
"""

from __future__ import annotations

import copy
import re
from dataclasses import MISSING, fields
from typing import Any

import yaml

from formation_leader.trajectory import TRAJECTORY_TYPES
from iasbrr_common.validate import LIMITS
from obstacle_field.potential import Obstacle

from .scenario import KeyDoc, _Node, field_key, parse_scenario, scenario_dir

__all__ = ["covering_scenarios", "reference_keys", "reference_markdown"]

ROBOT = "<robot>"


def covering_scenarios() -> list[dict[str, Any]]:
    """
    Return scenarios (plain data) that together take every branch of the loader.

    The shipped ``p2p`` (triangle formation, no obstacles) and ``p2p_obstacles`` with an
    explicit offset table, a disturbance pulse and sensor noise.
    """
    def shipped(name: str) -> dict[str, Any]:
        return yaml.safe_load((scenario_dir() / f"{name}.yaml").read_text())

    plain = shipped("p2p")
    full = shipped("p2p_obstacles")
    names = [r["name"] for r in full["robots"]]
    full["formation"] = {"shape": "offsets",
                         "offsets": {n: [float(k), 0.0] for k, n in enumerate(names)}}
    plant = full.setdefault("plant", {})
    plant.setdefault("uncertainty", {})["disturbances"] = [
        {"robot": names[0], "plane": "x", "target": "body", "start": 1.0, "duration": 0.2,
         "torque": 1.0}]
    plant["sensor_noise"] = {"x": 1e-4}
    return [plain, full]


def _normalised(key: str, robots: list[str]) -> str:
    key = re.sub(r"\[\d+\]", "[]", key)
    head, sep, name = key.rpartition(".")
    return f"{head}.{ROBOT}" if head == "formation.offsets" and name in robots else key


def _parent(key: str) -> str:
    return re.sub(r"(\[\])?\.?[^.\[]*$", "", key)


def _insert(order: list[str], key: str) -> None:
    """Put a key after the last key under its nearest parent already in ``order``."""
    parent = _parent(key)
    while parent:
        under = [i for i, k in enumerate(order) if k == parent or k.startswith(parent)]
        if under:
            order.insert(under[-1] + 1, key)
            return
        parent = _parent(parent)
    order.append(key)


def _loader_keys() -> list[KeyDoc]:
    seen: dict[str, KeyDoc] = {}
    order: list[str] = []
    for data in covering_scenarios():
        robots = [r["name"] for r in data["robots"]]
        _Node.trace = []
        try:
            parse_scenario(copy.deepcopy(data))
            trace = _Node.trace
        finally:
            _Node.trace = None
        for doc in trace:
            key = _normalised(doc.key, robots)
            if key not in seen:
                seen[key] = KeyDoc(key, doc.kind, doc.default, doc.meaning, doc.unit,
                                   doc.limit, doc.choices)
                _insert(order, key)
    return [seen[key] for key in order]


def _trajectory_keys() -> list[KeyDoc]:
    out = [KeyDoc("trajectory.type", "string", ..., "the trajectory's type; its keys follow",
                  choices=tuple(TRAJECTORY_TYPES))]
    by_name: dict[str, tuple[Any, list[str]]] = {}
    for kind, cls in TRAJECTORY_TYPES.items():
        for f in fields(cls):
            by_name.setdefault(f.name, (f, []))[1].append(kind)
    for name, (f, kinds) in by_name.items():
        doc = field_key(f"trajectory.{name}", f)
        out.append(KeyDoc(doc.key, doc.kind, doc.default,
                          f"{doc.meaning} (type {', '.join(kinds)})", doc.unit))
    return out


def _obstacle_keys() -> list[KeyDoc]:
    return [field_key(f"obstacles.list[].{f.name}", f) for f in fields(Obstacle)]


def reference_keys() -> list[KeyDoc]:
    """Return every scenario key, in the order the loader reads them, sections first."""
    out: list[KeyDoc] = []
    for doc in _loader_keys():
        out.append(doc)
        if doc.key == "trajectory":
            out.extend(_trajectory_keys())
        elif doc.key == "obstacles.list":
            out.extend(_obstacle_keys())
    return out


def _default(doc: KeyDoc) -> str:
    if doc.default is ... or doc.default is MISSING:
        return "required"
    if doc.default is None:
        return "unset"
    if doc.kind in ("mapping",) and doc.default == {}:
        return "{}"
    return f"`{yaml.safe_dump(doc.default, default_flow_style=True).strip()}`".replace(
        "\n...", "")


def _limit(doc: KeyDoc) -> str:
    if not doc.limit:
        return ""
    return f"≤ {LIMITS[doc.limit].maximum} (`{doc.limit}`)"


def _meaning(doc: KeyDoc) -> str:
    text = doc.meaning
    if doc.choices:
        text += f"; one of {', '.join(f'`{c}`' for c in doc.choices)}"
    return text.replace("|", "\\|")


def reference_markdown() -> str:
    """
    Return the scenario reference page (Markdown).

    Raises ValueError naming every key the loader reads without saying what it means.
    """
    keys = reference_keys()
    undocumented = [doc.key for doc in keys if not doc.meaning]
    if undocumented:
        raise ValueError(f"scenario keys without a meaning (give the loader's read a doc, or "
                         f"the field a params.setting): {', '.join(undocumented)}")
    lines = [
        "# Scenario reference",
        "",
        "Every key of a scenario file, generated from the code by "
        "`scripts/scenario_reference.py`",
        "(do not edit: `tests/test_docs.py` fails when this page is stale). How to run a "
        "scenario:",
        "[running](running.md). Units are SI; `-`: dimensionless; an empty unit: a name or a "
        "choice.",
        "Keys in a list are written `list[].key`; `<robot>` stands for a robot's name. "
        "Unknown keys",
        "are errors. A controller variant (`controller.name`) imposes its settings over the "
        "sections",
        "of `controller` ([design](design.md)). Limits: `iasbrr_common.validate.LIMITS`.",
        "",
        "| key | type | unit | default | limit | meaning |",
        "|---|---|---|---|---|---|",
    ]
    for doc in keys:
        lines.append(f"| `{doc.key}` | {doc.kind} | {doc.unit} | {_default(doc)} | "
                     f"{_limit(doc)} | {_meaning(doc)} |")
    return "\n".join(lines) + "\n"
