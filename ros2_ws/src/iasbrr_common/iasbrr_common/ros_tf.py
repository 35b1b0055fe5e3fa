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
``tf2_msgs/msg/TFMessage`` for ``/tf``, with or without the tf2_msgs package.

A full ROS 2 install has tf2_msgs; the PyPI wheels (ros-jazzy-common-interfaces) do not, and
nothing on PyPI ships it. Without it, `TFMessage` is a raw-only stand-in: a message class
whose typesupport tells the middleware exactly what a real one would (DDS type
``tf2_msgs::msg::dds_::TFMessage_``, the REP-2011 type hash, type description and .msg
source), so RViz, Foxglove, ``ros2 topic echo /tf`` and the recorder see an ordinary
TFMessage topic. It can only carry serialised messages: publish the bytes of `tf_cdr`
(``Publisher.publish(bytes)``), subscribe with ``raw=True``. With tf2_msgs installed,
`TFMessage` is the real class and the same bytes are published.

How the stand-in is built (ctypes over the Jazzy rosidl structs, nothing compiled): the
Fast DDS C typesupport of ``geometry_msgs/msg/TransformStamped`` (shipped) is copied with the
namespace and name replaced; its serialisation callbacks are never called, because raw
publications and raw takes hand the bytes to Fast DDS as they are. The type description
is TFMessage's one field, ``geometry_msgs/TransformStamped[] transforms``, plus
TransformStamped's own description and references, as rosidl would generate them.

