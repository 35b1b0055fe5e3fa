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
Repulsive potential field (paper eqs. 38-42) with bounded, smooth reference shifts.

Paper model
-----------
For a robot at ``q`` and a clearance ``rho`` (distance between the surfaces)
with safe radius ``rho0`` (eqs. 39-40)::

    U = 1/2 K (1/rho - 1/rho0)^2   if rho <= rho0,   else 0

and the desired position is shifted by ``u_co = -grad U`` (eqs. 41-42,
``P_doa = P_d + u_co``).  With ``rho = |q - c| - radius`` and
``n = (q - c)/|q - c|`` (unit vector from the obstacle centre to the robot,
pointing away from the obstacle)::

    -grad U = K (1/rho - 1/rho0) (1/rho^2) n

Because the shift is added to a position, ``K`` carries m^4 and the "force"
is a length [m]: it is a trajectory-shaping gain, not a physical force.

Deviations from the paper, on purpose:

* The paper's direction factor ``(q_i - q_obs)/rho`` is a unit vector only if
  ``rho`` is the centre distance, while ``rho`` is defined as the distance to
  the obstacle; here the unit vector ``n`` is used, which makes the shift
  exactly ``-grad U`` for the clearance ``rho``.
* The sum in the paper's ``u_ca`` runs over ``j = 1..n``; ``j = i`` is excluded
  (as in eq. 39).
* ``rho`` is floored at ``rho_min > 0`` (finite shift when touching or
  penetrating), the raw shift is clipped to ``max_shift`` and then smoothed by
  a critically damped second-order filter, so the modified reference and its
  first two derivatives (needed by the controller as ``v*`` and ``a*``) are
  continuous and bounded.  The paper adds the raw, discontinuous-in-slope
  ``u_co`` directly.

Modified reference
------------------
After :func:`field_step`, ``robot_filters[i] = [c_i, c_i_dot, c_i_ddot]`` and
``leader_filter = [c_L, c_L_dot, c_L_ddot]``; the modified reference of
robot ``i`` is ``x_i* = (x_L + c_L) + f_i + c_i`` with velocity
``v_L + c_L_dot + c_i_dot`` and acceleration ``a_L + c_L_ddot + c_i_ddot``
(constant offsets ``f_i``).

All functions decorated with ``numba.njit`` take float64 arrays and run in the
1 kHz simulation loop; :func:`field_step` is the single implementation shared
by the in-process simulation and the obstacle ROS node.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numba
import numpy as np

from iasbrr_common.params import setting
from iasbrr_common.validate import at_most, checked_keys, non_negative, number, positive, vec2


class FieldState(NamedTuple):
    """What :func:`field_step` advances: the shift filters and the last raw shifts."""

    robot_filters: np.ndarray   # (n, 3, 2) per-robot [c_i, c_i_dot, c_i_ddot], in place
    leader_filter: np.ndarray   # (3, 2) leader [c_L, c_L_dot, c_L_ddot], in place
    robot_raw: np.ndarray       # (n, 2) each robot's clipped raw shift [m], overwritten
    leader_raw: np.ndarray      # (2,) the leader's clipped raw shift [m], overwritten

    @classmethod
    def zeros(cls, n: int) -> FieldState:
        """Return the state of ``n`` robots before the first step."""
        return cls(np.zeros((n, 3, 2)), np.zeros((3, 2)), np.zeros((n, 2)), np.zeros(2))


STRATEGY_FORMATION = 0
STRATEGY_INDEPENDENT = 1
STRATEGIES = {"formation": STRATEGY_FORMATION, "independent": STRATEGY_INDEPENDENT}

# Layout of the parameter vector produced by FieldConfig.as_array().
P_K_OA = 0
P_K_CA = 1
P_RHO0_OA = 2
P_RHO0_CA = 3
P_RHO_MIN = 4
P_MAX_SHIFT = 5
P_ROBOT_RADIUS = 6
P_FILTER_OMEGA = 7
P_MAX_RATE = 8
P_MAX_ACCEL = 9
P_LEADER_MARGIN = 10
N_PARAMS = 11


