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
Replay a recorded bag onto its original topics, with the original timing (``ros2 bag play``).

ROS side of the bag layer (rclpy, message packages: hence the ``ros_`` prefix, see
tests/test_core_is_ros_free.py). Command line: ``scripts/replay.py``.

    plan = plan_replay('RUN/bag', rate=2.0, start=1.5, topics=['/robot_1/state'])
    Player(plan).run()   # rclpy.init() .. rclpy.shutdown() inside; Ctrl-C -> KeyboardInterrupt

What is published
-----------------
* Every message of the selected topics whose log time is at least ``bag start + start``, in
  log-time order, RAW: the CDR bytes stored in the bag go to ``Publisher.publish(bytes)``
  (rclpy Jazzy hands ``bytes`` to ``publish_raw``; nothing is deserialised), so subscribers
  receive byte-identical samples (header stamps included).
* Timing: message i is published at ``wall0 + (log_time_i - log_time_start) / rate`` (monotonic
  clock). ``log_time`` is the recorder's reception time, i.e. sim time in this project's bags
  (see iasbrr_recording.bag), which is also what ``ros2 bag play`` paces by. A replay that falls
  behind (slow machine, huge rate) publishes late but never drops or reorders.
* ``/clock``: if the bag holds ``/clock`` it is replayed as data (the recorded messages, at
  their log times), always, whether or not ``--topics`` names it, so use_sim_time consumers
  (``ros2 topic echo``, RViz, nodes, a recorder) see the run's own time. If the bag has no
  ``/clock``, one is synthesised at ``clock_hz`` (wall-clock ticks; value = the bag log time
  of the playback position, never ahead of the next message) plus a final tick at the last
  message's log time, offered reliable/transient_local/keep_last 10 (SYNTH_CLOCK_QOS);
  ``clock_hz=0`` disables that. rosbag2's ``--clock`` instead always
  publishes its own /clock next to any recorded one.
