"""Standard robot topics for viewers: /tf, per-robot nav_msgs/Odometry and the
leader's PoseStamped, recorded in the bag with full definitions; checked with independent
readers (rosbags' CDR codec and type hashes, the mcap library)."""

import math
import os

import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore

from iasbrr_common.frames import base_frame, body_frame, body_quaternion, yaw_quaternion
from iasbrr_common.topics import viz_every

STORE = get_typestore(Stores.ROS2_JAZZY)


def _rotate(q, v):
    """v rotated by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return v + 2 * np.cross(u, np.cross(u, v) + w * v)


def test_body_frame_leans_the_way_the_tilt_convention_says():
    up = np.array([0.0, 0.0, 1.0])
    for tx, ty in [(0.1, 0.0), (0.0, 0.1), (-0.2, 0.05), (0.0, 0.0)]:
        q = body_quaternion(tx, ty)
        assert math.isclose(sum(c * c for c in q), 1.0)
        axis = _rotate(q, up)
        assert np.sign(axis[0]) == np.sign(tx) and np.sign(axis[1]) == np.sign(ty)
        assert math.isclose(math.atan2(axis[0], axis[2]), tx, abs_tol=1e-12) or ty != 0
    assert np.allclose(_rotate(yaw_quaternion(math.pi / 2), [1, 0, 0]), [0, 1, 0])


def test_viz_rate_decimates_the_control_rate():
    assert viz_every(1000.0, 50.0) == 20 and viz_every(200.0, 50.0) == 4
    assert viz_every(200.0, 1000.0) == 1 and viz_every(200.0, 0.0) == 0


def test_tf_bytes_are_the_cdr_of_a_tfmessage():
    from iasbrr_common.ros_tf import tf_cdr
    transforms = [("world", "robot_1/base_link", (1.5, -2.0, 0.129), (0.0, 0.0, 0.0, 1.0)),
                  ("robot_1/base_link", "robot_1/body", (0.0, 0.0, 0.0),
                   body_quaternion(0.03, -0.02)),
                  ("world", "r/base_link", (0.1, 0.2, 0.3), yaw_quaternion(0.7))]
    data = tf_cdr(12, 345, transforms)
    msg = STORE.deserialize_cdr(data, "tf2_msgs/msg/TFMessage")
    assert [(t.header.frame_id, t.child_frame_id) for t in msg.transforms] == \
        [(p, c) for p, c, _, _ in transforms]
    for t, (_, _, xyz, q) in zip(msg.transforms, transforms):
        assert (t.header.stamp.sec, t.header.stamp.nanosec) == (12, 345)
        tr, rot = t.transform.translation, t.transform.rotation
        assert (tr.x, tr.y, tr.z) == tuple(xyz) and (rot.x, rot.y, rot.z, rot.w) == tuple(q)
    assert STORE.serialize_cdr(msg, "tf2_msgs/msg/TFMessage") == data


def test_tfmessage_definition_and_hash_match_rosidl():
    from iasbrr_recording.ros_msgdefs import full_definition_text, type_hash
    from iasbrr_common.ros_tf import TF_MSG_TEXT, TF_TYPE_HASH
    assert TF_TYPE_HASH == STORE.hash_rihs01("tf2_msgs/msg/TFMessage")
    assert type_hash("tf2_msgs/msg/TFMessage") == TF_TYPE_HASH
    text = full_definition_text("tf2_msgs/msg/TFMessage")
    assert text.startswith(TF_MSG_TEXT + "\n" + "=" * 80
                           + "\nMSG: geometry_msgs/TransformStamped\n")
    for dep in ("std_msgs/Header", "geometry_msgs/Transform", "geometry_msgs/Vector3",
                "geometry_msgs/Quaternion", "builtin_interfaces/Time"):
        assert f"\nMSG: {dep}\n" in text


@pytest.fixture(scope="module")
def viz_run(tmp_path_factory):
    from iasbrr_bringup.launcher import Launch
    from iasbrr_bringup.scenario import load_scenario
    sc = load_scenario("p2p", {"duration": 0.5})
    out = tmp_path_factory.mktemp("viz")
    launch = Launch(sc, out, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    launch.run(timeout_s=300)
    return sc, launch


def test_the_bag_holds_tf_odometry_and_the_leader_pose(viz_run):
    from rosbags.highlevel import AnyReader
    sc, launch = viz_run
    every = viz_every(sc.control_rate, 50.0)
    ks = list(range(0, sc.steps + 1, every))
    r_k = sc.nominal.planes[0].r_k
    with AnyReader([launch.bag_dir], default_typestore=STORE) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/tf"] == "tf2_msgs/msg/TFMessage"
        assert types["/leader/pose"] == "geometry_msgs/msg/PoseStamped"
        tf, odom, pose = {}, {}, []
        for conn, _, raw in reader.messages():
            if conn.topic == "/tf":
                m = reader.deserialize(raw, conn.msgtype)
                for t in m.transforms:
                    tf.setdefault(t.child_frame_id, []).append(t)
            elif conn.topic.endswith("/odom"):
                assert conn.msgtype == "nav_msgs/msg/Odometry"
                odom.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
            elif conn.topic == "/leader/pose":
                pose.append(reader.deserialize(raw, conn.msgtype))
    for robot in sc.robot_names:
        log = np.load(launch.log_dir / f"{robot}__plant.npz")["state"]   # (steps+1, 2, 4)
        base, body = tf[base_frame(robot)], tf[body_frame(robot)]
        assert [t.header.stamp.sec * 10**9 + t.header.stamp.nanosec for t in base] == \
            [round(k * 1e9 / sc.control_rate) for k in ks]
        for k, b, t, o in zip(ks, base, body, odom[f"/{robot}/odom"]):
            assert b.header.frame_id == "world" and t.header.frame_id == base_frame(robot)
            assert (b.transform.translation.x, b.transform.translation.y) == \
                (log[k, 0, 0], log[k, 1, 0])
            assert b.transform.translation.z == r_k
            q = t.transform.rotation
            assert np.allclose((q.x, q.y, q.z, q.w), body_quaternion(log[k, 0, 1], log[k, 1, 1]))
            assert o.child_frame_id == base_frame(robot) and o.header.frame_id == "world"
            assert (o.pose.pose.position.x, o.twist.twist.linear.y) == (log[k, 0, 0],
                                                                        log[k, 1, 2])
    ref = np.load(launch.log_dir / "leader.npz")["reference"]        # (steps, 3, 2)
    assert len(pose) == len([k for k in ks if k < sc.steps])
    for k, p in zip(ks, pose):
        assert p.header.frame_id == "world"
        assert (p.pose.position.x, p.pose.position.y) == tuple(ref[k, 0])


def test_the_mcap_carries_the_full_definitions_of_the_new_types(viz_run):
    from mcap.reader import make_reader
    _, launch = viz_run
    with open(next(launch.bag_dir.glob("*.mcap")), "rb") as f:
        summary = make_reader(f).get_summary()
    schemas = {s.name: s for s in summary.schemas.values()}
    for name in ("tf2_msgs/msg/TFMessage", "nav_msgs/msg/Odometry",
                 "geometry_msgs/msg/PoseStamped"):
        assert schemas[name].encoding == "ros2msg"
        assert b"\nMSG: std_msgs/Header\n" in schemas[name].data
    channels = {c.topic: c for c in summary.channels.values()}
    assert "reliability: reliable" in channels["/tf"].metadata["offered_qos_profiles"]
    assert channels["/tf"].metadata.get("topic_type_hash", STORE.hash_rihs01(
        "tf2_msgs/msg/TFMessage")) == STORE.hash_rihs01("tf2_msgs/msg/TFMessage")
