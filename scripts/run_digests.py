#!/usr/bin/env python3
"""
Digests of every array of the shipped runs, to prove a refactor changed no number.

    scripts/run_digests.py [--scenarios a,b,...] [--modes inprocess,lockstep] [--compare]
        [--out FILE]

For each shipped scenario (default all) and mode, runs it and prints one SHA-256 per array of
its `RunResult` (the in-process run's arrays; the lockstep run's arrays as read back from its
bag) and per field of its metrics. ``--compare`` adds a digest of ``compare.py --json``'s table
without the timing column. Save the output before a change and diff it after: equal digests
mean equal bits. Wall times and compute timings are left out; they are not results.
"""

import argparse
import dataclasses
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from iasbrr_studies.analysis import load_bag, run_result
from iasbrr_common.console import run_main
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import load_scenario, shipped_scenarios

ROOT = Path(__file__).resolve().parents[1]
NOT_RESULTS = {"wall_time_s", "compute_us_per_step", "real_time_factor", "mode", "realtime",
               "figures"}   # timings, and the temporary paths of the figures


def _sha(a) -> str:
    a = np.ascontiguousarray(np.asarray(a))
    return hashlib.sha256(str((a.dtype.str, a.shape)).encode() + a.tobytes()).hexdigest()[:16]


def _strip(obj):
    if isinstance(obj, dict):
        return {k: _strip(v) for k, v in obj.items() if k not in NOT_RESULTS}
    if isinstance(obj, list):
        return [_strip(v) for v in obj]
    return obj


def digests(result) -> dict[str, str]:
    """One digest per array of a run and one of its metrics."""
    out = {f.name: _sha(getattr(result, f.name)) for f in dataclasses.fields(result)
           if isinstance(getattr(result, f.name), np.ndarray)}
    out["summary"] = hashlib.sha256(json.dumps(_strip(summary(result)), sort_keys=True)
                                    .encode()).hexdigest()[:16]
    return out


def lockstep(sc, tmp: Path):
    launch = Launch(sc, tmp)
    launch.run(timeout_s=900)
    return run_result(load_bag(launch.bag_dir), sc)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--scenarios", default=",".join(shipped_scenarios()),
                        help="comma-separated shipped scenarios (default: all)")
    parser.add_argument("--modes", default="inprocess,lockstep",
                        help="comma-separated: inprocess, lockstep (default: both)")
    parser.add_argument("--compare", action="store_true",
                        help="also digest compare.py --json (all controllers, tasks)")
    parser.add_argument("--out", metavar="FILE", help="write the JSON here too")
    args = parser.parse_args()
    report: dict[str, dict] = {}
    for name in args.scenarios.split(","):
        sc = load_scenario(name)
        for mode in args.modes.split(","):
            print(f"{name} {mode} ...", file=sys.stderr, flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                result = simulate(sc) if mode == "inprocess" else lockstep(sc, Path(tmp))
            report[f"{name}/{mode}"] = digests(result)
    if args.compare:
        print("compare.py --json ...", file=sys.stderr, flush=True)
        out = subprocess.run([sys.executable, str(ROOT / "scripts" / "compare.py"), "--json"],
                             check=True, capture_output=True, text=True).stdout
        report["compare"] = {"table": hashlib.sha256(json.dumps(_strip(json.loads(out)),
                                                                sort_keys=True).encode())
                             .hexdigest()[:16]}
    text = json.dumps(report, indent=1, sort_keys=True)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    run_main(main)
