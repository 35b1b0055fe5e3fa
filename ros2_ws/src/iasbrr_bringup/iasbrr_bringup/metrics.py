"""Performance indexes of a run (paper Table I), as pure functions on time series.

The paper does not say how ISE, IAE, ITAE and ITSE are aggregated. Here (written next to every
number as ``METRICS_DEFINITION``):

* the error is the position error ``e = x - x*`` of each robot in each plane, ``x*`` being the
  reference the robot tracks (formation target plus any potential-field shift) [m];
* ``ISE = int e^2 dt``, ``IAE = int |e| dt``, ``ITAE = int t |e| dt``, ``ITSE = int t e^2 dt``
  over the whole run, trapezoidal rule on the control-rate samples, time from the run's start;
* per robot: the sum over its two planes; team totals: the sum over robots;
* tilt angles are reported apart (same four indexes on ``theta``, in rad).
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["METRICS_DEFINITION", "indexes", "summarise"]

METRICS_DEFINITION = (
    "position error e = x - x* per robot and plane [m], x* = tracked reference incl. field "
    "shifts; ISE=int e^2, IAE=int |e|, ITAE=int t|e|, ITSE=int t e^2 dt (trapezoid, control "
    "rate, t from run start); robot value = sum of its 2 planes, team value = sum over robots; "
    "tilt indexes computed the same way on theta [rad]")
NAMES = ("ISE", "IAE", "ITAE", "ITSE")


def indexes(t: np.ndarray, e: np.ndarray) -> dict[str, np.ndarray]:
    """ISE, IAE, ITAE, ITSE of ``e`` (time on axis 0) for every trailing index."""
    tt = t.reshape((-1,) + (1,) * (e.ndim - 1))
    if len(t) < 2:
        zero = np.zeros(e.shape[1:])
        return {name: zero for name in NAMES}
    return {"ISE": np.trapezoid(e ** 2, t, axis=0), "IAE": np.trapezoid(np.abs(e), t, axis=0),
            "ITAE": np.trapezoid(tt * np.abs(e), t, axis=0),
            "ITSE": np.trapezoid(tt * e ** 2, t, axis=0)}


def _min_pair_distance(pos: np.ndarray) -> float:
    """Smallest centre distance between two robots over the run (pos (N, n, 2))."""
    n = pos.shape[1]
    if n < 2:
        return float("inf")
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


def summarise(*, scenario: str, controller: str, mode: str, names: tuple[str, ...],
              t: np.ndarray, position: np.ndarray, reference: np.ndarray, target: np.ndarray,
              tilt: np.ndarray, obstacles: np.ndarray, obstacle_radii: np.ndarray,
              steps: int, wall_time_s: float, fell: bool) -> dict[str, Any]:
    """The ``--json`` object of a run (the contract shared by every command).

    position, reference, target, tilt: (N, n, 2); obstacles (N, k, 2), obstacle_radii (k,).
    """
    e = position - reference
    per_robot = {k: v.sum(axis=1) for k, v in indexes(t, e).items()}          # (n,)
    tilt_idx = {k: float(v.sum()) for k, v in indexes(t, tilt).items()}
    final_err = np.linalg.norm(position[-1] - target[-1], axis=1)             # (n,)
    max_tilt = np.abs(tilt).max(axis=(0, 2))                                   # (n,)
    clearance = float("inf")
    if obstacles.shape[1]:
        dist = np.linalg.norm(position[:, :, None, :] - obstacles[:, None, :, :], axis=-1)
        clearance = float((dist - obstacle_radii[None, None, :]).min())
    sim_time = float(t[-1] + (t[1] - t[0])) if len(t) > 1 else 0.0
    return {
        "scenario": scenario, "controller": controller, "mode": mode,
        "sim_time_s": sim_time, "steps": int(steps), "wall_time_s": float(wall_time_s),
        "real_time_factor": sim_time / wall_time_s if wall_time_s > 0 else float("inf"),
        "metrics": {k: float(v.sum()) for k, v in per_robot.items()},
        "metrics_definition": METRICS_DEFINITION,
        "tilt_metrics": tilt_idx,
        "max_abs_tilt_rad": float(max_tilt.max()),
        "final_formation_error_m": float(final_err.max()),
        "min_robot_distance_m": _min_pair_distance(position),
        "min_obstacle_distance_m": clearance,
        "fell": bool(fell),
        "robots": [{"name": name, **{k: float(per_robot[k][i]) for k in NAMES},
                    "max_abs_tilt_rad": float(max_tilt[i]),
                    "final_position_error_m": float(final_err[i])}
                   for i, name in enumerate(names)],
    }
