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
Analysis of a recorded run: the bag as numpy arrays, the run's metrics, plots, a report.

ROS-free (no rclpy, no *_msgs): the bag is read with `iasbrr_recording.bag.BagReader` (mcap) and
the CDR payloads are decoded with the ``rosbags`` library. The type store is built from the
bag's OWN schemas (every channel carries its full ``ros2msg`` definition, exactly as the
recorder wrote it; parsed with ``rosbags.typesys.get_types_from_msg`` into an empty store, as
``rosbags.highlevel.AnyReader`` does), so the decoder always matches what was recorded;
schemas without a definition fall back to rosbags' built-in ``Stores.ROS2_JAZZY``. A channel
whose ``topic_type_hash`` differs from the hash of its definition is listed in
`BagData.warnings`.

What the bag holds and what it does not
---------------------------------------
Every per-period topic is stamped with the sim time ``t_k = k / control_rate`` of its period;
`load_bag` turns stamps into step indexes, keeps the first message of each (topic, step)
(duplicates are counted in `BagData.duplicates`) and lists missing steps in `BagData.gaps`.
True positions come from ``/<robot>/ground_truth`` when it exists (runs with sensor noise),
otherwise from ``/<robot>/state`` (measurement = truth without noise).

Scenario facts that no topic carries (control rate and steps, robot order, formation offsets
``f_i``, obstacles with their motion, the field's safe radii, the plant's motor limit and body
radius, ``fall_limit``, the controller and the scenario's names) come from the resolved scenario
the launcher writes into the run folder, the parent of the bag directory
(``<out>/scenario.yaml`` beside ``<out>/bag/``), read with the same loader as any scenario
(`iasbrr_bringup.scenario.load_scenario`); the run's mode comes from the bag's metadata
(``custom_data.mode``, written by the recorder). ``scenario=`` (a `Scenario`, a shipped name
or a YAML path) gives the scenario of a bag without one, e.g. one recorded by ``ros2 bag
record``. Without any `load_bag` still works (robot order sorted, control rate from the
stamps), but `run_result` raises `AnalysisError` naming what is missing.

`run_result` rebuilds the `RunResult` that `run_logs.result_from_logs` assembles from the
nodes' run logs, with the same array operations, so `inprocess.summary` gives the same numbers
as the live run (``launch_formation.py --json``). Only ``wall_time_s`` cannot be the
launcher's: it is the span of the messages' publish times (the publishers' wall clock), i.e.
the run without process start-up.

Usage (a notebook)::

    from iasbrr_studies.analysis import load_bag, run_result, write_report
    from iasbrr_bringup.inprocess import summary
    bag = load_bag("runs/p2p/bag")          # or the run folder "runs/p2p"
    bag.robots, bag.t.shape                 # ('robot_1', 'robot_2', 'robot_3'), (K,)
    xy = bag.position                       # (K, n, 2) true x, y [m]; NaN where not recorded
    s3 = bag.diag_series("S3")              # (K, n, 2) per plane x, y
    print(summary(run_result(bag), mode=bag.mode)["metrics"])
    write_report("runs/p2p", "runs/p2p/analysis")   # metrics.json, *.png, report.md

Command line: ``scripts/analyze.py BAG [--out DIR] [--json]``.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from iasbrr_common.topics import (CLOCK_TOPIC, CMD_NAMES, LEADER, LEADER_SHIFT_TOPIC,
                                  REFERENCE_TOPIC, STATE_NAMES, UNCERTAINTY_NAMES,
                                  XY_NAMES, cmd_topic, correction_topic, diag_topic,
                                  ground_truth_topic, state_topic, step_of,
                                  uncertainty_topic)

from iasbrr_recording.bag import BagReader
from iasbrr_bringup.inprocess import RunResult, summary
from iasbrr_bringup.scenario import SCENARIO_FILE, Scenario, ScenarioError, load_scenario

__all__ = ["AnalysisError", "BagData", "load_bag", "find_bag", "run_result",
           "bag_summary", "plot_paths", "plot_tilt", "plot_commands", "plot_sliding",
           "plot_errors", "plot_estimation", "write_report", "PLOTS"]

JOINT_STATE = "sensor_msgs/msg/JointState"
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)   # libyaml when available


def _read_yaml(path: Path) -> Any:
    return yaml.load(path.read_text(), Loader=_YAML_LOADER)


class AnalysisError(ScenarioError):
    """
    A bag or run folder that cannot be analysed (one line, names what is missing).

    A `ScenarioError`, so `console.run_main` turns it into one stderr line and exit code 2.
    """


# --------------------------------------------------------------------------- the bag

@dataclass
class BagData:
    """
    A bag as arrays indexed by control step ``k`` (axis 0, length K = last step + 1).

    Entries of steps a topic did not record are NaN (``present[topic]`` is False there).
    ``n`` robots in ``robots`` order (the scenario's order when the scenario is known).
    """

    path: Path                          # the bag directory (or .mcap file)
    run_dir: Path | None                # folder holding scenario.yaml, if found
    topics: dict[str, str]              # {topic: type}
    counts: dict[str, int]              # {topic: messages in the bag}
    metadata: dict[str, Any] | None     # metadata.yaml (rosbag2_bagfile_information)
    scenario: Scenario | None           # the run's scenario (None without scenario.yaml)
    mode: str                           # "lockstep" | "realtime" (bag metadata)
    robots: tuple[str, ...]             # (n,) robot names
    dt_ns: int                          # control period [ns]
    step: np.ndarray                    # (K,) int, 0..K-1
    t: np.ndarray                       # (K,) sim time k * dt [s]
    state_position: np.ndarray          # (K, n, 4) /state position [x, y, tilt_x, tilt_y]
    state_velocity: np.ndarray          # (K, n, 4) /state velocity [v_x, v_y, w_x, w_y]
    truth_position: np.ndarray | None   # (K, n, 4) /ground_truth, None without sensor noise
    truth_velocity: np.ndarray | None   # (K, n, 4)
    cmd: np.ndarray                     # (K, n, 5) /cmd effort [u_x, u_y, motor_1..3] [N m]
    diag: np.ndarray                    # (K, n, L) /controller_state position
    diag_labels: tuple[str, ...]        # (L,) "x.e1", ..., "y.u", "V"
    correction: np.ndarray              # (K, n, 3, 2) /field_correction [c, c', c''] x [x, y]
    reference: np.ndarray               # (K, 3, 2) /leader/reference [x_d, v_d, a_d] x [x, y]
    field_shift: np.ndarray             # (K, 3, 2) /leader/field_shift [c, c', c'']
    clock: np.ndarray                   # (M,) /clock sim times [s], in recorded order
    present: dict[str, np.ndarray]      # {topic: (K,) bool}
    gaps: dict[str, list[tuple[int, int]]]   # {topic: [(first, last) missing step ranges]}
    duplicates: dict[str, int]          # {topic: repeated stamps dropped}
    conflicts: dict[str, int]           # {topic: repeated stamps with different content}
    publish_span_s: float               # last - first publish time of the per-step messages
    warnings: list[str] = field(default_factory=list)
    # (K, n, 6) /<robot>/uncertainty position (UNCERTAINTY_NAMES); None if not recorded
    uncertainty: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.robots)

    @property
    def has_ground_truth(self) -> bool:
        return self.truth_position is not None

    @property
    def true_position(self) -> np.ndarray:
        """(K, n, 4) true [x, y, tilt_x, tilt_y]: ground truth if recorded, else state."""
        return self.truth_position if self.truth_position is not None else self.state_position

    @property
    def true_velocity(self) -> np.ndarray:
        return self.truth_velocity if self.truth_velocity is not None else self.state_velocity

    @property
    def position(self) -> np.ndarray:
        """(K, n, 2) true x, y [m]."""
        return self.true_position[:, :, :2]

    @property
    def tilt(self) -> np.ndarray:
        """(K, n, 2) true tilt_x, tilt_y [rad]."""
        return self.true_position[:, :, 2:4]

    @property
    def u(self) -> np.ndarray:
        """(K, n, 2) commanded planar torques u_x, u_y [N m] (before the plant's own limit)."""
        return self.cmd[:, :, :2]

    @property
    def motors(self) -> np.ndarray:
        """(K, n, 3) motor torques [N m]."""
        return self.cmd[:, :, 2:5]


