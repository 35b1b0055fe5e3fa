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
rosbag2-compatible MCAP bags, written and read without ROS (no rclpy, no *_msgs).

A bag is a DIRECTORY, as ``ros2 bag record`` makes it::

    <folder>/<folder name>_0.mcap
    <folder>/metadata.yaml          (written on close)

What is written (matching ros2/rosbag2 branch jazzy: rosbag2_storage_mcap
mcap_storage.cpp, rosbag2_storage yaml.hpp / qos.cpp, and
/work/shared/research/mcap-rosbag2.md):

* MCAP header profile ``ros2``; library string naming this project.
* One schema per type: name ``pkg/msg/Type``, encoding ``ros2msg``, data = the
  full definition text as rosbag2 builds it (see iasbrr_recording.ros_msgdefs,
  which produces it; this module takes it as a string).
* One channel per topic: message encoding ``cdr``, metadata
  ``offered_qos_profiles`` (YAML string in Jazzy's metadata-version-9 layout,
  string enums such as ``keep_last``, all keys, emitted like yaml-cpp's
  ``YAML::Dump``) and ``topic_type_hash`` (RIHS01_..., may be empty).
* Chunked, zstd-compressed chunks with CRCs, message indexes, and a summary
  with the schemas and channels repeated, Statistics, chunk indexes and summary
  offsets (mcap.writer.Writer; mcap_ros2's writer cannot set channel metadata).
* On close, a ``rosbag2`` metadata record (``serialized_metadata``, like
  rosbag2's update_metadata) and ``metadata.yaml`` with every key of metadata
  version 9. As in rosbag2 Jazzy, version 9 stores ``offered_qos_profiles`` in
  metadata.yaml as a YAML *sequence* of mappings (rosbag2's v9 decoder throws
  on a string there); it holds exactly the profiles of the channel's YAML
  string (``yaml.safe_load(channel string) == metadata list``), which is what
  rosbags compares. Compression fields are empty: MCAP chunk compression is
  internal to the storage file (rosbag2 file/message compression is not used).

Timestamps (all int nanoseconds)
--------------------------------
* ``log_time`` = when the recorder received the message, on the recorder's
  clock. The recorder node (iasbrr_recording.recorder_node) runs with
  ``use_sim_time`` like every node of this project, so log_time is the SIM
  time of reception (this is what ``ros2 bag play`` paces by and what
  ``ros2 bag info`` reports as duration). Without use_sim_time it is the
  system time of reception.
* ``publish_time`` = the system (wall) time at which the recorder took the
  sample: the DDS source timestamp rosbag2 writes as send_timestamp, plus the
  delivery latency (tens of microseconds on one host; more while the recorder
  works off a backlog). The recorder's executor (rclpy's EventsExecutor)
  cannot hand it the DDS message info in these wheels. It is on a different
  clock than log_time when sim time is used.
* Before the first /clock message a sim-time clock reads 0. rosbag2's
  ``--use-sim-time`` does not subscribe at all until /clock has started; we
  subscribe immediately (so reliable/transient-local data is not missed) but
  hold every message received while the clock is still unset in memory and
  write it as soon as the first /clock arrives, stamped with that first clock
  value (so log_time never goes backwards and never is 0). If the recorder
  shuts down without ever seeing /clock, the held messages are written with
  log_time 0 (a warning is logged). See recorder_node for details.
* ``sequence`` is 0, as rosbag2 writes it.

Recovery
--------
``recover(src, dst)`` reads an unfinalised or truncated MCAP (e.g. the
recorder was SIGKILLed: no summary, last chunk partial) front to back with the
mcap library's non-seeking StreamReader over a strict stream (a short read is
end-of-file), validating chunk CRCs, stops at the first truncated or corrupt
record and writes a new, fully indexed bag with everything that was complete.
Command line: ``scripts/bag_recover.py SRC DST``.
"""

from __future__ import annotations

import dataclasses
import errno
import heapq
import json
import os
import re
import threading
from collections.abc import Iterable, Iterator, Mapping, Sequence
from importlib.metadata import PackageNotFoundError, version as _pkg_version
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, IndexType, Writer

__all__ = [
    'QosDescription', 'BagWriter', 'BagReader', 'BagMessage', 'BagWriteError', 'recover',
    'qos_to_yaml', 'qos_from_yaml', 'INFINITE_NS', 'METADATA_VERSION', 'ROS_DISTRO',
    'DEFAULT_CHUNK_SIZE', 'dump_metadata_yaml', 'read_metadata', 'HISTORY_POLICIES',
    'RELIABILITY_POLICIES', 'DURABILITY_POLICIES', 'LIVELINESS_POLICIES',
]

METADATA_VERSION = 9
ROS_DISTRO = 'jazzy'
STORAGE_IDENTIFIER = 'mcap'
SERIALIZATION_FORMAT = 'cdr'
SCHEMA_ENCODING = 'ros2msg'
PROFILE = 'ros2'
DEFAULT_CHUNK_SIZE = 768 * 1024  # the mcap C++ writer default rosbag2 uses
INFINITE_NS = 2**63 - 1          # RMW_DURATION_INFINITE ({sec: 9223372036, nsec: 854775807})


def _library() -> str:
    try:
        v = _pkg_version('mcap')
    except PackageNotFoundError:  # pragma: no cover
        v = 'unknown'
    return f'iasbrr_recording.bag (IASBRR ball-riding robot formation sim; python mcap {v})'


# ---------------------------------------------------------------------------------------------
# QoS
# ---------------------------------------------------------------------------------------------
# The QoS policy names of rosbag2's metadata, each at the index of its rmw enum value (rclpy's
# policy enums have the same values).
HISTORY_POLICIES = ('system_default', 'keep_last', 'keep_all', 'unknown')
RELIABILITY_POLICIES = ('system_default', 'reliable', 'best_effort', 'unknown',
                        'best_available')
DURABILITY_POLICIES = ('system_default', 'transient_local', 'volatile', 'unknown',
                       'best_available')
LIVELINESS_POLICIES = ('system_default', 'automatic', 'manual_by_node', 'manual_by_topic',
                       'unknown', 'best_available')  # manual_by_node (2): deprecated


def _policy(value: Any, names: tuple[str, ...], what: str) -> str:
    """Normalise a policy given as rmw int, enum-like object or string to Jazzy's string."""
    if isinstance(value, bool):
        raise ValueError(f'bad {what} policy {value!r}')
    if isinstance(value, int):
        if 0 <= value < len(names):
            return names[value]
        raise ValueError(f'bad {what} policy {value!r}')
    name = getattr(value, 'name', value)
    s = str(name).lower()
    if s not in names:
        raise ValueError(f'bad {what} policy {value!r}')
    return s


