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
Scenario files: one YAML describes a whole run, parsed into typed, validated dataclasses.

A scenario holds the robots and their initial states, the communication graph, the formation
offsets, the plant preset and its uncertainties, the controller and its gains, the ORFBLs sizes,
the leader's trajectory, the obstacles and potential field, the duration and the step sizes.
Every problem is reported as one `ScenarioError` naming the offending key (``controller.gains.k4:
must be a positive finite number``); unknown keys are errors, so typos never pass silently. Every
size and count is checked against `iasbrr_common.validate.LIMITS` before anything is sized by
it, and so are the places, speeds and rates of the run (`scenario_bounds`); no YAML value at any
key raises anything but `ScenarioError`.
Shipped scenarios live in ``iasbrr_bringup/config/scenarios`` and are found by name.
"""

from __future__ import annotations

import math
import re
from dataclasses import MISSING, dataclass, field as dataclass_field, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from formation_leader.graph import CommunicationGraph, GraphError
from formation_leader.trajectory import Trajectory, trajectory_from_dict, triangle_offsets
from iasbrr_control.bls import BlsConfig, BlsRates
from iasbrr_control.bsmc import BsmcGains
from iasbrr_control.ihsmc import IhsmcGains
from iasbrr_control.laws import CONTROLLERS
from iasbrr_control.learners import check_inputs
from iasbrr_control.orfbls import LearningRates, OrfblsConfig
from iasbrr_common.console import InputError
from iasbrr_common.params import meaning, unit
from iasbrr_common.validate import LIMITS, at_most, count
from iasbrr_sim.model import PLANE_X, PLANE_Y, RobotParams, planar_bg, preset
from iasbrr_sim.backend import PLANT_MODELS
from iasbrr_sim.plant import (TARGET_BALL, TARGET_BODY, Disturbance, Friction, Uncertainty,
                              true_params)
from obstacle_field.potential import FieldConfig, Obstacle, obstacles_from_list
from .scenario_bounds import check_bounds

__all__ = ["ScenarioError", "Scenario", "ControllerConfig", "load_scenario", "parse_scenario",
           "write_scenario", "shipped_scenarios", "scenario_dir", "FILEVERSION", "SCENARIO_FILE"]

FILEVERSION = 1
SCENARIO_FILE = "scenario.yaml"   # the resolved scenario in a launcher's run folder
GAMMA_MIN_FRACTION = 0.2          # |Gamma_i| must exceed this fraction of |b_theta|
LOG_BYTES_PER_ROBOT_STEP = 8 * (8 + 2 + 3 + 2 * 13 + 4)   # what the reference run logs
SOLVE_FORMS = ("distributed", "centralised")
PLANES = {"x": PLANE_X, "y": PLANE_Y}
TARGETS = {"ball": TARGET_BALL, "body": TARGET_BODY}


class ScenarioError(InputError):
    """A scenario that cannot be run; the message starts with the dotted key at fault."""


@dataclass(frozen=True)
class ControllerConfig:
    name: str                     # a key of iasbrr_control.laws.CONTROLLERS
    solve: str                    # "distributed" or "centralised"
    gains: IhsmcGains             # the IHSMC laws' gains
    orfbls: OrfblsConfig
    bsmc: BsmcGains               # the BSMC laws' gains
    bls: BlsConfig                # the BLS / ORBLS estimators

    @property
    def law(self) -> str:
        return CONTROLLERS[self.name].law


@dataclass(frozen=True)
class Scenario:
    name: str
    seed: int
    duration: float               # [s]
    control_rate: float           # [Hz]
    plant_substeps: int
    fall_limit: float             # |theta| that counts as a fall and stops the run [rad]
    robot_names: tuple[str, ...]
    initial_states: np.ndarray    # (n, 2, 4) [x, theta, v, omega] per plane
    offsets: np.ndarray           # (n, 2) formation offsets f_i [m]
    graph: CommunicationGraph
    trajectory: Trajectory
    nominal_name: str
    nominal: RobotParams
    uncertainty: Uncertainty
    sensor_noise: np.ndarray      # (4,) std of [x, theta, v, omega] measurement noise
    controller: ControllerConfig
    field: FieldConfig | None
    obstacles: tuple[Obstacle, ...]
    plant_model: str = "planar"   # the plant backend (`iasbrr_sim.backend.PLANT_MODELS`)
    # The plain data this scenario was parsed from, overrides merged and the name set:
    # `write_scenario` saves it, and `load_scenario` of that file gives this scenario back.
    data: dict[str, Any] = dataclass_field(default_factory=dict, repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.robot_names)

    @property
    def dt(self) -> float:
        return 1.0 / self.control_rate

    @property
    def steps(self) -> int:
        return int(round(self.duration * self.control_rate))


def scenario_dir() -> Path:
    """Folder of the shipped scenarios (source tree or installed share directory)."""
    here = Path(__file__).resolve().parent.parent / "config" / "scenarios"
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory  # installed layout
    return Path(get_package_share_directory("iasbrr_bringup")) / "config" / "scenarios"


def shipped_scenarios() -> list[str]:
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


# --------------------------------------------------------------------------- strict reading

@dataclass(frozen=True)
class KeyDoc:
    """One scenario key as the loader reads it: what the scenario reference lists."""

    key: str                      # dotted path; list entries as ``[]``, robot names as ``<robot>``
    kind: str                     # number, integer, string, "list of 2 numbers", mapping, list
    default: Any                  # ... (Ellipsis): required
    meaning: str
    unit: str = ""
    limit: str = ""               # the `iasbrr_common.validate.LIMITS` entry that bounds it
    choices: tuple[str, ...] = ()


class _Node:
    """
    A mapping being read, remembering its dotted path and which keys were used.

    Each read says what the key means (``doc``: meaning, unit and optionally the LIMITS entry);
    while ``trace`` is a list, every read is appended to it as a `KeyDoc` (`reference_keys`).
    """

    trace: list | None = None

    def __init__(self, data: Any, path: str) -> None:
        if not isinstance(data, dict):
            raise ScenarioError(f"{path or 'scenario'}: expected a mapping, got "
                                f"{type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def raw(self, name: str, default: Any = ..., required: bool = False, doc: tuple = (),
            kind: str = "any", choices: tuple[str, ...] = ()) -> Any:
        self.used.add(name)
        if _Node.trace is not None:        # every read, so an undocumented one is noticed
            meaning, unit, limit = (tuple(doc) + ("", "", ""))[:3]
            _Node.trace.append(KeyDoc(self.key(name), kind, ... if required else default,
                                      meaning, unit, limit, choices))
        if name in self.data:
            return self.data[name]
        if required or default is ...:
            raise ScenarioError(f"{self.key(name)}: missing")
        return default

    def number(self, name: str, default: Any = ..., *, positive: bool = False,
               nonneg: bool = False, integer: bool = False, doc: tuple = ()) -> float:
        value = self.raw(name, default, doc=doc, kind="integer" if integer else "number")
        return _number(value, self.key(name), positive=positive, nonneg=nonneg,
                       integer=integer)

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None,
               doc: tuple = ()) -> str:
        value = self.raw(name, default, doc=doc, kind="string", choices=choices or ())
        if not isinstance(value, str):
            raise ScenarioError(f"{self.key(name)}: expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise ScenarioError(f"{self.key(name)}: unknown value {value!r}; choose one of "
                                f"{', '.join(choices)}")
        return value

    def child(self, name: str, default: Any = ..., doc: tuple = ()) -> "_Node":
        return _Node(self.raw(name, default, doc=doc, kind="mapping"), self.key(name))

    def vector(self, name: str, length: int, default: Any = ..., doc: tuple = ()) -> np.ndarray:
        value = self.raw(name, default, doc=doc, kind=f"list of {length} numbers")
        return _vector(value, self.key(name), length)

    def finish(self) -> None:
        unknown = sorted(set(self.data) - self.used, key=str)
        if unknown:
            raise ScenarioError(f"{self.key(_key_text(unknown[0]))}: unknown key")


def field_key(key: str, f: Any, default: Any = MISSING) -> KeyDoc:
    """
    Return the `KeyDoc` of a config dataclass field read at ``key`` (`params.setting`).

    ``default`` is the loader's default when it is not the field's own.
    """
    kind = str(f.type)
    kind = ("list of 2 numbers" if "tuple[float, float]" in kind else
            "list of numbers" if "tuple" in kind else "integer" if kind == "int" else
            "number" if "float" in kind else "string" if kind == "str" else kind)
    default = f.default if default is MISSING else default
    default = ... if default is MISSING else default
    return KeyDoc(key, kind, list(default) if isinstance(default, tuple) else default,
                  meaning(f), unit(f), f.metadata.get("limit", ""))


def _key_text(key: Any) -> str:
    """Return a mapping key as it should appear in a one-line message (odd strings quoted)."""
    text = str(key)
    return text if re.fullmatch(r"[\w-]+", text) else repr(key)


def _number(value: Any, key: str, *, positive=False, nonneg=False, integer=False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{key}: expected a number, got {value!r}")
    try:
        math.isfinite(value)
    except OverflowError:                  # an int too large for a float (e.g. 10**400)
        raise ScenarioError(f"{key}: must be finite, got an integer of "
                            f"{value.bit_length()} bits") from None
    if not math.isfinite(value):
        raise ScenarioError(f"{key}: must be finite, got {value!r}")
    if integer and value != int(value):
        raise ScenarioError(f"{key}: expected an integer, got {value!r}")
    if positive and value <= 0:
        raise ScenarioError(f"{key}: must be positive, got {value!r}")
    if nonneg and value < 0:
        raise ScenarioError(f"{key}: must be non-negative, got {value!r}")
    return int(value) if integer else float(value)


def _checked(check, *args, **kwargs) -> Any:
    """Run a `iasbrr_common.validate` check whose ValueError becomes a ScenarioError."""
    try:
        return check(*args, **kwargs)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None


def _name(value: Any, key: str) -> str:
    """Check a robot's name: an identifier (ROS names, topics) of at most LIMITS name_chars."""
    if not isinstance(value, str):
        raise ScenarioError(f"{key}: expected a string, got {value!r}")
    _checked(at_most, len(value), key, "name_chars", f"a name of {len(value)} characters")
    if not value.isidentifier():
        raise ScenarioError(f"{key}: {value!r} is not a valid ROS name "
                            "(letters, digits, underscores)")
    return value


