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

r"""
Planar Lagrangian model of one IASBRR plane: ball, body, virtual omniwheel.

This module is the single place for the robot's sign conventions and physical parameters.

Conventions (defined here, imported everywhere)
-----------------------------------------------
* The robot is modelled as two planar systems (paper Sec. II-A). Plane ``PLANE_X`` (index 0)
  moves the ball along world +x (the paper's sagittal plane), plane ``PLANE_Y`` (index 1) along
  world +y (coronal plane).
* Per plane the state is ``[x, theta, v, omega]`` (``STATE_X`` .. ``STATE_OMEGA``): ball-centre
  position [m], body tilt [rad], ball velocity [m/s], tilt rate [rad/s].
  ``theta > 0`` means the body leans toward the plane's positive direction (+x or +y).
* ``u`` is the virtual-wheel torque of the plane [N m]; positive ``u`` accelerates the ball
  toward the plane's positive direction and pushes the body back (``b_theta < 0 < b_x``).
* Generalised coordinates of the Lagrangian are ``q = [phi, theta]`` with ``x = r_k phi``.

Model (Kugle planar derivation, docs/design.md "Robot model")

.. math::

    M(\theta) \ddot q + C(\theta, \dot\theta)\dot q + G(\theta) + D(\dot q)
    = Q u + \tau_{ext}

with ``M11 = J_k + (M_k + M_b) r_k^2 + c``, ``M12 = M_b l r_k cos(theta) - c``,
``M22 = J_b + M_b l^2 + c``, ``c = J_w r_k^2 / r_w^2``, ``Q = (r_k / r_w) [1, -1]``.
``J_b`` is the body inertia about its own centre of mass. Friction ``D`` is viscous plus a
smoothed Coulomb term at the motor (on the wheel speed ``psi_dot = (r_k/r_w)(phi_dot -
theta_dot)``), at the ball-ground contact (on ``phi_dot``) and on the body (on ``theta_dot``).
Friction coefficients are torques on those rates, so ``b_k`` is in N m s/rad (the Kugle file's
``B_vk r_k phi_dot`` is not dimensionally a torque; we use ``b_k phi_dot``).

The controller's nominal model is paper eq. (1), ``theta'' = b_theta u + g_theta``,
``x'' = b_x u + g_x`` (the paper's ``b_phi, g_phi``), in closed form (`planar_bg`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numba
import numpy as np

__all__ = [
    "PLANE_X", "PLANE_Y", "STATE_X", "STATE_THETA", "STATE_V", "STATE_OMEGA", "N_STATE",
    "PlanarParams", "RobotParams", "PRESETS", "preset", "planar_accel", "planar_bg",
    "planar_energy", "sat_smooth", "state_to_message", "state_from_message",
]

PLANE_X = 0
PLANE_Y = 1
STATE_X = 0
STATE_THETA = 1
STATE_V = 2
STATE_OMEGA = 3
N_STATE = 4

# Index layout of the float array a plane's parameters travel in (numba kernels read it).
(P_RK, P_MK, P_JK, P_MB, P_L, P_JB, P_RW, P_JW, P_G,
 P_BM, P_BK, P_BB, P_CM, P_CK, P_EPS) = range(15)
N_PARAM = 15


@dataclass(frozen=True)
class PlanarParams:
    """Physical parameters of one plane (SI units)."""

    r_k: float      # ball radius [m]
    M_k: float      # ball mass [kg]
    J_k: float      # ball inertia about its centre [kg m^2]
    M_b: float      # body mass [kg]
    l: float        # body COM height above the ball centre [m]
    J_b: float      # body inertia about its COM, about the plane's tilt axis [kg m^2]
    r_w: float      # (virtual) omniwheel radius [m]
    J_w: float      # virtual wheel inertia incl. reflected rotor and gear [kg m^2]
    g: float = 9.81         # gravity [m/s^2]
    b_m: float = 0.0        # motor viscous friction on psi_dot [N m s/rad]
    b_k: float = 0.0        # ball-ground viscous friction on phi_dot [N m s/rad]
    b_b: float = 0.0        # body viscous friction on theta_dot [N m s/rad]
    c_m: float = 0.0        # motor Coulomb friction [N m]
    c_k: float = 0.0        # ball-ground (rolling) Coulomb friction [N m]
    coulomb_eps: float = 1e-2   # smoothing rate of the Coulomb terms [rad/s]

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value):
                raise ValueError(f"{f.name}: must be finite, got {value!r}")
        for name in ("r_k", "M_k", "M_b", "l", "J_b", "r_w", "g", "coulomb_eps"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name}: must be positive, got {getattr(self, name)!r}")
        for name in ("J_k", "J_w", "b_m", "b_k", "b_b", "c_m", "c_k"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name}: must be non-negative, got {getattr(self, name)!r}")

    def as_array(self) -> np.ndarray:
        """Return the parameters in the ``P_*`` index layout used by the numba kernels."""
        return np.array([getattr(self, f.name) for f in fields(self)], dtype=np.float64)


@dataclass(frozen=True)
class RobotParams:
    """A whole robot: one `PlanarParams` per plane plus the drive geometry and limits."""

    planes: tuple[PlanarParams, PlanarParams]
    alpha: float            # omniwheel angle of attack on the ball [rad]
    tau_max: float          # per-motor torque limit at the wheel [N m]
    body_radius: float      # footprint radius used for collision checks [m]

    def as_array(self) -> np.ndarray:
        """Shape (2, N_PARAM): the planes' parameter arrays."""
        return np.stack([p.as_array() for p in self.planes])


