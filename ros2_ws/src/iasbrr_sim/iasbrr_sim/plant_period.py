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
A plant node's work of one period, compiled, from the received command's bytes to bytes.

ROS-free. `plant_period` decodes the command (`iasbrr_common.kernels.decode`), limits it as the
motors do, adds the disturbance torques, integrates the backend's team one period
(`plant.team_step`, either backend), writes the run-log rows and the ground-truth message of
the period in place (`cdr.JointCdr.template`); `write_state` logs the state of a period and
writes its message. The order of operations is that of the in-process run: the outputs are
bit-identical.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from iasbrr_common.kernels import Decoder, decode, write_stamp

from .model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X
from .omniwheel import saturate_planar
from .plant import disturbance_torques, team_step

__all__ = ["PlantIo", "plant_period", "write_state"]


class PlantIo(NamedTuple):
    """What `plant_period` and `write_state` read and write; one robot's plant node."""

    decoder: Decoder
    u: np.ndarray           # (1, 2) the command applied [N m]
    motors: np.ndarray      # (3,) motor torques [N m]
    planar_to_motor: np.ndarray  # (3, 2) the drive
    tau_max: float          # motor torque limit [N m]
    pulses: np.ndarray      # `plant.disturbance_array` of this robot
    tau_ext: np.ndarray     # (1, 2, 2) external torques
    residual: np.ndarray    # (1, 2, 2) the model residual of the period
    dt: float               # control period [s]
    xi_weight: float        # weight of the x row in the lumped uncertainty [rad/m]
    fall_limit: float       # |tilt| that counts as a fall [rad]
    log_u: np.ndarray       # (steps, 2)
    log_residual: np.ndarray  # (steps, 2, 2)
    log_state: np.ndarray   # (steps + 1, 2, 4)
    state_words: np.ndarray  # the state message's stamp (`kernels.template_views`)
    state_items: np.ndarray  # and its float64 slots
    xi_words: np.ndarray    # the same of the uncertainty message
    xi_items: np.ndarray
    slots: np.ndarray       # int64 first items: state position, state velocity, xi position


@numba.njit(cache=True)
def plant_period(io, team, cmd, k):
    """
    Integrate period k, ``[t_k, t_k+1)``, with the command ``cmd`` (bytes; empty: none) held.

    Returns 1 if the robot fell (a |tilt| not below the limit), 0 if not, -1 if ``cmd`` is
    not a JointState with at least two efforts. The uncertainty message of period k is
    written: ``[xi, d_theta, d_x]`` (`plant.lumped`, residual per plane).
    """
    u = io.u[0]
    if len(cmd) == 0:
        u[:] = 0.0
    else:
        if decode(cmd, io.decoder, (-1, -1, -1)) < 0 or io.decoder.counts[2] < 2:
            return -1
        u[0] = io.decoder.vectors[2, 0]
        u[1] = io.decoder.vectors[2, 1]
    saturate_planar(u, io.planar_to_motor, io.tau_max, io.motors)     # the motors' own limit
    disturbance_torques(k * io.dt, io.pulses, 0, io.tau_ext)
    team_step(team, io.u, io.tau_ext, io.residual)       # also the residual of period k
    io.log_u[k] = u                                       # the command the plant applied
    r = io.residual[0]
    io.log_residual[k] = r
    write_stamp(io.xi_words, k, io.decoder.dt_ns)
    at = io.slots[2]
    for p in range(2):
        io.xi_items[at + p] = r[p, 0] + io.xi_weight * r[p, 1]
        io.xi_items[at + 2 + p] = r[p, 0]
        io.xi_items[at + 4 + p] = r[p, 1]
    state = team.state[0]
    upright = (abs(state[0, STATE_THETA]) < io.fall_limit
               and abs(state[1, STATE_THETA]) < io.fall_limit)
    return 0 if upright else 1


@numba.njit(cache=True)
def write_state(io, state, k):
    """Log the state (2, 4) of period k and write its message, ``+ 0.0`` as the in-process run."""
    io.log_state[k] = state
    write_stamp(io.state_words, k, io.decoder.dt_ns)
    pos, vel = io.slots[0], io.slots[1]
    for p in range(2):
        io.state_items[pos + p] = state[p, STATE_X] + 0.0
        io.state_items[pos + 2 + p] = state[p, STATE_THETA] + 0.0
        io.state_items[vel + p] = state[p, STATE_V] + 0.0
        io.state_items[vel + 2 + p] = state[p, STATE_OMEGA] + 0.0