# ------------------------------------------------------------ numba kernels
@numba.njit(cache=True)
def _add_pair_shift(dx, dy, radius, K, rho0, rho_min, fallback_x, out):
    """
    Add the shift of one repulsor to ``out``; return its potential.

    ``(dx, dy) = q - c`` [m], clearance ``rho = |q - c| - radius``.  For
    coincident centres the direction is ``(fallback_x, 0)``.
    """
    dist = math.sqrt(dx * dx + dy * dy)
    rho = dist - radius
    if rho > rho0:
        return 0.0
    if dist > 0.0:
        nx = dx / dist
        ny = dy / dist
    else:
        nx = fallback_x
        ny = 0.0
    r = max(rho, rho_min)
    g = 1.0 / r - 1.0 / rho0
    mag = K * g / (r * r)  # eq. (41), one term: K (1/rho - 1/rho0) / rho^2
    out[0] += mag * nx
    out[1] += mag * ny
    return 0.5 * K * g * g  # eqs. (39)-(40), one term


@numba.njit(cache=True)
def repulsive_shift(q, centres, radii, K, rho0, rho_min, out):
    """
    Sum the obstacle shifts ``-grad U_oa`` at ``q`` into ``out`` (eqs. 40-41).

    Parameters
    ----------
    q : float64 array, shape (2,)
        Position of the repelled point [m].
    centres : float64 array, shape (k, 2)
        Obstacle centres [m].
    radii : float64 array, shape (k,)
        Obstacle radius plus robot radius (plus any margin) [m]; the clearance
        is ``rho = |q - c| - radii``.
    K : float
        Gain [m^4].
    rho0 : float
        Safe radius [m]; no shift for ``rho > rho0``.
    rho_min : float
        Floor of ``rho`` [m], ``0 < rho_min < rho0``.
    out : float64 array, shape (2,)
        Overwritten with the shift [m], pointing away from the obstacles.
        If ``q`` coincides with a centre, that obstacle pushes along +x.

    Returns
    -------
    float
        Potential ``U_oa`` [m^2] (with the floored ``rho``).

    """
    if not 0.0 < rho_min < rho0:
        raise ValueError("repulsive_shift: need 0 < rho_min < rho0")
    out[0] = 0.0
    out[1] = 0.0
    U = 0.0
    for k in range(centres.shape[0]):
        U += _add_pair_shift(q[0] - centres[k, 0], q[1] - centres[k, 1], radii[k], K, rho0,
                             rho_min, 1.0, out)
    return U


@numba.njit(cache=True)
def robot_robot_shift(i, positions, robot_radius, K_ca, rho0_ca, rho_min, out):
    """
    Inter-robot shift ``-grad U_ca`` of robot ``i`` (eq. 39, ``j != i``).

    Parameters
    ----------
    i : int
        Index of the repelled robot.
    positions : float64 array, shape (n, 2)
        Robot positions [m].
    robot_radius : float
        Body radius [m]; clearance ``rho = |q_i - q_j| - 2 robot_radius``.
    K_ca : float
        Gain [m^4].
    rho0_ca : float
        Safe radius [m].
    rho_min : float
        Floor of ``rho`` [m], ``0 < rho_min < rho0_ca``.
    out : float64 array, shape (2,)
        Overwritten with the shift [m].  For coincident robots the
        direction is +x for ``i > j`` and -x for ``i < j`` (antisymmetric).

    Returns
    -------
    float
        Potential ``U_ca`` of robot ``i`` [m^2].

    """
    if not 0.0 < rho_min < rho0_ca:
        raise ValueError("robot_robot_shift: need 0 < rho_min < rho0_ca")
    out[0] = 0.0
    out[1] = 0.0
    U = 0.0
    for j in range(positions.shape[0]):
        if j == i:
            continue
        fallback = 1.0 if i > j else -1.0
        U += _add_pair_shift(
            positions[i, 0] - positions[j, 0],
            positions[i, 1] - positions[j, 1],
            2.0 * robot_radius, K_ca, rho0_ca, rho_min, fallback, out,
        )
    return U


