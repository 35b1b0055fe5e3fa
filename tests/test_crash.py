"""A node killed mid-run (SIGKILL, by PID): the launcher notices, stops the whole run, names the
node and the signal, leaves no process, and the bag holds every period up to the crash,
finalised and readable by an independent reader (rosbags)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.topics import step_of

from _infra import ROOT, ClockWatch, alive

DT_NS = 5_000_000                               # 200 Hz
CRASH_SIGNALS = {signal.SIGSEGV, signal.SIGBUS, signal.SIGABRT}
OVERRIDES = {"control_rate": 200.0, "duration": 60.0}
# (placement, the node whose process is killed): a node alone, a robot's container, the
# container of every node but the recorder
VICTIMS = [("none", "robot_2/controller"), ("none", "robot_1/plant"), ("none", "leader"),
           ("none", "obstacle_field"), ("robot", "robot_2/controller"), ("all", "leader")]


def _shm_segments(pid: int) -> set[str]:
    """The Fast DDS segments (``/dev/shm/fastrtps_<16 hex>``) process ``pid`` owns: mapped, and
    with its lock file (other processes' segments it writes into are mapped too)."""
    maps = {line.split()[-1] for line in Path(f"/proc/{pid}/maps").read_text().splitlines()
            if "/dev/shm/fastrtps_" in line and "port" not in line}
    return {path for path in maps if os.path.exists(path + "_el")
            and any(os.readlink(f"/proc/{pid}/fd/{fd}") == path + "_el"
                    for fd in os.listdir(f"/proc/{pid}/fd"))}


def _bag_steps(bag) -> dict[str, list[int]]:
    """Every message of the bag deserialised by rosbags; the header steps per topic."""
    steps: dict[str, list[int]] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for con, _, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)
            if con.msgtype == "sensor_msgs/msg/JointState":
                stamp = msg.header.stamp
                steps.setdefault(con.topic, []).append(step_of(stamp.sec, stamp.nanosec, DT_NS))
            elif con.msgtype == "rosgraph_msgs/msg/Clock":
                steps.setdefault(con.topic, []).append(
                    step_of(msg.clock.sec, msg.clock.nanosec, DT_NS))
    return steps


VICTIM_TOPICS = {"robot_2/controller": ["/robot_2/cmd", "/robot_2/controller_state"],
                 "robot_1/plant": ["/robot_1/state", "/robot_1/uncertainty"],
                 "robot_2/plant": ["/robot_2/state", "/robot_2/uncertainty"],
                 "robot_1/controller": ["/robot_1/cmd", "/robot_1/controller_state"],
                 "robot_3/plant": ["/robot_3/state", "/robot_3/uncertainty"],
                 "robot_3/controller": ["/robot_3/cmd", "/robot_3/controller_state"],
                 "leader": ["/leader/reference", "/clock"],
                 "obstacle_field": ["/leader/field_shift", "/robot_1/field_correction",
                                    "/robot_2/field_correction", "/robot_3/field_correction"]}


@pytest.mark.parametrize("compose, victim", VICTIMS)
def test_a_killed_node_stops_the_run_and_the_bag_holds_everything_before(tmp_path, compose,
                                                                         victim):
    sc = load_scenario("p2p", OVERRIDES)
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), compose=compose)
    watch = ClockWatch(DT_NS)
    try:
        launch.start()
        watch.wait_for(200, launch)                       # 1 s of sim time has passed
        child = launch.process_of(victim)
        k_kill = watch.step
        segments = _shm_segments(child.proc.pid)
        os.kill(child.proc.pid, signal.SIGKILL)
        with pytest.raises(NodeFailed) as failed:
            deadline = time.monotonic() + 10
            while not launch.poll():
                assert time.monotonic() < deadline, "the launcher did not notice the crash"
                time.sleep(0.05)
        message = str(failed.value)
        # a node alone: "node /leader stopped ..."; a container: named with its nodes
        assert f"{child.label} stopped (killed by SIGKILL)" in message
        if child.container:
            assert all(s.fqn in child.label for s in child.specs) and len(child.specs) > 1
    finally:
        launch.stop()
        watch.close()
    for c in launch.children:
        assert c.proc.poll() is not None and not alive(c.proc.pid)
    # No survivor crashed on its way out (Fast DDS 2.14 did, with user data in shared memory:
    # config/fastdds_localhost.xml).
    crashed = {c.label: c.proc.returncode for c in launch.children
               if c is not child and -c.proc.returncode in CRASH_SIGNALS}
    assert not crashed
    # The killed node's Fast DDS shared memory does not outlive it: the launcher's cleaner
    # (`iasbrr_bringup.shm`, tests/test_shm.py) removes it.
    assert segments and not [p for p in segments if os.path.exists(p)]
    assert (launch.bag_dir / "metadata.yaml").exists()    # finalised by the recorder
    steps = _bag_steps(launch.bag_dir)
    per_period = [t for t in steps if t != "/scene" and not t.startswith(("/rosout",
                                                                          "/parameter"))]
    expected = {f"/{r}/{kind}" for r in sc.robot_names
                for kind in ("state", "cmd", "controller_state", "field_correction")}
    expected |= {"/clock", "/leader/reference", "/leader/field_shift"}
    assert expected <= set(per_period)
    dead = [t for key in child.keys for t in VICTIM_TOPICS[key]]   # every node of the process
    for topic in per_period:
        got = sorted(steps[topic])      # (the bag's order is the recorder's reception order)
        first = got[0]
        # no gap, no duplicate: every period from the first to the last
        assert got == list(range(first, first + len(got))), topic
        assert first <= 1, topic
        if topic not in dead:                       # the survivors: everything to the stop
            assert got[-1] >= k_kill - 1, (topic, got[-1], k_kill)
    # The dead node's output up to its death, except what the recorder had not yet received
    # when the process vanished (a dead DDS writer cannot repair or resend): a short tail.
    print(victim, {t: k_kill - max(steps[t]) for t in dead})
    for topic in dead:
        assert max(steps[topic]) >= k_kill - 100, (topic, max(steps[topic]), k_kill)
    # Every survivor's every message is in the bag (the recorder drains before they stop); /tf
    # has a publisher in every plant, the dead one's unknown.
    topics = launch.bag_topics()
    shared = {"/tf"} if any(k.endswith("/plant") for k in child.keys) else set()
    survivors = {t: c for t, c in topics.items()
                 if c["published"] is not None and t not in shared}
    assert set(expected) - set(dead) <= set(survivors)
    assert {t: c["recorded"] for t, c in survivors.items()} == {
        t: c["published"] for t, c in survivors.items()}
    # The run stopped: the team waits for the dead node, nothing runs on far past the kill.
    last = [max(steps[t]) for t in per_period if t not in dead]
    assert not last or max(last) - min(last) <= 10, {t: max(steps[t]) for t in per_period}


