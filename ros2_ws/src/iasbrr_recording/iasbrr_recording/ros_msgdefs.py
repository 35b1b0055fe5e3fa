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

r"""
Message definition text and type hash for 'pkg/msg/Type', read from the typesupport.

ROS side of the bag layer (imports message packages, hence the ``ros_`` prefix;
see tests/test_core_is_ros_free.py). iasbrr_recording.bag itself stays ROS-free
and takes the text built here as a plain string.

Where the text comes from
-------------------------
Every Jazzy message typesupport embeds the REP-2011 type description sources:
``rosidl_message_type_support_t.get_type_description_sources_func`` returns a
``TypeSource`` sequence with the original ``.msg`` text of the type and of every
type it references (transitively). The Python message class holds the C
typesupport handle as a PyCapsule (``Msg._TYPE_SUPPORT``, filled by
``type(Msg).__import_type_support__()``); the struct is read with ctypes. The
same struct gives ``get_type_hash_func`` (the RIHS01 hash rosbag2 stores as
``topic_type_hash`` / ``type_description_hash``).

The embedded copy is ``'\n'.join(file_text.splitlines())`` (see rosidl_generator_c
``full__description.c.em``): it drops exactly one final newline. rosbag2 uses the
.msg file verbatim, so one ``'\n'`` is put back for non-empty sources. The only
case this cannot reproduce is a .msg file that has no final newline (e.g.
sensor_msgs/MagneticField); therefore, if the package's installed
``share/<pkg>/msg/<Type>.msg`` exists (what rosbag2 itself reads) and its
splitlines()-normalised text equals the embedded source, the file is used
verbatim. The installed file is never used when it disagrees with the
typesupport (a different version), and nothing is ever written by hand.

How the full text is built (rosbag2_cpp LocalMessageDefinitionSource::get_full_text)
------------------------------------------------------------------------------------
The root text, then for each dependency found in a text (field types matched
with rosbag2's regex, primitives dropped, names without a package get the
package of the text they appear in), in sorted order, depth-first, each type
once: ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n" + text``. Dependency names are
written as they appear in the .msg (``pkg/Type``, no ``/msg/``).
"""

from __future__ import annotations

import ctypes
import importlib
import re
import sys
import threading
from pathlib import Path

__all__ = ['full_definition_text', 'definition_text', 'type_hash', 'message_class',
           'embedded_sources', 'DefinitionNotFound']

DELIMITER = '=' * 80

# rosbag2_cpp local_message_definition_source.cpp (same patterns, re-expressed).
_MSG_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PACKAGE_TYPENAME_RE = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/|srv/)?([a-zA-Z0-9_]+)$')
_PRIMITIVES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'})
_MAX_DEPTH = 50


class DefinitionNotFound(LookupError):
    """The type's class or its embedded definition could not be found."""


# --- ctypes mirror of rosidl_runtime_c structs (rosidl_runtime_c 4.6, Jazzy) -------------
class _RString(ctypes.Structure):
    _fields_ = [('data', ctypes.c_void_p), ('size', ctypes.c_size_t),
                ('capacity', ctypes.c_size_t)]


class _TypeSource(ctypes.Structure):
    _fields_ = [('type_name', _RString), ('encoding', _RString), ('raw_file_contents', _RString)]


class _TypeSourceSeq(ctypes.Structure):
    _fields_ = [('data', ctypes.POINTER(_TypeSource)), ('size', ctypes.c_size_t),
                ('capacity', ctypes.c_size_t)]


class _TypeHash(ctypes.Structure):
    _fields_ = [('version', ctypes.c_uint8), ('value', ctypes.c_uint8 * 32)]


class _MsgTypeSupport(ctypes.Structure):
    pass


_MsgTypeSupport._fields_ = [
    ('typesupport_identifier', ctypes.c_char_p),
    ('data', ctypes.c_void_p),
    ('func', ctypes.c_void_p),
    ('get_type_hash_func',
     ctypes.CFUNCTYPE(ctypes.POINTER(_TypeHash), ctypes.POINTER(_MsgTypeSupport))),
    ('get_type_description_func', ctypes.c_void_p),
    ('get_type_description_sources_func',
     ctypes.CFUNCTYPE(ctypes.POINTER(_TypeSourceSeq), ctypes.POINTER(_MsgTypeSupport))),
]

_capsule_pointer = ctypes.pythonapi.PyCapsule_GetPointer
_capsule_pointer.restype = ctypes.c_void_p
_capsule_pointer.argtypes = [ctypes.py_object, ctypes.c_char_p]
_capsule_name = ctypes.pythonapi.PyCapsule_GetName
_capsule_name.restype = ctypes.c_char_p
_capsule_name.argtypes = [ctypes.py_object]

_lock = threading.RLock()
_sources_cache: dict[str, dict[str, tuple[str, str]]] = {}
_text_cache: dict[str, str] = {}
_full_cache: dict[str, str] = {}
_hash_cache: dict[str, str | None] = {}


def _split(type_name: str) -> tuple[str, str]:
    m = _PACKAGE_TYPENAME_RE.match(type_name)
    if not m:
        raise DefinitionNotFound(f'type name not understood: {type_name!r}')
    return m.group(1), m.group(2)


def _canonical(type_name: str) -> str:
    pkg, name = _split(type_name)
    return f'{pkg}/msg/{name}'


def message_class(type_name: str):
    """
    Return the Python message class for 'pkg/msg/Type' (or 'pkg/Type').

    Without the tf2_msgs package, tf2_msgs/msg/TFMessage is the raw-only stand-in of
    iasbrr_common.ros_tf, whose typesupport embeds its definition like any other.
    """
    pkg, name = _split(type_name)
    try:
        module = importlib.import_module(f'{pkg}.msg')
        cls = getattr(module, name)
    except (ImportError, AttributeError) as exc:
        if (pkg, name) == ('tf2_msgs', 'TFMessage'):
            from iasbrr_common.ros_tf import TFMessage
            return TFMessage
        raise DefinitionNotFound(f'no message class for {type_name!r}: {exc}') from exc
    return cls


