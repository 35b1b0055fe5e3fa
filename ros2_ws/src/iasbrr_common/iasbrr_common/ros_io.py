# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
rclpy plumbing shared by the nodes.

Parameters with descriptors, QoS, raw JointState inputs (decoded by `cdr`), the lockstep
watchdog, the CPU per period, run-log files and the Jazzy spin/shutdown idiom.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Callable

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import UInt8MultiArray

from .cdr import Joint, JointCdr, JointReader, stamp_of_cdr
from .faults import LinkFaults
from .holdover import Rejoin, TickClock, held_inputs
from .live_missed import SUFFIX as MISSED_SUFFIX
from .live_missed import WRITE_PERIOD_S, write_missed
from .lockstep import StepInputs
from .params import dataclass_kinds, field_docs
from .sched import use_fifo, use_normal
from .tap import Tap
from .topics import (CLOCK_TOPIC, LATEST_QOS, REALTIME_CLOCK_QOS, STEP_QOS, TAP_TOPIC, QosSpec,
                     is_hidden, step_of)
from .validate import at_most, count, positive

__all__ = ["Param", "IasbrrNode", "CpuMeter", "dataclass_params", "direct_publish",
           "qos_profile", "make_executor", "run_node", "run_nodes"]

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL, int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE, str: ParameterType.PARAMETER_STRING,
    "floats": ParameterType.PARAMETER_DOUBLE_ARRAY,
    "strings": ParameterType.PARAMETER_STRING_ARRAY,
    "ints": ParameterType.PARAMETER_INTEGER_ARRAY,
}


@dataclass(frozen=True)
class Param:
    """
    A node parameter: its type, default and description; read-only once the node runs.

    The type is bool/int/float/str or "floats"/"strings"/"ints". The default ``None`` means the
    parameter must be given; ``()``, for an array, means empty unless given, since a ROS 2
    parameters file cannot hold an empty array.
    """

    kind: Any
    default: Any
    description: str


class CpuMeter:
    """
    The CPU time of this process per control period, for the run log.

    Process CPU (every thread: the executor's and the DDS threads alike) from the start of the
    first period marked to `report`, over the periods from the first marked to the last. In a
    container (`run_nodes` with several nodes) the process CPU is split evenly over its
    ``nodes_in_process`` nodes: the process cannot tell which thread worked for which node.
    """

    nodes_in_process = 1          # set by `run_nodes` before it makes the nodes

    def __init__(self) -> None:
        self.first = self.last = -1
        self.cpu0 = 0.0
        self.share = CpuMeter.nodes_in_process

    def mark(self, k: int) -> None:
        """Note that period k starts now."""
        if self.first < 0:
            self.first, self.cpu0 = k, time.process_time()
        self.last = k

    def report(self) -> dict[str, np.ndarray]:
        """Return ``cpu_s`` (this node's share of CPU time since its first period), periods."""
        periods = self.last - self.first + 1 if self.first >= 0 else 0
        cpu = (time.process_time() - self.cpu0) / self.share if periods else 0.0
        return {"cpu_s": np.array(cpu), "cpu_periods": np.array(periods),
                "cpu_nodes_in_process": np.array(self.share)}


def qos_profile(spec: QosSpec) -> QoSProfile:
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=spec.depth,
        reliability=(ReliabilityPolicy.RELIABLE if spec.reliability == "reliable"
                     else ReliabilityPolicy.BEST_EFFORT),
        durability=(DurabilityPolicy.TRANSIENT_LOCAL if spec.durability == "transient_local"
                    else DurabilityPolicy.VOLATILE))


