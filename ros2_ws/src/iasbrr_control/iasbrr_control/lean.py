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
The lean a ballbot needs for an acceleration, and the neighbours' acceleration estimates.

Both control laws share these (so that no law keeps an option the other is denied):

* `lean_map`: eliminating ``u`` from the two rows of eq. (1) and holding the lean
  (``theta'' = 0``) gives the ball acceleration a lean sustains,
  ``h(theta, v) = g_x - (b_x / b_theta) g_theta ~ h0(v) + kappa theta`` (nominal model);
  `lean_reference` inverts it, limited to ``tilt_max``, and `command_filter` smooths the result
  into ``theta*, theta*', theta*''`` (a critically damped second-order filter).
* `neighbour_accel`: an in-neighbour's acceleration ``v_j'``, which the distributed laws need in
  ``e4'``: ``difference`` (backward difference of its last two measured velocities, the shipped
  default), ``filtered`` (that difference through a first-order low-pass of time constant
  ``tau``; ``tau = 0`` returns the difference itself, bit for bit) or ``lean`` (the acceleration
  its measured lean sustains, ``h0(v_j) + kappa theta_j``: no differentiation of noisy
  velocities, but blind to what the lean does not explain). `neighbour_accel_update` is the
  one estimator of both planes from a neighbour's successive measured states: the in-process
  team loop (`team.team_distributed`) and every controller node run it.
"""

from __future__ import annotations

import numba
import numpy as np

from iasbrr_sim.model import STATE_THETA, STATE_V, planar_bg

from .orfbls import is_real

__all__ = ["NB_ACCEL", "check_nb_accel", "lean_map", "lean_reference", "command_filter",
           "neighbour_accel", "neighbour_accel_update"]

NB_ACCEL = {"difference": 0, "filtered": 1, "lean": 2}
NB_DIFFERENCE, NB_FILTERED, NB_LEAN = range(3)
_LEAN_STEP = 1e-3          # [rad] central difference for kappa


def check_nb_accel(source, tau, where: str) -> None:
    """Check the neighbour-acceleration options of a law's gains (shared by both laws)."""
    if source not in NB_ACCEL:
        raise ValueError(f"{where}.nb_accel: unknown source {source!r}; choose one of "
                         f"{', '.join(NB_ACCEL)}")
    if not (is_real(tau) and np.isfinite(tau) and tau >= 0):
        raise ValueError(f"{where}.nb_accel_tau: must be a finite number >= 0, got {tau!r}")


@numba.njit(cache=True)
def _sustained_accel(P, theta, v):
    """Return ``h``, the ball acceleration a held lean ``theta`` produces at speed ``v``."""
    b_th, g_th, b_x, g_x = planar_bg(P, theta, 0.0, v)
    return g_x - b_x / b_th * g_th


@numba.njit(cache=True)
def lean_map(P, v):
    """Return ``(h0, kappa)``: ``h(theta, v) ~ h0 + kappa theta`` near upright."""
    h0 = _sustained_accel(P, 0.0, v)
    kappa = (_sustained_accel(P, _LEAN_STEP, v) - _sustained_accel(P, -_LEAN_STEP, v)) \
        / (2.0 * _LEAN_STEP)
    return h0, kappa


@numba.njit(cache=True)
def lean_reference(P, v, a_req, tilt_max):
    """
    Return the lean that sustains the ball acceleration ``a_req`` at speed ``v``.

    Limited smoothly to ``tilt_max``: ``theta_d = tilt_max tanh((a_req - h0) / (kappa
    tilt_max))``.
    """
    h0, kappa = lean_map(P, v)
    return tilt_max * np.tanh((a_req - h0) / (kappa * tilt_max))


@numba.njit(cache=True)
def command_filter(mem, theta_d, omega_f, dt):
    """
    Advance a critically damped second-order filter of bandwidth ``omega_f`` by one period.

    mem = [theta_f, theta_f'] is advanced in place (semi-implicit Euler). Returns ``(theta_f,
    theta_f', theta_f'')`` of this period, before the update.
    """
    th_f = mem[0]
    th_f_dot = mem[1]
    th_f_ddot = omega_f * omega_f * (theta_d - th_f) - 2.0 * omega_f * th_f_dot
    mem[1] = th_f_dot + dt * th_f_ddot
    mem[0] = th_f + dt * mem[1]
    return th_f, th_f_dot, th_f_ddot


@numba.njit(cache=True)
def neighbour_accel(source, tau, dt, diff, previous, P, v, theta):
    """
    Return a neighbour's acceleration estimate in one plane.

    ``diff``: the backward difference of its velocities over ``dt``; ``previous``: this estimate
    one period ago (the filter state); ``v``, ``theta``: its measured speed and lean; ``P`` the
    nominal plane parameters.
    """
    if source == NB_LEAN:
        h0, kappa = lean_map(P, v)
        return h0 + kappa * theta
    if source == NB_FILTERED and tau > 0.0:
        return previous + dt / (tau + dt) * (diff - previous)
    return diff


@numba.njit(cache=True)
def neighbour_accel_update(options, periods, dt, state, v_prev, accel, P):
    """
    Update an in-neighbour's acceleration estimate from its new measured state, both planes.

    ``options`` = ``(source, tau)`` of the law's gains (`laws.nb_accel_options`); ``periods``:
    control periods of length ``dt`` since the velocities in ``v_prev`` were measured (0: none
    yet, the difference is then 0); state (2, 4) the neighbour's measured state; v_prev (2,) and
    accel (2,) are updated in place; P (2, N_PARAM) the nominal planes.
    """
    source, tau = options
    for p in range(2):
        v = state[p, STATE_V]
        if periods > 0:
            span = periods * dt
            diff = (v - v_prev[p]) / span
        else:
            span = dt
            diff = 0.0
        accel[p] = neighbour_accel(source, tau, span, diff, accel[p], P[p], v,
                                   state[p, STATE_THETA])
        v_prev[p] = v
