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
Three-omniwheel drive: planar virtual torques to the three motor torques, with saturation.

Geometry (docs/design.md "Robot model", drive; the Kugle quaternion derivation): wheel ``i``
touches the ball at ``p_i = r_k [sin(alpha) cos(gamma_i), sin(alpha) sin(gamma_i), cos(alpha)]``
(body frame, ball centre origin, z up) and drives along ``d_i = [-sin(gamma_i), cos(gamma_i),
0]``, ``gamma_i = 0, 120, 240 deg``. A wheel torque ``tau_i`` pushes the ball with ``tau_i / r_w``
along ``d_i`` at ``p_i``, so the torque on the ball is ``T = W tau`` with columns
``(p_i x d_i) / r_w``, and the wheel speeds are ``psi_dot = W^T omega_ball`` (power balance
``tau . psi_dot = T . omega_ball`` holds by construction).

Planar torques map to the ball torque as ``T_y = (r_k / r_w) u_x`` (a rotation about +y rolls the
ball toward +x) and ``T_x = -(r_k / r_w) u_y``; the robot has no yaw command (``T_z = 0``).
Saturation scales the planar command uniformly until every motor is within ``tau_max``, so the
direction of the commanded ball torque is kept and ``T_z`` stays zero.
"""

from __future__ import annotations

import numba
import numpy as np

from .model import PLANE_X, PLANE_Y, RobotParams

__all__ = ["Omniwheels", "saturate_planar"]


class Omniwheels:
    """Drive geometry of one robot; ``planar_to_motor`` is the matrix the kernels use."""

    def __init__(self, r_k: float, r_w: float, alpha: float) -> None:
        gammas = np.deg2rad([0.0, 120.0, 240.0])
        contacts = r_k * np.stack([np.sin(alpha) * np.cos(gammas),
                                   np.sin(alpha) * np.sin(gammas),
                                   np.full(3, np.cos(alpha))], axis=1)
        drives = np.stack([-np.sin(gammas), np.cos(gammas), np.zeros(3)], axis=1)
        self.r_k, self.r_w = r_k, r_w
        self.contacts, self.drives = contacts, drives
        self.W = np.cross(contacts, drives).T / r_w          # T = W tau
        self.W_inv = np.linalg.inv(self.W)
        ratio = r_k / r_w
        ball_from_planar = np.zeros((3, 2))
        ball_from_planar[1, PLANE_X] = ratio
        ball_from_planar[0, PLANE_Y] = -ratio
        self.ball_from_planar = ball_from_planar
        self.planar_to_motor = self.W_inv @ ball_from_planar   # tau = planar_to_motor @ u

    @classmethod
    def from_params(cls, robot: RobotParams) -> Omniwheels:
        """Return the drive of a robot of model ``robot`` (its ball, wheel and contact angle)."""
        plane = robot.planes[0]
        return cls(plane.r_k, plane.r_w, robot.alpha)


@numba.njit(cache=True)
def saturate_planar(u, planar_to_motor, tau_max, motor_out):
    """
    Scale the planar command ``u`` (2,) in place so no motor exceeds ``tau_max``.

    Writes the resulting motor torques into ``motor_out`` (3,) and returns the scale in (0, 1].
    """
    peak = 0.0
    for i in range(3):
        motor_out[i] = planar_to_motor[i, 0] * u[0] + planar_to_motor[i, 1] * u[1]
        peak = max(peak, abs(motor_out[i]))
    scale = 1.0
    if peak > tau_max:
        scale = tau_max / peak
        for i in range(3):
            motor_out[i] *= scale
        u[0] *= scale
        u[1] *= scale
    return scale
