"""Realtime with message faults: 10 % loss at every node's inputs plus 20 ms added per link
(40 ms around the plant -> controller -> plant loop) balances with the controller's delay
compensation (`iasbrr_control.predictor`); without it the followers fall within about a second
(scripts/bench_faults.py shows the whole curve)."""

import os
import re

import pytest

from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.inprocess import summary
from iasbrr_bringup.run_logs import result_from_logs, timing_counts
from iasbrr_bringup.scenario import load_scenario

from _latency import judged_by_the_machine

FELL_AT = re.compile(r"fell at t = ([0-9.]+) s")


def _faulty_launch(sc, folder, compensation: bool) -> Launch:
    launch = Launch(sc, folder, mode="realtime", drop=0.1, delay=0.02, record=False,
                    domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert all(s.params.get("predictor.enable", True) for s in launch.specs)   # the default
    for spec in launch.specs:
        if spec.key.endswith("/controller"):
            spec.params["predictor.enable"] = compensation
    return launch


def test_ten_percent_loss_and_20_ms_delay_stay_upright(tmp_path):
    sc = load_scenario("p2p", {"control_rate": 200.0, "duration": 4.0})
    with judged_by_the_machine(sc.dt) as judge:
        launch = judge.watch(_faulty_launch(sc, tmp_path, compensation=True))
        wall = launch.run(timeout_s=180)
        report = summary(result_from_logs(sc, launch.log_dir, wall), mode="realtime")
        assert not report["fell"] and report["max_abs_tilt_rad"] < 0.2
        counts = timing_counts(sc, launch.log_dir)
        assert sum(counts["dropped_inputs"].values()) > 0.05 * sc.steps      # the faults happened
        assert sum(counts["stale_inputs"].values()) > sc.steps              # inputs were old


def test_without_the_predictor_the_same_faults_make_a_follower_fall(tmp_path):
    """The negative control: the same run with the delay compensation off. Not judged by the
    machine: a slow machine could only make the fall come sooner."""
    sc = load_scenario("p2p", {"control_rate": 200.0, "duration": 4.0})
    launch = _faulty_launch(sc, tmp_path, compensation=False)
    with pytest.raises(NodeFailed, match=r"node /robot_\d/plant stopped \(the robot fell\)"):
        launch.run(timeout_s=180)
    fell = {log.name.split("__")[0]: float(m) for log in launch.log_dir.glob("*plant.log")
            for m in FELL_AT.findall(log.read_text(errors="replace"))}
    assert set(fell) & {"robot_2", "robot_3"}, fell                        # a follower
    assert min(fell.values()) < sc.duration, fell