COMMON_PARAMS = {
    "scenario": Param(str, "", "name of the scenario the run comes from (for the record)"),
    "control_rate": Param(float, None, "control rate [Hz]"),
    "steps": Param(int, None, "number of control periods of the run"),
    "mode": Param(str, "lockstep", "lockstep (deterministic, driven by message stamps) or "
                                   "realtime (wall-clock timers, zero-order hold)"),
    "input_timeout": Param(float, 5.0, "wall time a lockstep node waits for an input before "
                                       "it logs which input it is missing [s]"),
    "log_dir": Param(str, "", "folder for this node's run log (.npz); empty: none"),
    "fault.drop": Param(float, 0.0, "realtime: probability that an incoming message is lost "
                                    "[-]"),
    "fault.delay": Param(float, 0.0, "realtime: latency added to every incoming message [s]"),
    "fault.seed": Param(int, 0, "seed of the message-loss pattern"),
    "clock_timeout": Param(float, 0.01, "realtime: wall time without /clock after which the "
                                        "node keeps time on its own clock (holdover) [s]"),
    "stale_timeout": Param(float, 0.5, "realtime: an input from another robot or node older "
                                       "than this [s] is held: its last position kept, its "
                                       "rates taken as zero"),
    "rejoin_accel": Param(float, 0.3, "realtime: an input back after a cut is blended from its "
                                      "held value to the live one at about this acceleration "
                                      "[m/s^2]"),
    "rt_priority": Param(int, 0, "SCHED_FIFO priority (1-99) of this node's threads; 0: the "
                                 "normal scheduler (the launcher sets 50 in realtime mode)"),
    "subscribers.topics": Param("strings", (), "lockstep: the topics the run's nodes "
                                               "subscribe to (the start barrier)"),
    "subscribers.counts": Param("ints", (), "lockstep: how many of the run's nodes subscribe "
                                            "to each of subscribers.topics; a node publishes "
                                            "nothing before its topics have them matched"),
    "recorded": Param(bool, False, "lockstep: a recorder records the run: every topic of this "
                                   "node has it as one more subscriber (two on /clock; none on "
                                   "a topic of record_tap, one on the tap) before the node "
                                   "publishes"),
    "record_tap": Param("strings", (), "lockstep with a recorder: the topics the recorder gets "
                                       "through the process's tap (iasbrr_common.tap, one "
                                       "message per period) instead of subscribing to them"),
}

# The tap of each process's nodes, and its publisher, per rclpy context (`IasbrrNode.tap`).
_TAPS: dict[Any, tuple[Tap, Any]] = {}


ACK_TIMEOUT_S = 10.0    # a finishing node waits this long at most for its readers' acks

# Inputs from the robot's own other node (same host, never behind a cut): never held or
# blended; when they are late, the node itself was late, and the newest one is the truth.
OWN_INPUTS = frozenset({"state", "cmd"})


