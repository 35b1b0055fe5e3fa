"""The recorder tap (iasbrr_common.tap): its message is a standard UInt8MultiArray that carries
each record unchanged, and a process sends one per period, once every node of it is done."""

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import UInt8MultiArray

from iasbrr_common.cdr import JointCdr, clock_cdr
from iasbrr_common.tap import Tap, decode_records, encode_records

RECORDS = [(b"/clock", clock_cdr(1, 5_000_000)),
           (b"/robot_1/state", JointCdr(("x", "y")).encode(1, 5_000_000, [1.0, 2.0], [], [])),
           (b"/robot_10/controller_state", b""), (b"/odd", bytes(range(7)))]


def test_records_come_back_unchanged_and_in_order():
    message = encode_records(RECORDS)
    assert list(decode_records(message)) == [(n.decode(), d) for n, d in RECORDS]
    assert list(decode_records(encode_records([]))) == []


def test_the_message_is_what_rclpy_reads_and_writes_as_a_uint8_multiarray():
    message = encode_records(RECORDS)
    msg = deserialize_message(message, UInt8MultiArray)
    assert len(msg.layout.dim) == 0 and msg.layout.data_offset == 0
    assert serialize_message(msg) == message
    assert list(decode_records(serialize_message(msg))) == list(decode_records(message))


@pytest.mark.parametrize("cut", [3, 10, 20])
def test_a_truncated_or_foreign_message_is_refused(cut):
    message = encode_records(RECORDS)
    with pytest.raises(ValueError, match="tap"):
        list(decode_records(message[:cut] if cut < 20 else message[:-1]))
    with pytest.raises(ValueError, match="tap"):
        list(decode_records(b"\x00\x00\x00\x00" + message[4:]))     # big-endian header


def test_a_period_goes_out_once_every_member_is_done():
    sent = []
    tap = Tap(sent.append)
    for member in (1, 2, 3):
        tap.join(member)
    tap.add(b"/a", b"1")
    tap.period_done(1)
    tap.add(b"/b", b"2")
    tap.period_done(1)                  # a member done twice is still one member
    tap.period_done(2)
    assert sent == []
    tap.add(b"/c", b"3")
    tap.period_done(3)
    assert [list(decode_records(m)) for m in sent] == [[("/a", b"1"), ("/b", b"2"),
                                                        ("/c", b"3")]]
    tap.period_done(1)
    tap.period_done(2)
    tap.period_done(3)
    assert len(sent) == 1               # nothing collected: nothing sent


def test_a_member_that_leaves_sends_what_is_collected_and_is_not_waited_for():
    sent = []
    tap = Tap(sent.append)
    tap.join(1)
    tap.join(2)
    tap.add(b"/a", b"1")
    tap.leave(2)
    assert [list(decode_records(m)) for m in sent] == [[("/a", b"1")]]
    tap.add(b"/b", b"2")
    tap.period_done(1)
    assert len(sent) == 2