* QoS: each publisher offers what the topic's original publishers offered (channel metadata
  ``offered_qos_profiles``), as rosbag2's Rosbag2QoS::adapt_offer_to_recorded_offers does when
  all offers agree (reliability, durability, deadline, liveliness and lease are kept). Unlike
  rosbag2, which resets history to keep_last 10, a recorded history/depth is kept (max depth
  over the offers). Offers discovered over DDS (what recorder_node and rosbag2 record) carry no
  history/depth (``history: unknown, depth: 0``); then keep_last UNKNOWN_DEPTH (1000, the
  project's per-period depth) is offered. When the offers disagree, rosbag2 falls back
  to its default offer; here the most compatible offer is made instead: reliable if any offer
  was, transient_local if any was, keep_last max(depth), deadline/liveliness left unspecified
  (a reliable, transient_local offer matches any reliability/durability request). No offers
  recorded: reliable, volatile, keep_last 10 (rosbag2's default).
* Looping: after the last message the selection starts over at once (same start offset).
* The replay node (``/replay``) publishes no /rosout (a recorded /rosout is replayed as data).

At the end, reliable publishers get up to ``linger`` seconds to have every sample acknowledged
(``wait_for_all_acked``) before the node is destroyed.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

import rclpy
from rclpy.duration import Duration
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                       ReliabilityPolicy)
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from iasbrr_common.console import LOG_PERIOD_S, InputError
from iasbrr_recording.bag import (DURABILITY_POLICIES, HISTORY_POLICIES, INFINITE_NS,
                                  LIVELINESS_POLICIES, RELIABILITY_POLICIES, BagReader,
                                  QosDescription, qos_from_yaml)
from iasbrr_recording.ros_msgdefs import DefinitionNotFound, message_class

__all__ = ['ReplayError', 'ReplayPlan', 'plan_replay', 'playback_offer', 'playback_qos', 'Player',
           'CLOCK_TOPIC', 'SYNTH_CLOCK_QOS', 'UNKNOWN_DEPTH']

CLOCK_TOPIC = '/clock'
PROG = 'replay'
# Offer of the synthesised /clock: reliable + transient_local match every reliability/durability
# request (rclpy's TimeSource asks best_effort/volatile, the project's nodes ask for the leader's
# per-period QoS, reliable/volatile, in lockstep mode); a late joiner gets the last ticks.
SYNTH_CLOCK_QOS = QosDescription(history='keep_last', depth=10, reliability='reliable',
                                 durability='transient_local')
_DEFAULT_OFFER = QosDescription()  # reliable, volatile, keep_last 10: rosbag2's default offer
# Depth offered when the recorded offers do not say (history 'unknown', depth 0: what a recorder
# gets from DDS discovery, which does not carry history/depth; rosbag2 records the same). The
# project's per-period topics are keep_last 1000 (iasbrr_common.topics.STEP_QOS), and a
# deep writer history keeps a fast replay from overwriting samples a slow reader has not acked.
UNKNOWN_DEPTH = 1000
_NS = 1_000_000_000
# Durations at or beyond this are "infinite" whatever their encoding (RMW_DURATION_INFINITE,
# Fast DDS' {0x7fffffff s, 0xffffffff ns}, ...); they are left unspecified in the offer.
_DURATION_INFINITE_FROM = (2**31 - 1) * _NS


class ReplayError(InputError):
    """The replay cannot start (missing bag, unknown topic, bad option): one line, exit 2."""


# ---------------------------------------------------------------------------------------------
# QoS
# ---------------------------------------------------------------------------------------------
def _policies(names: tuple[str, ...], policy) -> dict:
    """
    Map the bag's policy names (`bag`, at the index of their rmw value) to rclpy's enum.

    ``unknown`` is left out (the offer then takes the default of `_to_profile`).
    """
    values = {m.value for m in policy}
    return {n: policy(i) for i, n in enumerate(names) if n != 'unknown' and i in values}


_HISTORY = _policies(HISTORY_POLICIES, HistoryPolicy)
_RELIABILITY = _policies(RELIABILITY_POLICIES, ReliabilityPolicy)
_DURABILITY = _policies(DURABILITY_POLICIES, DurabilityPolicy)
_LIVELINESS = _policies(LIVELINESS_POLICIES, LivelinessPolicy)


def _finite(ns: int) -> bool:
    return 0 < ns < _DURATION_INFINITE_FROM and ns != INFINITE_NS


def _compat_key(q: QosDescription) -> tuple:
    """Return the policies that decide matching (rosbag2 all_profiles_effectively_same)."""
    return (q.reliability, q.durability,
            q.deadline_ns if _finite(q.deadline_ns) else None,
            q.liveliness,
            q.liveliness_lease_duration_ns if _finite(q.liveliness_lease_duration_ns) else None)


def _to_profile(q: QosDescription) -> QoSProfile:
    kw = dict(
        history=_HISTORY.get(q.history, HistoryPolicy.KEEP_LAST),
        depth=max(1, q.depth) if q.history != 'keep_all' else max(0, q.depth),
        reliability=_RELIABILITY.get(q.reliability, ReliabilityPolicy.RELIABLE),
        durability=_DURABILITY.get(q.durability, DurabilityPolicy.VOLATILE),
        liveliness=_LIVELINESS.get(q.liveliness, LivelinessPolicy.AUTOMATIC),
        avoid_ros_namespace_conventions=q.avoid_ros_namespace_conventions)
    if _finite(q.deadline_ns):
        kw['deadline'] = Duration(nanoseconds=q.deadline_ns)
    if _finite(q.lifespan_ns):
        kw['lifespan'] = Duration(nanoseconds=q.lifespan_ns)
    if _finite(q.liveliness_lease_duration_ns):
        kw['liveliness_lease_duration'] = Duration(nanoseconds=q.liveliness_lease_duration_ns)
    return QoSProfile(**kw)


def _history(offers: Sequence[QosDescription], unknown_depth: int) -> tuple[str, int]:
    known = [q for q in offers if q.history in ('keep_last', 'keep_all') and
             (q.history == 'keep_all' or q.depth > 0)]
    if not known:  # discovered offers: DDS does not announce history/depth
        return 'keep_last', unknown_depth
    if all(q.history == 'keep_all' for q in known):
        return 'keep_all', max(q.depth for q in known)
    return 'keep_last', max(q.depth for q in known if q.history == 'keep_last')


def playback_offer(offers: Sequence[QosDescription],
                   unknown_depth: int = UNKNOWN_DEPTH) -> QosDescription:
    """Return the QosDescription the replay offers for a topic recorded with these offers."""
    if not offers:
        return _DEFAULT_OFFER
    history, depth = _history(offers, unknown_depth)
    if len({_compat_key(q) for q in offers}) == 1:
        return dataclasses.replace(offers[0], history=history, depth=depth)
    return QosDescription(
        history=history, depth=depth,
        reliability='reliable' if any(q.reliability == 'reliable' for q in offers)
        else 'best_effort',
        durability='transient_local' if any(q.durability == 'transient_local' for q in offers)
        else 'volatile')


def playback_qos(offers: Sequence[QosDescription]) -> QoSProfile:
    """Return the rclpy QoSProfile of playback_offer(offers)."""
    return _to_profile(playback_offer(offers))


# ---------------------------------------------------------------------------------------------
# Plan (validated before any DDS participant exists)
# ---------------------------------------------------------------------------------------------
@dataclasses.dataclass
class ReplayPlan:
    bag: Path
    reader: BagReader
    types: dict[str, str]                # published topic -> type name (incl. /clock if in bag)
    offers: dict[str, QosDescription]    # published topic -> offered QoS
    counts: dict[str, int]               # messages per published topic in the whole bag
    bag_start_ns: int
    bag_end_ns: int
    start_ns: int                        # first log time played
    rate: float
    loop: bool
    synth_clock_hz: float                # 0: /clock comes from the bag, or none at all
    warnings: list[str] = dataclasses.field(default_factory=list)

    @property
    def duration_s(self) -> float:
        return (self.bag_end_ns - self.bag_start_ns) / _NS

    @property
    def playback_s(self) -> float:
        return (self.bag_end_ns - self.start_ns) / _NS / self.rate


def _bag_time_range(reader: BagReader) -> tuple[int, int] | None:
    lo = hi = None
    for s in reader.summaries:
        st = s.statistics
        if st is None or not st.message_count:
            continue
        lo = st.message_start_time if lo is None else min(lo, st.message_start_time)
        hi = st.message_end_time if hi is None else max(hi, st.message_end_time)
    if lo is None:
        return None
    return lo, hi


def _norm(topic: str) -> str:
    return topic if topic.startswith('/') else '/' + topic


def plan_replay(bag: str | Path, *, rate: float = 1.0, start: float = 0.0,
                topics: Iterable[str] | None = None, loop: bool = False,
                clock_hz: float = 100.0) -> ReplayPlan:
    """Open and check the bag and the options; raises ReplayError with a one-line reason."""
    if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate > 0):
        raise ReplayError(f'--rate: must be a positive number, got {rate}')
    if not (math.isfinite(start) and start >= 0):
        raise ReplayError(f'--start: must be a number >= 0 (seconds into the bag), got {start}')
    if not (math.isfinite(clock_hz) and clock_hz >= 0):
        raise ReplayError(f'--clock-hz: must be a number >= 0, got {clock_hz}')
    path = Path(bag)
    if not path.exists():
        raise ReplayError(f'bag {str(path)!r} does not exist')
    try:
        reader = BagReader(path)
        all_types = reader.topics()
        counts = reader.counts()
    except (OSError, ValueError, KeyError) as exc:
        raise ReplayError(f'cannot read bag {str(path)!r}: {exc}') from exc
    rng = _bag_time_range(reader)
    if rng is None:
        raise ReplayError(f'bag {str(path)!r} holds no messages')
    bag_start, bag_end = rng
    start_ns = bag_start + round(start * _NS)
    if start_ns > bag_end:
        raise ReplayError(f'--start {start:g}: beyond the end of the bag '
                          f'({(bag_end - bag_start) / _NS:.3f} s long)')
    if topics is not None:
        wanted = [_norm(t) for t in topics]
        unknown = [t for t in wanted if t not in all_types]
        if unknown:
            known = sorted(all_types)
            shown = ', '.join(known[:12]) + (f', ... ({len(known)} topics)' if len(known) > 12
                                             else '')
            raise ReplayError(f'--topics: {", ".join(unknown)} not in the bag (it has: {shown})')
        selected = list(dict.fromkeys(wanted))
    else:
        selected = sorted(all_types)
    has_clock = CLOCK_TOPIC in all_types and counts.get(CLOCK_TOPIC, 0) > 0
    if has_clock and CLOCK_TOPIC not in selected:
        selected.append(CLOCK_TOPIC)
    types, offers, warnings = {}, {}, []
    explicit = set(_norm(t) for t in topics) if topics is not None else set()
    for t in selected:
        type_name = all_types[t]
        try:
            message_class(type_name)
        except DefinitionNotFound as exc:
            if t in explicit:
                raise ReplayError(f'--topics: {t}: {exc}') from exc
            warnings.append(f'{t} not replayed: no message class for {type_name}')
            continue
        try:
            recorded = qos_from_yaml(reader.channel_metadata(t).get('offered_qos_profiles', ''))
        except (ValueError, KeyError, TypeError) as exc:
            warnings.append(f'{t}: unreadable offered_qos_profiles ({exc}); default QoS offered')
            recorded = []
        types[t] = type_name
        offers[t] = playback_offer(recorded)
    if not types:
        raise ReplayError(f'nothing to replay from {str(path)!r}: ' + '; '.join(warnings))
    synth = 0.0 if has_clock else float(clock_hz)
    return ReplayPlan(bag=path, reader=reader, types=types, offers=offers,
                      counts={t: counts.get(t, 0) for t in types}, bag_start_ns=bag_start,
                      bag_end_ns=bag_end, start_ns=start_ns, rate=float(rate), loop=loop,
                      synth_clock_hz=synth, warnings=warnings)


