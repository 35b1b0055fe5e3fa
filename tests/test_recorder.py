"""recorder_node as a real process: records everything, finalises on SIGINT, survives SIGKILL
(via scripts/bag_recover.py), refuses an unusable output folder, stops on a write failure.

All processes get the session's localhost DDS env (conftest) and are stopped by PID.
"""
import os
import queue
import resource
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import yaml
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray

from iasbrr_recording.bag import BagReader, read_metadata

ROOT = Path(__file__).resolve().parent.parent
PY = sys.executable
NS = '/iasbrr_rec_test'
JS, CMD, MK = f'{NS}/joint_states', f'{NS}/cmd', f'{NS}/markers'
CLOCK0 = 5000  # sim seconds of the first /clock

# Publishes /clock plus N messages on JS and CMD, then (a topic appearing later) N on MK.
# Waits for the recorder's subscriptions (get_subscription_count) before publishing.
PUBLISHER = r'''
import sys, time
import rclpy
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import Marker, MarkerArray
from geometry_msgs.msg import Point

ns, n, period, late_delay, big = (sys.argv[1], int(sys.argv[2]), float(sys.argv[3]),
                                  float(sys.argv[4]), int(sys.argv[5]))
CLOCK0 = int(sys.argv[6])
rclpy.init()
node = rclpy.create_node('test_publisher')
rel = QoSProfile(depth=max(n, 10) + 10, reliability=ReliabilityPolicy.RELIABLE)
latched = QoSProfile(depth=max(n, 10) + 10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)
clock = node.create_publisher(Clock, '/clock', rel)
js = node.create_publisher(JointState, ns + '/joint_states', rel)
cmd = node.create_publisher(Float64MultiArray, ns + '/cmd', rel)

def wait_for(pubs, count, what):
    t0 = time.monotonic()
    while any(p.get_subscription_count() < count for p in pubs):
        if time.monotonic() - t0 > 20:
            print('TIMEOUT waiting for', what, [p.get_subscription_count() for p in pubs],
                  flush=True)
            sys.exit(3)
        rclpy.spin_once(node, timeout_sec=0.02)

# /clock: the recorder's time source + its recording subscription.
wait_for([clock], 2, 'clock')
wait_for([js, cmd], 1, 'topics')
print('matched', flush=True)
tick = [0]
def publish_clock():
    m = Clock(); t = CLOCK0 * 10**9 + tick[0] * 10**7
    m.clock.sec, m.clock.nanosec = t // 10**9, t % 10**9
    clock.publish(m); tick[0] += 1

def marker_array(i):
    m = MarkerArray()
    mk = Marker(); mk.id = i; mk.ns = 'r'; mk.text = 'x' * big
    mk.points = [Point(x=float(i), y=float(j)) for j in range(10)]
    m.markers.append(mk)
    return m

for i in range(n):
    if i % 2 == 0:
        publish_clock()
    js.publish(JointState(name=['a', 'b'], position=[float(i), 2.0 * i]))
    cmd.publish(Float64MultiArray(data=[float(i)]))
    time.sleep(period)
time.sleep(late_delay)
mk = node.create_publisher(MarkerArray, ns + '/markers', latched)
wait_for([mk], 1, 'markers')
for i in range(n):
    publish_clock()
    mk.publish(marker_array(i))
    time.sleep(period)
print('done', tick[0], flush=True)
sys.stdin.readline()  # stay alive (reliable delivery) until told to go
node.destroy_node()
rclpy.shutdown()
'''