def _kugle() -> RobotParams:
    # mindThomas/Kugle-MATLAB Parameters/Constants_Kugle.m (docs/design.md "Robot model").
    r_k, M_k = 0.129, 1.478
    J_k = 2.0 / 3.0 * M_k * (r_k - 0.004) ** 2          # thin shell inside the 4 mm coating
    i_gear = 13.0 / 3.0
    J_w = 9e-4 + i_gear ** 2 * (1.21e-4 + 1.2e-6)      # J_ow + i^2 (J_m + J_gear)
    common = dict(r_k=r_k, M_k=M_k, J_k=J_k, M_b=16.154, l=0.4213, r_w=0.05, J_w=J_w, g=9.82)
    # Motion along x tilts the body about y (J_yy), motion along y about x (J_xx).
    plane_x = PlanarParams(J_b=1.3064, **common)
    plane_y = PlanarParams(J_b=1.2947, **common)
    return RobotParams(planes=(plane_x, plane_y), alpha=np.deg2rad(45.0),
                       tau_max=0.4575 * i_gear, body_radius=0.25)


def _cmu() -> RobotParams:
    # rshum19/ballbot_ctrl_sim models/get_ballbot2D_model_params.m; the CMU inverse-mouse drive
    # acts directly between body and ball, i.e. model A with J_w = 0 and r_w = r_k.
    r = 0.10584
    plane = PlanarParams(r_k=r, M_k=2.437, J_k=0.0174, M_b=51.663, l=0.69, J_b=12.5905,
                         r_w=r, J_w=0.0, g=9.81)
    return RobotParams(planes=(plane, plane), alpha=np.deg2rad(45.0), tau_max=60.0,
                       body_radius=0.3)


PRESETS = {"kugle": _kugle, "cmu": _cmu}


def preset(name: str) -> RobotParams:
    """Nominal parameters of a named robot (``kugle``, the default, or ``cmu``)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ValueError(f"plant.preset: unknown preset {name!r}; "
                         f"choose one of {sorted(PRESETS)}") from None


@numba.njit(cache=True)
def sat_smooth(rate, eps):
    """Smoothed sign ``rate / sqrt(rate^2 + eps^2)`` used for Coulomb friction."""
    return rate / np.sqrt(rate * rate + eps * eps)


@numba.njit(cache=True)
def _mass_and_rhs(P, theta, phi_dot, omega, u, tau_phi, tau_theta):
    """Mass matrix entries and right-hand side ``Q u - C q' - G - D + tau`` of one plane."""
    r_k = P[P_RK]
    ratio = r_k / P[P_RW]
    c = P[P_JW] * ratio * ratio
    mlr = P[P_MB] * P[P_L] * r_k
    s = np.sin(theta)
    m11 = P[P_JK] + (P[P_MK] + P[P_MB]) * r_k * r_k + c
    m12 = mlr * np.cos(theta) - c
    m22 = P[P_JB] + P[P_MB] * P[P_L] * P[P_L] + c
    psi_dot = ratio * (phi_dot - omega)
    motor = P[P_BM] * psi_dot + P[P_CM] * sat_smooth(psi_dot, P[P_EPS])
    ground = P[P_BK] * phi_dot + P[P_CK] * sat_smooth(phi_dot, P[P_EPS])
    h1 = ratio * u + mlr * s * omega * omega - ratio * motor - ground + tau_phi
    h2 = -ratio * u + P[P_MB] * P[P_G] * P[P_L] * s + ratio * motor - P[P_BB] * omega + tau_theta
    return m11, m12, m22, h1, h2


