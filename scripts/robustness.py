#!/usr/bin/env python3
"""
Robustness study of every controller against model, disturbance, noise, sign and team changes.

The cases: mass +-30 %, friction x3, gyro coupling off/x3, torque pulses, sensor noise, the
paper's switching gain signs, and teams of 3, 6 and 12 robots.

    scripts/robustness.py [--out DIR] [--json] [--controllers a,b,...] [--tasks line,...]
        [--cases nominal,mass_+30,...] [--duration S] [--threshold M] [--gains tuned|shipped]
        [--update-doc MD] [--jobs N] [--scheduler ADDRESS] [--cache DIR | --no-cache]

Writes DIR/robustness.md and DIR/robustness.csv; --json prints one object
{"threshold_m", "cases", "rows": [...]} on stdout (progress on stderr). A run passes when no
robot falls and the final formation error is below the threshold (default 5 cm).
Unknown controllers, tasks or cases: one error line, exit 2. The runs go to a local Dask
cluster of --jobs workers (default: the cores) or the cluster at --scheduler, and are cached in
DIR/cache (or --cache DIR): run again, only the missing or changed runs are computed.
"""

import argparse
import math
import sys
import tempfile
from pathlib import Path

from iasbrr_common.console import dump_json, run_main
from iasbrr_bringup.metrics import METRICS_DEFINITION
from iasbrr_bringup.scenario import ScenarioError
from iasbrr_studies.cases import (CASES, TASKS, case_names, controllers, duration_overrides,
                                  parse_list, plant_overrides)
from iasbrr_studies.compare import add_study_arguments, splice_doc
from iasbrr_studies.engine import Engine, engine_config
from iasbrr_studies.robustness import FORMATION_THRESHOLD_M, rows_csv, rows_markdown, study


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    add_study_arguments(parser, "robustness.md and robustness.csv")
    parser.add_argument("--tasks", default="p2p,line,circle",
                        help=f"comma-separated shipped tasks, default all: {','.join(TASKS)}")
    parser.add_argument("--cases", help=f"comma-separated, default all: {','.join(case_names())}")
    parser.add_argument("--threshold", type=float, default=FORMATION_THRESHOLD_M,
                        help="final formation error that counts as in formation [m]")
    parser.add_argument("--update-doc", metavar="MD",
                        help="also put robustness.md between the '<!-- BEGIN robustness -->' "
                             "and '<!-- END robustness -->' lines of MD (the shipped tables: "
                             "--out docs/results)")
    args = parser.parse_args()
    names = parse_list(args.controllers, controllers(), "controllers")
    tasks = parse_list(args.tasks, TASKS, "tasks")
    cases = parse_list(args.cases, case_names(), "cases")
    overrides = {**duration_overrides(args.duration), **plant_overrides(args.plant)}
    if not (math.isfinite(args.threshold) and args.threshold > 0):
        raise ScenarioError(f"--threshold: must be a positive number, got {args.threshold}")
    if args.update_doc:
        splice_doc(args.update_doc, "robustness")              # fail before the runs, not after
    out = Path(args.out or tempfile.mkdtemp(prefix="iasbrr_robustness_"))
    out.mkdir(parents=True, exist_ok=True)

    def progress(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    with Engine(engine_config(args, out, progress=not args.quiet)) as engine:
        rows = study(names, tasks, cases, overrides=overrides, threshold=args.threshold,
                     gains=args.gains, engine=engine)
    md = rows_markdown(rows, args.threshold)
    (out / "robustness.md").write_text(md)
    (out / "robustness.csv").write_text(rows_csv(rows))
    if args.update_doc:
        splice_doc(args.update_doc, "robustness", md)
    progress(f"written: {out}/robustness.md, robustness.csv")
    if args.json:
        descr = {c.name: c.description for c in CASES}
        print(dump_json({"threshold_m": args.threshold, "metrics_definition": METRICS_DEFINITION,
                         "plant_model": args.plant or "planar",
                         "cases": {c: descr[c] for c in cases}, "rows": rows}))
    else:
        print(md)
    return 0


if __name__ == "__main__":
    run_main(main)
