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
A node container: several of the run's nodes in one process, on one executor.

The rclpy counterpart of an rclcpp component container (``--compose robot|all`` of the
launcher). Every node keeps its name, namespace, parameters and topics; only the process is
shared, and with it the DDS participant, so messages between its nodes stay in the process::

    python -m iasbrr_bringup.container /robot_1/plant /robot_1/controller --ros-args
        --params-file RUN/params.yaml

(one command line; ``ros2 run iasbrr_bringup container ...`` in a ROS 2 install). The
arguments after ``--ros-args`` apply to every node (the parameters file holds one section per
node name); each node gets its namespace from its name. The process runs until every node
finished and exits with the worst exit code (`iasbrr_common.ros_io.run_nodes`). The recorder
stays a process of its own: it must outlive the nodes it records, whatever befalls them.
"""

from __future__ import annotations

import importlib
import sys
from functools import partial

from iasbrr_common.ros_io import run_nodes

from .node_params import COMPOSABLE

__all__ = ["node_class", "main"]


def node_class(fqn: str) -> type:
    """Return the class of node ``fqn`` (``/robot_1/plant``); ValueError naming it if none."""
    name = fqn.rsplit("/", 1)[-1]
    if name not in COMPOSABLE:
        raise ValueError(f"container: no composable node {fqn!r}; the composable nodes are "
                         f"{', '.join(COMPOSABLE)}")
    module, cls = COMPOSABLE[name].split(":")
    return getattr(importlib.import_module(module), cls)


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    split = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    fqns, ros_args = argv[:split], argv[split:]
    if not fqns or any(not f.startswith("/") for f in fqns):
        print("usage: container /NS/NODE ... [--ros-args ...]", file=sys.stderr)
        sys.exit(2)
    try:
        classes = [node_class(fqn) for fqn in fqns]
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
    factories = []
    for fqn, cls in zip(fqns, classes):
        namespace = fqn.rsplit("/", 1)[0]
        own = ["--ros-args", "-r", f"__ns:={namespace}"] if namespace else None
        factories.append(partial(cls, cli_args=own))
    print(f"container: {' '.join(fqns)}", file=sys.stderr, flush=True)
    run_nodes(factories, [sys.argv[0], *ros_args], labels=fqns)


if __name__ == "__main__":
    main()
