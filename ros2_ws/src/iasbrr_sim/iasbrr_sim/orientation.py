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
The planar tilt angles of a 3D body orientation, and back: the one definition of the convention.

The planar model (`iasbrr_sim.model`) has one tilt per plane, ``theta > 0`` leaning the body
toward the plane's positive world direction. On a 3D body with unit up axis ``z_b`` (its third
rotation column, in world coordinates) the tilts are the angles of ``z_b`` projected on the
world x-z and y-z planes::

    theta_x = atan2(z_b . x_w, z_b . z_w)        theta_y = atan2(z_b . y_w, z_b . z_w)

They do not depend on the body's yaw, agree with the planar convention to first order (a lean
toward +x is a rotation about +y) and are exact for any tilt below 90 degrees in each plane.
`quat_from_tilts` is the inverse: the least rotation that takes world z to that axis, turned
by ``yaw`` about it. Quaternions are ``(w, x, y, z)``, as MuJoCo stores them.
All but `quat_from_tilts` are compiled (numba): the MuJoCo plant's step kernel calls them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["up_axis", "tilts_from_quat", "yaw_from_quat", "quat_from_tilts", "tilt_rates",
           "tilt_accels"]


@numba.njit(cache=True)
def up_axis(quat) -> tuple[float, float, float]:
    """Return the body's z axis in world coordinates for the unit quaternion ``(w, x, y, z)``."""
    w, x, y, z = quat[0], quat[1], quat[2], quat[3]
    return (2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))


@numba.njit(cache=True)
def tilts_from_quat(quat) -> tuple[float, float]:
    """Return ``(theta_x, theta_y)`` [rad] of the orientation ``quat`` (w, x, y, z)."""
    zx, zy, zz = up_axis(quat)
    return math.atan2(zx, zz), math.atan2(zy, zz)


@numba.njit(cache=True)
def tilt_rates(quat, omega_world) -> tuple[float, float]:
    """Return ``(theta_x', theta_y')`` [rad/s] for the angular velocity ``omega_world`` [rad/s]."""
    zx, zy, zz = up_axis(quat)
    wx, wy, wz = omega_world[0], omega_world[1], omega_world[2]
    dzx = wy * zz - wz * zy         # z_b' = omega x z_b
    dzy = wz * zx - wx * zz
    dzz = wx * zy - wy * zx
    return ((zz * dzx - zx * dzz) / (zx * zx + zz * zz),
            (zz * dzy - zy * dzz) / (zy * zy + zz * zz))


@numba.njit(cache=True)
def yaw_from_quat(quat) -> float:
    """
    Return the body's yaw [rad]: its turn about its own z axis after the least tilting rotation.

    The twist of the swing-twist split ``quat = swing(tilts) * twist(yaw about body z)``, so
    `quat_from_tilts` (tilts, yaw) gives ``yaw`` back, whatever the tilts.
    """
    return 2.0 * math.atan2(quat[3], quat[0])


@numba.njit(cache=True)
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(cache=True)
def tilt_accels(quat, omega, alpha) -> tuple[float, float]:
    """Return ``(theta_x'', theta_y'')`` [rad/s^2]; world angular velocity and acceleration in."""
    z = up_axis(quat)
    dz = _cross(omega, z)
    a1, a2 = _cross(alpha, z), _cross(omega, dz)
    ddz = (a1[0] + a2[0], a1[1] + a2[1], a1[2] + a2[2])
    out = []
    for c in (0, 1):        # theta = atan2(z_c, z_z)
        d = z[c] * z[c] + z[2] * z[2]
        num = z[2] * dz[c] - z[c] * dz[2]
        dnum = z[2] * ddz[c] - z[c] * ddz[2]
        dd = 2.0 * (z[c] * dz[c] + z[2] * dz[2])
        out.append(dnum / d - num * dd / (d * d))
    return out[0], out[1]


def quat_from_tilts(theta_x: float, theta_y: float, yaw: float = 0.0) -> np.ndarray:
    """Return the quaternion (w, x, y, z) with tilts ``theta_x, theta_y`` [rad] and ``yaw``."""
    n = np.array([math.tan(theta_x), math.tan(theta_y), 1.0])
    n /= np.linalg.norm(n)
    s = math.hypot(n[0], n[1])              # |z_w x n|
    angle = math.atan2(s, n[2])
    if s > 0.0:
        ax, ay = -n[1] / s, n[0] / s
    else:
        ax, ay = 1.0, 0.0
    h = 0.5 * angle
    tilt = np.array([math.cos(h), ax * math.sin(h), ay * math.sin(h), 0.0])
    hy = 0.5 * yaw
    w1, x1, y1, z1 = tilt
    w2, z2 = math.cos(hy), math.sin(hy)     # the yaw turn, about the body's own z axis
    return np.array([w1 * w2 - z1 * z2, x1 * w2 + y1 * z2, y1 * w2 - x1 * z2, w1 * z2 + z1 * w2])
