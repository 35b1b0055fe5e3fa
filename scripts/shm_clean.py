#!/usr/bin/env python3
"""
Remove the Fast DDS shared-memory segments of dead processes (``/dev/shm/fastrtps_*``).

    scripts/shm_clean.py [--dry-run] [--dir DIR]

A node killed by SIGKILL leaves its segment behind (a few MB in RAM each); the launcher removes
them after a run in which a node was killed, and this script does it at any time, like
`fastdds shm clean` of a full ROS 2 install. Segments of live processes are never touched.
"""

import argparse
import sys
from pathlib import Path

from iasbrr_bringup.shm import SHM_DIR, clean_dead_segments, dead_segments, segment_of


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--dry-run", action="store_true", help="list, remove nothing")
    parser.add_argument("--dir", type=Path, default=SHM_DIR, help="shared-memory folder")
    args = parser.parse_args()
    if args.dry_run:
        dead = dead_segments(args.dir)
        for lock in dead:
            print(segment_of(lock))
        print(f"{len(dead)} segments of dead processes", file=sys.stderr)
        return 0
    cleaned = clean_dead_segments(args.dir)
    print(f"removed {cleaned.segments} segments of dead processes "
          f"({cleaned.bytes / 2**20:.1f} MiB)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
