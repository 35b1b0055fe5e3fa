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
The simulated true plant: uncertain robots, gyro coupling, disturbances, RK4 integration.

The controller knows the nominal model (`model.preset`); the plant simulated here differs from it
by body/ball mass, COM height and inertia variations, viscous plus smoothed Coulomb friction, an
optional gyro-stabiliser flywheel and external disturbance torques: the paper's "unknown
frictions, mass variations and model uncertainties" (Sec. I, V), which the learning term has to
absorb as the lumped uncertainty xi.

Gyro stabiliser (docs/design.md "Robot model"; its orientation on the paper's robot is not given):
a flywheel spinning about the body z axis with angular momentum ``h`` [N m s] exerts on the body
``-omega_body x h``. With ``omega_body = (-theta_y', theta_x', 0)`` for small tilts this is a
generalised torque ``-h theta_y'`` on ``theta_x`` and ``+h theta_x'`` on ``theta_y``: gyroscopic,
it does no work and couples the two planes that the controller treats as independent.

Robots do not interact physically, so integrating the team at once and integrating each robot on
its own give bit-identical results: the ROS plant node uses the same kernels on one robot.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import overload

from iasbrr_common.params import setting

from .model import (N_STATE, PLANE_X, STATE_OMEGA, STATE_THETA, STATE_V, RobotParams,
                    planar_accel, planar_bg)

__all__ = ["Friction", "Disturbance", "Uncertainty", "UNCERTAINTY_JSON", "TeamPlant", "PlantSpec",
           "Rk4Work",
           "true_params", "disturbance_array", "disturbance_torques", "team_derivative",
           "team_rk4", "team_model_residual", "team_step", "register_team_step", "lumped",
           "noise_generator", "measurement_noise", "PlantWorkspace"]

TARGET_BALL = 0
TARGET_BODY = 1


@dataclass(frozen=True)
class Friction:
    """Friction of the true plant (the nominal model has none)."""

    b_m: float = setting("motor viscous friction", "N m s/rad", 0.0)
    b_k: float = setting("ball-ground viscous friction", "N m s/rad", 0.0)
    b_b: float = setting("body viscous friction", "N m s/rad", 0.0)
    c_m: float = setting("motor Coulomb friction", "N m", 0.0)
    c_k: float = setting("ball-ground Coulomb friction", "N m", 0.0)
    coulomb_eps: float = setting("rate that smooths the Coulomb sign", "rad/s", 1e-2)


@dataclass(frozen=True)
class Disturbance:
    """A torque pulse ``torque`` [N m] on one robot's ball or body, in one plane."""

    robot: int
    plane: int          # PLANE_X or PLANE_Y
    target: int         # TARGET_BALL or TARGET_BODY
    start: float        # [s]
    duration: float     # [s]
    torque: float       # [N m]


@dataclass(frozen=True)
class Uncertainty:
    """
    How the true plant differs from the nominal one (relative variations are fractions).

    As ROS parameters (`iasbrr_common.params.flatten`) every field is one parameter but
    ``UNCERTAINTY_JSON``, which travels as one JSON string per robot.
    """

    body_mass: float = setting("relative body-mass variation (0.15: +15 %)", "-", 0.0)
    ball_mass: float = setting("relative ball-mass variation", "-", 0.0)
    com_height: float = setting("relative COM-height variation", "-", 0.0)
    body_inertia: float = setting("relative body-inertia variation", "-", 0.0)
    friction: Friction = field(default_factory=Friction)
    gyro_momentum: float = setting("gyro flywheel momentum h = J_f Omega", "N m s", 0.0)
    disturbances: tuple[Disturbance, ...] = ()


UNCERTAINTY_JSON = ("disturbances",)     # Uncertainty fields a parameter file cannot hold


class TeamPlant(NamedTuple):
    """The simulated team as the in-process run's kernel takes it."""

    params: np.ndarray      # (n, 2, N_PARAM) true parameters (`true_params`)
    gyro: np.ndarray        # (n,) flywheel momentum h [N m s]
    pulses: np.ndarray      # (k, 6) disturbance pulses (`disturbance_array`)
    substeps: int           # RK4 sub-steps per control period
    fall_limit: float       # |tilt| that counts as a fall [rad]
    state: np.ndarray       # (n, 2, 4) true state, advanced in place


class PlantSpec(NamedTuple):
    """The team a backend simulates, as the scenario (or the plant node's parameters) give it."""

    true: RobotParams           # the robot integrated (`plant.true_params`)
    nominal: RobotParams        # the controller's model (the residual's reference)
    gyro: float                 # flywheel momentum h [N m s]
    dt: float                   # control period [s]
    substeps: int               # integration sub-steps per period
    initial: np.ndarray         # (n, 2, 4) initial planar states


def team_step(team, u, tau_ext, residual):
    """
    Integrate one control period of a backend's ``team`` in compiled code (`iasbrr_sim.backend`).

    Each backend registers its bundle's implementation with `register_team_step`; from
    Python, call the backend's ``step``.
    """
    raise TypeError("team_step is for compiled code: call the backend's step")


def register_team_step(bundle: type, step) -> None:
    """Make `team_step` of a ``bundle`` (a backend's NamedTuple class) call compiled ``step``."""
    @overload(team_step)
    def _team_step_of(team, u, tau_ext, residual):
        if getattr(team, "instance_class", None) is bundle:
            def call(team, u, tau_ext, residual):
                step(team, u, tau_ext, residual)
            return call
        return None


class Rk4Work(NamedTuple):
    """Work buffers of `team_rk4`, each (n, 2, 4)."""

    k1: np.ndarray
    k2: np.ndarray
    k3: np.ndarray
    k4: np.ndarray
    tmp: np.ndarray


def true_params(nominal: RobotParams, unc: Uncertainty) -> RobotParams:
    """Return the robot the simulator integrates, given the nominal robot and the uncertainty."""
    f = unc.friction
    planes = tuple(
        replace(p, M_b=p.M_b * (1.0 + unc.body_mass), M_k=p.M_k * (1.0 + unc.ball_mass),
                J_k=p.J_k * (1.0 + unc.ball_mass), l=p.l * (1.0 + unc.com_height),
                J_b=p.J_b * (1.0 + unc.body_inertia), b_m=f.b_m, b_k=f.b_k, b_b=f.b_b,
                c_m=f.c_m, c_k=f.c_k, coulomb_eps=f.coulomb_eps)
        for p in nominal.planes)
    return replace(nominal, planes=planes)


def disturbance_array(disturbances: tuple[Disturbance, ...]) -> np.ndarray:
    """Return the rows ``[robot, plane, target, start, end, torque]`` of `disturbance_torques`."""
    rows = [[d.robot, d.plane, d.target, d.start, d.start + d.duration, d.torque]
            for d in disturbances]
    return np.array(rows, dtype=np.float64).reshape(-1, 6)


@numba.njit(cache=True)
def disturbance_torques(t, pulses, robot_offset, out):
    """
    Write the external torques at time ``t``: ``out[r, plane, target]``, robots ``robot_offset..``.

    ``out`` has shape (n, 2, 2); pulses are active on ``start <= t < end``.
    """
    out[:] = 0.0
    n = out.shape[0]
    for k in range(pulses.shape[0]):
        r = int(pulses[k, 0]) - robot_offset
        if 0 <= r < n and pulses[k, 3] <= t < pulses[k, 4]:
            out[r, int(pulses[k, 1]), int(pulses[k, 2])] += pulses[k, 5]


@numba.njit(cache=True)
def _true_accel(params, gyro, state, u, tau_ext, r, p):
    """Return ``(x'', theta'')`` of robot r's plane p in the true plant (gyro, torques in)."""
    # Gyroscopic torque on this plane's tilt from the other plane's tilt rate.
    sign = -1.0 if p == PLANE_X else 1.0
    tau_gyro = sign * gyro[r] * state[r, 1 - p, STATE_OMEGA]
    return planar_accel(params[r, p], state[r, p], u[r, p], tau_ext[r, p, TARGET_BALL],
                        tau_ext[r, p, TARGET_BODY] + tau_gyro)


@numba.njit(cache=True)
def team_model_residual(params, nominal, gyro, state, u, tau_ext, out):
    """
    Write what the controller's nominal model (paper eq. 1) misses, per robot and plane.

    ``out[r, p] = [theta''_true - (g_theta + b_theta u), x''_true - (g_x + b_x u)]`` with the
    true accelerations of the plant at ``state`` under the applied ``u`` (gyro and external
    torques included) and ``b, g`` of the ``nominal`` parameters at the same state
    (`model.planar_bg`). The lumped uncertainty of a control law is a weighted sum of the two
    rows (`iasbrr_control.uncertainty`). out (n, 2, 2).
    """
    for r in range(state.shape[0]):
        for p in range(2):
            x_dd, theta_dd = _true_accel(params, gyro, state, u, tau_ext, r, p)
            s = state[r, p]
            b_th, g_th, b_x, g_x = planar_bg(nominal[r, p], s[STATE_THETA], s[STATE_OMEGA],
                                             s[STATE_V])
            out[r, p, 0] = theta_dd - (g_th + b_th * u[r, p])
            out[r, p, 1] = x_dd - (g_x + b_x * u[r, p])


def lumped(residual: np.ndarray, weight) -> np.ndarray:
    """
    Return the lumped uncertainty ``xi = d_theta + w d_x`` of a law.

    Its sliding variable weighs the ball row by ``w`` (`iasbrr_control.uncertainty.slot_weights`);
    residual (..., 2) with ``[d_theta, d_x]`` last (`team_model_residual`).
    """
    return residual[..., 0] + np.asarray(weight) * residual[..., 1]


@numba.njit(cache=True)
def team_derivative(params, gyro, state, u, tau_ext, out):
    """
    Write the time derivative of the team state.

    params (n, 2, N_PARAM), gyro (n,), state (n, 2, 4), u (n, 2), tau_ext (n, 2, 2) indexed
    ``[robot, plane, TARGET_BALL|TARGET_BODY]``; writes ``out`` (n, 2, 4).
    """
    for r in range(state.shape[0]):
        for p in range(2):
            x_dd, theta_dd = _true_accel(params, gyro, state, u, tau_ext, r, p)
            out[r, p, 0] = state[r, p, STATE_V]
            out[r, p, 1] = state[r, p, STATE_OMEGA]
            out[r, p, 2] = x_dd
            out[r, p, 3] = theta_dd


@numba.njit(cache=True)
def _axpy(out, base, h, k):
    for r in range(base.shape[0]):
        for p in range(2):
            for j in range(N_STATE):
                out[r, p, j] = base[r, p, j] + h * k[r, p, j]


@numba.njit(cache=True)
def team_rk4(params, gyro, state, u, tau_ext, dt, n_sub, work):
    """Advance ``state`` in place by ``dt``: ``n_sub`` RK4 sub-steps, ``u`` held (`Rk4Work`)."""
    k1, k2, k3, k4, tmp = work
    h = dt / n_sub
    for _ in range(n_sub):
        team_derivative(params, gyro, state, u, tau_ext, k1)
        _axpy(tmp, state, 0.5 * h, k1)
        team_derivative(params, gyro, tmp, u, tau_ext, k2)
        _axpy(tmp, state, 0.5 * h, k2)
        team_derivative(params, gyro, tmp, u, tau_ext, k3)
        _axpy(tmp, state, h, k3)
        team_derivative(params, gyro, tmp, u, tau_ext, k4)
        for r in range(state.shape[0]):
            for p in range(2):
                for j in range(N_STATE):
                    state[r, p, j] += (h / 6.0) * (k1[r, p, j] + 2.0 * k2[r, p, j]
                                                   + 2.0 * k3[r, p, j] + k4[r, p, j])


def noise_generator(seed: int, robot: int) -> np.random.Generator:
    """Return the sensor-noise generator of one robot (plant node and in-process run agree)."""
    return np.random.default_rng([seed, robot, 99])


def measurement_noise(rng: np.random.Generator, std: np.ndarray, steps: int) -> np.ndarray:
    """
    Draw the noise of ``steps`` periods, shape (steps, 2, 4); nothing when ``std`` is all zero.

    Drawing k periods at once or one at a time gives the same numbers.
    """
    if not np.any(std > 0):
        return np.zeros((steps, 2, N_STATE))
    return rng.standard_normal((steps, 2, N_STATE)) * std


class PlantWorkspace:
    """Preallocated RK4 buffers for a team of ``n`` robots."""

    def __init__(self, n: int) -> None:
        self.work = Rk4Work(*(np.zeros((n, 2, N_STATE)) for _ in range(5)))
        self.tau_ext = np.zeros((n, 2, 2))

    def step(self, params, gyro, state, u, dt, n_sub) -> None:
        team_rk4(params, gyro, state, u, self.tau_ext, dt, n_sub, self.work)
