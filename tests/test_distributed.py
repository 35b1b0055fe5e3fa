"""The distributed system: lockstep equals the in-process run, the graph is the wiring, and the
launcher starts, stops and reports every node."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.run_logs import cpu_per_node_period, result_from_logs
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.topics import (LEADER_SHIFT_TOPIC, REFERENCE_TOPIC, correction_topic,
                                  state_topic, tap_topics, uncertainty_topic)

from _infra import BUSY, ROOT, ClockWatch, alive
from _latency import judged_by_the_machine

LAUNCH = str(ROOT / "scripts" / "launch_formation.py")


def _no_child_left(launch: Launch) -> None:
    for child in launch.children:
        assert child.proc.poll() is not None
        assert not alive(child.proc.pid)


@pytest.fixture(scope="module")
def busy_run(tmp_path_factory):
    sc = load_scenario("p2p", BUSY)
    out = tmp_path_factory.mktemp("busy")
    launch = Launch(sc, out, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    wall = launch.run(timeout_s=180)
    _no_child_left(launch)
    return sc, launch, result_from_logs(sc, launch.log_dir, wall)


def test_lockstep_reproduces_the_in_process_run(busy_run):
    sc, _, dist = busy_run
    ref = simulate(sc)
    assert dist.steps_done == ref.steps_done == sc.steps
    assert np.abs(ref.reference[..., 0] - ref.target[..., 0]).max() > 1e-3   # field active
    for name in ("state", "u", "motors", "diag", "reference", "target", "leader", "obstacles",
                 "model_residual", "xi_true"):
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)


def test_the_bag_keeps_the_ground_truth_of_the_learner(busy_run):
    """The plants' /<robot>/uncertainty is recorded, and the analysis of the bag alone gives
    the in-process xi_true and the same estimation report."""
    from iasbrr_studies.analysis import bag_summary, load_bag, run_result
    sc, launch, _ = busy_run
    data = load_bag(launch.out)
    ref = simulate(sc)
    got = run_result(data, sc)
    np.testing.assert_allclose(got.xi_true, ref.xi_true, rtol=0, atol=1e-9)
    np.testing.assert_allclose(got.model_residual, ref.model_residual, rtol=0, atol=1e-9)
    a, b = bag_summary(data, sc)["estimation"], summary(ref)["estimation"]
    assert a["r2_mean"] == pytest.approx(b["r2_mean"], rel=1e-9)


def test_lockstep_reproduces_a_baseline_controller(tmp_path):
    """The BSMC law with its recurrent estimator and command filter runs in the nodes exactly as
    in-process, and every controller node logs the cost of each law evaluation."""
    sc = load_scenario("p2p", {**BUSY, "duration": 0.5, "controller": {"name": "orbls_bsmc"}})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), record=False)
    wall = launch.run(timeout_s=120)
    dist, ref = result_from_logs(sc, launch.log_dir, wall), simulate(sc)
    assert np.abs(ref.diag[..., 10]).max() > 0            # xi_hat: the estimator is on
    for name in ("state", "u", "diag", "xi_true"):
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    for robot in sc.robot_names:
        compute = np.load(launch.log_dir / f"{robot}__controller.npz")["compute_ns"]
        assert compute.shape == (sc.steps,) and np.all(compute > 0)


@pytest.mark.parametrize("name, overrides", [
    # lean reference, lean neighbour accelerations, learner options
    ("p2p_learning", {}),
    ("p2p", {"controller": {"name": "orbls_bsmc",
                            "bsmc": {"nb_accel": "filtered", "nb_accel_tau": 0.02}}}),
])
def test_lockstep_reproduces_the_variant_options(tmp_path, name, overrides):
    """The variants' options (tests/test_variants.py) run in the nodes exactly as in-process."""
    sc = load_scenario(name, {**BUSY, "duration": 0.4, **overrides})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), record=False)
    wall = launch.run(timeout_s=120)
    dist, ref = result_from_logs(sc, launch.log_dir, wall), simulate(sc)
    assert np.abs(ref.xi_hat).max() > 0
    for name in ("state", "u", "diag", "xi_true"):
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)


@pytest.mark.parametrize("compose, processes", [
    ("robot", ["robot_1", "robot_2", "robot_3", "leader", "obstacle_field", "recorder"]),
    ("all", ["container", "recorder"])])
