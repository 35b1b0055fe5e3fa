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
The obstacle node's work of one period, compiled, from received bytes to bytes to publish.

ROS-free. `read_inputs` decodes the robots' states and the reference (CDR, as
`iasbrr_common.kernels.decode`, in `wiring.obstacle_inputs` order) into the positions the
field reads; `advance` steps the field (`potential.field_step`) and writes the next period's
shifts into the run logs and into preallocated messages (one `cdr.JointCdr.template` per
robot's correction, then the leader's shift), whose bytes go to the publishers as they are.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from iasbrr_common.kernels import Decoder, decode, write_stamp
from iasbrr_common.topics import STATE_READ_SIZES, XY_SIZES

from .potential import FieldState, field_step

__all__ = ["FieldInputs", "FieldOutputs", "read_inputs", "advance", "write_period"]


class FieldInputs(NamedTuple):
    """What the field of one period reads; `read_inputs` fills the first two in place."""

    positions: np.ndarray   # (n, 2) the robots' measured positions [m]
    reference: np.ndarray   # (2,) the virtual leader's nominal position x_d [m]
    centres: np.ndarray     # (steps, k, 2) obstacle centres per period [m]
    radii: np.ndarray       # (k,) obstacle radii [m]
    params: np.ndarray      # `potential.FieldConfig.as_array`
    strategy: int           # `potential` strategy code; -1: the field is off (zero shifts)
    dt: float               # control period [s]
    decoder: Decoder        # `kernels.decode`'s arrays, with the control period [ns]


class FieldOutputs(NamedTuple):
    """The field's state, its run logs and the period's messages (rows: robots, then leader)."""

    state: FieldState
    log_corr: np.ndarray    # (steps, n, 3, 2) each robot's filtered shift and its rates
    log_shift: np.ndarray   # (steps, 3, 2) the leader's
    words: np.ndarray       # (n + 1, 2) uint32 views of the messages' stamps
    items: np.ndarray       # (n + 1, m) float64 views of the messages from byte 4
    slots: np.ndarray       # (3,) int64 the first item's slot of position, velocity, effort
    dt_ns: int              # control period [ns]


@numba.njit(cache=True)
def read_inputs(io, msgs):
    """Fill the positions and the reference from the period's messages; -1, or the bad one."""
    state, xy = STATE_READ_SIZES, XY_SIZES
    n = io.positions.shape[0]
    for i in range(n):
        if decode(msgs[i], io.decoder, state) < 0:
            return i
        io.positions[i, 0] = io.decoder.vectors[0, 0]
        io.positions[i, 1] = io.decoder.vectors[0, 1]
    if decode(msgs[n], io.decoder, xy) < 0:
        return n
    io.reference[0] = io.decoder.vectors[0, 0]
    io.reference[1] = io.decoder.vectors[0, 1]
    return -1


@numba.njit(cache=True)
def write_period(out, k):
    """Log the shifts of period k (the filters' state) and write them into the messages."""
    robot_filters, leader_filter = out.state.robot_filters, out.state.leader_filter
    n = robot_filters.shape[0]
    out.log_corr[k] = robot_filters
    out.log_shift[k] = leader_filter
    for m in range(n + 1):
        rows = leader_filter if m == n else robot_filters[m]
        write_stamp(out.words[m], k, out.dt_ns)
        for r in range(3):                  # position, velocity, effort
            for a in range(2):
                out.items[m, out.slots[r] + a] = rows[r, a]


@numba.njit(cache=True)
def advance(io, out, k):
    """From period k's inputs (`read_inputs`): the field's shifts of period k+1, written."""
    if io.strategy >= 0:
        field_step(io.strategy, io.reference, io.positions, io.centres[k], io.radii, io.params,
                   io.dt, out.state)
    write_period(out, k + 1)
