#!/usr/bin/env python3
"""Explore new random cases of the property tests for as long as asked.

    scripts/fuzz.py [--minutes M] [--test PATTERN]

The suite (scripts/test.sh) runs every property test on a fixed, derandomised set of examples.
This command runs the same tests under the "fuzz" profile of tests/conftest.py (new random
examples on every round, ten times as many per test, no shrinking) round after round until M
minutes have passed. Every failing example is saved as a regression case in tests/regressions/
(one YAML file per case), which tests/test_regressions.py then replays in every suite run:
commit it with the fix. PATTERN selects tests as pytest's ``-k`` does. Exit 0 when nothing
failed, 1 when a round failed (the cases saved are listed), 2 for bad arguments.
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--minutes", type=float, default=10.0,
                        help="wall minutes to explore (default 10); a round still running "
                             "then is stopped")
    parser.add_argument("--test", metavar="PATTERN",
                        help="only the property tests matching PATTERN (pytest -k)")
    args = parser.parse_args()
    if not args.minutes > 0:
        print(f"error: --minutes: must be a positive number, got {args.minutes}", file=sys.stderr)
        return 2
    files = property_test_files()
    venv = ROOT / ".venv" / "bin" / "python"
    python = str(venv) if venv.exists() else sys.executable
    env = {**os.environ, PROFILE_ENV: "fuzz"}
    before = set(REGRESSIONS.glob("*.yaml"))
    end = time.monotonic() + 60.0 * args.minutes
    rounds, failed = 0, 0
    while time.monotonic() < end:
        seed = random.SystemRandom().randrange(2**32)
        cmd = [python, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-c",
               str(ROOT / "pytest.ini"), f"--hypothesis-seed={seed}", *map(str, files)]
        if args.test:
            cmd += ["-k", args.test]
        print(f"fuzz: round {rounds + 1}, seed {seed}", file=sys.stderr, flush=True)
        proc = subprocess.Popen(cmd, cwd=ROOT, env=env)
        try:
            code = proc.wait(timeout=max(1.0, end - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
            print("fuzz: time is up; the last round was stopped", file=sys.stderr)
            break
        rounds += 1
        if code == 5:
            print(f"error: --test: no property test matches {args.test!r}", file=sys.stderr)
            return 2
        if code != 0:
            failed += 1
    new = sorted(set(REGRESSIONS.glob("*.yaml")) - before)
    print(f"fuzz: {rounds} complete round(s) in {args.minutes:g} min, {failed} failed, "
          f"{len(new)} new regression case(s)", file=sys.stderr)
    for path in new:
        print(f"  {path.relative_to(ROOT)}", file=sys.stderr)
    return 1 if failed or new else 0


if __name__ == "__main__":
    sys.exit(main())
