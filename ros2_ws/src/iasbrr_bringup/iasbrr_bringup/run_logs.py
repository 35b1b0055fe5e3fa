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
Assemble the run logs the nodes write (``<out>/nodes/*.npz``) into a `RunResult`.

The arrays are combined exactly as the in-process run combines them, so the metrics of a
lockstep run and of the reference run can be compared number for number.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from iasbrr_bringup.inprocess import RunResult, lumped_uncertainty
from iasbrr_common.topics import node_kind, node_names
from .scenario import Scenario

__all__ = ["result_from_logs", "tick_latency", "timing_counts", "cpu_per_node_period",
           "missed_periods", "nodes_by_kind", "published_counts", "bag_topics",
           "lost_messages"]

KINDS = ("plant", "controller", "leader", "obstacle", "recorder")


def _load(folder: Path, fqn: str) -> dict[str, np.ndarray]:
    path = folder / (fqn.strip("/").replace("/", "__") + ".npz")
    if not path.exists():
        raise FileNotFoundError(f"no run log {path} (did node {fqn} finish?)")
    with np.load(path) as data:
        return dict(data)


def result_from_logs(sc: Scenario, folder: str | Path, wall_time_s: float) -> RunResult:
    folder = Path(folder)
    plants = [_load(folder, f"/{r}/plant") for r in sc.robot_names]
    controllers = [_load(folder, f"/{r}/controller") for r in sc.robot_names]
    leader = _load(folder, "/leader")["reference"]
    field = _load(folder, "/obstacle_field")
    steps = min(min(len(p["u"]) for p in plants), len(leader))
    fell = any(bool(p["fell"]) for p in plants)
    state = np.stack([p["state"][:steps] for p in plants], axis=1)
    leader_mod = leader[:steps] + field["leader_shift"][:steps]
    corr = field["corrections"][:steps]
    reference = np.empty((steps, sc.n, 2))
    target = np.empty((steps, sc.n, 2))
    for i in range(sc.n):
        reference[:, i] = leader_mod[:, 0] + (sc.offsets[i] + corr[:, i, 0])
        target[:, i] = leader[:steps, 0] + sc.offsets[i]
    diag = np.stack([c["diag"][:steps] for c in controllers], axis=1)
    residual = (np.stack([p["model_residual"][:steps] for p in plants], axis=1)
                if all("model_residual" in p for p in plants) else None)
    return RunResult(
        scenario=sc, t=np.arange(steps) * sc.dt, state=state,
        u=np.stack([p["u"][:steps] for p in plants], axis=1),
        motors=np.stack([c["motors"][:steps] for c in controllers], axis=1),
        diag=diag, reference=reference, target=target, leader=leader_mod,
        obstacles=field["obstacles"][:steps], steps_done=steps, wall_time_s=wall_time_s,
        fell=fell, model_residual=residual,
        xi_true=None if residual is None else lumped_uncertainty(sc, diag, residual))


def nodes_by_kind(sc: Scenario) -> dict[str, list[str]]:
    """Return the fully qualified names of a run's nodes per kind (`topics.node_kind`)."""
    fqns = [*node_names(sc.robot_names).values(), "/recorder"]
    return {kind: [f for f in fqns if node_kind(f) == kind] for kind in KINDS}


def _timed_nodes(sc: Scenario) -> list[str]:
    return [f"/{r}/{kind}" for r in sc.robot_names for kind in ("plant", "controller")] + [
        "/obstacle_field"]


def timing_counts(sc: Scenario, folder: str | Path) -> dict[str, dict[str, int]]:
    """Realtime mode: missed ticks, stale and dropped inputs per node (0 in lockstep)."""
    out: dict[str, dict[str, int]] = {"missed_ticks": {}, "stale_inputs": {},
                                      "dropped_inputs": {}}
    for fqn in _timed_nodes(sc):
        data = _load(Path(folder), fqn)
        for key in out:
            out[key][fqn] = int(data.get(key, 0))
    return out


def tick_latency(sc: Scenario, folder: str | Path) -> dict[str, dict[str, float]]:
    """
    Realtime mode: how late each node started its periods after the leader's ``/clock`` [ms].

    Median, 99th percentile and largest; periods a node missed are not counted. Wall times of
    one host: a run split over several hosts is measured on each.
    """
    folder = Path(folder)
    sent = _load(folder, "/leader").get("clock_wall")
    out = {}
    for fqn in _timed_nodes(sc):
        ticked = _load(folder, fqn).get("tick_wall")
        if sent is None or ticked is None:
            continue
        lag = ticked - sent[:len(ticked)]
        late = lag[np.isfinite(lag)] * 1e3
        if late.size:
            p50, p99, worst = np.percentile(late, [50, 99, 100])
            out[fqn] = {"p50": round(float(p50), 3), "p99": round(float(p99), 3),
                        "max": round(float(worst), 3)}
    return out


def cpu_per_node_period(sc: Scenario, folder: str | Path) -> dict[str, float]:
    """
    Return the CPU time per control period of each node kind [µs], the mean over its nodes.

    Kinds: plant, controller, leader, obstacle, recorder; a process's CPU, its DDS threads
    included, from the start of its first period to the end of its run (`ros_io.CpuMeter`),
    over its periods; the recorder's over the sim time between the first and the last /clock
    it recorded (a realtime recorder may miss some /clock: only the newest is kept). Nodes
    without a run log here (``--only``, another host) are left out, and so are kinds with
    none.
    """
    out = {}
    for kind, nodes in nodes_by_kind(sc).items():
        per_period = []
        for fqn in nodes:
            try:
                data = _load(Path(folder), fqn)
            except FileNotFoundError:
                continue
            periods = int(data.get("cpu_periods", 0))
            if "clock_span_s" in data and periods > 0:
                periods = int(round(float(data["clock_span_s"]) / sc.dt)) + 1
            if periods > 0:
                per_period.append(float(data["cpu_s"]) / periods)
        if per_period:
            out[kind] = round(1e6 * float(np.mean(per_period)), 1)
    return out


def missed_periods(sc: Scenario, folder: str | Path, steps: int) -> dict[str, tuple[int, int]]:
    """
    Realtime: per node kind, the node-periods missed and the node-periods, over ``steps``.

    Plant, controller, obstacle: the ticks their nodes skipped because they were late
    (``missed_ticks``, `timing_counts`), out of ``steps`` per node. Leader: the periods it
    skipped, never sending their ``/clock`` (its timer more than ``MAX_LAG`` periods late;
    the NaN of its ``clock_wall``), out of ``steps``: the other nodes missed those too.
    """
    folder = Path(folder)
    missed = timing_counts(sc, folder)["missed_ticks"]
    out = {}
    for kind, nodes in nodes_by_kind(sc).items():
        timed = [f for f in nodes if f in missed]
        if timed:
            out[kind] = (sum(missed[f] for f in timed), len(timed) * steps)
    sent = _load(folder, "/leader").get("clock_wall")
    skipped = 0 if sent is None else int(np.isnan(sent[:steps]).sum())
    out["leader"] = (skipped, steps)
    return out


def published_counts(folder: str | Path) -> dict[str, int]:
    """
    Count the messages published per topic by the nodes whose logs are in ``folder``.

    From their ``<node>.sent.json``, written however a node stopped.
    """
    out: dict[str, int] = {}
    for path in sorted(Path(folder).glob("*.sent.json")):
        for topic, n in json.loads(path.read_text()).items():
            out[topic] = out.get(topic, 0) + int(n)
    return out


def bag_topics(published: dict[str, int], recorded: dict[str, int]
               ) -> dict[str, dict[str, int | None]]:
    """
    Return ``{topic: {"published": n, "recorded": m}}`` for every topic either side knows.

    ``published`` is None where no node of this run (this host) publishes the topic (/rosout,
    /parameter_events, or a publisher on another host).
    """
    return {topic: {"published": published.get(topic), "recorded": recorded.get(topic, 0)}
            for topic in sorted(set(published) | set(recorded))}


def lost_messages(topics: dict[str, dict[str, int | None]]) -> dict[str, dict[str, int | None]]:
    """Return the topics whose recorded count differs from a known published count."""
    return {t: c for t, c in topics.items()
            if c["published"] is not None and c["published"] != c["recorded"]}
