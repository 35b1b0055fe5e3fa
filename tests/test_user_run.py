"""A ROS 2 user's run: the user's domain, a watch line that joins the run, stops that
say where they stopped, quiet progress in log files, and the analysis of a cut-short run."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from iasbrr_common.console import LOG_PERIOD_S, Progress
from iasbrr_bringup.dds import DOMAIN_ID_MAX, DOMAIN_ID_MIN, check_domain_id, user_domain_id
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.scenario import load_scenario

from _infra import ROOT

LAUNCH = str(ROOT / "scripts" / "launch_formation.py")
ANALYZE = str(ROOT / "scripts" / "analyze.py")


def _cli(args, env, **kwargs):
    return subprocess.Popen([sys.executable, LAUNCH, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, **kwargs)


# ------------------------------------------------------------------ 1. the user's domain

@pytest.mark.parametrize("value", [-3, 233, 500, "x"])
def test_domain_ids_outside_0_to_232_are_refused(value):
    with pytest.raises(ValueError, match="0-232"):
        check_domain_id(value)
    assert check_domain_id(0) == 0 and check_domain_id("232") == 232


def test_domain_id_option_over_environment_over_a_free_one():
    assert user_domain_id(5, {"ROS_DOMAIN_ID": "77"}) == 5
    assert user_domain_id(None, {"ROS_DOMAIN_ID": "77"}) == 77
    assert user_domain_id(None, {"ROS_DOMAIN_ID": " "}) is None
    assert user_domain_id(None, {}) is None
    with pytest.raises(ValueError, match="ROS_DOMAIN_ID"):
        user_domain_id(None, {"ROS_DOMAIN_ID": "300"})


def test_launch_uses_ros_domain_id_of_the_environment(tmp_path, monkeypatch):
    sc = load_scenario("p2p", {"duration": 0.1})
    # conftest exported the session's unique domain: a launch (and so a test's) takes it.
    session = int(os.environ["ROS_DOMAIN_ID"])
    assert Launch(sc, tmp_path / "a", record=False).domain_id == session
    assert Launch(sc, tmp_path / "b", record=False, domain_id=7).env["ROS_DOMAIN_ID"] == "7"
    monkeypatch.delenv("ROS_DOMAIN_ID")
    free = Launch(sc, tmp_path / "c", record=False).domain_id
    assert DOMAIN_ID_MIN <= free <= DOMAIN_ID_MAX


@pytest.mark.parametrize("args, env_domain, key", [
    (["--domain-id", "500"], None, "--domain-id"), (["--domain-id", "-3"], None, "--domain-id"),
    ([], "300", "ROS_DOMAIN_ID")])
def test_cli_refuses_a_bad_domain_in_one_line(env, tmp_path, args, env_domain, key):
    if env_domain is not None:
        env = {**env, "ROS_DOMAIN_ID": env_domain}
    proc = _cli(["p2p", "--duration", "0.1", "--out", str(tmp_path / "run"), *args], env)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().startswith(f"error: {key}: must be") and len(err.strip().splitlines()) == 1


# A stock ROS 2 process started from the watch line alone: the shell's environment without any
# ROS/DDS variable, plus what the line exports. It must find the run's topics.
_PROBE = textwrap.dedent("""
    import sys, time, rclpy
    rclpy.init()
    node = rclpy.create_node("watcher")
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.2)
        names = {n for n, _ in node.get_node_names_and_namespaces()}
        if ("/robot_1/state" in dict(node.get_topic_names_and_types())
                and {"plant", "controller", "leader", "obstacle_field"} <= names):
            sys.exit(0)
    sys.exit(1)