def test_every_placement_reproduces_the_in_process_run(tmp_path, compose, processes):
    """--compose robot|all: the same nodes in fewer processes (containers), the same run logs
    per node, the in-process run exactly, and a bag that holds every message sent."""
    sc = load_scenario("p2p", {**BUSY, "duration": 0.4})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), compose=compose)
    wall = launch.run(timeout_s=120)
    _no_child_left(launch)
    assert [c.name for c in launch.children] == processes
    assert all(c.proc.returncode == 0 for c in launch.children)
    assert sorted(p.name for p in launch.log_dir.glob("*.npz")) == sorted(
        ["leader.npz", "obstacle_field.npz", "recorder.npz"]
        + [f"robot_{i}__{k}.npz" for i in (1, 2, 3) for k in ("plant", "controller")])
    assert sorted(p.stem for p in launch.log_dir.glob("*.log")) == sorted(processes)
    dist, ref = result_from_logs(sc, launch.log_dir, wall), simulate(sc)
    assert dist.steps_done == ref.steps_done == sc.steps
    for name in ("state", "u", "motors", "diag", "reference", "target", "leader", "obstacles",
                 "model_residual", "xi_true"):
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    topics = launch.bag_topics()
    sent = {t: c["published"] for t, c in topics.items() if c["published"] is not None}
    assert {"/clock", "/scene", "/tf", "/robot_2/cmd", "/robot_3/state"} <= set(sent)
    assert {t: topics[t]["recorded"] for t in sent} == sent
    # Period 0 once: a gate timer tick dispatched after the gate opened once published the
    # first state again, with the next noise draw (every later period then differed).
    assert all(sent[f"/{r}/state"] == sc.steps + 1 for r in sc.robot_names)


@pytest.mark.parametrize("compose, per_period", [("all", 1), ("robot", 5)])
def test_the_tap_records_the_bag_the_subscriptions_record(tmp_path, compose, per_period):
    """The recorder gets the per-period topics through the processes' taps (the default), one
    message per process and period, and writes the bag it writes when it subscribes to every
    topic: the same messages, types and offered QoS on every tapped topic."""
    from iasbrr_recording.bag import BagReader
    sc = load_scenario("p2p", {**BUSY, "duration": 0.3})
    bags, taps = {}, {}
    for via in ("tap", "topics"):
        launch = Launch(sc, tmp_path / via, domain_id=int(os.environ["ROS_DOMAIN_ID"]),
                        compose=compose, record_via=via)
        launch.run(timeout_s=120)
        _no_child_left(launch)
        topics = launch.bag_topics()
        assert all(c["recorded"] == c["published"] for c in topics.values()
                   if c["published"] is not None)
        bags[via] = BagReader(launch.bag_dir)
        taps[via] = int(np.load(launch.log_dir / "recorder.npz")["tap_messages"])
    tapped = tap_topics(sc.robot_names, ground_truth=True)
    assert set(tapped) <= set(bags["tap"].topics())
    for topic in tapped:
        got, want = ([m.data for m in bags[via].messages([topic])] for via in ("tap", "topics"))
        assert got == want and len(got) >= sc.steps, topic
        assert bags["tap"].topics()[topic] == bags["topics"].topics()[topic]
        assert bags["tap"].channel_metadata(topic) == bags["topics"].channel_metadata(topic)
    assert taps["topics"] == 0
    # One per process and period (a container per robot and the leader's and field's
    # processes: 5) and the first outputs, and each node may send one as it finishes.
    assert per_period * sc.steps <= taps["tap"] <= per_period * (sc.steps + 1) + 2 * sc.n + 2


def test_a_bad_placement_is_refused_in_one_line(tmp_path):
    with pytest.raises(ValueError, match=r"^--compose: unknown placement 'robots'"):
        Launch(load_scenario("p2p", {"duration": 0.1}), tmp_path, compose="robots")


