#!/usr/bin/env python3
"""
The learning study: learning-rate scale x switching-gain scale x uncertainty x task.

    scripts/learning_study.py [--out DIR] [--json] [--tasks p2p,line,circle] [--duration S]
        [--jobs N] [--scheduler ADDRESS] [--cache DIR | --no-cache] [--plant planar|mujoco]
        [--update-doc MD] [--quiet]

Runs the ORFBLs law (orfbls_ihsmc) against the same gains without estimator (ihsmc) on the
*_learning scenarios over the grid of iasbrr_studies.learning_study (rates x1, x100, x1000
of the paper's 0.05; k5 x1, x0.1, x0.001 of the paper's 5.5; six uncertainties), plus
the paper's literal settings once per task and uncertainty. Writes DIR/cases.json,
DIR/table.md and the heatmaps DIR/learning_{itae_ratio,chattering_ratio,r2,fell}.png.
--json prints {"cases": [{"task", "controller", "rate_scale", "k5_scale", "uncertainty",
"plant_model", "ITAE", "chattering", "r2", "fell", ...}, ...]} on stdout; progress goes to
stderr. The runs go to a local Dask cluster of --jobs workers (default: the cores) or the
cluster at --scheduler (iasbrr_studies.engine); results are cached in DIR/cache (or --cache
DIR), so that a study run again, or after an interruption, only computes what is missing.
"""

import argparse
import math
import sys
import tempfile
from pathlib import Path

from iasbrr_common.console import dump_json, run_main
from iasbrr_sim.backend import PLANT_MODELS
from iasbrr_studies.compare import parse_list, splice_doc
from iasbrr_studies.engine import Engine, add_engine_arguments, engine_config
from iasbrr_studies.learning_study import (GRID, TASKS, plot_heatmaps, run_study, study_cases,
                                           table_markdown)
from iasbrr_bringup.scenario import ScenarioError

RECOMMENDED = (1000.0, 0.001)       # (rate scale, k5 scale) of the *_learning scenarios


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--out", help="folder for cases.json, table.md and the heatmaps")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--tasks", help=f"comma-separated, default all: {','.join(TASKS)}")
    parser.add_argument("--duration", type=float, help="override every run's duration [s]")
    add_engine_arguments(parser)
    parser.add_argument("--plant", default="planar", choices=PLANT_MODELS,
                        help="plant of every case (plant.model): planar (default) or mujoco")
    parser.add_argument("--update-doc", metavar="MD",
                        help="also put table.md between '<!-- BEGIN learning -->' and "
                             "'<!-- END learning -->' in MD (docs/results-learning.md)")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args()
    tasks = parse_list(args.tasks, TASKS, "tasks")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ScenarioError(f"--duration: must be a positive number, got {args.duration}")
    if args.update_doc:
        splice_doc(args.update_doc, "learning")
    out = Path(args.out or tempfile.mkdtemp(prefix="iasbrr_learning_"))
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"--out: cannot create {out}: {exc.strerror}") from None
    cases = study_cases(tasks=tasks, plant=args.plant)
    with Engine(engine_config(args, out, progress=not args.quiet)) as engine:
        rows = run_study(cases, duration=args.duration, engine=engine)
    (out / "cases.json").write_text(dump_json({"grid": GRID, "cases": rows}))
    table = table_markdown(rows, *RECOMMENDED)
    grid = (f"Grid: tasks {', '.join(tasks)}; learning-rate scale "
            f"{', '.join(f'x{v:g}' for v in GRID['rate_scale'])} (of 0.05; W_o, W_sub, W_out, "
            f"beta, alpha); k5 scale {', '.join(f'x{v:g}' for v in GRID['k5_scale'])} (of "
            f"5.5); uncertainties {', '.join(GRID['uncertainty'])}; {len(rows)} runs.\n\n")
    (out / "table.md").write_text(grid + table)
    files = plot_heatmaps(rows, out)
    if args.update_doc:
        splice_doc(args.update_doc, "learning", grid + table)
    if not args.quiet:
        print(f"written: {out}/cases.json, table.md, " + ", ".join(p.name for p in files),
              file=sys.stderr)
    if args.json:
        print(dump_json({"grid": GRID, "cases": rows}))
    else:
        print(grid + table)
    return 0


if __name__ == "__main__":
    run_main(main)
