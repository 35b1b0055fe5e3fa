#!/usr/bin/env python3
"""
Compare every controller on p2p, line and circle: this project's Table I and Figs. 5-6.

    scripts/compare.py [--out DIR] [--json] [--mode inprocess|lockstep]
        [--controllers a,b,...] [--tasks p2p,line,circle] [--duration S]
        [--gains tuned|shipped] [--update-doc MD] [--jobs N] [--scheduler ADDRESS]
        [--cache DIR | --no-cache]

Writes DIR/table.md (best value per task bold), DIR/table.csv, DIR/fig5_<task>.png (formation
runs) and DIR/fig6_<task>.png (the *_obstacles runs). --json prints one object
{"table": [{"task", "controller", "ISE", "IAE", "ITAE", "ITSE", "effort", "chattering",
"r2_mean", "compute_us_per_step"}, ...],
...} on stdout; progress goes to stderr. Unknown controllers or tasks: one error line, exit 2.
In-process runs go to a local Dask cluster of --jobs workers (default: the cores) or the cluster
at --scheduler, and are cached in DIR/cache (or --cache DIR); lockstep runs run one after
another on this machine.
"""

import argparse
import sys
import tempfile
from pathlib import Path

from iasbrr_common.console import dump_json, run_main
from iasbrr_studies.cases import (TASKS, controllers, duration_overrides, parse_list,
                                  plant_overrides)
from iasbrr_studies.compare import MODES, add_study_arguments, compare, splice_doc
from iasbrr_studies.engine import Engine, engine_config
from iasbrr_bringup.scenario import ScenarioError


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    add_study_arguments(parser, "table.md, table.csv and the figures")
    parser.add_argument("--mode", default="inprocess",
                        help=f"{' or '.join(MODES)} (default inprocess)")
    parser.add_argument("--tasks", help=f"comma-separated, default all: {','.join(TASKS)}")
    parser.add_argument("--no-figures", action="store_true",
                        help="only the table (skips the obstacle runs)")
    parser.add_argument("--update-doc", metavar="MD",
                        help="also put table.md between the '<!-- BEGIN table1 -->' and "
                             "'<!-- END table1 -->' lines of MD (docs/results.md)")
    args = parser.parse_args()
    names = parse_list(args.controllers, controllers(), "controllers")
    tasks = parse_list(args.tasks, TASKS, "tasks")
    if args.mode not in MODES:
        raise ScenarioError(f"--mode: unknown mode {args.mode!r}; choose from {', '.join(MODES)}")
    overrides = {**duration_overrides(args.duration), **plant_overrides(args.plant)}
    if args.mode == "lockstep" and args.scheduler:
        raise ScenarioError("--scheduler: lockstep runs start ROS processes on this machine; "
                            "use --mode inprocess")
    if args.update_doc:
        splice_doc(args.update_doc, "table1")              # fail before the runs, not after
    out = args.out or tempfile.mkdtemp(prefix="iasbrr_compare_")

    def progress(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    with Engine(engine_config(args, Path(out), progress=not args.quiet)) as engine:
        result = compare(names, tasks, mode=args.mode, out=out, overrides=overrides,
                         figures=not args.no_figures, gains=args.gains, engine=engine)
    if args.update_doc:
        splice_doc(args.update_doc, "table1", (Path(out) / "table.md").read_text())
    progress(f"written: {out}/table.md, table.csv"
             + "".join(f", {p.name}" for p in result.figures))
    if args.json:
        print(dump_json(result.json()))
    else:
        print((Path(out) / "table.md").read_text())
    return 0


if __name__ == "__main__":
    run_main(main)