def _duration_ns(value: Any) -> int:
    if isinstance(value, Mapping):
        return int(value['sec']) * 1_000_000_000 + int(value['nsec'])
    if hasattr(value, 'nanoseconds'):
        return int(value.nanoseconds)
    return int(value)


@dataclasses.dataclass(frozen=True)
class QosDescription:
    """One offered QoS profile, ROS-free (strings as in rosbag2 Jazzy's YAML, durations in ns)."""

    history: str = 'keep_last'
    depth: int = 10
    reliability: str = 'reliable'
    durability: str = 'volatile'
    deadline_ns: int = INFINITE_NS
    lifespan_ns: int = INFINITE_NS
    liveliness: str = 'automatic'
    liveliness_lease_duration_ns: int = INFINITE_NS
    avoid_ros_namespace_conventions: bool = False

    def __post_init__(self):
        object.__setattr__(self, 'history', _policy(self.history, HISTORY_POLICIES, 'history'))
        object.__setattr__(self, 'reliability',
                           _policy(self.reliability, RELIABILITY_POLICIES, 'reliability'))
        object.__setattr__(self, 'durability',
                           _policy(self.durability, DURABILITY_POLICIES, 'durability'))
        object.__setattr__(self, 'liveliness',
                           _policy(self.liveliness, LIVELINESS_POLICIES, 'liveliness'))
        for f in ('deadline_ns', 'lifespan_ns', 'liveliness_lease_duration_ns'):
            object.__setattr__(self, f, _duration_ns(getattr(self, f)))
        object.__setattr__(self, 'depth', int(self.depth))
        object.__setattr__(self, 'avoid_ros_namespace_conventions',
                           bool(self.avoid_ros_namespace_conventions))

    @staticmethod
    def _time(ns: int) -> dict[str, int]:
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    def to_dict(self) -> dict[str, Any]:
        """Return the mapping rosbag2 Jazzy writes (key order as rosbag2_storage qos.cpp)."""
        return {
            'history': self.history,
            'depth': self.depth,
            'reliability': self.reliability,
            'durability': self.durability,
            'deadline': self._time(self.deadline_ns),
            'lifespan': self._time(self.lifespan_ns),
            'liveliness': self.liveliness,
            'liveliness_lease_duration': self._time(self.liveliness_lease_duration_ns),
            'avoid_ros_namespace_conventions': self.avoid_ros_namespace_conventions,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> QosDescription:
        """From a rosbag2 mapping (v9 strings or v8 ints); every key is required, as in rosbag2."""
        return cls(
            history=d['history'], depth=d['depth'], reliability=d['reliability'],
            durability=d['durability'], deadline_ns=_duration_ns(d['deadline']),
            lifespan_ns=_duration_ns(d['lifespan']), liveliness=d['liveliness'],
            liveliness_lease_duration_ns=_duration_ns(d['liveliness_lease_duration']),
            avoid_ros_namespace_conventions=d['avoid_ros_namespace_conventions'])

    @classmethod
    def from_profile(cls, profile: Any) -> QosDescription:
        """From any object with rclpy QoSProfile's attributes (duck-typed; no rclpy import)."""
        return cls(
            history=profile.history, depth=profile.depth, reliability=profile.reliability,
            durability=profile.durability, deadline_ns=_duration_ns(profile.deadline),
            lifespan_ns=_duration_ns(profile.lifespan), liveliness=profile.liveliness,
            liveliness_lease_duration_ns=_duration_ns(profile.liveliness_lease_duration),
            avoid_ros_namespace_conventions=profile.avoid_ros_namespace_conventions)


QosLike = QosDescription | Mapping[str, Any]


def _as_qos_list(qos: QosLike | Sequence[QosLike] | None) -> list[QosDescription]:
    if qos is None:
        return []
    if isinstance(qos, (QosDescription, Mapping)):
        qos = [qos]
    return [q if isinstance(q, QosDescription) else QosDescription.from_dict(q) for q in qos]


# --- YAML emitted the way yaml-cpp's YAML::Dump lays out rosbag2's nodes ---------------------
_PLAIN_RE = re.compile(r'^[A-Za-z0-9_./][A-Za-z0-9_./:\-]*$')
_YAML_SPECIAL = re.compile(
    r'^(?:~|null|Null|NULL|true|True|TRUE|false|False|FALSE|y|Y|yes|Yes|YES|n|N|no|No|NO|on|On|ON'
    r'|off|Off|OFF|[-+]?(?:\.[0-9]+|[0-9][0-9_]*(?:\.[0-9_]*)?)(?:[eE][-+]?[0-9]+)?'
    r'|0x[0-9a-fA-F]+|0o[0-7]+|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$')


def _scalar(v: Any) -> str:
    if v is None:
        return '~'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, int):
        return str(v)
    s = str(v)
    if s and _PLAIN_RE.match(s) and not _YAML_SPECIAL.match(s):
        return s
    return json.dumps(s, ensure_ascii=False)  # JSON escapes are valid YAML double-quoted


