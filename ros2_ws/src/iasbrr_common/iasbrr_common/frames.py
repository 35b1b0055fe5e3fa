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
Coordinate frames of the standard robot topics (``/tf``, odometry, the leader's pose), ROS-free.

REP-103 axes (x forward, y left, z up; SI units, right-handed) and REP-105 names:

* ``world``: the fixed frame of the scenario (the plane's origin, z up); RViz's fixed frame.
* ``<robot>/base_link``: the ball centre, at height r_k above the floor; not rotated (the
  planar model has no yaw).
* ``<robot>/body``: child of base_link at the same origin (the body pivots about the ball
  centre), rotated by the tilt: ``tilt_x > 0`` leans the body toward +x (a rotation about +y
  by tilt_x), ``tilt_y > 0`` toward +y (about +x by -tilt_y), the convention of
  `iasbrr_sim.model`.
"""

from __future__ import annotations

import math

__all__ = ["WORLD_FRAME", "base_frame", "body_frame", "body_quaternion", "yaw_quaternion"]

WORLD_FRAME = "world"


def base_frame(robot: str) -> str:
    return f"{robot}/base_link"


def body_frame(robot: str) -> str:
    return f"{robot}/body"


def body_quaternion(tilt_x: float, tilt_y: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of the body in base_link: q_y(tilt_x) * q_x(-tilt_y)."""
    sy, cy = math.sin(0.5 * tilt_x), math.cos(0.5 * tilt_x)
    sx, cx = math.sin(-0.5 * tilt_y), math.cos(-0.5 * tilt_y)
    return (cy * sx, sy * cx, -sy * sx, cy * cx)


def yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """``(x, y, z, w)`` of a rotation by ``yaw`` [rad] about z."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
