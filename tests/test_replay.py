"""scripts/replay.py as a real process, checked by re-recording what it publishes.

A bag is written with BagWriter from real CDR bytes (JointState on two topics with known
stamps and log times over 1 s, plus /clock at 100 Hz); recorder_node (use_sim_time) records the
replay in the session's localhost DDS domain (conftest) and the two bags are compared: same
topics, counts, payload bytes in order, timing scaled by the rate, log time = replayed sim time.
Every process is stopped by PID in a finally block.
"""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from iasbrr_recording.bag import BagReader, BagWriter, QosDescription
from iasbrr_recording.ros_msgdefs import full_definition_text
from iasbrr_recording.ros_replay import UNKNOWN_DEPTH, playback_offer

from _latency import judged_by_the_machine

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
REPLAY = str(ROOT / 'scripts' / 'replay.py')
NS = '/iasbrr_replay_test'
A, B, CLOCK = f'{NS}/a', f'{NS}/b', '/clock'
MS = 1_000_000
T0 = 1000 * 1000 * MS          # sim time of the first /clock [ns]
JS_TYPE, CLOCK_TYPE = 'sensor_msgs/msg/JointState', 'rosgraph_msgs/msg/Clock'
TOL = 50 * MS                  # timing tolerance (wall and sim) [ns]


def _joint_state(i: int, t: int) -> bytes:
    m = JointState(name=['x', 'y'], position=[float(i), -float(i)], velocity=[0.5 * i])
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(t, 1000 * MS)
    m.header.frame_id = 'world'
    return serialize_message(m)


def make_bag(path: Path, with_clock: bool = True) -> Path:
    """A: 20 messages every 50 ms (+3 ms), B: 10 every 100 ms (+54 ms); /clock every 10 ms."""
    js = full_definition_text(JS_TYPE)
    with BagWriter(path) as w:
        a = w.add_topic(A, JS_TYPE, js, QosDescription(depth=50, durability='transient_local'))
        b = w.add_topic(B, JS_TYPE, js, QosDescription(depth=7, durability='volatile'))
        if with_clock:
            c = w.add_topic(CLOCK, CLOCK_TYPE, full_definition_text(CLOCK_TYPE),
                            QosDescription(depth=10))
            for k in range(101):
                m = Clock()
                m.clock.sec, m.clock.nanosec = divmod(T0 + k * 10 * MS, 1000 * MS)
                w.write(c, serialize_message(m), T0 + k * 10 * MS, 0)
        for i in range(20):
            t = T0 + i * 50 * MS + 3 * MS
            w.write(a, _joint_state(i, t), t, 0)
            if i % 2:
                w.write(b, _joint_state(100 + i, t + MS), t + MS, 0)
    return path


def _stop(p: subprocess.Popen) -> None:
    """Stop a child by its PID: SIGINT, then SIGKILL."""
    if p.poll() is None:
        os.kill(p.pid, signal.SIGINT)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            os.kill(p.pid, signal.SIGKILL)
            p.wait(timeout=5)


def _spawn(args, env, log: Path) -> subprocess.Popen:
    with open(log, 'wb') as fh:
        return subprocess.Popen(args, env=env, stdout=fh, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, cwd=ROOT)


def record_replay(env, tmp_path: Path, bag: Path, *replay_args) -> tuple[Path, str]:
    """Record what `replay.py bag *replay_args` publishes; returns (new bag, replay stderr)."""
    out = tmp_path / 'rerecorded'
    rec = _spawn([PY, '-m', 'iasbrr_recording.recorder_node', '--ros-args',
                  '-p', f'output:={out}', '-p', 'use_sim_time:=true',
                  '-p', 'exclude:=^/(rosout|parameter_events)$'], env, tmp_path / 'rec.log')
    rep = None
    try:
        rep = subprocess.Popen([PY, REPLAY, str(bag), '--wait-for-subscribers', *replay_args],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               stdin=subprocess.DEVNULL, text=True, cwd=ROOT)
        stdout, stderr = rep.communicate(timeout=30)
        assert rep.returncode == 0, stderr
        time.sleep(0.3)  # reliable samples are acked before replay exits; grace for the writer
        os.kill(rec.pid, signal.SIGINT)
        assert rec.wait(timeout=15) == 0, (tmp_path / 'rec.log').read_text()[-3000:]
    finally:
        if rep is not None:
            _stop(rep)
        _stop(rec)
    return out, stderr


def _by_topic(bag: Path, min_log: int = 0) -> dict[str, list]:
    out: dict[str, list] = {}
    for m in BagReader(bag).messages():
        if m.log_time_ns >= min_log:
            out.setdefault(m.topic, []).append(m)
    return out


def test_playback_offer_follows_recorded_qos():
    discovered = QosDescription(history='unknown', depth=0, durability='transient_local')
    q = playback_offer([discovered, discovered])
    assert (q.history, q.depth, q.reliability, q.durability) == \
        ('keep_last', UNKNOWN_DEPTH, 'reliable', 'transient_local')
    q = playback_offer([QosDescription(depth=7, reliability='best_effort')])
    assert (q.history, q.depth, q.reliability, q.durability) == \
        ('keep_last', 7, 'best_effort', 'volatile')
    q = playback_offer([QosDescription(depth=5, reliability='best_effort'),
                        QosDescription(depth=20, durability='transient_local')])
    assert (q.depth, q.reliability, q.durability) == (20, 'reliable', 'transient_local')
    assert playback_offer([]) == QosDescription()