def _emit(node: Any, indent: int, out: list[str]) -> None:
    """Block-style emitter: node is a dict or a list; writes complete lines."""
    pad = ' ' * indent
    if isinstance(node, Mapping):
        for k, v in node.items():
            if isinstance(v, Mapping) and v:
                out.append(f'{pad}{_scalar(k)}:')
                _emit(v, indent + 2, out)
            elif isinstance(v, (list, tuple)) and v:
                out.append(f'{pad}{_scalar(k)}:')
                _emit(v, indent + 2, out)
            elif isinstance(v, Mapping):
                out.append(f'{pad}{_scalar(k)}: {{}}')
            elif isinstance(v, (list, tuple)):
                out.append(f'{pad}{_scalar(k)}: []')
            else:
                out.append(f'{pad}{_scalar(k)}: {_scalar(v)}')
    else:
        for item in node:
            if isinstance(item, (Mapping, list, tuple)) and item:
                sub: list[str] = []
                _emit(item, indent + 2, sub)
                first = sub[0][indent + 2:]
                out.append(f'{pad}- {first}')
                out.extend(sub[1:])
            elif isinstance(item, Mapping):
                out.append(f'{pad}- {{}}')
            elif isinstance(item, (list, tuple)):
                out.append(f'{pad}- []')
            else:
                out.append(f'{pad}- {_scalar(item)}')


