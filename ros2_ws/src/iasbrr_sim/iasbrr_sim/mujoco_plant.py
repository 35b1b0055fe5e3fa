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
The 3D rigid-body IASBRR in MuJoCo: a second, independent plant behind `backend`'s contract.

The model is generated from the robot's parameters (`robot_mjcf`; every `model.PRESETS` entry,
after `plant.true_params`), never kept as a file (docs/plant-3d.md):

* the body is a free rigid body whose frame origin is the ball centre, mass ``M_b`` with its
  centre of mass ``l`` above it and inertia ``diag(J_xx, J_yy, J_zz)`` about it (``J_yy`` is
  plane x's ``J_b``, ``J_xx`` plane y's; ``J_zz``, absent from the planar model, is that of a
  solid cylinder of the footprint radius, ``M_b body_radius^2 / 2``);
* the ball (mass ``M_k``, inertia ``J_k``) hangs on the body by a ``ball`` joint at its centre:
  the omniwheels are the no-slip wheel-ball idealisation of Kugle's model, so the wheels are
  three torques ``T = W tau`` (`omniwheel.Omniwheels`) on the ball about its centre, the
  reaction on the body. The wheel and rotor inertia ``J_w`` appears as the joint's armature
  ``J_w (r_k/r_w)^2`` (the planar model's ``c``), motor viscous and Coulomb friction as its
  damping ``b_m (r_k/r_w)^2`` and friction loss ``c_m r_k/r_w``;
* the ball touches a floor plane through MuJoCo's soft contact: sliding friction
  `FLOOR_FRICTION`, torsional `TORSIONAL_FRICTION` and rolling friction ``c_k / (M g)``
  (the planar ball-ground Coulomb term as a rolling-resistance torque); the ball-ground and body
  viscous terms ``b_k``, ``b_b`` are torques applied on the ball's and the body's tilt rates;
* a gyro flywheel (``h != 0``) is a rotor on a hinge about the body z axis at the body's centre
  of mass, spinning freely at ``h / J_f``: its gyroscopic torque comes from the physics. Its
  mass and tilt inertia are taken off the body, so the robot's totals are unchanged;
* yaw is held by the drive's third torque direction: a small PD on the body's yaw
  (`YAW_HOLD_RATE`, critically damped), part of the motor torques and their limit.

The planar command ``u`` is in world planes; the drive turns it by the body's yaw into the
body-frame ball torque, adds the yaw hold, maps it to the three motors and scales the whole so
that no motor exceeds ``tau_max`` (``u`` on return is the command applied). The state shown is
the planar one of `iasbrr_sim.orientation`. Each robot is its own `mujoco.MjData` of one
compiled model: robots never touch (collision avoidance is the potential field's job).
"""

from __future__ import annotations

import ctypes
import math
from pathlib import Path
from typing import NamedTuple

import mujoco
import numba
import numpy as np
from numba.core import cgutils, types
from numba.extending import intrinsic

from iasbrr_common.console import InputError

from .model import (N_STATE, PLANE_X, PLANE_Y, STATE_OMEGA, STATE_THETA, STATE_V,
                    STATE_X, RobotParams, planar_bg)
from .omniwheel import Omniwheels
from .orientation import (quat_from_tilts, tilt_accels, tilt_rates, tilts_from_quat,
                          yaw_from_quat)
from .plant import PlantSpec, register_team_step

__all__ = ["FLOOR_FRICTION", "TORSIONAL_FRICTION", "FLYWHEEL_SHARE", "YAW_HOLD_RATE",
           "ModelError", "robot_mjcf", "compile_robot", "MujocoBackend", "set_planar_state",
           "planar_state"]

FLOOR_FRICTION = 0.8        # ball-floor sliding friction coefficient [-]
TORSIONAL_FRICTION = 1e-3   # ball-floor torsional friction [m] (resists ball spin about z)
FLYWHEEL_SHARE = 0.05       # flywheel spin inertia J_f as a share of the body's tilt inertia
FLYWHEEL_MASS_SHARE = 1e-3  # flywheel mass as a share of the body mass (taken off the body)
YAW_HOLD_RATE = 2.0         # natural frequency of the yaw hold [rad/s]
CONTACT_TIMECONST = 0.005   # ball-floor contact time constant [s] (solref)
SETTLE_S = 0.3              # time the rest height is measured over [s]
CONTACT_SOLIMP = "0.99 0.999 0.001"   # ball-floor contact impedance (near-hard rolling)

_BODY, _BALL = 1, 2         # body ids (world is 0)


class ModelError(InputError):
    """A robot MuJoCo cannot simulate: the message names the problem in one line."""


def _inertia(robot: RobotParams, gyro: float) -> tuple[float, ...]:
    """Return the body's ``(M, J_xx, J_yy, J_zz)`` without the flywheel, then ``(m_f, J_f)``."""
    px, py = robot.planes
    j_xx, j_yy = py.J_b, px.J_b
    m_b = px.M_b
    j_zz = 0.5 * m_b * robot.body_radius ** 2
    j_f = FLYWHEEL_SHARE * 0.5 * (j_xx + j_yy) if gyro != 0.0 else 0.0
    m_f = FLYWHEEL_MASS_SHARE * m_b if gyro != 0.0 else 0.0
    return m_b - m_f, j_xx - 0.5 * j_f, j_yy - 0.5 * j_f, j_zz, m_f, j_f


def robot_mjcf(robot: RobotParams, gyro: float, timestep: float) -> str:
    """Return the MJCF of one robot ``robot`` (true parameters) with flywheel momentum ``gyro``."""
    px, py = robot.planes
    for name in ("r_k", "M_k", "J_k", "M_b", "l", "r_w", "J_w", "g", "b_m", "b_k", "b_b", "c_m",
                 "c_k"):
        if getattr(px, name) != getattr(py, name):
            raise ModelError(f"plant.model: mujoco needs one {name} for both planes, got "
                             f"{getattr(px, name)!r} and {getattr(py, name)!r}")
    r_k, ratio = px.r_k, px.r_k / px.r_w
    m_b, j_xx, j_yy, j_zz, m_f, j_f = _inertia(robot, gyro)
    m_total = px.M_b + px.M_k
    rolling = px.c_k / (m_total * px.g)
    condim = 6 if rolling > 0.0 else 4
    friction = f"{FLOOR_FRICTION} {TORSIONAL_FRICTION} {rolling!r}"
    flywheel = "" if j_f == 0.0 else (
        f'<body name="flywheel" pos="0 0 {px.l!r}"><joint name="flywheel" type="hinge" '
        f'axis="0 0 1"/><inertial pos="0 0 0" mass="{m_f!r}" '
        f'diaginertia="{0.5 * j_f!r} {0.5 * j_f!r} {j_f!r}"/></body>')
    motors = "".join(f'<motor name="drive_{a}" joint="drive" gear="{g}"/>' for a, g in
                     (("x", "1 0 0 0 0 0"), ("y", "0 1 0 0 0 0"), ("z", "0 0 1 0 0 0")))
    return f"""<mujoco model="iasbrr">
  <option timestep="{timestep!r}" integrator="implicitfast" gravity="0 0 {-px.g!r}"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 1" condim="{condim}" friction="{friction}"
          solref="{CONTACT_TIMECONST} 1" solimp="{CONTACT_SOLIMP}"/>
    <body name="body" pos="0 0 {r_k!r}">
      <freejoint name="body"/>
      <inertial pos="0 0 {px.l!r}" mass="{m_b!r}" diaginertia="{j_xx!r} {j_yy!r} {j_zz!r}"/>
      <geom name="body" type="capsule" fromto="0 0 {r_k!r} 0 0 {2 * px.l!r}"
            size="{0.5 * robot.body_radius!r}" contype="0" conaffinity="0" mass="0"/>
      <body name="ball">
        <joint name="drive" type="ball" armature="{px.J_w * ratio ** 2!r}"
               damping="{px.b_m * ratio ** 2!r}" frictionloss="{px.c_m * ratio!r}"/>
        <inertial pos="0 0 0" mass="{px.M_k!r}" diaginertia="{px.J_k!r} {px.J_k!r} {px.J_k!r}"/>
        <geom name="ball" type="sphere" size="{r_k!r}" condim="{condim}" friction="{friction}"
              solref="{CONTACT_TIMECONST} 1" solimp="{CONTACT_SOLIMP}" mass="0"/>
      </body>
      {flywheel}
    </body>
  </worldbody>
  <actuator>{motors}</actuator>
</mujoco>
"""


def compile_robot(robot: RobotParams, gyro: float, timestep: float) -> mujoco.MjModel:
    """Compile `robot_mjcf`; MuJoCo's refusal (e.g. a non-physical inertia) is a `ModelError`."""
    try:
        return mujoco.MjModel.from_xml_string(robot_mjcf(robot, gyro, timestep))
    except ValueError as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"plant.model: MuJoCo refused the robot model: {first}") from None


@numba.njit(cache=True)
def _rotate(q, v):
    """Return ``v`` rotated by the unit quaternion ``q`` (w, x, y, z)."""
    w, x, y, z = q
    tx = 2.0 * (y * v[2] - z * v[1])
    ty = 2.0 * (z * v[0] - x * v[2])
    tz = 2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx + y * tz - z * ty, v[1] + w * ty + z * tx - x * tz,
            v[2] + w * tz + x * ty - y * tx)


