"""iasbrr_recording.bag (ROS-free MCAP bags) + ros_msgdefs: format checks, readers, recovery.

ROS is used only to make real CDR bytes (rclpy.serialization with real message
classes) and for the definition text/hash under test; no DDS traffic.
"""
import errno
import io
import shutil
import threading
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader as Rosbag2Reader
from rosbags.typesys import Stores, get_typestore

from geometry_msgs.msg import Point
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import ColorRGBA, Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import Marker, MarkerArray

from iasbrr_recording import bag as bagmod
from iasbrr_recording import ros_msgdefs
from iasbrr_recording.bag import (BagReader, BagWriteError, BagWriter, QosDescription,
                                  qos_from_yaml, qos_to_yaml, read_metadata, recover)

QOS_KEYS = {'history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
            'liveliness_lease_duration', 'avoid_ros_namespace_conventions'}
META_KEYS = {'version', 'storage_identifier', 'duration', 'starting_time', 'message_count',
             'topics_with_message_count', 'compression_format', 'compression_mode',
             'relative_file_paths', 'files', 'custom_data', 'ros_distro'}

TYPES = {
    '/joint_states': 'sensor_msgs/msg/JointState',
    '/cmd': 'std_msgs/msg/Float64MultiArray',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/markers': 'visualization_msgs/msg/MarkerArray',
}
CLASSES = {'/joint_states': JointState, '/cmd': Float64MultiArray, '/clock': Clock,
           '/markers': MarkerArray}
N = 60
T0 = 1_000_000_000_000  # log times start at 1000 s (sim time)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def cdr(msg) -> bytes:
    """CDR bytes of a real message, cut to the exact serialized length.

    rclpy's serialize_message (rmw_fastrtps rmw_serialize) returns the
    *estimated* size, which can carry up to 4+ junk bytes after the message;
    DDS samples (what the recorder stores) carry the exact length, and rosbags
    rejects more than 3 trailing bytes. The exact length is the shortest prefix
    Fast CDR still deserializes to the same message.
    """
    data = serialize_message(msg)
    for cut in range(1, 9):
        try:
            if deserialize_message(data[:len(data) - cut], type(msg)) != msg:
                break
        except Exception:  # noqa: BLE001 - Fast CDR: not enough bytes
            break
    else:
        cut = 9
    return data[:len(data) - cut + 1]


def make_msg(topic: str, i: int):
    if topic == '/joint_states':
        m = JointState()
        m.header.stamp.sec = 1000 + i
        m.header.frame_id = 'base'
        m.name = ['wheel_a', 'wheel_b', 'wheel_c']
        m.position = [0.1 * i, 0.2 * i, 0.3 * i]
        m.velocity = [float(i)] * 3
        return m
    if topic == '/cmd':
        m = Float64MultiArray()
        m.layout.dim = [MultiArrayDimension(label='robot', size=3, stride=3)]
        m.data = [float(i), -float(i), 0.5]
        return m
    if topic == '/clock':
        m = Clock()
        m.clock.sec = 1000 + i
        m.clock.nanosec = 7
        return m
    m = MarkerArray()
    for k in range(3):
        mk = Marker()
        mk.header.frame_id = 'map'
        mk.ns = 'robots'
        mk.id = 10 * i + k
        mk.type = Marker.LINE_STRIP
        mk.points = [Point(x=float(j), y=float(i), z=0.0) for j in range(20)]
        mk.colors = [ColorRGBA(r=1.0, g=0.0, b=0.0, a=1.0)] * 20
        mk.text = f'robot {k} step {i}'
        m.markers.append(mk)
    return m


def offered(topic: str) -> QosDescription:
    if topic == '/markers':
        return QosDescription(history='unknown', depth=0, durability='transient_local')
    return QosDescription(history='unknown', depth=0, reliability='reliable')


