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
Virtual-leader reference trajectories and formation offsets.

The virtual leader (paper eq. 2) has ``theta = omega = 0``, ``x = x_d``,
``v = v_d``.  Each follower's desired state is ``x_i* = x_L + f_i`` and
``v_i* = x_L_dot`` (Sec. II-C, with ``f_i`` constant).

Every trajectory is analytic and evaluated by the same vectorised numpy
formulas for a scalar time and for a time array, so the leader ROS node
(one time per call) and the in-process precomputation (all times at once)
agree to rounding (~1 ulp).  Positions are in the world XY plane [m],
velocities [m/s], accelerations [m/s^2], times [s].

Formation offsets
-----------------
The paper allows time-varying ``f_i(t)`` (Assumption 4).  This project ships
constant offsets in the world frame, hence ``f_i_dot = f_i_ddot = 0`` and the
followers' desired velocity/acceleration equal the leader's.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, fields

import numpy as np

from iasbrr_common.params import setting
from iasbrr_common.validate import checked_keys, non_negative, number, positive, vec2

#: Default duration of a point-to-point move [s] (paper does not specify).
DEFAULT_P2P_DURATION = 8.0
#: Default duration of the speed ramp of lines and circles [s].
DEFAULT_RAMP = 2.0


# ----------------------------------------------------------------- helpers
def _times(t) -> tuple[np.ndarray, bool]:
    """Time as a float64 array of shape (N,) and whether the input was a scalar."""
    arr = np.asarray(t, dtype=np.float64)
    if arr.ndim > 1:
        raise ValueError(f"t: expected a scalar or a 1-D array, got shape {arr.shape}")
    return np.atleast_1d(arr), arr.ndim == 0


def _outer(scale: np.ndarray, vec: tuple[float, float]) -> np.ndarray:
    return scale[:, None] * np.asarray(vec)[None, :]


