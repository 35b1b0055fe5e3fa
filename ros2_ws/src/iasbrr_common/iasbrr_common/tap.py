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
The recorder tap: a process's per-period messages for the recorder, one message per period.

A lockstep run's recorder needs every message of every per-period topic. Subscribing to each
topic makes every publisher send each message to the recorder's process as well: with the
nodes in one container, where all other deliveries stay in the process, those sends are what
a period costs most. With the tap (`TAP_TOPIC`) each process collects the bytes its nodes
publish on the tapped topics (`tap_topics`) and sends them to the recorder as one
``std_msgs/UInt8MultiArray`` once every node of the process has finished a period; the recorder
writes each message to its own topic in the bag, exactly as if it had subscribed to it. The
topics themselves are unchanged: every one is still published, for ``ros2 topic echo`` and for
the nodes that subscribe to it.

Payload: the records in publication order, each ``u32 name length, topic name (UTF-8), u32
data length, the message's serialised CDR``, little-endian.
"""

from __future__ import annotations

import struct
from typing import Callable, Iterator

__all__ = ["encode_records", "decode_records", "Tap"]

_HEAD = b"\x00\x01\x00\x00"     # CDR little-endian encapsulation
_U32 = struct.Struct("<I")
# UInt8MultiArray: layout.dim (empty sequence), layout.data_offset (0), then data's length.
_ARRAY = struct.Struct("<III")


def encode_records(records: list[tuple[bytes, bytes]]) -> bytes:
    """Return the serialised ``UInt8MultiArray`` of ``(topic name UTF-8, CDR)`` records."""
    parts = []
    for name, data in records:
        parts += (_U32.pack(len(name)), name, _U32.pack(len(data)), data)
    payload = b"".join(parts)
    return _HEAD + _ARRAY.pack(0, 0, len(payload)) + payload


def decode_records(message: bytes) -> Iterator[tuple[str, bytes]]:
    """Yield the ``(topic, CDR)`` records of a tap message; ValueError if it is malformed."""
    if len(message) < len(_HEAD) + _ARRAY.size or message[:len(_HEAD)] != _HEAD:
        raise ValueError("tap: not a little-endian UInt8MultiArray")
    dims, _, size = _ARRAY.unpack_from(message, len(_HEAD))
    at = len(_HEAD) + _ARRAY.size
    if dims != 0 or at + size > len(message):
        raise ValueError("tap: unexpected layout or truncated data")
    view, end = memoryview(message), at + size
    while at < end:
        (n,) = _U32.unpack_from(message, at)
        name = str(view[at + 4:at + 4 + n], "utf-8")
        at += 4 + n
        (m,) = _U32.unpack_from(message, at)
        if at + 4 + m > end:
            raise ValueError(f"tap: record of {name} truncated")
        yield name, bytes(view[at + 4:at + 4 + m])
        at += 4 + m


class Tap:
    """
    The tap of one process: collects its nodes' tapped messages, sends them once per period.

    ``send`` publishes one serialised tap message. Every node that taps joins (`join`) and says
    when it has finished a period (`period_done`); once every member has, since the last send,
    the collected records go out as one message. A node that finishes its run leaves
    (`leave`), which sends what is collected, so nothing waits for a node that is gone.
    """

    def __init__(self, send: Callable[[bytes], None]) -> None:
        self.send = send
        self.records: list[tuple[bytes, bytes]] = []
        self.members: set[int] = set()
        self.done: set[int] = set()

    def join(self, member: int) -> None:
        self.members.add(member)

    def add(self, topic: bytes, data: bytes) -> None:
        self.records.append((topic, data))

    def period_done(self, member: int) -> None:
        self.done.add(member)
        if self.done >= self.members:
            self.flush()

    def leave(self, member: int) -> None:
        self.members.discard(member)
        self.done.discard(member)
        self.flush()

    def flush(self) -> None:
        """Send what is collected (nothing if empty) and start the next period's collection."""
        self.done.clear()
        if self.records:
            records, self.records = self.records, []
            self.send(encode_records(records))