def write_bag(folder: Path, *, chunk_size=4096, close=True):
    """Write N messages per topic, interleaved; returns (writer, expected list in write order)."""
    w = BagWriter(folder, chunk_size=chunk_size)
    cids = {t: w.add_topic(t, ty, ros_msgdefs.full_definition_text(ty), offered(t),
                           ros_msgdefs.type_hash(ty)) for t, ty in TYPES.items()}
    expected = []
    k = 0
    for i in range(N):
        for t in TYPES:
            data = cdr(make_msg(t, i))
            log = T0 + k * 1_000_000
            pub = log - 500_000
            w.write(cids[t], data, log, pub)
            expected.append((t, TYPES[t], data, log, pub))
            k += 1
    if close:
        w.close()
    return w, expected


@pytest.fixture(scope='module')
def written(tmp_path_factory):
    folder = tmp_path_factory.mktemp('bags') / 'run1'
    _, expected = write_bag(folder)
    return folder, expected


# --- message definitions --------------------------------------------------------------------
def _reference_full_text(root: str, share: Path) -> str:
    """rosbag2's get_full_text re-done from installed .msg files (the files rosbag2 reads)."""
    seen = set()

    def rec(name):
        pkg, t = ros_msgdefs._split(name)
        text = (share / pkg / 'msg' / f'{t}.msg').read_text()
        out = text
        for dep in ros_msgdefs._dependencies(text, pkg):
            if dep not in seen:
                seen.add(dep)
                out += '\n' + '=' * 80 + '\nMSG: ' + dep + '\n' + rec(dep)
        return out
    return rec(root)


@pytest.mark.parametrize('type_name', sorted(set(TYPES.values())))
def test_full_definition_text(type_name):
    text = ros_msgdefs.full_definition_text(type_name)
    assert text is ros_msgdefs.full_definition_text(type_name)  # cached
    pkg, name = ros_msgdefs._split(type_name)
    assert text.startswith(ros_msgdefs.definition_text(type_name))
    # Every dependency once, rosbag2 delimiter, names without /msg/.
    headers = [ln for ln in text.split('\n') if ln.startswith('MSG: ')]
    assert len(headers) == len(set(headers))
    assert all('/msg/' not in h for h in headers)
    assert text.count('\n' + '=' * 80 + '\nMSG: ') == len(headers)
    if type_name == 'visualization_msgs/msg/MarkerArray':
        assert 'MSG: visualization_msgs/Marker' in headers[0]
        assert 'MSG: std_msgs/Header' in text and 'MSG: builtin_interfaces/Time' in text
    # Embedded source + one newline == the .msg text for these types.
    raw = ros_msgdefs.embedded_sources(type_name)[type_name][1]
    assert ros_msgdefs.definition_text(type_name) == raw + '\n'
    # Byte-identical to what rosbag2 builds from the .msg files, where the wheels ship them.
    share = Path(ros_msgdefs._installed_msg_file(pkg, name) or '/nonexistent').parent.parent.parent
    if (share / pkg / 'msg' / f'{name}.msg').is_file():
        assert text == _reference_full_text(type_name, share)
    # The RIHS01 hash from the typesupport equals rosbags' independent computation.
    assert ros_msgdefs.type_hash(type_name) == TYPESTORE.hash_rihs01(type_name)


def test_definition_parses_in_rosbags():
    from rosbags.typesys import get_types_from_msg
    for ty in TYPES.values():
        types = get_types_from_msg(ros_msgdefs.full_definition_text(ty), ty)
        assert ty in types
        assert [f[0] for f in types[ty][1]] == [f[0] for f in TYPESTORE.fielddefs[ty][1]]


# --- QoS ------------------------------------------------------------------------------------
def test_qos_yaml_layout():
    text = qos_to_yaml(QosDescription())
    assert text == (
        '- history: keep_last\n  depth: 10\n  reliability: reliable\n  durability: volatile\n'
        '  deadline:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  liveliness: automatic\n'
        '  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n'
        '  avoid_ros_namespace_conventions: false')
    two = [QosDescription(history=3, depth=0, reliability=2, durability=1, lifespan_ns=10**10),
           QosDescription(history='keep_all')]
    parsed = yaml.safe_load(qos_to_yaml(two))
    assert [set(p) for p in parsed] == [QOS_KEYS, QOS_KEYS]
    assert parsed[0]['history'] == 'unknown' and parsed[0]['reliability'] == 'best_effort'
    assert parsed[0]['durability'] == 'transient_local'
    assert parsed[0]['lifespan'] == {'sec': 10, 'nsec': 0}
    assert qos_from_yaml(qos_to_yaml(two)) == two
    assert qos_to_yaml([]) == '[]' and qos_from_yaml('[]') == []
    with pytest.raises(KeyError):
        QosDescription.from_dict({'history': 'keep_last'})