`tf_cdr` writes the CDR (little endian, XCDR1) of a TFMessage by hand: a sequence of
TransformStamped with the alignment rules of the format.
"""

from __future__ import annotations

import ctypes
import struct
from typing import Sequence

__all__ = ["TFMessage", "TF_TYPE", "TF_MSG_TEXT", "TF_TYPE_HASH", "tf_cdr"]

TF_TYPE = "tf2_msgs/msg/TFMessage"
# tf2_msgs/msg/TFMessage.msg (geometry2, Jazzy): one field.
TF_MSG_TEXT = "geometry_msgs/TransformStamped[] transforms\n"
# RIHS01 hash of that type description (REP-2011; tests/test_robot_topics.py recomputes it
# from the stand-in's own description).
TF_TYPE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"

# parent frame, child frame, translation xyz [m], rotation quaternion (x, y, z, w)
Transform = tuple[str, str, Sequence[float], Sequence[float]]


def tf_cdr(sec: int, nanosec: int, transforms: Sequence[Transform]) -> bytes:
    """
    Return the serialised TFMessage of ``transforms``, stamped ``sec, nanosec``.

    Every transform is (parent, child, translation, rotation).
    """
    out = bytearray(b"\x00\x01\x00\x00")          # encapsulation: CDR, little endian

    def align(n: int) -> None:                   # relative to the data after the header
        out.extend(b"\x00" * (-(len(out) - 4) % n))

    def string(text: str) -> None:
        raw = text.encode()
        align(4)
        out.extend(struct.pack("<I", len(raw) + 1) + raw + b"\x00")

    out.extend(struct.pack("<I", len(transforms)))
    for parent, child, xyz, quat in transforms:
        align(4)
        out.extend(struct.pack("<iI", sec, nanosec))
        string(parent)
        string(child)
        align(8)
        out.extend(struct.pack("<7d", *xyz, *quat))
    return bytes(out)


# ------------------------------------------------------------------ the stand-in class
class _String(ctypes.Structure):          # rosidl_runtime_c__String
    _fields_ = [("data", ctypes.c_char_p), ("size", ctypes.c_size_t),
                ("capacity", ctypes.c_size_t)]


_SEQS: dict = {}


def _seq(item):
    """Return the rosidl sequence struct of ``item`` (one class per item type)."""
    if item not in _SEQS:
        _SEQS[item] = type(f"{item.__name__}Seq", (ctypes.Structure,), {"_fields_": [
            ("data", ctypes.POINTER(item)), ("size", ctypes.c_size_t),
            ("capacity", ctypes.c_size_t)]})
    return _SEQS[item]


class _FieldType(ctypes.Structure):
    _fields_ = [("type_id", ctypes.c_uint8), ("capacity", ctypes.c_uint64),
                ("string_capacity", ctypes.c_uint64), ("nested_type_name", _String)]


class _Field(ctypes.Structure):
    _fields_ = [("name", _String), ("type", _FieldType), ("default_value", _String)]


class _Individual(ctypes.Structure):
    _fields_ = [("type_name", _String), ("fields", _seq(_Field))]


class _Description(ctypes.Structure):
    _fields_ = [("type_description", _Individual),
                ("referenced_type_descriptions", _seq(_Individual))]


class _Source(ctypes.Structure):
    _fields_ = [("type_name", _String), ("encoding", _String),
                ("raw_file_contents", _String)]


class _Hash(ctypes.Structure):
    _fields_ = [("version", ctypes.c_uint8), ("value", ctypes.c_uint8 * 32)]


class _Handle(ctypes.Structure):          # rosidl_message_type_support_t
    pass


_HASH_FN = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p)
_Handle._fields_ = [("typesupport_identifier", ctypes.c_void_p), ("data", ctypes.c_void_p),
                    ("func", ctypes.c_void_p), ("get_type_hash_func", _HASH_FN),
                    ("get_type_description_func", _HASH_FN),
                    ("get_type_description_sources_func", _HASH_FN)]


class _Callbacks(ctypes.Structure):       # rosidl_typesupport_fastrtps_cpp callbacks
    _fields_ = [("message_namespace_", ctypes.c_char_p), ("message_name_", ctypes.c_char_p),
                ("cdr_serialize", ctypes.c_void_p), ("cdr_deserialize", ctypes.c_void_p),
                ("get_serialized_size", ctypes.c_void_p),
                ("max_serialized_size", ctypes.c_void_p), ("key_callbacks", ctypes.c_void_p)]


class _Member(ctypes.Structure):          # rosidl_typesupport_introspection_c MessageMember
    _fields_ = [("name_", ctypes.c_char_p), ("type_id_", ctypes.c_uint8),
                ("string_upper_bound_", ctypes.c_size_t), ("members_", ctypes.c_void_p),
                ("is_key_", ctypes.c_bool), ("is_array_", ctypes.c_bool),
                ("array_size_", ctypes.c_size_t), ("is_upper_bound_", ctypes.c_bool),
                ("offset_", ctypes.c_uint32), ("default_value_", ctypes.c_void_p)] + [
        (name, ctypes.c_void_p) for name in ("size_function", "get_const_function",
                                             "get_function", "fetch_function",
                                             "assign_function", "resize_function")]


class _Members(ctypes.Structure):         # rosidl_typesupport_introspection_c MessageMembers
    _fields_ = [("message_namespace_", ctypes.c_char_p), ("message_name_", ctypes.c_char_p),
                ("member_count_", ctypes.c_uint32), ("size_of_", ctypes.c_size_t),
                ("has_any_key_member_", ctypes.c_bool), ("members_", ctypes.POINTER(_Member)),
                ("init_function", ctypes.c_void_p), ("fini_function", ctypes.c_void_p)]


_FIELD_TYPE_NESTED_UNBOUNDED_SEQUENCE = 145     # type_description_interfaces/FieldType
_ROS_TYPE_MESSAGE = 18                           # rosidl_typesupport_introspection_c
_DISPATCH_FN = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_void_p, ctypes.c_char_p)
_keep: list = []                                 # everything C may point to, for good


def _s(text: str) -> _String:
    raw = text.encode()
    _keep.append(raw)
    return _String(raw, len(raw), len(raw) + 1)


def _stand_in():
    """Build the raw-only TFMessage class (see the module docstring)."""
    from geometry_msgs.msg import TransformStamped
    meta = type(TransformStamped)
    if TransformStamped._TYPE_SUPPORT is None:
        meta.__import_type_support__()
    get = ctypes.pythonapi.PyCapsule_GetPointer
    get.restype, get.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]
    dispatch = ctypes.cast(get(TransformStamped._TYPE_SUPPORT, None), ctypes.POINTER(_Handle))
    lookup = ctypes.CFUNCTYPE(ctypes.POINTER(_Handle), ctypes.POINTER(_Handle),
                              ctypes.c_char_p)(dispatch.contents.func)
    fast = lookup(dispatch, b"rosidl_typesupport_fastrtps_c")
    intro = lookup(dispatch, b"rosidl_typesupport_introspection_c")
    if not fast or not intro:
        raise ImportError("no Fast DDS / introspection typesupport for "
                          "geometry_msgs/msg/TransformStamped")
    # Introspection (Fast DDS registers a type object from it): one unbounded sequence of
    # TransformStamped; the accessors are for typed messages and stay NULL.
    member = (_Member * 1)(_Member(b"transforms", _ROS_TYPE_MESSAGE, 0,
                                   ctypes.addressof(intro.contents), False, True, 0, False, 0))
    members = _Members(b"tf2_msgs__msg", b"TFMessage", 1,
                       ctypes.sizeof(_seq(_Individual)), False, member)
    callbacks = _Callbacks.from_buffer_copy(ctypes.cast(
        fast.contents.data, ctypes.POINTER(_Callbacks)).contents)
    callbacks.message_namespace_, callbacks.message_name_ = b"tf2_msgs::msg", b"TFMessage"

    ts = ctypes.cast(dispatch.contents.get_type_description_func(
        ctypes.cast(dispatch, ctypes.c_void_p)), ctypes.POINTER(_Description)).contents
    refs = [ts.type_description] + [ts.referenced_type_descriptions.data[i] for i in
                                    range(ts.referenced_type_descriptions.size)]
    refs.sort(key=lambda d: d.type_name.data)
    ref_array = (_Individual * len(refs))(*refs)
    field = (_Field * 1)(_Field(_s("transforms"), _FieldType(
        _FIELD_TYPE_NESTED_UNBOUNDED_SEQUENCE, 0, 0, _s("geometry_msgs/msg/TransformStamped")),
        _s("")))
    description = _Description(_Individual(_s(TF_TYPE), _seq(_Field)(field, 1, 1)),
                               _seq(_Individual)(ref_array, len(refs), len(refs)))

    ts_sources = ctypes.cast(dispatch.contents.get_type_description_sources_func(
        ctypes.cast(dispatch, ctypes.c_void_p)), ctypes.POINTER(_seq(_Source))).contents
    sources = [_Source(_s(TF_TYPE), _s("msg"), _s(TF_MSG_TEXT.rstrip("\n")))] + [
        ts_sources.data[i] for i in range(ts_sources.size)]
    source_array = (_Source * len(sources))(*sources)
    source_seq = _seq(_Source)(source_array, len(sources), len(sources))

    digest = bytes.fromhex(TF_TYPE_HASH.split("_", 1)[1])
    type_hash = _Hash(1, (ctypes.c_uint8 * 32)(*digest))
    fns = (_HASH_FN(lambda _: ctypes.addressof(type_hash)),
           _HASH_FN(lambda _: ctypes.addressof(description)),
           _HASH_FN(lambda _: ctypes.addressof(source_seq)))
    handles = {}

    @_DISPATCH_FN
    def dispatch_fn(_, identifier):
        h = handles.get(identifier)
        return ctypes.addressof(h) if h is not None else None

    for base, data in ((fast, callbacks), (intro, members)):
        handle = _Handle()
        handle.typesupport_identifier = base.contents.typesupport_identifier
        handle.data = ctypes.addressof(data)
        handle.func = ctypes.cast(dispatch_fn, ctypes.c_void_p)
        handle.get_type_hash_func, handle.get_type_description_func, \
            handle.get_type_description_sources_func = fns
        handles[ctypes.string_at(handle.typesupport_identifier)] = handle
    handle = handles[b"rosidl_typesupport_fastrtps_c"]
    _keep.extend([callbacks, member, members, ref_array, field, description, source_array,
                  source_seq, type_hash, handles, fns, dispatch_fn])

    new = ctypes.pythonapi.PyCapsule_New
    new.restype, new.argtypes = ctypes.py_object, [ctypes.c_void_p, ctypes.c_char_p,
                                                   ctypes.c_void_p]
    capsule = new(ctypes.addressof(handle), None, None)

    class Metaclass_TFMessage(type):
        _TYPE_SUPPORT = capsule
        # Typed (de)serialisation is not available: raw publications and takes only.
        _CREATE_ROS_MESSAGE = _CONVERT_FROM_PY = _CONVERT_TO_PY = _DESTROY_ROS_MESSAGE = \
            "raw only"

        @classmethod
        def __import_type_support__(cls):
            pass

    class TFMessage(metaclass=Metaclass_TFMessage):
        """Stand-in for tf2_msgs/msg/TFMessage: publish `tf_cdr` bytes, take raw."""

        __module__ = "tf2_msgs.msg"

    return TFMessage


try:
    from tf2_msgs.msg import TFMessage        # a full ROS 2 install
except ImportError:
    TFMessage = _stand_in()
