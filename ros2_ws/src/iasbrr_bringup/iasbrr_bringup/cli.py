"""Shared command-line plumbing: scenario arguments, one-line errors with exit code 2, progress.

Every command (`scripts/simulate.py`, later the launcher and the analysis) takes a SCENARIO name
or path with ``--controller``/``--duration`` overrides, prints progress on stderr and, with
``--json``, exactly one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any, Callable

from iasbrr_control.laws import CONTROLLERS

from .scenario import Scenario, ScenarioError, load_scenario

__all__ = ["add_scenario_arguments", "scenario_from_args", "run_main", "Progress", "dump_json",
           "print_report"]


def add_scenario_arguments(parser: argparse.ArgumentParser, out_help: str) -> None:
    """SCENARIO, --controller, --duration, --out (its help: what this command writes there),
    --json, --quiet; the epilog lists the shipped scenarios and the controllers."""
    from .scenario import scenario_dir, shipped_scenarios
    shipped = ", ".join(shipped_scenarios())
    parser.add_argument("scenario", help=f"a shipped scenario ({shipped}) or the path of a "
                                         f"YAML file")
    parser.add_argument("--controller", choices=CONTROLLERS,
                        help="override the scenario's controller (controller.name)")
    parser.add_argument("--duration", type=float, metavar="S",
                        help="override the scenario's duration [s of sim time]")
    parser.add_argument("--out", metavar="DIR", help=out_help)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (the metrics) on stdout and nothing else")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    parser.epilog = (f"shipped scenarios: {shipped} (in {scenario_dir()}; copy one to start "
                     f"your own). controllers: {', '.join(CONTROLLERS)}.")


def scenario_from_args(args: argparse.Namespace) -> Scenario:
    overrides: dict[str, Any] = {}
    if args.controller:
        overrides["controller"] = {"name": args.controller}
    if args.duration is not None:
        if not (math.isfinite(args.duration) and args.duration > 0):
            raise ScenarioError(f"--duration: must be a positive number, got {args.duration}")
        overrides["duration"] = args.duration
    return load_scenario(args.scenario, overrides)


def run_main(main: Callable[[], int]) -> None:
    """Run a command; a `ScenarioError` becomes one line on stderr and exit code 2."""
    try:
        code = main()
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        code = 2
    except KeyboardInterrupt:
        code = 130
    sys.exit(code)


# Progress on stderr: on a terminal one live line, redrawn at most every LIVE_PERIOD_S; in a
# log file or CI (stderr not a terminal) one line every LOG_PERIOD_S of wall time (a dozen
# lines for a one-minute run), and the last one.
LIVE_PERIOD_S = 0.5
LOG_PERIOD_S = 5.0


class Progress:
    """Prints ``sim time / duration, real-time factor`` on stderr: a live line on a terminal,
    otherwise a line every `LOG_PERIOD_S` wall seconds and at the end."""

    def __init__(self, duration: float, dt: float, enabled: bool = True) -> None:
        self.duration, self.dt, self.enabled = duration, dt, enabled
        self.live = sys.stderr.isatty()
        self.period = LIVE_PERIOD_S if self.live else LOG_PERIOD_S
        self._last = -math.inf          # wall time of the last line

    def __call__(self, k: int, steps: int, wall: float) -> None:
        if not self.enabled or (k < steps and wall - self._last < self.period):
            return
        self._last = wall
        sim = k * self.dt
        rtf = sim / wall if wall > 0 else float("inf")
        line = f"t = {sim:7.2f} / {self.duration:.2f} s   real-time factor {rtf:7.1f}x"
        if self.live:
            print("\r" + line, end="" if k < steps else "\n", file=sys.stderr, flush=True)
        else:
            print(line, file=sys.stderr, flush=True)


def dump_json(obj: dict[str, Any]) -> str:
    """JSON with infinities as null (JSON has none)."""
    def clean(v: Any) -> Any:
        if isinstance(v, float) and not math.isfinite(v):
            return None
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, list):
            return [clean(x) for x in v]
        return v
    return json.dumps(clean(obj), indent=2)


def print_report(report: dict[str, Any], as_json: bool = False) -> None:
    """The metrics of a run on stdout: one JSON object, or a table for people."""
    if as_json:
        print(dump_json(report))
        return
    m = report["metrics"]
    print(f"scenario {report['scenario']}  controller {report['controller']}  "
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