def qos_to_yaml(qos: QosLike | Sequence[QosLike] | None) -> str:
    """
    Return the ``offered_qos_profiles`` channel-metadata string.

    As rosbag2's serialize_rclcpp_qos_vector writes it.
    """
    profiles = [q.to_dict() for q in _as_qos_list(qos)]
    if not profiles:
        return '[]'
    out: list[str] = []
    _emit(profiles, 0, out)
    return '\n'.join(out)


def qos_from_yaml(text: str) -> list[QosDescription]:
    """Parse an ``offered_qos_profiles`` string (v9 strings or v8 ints)."""
    if not text or not text.strip():
        return []
    data = yaml.safe_load(text)
    if not data:
        return []
    if not isinstance(data, list):
        raise ValueError('offered_qos_profiles is not a YAML sequence')
    return [QosDescription.from_dict(d) for d in data]


# ---------------------------------------------------------------------------------------------
# metadata.yaml
# ---------------------------------------------------------------------------------------------
def _bag_metadata(topics: list[dict[str, Any]], files: list[dict[str, Any]],
                  custom_data: Mapping[str, str] | None) -> dict[str, Any]:
    """
    Return the BagMetadata node (rosbag2_storage yaml.hpp, version 9).

    All keys, in rosbag2's order.
    """
    total = sum(f['message_count'] for f in files)
    starts = [f['starting_time_ns'] for f in files if f['message_count']]
    ends = [f['starting_time_ns'] + f['duration_ns'] for f in files if f['message_count']]
    start = min(starts) if starts else 0
    duration = (max(ends) - start) if ends else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'],
                'type': t['type'],
                'serialization_format': t.get('serialization_format', SERIALIZATION_FORMAT),
                'offered_qos_profiles': [q.to_dict() for q in t['qos']],
                'type_description_hash': t.get('type_hash') or '',
            }, 'message_count': t['message_count']}
            for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': [
            {'path': f['path'],
             'starting_time': {'nanoseconds_since_epoch': f['starting_time_ns']},
             'duration': {'nanoseconds': f['duration_ns']},
             'message_count': f['message_count']}
            for f in files],
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ROS_DISTRO,
    }


def dump_metadata_yaml(node: Mapping[str, Any], *, wrap: bool = True) -> str:
    """YAML text of a BagMetadata node; wrap=True adds ``rosbag2_bagfile_information:``."""
    out: list[str] = []
    _emit({'rosbag2_bagfile_information': node} if wrap else node, 0, out)
    return '\n'.join(out) + '\n'


