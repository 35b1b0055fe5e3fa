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
The launcher: the nodes of a scenario in their processes, watched, with progress and metrics.

It writes the run's parameters file, starts the 2n + 2 nodes (or the ``--only`` subset) with
the project's localhost-only DDS environment, shows sim time and real-time factor from
``/clock``, and at the end assembles the nodes' run logs into the same metrics the in-process
run prints. Ctrl-C / SIGTERM stop every child by PID (exit 130 / 143).

Placement (``compose``, `place`): ``none``, the design's default, runs every node as its own
process (its own executable, as ``ros2 run`` would); ``robot`` runs each robot's plant and
controller in one container process (`iasbrr_bringup.container`) beside the leader, obstacle
and recorder processes; ``all`` runs every node but the recorder in one container. The nodes,
their names, parameters, topics and run logs are the same in every placement.

Crash policy: a process that exits with an error or is killed (any signal, SIGKILL included)
is noticed at the next poll (every ``poll_s``, 50 ms) and stops the whole run: `NodeFailed`
names the node (a container: the container and its nodes), the reason (exit code, fall, or the
signal) and shows the last lines of its log; the recorder is stopped first, while the
surviving nodes still run, then the others, so the bag holds everything they published and is
finalised. There is no "keep going" policy: see docs/design-distributed.md.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from iasbrr_common.sched import DEFAULT_PRIORITY, check_priority, fifo_unavailable

from iasbrr_recording.bag import BagReader
from .dds import localhost_env, network_env, unique_domain_id, user_domain_id
from .node_params import NodeSpec, node_specs, write_params_file
from .run_logs import bag_topics, published_counts
from .scenario import SCENARIO_FILE, Scenario, write_scenario
from .security import check_security_env
from .shm import Cleaned, clean_dead_segments

__all__ = ["Launch", "NodeFailed", "PLACEMENTS", "RECORD_VIA", "place", "select_nodes"]

PLACEMENTS = ("none", "robot", "all")
# How a lockstep recorder gets the per-period topics: through each process's tap (one message
# per process and period, `iasbrr_common.tap`) or by subscribing to every topic.
RECORD_VIA = ("tap", "topics")

STOP_GRACE_S = 5.0
SHUTDOWN_GRACE_S = 10.0     # a node that wrote its run log and is still alive this long is hung


class NodeFailed(RuntimeError):
    """A node exited with an error; the message names it and shows its last log lines."""


def select_nodes(specs: list[NodeSpec], only: list[str] | None) -> list[NodeSpec]:
    """
    Return the specs of the nodes ``only`` names (all of them when it is empty).

    ``--only`` names: a robot (its plant and controller), ``leader``, ``obstacle_field``,
    ``recorder``, or a single node such as ``robot_2/plant``.
    """
    if not only:
        return specs
    keys = {s.key for s in specs}
    robots = {s.key.split("/")[0] for s in specs if "/" in s.key}
    chosen = []
    for name in only:
        if name not in keys and name not in robots:
            raise ValueError(f"--only: unknown node {name!r}; choose from "
                             f"{', '.join(sorted(keys | robots))}")
    for spec in specs:
        if spec.key in only or spec.key.split("/")[0] in only:
            chosen.append(spec)
    return chosen


def place(specs: list[NodeSpec], compose: str) -> list[tuple[str, list[NodeSpec]]]:
    """
    Return the processes of a run: (name, the nodes it holds), in the order of ``specs``.

    ``compose``: ``none``, one process per node; ``robot``, a robot's nodes share one; ``all``,
    every node shares one (named ``container``). The recorder always runs alone. A process of
    one node is named by the node's key.
    """
    if compose not in PLACEMENTS:
        raise ValueError(f"--compose: unknown placement {compose!r}; choose from "
                         f"{', '.join(PLACEMENTS)}")
    groups: dict[str, list[NodeSpec]] = {}
    for spec in specs:
        if spec.service or compose == "none":
            name = spec.key
        else:
            name = spec.key.split("/")[0] if compose == "robot" else "container"
        groups.setdefault(name, []).append(spec)
    return [(members[0].key if len(members) == 1 else name, members)
            for name, members in groups.items()]


@dataclass
class _Child:
    """One process of the run: a node alone, or a container of several."""

    name: str
    specs: list[NodeSpec]
    proc: subprocess.Popen
    log_path: Path
    done_at: float | None = None    # when its run logs appeared
    hung: bool = False              # stopped by the launcher after its run: shutdown hung

    @property
    def keys(self) -> list[str]:
        return [s.key for s in self.specs]

    @property
    def service(self) -> bool:
        return any(s.service for s in self.specs)

    @property
    def container(self) -> bool:
        return len(self.specs) > 1

    @property
    def label(self) -> str:
        """How messages name it: ``node /leader``, ``container robot_1 (nodes ...)``."""
        if not self.container:
            return f"node {self.specs[0].fqn}"
        return f"container {self.name} (nodes {', '.join(s.fqn for s in self.specs)})"

    @property
    def run_logs(self) -> list[Path]:
        return [self.log_path.parent / f"{s.key.replace('/', '__')}.npz" for s in self.specs]


