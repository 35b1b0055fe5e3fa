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
Realtime mode without the network: local clock holdover and held inputs (ROS-free).

In realtime mode the leader's ``/clock`` says which control period the team is in. On real
machines every host has its own (NTP-synchronised) clock, so a host whose link is cut keeps
time: `TickClock` ticks on ``/clock`` while it arrives, and when it has been silent for
``timeout`` wall seconds it extrapolates from the last ``/clock`` (period
``k0 + floor((now - t0) / dt)``), until ``/clock`` arrives again. The count never goes back:
a ``/clock`` a little behind the local count ends the holdover without a tick, one far behind
is ignored.

Inputs from the other side of a cut stop arriving. `held_inputs` names those older than
``max_age`` periods: the nodes keep their last position but treat their rates as zero (a
neighbour or reference last seen there is assumed to have stopped there), see `ros_io`. When
such an input comes back, `Rejoin` blends it from the held value to the live one.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["TickClock", "held_inputs", "Rejoin"]


class TickClock:
    """Ticks of a realtime node: ``/clock`` first, the local wall clock as holdover."""

    RESYNC = 20

    def __init__(self, dt: float, timeout: float) -> None:
        if not (dt > 0 and timeout > 0):
            raise ValueError("dt and timeout must be positive")
        self.dt, self.timeout = dt, timeout
        self.anchor: tuple[int, float] | None = None   # (period, wall time) of the last /clock
        self.last = -1                                 # last period ticked

    def on_clock(self, k: int, now: float) -> int | None:
        """
        Return the period to tick for a ``/clock`` of period k at wall time ``now``, or None.

        ``now`` is when the ``/clock`` arrived. A ``/clock`` at most `RESYNC` periods behind the
        local count (the link is back, the two clocks agree) ends the holdover without a tick;
        one further behind is ignored.
        """
        if k <= self.last:
            if k >= self.last - self.RESYNC:
                self.anchor = (k, now)
            return None
        self.anchor = (k, now)
        self.last = k
        return k

    def on_timer(self, now: float) -> int | None:
        """Local timer: the period to tick while ``/clock`` is silent, or None."""
        if self.anchor is None:
            return None                 # not started: the leader starts the run
        k0, t0 = self.anchor
        if now - t0 < self.timeout:
            return None
        k = k0 + math.floor((now - t0) / self.dt + 1e-9)
        if k <= self.last:
            return None
        self.last = k
        return k


def held_inputs(steps: Mapping[str, int], k: int, max_age: int) -> set[str]:
    """
    Return the names of the inputs more than ``max_age`` periods old at period k.

    An input is as old as its latest message, of period ``steps[name]``.
    """
    return {name for name, step in steps.items() if k - step > max_age}


def _min_jerk(tau: float) -> tuple[float, float, float]:
    """s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5 on [0, 1] and its first two derivatives."""
    tau = min(max(tau, 0.0), 1.0)
    return (tau ** 3 * (10 - 15 * tau + 6 * tau ** 2), 30 * tau ** 2 * (1 - tau) ** 2,
            60 * tau * (1 - tau) * (1 - 2 * tau))


class Rejoin:
    """
    An input back after a cut: blend from its held value (at rest) to the live one.

    With the live input ``(x, v, a)`` (position, rate and its rate, element-wise) and the held
    position ``x_h``, the input passed on is ``x_b = x_h + s (x - x_h)`` with the minimum-jerk
    ``s(tau)``, ``tau = (t - t0) / T``, and its exact derivatives
    ``v_b = s v + s' (x - x_h)``, ``a_b = s a + 2 s' v + s'' (x - x_h)``: it starts at the held
    value at rest (no jump in position, rate or acceleration) and ends on the live input after
    ``T`` seconds, so a robot whose reference jumped ahead during the cut catches up smoothly
    instead of saturating its motors.
    """

    def __init__(self, held: np.ndarray, t0: float, duration: float) -> None:
        self.held = np.asarray(held, dtype=float).copy()
        self.t0, self.T = t0, duration

    @classmethod
    def sized(cls, held, x, v, t0: float, accel: float, min_duration: float = 0.5) -> "Rejoin":
        """
        Return a blend long enough that its acceleration stays near ``accel``.

        A minimum-jerk move over a distance D peaks at 5.77 D / T^2, and D is the gap at ``t0``
        plus what the live input covers meanwhile at its current rate ``v``.
        """
        held = np.asarray(held, dtype=float)
        gap = float(np.max(np.abs(np.asarray(x, dtype=float) - held), initial=0.0))
        v = np.asarray(v, dtype=float)
        speed = float(np.max(np.abs(v), initial=0.0))
        c = 10.0 / math.sqrt(3.0)           # peak |s''| of the minimum-jerk profile
        duration = (c * speed + math.sqrt((c * speed) ** 2 + 4 * accel * c * gap)) / (2 * accel)
        return cls(held, t0, max(min_duration, duration))

    def done(self, t: float) -> bool:
        return t - self.t0 >= self.T

    def blend(self, t: float, x, v=(), a=()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x = np.asarray(x, dtype=float)
        v = np.asarray(v, dtype=float)
        a = np.asarray(a, dtype=float)
        s, ds, dds = _min_jerk((t - self.t0) / self.T)
        ds, dds = ds / self.T, dds / self.T ** 2
        gap = x - self.held
        xb = self.held + s * gap
        vb = s * v + ds * gap[:v.size] if v.size else v
        if a.size:
            vv = v if v.size else np.zeros_like(a)
            ab = s * a + 2 * ds * vv[:a.size] + dds * gap[:a.size]
        else:
            ab = a
        return xb, vb, ab
