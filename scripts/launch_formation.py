#!/usr/bin/env python3
"""
Run a formation scenario as the distributed ROS 2 system: by default one process per node.

    scripts/launch_formation.py SCENARIO [--mode lockstep|realtime] [--controller NAME]
        [--duration S] [--out DIR] [--json] [--domain-id N] [--only NODE ...]
        [--compose none|robot|all] [--record-via tap|topics]
        [--wide-discovery | --interface ADDR [--peers ADDR,...]] [--drop P] [--delay S]
        [--rt-priority P] [--max-missed FRACTION]

Starts a plant and a controller per robot, the virtual leader and the obstacle node, with
DDS kept on the loopback interface (``--wide-discovery`` opts into other hosts), shows
progress, and prints the same metrics as scripts/simulate.py (``--json``: one object, with
``mode`` and ``compose`` set, ``real_time_factor`` over the window from the first step to the
last, ``start_to_first_step_s``, and in realtime ``realtime.missed_fraction``). ``--compose``
places the nodes in processes: one per node (``none``, the default), one per robot's pair
(``robot``), or one container for all (``all``); the recorder always runs alone, and in
lockstep gets the per-period topics through each process's tap (``--record-via``,
`iasbrr_common.tap`). The run's
domain is ``--domain-id``, else the environment's ROS_DOMAIN_ID, else a free one; at start it
prints the line that lets another shell watch the run, and warns (while the nodes start) if
other nodes are in the domain. Ctrl-C stops every node (exit 130), SIGTERM too (exit 143),
with one line saying the sim time reached and the bag. In realtime mode the loop's nodes run
under SCHED_FIFO (``--rt-priority``, 50) when the user may.

Realtime mode says whether the machine kept time: the progress line shows the missed share of
node-periods so far, and the end of the run one line with the share, the count, the share per
node kind and, above the limit, what to try; the JSON's ``realtime`` object carries
``missed_by_kind``, ``max_missed_fraction`` and the flag ``missed_over_limit``. The limit is
1 % of the node-periods (``--max-missed``; `iasbrr_bringup.timekeeping`). A realtime run that
stops on a failure (a robot that fell) prints that line too, from the nodes' counts so far,
when they were over the limit: a likely cause.

Exit status: 0 a complete run; 1 a node failed, a robot fell, or a lockstep bag lost messages;
2 bad input (scenario, option, --out); 4 a realtime run that missed more than ``--max-missed``
of its node-periods (1 wins over 4); 130 Ctrl-C; 143 SIGTERM.
"""

import time

STARTED = time.time()           # the launcher's start, for start_to_first_step_s

import argparse
import os
import signal
import sys
import tempfile
from pathlib import Path

from iasbrr_bringup.cli import add_scenario_arguments, print_report, scenario_from_args

from iasbrr_common.console import run_main
from iasbrr_bringup.dds import watch_command
from iasbrr_bringup.launcher import PLACEMENTS, RECORD_VIA, SHUTDOWN_GRACE_S, Launch, NodeFailed
from iasbrr_bringup.inprocess import summary
from iasbrr_bringup.scenario import ScenarioError
from iasbrr_bringup.timekeeping import (EXIT_MISSED, MAX_MISSED_FRACTION, judge, judge_live,
                                        what_to_try)


def _terminate(signum, _frame):
    raise SystemExit(143)


def _stop_line(signame: str, launch: Launch, sim_time: float, duration: float) -> str:
    """Describe what a stop by signal leaves behind, in one line."""
    if not launch.record or not any(s.service for s in launch.specs):
        bag = "no bag recorded by this launcher"
    elif launch.bag_finalised:
        bag = f"bag {launch.bag_dir} finalised"
    else:
        bag = (f"bag {launch.bag_dir} NOT finalised (recover it with scripts/bag_recover.py "
               f"{launch.bag_dir}/bag_0.mcap NEW_BAG)")
    return f"stopped by {signame} at sim time t = {sim_time:.2f} s of {duration:.2f} s; {bag}"


