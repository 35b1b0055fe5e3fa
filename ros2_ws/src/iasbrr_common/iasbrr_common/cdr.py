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
The serialised form (CDR, XCDR1) of the per-period ``sensor_msgs/JointState`` (ROS-free).

The nodes publish these bytes (``Publisher.publish(bytes)``) and take their inputs raw, so that
no period builds or fills a Python message: rclpy's conversion of a message to and from its C
struct was most of a node's CPU per period. The bytes are what rclpy would send for the same
message (its padding bytes aside, which it leaves unset and these zero), so ``ros2 topic echo``,
the recorder and every other subscriber see the same JointState. A ``JointState`` is

    header (stamp sec int32, nanosec uint32; frame_id string), name string[],
    position float64[], velocity float64[], effort float64[]

with strings as a uint32 length (with the NUL) and their bytes, sequences as a uint32 count
and their items, every item aligned to its size relative to the data after the 4-byte
encapsulation header (a float64 sequence's items only when it has any).
"""

from __future__ import annotations

import struct
from typing import NamedTuple, Sequence

import numpy as np

__all__ = ["Joint", "JointCdr", "JointReader", "stamp_of_cdr", "clock_cdr"]

_LE = b"\x00\x01\x00\x00"       # encapsulation: CDR, little endian
_STAMP = struct.Struct("<iI")
_COUNT = struct.Struct("<I")


class Joint(NamedTuple):
    """A received JointState: its header stamp and its three vectors (arrays of its own)."""

    sec: int
    nanosec: int
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray


def _pad(offset: int, size: int) -> int:
    return -offset % size


class JointCdr:
    """The serialiser of the JointStates of one topic (fixed names, empty frame_id)."""

    def __init__(self, names: Sequence[str]) -> None:
        body = bytearray(_COUNT.pack(1) + b"\x00")              # frame_id "" (at data 8)
        body += b"\x00" * _pad(8 + len(body), 4) + _COUNT.pack(len(names))
        for name in names:
            raw = name.encode()
            body += b"\x00" * _pad(8 + len(body), 4) + _COUNT.pack(len(raw) + 1) + raw + b"\x00"
        self.names = tuple(names)
        self._head = bytes(body)
        self._end = 8 + len(body)                                 # data offset after names

    def encode(self, sec: int, nanosec: int, position=(), velocity=(), effort=()) -> bytes:
        """Return the message's bytes (encapsulation header included)."""
        return b"".join(self._parts(sec, nanosec, (position, velocity, effort))[0])

    def template(self, sizes: tuple[int, int, int]) -> tuple[np.ndarray, tuple[int, ...]]:
        """
        Return a message with vectors of ``sizes`` items as a writable array, for in-place use.

        The array holds the bytes (uint8, zeros as the vectors); with it, the index of each
        vector's first item in 8-byte slots from byte 4 (slot 0 is the stamp: int32 sec,
        uint32 nanosec), so that ``array[4:].view("<f8")`` (the length allowing) reaches them.
        """
        parts, starts = self._parts(0, 0, tuple(np.zeros(n) for n in sizes))
        data = np.frombuffer(b"".join(parts), np.uint8).copy()
        return data, tuple(start // 8 for start in starts)

    def _parts(self, sec: int, nanosec: int, vectors) -> tuple[list[bytes], list[int]]:
        """Return the message's byte strings and each vector's first item (data offset)."""
        parts = [_LE, _STAMP.pack(sec, nanosec), self._head]
        offset = self._end
        starts = []
        for values in vectors:
            n = len(values)
            pad = _pad(offset, 4)
            parts.append(b"\x00" * pad + _COUNT.pack(n))
            offset += pad + 4
            if n:
                pad = _pad(offset, 8)
                data = np.asarray(values, dtype="<f8").tobytes()
                parts.append(b"\x00" * pad + data)
                offset += pad
            starts.append(offset)
            if n:
                offset += len(data)
        return parts, starts


def clock_cdr(sec: int, nanosec: int) -> bytes:
    """Return the bytes of a ``rosgraph_msgs/Clock`` (one builtin_interfaces/Time)."""
    return _LE + _STAMP.pack(sec, nanosec)


def stamp_of_cdr(data: bytes) -> tuple[int, int]:
    """
    Return ``(sec, nanosec)`` of a message that opens with a builtin_interfaces/Time.

    That is a std_msgs/Header (JointState and every stamped message) or a rosgraph_msgs/Clock.
    """
    return struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)


class JointReader:
    """
    The decoder of one topic's JointStates (either byte order, any layout).

    Returns the stamp and the vectors, as views of one array of their own. The messages of one
    topic all have one layout: that of the last message is reused while the next has the same
    length, encapsulation (byte order), bytes from the stamp to the end of the names (frame_id,
    names) and vector counts, else it is parsed again.
    """

    def __init__(self) -> None:
        self._size = -1
        self._encapsulation = self._head = b""
        self._counts: tuple[tuple[int, int], ...] = ()

    def __call__(self, data: bytes) -> Joint:
        if not (len(data) == self._size and data[12:self._names_end] == self._head
                and data[:4] == self._encapsulation
                and all(self._count.unpack_from(data, at)[0] == n for at, n in self._counts)):
            self._learn(data)
        sec, nanosec = self._stamp.unpack_from(data, 4)
        items = np.frombuffer(data, self._dtype, self._items, self._first).astype(float)
        (a, b), (c, d), (e, f) = self._slices
        return Joint(sec, nanosec, items[a:b], items[c:d], items[e:f])

    def _learn(self, data: bytes) -> None:
        e = "<" if data[1] == 1 else ">"
        self._stamp, self._count = struct.Struct(e + "iI"), struct.Struct(e + "I")
        self._dtype = np.dtype(e + "f8")
        unpack = self._count.unpack_from
        o = 8 + unpack(data, 12)[0] + 4                  # data offset after frame_id
        o += _pad(o, 4)
        n_names = unpack(data, 4 + o)[0]
        o += 4
        for _ in range(n_names):
            o += _pad(o, 4)
            o += 4 + unpack(data, 4 + o)[0]
        self._size, self._names_end = len(data), 4 + o
        self._encapsulation, self._head = data[:4], data[12:4 + o]
        counts, vectors = [], []
        for _ in range(3):
            o += _pad(o, 4)
            n = unpack(data, 4 + o)[0]
            counts.append((4 + o, n))
            o += 4
            if n:
                o += _pad(o, 8)
            vectors.append((4 + o, n))
            o += 8 * n
        self._counts = tuple(counts)
        # Every item is 8-aligned: the vectors are slices of one run of float64 slots from the
        # first item to the last (the counts between them fill whole slots).
        full = [(start, n) for start, n in vectors if n] or [(4 + o, 0)]
        self._first = full[0][0]
        self._items = (full[-1][0] + 8 * full[-1][1] - self._first) // 8
        self._slices = tuple(((start - self._first) // 8, (start - self._first) // 8 + n)
                             if n else (0, 0) for start, n in vectors)
