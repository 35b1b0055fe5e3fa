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
Performance indexes of a run (paper Table I), as pure functions on time series.

The paper does not say how ISE, IAE, ITAE and ITSE are aggregated. Here (written next to every
number as ``METRICS_DEFINITION``):

* the error is the position error ``e = x - x*`` of each robot in each plane, ``x*`` being the
  reference the robot tracks (formation target plus any potential-field shift) [m];
* ``ISE = int e^2 dt``, ``IAE = int |e| dt``, ``ITAE = int t |e| dt``, ``ITSE = int t e^2 dt``
  over the whole run, trapezoidal rule on the control-rate samples, time from the run's start;
* per robot: the sum over its two planes; team totals: the sum over robots;
* tilt angles are reported apart (same four indexes on ``theta``, in rad);
* smoothness of the command ``u`` (planar torques applied, N m): ``effort = int u^2 dt``
  (trapezoid) and ``chattering = sum_k |u_k+1 - u_k|``, the total variation ``int |du/dt| dt``
  of the piecewise-constant command, summed like the others; ``chattering_hf`` the same total
  variation of ``u`` less its centred moving average over ``CHATTER_WINDOW_S`` (what a
  low-pass near 20 Hz would remove): the switching chatter without the manoeuvre's own
  torque changes, which ``chattering`` also counts;
* ``estimation``: how well the estimator's output ``xi_hat`` follows the lumped uncertainty
  ``xi_true`` it should cancel (`iasbrr_control.uncertainty`), after a warm-up (``ESTIMATION_
  WARMUP_S``), per robot and plane: ``r2 = 1 - mean((xi_hat - xi)^2) / var(xi)``,
  ``nrmse = rms(xi_hat - xi) / rms(xi)``, ``corr`` (Pearson; 0 when either is constant);
  ``r2_mean`` the mean of ``r2`` over robots and planes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["METRICS_DEFINITION", "ESTIMATION_DEFINITION", "NAMES", "SMOOTHNESS", "indexes",
           "smoothness", "estimation", "Tapes", "summarise"]

METRICS_DEFINITION = (
    "position error e = x - x* per robot and plane [m], x* = tracked reference incl. field "
    "shifts; ISE=int e^2, IAE=int |e|, ITAE=int t|e|, ITSE=int t e^2 dt (trapezoid, control "
    "rate, t from run start); robot value = sum of its 2 planes, team value = sum over robots; "
    "tilt indexes computed the same way on theta [rad]; effort=int u^2 dt [N^2 m^2 s], "
    "chattering=sum |u_k+1 - u_k| [N m] on the applied planar torques, summed alike; "
    "chattering_hf: the same on u minus its centred 50 ms moving average")
NAMES = ("ISE", "IAE", "ITAE", "ITSE")
SMOOTHNESS = ("effort", "chattering", "chattering_hf")
CHATTER_WINDOW_S = 0.05
ESTIMATION_WARMUP_S = 2.0
ESTIMATION_DEFINITION = (
    "xi_hat against xi_true (the lumped uncertainty in the slot the estimate cancels) after "
    f"{ESTIMATION_WARMUP_S:g} s per robot and plane: r2 = 1 - mean((xi_hat-xi)^2)/var(xi), "
    "nrmse = rms(xi_hat-xi)/rms(xi), corr = Pearson; r2_mean over robots and planes")


def indexes(t: np.ndarray, e: np.ndarray) -> dict[str, np.ndarray]:
    """ISE, IAE, ITAE, ITSE of ``e`` (time on axis 0) for every trailing index."""
    tt = t.reshape((-1,) + (1,) * (e.ndim - 1))
    if len(t) < 2:
        zero = np.zeros(e.shape[1:])
        return {name: zero for name in NAMES}
    return {"ISE": np.trapezoid(e ** 2, t, axis=0), "IAE": np.trapezoid(np.abs(e), t, axis=0),
            "ITAE": np.trapezoid(tt * np.abs(e), t, axis=0),
            "ITSE": np.trapezoid(tt * e ** 2, t, axis=0)}