def _vector(value: Any, key: str, length: int) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != length:
        raise ScenarioError(f"{key}: expected a list of {length} numbers, got {value!r}")
    return np.array([_number(v, f"{key}[{i}]") for i, v in enumerate(value)])


def _dataclass_from(node: _Node, cls: type, skip: tuple[str, ...] = (), **extra: Any) -> Any:
    """Build a flat numeric/string dataclass from a node, keys named after its fields."""
    kwargs = dict(extra)
    for f in fields(cls):
        if _Node.trace is not None and f.name not in skip:
            _Node.trace.append(field_key(node.key(f.name), f, extra.get(f.name, f.default)))
        if f.name in skip or f.name not in node.data:
            continue
        value = node.raw(f.name)
        if isinstance(value, list):
            value = tuple(_number(v, f"{node.key(f.name)}[{i}]") for i, v in enumerate(value))
        elif not isinstance(value, str):
            value = _number(value, node.key(f.name), integer=isinstance(value, int)
                            and not isinstance(value, bool))
            if f.type in ("float", float):  # numpy checks fail on ints beyond int64
                value = float(value)
        kwargs[f.name] = value
    node.finish()
    try:
        return cls(**kwargs)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(_prefixed(node.path, exc, [f.name for f in fields(cls)])) from None


