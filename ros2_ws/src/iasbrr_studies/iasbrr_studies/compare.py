# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Controller comparison (this project's Table I and Figs. 5-6 of the paper), ROS-free.

Every controller named in ``CONTROLLERS`` (the tuple the scenario loader accepts as
``controller.name``) runs the shipped ``p2p``, ``line`` and ``circle`` scenarios (three robots,
triangular formation, Table I and Fig. 5) and their ``*_obstacles`` variants (Fig. 6), either
in-process (`reference.simulate`) or as the distributed lockstep system (`launcher.Launch`; the
metrics then come from the node logs, `run_logs.result_from_logs`).

Indexes: ISE, IAE, ITAE, ITSE as defined once in `metrics.METRICS_DEFINITION`.

Controller cost, ``compute_us_per_step`` (`COMPUTE_DEFINITION`): the mean wall time of one
robot's control-law evaluation per control period, in microseconds, without the plant:

* in-process: the team control kernel is re-run, compiled, over the logged states of the run
  (`control_cost_us`): the loop is timed as a whole on the thread's CPU clock (other load on
  the machine does not count) and divided by steps x robots, so neither the plant, the
  potential field nor Python call overhead is counted;
* lockstep: the mean of the ``compute_ns`` every controller node logs per step (the node times
  its own law evaluation); NaN when the nodes log no ``compute_ns``.
