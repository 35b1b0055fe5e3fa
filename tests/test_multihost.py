"""Robots on separate hosts: each robot's node pair in its own network namespace, the leader,
the obstacle node and the recorder in a third, joined by a bridge (in a namespace of its own:
the root namespace gets no interface). Every host runs `scripts/launch_formation.py --only ...
--interface ADDR --peers ...`, the procedure of the README's "Several machines" section.

* Lockstep across the hosts reproduces the in-process run bit for bit, and every DDS socket of
  every process is bound to its host's bridge address, with no shared memory mapped.
* Realtime with link cuts: robot_1 (pinned, in-neighbour of the two others) loses its cable for
  3 s while the formation moves, and for 24 s (longer than the 20 s participant lease) while it
  stands; nobody falls, and everyone is back within a measured time. The loop's nodes run
  under SCHED_FIFO, as the launcher starts them by default.

Needs root and `ip netns` (skipped otherwise).
"""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from iasbrr_bringup.dds import LEASE_S
from iasbrr_bringup.inprocess import simulate
from _recovery import intervals, recovery_time
from iasbrr_bringup.run_logs import result_from_logs
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.sched import DEFAULT_PRIORITY, fifo_unavailable

from _infra import ROOT, SRC
from _latency import judged_by_the_machine
from _netns import IP, Network, netns_unavailable

LAUNCH = str(ROOT / "scripts" / "launch_formation.py")
HOSTS = {"h1": ["robot_1"], "h2": ["robot_2"],
         "h3": ["robot_3", "leader", "obstacle_field", "recorder"]}


@pytest.fixture(scope="module")
def team():
    reason = netns_unavailable()
    if reason:
        pytest.skip(reason)
    net = Network(tag=f"iasbrr{os.getpid() % 100000}", hosts=list(HOSTS))
    try:
        net.create()
        yield net
    finally:
        net.destroy()
        assert net.leftovers() == []


def _start(team: Network, env: dict, scenario: str, out: Path, *extra: str
           ) -> dict[str, subprocess.Popen]:
    procs = {}
    for host, nodes in HOSTS.items():
        peers = ",".join(team.address(h) for h in HOSTS if h != host)
        cmd = [IP, "netns", "exec", team.ns(host), sys.executable, LAUNCH, scenario, "--quiet",
               "--domain-id", env["ROS_DOMAIN_ID"], "--out", str(out / host),
               "--interface", team.address(host), "--peers", peers, "--only", *nodes, *extra]
        procs[host] = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
    return procs