@numba.njit(cache=True)
def clip_norm(vec2, max_norm):
    """
    Scale ``vec2`` (shape (2,)) in place so that ``|vec2| <= max_norm``.

    Returns the norm before clipping.
    """
    norm = math.sqrt(vec2[0] * vec2[0] + vec2[1] * vec2[1])
    if norm > max_norm:
        scale = max_norm / norm
        vec2[0] *= scale
        vec2[1] *= scale
    return norm


@numba.njit(cache=True)
def filter_step(state, u, omega, dt, max_rate, max_accel):
    """
    Advance the critically damped shift filter by ``dt`` (in place).

    Per axis ``c_ddot = omega^2 (u - c) - 2 omega c_dot`` with ``u`` held
    constant over the step.  With ``e = c - u`` the exact solution for the
    double pole ``-omega`` is::

        e(dt)     = (e0 + (e0_dot + omega e0) dt) exp(-omega dt)
        e_dot(dt) = (e0_dot - omega (e0_dot + omega e0) dt) exp(-omega dt)

    so the update is step-size consistent (one step of ``dt`` equals two of
    ``dt/2`` for constant ``u``) and unconditionally stable.

    Optional clamps (pass ``inf`` to disable), applied after the exact
    update, make the step no longer exact:

    * ``max_accel``: the velocity change over the step is limited to
      ``max_accel * dt`` (norm), then ``c`` is re-integrated with the
      trapezoidal rule;
    * ``max_rate``: ``|c_dot|`` (norm) is limited to ``max_rate``, ``c``
      re-integrated likewise;
    * the reported ``c_ddot`` is finally clipped to ``max_accel`` (norm).

    Parameters
    ----------
    state : float64 array, shape (3, 2)
        Rows ``[c, c_dot, c_ddot]`` [m, m/s, m/s^2]; updated in place, the
        last row becomes the ODE acceleration at the new time.
    u : float64 array, shape (2,)
        Input (raw shift) [m].
    omega : float
        Natural frequency [rad/s], > 0.
    dt : float
        Step [s], >= 0.
    max_rate : float
        Bound on ``|c_dot|`` [m/s].
    max_accel : float
        Bound on ``|c_ddot|`` [m/s^2].

    """
    decay = math.exp(-omega * dt)
    c0x = state[0, 0]
    c0y = state[0, 1]
    v0x = state[1, 0]
    v0y = state[1, 1]
    ex = c0x - u[0]
    ey = c0y - u[1]
    bx = v0x + omega * ex
    by = v0y + omega * ey
    cx = u[0] + (ex + bx * dt) * decay
    cy = u[1] + (ey + by * dt) * decay
    vx = (v0x - omega * bx * dt) * decay
    vy = (v0y - omega * by * dt) * decay
    dvx = vx - v0x
    dvy = vy - v0y
    dv = math.sqrt(dvx * dvx + dvy * dvy)
    if dv > max_accel * dt:
        scale = max_accel * dt / dv
        vx = v0x + dvx * scale
        vy = v0y + dvy * scale
        cx = c0x + 0.5 * (v0x + vx) * dt
        cy = c0y + 0.5 * (v0y + vy) * dt
    speed = math.sqrt(vx * vx + vy * vy)
    if speed > max_rate:
        scale = max_rate / speed
        vx *= scale
        vy *= scale
        cx = c0x + 0.5 * (v0x + vx) * dt
        cy = c0y + 0.5 * (v0y + vy) * dt
    ax = omega * omega * (u[0] - cx) - 2.0 * omega * vx
    ay = omega * omega * (u[1] - cy) - 2.0 * omega * vy
    accel = math.sqrt(ax * ax + ay * ay)
    if accel > max_accel:
        ax *= max_accel / accel
        ay *= max_accel / accel
    state[0, 0] = cx
    state[0, 1] = cy
    state[1, 0] = vx
    state[1, 1] = vy
    state[2, 0] = ax
    state[2, 1] = ay


