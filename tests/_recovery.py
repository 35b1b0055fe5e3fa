"""Link cuts in a run's logs: when inputs were held, and how long the team took to recover.

ROS-free. The nodes' run logs (realtime mode) hold, per control period, how many inputs a node
held (``held_inputs``: older than its ``stale_timeout``) and whether it ticked on its own clock
(``holdover_ticks``: ``/clock`` silent). `intervals` turns such a per-period mask into
``[start, end)`` period ranges; `recovery_time` measures, after a link came back, when an error
signal fell below a threshold for good.
"""

from __future__ import annotations

import numpy as np

__all__ = ["intervals", "recovery_time"]


def intervals(mask: np.ndarray, min_len: int = 1, merge_gap: int = 0) -> list[tuple[int, int]]:
    """``[start, end)`` index ranges where ``mask`` is true, gaps of at most ``merge_gap``
    merged, ranges shorter than ``min_len`` dropped."""
    m = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    merged: list[list[int]] = []
    for s, e in zip(starts, ends):
        if merged and s - merged[-1][1] <= merge_gap:
            merged[-1][1] = int(e)
        else:
            merged.append([int(s), int(e)])
    return [(s, e) for s, e in merged if e - s >= min_len]


def recovery_time(t: np.ndarray, error: np.ndarray, t_from: float, t_until: float,
                  threshold: float) -> float:
    """Seconds after ``t_from`` from which ``error`` stays at or below ``threshold`` up to
    ``t_until``; ``inf`` if it never does (0 if it never left)."""
    t, error = np.asarray(t, dtype=float), np.asarray(error, dtype=float)
    window = (t >= t_from) & (t < t_until)
    if not window.any():
        raise ValueError("empty window")
    tw, ew = t[window], error[window]
    above = np.flatnonzero(~(ew <= threshold))
    if above.size == 0:
        return 0.0
    last = above[-1]
    if last + 1 >= tw.size:
        return float("inf")
    return float(tw[last + 1] - t_from)
