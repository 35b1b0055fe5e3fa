#!/usr/bin/env python3
"""Run a formation scenario for the whole team in one process (the reference run).

    scripts/simulate.py SCENARIO [--controller NAME] [--duration S] [--out DIR] [--json]

SCENARIO is a shipped scenario name (p2p, line, circle, p2p_obstacles, ...) or a YAML path.
"""

import argparse
import sys

from iasbrr_bringup.cli import (Progress, add_scenario_arguments, dump_json, run_main,
                                scenario_from_args)
from iasbrr_bringup.reference import save, simulate, summary


def print_table(report: dict) -> None:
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_scenario_arguments(parser)
    args = parser.parse_args()
    scenario = scenario_from_args(args)
    result = simulate(scenario, progress=Progress(scenario.duration, scenario.dt,
                                                  enabled=not args.quiet))
    report = summary(result)
    if args.out:
        path = save(result, args.out)
        print(f"time series written to {path}", file=sys.stderr)
    if args.json:
        print(dump_json(report))
    else:
        print_table(report)
    return 1 if result.fell else 0


if __name__ == "__main__":
    run_main(main)