class IasbrrNode(Node):
    """
    Base of the plant, controller, leader and obstacle nodes.

    Declares ``COMMON_PARAMS`` plus the node's own, exposes them as ``self.params``, knows the
    period (``self.dt``, ``self.dt_ns``), QoS of the mode, and runs a wall-clock watchdog that
    logs the inputs a lockstep node has been waiting for longer than ``input_timeout``.

    ``cli_args`` are this node's own ROS arguments (``--ros-args --params-file F -r __ns:=/ns``),
    as a container gives each of the nodes it holds (`run_nodes`); a node alone in its process
    takes them from the command line.
    """

    def __init__(self, name: str, params: dict[str, Param], namespace: str = "",
                 cli_args: list[str] | None = None) -> None:
        self.sent: dict[str, int] = {}
        self.publishers_made: list = []
        self.tapped: frozenset[str] = frozenset()   # set from record_tap once declared
        self.tap: Tap | None = None                 # and its publisher (`join_tap`)
        self.tap_publisher = None
        super().__init__(name, namespace=namespace, cli_args=cli_args)
        self.params = self._declare({**COMMON_PARAMS, **params})
        if self.params["mode"] not in ("lockstep", "realtime"):
            raise ValueError(f"mode: unknown mode {self.params['mode']!r}")
        positive(self.params["control_rate"], "control_rate")
        at_most(self.params["control_rate"], "control_rate", "control_rate",
                f"{self.params['control_rate']:g} Hz")
        count(self.params["steps"], "steps", "steps")       # sizes every per-period log
        self.dt = 1.0 / self.params["control_rate"]
        self.dt_ns = int(round(1e9 * self.dt))
        self.steps = self.params["steps"]
        self.qos = qos_profile(STEP_QOS if self.params["mode"] == "lockstep" else LATEST_QOS)
        self.faults = LinkFaults(self.params["fault.drop"], self.params["fault.delay"],
                                 self.params["fault.seed"])
        if self.faults.active and self.params["mode"] != "realtime":
            raise ValueError("fault.drop / fault.delay: fault injection needs mode realtime "
                             "(a lockstep run waits for every message)")
        self.tapped = frozenset(self.params["record_tap"])
        self.finished = False
        self.exit_code = 0
        self._last_tick = -1        # realtime: the newest period computed on a tick (`_tick`)
        self.on_finish: Callable[[IasbrrNode], None] = lambda node: None   # set by run_nodes
        self.cpu = CpuMeter()
        self._waiting: tuple[float, Callable[[], str]] | None = None
        self.wall_clock = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(1.0, self._watchdog, clock=self.wall_clock)
        if self.params["rt_priority"]:
            try:
                use_fifo(self.params["rt_priority"])
            except (ValueError, PermissionError) as exc:
                raise ValueError(f"rt_priority: {exc}") from None

    def _declare(self, spec: dict[str, Param]) -> dict[str, Any]:
        values = {}
        for key, p in spec.items():
            descriptor = ParameterDescriptor(type=_TYPES[p.kind], description=p.description,
                                             read_only=True)
            default = p.default
            try:
                if default is None or default == ():    # required, or an optional array
                    param = self.declare_parameter(key, rclpy.Parameter.Type(_TYPES[p.kind]),
                                                   descriptor)
                else:
                    param = self.declare_parameter(key, default, descriptor)
            except ParameterException as exc:    # a value of another type in the params file
                reason = str(exc).rsplit(":", 1)[0]
                raise ValueError(f"{key}: {' '.join(reason.split())}") from None
            value = param.value
            if value is None and default is None:
                raise ValueError(f"parameter {key!r} is required ({p.description})")
            if value is None:
                value = []
            values[key] = list(value) if isinstance(value, (list, tuple, np.ndarray)) else value
        return values

    def create_publisher(self, msg_type, topic, qos_profile, **kwargs):
        """
        Return a publisher that also counts what it sends (saved as ``<node>.sent.json``).

        Serialised messages go straight to the C++ publisher (`direct_publish`). What goes out
        on a topic of ``record_tap`` goes to the process's tap too (`join_tap`).
        """
        pub = super().create_publisher(msg_type, topic, qos_profile, **kwargs)
        self.sent.setdefault(pub.topic_name, 0)
        self.publishers_made.append(pub)
        send, sent = direct_publish(pub), self.sent
        if pub.topic_name in self.tapped:
            add = self.join_tap().add

            def counted(msg, _topic=pub.topic_name, _name=pub.topic_name.encode()):
                data = msg if type(msg) is bytes else serialize_message(msg)
                send(data)
                sent[_topic] += 1
                add(_name, data)
        else:
            def counted(msg, _topic=pub.topic_name):
                send(msg)
                sent[_topic] += 1

        pub.publish = counted
        return pub

    def join_tap(self) -> Tap:
        """
        Return the tap of this node's process (made, with its publisher, by the first node).

        The node is one of its members from then on (`tap.Tap`).
        """
        if self.tap is None:
            if self.context not in _TAPS:
                pub = Node.create_publisher(self, UInt8MultiArray, TAP_TOPIC,
                                            qos_profile(STEP_QOS))
                _TAPS[self.context] = (Tap(pub.handle.publish_raw), pub)
            self.tap, self.tap_publisher = _TAPS[self.context]
            self.tap.join(id(self))
        return self.tap

    def _period_done(self) -> None:
        """Tell the process's tap that this node finished a period (`tap.Tap.period_done`)."""
        if self.tap is not None and not self.finished:
            self.tap.period_done(id(self))

    # ------------------------------------------------------------------ inputs and steps
    def step_inputs(self, required: dict[str, str], on_step: Callable[[int, dict], None],
                    first: Callable[[], None] | None = None) -> None:
        """
        Declare the inputs every period needs, the handler of a period and the first output.

        The inputs map name -> topic, for messages; the handler ``on_step(k, msgs)`` computes
        period k; ``first`` is what the node publishes before any input (period 0 of its own
        outputs).

        Lockstep: nothing is published before every topic of the node has the subscribers
        the launcher counted (`start_barrier`); then ``first`` runs, and ``on_step`` runs once
        every input stamped k has arrived, for k = 0, 1, ...
        Realtime: it runs on every ``/clock`` tick with the latest input of each kind (zero-order
        hold); ticks skipped because the node was late count as missed deadlines, inputs older
        than the previous period as stale; the count so far goes to the launcher's progress
        line (`live_missed`) every `live_missed.WRITE_PERIOD_S` and at the end (`finish`).
        """
        self.inputs = StepInputs(required)
        self.input_topics = required
        self.latest: dict[str, tuple[int, Any]] = {}
        self.on_step = on_step
        self.k = 0
        self.missed_ticks = 0
        self.stale_inputs = 0
        self.held_now: set[str] = set()     # realtime: inputs held in the current period
        self._delivered: dict[str, Any] = {}  # realtime: what on_step got last, per input
        self._rejoin: dict[str, Rejoin] = {}  # realtime: inputs back after a cut, blending
        self.log_held = np.zeros(self.steps, dtype=np.int16)     # per period: inputs held
        self.log_local = np.zeros(self.steps, dtype=bool)        # per period: holdover tick
        self.log_tick_wall = np.full(self.steps, np.nan)         # per period: when computed
        if self.params["mode"] == "realtime":
            self.create_subscription(Clock, CLOCK_TOPIC, self._clock_callback,
                                     qos_profile(REALTIME_CLOCK_QOS), raw=True)
            self.tick_clock = TickClock(self.dt, self.params["clock_timeout"])
            self.create_timer(self.dt, self._holdover_timer, clock=self.wall_clock)
            self.create_timer(WRITE_PERIOD_S, self._write_missed, clock=self.wall_clock)
        self.first = first
        self.ready = self.params["mode"] == "realtime"
        if self.ready:
            if first is not None:
                first()
        else:
            self.barrier = self.start_barrier()
            self._gate = self.create_timer(0.01, self._open_gate, clock=self.wall_clock)
            self.waiting_for(self._describe_barrier)

    def start_barrier(self) -> dict[Any, int]:
        """
        Lockstep: the subscribers each of this node's publishers needs before the node publishes.

        The other nodes' inputs the launcher counted, plus the recorder: one subscription per
        topic it records and one more on /clock (its sim-time clock); none on a tapped topic,
        one on the tap.
        """
        counts = dict(zip(self.params["subscribers.topics"], self.params["subscribers.counts"]))
        barrier = {}
        for pub in self.publishers_made:
            topic = pub.topic_name
            if topic == "/parameter_events":
                continue
            recorder = 0
            if self.params["recorded"] and not is_hidden(topic):
                recorder = 0 if topic in self.tapped else 1 + (topic == CLOCK_TOPIC)
            barrier[pub] = counts.get(topic, 0) + recorder
        if self.tap is not None and self.params["recorded"]:
            barrier[self.tap_publisher] = 1
        return barrier

    def _describe_barrier(self) -> str:
        short = [f"{pub.topic_name} ({pub.get_subscription_count()} of {n})"
                 for pub, n in self.barrier.items() if pub.get_subscription_count() < n]
        return "subscribers of " + ", ".join(short)

    def _open_gate(self) -> None:
        """
        Lockstep: start once every publisher has its subscribers matched.

        A volatile reliable writer delivers every later message to them. Once only: an
        executor may still dispatch a tick of the gate timer that was due before it was
        destroyed (seen in a container), and a second ``first`` would publish period 0 again.
        """
        if self.ready or any(pub.get_subscription_count() < n
                             for pub, n in self.barrier.items()):
            return
        self.destroy_timer(self._gate)
        self.ready = True
        self.waiting_for(self._describe_missing)
        if self.first is not None:
            self.first()
        self._period_done()
        self._run_complete_steps()

    def _describe_missing(self) -> str:
        return f"step {self.k}: " + ", ".join(self.input_topics[m]
                                              for m in self.inputs.missing(self.k))

    def subscribe_inputs(self, inputs: dict[str, str], raw: bool = False) -> None:
        """
        Subscribe to every input ``{name: topic}`` (JointState, taken as bytes): each a `Joint`.

        A `cdr.JointReader` per input reads the stamp and vectors straight from the bytes. With
        ``raw``, a lockstep node is handed the message's bytes instead, which it decodes itself
        (in realtime, whose held and blended inputs are rewritten values, it still gets Joints).
        """
        for name, topic in inputs.items():
            if raw and self.params["mode"] == "lockstep":
                def take(data, name=name):
                    self.input_callback(name, *stamp_of_cdr(data), data)
            else:
                def take(data, name=name, read=JointReader()):
                    msg = read(data)
                    self.input_callback(name, msg.sec, msg.nanosec, msg)
            self.create_subscription(JointState, topic, take, self.qos, raw=True)
        self._input_cdr = JointCdr(())

    def raw_inputs(self, msgs: dict, names) -> tuple[bytes, ...]:
        """
        Return the bytes of a period's inputs ``names`` (`subscribe_inputs` with ``raw``).

        In lockstep they are the bytes as received; in realtime the held or blended `Joint`s
        are encoded again, so that one compiled decoder serves both modes, and an input not
        received yet (None) is empty bytes.
        """
        if self.params["mode"] == "lockstep":
            return tuple(msgs[name] for name in names)
        encode = self._input_cdr.encode
        return tuple(b"" if m is None else encode(m.sec, m.nanosec, m.position, m.velocity,
                                                  m.effort)
                     for m in (msgs[name] for name in names))

    def input_callback(self, name: str, sec: int, nanosec: int, msg) -> None:
        """Take input ``name`` stamped ``(sec, nanosec)``: a `Joint`, or its bytes (``raw``)."""
        k = step_of(sec, nanosec, self.dt_ns)
        if self.finished:
            return
        if self.params["mode"] == "realtime":
            if self.faults.active:
                self.faults.offer(time.monotonic(), (name, k, msg))
            else:
                self._keep_newest(name, k, msg)
            return
        if k < self.k:
            return                  # a duplicate of a period already computed
        self.inputs.put(name, k, msg)
        self._run_complete_steps()

    def _run_complete_steps(self) -> None:
        """Lockstep: compute every period whose inputs have all arrived, in order."""
        while self.ready and not self.finished and self.inputs.complete(self.k):
            k_now = self.k
            self.k += 1
            self.cpu.mark(k_now)
            self.on_step(k_now, self.inputs.pop(k_now))
            self._period_done()
            self.waiting_for(self._describe_missing)

    def _keep_newest(self, name: str, k: int, msg) -> None:
        """
        Realtime: hold the newest message per input.

        An older one was reordered, or flushed late (after a cut the kernel sends what it queued
        for the unreachable host).
        """
        if name not in self.latest or k >= self.latest[name][0]:
            self.latest[name] = (k, msg)

    def _clock_callback(self, data: bytes) -> None:
        # The leader's last tick is t = steps * dt: a node that missed the tick of the last
        # period computes that period then.
        if self.finished:
            return
        k = self.tick_clock.on_clock(step_of(*stamp_of_cdr(data), self.dt_ns), time.monotonic())
        if k is not None:
            self._tick(min(k, self.steps - 1))

    def _holdover_timer(self) -> None:
        """Realtime: /clock silent (link cut): keep time on this host's clock."""
        if self.finished:
            return
        k = self.tick_clock.on_timer(time.monotonic())
        if k is not None:
            k = min(k, self.steps - 1)
            self.log_local[k] = True
            self._tick(k)

    def _write_missed(self) -> None:
        """Realtime: the periods so far and those missed, for the launcher (`live_missed`)."""
        path = self._log_path(MISSED_SUFFIX)
        if path is not None and self._last_tick >= 0 and not self.finished:
            write_missed(path, self.missed_ticks, self._last_tick + 1)

    def _tick(self, k: int) -> None:
        if k <= self._last_tick or self.finished:
            return
        for name, step, item in self.faults.due(time.monotonic()):
            self._keep_newest(name, step, item)
        if self._last_tick >= 0:
            self.missed_ticks += k - self._last_tick - 1
        self._last_tick = k
        self.cpu.mark(k)
        self.log_tick_wall[k] = time.monotonic()
        self.on_tick(k)

    def on_tick(self, k: int) -> None:
        """Realtime: compute period k from the latest inputs, once each has arrived."""
        if len(self.latest) < len(self.input_topics):
            return
        self.stale_inputs += sum(1 for step, _ in self.latest.values() if step < k - 1)
        max_age = int(round(self.params["stale_timeout"] / self.dt))
        held = held_inputs({n: step for n, (step, _) in self.latest.items()
                            if n not in OWN_INPUTS}, k, max_age)
        t = k * self.dt
        msgs = {}
        for name, (_, msg) in self.latest.items():
            if name in held:                # cut off: last position, at rest
                self._rejoin.pop(name, None)
                msg = _held_copy(self._delivered.get(name, msg))
            else:
                if name in self.held_now:   # back: blend from the held value to the live one
                    self._rejoin[name] = Rejoin.sized(self._delivered[name].position,
                                                      msg.position, msg.velocity, t,
                                                      self.params["rejoin_accel"])
                rejoin = self._rejoin.get(name)
                if rejoin is not None and rejoin.done(t):
                    del self._rejoin[name]
                elif rejoin is not None:
                    msg = _blended(msg, rejoin, t)
            msgs[name] = msg
        self._delivered = msgs
        self.held_now = held
        self.log_held[k] = len(held)
        self.k = k + 1
        self.on_step(k, msgs)
        self._period_done()

    def timing_report(self) -> dict[str, np.ndarray]:
        report = {"missed_ticks": np.array(self.missed_ticks),
                  "stale_inputs": np.array(self.stale_inputs),
                  "dropped_inputs": np.array(self.faults.dropped)}
        if self.params["mode"] == "realtime":
            report.update(held_inputs=self.log_held, holdover_ticks=self.log_local,
                          tick_wall=self.log_tick_wall)
        return report

    def waiting_for(self, describe: Callable[[], str] | None) -> None:
        """Say what the node is now blocked on (``None``: nothing); restarts the wait clock."""
        self._waiting = None if describe is None else (time.monotonic(), describe)

    def _watchdog(self) -> None:
        if self._waiting is None:
            return
        since, describe = self._waiting
        waited = time.monotonic() - since
        if waited >= self.params["input_timeout"]:
            self.get_logger().warning(f"waited {waited:.1f} s for {describe()}")
            self._waiting = (time.monotonic(), describe)

    def _log_path(self, suffix: str) -> Path | None:
        folder = self.params["log_dir"]
        if not folder:
            return None
        Path(folder).mkdir(parents=True, exist_ok=True)
        name = self.get_fully_qualified_name().strip("/").replace("/", "__")
        return Path(folder) / f"{name}{suffix}"

    def save_log(self, **arrays: np.ndarray) -> None:
        """
        Save the run log (``<node>.npz``): once, when the node's run is complete.

        With the node's CPU time over its periods (`CpuMeter`).
        """
        path = self._log_path(".npz")
        if path is not None:
            np.savez(path, **arrays, **self.cpu.report())

    def save_sent(self) -> None:
        """
        Save ``<node>.sent.json``: the messages published per topic.

        Written whenever the node stops (complete, interrupted or failed), for the comparison
        with the bag's counts.
        """
        path = self._log_path(".sent.json")
        if path is not None:
            sent = {t: n for t, n in self.sent.items()
                    if not t.startswith(("/rosout", "/parameter_events"))}
            path.write_text(json.dumps(sent, sort_keys=True))

    def finish(self, publishers=(), code: int = 0) -> None:
        """
        End the run: wait until the last messages are acknowledged, then stop.

        Acknowledged by the recorder too; the wait lasts at most `ACK_TIMEOUT_S`. A realtime
        node first leaves SCHED_FIFO (the whole process: its run is over): waiting for the acks
        of a normally scheduled reader at a realtime priority can starve that very reader
        (seen once after a fall at 1 kHz, `--compose robot`: a Fast DDS thread of the container
        spun at FIFO priority for minutes while the recorder never ran).
        """
        if self.params["rt_priority"]:
            use_normal()
        self._write_missed()            # the final count, as the run log's
        if self.tap is not None:        # what this node published last goes out now
            self.tap.leave(id(self))
            publishers = [*publishers, self.tap_publisher]
        deadline = time.monotonic() + ACK_TIMEOUT_S
        for pub in publishers:
            pub.wait_for_all_acked(rclpy.duration.Duration(
                seconds=max(0.0, deadline - time.monotonic())))
        self.exit_code = code
        self.finished = True
        self.on_finish(self)


