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
Checks for configuration values that name the offending key, and the limits of every size.

``LIMITS`` is the one table of the largest size or count a scenario or a node parameter may set
(anything that sizes an allocation or a loop), and of the places, speeds and rates a scenario
may set (beyond them the squares and products of the model and the metrics could leave the
floats); `count` checks a value against its entry before anything is allocated, `at_most` a
derived one. docs/design.md prints the table (a test keeps the two equal).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

__all__ = ["number", "positive", "non_negative", "vec2", "checked_keys", "Limit", "LIMITS",
           "count", "at_most"]


@dataclass(frozen=True)
class Limit:
    maximum: int | float
    sizes: str                    # what the value sizes (the docs' table says it)


LIMITS = {
    "scenario_bytes": Limit(2**20, "bytes of a scenario file, checked before it is read"),
    "scenario_values": Limit(10**5, "keys and values of a scenario, YAML aliases expanded"),
    "robots": Limit(64, "robots; each runs as two node processes"),
    "name_chars": Limit(64, "characters of a robot's name"),
    "obstacles": Limit(1000, "obstacles; the field loops over robots x obstacles each period"),
    "disturbances": Limit(1000, "torque pulses; the plant checks each one every period"),
    "duration": Limit(10**6, "seconds; message stamps hold int32 seconds"),
    "control_rate": Limit(10**5, "Hz; a control period of at least 10 us"),
    "steps": Limit(10**7, "control periods, duration x control_rate; every node logs each"),
    "log_bytes": Limit(8 * 2**30, "bytes the reference run logs, periods x robots"),
    "substeps": Limit(100, "RK4 sub-steps per period: plant_substeps, predictor.substeps"),
    "seed": Limit(2**32 - 1, "seeds of the noise, message-loss and weight generators"),
    "learner_dim": Limit(256, "inputs, subsystems, rules, groups, nodes, enhancement nodes "
                              "of an estimator"),
    "learner_params": Limit(10**5, "weights of one estimator, per robot and plane"),
    "distance": Limit(10**4, "metres from the origin: robots' positions, the formation's size "
                             "and offsets, the leader's path over the run, obstacles and "
                             "their paths"),
    "speed": Limit(100, "m/s: robots' initial velocities, the leader's cruise or mean speed, "
                        "obstacles' speeds"),
    "angular_speed": Limit(100, "rad/s: robots' initial tilt rates, the leader's and "
                                "obstacles' circling"),
    "magnitude": Limit(10**6, "absolute value of every other number of the plant, the "
                              "controller, the field and the graph (gains, rates, coefficients, "
                              "noise levels, torques, weights); 1/coulomb_eps too"),
}


def count(value, key: str, limit: str, *, minimum: int = 1) -> int:
    """``value`` as an int in ``minimum..LIMITS[limit].maximum`` (a bool is no count)."""
    maximum = LIMITS[limit].maximum
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{key}: expected an integer, got {value!r}")
    if not minimum <= value <= maximum:
        raise ValueError(f"{key}: must be an integer in {minimum}..{maximum}, got {value}")
    return int(value)


def at_most(size: int | float, key: str, limit: str, what: str = "") -> None:
    """Refuse a derived size (a length, a product) beyond ``LIMITS[limit]``."""
    maximum = LIMITS[limit].maximum
    if size > maximum:
        raise ValueError(f"{key}: {what or size} is more than the limit of {maximum} "
                         f"({LIMITS[limit].sizes})")


def number(value, key: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float; NaN is rejected, and so is ±inf unless ``allow_inf``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{key}: expected a number, got {value!r}")
    try:
        value = float(value)
    except OverflowError:                  # an int too large for a float (e.g. 10**400)
        raise ValueError(f"{key}: must be finite, got an integer of "
                         f"{value.bit_length()} bits") from None
    if allow_inf:
        if math.isnan(value):
            raise ValueError(f"{key}: must not be NaN")
    elif not math.isfinite(value):
        raise ValueError(f"{key}: must be finite, got {value}")
    return value


def positive(value, key: str, *, allow_inf: bool = False) -> float:
    value = number(value, key, allow_inf=allow_inf)
    if value <= 0.0:
        raise ValueError(f"{key}: must be > 0, got {value}")
    return value


def non_negative(value, key: str) -> float:
    value = number(value, key)
    if value < 0.0:
        raise ValueError(f"{key}: must be >= 0, got {value}")
    return value


def vec2(value, key: str) -> tuple[float, float]:
    """Two finite numbers ``(x, y)`` from a 2-element sequence or array."""
    if (isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray))
            or len(value) != 2):
        raise ValueError(f"{key}: expected 2 numbers [x, y], got {value!r}")
    return (number(value[0], f"{key}[0]"), number(value[1], f"{key}[1]"))


def checked_keys(d, allowed: Sequence[str], required: Sequence[str], where: str) -> None:
    """Require ``d`` to be a mapping with keys in ``allowed`` and all of ``required``."""
    if not isinstance(d, Mapping):
        raise ValueError(f"{where}: expected a mapping, got {type(d).__name__}")
    for key in d:
        if key not in allowed:
            shown = key if isinstance(key, str) and key.isidentifier() else repr(key)
            raise ValueError(f"{where}.{shown}: unknown key (allowed: {', '.join(allowed)})")
    for key in required:
        if key not in d:
            raise ValueError(f"{where}.{key}: missing")
