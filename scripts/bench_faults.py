#!/usr/bin/env python3
"""
Degradation under message loss and latency: a sweep of short realtime runs (prints a table).

    scripts/bench_faults.py [SCENARIO] [--drops 0 0.1 0.2 0.3 0.5] [--delays 0 0.01 0.02 0.03 0.05]
        [--grid] [--duration S] [--rate HZ] [--compensation on|off|both] [--repeat N]
        [--rt-priority P] [--png FILE] [--json FILE]

Each point is one distributed realtime run (`iasbrr_bringup.launcher.Launch`, no recorder) of
the scenario (default p2p, three robots, 200 Hz, 6 s) with ``--drop P --delay S`` at every
node's inputs (`iasbrr_common.faults`: the delay is per link, so the plant -> controller ->
plant loop sees twice it). Reported per point: whether a robot fell (and when), the largest
|tilt|, the final formation error and the ISE relative to the fault-free runs (median of all
that stayed up; ``--repeat N``: falls out of N, medians of the runs that stayed up).
Default: the loss sweep at zero delay, the delay sweep at zero loss, and the points that
combine 10 % loss with every delay; ``--grid``: every combination. ``--compensation``: the
controller's delay compensation (`iasbrr_control.predictor`) on (default in realtime), off, or
both (back to back per point, under the same load). The nodes run under SCHED_FIFO as the
launcher starts them (``--rt-priority``, 0: the normal scheduler, where falls depend on the
machine's load as well: a starved process is a late process); the script prints the
scheduling and the load average with the table.
Nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import statistics
import sys
import tempfile
import time
from pathlib import Path

from iasbrr_bringup.launcher import Launch, NodeFailed
from iasbrr_bringup.inprocess import summary
from iasbrr_bringup.run_logs import result_from_logs
from iasbrr_bringup.scenario import load_scenario

FELL_AT = re.compile(r"fell at t = ([0-9.]+) s")


def run_point(sc, drop: float, delay: float, compensation: bool, root: Path,
              rt_priority: int | None, tries: int = 2) -> dict:
    """One run; a run that failed for another reason than a fall is retried (then raises)."""
    for attempt in range(tries):
        try:
            return _run_point(sc, drop, delay, compensation, root, rt_priority)
        except NodeFailed as exc:
            if attempt + 1 == tries:
                raise
            print(f"run failed ({str(exc).splitlines()[0]}); again", file=sys.stderr)


def _run_point(sc, drop: float, delay: float, compensation: bool, root: Path,
               rt_priority: int | None) -> dict:
    out = Path(tempfile.mkdtemp(prefix=f"drop{drop:g}_delay{delay:g}_", dir=root))
    launch = Launch(sc, out, mode="realtime", drop=drop, delay=delay, record=False,
                    rt_priority=rt_priority)
    for spec in launch.specs:
        if spec.key.endswith("/controller"):
            spec.params["predictor.enable"] = compensation
    row = {"drop": drop, "delay_s": delay, "compensation": compensation,
           "scheduling": launch.scheduling}
    try:
        wall = launch.run(timeout_s=120 + 4 * sc.duration)
    except NodeFailed as exc:
        text = str(exc)
        if "fell" not in text:
            raise
        times = [float(m) for log in launch.log_dir.glob("*plant.log")
                 for m in FELL_AT.findall(log.read_text(errors="replace"))]
        row.update(fell=True, fell_at_s=min(times) if times else None)
        return row
    report = summary(result_from_logs(sc, launch.log_dir, wall), mode="realtime")
    row.update(fell=bool(report["fell"]), ISE=report["metrics"]["ISE"],
               max_abs_tilt_rad=report["max_abs_tilt_rad"],
               final_formation_error_m=report["final_formation_error_m"], wall_s=wall)
    return row


def aggregate(rows: list[dict]) -> list[dict]:
    """
    One row per (compensation, loss, delay) over the repetitions.

    Falls counted, the medians of the runs that stayed up.
    """
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault((r["compensation"], r["drop"], r["delay_s"]), []).append(r)
    out = []
    for (comp, drop, delay), runs in groups.items():
        up = [r for r in runs if not r["fell"]]
        falls = [r.get("fell_at_s") for r in runs if r["fell"]]
        out.append({"compensation": comp, "drop": drop, "delay_s": delay, "runs": len(runs),
                    "fell": len(falls), "fell_at_s": [f for f in falls if f is not None],
                    "max_abs_tilt_rad": max((r["max_abs_tilt_rad"] for r in up), default=None),
                    "final_formation_error_m": (statistics.median(
                        r["final_formation_error_m"] for r in up) if up else None),
                    "ISE_rel": (statistics.median(r["ISE_rel"] for r in up) if up else None)})
    return out


def table(groups: list[dict]) -> str:
    lines = ["| compensation | loss | delay per link [ms] | fell (runs) | max \\|tilt\\| [rad] | "
             "final formation error [cm] | ISE / fault-free |",
             "|---|---|---|---|---|---|---|"]
    for g in groups:
        fell = f"{g['fell']}/{g['runs']}"
        if g["fell_at_s"]:
            fell += " at " + ", ".join(f"{t:.2f}" for t in g["fell_at_s"]) + " s"
        if g["ISE_rel"] is None:
            cells = [fell, "–", "–", "–"]
        else:
            cells = [fell, f"{g['max_abs_tilt_rad']:.3f}",
                     f"{100 * g['final_formation_error_m']:.2f}", f"{g['ISE_rel']:.3f}"]
        lines.append(f"| {'on' if g['compensation'] else 'off'} | {100 * g['drop']:g} % | "
                     f"{1000 * g['delay_s']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for comp in (True, False):
        for ax, key, fixed_key, label in ((axes[0], "drop", "delay_s", "loss [%]"),
                                          (axes[1], "delay_s", "drop", "delay per link [ms]")):
            pts = sorted((r[key], r) for r in rows if r["compensation"] == comp
                         and r[fixed_key] == 0)
            if not pts:
                continue
            scale = 100 if key == "drop" else 1000
            xs = [scale * x for x, _ in pts]
            ys = [r["ISE_rel"] if r["ISE_rel"] is not None else float("nan") for _, r in pts]
            line, = ax.plot(xs, ys, "o-", label=f"compensation {'on' if comp else 'off'}")
            fell = [scale * x for x, r in pts if r["ISE_rel"] is None]
            if fell:
                ax.plot(fell, [1.0] * len(fell), "x", color=line.get_color(), markersize=10,
                        label=f"fell (compensation {'on' if comp else 'off'})")
            ax.set_xlabel(label)
    axes[0].set_ylabel("ISE / fault-free ISE")
    axes[0].set_title("message loss (no added delay)")
    axes[1].set_title("added delay per link (no loss)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="p2p",
                        help="shipped scenario or YAML path (default p2p)")
    parser.add_argument("--drops", type=float, nargs="+", default=[0.0, 0.1, 0.2, 0.3, 0.5],
                        help="message-loss probabilities to sweep")
    parser.add_argument("--delays", type=float, nargs="+",
                        default=[0.0, 0.01, 0.02, 0.03, 0.05],
                        help="latencies per link to sweep [s]")
    parser.add_argument("--grid", action="store_true", help="every loss x delay combination")
    parser.add_argument("--duration", type=float, default=6.0,
                        help="simulated seconds per run")
    parser.add_argument("--rate", type=float, default=200.0, help="control rate [Hz]")
    parser.add_argument("--compensation", choices=("on", "off", "both"), default="on",
                        help="the controllers' delay compensation (both: each point twice, "
                             "on and off back to back)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per point")
    parser.add_argument("--rt-priority", type=int, default=None, metavar="P",
                        help="SCHED_FIFO priority of the nodes (default: the launcher's, 50 "
                             "where permitted; 0: the normal scheduler)")
    parser.add_argument("--png", help="write a plot of the two sweeps")
    parser.add_argument("--json", help="write the rows as JSON")
    parser.add_argument("--table-from", metavar="JSON",
                        help="print the table (and plot) of a sweep written with --json")
    args = parser.parse_args()
    if args.table_from:
        saved = json.loads(Path(args.table_from).read_text())
        report(saved["rows"], saved["load"], args, saved.get("robots", 3))
        return 0
    sc = load_scenario(args.scenario, {"duration": args.duration,
                                       "control_rate": args.rate})
    if args.grid:
        points = [(p, d) for p in args.drops for d in args.delays]
    else:
        points = ([(p, 0.0) for p in args.drops] + [(0.0, d) for d in args.delays if d]
                  + [(0.1, d) for d in args.delays if d and 0.1 in args.drops])
    points = list(dict.fromkeys([(0.0, 0.0)] + points))
    comps = {"on": [True], "off": [False], "both": [True, False]}[args.compensation]
    rows = []
    root = Path(tempfile.mkdtemp(prefix="iasbrr_bench_faults_"))
    load = []
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))    # stop the nodes on the way out
    for drop, delay in [pt for pt in points for _ in range(args.repeat)]:
        for comp in comps:              # on/off back to back: the same machine load
            t0 = time.perf_counter()
            row = run_point(sc, drop, delay, comp, root, args.rt_priority)
            load.append(os.getloadavg()[0])
            rows.append(row)
            state = (f"fell at {row.get('fell_at_s')}" if row["fell"]
                     else f"ISE {row['ISE']:.4f}")
            print(f"compensation {'on' if comp else 'off'}, loss {drop:g}, delay {delay:g} s: "
                  f"{state} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "load": load, "robots": sc.n},
                                              indent=1))
    report(rows, load, args, sc.n)
    return 0


def report(rows: list[dict], load: list[float], args, robots: int) -> None:
    # One reference for both settings: the median ISE of every fault-free run that stayed up.
    base = [b["ISE"] for b in rows if b["drop"] == 0.0 and b["delay_s"] == 0.0 and not b["fell"]]
    for r in rows:
        if not r["fell"]:
            r["ISE_rel"] = r["ISE"] / statistics.median(base) if base else float("nan")
    rows.sort(key=lambda r: not r["compensation"])     # stable: the points keep their order
    groups = aggregate(rows)
    print(f"{args.scenario}, {robots} robots, {args.rate:g} Hz realtime, {args.duration:g} s per "
          f"run; fault-free ISE {statistics.median(base):.4f} (median of {len(base)}); load "
          f"average (1 min) during the sweep {min(load):.1f}-{max(load):.1f} on "
          f"{os.cpu_count()} cores; scheduling "
          f"{', '.join(sorted({r.get('scheduling', 'normal') for r in rows}))}")
    print(table(groups))
    if args.png:
        plot(groups, args.png)


if __name__ == "__main__":
    sys.exit(main())
