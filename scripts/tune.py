#!/usr/bin/env python3
"""
Tune every controller's gains with the same procedure and budget (`iasbrr_studies.tuning`).

    scripts/tune.py [--controllers a,b] [--budget N] [--rounds R] [--seed S] [--jobs J]
        [--scheduler ADDRESS] [--cache DIR | --no-cache] [--resume DIR [--pool]] [--out DIR]
        [--update-doc MD]

Writes ``DIR/<controller>.yaml`` (default: the package's config/tuned folder, which
`scripts/compare.py` and `scripts/robustness.py` read) and prints one line per evaluation on
stderr. The runs of the evaluations go to a local Dask cluster of ``--jobs`` worker processes
(default: the cores; 1: serially in this process) or to the cluster at ``--scheduler``, every
controller tuned at once so that the workers have runs to do; the results do not depend on it.
With ``--out DIR`` the runs are cached in DIR/cache (or ``--cache DIR``): an interrupted tuning
run again with the same options computes only the evaluations it had not finished.
``--resume DIR`` goes on from the tuned files in DIR with ``--rounds`` more rounds (the same
search as running all rounds at once, up to the files' 6-digit gains); with ``--pool`` the
round may also start from the tuned gains the other controllers of the same law have in DIR
(`tuning.pooled_starts`, one evaluation each). ``--update-doc MD`` (alone) writes the table of
the tuned files (`tuning.records_markdown`) between the ``<!-- BEGIN tuning -->`` and
``<!-- END tuning -->`` lines of MD, without tuning.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from iasbrr_bringup.scenario import ScenarioError
from iasbrr_studies.cases import TASKS, controllers, parse_list, tuned_dir
from iasbrr_studies.compare import splice_doc
from iasbrr_studies.engine import Engine, add_engine_arguments, engine_config
from iasbrr_studies.tuning import (DEFAULT_BUDGET, load_record, pooled_starts, records_markdown,
                                   save_tuned, tune)


def _tune_one(name: str, budget: int, rounds: int, seed: int, resume: Path | None,
              pool: bool, out: Path, engine: Engine) -> str:
    record = None if resume is None else load_record(name, resume)
    starts = pooled_starts(name, resume) if pool else ()
    history = tune(name, budget=budget, seed=seed, rounds=rounds, resume=record, pool=starts,
                   engine=engine)
    return str(save_tuned(name, history, out, seed=seed, tasks=TASKS, rounds=rounds,
                          resumed=record))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--controllers", default=None,
                        help="comma-separated controllers (default: all)")
    parser.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                        help="evaluations per controller and round (each runs every task and "
                             "the gate)")
    parser.add_argument("--rounds", type=int, default=1, help="rounds of the search")
    parser.add_argument("--resume", type=Path, default=None,
                        help="go on from the tuned files in this folder")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the random search (recorded in the tuned file)")
    add_engine_arguments(parser, "OUT/cache with --out, else none")
    parser.add_argument("--out", type=Path, default=None, help="folder for the tuned files")
    parser.add_argument("--pool", action="store_true",
                        help="with --resume: the round may also start from the tuned gains of "
                             "the other controllers of the same law (one evaluation each)")
    parser.add_argument("--update-doc", metavar="MD",
                        help="only write the table of the tuned files (in --out) into MD")
    args = parser.parse_args(argv)
    out = args.out or tuned_dir()
    try:
        names = parse_list(args.controllers, controllers(), "controllers")
        if args.update_doc:
            splice_doc(args.update_doc, "tuning", records_markdown(out, names))
            return 0
    except ScenarioError as exc:
        print(f"tune.py: error: {exc}", file=sys.stderr)
        return 2
    if args.pool and args.resume is None:
        print("tune.py: error: --pool needs --resume DIR", file=sys.stderr)
        return 2
    if args.budget < 2 or args.rounds < 1 or (args.jobs is not None and args.jobs < 1):
        print("tune.py: error: --budget must be >= 2, --rounds and --jobs >= 1", file=sys.stderr)
        return 2
    engine = Engine(engine_config(args, args.out))
    job = (args.budget, args.rounds, args.seed, args.resume, args.pool, out, engine)
    threads = ThreadPoolExecutor(1 if engine.serial else len(names))
    try:
        futures = {name: threads.submit(_tune_one, name, *job) for name in names}
        for name, future in futures.items():
            print(f"{name}: {future.result()}", flush=True)
    finally:
        engine.close()                  # first: an interrupted tuning's threads then end too
        threads.shutdown(cancel_futures=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