def _prefixed(path: str, exc: Exception, names: list[str] = ()) -> str:
    """Core validators name the field; put the scenario path in front unless they did."""
    text = str(exc)
    key, sep, rest = text.partition(" ")   # "n_inputs must be ..." -> "n_inputs: must be ..."
    if sep and re.split(r"[.\[]", key)[0] in names:
        text = f"{key}: {rest}"
    return text if text.startswith(path) else f"{path}.{text}" if path else text


# --------------------------------------------------------------------------- sections

def _plant(node: _Node,
           names: tuple[str, ...]) -> tuple[str, str, RobotParams, Uncertainty, np.ndarray]:
    model = node.string("model", "planar", choices=PLANT_MODELS, doc=(
        "the plant that simulates the robots: planar (the Lagrangian model the controller's "
        "nominal model comes from) or mujoco (3D rigid bodies, docs/plant-3d.md)", ""))
    preset_name = node.string("preset", "kugle", doc=(
        "nominal robot model (kugle or cmu): the plant's and the controller's", ""))
    try:
        nominal = preset(preset_name)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    unc = node.child("uncertainty", {}, doc=("what the true plant has and the controller's "
                                             "nominal model does not", ""))
    # Friction is a plain dataclass (the plant checks it only when building the true robot):
    # validate every coefficient here so a bad value names its key instead of failing later.
    fnode = unc.child("friction", {}, doc=("friction of the true plant", ""))
    friction = Friction(**{f.name: fnode.number(f.name, f.default, nonneg=True,
                                                positive=f.name == "coulomb_eps",
                                                doc=(meaning(f), unit(f)))
                           for f in fields(Friction)})
    fnode.finish()
    entries = unc.raw("disturbances", [], kind="list",
                      doc=("torque pulses on the true plant", "", "disturbances"))
    if not isinstance(entries, list):
        raise ScenarioError(f"{unc.key('disturbances')}: expected a list of disturbances, "
                            f"got {entries!r}")
    _checked(at_most, len(entries), unc.key("disturbances"), "disturbances",
             f"{len(entries)} disturbances")
    disturbances = []
    for k, d in enumerate(entries):
        dn = _Node(d, f"{unc.key('disturbances')}[{k}]")
        robot = dn.string("robot", doc=("the robot it acts on", ""))
        if robot not in names:
            raise ScenarioError(f"{dn.key('robot')}: unknown robot {robot!r}")
        disturbances.append(Disturbance(
            robot=names.index(robot),
            plane=PLANES[dn.string("plane", choices=tuple(PLANES), doc=("plane", ""))],
            target=TARGETS[dn.string("target", "body", choices=tuple(TARGETS),
                                     doc=("on the ball or the body", ""))],
            start=dn.number("start", nonneg=True, doc=("start time", "s")),
            duration=dn.number("duration", positive=True, doc=("duration", "s")),
            torque=dn.number("torque", doc=("torque", "N m"))))
        dn.finish()
    described = {f.name: f for f in fields(Uncertainty)}
    variations = {name: unc.number(name, 0.0, doc=(meaning(described[name]),
                                                   unit(described[name])))
                  for name in ("body_mass", "ball_mass", "com_height", "body_inertia")}
    for name, value in variations.items():
        if value <= -1.0:
            raise ScenarioError(f"{unc.key(name)}: a relative variation must be > -1 "
                                f"(the quantity would vanish), got {value!r}")
    gyro = unc.number("gyro_momentum", 0.0, doc=(meaning(described["gyro_momentum"]),
                                                 unit(described["gyro_momentum"])))
    uncertainty = Uncertainty(friction=friction, gyro_momentum=gyro,
                              disturbances=tuple(disturbances), **variations)
    unc.finish()
    noise = node.child("sensor_noise", {}, doc=("standard deviations of the seeded Gaussian "
                                                "noise on every measured state", ""))
    sensor_noise = np.array([noise.number(k, 0.0, nonneg=True, doc=(f"std of {what}", u))
                             for k, what, u in (("x", "the position", "m"),
                                                ("theta", "the tilt", "rad"),
                                                ("v", "the velocity", "m/s"),
                                                ("omega", "the tilt rate", "rad/s"))])
    noise.finish()
    node.finish()
    return model, preset_name, nominal, uncertainty, sensor_noise


