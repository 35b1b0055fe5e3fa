"""The controller node's compiled period (iasbrr_control.node_period) reads the received
JointState bytes exactly as the Python decoding and filling did, and writes exactly the bytes
`JointCdr.encode` writes: the lockstep run stays bit-identical to the in-process run."""

import numpy as np
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import JointState

from iasbrr_common.cdr import JointCdr, JointReader
from iasbrr_common.topics import CMD_NAMES, STATE_NAMES, XY_NAMES, diag_names, step_of
from iasbrr_control.bls import BlsConfig
from iasbrr_control.bsmc import BsmcGains
from iasbrr_control.bundles import Neighbourhood
from iasbrr_control.ihsmc import DIAG_NAMES, IhsmcGains
from iasbrr_control.laws import robot_controller
from iasbrr_control.lean import neighbour_accel_update
from iasbrr_common.kernels import decoder
from iasbrr_control.node_period import NodeInputs, read_inputs
from iasbrr_control.orfbls import OrfblsConfig
from iasbrr_sim.model import preset, state_from_message

RNG = np.random.default_rng(3)
DT_NS = 5_000_000
STORE = get_typestore(Stores.ROS2_JAZZY)
P_NOM = robot_controller("orfbls_ihsmc", IhsmcGains(), BsmcGains(), OrfblsConfig(), BlsConfig(),
                         0, 0).bundle(preset("kugle"), DT_NS * 1e-9).P_nom


def _values(n):
    return RNG.standard_normal(n) * 10.0 ** RNG.integers(-6, 3, n)


def _io(k: int, pin: float) -> NodeInputs:
    nbh = Neighbourhood(pin, np.zeros((3, 2)), np.ones(k), np.zeros((k, 2, 4)),
                        np.zeros((k, 2)), np.zeros((k, 3, 2)))
    return NodeInputs(np.zeros((2, 4)), np.zeros((3, 2)), _values(2), nbh, _values(2 * k)
                      .reshape(k, 2), np.zeros((k, 2)), np.full(k, -1, dtype=np.int64), 0,
                      0.0, P_NOM, DT_NS * 1e-9, decoder(DT_NS))


def _messages(k: int, pinned: bool, period: int):
    """The bytes of a period's inputs, in `wiring.controller_inputs` order."""
    kinds = [STATE_NAMES, XY_NAMES] * (1 + k) + ([XY_NAMES, XY_NAMES] if pinned else [])
    sec, nanosec = divmod(period * DT_NS, 1_000_000_000)
    data = []
    for names in kinds:
        sizes = (4, 4, 0) if names == STATE_NAMES else (2, 2, 2)
        data.append(JointCdr(names).encode(sec, nanosec, *(_values(n) for n in sizes)))
    return data


def _expected(io: NodeInputs, msgs, state) -> dict:
    """What the node's Python decoding and filling made of ``msgs`` (`state`: nb memory)."""
    joints = [JointReader()(m) for m in msgs]
    k = io.nb_f.shape[0]

    def offset(f, c):
        return np.stack([f + c.position, 0.0 + c.velocity, 0.0 + c.effort])
    v_prev, accel, k_prev = state
    nb_state = np.zeros((k, 2, 4))
    for j in range(k):
        s = joints[2 + 2 * j]
        nb_state[j] = state_from_message(s.position, s.velocity)
        k_j = step_of(s.sec, s.nanosec, DT_NS)
        if k_j != k_prev[j]:
            periods = k_j - k_prev[j] if k_prev[j] >= 0 else 0
            neighbour_accel_update((0, 0.0), periods, io.dt, nb_state[j], v_prev[j], accel[j],
                                   io.P_nom)
            k_prev[j] = k_j
    out = {"own": state_from_message(joints[0].position, joints[0].velocity),
           "own_offset": offset(io.offset, joints[1]), "state": nb_state,
           "accel": accel.copy(),
           "offset": np.array([offset(io.nb_f[j], joints[3 + 2 * j]) for j in range(k)])
           .reshape(k, 3, 2)}
    if len(msgs) > 2 + 2 * k:
        ref, shift = joints[-2], joints[-1]
        out["leader"] = (np.stack([ref.position, ref.velocity, ref.effort])
                         + np.stack([shift.position, shift.velocity, shift.effort]))
    return out


def test_read_inputs_fills_exactly_what_the_python_decoding_filled():
    for k, pinned in ((0, True), (1, False), (2, True), (3, False)):
        io = _io(k, 1.0 if pinned else 0.0)
        state = (np.zeros((k, 2)), np.zeros((k, 2)), np.full(k, -1))
        for period in (0, 1, 2, 2, 5):          # a repeated and a skipping neighbour state
            msgs = _messages(k, pinned, period)
            want = _expected(io, msgs, state)
            assert read_inputs(io, tuple(msgs)) == -1
            got = {"own": io.own, "own_offset": io.own_offset, "state": io.nbh.state,
                   "accel": io.nbh.accel, "offset": io.nbh.offset, "leader": io.nbh.leader}
            for key, value in want.items():
                assert np.array_equal(got[key], value), key
                assert np.array_equal(np.signbit(got[key]), np.signbit(value)), key


def test_read_inputs_takes_big_endian_and_framed_messages_and_names_a_bad_one():
    io = _io(0, 0.0)
    msg = STORE.types["sensor_msgs/msg/JointState"]
    header = STORE.types["std_msgs/msg/Header"]
    stamp = STORE.types["builtin_interfaces/msg/Time"]
    p, v = _values(4), _values(4)
    big = bytes(STORE.serialize_cdr(msg(header=header(stamp=stamp(sec=4, nanosec=10),
                                                      frame_id="w"),
                                        name=["a", "b", "c", "d"], position=p, velocity=v,
                                        effort=np.array([], dtype=float)),
                                    "sensor_msgs/msg/JointState", little_endian=False))
    framed = JointState(name=["x", "y"], position=[1.0, 2.0], velocity=[3.0, 4.0],
                        effort=[5.0, 6.0])
    framed.header.frame_id = "some_frame"
    assert read_inputs(io, (big, serialize_message(framed))) == -1
    assert np.array_equal(io.own, state_from_message(p, v))
    assert np.array_equal(io.own_offset[:, 0], [io.offset[0] + 1.0, 3.0, 5.0])
    short = JointCdr(XY_NAMES).encode(0, 0, _values(2), _values(2), _values(1))
    assert read_inputs(io, (big, short)) == 1
    assert read_inputs(io, (big[:-3], short)) == 0


def test_message_templates_written_in_place_are_the_encoded_messages():
    for names, sizes in ((CMD_NAMES, (0, 0, 5)), (diag_names(DIAG_NAMES),
                                                  (2 * len(DIAG_NAMES) + 1, 0, 0))):
        cdr = JointCdr(names)
        data, slots = cdr.template(sizes)
        words = data[4:12].view("<u4")
        items = data[4:4 + 8 * ((data.size - 4) // 8)].view("<f8")
        for sec, nanosec in ((0, 0), (3, 5_000_000), (2**31 - 1, 999_999_999)):
            vectors = [_values(n) for n in sizes]
            words[:] = sec, nanosec
            for slot, values in zip(slots, vectors):
                items[slot:slot + values.size] = values
            assert data.tobytes() == cdr.encode(sec, nanosec, *vectors)
