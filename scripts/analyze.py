#!/usr/bin/env python3
"""
Analyse a recorded run: the metrics of the live run, from its bag alone.

    scripts/analyze.py BAG [--out DIR] [--json] [--scenario SCENARIO]
                       [--video FILE.mp4] [--still FILE.png] [video options]

BAG is a bag directory (metadata.yaml + .mcap), an .mcap file, or a launcher run folder that
contains ``bag/``; scenario facts the bag does not carry (formation offsets, obstacles,
controller) come from the run folder's ``scenario.yaml``, the resolved scenario the launcher
wrote (see iasbrr_studies.analysis), or from ``--scenario`` for a bag without one. Prints the
metrics table (``--json``: one object, the contract of simulate.py --json and
launch_formation.py --json; ``mode`` from the bag's metadata, ``wall_time_s`` the
publish-time span of the bag; ``scenario_time_s`` the scenario's duration and ``cut_short``
true when the bag covers less, e.g. a run stopped with Ctrl-C). ``--out DIR`` also writes
metrics.json, the figures (PNG) and report.md there. A missing or unreadable bag gives one
line on stderr and exit code 2. ``--video`` / ``--still`` render the recorded states in 3D
(iasbrr_studies.video; a planar or a MuJoCo run alike: the tilts pose the same 3D robot).
"""

import argparse
import sys

# First: it picks MuJoCo's headless GL backend (MUJOCO_GL=egl) before anything imports mujoco.
from iasbrr_studies import video

from iasbrr_bringup.cli import print_report
from iasbrr_common.console import run_main


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("bag", help="bag directory, .mcap file, or run folder with bag/")
    parser.add_argument("--out", help="write metrics.json, the PNG figures and report.md here")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--scenario", help="the scenario the run was started from (a shipped "
                                           "name or a YAML path), for a bag without the run "
                                           "folder's scenario.yaml")
    parser.add_argument("--quiet", action="store_true", help="no rendering progress on stderr")
    video.add_video_arguments(parser)
    args = parser.parse_args()
    from iasbrr_studies.analysis import bag_summary, load_bag, run_result, write_report
    data = load_bag(args.bag, scenario=args.scenario)
    report = bag_summary(data)
    for note in data.warnings:
        print(f"warning: {note}", file=sys.stderr)
    for topic, ranges in sorted(data.gaps.items()):
        print(f"warning: {topic} misses {sum(b - a + 1 for a, b in ranges)} steps",
              file=sys.stderr)
    if report["cut_short"]:
        print(f"warning: cut short: the run covers {report['sim_time_s']:.2f} s of the "
              f"scenario's {report['scenario_time_s']:.2f} s", file=sys.stderr)
    if args.out:
        path = write_report(data, args.out)
        print(f"report written to {path}", file=sys.stderr)
    if not args.json:
        print(f"bag {data.path}: {sum(data.counts.values())} messages, "
              f"{len(data.robots)} robots, ground truth: "
              f"{'yes' if data.has_ground_truth else 'no'}, covers "
              f"{report['sim_time_s']:.2f} s of {report['scenario_time_s']:.2f} s"
              + (" (cut short)" if report["cut_short"] else ""))
    print_report(report, as_json=args.json)
    if args.video or args.still:
        result = run_result(data)
        video.render_from_args(args, result, video.renderer_from_args(args, result.scenario),
                               quiet=args.quiet)
    return 0


if __name__ == "__main__":
    run_main(main)
