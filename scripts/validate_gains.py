#!/usr/bin/env python3
"""
Validate every controller's gains on the held-out family of generated scenarios.

    scripts/validate_gains.py [--controllers a,b,...] [--gains tuned|shipped|learning]
        [--limit N] [--jobs N] [--scheduler ADDRESS] [--cache DIR | --no-cache] [--out DIR]
        [--json] [--duration S] [--plant planar|mujoco] [--seed N] [--quiet]
    scripts/validate_gains.py --table A.json,B.json

Runs each controller on each case of iasbrr_studies.heldout (60 cases, 4-12 robots, chain,
tree and ring graphs, line, V, wedge and scattered formations, the three tasks, drawn starts
and uncertainties) with its tuned gains (default), the case's own shipped gains, or the
*_learning scenarios' controller section (--gains learning). Writes every case as
DIR/<case>.yaml (run one with scripts/simulate.py DIR/<case>.yaml --controller NAME),
DIR/validation_<gains>.json and DIR/table.md. --json prints
{"gains", "cases": [{"case", "controller", "fell", "fall_time_s", "ITAE",
"final_formation_error_m", "in_formation"}, ...], "summary": [{"controller", "cases", "falls",
"in_formation", "ITAE_median", "ITAE_below_ihsmc"}, ...]} on stdout; progress goes to stderr.
--limit N: the first N cases. The runs go through iasbrr_studies.engine: --jobs N local Dask
workers (default: the cores; 1: serially in this process), --scheduler ADDRESS a running Dask
cluster, --cache DIR the result cache (default DIR/cache; --no-cache: none). --table: print the
"Held out" Markdown table of earlier validation_<gains>.json files, running nothing.
"""

import argparse
import json
import sys
import tempfile
from pathlib import Path

from iasbrr_common.console import dump_json, run_main
from iasbrr_bringup.scenario import ScenarioError
from iasbrr_sim.backend import PLANT_MODELS
from iasbrr_studies.cases import controllers, duration_overrides, parse_list, plant_overrides
from iasbrr_studies.engine import add_engine_arguments, engine_config
from iasbrr_studies.heldout import (GAIN_SETS, N_CASES, SEED, family, result_json,
                                    table_markdown, validate, write_family)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--controllers", help=f"comma-separated, default all: "
                                              f"{','.join(controllers())}")
    parser.add_argument("--gains", default="tuned", choices=GAIN_SETS,
                        help="tuned files (default), the case's shipped gains, or the "
                             "*_learning scenarios' controller section")
    parser.add_argument("--limit", type=int, help=f"only the first N of the {N_CASES} cases")
    add_engine_arguments(parser)
    parser.add_argument("--out", help="folder for the case files, validation_<gains>.json and "
                                      "table.md (default: a new temporary folder)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--duration", type=float, help="override every case's duration [s]")
    parser.add_argument("--plant", choices=PLANT_MODELS,
                        help="run every case on this plant (plant.model): planar or mujoco")
    parser.add_argument("--seed", type=int, default=SEED,
                        help=f"draw another family (default {SEED}, the held-out one)")
    parser.add_argument("--table", metavar="JSON,...",
                        help="print the table of earlier validation_<gains>.json files only")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args()
    if args.table:
        results = []
        for path in args.table.split(","):
            try:
                results.append(json.loads(Path(path).read_text()))
            except (OSError, ValueError) as exc:
                raise ScenarioError(f"--table: cannot read {path}: {exc}") from None
        print(table_markdown(results), end="")
        return 0
    names = parse_list(args.controllers, controllers(), "controllers")
    overrides = {**duration_overrides(args.duration), **plant_overrides(args.plant)}
    count = N_CASES if args.limit is None else args.limit
    if not 1 <= count <= N_CASES:
        raise ScenarioError(f"--limit: must be between 1 and {N_CASES}, got {args.limit}")
    if args.seed < 0:
        raise ScenarioError(f"--seed: must be non-negative, got {args.seed}")
    out = Path(args.out or tempfile.mkdtemp(prefix="iasbrr_heldout_"))
    config = engine_config(args, out, progress=not args.quiet)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ScenarioError(f"--out: cannot create {out}: {exc.strerror}") from None
    cases = family(args.seed, count)
    write_family(cases, out)

    rows = validate(names, cases, args.gains, overrides=overrides or None, config=config)
    result = result_json(args.gains, rows)
    (out / f"validation_{args.gains}.json").write_text(dump_json(result))
    table = table_markdown([result])
    (out / "table.md").write_text(table)
    if not args.quiet:
        print(f"written: {out}/ ({len(cases)} case files, validation_{args.gains}.json, "
              "table.md)", file=sys.stderr)
    print(dump_json(result) if args.json else table, end="" if not args.json else "\n")
    return 0


if __name__ == "__main__":
    run_main(main)
