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
What the nodes' compiled periods share: JointState bytes in compiled code, and entry points.

ROS-free. `decode` reads a received ``sensor_msgs/JointState`` (CDR, as `cdr` describes it,
either byte order) in compiled code; `write_stamp` stamps a message made by
`cdr.JointCdr.template`, written in place; `compiled` returns a kernel's entry point for fixed
argument types.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

__all__ = ["MAX_ITEMS", "Decoder", "decoder", "decode", "write_stamp", "compiled",
           "template_views"]

MAX_ITEMS = 8           # longest vector `decode` reads (a state: 4)


class Decoder(NamedTuple):
    """`decode`'s output and work arrays, and the control period that maps stamps to periods."""

    vectors: np.ndarray     # (3, MAX_ITEMS) the message's position, velocity, effort
    counts: np.ndarray      # (3,) int64 their lengths
    work: np.ndarray        # (MAX_ITEMS,) float64 items being decoded
    work_bytes: np.ndarray  # uint8 view of ``work``
    dt_ns: int              # control period [ns]


def decoder(dt_ns: int) -> Decoder:
    """Return a `Decoder` for a control period of ``dt_ns`` nanoseconds."""
    work = np.zeros(MAX_ITEMS)
    return Decoder(np.zeros((3, MAX_ITEMS)), np.zeros(3, dtype=np.int64), work,
                   work.view(np.uint8), dt_ns)


def template_views(msg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the stamp (uint32 sec, nanosec) and the float64 slots of a message template.

    ``msg`` may be a stack of templates of one layout (one per row): the views are then per row.
    """
    size = msg.shape[-1]
    return msg[..., 4:12].view("<u4"), msg[..., 4:4 + 8 * ((size - 4) // 8)].view("<f8")


@numba.njit(cache=True)
def _u32(data, at, little):
    b0, b1 = np.int64(data[at]), np.int64(data[at + 1])
    b2, b3 = np.int64(data[at + 2]), np.int64(data[at + 3])
    if little:
        return b0 | (b1 << 8) | (b2 << 16) | (b3 << 24)
    return b3 | (b2 << 8) | (b1 << 16) | (b0 << 24)


@numba.njit(cache=True)
def decode(data, dec, sizes):
    """
    Decode a JointState into ``dec`` (vectors, counts); return its period, or -1 if malformed.

    Malformed: shorter than its counts say, or vector lengths other than ``sizes`` (a size
    below 0 takes any length up to `MAX_ITEMS`).
    """
    n_data = len(data)
    if n_data < 16:
        return -1
    little = data[1] == 1
    o = 8 + 4 + _u32(data, 12, little)      # data offset after frame_id
    o += -o % 4
    if 4 + o + 4 > n_data:
        return -1
    n_names = _u32(data, 4 + o, little)
    o += 4
    for _ in range(n_names):
        o += -o % 4
        if 4 + o + 4 > n_data:
            return -1
        o += 4 + _u32(data, 4 + o, little)
    for v in range(3):
        o += -o % 4
        if 4 + o + 4 > n_data:
            return -1
        n = _u32(data, 4 + o, little)
        o += 4
        if n > MAX_ITEMS or (sizes[v] >= 0 and n != sizes[v]):
            return -1
        if n:
            o += -o % 8
        if 4 + o + 8 * n > n_data:
            return -1
        for i in range(8 * n):
            src = 4 + o + (i if little else i - i % 8 + 7 - i % 8)
            dec.work_bytes[i] = data[src]
        for i in range(n):
            dec.vectors[v, i] = dec.work[i]
        dec.counts[v] = n
        o += 8 * n
    sec = _u32(data, 4, little)
    if sec >= 2 ** 31:
        sec -= 2 ** 32
    t = sec * 1_000_000_000 + _u32(data, 8, little)
    return (t + dec.dt_ns // 2) // dec.dt_ns          # `topics.step_of`


@numba.njit(cache=True)
def write_stamp(words, k, dt_ns):
    """Stamp a message template (its `template_views` words) with period k (`topics.stamp_of`)."""
    t = k * dt_ns
    words[0] = t // 1_000_000_000
    words[1] = t % 1_000_000_000


def compiled(kernel, *args):
    """
    Return the entry point of ``kernel`` for the types of ``args``: compiled or loaded now.

    The compiled entry point takes arguments of exactly those types (array layouts included:
    a strided view is not a contiguous array) and skips numba's typing of every argument in
    every call (half the cost of a law call from a node). ``kernel`` does not run.
    """
    signature = tuple(kernel.typeof_pyval(a) for a in args)
    kernel.compile(signature)
    return kernel.overloads[signature].entry_point
