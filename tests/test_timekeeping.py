"""Realtime says when it cannot keep time: the verdict from the run logs (missed periods per
node kind, the one line, the exit status, the JSON), the nodes' live counts, the progress line,
and one real realtime run at a rate this machine cannot keep."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from iasbrr_bringup.scenario import load_scenario, scenario_dir
from iasbrr_bringup.timekeeping import EXIT_MISSED, MAX_MISSED_FRACTION, judge, judge_live
from iasbrr_common.live_missed import missed_fraction, write_missed
from iasbrr_common.topics import node_kind

from _infra import ROOT

LAUNCH = str(ROOT / "scripts" / "launch_formation.py")


def _run_logs(folder, sc, missed: dict[str, int], skipped: int = 0) -> None:
    """The run logs of a realtime run: ``missed`` ticks per node (fqn), leader ``skipped``."""
    folder.mkdir(parents=True, exist_ok=True)
    for fqn in [f"/{r}/{kind}" for r in sc.robot_names for kind in ("plant", "controller")] + [
            "/obstacle_field"]:
        np.savez(folder / (fqn.strip("/").replace("/", "__") + ".npz"),
                 missed_ticks=np.array(missed.get(fqn, 0)), stale_inputs=np.array(0),
                 dropped_inputs=np.array(0))
    clock_wall = np.arange(sc.steps, dtype=float)
    clock_wall[1:1 + skipped] = np.nan
    np.savez(folder / "leader.npz", reference=np.zeros((sc.steps, 3, 2)), clock_wall=clock_wall)


@pytest.fixture
def sc():
    return load_scenario("p2p", {"duration": 1.0})      # 1000 periods, 3 robots


def test_a_run_over_the_limit_says_so_by_kind_and_what_to_try(tmp_path, sc):
    # 7 nodes x 1000 periods; 150 missed: 2.14 %, over the default 1 %
    _run_logs(tmp_path, sc, {"/robot_2/controller": 100, "/robot_1/plant": 20,
                             "/obstacle_field": 30}, skipped=5)
    verdict = judge(sc, tmp_path, sc.steps, MAX_MISSED_FRACTION, "none", "SCHED_FIFO 50")
    assert verdict.missed == {"plant": (20, 3000), "controller": (100, 3000),
                              "leader": (5, 1000), "obstacle": (30, 1000)}
    assert verdict.fraction == pytest.approx(150 / 7000)
    assert verdict.over_limit and verdict.exit_code == EXIT_MISSED == 4
    line = verdict.line()
    assert "\n" not in line
    assert line.startswith("realtime: missed 2.14 % of node-periods (150 of 7000; "  # worst first
                           "controller 3.33 %, obstacle 3 %, plant 0.667 %, leader 0.5 %)")
    assert "over the 1 % limit (--max-missed)" in line
    assert line.endswith("try --compose all, or a lower control_rate (the scenario's is "
                         "1000 Hz)")
    assert verdict.as_json() == {
        "missed_by_kind": {"plant": {"missed": 20, "periods": 3000, "fraction": 20 / 3000},
                           "controller": {"missed": 100, "periods": 3000,
                                          "fraction": 100 / 3000},
                           "leader": {"missed": 5, "periods": 1000, "fraction": 0.005},
                           "obstacle": {"missed": 30, "periods": 1000, "fraction": 0.03}},
        "max_missed_fraction": MAX_MISSED_FRACTION, "missed_over_limit": True}


def test_a_run_within_the_limit_passes_and_the_limit_is_the_users(tmp_path, sc):
    _run_logs(tmp_path, sc, {"/robot_3/plant": 7})                       # 0.1 %
    verdict = judge(sc, tmp_path, sc.steps, MAX_MISSED_FRACTION, "all", "SCHED_FIFO 50")
    assert not verdict.over_limit and verdict.exit_code == 0
    assert verdict.line() == ("realtime: missed 0.1 % of node-periods (7 of 7000; plant "
                              "0.233 %, controller 0 %, obstacle 0 %, leader 0 %), within the "
                              "1 % limit")
    stricter = judge(sc, tmp_path, sc.steps, limit=0.0005, compose="all",
                     scheduling="normal (--rt-priority 0)")
    assert stricter.over_limit and stricter.exit_code == EXIT_MISSED
    line = stricter.line()
    assert "over the 0.05 % limit" in line
    assert "--compose all" not in line                  # already composed
    assert line.endswith("try a lower control_rate (the scenario's is 1000 Hz), or SCHED_FIFO "
                         "scheduling (this run's: normal (--rt-priority 0))")


def test_the_nodes_live_counts_sum_to_the_missed_share(tmp_path):
    assert missed_fraction(tmp_path) is None
    write_missed(tmp_path / "robot_1__plant.missed.json", 10, 100)
    write_missed(tmp_path / "obstacle_field.missed.json", 0, 300)
    assert missed_fraction(tmp_path) == pytest.approx(10 / 400)
    write_missed(tmp_path / "robot_1__plant.missed.json", 50, 200)       # replaced
    assert missed_fraction(tmp_path) == pytest.approx(50 / 500)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "obstacle_field.missed.json", "robot_1__plant.missed.json"]         # no temporary left
    write_missed(tmp_path / "robot_2__plant.missed.json", 0, 300)
    # a run stopped by a failure: the verdict from the live counts, per kind
    live = judge_live(tmp_path, advice=("--compose all",))
    assert live.missed == {"obstacle": (0, 300), "plant": (50, 500)}
    assert live.over_limit and live.line() == (
        "realtime: missed 6.25 % of node-periods (50 of 800; plant 10 %, obstacle 0 %): over "
        "the 1 % limit (--max-missed), this machine did not keep time; try --compose all")
    assert judge_live(tmp_path / "none") is None


def test_the_progress_line_shows_the_missed_share(tmp_path, capsys):
    from iasbrr_bringup.ros_progress import ProgressNode
    write_missed(tmp_path / "robot_1__plant.missed.json", 1, 4)
    progress = ProgressNode(1.0, missed_in=tmp_path)
    try:
        progress()
    finally:
        progress.close()
    assert "missed 25.00 % of node-periods" in capsys.readouterr().err


def test_node_kinds():
    assert [node_kind(n) for n in ("robot_1/plant", "/robot_2/controller", "leader",
                                   "/obstacle_field", "recorder")] == [
        "plant", "controller", "leader", "obstacle", "recorder"]


@pytest.mark.parametrize("args, error", [
    (["--max-missed", "0.05"], "error: --max-missed: missed periods are a realtime measure "
                               "(--mode realtime)"),
    (["--mode", "realtime", "--max-missed", "2"], "error: --max-missed: a fraction of the "
                                                  "node-periods, 0 to 1, got 2")])
def test_a_bad_limit_is_refused_in_one_line(tmp_path, args, error):
    out = subprocess.run([sys.executable, LAUNCH, "p2p", *args, "--out", str(tmp_path / "run")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and out.stderr.strip() == error
    assert not (tmp_path / "run" / "nodes").exists()      # no node started


def _at_rest(path) -> str:
    """p2p with every robot upright at rest on its formation target: nothing to correct, so
    that a run missing most of its periods still does not fall (it would, from p2p's start)."""
    sc = load_scenario("p2p")
    data = yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())
    for robot, offset in zip(data["robots"], sc.offsets):
        robot["initial"] = {"position": [float(v) for v in offset], "tilt": [0.0, 0.0]}
    path.write_text(yaml.safe_dump(data))
    return str(path)


