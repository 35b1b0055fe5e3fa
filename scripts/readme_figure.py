#!/usr/bin/env python3
"""Draw the README's picture: the XY paths of an in-process run of a shipped scenario.

    scripts/readme_figure.py [--scenario circle_obstacles] [--out docs/media/formation.png]

The paths, the formation at six instants and the obstacles with their safe radii, as
`iasbrr_studies.analysis.plot_paths` draws them for a bag's report, at 150 dpi.
"""

import argparse
import sys

from iasbrr_bringup.inprocess import simulate
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.console import Progress, run_main
from iasbrr_studies.analysis import plot_paths


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="circle_obstacles",
                        help="shipped scenario or YAML path (default circle_obstacles)")
    parser.add_argument("--out", default="docs/media/formation.png", help="PNG to write")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    result = simulate(scenario, progress=Progress(scenario.duration, scenario.dt,
                                                  enabled=not args.quiet))
    fig = plot_paths(result)
    fig.savefig(args.out, dpi=150, bbox_inches="tight")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run_main(main)
