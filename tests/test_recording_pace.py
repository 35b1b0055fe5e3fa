"""Loss-free recording in lockstep: a recorder that falls behind (here: frozen by SIGSTOP)
holds the team back instead of losing messages, and the bag ends up with every message every
node published."""

import os
import signal

from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.run_logs import lost_messages
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.topics import RECORDER_WINDOW, STEP_QOS

from _infra import ClockWatch, alive

RATE = 200.0
FROZEN_S = 4.0      # longer than the team needs for STEP_QOS.depth periods on an idle machine


def test_the_window_leaves_room_in_every_history():
    # The team runs at most RECORDER_WINDOW + 2 samples ahead of the recorder on any topic.
    assert RECORDER_WINDOW + 2 < STEP_QOS.depth


def test_a_frozen_recorder_holds_the_team_back_and_loses_nothing(tmp_path):
    sc = load_scenario("p2p", {"control_rate": RATE, "duration": 6.0})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    watch = ClockWatch(int(round(1e9 / RATE)))
    try:
        launch.start()
        watch.wait_for(100, launch)
        recorder = launch.process_of("recorder")
        os.kill(recorder.proc.pid, signal.SIGSTOP)
        frozen_at = watch.step
        watch.spin(FROZEN_S)
        ran_on = watch.step - frozen_at
        os.kill(recorder.proc.pid, signal.SIGCONT)
        while not launch.poll():
            watch.spin(0.05)
    finally:
        launch.stop()
        watch.close()
    for child in launch.children:
        assert child.proc.poll() == 0 and not alive(child.proc.pid), child.name
    # While frozen, the team ran on no further than the window allows ...
    assert 0 <= ran_on <= RECORDER_WINDOW + 2, ran_on
    # ... and the bag has every message of every topic.
    topics = launch.bag_topics()
    assert topics["/robot_1/state"]["recorded"] == sc.steps + 1
    assert topics["/scene"]["published"] > 0
    assert lost_messages(topics) == {}
