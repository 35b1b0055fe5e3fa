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
Application-level fault injection on a node's incoming messages (realtime mode, ROS-free).

The kernel here has no netem, so loss and latency are injected where a node receives: each
message is dropped with probability ``drop`` and otherwise handed over ``delay`` seconds after it
arrived. A seeded generator makes the drop pattern repeatable; the timing follows the wall clock.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

__all__ = ["LinkFaults"]


class LinkFaults:
    """Drop and delay for one node's inputs; `offer` what arrives, take what is `due`."""

    def __init__(self, drop: float = 0.0, delay: float = 0.0, seed: int = 0) -> None:
        if not 0.0 <= drop < 1.0:
            raise ValueError(f"fault.drop: must be in [0, 1), got {drop!r}")
        if not 0.0 <= delay < 10.0:
            raise ValueError(f"fault.delay: must be in [0, 10) s, got {delay!r}")
        self.drop, self.delay = drop, delay
        self.rng = np.random.default_rng(seed)
        self.queue: deque[tuple[float, Any]] = deque()
        self.dropped = 0
        self.passed = 0

    @property
    def active(self) -> bool:
        return self.drop > 0.0 or self.delay > 0.0

    def offer(self, now: float, item: Any) -> None:
        if self.drop > 0.0 and self.rng.random() < self.drop:
            self.dropped += 1
            return
        self.queue.append((now + self.delay, item))

    def due(self, now: float) -> list[Any]:
        """Items whose delay has passed, in arrival order."""
        out = []
        while self.queue and self.queue[0][0] <= now:
            out.append(self.queue.popleft()[1])
        self.passed += len(out)
        return out