def test_the_container_refuses_what_it_cannot_compose_in_one_line(env):
    proc = subprocess.run([sys.executable, "-m", "iasbrr_bringup.container", "/robot_1/plant",
                           "/recorder", "--ros-args"], capture_output=True, text=True,
                          env=env, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("error: container: no composable node '/recorder'; the "
                                   "composable nodes are plant, controller, leader, "
                                   "obstacle_field")


def test_lockstep_metrics_equal_in_process_metrics(busy_run):
    sc, _, dist = busy_run
    a, b = summary(dist, mode="lockstep"), summary(simulate(sc))
    assert a["mode"] == "lockstep" and b["mode"] == "inprocess"
    for key in ("ISE", "IAE", "ITAE", "ITSE"):
        assert a["metrics"][key] == pytest.approx(b["metrics"][key], rel=1e-9)
    for ra, rb in zip(a["robots"], b["robots"]):
        assert ra["final_position_error_m"] == pytest.approx(rb["final_position_error_m"],
                                                             rel=1e-9, abs=1e-12)
    assert a["max_abs_tilt_rad"] == pytest.approx(b["max_abs_tilt_rad"], rel=1e-9)


def test_every_node_wrote_its_log_and_params(busy_run):
    _, launch, _ = busy_run
    names = sorted(p.name for p in launch.log_dir.glob("*.npz"))
    assert names == sorted(["leader.npz", "obstacle_field.npz", "recorder.npz"]
                           + [f"robot_{i}__{k}.npz" for i in (1, 2, 3)
                              for k in ("plant", "controller")])
    assert (launch.out / "params.yaml").exists()
    # Every node's CPU time over its periods (the recorder's over the /clock it recorded).
    cpu = cpu_per_node_period(launch.scenario, launch.log_dir)
    assert set(cpu) == {"plant", "controller", "leader", "obstacle", "recorder"}
    assert all(v > 0 for v in cpu.values()), cpu
    for name in names:
        with np.load(launch.log_dir / name) as log:
            assert int(log["cpu_periods"]) >= launch.scenario.steps, name


def test_subscriptions_follow_the_communication_graph(tmp_path):
    """Read the live ROS graph: controller i subscribes to the states (and field corrections)
    of exactly its in-neighbours, and to the leader only when pinned."""
    import rclpy
    sc = load_scenario("p2p", {**BUSY, "duration": 30.0})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    rclpy.init()
    node = rclpy.create_node("graph_probe")
    try:
        launch.start()
        expected = {}
        for i, robot in enumerate(sc.robot_names):
            topics = {state_topic(robot), correction_topic(robot)}
            for j in sc.graph.in_neighbours(i):
                topics |= {state_topic(sc.robot_names[j]), correction_topic(sc.robot_names[j])}
            if sc.graph.pinned(i):
                topics |= {REFERENCE_TOPIC, LEADER_SHIFT_TOPIC}
            expected[robot] = topics
        seen = {}

        def truth_published():          # the plants' publishers are discovered on their own
            return all(node.get_publishers_info_by_topic(uncertainty_topic(r))
                       for r in sc.robot_names)

        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and (seen != expected or not truth_published()):
            rclpy.spin_once(node, timeout_sec=0.2)
            launch.poll()
            for robot in sc.robot_names:
                try:
                    subs = node.get_subscriber_names_and_types_by_node("controller", f"/{robot}")
                except Exception:               # the node is not discovered yet
                    continue
                seen[robot] = {name for name, _ in subs if name != "/parameter_events"}
        assert seen == expected
        assert truth_published()
        for robot in sc.robot_names:        # the learner's ground truth is for analysis only
            truth = node.get_subscriptions_info_by_topic(uncertainty_topic(robot))
            assert not [s for s in truth if s.node_name == "controller"]
        assert REFERENCE_TOPIC not in seen["robot_3"] and state_topic("robot_1") not in \
            seen["robot_3"]
    finally:
        launch.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    _no_child_left(launch)


def test_a_dead_node_stops_the_run_and_is_named(tmp_path):
    sc = load_scenario("p2p", {"duration": 60.0})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    victim = None
    try:
        launch.start()
        victim = launch.process_of("robot_2/controller")
        time.sleep(3.0)
        os.kill(victim.proc.pid, signal.SIGKILL)
        with pytest.raises(NodeFailed, match=r"/robot_2/controller"):
            deadline = time.monotonic() + 20
            while not launch.poll() and time.monotonic() < deadline:
                time.sleep(0.05)
    finally:
        launch.stop()
    _no_child_left(launch)


def _cli(args, **kw):
    return subprocess.Popen([sys.executable, LAUNCH, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_cli_json_contract_and_clean_exit(tmp_path):
    proc = _cli(["p2p", "--duration", "0.3", "--json", "--quiet", "--out", str(tmp_path),
                 "--domain-id", os.environ["ROS_DOMAIN_ID"]])
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 0, err
    report = json.loads(out)
    assert report["mode"] == "lockstep" and report["steps"] == 300
    assert report["compose"] == "none"
    # over the stepping window, so above the whole run's sim time over wall time
    assert report["real_time_factor"] >= report["sim_time_s"] / report["wall_time_s"] > 0
    assert 0 < report["start_to_first_step_s"] < report["wall_time_s"]
    assert set(report["metrics"]) == {"ISE", "IAE", "ITAE", "ITSE", "effort", "chattering",
                                      "chattering_hf"}
    assert len(report["estimation"]["robots"]) == 3 and "r2_mean" in report["estimation"]
    assert [r["name"] for r in report["robots"]] == ["robot_1", "robot_2", "robot_3"]
    assert set(report["cpu_us_per_node_period"]) == {"plant", "controller", "leader",
                                                     "obstacle", "recorder"}


def _children_of(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True,
                         text=True).stdout
    return [int(p) for p in out.split()]


@pytest.mark.parametrize("sig, code, compose, processes", [
    (signal.SIGINT, 130, "none", 9),            # 2n + 2 nodes and the recorder
    (signal.SIGTERM, 143, "none", 9),
    (signal.SIGINT, 130, "robot", 6),           # a container per robot, leader, field, recorder
    (signal.SIGTERM, 143, "all", 2)])           # one container and the recorder
def test_cli_signal_stops_every_node(tmp_path, sig, code, compose, processes):
    watch = ClockWatch(1_000_000)               # p2p: 1 kHz
    proc = _cli(["p2p", "--duration", "60", "--quiet", "--out", str(tmp_path),
                 "--domain-id", os.environ["ROS_DOMAIN_ID"], "--compose", compose])
    children = []
    try:
        deadline = time.monotonic() + 90
        while watch.step < 10:                  # the run is stepping (a container starts later
            assert time.monotonic() < deadline  # than the recorder that makes the bag)
            watch.spin(0.1)
        children = _children_of(proc.pid)
        assert len(children) == processes
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == code, err
        assert "Traceback" not in err
        for pid in children:
            assert not alive(pid)
        from iasbrr_recording.bag import BagReader    # the recorder finalised its bag
        assert (tmp_path / "bag" / "metadata.yaml").exists()
        assert "/leader/reference" in BagReader(tmp_path / "bag").topics()
    finally:
        watch.close()
        for pid in [proc.pid] + children:
            if alive(pid):
                os.kill(pid, signal.SIGKILL)
        proc.wait()


def test_unwritable_out_folder_is_a_clear_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    proc = _cli(["p2p", "--duration", "0.3", "--out", str(blocker / "run")])
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().startswith("error: --out:") and "Traceback" not in err


def test_realtime_mode_stays_close_to_lockstep(tmp_path):
    """Wall-clock timers with zero-order hold at 200 Hz: the robots balance and the indexes stay
    within a few per cent of the deterministic run; missed ticks and stale inputs are counted."""
    sc = load_scenario("p2p", {"control_rate": 200.0, "duration": 4.0})
    with judged_by_the_machine(sc.dt) as judge:
        launch = judge.watch(Launch(sc, tmp_path, mode="realtime",
                                    domain_id=int(os.environ["ROS_DOMAIN_ID"])))
        policies = {}

        def threads_once_running():
            """Once the run started (every node listens): the scheduling of every thread."""
            log = launch.log_dir / "leader.log"
            if policies or not (log.exists() and "realtime run started" in log.read_text()):
                return
            for child in launch.children:
                seen = set()
                for tid in os.listdir(f"/proc/{child.proc.pid}/task"):
                    try:
                        seen.add((os.sched_getscheduler(int(tid)),
                                  os.sched_getparam(int(tid)).sched_priority))
                    except ProcessLookupError:
                        pass
                policies[child.name] = seen

        wall = launch.run(threads_once_running, timeout_s=180)
        _no_child_left(launch)
        from iasbrr_bringup.run_logs import tick_latency, timing_counts
        realtime = summary(result_from_logs(sc, launch.log_dir, wall), mode="realtime")
        lockstep = summary(simulate(sc))
        assert not realtime["fell"] and realtime["max_abs_tilt_rad"] < 0.2
        for key in ("ISE", "IAE"):
            assert realtime["metrics"][key] == pytest.approx(lockstep["metrics"][key], rel=0.05)
        counts = timing_counts(sc, launch.log_dir)
        assert set(counts) == {"missed_ticks", "stale_inputs", "dropped_inputs"}
        assert set(counts["dropped_inputs"].values()) == {0}     # no faults were asked for
        # Every thread of the loop's nodes under SCHED_FIFO 50 (where permitted), the recorder's
        # normally scheduled; and how late each node started its periods.
        loop = {key: seen for key, seen in policies.items() if key != "recorder"}
        assert len(loop) == 8 and policies["recorder"] == {(os.SCHED_OTHER, 0)}
        want = ({(os.SCHED_FIFO, 50)} if launch.scheduling == "SCHED_FIFO 50"
                else {(os.SCHED_OTHER, 0)})
        assert all(seen == want for seen in loop.values()), loop
        latency = tick_latency(sc, launch.log_dir)
        assert set(latency) == set(counts["missed_ticks"])
        assert all(0 < v["p50"] <= v["p99"] <= v["max"] for v in latency.values())


@pytest.mark.parametrize("compose_a, compose_b", [("none", "none"), ("robot", "all")])
def test_only_splits_one_run_over_two_launchers(tmp_path, compose_a, compose_b):
    """The multi-host procedure on one host: robot_2's pair in one launcher, the rest in
    another, one domain; together they make one complete, recorded run. The placement applies
    to the nodes each launcher starts (robot_2's pair in one container; the rest in one
    container beside the recorder)."""
    domain = os.environ["ROS_DOMAIN_ID"]
    common = ["p2p", "--duration", "0.5", "--quiet", "--domain-id", domain]
    a = _cli([*common, "--out", str(tmp_path / "a"), "--only", "robot_2",
              "--compose", compose_a])
    b = _cli([*common, "--out", str(tmp_path / "b"), "--only", "robot_1", "robot_3", "leader",
              "obstacle_field", "recorder", "--compose", compose_b])
    try:
        for proc in (a, b):
            _, err = proc.communicate(timeout=120)
            assert proc.returncode == 0, err
    finally:
        for proc in (a, b):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    assert sorted(p.name for p in (tmp_path / "a" / "nodes").glob("*.npz")) == [
        "robot_2__controller.npz", "robot_2__plant.npz"]
    logs = {"none": ["robot_2__controller", "robot_2__plant"], "robot": ["robot_2"]}
    assert sorted(p.stem for p in (tmp_path / "a" / "nodes").glob("*.log")) == logs[compose_a]
    if compose_b == "all":
        assert sorted(p.stem for p in (tmp_path / "b" / "nodes").glob("*.log")) == [
            "container", "recorder"]
    from iasbrr_recording.bag import BagReader
    counts = BagReader(tmp_path / "b" / "bag").counts()
    assert counts["/robot_2/state"] == 501 and counts["/robot_2/cmd"] == 500


def test_the_bag_holds_every_message_every_node_sent(busy_run):
    _, launch, _ = busy_run
    topics = launch.bag_topics()
    sent = {t: c["published"] for t, c in topics.items() if c["published"] is not None}
    assert "/tf" in sent                           # (a publisher in every plant: summed)
    assert "/clock" in sent and "/scene" in sent and "/robot_2/controller_state" in sent
    assert {t: topics[t]["recorded"] for t in sent} == sent


def test_realtime_survives_ten_percent_message_loss(tmp_path):
    from iasbrr_bringup.run_logs import timing_counts
    sc = load_scenario("p2p", {"control_rate": 200.0, "duration": 4.0})
    with judged_by_the_machine(sc.dt) as judge:
        launch = judge.watch(Launch(sc, tmp_path, mode="realtime", drop=0.1, record=False,
                                    domain_id=int(os.environ["ROS_DOMAIN_ID"])))
        wall = launch.run(timeout_s=180)
        report = summary(result_from_logs(sc, launch.log_dir, wall), mode="realtime")
        assert not report["fell"] and report["max_abs_tilt_rad"] < 0.2
        dropped = sum(timing_counts(sc, launch.log_dir)["dropped_inputs"].values())
        assert dropped > 0.05 * sc.steps


@pytest.mark.parametrize("compose, named", [
    ("none", r"node /robot_\d/plant stopped \(the robot fell\)"),
    ("robot", r"container robot_(\d) \(nodes /robot_\1/plant, /robot_\1/controller\) stopped "
              r"\(the robot fell: node /robot_\1/plant\)")])
def test_a_fall_stops_the_run_with_a_report_and_an_intact_bag(tmp_path, compose, named):
    from iasbrr_recording.bag import BagReader
    sc = load_scenario("p2p", {"duration": 5.0, "fall_limit": 0.03})
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), compose=compose)
    with pytest.raises(NodeFailed, match=named):
        launch.run(timeout_s=120)
    _no_child_left(launch)
    assert (launch.bag_dir / "metadata.yaml").exists()       # finalised, not recovered
    counts = BagReader(launch.bag_dir).counts()
    assert 0 < counts["/robot_1/state"] < sc.steps
