#!/usr/bin/env python3
"""Speed of the in-process reference run for teams of several sizes (prints figures).

    scripts/bench_inprocess.py [--robots 3 10 30] [--duration S] [--rate HZ] [--controller NAME]

Each team is the shipped p2p scenario widened to n robots (grid formation from
`formation_leader.trajectory.triangle_offsets`, tree graph). Compilation and cache loading are
excluded by a short warm-up run. Target: >= 50x real time for 3 robots at 1 kHz, and a
cost per robot-step that stays flat or falls as robots are added.
"""

import argparse
import time

import numpy as np
import yaml

from iasbrr_bringup.scenario import parse_scenario, scenario_dir
from iasbrr_control.laws import CONTROLLERS
from formation_leader.trajectory import triangle_offsets


def team_scenario(n: int, duration: float, rate: float, controller: str) -> dict:
    data = yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())
    names = [f"robot_{i + 1}" for i in range(n)]
    offsets = triangle_offsets(n, side=1.0)
    rng = np.random.default_rng(n)
    data["robots"] = [{"name": name, "initial": {
        "position": (offsets[i] + rng.uniform(-0.2, 0.2, 2)).tolist(),
        "tilt": rng.uniform(-0.02, 0.02, 2).tolist()}} for i, name in enumerate(names)]
    data["graph"] = {"edges": [[names[0], name] for name in names[1:]], "pinned": [names[0]]}
    data.update(duration=duration, control_rate=rate, name=f"bench_{n}")
    data["controller"]["name"] = controller
    return data


def main() -> None:
    from iasbrr_bringup.inprocess import simulate
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[3, 10, 30],
                        help="team sizes to measure")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    parser.add_argument("--controller", default="orfbls_ihsmc", choices=CONTROLLERS,
                        help="control law")
    args = parser.parse_args()
    print(f"controller {args.controller}, control rate {args.rate:g} Hz, "
          f"{args.duration:g} s simulated per team")
    print(f"{'robots':>6} {'steps/s':>10} {'real-time x':>12} {'us/step':>9} "
          f"{'us/robot-step':>14}")
    for n in args.robots:
        simulate(parse_scenario(team_scenario(n, 0.05, args.rate, args.controller)))  # warm-up
        sc = parse_scenario(team_scenario(n, args.duration, args.rate, args.controller))
        start = time.perf_counter()
        result = simulate(sc)
        wall = time.perf_counter() - start
        steps = result.steps_done
        print(f"{n:>6} {steps / wall:>10.0f} {sc.duration / wall:>12.1f} "
              f"{wall / steps * 1e6:>9.1f} {wall / steps / n * 1e6:>14.2f}"
              + ("   (a robot fell: run stopped early)" if result.fell else ""))


if __name__ == "__main__":
    main()
