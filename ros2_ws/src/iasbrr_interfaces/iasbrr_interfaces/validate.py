"""Checks for configuration values that name the offending key."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["number", "positive", "non_negative", "vec2", "checked_keys"]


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
    if isinstance(value, (str, bytes)) or not isinstance(value, (Sequence, np.ndarray)) or len(value) != 2:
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
