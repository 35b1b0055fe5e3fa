"""Run analysis from the bag alone: the same metrics as the live run, every message decodes with
rosbags, the figures and the report are written, and the command line keeps its contract."""

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from iasbrr_studies.analysis import (AnalysisError, bag_summary, load_bag, run_result,
                                     write_report)
from iasbrr_recording.bag import BagReader
from iasbrr_common.console import dump_json
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.inprocess import summary
from iasbrr_bringup.run_logs import result_from_logs
from iasbrr_bringup.scenario import load_scenario

from _infra import BUSY, PACKAGES, ROOT, SRC

ANALYZE = ROOT / "scripts" / "analyze.py"

INDEXES = ("ISE", "IAE", "ITAE", "ITSE")
NOT_FROM_BAG = ("wall_time_s", "real_time_factor")     # the launcher's clock, not the run's


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    sc = load_scenario("p2p", BUSY)
    out = tmp_path_factory.mktemp("analysis_run")
    launch = Launch(sc, out, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    wall = launch.run(timeout_s=180)
    live = result_from_logs(sc, launch.log_dir, wall)
    return sc, out, live, summary(live, mode="lockstep")


@pytest.fixture(scope="module")
def bag(run):
    return load_bag(run[1])


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(SRC / p) for p in PACKAGES]
                                        + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    return env


def _analyze(*args):
    return subprocess.run([sys.executable, str(ANALYZE), *map(str, args)], capture_output=True,
                          text=True, env=_env(), cwd=ROOT, timeout=120)


def _assert_same_numbers(got, want, rel=1e-9):
    for key in INDEXES:
        assert got["metrics"][key] == pytest.approx(want["metrics"][key], rel=rel), key
        assert got["tilt_metrics"][key] == pytest.approx(want["tilt_metrics"][key], rel=rel)
    for key in ("max_abs_tilt_rad", "final_formation_error_m", "min_robot_distance_m",
                "min_obstacle_distance_m", "sim_time_s"):
        assert got[key] == pytest.approx(want[key], rel=rel, abs=1e-12), key
    assert (got["steps"], got["fell"], got["controller"]) == \
        (want["steps"], want["fell"], want["controller"])
    assert [r["name"] for r in got["robots"]] == [r["name"] for r in want["robots"]]
    for rg, rw in zip(got["robots"], want["robots"]):
        for key in INDEXES + ("max_abs_tilt_rad", "final_position_error_m"):
            assert rg[key] == pytest.approx(rw[key], rel=rel, abs=1e-12), (rg["name"], key)


def test_bag_reproduces_the_live_run(run, bag):
    sc, out, live, live_json = run
    assert bag.has_ground_truth and bag.robots == sc.robot_names
    assert not bag.gaps and not bag.duplicates and not bag.warnings
    assert bag.state_position.shape == (sc.steps + 1, sc.n, 4)
    assert bag.diag.shape == (sc.steps + 1, sc.n, 27) and bag.diag_labels[-1] == "V"
    s3 = bag.diag[..., [bag.diag_labels.index("x.S3"), bag.diag_labels.index("y.S3")]]
    sent = ~np.isnan(s3[..., 0])
    assert sent.sum() >= sc.steps * sc.n and np.abs(s3[sent]).max() > 1e-6
    np.testing.assert_allclose(bag.diag[..., -1][sent], 0.5 * (s3[sent] ** 2).sum(-1),
                               rtol=1e-15, atol=0)                         # V, eq. (33)
    # the measured state differs from the truth, and the truth is what the metrics use
    assert np.nanmax(np.abs(bag.state_position - bag.truth_position)) > 1e-5
    rebuilt = run_result(bag, sc)
    assert rebuilt.steps_done == live.steps_done == sc.steps and not rebuilt.fell
    assert np.abs(rebuilt.reference - rebuilt.target).max() > 1e-3        # field active
    for name in ("t", "state", "u", "motors", "diag", "reference", "target", "leader",
                 "obstacles"):
        np.testing.assert_array_equal(getattr(rebuilt, name), getattr(live, name), name)
    _assert_same_numbers(summary(rebuilt, mode="lockstep"), live_json)
    # The run folder's scenario.yaml alone (no Scenario given): the same numbers and names,
    # the mode from the bag's metadata
    from_file = bag_summary(bag)
    _assert_same_numbers(from_file, live_json)
    assert from_file["mode"] == bag.mode == "lockstep"
    assert bag.run_dir == out and from_file["scenario"] == bag.scenario.name == "p2p"