def _finish(team: Network, procs: dict[str, subprocess.Popen], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    try:
        for host, proc in procs.items():
            _, err = proc.communicate(timeout=max(1.0, deadline - time.monotonic()))
            assert proc.returncode == 0, f"{host}: {err}"
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        team.stop_processes()               # whatever a killed launcher left, by PID


def _merged_logs(out: Path, pattern: str = "*.npz") -> Path:
    """The run logs (``pattern``) of every host, in one folder ``<out>/nodes``."""
    merged = out / "nodes"
    merged.mkdir(exist_ok=True)
    for host in HOSTS:
        for log in (out / host / "nodes").glob(pattern):
            shutil.copy(log, merged / log.name)
    return merged


def _udp_sockets(pid: int) -> list[str]:
    """Local addresses (ip:port) of the UDP sockets process ``pid`` holds, read in its own
    network namespace's /proc/<pid>/net/udp{,6}."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table in ("udp", "udp6"):
        for line in Path(f"/proc/{pid}/net/{table}").read_text().splitlines()[1:]:
            cols = line.split()
            if cols[9] in inodes:
                hexip, hexport = cols[1].split(":")
                if table == "udp":
                    ip = ".".join(str(int(hexip[i:i + 2], 16)) for i in (6, 4, 2, 0))
                else:
                    ip = f"ipv6:{hexip}"
                found.append(f"{ip}:{int(hexport, 16)}")
    return found


def _nodes_running(team: Network, host: str) -> list[int]:
    """PIDs of the node processes (``python -m <pkg>.<node>``) inside the host's namespace."""
    pids = []
    for pid in team.pids(host):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"-m" in cmd:
            pids.append(pid)
    return pids


# Node processes per host: 2 per robot, leader, obstacle, recorder; with --compose all, one
# container per host (a robot's pair; robot_3, the leader and the field) and the recorder.
PROCESSES = {"none": {"h1": 2, "h2": 2, "h3": 5}, "all": {"h1": 1, "h2": 1, "h3": 2}}


@pytest.mark.parametrize("compose", list(PROCESSES))
def test_lockstep_split_over_three_hosts_is_exact_and_stays_on_the_bridge(team, env, tmp_path,
                                                                          compose):
    sc = load_scenario("p2p", {"duration": 2.0})
    procs = _start(team, env, "p2p", tmp_path, "--duration", "2.0", "--compose", compose)
    want = PROCESSES[compose]
    checked = {}
    try:
        deadline = time.monotonic() + 90
        while len(checked) < len(HOSTS) and time.monotonic() < deadline:
            for host in HOSTS:
                if host in checked:
                    continue
                pids = _nodes_running(team, host)
                if len(pids) >= want[host] and (tmp_path / "h3" / "bag").is_dir():
                    time.sleep(0.5)             # let the participants open their sockets
                    checked[host] = {pid: _udp_sockets(pid) for pid in team.pids(host)}
                    maps = {pid: Path(f"/proc/{pid}/maps").read_text()
                            for pid in team.pids(host)}
                    # Fast DDS' SHM transport and data sharing map /dev/shm/fastrtps_*
                    # segments (lttng-ust's /dev/shm wait files are no DDS path).
                    assert not [pid for pid, m in maps.items()
                                if "/dev/shm/fastrtps" in m or "/dev/shm/fastdds" in m], host
            time.sleep(0.2)
    finally:
        _finish(team, procs, timeout=120)
    assert set(checked) == set(HOSTS), "nodes did not all come up"
    for host, sockets in checked.items():
        addresses = {s.rsplit(":", 1)[0] for socks in sockets.values() for s in socks}
        assert addresses == {team.address(host)}, (host, sockets)
    dist = result_from_logs(sc, _merged_logs(tmp_path), 0.0)
    ref = simulate(sc)
    assert dist.steps_done == ref.steps_done == sc.steps
    for name in ("state", "u", "motors", "diag", "reference", "target", "leader"):
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    from iasbrr_recording.bag import BagReader
    from iasbrr_bringup.run_logs import bag_topics, lost_messages, published_counts
    counts = BagReader(tmp_path / "h3" / "bag").counts()
    assert counts["/robot_1/state"] == counts["/robot_2/state"] == sc.steps + 1
    # Every message any host's nodes published is in host 3's bag, exactly once.
    topics = bag_topics(published_counts(_merged_logs(tmp_path, "*.sent.json")), counts)
    published = {t for t, c in topics.items() if c["published"] is not None}
    assert {"/robot_1/cmd", "/robot_2/controller_state", "/clock", "/scene"} <= published
    assert lost_messages(topics) == {}


# Realtime link-cut schedule, in seconds after the leader starts: a short cut while the
# formation moves (the p2p leader moves from t = 1 s to 13 s), a long one once it stands.
SHORT = (4.0, 7.0)
LONG = (22.0, 46.0)
DURATION = 54.0
RATE = 200.0              # Hz, the realtime rate the README documents
THRESHOLD_M = 0.05          # "in formation": every robot within 5 cm of the uncut run


def _leader_started(log: Path) -> bool:
    return log.exists() and "realtime run started" in log.read_text(errors="replace")


@pytest.mark.skipif(fifo_unavailable(DEFAULT_PRIORITY) is not None,
                    reason="needs SCHED_FIFO: under the normal scheduler the 2-core machine "
                           "starts nodes' periods up to 0.5 s late and robots fall (README)")
def test_link_cuts_short_and_longer_than_the_lease(team, env, tmp_path):
    doc = yaml.safe_load((SRC / "iasbrr_bringup" / "config" / "scenarios" / "p2p.yaml")
                         .read_text())
    doc.update(name="p2p_realtime", control_rate=RATE, duration=DURATION)
    scenario = tmp_path / "p2p_realtime.yaml"
    scenario.write_text(yaml.safe_dump(doc))
    sc = load_scenario(str(scenario))
    with judged_by_the_machine(sc.dt):
        procs = _start(team, env, str(scenario), tmp_path, "--mode", "realtime")
        leader_log = tmp_path / "h3" / "nodes" / "leader.log"
        events = []
        try:
            deadline = time.monotonic() + 120
            while not _leader_started(leader_log):
                assert time.monotonic() < deadline, "the run did not start"
                assert all(p.poll() is None for p in procs.values()), "a launcher ended early"
                time.sleep(0.05)
            t0 = time.monotonic()
            # Cut on time although the loop's nodes (SCHED_FIFO) keep the cores busy: the schedule
            # (and the ip commands it runs) one priority above them.
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(DEFAULT_PRIORITY + 1))
            try:
                for start, end in (SHORT, LONG):
                    for at, action in ((start, team.cut), (end, team.restore)):
                        time.sleep(max(0.0, t0 + at - time.monotonic()))
                        begun = time.monotonic()
                        action("h1")                # in effect while the command runs
                        events.append((action.__name__, begun - t0))
            finally:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        finally:
            team.restore("h1")
            _finish(team, procs, timeout=DURATION + 60)
        logs = _merged_logs(tmp_path)
        run = result_from_logs(sc, logs, 0.0)
        ref = simulate(sc)
        assert run.steps_done == sc.steps and not run.fell
        tilt = np.abs(run.state[:, :, :, 1]).max()
        assert tilt < 0.2

        def npz(name):
            with np.load(logs / f"{name}.npz") as data:
                return dict(data)

        # Where the cuts landed, from the nodes' own logs: robot_1's plant kept time on its own
        # clock (holdover), robot_2's and robot_3's controllers held robot_1's state.
        dt = sc.dt
        local = intervals(npz("robot_1__plant")["holdover_ticks"], min_len=int(1.0 / dt),
                          merge_gap=int(0.2 / dt))
        held = {r: intervals(npz(f"{r}__controller")["held_inputs"] > 0, min_len=int(1.0 / dt),
                             merge_gap=int(0.2 / dt)) for r in ("robot_1", "robot_2", "robot_3")}
        lengths = {k: [round((e - s) * dt, 2) for s, e in v] for k, v in held.items()}
        print(f"\ncut events (wall s after start): {events}")
        print(f"robot_1 plant on its own clock [s]: {[(s * dt, e * dt) for s, e in local]}")
        print(f"held-input intervals [s]: {lengths}")
        assert len(local) == 2 and all(len(v) == 2 for v in held.values()), (local, held)
        # The cuts as made (wall time after the leader started, within a period or two of its
        # sim time): what the nodes saw is compared with these.
        short, long_ = (events[0][1], events[1][1]), (events[2][1], events[3][1])
        # /clock back after the short cut at once; after the long one once the hosts have
        # rediscovered each other (lease expired), within a few announcement periods.
        back = [e * dt - ce for (_, e), (_, ce) in zip(local, (short, long_))]
        print(f"/clock back at robot_1 after the link returned: {[round(b, 2) for b in back]} s")
        assert abs(local[0][0] * dt - short[0]) < 0.3 and abs(local[1][0] * dt - long_[0]) < 0.3
        assert -0.3 < back[0] < 0.5 and 0.0 < back[1] < 6.0
        for intervals_r in held.values():        # held from stale_timeout (0.5 s) after the cut
            (s1, e1), (s2, _) = intervals_r
            assert abs(s1 * dt - short[0] - 0.5) < 0.4 and abs(s2 * dt - long_[0] - 0.5) < 0.4
            assert abs(e1 * dt - short[1]) < 0.5
        # The plant of the cut robot integrated every period (it did not freeze).
        assert npz("robot_1__plant")["state"].shape[0] == sc.steps + 1

        t = run.t
        pos = run.state[:, :, :, 0]                          # (steps, robot, plane)
        pos_ref = ref.state[:sc.steps, :, :, 0]
        deviation = np.linalg.norm(pos - pos_ref, axis=2).max(axis=1)
        formation = np.linalg.norm(pos - run.target, axis=2).max(axis=1)
        formation_ref = np.linalg.norm(pos_ref - ref.target, axis=2).max(axis=1)
        # During the short cut, robots 2 and 3 keep formation around robot_1's last position.
        s, e = held["robot_2"][0]
        rel = [np.linalg.norm((pos[s:e, j] - pos[s:e, 0]) - (sc.offsets[j] - sc.offsets[0]),
                              axis=1)
               .max() for j in (1, 2)]
        returns = [e * dt for _, e in local]
        rec = [recovery_time(t, deviation, returns[0], long_[0], THRESHOLD_M),
               recovery_time(t, deviation, returns[1], t[-1], THRESHOLD_M)]
        print(f"max |tilt| {tilt:.3f} rad; inter-robot formation error during the short cut "
              f"{[round(r, 3) for r in rel]} m; max deviation from the uncut run "
              f"{deviation.max():.3f} m; max formation error {formation.max():.3f} m "
              f"(uncut {formation_ref.max():.3f} m)")
        print(f"link back at t = {returns[0]:.2f} s and {returns[1]:.2f} s; back within "
              f"{THRESHOLD_M * 100:.0f} cm of the uncut run after {rec[0]:.2f} s and "
              f"{rec[1]:.2f} s")
        lines = [line for line in leader_log.read_text().splitlines()
                 if "/clock listeners" in line]
        print("leader: " + " | ".join(line.split("]: ")[-1] for line in lines))
        assert max(rel) < 0.3
        # Short cut while moving: robot_1 stopped, the leader went on ~1.5 m; the way back is
        # blended at about rejoin_accel (0.3 m/s^2), some 11 s. Long cut while standing: at once.
        assert rec[0] < long_[0] - short[1] and rec[1] < 5.0
        # The long cut outlived the participant lease (20 s): the leader's graph lost robot_1's
        # two /clock listeners about 20 s into it, and never during the short cut. (The ROS graph
        # view comes back seconds after the data: rediscovery is judged by the data below.)
        lost = [float(line.rsplit("t = ", 1)[1].split()[0]) for line in lines if "8 -> 6 " in line]
        print(f"leader's graph lost robot_1's /clock listeners at t = {lost} s")
        assert len(lost) == 1 and long_[0] + LEASE_S - 1.0 < lost[0] < long_[1]
        # The data came back after the lease had expired: /clock at robot_1 (above) and robot_1's
        # state in the bag on host 3, which has a hole exactly over each cut.
        from iasbrr_recording.bag import BagReader
        from rclpy.serialization import deserialize_message
        from sensor_msgs.msg import JointState
        stamps = []
        for m in BagReader(tmp_path / "h3" / "bag").messages(["/robot_1/state"]):
            st = deserialize_message(m.data, JointState).header.stamp
            stamps.append(st.sec + 1e-9 * st.nanosec)
        stamps = np.array(stamps)
        holes = [(round(a, 2), round(b, 2)) for a, b in zip(stamps[:-1], stamps[1:])
                 if b - a > 0.5]
        print(f"bag on host 3: /robot_1/state missing over {holes} s")
        assert len(holes) == 2 and stamps[-1] > long_[1] + 5.0
        for (a, b), (cs, ce) in zip(holes, (short, long_)):
            assert abs(a - cs) < 0.3 and ce - 0.3 < b < ce + 6.0
