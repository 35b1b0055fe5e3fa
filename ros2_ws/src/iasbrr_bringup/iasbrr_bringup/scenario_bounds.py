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
The magnitudes of a parsed scenario against `iasbrr_common.validate.LIMITS` (ROS-free).

Places (``distance``), speeds (``speed``) and rates (``angular_speed``) of the robots' initial
states, the formation, the leader's path over the whole run and the obstacles' paths; the
trajectory's times against the run (``duration``, and at least one control period for a move or
a ramp, which would otherwise divide by almost nothing); and every other number of the plant,
the controller, the field and the graph (``magnitude``). Within them a run's arithmetic stays
in the floats. A value beyond its bound is a `ValueError` whose one-line message starts with the
scenario key at fault; the scenario loader reports it as its own error (exit 2).
"""

from __future__ import annotations

import math
from dataclasses import fields, is_dataclass

import numpy as np

from formation_leader.trajectory import Circle, Line, PointToPoint, Stationary
from iasbrr_common.validate import LIMITS, at_most

__all__ = ["check_bounds"]


def _norm(v) -> float:
    return math.hypot(float(v[0]), float(v[1]))


def _distance(value: float, key: str, what: str) -> None:
    at_most(value, key, "distance", f"{what} of {value:.6g} m")


def _speed(value: float, key: str, what: str) -> None:
    at_most(value, key, "speed", f"{what} of {value:.6g} m/s")


def _rate(value: float, key: str, what: str) -> None:
    at_most(value, key, "angular_speed", f"{what} of {value:.6g} rad/s")


def _time(value: float, key: str, dt: float, *, may_be_zero: bool = False) -> None:
    """Check a trajectory time: at most LIMITS duration, at least one control period."""
    at_most(value, key, "duration", f"{value:.6g} s")
    if value < dt and not (may_be_zero and value == 0.0):
        raise ValueError(f"{key}: {value:.6g} s is shorter than one control period ({dt:g} s)"
                         + ("; use 0 for a step" if may_be_zero else ""))


def _robots(sc) -> None:
    for i, state in enumerate(sc.initial_states):          # (2 planes, [x, theta, v, omega])
        key = f"robots[{i}].initial"
        _distance(_norm(state[:, 0]), f"{key}.position", "a distance from the origin")
        _speed(_norm(state[:, 2]), f"{key}.velocity", "a speed")
        _rate(float(np.abs(state[:, 3]).max()), f"{key}.tilt_rate", "a tilt rate")


def _formation(sc) -> None:
    shape = sc.data.get("formation", {}).get("shape", "triangle")
    for i, name in enumerate(sc.robot_names):
        key = "formation.side" if shape == "triangle" else f"formation.offsets.{name}"
        _distance(_norm(sc.offsets[i]), key, f"{name}'s offset from the leader")


def _trajectory(sc) -> None:
    traj, dt = sc.trajectory, sc.dt
    if isinstance(traj, Stationary):
        _distance(_norm(traj.position), "trajectory.position", "a distance from the origin")
        return
    at_most(abs(traj.t0), "trajectory.t0", "duration", f"{traj.t0:.6g} s")
    if isinstance(traj, PointToPoint):
        for name in ("start", "goal"):
            _distance(_norm(getattr(traj, name)), f"trajectory.{name}",
                      "a distance from the origin")
        _time(traj.T, "trajectory.T", dt)
        step = _norm(np.subtract(traj.goal, traj.start))
        _speed(step / traj.T, "trajectory.T", "a mean speed")
    elif isinstance(traj, Line):
        _distance(_norm(traj.start), "trajectory.start", "a distance from the origin")
        speed = _norm(traj.velocity)
        _speed(speed, "trajectory.velocity", "a speed")
        _time(traj.ramp, "trajectory.ramp", dt, may_be_zero=True)
        reach = _norm(traj.start) + speed * max(0.0, sc.duration - traj.t0)
        _distance(reach, "trajectory.velocity", "a path that reaches a distance from the "
                                                "origin")
    elif isinstance(traj, Circle):
        _distance(_norm(traj.center), "trajectory.center", "a distance from the origin")
        _distance(_norm(traj.center) + traj.radius, "trajectory.radius",
                  "a circle that reaches a distance from the origin")
        _rate(abs(traj.angular_speed), "trajectory.angular_speed", "an angular speed")
        _speed(traj.radius * abs(traj.angular_speed), "trajectory.angular_speed", "a speed")
        _time(traj.ramp, "trajectory.ramp", dt, may_be_zero=True)


def _obstacles(sc) -> None:
    for k, ob in enumerate(sc.obstacles):
        key = f"obstacles.list[{k}]"
        _distance(_norm(ob.position), f"{key}.position", "a distance from the origin")
        _distance(ob.radius, f"{key}.radius", "a radius")
        if ob.motion == "linear":
            speed = _norm(ob.velocity)
            _speed(speed, f"{key}.velocity", "a speed")
            _distance(_norm(ob.position) + speed * sc.duration, f"{key}.velocity",
                      "a path that reaches a distance from the origin")
        elif ob.motion == "circle":
            _distance(_norm(ob.circle_center), f"{key}.circle_center",
                      "a distance from the origin")
            _distance(_norm(ob.circle_center) + ob.circle_radius, f"{key}.circle_radius",
                      "a circle that reaches a distance from the origin")
            _rate(abs(ob.angular_speed), f"{key}.angular_speed", "an angular speed")
            _speed(ob.circle_radius * abs(ob.angular_speed), f"{key}.angular_speed", "a speed")


def _magnitude(value: float, key: str) -> None:
    at_most(abs(value), key, "magnitude", f"{value:.6g}")


def _numbers(obj, where: str) -> None:
    """Every number of a config dataclass ``obj`` (and of those it holds) at key ``where``."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if is_dataclass(value):
            _numbers(value, f"{where}.{f.name}")
        elif isinstance(value, tuple) and all(isinstance(v, (int, float)) for v in value):
            for v in value:
                _magnitude(v, f"{where}.{f.name}")
        elif isinstance(value, (int, float)) and not isinstance(value, bool):
            _magnitude(value, f"{where}.{f.name}")


def _models(sc) -> None:
    c = sc.controller
    sections = {"controller.gains": c.gains, "controller.bsmc": c.bsmc,
                "controller.orfbls": c.orfbls, "controller.bls": c.bls,
                "plant.uncertainty": sc.uncertainty}
    if sc.field is not None:
        sections["obstacles.field"] = sc.field
    for where, obj in sections.items():
        _numbers(obj, where)
    for k, pulse in enumerate(sc.uncertainty.disturbances):
        _magnitude(pulse.torque, f"plant.uncertainty.disturbances[{k}].torque")
    for name, level in zip(("x", "theta", "v", "omega"), sc.sensor_noise):
        _magnitude(float(level), f"plant.sensor_noise.{name}")
    eps = sc.uncertainty.friction.coulomb_eps
    if eps * LIMITS["magnitude"].maximum < 1.0:
        raise ValueError(f"plant.uncertainty.friction.coulomb_eps: {eps:.6g} rad/s is below "
                         f"1/{LIMITS['magnitude'].maximum} (the Coulomb terms divide by it)")
    weight = float(max(np.abs(sc.graph.A).max(), np.abs(sc.graph.b).max()))
    at_most(weight, "graph", "magnitude", f"an edge or pin weight of {weight:.6g}")


def check_bounds(sc) -> None:
    """Raise ValueError naming the first key of scenario ``sc`` beyond its LIMITS bound."""
    for check in (_robots, _formation, _trajectory, _obstacles, _models):
        check(sc)
