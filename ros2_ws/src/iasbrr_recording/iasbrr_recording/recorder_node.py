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
``recorder`` node: records every topic into a rosbag2-compatible MCAP bag directory.

    ros2 run iasbrr_bringup recorder_node --ros-args -p output:=DIR -p use_sim_time:=true
    python -m iasbrr_recording.recorder_node --ros-args -p output:=DIR ...

The file format is documented in iasbrr_recording.bag. Timestamps: log_time = when the
recorder's callback took the message, on this node's clock (sim time with use_sim_time, else
system time; when /clock comes through the tap, the newest /clock taken); publish_time = the
system (wall) time of that same moment: the DDS source timestamp plus the delivery latency
(tens of microseconds on one host, more while the recorder is behind). The recorder runs on
rclpy's EventsExecutor (``IASBRR_EXECUTOR=single``: the SingleThreadedExecutor), whose
subscriptions cannot hand message info (the DDS source and reception timestamps) to a callback
in these wheels (``SystemError``).

Parameters
----------
output (string, required)     bag directory to create (must not exist or be empty).
topics (string[], default all) record only these topics.
exclude (string, '')           regex (re.search) of topics not to record.
include_hidden (bool, false)   also record hidden topics (a name token starting with '_').
discovery_period (double, 0.2) wall-clock seconds between graph polls; topics that
                               appear later are picked up at the next poll.
flush_period (double, 1.0)     wall-clock seconds between chunk flushes (0 = only when a
                               chunk is full). Bounds what a SIGKILL loses.
queue_depth (int, 1000)        keep_last depth of the recording subscriptions (at least the
                               largest offered depth).
pre_clock_buffer (int, 100000) messages held while sim time has not started (see below).
compression (string, 'zstd')   MCAP chunk compression: zstd, lz4 or none.
chunk_size (int, 786432)       uncompressed MCAP chunk size in bytes.
lockstep_topics (string[], []) lockstep: the topics with one stamped message per period
                               (`iasbrr_common.topics.lockstep_topics`); the recorder
                               publishes on /_recorder/progress the newest stamp it holds on
                               every one of them, which the leader waits for (loss-free
                               recording, see docs/design-distributed.md).
tap_topics (string[], [])      lockstep: the topics that arrive through the nodes' taps on
                               /_recorder/tap (`iasbrr_common.tap`: one message per process
                               and period) and are not subscribed to; each is written to its
                               own channel once its publishers are discovered. With /clock
                               among them, log_time is the newest /clock taken (sim time
                               without a /clock subscription; use_sim_time can stay false).
progress_period (double, 0.0)  sim seconds between progress messages (0: every change).
log_dir (string, '')           folder of the run log ``recorder.npz``: the recorder's CPU time
                               (``cpu_s``, `iasbrr_common.ros_io.CpuMeter`) from the first
                               /clock it recorded to the last, the /clock messages
                               (``cpu_periods``), the sim time between them
                               (``clock_span_s``) and the tap messages taken
                               (``tap_messages``); '': none.

Behaviour
---------
* Like ``ros2 bag record -a`` it records everything it discovers, including
  /rosout and /parameter_events (also its own log output): they are ordinary,
  non-hidden topics and rosbag2 records them too; use ``exclude`` to drop them.
  A topic is subscribed once at least one publisher exists (its offered QoS is
  needed); a topic with several types is skipped with a warning, as rosbag2 does.
* Subscriptions are RAW (CDR bytes are never deserialised). Their QoS follows
  rosbag2's adapt_request_to_offers: reliable if every publisher offers
  reliable (else best_effort), transient_local if every publisher offers it
  (else volatile); keep_last with depth max(queue_depth, offered depths). The
  publishers' offered profiles go verbatim into the channel metadata
  ``offered_qos_profiles`` and metadata.yaml; topic_type_hash comes from the
  publishers' endpoint info (or the typesupport).
* Sim time: before the first /clock the node clock reads 0. Messages received
  then are held in memory (up to pre_clock_buffer; older ones are dropped
  with a warning) and written, in arrival order, as soon as the clock is seen
  running (checked on every message and every discovery tick), stamped with
  that first clock value. If the node stops without ever seeing /clock they
  are written with log_time 0 and a warning.