def _finish(scalar: bool, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
    return tuple(a[0] for a in arrays) if scalar else arrays


def _quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """
    Minimum-jerk blend on ``tau in [0, 1]`` (clipped by the caller).

    Returns ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``, ``ds/dtau``, ``d2s/dtau2``
    and ``int_0^tau s`` (= 1/2 at ``tau = 1``).
    """
    one_minus = 1.0 - tau
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * one_minus**2
    dds = 60.0 * tau * one_minus * (1.0 - 2.0 * tau)
    integral = tau**4 * (2.5 - 3.0 * tau + tau**2)
    return s, ds, dds, integral


def _ramp(t: np.ndarray, t0: float, ramp: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    Smooth 0 -> 1 speed factor starting at ``t0`` over ``ramp`` seconds.

    Returns the integral ``I(t) = int_{t0}^{t} sigma`` [s], ``sigma`` [-] and
    ``sigma_dot`` [1/s].  ``sigma`` is the quintic blend, so ``sigma_dot`` is
    continuous and zero at both ends of the ramp; ``ramp = 0`` gives a unit
    step at ``t0``.
    """
    if ramp == 0.0:
        sigma = (t >= t0).astype(np.float64)
        return np.maximum(t - t0, 0.0), sigma, np.zeros_like(t)
    tau = np.clip((t - t0) / ramp, 0.0, 1.0)
    s, ds, _, integral = _quintic(tau)
    return ramp * integral + np.maximum(t - t0 - ramp, 0.0), s, ds / ramp


# ------------------------------------------------------------ trajectories
class Trajectory(ABC):
    """Reference of the virtual leader in the world XY plane."""

    @abstractmethod
    def sample(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """
        Evaluate the reference.

        Parameters
        ----------
        t : float or array_like, shape (N,)
            Time [s].

        Returns
        -------
        x_d, v_d, a_d : numpy.ndarray
            Position [m], velocity [m/s], acceleration [m/s^2]; shape (N, 2)
            for an array ``t`` and (2,) for a scalar ``t``.

        """


@dataclass(frozen=True)
class PointToPoint(Trajectory):
    """
    Rest-to-rest minimum-jerk (quintic) move from ``start`` to ``goal``.

    Constant ``start`` before ``t0`` and ``goal`` after ``t0 + T``; velocity
    and acceleration are zero at both ends (jerk is not).

    Parameters
    ----------
    start, goal : (float, float)
        Positions [m].
    t0 : float
        Start time [s].
    T : float
        Duration [s], > 0.

    """

    start: tuple[float, float] = setting("start position", "m")
    goal: tuple[float, float] = setting("goal position", "m")
    t0: float = setting("start time", "s", 0.0)
    T: float = setting("duration of the move", "s", DEFAULT_P2P_DURATION)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec2(self.start, "start"))
        object.__setattr__(self, "goal", vec2(self.goal, "goal"))
        object.__setattr__(self, "t0", number(self.t0, "t0"))
        object.__setattr__(self, "T", positive(self.T, "T"))

    def sample(self, t):
        t, scalar = _times(t)
        s, ds, dds, _ = _quintic(np.clip((t - self.t0) / self.T, 0.0, 1.0))
        delta = (self.goal[0] - self.start[0], self.goal[1] - self.start[1])
        # (1 - s) start + s goal: exactly start / goal at the ends
        x = _outer(1.0 - s, self.start) + _outer(s, self.goal)
        v = _outer(ds / self.T, delta)
        a = _outer(dds / self.T**2, delta)
        return _finish(scalar, x, v, a)


@dataclass(frozen=True)
class Line(Trajectory):
    """
    Straight line at constant ``velocity`` after a smooth speed ramp.

    At rest at ``start`` before ``t0``; the speed factor ramps 0 -> 1 with
    the quintic blend over ``ramp`` seconds, so ``a_d`` is continuous and
    starts at 0.  ``ramp = 0`` gives the constant velocity immediately (a
    velocity step at ``t0``).  After the ramp
    ``x_d = start + velocity (t - t0 - ramp/2)``.

    Parameters
    ----------
    start : (float, float)
        Position at ``t0`` [m].
    velocity : (float, float)
        Cruise velocity [m/s].
    t0 : float
        Start time [s].
    ramp : float
        Ramp duration [s], >= 0.

    """

    start: tuple[float, float] = setting("start position", "m")
    velocity: tuple[float, float] = setting("cruise velocity", "m/s")
    t0: float = setting("start time", "s", 0.0)
    ramp: float = setting("duration of the speed ramp", "s", DEFAULT_RAMP)

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vec2(self.start, "start"))
        object.__setattr__(self, "velocity", vec2(self.velocity, "velocity"))
        object.__setattr__(self, "t0", number(self.t0, "t0"))
        object.__setattr__(self, "ramp", non_negative(self.ramp, "ramp"))

    def sample(self, t):
        t, scalar = _times(t)
        integral, sigma, sigma_dot = _ramp(t, self.t0, self.ramp)
        x = np.asarray(self.start)[None, :] + _outer(integral, self.velocity)
        return _finish(scalar, x, _outer(sigma, self.velocity), _outer(sigma_dot, self.velocity))


@dataclass(frozen=True)
class Circle(Trajectory):
    """
    Circle about ``center``; the angular speed ramps smoothly from 0.

    ``phi(t) = phase0 + angular_speed * I(t)`` with ``I`` the analytic
    integral of the quintic speed ramp (at rest at ``phase0`` before
    ``t0``); counter-clockwise for ``angular_speed > 0``.
    ``x_d = center + radius [cos phi, sin phi]``.

    Parameters
    ----------
    center : (float, float)
        Centre [m].
    radius : float
        Radius [m], > 0.
    angular_speed : float
        Cruise angular speed [rad/s], non-zero.
    phase0 : float
        Initial phase [rad] (0 = +x side of the centre).
    t0 : float
        Start time [s].
    ramp : float
        Ramp duration [s], >= 0.

    """

    center: tuple[float, float] = setting("centre", "m")
    radius: float = setting("radius", "m")
    angular_speed: float = setting("angular speed (> 0: counter-clockwise)", "rad/s")
    phase0: float = setting("angle at t0", "rad", 0.0)
    t0: float = setting("start time", "s", 0.0)
    ramp: float = setting("duration of the speed ramp", "s", DEFAULT_RAMP)

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vec2(self.center, "center"))
        object.__setattr__(self, "radius", positive(self.radius, "radius"))
        omega = number(self.angular_speed, "angular_speed")
        if omega == 0.0:
            raise ValueError("angular_speed: must be non-zero (use 'stationary')")
        object.__setattr__(self, "angular_speed", omega)
        object.__setattr__(self, "phase0", number(self.phase0, "phase0"))
        object.__setattr__(self, "t0", number(self.t0, "t0"))
        object.__setattr__(self, "ramp", non_negative(self.ramp, "ramp"))

    def sample(self, t):
        t, scalar = _times(t)
        integral, sigma, sigma_dot = _ramp(t, self.t0, self.ramp)
        phi = self.phase0 + self.angular_speed * integral
        phi_dot = self.angular_speed * sigma
        phi_ddot = self.angular_speed * sigma_dot
        radial = np.stack((np.cos(phi), np.sin(phi)), axis=1)
        tangent = np.stack((-radial[:, 1], radial[:, 0]), axis=1)
        r = self.radius
        x = np.asarray(self.center)[None, :] + r * radial
        v = (r * phi_dot)[:, None] * tangent
        a = (r * phi_ddot)[:, None] * tangent - (r * phi_dot**2)[:, None] * radial
        return _finish(scalar, x, v, a)


@dataclass(frozen=True)
class Stationary(Trajectory):
    """Constant reference ``position`` [m] (zero velocity and acceleration)."""

    position: tuple[float, float] = setting("position", "m")

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", vec2(self.position, "position"))

    def sample(self, t):
        t, scalar = _times(t)
        x = np.broadcast_to(np.asarray(self.position), (t.size, 2)).copy()
        return _finish(scalar, x, np.zeros((t.size, 2)), np.zeros((t.size, 2)))


TRAJECTORY_TYPES: dict[str, type[Trajectory]] = {
    "p2p": PointToPoint,
    "line": Line,
    "circle": Circle,
    "stationary": Stationary,
}


def trajectory_from_dict(d: Mapping, where: str = "trajectory") -> Trajectory:
    """
    Build a trajectory from a configuration mapping.

    Parameters
    ----------
    d : mapping
        ``{"type": "p2p" | "line" | "circle" | "stationary", <fields>}``;
        the fields are those of :class:`PointToPoint`, :class:`Line`,
        :class:`Circle`, :class:`Stationary` (vectors as 2-element lists).
    where : str
        Prefix of the key names in error messages.

    Raises
    ------
    ValueError
        Unknown type, unknown or missing keys, non-numeric/non-finite values,
        non-positive ``T`` or ``radius`` etc.; the message names the key,
        e.g. ``"trajectory.radius: missing"``.

    """
    if not isinstance(d, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(d).__name__}")
    if "type" not in d:
        raise ValueError(f"{where}.type: missing")
    kind = d["type"]
    if not isinstance(kind, str) or kind not in TRAJECTORY_TYPES:
        raise ValueError(f"{where}.type: unknown {kind!r} "
                         f"(allowed: {', '.join(TRAJECTORY_TYPES)})")
    cls = TRAJECTORY_TYPES[kind]
    spec = fields(cls)
    required = [f.name for f in spec if f.default is MISSING]
    checked_keys(d, ["type"] + [f.name for f in spec], required, where)
    try:
        return cls(**{key: value for key, value in d.items() if key != "type"})
    except ValueError as exc:
        raise ValueError(f"{where}.{exc}") from None


# --------------------------------------------------------------- offsets
def _count(names_or_n) -> int:
    if isinstance(names_or_n, (int, np.integer)) and not isinstance(names_or_n, bool):
        n = int(names_or_n)
    else:
        n = len(tuple(names_or_n))
    if n < 1:
        raise ValueError(f"n: need at least one robot, got {n}")
    return n


def triangle_offsets(names_or_n, side: float = 1.0, heading: float = 0.0) -> np.ndarray:
    """
    Return formation offsets ``f_i`` on a triangular lattice, centroid at the leader.

    For three robots: an equilateral triangle of edge ``side`` whose centroid
    is the virtual leader (paper Fig. 6: "the center is the virtual leader"),
    robot 0 at the front (direction ``heading``), robots 1 and 2 at +120 deg
    and +240 deg (counter-clockwise).  For other ``n`` (a choice, not in the
    paper): the ``n`` points of the triangular lattice of spacing ``side``
    nearest to the centroid of one lattice triangle, i.e. that triangle grown
    ring by ring (ties broken by angle from ``heading``), then shifted so
    their centroid is exactly 0.  The minimum spacing is ``side``.

    Parameters
    ----------
    names_or_n : int or sequence of str
        Number of robots, or their names (only the count is used).
    side : float
        Lattice spacing / triangle edge [m], > 0.
    heading : float
        Rotation of the pattern [rad], counter-clockwise from +x.

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Constant offsets in the world frame [m].

    """
    n = _count(names_or_n)
    side = positive(side, "side")
    heading = number(heading, "heading")
    m = math.isqrt(n) + 3
    i, j = np.meshgrid(np.arange(-m, m + 1), np.arange(-m, m + 1), indexing="ij")
    lattice = np.stack((i.ravel() + 0.5 * j.ravel(), 0.5 * math.sqrt(3.0) * j.ravel()), axis=1)
    # centroid of (0,0), (1,0), (1/2, sqrt3/2)
    rel = lattice - np.array([0.5, 0.5 / math.sqrt(3.0)])
    rel = np.stack((rel[:, 1], -rel[:, 0]), axis=1)  # rotate by -90 deg: a vertex points to +x
    dist = np.round(np.hypot(rel[:, 0], rel[:, 1]), 9)
    angle = np.round(np.mod(np.arctan2(rel[:, 1], rel[:, 0]) + 1e-9, 2.0 * math.pi), 9)
    chosen = rel[np.lexsort((angle, dist))[:n]]
    chosen = chosen - chosen.mean(axis=0)
    c, s = math.cos(heading), math.sin(heading)
    return side * (chosen @ np.array([[c, s], [-s, c]]))


def formation_radius(offsets: np.ndarray) -> float:
    """Largest offset norm ``max_i |f_i|`` [m] (the leader margin of the formation)."""
    offsets = np.asarray(offsets, dtype=np.float64)
    return float(np.max(np.hypot(offsets[:, 0], offsets[:, 1])))