def read_metadata(folder: str | os.PathLike) -> dict[str, Any]:
    """Return the ``rosbag2_bagfile_information`` mapping of a bag directory's metadata.yaml."""
    data = yaml.safe_load((Path(folder) / 'metadata.yaml').read_text())
    return data['rosbag2_bagfile_information']


# ---------------------------------------------------------------------------------------------
# Writer
# ---------------------------------------------------------------------------------------------
class BagWriteError(OSError):
    """Writing the bag failed (e.g. ENOSPC); the file was cut back to the last whole record."""


class _RawSink:
    """
    Unbuffered, position-tracking output for mcap.writer.Writer.

    Every record group the mcap writer emits (a whole chunk plus its message
    indexes, the header, ...) goes straight to the OS, so a SIGKILL loses at
    most the chunk still being built. ``good`` is the offset after the last
    fully written buffer; on a failed write the file is cut back to it so it
    ends on a record boundary (readable by recover()).
    """

    def __init__(self, path: Path):
        self.fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self.pos = 0
        self.good = 0

    def write(self, data) -> int:
        view = memoryview(data).cast('B')
        n = len(view)
        done = 0
        try:
            while done < n:
                w = _os_write(self.fd, view[done:])
                if w <= 0:  # pragma: no cover
                    raise OSError(errno.EIO, 'short write')
                done += w
                self.pos += w
        except OSError:
            self.cut_back()
            raise
        self.good = self.pos
        return n

    def cut_back(self) -> None:
        try:
            os.ftruncate(self.fd, self.good)
            os.lseek(self.fd, self.good, os.SEEK_SET)
            self.pos = self.good
        except OSError:
            pass

    def tell(self) -> int:
        return self.pos

    def flush(self) -> None:
        pass

    def fsync(self) -> None:
        os.fsync(self.fd)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


_os_write = os.write  # indirection so tests can simulate a full disk


_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE, '': CompressionType.NONE, None: CompressionType.NONE}


