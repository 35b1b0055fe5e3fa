"""The hand-written CDR of the per-period JointState and Clock (iasbrr_common.cdr) is what rclpy
writes and reads: the nodes publish these bytes and decode their inputs from the raw bytes, so
every subscriber (echo, the recorder, rosbags) must see the same message, and the nodes must see
exactly the values rclpy would have given them."""

import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from iasbrr_common.cdr import JointCdr, JointReader, clock_cdr, stamp_of_cdr
from iasbrr_common.topics import CMD_NAMES, STATE_NAMES, UNCERTAINTY_NAMES, XY_NAMES, diag_names

STORE = get_typestore(Stores.ROS2_JAZZY)
RNG = np.random.default_rng(15)
# (names, len(position), len(velocity), len(effort)): every layout the nodes publish, plus
# empty and odd-length names and vectors (the alignment cases).
LAYOUTS = [(STATE_NAMES, 4, 4, 0), (CMD_NAMES, 0, 0, 5), (XY_NAMES, 2, 2, 2),
           (UNCERTAINTY_NAMES, 6, 0, 0), (diag_names(("S1", "S2", "S3", "xi_hat")), 9, 0, 0),
           ((), 0, 0, 0), (("a",), 1, 0, 3), (("abc", "de", ""), 3, 3, 0), (("x",) * 7, 0, 1, 0)]
STAMPS = [(0, 0), (3, 5_000_000), (12, 999_999_999), (2**31 - 1, 1)]


def _values(n):
    return RNG.standard_normal(n) * 10.0 ** RNG.integers(-12, 12, n)


def test_encoded_joint_states_are_read_back_exactly_by_rclpy_and_rosbags():
    for names, n_p, n_v, n_e in LAYOUTS:
        for sec, nanosec in STAMPS:
            p, v, e = _values(n_p), _values(n_v), _values(n_e)
            data = JointCdr(names).encode(sec, nanosec, p, v, e)
            for msg in (deserialize_message(data, JointState),
                        STORE.deserialize_cdr(data, "sensor_msgs/msg/JointState")):
                assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (sec, nanosec)
                assert msg.header.frame_id == "" and tuple(msg.name) == names
                for got, want in ((msg.position, p), (msg.velocity, v), (msg.effort, e)):
                    assert np.array_equal(np.asarray(got, dtype=float), want)
            # Byte for byte what rclpy serialises, up to the padding it leaves unset.
            ref = serialize_message(deserialize_message(data, JointState))
            assert ref[:len(data)] == data or _same_but_padding(data, ref)


def _same_but_padding(ours: bytes, ref: bytes) -> bool:
    """Tell whether ``ref`` equals ``ours`` wherever ``ours`` is not a zero (padding) byte."""
    return len(ref) >= len(ours) and all(a == b for a, b in zip(ours, ref) if a != 0)


def test_decoding_gives_what_rclpy_gives():
    for names, n_p, n_v, n_e in LAYOUTS:
        msg = JointState(name=list(names), position=list(_values(n_p)),
                         velocity=list(_values(n_v)), effort=list(_values(n_e)))
        msg.header.stamp.sec, msg.header.stamp.nanosec = 7, 250_000_000
        msg.header.frame_id = "some_frame"      # other publishers may set one
        got = JointReader()(serialize_message(msg))
        assert (got.sec, got.nanosec) == (7, 250_000_000)
        for arr, want in ((got.position, msg.position), (got.velocity, msg.velocity),
                          (got.effort, msg.effort)):
            assert np.array_equal(arr, np.asarray(want, dtype=float))
            assert arr.dtype == np.float64 and arr.flags.writeable


def test_one_reader_follows_every_change_of_layout():
    """A topic's reader reuses the last layout: a message of another layout must not be read
    with it, even one of the same length (same names, the items split otherwise)."""
    read = JointReader()
    names = ("a", "b", "c", "d")
    # (4, 4, 0) and (0, 8, 0) have one length, (4, 0, 4) and (8, 0, 0) another.
    sizes = [(4, 4, 0), (4, 4, 0), (0, 8, 0), (4, 4, 0), (4, 0, 4), (8, 0, 0), (0, 4, 4),
             (2, 2, 2), (0, 0, 0), (1, 0, 3)]
    for labels in (names, ("w", "x", "y", "z"), names[:2]):
        for n_p, n_v, n_e in sizes:
            p, v, e = _values(n_p), _values(n_v), _values(n_e)
            got = read(JointCdr(labels).encode(9, 1, p, v, e))
            assert (got.sec, got.nanosec) == (9, 1)
            for arr, want in ((got.position, p), (got.velocity, v), (got.effort, e)):
                assert np.array_equal(arr, want) and arr.dtype == np.float64
    msg = JointState(name=list(names), position=[1.0], velocity=[2.0, 3.0], effort=[])
    msg.header.frame_id = "f"
    got = read(serialize_message(msg))
    assert got.position.tolist() == [1.0] and got.velocity.tolist() == [2.0, 3.0]


def test_a_reader_parses_a_topic_s_layout_once():
    read = JointReader()
    learned = []
    learn = read._learn
    read._learn = lambda data: (learned.append(len(data)), learn(data))
    cdr = JointCdr(STATE_NAMES)
    for k in range(50):
        p, v = _values(4), _values(4)
        got = read(cdr.encode(k // 7, 5_000_000 * k, p, v))
        assert got.nanosec == 5_000_000 * k and np.array_equal(got.velocity, v)
    assert len(learned) == 1


def test_big_endian_joint_states_decode_too():
    msg = STORE.types["sensor_msgs/msg/JointState"]
    header = STORE.types["std_msgs/msg/Header"]
    stamp = STORE.types["builtin_interfaces/msg/Time"]
    p = np.array([1.5, -2.25])
    data = STORE.serialize_cdr(msg(header=header(stamp=stamp(sec=4, nanosec=10), frame_id="w"),
                                   name=["x", "y"], position=p, velocity=np.array([0.5]),
                                   effort=np.array([], dtype=float)),
                               "sensor_msgs/msg/JointState", little_endian=False)
    got = JointReader()(bytes(data))
    assert (got.sec, got.nanosec) == (4, 10) and got.position.tolist() == [1.5, -2.25]
    assert got.velocity.tolist() == [0.5] and got.effort.size == 0


def test_clock_bytes():
    for sec, nanosec in STAMPS:
        data = clock_cdr(sec, nanosec)
        msg = deserialize_message(data, Clock)
        assert (msg.clock.sec, msg.clock.nanosec) == (sec, nanosec)
        assert stamp_of_cdr(data) == (sec, nanosec)
        assert stamp_of_cdr(serialize_message(msg)) == (sec, nanosec)