def _robots(entries: Any) -> tuple[tuple[str, ...], np.ndarray]:
    if not isinstance(entries, list) or not entries:
        raise ScenarioError("robots: expected a non-empty list of robots")
    _checked(at_most, len(entries), "robots", "robots", f"{len(entries)} robots")
    names, states = [], []
    for k, entry in enumerate(entries):
        node = _Node(entry, f"robots[{k}]")
        name = _name(node.raw("name", doc=("robot name: a ROS name, also its namespace", "",
                                           "name_chars"), kind="string"), node.key("name"))
        if name in names:
            raise ScenarioError(f"{node.key('name')}: duplicate robot name {name!r}")
        names.append(name)
        init = node.child("initial", {}, doc=("initial state at t = 0", ""))
        state = np.zeros((2, 4))
        state[:, 0] = init.vector("position", 2, doc=("ball position [x, y]", "m"))
        state[:, 1] = init.vector("tilt", 2, [0.0, 0.0],
                                  doc=("tilt [theta_x, theta_y], > 0 toward +x / +y", "rad"))
        state[:, 2] = init.vector("velocity", 2, [0.0, 0.0], doc=("ball velocity", "m/s"))
        state[:, 3] = init.vector("tilt_rate", 2, [0.0, 0.0], doc=("tilt rate", "rad/s"))
        init.finish()
        node.finish()
        states.append(state)
    return tuple(names), np.array(states)