def test_every_message_decodes_with_rosbags(run):
    from rosbags.highlevel import AnyReader
    bag_dir = run[1] / "bag"
    seen: dict[str, int] = {}
    with AnyReader([bag_dir]) as reader:        # types from the bag's own definitions
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            seen[connection.topic] = seen.get(connection.topic, 0) + 1
    counts = BagReader(bag_dir).counts()
    assert seen == {t: c for t, c in counts.items() if c}
    assert counts["/robot_1/ground_truth"] == counts["/robot_1/state"] == 1 + run[0].steps


def test_bag_without_its_scenario_needs_the_scenario(run, tmp_path):
    sc, out, _, live_json = run
    shutil.copytree(out / "bag", tmp_path / "bag")
    data = load_bag(tmp_path / "bag")
    assert data.scenario is None and data.robots == sc.robot_names
    assert data.dt_ns == 1_000_000                        # from the stamps
    with pytest.raises(AnalysisError, match="scenario.yaml"):
        run_result(data)
    _assert_same_numbers(bag_summary(data, sc), live_json)
    # ... or the scenario given as a file: the one the launcher wrote, loaded the same way
    given = load_bag(tmp_path / "bag", scenario=out / "scenario.yaml")
    _assert_same_numbers(bag_summary(given), live_json)


def test_report_and_figures(run, bag, tmp_path):
    report = write_report(bag, tmp_path / "report")
    assert report == tmp_path / "report" / "report.md" and report.exists()
    text = report.read_text()
    pngs = sorted((tmp_path / "report").glob("*.png"))
    assert {p.stem for p in pngs} == {"paths", "tilt", "commands", "sliding", "estimation",
                                      "errors"}
    for png in pngs:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 30_000, png.name
        assert f"]({png.name})" in text
    assert "| **team** |" in text and "| robot_3 |" in text
    metrics = json.loads((tmp_path / "report" / "metrics.json").read_text())
    _assert_same_numbers(metrics, run[3])


def test_command_line_json_equals_the_live_json(run):
    proc = _analyze(run[1], "--json")
    assert proc.returncode == 0, proc.stderr
    got = json.loads(proc.stdout)                         # exactly one object
    live = json.loads(dump_json(run[3]))                  # infinities as null, as printed
    # The bag's coverage of its scenario: a complete run, not cut short.
    assert got.pop("cut_short") is False and got.pop("scenario_time_s") == live["sim_time_s"]
    assert set(got) == set(live)
    _assert_same_numbers(got, live, rel=1e-12)
    for key in set(live) - set(NOT_FROM_BAG) - {"metrics", "tilt_metrics", "robots"}:
        assert got[key] == live[key], key


def test_command_line_video_of_the_bag(run, bag, tmp_path):
    """analyze.py --video renders the recorded states: one frame per 1/fps of the bag's run."""
    av = pytest.importorskip("av")
    target = tmp_path / "bag.mp4"
    proc = _analyze(run[1], "--video", target, "--video-size", "160x96", "--video-fps", "10",
                    "--quiet")
    if proc.returncode == 2 and "no OpenGL context" in proc.stderr:
        pytest.skip(proc.stderr.strip())
    assert proc.returncode == 0, proc.stderr
    with av.open(str(target)) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == int(np.floor(run_result(bag).t[-1] * 10 + 1e-9)) + 1
    assert frames[0].shape == (96, 160, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag.mp4"]


def test_command_line_errors_are_one_line(tmp_path):
    garbage = tmp_path / "broken.mcap"
    garbage.write_bytes(b"\x89MCAP0\r\n" + b"\0" * 100)
    (tmp_path / "empty").mkdir()
    for target in (tmp_path / "missing", garbage, tmp_path / "empty"):
        proc = _analyze(target)
        assert proc.returncode == 2, proc.stderr
        assert proc.stdout == "" and "Traceback" not in proc.stderr
        lines = proc.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
