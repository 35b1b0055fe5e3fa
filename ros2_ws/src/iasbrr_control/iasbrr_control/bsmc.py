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
Backstepping sliding-mode formation control (BSMC): the law of the two baseline controllers.

The paper compares against ORBLS-BSMFC [16] and BLS-BSMFC [18] without giving their equations;
this is our reconstruction (derivation and choices in docs/design.md, "Baselines"). It is the
classic cascade for ball balancers: the formation loop asks for a lean angle, a sliding-mode
loop tracks it. Per plane and robot, with ``e3, e4`` the formation errors of `ihsmc` (the same
graph, offsets and field shifts) and the model ``theta'' = g_theta + b_theta u + xi``:

1. ``z1 = e3``; virtual velocity error ``z2 = e4 + c1 z1``.
2. Lean as virtual input. Eliminating ``u`` from the two rows of eq. (1) and holding the lean
   (``theta'' = 0``) gives the ball acceleration a lean sustains,
   ``h(theta, v) = g_x - (b_x / b_theta) g_theta`` ~ ``h0(v) + kappa theta``. Asking
   ``s_ii v' = acc - c1 e4 - c2 z2 - z1`` (``acc`` the known part of ``e4'``) makes
   ``V1 = (z1^2 + z2^2)/2`` decrease: ``V1' = -c1 z1^2 - c2 z2^2`` plus the lean tracking error
   term. Hence ``theta_d = theta_max tanh((a_req - h0) / (kappa theta_max))``, a lean limited
   to ``theta_max``.
3. Command filter (command-filtered backstepping): ``theta_d`` passes a critically damped
   second-order filter of bandwidth ``omega_f``, which supplies ``theta_f, theta_f', theta_f''``
   without differentiating the neighbours' signals.
4. ``z3 = theta - theta_f``, sliding variable ``s = (theta' - theta_f') + c3 z3``;
   ``u = [theta_f'' - g_theta - c3 (theta' - theta_f') - z3 - k4 s - k5 tanh(s/w) - xi_hat]
   / b_theta`` (the reaching term of eq. (30), `ihsmc.reaching_law`) gives
   ``s' = -z3 - k4 s - k5 tanh(s/w) + (xi - xi_hat)``; with
   ``V = V1 + (z3^2 + s^2)/2 + |theta~|^2/(2r)`` the estimator's law ``theta' = r s dy/dtheta``
   (the eq. (35) form, `learners.xi_hat`) cancels the estimation term.

The lean-to-acceleration map neglects ``(b_x/b_theta) theta''`` (time-scale separation of the
two loops), as cascade ballbot controllers do; ``c1, c2`` must keep the formation loop slower
than the lean loop (``c3``, ``k4``, ``omega_f``).