@numba.njit(cache=True)
def field_step(strategy_code, leader_pos, robot_positions, obstacle_centres, obstacle_radii,
               params, dt, state):
    """
    One team-level avoidance step: raw shifts (clipped) and filter updates.

    Parameters
    ----------
    strategy_code : int
        :data:`STRATEGY_FORMATION` -- obstacles act on the virtual leader
        only (the paper's second simulation: detection at the virtual leader,
        the formation shifts as a whole), evaluated at the modified leader
        reference ``leader_pos + c_L`` with clearance
        ``|q - c| - (radius + robot_radius + leader_margin)``; robots get
        only the inter-robot shift.
        :data:`STRATEGY_INDEPENDENT` -- obstacles and the inter-robot shift
        act on each robot at its own position; the leader filter is held at
        zero.
    leader_pos : float64 array, shape (2,)
        Nominal virtual-leader position ``x_L(t)`` [m].
    robot_positions : float64 array, shape (n, 2)
        Measured robot positions [m].
    obstacle_centres : float64 array, shape (k, 2)
        Obstacle centres at the current time [m].
    obstacle_radii : float64 array, shape (k,)
        Physical obstacle radii [m] (the robot radius is added here).
    params : float64 array, shape (N_PARAMS,)
        From :meth:`FieldConfig.as_array`.
    dt : float
        Step [s].
    state : FieldState
        The filters (updated in place) and the raw shifts (overwritten).

    """
    robot_filters, leader_filter, robot_raw_out, leader_raw_out = state
    if strategy_code != STRATEGY_FORMATION and strategy_code != STRATEGY_INDEPENDENT:
        raise ValueError("field_step: unknown strategy code")
    K_oa = params[P_K_OA]
    K_ca = params[P_K_CA]
    rho0_oa = params[P_RHO0_OA]
    rho0_ca = params[P_RHO0_CA]
    rho_min = params[P_RHO_MIN]
    max_shift = params[P_MAX_SHIFT]
    robot_radius = params[P_ROBOT_RADIUS]
    omega = params[P_FILTER_OMEGA]
    max_rate = params[P_MAX_RATE]
    max_accel = params[P_MAX_ACCEL]
    leader_margin = params[P_LEADER_MARGIN]
    tmp = np.empty(2)
    radii = obstacle_radii + robot_radius
    for i in range(robot_positions.shape[0]):
        raw = robot_raw_out[i]
        robot_robot_shift(i, robot_positions, robot_radius, K_ca, rho0_ca, rho_min, raw)  # u_ca
        if strategy_code == STRATEGY_INDEPENDENT:
            repulsive_shift(robot_positions[i], obstacle_centres, radii, K_oa, rho0_oa, rho_min,
                            tmp)  # u_oa
            raw[0] += tmp[0]
            raw[1] += tmp[1]
        clip_norm(raw, max_shift)
        filter_step(robot_filters[i], raw, omega, dt, max_rate, max_accel)
    if strategy_code == STRATEGY_FORMATION:
        tmp[0] = leader_pos[0] + leader_filter[0, 0]
        tmp[1] = leader_pos[1] + leader_filter[0, 1]
        repulsive_shift(tmp, obstacle_centres, radii + leader_margin, K_oa, rho0_oa, rho_min,
                        leader_raw_out)
        clip_norm(leader_raw_out, max_shift)
        filter_step(leader_filter, leader_raw_out, omega, dt, max_rate, max_accel)
    else:
        leader_raw_out[:] = 0.0
        leader_filter[:, :] = 0.0


# ------------------------------------------------------------- obstacles
def _set(instance, key: str, value) -> None:
    """Normalise a field of a frozen dataclass in ``__post_init__``."""
    object.__setattr__(instance, key, value)


MOTIONS = ("static", "linear", "circle")