# --- writing / reading ----------------------------------------------------------------------
def test_bagreader_roundtrip(written):
    folder, expected = written
    r = BagReader(folder)
    assert r.topics() == TYPES
    assert r.counts() == {t: N for t in TYPES}
    got = list(r.messages())
    assert got == sorted(expected, key=lambda m: m[3])
    assert [m.log_time_ns for m in got] == sorted(m.log_time_ns for m in got)
    js = [m for m in got if m.topic == '/joint_states']
    assert deserialize_message(js[5].data, JointState).position[1] == pytest.approx(1.0)
    assert len(list(r.messages(['/cmd']))) == N


def test_mcap_structure(written):
    folder, _ = written
    files = sorted(folder.glob('*.mcap'))
    assert [f.name for f in files] == ['run1_0.mcap']
    with open(files[0], 'rb') as fh:
        reader = make_reader(fh)
        header = reader.get_header()
        assert header.profile == 'ros2'
        assert 'iasbrr' in header.library
        s = reader.get_summary()
        assert s is not None and s.statistics is not None
        assert s.statistics.message_count == N * len(TYPES)
        assert s.statistics.channel_count == len(TYPES)
        assert s.statistics.message_start_time == T0
        assert len(s.chunk_indexes) > 5 and s.statistics.chunk_count == len(s.chunk_indexes)
        assert all(ci.compression == 'zstd' and ci.message_index_offsets for ci in s.chunk_indexes)
        assert {s.channels[c].topic: n for c, n in s.statistics.channel_message_counts.items()} \
            == {t: N for t in TYPES}
        for ch in s.channels.values():
            schema = s.schemas[ch.schema_id]
            assert ch.message_encoding == 'cdr'
            assert schema.encoding == 'ros2msg'
            assert schema.name == TYPES[ch.topic]
            assert schema.data.decode() == ros_msgdefs.full_definition_text(schema.name)
            assert set(ch.metadata) == {'offered_qos_profiles', 'topic_type_hash'}
            assert ch.metadata['topic_type_hash'] == ros_msgdefs.type_hash(schema.name)
            profiles = yaml.safe_load(ch.metadata['offered_qos_profiles'])
            assert isinstance(profiles, list) and len(profiles) == 1
            assert set(profiles[0]) == QOS_KEYS
            assert profiles[0] == offered(ch.topic).to_dict()
            assert isinstance(profiles[0]['history'], str)
        metas = list(reader.iter_metadata())
        assert [m.name for m in metas] == ['rosbag2']
        inner = yaml.safe_load(metas[0].metadata['serialized_metadata'])
        assert set(inner) == META_KEYS and inner['message_count'] == N * len(TYPES)
    # Schemas/channels are repeated in the summary and also precede messages in the data section.
    with open(files[0], 'rb') as fh:
        kinds = [type(rec).__name__ for rec in StreamReader(fh).records]
    assert kinds.index('Schema') < kinds.index('Message')
    assert kinds.count('Channel') == 2 * len(TYPES)
    assert 'MessageIndex' in kinds and 'ChunkIndex' in kinds and 'SummaryOffset' in kinds


