#!/usr/bin/env python3
"""
How fast the launcher notices a killed node, and how long stopping the rest takes.

    scripts/bench_crash.py [SCENARIO] [--repeat N] [--poll S] [--rate HZ]
        [--victims robot_2/controller robot_1/plant leader obstacle_field]

For every victim and repetition: a lockstep run of the scenario (default p2p at 200 Hz, with
the recorder) is started with `iasbrr_bringup.launcher.Launch`, the victim is SIGKILLed by PID
once /clock has reached 2 s of sim time, and the launcher's own loop (``Launch.poll`` every
``--poll`` seconds, 50 ms as in ``Launch.run``) runs until it raises `NodeFailed`. Reported:
the time from the kill to the failure (notice), from the failure until every process is gone
and the bag is finalised (stop), and the number of the dead node's last messages the bag
lacks. Nothing here asserts; timings depend on the machine's load (printed).
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

from iasbrr_recording.bag import BagReader
from iasbrr_bringup.dds import localhost_env, unique_domain_id
from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.scenario import load_scenario

VICTIM_TOPIC = {"robot_2/controller": "/robot_2/cmd", "robot_1/plant": "/robot_1/state",
                "leader": "/leader/reference", "obstacle_field": "/leader/field_shift"}


class ClockWatch:
    """The run's sim step, from /clock, in this process (joins the runs' domain)."""

    def __init__(self, env: dict[str, str], dt_ns: int) -> None:
        os.environ.update(env)
        import rclpy
        from rosgraph_msgs.msg import Clock
        from iasbrr_common.ros_io import qos_profile
        from iasbrr_common.topics import CLOCK_TOPIC, STEP_QOS, step_of
        self.rclpy, self.step_of, self.dt_ns = rclpy, step_of, dt_ns
        rclpy.init()
        self.node = rclpy.create_node("crash_bench_probe")
        self.node.create_subscription(Clock, CLOCK_TOPIC, self._on_clock, qos_profile(STEP_QOS))
        self.step = -1

    def _on_clock(self, msg) -> None:
        self.step = max(self.step, self.step_of(msg.clock.sec, msg.clock.nanosec, self.dt_ns))

    def drain(self) -> None:
        """Take what the previous run left queued, then forget it."""
        quiet = time.monotonic()
        while time.monotonic() - quiet < 0.3:
            before = self.step
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            if self.step != before:
                quiet = time.monotonic()
        self.step = -1

    def wait_for(self, step: int, launch: Launch) -> None:
        deadline = time.monotonic() + 120
        while self.step < step and time.monotonic() < deadline:
            self.rclpy.spin_once(self.node, timeout_sec=0.05)
            launch.poll()


def one(sc, victim: str, poll_s: float, root: Path, domain: int, watch: ClockWatch) -> dict:
    out = Path(tempfile.mkdtemp(prefix=victim.replace("/", "_") + "_", dir=root))
    launch = Launch(sc, out, domain_id=domain)
    watch.drain()
    try:
        launch.start()
        watch.wait_for(400, launch)                 # 2 s of sim time
        child = launch.process_of(victim)
        t_kill = time.perf_counter()
        os.kill(child.proc.pid, signal.SIGKILL)
        try:
            while not launch.poll():
                time.sleep(poll_s)
            raise RuntimeError("the run ended without noticing the crash")
        except NodeFailed as exc:
            t_notice = time.perf_counter()
            assert child.label in str(exc)
    finally:
        t_stop0 = time.perf_counter()
        launch.stop()
        t_stopped = time.perf_counter()
    counts = BagReader(launch.bag_dir).counts()
    survivors = [counts[t] for t in counts if t.endswith("/state") and t != VICTIM_TOPIC[victim]]
    return {"notice_s": t_notice - t_kill, "stop_s": t_stopped - t_stop0,
            "victim_msgs": counts.get(VICTIM_TOPIC[victim], 0), "survivor_msgs": max(survivors)}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="p2p",
                        help="shipped scenario or YAML path (default p2p; run for 60 s)")
    parser.add_argument("--repeat", type=int, default=3, help="kills per node type")
    parser.add_argument("--poll", type=float, default=0.05,
                        help="the launcher's poll interval [s]")
    parser.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    parser.add_argument("--victims", nargs="+", default=list(VICTIM_TOPIC),
                        choices=list(VICTIM_TOPIC), metavar="NODE",
                        help=f"nodes to kill, one at a time (default all: "
                             f"{', '.join(VICTIM_TOPIC)})")
    args = parser.parse_args()
    sc = load_scenario(args.scenario, {"duration": 60.0, "control_rate": args.rate})
    root = Path(tempfile.mkdtemp(prefix="iasbrr_bench_crash_"))
    domain = unique_domain_id()
    watch = ClockWatch(localhost_env(domain), int(round(1e9 / args.rate)))
    print("| killed node | notice after kill [ms] median (min-max) | stop + bag finalised [s] | "
          "messages of the dead node's main topic in the bag vs a survivor's state |")
    print("|---|---|---|---|")
    load = []
    for victim in args.victims:
        rows = [one(sc, victim, args.poll, root, domain, watch) for _ in range(args.repeat)]
        load.append(os.getloadavg()[0])
        ms = [1000 * r["notice_s"] for r in rows]
        print(f"| {victim} | {statistics.median(ms):.0f} ({min(ms):.0f}-{max(ms):.0f}) | "
              f"{statistics.median(r['stop_s'] for r in rows):.2f} | "
              + ", ".join(f"{r['victim_msgs']} / {r['survivor_msgs']}" for r in rows) + " |")
        sys.stdout.flush()
    print(f"\npoll interval {1000 * args.poll:g} ms, {args.repeat} runs per node, load average "
          f"(1 min) {min(load):.1f}-{max(load):.1f} on {os.cpu_count()} cores")
    return 0


if __name__ == "__main__":
    sys.exit(main())