* Lockstep progress: the header stamp of every message on a ``lockstep_topics`` topic is
  read from its CDR bytes (a std_msgs/Header or a Clock comes first in every such message);
  the minimum over the topics of the newest stamp is what the recorder holds everywhere.
* Tapped topics: their channels, offered QoS and type hash come from discovery, as for any
  topic; records that arrive before their topic is discovered wait for it. Their log_time is
  when the tap message was taken.
* SIGINT/SIGTERM: stop subscriptions, take what was already delivered (until no message came
  for ``QUIET_S``), finalise the bag (summary, indexes,
  metadata.yaml with per-topic message counts), log the counts, exit 0.
* Output folder cannot be created/written: one line ``recorder: error: ...`` on
  stderr and exit 2, before any subscription.
* A write fails mid-run (ENOSPC, EFBIG, EIO...): one error line, the MCAP is cut
  back to its last complete record and closed (no summary, no metadata.yaml),
  exit 1; ``scripts/bag_recover.py <bag> <new bag>`` makes a valid bag of it.

"""

from __future__ import annotations

import collections
import re
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import UInt8MultiArray

from iasbrr_common.cdr import clock_cdr, stamp_of_cdr
from iasbrr_common.params import from_json
from iasbrr_common.ros_io import CpuMeter, make_executor, qos_profile
from iasbrr_common.tap import decode_records
from iasbrr_common.topics import (CLOCK_TOPIC, PROGRESS_QOS, PROGRESS_TOPIC, STEP_QOS, TAP_TOPIC,
                                  is_hidden)

from iasbrr_recording.bag import BagWriteError, BagWriter, QosDescription
from iasbrr_recording.ros_msgdefs import (DefinitionNotFound, full_definition_text, message_class,
                                          type_hash)

EXIT_OK = 0
EXIT_WRITE_FAILED = 1
EXIT_BAD_OUTPUT = 2

PROG = 'recorder'
QUIET_S = 0.25          # a stop drains delivered samples until none came for this long
DRAIN_MAX_S = 2.0       # ... or for at most this long (well inside the launcher's 5 s grace)


def _custom_data(text: str) -> dict[str, str]:
    """
    Parse the ``custom_data`` parameter: a JSON object of text values.

    rosbag2's metadata holds a string-to-string map.
    """
    value = from_json(text, 'custom_data')
    if not isinstance(value, dict) or not all(isinstance(v, str) for v in value.values()):
        raise ValueError('custom_data: must be a JSON object of text values')
    return value


class Recorder(Node):
    def __init__(self):
        super().__init__('recorder')
        for name, default, text in (
                ('output', '', 'bag directory to create (must not exist or be empty)'),
                ('topics', Parameter.Type.STRING_ARRAY, 'record only these topics (default all)'),
                ('exclude', '', 'regex (re.search) of topics not to record'),
                ('include_hidden', False, 'also record hidden topics (a token starting with _)'),
                ('discovery_period', 0.2, 'wall time between graph polls [s]'),
                ('flush_period', 1.0, 'wall time between chunk flushes; 0: when full [s]'),
                ('queue_depth', 1000, 'keep_last depth of the recording subscriptions '
                                      '[messages]'),
                ('pre_clock_buffer', 100000, 'messages held before sim time starts [messages]'),
                ('compression', 'zstd', 'MCAP chunk compression: zstd, lz4 or none'),
                ('chunk_size', 768 * 1024, 'uncompressed MCAP chunk size [bytes]'),
                ('lockstep_topics', Parameter.Type.STRING_ARRAY,
                 'lockstep: the per-period topics the progress is measured on'),
                ('tap_topics', Parameter.Type.STRING_ARRAY,
                 'lockstep: the topics that arrive through the tap, not subscribed to'),
                ('progress_period', 0.0, 'sim time between progress messages; 0: every '
                                         'change [s]'),
                ('custom_data', '{}', 'JSON object of text entries added to the custom_data '
                                      'of metadata.yaml (the launcher writes scenario, mode)'),
                ('log_dir', '', 'folder of the run log recorder.npz (CPU per period); '
                                'empty: none')):
            self.declare_parameter(name, default, ParameterDescriptor(description=text))
        p = self.get_parameter
        self.output = p('output').value
        topics = self._strings('topics')
        self.only = {t if t.startswith('/') else '/' + t for t in topics} if topics else None
        excl = p('exclude').value
        self.exclude = re.compile(excl) if excl else None
        self.include_hidden = bool(p('include_hidden').value)
        self.discovery_period = float(p('discovery_period').value)
        self.flush_period = float(p('flush_period').value)
        self.queue_depth = max(1, int(p('queue_depth').value))
        self.use_sim_time = bool(p('use_sim_time').value)
        self._clock = self.get_clock().handle
        self._held = collections.deque(maxlen=max(1, int(p('pre_clock_buffer').value)))
        self._held_dropped = 0
        paced, tapped = (self._strings(name) for name in ('lockstep_topics', 'tap_topics'))
        self._tapped = set(tapped)
        # Sim time from the /clock records of the tap (no /clock subscription), or the node's.
        self._tap_clock = CLOCK_TOPIC in self._tapped
        self._sim_time = self.use_sim_time or self._tap_clock
        self._clock_started = not self._sim_time
        self.writer: BagWriter | None = None
        self._custom = _custom_data(p('custom_data').value)
        self._compression = p('compression').value
        self._chunk_size = int(p('chunk_size').value)
        self._subs: dict[str, object] = {}
        self._handlers: dict[str, object] = {}      # every topic recorded: its message handler
        self._pending: dict[str, list[bytes]] = {}  # tapped records of a topic not yet known
        self._tap_messages = 0
        # Lockstep progress: newest stamp per paced topic (-1: nothing yet), last published.
        self._newest = {t: -1 for t in paced}
        self._progress_step = int(round(1e9 * float(p('progress_period').value)))
        self._progress_sent = -1
        self._pub_progress = (self.create_publisher(ClockMsg, PROGRESS_TOPIC,
                                                    qos_profile(PROGRESS_QOS))
                              if paced else None)
        self._skipped: set[str] = set()
        self._dirty = False
        self._closing = False
        self.stop_requested = threading.Event()
        self.write_error: BaseException | None = None
        self._timers = []
        self.log_dir = p('log_dir').value
        self.cpu = CpuMeter()
        self._clock_periods = 0
        self._clock_span = [-1, -1]     # first and last /clock recorded [ns]

    def _strings(self, name: str) -> list[str]:
        """Return a string-array parameter's value; [] when it is not set."""
        try:
            return list(self.get_parameter(name).value or [])
        except ParameterUninitializedException:
            return []

    # -- setup -----------------------------------------------------------------------------
    def open_bag(self) -> None:
        if not self.output:
            raise ValueError('parameter "output" (bag directory) is required')
        self.writer = BagWriter(
            self.output, compression=self._compression, chunk_size=self._chunk_size,
            custom_data={**self._custom, 'recorded_by': 'iasbrr_recording/recorder_node',
                         'log_time_clock': 'ros (sim time)' if self._sim_time else 'system'})

    def start(self) -> None:
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timers.append(self.create_timer(self.discovery_period, self._discover, clock=steady))
        if self.flush_period > 0:
            self._timers.append(self.create_timer(self.flush_period, self._flush, clock=steady))
        if self._tapped:
            self._subs[TAP_TOPIC] = self.create_subscription(
                UInt8MultiArray, TAP_TOPIC, self._on_tap, qos_profile(STEP_QOS), raw=True)
        self._discover()

    # -- discovery -------------------------------------------------------------------------
    def _wanted(self, topic: str) -> bool:
        if self.only is not None and topic not in self.only:
            return False
        if topic == TAP_TOPIC or not self.include_hidden and is_hidden(topic):
            return False
        if self.exclude is not None and self.exclude.search(topic):
            return False
        return True

    def _discover(self) -> None:
        if self.stop_requested.is_set():
            return
        self._check_clock()
        for topic, types in self.get_topic_names_and_types():
            if topic in self._handlers or topic in self._skipped or not self._wanted(topic):
                continue
            if len(types) != 1:
                self.get_logger().warning(
                    f'topic {topic} has several types {types}; not recorded')
                self._skipped.add(topic)
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # no publisher yet: offered QoS unknown; retry next poll
            try:
                self._subscribe(topic, types[0], infos)
            except DefinitionNotFound as exc:
                self.get_logger().warning(f'topic {topic} ({types[0]}) not recorded: {exc}')
                self._skipped.add(topic)

    def _subscribe(self, topic: str, type_name: str, infos) -> None:
        cls = message_class(type_name)
        text = full_definition_text(type_name)
        offered = [QosDescription.from_profile(i.qos_profile) for i in infos]
        hashes = {str(i.topic_type_hash) for i in infos} - {'INVALID', ''}
        thash = hashes.pop() if len(hashes) == 1 else type_hash(type_name)
        reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
        latched = all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
        depth = max([self.queue_depth] + [int(i.qos_profile.depth) for i in infos])
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if latched
                        else DurabilityPolicy.VOLATILE))
        try:
            cid = self.writer.add_topic(topic, type_name, text, offered, thash)
        except BagWriteError as exc:
            self._on_write_error(exc)
            return
        paced = topic if topic in self._newest else None
        if topic == CLOCK_TOPIC:
            def callback(data, cid=cid):
                self.cpu.mark(self._clock_periods)
                self._clock_periods += 1
                sec, nanosec = stamp_of_cdr(data)
                self._clock_span[1] = sec * 1_000_000_000 + nanosec
                if self._clock_span[0] < 0:
                    self._clock_span[0] = self._clock_span[1]
                self._on_message(cid, data, paced)
        else:
            def callback(data, cid=cid):
                self._on_message(cid, data, paced)
        self._handlers[topic] = callback
        if topic in self._tapped:
            self.get_logger().info(f'recording {topic} [{type_name}] (through the tap)')
            for data in self._pending.pop(topic, ()):
                callback(data)
            return
        self._subs[topic] = self.create_subscription(cls, topic, callback, qos, raw=True)
        self.get_logger().info(
            f'recording {topic} [{type_name}] ({qos.reliability.name.lower()}, '
            f'{qos.durability.name.lower()}, depth {depth})')

    def _on_tap(self, message: bytes) -> None:
        """Take a tap message: each record as if it came on its own topic."""
        self._tap_messages += 1
        for topic, data in decode_records(message):
            handler = self._handlers.get(topic)
            if handler is not None:
                handler(data)
            elif topic not in self._skipped and self._wanted(topic):
                self._pending.setdefault(topic, []).append(data)

    # -- messages --------------------------------------------------------------------------
    def _check_clock(self) -> int:
        # The newest /clock taken through the tap, or the node clock's time, as Clock.now().
        now = self._clock_span[1] if self._tap_clock else self._clock.get_now().nanoseconds
        if not self._clock_started and now > 0:
            self._clock_started = True
            if self._held:
                self.get_logger().info(
                    f'sim time started at {now} ns: writing {len(self._held)} messages '
                    f'received before the first /clock with that log time')
            self._drain_held(now)
        return now

    def _drain_held(self, log_time: int) -> None:
        if self._held_dropped:
            self.get_logger().warning(
                f'{self._held_dropped} messages received before the first /clock were dropped '
                f'(pre_clock_buffer={self._held.maxlen})')
            self._held_dropped = 0
        while self._held:
            cid, data, pub = self._held.popleft()
            self._write(cid, data, log_time, pub)

    def _on_message(self, cid: int, data: bytes, paced: str | None) -> None:
        if self._closing:
            return
        if paced is not None:
            sec, nanosec = stamp_of_cdr(data)
            self._advance(paced, sec * 1_000_000_000 + nanosec)
        pub = time.time_ns()
        if self._sim_time:
            now = self._check_clock()
            if not self._clock_started:
                if len(self._held) == self._held.maxlen:
                    self._held_dropped += 1
                self._held.append((cid, data, pub))
                return
        else:
            now = pub
        self._write(cid, data, now, pub)

    def _advance(self, topic: str, stamp: int) -> None:
        """
        Lockstep: note the newest stamp of a paced topic; publish the progress when due.

        It is due when the minimum over all paced topics moved on by ``progress_period``.
        """
        if stamp <= self._newest[topic]:
            return
        self._newest[topic] = stamp
        held = min(self._newest.values())
        if held >= 0 and (self._progress_sent < 0
                          or held - self._progress_sent >= max(1, self._progress_step)):
            self._progress_sent = held
            self._pub_progress.publish(clock_cdr(*divmod(held, 1_000_000_000)))

    def _write(self, cid: int, data: bytes, log_time: int, pub: int) -> None:
        if self.write_error is not None:
            return
        try:
            self.writer.write(cid, data, log_time, pub)
            self._dirty = True
        except BagWriteError as exc:
            self._on_write_error(exc)

    def _flush(self) -> None:
        if self._dirty and self.write_error is None and not self.stop_requested.is_set():
            self._dirty = False
            try:
                self.writer.flush()
            except BagWriteError as exc:
                self._on_write_error(exc)

    def _on_write_error(self, exc: BaseException) -> None:
        if self.write_error is None:
            self.write_error = exc
            self.stop_requested.set()

    # -- shutdown --------------------------------------------------------------------------
    def drain(self, executor, max_s: float = DRAIN_MAX_S) -> None:
        """
        After a stop request: take the samples already delivered, until quiet or ``max_s``.

        Quiet: none came for `QUIET_S` (publishers still alive repair what the recorder has not
        acknowledged).
        """
        if self.writer is None or self.write_error is not None:
            return
        deadline = time.monotonic() + max_s
        last_new = time.monotonic()
        while (time.monotonic() - last_new < QUIET_S and time.monotonic() < deadline
               and self.write_error is None):
            before = self.writer.message_count + len(self._held)
            executor.spin_once(timeout_sec=0.02)
            if self.writer.message_count + len(self._held) != before:
                last_new = time.monotonic()

    def finish(self) -> int:
        """Stop recording and finalise the bag. Returns the process exit code."""
        self.stop_requested.set()
        self._closing = True
        for t in self._timers:
            t.cancel()
        for sub in list(self._subs.values()):
            self.destroy_subscription(sub)
        if self.writer is None:
            return EXIT_OK
        for topic, records in self._pending.items():
            self.get_logger().warning(f'{len(records)} messages of {topic} came through the tap '
                                      f'but the topic was never discovered: not recorded')
        if self._held and self.write_error is None:
            self.get_logger().warning(
                f'sim time never started: {len(self._held)} messages written with log_time 0')
            self._drain_held(0)
        self._save_log()
        counts = self.writer.counts
        if self.write_error is not None:
            self.writer.close()
            err = self.write_error
            print(f'{PROG}: error: writing the bag failed ({err}); {self.writer.path} ends at its '
                  f'last complete record and is not finalised; recover it with '
                  f'scripts/bag_recover.py {self.writer.folder} <new bag dir>',
                  file=sys.stderr, flush=True)
            self._log_counts(counts, 'written before the failure')
            return EXIT_WRITE_FAILED
        try:
            self.writer.close()
        except BagWriteError as exc:
            print(f'{PROG}: error: finalising the bag failed ({exc}); recover it with '
                  f'scripts/bag_recover.py {self.writer.folder} <new bag dir>',
                  file=sys.stderr, flush=True)
            return EXIT_WRITE_FAILED
        self._log_counts(counts, 'recorded')
        return EXIT_OK

    def _save_log(self) -> None:
        if self.log_dir:
            Path(self.log_dir).mkdir(parents=True, exist_ok=True)
            first, last = self._clock_span
            np.savez(Path(self.log_dir) / 'recorder.npz', **self.cpu.report(),
                     clock_span_s=np.array((last - first) * 1e-9),
                     tap_messages=np.array(self._tap_messages))

    def _log_counts(self, counts: dict[str, int], what: str) -> None:
        total = sum(counts.values())
        detail = ', '.join(f'{t}: {n}' for t, n in sorted(counts.items()))
        self.get_logger().info(f'{what} {total} messages in {self.output} ({detail})')


def main(args=None) -> int:
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = EXIT_OK
    try:
        node = Recorder()

        def on_signal(signum, _frame):
            node.stop_requested.set()

        signal.signal(signal.SIGINT, on_signal)
        signal.signal(signal.SIGTERM, on_signal)
        try:
            node.open_bag()
        except (OSError, ValueError) as exc:
            print(f'{PROG}: error: cannot create bag {node.output!r}: {exc}', file=sys.stderr,
                  flush=True)
            return EXIT_BAD_OUTPUT
        node.start()
        executor = make_executor()
        executor.add_node(node)
        while not node.stop_requested.is_set():
            executor.spin_once(timeout_sec=0.05)
        # Take what already arrived (no new subscriptions: stop_requested is set).
        node.drain(executor)
        code = node.finish()
        executor.remove_node(node)
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return code


if __name__ == '__main__':
    sys.exit(main())