def test_a_realtime_run_the_machine_cannot_keep_says_so_and_exits_4(tmp_path):
    """1 kHz, normally scheduled, beside the loaded suite, limit 0: periods are missed (the
    nodes need more CPU per period than two cores have); the end says so in one line, the JSON
    flags it, the exit status is EXIT_MISSED, and each node's live count ends as its run
    log's."""
    out = subprocess.run([sys.executable, LAUNCH, _at_rest(tmp_path / "rest.yaml"),
                          "--mode", "realtime",
                          "--duration", "0.5", "--rt-priority", "0", "--max-missed", "0",
                          "--json", "--quiet", "--out", str(tmp_path / "run"),
                          "--domain-id", os.environ["ROS_DOMAIN_ID"]],
                         capture_output=True, text=True, timeout=240)
    assert out.returncode == EXIT_MISSED, out.stderr
    line = [ln for ln in out.stderr.splitlines() if "of node-periods" in ln]
    assert len(line) == 1 and line[0].startswith("warning: realtime: missed "), out.stderr
    assert "over the 0 % limit (--max-missed)" in line[0]
    assert line[0].endswith("try --compose all, or a lower control_rate (the scenario's is "
                            "1000 Hz), or SCHED_FIFO scheduling (this run's: normal "
                            "(--rt-priority 0))")
    rt = json.loads(out.stdout)["realtime"]
    assert rt["missed_over_limit"] is True and rt["max_missed_fraction"] == 0.0
    assert 0 < rt["missed_fraction"] <= 1
    assert set(rt["missed_by_kind"]) == {"plant", "controller", "leader", "obstacle"}
    assert sum(rt["missed_by_kind"][k]["missed"] for k in ("plant", "controller", "obstacle")
               ) == rt["missed_ticks"]["total"]
    nodes = tmp_path / "run" / "nodes"
    live = {p.name[:-len(".missed.json")]: json.loads(p.read_text())
            for p in nodes.glob("*.missed.json")}
    assert len(live) == 7                               # plants, controllers, obstacle node
    for name, count in live.items():
        assert count["missed"] == rt["missed_ticks"]["/" + name.replace("__", "/")]
        assert count["periods"] == 500