@dataclass(frozen=True)
class Obstacle:
    """
    A disc obstacle in the XY plane.

    Parameters
    ----------
    name : str
        Unique name.
    position : (float, float)
        Centre at ``t = 0`` [m].
    radius : float
        Radius [m], >= 0 (0 = point obstacle).
    velocity : (float, float)
        Constant velocity [m/s]; only for ``motion="linear"``:
        ``c(t) = position + velocity t``.
    motion : {"static", "linear", "circle"}
        Motion model.
    circle_center : (float, float) or None
        Centre of the circular path [m] (required for ``"circle"``).
    circle_radius : float or None
        Radius of the circular path [m]; if None, ``|position - circle_center|``.
        ``position`` fixes the initial phase
        ``phi0 = atan2(position - circle_center)``:
        ``c(t) = circle_center + circle_radius [cos, sin](phi0 + angular_speed t)``.
    angular_speed : float or None
        Angular speed of the circular path [rad/s], CCW positive (required
        for ``"circle"``).

    """

    name: str = setting("unique name (default obstacle_<k>)", "")
    position: tuple[float, float] = setting("centre at t = 0", "m")
    radius: float = setting("radius (0: a point)", "m")
    velocity: tuple[float, float] = setting("constant velocity of a linear motion", "m/s",
                                            (0.0, 0.0))
    motion: str = setting("motion model: static, linear or circle", "", "static")
    circle_center: tuple[float, float] | None = setting(
        "centre of the circular path (required for circle)", "m", None)
    circle_radius: float | None = setting(
        "radius of the circular path; unset: |position - circle_center|", "m", None)
    angular_speed: float | None = setting(
        "angular speed of the circular path, > 0 counter-clockwise (required for circle)",
        "rad/s", None)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"name: expected a non-empty string, got {self.name!r}")
        _set(self, "position", vec2(self.position, "position"))
        _set(self, "radius", non_negative(self.radius, "radius"))
        _set(self, "velocity", vec2(self.velocity, "velocity"))
        if self.motion not in MOTIONS:
            raise ValueError(f"motion: unknown {self.motion!r} (allowed: {', '.join(MOTIONS)})")
        if self.motion != "linear" and self.velocity != (0.0, 0.0):
            raise ValueError(f"velocity: only allowed with motion 'linear', not {self.motion!r}")
        circle_keys = ("circle_center", "circle_radius", "angular_speed")
        if self.motion != "circle":
            for key in circle_keys:
                if getattr(self, key) is not None:
                    raise ValueError(
                        f"{key}: only allowed with motion 'circle', not {self.motion!r}")
            return
        for key in ("circle_center", "angular_speed"):
            if getattr(self, key) is None:
                raise ValueError(f"{key}: missing (required for motion 'circle')")
        _set(self, "circle_center", vec2(self.circle_center, "circle_center"))
        _set(self, "angular_speed", number(self.angular_speed, "angular_speed"))
        arm = math.hypot(self.position[0] - self.circle_center[0],
                         self.position[1] - self.circle_center[1])
        if arm == 0.0:
            raise ValueError(
                "position: must differ from circle_center (it sets the initial phase)")
        if self.circle_radius is None:
            _set(self, "circle_radius", arm)
        else:
            _set(self, "circle_radius", positive(self.circle_radius, "circle_radius"))

    def positions(self, t) -> np.ndarray:
        """Centre at time ``t`` [s]: shape (2,) for a scalar, (N, 2) for shape (N,)."""
        arr = np.asarray(t, dtype=np.float64)
        if arr.ndim > 1:
            raise ValueError(f"t: expected a scalar or a 1-D array, got shape {arr.shape}")
        ts = np.atleast_1d(arr)
        p = np.asarray(self.position)
        if self.motion == "static":
            out = np.broadcast_to(p, (ts.size, 2)).copy()
        elif self.motion == "linear":
            out = p[None, :] + ts[:, None] * np.asarray(self.velocity)[None, :]
        else:
            centre = np.asarray(self.circle_center)
            phi = math.atan2(p[1] - centre[1], p[0] - centre[0]) + self.angular_speed * ts
            out = centre[None, :] + self.circle_radius * np.stack((np.cos(phi), np.sin(phi)),
                                                                  axis=1)
        return out[0] if arr.ndim == 0 else out