def find_bag(path: str | os.PathLike) -> Path:
    """Return the bag of ``path``: a bag directory, an .mcap file or a run folder with ``bag/``."""
    p = Path(path)
    if not p.exists():
        raise AnalysisError(f"{p}: no such file or directory")
    if p.is_file():
        if p.suffix != ".mcap":
            raise AnalysisError(f"{p}: not a bag (expected a bag directory or an .mcap file)")
        return p
    if (p / "metadata.yaml").is_file() or any(p.glob("*.mcap")):
        return p
    if (p / "bag").is_dir():
        return find_bag(p / "bag")
    raise AnalysisError(f"{p}: no bag here (no metadata.yaml or .mcap, no bag/ folder)")


def _typestore(reader: BagReader, warnings: list[str]):
    """Build a rosbags type store from the bag's own ros2msg schemas (Jazzy's where missing)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from rosbags.typesys.store import TypesysError

    store = get_typestore(Stores.EMPTY)
    typs: dict = {}
    fallback: set[str] = set()
    for s in reader.summaries:
        for schema in s.schemas.values():
            if schema.encoding == "ros2msg" and schema.data:
                typs.update(get_types_from_msg(schema.data.decode("utf-8"), schema.name))
            else:
                fallback.add(schema.name)
    if fallback:
        jazzy = get_typestore(Stores.ROS2_JAZZY)
        for name in sorted(fallback):
            if name not in jazzy.fielddefs:
                warnings.append(f"type {name}: no definition in the bag nor in Jazzy's store")
                continue
            typs.setdefault(name, jazzy.fielddefs[name])
        warnings.append(f"no definition in the bag for {sorted(fallback)}: used Jazzy's")
    try:
        store.register(typs)
    except TypesysError as exc:
        raise AnalysisError(f"{reader.path}: bad message definitions: {exc}") from None
    for topic, type_name in reader.topics().items():
        want = reader.channel_metadata(topic).get("topic_type_hash", "")
        if want and type_name in store.fielddefs and store.hash_rihs01(type_name) != want:
            warnings.append(f"{topic}: topic_type_hash {want} differs from the definition's")
    return store


def _ranges(missing: np.ndarray) -> list[tuple[int, int]]:
    if missing.size == 0:
        return []
    breaks = np.nonzero(np.diff(missing) != 1)[0]
    starts = np.concatenate([[missing[0]], missing[breaks + 1]])
    ends = np.concatenate([missing[breaks], [missing[-1]]])
    return [(int(a), int(b)) for a, b in zip(starts, ends)]


def _discover_robots(topics: dict[str, str]) -> list[str]:
    import re
    names = [t.split("/")[1] for t in topics
             if re.fullmatch(r"/[^/]+/state", t) and t.split("/")[1] != LEADER]

    def natural(s: str):
        return [int(p) if p.isdigit() else p for p in re.split(r"(\d+)", s)]
    return sorted(set(names), key=natural)


def load_bag(path: str | os.PathLike, *, scenario: Scenario | str | os.PathLike | None = None
             ) -> BagData:
    """
    Read a bag (directory, .mcap file, or run folder with ``bag/``) into a `BagData`.

    ``scenario``: the run's scenario (a `Scenario`, a shipped name or a YAML path); default the
    ``scenario.yaml`` next to the bag directory, if any.
    """
    bag_path = find_bag(path)
    try:
        reader = BagReader(bag_path)
    except (OSError, ValueError, KeyError) as exc:
        raise AnalysisError(f"{bag_path}: cannot read the bag: {exc}") from None
    except Exception as exc:  # noqa: BLE001 - mcap raises its own errors on garbage
        raise AnalysisError(f"{bag_path}: cannot read the bag: {type(exc).__name__}: "
                            f"{exc}") from None
    warnings: list[str] = []
    folder = bag_path if bag_path.is_dir() else bag_path.parent
    metadata = None
    if (folder / "metadata.yaml").is_file():
        try:
            metadata = _read_yaml(folder / "metadata.yaml")
        except yaml.YAMLError as exc:
            warnings.append(f"metadata.yaml unreadable: {exc}")
    custom = ((metadata or {}).get("rosbag2_bagfile_information") or {}).get("custom_data")
    mode = str(custom.get("mode", "lockstep")) if isinstance(custom, dict) else "lockstep"
    run_dir = None
    if scenario is None and (folder.parent / SCENARIO_FILE).is_file():
        run_dir = folder.parent
        scenario = run_dir / SCENARIO_FILE
    if scenario is not None and not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    topics = reader.topics()
    discovered = _discover_robots(topics)
    if scenario is not None:
        robots = list(scenario.robot_names)
        extra = sorted(set(discovered) - set(robots))
        if extra:
            warnings.append(f"robots in the bag but not in the scenario: {extra}")
    else:
        robots = discovered
    if not robots:
        raise AnalysisError(f"{bag_path}: no /<robot>/state topic in the bag")

    per_step = {REFERENCE_TOPIC: "xyz", LEADER_SHIFT_TOPIC: "xyz"}
    for r in robots:
        per_step[state_topic(r)] = "pv"
        per_step[ground_truth_topic(r)] = "pv"
        per_step[cmd_topic(r)] = "e"
        per_step[diag_topic(r)] = "p"
        per_step[correction_topic(r)] = "xyz"
        per_step[uncertainty_topic(r)] = "p"
    optional = {t(r) for r in robots for t in (ground_truth_topic, uncertainty_topic)}
    wanted = [t for t in list(per_step) + [CLOCK_TOPIC] if t in topics]
    for t in wanted:
        if t != CLOCK_TOPIC and topics[t] != JOINT_STATE:
            raise AnalysisError(f"{bag_path}: {t} is {topics[t]}, expected {JOINT_STATE}")
    store = _typestore(reader, warnings)
    stamps: dict[str, list[int]] = {t: [] for t in wanted}
    values: dict[str, list[np.ndarray]] = {t: [] for t in wanted}
    labels: dict[str, tuple[str, ...]] = {}
    pub_first, pub_last = None, None
    try:
        for m in reader.messages(wanted):
            msg = store.deserialize_cdr(m.data, m.type_name)
            if m.topic == CLOCK_TOPIC:
                stamps[m.topic].append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
                continue
            kind = per_step[m.topic]
            stamps[m.topic].append(msg.header.stamp.sec * 1_000_000_000
                                   + msg.header.stamp.nanosec)
            names = tuple(msg.name)
            have = labels.setdefault(m.topic, names)
            if have != names:
                raise AnalysisError(f"{bag_path}: {m.topic} changes its names from {have} "
                                    f"to {names}")
            if kind == "pv":
                values[m.topic].append(np.concatenate([msg.position, msg.velocity]))
            elif kind == "e":
                values[m.topic].append(np.asarray(msg.effort, dtype=float))
            elif kind == "p":
                values[m.topic].append(np.asarray(msg.position, dtype=float))
            else:
                values[m.topic].append(np.stack([msg.position, msg.velocity, msg.effort]))
            if m.publish_time_ns > 0:
                pub_first = m.publish_time_ns if pub_first is None else min(pub_first,
                                                                            m.publish_time_ns)
                pub_last = m.publish_time_ns if pub_last is None else max(pub_last,
                                                                          m.publish_time_ns)
    except AnalysisError:
        raise
    except Exception as exc:  # noqa: BLE001 - a corrupt chunk or payload
        raise AnalysisError(f"{bag_path}: cannot decode the bag: {type(exc).__name__}: "
                            f"{exc}") from None

    expected = {"pv": STATE_NAMES, "e": CMD_NAMES, "xyz": XY_NAMES}
    for t, names in labels.items():
        want = UNCERTAINTY_NAMES if t in optional and per_step[t] == "p" else \
            expected.get(per_step[t])
        if want is not None and names != want:
            raise AnalysisError(f"{bag_path}: {t} has names {names}, expected {want}")

    # Control period: the scenario's, else the most common difference of the reference stamps.
    if scenario is not None:
        dt_ns = int(round(1e9 * scenario.dt))
    else:
        base = next((t for t in [REFERENCE_TOPIC] + wanted
                     if t != CLOCK_TOPIC and len(set(stamps[t])) > 1), None)
        if base is None:
            raise AnalysisError(f"{bag_path}: too few stamped messages to find the control "
                                f"period (and no {SCENARIO_FILE} next to the bag)")
        diffs = np.diff(np.unique(np.array(stamps[base], dtype=np.int64)))
        vals, counts = np.unique(diffs, return_counts=True)
        dt_ns = int(vals[np.argmax(counts)])
    steps_of = {t: np.array([step_of(s // 1_000_000_000, s % 1_000_000_000, dt_ns)
                             for s in stamps[t]], dtype=np.int64)
                for t in wanted if t != CLOCK_TOPIC}
    for t, ks in steps_of.items():
        off = int(np.count_nonzero(ks * dt_ns != np.array(stamps[t], dtype=np.int64)))
        if off:
            warnings.append(f"{t}: {off} stamps are not multiples of the period {dt_ns} ns")
        if ks.size and ks.min() < 0:
            raise AnalysisError(f"{bag_path}: {t} has stamps before t = 0")
    last = max((int(ks.max()) for ks in steps_of.values() if ks.size), default=-1)
    K = last + 1
    present: dict[str, np.ndarray] = {}
    gaps: dict[str, list[tuple[int, int]]] = {}
    dups: dict[str, int] = {}
    conflicts: dict[str, int] = {}
    dense: dict[str, np.ndarray] = {}
    for t, ks in steps_of.items():
        if not ks.size:
            continue
        vals = np.stack(values[t])
        first = np.zeros(K, dtype=bool)
        arr = np.full((K,) + vals.shape[1:], np.nan)
        n_dup = n_conf = 0
        for j, k in enumerate(ks):
            if first[k]:
                n_dup += 1
                if not np.array_equal(arr[k], vals[j], equal_nan=True):
                    n_conf += 1
                continue
            first[k] = True
            arr[k] = vals[j]
        present[t], dense[t] = first, arr
        if n_dup:
            dups[t] = n_dup
        if n_conf:
            conflicts[t] = n_conf
        missing = np.nonzero(~first[:int(ks.max()) + 1])[0]
        if missing.size:
            gaps[t] = _ranges(missing)
    for t in per_step:
        if t not in present and t not in optional:
            gaps[t] = [(0, K - 1)] if K else []
            present[t] = np.zeros(K, dtype=bool)
    n = len(robots)

    def robot_stack(topic_of, width: tuple[int, ...]) -> np.ndarray:
        out = np.full((K, n) + width, np.nan)
        for i, r in enumerate(robots):
            if topic_of(r) in dense:
                got = dense[topic_of(r)]
                if got.shape[1:] != width:
                    raise AnalysisError(f"{bag_path}: {topic_of(r)} carries {got.shape[1:]} "
                                        f"values per message, expected {width}")
                out[:, i] = got
        return out

    def leader_arr(topic: str) -> np.ndarray:
        return dense[topic] if topic in dense else np.full((K, 3, 2), np.nan)

    diag_labels = next((labels[diag_topic(r)] for r in robots if diag_topic(r) in labels), ())
    for r in robots:
        if diag_topic(r) in labels and labels[diag_topic(r)] != diag_labels:
            raise AnalysisError(f"{bag_path}: {diag_topic(r)} labels differ from the others'")
    has_truth = any(ground_truth_topic(r) in dense for r in robots)
    if has_truth and not all(ground_truth_topic(r) in dense for r in robots):
        warnings.append("only some robots recorded /ground_truth")
    has_xi = all(uncertainty_topic(r) in dense for r in robots)
    state = robot_stack(state_topic, (8,))
    truth = robot_stack(ground_truth_topic, (8,)) if has_truth else None
    if not any(state_topic(r) in dense for r in robots):
        raise AnalysisError(f"{bag_path}: no /<robot>/state message in the bag")
    return BagData(
        path=bag_path, run_dir=run_dir,
        topics=topics, counts=reader.counts(), metadata=metadata, scenario=scenario, mode=mode,
        robots=tuple(robots), dt_ns=dt_ns, step=np.arange(K), t=np.arange(K) * (dt_ns * 1e-9)
        if scenario is None else np.arange(K) * scenario.dt,
        state_position=state[:, :, :4], state_velocity=state[:, :, 4:],
        truth_position=None if truth is None else truth[:, :, :4],
        truth_velocity=None if truth is None else truth[:, :, 4:],
        cmd=robot_stack(cmd_topic, (len(CMD_NAMES),)),
        diag=robot_stack(diag_topic, (len(diag_labels),)), diag_labels=diag_labels,
        correction=robot_stack(correction_topic, (3, 2)),
        reference=leader_arr(REFERENCE_TOPIC), field_shift=leader_arr(LEADER_SHIFT_TOPIC),
        clock=np.array(stamps.get(CLOCK_TOPIC, []), dtype=np.int64) * 1e-9,
        present=present, gaps=gaps, duplicates=dups, conflicts=conflicts,
        publish_span_s=((pub_last - pub_first) * 1e-9 if pub_first is not None else 0.0),
        warnings=warnings,
        uncertainty=robot_stack(uncertainty_topic, (len(UNCERTAINTY_NAMES),)) if has_xi
        else None)


# --------------------------------------------------------------------------- RunResult

def _contiguous(present: np.ndarray) -> int:
    """Return the number of leading recorded steps (0, 1, ... without a hole)."""
    holes = np.nonzero(~present)[0]
    return int(holes[0]) if holes.size else int(present.size)


def run_result(data: BagData, scenario=None, *, wall_time_s: float | None = None) -> RunResult:
    """
    Return the `RunResult` `run_logs.result_from_logs` builds for this run, from the bag alone.

    ``scenario``: a `Scenario` (``load_scenario(...)``); default the bag's (`load_bag`).
    ``wall_time_s``: default the publish-time span of the bag.
    """
    from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X
    from iasbrr_sim.omniwheel import Omniwheels, saturate_planar

    sc = scenario if scenario is not None else data.scenario
    if sc is None:
        raise AnalysisError(f"{data.path}: no {SCENARIO_FILE} next to the bag: the formation "
                            f"offsets f_i, obstacles, scenario and controller names are not "
                            f"in the bag; give the scenario the run was started from")
    names = tuple(sc.robot_names)
    missing = [r for r in names if r not in data.robots]
    if missing:
        raise AnalysisError(f"{data.path}: the bag has no topics of robots {missing}")
    if abs(data.dt_ns - int(round(1e9 * sc.dt))) > 0:
        raise AnalysisError(f"{data.path}: control period {data.dt_ns} ns in the bag, "
                            f"{sc.dt * 1e9:.0f} ns in the scenario")
    idx = [data.robots.index(r) for r in names]
    pos_topic = ground_truth_topic if data.has_ground_truth else state_topic
    # The plant logs state 0..k and the k commands it applied: states recorded - 1 periods.
    plant_steps = [_contiguous(data.present[pos_topic(r)]) - 1 for r in names]
    steps = min(min(plant_steps), int(sc.steps))
    if steps < 1:
        raise AnalysisError(f"{data.path}: fewer than 2 states recorded")
    needed = [REFERENCE_TOPIC, LEADER_SHIFT_TOPIC] + [t(r) for r in names for t in
                                                      (cmd_topic, diag_topic, correction_topic)]
    for t in needed:
        have = data.present.get(t)
        if have is None or have.size < steps or not have[:steps].all():
            holes = _ranges(np.nonzero(~have[:steps])[0]) if have is not None and have.size \
                else [(0, steps - 1)]
            if have is not None and have.size < steps:
                holes = holes + [(have.size, steps - 1)]
            shown = ", ".join(f"{a}-{b}" if a != b else f"{a}" for a, b in holes[:5])
            raise AnalysisError(f"{data.path}: {t} misses steps {shown} of 0-{steps - 1}; "
                                f"the run cannot be rebuilt from this bag")
    pos, vel = data.true_position, data.true_velocity
    state = np.empty((steps, len(names), 2, 4))
    for j, i in enumerate(idx):
        state[:, j, :, STATE_X] = pos[:steps, i, 0:2]
        state[:, j, :, STATE_THETA] = pos[:steps, i, 2:4]
        state[:, j, :, STATE_V] = vel[:steps, i, 0:2]
        state[:, j, :, STATE_OMEGA] = vel[:steps, i, 2:4]
    fall_limit = float(sc.fall_limit)
    fell = False
    for j, i in enumerate(idx):
        last = plant_steps[j]                  # the plant's last state
        if not np.all(np.abs(pos[last, i, 2:4]) < fall_limit):
            fell = True
    # The plant applies the command through its own motor limit (plant_node.apply).
    nominal = sc.nominal
    p2m, tau_max = Omniwheels.from_params(nominal).planar_to_motor, nominal.tau_max
    u = np.empty((steps, len(names), 2))
    scratch = np.zeros(3)
    for j, i in enumerate(idx):
        for k in range(steps):
            uk = data.cmd[k, i, :2].copy()
            saturate_planar(uk, p2m, tau_max, scratch)
            u[k, j] = uk
    motors = data.cmd[:steps][:, idx, 2:5]
    n_diag = (len(data.diag_labels) - 1) // 2
    diag = data.diag[:steps][:, idx, :2 * n_diag].reshape(steps, len(names), 2, n_diag)
    leader = data.reference[:steps]
    leader_mod = leader + data.field_shift[:steps]
    corr = data.correction[:steps][:, idx]
    offsets = np.asarray(sc.offsets, dtype=float)
    reference = np.empty((steps, len(names), 2))
    target = np.empty((steps, len(names), 2))
    for j in range(len(names)):
        reference[:, j] = leader_mod[:, 0] + (offsets[j] + corr[:, j, 0])
        target[:, j] = leader[:steps, 0] + offsets[j]
    # Obstacle centres as the obstacle node computes them, step by step.
    obstacles = np.zeros((steps, len(sc.obstacles), 2))
    dt = 1.0 / sc.control_rate
    if sc.obstacles:
        for k in range(steps):
            obstacles[k] = np.array([o.positions(k * dt) for o in sc.obstacles],
                                    dtype=float).reshape(-1, 2)
    # The plants' ground truth of the learner (`iasbrr_sim.plant_node`), when recorded.
    xi = residual = None
    if data.uncertainty is not None and all(data.present[uncertainty_topic(r)][:steps].all()
                                            for r in names):
        unc = data.uncertainty[:steps][:, idx]
        xi = unc[..., 0:2]
        residual = np.stack([unc[..., 2:4], unc[..., 4:6]], axis=-1)
    return RunResult(
        scenario=sc, t=np.arange(steps) * sc.dt, state=state, u=u, motors=motors, diag=diag,
        reference=reference, target=target, leader=leader_mod, obstacles=obstacles,
        steps_done=steps, wall_time_s=float(data.publish_span_s if wall_time_s is None
                                            else wall_time_s), fell=fell,
        model_residual=residual, xi_true=xi)


def coverage(result: RunResult) -> dict[str, Any]:
    """
    Return how much of its scenario a recorded run covers.

    ``scenario_time_s`` (the scenario's duration), and ``cut_short`` when the bag ends before it
    (the run was stopped, or a robot fell); ``sim_time_s`` of the summary is the time covered.
    """
    sc = result.scenario
    return {"scenario_time_s": float(sc.steps * sc.dt),
            "cut_short": bool(result.steps_done < int(sc.steps))}


def bag_summary(data: BagData, scenario=None, *, mode: str | None = None,
                wall_time_s: float | None = None) -> dict[str, Any]:
    """
    Return the ``--json`` object of the run.

    `inprocess.summary` of `run_result`, with `coverage`.
    """
    result = run_result(data, scenario, wall_time_s=wall_time_s)
    if mode is None:
        mode = data.mode
    return {**summary(result, mode=mode), **coverage(result)}


# --------------------------------------------------------------------------- plots

def _figure(*args, **kwargs):
    from matplotlib.figure import Figure       # no pyplot: no global state, Agg on savefig
    return Figure(*args, **kwargs)


def _colors(n: int) -> list:
    import matplotlib
    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def plot_paths(result: RunResult, n_snapshots: int = 6):
    """
    Plot the XY paths of the leader and the robots (paper Figs. 5, 6).

    With the formation triangle at ``n_snapshots`` instants, the obstacles and their safe radius
    ``r + R + rho0_oa``.
    """
    from matplotlib.patches import Circle, Polygon
    sc = result.scenario
    fig = _figure(figsize=(8.0, 7.0), layout="constrained")
    ax = fig.add_subplot()
    N = len(result.t)
    snaps = np.unique(np.linspace(0, N - 1, max(2, n_snapshots)).round().astype(int))
    colors = _colors(sc.n)
    pos = result.state[:, :, :, 0]                      # (N, n, 2)
    field = sc.field
    for j, o in enumerate(sc.obstacles):
        centre = result.obstacles[:, j]
        moving = np.ptp(centre, axis=0).max() > 1e-9
        if moving:
            ax.plot(centre[:, 0], centre[:, 1], ":", color="firebrick", lw=1)
        for s_i, k in enumerate(snaps if moving else snaps[-1:]):
            alpha = 0.25 + 0.6 * (s_i + 1) / len(snaps) if moving else 0.8
            ax.add_patch(Circle(centre[k], o.radius, color="firebrick", alpha=alpha, lw=0,
                                label="obstacle" if (j == 0 and s_i == 0) else None))
            if field is not None:
                ax.add_patch(Circle(centre[k], field.obstacle_safe_radius(o.radius),
                                    fill=False, ls="--", color="firebrick", alpha=alpha, lw=0.8,
                                    label="safe radius r + R + ρ₀" if (j == 0 and s_i == 0)
                                    else None))
        ax.annotate(o.name, centre[-1], ha="center", va="center", fontsize=8,
                    color="white", weight="bold", zorder=6)
    ax.plot(result.leader[:, 0, 0], result.leader[:, 0, 1], color="black", lw=1.5,
            label="leader (incl. field shift)")
    target0 = result.target[:, 0] - np.asarray(sc.offsets, dtype=float)[0]     # x_d
    if np.abs(target0 - result.leader[:, 0]).max() > 1e-6:
        ax.plot(target0[:, 0], target0[:, 1], color="gray", lw=1, ls="--",
                label="leader x_d (no shift)")
    for i, name in enumerate(sc.robot_names):
        ax.plot(pos[:, i, 0], pos[:, i, 1], color=colors[i], lw=1.3, label=name)
        ax.plot(*pos[0, i], "o", color=colors[i], ms=5)
        ax.plot(*pos[-1, i], "s", color=colors[i], ms=5)
    span = max(np.ptp(pos[:, :, 0]), np.ptp(pos[:, :, 1]), 1e-9)
    # Snapshot times, one label per place: instants whose formations sit together (a team
    # that has stopped) share one label, "15, 20, 25 s", beside the first of them.
    groups: list[tuple[np.ndarray, list[float], float]] = []
    for s_i, k in enumerate(snaps):
        where = pos[k].mean(axis=0)
        near = [g for g in groups if np.linalg.norm(where - g[0]) < 0.08 * span]
        if near:
            near[0][1].append(result.t[k])
        else:
            groups.append((where, [result.t[k]], 0.3 + 0.7 * s_i / max(1, len(snaps) - 1)))
    for where, times, shade in groups:
        ax.annotate(", ".join(f"{t:.3g}" for t in times) + " s", where, fontsize=7,
                    ha="left", va="bottom", xytext=(6, 6), textcoords="offset points",
                    color=(0, 0, 0, max(shade, 0.6)), zorder=5,
                    bbox=dict(boxstyle="round,pad=0.15", fc="white", ec="none", alpha=0.7))
    for s_i, k in enumerate(snaps):
        shade = 0.3 + 0.7 * s_i / max(1, len(snaps) - 1)
        if sc.n >= 2:
            ax.add_patch(Polygon(pos[k], closed=True, fill=False, color=(0, 0, 0, shade),
                                 lw=1.0, label="formation" if s_i == 0 else None))
        ax.plot(*result.leader[k, 0], "x", color="black", ms=6,
                label="leader at the snapshots" if s_i == 0 else None)
    if sc.n >= 2:
        ax.add_patch(Polygon(result.target[-1], closed=True, fill=False, ls=":", color="green",
                             lw=1.2, label="formation target (end)"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{sc.name} ({sc.controller.name}): XY paths (o start, ■ end), "
                 f"formation at {len(snaps)} instants")
    ax.legend(loc="best", fontsize=8)
    return fig


def robust_limits(t: np.ndarray, values: np.ndarray, settle_s: float = 0.5,
                  spread: float = 3.0) -> tuple[float, float] | None:
    """
    Return y-limits that show the run rather than its start-up spike, or None.

    The 0.5-99.5 % range of the values after ``settle_s`` (at most a tenth of the run), padded by
    10 %; None when the whole range is within ``spread`` times that (nothing to hide).
    """
    v = np.asarray(values, dtype=float)
    later = v[t >= min(settle_s, 0.1 * t[-1])] if t.size else v
    later = later[np.isfinite(later)]
    if later.size < 2:
        return None
    lo, hi = np.percentile(later, [0.5, 99.5])
    width = max(hi - lo, 1e-12)
    full = np.nanmax(v) - np.nanmin(v)
    if full <= spread * width:
        return None
    return lo - 0.1 * width, hi + 0.1 * width


def _per_robot_rows(result: RunResult, series: list[tuple[str, np.ndarray]], title: str,
                    robust: bool = False):
    """
    Plot one subplot per (ylabel, (N, n) array), a line per robot, shared time axis.

    With ``robust``, an axis whose start-up spike would flatten the rest is limited to
    `robust_limits` and says so.
    """
    sc = result.scenario
    fig = _figure(figsize=(9.0, max(3.6, 2.4 * len(series) + 0.6)), layout="constrained")
    axes = fig.subplots(len(series), 1, sharex=True, squeeze=False)[:, 0]
    colors = _colors(sc.n)
    for ax, (label, values) in zip(axes, series):
        for i, name in enumerate(sc.robot_names):
            ax.plot(result.t, values[:, i], color=colors[i], lw=1.0, label=name)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        limits = robust_limits(result.t, values) if robust else None
        if limits is not None:
            ax.set_ylim(*limits)
            ax.text(0.99, 0.04, f"start-up peak {np.abs(values).max():.3g} clipped",
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=7,
                    color="gray")
    axes[0].legend(loc="best", fontsize=8, ncols=min(sc.n, 4))
    axes[-1].set_xlabel("time t [s]")
    fig.suptitle(f"{sc.name} ({sc.controller.name}): {title}")
    return fig


def plot_tilt(result: RunResult):
    """Tilt angles of every robot over time."""
    tilt = result.state[:, :, :, 1]
    return _per_robot_rows(result, [("tilt θ_x (x plane) [rad]", tilt[:, :, 0]),
                                    ("tilt θ_y (y plane) [rad]", tilt[:, :, 1])],
                           "tilt angles")


def plot_commands(result: RunResult):
    """Plot the applied planar torques and the largest motor torque of every robot over time."""
    peak = np.abs(result.motors).max(axis=2)
    fig = _per_robot_rows(result, [("u_x [N m]", result.u[:, :, 0]),
                                   ("u_y [N m]", result.u[:, :, 1]),
                                   ("max |motor torque| [N m]", peak)],
                          "commands (after the motor limit)")
    tau_max = getattr(getattr(result.scenario, "nominal", None), "tau_max", None)
    if tau_max is not None:
        ax = fig.axes[2]
        ax.axhline(tau_max, color="gray", ls="--", lw=1, label=f"motor limit {tau_max:.3g} N m")
        ax.legend(loc="best", fontsize=8)
    return fig


def plot_sliding(result: RunResult):
    """Plot the sliding surface S3 and the ORFBLs estimate xi_hat, per plane, over time."""
    from iasbrr_control.ihsmc import DIAG_NAMES
    s3, xi = DIAG_NAMES.index("S3"), DIAG_NAMES.index("xi_hat")
    d = result.diag
    return _per_robot_rows(result, [
        ("S3, x plane [rad/s]", d[:, :, 0, s3]), ("S3, y plane [rad/s]", d[:, :, 1, s3]),
        ("ξ̂, x plane [rad/s²]", d[:, :, 0, xi]), ("ξ̂, y plane [rad/s²]", d[:, :, 1, xi])],
        "sliding surface S3 and ORFBLs estimate ξ̂ (units of Ṡ3)", robust=True)


def plot_errors(result: RunResult):
    """
    Plot the distances to the tracked reference x* (with field shifts) and the formation target.

    The formation target is x_d + f_i; one panel when they are the same (no field shift in the
    run).
    """
    pos = result.state[:, :, :, 0]
    tracking = np.linalg.norm(pos - result.reference, axis=2)
    formation = np.linalg.norm(pos - result.target, axis=2)
    if np.abs(result.reference - result.target).max(initial=0.0) < 1e-9:
        return _per_robot_rows(result, [("position error [m]", formation)],
                               "position error |x − (x_d + f_i)|\n(no field shift: the "
                               "tracked reference is the formation target)")
    return _per_robot_rows(result, [("tracking error [m]", tracking),
                                    ("formation error [m]", formation)],
                           "position errors\ntracking |x − x*| (x* with the field "
                           "shifts), formation |x − (x_d + f_i)|")


def plot_estimation(result: RunResult):
    """
    Plot the estimate xi_hat over the lumped uncertainty xi_true it should cancel.

    Per robot and plane (a flat line when the run recorded no ground truth).
    """
    sc = result.scenario
    truth = result.xi_true
    fig = _figure(figsize=(9.0, 2.2 * sc.n + 0.6), layout="constrained")
    axes = fig.subplots(sc.n, 2, sharex=True, squeeze=False)
    for i, name in enumerate(sc.robot_names):
        for p, plane in enumerate(XY_NAMES):
            ax = axes[i, p]
            if truth is not None:
                ax.plot(result.t, truth[:, i, p], color="0.55", lw=1.0, label="ξ true")
            ax.plot(result.t, result.xi_hat[:, i, p], color="C3", lw=1.0, label="ξ̂ estimate")
            ax.set_ylabel(f"{name}, {plane} plane")
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time t [s]")
    fig.suptitle(f"{sc.name} ({sc.controller.name}): estimate ξ̂ over the lumped uncertainty "
                 f"ξ (units of the sliding variable's rate)"
                 + ("" if truth is not None else "; no ground truth recorded"))
    return fig


PLOTS = {"paths": plot_paths, "tilt": plot_tilt, "commands": plot_commands,
         "sliding": plot_sliding, "estimation": plot_estimation, "errors": plot_errors}


# --------------------------------------------------------------------------- report

def _fmt(v: Any) -> str:
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if not math.isfinite(v):
            return "–"
        return f"{v:.6g}"
    return str(v)


def _markdown(report: dict[str, Any], data: BagData, sc, images: dict[str, str]) -> str:
    m, tm = report["metrics"], report["tilt_metrics"]
    lines = [f"# Run analysis: {report['scenario']}", "",
             f"Bag `{data.path}`" + (f", scenario `{data.run_dir / SCENARIO_FILE}`"
                                     if data.run_dir else ""), "",
             "| | |", "|---|---|",
             f"| scenario | {report['scenario']} |",
             f"| controller | {report['controller']} |", f"| mode | {report['mode']} |",
             f"| robots | {', '.join(sc.robot_names)} |",
             f"| steps | {report['steps']} ({report['sim_time_s']:.3f} s simulated) |",
             f"| covered | {report['sim_time_s']:.3f} s of the scenario's "
             f"{report['scenario_time_s']:.3f} s"
             + (": **cut short** (the run stopped early)" if report["cut_short"] else "")
             + " |",
             f"| wall time | {report['wall_time_s']:.2f} s (publish-time span of the bag), "
             f"real-time factor {report['real_time_factor']:.3g} |",
             f"| ground truth | {'yes (sensor noise on)' if data.has_ground_truth else 'no'} |",
             f"| fell | {_fmt(report['fell'])} |", "",
             "## Metrics", "",
             "| | ISE [m² s] | IAE [m s] | ITAE [m s²] | ITSE [m² s²] | max \\|tilt\\| [rad] "
             "| final error [cm] |", "|---|---|---|---|---|---|---|",
             f"| **team** | {_fmt(m['ISE'])} | {_fmt(m['IAE'])} | {_fmt(m['ITAE'])} | "
             f"{_fmt(m['ITSE'])} | {_fmt(report['max_abs_tilt_rad'])} | "
             f"{report['final_formation_error_m'] * 100:.3f} |"]
    for r in report["robots"]:
        lines.append(f"| {r['name']} | {_fmt(r['ISE'])} | {_fmt(r['IAE'])} | "
                     f"{_fmt(r['ITAE'])} | {_fmt(r['ITSE'])} | {_fmt(r['max_abs_tilt_rad'])} "
                     f"| {r['final_position_error_m'] * 100:.3f} |")
    lines += ["", f"Tilt indexes [rad]: ISE {_fmt(tm['ISE'])}, IAE {_fmt(tm['IAE'])}, "
              f"ITAE {_fmt(tm['ITAE'])}, ITSE {_fmt(tm['ITSE'])}.",
              f"Minimum robot distance {_fmt(report['min_robot_distance_m'])} m (centres), "
              f"minimum obstacle clearance {_fmt(report['min_obstacle_distance_m'])} m "
              f"(body to obstacle edge).", "", f"*{report['metrics_definition']}*", "",
              "Numbers as in `metrics.json` (the `--json` contract of `simulate.py` / "
              "`launch_formation.py`).", "", "## Figures", ""]
    captions = {"paths": "XY paths, formation snapshots, obstacles and safe radii",
                "tilt": "Tilt angles", "commands": "Commands", "sliding": "S3 and ξ̂",
                "errors": "Position errors"}
    for key, file in images.items():
        lines += [f"### {captions.get(key, key)}", "", f"![{captions.get(key, key)}]({file})",
                  ""]
    lines += ["## Bag", "", "| topic | messages |", "|---|---|"]
    lines += [f"| `{t}` | {c} |" for t, c in sorted(data.counts.items())]
    notes = []
    for t, rs in sorted(data.gaps.items()):
        shown = ", ".join(f"{a}-{b}" if a != b else str(a) for a, b in rs[:8])
        notes.append(f"`{t}` misses steps {shown}" + (" ..." if len(rs) > 8 else ""))
    notes += [f"`{t}`: {c} repeated stamps dropped" for t, c in sorted(data.duplicates.items())]
    notes += data.warnings
    if notes:
        lines += ["", "Notes:", ""] + [f"* {x}" for x in notes]
    return "\n".join(lines) + "\n"


def write_report(bag_path: str | os.PathLike | BagData, out_dir: str | os.PathLike, *,
                 scenario: Scenario | str | os.PathLike | None = None, mode: str | None = None,
                 dpi: int = 120) -> Path:
    """
    Analyse a bag (a path for `load_bag`, or a loaded `BagData`) into ``out_dir``.

    Write ``metrics.json``, one PNG per `PLOTS` entry and ``report.md`` (returned) to ``out_dir``.
    """
    from iasbrr_common.console import dump_json
    data = (bag_path if isinstance(bag_path, BagData)
            else load_bag(bag_path, scenario=scenario))
    result = run_result(data, scenario if isinstance(scenario, Scenario) else None)
    sc = result.scenario
    if mode is None:
        mode = data.mode
    report = {**summary(result, mode=mode), **coverage(result)}
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise AnalysisError(f"{out}: cannot create: {exc.strerror}") from None
    (out / "metrics.json").write_text(dump_json(report) + "\n")
    images = {}
    for key, plot in PLOTS.items():
        fig = plot(result)
        file = f"{key}.png"
        fig.savefig(out / file, dpi=dpi)
        images[key] = file
    path = out / "report.md"
    path.write_text(_markdown(report, data, sc, images))
    return path
