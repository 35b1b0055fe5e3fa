#!/usr/bin/env python3
"""
Replay a recorded run: republish a bag onto its original topics with the original timing.

    scripts/replay.py BAG [--rate R] [--start S] [--topics T ...] [--loop] [--domain-id N]
                          [--clock-hz HZ] [--delay SEC] [--wait-for-subscribers] [--quiet]

BAG is a bag directory (metadata.yaml + .mcap), an .mcap file, or a launcher run folder that
contains ``bag/``. Messages are published raw (the recorded CDR bytes) with each topic's
recorded offered QoS, paced by log time (the sim time of reception in this project's bags)
divided by ``--rate``, starting ``--start`` seconds after the bag's first message. The bag's
own /clock is replayed with everything else (also when --topics leaves it out), so tools with
use_sim_time (``ros2 topic echo``, RViz, scripts/analyze.py on a new recording) see the run as
if it were live; a bag without /clock gets one synthesised from log time at ``--clock-hz``
(default 100, 0 = none). See iasbrr_recording.ros_replay for the details.

DDS environment: with ``--domain-id N`` the project's localhost-only environment
(iasbrr_bringup.dds.localhost_env: loopback-only Fast DDS profile) on domain N; else, if
ROS_DOMAIN_ID is already set, the environment is used as it is (your RMW/discovery settings);
else localhost_env() on a free domain, which is printed. Listeners must use the same domain on
the same host.

Progress on stderr. Exit codes: 0 done, 2 bad arguments / unusable bag (one line on stderr),
130 Ctrl-C, 143 SIGTERM.
"""

import argparse
import os
import signal
import sys
from pathlib import Path

from iasbrr_common.console import run_main
from iasbrr_bringup.dds import apply_localhost_env

PROG = 'replay'


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of usage + error
        print(f'error: {message} (see --help)', file=sys.stderr)
        sys.exit(2)


def _resolve_bag(path: str) -> str:
    p = Path(path)
    if p.is_dir() and not any(p.glob('*.mcap')) and (p / 'bag').is_dir():
        return str(p / 'bag')  # a launcher run folder
    return path


def _on_sigterm(signum, _frame):
    raise SystemExit(143)


def main() -> int:
    parser = _Parser(prog='replay.py', description=__doc__.strip().split('\n\n')[0])
    parser.add_argument('bag', help='bag directory, .mcap file, or run folder with bag/')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='playback speed factor (default 1: as recorded)')
    parser.add_argument('--start', type=float, default=0.0, metavar='S',
                        help='start S seconds (log time) after the first message of the bag')
    parser.add_argument('--topics', nargs='+', metavar='T',
                        help='replay only these topics (plus the recorded /clock)')
    parser.add_argument('--loop', action='store_true', help='start over at the end, forever')
    parser.add_argument('--domain-id', type=int,
                        help='ROS_DOMAIN_ID, with the localhost-only DDS profile')
    parser.add_argument('--clock-hz', type=float, default=100.0, metavar='HZ',
                        help='rate of the synthesised /clock if the bag has none '
                             '(wall-clock Hz; default 100; 0 = no /clock)')
    parser.add_argument('--delay', type=float, default=0.5, metavar='SEC',
                        help='wall seconds between creating the publishers and the first '
                             'message, for subscribers to match (default 0.5)')
    parser.add_argument('--wait-for-subscribers', action='store_true',
                        help='before the delay, wait until every topic has a subscriber')
    parser.add_argument('--quiet', action='store_true', help='no progress on stderr')
    args = parser.parse_args()

    from iasbrr_recording.ros_replay import ReplayError

    if args.domain_id is not None and not 0 <= args.domain_id <= 232:
        raise ReplayError(f'--domain-id: must be in 0..232, got {args.domain_id}')
    if not (args.delay >= 0 and args.delay < float('inf')):
        raise ReplayError(f'--delay: must be a number >= 0, got {args.delay}')

    # The DDS environment must be in place before rclpy creates its context.
    if args.domain_id is not None:
        apply_localhost_env(args.domain_id)
        where = f'ROS_DOMAIN_ID={args.domain_id} (localhost only)'
    elif os.environ.get('ROS_DOMAIN_ID', '').strip():
        where = f'ROS_DOMAIN_ID={os.environ["ROS_DOMAIN_ID"]} (from the environment)'
    else:
        env = apply_localhost_env()
        where = (f'ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} (localhost only; a free domain: '
                 f'listen with ROS_DOMAIN_ID={env["ROS_DOMAIN_ID"]} on this host, or pass '
                 f'--domain-id)')

    from iasbrr_recording.ros_replay import Player, plan_replay
    plan = plan_replay(_resolve_bag(args.bag), rate=args.rate, start=args.start,
                       topics=args.topics, loop=args.loop, clock_hz=args.clock_hz)
    if not args.quiet:
        print(f'{PROG}: publishing on {where}', file=sys.stderr, flush=True)
    signal.signal(signal.SIGTERM, _on_sigterm)
    Player(plan, delay=args.delay, wait_for_subscribers=args.wait_for_subscribers,
           progress=not args.quiet).run()
    return 0


if __name__ == '__main__':
    run_main(main)
