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
Realtime: did a run keep time? Its missed node-periods per node kind, judged against a limit.

A realtime node that is still busy when the next ``/clock`` ticks skips the periods it was late
for (a missed period: it holds its last output). A few are harmless; many mean this machine
cannot run this scenario at its control rate in this placement, and the run is then not the
realtime system it claims to be. The launcher (`scripts/launch_formation.py`) prints the
verdict in one line at the end of every realtime run and exits with `EXIT_MISSED` when the
missed share of node-periods is above the limit (`MAX_MISSED_FRACTION`, ``--max-missed``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from iasbrr_common.live_missed import read_missed
from iasbrr_common.topics import node_kind

from .run_logs import missed_periods
from .scenario import Scenario

__all__ = ["MAX_MISSED_FRACTION", "EXIT_MISSED", "Timekeeping", "what_to_try", "judge",
           "judge_live"]

MAX_MISSED_FRACTION = 0.01      # default limit of the missed share of node-periods
EXIT_MISSED = 4                 # the launcher's exit status for a run above the limit


def _percent(fraction: float) -> str:
    return f"{100 * fraction:.3g} %"


@dataclass(frozen=True)
class Timekeeping:
    """
    The missed periods of a realtime run per node kind, against the limit.

    ``missed`` maps a kind to (node-periods missed, node-periods) (`run_logs.missed_periods`).
    The share (`fraction`, the JSON's ``realtime.missed_fraction``) is taken over the nodes
    that compute on ``/clock`` ticks; the leader's own figure is the periods it skipped, which
    every other node missed too.
    """

    missed: dict[str, tuple[int, int]]
    limit: float = MAX_MISSED_FRACTION
    advice: tuple[str, ...] = ()     # what to try when over the limit

    def share(self, kind: str) -> float:
        missed, periods = self.missed[kind]
        return missed / periods if periods else 0.0

    @property
    def loop(self) -> tuple[int, int]:
        """Node-periods missed and node-periods of the nodes that compute on ``/clock``."""
        counts = [v for k, v in self.missed.items() if k != "leader"]
        return sum(m for m, _ in counts), sum(p for _, p in counts)

    @property
    def fraction(self) -> float:
        """The missed share of the node-periods of the nodes that compute on ``/clock``."""
        missed, periods = self.loop
        return missed / max(1, periods)

    @property
    def over_limit(self) -> bool:
        return self.fraction > self.limit

    @property
    def exit_code(self) -> int:
        """`EXIT_MISSED` above the limit, else 0."""
        return EXIT_MISSED if self.over_limit else 0

    def line(self) -> str:
        """Return the verdict in one line: share, count, per kind (worst first), what to try."""
        kinds = sorted(self.missed, key=lambda k: -self.share(k))
        per_kind = ", ".join(f"{k} {_percent(self.share(k))}" for k in kinds)
        missed, periods = self.loop
        head = (f"realtime: missed {_percent(self.fraction)} of node-periods "
                f"({missed} of {periods}; {per_kind})")
        if not self.over_limit:
            return f"{head}, within the {_percent(self.limit)} limit"
        tail = f"; try {', or '.join(self.advice)}" if self.advice else ""
        return (f"{head}: over the {_percent(self.limit)} limit (--max-missed), this machine "
                f"did not keep time{tail}")

    def as_json(self) -> dict:
        """``missed_by_kind``, ``max_missed_fraction`` and ``missed_over_limit``."""
        return {"missed_by_kind": {k: {"missed": m, "periods": p, "fraction": self.share(k)}
                                   for k, (m, p) in self.missed.items()},
                "max_missed_fraction": self.limit, "missed_over_limit": self.over_limit}


def what_to_try(sc: Scenario, compose: str, scheduling: str) -> tuple[str, ...]:
    """
    Return what to try when a run did not keep time.

    ``compose`` and ``scheduling`` are the launcher's placement and its description of the
    loop's scheduling.
    """
    out = [] if compose == "all" else ["--compose all"]
    out.append(f"a lower control_rate (the scenario's is {sc.control_rate:g} Hz)")
    if not scheduling.startswith("SCHED_FIFO"):
        out.append(f"SCHED_FIFO scheduling (this run's: {scheduling})")
    return tuple(out)


def judge(sc: Scenario, folder: str | Path, steps: int, limit: float, compose: str,
          scheduling: str) -> Timekeeping:
    """
    Return the `Timekeeping` of a complete realtime run from its run logs (``<out>/nodes``).

    ``steps``: the periods the run computed; ``compose``, ``scheduling``: see `what_to_try`.
    """
    return Timekeeping(missed_periods(sc, folder, steps), limit,
                       what_to_try(sc, compose, scheduling))


def judge_live(folder: str | Path, limit: float = MAX_MISSED_FRACTION,
               advice: tuple[str, ...] = ()) -> Timekeeping | None:
    """
    Return the `Timekeeping` of the nodes' live counts (`live_missed`); None without any.

    For a run that stopped before its end (a node failed), when the run logs are incomplete:
    the plants, controllers and obstacle node as far as each got, no leader.
    """
    missed: dict[str, tuple[int, int]] = {}
    for stem, (m, p) in read_missed(folder).items():
        kind = node_kind(stem.replace("__", "/"))
        before = missed.get(kind, (0, 0))
        missed[kind] = (before[0] + m, before[1] + p)
    return Timekeeping(missed, limit, advice) if missed else None