"""

from __future__ import annotations

import csv
import io
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable

import numba
import numpy as np

from iasbrr_control.bundles import Command, TeamInputs
from iasbrr_control.ihsmc import N_DIAG
from iasbrr_control.team import team_control
from iasbrr_sim.model import STATE_X

from iasbrr_bringup.metrics import (ESTIMATION_DEFINITION, METRICS_DEFINITION, NAMES as INDEXES,
                                    SMOOTHNESS)
from iasbrr_bringup.inprocess import RunResult, build_setup, simulate, summary
from iasbrr_bringup.scenario import (CONTROLLERS, Scenario, ScenarioError, load_scenario,
                                     parse_scenario)

from iasbrr_sim.backend import PLANT_MODELS

from .cases import (FIGURE_DPI, GAIN_SETS, TASKS, controller_overrides, controllers,
                    parse_list)
from .engine import Engine, add_engine_arguments

__all__ = ["add_study_arguments", "MODES", "COMPUTE_DEFINITION", "ROW_KEYS",
           "Run", "run_scenario", "control_cost_us", "lockstep_compute_us", "compare",
           "table_markdown", "table_csv", "best_marks", "cells_won", "formation_errors",
           "plot_task", "CompareResult", "splice_doc"]

MODES = ("inprocess", "lockstep")
ROW_KEYS = ("task", "controller", *INDEXES, *SMOOTHNESS, "r2_mean", "compute_us_per_step",
            "plant_model")
MARKED = INDEXES + SMOOTHNESS + ("compute_us_per_step",)   # lower is better
COMPUTE_DEFINITION = (
    "compute_us_per_step: mean wall time of one robot's control-law evaluation per control "
    "period [us], plant excluded; in-process: the compiled team control kernel re-run over the "
    "run's logged states, the whole loop timed on the thread CPU clock (best of 3) / (steps x "
    "robots); lockstep: mean of the controller nodes' logged wall-clock compute_ns")


# --------------------------------------------------------------------------- controller cost

@numba.njit(cache=True)
def _control_loop(ctrl, states, offset_pos, leader_log):
    """
    Run the team control kernel once per logged step; return the last command.

    ctrl a fresh `bundles.TeamController`; states (N, n, 2, 4), offset_pos (N, n, 2) position
    offsets incl. field shifts, leader_log (N, 3, 2). The command is returned so that the work
    cannot be optimised away.
    """
    N, n = states.shape[0], states.shape[1]
    offsets = np.zeros((n, 3, 2))
    leader = np.empty((3, 2))
    out = Command(np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, 2, N_DIAG)))
    for k in range(N):
        for i in range(n):
            for p in range(2):
                offsets[i, 0, p] = offset_pos[k, i, p]
        leader[:] = leader_log[k]
        team_control(ctrl, TeamInputs(states[k], offsets, leader), k == 0, out)
    return out.u.copy()


def control_cost_us(sc: Scenario, result: RunResult, repeats: int = 3) -> float:
    """
    Return the mean time [us] of one robot's control law per step.

    Re-runs the compiled team control kernel over the logged (true) states of ``result``; the
    plant is not stepped. Measured on this thread's CPU clock, so that other processes on a
    shared machine do not count (on an idle machine it equals the wall time).

    `_control_loop` is the only code to adapt when the kernels' signatures change. Sensor noise
    is not re-drawn (the cost does not depend on the values); the field shifts enter as the
    logged reference positions. Best of ``repeats`` timings (each from the initial estimator
    parameters), so that other load on the machine counts least.
    """
    steps = result.steps_done
    if steps == 0:
        return float("nan")
    states = np.ascontiguousarray(result.state[:steps])
    offset_pos = np.ascontiguousarray(result.reference[:steps] - result.leader[:steps, None, 0])
    leader = np.ascontiguousarray(result.leader[:steps])
    _control_loop(build_setup(sc).controller, states[:1], offset_pos[:1], leader[:1])   # compile
    best = math.inf
    for _ in range(max(1, repeats)):
        ctrl = build_setup(sc).controller                           # fresh estimator
        start = time.thread_time_ns()
        _control_loop(ctrl, states, offset_pos, leader)
        best = min(best, time.thread_time_ns() - start)
    return best / 1e3 / (steps * sc.n)


def lockstep_compute_us(sc: Scenario, log_dir: str | Path) -> float:
    """
    Return the mean of the ``compute_ns`` the controller nodes logged (one per step) [us].

    NaN when the logs hold none.
    """
    values = []
    for name in sc.robot_names:
        path = Path(log_dir) / f"{name}__controller.npz"
        with np.load(path) as data:
            if "compute_ns" not in data.files:
                return float("nan")
            values.append(np.asarray(data["compute_ns"], dtype=np.float64))
    allv = np.concatenate(values) if values else np.zeros(0)
    return float(allv.mean() / 1e3) if allv.size else float("nan")


# --------------------------------------------------------------------------- runs

@dataclass
class Run:
    """One controller on one scenario."""

    task: str
    controller: str
    scenario: Scenario
    result: RunResult
    report: dict
    compute_us: float


def run_scenario(sc: Scenario, task: str, mode: str = "inprocess",
                 workdir: str | Path | None = None) -> Run:
    """Run ``sc`` in-process or lockstep (``workdir``: the lockstep run folder)."""
    if mode == "inprocess":
        result = simulate(sc)
        cost = control_cost_us(sc, result)
    elif mode == "lockstep":
        from iasbrr_bringup.launcher import Launch
        from iasbrr_bringup.run_logs import result_from_logs
        import tempfile
        out = Path(workdir) if workdir is not None else Path(
            tempfile.mkdtemp(prefix=f"iasbrr_cmp_{sc.name}_{sc.controller.name}_"))
        launch = Launch(sc, out, record=False)
        wall = launch.run(timeout_s=max(600.0, 60.0 * sc.duration))
        result = result_from_logs(sc, launch.log_dir, wall)
        cost = lockstep_compute_us(sc, launch.log_dir)
    else:
        raise ScenarioError(f"--mode: unknown mode {mode!r}; choose from {', '.join(MODES)}")
    return Run(task, sc.controller.name, sc, result, summary(result, mode=mode), cost)


def inprocess_run(item: tuple[str, dict]) -> Run:
    """
    Run ``(task, resolved scenario data)`` in-process (`run_scenario`).

    The run function `compare` maps over an `Engine`.
    """
    task, data = item
    return run_scenario(parse_scenario(data, name=data["name"]), task)


def _row(run: Run) -> dict:
    m = run.report["metrics"]
    est = run.report.get("estimation")
    return {"task": run.task, "controller": run.controller,
            "plant_model": run.scenario.plant_model,
            **{k: float(m[k]) for k in INDEXES + SMOOTHNESS},
            "r2_mean": float(est["r2_mean"]) if est else float("nan"),
            "compute_us_per_step": float(run.compute_us)}


def _extra(run: Run) -> dict:
    r = run.report
    return {"task": run.task, "controller": run.controller, "scenario": run.scenario.name,
            "plant_model": run.scenario.plant_model, "fell": bool(r["fell"]),
            "sim_time_s": r["sim_time_s"],
            "max_abs_tilt_rad": r["max_abs_tilt_rad"],
            "final_formation_error_m": r["final_formation_error_m"],
            "min_robot_distance_m": r["min_robot_distance_m"],
            "min_obstacle_distance_m": r["min_obstacle_distance_m"]}


# --------------------------------------------------------------------------- tables

def best_marks(rows: list[dict], fell: dict[tuple[str, str], bool] | None = None,
               keys: tuple[str, ...] = MARKED) -> set:
    """
    Return ``{(task, controller, key)}`` of the smallest value per task and key.

    Among runs that did not fall (a fallen run's integrals stop early and would look best).
    Ties all marked.
    """
    fell = fell or {}
    marks = set()
    for task in dict.fromkeys(r["task"] for r in rows):
        ok = [r for r in rows if r["task"] == task and not fell.get((task, r["controller"]))]
        for key in keys:
            vals = [r[key] for r in ok if math.isfinite(r.get(key, math.nan))]
            if not vals:
                continue
            low = min(vals)
            for r in ok:
                if math.isfinite(r.get(key, math.nan)) and r[key] <= low * (1 + 1e-12):
                    marks.add((task, r["controller"], key))
    return marks


def cells_won(rows: list[dict], fell: dict[tuple[str, str], bool] | None = None
              ) -> dict[str, dict[str, int]]:
    """
    Count, per controller, the Table I cells (task x ISE, IAE, ITAE, ITSE) it wins.

    ``best``: its value is the lowest of all rows (ties count for each); ``beats_other_law``:
    lower than every row of the other control law (IHSMC against BSMC and back). Runs that fell
    win nothing and are not counted against anyone.
    """
    fell = fell or {}
    marks = best_marks(rows, fell, INDEXES)
    out = {}
    for name in dict.fromkeys(r["controller"] for r in rows):
        law = CONTROLLERS[name].law
        best = beats = 0
        for r in (r for r in rows if r["controller"] == name):
            if fell.get((r["task"], name)):
                continue
            others = [o for o in rows if o["task"] == r["task"] and
                      CONTROLLERS[o["controller"]].law != law and
                      not fell.get((o["task"], o["controller"]))]
            for key in INDEXES:
                best += (r["task"], name, key) in marks
                beats += all(r[key] < o[key] for o in others)
        out[name] = {"best": best, "beats_other_law": beats}
    return out


def _fmt(v: float, key: str) -> str:
    if not math.isfinite(v):
        return "n/a"
    if key in ("compute_us_per_step", "r2_mean"):
        return f"{v:.2f}"
    return f"{v:.6g}"


def table_markdown(rows: list[dict], extras: list[dict] | None = None, mode: str = "inprocess"
                   ) -> str:
    """Table I as Markdown: a row per task and controller, best value per task bold."""
    fell = {(e["task"], e["controller"]): e["fell"] for e in extras or []}
    ext = {(e["task"], e["controller"]): e for e in extras or []}
    marks = best_marks(rows, fell)
    head = ["task", "controller", *INDEXES, "effort [N²m²s]", "chattering [N m]",
            "chattering > 20 Hz [N m]", "ξ̂ R²", "compute [µs/step]"]
    if extras:
        head += ["max \\|tilt\\| [rad]", "final formation error [cm]", "fell"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["task"], r["controller"]]
        for key in INDEXES + SMOOTHNESS + ("r2_mean", "compute_us_per_step"):
            text = _fmt(r.get(key, math.nan), key)
            cells.append(f"**{text}**" if (r["task"], r["controller"], key) in marks else text)
        if extras:
            e = ext[(r["task"], r["controller"])]
            cells += [f"{e['max_abs_tilt_rad']:.3f}", f"{100 * e['final_formation_error_m']:.2f}",
                      f"yes (t = {e['sim_time_s']:.2f} s)" if e["fell"] else "no"]
        lines.append("| " + " | ".join(cells) + " |")
    cells = len(dict.fromkeys(r["task"] for r in rows)) * len(INDEXES)
    lines += ["", f"Table I cells won ({cells}: task x {', '.join(INDEXES)}; `cells_won`):", "",
              "| controller | law | lowest of all rows | below every row of the other law |",
              "|---|---|---|---|"]
    lines += [f"| {name} | {CONTROLLERS[name].law} | {w['best']} | {w['beats_other_law']} |"
              for name, w in cells_won(rows, fell).items()]
    lines += ["", f"Mode: {mode}. Bold: the lowest value per task among runs that did not "
              "fall (ξ̂ R²: higher is better, not marked).", "", f"Indexes: {METRICS_DEFINITION}.",
              "", f"ξ̂ R²: {ESTIMATION_DEFINITION}; without an estimator ξ̂ = 0.", "",
              f"{COMPUTE_DEFINITION}."]
    return "\n".join(lines) + "\n"


def table_csv(rows: list[dict], extras: list[dict] | None = None) -> str:
    """Table I as CSV: the `ROW_KEYS` columns, then (with ``extras``) fall and formation data."""
    buf = io.StringIO()
    extra_keys = ["fell", "max_abs_tilt_rad", "final_formation_error_m"] if extras else []
    ext = {(e["task"], e["controller"]): e for e in extras or []}
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(ROW_KEYS) + extra_keys)
    for r in rows:
        e = ext.get((r["task"], r["controller"]), {})
        writer.writerow([r[k] if isinstance(r[k], str) else repr(float(r[k])) for k in ROW_KEYS]
                        + [e[k] for k in extra_keys])
    return buf.getvalue()


# --------------------------------------------------------------------------- figures

def formation_errors(result: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """
    Return, per step, the tracking error and the formation-shape error [m].

    The tracking error is ``max_i |x_i - x_i*|`` to the tracked reference (what the indexes
    integrate), the formation-shape error ``max_i |(x_i - x_bar) - (f_i - f_bar)|`` (the
    triangle's distortion, whatever the field shifts do to the whole formation).
    """
    pos = result.state[:, :, :, STATE_X]
    track = np.linalg.norm(pos - result.reference, axis=2).max(axis=1)
    f = np.asarray(result.scenario.offsets, dtype=float)
    rel = pos - pos.mean(axis=1, keepdims=True) - (f - f.mean(axis=0))[None]
    return track, np.linalg.norm(rel, axis=2).max(axis=1)


PANELS_PER_ROW = 4     # XY panels per row of Figs. 5/6: readable at 1200 px


def plot_task(runs: list[Run], title: str):
    """
    Plot one task for every controller: XY paths in a grid (top), formation errors (bottom).

    At most `PANELS_PER_ROW` XY panels a row; one legend for the paths (top) and one for the
    controllers' error curves (bottom), outside the panels.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon
    import matplotlib
    k = len(runs)
    cols = min(max(k, 1), PANELS_PER_ROW)
    rows = -(-k // cols)
    fig = Figure(figsize=(3.1 * cols + 0.4, 3.0 * rows + 5.2), layout="constrained")
    grid = fig.add_gridspec(rows + 2, cols, height_ratios=[3.0] * rows + [1.7, 1.7])
    robot_colors = matplotlib.colormaps["tab10"]
    ctrl_colors = matplotlib.colormaps["tab20"]
    ax_track = fig.add_subplot(grid[rows, :])
    ax_shape = fig.add_subplot(grid[rows + 1, :], sharex=ax_track)
    for c, run in enumerate(runs):
        res, sc = run.result, run.scenario
        ax = fig.add_subplot(grid[c // cols, c % cols])
        pos = res.state[:, :, :, STATE_X]
        for j, o in enumerate(sc.obstacles):
            centre = res.obstacles[:, j]
            ax.plot(centre[:, 0], centre[:, 1], ":", color="firebrick", lw=0.8)
            ax.add_patch(Circle(centre[-1], o.radius, color="firebrick", alpha=0.7, lw=0,
                                label="obstacle" if j == 0 else None))
            if sc.field is not None:
                ax.add_patch(Circle(centre[-1], o.radius + sc.field.robot_radius
                                    + sc.field.rho0_oa, fill=False, ls="--",
                                    color="firebrick", lw=0.7,
                                    label="safe radius" if j == 0 else None))
        target0 = res.target[:, 0] - np.asarray(sc.offsets, dtype=float)[0]
        ax.plot(target0[:, 0], target0[:, 1], color="gray", lw=1.0, ls="--",
                label="leader x_d")
        ax.plot(res.leader[:, 0, 0], res.leader[:, 0, 1], color="black", lw=1.0,
                label="leader with the field shift" if sc.obstacles else "leader")
        for i, name in enumerate(sc.robot_names):
            ax.plot(pos[:, i, 0], pos[:, i, 1], color=robot_colors(i % 10), lw=1.1, label=name)
        N = len(res.t)
        if N:
            for s, kk in enumerate(np.unique(np.linspace(0, N - 1, 6).round().astype(int))):
                ax.add_patch(Polygon(pos[kk], closed=True, fill=False, lw=0.8,
                                     color=(0, 0, 0, 0.25 + 0.15 * s),
                                     label="robots at 6 instants" if s == 0 else None))
                ax.add_patch(Polygon(res.target[kk], closed=True, fill=False, lw=0.6, ls=":",
                                     color="green",
                                     label="formation target then" if s == 0 else None))
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelsize=7)
        if c % cols == 0:
            ax.set_ylabel("y [m]", fontsize=8)
        if c + cols >= k:
            ax.set_xlabel("x [m]", fontsize=8)
        fell = " (fell)" if run.report["fell"] else ""
        ax.set_title(f"{run.controller}{fell}", fontsize=9)
        if c == 0:
            handles, labels = ax.get_legend_handles_labels()
            # The figure's title heads this legend (a suptitle would collide with it).
            fig.legend(handles, labels, loc="outside upper center", ncols=min(len(labels), 5),
                       fontsize=8, frameon=False, title=title, title_fontsize=11)
        track, shape = formation_errors(res)
        style = dict(color=ctrl_colors(c % 20), lw=1.1, ls=("-", "--", "-.", ":")[c % 4],
                     label=run.controller)
        ax_track.plot(res.t, track, **style)
        ax_shape.plot(res.t, shape, **style)
    # Short axis labels (the panels are low); the definitions go into the panel titles.
    ax_track.set_ylabel("tracking error [m]", fontsize=8)
    ax_track.set_title("tracking error max_i |x_i − x_i*| (x_i*: the reference robot i "
                       "tracks, with the field shifts)", fontsize=8, loc="left")
    ax_track.set_yscale("log")
    ax_track.grid(True, alpha=0.3, which="both")
    ax_shape.set_ylabel("shape error [m]", fontsize=8)
    ax_shape.set_title("shape error max_i |(x_i − x̄) − (f_i − f̄)| (x̄, f̄: team means)",
                       fontsize=8, loc="left")
    ax_shape.set_yscale("log")
    ax_shape.grid(True, alpha=0.3, which="both")
    ax_shape.set_xlabel("time t [s]", fontsize=8)
    for ax in (ax_track, ax_shape):
        ax.tick_params(labelsize=7)
    handles, labels = ax_track.get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=min(len(labels), 6),
               fontsize=8, frameon=False)
    return fig


# --------------------------------------------------------------------------- the study

@dataclass
class CompareResult:
    rows: list[dict]
    extras: list[dict]
    figures: list[Path]
    mode: str

    def json(self) -> dict:
        fell = {(e["task"], e["controller"]): e["fell"] for e in self.extras}
        return {"table": self.rows, "cells_won": cells_won(self.rows, fell), "mode": self.mode,
                "metrics_definition": METRICS_DEFINITION,
                "compute_definition": COMPUTE_DEFINITION, "runs": self.extras,
                "figures": [str(p) for p in self.figures]}


def _describe(item: tuple[str, dict], run: Run) -> str:
    return (f"{item[1]['name']:<18} {run.controller:<14} ISE {run.report['metrics']['ISE']:.6g}"
            f"  compute {run.compute_us:.2f} us/step  fell {run.report['fell']}")


def compare(names: Iterable[str] | None = None, tasks: Iterable[str] | None = None, *,
            mode: str = "inprocess", out: str | Path | None = None,
            overrides: dict | None = None, figures: bool = True, gains: str = "tuned",
            engine: Engine | None = None) -> CompareResult:
    """
    Run every controller on every task (Table I) and on the task's obstacle scenario (Fig. 6).

    Write ``table.md``, ``table.csv`` and the figures to ``out`` when given. ``overrides`` patch
    every scenario (e.g. ``{"duration": 2.0}`` for quick runs); ``gains`` picks each
    controller's tuned gains or the shipped ones (`cases.controller_overrides`). In-process
    runs go to ``engine`` (None: serially in this process); lockstep runs (each a system of ROS
    processes) run one after another here, with a progress line per run from ``engine``.
    """
    names = tuple(names) if names is not None else controllers()
    tasks = tuple(tasks) if tasks is not None else TASKS
    parse_list(",".join(names), controllers(), "controllers")
    parse_list(",".join(tasks), TASKS, "tasks")
    if mode not in MODES:
        raise ScenarioError(f"--mode: unknown mode {mode!r}; choose from {', '.join(MODES)}")
    try:
        sections = {name: controller_overrides(name, gains) for name in names}
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    out = Path(out) if out is not None else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    say = engine.say if engine is not None else (lambda _msg: None)
    groups = [(task, fig_no, scen) for task in tasks
              for fig_no, scen in (("5", task), ("6", f"{task}_obstacles"))
              if figures or fig_no == "5"]
    plan = [(task, load_scenario(scen, {**(overrides or {}), "controller": sections[name]}))
            for task, _, scen in groups for name in names]
    if mode == "inprocess":
        done = (engine or Engine()).map(inprocess_run, [(task, sc.data) for task, sc in plan],
                                        describe=_describe)
    else:
        done = []
        for task, sc in plan:
            start = time.perf_counter()
            work = out / "lockstep" / f"{sc.name}_{sc.controller.name}" if out else None
            done.append(run_scenario(sc, task, mode, work))
            say(_describe((task, sc.data), done[-1])
                + f"  ({time.perf_counter() - start:.1f} s)")
    rows, extras, files = [], [], []
    for g, (task, fig_no, scen) in enumerate(groups):
        runs = done[g * len(names):(g + 1) * len(names)]
        if fig_no == "5":
            rows += [_row(run) for run in runs]
            extras += [_extra(run) for run in runs]
        if figures and out is not None:
            what = "formation control" if fig_no == "5" else "formation control and " \
                "obstacle avoidance"
            fig = plot_task(runs, f"Fig. {fig_no}: {scen}, {what}")
            path = out / f"fig{fig_no}_{task}.png"
            fig.savefig(path, dpi=FIGURE_DPI)
            files.append(path)
    if out is not None:
        (out / "table.md").write_text(table_markdown(rows, extras, mode))
        (out / "table.csv").write_text(table_csv(rows, extras))
    return CompareResult(rows, extras, files, mode)


def add_study_arguments(parser, outputs: str) -> None:
    """
    Add the options `scripts/compare.py` and `scripts/robustness.py` share to ``parser``.

    With the engine's (`engine.add_engine_arguments`).

    ``outputs``: what ``--out`` receives.
    """
    parser.add_argument("--out", help=f"folder for {outputs} (default: a new temporary folder)")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--controllers", help=f"comma-separated, default all: "
                                              f"{','.join(controllers())}")
    parser.add_argument("--duration", type=float, help="override every scenario's duration [s]")
    parser.add_argument("--gains", default="tuned", choices=GAIN_SETS,
                        help="each controller's tuned gains (config/tuned, scripts/tune.py; "
                             "default) "
                             "or the scenarios' shipped gains")
    parser.add_argument("--plant", choices=PLANT_MODELS,
                        help="run every scenario on this plant (plant.model): planar or mujoco")
    parser.add_argument("--quiet", action="store_true", help="no progress on stderr")
    add_engine_arguments(parser)


def splice_doc(path: str | Path, block: str, text: str | None = None) -> None:
    """
    Replace what lies between ``<!-- BEGIN block -->`` and ``<!-- END block -->`` with ``text``.

    In the Markdown file ``path`` (the generated tables of docs/results.md); with ``text=None``
    only check that the file has that block (`ScenarioError` if not).
    """
    path = Path(path)
    try:
        doc = path.read_text()
    except OSError as exc:
        raise ScenarioError(f"--update-doc: cannot read {path}: {exc.strerror}") from None
    begin, end = f"<!-- BEGIN {block} -->", f"<!-- END {block} -->"
    if doc.count(begin) != 1 or doc.count(end) != 1 or doc.index(begin) > doc.index(end):
        raise ScenarioError(f"--update-doc: {path} needs one '{begin}' ... '{end}' block")
    if text is None:
        return
    head, rest = doc.split(begin)
    _, tail = rest.split(end)
    path.write_text(f"{head}{begin}\n{text.rstrip()}\n{end}{tail}")
