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
Config dataclasses as flat ROS parameters and back (ROS-free).

Scalar and tuple fields become parameters named ``prefix.field`` (nested dataclasses nest:
``orfbls.learning_rates.W_o``), the layout a ROS 2 params YAML file writes as nested mappings.
A list of records whose fields are all numbers or names travels as one array parameter per
field (``in_neighbours.names``, ``.weights``, ``.offsets`` flattened), left out when the list
is empty: ROS parameter files cannot hold empty arrays. Lists of records with optional or
nested fields (obstacles with their motion, disturbance pulses) travel as one JSON string:
parameters cannot hold arrays of mappings.

A setting's meaning and unit are written once, beside it, as field metadata (`setting`); the
ROS parameter descriptions, ``--help`` and the scenario reference read them with `describe`.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

__all__ = ["setting", "meaning", "unit", "describe", "field_docs", "flatten", "build",
           "dataclass_kinds", "to_json", "from_json"]


def setting(meaning: str, unit: str = "", default: Any = dataclasses.MISSING, *,
            limit: str = "") -> Any:
    """
    Return a dataclass field with its meaning and SI unit (``""``: a name or a choice; ``"-"``).

    The one place a configuration setting is described: ``k1: float = setting("k1 in S1 =
    k1 e1 + e2, eq. (24)", "1/s", 2.0)``. Without ``default`` the field is required; ``limit``
    names the `validate.LIMITS` entry the value is checked against.
    """
    return dataclasses.field(default=default, metadata={"meaning": meaning, "unit": unit,
                                                        "limit": limit})


def meaning(f: dataclasses.Field) -> str:
    """Return what a field made by `setting` is (its name for any other field)."""
    return f.metadata.get("meaning", f.name)


def unit(f: dataclasses.Field) -> str:
    """Return the unit of a field made by `setting` (``""`` when it has none)."""
    return f.metadata.get("unit", "")


def describe(f: dataclasses.Field) -> str:
    """Return ``"meaning [unit]"`` of a field (``"meaning"`` when it has no unit)."""
    return f"{meaning(f)} [{unit(f)}]" if unit(f) else meaning(f)


def field_docs(cls: type, prefix: str = "") -> dict[str, str]:
    """Return ``{"field.path": describe(field)}`` of a dataclass type, nested ones flattened."""
    out: dict[str, str] = {}
    instance = None
    for f in dataclasses.fields(cls):
        key = f"{prefix}{f.name}"
        if f.default_factory is not dataclasses.MISSING:
            instance = instance or cls()
            value = getattr(instance, f.name)
            if dataclasses.is_dataclass(value):
                out.update(field_docs(type(value), f"{key}."))
                continue
        out[key] = describe(f)
    return out


def flatten(obj: Any, prefix: str, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    """
    Return ``{"prefix.field": value}`` for every field of a dataclass instance.

    Tuples become lists; the top-level fields named in ``skip`` (those that travel as JSON)
    are left out.
    """
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        key = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(flatten(value, key))
        elif isinstance(value, tuple):
            out[key] = [float(v) for v in value]
        else:
            out[key] = value
    return out


def dataclass_kinds(cls: type, prefix: str,
                    skip: tuple[str, ...] = ()) -> dict[str, tuple[Any, Any]]:
    """
    Return ``{"prefix.field": (kind, default)}`` of a dataclass type.

    Kinds are those of `ros_io.Param`; the top-level fields in ``skip`` are left out (as in
    `flatten`).
    """
    out: dict[str, tuple[Any, Any]] = {}
    instance = cls()
    for f in dataclasses.fields(cls):
        if f.name in skip:
            continue
        value = getattr(instance, f.name)
        key = f"{prefix}.{f.name}"
        if dataclasses.is_dataclass(value):
            out.update(dataclass_kinds(type(value), key))
        elif isinstance(value, tuple) or value is None and "tuple" in str(f.type):
            out[key] = ("floats", list(value) if value is not None else None)
        elif isinstance(value, bool):
            out[key] = (bool, value)
        elif isinstance(value, int):
            out[key] = (int, value)
        elif isinstance(value, float):
            out[key] = (float, value)
        else:
            out[key] = (str, value)
    return out


def build(cls: type, values: dict[str, Any], prefix: str) -> Any:
    """Inverse of `flatten`: the dataclass ``cls`` from ``values`` (missing fields default)."""
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = f"{prefix}.{f.name}"
        default = getattr(cls(), f.name)
        if dataclasses.is_dataclass(default):
            kwargs[f.name] = build(type(default), values, key)
        elif key in values:
            value = values[key]
            kwargs[f.name] = tuple(value) if isinstance(value, list) else value
    return cls(**kwargs)


def to_json(value: Any) -> str:
    return json.dumps(value, separators=(",", ":"))


def from_json(text: str, name: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{name}: not valid JSON ({exc.msg})") from None
