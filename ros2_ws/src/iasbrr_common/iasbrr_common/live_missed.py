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
A realtime node's missed periods so far, in a small file the launcher reads live (ROS-free).

While a realtime run goes, each node that computes on ``/clock`` ticks (plants, controllers,
the obstacle node) rewrites ``<node>.missed.json`` in its log folder every `WRITE_PERIOD_S`
wall seconds: ``{"missed": m, "periods": p}``, ``p`` the periods from the run's start to the
newest it computed, ``m`` those of them it skipped because it was late. The launcher's
progress line shows their sum as the missed share of node-periods; the run log
(``<node>.npz``, ``missed_ticks``) holds the final count. A file on the node's own host costs
the loop no DDS traffic and nothing per period.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["SUFFIX", "WRITE_PERIOD_S", "write_missed", "missed_fraction"]

SUFFIX = ".missed.json"
WRITE_PERIOD_S = 0.5


def write_missed(path: str | Path, missed: int, periods: int) -> None:
    """Replace the file at ``path`` with the count (atomically: a reader never sees half)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"missed": int(missed), "periods": int(periods)}))
    os.replace(tmp, path)


def missed_fraction(folder: str | Path) -> float | None:
    """
    Return the missed share of the node-periods so far in ``folder``; None while there is none.

    The sum over every node's file in it (one that cannot be read is left out).
    """
    missed = periods = 0
    for path in Path(folder).glob("*" + SUFFIX):
        try:
            count = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        missed += int(count["missed"])
        periods += int(count["periods"])
    return missed / periods if periods > 0 else None