def test_replay_equals_recording(env, tmp_path):
    with judged_by_the_machine(TOL / 4e9, fifo=False):
        rate = 2.0
        bag = make_bag(tmp_path / 'bag')
        new, stderr = record_replay(env, tmp_path, bag, '--rate', str(rate))
        orig, got = _by_topic(bag), _by_topic(new)
        assert set(got) == {A, B, CLOCK}
        assert {t: len(v) for t, v in got.items()} == {A: 20, B: 10, CLOCK: 101}
        for t in (A, B, CLOCK):  # byte-identical payloads, in order
            assert [m.data for m in got[t]] == [m.data for m in orig[t]], t
        # Header stamps are the recorded ones (sim time), not the replay's.
        stamps = [deserialize_message(m.data, JointState).header.stamp for m in got[A]]
        assert [s.sec * 1000 * MS + s.nanosec for s in stamps] == [m.log_time_ns for m in orig[A]]
        # Timing: the replay's source timestamps (wall) follow log time / rate, across all topics.
        pairs = [(o, g) for t in (A, B, CLOCK) for o, g in zip(orig[t], got[t])]
        o0 = min(o.log_time_ns for o, _ in pairs)
        g0 = min(g.publish_time_ns for _, g in pairs)
        errs = [abs((g.publish_time_ns - g0) - (o.log_time_ns - o0) / rate) for o, g in pairs]
        assert max(errs) < TOL, max(errs) / MS
        span = max(g.publish_time_ns for _, g in pairs) - g0
        assert abs(span - 1000 * MS / rate) < TOL
        # The recorder ran on the replayed /clock: its log times are the original sim times.
        assert max(abs(g.log_time_ns - o.log_time_ns) for o, g in pairs) < TOL
        # Offered QoS as recorded (DDS announces reliability/durability, not depth).
        r = BagReader(new)
        for t, durability in ((A, 'transient_local'), (B, 'volatile'), (CLOCK, 'volatile')):
            offered = r.channel_metadata(t)['offered_qos_profiles']
            assert 'reliability: reliable' in offered and f'durability: {durability}' in offered
        assert 'done: published 131 messages' in stderr


def test_topics_subset_and_start_offset(env, tmp_path):
    with judged_by_the_machine(TOL / 4e9, fifo=False):
        bag = make_bag(tmp_path / 'bag')
        new, _ = record_replay(env, tmp_path, bag, '--rate', '4', '--topics', B, '--start', '0.5')
        orig, got = _by_topic(bag, min_log=T0 + 500 * MS), _by_topic(new)
        assert set(got) == {B, CLOCK}  # the recorded /clock always comes along
        assert [m.data for m in got[B]] == [m.data for m in orig[B]]
        assert len(got[B]) == 5 and len(got[CLOCK]) == 51  # the first 0.5 s are dropped
        assert [m.data for m in got[CLOCK]] == [m.data for m in orig[CLOCK]]
        assert min(m.log_time_ns for m in got[B]) >= T0 + 500 * MS - TOL


def test_synthesised_clock(env, tmp_path):
    with judged_by_the_machine(TOL / 4e9, fifo=False):
        rate, hz = 2.0, 50.0
        bag = make_bag(tmp_path / 'bag', with_clock=False)
        new, stderr = record_replay(env, tmp_path, bag, '--rate', str(rate), '--clock-hz', str(hz))
        orig, got = _by_topic(bag), _by_topic(new)
        assert set(got) == {A, B, CLOCK} and 'synthesised at 50 Hz' in stderr
        assert 'durability: transient_local' in BagReader(new).channel_metadata(CLOCK)[
            'offered_qos_profiles']
        for t in (A, B):
            assert [m.data for m in got[t]] == [m.data for m in orig[t]]
        clocks = [deserialize_message(m.data, Clock).clock for m in got[CLOCK]]
        values = [c.sec * 1000 * MS + c.nanosec for c in clocks]
        logs = [m.log_time_ns for t in (A, B) for m in orig[t]]
        start, end = min(logs), max(logs)
        assert values == sorted(values)
        assert values[0] == start and values[-1] == end
        expected = (end - start) / 1e9 / rate * hz + 2
        assert abs(len(values) - expected) <= 4, (len(values), expected)
        # Sim time seen by the recorder never runs ahead of the data by more than a tick.
        for t in (A, B):
            for o, g in zip(orig[t], got[t]):
                tick = rate * 1e9 / hz
                assert o.log_time_ns - tick - TOL <= g.log_time_ns <= o.log_time_ns + TOL


@pytest.mark.parametrize('args', [
    ['{missing}'],
    ['{bag}', '--rate', '0'],
    ['{bag}', '--rate', 'fast'],
    ['{bag}', '--topics', '/no/such/topic'],
    ['{bag}', '--start', '5'],
    ['{bag}', '--start', '-1'],
    ['{bag}', '--domain-id', '999'],
])
def test_bad_arguments_exit_2(env, tmp_path, args):
    bag = make_bag(tmp_path / 'bag')
    argv = [a.format(bag=bag, missing=tmp_path / 'missing') for a in args]
    proc = subprocess.run([PY, REPLAY, *argv], env=env, capture_output=True, text=True,
                          timeout=60, cwd=ROOT)
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith('error:'), lines


@pytest.mark.parametrize('sig,code', [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_cleanly(env, tmp_path, sig, code):
    bag = make_bag(tmp_path / 'bag')
    log = tmp_path / 'replay.log'
    rep = _spawn([PY, REPLAY, str(bag), '--loop', '--delay', '0'], env, log)
    try:
        deadline = time.monotonic() + 20
        while 'loop 1 done' not in log.read_text():
            assert rep.poll() is None and time.monotonic() < deadline, log.read_text()
            time.sleep(0.05)
        os.kill(rep.pid, sig)
        assert rep.wait(timeout=10) == code
    finally:
        _stop(rep)
    text = log.read_text()
    assert 'interrupted after' in text and 'Traceback' not in text, text