@numba.njit(cache=True)
def _rotate_back(q, v):
    """Return ``v`` rotated by the inverse of ``q``."""
    return _rotate((q[0], -q[1], -q[2], -q[3]), v)


def planar_state(data: mujoco.MjData, out: np.ndarray) -> None:
    """Write the planar state (2, 4) of the robot in ``data`` (tilts by `orientation`)."""
    _planar_state(data.qpos, data.qvel, out)


@numba.njit(cache=True)
def _planar_state(qpos, qvel, out):
    """Write the planar state rows into ``out``; return the body quaternion and world rate."""
    quat = (qpos[3], qpos[4], qpos[5], qpos[6])
    omega = _rotate(quat, (qvel[3], qvel[4], qvel[5]))
    tx, ty = tilts_from_quat(quat)
    rx, ry = tilt_rates(quat, omega)
    out[PLANE_X, STATE_X], out[PLANE_X, STATE_THETA] = qpos[0], tx
    out[PLANE_X, STATE_V], out[PLANE_X, STATE_OMEGA] = qvel[0], rx
    out[PLANE_Y, STATE_X], out[PLANE_Y, STATE_THETA] = qpos[1], ty
    out[PLANE_Y, STATE_V], out[PLANE_Y, STATE_OMEGA] = qvel[1], ry
    return quat, omega