@numba.njit(cache=True)
def planar_accel(P, x_state, u, tau_phi, tau_theta):
    """
    Return the accelerations ``(x'', theta'')`` of one plane by a direct mass-matrix solve.

    ``x_state`` is ``[x, theta, v, omega]``; ``tau_phi``/``tau_theta`` are external generalised
    torques on the ball angle and on the body tilt [N m].
    """
    r_k = P[P_RK]
    m11, m12, m22, h1, h2 = _mass_and_rhs(P, x_state[1], x_state[2] / r_k, x_state[3],
                                          u, tau_phi, tau_theta)
    det = m11 * m22 - m12 * m12
    phi_dd = (m22 * h1 - m12 * h2) / det
    theta_dd = (m11 * h2 - m12 * h1) / det
    return r_k * phi_dd, theta_dd


@numba.njit(cache=True)
def planar_bg(P, theta, omega, v):
    """
    Return the closed forms of paper eq. (1) for one plane: ``(b_theta, g_theta, b_x, g_x)``.

    ``theta'' = b_theta u + g_theta`` and ``x'' = b_x u + g_x`` (docs/design.md "Robot model";
    the paper's ``b_phi, g_phi`` are ``b_x, g_x`` here). Friction of ``P`` is part of ``g``.
    """
    r_k = P[P_RK]
    ratio = r_k / P[P_RW]
    m11, m12, m22, h1, h2 = _mass_and_rhs(P, theta, v / r_k, omega, 0.0, 0.0, 0.0)
    det = m11 * m22 - m12 * m12
    b_theta = -ratio * (m11 + m12) / det
    g_theta = (m11 * h2 - m12 * h1) / det
    b_x = r_k * ratio * (m22 + m12) / det
    g_x = r_k * (m22 * h1 - m12 * h2) / det
    return b_theta, g_theta, b_x, g_x                    # eq. (1)


def planar_energy(P: np.ndarray, x_state: np.ndarray) -> float:
    """Kinetic plus potential energy of one plane [J] (for conservation tests)."""
    r_k, ratio = P[P_RK], P[P_RK] / P[P_RW]
    _, theta, v, omega = x_state
    phi_dot = v / r_k
    com_vel = np.array([v + P[P_L] * np.cos(theta) * omega, -P[P_L] * np.sin(theta) * omega])
    psi_dot = ratio * (phi_dot - omega)
    kinetic = (0.5 * P[P_MK] * v * v + 0.5 * P[P_JK] * phi_dot ** 2
               + 0.5 * P[P_JB] * omega ** 2 + 0.5 * P[P_MB] * com_vel @ com_vel
               + 0.5 * P[P_JW] * psi_dot ** 2)
    return float(kinetic + P[P_MB] * P[P_G] * P[P_L] * np.cos(theta))


def state_to_message(state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return a robot state (2, 4) as the position and velocity of its ``/<robot>/state``.

    The message layout is ``iasbrr_common.topics.STATE_NAMES``: x, y, tilt_x, tilt_y.
    """
    position = np.concatenate([state[:, STATE_X], state[:, STATE_THETA]])
    velocity = np.concatenate([state[:, STATE_V], state[:, STATE_OMEGA]])
    return position, velocity


def state_from_message(position, velocity) -> np.ndarray:
    """Inverse of `state_to_message`."""
    state = np.empty((2, N_STATE))
    state[:, STATE_X], state[:, STATE_THETA] = position[:2], position[2:4]
    state[:, STATE_V], state[:, STATE_OMEGA] = velocity[:2], velocity[2:4]
    return state