def test_metadata_yaml(written):
    folder, expected = written
    meta = read_metadata(folder)
    assert set(meta) == META_KEYS
    assert meta['version'] == 9 and meta['storage_identifier'] == 'mcap'
    assert meta['ros_distro'] == 'jazzy'
    assert meta['compression_format'] == '' and meta['compression_mode'] == ''
    assert meta['relative_file_paths'] == ['run1_0.mcap']
    assert meta['message_count'] == N * len(TYPES)
    assert meta['starting_time'] == {'nanoseconds_since_epoch': T0}
    assert meta['duration'] == {'nanoseconds': expected[-1][3] - T0}
    assert meta['files'] == [{'path': 'run1_0.mcap', 'starting_time': meta['starting_time'],
                              'duration': meta['duration'], 'message_count': N * len(TYPES)}]
    r = BagReader(folder)
    by_topic = {t['topic_metadata']['name']: t for t in meta['topics_with_message_count']}
    assert set(by_topic) == set(TYPES)
    for topic, entry in by_topic.items():
        tm = entry['topic_metadata']
        assert entry['message_count'] == N
        assert tm['type'] == TYPES[topic] and tm['serialization_format'] == 'cdr'
        assert tm['type_description_hash'] == ros_msgdefs.type_hash(TYPES[topic])
        # v9: a sequence, the same profiles as the channel metadata string.
        assert tm['offered_qos_profiles'] == yaml.safe_load(
            r.channel_metadata(topic)['offered_qos_profiles'])


def _rosbags_decode_all(folder: Path, typestore=TYPESTORE):
    out = {}
    kwargs = {'default_typestore': typestore} if typestore is not None else {}
    with AnyReader([folder], **kwargs) as reader:
        for con, ts, raw in reader.messages():
            msg = reader.deserialize(raw, con.msgtype)
            assert msg.__msgtype__ == con.msgtype, (con.topic, msg.__msgtype__)
            out.setdefault(con.topic, []).append((ts, msg))
    return out


def test_rosbags_reads(written):
    folder, _ = written
    # rosbags' rosbag2 Reader accepts metadata.yaml (QoS, digests, counts).
    with Rosbag2Reader(folder) as r:
        assert r.message_count == N * len(TYPES)
        assert r.ros_distro == 'jazzy'
        assert {c.topic: c.msgcount for c in r.connections} == {t: N for t in TYPES}
        assert {c.topic: c.digest for c in r.connections} == {
            t: ros_msgdefs.type_hash(ty) for t, ty in TYPES.items()}
        for c in r.connections:
            assert c.ext.serialization_format == 'cdr'
            assert len(c.ext.offered_qos_profiles) == 1
        assert sum(1 for _ in r.messages()) == N * len(TYPES)
    # AnyReader decodes every message, with the Jazzy typestore and with the bag's own schemas.
    for store in (TYPESTORE, None):
        msgs = _rosbags_decode_all(folder, store)
        assert {t: len(v) for t, v in msgs.items()} == {t: N for t in TYPES}
        js = msgs['/joint_states'][7][1]
        assert list(js.name) == ['wheel_a', 'wheel_b', 'wheel_c']
        assert js.position[2] == pytest.approx(2.1)
        mk = msgs['/markers'][3][1].markers[2]
        assert mk.id == 32 and mk.text == 'robot 2 step 3' and len(mk.points) == 20
        assert msgs['/clock'][9][1].clock.sec == 1009


def test_threaded_writes(tmp_path):
    w = BagWriter(tmp_path / 'thr', chunk_size=2048)
    ty = 'std_msgs/msg/Float64MultiArray'
    cids = [w.add_topic(f'/t{k}', ty, ros_msgdefs.full_definition_text(ty), QosDescription())
            for k in range(4)]
    assert w.add_topic('/t0', ty, '', None) == cids[0]  # re-adding returns the same channel

    def work(k):
        for i in range(300):
            msg = Float64MultiArray(data=[float(k), float(i)])
            w.write(cids[k], cdr(msg), T0 + i * 1000 + k, 0)
    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert w.counts == {f'/t{k}': 300 for k in range(4)}
    w.close()
    r = BagReader(tmp_path / 'thr')
    assert r.counts() == {f'/t{k}': 300 for k in range(4)}
    for k in range(4):
        vals = [deserialize_message(m.data, Float64MultiArray).data[1]
                for m in r.messages([f'/t{k}'])]
        assert vals == [float(i) for i in range(300)]


def test_refuses_existing_nonempty(tmp_path, written):
    with pytest.raises(FileExistsError):
        BagWriter(written[0])
    (tmp_path / 'file').write_text('x')
    with pytest.raises(OSError):
        BagWriter(tmp_path / 'file' / 'bag')