@dataclass
class Launch:
    """One distributed run of a scenario."""

    scenario: Scenario
    out: Path
    mode: str = "lockstep"
    domain_id: int | None = None   # None: ROS_DOMAIN_ID of the environment, else a free id
    wide_discovery: bool = False
    only: list[str] | None = None
    record: bool = True
    record_via: str = "tap"         # a lockstep recorder's input (`RECORD_VIA`)
    drop: float = 0.0               # realtime: message loss probability at every node's inputs
    delay: float = 0.0              # realtime: added latency [s]
    interface: str | None = None    # several hosts: this host's address (UDP only, see dds.py)
    peers: tuple[str, ...] = ()     # several hosts: the other hosts' addresses
    rt_priority: int | None = None  # realtime: SCHED_FIFO priority of the loop (None: default)
    compose: str = "none"           # placement of the nodes in processes (`place`)
    children: list[_Child] = field(default_factory=list)
    shm_cleaned: Cleaned = Cleaned(0, 0)   # segments of killed nodes removed by `stop`
    failed: bool = False            # a node failed (`poll` raised `NodeFailed`)

    def __post_init__(self) -> None:
        self.out = Path(self.out)
        if (self.drop or self.delay) and self.mode != "realtime":
            raise ValueError("--drop/--delay: message faults need --mode realtime")
        self.scheduling = self._scheduling()
        bag = self.bag_dir if self.record else None
        if self.record_via not in RECORD_VIA:
            raise ValueError(f"--record-via: unknown {self.record_via!r}; choose from "
                             f"{', '.join(RECORD_VIA)}")
        self.specs = select_nodes(node_specs(self.scenario, self.mode, self.log_dir, bag,
                                             self.drop, self.delay, self.rt_priority,
                                             tap=self.record_via == "tap"),
                                  self.only)
        place(self.specs, self.compose)     # a bad placement is refused here
        # The user's domain: domain_id (--domain-id) over ROS_DOMAIN_ID, else a free one.
        chosen = user_domain_id(self.domain_id)
        self.domain_id = unique_domain_id() if chosen is None else chosen
        if self.interface is not None:
            if self.wide_discovery:
                raise ValueError("--interface: cannot be combined with --wide-discovery")
            self.env = network_env(self.domain_id, self.interface, self.peers,
                                   self.out / "fastdds_network.xml")
        elif self.peers:
            raise ValueError("--peers: needs --interface (this host's address)")
        else:
            self.env = localhost_env(self.domain_id, wide_discovery=self.wide_discovery)
        check_security_env(self.env)  # ROS_SECURITY_*: refuse before any node starts

    def _scheduling(self) -> str:
        """
        Resolve `rt_priority` and describe the scheduling the loop's nodes get.

        Realtime: SCHED_FIFO 50 unless told otherwise; lockstep needs none. Without the
        permission the run goes on normally scheduled and the description says why.
        """
        if self.mode != "realtime":
            if self.rt_priority:
                raise ValueError("--rt-priority: realtime scheduling is for --mode realtime "
                                 "(lockstep does not depend on timing)")
            self.rt_priority = 0
            return "normal"
        if self.rt_priority is None:
            self.rt_priority = DEFAULT_PRIORITY
        if self.rt_priority == 0:
            return "normal (--rt-priority 0)"
        try:
            check_priority(self.rt_priority)
        except ValueError as exc:
            raise ValueError(f"--rt-priority: {exc}") from None
        reason = fifo_unavailable(self.rt_priority)
        if reason is not None:
            self.rt_priority = 0
            return f"normal ({reason})"
        return f"SCHED_FIFO {self.rt_priority}"

    @property
    def processes(self) -> list[tuple[str, list[NodeSpec]]]:
        """The run's processes: (name, the nodes it holds), see `place`."""
        return place(self.specs, self.compose)

    @property
    def log_dir(self) -> Path:
        return self.out / "nodes"

    @property
    def bag_dir(self) -> Path:
        return self.out / "bag"

    @property
    def bag_finalised(self) -> bool:
        """The recorder ran here, exited cleanly and wrote the bag's metadata.yaml."""
        rec = [c for c in self.children if c.service]
        return bool(rec) and all(c.proc.returncode == 0 for c in rec) \
            and (self.bag_dir / "metadata.yaml").is_file()

    def start(self) -> None:
        self.log_dir.mkdir(parents=True, exist_ok=True)
        params = write_params_file(self.specs, self.out / "params.yaml")
        write_scenario(self.scenario, self.out / SCENARIO_FILE)
        for name, specs in self.processes:
            log_path = self.log_dir / f"{name.replace('/', '__')}.log"
            if len(specs) == 1:         # the node's own executable, as `ros2 run` starts it
                cmd = [sys.executable, "-m", specs[0].module, "--ros-args", "--params-file",
                       str(params)]
                if specs[0].namespace:
                    cmd += ["-r", f"__ns:={specs[0].namespace}"]
            else:
                cmd = [sys.executable, "-m", "iasbrr_bringup.container",
                       *(s.fqn for s in specs), "--ros-args", "--params-file", str(params)]
            with open(log_path, "wb") as log:
                proc = subprocess.Popen(cmd, env=self.env, stdout=log,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True)
            self.children.append(_Child(name, specs, proc, log_path))

    def process_of(self, key: str) -> _Child:
        """Return the process that runs node ``key`` (``robot_2/controller``, ``leader``)."""
        return next(c for c in self.children if key in c.keys)

    def poll(self) -> bool:
        """
        Return True when every node has exited cleanly; raise `NodeFailed` when one failed.

        Services (the recorder) run until `stop`. A process whose nodes all wrote their run
        logs (their runs are complete) but is still alive `SHUTDOWN_GRACE_S` later hung in its
        DDS shutdown: it is killed, counts as finished and its nodes are listed in `hung`.
        """
        done = True
        for child in self.children:
            code = child.proc.poll()
            if code is None and not child.service and self._hung(child):
                os.killpg(child.proc.pid, signal.SIGKILL)
                code = child.proc.wait()
                child.hung = True
            if code is None:
                done = done and child.service
            elif code != 0 and not child.hung:
                self.failed = True
                raise NodeFailed(self._failure(child, code))
        return done

    def _hung(self, child: _Child) -> bool:
        if child.done_at is None and all(log.exists() for log in child.run_logs):
            child.done_at = time.monotonic()
        return child.done_at is not None and time.monotonic() - child.done_at > SHUTDOWN_GRACE_S

    @property
    def hung(self) -> list[str]:
        """Nodes that completed their run but hung on the way out (killed by the launcher)."""
        return [s.fqn for c in self.children if c.hung for s in c.specs]

    def _failure(self, child: _Child, code: int) -> str:
        tail = deque(child.log_path.read_text(errors="replace").splitlines(), maxlen=12)
        if code < 0:
            try:
                reason = f"killed by {signal.Signals(-code).name}"
            except ValueError:
                reason = f"killed by signal {-code}"
        else:
            reason = {3: "the robot fell"}.get(code, f"exit code {code}")
            if child.container:         # which of its nodes ended it (`ros_io.run_nodes`)
                ended = [line.split()[1] for line in tail
                         if line.startswith("node /") and " finished with exit code " in line]
                reason += f": node {', '.join(ended)}" if ended else ""
        return (f"{child.label} stopped ({reason}); last lines of its log "
                f"{child.log_path}:\n" + "\n".join(f"  | {line}" for line in tail))

    def stop(self) -> None:
        """
        SIGINT every child still running, then SIGKILL what is left after a grace period.

        After a failure the recorder goes first: the surviving nodes, stalled in lockstep, are
        still alive while it drains, so their DDS writers can still repair whatever it has not
        received, and the bag holds everything they published. Otherwise (a complete run, whose
        nodes have exited with their messages acknowledged, or an interrupt) the nodes go first,
        so that nothing is published after the recorder stopped. If a child died by a signal,
        the shared-memory segments of dead owners are removed (`shm_cleaned`).
        """
        nodes = [c for c in self.children if not c.service]
        services = [c for c in self.children if c.service]
        for group in ((services, nodes) if self.failed else (nodes, services)):
            for child in group:
                if child.proc.poll() is None:
                    os.killpg(child.proc.pid, signal.SIGINT)
            deadline = time.monotonic() + STOP_GRACE_S
            for child in group:
                try:
                    child.proc.wait(timeout=max(0.1, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    os.killpg(child.proc.pid, signal.SIGKILL)
                    child.proc.wait()
        # A node killed by a signal could not unmap its Fast DDS shared memory (`shm`).
        if any(c.proc.returncode is not None and c.proc.returncode < 0 for c in self.children):
            self.shm_cleaned = clean_dead_segments()

    def bag_topics(self) -> dict[str, dict[str, int | None]]:
        """
        Return, per topic, the messages this launcher's nodes published and those the bag holds.

        See `run_logs.bag_topics`.
        """
        return bag_topics(published_counts(self.log_dir), BagReader(self.bag_dir).counts())

    def run(self, progress: Callable[[], None] | None = None, poll_s: float = 0.05,
            timeout_s: float | None = None) -> float:
        """
        Start, wait for the end, stop; return the wall time.

        Always leaves no child. With ``timeout_s``, a run still going after that many wall
        seconds raises `NodeFailed` naming the nodes still running.
        """
        start = time.perf_counter()
        try:
            self.start()
            while not self.poll():
                if progress is not None:
                    progress()
                if timeout_s is not None and time.perf_counter() - start > timeout_s:
                    running = [s.fqn for c in self.children
                               if c.proc.poll() is None and not c.service for s in c.specs]
                    self.failed = True
                    raise NodeFailed(f"run not finished after {timeout_s:g} s; still running: "
                                     f"{', '.join(running)}")
                time.sleep(poll_s)
        finally:
            self.stop()
        return time.perf_counter() - start