# ---------------------------------------------------------------------------------------------
# Player
# ---------------------------------------------------------------------------------------------
def _err(msg: str, end: str = '\n') -> None:
    print(msg, file=sys.stderr, end=end, flush=True)


class Player:
    """
    Publishes a ReplayPlan. ``run()`` returns the number of messages published.

    ``delay``: wall seconds between creating the publishers and the first message (lets
    running subscribers discover and match them; rosbag2's --delay, default 0 there).
    ``wait_for_subscribers``: before that, wait until every publisher has a subscriber.
    ``linger``: at most this long, at the end, for reliable samples to be acknowledged.
    """

    def __init__(self, plan: ReplayPlan, *, delay: float = 0.5,
                 wait_for_subscribers: bool = False, linger: float = 2.0,
                 progress: bool = True, node_name: str = 'replay'):
        self.plan = plan
        self.delay = max(0.0, float(delay))
        self.wait_for_subscribers = wait_for_subscribers
        self.linger = max(0.0, float(linger))
        self.progress = progress
        self.node_name = node_name
        self.published: Counter[str] = Counter()
        self.loops_done = 0
        self._tty = sys.stderr.isatty()
        # Progress: a live line each wall second on a terminal, else a line per LOG_PERIOD_S.
        self._report_ns = _NS if self._tty else int(LOG_PERIOD_S * _NS)
        self._node = None
        self._pubs: dict = {}
        self._clock_pub = None
        self._last_report = 0
        self._bag_now = plan.start_ns
        self._wall0 = 0
        self._tick: int | None = None
        self._tick_ns = round(_NS / plan.synth_clock_hz) if plan.synth_clock_hz > 0 else 0

    # -- setup / teardown -----------------------------------------------------------------
    def open(self) -> None:
        # No rclpy signal handlers: Ctrl-C reaches the caller as KeyboardInterrupt.
        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node(self.node_name, enable_rosout=False,
                                       start_parameter_services=False)
        for topic, type_name in self.plan.types.items():
            self._pubs[topic] = self._node.create_publisher(
                message_class(type_name), topic, _to_profile(self.plan.offers[topic]))
        if self.plan.synth_clock_hz > 0:
            self._clock_pub = self._node.create_publisher(Clock, CLOCK_TOPIC,
                                                          _to_profile(SYNTH_CLOCK_QOS))

    def close(self) -> None:
        if self._node is not None:
            deadline = time.monotonic() + self.linger
            for pub in list(self._pubs.values()) + [self._clock_pub]:
                if pub is None:
                    continue
                left = deadline - time.monotonic()
                if left <= 0:
                    break
                try:
                    pub.wait_for_all_acked(Duration(nanoseconds=int(left * _NS)))
                except Exception:  # noqa: BLE001 - best effort, we are going anyway
                    pass
            self._node.destroy_node()
            self._node = None
        rclpy.try_shutdown()

    # -- playback -------------------------------------------------------------------------
    def run(self) -> int:
        self.open()
        try:
            self._announce()
            if self.wait_for_subscribers:
                self._await_subscribers()
            if self.delay:
                time.sleep(self.delay)
            wall0 = time.monotonic_ns()
            while True:
                wall0 = self._play_once(wall0)
                self.loops_done += 1
                if not self.plan.loop:
                    break
                if self.progress:
                    self._line(f'{PROG}: loop {self.loops_done} done, starting over')
            if self.progress:
                self._report(time.monotonic_ns(), force=True)
                if self._tty:
                    _err('')
                detail = ', '.join(f'{t}: {n}' for t, n in sorted(self.published.items()))
                _err(f'{PROG}: done: published {sum(self.published.values())} messages'
                     f' ({detail})')
        except (KeyboardInterrupt, SystemExit):  # Ctrl-C; SystemExit from a SIGTERM handler
            if self.progress:
                if self._tty:
                    _err('')
                _err(f'{PROG}: interrupted after {sum(self.published.values())} messages')
            raise
        finally:
            self.close()
        return sum(self.published.values())

    def _announce(self) -> None:
        if not self.progress:
            return
        p = self.plan
        n = sum(p.counts.values())
        clock = ('/clock from the bag' if CLOCK_TOPIC in p.types else
                 f'/clock synthesised at {p.synth_clock_hz:g} Hz' if p.synth_clock_hz > 0 else
                 'no /clock')
        _err(f'{PROG}: {p.bag}: {len(p.types)} topics, {n} messages, {p.duration_s:.3f} s; '
             f'from {(p.start_ns - p.bag_start_ns) / _NS:g} s at rate {p.rate:g} '
             f'({p.playback_s:.3f} s per pass{", looping" if p.loop else ""}); {clock}')
        for w in p.warnings:
            _err(f'{PROG}: warning: {w}')

    def _await_subscribers(self) -> None:
        pubs = dict(self._pubs)
        if self._clock_pub is not None:
            pubs[CLOCK_TOPIC] = self._clock_pub
        last = 0.0
        while True:
            missing = [t for t, p in pubs.items() if p.get_subscription_count() < 1]
            if not missing:
                return
            now = time.monotonic()
            if self.progress and now - last > 2.0:
                last = now
                shown = ', '.join(missing[:5]) + (' ...' if len(missing) > 5 else '')
                _err(f'{PROG}: waiting for subscribers on {shown}')
            time.sleep(0.02)

    def _wall_for(self, log_time: int, wall0: int) -> int:
        return wall0 + round((log_time - self.plan.start_ns) / self.plan.rate)

    def _bag_for(self, wall: int, wall0: int) -> int:
        return self.plan.start_ns + round((wall - wall0) * self.plan.rate)

    def _play_once(self, wall0: int) -> int:
        """One pass over the selection; returns the wall time the pass ends at (next wall0)."""
        p = self.plan
        self._wall0 = wall0
        self._tick = wall0 if self._clock_pub is not None else None
        end_wall = wall0
        last_log = p.start_ns
        for m in p.reader.messages(topics=list(p.types)):
            if m.log_time_ns < p.start_ns:
                continue
            target = self._wall_for(m.log_time_ns, wall0)
            self._wait_until(target)
            data = m.data if isinstance(m.data, bytes) else bytes(m.data)
            self._pubs[m.topic].publish(data)
            self.published[m.topic] += 1
            self._bag_now = last_log = m.log_time_ns
            end_wall = max(end_wall, target)
        if self._clock_pub is not None:  # the last tick: the end of the pass
            self._publish_clock(last_log)
        return end_wall

    def _wait_until(self, target: int) -> None:
        while True:
            now = time.monotonic_ns()
            if self._tick is not None and self._tick <= now and self._tick <= target:
                self._publish_clock(self._bag_for(self._tick, self._wall0))
                self._tick += self._tick_ns
                if self._tick <= now - self._tick_ns:  # fell behind: skip the missed ticks
                    self._tick += ((now - self._tick) // self._tick_ns) * self._tick_ns
                continue
            if self.progress:
                self._report(now)
            if now >= target:
                return
            wake = target if self._tick is None else min(target, self._tick)
            time.sleep(max(0, wake - now) / _NS)

    def _publish_clock(self, bag_ns: int) -> None:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(int(bag_ns), _NS)
        self._clock_pub.publish(msg)
        self.published[CLOCK_TOPIC] += 1
        self._bag_now = bag_ns

    def _line(self, text: str) -> None:
        if self._tty:
            _err('\r' + text)
        else:
            _err(text)

    def _report(self, now: int, force: bool = False) -> None:
        if not force and now - self._last_report < self._report_ns:
            return
        self._last_report = now
        p = self.plan
        t = (self._bag_now - p.bag_start_ns) / _NS
        text = (f'{PROG}: t = {t:8.3f} / {p.duration_s:.3f} s   '
                f'{sum(self.published.values())} messages')
        if self._tty:
            _err('\r' + text, end='')
        else:
            _err(text)
