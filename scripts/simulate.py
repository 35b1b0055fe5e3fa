#!/usr/bin/env python3
"""
Run a formation scenario for the whole team in one process (the reference run).

    scripts/simulate.py SCENARIO [--controller NAME] [--duration S] [--out DIR] [--json]
                        [--video FILE.mp4] [--still FILE.png] [video options]

SCENARIO is a shipped scenario name (p2p, line, circle, p2p_obstacles, ...) or a YAML path.
``--video`` / ``--still`` render the run in 3D afterwards (iasbrr_studies.video); the GL
context and the target folder are checked before the run starts.
"""

import argparse
import sys

# First: it picks MuJoCo's headless GL backend (MUJOCO_GL=egl) before anything imports mujoco.
from iasbrr_studies import video

from iasbrr_bringup.cli import add_scenario_arguments, print_report, scenario_from_args

from iasbrr_common.console import Progress, run_main
from iasbrr_bringup.inprocess import save, simulate, summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    add_scenario_arguments(parser, out_help="write the time series (timeseries.npz) to this "
                                            "folder")
    video.add_video_arguments(parser)
    args = parser.parse_args()
    scenario = scenario_from_args(args)
    renderer = video.renderer_from_args(args, scenario)
    result = simulate(scenario, progress=Progress(scenario.duration, scenario.dt,
                                                  enabled=not args.quiet))
    if result.diverged is not None:
        robot, t = result.diverged
        print(f"error: {robot}: the state or the command is not a finite number at "
              f"t = {t:.6g} s (the run diverged)", file=sys.stderr)
        return 1
    report = summary(result)
    if args.out:
        path = save(result, args.out)
        print(f"time series written to {path}", file=sys.stderr)
    video.render_from_args(args, result, renderer, quiet=args.quiet)
    print_report(report, as_json=args.json)
    return 1 if result.fell else 0


if __name__ == "__main__":
    run_main(main)