def _typesupport(cls) -> ctypes._Pointer:
    meta = type(cls)
    if getattr(cls, '_TYPE_SUPPORT', None) is None:
        meta.__import_type_support__()
    capsule = cls._TYPE_SUPPORT
    if capsule is None:
        raise DefinitionNotFound(f'{cls!r} has no typesupport')
    addr = _capsule_pointer(capsule, _capsule_name(capsule))
    if not addr:
        raise DefinitionNotFound(f'{cls!r}: empty typesupport capsule')
    return ctypes.cast(addr, ctypes.POINTER(_MsgTypeSupport))


def _cstr(s: _RString) -> str:
    if not s.data or not s.size:
        return ''
    raw = ctypes.string_at(s.data, s.size)
    # The generated static sources count the terminating NUL in `size`.
    return raw.split(b'\x00', 1)[0].decode('utf-8')


def embedded_sources(type_name: str) -> dict[str, tuple[str, str]]:
    """
    {'pkg/msg/Type': (encoding, raw_text)} for the type and everything it references.

    raw_text is the embedded copy (final newline dropped), exactly as stored.
    """
    key = _canonical(type_name)
    with _lock:
        if key in _sources_cache:
            return _sources_cache[key]
        ts = _typesupport(message_class(key))
        func = ts.contents.get_type_description_sources_func
        if not func:
            raise DefinitionNotFound(f'{key}: typesupport has no type description sources')
        seq = func(ts)
        if not seq:
            raise DefinitionNotFound(f'{key}: no type description sources')
        out = {}
        for i in range(seq.contents.size):
            src = seq.contents.data[i]
            out[_cstr(src.type_name)] = (_cstr(src.encoding), _cstr(src.raw_file_contents))
        _sources_cache[key] = out
        return out


def _installed_msg_file(pkg: str, name: str) -> Path | None:
    """share/<pkg>/msg/<name>.msg of an installed package, if any (what rosbag2 reads)."""
    prefixes = []
    try:
        from ament_index_python.packages import get_package_share_directory  # noqa: PLC0415
        try:
            prefixes.append(Path(get_package_share_directory(pkg)))
        except Exception:  # noqa: BLE001 - no AMENT_PREFIX_PATH / not indexed
            pass
    except ImportError:
        pass
    try:  # wheels: <prefix>/lib/pythonX.Y/site-packages/<pkg>/ next to <prefix>/share/<pkg>/
        mod = importlib.import_module(pkg)
        for parent in Path(mod.__file__).resolve().parents:
            prefixes.append(parent / 'share' / pkg)
    except Exception:  # noqa: BLE001
        pass
    prefixes.append(Path(sys.prefix) / 'share' / pkg)
    for share in prefixes:
        f = share / 'msg' / f'{name}.msg'
        if f.is_file():
            return f
    return None


def definition_text(type_name: str, *, _sources: dict | None = None) -> str:
    """Return the .msg text of one type, as rosbag2 would read it from the .msg file."""
    key = _canonical(type_name)
    with _lock:
        if key in _text_cache:
            return _text_cache[key]
        sources = _sources if _sources is not None and key in _sources else embedded_sources(key)
        encoding, raw = sources[key]
        if encoding != 'msg':
            raise DefinitionNotFound(f'{key}: embedded source is {encoding!r}, not msg')
        text = raw + '\n' if raw else raw
        pkg, name = _split(key)
        f = _installed_msg_file(pkg, name)
        if f is not None:
            try:
                file_text = f.read_bytes().decode('utf-8')
            except (OSError, UnicodeDecodeError):
                file_text = None
            if file_text is not None and '\n'.join(file_text.splitlines()) == raw:
                text = file_text
        _text_cache[key] = text
        return text


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _MSG_FIELD_TYPE_RE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if '/' in t else f'{package}/{t}')
    return sorted(deps)  # std::set<std::string> order (bytewise; names are ASCII)


def full_definition_text(type_name: str) -> str:
    """Return the schema text rosbag2 (Jazzy, MCAP storage) writes for 'pkg/msg/Type'."""
    root = _canonical(type_name)
    with _lock:
        if root in _full_cache:
            return _full_cache[root]
        sources = embedded_sources(root)
        seen: set[str] = set()

        def append(name: str, depth: int) -> str:
            if depth <= 0:
                raise RuntimeError(f'Reached max recursion depth resolving definition of {root}')
            key = _canonical(name)
            text = definition_text(key, _sources=sources)
            pkg, _ = _split(key)
            out = [text]
            for dep in _dependencies(text, pkg):
                if dep in seen:
                    continue
                seen.add(dep)
                out.append(f'\n{DELIMITER}\nMSG: {dep}\n')
                out.append(append(dep, depth - 1))
            return ''.join(out)

        full = append(root, _MAX_DEPTH)
        _full_cache[root] = full
        return full


def type_hash(type_name: str) -> str | None:
    """'RIHS01_<64 hex>' from the typesupport, or None if the typesupport has none."""
    key = _canonical(type_name)
    with _lock:
        if key in _hash_cache:
            return _hash_cache[key]
        ts = _typesupport(message_class(key))
        func = ts.contents.get_type_hash_func
        result = None
        if func:
            h = func(ts)
            if h and h.contents.version > 0:
                result = f'RIHS{h.contents.version:02d}_{bytes(h.contents.value).hex()}'
        _hash_cache[key] = result
        return result