def set_planar_state(model: mujoco.MjModel, data: mujoco.MjData, state: np.ndarray,
                     height: float, gyro: float) -> None:
    """
    Put the robot at the planar state ``state`` (2, 4): upright yaw, ball rolling without slip.

    ``height`` is the ball centre's rest height [m]; the flywheel spins at ``gyro / J_f``.
    """
    mujoco.mj_resetData(model, data)
    quat = quat_from_tilts(state[PLANE_X, STATE_THETA], state[PLANE_Y, STATE_THETA])
    # tilt_rates is linear in the world angular velocity: solve for it with no yaw rate.
    a = np.array([tilt_rates(quat, (1.0, 0.0, 0.0)), tilt_rates(quat, (0.0, 1.0, 0.0))]).T
    wx, wy = np.linalg.solve(a, [state[PLANE_X, STATE_OMEGA], state[PLANE_Y, STATE_OMEGA]])
    r_k = model.geom_size[model.geom("ball").id, 0]
    vx, vy = state[PLANE_X, STATE_V], state[PLANE_Y, STATE_V]
    data.qpos[:7] = state[PLANE_X, STATE_X], state[PLANE_Y, STATE_X], height, *quat
    data.qpos[7:11] = 1.0, 0.0, 0.0, 0.0
    data.qvel[:3] = vx, vy, 0.0
    data.qvel[3:6] = _rotate_back(quat, (wx, wy, 0.0))
    data.qvel[6:9] = _rotate_back(quat, (-vy / r_k - wx, vx / r_k - wy, 0.0))
    if model.nv > 9:
        data.qvel[9] = gyro / model.body_inertia[model.body("flywheel").id, 2]
    mujoco.mj_forward(model, data)