def direct_publish(pub) -> Callable[[Any], None]:
    """
    Return the publish function of ``pub`` that hands bytes straight to rclpy's C++ publisher.

    Serialised messages (bytes: every per-period message) skip ``Publisher.publish``'s type
    checks and handle guard; message objects take the usual path. Only for a publisher used
    from its executor's thread and destroyed after spinning, as every node's are.
    """
    publish, publish_raw = pub.publish, pub.handle.publish_raw

    def send(msg) -> None:
        if type(msg) is bytes:
            publish_raw(msg)
        else:
            publish(msg)
    return send


def _held_copy(msg: Joint) -> Joint:
    """
    Return a held input (older than ``stale_timeout``): the message with its rates at zero.

    The same message with the rates (velocity, effort: velocities and accelerations of states,
    references and shifts) set to zero.
    """
    return msg._replace(velocity=np.zeros(len(msg.velocity)), effort=np.zeros(len(msg.effort)))


def _blended(msg: Joint, rejoin: Rejoin, t: float) -> Joint:
    """
    Return an input back after a cut, blended by `holdover.Rejoin`.

    Position, velocity and effort are blended as value, rate and its rate.
    """
    x, v, a = rejoin.blend(t, msg.position, msg.velocity, msg.effort)
    return msg._replace(position=x, velocity=v, effort=a)