""")


def _stock_env(base: dict, watch_line: str) -> dict:
    env = {k: v for k, v in base.items()
           if not k.startswith(("ROS_", "RMW_", "FASTRTPS_", "FASTDDS_"))}
    assert watch_line.startswith("export ")
    for item in watch_line[len("export "):].split():
        key, value = item.split("=", 1)
        env[key] = value
    return env


# ------------------------------------------------------------------ 5. stops that speak

def test_sigint_stops_a_run_started_with_sigint_ignored_and_says_where(env, tmp_path):
    """Started with SIGINT ignored (``&`` in a script), the launcher still stops on SIGINT,
    prints one line with the sim time and the finalised bag; the progress in a log file is a
    line every few seconds; analyze.py marks the bag as cut short."""
    run = tmp_path / "run"
    started = time.monotonic()
    proc = _cli(["p2p", "--duration", "60", "--out", str(run)], env,
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    head = []
    try:
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline:      # until the progress shows the run moving
            line = proc.stderr.readline()
            head.append(line)
            if not line or line.startswith("t = ") and float(line.split()[2]) > 0:
                break
        assert head[-1].startswith("t = "), "".join(head)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
        err = "".join(head) + err
        wall = time.monotonic() - started
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "Traceback" not in err
    stop = [line for line in err.splitlines() if line.startswith("stopped by SIGINT")]
    assert len(stop) == 1, err
    assert f"bag {run / 'bag'} finalised" in stop[0]
    reached = float(stop[0].split("t = ")[1].split(" s")[0])
    assert 0 < reached < 60 and "of 60.00 s" in stop[0]
    # Progress in a log file: one line per LOG_PERIOD_S of wall time at most (plus one).
    lines = [line for line in err.splitlines() if line.startswith("t = ")]
    assert 1 <= len(lines) <= wall / LOG_PERIOD_S + 2
    assert "\r" not in err
    # analyze.py: covered time against the scenario's, cut short in the JSON and report.
    out = subprocess.run([sys.executable, ANALYZE, str(run), "--json", "--out",
                          str(tmp_path / "report")], capture_output=True, text=True, env=env,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    report = json.loads(out.stdout)
    assert report["cut_short"] is True and report["scenario_time_s"] == 60.0
    assert 0 < report["sim_time_s"] <= reached + 0.5
    assert "warning: cut short" in out.stderr
    assert "**cut short**" in (tmp_path / "report" / "report.md").read_text()


# Two nodes of another run: one of a name of its own, one with the name of one of the run's
# nodes (the check runs while the run's nodes start: it must still tell the two apart).
_INTRUDER = textwrap.dedent("""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    executor = SingleThreadedExecutor()
    for name in ("intruder", "leader"):
        executor.add_node(rclpy.create_node(name))
    print("up", flush=True)
    try:
        executor.spin()
    except KeyboardInterrupt:
        pass
""")


@pytest.mark.parametrize("compose", ["none", "all"])
def test_the_watch_line_joins_the_run_from_a_stock_environment(env, tmp_path, compose):
    """Nodes already in the domain are named in a warning (the run's own nodes are not, and a
    foreign node of the same name as one of them is); the printed watch line, alone, lets a
    process with no ROS environment of its own see the whole team, in every placement."""
    intruder = subprocess.Popen([sys.executable, "-c", _INTRUDER], env=env,
                                stdout=subprocess.PIPE, text=True)
    proc = None
    try:
        assert intruder.stdout.readline().strip() == "up"
        run = tmp_path / "run"
        proc = _cli(["p2p", "--duration", "60", "--quiet", "--out", str(run),
                     "--compose", compose], env)
        head = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("warning: ROS_DOMAIN_ID" in line
                                                      for line in head):
            head.append(proc.stderr.readline())
        watch = next(line.split(": ", 1)[1].strip() for line in head
                     if "watch it from another shell" in line)
        assert f"ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} " in watch
        warning = next(line for line in head if "warning: ROS_DOMAIN_ID" in line)
        assert "2 other node(s) (/intruder, /leader)" in warning
        probe = subprocess.run([sys.executable, "-c", _PROBE], env=_stock_env(env, watch),
                               capture_output=True, text=True, timeout=90)
        assert probe.returncode == 0, probe.stderr
    finally:
        intruder.send_signal(signal.SIGINT)
        try:
            intruder.wait(timeout=10)
        except subprocess.TimeoutExpired:
            intruder.kill()
            intruder.wait()
        intruder.stdout.close()
        if proc is not None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.communicate(timeout=60)
            finally:
                if proc.poll() is None:
                    proc.kill()
                    proc.wait()
    assert proc.returncode == 143


# ------------------------------------------------------------------ 6. quiet logs

def test_progress_in_a_log_file_is_a_line_every_few_wall_seconds(capsys):
    """Not a terminal (pytest captures stderr): a one-minute run called back every 0.1 s of
    wall time prints about 60 / LOG_PERIOD_S lines, and the end."""
    progress = Progress(60.0, 0.001)
    steps = 60_000
    for i in range(1, 601):
        progress(i * 100, steps, i * 0.1)
    lines = capsys.readouterr().err.splitlines()
    assert len(lines) <= 60 / LOG_PERIOD_S + 2 <= 30
    assert lines[-1].startswith("t =   60.00 / 60.00 s")
    assert not any("\r" in line for line in lines)