# --- recovery -------------------------------------------------------------------------------
def _complete_chunk_counts(mcap_path: Path, cut: int) -> dict[str, int]:
    """Messages per topic in the chunks lying wholly within the first `cut` bytes."""
    data = mcap_path.read_bytes()
    with open(mcap_path, 'rb') as fh:
        s = make_reader(fh).get_summary()
    counts: dict[str, int] = {}
    for ci in s.chunk_indexes:
        if ci.chunk_start_offset + ci.chunk_length > cut:
            continue
        blob = data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length]
        try:
            for rec in StreamReader(io.BytesIO(blob), skip_magic=True).records:
                if type(rec).__name__ == 'Message':
                    t = s.channels[rec.channel_id].topic
                    counts[t] = counts.get(t, 0) + 1
        except EndOfFile:  # the blob holds just the chunk, no footer
            pass
    return counts


def _complete_chunk_counts_unindexed(path: Path) -> dict[str, int]:
    """Messages per topic in the whole chunks of an unfinalised file (independent scan)."""
    counts: dict[str, int] = {}
    channels = {}
    try:
        for rec in StreamReader(io.BytesIO(path.read_bytes()), emit_chunks=True).records:
            name = type(rec).__name__
            if name == 'Chunk':
                from mcap.stream_reader import breakup_chunk
                for sub in breakup_chunk(rec, validate_crc=True):
                    if type(sub).__name__ == 'Channel':
                        channels[sub.id] = sub.topic
                    elif type(sub).__name__ == 'Message':
                        t = channels[sub.channel_id]
                        counts[t] = counts.get(t, 0) + 1
    except EndOfFile:
        pass
    return counts


def _check_recovered(dst: Path, expected, counts):
    r = BagReader(dst)  # has a summary: finalised
    assert r.counts() == {t: n for t, n in counts.items()}
    meta = read_metadata(dst)
    assert {e['topic_metadata']['name']: e['message_count']
            for e in meta['topics_with_message_count']} == counts
    got = list(r.messages())
    for topic, n in counts.items():  # each topic: exactly the first n messages written
        want = [m for m in expected if m[0] == topic][:n]
        assert [m for m in got if m.topic == topic] == want
    # Channel metadata survives verbatim.
    for topic in counts:
        md = r.channel_metadata(topic)
        assert yaml.safe_load(md['offered_qos_profiles']) == [offered(topic).to_dict()]
        assert md['topic_type_hash'] == ros_msgdefs.type_hash(TYPES[topic])
    if counts:
        with Rosbag2Reader(dst) as rr:
            assert rr.message_count == sum(counts.values())
        decoded = _rosbags_decode_all(dst)
        assert {t: len(v) for t, v in decoded.items()} == {t: n for t, n in counts.items() if n}


@pytest.mark.parametrize('where', ['header', 'p25', 'p50', 'p90', 'minus10', 'whole'])
def test_recover_truncated(written, tmp_path, where):
    folder, expected = written
    src = folder / 'run1_0.mcap'
    size = src.stat().st_size
    cut = {'header': 30, 'p25': size // 4, 'p50': size // 2, 'p90': size * 9 // 10,
           'minus10': size - 10, 'whole': size}[where]
    trunc = tmp_path / 'cut.mcap'
    trunc.write_bytes(src.read_bytes()[:cut])
    info = {}
    counts = recover(trunc, tmp_path / 'rec', info=info)
    want = _complete_chunk_counts(src, cut)
    assert {t: n for t, n in counts.items() if n} == want
    if where in ('p50', 'p90', 'minus10', 'whole'):
        assert sum(want.values()) >= N * len(TYPES) // 3
    if where in ('minus10', 'whole'):
        assert counts == {t: N for t in TYPES}
        assert info['files'][0]['complete']
    if where == 'header':
        assert counts == {} and not info['files'][0]['complete']
    _check_recovered(tmp_path / 'rec', expected, {t: n for t, n in counts.items()})