def centres(obstacles: Sequence[Obstacle], t: np.ndarray) -> np.ndarray:
    """Return the centres of ``obstacles`` at the times ``t`` (1-D), shape (len(t), k, 2) [m]."""
    out = np.zeros((len(t), len(obstacles), 2))
    for j, obstacle in enumerate(obstacles):
        out[:, j] = obstacle.positions(t)
    return out


def obstacles_from_list(items, where: str = "obstacles") -> tuple[Obstacle, ...]:
    """
    Build obstacles from a list of mappings with the :class:`Obstacle` fields.

    ``name`` defaults to ``"obstacle_<k>"``; ``position`` and ``radius`` are
    required.

    Raises
    ------
    ValueError
        Naming the entry and key, e.g. ``"obstacles[1].radius: missing"``.

    """
    if isinstance(items, (str, bytes, Mapping)) or not isinstance(items, Sequence):
        raise ValueError(f"{where}: expected a list of mappings, got {type(items).__name__}")
    at_most(len(items), where, "obstacles", f"{len(items)} obstacles")
    allowed = [f.name for f in fields(Obstacle)]
    result: list[Obstacle] = []
    for k, item in enumerate(items):
        here = f"{where}[{k}]"
        checked_keys(item, allowed, ["position", "radius"], here)
        spec = dict(item)
        spec.setdefault("name", f"obstacle_{k}")
        if any(o.name == spec["name"] for o in result):
            raise ValueError(f"{here}.name: duplicate {spec['name']!r}")
        try:
            result.append(Obstacle(**spec))
        except ValueError as exc:
            raise ValueError(f"{here}.{exc}") from None
    return tuple(result)


# ----------------------------------------------------------------- config
def _gain_for(shift: float, rho: float, rho0: float) -> float:
    """Gain K [m^4] giving a shift of ``shift`` [m] at clearance ``rho``."""
    return shift * rho * rho / (1.0 / rho - 1.0 / rho0)


