#!/usr/bin/env python3
"""
Print or write the scenario reference: every scenario key with type, unit, default, limit.

    scripts/scenario_reference.py [--out docs/scenario-reference.md] [--grep PATTERN]

Generated from the config dataclasses' field metadata, the loader's own reads and
`iasbrr_common.validate.LIMITS` (`iasbrr_bringup.scenario_reference`).
"""

import argparse
import re
import sys
from pathlib import Path

from iasbrr_bringup.scenario_reference import reference_markdown
from iasbrr_common.console import run_main


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--out", metavar="MD", help="write the page here (default: stdout)")
    parser.add_argument("--grep", metavar="PATTERN",
                        help="print only the rows whose key matches this regular expression")
    args = parser.parse_args()
    text = reference_markdown()
    if args.grep:
        rows = [line for line in text.splitlines() if line.startswith("| `")
                and re.search(args.grep, line.split("|")[1])]
        print("\n".join(rows))
        return 0
    if args.out:
        Path(args.out).write_text(text)
        print(f"wrote {args.out}", file=sys.stderr)
    else:
        print(text, end="")
    return 0


if __name__ == "__main__":
    run_main(main)