def _formation(node: _Node, names: tuple[str, ...]) -> np.ndarray:
    kind = node.string("shape", "triangle", choices=("triangle", "offsets"),
                       doc=("triangle: the triangular lattice of `side`; offsets: the table "
                            "`offsets`", ""))
    if kind == "triangle":
        side = node.number("side", 1.0, positive=True, doc=("lattice spacing (shape "
                                                            "triangle)", "m"))
        heading = node.number("heading", 0.0, doc=("rotation of the pattern, counter-clockwise "
                                                   "from +x (shape triangle)", "rad"))
        offsets = triangle_offsets(len(names), side=side, heading=heading)
    else:
        table = node.child("offsets", doc=("offset f_i of every robot by name (shape "
                                           "offsets)", ""))
        offsets = np.array([table.vector(name, 2, doc=("formation offset f_i of that robot "
                                                       "from the leader", "m"))
                            for name in names])
        table.finish()
    node.finish()
    return np.asarray(offsets, dtype=float)


def _graph(node: _Node, names: tuple[str, ...]) -> CommunicationGraph:
    edges = node.raw("edges", [], doc=("communication edges [source, target] or [source, "
                                       "target, weight]: target receives from source "
                                       "(a_ij > 0), weight 1 if left out", "-"), kind="list")
    if not isinstance(edges, list) or not all(isinstance(e, list) and len(e) in (2, 3)
                                              for e in edges):
        raise ScenarioError("graph.edges: expected a list of [source, target] or "
                            "[source, target, weight]")
    pinned = node.raw("pinned", doc=("robots that receive the leader's reference: a list of "
                                     "names (b_i = 1) or a mapping name: b_i", "-"),
                      kind="list or mapping")
    if not isinstance(pinned, (list, dict)):
        raise ScenarioError("graph.pinned: expected a list of robot names or a mapping "
                            "name: weight")
    n = len(names)                  # longer lists repeat an edge or a robot: refused unread
    if len(edges) > n * n:
        raise ScenarioError(f"graph.edges: {len(edges)} edges, but {n} robots make only "
                            f"n^2 = {n * n} ordered pairs")
    if len(pinned) > n:
        raise ScenarioError(f"graph.pinned: {len(pinned)} entries for {n} robots")
    node.finish()
    # Names are checked here, with repr: the graph's own messages print them raw (a name with a
    # newline would break the one-line error) and fail on unhashable ones (TypeError).
    for k, edge in enumerate(edges):
        for end in edge[:2]:
            if not isinstance(end, str) or end not in names:
                raise ScenarioError(f"graph: edge {k} ({edge[0]!r} -> {edge[1]!r}): unknown "
                                    f"robot {end!r}")
    for name in pinned:
        if not isinstance(name, str) or name not in names:
            raise ScenarioError(f"graph: pinned: unknown robot {name!r}")
    try:
        return CommunicationGraph.from_edges(names, [tuple(e) for e in edges], pinned)
    except (GraphError, TypeError) as exc:
        raise ScenarioError(f"graph: {exc}") from None


def _with_settings(node: _Node, name: str) -> None:
    """Return a variant's settings (`laws.Controller.settings`) over the scenario's sections."""
    node.data = dict(node.data)
    for section, values in CONTROLLERS[name].settings.items():
        given = node.data.get(section) or {}
        if isinstance(given, dict):
            merged = {**given, **values}
            for key, value in values.items():
                if isinstance(value, dict) and isinstance(given.get(key), dict):
                    merged[key] = {**given[key], **value}
            node.data[section] = merged