def main() -> int:
    # Ctrl-C works even when the launcher was started with SIGINT ignored (``&`` in a
    # script); the nodes then inherit the default disposition, not the ignored one.
    signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    add_scenario_arguments(parser, out_help="run folder: scenario.yaml, params.yaml, bag/, "
                                            "nodes/ (each node's log and run log); default "
                                            "a new temporary folder")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="lockstep (default): every node computes period k from inputs "
                             "stamped k, deterministic, equal to simulate.py; realtime: "
                             "wall-clock /clock, latest inputs held")
    parser.add_argument("--domain-id", type=int, metavar="N",
                        help="ROS domain of the run, 0-232 (default: ROS_DOMAIN_ID of the "
                             "environment, else a free one in 10-101)")
    parser.add_argument("--only", nargs="+", metavar="NODE",
                        help="start only these (one host of a team on several): a robot "
                             "name (its plant and controller), robot/plant, robot/controller, "
                             "leader, obstacle_field, recorder")
    parser.add_argument("--compose", choices=PLACEMENTS, default="none",
                        help="processes: none (default), one per node; robot, one per robot "
                             "(its plant and controller) beside the leader, obstacle and "
                             "recorder processes; all, one container with every node but the "
                             "recorder. Results are the same in every placement")
    parser.add_argument("--record-via", choices=RECORD_VIA, default="tap",
                        help="lockstep: how the recorder gets the per-period topics: tap "
                             "(default), one message per process and period; topics, a "
                             "subscription to each. The bag is the same")
    parser.add_argument("--wide-discovery", action="store_true",
                        help="discover over every interface (several hosts in one domain)")
    parser.add_argument("--interface", metavar="ADDR",
                        help="several hosts: this host's IPv4 address; DDS then uses UDP on "
                             "this interface only (no shared memory, no multicast)")
    parser.add_argument("--peers", metavar="ADDR,...", default="",
                        help="several hosts: the other hosts' addresses (unicast discovery)")
    parser.add_argument("--drop", type=float, default=0.0, metavar="P",
                        help="realtime: probability that a node loses an incoming message")
    parser.add_argument("--delay", type=float, default=0.0, metavar="S",
                        help="realtime: latency added to every incoming message [s]")
    parser.add_argument("--rt-priority", type=int, default=None, metavar="P",
                        help="realtime: SCHED_FIFO priority of every node but the recorder "
                             "(default 50 where permitted; 0: the normal scheduler)")
    parser.add_argument("--max-missed", type=float, default=None, metavar="FRACTION",
                        help=f"realtime: the share of node-periods the nodes may miss (be too "
                             f"late for) before the run counts as not keeping time: then exit "
                             f"status {EXIT_MISSED} (default {MAX_MISSED_FRACTION:g})")
    parser.epilog += (f" Exit status: 0 a complete run; 1 a node failed, a robot fell or a "
                      f"lockstep bag lost messages; 2 bad input; {EXIT_MISSED} realtime: "
                      f"more node-periods missed than --max-missed; 130 Ctrl-C; 143 SIGTERM.")
    args = parser.parse_args()
    scenario = scenario_from_args(args)
    if args.max_missed is not None and args.mode != "realtime":
        raise ScenarioError("--max-missed: missed periods are a realtime measure "
                            "(--mode realtime)")
    max_missed = MAX_MISSED_FRACTION if args.max_missed is None else args.max_missed
    if not 0.0 <= max_missed <= 1.0:
        raise ScenarioError(f"--max-missed: a fraction of the node-periods, 0 to 1, got "
                            f"{args.max_missed:g}")
    out = Path(args.out) if args.out else Path(tempfile.mkdtemp(prefix="iasbrr_run_"))
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ScenarioError(f"--out: cannot write to {out}: {exc.strerror}") from None
    if (out / "bag").exists():
        raise ScenarioError(f"--out: {out} already holds a run (bag/); choose a new folder")
    try:
        launch = Launch(scenario, out, mode=args.mode, domain_id=args.domain_id,
                        wide_discovery=args.wide_discovery, only=args.only, drop=args.drop,
                        delay=args.delay, interface=args.interface,
                        peers=tuple(p for p in args.peers.split(",") if p.strip()),
                        rt_priority=args.rt_priority, compose=args.compose,
                        record_via=args.record_via)
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    os.environ.update(launch.env)              # the progress node joins the run's domain
    from iasbrr_bringup.ros_progress import ProgressNode
    progress = ProgressNode(scenario.duration, quiet=args.quiet,
                            missed_in=launch.log_dir if args.mode == "realtime" else None)
    signal.signal(signal.SIGTERM, _terminate)
    print(f"run folder {out}, ROS_DOMAIN_ID={launch.domain_id}, "
          f"{len(launch.specs)} nodes in {len(launch.processes)} processes "
          f"(--compose {args.compose})", file=sys.stderr)
    print(f"watch it from another shell (ROS 2 Jazzy sourced): {watch_command(launch.env)}",
          file=sys.stderr)
    if args.mode == "realtime":
        print(f"realtime scheduling: {launch.scheduling}", file=sys.stderr)
    # The domain check runs while the nodes start: with --only, the rest of the team is
    # expected in the domain, so there is none.
    check = [] if args.only else [s.fqn for s in launch.specs]

    def tick() -> None:
        progress()
        others = progress.others(check) if check else None
        if others is None:
            return
        check.clear()
        if others:
            shown = ", ".join(others[:5]) + (" ..." if len(others) > 5 else "")
            print(f"\nwarning: ROS_DOMAIN_ID={launch.domain_id} already has {len(others)} "
                  f"other node(s) ({shown}); they may disturb this run: choose another "
                  f"domain with --domain-id", file=sys.stderr)

    try:
        wall = launch.run(tick)
        progress.drain()
    except NodeFailed as exc:
        print(f"\nerror: {exc}", file=sys.stderr)
        if args.mode == "realtime":     # the nodes' counts so far: a likely cause
            live = judge_live(launch.log_dir, max_missed,
                              what_to_try(scenario, args.compose, launch.scheduling))
            if live is not None and live.over_limit:
                print("warning: " + live.line(), file=sys.stderr)
        return 1
    except (KeyboardInterrupt, SystemExit) as exc:    # every node is stopped by now
        signame = "SIGTERM" if isinstance(exc, SystemExit) else "SIGINT"
        print("\n" + _stop_line(signame, launch, progress.sim_time, scenario.duration),
              file=sys.stderr)
        raise
    finally:
        progress.close()
        for fqn in launch.hung:
            print(f"warning: node {fqn} completed its run but hung in its DDS shutdown; "
                  f"stopped after {SHUTDOWN_GRACE_S:g} s", file=sys.stderr)
        if launch.shm_cleaned.segments:
            print(f"removed {launch.shm_cleaned.segments} Fast DDS shared-memory segments of "
                  f"killed processes ({launch.shm_cleaned.bytes / 2**20:.1f} MiB)",
                  file=sys.stderr)
    print(file=sys.stderr)
    if args.only:
        return 0
    from iasbrr_bringup.run_logs import (cpu_per_node_period, result_from_logs, tick_latency,
                                         timing_counts)
    result = result_from_logs(scenario, launch.log_dir, wall)
    report = summary(result, mode=args.mode)
    report["compose"] = args.compose
    # Sim time over the wall time of the stepping window (summary's figure includes start-up).
    # (None when fewer than two /clock were taken: then the whole run's figure stays.)
    if progress.real_time_factor is not None:
        report["real_time_factor"] = progress.real_time_factor
    first = progress.first_step_wall
    report["start_to_first_step_s"] = None if first is None else round(first - STARTED, 3)
    report["cpu_us_per_node_period"] = cpu_per_node_period(scenario, launch.log_dir)
    timekeeping = None
    if args.mode == "realtime":
        counts = timing_counts(scenario, launch.log_dir)
        timekeeping = judge(scenario, launch.log_dir, result.steps_done, max_missed,
                            args.compose, launch.scheduling)
        report["realtime"] = {key: {"total": sum(v.values()), **v} for key, v in counts.items()}
        report["realtime"].update(
            missed_fraction=timekeeping.fraction, **timekeeping.as_json(),
            scheduling=launch.scheduling, latency_ms=tick_latency(scenario, launch.log_dir))
    lost = {}
    if launch.record:
        from iasbrr_bringup.run_logs import lost_messages
        topics = launch.bag_topics()
        report["bag"] = {"path": str(launch.bag_dir), "topics": topics}
        lost = lost_messages(topics) if args.mode == "lockstep" else {}
    print_report(report, as_json=args.json)
    for topic, c in lost.items():
        print(f"error: the bag holds {c['recorded']} messages of {topic}, its publisher sent "
              f"{c['published']} (a lockstep bag must hold every message)", file=sys.stderr)
    if timekeeping is not None:
        print(("warning: " if timekeeping.over_limit else "") + timekeeping.line(),
              file=sys.stderr)
    if result.fell or lost:
        return 1
    return 0 if timekeeping is None else timekeeping.exit_code


if __name__ == "__main__":
    run_main(main)
