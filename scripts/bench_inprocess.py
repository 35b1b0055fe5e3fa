#!/usr/bin/env python3
"""
Speed of the in-process reference run for teams of several sizes (prints figures).

    scripts/bench_inprocess.py [--robots 3 10 30] [--duration S] [--rate HZ] [--controller NAME]
                               [--plant planar mujoco]

Each team is the shipped p2p scenario widened to n robots (grid formation from
`formation_leader.trajectory.triangle_offsets`, tree graph). Compilation and cache loading are
excluded by a short warm-up run. Target: >= 50x real time for 3 robots at 1 kHz, and a
cost per robot-step that stays flat or falls as robots are added. With several ``--plant``
models each team runs on each, one after the other, and the cost per robot-step is also given
as a ratio to the first model's (the planar kernel's by default).
"""

import argparse
import time

import numpy as np
import yaml

from iasbrr_bringup.scenario import parse_scenario, scenario_dir
from iasbrr_control.laws import CONTROLLERS
from iasbrr_sim.backend import PLANT_MODELS
from formation_leader.trajectory import triangle_offsets


def team_scenario(n: int, duration: float, rate: float, controller: str,
                  plant: str = "planar") -> dict:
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
    data["plant"]["model"] = plant
    return data


def main() -> None:
    from iasbrr_bringup.inprocess import simulate
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--robots", type=int, nargs="+", default=[3, 10, 30],
                        help="team sizes to measure")
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz]")
    parser.add_argument("--controller", default="orfbls_ihsmc", choices=CONTROLLERS,
                        help="control law")
    parser.add_argument("--plant", nargs="+", default=["planar"], choices=PLANT_MODELS,
                        help="plant models to measure, each team on each")
    args = parser.parse_args()
    print(f"controller {args.controller}, control rate {args.rate:g} Hz, "
          f"{args.duration:g} s simulated per team")
    print(f"{'robots':>6} {'plant':>7} {'steps/s':>10} {'real-time x':>12} {'us/step':>9} "
          f"{'us/robot-step':>14} {'ratio':>6}")
    for n in args.robots:
        first = None
        for plant in args.plant:
            simulate(parse_scenario(team_scenario(n, 0.05, args.rate, args.controller,
                                                  plant)))                      # warm-up
            sc = parse_scenario(team_scenario(n, args.duration, args.rate, args.controller,
                                              plant))
            start = time.perf_counter()
            result = simulate(sc)
            wall = time.perf_counter() - start
            steps = result.steps_done
            cost = wall / steps / n * 1e6
            first = cost if first is None else first
            print(f"{n:>6} {plant:>7} {steps / wall:>10.0f} {sc.duration / wall:>12.1f} "
                  f"{wall / steps * 1e6:>9.1f} {cost:>14.2f} {cost / first:>6.1f}"
                  + ("   (a robot fell: run stopped early)" if result.fell else ""))


if __name__ == "__main__":
    main()