@dataclass(frozen=True)
class FieldConfig:
    """
    Parameters of the avoidance field (SI units).

    Defaults are chosen for ball robots with a ~0.13 m ball and ~0.2 m body
    radius (paper gives no values): ``robot_radius = 0.25`` m; obstacle safe
    radius ``rho0_oa = 0.6`` m with ``K_oa`` such that the shift is 0.3 m at
    ``rho = rho0_oa/2``; inter-robot safe radius ``rho0_ca = 0.3`` m (with
    0.3 m shift at ``rho0_ca/2``) so that formations with spacing above
    ``2 robot_radius + rho0_ca = 0.8`` m (e.g. the 1 m triangle) do not push
    themselves apart permanently (two robots do not repel beyond
    ``2 robot_radius + rho0_ca``).
    ``max_shift = 1.5`` m: in the "formation" strategy the leader-level shift
    must reach about obstacle radius + robot radius + formation radius; with
    1.0 m a 1 m triangle driving at 0.3 m/s past a 0.3 m obstacle 0.15 m off
    its path penetrates by 0.09 m, with 1.5 m it keeps 0.23 m clearance.
    Shift filter ``filter_omega = 1.5`` rad/s, ``max_rate = 0.4`` m/s,
    ``max_accel = 0.3`` m/s^2: the controller (theta* = 0) tracks reference
    accelerations of a few tenths of m/s^2, ~1-2 m/s^2 make the robots fall.
    The shipped ``*_obstacles`` scenarios also widen the obstacle field
    (``rho0_oa = 0.65`` m, 1.0 m shift at ``rho0_oa/2``) so that this gentle
    shift starts early enough.

    Parameters
    ----------
    K_oa, K_ca : float
        Obstacle / inter-robot gains [m^4] (eqs. 39-40), > 0.
    rho0_oa, rho0_ca : float
        Safe radii [m], > 0.
    rho_min : float
        Clearance floor [m], ``0 < rho_min < min(rho0_oa, rho0_ca)``.
    max_shift : float
        Bound on the norm of each raw shift [m].
    robot_radius : float
        Robot body radius [m].
    filter_omega : float
        Natural frequency of the shift filter [rad/s].
    max_rate, max_accel : float
        Bounds on the filtered shift rate [m/s] and acceleration [m/s^2];
        ``inf`` disables a bound.
    strategy : {"formation", "independent"}
        See :func:`field_step`.
    leader_margin : float
        Added to the obstacle radii seen by the virtual leader in the
        "formation" strategy [m]; the caller sets it to the formation radius
        ``max_i |f_i|`` so that the nearest robot, not the centroid, keeps the
        clearance.

    """

    K_oa: float = setting("obstacle gain, eq. (39)", "m^4", _gain_for(0.3, 0.3, 0.6))
    K_ca: float = setting("inter-robot gain, eq. (40)", "m^4", _gain_for(0.3, 0.15, 0.3))
    rho0_oa: float = setting("obstacle safe radius", "m", 0.6)
    rho0_ca: float = setting("inter-robot safe radius", "m", 0.3)
    rho_min: float = setting("clearance floor", "m", 0.05)
    max_shift: float = setting("bound on each raw shift", "m", 1.5)
    robot_radius: float = setting("robot body radius", "m", 0.25)
    filter_omega: float = setting("natural frequency of the shift filter", "rad/s", 1.5)
    max_rate: float = setting("bound on the filtered shift rate", "m/s", 0.4)
    max_accel: float = setting("bound on the filtered shift acceleration", "m/s^2", 0.3)
    strategy: str = setting(
        "formation (shift the whole formation) or independent (each robot)", "", "formation")
    leader_margin: float = setting(
        "added to the obstacle radii seen by the virtual leader", "m", 0.0)

    def __post_init__(self) -> None:
        for key in ("K_oa", "K_ca", "rho0_oa", "rho0_ca", "rho_min", "max_shift", "robot_radius",
                    "filter_omega"):
            _set(self, key, positive(getattr(self, key), key))
        for key in ("max_rate", "max_accel"):
            _set(self, key, positive(getattr(self, key), key, allow_inf=True))
        _set(self, "leader_margin", non_negative(self.leader_margin, "leader_margin"))
        if self.rho_min >= min(self.rho0_oa, self.rho0_ca):
            raise ValueError(
                f"rho_min: must be < rho0_oa and rho0_ca, got {self.rho_min} "
                f"(rho0_oa={self.rho0_oa}, rho0_ca={self.rho0_ca})"
            )
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy: unknown {self.strategy!r} "
                             f"(allowed: {', '.join(STRATEGIES)})")

    @classmethod
    def from_dict(cls, d: Mapping, where: str = "field") -> FieldConfig:
        """Build from a mapping of field names (all optional); errors name ``where.key``."""
        checked_keys(d, [f.name for f in fields(cls)], [], where)
        try:
            return cls(**d)
        except ValueError as exc:
            raise ValueError(f"{where}.{exc}") from None

    @property
    def strategy_code(self) -> int:
        """:data:`STRATEGY_FORMATION` or :data:`STRATEGY_INDEPENDENT`."""
        return STRATEGIES[self.strategy]

    def obstacle_safe_radius(self, radius: float) -> float:
        """
        Distance [m] from an obstacle's centre within which a robot's centre feels its field.

        It is ``radius + robot_radius + rho0_oa`` for an obstacle of ``radius``.
        """
        return radius + self.robot_radius + self.rho0_oa

    def as_array(self) -> np.ndarray:
        """Parameter vector (float64, shape (N_PARAMS,)) in the ``P_*`` layout."""
        params = np.empty(N_PARAMS)
        params[P_K_OA] = self.K_oa
        params[P_K_CA] = self.K_ca
        params[P_RHO0_OA] = self.rho0_oa
        params[P_RHO0_CA] = self.rho0_ca
        params[P_RHO_MIN] = self.rho_min
        params[P_MAX_SHIFT] = self.max_shift
        params[P_ROBOT_RADIUS] = self.robot_radius
        params[P_FILTER_OMEGA] = self.filter_omega
        params[P_MAX_RATE] = self.max_rate
        params[P_MAX_ACCEL] = self.max_accel
        params[P_LEADER_MARGIN] = self.leader_margin
        return params