def test_cli_exits_non_zero_naming_the_killed_node(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "scripts" / "launch_formation.py"), "p2p", "--duration", "60",
         "--quiet", "--out", str(tmp_path),
         "--domain-id", os.environ["ROS_DOMAIN_ID"]],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    children = []
    try:
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (tmp_path / "bag").is_dir():
            time.sleep(0.2)
        time.sleep(2.0)
        ps = subprocess.run(["ps", "-o", "pid=,args=", "--ppid", str(proc.pid)],
                            capture_output=True, text=True).stdout.splitlines()
        children = [int(line.split()[0]) for line in ps]
        victim = next(int(line.split()[0]) for line in ps
                      if "obstacle_field.obstacle_node" in line)
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == 1, err
        assert "node /obstacle_field stopped (killed by SIGKILL)" in err
        assert "Traceback" not in err
        assert (tmp_path / "bag" / "metadata.yaml").exists()
        for pid in children:
            assert not alive(pid)
    finally:
        for pid in [proc.pid] + children:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        proc.wait()


HANG_AFTER_LOG = """
import sys, time, pathlib, yaml
params = yaml.safe_load(open(sys.argv[sys.argv.index("--params-file") + 1]))
log_dir = pathlib.Path(params["/fake"]["ros__parameters"]["log_dir"])
(log_dir / "fake.npz").write_bytes(b"run log")
if params["/fake"]["ros__parameters"]["exit_code"]:
    sys.exit(params["/fake"]["ros__parameters"]["exit_code"])
time.sleep(600)                     # as a node stuck in its DDS shutdown
"""


def _fake_run(tmp_path, monkeypatch, exit_code: int) -> Launch:
    from iasbrr_bringup import launcher
    from iasbrr_bringup.node_params import NodeSpec
    monkeypatch.setattr(launcher, "SHUTDOWN_GRACE_S", 1.0)
    (tmp_path / "hang_after_log.py").write_text(HANG_AFTER_LOG)
    launch = Launch(load_scenario("p2p", {"duration": 1.0}), tmp_path / "run",
                    domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    launch.env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), launch.env.get("PYTHONPATH", "")])
    launch.specs = [NodeSpec("fake", "/fake", "", "hang_after_log",
                             {"log_dir": str(launch.log_dir), "exit_code": exit_code})]
    return launch


def test_a_node_hung_after_its_run_is_stopped_and_named(tmp_path, monkeypatch):
    launch = _fake_run(tmp_path, monkeypatch, exit_code=0)
    start = time.monotonic()
    launch.run(timeout_s=60)                 # no NodeFailed: the run itself was complete
    assert time.monotonic() - start < 30
    assert launch.hung == ["/fake"]
    assert not alive(launch.children[0].proc.pid)


def test_a_node_failing_after_its_run_log_still_fails_the_run(tmp_path, monkeypatch):
    launch = _fake_run(tmp_path, monkeypatch, exit_code=4)
    with pytest.raises(NodeFailed, match=r"node /fake stopped \(exit code 4\)"):
        launch.run(timeout_s=60)
    assert launch.hung == []