def make_executor():
    """
    Return the executor a node spins on: ``IASBRR_EXECUTOR=events`` (default) or ``single``.

    rclpy's EventsExecutor dispatches in C++; the SingleThreadedExecutor is the fallback.
    """
    if os.environ.get("IASBRR_EXECUTOR", "events") == "events":
        return EventsExecutor()
    return SingleThreadedExecutor()


def run_node(factory: Callable[[], IasbrrNode], args=None) -> None:
    """Create, spin until the node says it finished, shut down (Jazzy idiom); exits."""
    run_nodes([factory], args)


def run_nodes(factories: list[Callable[[], IasbrrNode]], args=None,
              labels: list[str] | None = None) -> None:
    """
    Run several nodes in this process on one executor until each says it finished; exits.

    The process exits with the worst exit code of its nodes: a node that finishes with an
    error (a fall: 3) ends the process at once, naming the node on stderr, since the rest of a
    lockstep team would wait for it. ``labels`` name the nodes before they exist (errors while
    one is made: exit 2, one line naming it); one node alone prints its errors unlabelled.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = _note_signals()
    nodes: list[IasbrrNode] = []
    executor = None
    code = 0
    CpuMeter.nodes_in_process = len(factories)
    try:
        for i, factory in enumerate(factories):
            try:
                nodes.append(factory())
            except ValueError as exc:       # bad parameters: one clear line
                where = f"node {labels[i]}: " if labels and len(factories) > 1 else ""
                raise ValueError(f"{where}{exc}") from None
        executor = make_executor()
        done = Future()
        for node in nodes:
            node.on_finish = partial(_finished, nodes, done)
            executor.add_node(node)
        # The executor's own loop (C++ for the EventsExecutor) runs every callback until the
        # nodes are done (`_finished`), a signal came (checked every 0.1 s) or the context
        # shuts down. Given no timeout, the EventsExecutor of these wheels dispatches nothing.
        while not stop and rclpy.ok() and not done.done():
            executor.spin_until_future_complete(done, timeout_sec=0.1)
        code = max((node.exit_code for node in nodes if node.finished), default=0)
        if stop or (not done.done() and not rclpy.ok()):
            code = 130
    except ExternalShutdownException:
        code = 130
    except ValueError as exc:               # bad parameters: one clear line
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    finally:
        tap = _TAPS.pop(nodes[0].context, None) if nodes else None
        if tap is not None and rclpy.ok():
            tap[0].flush()                  # an interrupted run: what its nodes published last
        for node in nodes:
            node.save_sent()
        if any(node.params["rt_priority"] for node in nodes):
            use_normal()                    # the run is over: shut down normally scheduled
        if executor is not None:
            executor.shutdown()             # unhook its callbacks from DDS before the nodes go
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    sys.exit(code)


def _note_signals() -> list[int]:
    """
    Make SIGINT and SIGTERM end `run_nodes`' spin between two callbacks; return those received.

    The handlers only note the signal. Python runs a handler between two bytecodes of whatever
    callback is running: one that raised there (KeyboardInterrupt, as rclpy's handlers lead to)
    could stop a node between a publication and its count, or between two of its
    publications of one period.
    """
    received: list[int] = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: received.append(signum))
    return received


def _finished(nodes: list[IasbrrNode], done: Future, node: IasbrrNode) -> None:
    """Note that a node finished: the process is done once all are, or at once on a failure."""
    if node.exit_code and len(nodes) > 1:
        print(f"node {node.get_fully_qualified_name()} finished with exit code "
              f"{node.exit_code}", file=sys.stderr, flush=True)
    if (node.exit_code or all(n.finished for n in nodes)) and not done.done():
        done.set_result(node.exit_code)


def dataclass_params(cls: type, prefix: str, what: str,
                     skip: tuple[str, ...] = ()) -> dict[str, Param]:
    """
    Return parameters for every field of a config dataclass but ``skip`` (see `params.flatten`).

    Each description is ``what: meaning [unit]``, read from the field's metadata
    (`params.setting`).
    """
    docs = field_docs(cls)
    out = {}
    for key, (kind, default) in dataclass_kinds(cls, prefix, skip).items():
        name = key[len(prefix) + 1:]
        out[key] = Param(kind, default, f"{what}: {docs.get(name, name)}")
    return out
