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
A controller node's work of one period, compiled, from received bytes to bytes to publish.

ROS-free. `read_inputs` decodes the period's ``sensor_msgs/JointState`` messages (CDR, as
`iasbrr_common.kernels.decode`) into the arrays the law reads and
updates the in-neighbours' acceleration estimates (`lean.neighbour_accel_update`);
`write_outputs` evaluates the law (`laws.robot_law`), writes the period's run-log rows into the
preallocated logs and the command and diagnostics into preallocated messages
(`cdr.JointCdr.template`), whose bytes go to the publisher as they are. The inputs come as one
tuple of bytes, in the order of `wiring.controller_inputs`. The arithmetic is that of the
in-process run, operation for operation: the outputs are bit-identical.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from iasbrr_common.kernels import Decoder, decode, write_stamp
from iasbrr_common.topics import STATE_READ_SIZES, XY_SIZES
from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X

from .bundles import Command, Neighbourhood
from .laws import lyapunov, robot_law
from .lean import neighbour_accel_update

__all__ = ["NodeInputs", "NodeOutputs", "read_inputs", "write_outputs"]


class NodeInputs(NamedTuple):
    """What `read_inputs` fills (in place) and reads; one robot's controller node."""

    own: np.ndarray         # (2, 4) own measured state
    own_offset: np.ndarray  # (3, 2) rows [f_i, f_i', f_i''] incl. the field shift
    offset: np.ndarray      # (2,) formation offset f_i [m]
    nbh: Neighbourhood      # the in-neighbours and the leader's rows (pinned only)
    nb_f: np.ndarray        # (k, 2) formation offsets f_j of the in-neighbours [m]
    nb_v_prev: np.ndarray   # (k, 2) their velocities last used (`neighbour_accel_update`)
    nb_k_prev: np.ndarray   # (k,) int64 period of their last state used; -1: none yet
    nb_source: int          # `laws.nb_accel_options`: estimate of v_j'
    nb_tau: float           # and its filter's time constant [s]
    P_nom: np.ndarray       # (2, N_PARAM) nominal planes
    dt: float               # control period [s]
    decoder: Decoder        # `kernels.decode`'s arrays, with the control period [ns]


class NodeOutputs(NamedTuple):
    """What `write_outputs` writes: the command, run-log rows and the two messages."""

    cmd: Command
    log_u: np.ndarray       # (steps, 2)
    log_motors: np.ndarray  # (steps, 3)
    log_diag: np.ndarray    # (steps, 2, N_DIAG)
    cmd_words: np.ndarray   # uint32 view of the command message's stamp (sec, nanosec)
    cmd_items: np.ndarray   # float64 view of the command message from byte 4
    diag_words: np.ndarray  # the same of the diagnostics message
    diag_items: np.ndarray
    slots: np.ndarray       # int64 [first effort item of cmd, first position item of diag]
    dt_ns: int              # control period [ns]


@numba.njit(cache=True)
def _state(vectors, out):
    """``out`` (2, 4) from a state's position and velocity (`model.state_from_message`)."""
    for p in range(2):
        out[p, STATE_X] = vectors[0, p]
        out[p, STATE_THETA] = vectors[0, 2 + p]
        out[p, STATE_V] = vectors[1, p]
        out[p, STATE_OMEGA] = vectors[1, 2 + p]


@numba.njit(cache=True)
def _offset(vectors, f, out):
    """``out`` (3, 2): the rows ``[f + c, c', c'']`` of an offset and its field shift."""
    for a in range(2):
        out[0, a] = f[a] + vectors[0, a]
        out[1, a] = 0.0 + vectors[1, a]
        out[2, a] = 0.0 + vectors[2, a]


@numba.njit(cache=True)
def read_inputs(io, msgs):
    """
    Fill ``io`` from the period's messages (in `wiring.controller_inputs` order).

    Returns the index of the first malformed message, or -1. An in-neighbour's acceleration
    estimate moves on when its state is of a new period (a repeated one, realtime, keeps it).
    """
    state, xy = STATE_READ_SIZES, XY_SIZES
    if decode(msgs[0], io.decoder, state) < 0:
        return 0
    _state(io.decoder.vectors, io.own)
    if decode(msgs[1], io.decoder, xy) < 0:
        return 1
    _offset(io.decoder.vectors, io.offset, io.own_offset)
    nbh = io.nbh
    for j in range(io.nb_f.shape[0]):
        k_j = decode(msgs[2 + 2 * j], io.decoder, state)
        if k_j < 0:
            return 2 + 2 * j
        _state(io.decoder.vectors, nbh.state[j])
        if k_j != io.nb_k_prev[j]:
            periods = k_j - io.nb_k_prev[j] if io.nb_k_prev[j] >= 0 else 0
            neighbour_accel_update((io.nb_source, io.nb_tau), periods, io.dt, nbh.state[j],
                                   io.nb_v_prev[j], nbh.accel[j], io.P_nom)
            io.nb_k_prev[j] = k_j
        if decode(msgs[3 + 2 * j], io.decoder, xy) < 0:
            return 3 + 2 * j
        _offset(io.decoder.vectors, io.nb_f[j], nbh.offset[j])
    if len(msgs) > 2 + 2 * io.nb_f.shape[0]:        # pinned: the reference plus its shift
        first = 2 + 2 * io.nb_f.shape[0]
        if decode(msgs[first], io.decoder, xy) < 0:
            return first
        nbh.leader[:, :] = io.decoder.vectors[:, :2]
        if decode(msgs[first + 1], io.decoder, xy) < 0:
            return first + 1
        for r in range(3):
            for a in range(2):
                nbh.leader[r, a] = nbh.leader[r, a] + io.decoder.vectors[r, a]
    return -1


@numba.njit(cache=True)
def write_outputs(law, est, io, out, k):
    """
    Evaluate the law of period k, log its rows and write the command and diagnostics messages.

    The command's effort is ``[u, motors]``; the diagnostics' position is ``diag`` row by row,
    then V (`laws.lyapunov`).
    """
    robot_law(law, est, io.own, io.own_offset, io.nbh, out.cmd)
    u, motors, diag = out.cmd
    out.log_u[k] = u
    out.log_motors[k] = motors
    out.log_diag[k] = diag
    write_stamp(out.cmd_words, k, out.dt_ns)
    write_stamp(out.diag_words, k, out.dt_ns)
    c, d = out.slots[0], out.slots[1]
    for a in range(2):
        out.cmd_items[c + a] = u[a]
    for m in range(3):
        out.cmd_items[c + 2 + m] = motors[m]
    n = diag.shape[1]
    for p in range(2):
        for i in range(n):
            out.diag_items[d + p * n + i] = diag[p, i]
    out.diag_items[d + 2 * n] = lyapunov(diag)
