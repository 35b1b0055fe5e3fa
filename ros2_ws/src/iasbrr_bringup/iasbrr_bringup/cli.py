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
Command-line plumbing of the commands that run one scenario.

The SCENARIO argument with its ``--controller``/``--duration`` overrides, and the metrics report
(the rest is `iasbrr_common.console`).
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from iasbrr_common.console import dump_json

from iasbrr_control.laws import CONTROLLERS
from iasbrr_sim.backend import PLANT_MODELS

from .scenario import Scenario, ScenarioError, load_scenario, scenario_dir, shipped_scenarios

__all__ = ["add_scenario_arguments", "scenario_from_args", "print_report"]


def add_scenario_arguments(parser: argparse.ArgumentParser, out_help: str) -> None:
    """
    Add SCENARIO, --controller, --duration, --plant, --out, --json and --quiet to ``parser``.

    ``out_help`` is the help of --out: what this command writes there. The epilog lists the
    shipped scenarios and the controllers.
    """
    shipped = ", ".join(shipped_scenarios())
    parser.add_argument("scenario", help=f"a shipped scenario ({shipped}) or the path of a "
                                         f"YAML file")
    parser.add_argument("--controller", choices=CONTROLLERS,
                        help="override the scenario's controller (controller.name)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="override the scenario's duration [s of sim time]")
    parser.add_argument("--plant", choices=PLANT_MODELS,
                        help="override the scenario's plant (plant.model): the planar "
                             "Lagrangian model or the 3D rigid-body robot in MuJoCo")
    parser.add_argument("--out", metavar="DIR", help=out_help)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (the metrics) on stdout and nothing else")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.epilog = (f"shipped scenarios: {shipped} (in {scenario_dir()}; copy one to start "
                     f"your own). controllers: {', '.join(CONTROLLERS)}. Every scenario key "
                     f"with its unit, default and limit: docs/scenario-reference.md, or "
                     f"scripts/scenario_reference.py --grep KEY.")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    overrides: dict[str, Any] = {}
    if args.controller:
        overrides["controller"] = {"name": args.controller}
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ScenarioError(f"--duration: must be a positive number, got {args.duration}")
        overrides["duration"] = args.duration
    if args.plant:
        overrides["plant"] = {"model": args.plant}
    return load_scenario(args.scenario, overrides)


def print_report(report: dict[str, Any], as_json: bool = False) -> None:
    """Print the metrics of a run on stdout: one JSON object, or a table for people."""
    if as_json:
        print(dump_json(report))
        return
    m = report["metrics"]
    print(f"scenario {report['scenario']}  controller {report['controller']}  "
          f"plant {report['plant_model']}  "
          f"{report['sim_time_s']:.2f} s simulated in {report['wall_time_s']:.2f} s "
          f"({report['real_time_factor']:.1f}x real time)")
    print(f"team   ISE {m['ISE']:10.5f}  IAE {m['IAE']:10.5f}  ITAE {m['ITAE']:10.5f}  "
          f"ITSE {m['ITSE']:10.5f}")
    for r in report["robots"]:
        print(f"{r['name']:<8} ISE {r['ISE']:10.5f}  IAE {r['IAE']:10.5f}  "
              f"ITAE {r['ITAE']:10.5f}  ITSE {r['ITSE']:10.5f}  "
              f"max|tilt| {r['max_abs_tilt_rad']:.4f} rad  final error "
              f"{r['final_position_error_m'] * 100:.2f} cm")
    print(f"max |tilt| {report['max_abs_tilt_rad']:.4f} rad, final formation error "
          f"{report['final_formation_error_m'] * 100:.2f} cm, fell: {report['fell']}")
    print(f"({report['metrics_definition']})")
    if "bag" in report:
        topics = report["bag"]["topics"]
        print(f"bag {report['bag']['path']}: {sum(c['recorded'] for c in topics.values())} "
              f"messages on {len(topics)} topics")