def _controller(node: _Node) -> ControllerConfig:
    name = node.string("name", "orfbls_ihsmc", choices=tuple(CONTROLLERS),
                       doc=("control law and estimator (a variant imposes its settings over "
                            "the sections below)", ""))
    _with_settings(node, name)
    solve = node.string("solve", "distributed", choices=SOLVE_FORMS,
                        doc=("distributed (each robot from its neighbours) or centralised "
                             "(the stacked solve of eqs. (29)-(31), in process, IHSMC laws)",
                             ""))
    if solve == "centralised" and CONTROLLERS[name].law != "ihsmc":
        raise ScenarioError(f"controller.solve: the centralised solve exists for the IHSMC laws "
                            f"only; {name} is distributed")
    gains = _dataclass_from(node.child("gains", {}, doc=("gains of the IHSMC laws", "")),
                            IhsmcGains)
    if solve == "centralised" and (gains.lean_reference != "none"
                                   or gains.nb_accel != "difference"):
        raise ScenarioError("controller.gains.lean_reference: the centralised solve has no lean "
                            "reference or neighbour-acceleration options (distributed only)")
    onode = node.child("orfbls", {}, doc=("the ORFBLs estimator", ""))
    rates = _dataclass_from(onode.child("learning_rates", {},
                                        doc=("learning rates r of eq. (35)", "")), LearningRates)
    orfbls = _dataclass_from(onode, OrfblsConfig, skip=("learning_rates",),
                             learning_rates=rates)
    bsmc = _dataclass_from(node.child("bsmc", {}, doc=("gains of the backstepping SMC laws", "")),
                           BsmcGains)
    bnode = node.child("bls", {}, doc=("the BLS and ORBLS estimators", ""))
    bls_rates = _dataclass_from(bnode.child("learning_rates", {},
                                            doc=("learning rates of the BLS", "")), BlsRates)
    bls = _dataclass_from(bnode, BlsConfig, skip=("learning_rates",), learning_rates=bls_rates)
    try:
        check_inputs(orfbls, bls)
    except ValueError as exc:
        raise ScenarioError(f"{node.path}.{exc}") from None
    node.finish()
    return ControllerConfig(name=name, solve=solve, gains=gains, orfbls=orfbls, bsmc=bsmc,
                            bls=bls)


def _obstacles(node: _Node, formation_radius: float,
               robot_radius: float) -> tuple[FieldConfig | None, tuple]:
    entries = node.raw("list", [], doc=("the obstacles, each a mapping of the obstacles.list[] "
                                        "keys", "", "obstacles"), kind="list")
    try:
        obstacles = tuple(obstacles_from_list(entries, where="obstacles.list"))
    except (ValueError, TypeError) as exc:
        raise ScenarioError(str(exc)) from None
    field_node = node.child("field", {}, doc=("the potential field, eqs. (39)-(42)", ""))
    field_cfg = _dataclass_from(field_node, FieldConfig, skip=("leader_margin",),
                                leader_margin=formation_radius, robot_radius=robot_radius)
    node.finish()
    return field_cfg, obstacles


def _check_gamma(sc: Scenario) -> None:
    """
    Refuse gains and graphs for which the control denominator of eqs. (29)-(31) nearly vanishes.

    At upright: ``Gamma_i = k3 s_ii b_x + b_theta`` (docs/design.md, "IHSMC"). With a bounded
    ``e4`` the slope of the bound scales ``k3`` down toward 0, so ``Gamma`` must then have
    ``b_theta``'s sign. The BSMC laws divide by ``b_theta`` alone, which never vanishes.
    """
    if sc.controller.law != "ihsmc":
        return
    k3 = sc.controller.gains.k3
    signs = (1.0,) if sc.controller.gains.sign_policy == "fixed" else (1.0, -1.0)
    S = sc.graph.S
    for i, name in enumerate(sc.robot_names):
        for plane in sc.nominal.planes:
            b_th, _, b_x, _ = planar_bg(plane.as_array(), 0.0, 0.0, 0.0)
            for sign in signs:
                gamma = sign * k3 * S[i, i] * b_x + b_th
                if abs(gamma) < GAMMA_MIN_FRACTION * abs(b_th):
                    raise ScenarioError(
                        f"controller.gains.k3: Gamma = k3 s_ii b_x + b_theta = {gamma:.3f} for "
                        f"{name} (s_ii = {S[i, i]:g}) is nearly zero on the {sc.nominal_name} "
                        f"plant, so the control law divides by ~0; lower k3 or the weights "
                        f"into {name}")
                if sc.controller.gains.e4_bound > 0.0 and gamma * b_th < 0.0:
                    # the bound's slope scales k3 down to 0: Gamma would pass through 0
                    raise ScenarioError(
                        f"controller.gains.e4_bound: Gamma = k3 s_ii b_x + b_theta = "
                        f"{gamma:.3f} for {name} has the opposite sign of b_theta, so the "
                        f"bounded e4 would take it through 0; lower k3 or set e4_bound: 0")


