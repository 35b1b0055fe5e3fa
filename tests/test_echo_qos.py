"""A `ros2 topic echo` that joins a running lockstep run sees the present: it adopts the
publishers' reliability and durability (ros2cli's echo starts from the sensor_data profile
and takes RELIABLE / TRANSIENT_LOCAL when every publisher offers them), and with the run's
volatile per-period topics its first sample is the current period, with no "message lost"
report. Before, transient-local topics with a deep history replayed old periods and reported
the trimmed history as lost."""

import os

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.qos import DurabilityPolicy, QoSPresetProfiles, ReliabilityPolicy
from sensor_msgs.msg import JointState

from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.topics import state_topic, step_of

from _infra import ClockWatch

RATE = 200.0
DT_NS = int(round(1e9 / RATE))


def echo_qos(node, topic):
    """The QoS `ros2 topic echo <topic>` subscribes with when given no QoS options."""
    qos = QoSPresetProfiles.get_from_short_key("sensor_data")
    infos = node.get_publishers_info_by_topic(topic)
    assert infos, f"no publisher of {topic}"
    if all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
        qos.reliability = ReliabilityPolicy.RELIABLE
    if all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def test_a_late_echo_gets_the_current_period_and_loses_nothing(tmp_path):
    sc = load_scenario("p2p", {"control_rate": RATE, "duration": 8.0})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    watch = ClockWatch(DT_NS)
    got, lost = [], []
    try:
        launch.start()
        watch.wait_for(400, launch)
        topic = state_topic("robot_1")
        qos = echo_qos(watch.node, topic)
        assert qos.durability == DurabilityPolicy.VOLATILE
        joined_at = watch.step
        watch.node.create_subscription(
            JointState, topic, lambda m: got.append(step_of(m.header.stamp.sec,
                                                            m.header.stamp.nanosec, DT_NS)),
            qos, event_callbacks=SubscriptionEventCallbacks(
                message_lost=lambda info: lost.append(info.total_count)))
        watch.spin(1.0)
        while not launch.poll():
            watch.spin(0.05)
    finally:
        launch.stop()
        watch.close()
    assert got, "the echo received nothing"
    # The first sample is of the present: no older than the /clock the echo joined at (the
    # states run at most a period or two ahead of /clock).
    assert got[0] >= joined_at - 2, (got[0], joined_at)
    assert lost == []