``ctrl_mem`` (2, 2) holds the filter state ``[theta_f, theta_f']`` per plane. Diagnostics use
the `ihsmc.DIAG_NAMES` slots: ``S1`` holds ``z2``, ``S2`` the filtered lean ``theta_f``, ``S3``
the sliding variable ``s``, ``Gamma`` ``b_theta``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, planar_bg
from iasbrr_sim.omniwheel import saturate_planar

from iasbrr_common.params import setting

from .ihsmc import (D_E1, D_E2, D_E3, D_E4, D_GAMMA, D_S1, D_S2, D_S3, D_U, D_UEQ, D_USW, D_UXI,
                    D_XI, formation_errors, own_weight, reaching_law)
from .lean import NB_ACCEL, check_nb_accel, command_filter, lean_map, lean_reference
from .learners import xi_hat
from .orfbls import is_real

__all__ = ["BsmcGains", "bsmc_robot", "lean_map"]

B_C1, B_C2, B_C3, B_K4, B_K5, B_WIDTH, B_TILT_MAX, B_OMEGA_F, B_NB, B_NB_TAU = range(10)


@dataclass(frozen=True)
class BsmcGains:
    """
    Gains of the BSMC baseline (tuned by `scripts/tune.py`, docs/design.md).

    ``k4, k5`` and ``sgn_width`` are the reaching law's, as in `ihsmc.IhsmcGains`.
    """

    c1: float = setting("formation position gain c1, z2 = e4 + c1 e3", "1/s", 0.5)
    c2: float = setting("formation velocity gain c2", "1/s", 1.0)
    c3: float = setting(
        "lean tracking gain c3, s = (theta' - theta_f') + c3 (theta - theta_f)", "1/s", 15.0)
    k4: float = setting("reaching-law gain k4 on s", "1/s", 10.5)
    k5: float = setting("reaching-law gain k5", "rad/s^2", 5.5)
    sgn_width: float = setting("width w of tanh(s / w)", "rad/s", 0.05)
    tilt_max: float = setting("lean limit of the formation loop", "rad", 0.1)
    filter_omega: float = setting("bandwidth of the lean command filter", "rad/s", 10.0)
    nb_accel: str = setting(
        "neighbour accelerations: difference (of velocities), filtered (that difference "
        "low-passed) or lean (from the neighbour's measured lean)", "", "difference")
    nb_accel_tau: float = setting(
        "time constant of the filtered difference; 0: the difference", "s", 0.0)

    def __post_init__(self) -> None:
        for name in ("c1", "c2", "c3", "k4", "k5", "sgn_width", "tilt_max", "filter_omega"):
            value = getattr(self, name)
            if not (is_real(value) and np.isfinite(value) and value > 0):
                raise ValueError(f"controller.bsmc.{name}: must be a positive finite number, "
                                 f"got {value!r}")
        if self.tilt_max >= 0.5 * np.pi:
            raise ValueError("controller.bsmc.tilt_max: must be below pi/2 rad")
        check_nb_accel(self.nb_accel, self.nb_accel_tau, "controller.bsmc")

    def as_array(self) -> np.ndarray:
        return np.array([self.c1, self.c2, self.c3, self.k4, self.k5, self.sgn_width,
                         self.tilt_max, self.filter_omega, NB_ACCEL[self.nb_accel],
                         self.nb_accel_tau], dtype=np.float64)


@numba.njit(cache=True)
def bsmc_robot(law, est, own, own_offset, nbh, out):
    """Evaluate the BSMC of robot i (both planes) into ``out``, arguments as `ihsmc_robot`."""
    gains = law.gains
    c1, c2, c3 = gains[B_C1], gains[B_C2], gains[B_C3]
    tilt_max, wf = gains[B_TILT_MAX], gains[B_OMEGA_F]
    s_ii = own_weight(nbh.pin, nbh.w)
    for p in range(2):
        e3, e4, acc = formation_errors(p, own, own_offset, nbh)
        theta = own[p, STATE_THETA]
        omega = own[p, STATE_OMEGA]
        z1 = e3
        z2 = e4 + c1 * z1
        a_req = (acc - c1 * e4 - c2 * z2 - z1) / s_ii
        theta_d = lean_reference(law.P_nom[p], own[p, STATE_V], a_req, tilt_max)
        th_f, th_f_dot, th_f_ddot = command_filter(law.mem[p], theta_d, wf, law.dt)
        z3 = theta - th_f
        s = (omega - th_f_dot) + c3 * z3
        b_th, g_th, b_x, g_x = planar_bg(law.P_nom[p], theta, omega, own[p, STATE_V])
        xi = xi_hat(est, p, theta, omega, e3, e4, s, law.dt)
        u_eq = (th_f_ddot - g_th - c3 * (omega - th_f_dot) - z3) / b_th
        u_sw = -reaching_law(gains[B_K4], gains[B_K5], gains[B_WIDTH], s) / b_th
        u_xi = -xi / b_th
        out.u[p] = u_eq + u_sw + u_xi
        d = out.diag[p]
        d[D_E1], d[D_E2], d[D_E3], d[D_E4] = theta, omega, e3, e4
        d[D_S1], d[D_S2], d[D_S3] = z2, th_f, s
        d[D_UEQ], d[D_USW], d[D_UXI], d[D_XI], d[D_GAMMA] = u_eq, u_sw, u_xi, xi, b_th
    saturate_planar(out.u, law.planar_to_motor, law.tau_max, out.motors)
    out.diag[0, D_U] = out.u[0]
    out.diag[1, D_U] = out.u[1]
