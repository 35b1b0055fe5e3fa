#!/usr/bin/env python3
"""
Recover a truncated or unfinalised bag (e.g. the recorder was killed) into a new valid bag.

    scripts/bag_recover.py SRC DST

SRC is a bag directory or an .mcap file; DST is the bag directory to create (must
not exist or be empty). Reads SRC front to back, stops at the first truncated or
corrupt record, and writes everything that was complete as a new indexed MCAP
with metadata.yaml. Prints the recovered messages per topic.
Exit codes: 0 recovered, 1 nothing recoverable / bad input, 2 usage.
"""

import argparse
import sys

from iasbrr_recording.bag import recover


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split('\n\n')[0])
    ap.add_argument('src', help='bag directory or .mcap file to recover')
    ap.add_argument('dst', help='new bag directory to write')
    ap.add_argument('--compression', default='zstd', choices=('zstd', 'lz4', 'none'),
                    help='chunk compression of the recovered bag (default zstd)')
    args = ap.parse_args(argv)
    info: dict = {}
    try:
        counts = recover(args.src, args.dst, compression=args.compression, info=info)
    except (OSError, ValueError) as exc:
        print(f'bag_recover: error: {exc}', file=sys.stderr)
        return 1
    for f in info.get('files', []):
        state = 'data section complete' if f.get('complete') else (
            f"truncated/corrupt at byte {f.get('stopped_at')} of {f.get('file_size')}"
            f" ({f.get('reason', 'end of file')})")
        print(f"{f['path']}: {state}")
    for topic, n in sorted(counts.items()):
        print(f'{topic}: {n}')
    print(f'total: {sum(counts.values())} messages recovered into {args.dst}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
