#!/usr/bin/env python3
"""
Wall time of the learning study with one worker and with two, in one run of this script.

    scripts/bench_studies.py [--tasks p2p,line,circle] [--uncertainties shipped,all]
        [--duration S] [--repeat N] [--json]

Runs a reduced learning-study grid (iasbrr_studies.learning_study: every learning-rate and k5
scale and the paper's settings, on the given tasks and uncertainties; 84 full-length runs by
default, or each cut to --duration) with ``--jobs 1`` (serially in one process: the one-worker
baseline, no Dask overhead) and with ``--jobs 2`` (a local Dask cluster of two worker
processes, its start-up counted), without a cache, alternating ``--repeat`` times. Prints the
wall times, their ratio (two workers / one; best of the repeats each), the CPU time each used
(this process and its workers) and whether both gave the same rows bit for bit. A loaded
machine gives other figures: compare ratios of one run only.
"""

import argparse
import resource
import sys
import time

from iasbrr_common.console import dump_json, run_main
from iasbrr_studies.cases import parse_list
from iasbrr_studies.engine import Engine, EngineConfig
from iasbrr_studies.learning_study import TASKS, UNCERTAINTIES, run_study, study_cases


def _cpu_s() -> float:
    """CPU time [s] of this process and of its ended children (the local workers)."""
    return sum(r.ru_utime + r.ru_stime for r in (resource.getrusage(resource.RUSAGE_SELF),
                                                 resource.getrusage(resource.RUSAGE_CHILDREN)))


def _timed(cases, duration: float, jobs: int) -> tuple[float, float, list[dict]]:
    start, cpu = time.perf_counter(), _cpu_s()
    with Engine(EngineConfig(jobs=jobs, progress=False)) as engine:
        rows = run_study(cases, duration=duration, engine=engine)
    return time.perf_counter() - start, _cpu_s() - cpu, rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--tasks", help=f"comma-separated, default all: {','.join(TASKS)}")
    parser.add_argument("--uncertainties", default="shipped,all",
                        help=f"comma-separated, from {','.join(UNCERTAINTIES)}")
    parser.add_argument("--duration", type=float, default=None,
                        help="cut every run to this duration [s] (default: the scenarios' own, "
                             "20-40 s)")
    parser.add_argument("--repeat", type=int, default=1, help="timings of each (best counts)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    args = parser.parse_args()
    tasks = parse_list(args.tasks, TASKS, "tasks")
    uncs = parse_list(args.uncertainties, UNCERTAINTIES, "uncertainties")
    cases = study_cases(tasks=tasks, uncertainties=uncs)
    length = "full-length" if args.duration is None else f"{args.duration:g} s"
    print(f"learning study: {len(cases)} {length} runs ({', '.join(tasks)}; {', '.join(uncs)})",
          file=sys.stderr, flush=True)
    walls: dict[int, list[float]] = {1: [], 2: []}
    cpus: dict[int, list[float]] = {1: [], 2: []}
    rows: dict[int, list[dict]] = {}
    for k in range(max(1, args.repeat)):
        for jobs in (1, 2):
            wall, cpu, rows[jobs] = _timed(cases, args.duration, jobs)
            walls[jobs].append(wall)
            cpus[jobs].append(cpu)
            print(f"repeat {k + 1}: {jobs} worker{'s' if jobs > 1 else ''}: {wall:.1f} s wall, "
                  f"{cpu:.1f} s CPU", file=sys.stderr, flush=True)
    best = {jobs: min(w) for jobs, w in walls.items()}
    result = {"runs": len(cases), "duration_s": args.duration,
              "wall_s_1_worker": walls[1], "wall_s_2_workers": walls[2],
              "cpu_s_1_worker": cpus[1], "cpu_s_2_workers": cpus[2],
              "ratio": best[2] / best[1], "identical": repr(rows[1]) == repr(rows[2])}
    if args.json:
        print(dump_json(result))
    else:
        print(f"{len(cases)} runs: 1 worker {best[1]:.1f} s, 2 workers {best[2]:.1f} s, ratio "
              f"{result['ratio']:.3f} (CPU {min(cpus[1]):.1f} s, {min(cpus[2]):.1f} s); rows "
              f"identical: {result['identical']}")
    return 0 if result["identical"] else 1


if __name__ == "__main__":
    run_main(main)