class BagWriter:
    """
    Write a rosbag2 bag directory with one MCAP file. Thread-safe.

    >>> with BagWriter('out/bag') as w:                                    # doctest: +SKIP
    ...     cid = w.add_topic('/joint_states', 'sensor_msgs/msg/JointState', text, qos)
    ...     w.write(cid, cdr_bytes, log_time_ns, publish_time_ns)
    """

    def __init__(self, folder: str | os.PathLike, *, compression: str | None = 'zstd',
                 chunk_size: int = DEFAULT_CHUNK_SIZE,
                 custom_data: Mapping[str, str] | None = None, overwrite: bool = False):
        self.folder = Path(folder)
        if compression not in _COMPRESSION:
            raise ValueError(f'unknown compression {compression!r}')
        if self.folder.exists():
            if not self.folder.is_dir():
                raise FileExistsError(errno.EEXIST, 'bag path exists and is not a directory',
                                      str(self.folder))
            if any(self.folder.iterdir()) and not overwrite:
                raise FileExistsError(errno.EEXIST, 'bag directory exists and is not empty',
                                      str(self.folder))
        self.folder.mkdir(parents=True, exist_ok=True)
        self.custom_data = dict(custom_data or {})
        self.file_name = f'{self.folder.name}_0.mcap'
        self.path = self.folder / self.file_name
        self._lock = threading.RLock()
        self._sink = _RawSink(self.path)
        self._writer = Writer(
            self._sink, chunk_size=chunk_size, compression=_COMPRESSION[compression],
            index_types=IndexType.ALL, repeat_channels=True, repeat_schemas=True,
            use_chunking=True, use_statistics=True, use_summary_offsets=True, enable_crcs=True)
        self._schemas: dict[str, int] = {}       # type name -> schema id
        self._channels: dict[str, int] = {}      # topic -> channel id
        self._topics: dict[int, dict[str, Any]] = {}  # channel id -> topic info
        self._start: int | None = None
        self._end: int | None = None
        self._total = 0
        self.closed = False
        self.failed: BaseException | None = None
        try:
            self._writer.start(profile=PROFILE, library=_library())
        except BaseException:
            self._sink.close()
            raise

    # -- topics ---------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, definition_text: str,
                  qos: QosLike | Sequence[QosLike] | str | None = None,
                  type_hash: str | None = None) -> int:
        """
        Register a topic; returns its channel id (the existing one if already added).

        ``qos``: the publishers' offered profile(s) (QosDescription or rosbag2
        mapping, or a list of them), or an already serialised
        ``offered_qos_profiles`` string which is stored verbatim.
        """
        if isinstance(qos, str):
            qos_text = qos
            qos_list = qos_from_yaml(qos)
        else:
            qos_list = _as_qos_list(qos)
            qos_text = qos_to_yaml(qos_list)
        with self._lock:
            self._check_open()
            if name in self._channels:
                return self._channels[name]
            try:
                if type_name not in self._schemas:
                    self._schemas[type_name] = self._writer.register_schema(
                        name=type_name, encoding=SCHEMA_ENCODING,
                        data=definition_text.encode('utf-8'))
                cid = self._writer.register_channel(
                    topic=name, message_encoding=SERIALIZATION_FORMAT,
                    schema_id=self._schemas[type_name],
                    metadata={'offered_qos_profiles': qos_text,
                              'topic_type_hash': type_hash or ''})
            except OSError as exc:
                self._fail(exc)
            self._channels[name] = cid
            self._topics[cid] = {'name': name, 'type': type_name, 'qos': qos_list,
                                 'qos_text': qos_text, 'type_hash': type_hash or '',
                                 'message_count': 0}
            return cid

    def channel_id(self, topic: str) -> int | None:
        return self._channels.get(topic)

    # -- messages -------------------------------------------------------------------------
    def write(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int,
              sequence: int = 0) -> None:
        """Append one serialized (CDR) message. Raises BagWriteError if the disk write fails."""
        log_time_ns = int(log_time_ns)
        with self._lock:
            self._check_open()
            info = self._topics.get(channel_id)
            if info is None:
                raise KeyError(f'unknown channel id {channel_id}')
            try:
                self._writer.add_message(channel_id=channel_id, log_time=log_time_ns,
                                         data=bytes(data), publish_time=int(publish_time_ns),
                                         sequence=int(sequence))
            except OSError as exc:
                self._fail(exc)
            info['message_count'] += 1
            self._total += 1
            self._start = log_time_ns if self._start is None else min(self._start, log_time_ns)
            self._end = log_time_ns if self._end is None else max(self._end, log_time_ns)

    def flush(self) -> None:
        """Close the chunk being built and hand it to the OS (bounds what a SIGKILL loses)."""
        with self._lock:
            self._check_open()
            try:
                self._writer.flush()
            except OSError as exc:
                self._fail(exc)

    @property
    def counts(self) -> dict[str, int]:
        """Messages written so far, per topic."""
        with self._lock:
            return {t['name']: t['message_count'] for t in self._topics.values()}

    @property
    def message_count(self) -> int:
        return self._total

    # -- closing --------------------------------------------------------------------------
    def metadata(self) -> dict[str, Any]:
        """Return the BagMetadata node that close() writes (rosbag2 version 9)."""
        with self._lock:
            start = self._start if self._start is not None else 0
            dur = (self._end - start) if self._end is not None else 0
            files = [{'path': self.file_name, 'starting_time_ns': start, 'duration_ns': dur,
                      'message_count': self._total}]
            return _bag_metadata(list(self._topics.values()), files, self.custom_data)

    def close(self) -> None:
        """
        Finalise: rosbag2 metadata record, summary + footer, then metadata.yaml.

        After a failed write (write()/flush() raised BagWriteError) close() only
        closes the file: the MCAP stays cut back to its last whole record (no
        summary; recover() turns it into a valid bag) and no metadata.yaml is
        written. If finalising itself fails, BagWriteError is raised.
        """
        with self._lock:
            if self.closed:
                return
            self.closed = True
            if self.failed is not None:
                self._sink.close()
                return
            try:
                meta = self.metadata()
                self._writer.add_metadata(
                    'rosbag2', {'serialized_metadata': dump_metadata_yaml(meta, wrap=False)})
                self._writer.finish()
                self._sink.fsync()
            except OSError as exc:
                self.failed = exc
                self._sink.cut_back()
                self._sink.close()
                raise BagWriteError(exc.errno, f'finalising {self.path} failed: {exc.strerror}',
                                    str(self.path)) from exc
            self._sink.close()
            tmp = self.folder / 'metadata.yaml.tmp'
            tmp.write_text(dump_metadata_yaml(meta))
            os.replace(tmp, self.folder / 'metadata.yaml')

    def _check_open(self) -> None:
        if self.failed is not None:
            raise BagWriteError(getattr(self.failed, 'errno', None) or errno.EIO,
                                f'bag writer failed earlier: {self.failed}', str(self.path))
        if self.closed:
            raise ValueError('bag writer is closed')

    def _fail(self, exc: OSError):
        self.failed = exc
        self._sink.cut_back()
        raise BagWriteError(exc.errno, f'writing {self.path} failed: {exc.strerror or exc}',
                            str(self.path)) from exc

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # never leave an fd behind; does not finalise
        sink = getattr(self, '_sink', None)
        if sink is not None and sink.fd >= 0:
            try:
                sink.close()
            except OSError:  # pragma: no cover
                pass