class Proc:
    """A child process with its stdout lines in a queue; always stopped by PID."""

    def __init__(self, args, env, **kw):
        self.p = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                  stdin=subprocess.PIPE, text=True, cwd=ROOT, **kw)
        self.lines: queue.Queue = queue.Queue()
        self.out: list[str] = []
        self.err: list[str] = []
        threading.Thread(target=self._pump, args=(self.p.stdout, self.out, True),
                         daemon=True).start()
        threading.Thread(target=self._pump, args=(self.p.stderr, self.err, False),
                         daemon=True).start()

    def _pump(self, stream, sink, to_queue):
        for line in stream:
            sink.append(line)
            if to_queue:
                self.lines.put(line)

    def expect(self, prefix, timeout):
        deadline = time.monotonic() + timeout
        while True:
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError(f'no {prefix!r} line; stdout={self.out} '
                                     f'stderr={self.err[-20:]}')
            try:
                line = self.lines.get(timeout=min(left, 0.2))
            except queue.Empty:
                if self.p.poll() is not None and self.lines.empty():
                    raise AssertionError(f'exited {self.p.returncode} before {prefix!r}; '
                                         f'stdout={self.out} stderr={"".join(self.err[-40:])}')
                continue
            if line.startswith(prefix):
                return line

    def wait(self, timeout):
        return self.p.wait(timeout=timeout)

    def stop(self):
        if self.p.poll() is None:
            try:
                self.p.stdin.write('\n')
                self.p.stdin.flush()
            except (BrokenPipeError, OSError, ValueError):
                pass
            try:
                self.p.wait(timeout=3)
            except subprocess.TimeoutExpired:
                self.p.send_signal(signal.SIGINT)
                try:
                    self.p.wait(timeout=3)
                except subprocess.TimeoutExpired:
                    self.p.kill()
                    self.p.wait(timeout=5)
        for s in (self.p.stdin, self.p.stdout, self.p.stderr):
            try:
                s.close()
            except OSError:
                pass


def recorder(env, out: Path, *extra, **kw) -> Proc:
    return Proc([PY, '-m', 'iasbrr_recording.recorder_node', '--ros-args',
                 '-p', f'output:={out}', '-p', 'use_sim_time:=true',
                 '-p', 'exclude:=^/(rosout|parameter_events)$', *extra], env, **kw)


def publisher(env, tmp_path, n, period=0.004, late_delay=0.5, big=10) -> Proc:
    script = tmp_path / 'publisher.py'
    script.write_text(PUBLISHER)
    return Proc([PY, str(script), NS, str(n), str(period), str(late_delay), str(big),
                 str(CLOCK0)], env)


def _values(bag: Path) -> dict[str, list[float]]:
    r = BagReader(bag)
    out = {JS: [], CMD: [], MK: []}
    for m in sorted(r.messages(), key=lambda m: m.publish_time_ns):
        if m.topic == JS:
            out[JS].append(deserialize_message(m.data, JointState).position[0])
        elif m.topic == CMD:
            out[CMD].append(deserialize_message(m.data, Float64MultiArray).data[0])
        elif m.topic == MK:
            out[MK].append(float(deserialize_message(m.data, MarkerArray).markers[0].id))
    return out


