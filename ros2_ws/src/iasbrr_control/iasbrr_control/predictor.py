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
Delay compensation for the realtime controller: a Smith-predictor-like state predictor.

ROS-free.

Every input carries the sim-time stamp of the period it belongs to, so the controller knows each
input's age. A command issued at tick k acts on the plant ``d`` periods later (the forward
delay: at least one period in realtime, because the plant integrates period k on the same tick
on which the controller computes ``u_k``). The controller should therefore act on the state the
robot will have at ``k + d``, not on the state of the stamp ``k_s < k`` it received:

* **own state**: integrate the controller's nominal planar model (the same RK4 kernel as the
  plant, with the nominal parameters, no friction, no gyro) from the received state over the
  periods ``k_s .. k + d - 1``, each with the command the plant applied then, i.e. the one this
  controller issued ``d`` periods earlier (the command history is the controller's own).
  The true robot differs from the nominal model (masses, friction, the gyro coupling of the
  planes): alone, the model's 45 ms prediction of the rates is worse than the stale value. So
  every new measurement is also compared with the one-period nominal prediction from the
  previous one, and the low-pass filtered residual (gain ``residual_gain`` per measurement) is
  added in every predicted period, a disturbance observer in the spirit of the filtered Smith
  predictor. On the nominal model the residual is exactly zero;
* **neighbours, reference, field shifts**: extrapolate over their age with their velocity and
  acceleration (constant acceleration), the information the controller has about them.

With zero age and zero forward delay every prediction is the identity. The forward delay is not
observable from the messages; by default it is estimated as one period plus the median age of
the robot's own state over the last ticks (the links are assumed symmetric), or given.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from iasbrr_common.validate import count
from iasbrr_sim.model import P_BM, P_CK, STATE_OMEGA, STATE_THETA, STATE_V, STATE_X
from iasbrr_sim.plant import PlantWorkspace

__all__ = ["StatePredictor", "extrapolate_state", "extrapolate_rows"]


def extrapolate_state(state: np.ndarray, accel: np.ndarray, tau: float) -> np.ndarray:
    """
    Return a robot's state (2, 4) moved ``tau`` seconds ahead.

    At constant ball acceleration ``accel`` (2,) and constant tilt rate. ``tau = 0`` returns an
    exact copy.
    """
    out = state.copy()
    if tau == 0.0:
        return out
    out[:, STATE_X] += state[:, STATE_V] * tau + 0.5 * accel * tau * tau
    out[:, STATE_V] += accel * tau
    out[:, STATE_THETA] += state[:, STATE_OMEGA] * tau
    return out


def extrapolate_rows(rows: np.ndarray, tau: float) -> np.ndarray:
    """
    Return the rows ``[p, p', p'']`` (3, 2) of a reference or shift moved ``tau`` seconds ahead.

    At constant second derivative. ``tau = 0`` returns an exact copy.
    """
    out = np.array(rows, dtype=float, copy=True)
    if tau == 0.0:
        return out
    out[0] += rows[1] * tau + 0.5 * rows[2] * tau * tau
    out[1] += rows[2] * tau
    return out


class StatePredictor:
    """
    Own-state predictor over input age plus forward delay, from the issued commands.

    ``P_nom`` (2, N_PARAM) nominal planar parameters, ``dt`` the control period, ``substeps``
    RK4 sub-steps per period, ``cmd_delay`` the forward delay in periods (``None``: estimated),
    ``window`` the number of recent own-state ages the estimate takes the median of.
    """

    def __init__(self, P_nom: np.ndarray, dt: float, substeps: int = 2,
                 cmd_delay: int | None = None, residual_gain: float = 0.3, window: int = 50,
                 history: int = 512) -> None:
        count(substeps, "predictor.substeps", "substeps")
        if cmd_delay is not None and not 0 <= cmd_delay < history:
            raise ValueError(f"predictor.cmd_delay: must be in 0..{history - 1} (the periods "
                             f"of issued commands kept), got {cmd_delay!r}")
        if not 0.0 <= residual_gain <= 1.0:
            raise ValueError(f"predictor.residual_gain: must be in [0, 1], got {residual_gain!r}")
        self.residual_gain = float(residual_gain)
        self.residual = np.zeros((2, 4))       # filtered per-period model mismatch
        self._last: tuple[int, np.ndarray] | None = None   # last measurement observed
        self.params = np.asarray(P_nom, dtype=float)[None].copy()
        self.params[..., P_BM:P_CK + 1] = 0.0     # the nominal model has no friction
        self.dt, self.substeps = float(dt), int(substeps)
        self.fixed_delay = cmd_delay
        self.ages: deque[int] = deque(maxlen=window)
        self.history = history
        self.u = np.zeros((history, 2))        # ring buffer: the command issued at tick k
        self.issued = np.full(history, -1)     # ... and that tick (-1: none)
        self._last_k = -1                      # the latest tick recorded
        self.ws = PlantWorkspace(1)
        self.gyro = np.zeros(1)
        self._x = np.zeros((1, 2, 4))
        self._u = np.zeros((1, 2))
        # Compile (or load) the RK4 kernel now, not in the first control period.
        self.ws.step(self.params, self.gyro, self._x.copy(), self._u, self.dt, self.substeps)

    # ------------------------------------------------------------------ bookkeeping
    def record(self, k: int, u: np.ndarray) -> None:
        """
        Record the command this controller issued at tick ``k`` (after saturation).

        Ticks the controller missed since the previous record keep the previous command, as the
        plant does (zero-order hold).
        """
        h = self.history
        if self._last_k >= 0:
            for i in range(max(self._last_k + 1, k - h + 1), k):
                self.u[i % h] = self.u[self._last_k % h]
                self.issued[i % h] = i
        self.u[k % h] = u
        self.issued[k % h] = k
        self._last_k = max(self._last_k, k)

    def observe_age(self, age: int) -> None:
        """Record the age (periods) of the own state used at this tick (the delay estimate)."""
        self.ages.append(max(0, int(age)))

    def cmd_delay(self) -> int:
        """Return the forward delay in periods: given, or 1 + median recent own-state age."""
        if self.fixed_delay is not None:
            return self.fixed_delay
        if not self.ages:
            return 1
        return 1 + int(np.median(np.fromiter(self.ages, dtype=float)))

    def applied(self, j: int, delay: int) -> np.ndarray:
        """
        Return the command the plant held in period ``j`` if commands take ``delay`` periods.

        The one issued at ``j - delay``, the latest one if that is still to come, zero before
        the first command (or beyond the history).
        """
        i = min(j - delay, self._last_k)
        if i < 0 or self.issued[i % self.history] != i:
            return np.zeros(2)
        return self.u[i % self.history]

    def observe(self, state: np.ndarray, k_s: int, delay: int) -> None:
        """
        Take a new measurement of the own state (start of period ``k_s``).

        Updates the filtered model residual from the nominal prediction out of the previous
        measurement (per period, averaged over a gap of lost messages). Repeated or older
        stamps are ignored.
        """
        if self._last is not None and k_s <= self._last[0]:
            return
        if self._last is not None and self.residual_gain > 0.0:
            k_prev, x_prev = self._last
            gap = k_s - k_prev
            if gap <= 8:        # past a long gap the previous measurement says little
                predicted = self._integrate(x_prev, k_prev, k_s, delay, self.residual)
                self.residual += self.residual_gain * (state - predicted) / gap
        self._last = (k_s, np.array(state, dtype=float, copy=True))

    # ------------------------------------------------------------------ prediction
    def predict(self, state: np.ndarray, k_s: int, k_target: int, delay: int) -> np.ndarray:
        """
        Return the own state (2, 4) at the start of period ``k_target``.

        From the state measured at the start of period ``k_s``, integrating the nominal model
        over every period in between with the command applied in it, plus the filtered
        residual. ``k_target <= k_s`` returns a copy.
        """
        return self._integrate(state, k_s, k_target, delay, self.residual)

    def _integrate(self, state, k_from, k_to, delay, residual) -> np.ndarray:
        x = self._x
        x[0] = state
        for j in range(k_from, k_to):
            self._u[0] = self.applied(j, delay)
            self.ws.step(self.params, self.gyro, x, self._u, self.dt, self.substeps)
            x[0] += residual
        return x[0].copy()