def _check_upright(sc: Scenario) -> None:
    """
    Refuse an initial tilt the run would already judge a fall: bad input, not a fall at t = 0.

    A fall is ``|theta| >= fall_limit``, as the plant checks it.
    """
    for i, state in enumerate(sc.initial_states):
        for p, tilt in enumerate(state[:, 1]):
            if not abs(tilt) < sc.fall_limit:
                raise ScenarioError(f"robots[{i}].initial.tilt[{p}]: {tilt:g} rad is already "
                                    f"past fall_limit ({sc.fall_limit:g} rad)")


def _check_size(data: Any) -> None:
    """
    Refuse a document with more values than LIMITS scenario_values, aliases counted as used.

    An alias counts each time it is used: a few lines of nested YAML aliases stand for billions
    of values (which one error message's repr would expand), and a recursive alias for
    infinitely many.
    """
    limit = LIMITS["scenario_values"].maximum
    stack, seen = [data], 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > limit:
            raise ScenarioError(f"scenario: more than {limit} keys and values (YAML aliases "
                                f"expanded)")
        if isinstance(node, dict):
            stack.extend(node)
            stack.extend(node.values())
        elif isinstance(node, (list, tuple)):
            stack.extend(node)


# --------------------------------------------------------------------------- entry points

def parse_scenario(data: Any, name: str = "scenario") -> Scenario:
    """Validate a scenario given as plain data (what ``yaml.safe_load`` returns)."""
    _check_size(data)
    root = _Node(data, "")
    version = root.number("fileversion", integer=True,
                          doc=(f"version of the scenario format: {FILEVERSION}", "-"))
    if version != FILEVERSION:
        raise ScenarioError(f"fileversion: this version reads fileversion {FILEVERSION}, "
                            f"got {version}")
    names, initial = _robots(root.raw("robots", doc=("the team, in index order", "",
                                                     "robots"), kind="list"))
    plant_model, nominal_name, nominal, uncertainty, noise = _plant(
        root.child("plant", {}, doc=("the robots' model and what the controller does not know",
                                     "")), names)
    offsets = _formation(
        root.child("formation", {}, doc=("the formation offsets f_i", "")), names)
    graph = _graph(root.child("graph", doc=("the directed communication graph", "")), names)
    try:
        trajectory = trajectory_from_dict(root.raw("trajectory", doc=(
            "the virtual leader's trajectory: `type` and that type's keys", ""), kind="mapping"))
    except (ValueError, TypeError) as exc:
        raise ScenarioError(_prefixed("trajectory", exc)) from None
    controller = _controller(root.child("controller", {}, doc=(
        "the control law, its gains and estimators", "")))
    radius = max(math.hypot(*f) for f in offsets)     # no overflow warning: bounded below
    if "obstacles" in root.data:
        section = root.child("obstacles", None, doc=(
            "obstacles and the potential field; no section: no field", ""))
        field_cfg, obstacles = _obstacles(section, radius, nominal.body_radius)
    else:
        field_cfg, obstacles = None, ()
    control_rate = root.number("control_rate", 1000.0, positive=True,
                               doc=("control rate", "Hz", "control_rate"))
    duration = root.number("duration", positive=True,
                           doc=("simulated time; at most LIMITS steps control periods", "s",
                                "duration"))
    _checked(at_most, control_rate, "control_rate", "control_rate", f"{control_rate:g} Hz")
    _checked(at_most, duration, "duration", "duration", f"{duration:g} s")
    if duration * control_rate < 1:
        raise ScenarioError("duration: shorter than one control period")
    _checked(at_most, round(duration * control_rate), "duration", "steps",
             f"{duration:g} s at {control_rate:g} Hz, {round(duration * control_rate)} periods,")
    substeps = root.number("plant_substeps", 2, positive=True, integer=True,
                           doc=("RK4 sub-steps of the plant per control period", "-",
                                "substeps"))
    _checked(count, substeps, "plant_substeps", "substeps")
    seed = root.number("seed", 0, nonneg=True, integer=True,
                       doc=("seed of the sensor noise, message loss and learner weights", "-",
                            "seed"))
    _checked(count, seed, "seed", "seed", minimum=0)
    scenario = Scenario(
        name=root.string("name", name, doc=(
            "name of the run (default: the file's name)", "")),
        seed=seed, duration=duration,
        control_rate=control_rate, plant_substeps=substeps,
        fall_limit=root.number("fall_limit", 0.5, positive=True,
                               doc=("|tilt| that counts as a fall and stops the run, < pi/2",
                                    "rad")),
        robot_names=names,
        initial_states=initial, offsets=offsets, graph=graph, trajectory=trajectory,
        nominal_name=nominal_name, nominal=nominal, uncertainty=uncertainty, sensor_noise=noise,
        controller=controller, field=field_cfg, obstacles=obstacles, plant_model=plant_model,
        data=_plain({**data, "name": root.string("name", name)}))
    root.finish()
    _checked(check_bounds, scenario)
    _check_gamma(scenario)
    log_bytes = scenario.steps * scenario.n * LOG_BYTES_PER_ROBOT_STEP
    if log_bytes > LIMITS["log_bytes"].maximum:
        raise ScenarioError(f"duration: {duration:g} s at {control_rate:g} Hz would log "
                            f"{log_bytes / 2**30:.4g} GiB for {scenario.n} robots (limit "
                            f"{LIMITS['log_bytes'].maximum / 2**30:.0f} GiB)")
    if scenario.fall_limit >= math.pi / 2:
        raise ScenarioError("fall_limit: must be below pi/2 rad (the body would lie on the "
                            "ground)")
    _check_upright(scenario)
    if plant_model == "mujoco":
        _check_mujoco(scenario)
    return scenario