def _high_pass(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``u`` less its centred moving average over `CHATTER_WINDOW_S` (where the window fits)."""
    w = max(1, int(round(CHATTER_WINDOW_S / (t[1] - t[0]))))
    if len(u) <= w:
        return u
    c = np.cumsum(np.concatenate([np.zeros((1,) + u.shape[1:]), u]), axis=0)
    mean = (c[w:] - c[:-w]) / w                     # mean of u[k : k + w], k = 0 .. n - w
    return u[w // 2: w // 2 + len(mean)] - mean


def smoothness(t: np.ndarray, u: np.ndarray) -> dict[str, np.ndarray]:
    """`SMOOTHNESS` indexes of ``u`` (time on axis 0) for every trailing index."""
    if len(t) < 2:
        zero = np.zeros(u.shape[1:])
        return {name: zero for name in SMOOTHNESS}
    return {"effort": np.trapezoid(u ** 2, t, axis=0),
            "chattering": np.abs(np.diff(u, axis=0)).sum(axis=0),
            "chattering_hf": np.abs(np.diff(_high_pass(t, u), axis=0)).sum(axis=0)}


def _fit(est: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    err = est - truth
    var = float(np.var(truth))
    rms = float(np.sqrt(np.mean(truth ** 2)))
    sd = float(np.std(est)) * float(np.std(truth))
    return {"r2": 1.0 - float(np.mean(err ** 2)) / var if var > 0 else float("nan"),
            "nrmse": float(np.sqrt(np.mean(err ** 2))) / rms if rms > 0 else float("nan"),
            "corr": float(np.mean((est - est.mean()) * (truth - truth.mean()))) / sd
            if sd > 0 else 0.0}


def estimation(t: np.ndarray, xi_hat: np.ndarray, xi_true: np.ndarray,
               names: tuple[str, ...]) -> dict[str, Any]:
    """Return the ``estimation`` object of a run: fit of xi_hat (N, n, 2) to xi_true (N, n, 2)."""
    keep = t >= ESTIMATION_WARMUP_S
    if keep.sum() < 2:
        keep = np.ones_like(t, dtype=bool)
    robots = []
    for i, name in enumerate(names):
        planes = {plane: _fit(xi_hat[keep, i, p], xi_true[keep, i, p])
                  for p, plane in enumerate(("x", "y"))}
        robots.append({"name": name, **planes,
                       "rms_xi_true": float(np.sqrt(np.mean(xi_true[keep, i] ** 2))),
                       "rms_xi_hat": float(np.sqrt(np.mean(xi_hat[keep, i] ** 2)))})
    r2 = [r[p]["r2"] for r in robots for p in ("x", "y")]
    return {"r2_mean": float(np.mean(r2)), "robots": robots,
            "warmup_s": ESTIMATION_WARMUP_S, "definition": ESTIMATION_DEFINITION}


def _min_pair_distance(pos: np.ndarray) -> float:
    """Smallest centre distance between two robots over the run (pos (N, n, 2))."""
    n = pos.shape[1]
    if n < 2:
        return float("inf")
    d = np.linalg.norm(pos[:, :, None, :] - pos[:, None, :, :], axis=-1)
    d[:, np.arange(n), np.arange(n)] = np.inf
    return float(d.min())


@dataclass(frozen=True)
class Tapes:
    """The time series the metrics of a run are computed from."""

    t: np.ndarray               # (N,) [s]
    position: np.ndarray        # (N, n, 2) [m]
    reference: np.ndarray       # (N, n, 2) tracked reference incl. field shifts [m]
    target: np.ndarray          # (N, n, 2) formation target, no shifts [m]
    tilt: np.ndarray            # (N, n, 2) [rad]
    u: np.ndarray               # (N, n, 2) applied planar torques [N m]
    obstacles: np.ndarray       # (N, k, 2) obstacle centres [m]
    obstacle_radii: np.ndarray  # (k,) obstacle plus robot radius [m]


def summarise(tapes: Tapes, *, scenario: str, controller: str, mode: str,
              names: tuple[str, ...], steps: int, wall_time_s: float,
              fell: bool) -> dict[str, Any]:
    """Return the ``--json`` object of a run (the contract shared by every command)."""
    t, position, reference, target, tilt, u = (tapes.t, tapes.position, tapes.reference,
                                               tapes.target, tapes.tilt, tapes.u)
    obstacles, obstacle_radii = tapes.obstacles, tapes.obstacle_radii
    e = position - reference
    per_robot = {k: v.sum(axis=1) for k, v in {**indexes(t, e), **smoothness(t, u)}.items()}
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
        "robots": [{"name": name, **{k: float(per_robot[k][i]) for k in NAMES + SMOOTHNESS},
                    "max_abs_tilt_rad": float(max_tilt[i]),
                    "final_position_error_m": float(final_err[i])}
                   for i, name in enumerate(names)],
    }
