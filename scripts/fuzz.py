#!/usr/bin/env python3
"""
Explore new random cases of the property tests for as long as asked.

    scripts/fuzz.py [--minutes M] [--test PATTERN]

The suite (scripts/test.sh) runs every property test on a fixed, derandomised set of examples.
This command runs the same tests one at a time, round after round, under the "fuzz" profile of
tests/conftest.py (a new random seed for every run, three times as many examples, no shrinking)
until M minutes have passed. Every failing example is saved as a regression case in
tests/regressions/ (one YAML file per case), which tests/test_regressions.py replays in every
suite run: commit it with the fix. PATTERN selects tests as pytest's ``-k`` does. Exit 0 when
nothing failed, 1 when a test failed (the cases saved are listed), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
import os
import random
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TESTS = ROOT / "tests"
REGRESSIONS = TESTS / "regressions"
PROFILE_ENV = "IASBRR_HYPOTHESIS_PROFILE"       # as tests/_infra.py


def property_test_files() -> list[Path]:
    return sorted(p for p in TESTS.glob("test_*.py")
                  if "from hypothesis import" in p.read_text())


def _pytest(python: str, *args: str) -> list[str]:
    return [python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-c", str(ROOT / "pytest.ini"),
            *args]


def collect(python: str, env: dict, pattern: str | None) -> list[str]:
    """Node ids of the property tests (matching ``pattern``)."""
    args = ["--collect-only", *map(str, property_test_files())]
    if pattern:
        args += ["-k", pattern]
    out = subprocess.run(_pytest(python, *args), cwd=ROOT, env=env, capture_output=True,
                         text=True).stdout
    return [line for line in out.splitlines() if "::" in line and not line.startswith(" ")]


def run_one(python: str, env: dict, test: str, seed: int, timeout: float) -> int | None:
    """One test on one seed; None when stopped at the time limit."""
    proc = subprocess.Popen(_pytest(python, f"--hypothesis-seed={seed}", test), cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.terminate()
        try:
            proc.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()
        return None
    if proc.returncode != 0:
        print(out, file=sys.stderr)
    return proc.returncode


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0,
                        help="wall minutes to explore (default 10); the test still running "
                             "then is stopped")
    parser.add_argument("--test", metavar="PATTERN",
                        help="only the property tests matching PATTERN (pytest -k)")
    args = parser.parse_args()
    if not args.minutes > 0:
        print(f"error: --minutes: must be a positive number, got {args.minutes}", file=sys.stderr)
        return 2
    venv = ROOT / ".venv" / "bin" / "python"
    python = str(venv) if venv.exists() else sys.executable
    env = {**os.environ, PROFILE_ENV: "fuzz"}
    end = time.monotonic() + 60.0 * args.minutes
    tests = collect(python, env, args.test)
    if not tests:
        print(f"error: --test: no property test matches {args.test!r}", file=sys.stderr)
        return 2
    before = set(REGRESSIONS.glob("*.yaml"))
    runs, failed, rng = 0, [], random.SystemRandom()
    order: list[str] = []
    while time.monotonic() < end:
        if not order:                   # a new round, in a new order: short runs differ
            order = rng.sample(tests, len(tests))
        test = order.pop()
        seed = rng.randrange(2**32)
        code = run_one(python, env, test, seed, max(1.0, end - time.monotonic()))
        if code is None:
            print(f"fuzz: time is up; {test} (seed {seed}) was stopped", file=sys.stderr)
            break
        runs += 1
        verdict = "ok" if code == 0 else "FAILED"
        print(f"fuzz: {verdict:6} {test} (seed {seed})", file=sys.stderr, flush=True)
        if code != 0:
            failed.append(test)
    new = sorted(set(REGRESSIONS.glob("*.yaml")) - before)
    print(f"fuzz: {runs} test runs ({runs / len(tests):.1f} rounds of {len(tests)} tests) in "
          f"{args.minutes:g} min, {len(failed)} failed, {len(new)} new regression case(s)",
          file=sys.stderr)
    for path in new:
        print(f"  {path.relative_to(ROOT)}", file=sys.stderr)
    return 1 if failed or new else 0


if __name__ == "__main__":
    sys.exit(main())