def _rosbags_count(bag: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        for con, _, raw in reader.messages():
            reader.deserialize(raw, con.msgtype)
            counts[con.topic] = counts.get(con.topic, 0) + 1
    return counts


def test_record_and_sigint(env, tmp_path):
    n = 120
    bag = tmp_path / 'bag'
    rec = recorder(env, bag)
    pub = None
    try:
        pub = publisher(env, tmp_path, n)
        pub.expect('matched', 25)
        ticks = int(pub.expect('done', 30).split()[1])
        time.sleep(0.5)  # grace: let the last samples arrive
        rec.p.send_signal(signal.SIGINT)
        assert rec.wait(15) == 0, ''.join(rec.err[-30:])
    finally:
        rec.stop()
        if pub is not None:
            pub.stop()
    counts = BagReader(bag).counts()
    assert {t: counts.get(t) for t in (JS, CMD, MK)} == {JS: n, CMD: n, MK: n}, counts
    assert counts['/clock'] == ticks
    vals = _values(bag)
    assert all(vals[t] == [float(i) for i in range(n)] for t in (JS, CMD, MK))
    # metadata.yaml: per-topic counts, QoS as offered, and rosbags reads/decodes everything.
    meta = read_metadata(bag)
    by = {e['topic_metadata']['name']: e for e in meta['topics_with_message_count']}
    assert {t: by[t]['message_count'] for t in (JS, CMD, MK)} == {JS: n, CMD: n, MK: n}
    assert meta['message_count'] == sum(counts.values())
    assert by[MK]['topic_metadata']['offered_qos_profiles'][0]['durability'] == 'transient_local'
    assert by[JS]['topic_metadata']['offered_qos_profiles'][0]['reliability'] == 'reliable'
    assert by[JS]['topic_metadata']['type_description_hash'].startswith('RIHS01_')
    r = BagReader(bag)
    assert yaml.safe_load(r.channel_metadata(JS)['offered_qos_profiles']) == \
        by[JS]['topic_metadata']['offered_qos_profiles']
    assert r.topics()[MK] == 'visualization_msgs/msg/MarkerArray'
    assert _rosbags_count(bag) == counts
    # Timestamps: log_time on sim time (>= first /clock, never 0); publish_time = wall source time.
    msgs = list(r.messages())
    assert min(m.log_time_ns for m in msgs) >= CLOCK0 * 10**9
    assert max(m.log_time_ns for m in msgs) <= CLOCK0 * 10**9 + ticks * 10**7
    assert all(abs(m.publish_time_ns - time.time_ns()) < 600 * 10**9 for m in msgs)
    assert any('recorded' in ln and str(sum(counts.values())) in ln for ln in rec.err + rec.out)


def test_sigkill_then_recover(env, tmp_path):
    n = 80
    bag = tmp_path / 'bag'
    rec = recorder(env, bag, '-p', 'flush_period:=0.1')
    pub = None
    try:
        pub = publisher(env, tmp_path, n, late_delay=0.2)
        pub.expect('matched', 25)
        pub.expect('done', 30)
        time.sleep(0.6)  # > flush_period: the data is in whole chunks on disk
        os.kill(rec.p.pid, signal.SIGKILL)
        assert rec.wait(10) == -signal.SIGKILL
    finally:
        rec.stop()
        if pub is not None:
            pub.stop()
    assert not (bag / 'metadata.yaml').exists()
    dst = tmp_path / 'recovered'
    proc = subprocess.run([PY, str(ROOT / 'scripts' / 'bag_recover.py'), str(bag), str(dst)],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    assert 'total:' in proc.stdout and f'{JS}:' in proc.stdout
    vals = _values(dst)
    for t in (JS, CMD, MK):  # a prefix of what was published (here: everything)
        assert vals[t] == [float(i) for i in range(len(vals[t]))]
    assert len(vals[JS]) == n and len(vals[MK]) == n
    counts = BagReader(dst).counts()
    assert _rosbags_count(dst) == {t: c for t, c in counts.items() if c}


def test_unwritable_output(env, tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('not a directory')
    rec = recorder(env, blocker / 'bag')
    try:
        assert rec.wait(30) == 2
    finally:
        rec.stop()
    err = [ln for ln in ''.join(rec.err).splitlines() if ln.strip()]
    assert len(err) == 1, err
    assert err[0].startswith('recorder: error:') and str(blocker) in err[0]
    assert not rec.out or not any('recording' in ln for ln in rec.out)


def test_write_failure_exits_nonzero(env, tmp_path):
    """File size limit (EFBIG, like a full disk): error line, exit 1, file recoverable."""
    limit = 256 * 1024

    def limit_file_size():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # -> write() fails with EFBIG
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    bag = tmp_path / 'bag'
    rec = recorder(env, bag, '-p', 'flush_period:=0.1', '-p', 'chunk_size:=16384',
                   '-p', 'compression:=none', preexec_fn=limit_file_size)
    pub = None
    try:
        pub = publisher(env, tmp_path, 150, late_delay=0.1, big=4000)
        pub.expect('matched', 25)
        assert rec.wait(40) == 1, ''.join(rec.err[-20:])
    finally:
        rec.stop()
        if pub is not None:
            pub.stop()
    err = ''.join(rec.err)
    assert 'recorder: error: writing the bag failed' in err and 'bag_recover.py' in err
    mcap = next(bag.glob('*.mcap'))
    assert mcap.stat().st_size <= limit
    dst = tmp_path / 'recovered'
    proc = subprocess.run([PY, str(ROOT / 'scripts' / 'bag_recover.py'), str(bag), str(dst)],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stderr
    vals = _values(dst)
    assert len(vals[JS]) > 0
    for t in (JS, CMD, MK):
        assert vals[t] == [float(i) for i in range(len(vals[t]))]