def _rest_height(model: mujoco.MjModel, gyro: float) -> float:
    """Return the ball centre's height when the upright robot rests on the soft floor [m]."""
    data = mujoco.MjData(model)
    set_planar_state(model, data, np.zeros((2, N_STATE)),
                     model.geom_size[model.geom("ball").id, 0], gyro)
    for _ in range(int(round(SETTLE_S / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return float(data.qpos[2])


class Robots(NamedTuple):
    """The team's MuJoCo data as `_team_step` takes it: C addresses, kept alive by the backend."""

    calls: np.ndarray        # int64 addresses of mj_step1, mj_step2 and the mjModel
    datas: np.ndarray        # (n,) int64 addresses of the robots' mjData
    arrays: np.ndarray       # (n, 6) int64 addresses of their `_ARRAYS`
    sizes: np.ndarray        # nq, nv, nbody, nu of the model


_ARRAYS = ("qpos", "qvel", "qacc", "cvel", "xfrc_applied", "ctrl")     # mjData arrays used


class Drive(NamedTuple):
    """The drive map, the viscous terms and the nominal model, with the step's work buffers."""

    W_inv: np.ndarray        # (3, 3) body-frame ball torque to motor torques
    gains: np.ndarray        # ratio r_k/r_w, tau_max, yaw hold kp and kd
    nominal: np.ndarray      # the nominal model's parameters (`RobotParams.as_array`)
    substeps: int
    # drive torque (3), ball and body external torques (2 + 2), b_k, b_b
    inputs: np.ndarray
    acc: np.ndarray          # (2, 2) [x'', theta''] per plane


class MujocoTeam(NamedTuple):
    """The MuJoCo team as `plant.team_step` takes it."""

    robots: Robots
    drive: Drive
    state: np.ndarray        # (n, 2, 4) the planar state shown


_LIBMUJOCO = next(Path(mujoco.__file__).parent.glob("libmujoco.so*"), None)


def _c_calls(model: mujoco.MjModel) -> np.ndarray:
    """
    Return the `Robots.calls` of ``model``: MuJoCo's own library, the bindings' model.

    Called this way, MuJoCo's warnings still count and print, but a fatal MuJoCo error is not
    turned into a Python exception as the bindings' calls do.
    """
    if _LIBMUJOCO is None:
        raise ModelError(f"plant.model: no libmujoco.so next to {mujoco.__file__}")
    lib = ctypes.CDLL(str(_LIBMUJOCO))
    return np.array([ctypes.cast(lib.mj_step1, ctypes.c_void_p).value,
                     ctypes.cast(lib.mj_step2, ctypes.c_void_p).value, model._address],
                    dtype=np.int64)


@intrinsic
def _mj_call(_typingctx, fn, model, data):
    """Call the MuJoCo function ``void fn(const mjModel*, mjData*)`` at those addresses."""
    def codegen(context, builder, signature, args):
        ptr = cgutils.voidptr_t
        call = cgutils.ir.FunctionType(cgutils.ir.VoidType(), [ptr, ptr])
        builder.call(builder.inttoptr(args[0], call.as_pointer()),
                     [builder.inttoptr(args[1], ptr), builder.inttoptr(args[2], ptr)])
        return context.get_dummy_value()
    return types.void(fn, model, data), codegen


@intrinsic
def _pointer(_typingctx, address):
    """Return the integer ``address`` as a ``void*``."""
    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], cgutils.voidptr_t)
    return types.voidptr(address), codegen


@numba.njit(cache=True)
def _views(robots, i):
    """Return robot ``i``'s `_ARRAYS` as arrays on its mjData's memory."""
    nq, nv, nbody, nu = robots.sizes
    a = robots.arrays[i]
    return (numba.carray(_pointer(a[0]), nq, np.float64),
            numba.carray(_pointer(a[1]), nv, np.float64),
            numba.carray(_pointer(a[2]), nv, np.float64),
            numba.carray(_pointer(a[3]), (nbody, 6), np.float64),
            numba.carray(_pointer(a[4]), (nbody, 6), np.float64),
            numba.carray(_pointer(a[5]), nu, np.float64))


class MujocoBackend:
    """The 3D rigid-body team: one `mujoco.MjData` per robot of one compiled robot model."""

    name = "mujoco"

    def __init__(self, spec: PlantSpec) -> None:
        self.dt, self.substeps = spec.dt, spec.substeps
        self.model = compile_robot(spec.true, spec.gyro, spec.dt / spec.substeps)
        plane = spec.true.planes[0]
        self.height = _rest_height(self.model, spec.gyro)
        j_zz = self.model.body_inertia[_BODY, 2]
        drive = Drive(Omniwheels.from_params(spec.true).W_inv.copy(),
                      np.array([plane.r_k / plane.r_w, spec.true.tau_max,
                                j_zz * YAW_HOLD_RATE ** 2, 2.0 * j_zz * YAW_HOLD_RATE]),
                      spec.nominal.as_array(), spec.substeps,
                      np.array([0.0] * 7 + [plane.b_k, plane.b_b]), np.zeros((2, 2)))
        self.state = np.array(spec.initial, dtype=float)
        self.datas = []
        for i in range(self.state.shape[0]):
            data = mujoco.MjData(self.model)
            set_planar_state(self.model, data, self.state[i], self.height, spec.gyro)
            _planar_state(data.qpos, data.qvel, self.state[i])
            self.datas.append(data)
        m = self.model
        robots = Robots(
            _c_calls(m), np.array([d._address for d in self.datas], dtype=np.int64),
            np.array([[getattr(d, name).ctypes.data for name in _ARRAYS] for d in self.datas],
                     dtype=np.int64).reshape(-1, len(_ARRAYS)),
            np.array([m.nq, m.nv, m.nbody, m.nu], dtype=np.int64))
        self.team = MujocoTeam(robots, drive, self.state)

    def step(self, u: np.ndarray, tau_ext: np.ndarray, residual: np.ndarray) -> None:
        """Integrate one control period with ``u`` held (`backend`'s contract)."""
        _team_step(self.team, u, tau_ext, residual)

    def shutdown(self) -> None:
        """Release the simulation data."""
        self.team = None            # its addresses point into the data
        self.datas.clear()


@numba.njit(cache=True)
def _drive(drive, quat, omega, u):
    """Return the body-frame ball torque for the planar command ``u`` (2,); scales ``u``."""
    ratio, tau_max, yaw_kp, yaw_kd = drive.gains
    yaw = yaw_from_quat(quat)
    yaw_rate = omega[2]
    c, s = math.cos(yaw), math.sin(yaw)
    u_x, u_y = u[PLANE_X], u[PLANE_Y]
    tw_x, tw_y = -ratio * u_y, ratio * u_x
    t0, t1 = c * tw_x + s * tw_y, -s * tw_x + c * tw_y
    t2 = yaw_kp * yaw + yaw_kd * yaw_rate            # its reaction turns the body back
    w = drive.W_inv
    peak = abs(w[0, 0] * t0 + w[0, 1] * t1 + w[0, 2] * t2)
    for m in range(1, 3):
        motor = abs(w[m, 0] * t0 + w[m, 1] * t1 + w[m, 2] * t2)
        if motor > peak:
            peak = motor
    if peak > tau_max:
        scale = tau_max / peak
        u[PLANE_X] *= scale
        u[PLANE_Y] *= scale
        t0, t1, t2 = t0 * scale, t1 * scale, t2 * scale
    return t0, t1, t2


@numba.njit(cache=True)
def _team_step(team, u, tau_ext, residual):
    """
    Integrate every robot one control period with ``u`` held (`MujocoBackend.step`).

    Per robot: the drive torque at the period's start pose, then ``drive.substeps`` MuJoCo
    steps with the torques set between ``mj_step1`` and ``mj_step2`` (`_apply_inputs`); the
    model residual at the first sub-step's accelerations; ``state`` the planar state after.
    """
    robots, drive, state = team
    step1, step2, model = robots.calls
    inputs, acc = drive.inputs, drive.acc
    for i in range(state.shape[0]):
        qpos, qvel, qacc, cvel, xfrc, ctrl = _views(robots, i)
        data = robots.datas[i]
        quat, omega = _planar_state(qpos, qvel, state[i])
        inputs[0], inputs[1], inputs[2] = _drive(drive, quat, omega, u[i])
        # external torques as world torques: a plane-x tilt or roll turns about +y,
        # a plane-y one about -x
        ext = tau_ext[i]
        inputs[3], inputs[4] = -ext[PLANE_Y, 0], ext[PLANE_X, 0]
        inputs[5], inputs[6] = -ext[PLANE_Y, 1], ext[PLANE_X, 1]
        for sub in range(drive.substeps):
            _mj_call(step1, model, data)
            _apply_inputs(qpos, cvel, xfrc, ctrl, inputs)
            _mj_call(step2, model, data)
            if sub == 0:        # the accelerations at the period's start state
                acc[PLANE_X, 1], acc[PLANE_Y, 1] = tilt_accels(
                    quat, omega, _rotate(quat, (qacc[3], qacc[4], qacc[5])))
                acc[PLANE_X, 0], acc[PLANE_Y, 0] = qacc[0], qacc[1]
                _nominal_residual(drive.nominal, state[i], u[i], acc, residual[i])
        _planar_state(qpos, qvel, state[i])


register_team_step(MujocoTeam, _team_step)


@numba.njit(cache=True)
def _apply_inputs(qpos, cvel, xfrc, ctrl, inputs):
    """
    Set the torques of the coming sub-step: external and viscous torques, the drive's.

    ``inputs`` holds the body-frame drive torque on the ball (3), the external world torques on
    the ball and on the body (x, y each) and ``b_k, b_b``; the viscous torques act on the ball's
    and the body's world angular velocities (``cvel``), the drive turns into the ball's frame
    (the joint's quaternion ``qpos[7:11]``, its inverse applied).
    """
    b_k, b_b = inputs[7], inputs[8]
    xfrc[_BALL, 3] = inputs[3] - b_k * cvel[_BALL, 0]
    xfrc[_BALL, 4] = inputs[4] - b_k * cvel[_BALL, 1]
    xfrc[_BODY, 3] = inputs[5] - b_b * cvel[_BODY, 0]
    xfrc[_BODY, 4] = inputs[6] - b_b * cvel[_BODY, 1]
    w, x, y, z = qpos[7], -qpos[8], -qpos[9], -qpos[10]
    v0, v1, v2 = inputs[0], inputs[1], inputs[2]
    tx = 2.0 * (y * v2 - z * v1)
    ty = 2.0 * (z * v0 - x * v2)
    tz = 2.0 * (x * v1 - y * v0)
    ctrl[0] = v0 + w * tx + y * tz - z * ty
    ctrl[1] = v1 + w * ty + z * tx - x * tz
    ctrl[2] = v2 + w * tz + x * ty - y * tx


@numba.njit(cache=True)
def _nominal_residual(nominal, state, u, acc, out):
    """Write ``[d_theta, d_x]`` per plane: the accelerations ``acc`` minus the nominal's."""
    for p in range(2):
        b_th, g_th, b_x, g_x = planar_bg(nominal[p], state[p, STATE_THETA],
                                         state[p, STATE_OMEGA], state[p, STATE_V])
        out[p, 0] = acc[p, 1] - (g_th + b_th * u[p])
        out[p, 1] = acc[p, 0] - (g_x + b_x * u[p])