def _check_mujoco(sc: Scenario) -> None:
    """Compile the scenario's robot for MuJoCo once, so a robot it refuses is a bad scenario."""
    from iasbrr_sim.mujoco_plant import ModelError, compile_robot    # MuJoCo only when used
    try:
        compile_robot(true_params(sc.nominal, sc.uncertainty), sc.uncertainty.gyro_momentum,
                      sc.dt / sc.plant_substeps)
    except ModelError as exc:
        raise ScenarioError(str(exc)) from None


def load_scenario(spec: str | Path, overrides: dict[str, Any] | None = None) -> Scenario:
    """
    Load a shipped scenario by name or a YAML file by path.

    ``overrides`` patch top-level sections (``{"controller": {"name": "ihsmc"}}`` merges into
    ``controller``).
    """
    path = Path(spec)
    if not path.suffix and not path.exists():
        path = scenario_dir() / f"{spec}.yaml"
        if not path.exists():
            raise ScenarioError(f"scenario: no shipped scenario named {spec!r}; shipped: "
                                f"{', '.join(shipped_scenarios())}")
    try:
        size = path.stat().st_size
        if size > LIMITS["scenario_bytes"].maximum:
            raise ScenarioError(f"scenario: {path} has {size} bytes, more than the limit of "
                                f"{LIMITS['scenario_bytes'].maximum} for a scenario file")
        text = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"scenario: cannot read {path}: {exc.strerror}") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"scenario: {path} is not UTF-8 text: byte {exc.start} is "
                            f"{exc.object[exc.start:exc.start + 1]!r}") from None
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, ValueError, RecursionError) as exc:
        # ValueError: a bad date (2001-13-45), !!float abc, an int of > 4300 digits;
        # RecursionError: nesting deeper than the interpreter's stack
        first = (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ScenarioError(f"scenario: {path} is not valid YAML: {first}") from None
    for key, patch in (overrides or {}).items():
        if not isinstance(data, dict):
            break                           # parse_scenario names what the document is
        if isinstance(patch, dict) and isinstance(data.get(key) or {}, dict):
            data[key] = {**(data.get(key) or {}), **patch}
        elif not isinstance(patch, dict) or key not in data:
            data[key] = patch               # (a section that is no mapping stays, and is named)
    return parse_scenario(data, name=path.stem)


def write_scenario(sc: Scenario, path: str | Path) -> Path:
    """
    Save the resolved scenario (`Scenario.data`) to ``path``.

    ``load_scenario(path)`` gives ``sc`` back, whatever overrides made it. The launcher writes
    one into every run folder (`SCENARIO_FILE`), from which the analysis of the run's bag reads
    the scenario.
    """
    path = Path(path)
    path.write_text(f"# The resolved scenario {sc.name!r}: shipped file and overrides merged.\n"
                    + yaml.safe_dump(sc.data, sort_keys=False))
    return path


def _plain(value: Any) -> Any:
    """
    Return ``value`` as data `yaml.safe_dump` writes.

    Tuples and numpy values become lists and Python numbers; mappings and lists are copied
    (the scenario keeps its own).
    """
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value
