#!/usr/bin/env python3
"""Wall time of the learning study with one worker and with two, in one run of this script.

    scripts/bench_studies.py [--tasks p2p,line,circle] [--uncertainties shipped,all]
        [--duration S] [--repeat N] [--json]

Runs a reduced learning-study grid (iasbrr_studies.learning_study: every learning-rate and k5
scale and the paper's settings, on the given tasks and uncertainties, each run cut to
--duration) with ``--jobs 1`` (serially in one process: the one-worker baseline, no Dask
overhead) and with ``--jobs 2`` (a local Dask cluster of two worker processes, its start-up
counted), without a cache, alternating ``--repeat`` times. Prints the wall times, their ratio
(two workers / one; best of the repeats each) and whether both gave the same rows bit for bit.
A loaded machine gives other figures: compare ratios of one run only.
"""

import argparse
import sys
import time

from iasbrr_common.console import dump_json, run_main
from iasbrr_studies.cases import parse_list
from iasbrr_studies.engine import Engine, EngineConfig
from iasbrr_studies.learning_study import TASKS, UNCERTAINTIES, run_study, study_cases


def _timed(cases, duration: float, jobs: int) -> tuple[float, list[dict]]:
    start = time.perf_counter()
    with Engine(EngineConfig(jobs=jobs, progress=False)) as engine:
        rows = run_study(cases, duration=duration, engine=engine)
    return time.perf_counter() - start, rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", help=f"comma-separated, default all: {','.join(TASKS)}")
    parser.add_argument("--uncertainties", default="shipped,all",
                        help=f"comma-separated, from {','.join(UNCERTAINTIES)}")
    parser.add_argument("--duration", type=float, default=5.0, help="every run's duration [s]")
    parser.add_argument("--repeat", type=int, default=1, help="timings of each (best counts)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args()
    tasks = parse_list(args.tasks, TASKS, "tasks")
    uncs = parse_list(args.uncertainties, UNCERTAINTIES, "uncertainties")
    cases = study_cases(tasks=tasks, uncertainties=uncs)
    print(f"learning study: {len(cases)} runs of {args.duration:g} s ({', '.join(tasks)}; "
          f"{', '.join(uncs)})", file=sys.stderr, flush=True)
    walls: dict[int, list[float]] = {1: [], 2: []}
    rows: dict[int, list[dict]] = {}
    for k in range(max(1, args.repeat)):
        for jobs in (1, 2):
            wall, rows[jobs] = _timed(cases, args.duration, jobs)
            walls[jobs].append(wall)
            print(f"repeat {k + 1}: {jobs} worker{'s' if jobs > 1 else ''}: {wall:.1f} s",
                  file=sys.stderr, flush=True)
    best = {jobs: min(w) for jobs, w in walls.items()}
    result = {"runs": len(cases), "duration_s": args.duration,
              "wall_s_1_worker": walls[1], "wall_s_2_workers": walls[2],
              "ratio": best[2] / best[1], "identical": repr(rows[1]) == repr(rows[2])}
    if args.json:
        print(dump_json(result))
    else:
        print(f"{len(cases)} runs: 1 worker {best[1]:.1f} s, 2 workers {best[2]:.1f} s, ratio "
              f"{result['ratio']:.3f}; rows identical: {result['identical']}")
    return 0 if result["identical"] else 1


if __name__ == "__main__":
    run_main(main)
