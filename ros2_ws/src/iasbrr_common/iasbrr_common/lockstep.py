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
Collect the inputs of one control period before computing it (lockstep mode, ROS-free).

A lockstep node computes period ``k`` only from inputs stamped for ``k``: `StepInputs` keeps
what arrived per step and input name, says when a step is complete and which inputs it still
lacks (so that a node that waits too long can say from whom).
"""

from __future__ import annotations

from typing import Any, Iterable

__all__ = ["StepInputs"]


class StepInputs:
    """Inputs keyed by ``(step, name)``; ``required`` are the names every step needs."""

    def __init__(self, required: Iterable[str]) -> None:
        self.required = tuple(required)
        self._pending: dict[int, dict[str, Any]] = {}

    def put(self, name: str, step: int, value: Any) -> None:
        if name not in self.required:
            raise KeyError(f"unexpected input {name!r}")
        self._pending.setdefault(step, {})[name] = value

    def complete(self, step: int) -> bool:
        return len(self._pending.get(step, ())) == len(self.required)

    def missing(self, step: int) -> tuple[str, ...]:
        have = self._pending.get(step, {})
        return tuple(name for name in self.required if name not in have)

    def pop(self, step: int) -> dict[str, Any]:
        """
        Return the inputs of a complete step.

        Older steps are dropped (they can never complete).
        """
        values = self._pending.pop(step)
        for old in [s for s in self._pending if s < step]:
            del self._pending[old]
        return values