# ---------------------------------------------------------------------------------------------
# Reader
# ---------------------------------------------------------------------------------------------
class BagMessage(NamedTuple):
    topic: str
    type_name: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def _mcap_files(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    meta = path / 'metadata.yaml'
    if meta.is_file():
        info = read_metadata(path)
        return [path / Path(p).name for p in info['relative_file_paths']]
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise FileNotFoundError(errno.ENOENT, 'no .mcap file in bag directory', str(path))
    return files


class BagReader:
    """Read a bag directory (or a single .mcap file) written by BagWriter or rosbag2."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.files = _mcap_files(self.path)
        self._summaries = []
        self.headers = []
        for f in self.files:
            with open(f, 'rb') as fh:
                r = make_reader(fh)
                self.headers.append(r.get_header())
                try:
                    s = r.get_summary()
                except Exception:  # noqa: BLE001 - no footer: garbage where it should be
                    s = None
                if s is None:
                    raise ValueError(f'{f}: MCAP has no summary (unfinalised?); '
                                     f'use scripts/bag_recover.py')
                self._summaries.append(s)

    @property
    def summaries(self):
        return list(self._summaries)

    def topics(self) -> dict[str, str]:
        """{topic: type name}."""
        out = {}
        for s in self._summaries:
            for ch in s.channels.values():
                out[ch.topic] = s.schemas[ch.schema_id].name if ch.schema_id else ''
        return out

    def channel_metadata(self, topic: str) -> dict[str, str]:
        for s in self._summaries:
            for ch in s.channels.values():
                if ch.topic == topic:
                    return dict(ch.metadata)
        raise KeyError(topic)

    def counts(self) -> dict[str, int]:
        """{topic: message count} from the summary statistics."""
        out: dict[str, int] = {}
        for s in self._summaries:
            for ch in s.channels.values():
                out.setdefault(ch.topic, 0)
            if s.statistics is not None:
                for cid, n in s.statistics.channel_message_counts.items():
                    out[s.channels[cid].topic] = out.get(s.channels[cid].topic, 0) + n
        return out

    def _iter_file(self, f: Path, topics) -> Iterator[BagMessage]:
        with open(f, 'rb') as fh:
            r = make_reader(fh)
            for schema, channel, msg in r.iter_messages(topics=topics, log_time_order=True):
                yield BagMessage(channel.topic, schema.name if schema else '', msg.data,
                                 msg.log_time, msg.publish_time)

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """(topic, type_name, data, log_time_ns, publish_time_ns) in log-time order."""
        topics = list(topics) if topics is not None else None
        iters = [self._iter_file(f, topics) for f in self.files]
        if len(iters) == 1:
            yield from iters[0]
        else:
            yield from heapq.merge(*iters, key=lambda m: m.log_time_ns)

    __iter__ = messages


# ---------------------------------------------------------------------------------------------
# Recovery
# ---------------------------------------------------------------------------------------------
class _StrictStream:
    """File wrapper whose short read() raises mcap's EndOfFile (mcap returns short data)."""

    def __init__(self, fh):
        self._fh = fh

    def read(self, n: int = -1) -> bytes:
        data = self._fh.read(n)
        if n is not None and n >= 0 and len(data) != n:
            raise EndOfFile()
        return data

    def tell(self) -> int:
        return self._fh.tell()


def _scan(f: Path, info: dict[str, Any]) -> Iterator[Schema | Channel | Message]:
    """Schemas, channels and messages of the data section, up to the first bad record."""
    size = f.stat().st_size
    with open(f, 'rb') as fh:
        reader = StreamReader(_StrictStream(fh), skip_magic=False, emit_chunks=False,
                              validate_crcs=True, record_size_limit=max(size, 1))
        try:
            for rec in reader.records:
                if isinstance(rec, (Schema, Channel, Message)):
                    yield rec
                elif isinstance(rec, (DataEnd, Footer)):
                    info['complete'] = True
                    break
                elif isinstance(rec, Chunk):  # pragma: no cover - emit_chunks=False
                    continue
        except Exception as exc:  # noqa: BLE001 - McapError/EndOfFile (short read),
            # CRCValidationError, zstd errors, struct/Unicode errors on garbage...
            info['complete'] = False
            info['reason'] = f'{type(exc).__name__}: {exc}' if str(exc) else type(exc).__name__
        info['stopped_at'] = fh.tell()
        info['file_size'] = size


def recover(src: str | os.PathLike, dst_folder: str | os.PathLike, *,
            compression: str | None = 'zstd', chunk_size: int = DEFAULT_CHUNK_SIZE,
            info: dict[str, Any] | None = None) -> dict[str, int]:
    """
    Rewrite the complete part of a (possibly truncated/unfinalised) bag as a new valid bag.

    ``src``: an .mcap file or a bag directory (its .mcap files, metadata.yaml optional).
    Returns {topic: messages recovered}. ``info`` (if given) receives per-file
    details: ``files: [{path, complete, stopped_at, file_size, reason}]``.
    """
    src = Path(src)
    files = [src] if src.is_file() else sorted(src.glob('*.mcap'))
    if not files:
        raise FileNotFoundError(errno.ENOENT, 'no .mcap file to recover', str(src))
    details = []
    with BagWriter(dst_folder, compression=compression, chunk_size=chunk_size,
                   custom_data={'recovered_from': str(src)}) as w:
        for f in files:
            finfo: dict[str, Any] = {'path': str(f)}
            schemas: dict[int, Schema] = {}
            chan_map: dict[int, int] = {}
            for rec in _scan(f, finfo):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    if rec.id in chan_map:
                        continue
                    schema = schemas.get(rec.schema_id)
                    if schema is None:
                        continue
                    if schema.encoding != SCHEMA_ENCODING or rec.message_encoding != 'cdr':
                        continue
                    chan_map[rec.id] = w.add_topic(
                        rec.topic, schema.name, schema.data.decode('utf-8'),
                        qos=rec.metadata.get('offered_qos_profiles', ''),
                        type_hash=rec.metadata.get('topic_type_hash') or None)
                elif isinstance(rec, Message):
                    cid = chan_map.get(rec.channel_id)
                    if cid is not None:
                        w.write(cid, rec.data, rec.log_time, rec.publish_time, rec.sequence)
            details.append(finfo)
        counts = w.counts
    if info is not None:
        info['files'] = details
        info['counts'] = counts
    return counts
