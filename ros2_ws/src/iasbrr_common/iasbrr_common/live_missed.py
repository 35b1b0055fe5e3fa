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
newest it computed, ``m`` those of them it skipped because it was late, and once more when
its run ends (then ``m`` is its run log's ``missed_ticks``). The launcher's progress line
shows their sum as the missed share of node-periods. A file on the node's own host costs the
loop no DDS traffic and nothing per period.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

__all__ = ["SUFFIX", "WRITE_PERIOD_S", "write_missed", "read_missed", "missed_fraction"]

SUFFIX = ".missed.json"
WRITE_PERIOD_S = 0.5


def write_missed(path: str | Path, missed: int, periods: int) -> None:
    """Replace the file at ``path`` with the count (atomically: a reader never sees half)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps({"missed": int(missed), "periods": int(periods)}))
    os.replace(tmp, path)


def read_missed(folder: str | Path) -> dict[str, tuple[int, int]]:
    """
    Return the counts in ``folder``: node file stem (``robot_1__plant``) -> (missed, periods).

    A file that cannot be read is left out.
    """
    out = {}
    for path in sorted(Path(folder).glob("*" + SUFFIX)):
        try:
            count = json.loads(path.read_text())
        except (OSError, ValueError):
            continue
        out[path.name[:-len(SUFFIX)]] = (int(count["missed"]), int(count["periods"]))
    return out


def missed_fraction(folder: str | Path) -> float | None:
    """Return the missed share of the node-periods so far in ``folder``; None while none."""
    counts = read_missed(folder).values()
    periods = sum(p for _, p in counts)
    return sum(m for m, _ in counts) / periods if periods > 0 else None
