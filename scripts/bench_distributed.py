#!/usr/bin/env python3
"""
Speed of the distributed lockstep run against a bare rclpy barrier loop (prints figures).

    scripts/bench_distributed.py [--robots 3 6 12] [--compose none robot all] [--rate HZ]
        [--duration S] [--repeat N] [--only real|barrier] [--record [--record-via tap|topics]]
        [--fastdds-profile XML]
        [--barrier-qos step|volatile] [--barrier-names full|none] [--json]

For every team size (the p2p scenario widened to n robots by `bench_inprocess.team_scenario`)
and every placement of the nodes in processes (``--compose``, `iasbrr_bringup.launcher.place`:
one process per node, one per robot, one container), real and barrier back to back:

* real: the 2n + 2 nodes started by `iasbrr_bringup.launcher.Launch` in that placement
  (without the recorder unless ``--record``);
* barrier: the same processes, of this very script (``--role``, hidden), with the same node
  names, topics, message types and sizes (``sensor_msgs/JointState`` serialised by
  `iasbrr_common.cdr` and taken raw, as the nodes do; ``/clock``, ``/scene`` markers, the
  analysis topic ``uncertainty`` every period, the viewer topics ``/tf``, odometry and the
  leader's pose at their rate, built as the nodes build them), QoS (``STEP_QOS``,
  ``VIEW_QOS``), executor (the EventsExecutor in its own loop, ``spin_until_future_complete``
  as `ros_io.run_nodes`, or the SingleThreadedExecutor with ``IASBRR_EXECUTOR=single``),
  bytes published straight to the C++ publisher as the nodes do, the start gates, and the
  same waits (each process waits for exactly the inputs the real node waits for and publishes
  the same outputs), but no computation at all: the limit of rclpy + Fast DDS for this
  dataflow on this machine. A run that stalls or fails is said and run once more
  (``failed_attempts`` in the JSON).

Both are measured the same way, excluding startup: a small subscriber in this process, in the
run's domain, stamps every ``/clock`` message on arrival and reads the CPU time (utime + stime,
/proc) of every child every 1 % of the run; the window runs from the /clock of step ``skip``
(default: 10 % of the run, at least 20) to the last sample (the last few /clock messages may be
lost when the leader exits). Reported: steps/s, real-time factor, child CPU per step (total and
per node kind) and the cores it kept busy; ``rusage`` is the total CPU of all children including
startup (RUSAGE_CHILDREN delta). Every process, this one included, gets
`iasbrr_bringup.dds.localhost_env` with a fresh domain id per run.

The ``--barrier-*`` and ``--fastdds-profile`` options are variants for finding where the time
goes. Targets: real >= 70 % of the barrier's steps/s in every placement; at 1 kHz with
``--compose all --record``, >= 1x real time.
Nothing here asserts: the machine may be shared, so use ``--repeat`` and read the spread
(median [min-max]; the ratio is taken per repetition, real and barrier back to back).
``--plant mujoco`` runs the real runs' plant nodes on the 3D plant (``plant_model`` in each
row). ``--json`` prints, on stdout (the rest goes to stderr), ``{"runs": [{"placement",
"robots", "rate_hz", "plant_model", "steps_per_s", "barrier_steps_per_s", "ratio",
"real_time_factor",
"cpu_us_per_node_period", "node_us_per_period", ...}, ...]}``: medians over the repetitions;
``cpu_us_per_node_period`` is the real run's child CPU per step over its number of nodes (also:
the barrier's, the cores each kept busy, and ``vs_none``, steps/s over those of ``--compose
none``). ``node_us_per_period`` is the nodes' own work per period: per process kind (a node
kind, ``plant``, ``controller``, ``leader``, ``obstacle``, or the kinds a container holds, such
as ``controller+plant``), its CPU per step over its number of nodes, less the same figure of
the barrier in the same placement, per repetition (real and barrier back to back), in µs; the
recorder, which the barrier has not, is left out; null without both kinds of run.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
CLK_TCK = os.sysconf("SC_CLK_TCK")
START_TIMEOUT_S = 120.0         # wall seconds from start to the window's first /clock
STALL_TIMEOUT_S = 30.0          # wall seconds without a new /clock once running
SETTLE_S = 0.5                  # barrier: wait after the start gate opens (see at_start)


def _team_scenario():
    spec = importlib.util.spec_from_file_location("bench_inprocess", HERE / "bench_inprocess.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.team_scenario


# --------------------------------------------------------------------------------------------
# The barrier processes (hidden --role): the real nodes' plumbing without their computation.
# --------------------------------------------------------------------------------------------

def _barrier_main(spec_paths: list[str]) -> None:
    """Run the barrier nodes of the given spec files in this process (one executor)."""
    import numpy as np
    import rclpy
    from rclpy.clock import Clock as RosClock, ClockType
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.experimental import EventsExecutor
    from rclpy.node import Node
    from rclpy.task import Future
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from visualization_msgs.msg import Marker, MarkerArray

    from formation_leader.leader_node import PARAMS as LEADER_PARAMS
    from iasbrr_common.lockstep import StepInputs
    from iasbrr_common.cdr import JointCdr, clock_cdr, stamp_of_cdr
    from iasbrr_common.frames import WORLD_FRAME, base_frame, body_frame
    from iasbrr_common.ros_io import direct_publish, qos_profile
    from iasbrr_common.ros_tf import TFMessage, tf_cdr
    from iasbrr_common.topics import (CLOCK_TOPIC, CMD_NAMES, LEADER_POSE_TOPIC,
                                      LEADER_SHIFT_TOPIC, REFERENCE_TOPIC, SCENE_TOPIC,
                                      STATE_NAMES, STEP_QOS, TF_TOPIC, UNCERTAINTY_NAMES,
                                      VIEW_QOS, XY_NAMES, QosSpec, correction_topic, diag_names,
                                      diag_topic, odom_topic, stamp_of, state_topic, step_of,
                                      cmd_topic, uncertainty_topic, viz_every)
    from iasbrr_control.ihsmc import DIAG_NAMES
    from iasbrr_sim.plant_node import PARAMS as PLANT_PARAMS

    specs = [json.loads(Path(path).read_text()) for path in spec_paths]
    opts = specs[0]["options"]
    nodes: list = []
    done = Future()

    def make_node(spec):
        role, p = spec["role"], spec["params"]
        qos_spec = STEP_QOS if opts["qos"] == "step" else QosSpec("reliable", "volatile",
                                                                  STEP_QOS.depth)
        qos = qos_profile(qos_spec)
        dt_ns = int(round(1e9 / p["control_rate"]))
        steps = p["steps"]

        def cdr(labels):
            """Return a topic's JointState serialiser (as the real nodes, `iasbrr_common.cdr`)."""
            return JointCdr(labels if opts["names"] == "full" else ())

        def step_of_raw(data: bytes) -> int:
            return step_of(*stamp_of_cdr(data), dt_ns)

        def zeros(n):
            return np.zeros(n)

        def at_start(node, action) -> None:
            """
            Start the first publication of a node, once nothing it publishes can be lost.

            STEP_QOS is volatile: as the real nodes (`IasbrrNode.start_barrier`), a node waits
            until each of its publishers has the run's subscribers matched (the launcher's
            ``subscribers.*`` parameters; no recorder here). The ``--barrier-qos volatile``
            variant instead holds it back until a common wall-clock start time (after
            discovery) given by the benchmark.
            """
            start_at = opts.get("start_at")
            if opts["qos"] == "step" or start_at is None:
                counts = dict(zip(p.get("subscribers.topics", []),
                                  p.get("subscribers.counts", [])))
                counts[CLOCK_TOPIC] = 1         # the benchmark's /clock observer
                ready_at = []

                def ready() -> bool:
                    # Matched on the writer's side; the readers may match a little later and
                    # a volatile reader drops what came before: settle (start-up only).
                    if not ready_at and all(pub.get_subscription_count()
                                            >= counts.get(pub.topic_name, 0)
                                            for pub in node.publishers):
                        ready_at.append(time.monotonic() + SETTLE_S)
                    return bool(ready_at) and time.monotonic() >= ready_at[0]
            else:
                def ready() -> bool:
                    return time.time() >= start_at

            def check() -> None:
                # Once only, as the real nodes' gate: an executor may still dispatch a tick
                # that was due before the timer was destroyed.
                if not started and ready():
                    started.append(True)
                    node.destroy_timer(timer)
                    action()
            started: list = []
            timer = node.create_timer(0.01, check,
                                      clock=RosClock(clock_type=ClockType.STEADY_TIME))

        class Barrier(Node):
            def __init__(self, name: str, namespace: str) -> None:
                super().__init__(name, namespace=namespace)
                self.finished = False
                self.k = 0
                # the real nodes' one-second watchdog timer
                self.create_timer(1.0, lambda: None,
                                  clock=RosClock(clock_type=ClockType.STEADY_TIME))

            def create_publisher(self, *args, **kwargs):
                """Bytes go straight to the C++ publisher, as the nodes' (`direct_publish`)."""
                pub = super().create_publisher(*args, **kwargs)
                pub.publish = direct_publish(pub)
                return pub

            def finish(self, publishers) -> None:
                deadline = time.monotonic() + 2.0
                for pub in publishers:
                    pub.wait_for_all_acked(rclpy.duration.Duration(
                        seconds=max(0.0, deadline - time.monotonic())))
                self.finished = True
                if all(node.finished for node in nodes):
                    done.set_result(True)

        class Plant(Barrier):
            def __init__(self) -> None:
                super().__init__("plant", spec["namespace"])
                robot = p["robot"]
                self.pub_state = self.create_publisher(JointState, state_topic(robot), qos)
                self.pub_xi = self.create_publisher(JointState, uncertainty_topic(robot), qos)
                self.cdr_state, self.cdr_xi = cdr(STATE_NAMES), cdr(UNCERTAINTY_NAMES)
                # the viewer topics, at the plant node's rate and built as it builds them
                self.viz_every = viz_every(p["control_rate"], p.get(
                    "viz_rate", PLANT_PARAMS["viz_rate"].default))
                self.frames = (base_frame(robot), body_frame(robot))
                self.pub_tf = self.create_publisher(TFMessage, TF_TOPIC, qos_profile(VIEW_QOS))
                self.pub_odom = self.create_publisher(Odometry, odom_topic(robot),
                                                      qos_profile(VIEW_QOS))
                self.create_subscription(JointState, cmd_topic(robot), self.cmd_callback, qos,
                                         raw=True)
                at_start(self, self.publish_state)

            def publish_state(self) -> None:
                sec, nanosec = stamp_of(self.k, dt_ns)
                self.pub_state.publish(self.cdr_state.encode(sec, nanosec, zeros(4), zeros(4)))
                if self.viz_every and self.k % self.viz_every == 0:
                    base, body = self.frames
                    self.pub_tf.publish(tf_cdr(sec, nanosec, [
                        (WORLD_FRAME, base, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0)),
                        (base, body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 1.0))]))
                    odom = Odometry()
                    odom.header.stamp.sec, odom.header.stamp.nanosec = sec, nanosec
                    odom.header.frame_id, odom.child_frame_id = WORLD_FRAME, base
                    self.pub_odom.publish(odom)
                if self.k == steps:
                    self.finish([self.pub_state])

            def cmd_callback(self, data) -> None:
                k = step_of_raw(data)
                if k != self.k or self.finished:
                    return
                self.pub_xi.publish(self.cdr_xi.encode(*stamp_of(k, dt_ns), zeros(6)))
                self.k = k + 1
                self.publish_state()

        class Controller(Barrier):
            def __init__(self) -> None:
                super().__init__("controller", spec["namespace"])
                robot = p["robot"]
                nb_names = p.get("in_neighbours.names", [])
                topics = {"state": state_topic(robot), "correction": correction_topic(robot)}
                for name in nb_names:
                    topics[f"state:{name}"] = state_topic(name)
                    topics[f"correction:{name}"] = correction_topic(name)
                if p["pin"] > 0:
                    topics.update(reference=REFERENCE_TOPIC, leader_shift=LEADER_SHIFT_TOPIC)
                self.inputs = StepInputs(list(topics))
                for name, topic in topics.items():
                    self.create_subscription(JointState, topic,
                                             lambda msg, name=name: self.input_callback(name, msg),
                                             qos, raw=True)
                self.pub_cmd = self.create_publisher(JointState, cmd_topic(robot), qos)
                self.pub_diag = self.create_publisher(JointState, diag_topic(robot), qos)
                self.n_diag = len(diag_names(DIAG_NAMES))
                self.cdr_cmd, self.cdr_diag = cdr(CMD_NAMES), cdr(diag_names(DIAG_NAMES))
                self.ready = False          # as the real node: no output before the gate
                at_start(self, self.open_gate)

            def open_gate(self) -> None:
                self.ready = True
                self.run_complete_steps()

            def input_callback(self, name, data) -> None:
                k = step_of_raw(data)
                if k < self.k or self.finished:
                    return
                self.inputs.put(name, k, data)
                self.run_complete_steps()

            def run_complete_steps(self) -> None:
                while self.ready and not self.finished and self.inputs.complete(self.k):
                    self.inputs.pop(self.k)
                    k = self.k
                    stamp = stamp_of(k, dt_ns)
                    self.pub_cmd.publish(self.cdr_cmd.encode(*stamp, effort=zeros(5)))
                    self.pub_diag.publish(self.cdr_diag.encode(*stamp,
                                                               position=zeros(self.n_diag)))
                    self.k = k + 1
                    if self.k == steps:
                        self.finish([self.pub_cmd, self.pub_diag])

        class Leader(Barrier):
            def __init__(self) -> None:
                super().__init__("leader", spec["namespace"])
                robots = p["robots"]
                self.pub_ref = self.create_publisher(JointState, REFERENCE_TOPIC, qos)
                self.cdr_ref = cdr(XY_NAMES)
                self.pub_clock = self.create_publisher(Clock, CLOCK_TOPIC, qos)
                self.pub_pose = self.create_publisher(PoseStamped, LEADER_POSE_TOPIC,
                                                      qos_profile(VIEW_QOS))
                self.viz_every = viz_every(p["control_rate"], p.get(
                    "viz_rate", LEADER_PARAMS["viz_rate"].default))
                self.inputs = StepInputs(robots)
                for robot in robots:
                    self.create_subscription(JointState, state_topic(robot),
                                             lambda msg, r=robot: self.state_callback(r, msg), qos,
                                             raw=True)
                # the real leader's start gate: ref(0) once every expected listener is there
                self.gate = self.create_timer(0.01, self.open_gate,
                                              clock=RosClock(clock_type=ClockType.STEADY_TIME))

            def open_gate(self) -> None:
                if (self.gate is not None
                        and self.pub_ref.get_subscription_count() >= p.get("start_after", 0)):
                    self.destroy_timer(self.gate)
                    self.gate = None            # once only (a tick due before the destroy)
                    at_start(self, lambda: self.publish_reference(0))

            def publish_reference(self, k: int) -> None:
                sec, nanosec = stamp_of(k, dt_ns)
                self.pub_ref.publish(self.cdr_ref.encode(sec, nanosec, zeros(2), zeros(2),
                                                         zeros(2)))
                if self.viz_every and k % self.viz_every == 0:
                    pose = PoseStamped()
                    pose.header.stamp.sec, pose.header.stamp.nanosec = sec, nanosec
                    pose.header.frame_id = WORLD_FRAME
                    pose.pose.orientation.w = 1.0
                    self.pub_pose.publish(pose)

            def state_callback(self, robot, data) -> None:
                k = step_of_raw(data)
                if k < self.k or self.finished:
                    return
                self.inputs.put(robot, k, None)
                while not self.finished and self.inputs.complete(self.k):
                    self.inputs.pop(self.k)
                    self.pub_clock.publish(clock_cdr(*stamp_of(self.k, dt_ns)))
                    if self.k + 1 < steps:
                        self.publish_reference(self.k + 1)
                    self.k += 1
                    if self.k > steps:
                        self.finish([self.pub_ref])

        class Obstacle(Barrier):
            def __init__(self) -> None:
                super().__init__("obstacle_field", spec["namespace"])
                self.robots = p["robots"]
                self.pub_corr = [self.create_publisher(JointState, correction_topic(r), qos)
                                 for r in self.robots]
                self.pub_shift = self.create_publisher(JointState, LEADER_SHIFT_TOPIC, qos)
                self.pub_scene = self.create_publisher(MarkerArray, SCENE_TOPIC, qos)
                self.cdr_xy = cdr(XY_NAMES)
                self.inputs = StepInputs(list(self.robots) + ["reference"])
                for robot in self.robots:
                    self.create_subscription(JointState, state_topic(robot),
                                             lambda msg, r=robot: self.input_callback(r, msg), qos,
                                             raw=True)
                self.create_subscription(JointState, REFERENCE_TOPIC,
                                         lambda msg: self.input_callback("reference", msg), qos,
                                         raw=True)
                self.marker_every = max(1, int(round(p.get("marker_period", 0.05) * 1e9 / dt_ns)))
                n_obstacles = len(json.loads(p["obstacles"]))
                # the real node's markers: robot + target per robot, the leader, 2 per obstacle
                n_markers = 2 * len(self.robots) + 1 + 2 * n_obstacles
                self.scene = MarkerArray(markers=[Marker() for _ in range(n_markers)])
                at_start(self, lambda: self.publish(0))

            def publish(self, k: int) -> None:
                stamp = stamp_of(k, dt_ns)
                for pub in self.pub_corr + [self.pub_shift]:      # one message each, as the node
                    pub.publish(self.cdr_xy.encode(*stamp, zeros(2), zeros(2), zeros(2)))

            def input_callback(self, name, data) -> None:
                k = step_of_raw(data)
                if k < self.k or self.finished:
                    return
                self.inputs.put(name, k, data)
                while not self.finished and self.inputs.complete(self.k):
                    self.inputs.pop(self.k)
                    k = self.k
                    if k % self.marker_every == 0:
                        stamp = stamp_of(k, dt_ns)
                        for m in self.scene.markers:
                            m.header.stamp.sec, m.header.stamp.nanosec = stamp
                        self.pub_scene.publish(self.scene)
                    self.k = k + 1
                    if self.k < steps:
                        self.publish(self.k)
                    else:
                        self.finish(self.pub_corr + [self.pub_shift])

        factory = {"plant": Plant, "controller": Controller, "leader": Leader,
                   "obstacle": Obstacle}[role]
        return factory()

    rclpy.init()
    try:
        for spec in specs:
            nodes.append(make_node(spec))
        executor = EventsExecutor() if os.environ.get("IASBRR_EXECUTOR", "events") == "events" \
            else SingleThreadedExecutor()
        for node in nodes:
            executor.add_node(node)
        while rclpy.ok() and not done.done():                               # as run_nodes
            executor.spin_until_future_complete(done, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()


# --------------------------------------------------------------------------------------------
# The benchmark process: /clock observer, CPU sampling, the two kinds of run.
# --------------------------------------------------------------------------------------------

def _cpu_ticks(pid: int) -> int:
    """Return utime + stime of a process in clock ticks (0 when it is gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0
    return int(fields[11]) + int(fields[12])


class ClockObserver:
    """
    Stamps every /clock message of one domain on arrival (own context, own thread).

    It also samples the children's CPU time when the window opens and when the last step arrives.
    """

    def __init__(self, domain_id: int, skip: int, dt_ns: int, sample_every: int) -> None:
        import rclpy
        import rclpy.signals
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rosgraph_msgs.msg import Clock

        from iasbrr_common.topics import CLOCK_TOPIC
        self.skip, self.dt_ns, self.sample_every = skip, dt_ns, sample_every
        self.pids: dict[int, str] = {}           # pid -> node kind
        # (step, arrival time, CPU ticks per pid) from step `skip` on, every `sample_every`
        # steps: the window ends at the last sample (the last few /clock messages may be lost
        # when the leader exits, and the CPU must be read while the nodes still run)
        self.samples: list[tuple[int, float, dict[int, int]]] = []
        self.k_latest, self.t_latest = -1, None
        self.context = Context()
        # no rclpy signal handler: Ctrl-C must reach the main thread (and its finally blocks)
        rclpy.init(context=self.context, domain_id=domain_id,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        self.node = rclpy.create_node("bench_clock_observer", context=self.context)
        self.node.create_subscription(Clock, CLOCK_TOPIC, self._clock, 1000)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _clock(self, msg) -> None:
        now = time.perf_counter()
        k = (msg.clock.sec * 1_000_000_000 + msg.clock.nanosec + self.dt_ns // 2) // self.dt_ns
        if k > self.k_latest:
            self.k_latest, self.t_latest = k, now
        if k >= self.skip and (not self.samples
                               or k - self.samples[-1][0] >= self.sample_every):
            self.samples.append((k, now, {pid: _cpu_ticks(pid) for pid in self.pids}))

    def close(self) -> None:
        self._stop = True
        self.thread.join(timeout=2.0)
        self.executor.shutdown()
        self.node.destroy_node()
        self.context.try_shutdown()

    def result(self, dt: float) -> dict:
        if len(self.samples) < 2:
            raise RuntimeError(f"too few /clock messages after step {self.skip} "
                               f"(last seen {self.k_latest})")
        (k0, t0, cpu0), (k1, t1, cpu1) = self.samples[0], self.samples[-1]
        steps, wall = k1 - k0, t1 - t0
        cpu = {}
        for pid, kind in self.pids.items():
            cpu[kind] = cpu.get(kind, 0.0) + (cpu1.get(pid, 0) - cpu0.get(pid, 0)) / CLK_TCK
        return {"k_start": k0, "k_end": k1, "steps": steps, "wall": wall,
                "steps_per_s": steps / wall, "rtf": steps * dt / wall, "cpu_s": cpu,
                "cpu_per_step_us": {kd: 1e6 * s / steps for kd, s in cpu.items()},
                "cpu_total_per_step_us": 1e6 * sum(cpu.values()) / steps,
                "cores_busy": sum(cpu.values()) / wall}


def _kind(key: str) -> str:
    from iasbrr_common.topics import node_kind
    return node_kind(key)


def _children_cpu_s() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _watch(observer: ClockObserver, poll, started: float) -> None:
    """Wait until every child exited; raise on a start or stall timeout."""
    while not poll():
        now = time.perf_counter()
        if observer.k_latest < observer.skip:
            if now - started > START_TIMEOUT_S:
                raise RuntimeError(f"no /clock of step {observer.skip} after "
                                   f"{START_TIMEOUT_S:.0f} s (latest {observer.k_latest})")
        elif now - observer.t_latest > STALL_TIMEOUT_S:
            raise RuntimeError(f"no /clock for {STALL_TIMEOUT_S:.0f} s after step "
                               f"{observer.k_latest}: stalled, or a node did not exit")
        time.sleep(0.05)


PROFILE_OVERRIDE: str | None = None        # --fastdds-profile


def _profile_env() -> dict[str, str]:
    from iasbrr_bringup.dds import _PROFILE_VARS
    return {key: PROFILE_OVERRIDE for key in _PROFILE_VARS} if PROFILE_OVERRIDE else {}


def _sample_every(scenario) -> int:
    return max(5, scenario.steps // 100)


def _process_kind(keys) -> str:
    """Return a process's label in the CPU figures: its node kinds (``controller+plant``)."""
    return "+".join(sorted({_kind(key) for key in keys}))


def _kind_nodes(processes) -> dict[str, int]:
    """Return the number of nodes of each process kind, from (process, its node keys) pairs."""
    out: dict[str, int] = {}
    for keys in processes:
        keys = list(keys)
        kind = _process_kind(keys)
        out[kind] = out.get(kind, 0) + len(keys)
    return out


def node_us_per_period(real: list[dict], barrier: list[dict]) -> dict[str, float] | None:
    """
    Return the nodes' own CPU per node-period [µs] per process kind, real less barrier.

    ``real`` and ``barrier`` are the repetitions of one placement and team size, paired in
    order (back to back): per kind, the median over the pairs of its child CPU per step over
    its number of nodes (``cpu_per_step_us`` / ``kind_nodes``), less the barrier's. Kinds the
    barrier has not (the recorder) are left out; None without a pair.
    """
    diffs: dict[str, list[float]] = {}
    for r, b in zip(real, barrier):
        for kind, us in r["cpu_per_step_us"].items():
            if kind in b["cpu_per_step_us"]:
                own = us / r["kind_nodes"][kind]
                bare = b["cpu_per_step_us"][kind] / b["kind_nodes"][kind]
                diffs.setdefault(kind, []).append(own - bare)
    if not diffs:
        return None
    return {kind: round(statistics.median(v), 1) for kind, v in sorted(diffs.items())}


def run_real(scenario, skip: int, workdir: Path, record: bool = False,
             compose: str = "none", record_via: str = "tap") -> dict:
    from iasbrr_bringup.launcher import Launch
    out = Path(tempfile.mkdtemp(prefix="real_", dir=workdir))
    launch = Launch(scenario, out, record=record, compose=compose, record_via=record_via)
    launch.env.update(_profile_env())
    observer = ClockObserver(launch.domain_id, skip, int(round(1e9 / scenario.control_rate)),
                             _sample_every(scenario))
    cpu0 = _children_cpu_s()
    started = time.perf_counter()
    try:
        launch.start()
        observer.pids = {c.proc.pid: _process_kind(c.keys) for c in launch.children}
        kind_nodes = _kind_nodes(c.keys for c in launch.children)
        _watch(observer, launch.poll, started)
    finally:
        try:
            launch.stop()
        finally:
            observer.close()
            shutil.rmtree(out, ignore_errors=True)
    res = observer.result(1.0 / scenario.control_rate)
    res["rusage_cpu_s"] = _children_cpu_s() - cpu0
    res["total_wall"] = time.perf_counter() - started
    res["nodes"] = len(launch.specs)
    res["kind_nodes"] = kind_nodes
    return res


def run_barrier(scenario, skip: int, workdir: Path, options: dict) -> dict:
    from iasbrr_bringup.dds import localhost_env, unique_domain_id
    from iasbrr_bringup.launcher import place
    from iasbrr_bringup.node_params import node_specs
    out = Path(tempfile.mkdtemp(prefix="barrier_", dir=workdir))
    domain_id = unique_domain_id()
    env = {**localhost_env(domain_id), **_profile_env()}
    roles = {"iasbrr_sim.plant_node": "plant", "iasbrr_control.controller_node": "controller",
             "formation_leader.leader_node": "leader",
             "obstacle_field.obstacle_node": "obstacle"}
    observer = ClockObserver(domain_id, skip, int(round(1e9 / scenario.control_rate)),
                             _sample_every(scenario))
    procs: list[tuple[str, subprocess.Popen, Path]] = []
    cpu0 = _children_cpu_s()
    started = time.perf_counter()

    def poll() -> bool:
        done = True
        for key, proc, log in procs:
            code = proc.poll()
            if code is None:
                done = False
            elif code != 0:
                raise RuntimeError(f"barrier {key} exited with {code}:\n"
                                   + log.read_text(errors="replace")[-2000:])
        return done

    if options["qos"] != "step":        # volatile: a common start after discovery
        options = {**options, "start_at": time.time() + 10.0 + 1.5 * scenario.n}
    try:
        kinds = {}
        # the real run's processes (`place`), each node's spec in a file
        placed = place(node_specs(scenario, "lockstep", out / "nodes"), options["compose"])
        for group, members in placed:
            paths = []
            for spec in members:
                path = out / f"{spec.key.replace('/', '__')}.json"
                path.write_text(json.dumps({"role": roles[spec.module],
                                            "namespace": spec.namespace,
                                            "params": spec.params, "options": options}))
                paths.append(str(path))
            log = out / f"{group.replace('/', '__')}.log"
            with open(log, "wb") as fh:
                proc = subprocess.Popen([sys.executable, str(Path(__file__).resolve()),
                                         "--role", *paths],
                                        env=env, stdout=fh, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, start_new_session=True)
            procs.append((group, proc, log))
            kinds[proc.pid] = _process_kind(s.key for s in members)
        observer.pids = kinds
        _watch(observer, poll, started)
    finally:
        try:
            _stop(procs)
        finally:
            observer.close()
            shutil.rmtree(out, ignore_errors=True)
    res = observer.result(1.0 / scenario.control_rate)
    res["rusage_cpu_s"] = _children_cpu_s() - cpu0
    res["total_wall"] = time.perf_counter() - started
    res["nodes"] = sum(len(members) for _, members in placed)
    res["kind_nodes"] = _kind_nodes([s.key for s in members] for _, members in placed)
    return res


def _stop(procs) -> None:
    """SIGINT each child still running (its own session: by its PID), SIGKILL after 5 s."""
    for _, proc, _ in procs:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + 5.0
    for _, proc, _ in procs:
        try:
            proc.wait(timeout=max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            proc.wait()


def _terminate(signum, _frame):
    raise SystemExit(143)


def main() -> None:
    if len(sys.argv) >= 3 and sys.argv[1] == "--role":
        _barrier_main(sys.argv[2:])
        return
    from iasbrr_bringup.launcher import PLACEMENTS, RECORD_VIA
    from iasbrr_control.laws import CONTROLLERS
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[3, 6, 12],
                        help="team sizes to measure")
    parser.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--plant", default="planar", choices=("planar", "mujoco"),
                        help="plant of the real runs' plant nodes (plant.model; the barrier "
                             "computes nothing either way)")
    parser.add_argument("--controller", default="orfbls_ihsmc", choices=CONTROLLERS,
                        help="control law of the real run")
    parser.add_argument("--repeat", type=int, default=1, help="runs of each kind per team "
                        "(median [min-max] is printed)")
    parser.add_argument("--skip", type=int, default=None,
                        help="steps excluded at the start (default 10 %% of the run, >= 20)")
    parser.add_argument("--only", choices=("real", "barrier"), help="run one kind only")
    parser.add_argument("--barrier-qos", choices=("step", "volatile"), default="step",
                        help="barrier QoS: STEP_QOS, or reliable volatile of the same depth "
                             "(then every process starts at a common time, 10 s + 1.5 s per "
                             "robot after launch, as volatile loses what precedes discovery)")
    parser.add_argument("--barrier-names", choices=("full", "none"), default="full",
                        help="barrier JointState.name: the real labels, or empty")
    parser.add_argument("--compose", nargs="+", choices=PLACEMENTS, default=list(PLACEMENTS),
                        help="placements of the nodes in processes, each measured for both "
                             "kinds of run (default: all three)")
    parser.add_argument("--record", action="store_true",
                        help="real runs with the launcher's recorder (bag) node too; default "
                             "off: the 2n + 2 nodes only, like the barrier")
    parser.add_argument("--record-via", choices=RECORD_VIA, default="tap",
                        help="with --record: how the recorder gets the per-period topics "
                             "(the launcher's --record-via)")
    parser.add_argument("--fastdds-profile", metavar="XML",
                        help="Fast DDS profile for every process of both kinds of run "
                             "(default: the project's, from localhost_env)")
    parser.add_argument("--json", action="store_true",
                        help="print {\"runs\": [...]} on stdout (the progress goes to stderr)")
    args = parser.parse_args()
    # SIGTERM (and SIGINT, even when a background shell ignores it) unwind through the finally
    # blocks that stop every child
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    out = sys.stderr if args.json else sys.stdout

    def say(*parts, **kw):
        print(*parts, file=out, flush=True, **kw)

    global PROFILE_OVERRIDE
    if args.fastdds_profile:
        PROFILE_OVERRIDE = str(Path(args.fastdds_profile).resolve())
    # The /clock observer in this process joins each run's domain with the same localhost-only
    # DDS setup as the children (its domain id is passed to rclpy.init per run).
    from iasbrr_bringup.dds import localhost_env
    os.environ.update({k: v for k, v in localhost_env(0).items() if k != "ROS_DOMAIN_ID"})
    os.environ.update(_profile_env())
    from iasbrr_bringup.scenario import parse_scenario
    team_scenario = _team_scenario()
    kinds = [k for k in ("real", "barrier") if args.only in (None, k)]
    executor = os.environ.get("IASBRR_EXECUTOR", "events")
    say(f"controller {args.controller}, {args.rate:g} Hz, {args.duration:g} s simulated, "
        f"executor {executor} (barrier: {executor}), barrier qos {args.barrier_qos} names "
        f"{args.barrier_names}, placements {' '.join(args.compose)}, profile "
        f"{PROFILE_OVERRIDE or 'project'}, {os.cpu_count()} CPUs, load average "
        f"{os.getloadavg()[0]:.1f} at start")
    workdir = Path(tempfile.mkdtemp(prefix="iasbrr_bench_dist_"))
    results: dict[tuple[str, int, str], list[dict]] = {}
    failures: dict[tuple[str, int, str], int] = {}
    try:
        for n in args.robots:
            sc = parse_scenario(team_scenario(n, args.duration, args.rate, args.controller,
                                              args.plant))
            skip = args.skip if args.skip is not None else max(20, sc.steps // 10)
            for rep in range(args.repeat):
                for compose in args.compose:
                    options = {"qos": args.barrier_qos, "names": args.barrier_names,
                               "compose": compose}
                    for kind in kinds:
                        res = None
                        for attempt in (1, 2):       # a stalled or failed run: say so, once more
                            try:
                                if kind == "real":
                                    res = run_real(sc, skip, workdir, args.record, compose,
                                                   args.record_via)
                                else:
                                    res = run_barrier(sc, skip, workdir, options)
                                break
                            except RuntimeError as exc:
                                say(f"  n={n:<3} {compose:<5} {kind:<7} run {rep + 1}: "
                                    f"failed: {exc}" + ("; once more" if attempt == 1 else ""))
                                failures[(compose, n, kind)] = (
                                    failures.get((compose, n, kind), 0) + 1)
                        if res is None:
                            continue
                        results.setdefault((compose, n, kind), []).append(res)
                        per = " ".join(f"{kd} {us:.0f}" for kd, us in
                                       sorted(res["cpu_per_step_us"].items()))
                        say(f"  n={n:<3} {compose:<5} {kind:<7} run {rep + 1}: "
                            f"{res['steps_per_s']:7.0f} steps/s  RTF {res['rtf']:5.2f}x  child "
                            f"CPU {res['cpu_total_per_step_us']:6.0f} us/step ({per}), "
                            f"{res['cores_busy']:.2f} cores busy; whole run "
                            f"{res['total_wall']:.1f} s wall, {res['rusage_cpu_s']:.1f} s CPU "
                            f"(rusage, with startup); load {os.getloadavg()[0]:.1f}")
    finally:
        shutil.rmtree(workdir, ignore_errors=True)

    runs = _table(results, failures, args, kinds)
    say()
    say(f"{'placement':>9} {'robots':>6} {'real steps/s':>14} {'real RTF':>9} "
        f"{'barrier steps/s':>16} {'real/barrier':>13} {'us/node-period':>15} "
        f"{'x none':>7}")
    for run in runs:
        def cell(key, fmt):
            return "-" if run[key] is None else format(run[key], fmt)
        say(f"{run['placement']:>9} {run['robots']:>6} {cell('steps_per_s', '.0f'):>14} "
            f"{cell('real_time_factor', '.2f'):>9} {cell('barrier_steps_per_s', '.0f'):>16} "
            f"{cell('ratio', '.0%'):>13} {cell('cpu_us_per_node_period', '.0f'):>15} "
            f"{cell('vs_none', '.2f'):>7}")
    say("targets: real/barrier >= 70 % in every placement; 1 kHz --compose all --record >= 1x "
        "real time")
    for kind in kinds:
        say(f"child CPU per step by process kind ({kind}, median over runs, us; summed over "
            "the processes of a kind):")
        for (compose, n, kd), res in sorted(results.items()):
            if kd != kind:
                continue
            labels = sorted({k for r in res for k in r["cpu_per_step_us"]})
            say(f"  {compose:<5} n={n:<3} " + "  ".join(
                f"{k} {statistics.median(r['cpu_per_step_us'].get(k, 0) for r in res):.0f}"
                for k in labels) + f"  | cores busy "
                f"{statistics.median(r['cores_busy'] for r in res):.2f}")
    if any(run["node_us_per_period"] for run in runs):
        say("nodes' own CPU per node-period by process kind (real less barrier, median, us):")
        for run in runs:
            if run["node_us_per_period"]:
                say(f"  {run['placement']:<5} n={run['robots']:<3} " + "  ".join(
                    f"{kind} {us:.0f}" for kind, us in run["node_us_per_period"].items()))
    if args.json:
        print(json.dumps({"runs": runs}, indent=1))


def _table(results: dict, failures: dict, args, kinds) -> list[dict]:
    """
    Return the ``--json`` runs: per placement and team size, medians over the repetitions.

    With the failed (stalled) attempts of each kind, which were run once more.
    """
    def median(values):
        return statistics.median(values) if values else None

    runs = []
    for n in args.robots:
        for compose in args.compose:
            real = results.get((compose, n, "real"), [])
            bar = results.get((compose, n, "barrier"), [])
            ratios = [r["steps_per_s"] / b["steps_per_s"] for r, b in zip(real, bar)]
            runs.append({
                "placement": compose, "robots": n, "rate_hz": args.rate,
                "plant_model": args.plant,
                "steps_per_s": median([r["steps_per_s"] for r in real]),
                "barrier_steps_per_s": median([b["steps_per_s"] for b in bar]),
                "ratio": median(ratios),
                "real_time_factor": median([r["rtf"] for r in real]),
                "cpu_us_per_node_period": median([r["cpu_total_per_step_us"] / r["nodes"]
                                                  for r in real]),
                "node_us_per_period": node_us_per_period(real, bar),
                # beyond the contract: the barrier's CPU per node-period, the cores kept busy
                "barrier_cpu_us_per_node_period": median([b["cpu_total_per_step_us"]
                                                          / b["nodes"] for b in bar]),
                "cores_busy": median([r["cores_busy"] for r in real]),
                "barrier_cores_busy": median([b["cores_busy"] for b in bar]),
                "failed_attempts": {kind: failures.get((compose, n, kind), 0)
                                    for kind in kinds}})
    none = {run["robots"]: run["steps_per_s"] for run in runs if run["placement"] == "none"}
    for run in runs:        # steps/s over those of one process per node, same run
        base = none.get(run["robots"])
        run["vs_none"] = (run["steps_per_s"] / base if base and run["steps_per_s"] else None)
    return runs


if __name__ == "__main__":
    main()