def test_recover_corrupt_chunk(written, tmp_path):
    """A flipped byte inside a chunk: stop there (CRC), keep everything before it."""
    folder, expected = written
    src = folder / 'run1_0.mcap'
    with open(src, 'rb') as fh:
        s = make_reader(fh).get_summary()
    ci = s.chunk_indexes[len(s.chunk_indexes) // 2]
    data = bytearray(src.read_bytes())
    data[ci.chunk_start_offset + ci.chunk_length - 5] ^= 0xFF
    bad = tmp_path / 'bad.mcap'
    bad.write_bytes(bytes(data))
    counts = recover(bad, tmp_path / 'rec')
    want = _complete_chunk_counts(src, ci.chunk_start_offset)
    assert {t: n for t, n in counts.items() if n} == want
    _check_recovered(tmp_path / 'rec', expected, counts)


def test_recover_unfinalised(tmp_path):
    """Writer never closed (process died): copy the file as it is on disk and recover it."""
    w, expected = write_bag(tmp_path / 'live', close=False)
    try:
        extra = cdr(make_msg('/cmd', N))  # small: stays in the chunk being built
        log = expected[-1][3] + 1_000_000
        w.write(w.channel_id('/cmd'), extra, log, log)
        expected.append(('/cmd', TYPES['/cmd'], extra, log, log))
        snap = tmp_path / 'snap.mcap'
        shutil.copy(w.path, snap)
        assert not (tmp_path / 'live' / 'metadata.yaml').exists()
        with pytest.raises(ValueError):
            BagReader(snap)  # no summary
        counts = recover(snap, tmp_path / 'rec1')
        total = sum(counts.values())
        assert 0 < total < N * len(TYPES) + 1   # the chunk being built was never written
        assert total == sum(_complete_chunk_counts_unindexed(snap).values())
        _check_recovered(tmp_path / 'rec1', expected, counts)
        w.flush()                            # what the recorder does every flush_period
        counts = recover(tmp_path / 'live', tmp_path / 'rec2')  # a bag dir without metadata.yaml
        assert counts == {**{t: N for t in TYPES}, '/cmd': N + 1}
        _check_recovered(tmp_path / 'rec2', expected, counts)
    finally:
        w.close()


def test_disk_full(tmp_path, monkeypatch):
    """ENOSPC mid-run: BagWriteError, file cut back to the last whole record, recoverable."""
    w = BagWriter(tmp_path / 'full', chunk_size=4096)
    ty = 'sensor_msgs/msg/JointState'
    cid = w.add_topic('/joint_states', ty, ros_msgdefs.full_definition_text(ty), QosDescription())
    limit = 20_000
    real = bagmod._os_write

    def limited(fd, buf):
        if fd == w._sink.fd and w._sink.pos + len(buf) > limit:
            room = max(0, limit - w._sink.pos)
            if room:
                return real(fd, bytes(buf[:room]))  # partial write, then the disk is full
            raise OSError(errno.ENOSPC, 'No space left on device')
        return real(fd, buf)
    monkeypatch.setattr(bagmod, '_os_write', limited)
    written_ok = 0
    with pytest.raises(BagWriteError) as exc_info:
        for i in range(100000):
            w.write(cid, cdr(make_msg('/joint_states', i)), T0 + i, T0 + i)
            written_ok += 1
    assert exc_info.value.errno == errno.ENOSPC
    with pytest.raises(BagWriteError):
        w.write(cid, b'x', 0, 0)
    w.close()  # does not raise again, leaves no metadata.yaml
    assert not (tmp_path / 'full' / 'metadata.yaml').exists()
    size = w.path.stat().st_size
    assert size <= limit
    monkeypatch.setattr(bagmod, '_os_write', real)
    info = {}
    counts = recover(tmp_path / 'full', tmp_path / 'rec', info=info)
    assert info['files'][0]['stopped_at'] == size  # ended exactly on a record boundary
    assert 0 < counts['/joint_states'] <= written_ok + 1  # the failing one may be in a whole chunk
    r = BagReader(tmp_path / 'rec')
    vals = [deserialize_message(m.data, JointState).header.stamp.sec for m in r.messages()]
    assert vals == [1000 + i for i in range(counts['/joint_states'])]
