#!/usr/bin/env python3
"""
Keep this machine busy the way a package build beside the suite does, until stopped.

    scripts/busy_load.py [--cpu N] [--no-disk] [--no-spawn] [--seconds S]

Runs ``N`` CPU-bound processes (default 2: both cores of the project's machines), a writer
that writes, fsyncs and deletes 32 MiB files in a temporary folder, and a spawner that starts
short-lived processes (about 50 a second), as a compiler driver does. Two CPU hogs alone do
not reproduce what a build does to a realtime run (SCHED_FIFO nodes outrun them); disk writes
and process churn add kernel work that no priority outruns. Stops on SIGINT/SIGTERM or after
``--seconds``; every process it started is stopped by its PID. `scripts/test.sh --busy` runs
the suite beside it.
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import tempfile
import time

_HOG = "while True: pass"
_DISK = """
import os, sys
folder = sys.argv[1]
block = os.urandom(1 << 20)
while True:
    path = os.path.join(folder, 'busy.bin')
    with open(path, 'wb') as f:
        for _ in range(32):
            f.write(block)
        f.flush()
        os.fsync(f.fileno())
    os.unlink(path)
"""
_SPAWN = """
import subprocess, time
while True:
    subprocess.run(['/bin/true'])
    time.sleep(0.02)
"""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--cpu", type=int, default=2, help="CPU-bound processes (default 2)")
    parser.add_argument("--no-disk", action="store_true", help="no disk writer")
    parser.add_argument("--no-spawn", action="store_true", help="no process spawner")
    parser.add_argument("--seconds", type=float, default=None,
                        help="stop after this many seconds (default: until SIGINT/SIGTERM)")
    args = parser.parse_args()
    if args.cpu < 0:
        parser.error("--cpu must be >= 0")
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    with tempfile.TemporaryDirectory(prefix="iasbrr_busy_") as folder:
        codes = [_HOG] * args.cpu + ([] if args.no_disk else [_DISK]) + (
            [] if args.no_spawn else [_SPAWN])
        procs = [subprocess.Popen([sys.executable, "-c", code, folder],
                                  stdin=subprocess.DEVNULL) for code in codes]
        print(f"busy_load: {args.cpu} CPU hogs, disk writer {'off' if args.no_disk else 'on'}, "
              f"spawner {'off' if args.no_spawn else 'on'} (PIDs "
              f"{' '.join(str(p.pid) for p in procs)})", file=sys.stderr, flush=True)
        end = None if args.seconds is None else time.monotonic() + args.seconds
        try:
            while not stop and (end is None or time.monotonic() < end):
                time.sleep(0.2)
        finally:
            for p in procs:
                p.kill()
            for p in procs:
                p.wait()
    return 0


if __name__ == "__main__":
    sys.exit(main())
