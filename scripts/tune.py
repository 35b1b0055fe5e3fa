#!/usr/bin/env python3
"""Tune every control law's gains with the same procedure and budget (`iasbrr_studies.tuning`).

    scripts/tune.py [--laws ihsmc,bsmc] [--budget N] [--seed S] [--out DIR]

Writes ``DIR/<law>.yaml`` (default: the package's config/tuned folder, which
`scripts/compare.py` reads for every controller of that law) and prints one line per
evaluation on stderr.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

from iasbrr_studies.cases import TASKS, TUNABLE, tuned_dir
from iasbrr_studies.tuning import DEFAULT_BUDGET, save_tuned, tune


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--laws", default=",".join(TUNABLE),
                        help="comma-separated control laws (default: all)")
    parser.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                        help="evaluations per controller (each runs every task)")
    parser.add_argument("--seed", type=int, default=0,
                        help="seed of the random search (recorded in the tuned file)")
    parser.add_argument("--out", type=Path, default=None, help="folder for the tuned files")
    args = parser.parse_args(argv)
    names = [c for c in args.laws.split(",") if c]
    unknown = [c for c in names if c not in TUNABLE]
    if unknown or args.budget < 1:
        problem = f"unknown law {unknown[0]}" if unknown else "budget must be >= 1"
        print(f"tune.py: error: {problem}; laws: {', '.join(TUNABLE)}", file=sys.stderr)
        return 2
    out = args.out or tuned_dir()
    for name in names:
        start = time.perf_counter()

        def report(i, trial, best, name=name):
            mark = "*" if trial is best else " "
            score = "fell/refused: " + trial.note if not math.isfinite(trial.score) else \
                f"{trial.score:+.4f}"
            print(f"{name} {i + 1:3d}/{args.budget} {mark} {score}  best {best.score:+.4f}  "
                  f"{time.perf_counter() - start:6.1f} s", file=sys.stderr, flush=True)

        history = tune(name, budget=args.budget, seed=args.seed, progress=report)
        path = save_tuned(name, history, out, seed=args.seed, tasks=TASKS)
        print(f"{name}: {path}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
