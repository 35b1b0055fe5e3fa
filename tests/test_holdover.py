"""Realtime without the network (ROS-free parts): clock holdover, held inputs, the Fast DDS
profile for several hosts, and the recovery measurement of link-cut runs."""
import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from iasbrr_bringup import dds
from _recovery import intervals, recovery_time
from iasbrr_common.holdover import TickClock, held_inputs

NS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'
DT = 0.005


def test_ticks_follow_clock_while_it_arrives():
    c = TickClock(DT, timeout=0.05)
    assert c.on_timer(0.0) is None                  # not started before the first /clock
    assert c.on_clock(0, 10.0) == 0
    assert c.on_timer(10.004) is None               # /clock is fresh: no holdover
    assert c.on_clock(1, 10.005) == 1
    assert c.on_clock(1, 10.006) is None            # duplicate
    assert c.on_clock(4, 10.02) == 4                # skipped ticks are skipped, not replayed


def test_holdover_keeps_time_and_never_goes_back():
    c = TickClock(DT, timeout=0.05)
    c.on_clock(100, 1.0)
    assert c.on_timer(1.049) is None
    assert c.on_timer(1.05) == 110                  # 50 ms of silence: 10 periods later
    assert c.on_timer(1.052) is None                # same period
    assert c.on_timer(1.0551) == 111
    assert c.on_timer(4.0) == 700                   # 3 s later, on the local clock
    # The link returns with a leader far behind: ignored, the local count goes on.
    assert c.on_clock(600, 4.001) is None
    assert c.on_timer(4.0052) == 701                # still extrapolating from the old anchor
    # A /clock just behind the local count: the clocks agree again, holdover ends, no tick.
    assert c.on_clock(699, 4.006) is None
    assert c.on_timer(4.03) is None                 # fresh anchor: no local ticks
    assert c.on_clock(701, 4.011) is None           # not ahead yet
    assert c.on_clock(702, 4.016) == 702            # /clock drives again


def test_tick_clock_rejects_bad_settings():
    with pytest.raises(ValueError):
        TickClock(0.0, 0.05)
    with pytest.raises(ValueError):
        TickClock(DT, 0.0)


def test_held_inputs_by_age():
    steps = {"state": 99, "state:robot_1": 60, "reference": 59}
    assert held_inputs(steps, 100, max_age=40) == {"reference"}
    assert held_inputs(steps, 100, max_age=0) == {"state", "state:robot_1", "reference"}
    assert held_inputs(steps, 99, max_age=0) == {"state:robot_1", "reference"}


def test_network_profile_udp_only_on_one_interface(tmp_path):
    env = dds.network_env(33, "10.231.0.2", ["10.231.0.1", "10.231.0.3", "10.231.0.1"],
                          tmp_path / "p.xml", base={"ROS_STATIC_PEERS": "x"})
    assert env["ROS_DOMAIN_ID"] == "33" and "ROS_STATIC_PEERS" not in env
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / "p.xml")
    root = ET.parse(tmp_path / "p.xml").getroot()
    transports = root.findall(f'.//{NS}transport_descriptor')
    assert [t.find(f'{NS}type').text for t in transports] == ["UDPv4"]      # no SHM
    assert [i.get("name") for i in root.iter(f'{NS}interface')] == ["10.231.0.2"]
    rtps = root.find(f'.//{NS}participant/{NS}rtps')
    assert rtps.find(f'{NS}useBuiltinTransports').text == "false"
    builtin = rtps.find(f'{NS}builtin')
    assert builtin.find(f'{NS}metatrafficMulticastLocatorList') is None
    peers = [a.text for a in builtin.find(f'{NS}initialPeersList').iter(f'{NS}address')]
    assert peers == ["10.231.0.2", "10.231.0.1", "10.231.0.3"]
    lease = builtin.find(f'{NS}discovery_config/{NS}leaseDuration/{NS}sec').text
    assert int(lease) == dds.LEASE_S == 20
    for bad in ("239.255.0.1", "0.0.0.0", "host", "10.1.2"):
        with pytest.raises(ValueError):
            dds.network_profile_xml(bad)


def test_launcher_options_for_several_hosts(tmp_path):
    from iasbrr_bringup.launcher import Launch
    from iasbrr_bringup.scenario import load_scenario
    sc = load_scenario("p2p", {"duration": 0.1})
    launch = Launch(sc, tmp_path, domain_id=40, interface="10.231.0.1", peers=("10.231.0.2",),
                    only=["robot_1"])
    assert launch.env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(tmp_path / "fastdds_network.xml")
    with pytest.raises(ValueError, match="--peers"):
        Launch(sc, tmp_path, domain_id=40, peers=("10.231.0.2",))
    with pytest.raises(ValueError, match="--wide-discovery"):
        Launch(sc, tmp_path, domain_id=40, interface="10.231.0.1", wide_discovery=True)


def test_intervals():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 1, 1, 1, 0], dtype=bool)
    assert intervals(m) == [(1, 3), (5, 6), (7, 10)]
    assert intervals(m, min_len=2) == [(1, 3), (7, 10)]
    assert intervals(m, merge_gap=1) == [(1, 3), (5, 10)]
    assert intervals(np.zeros(4, bool)) == []
    assert intervals(np.ones(3, bool)) == [(0, 3)]


def test_recovery_time():
    t = np.arange(0, 10, 0.5)
    err = np.where((t > 2) & (t < 6), 1.0, 0.0)
    err[t == 4.5] = 0.0                              # dips below and rises again: not yet
    assert recovery_time(t, err, 3.0, 10.0, 0.1) == pytest.approx(3.0)    # at t = 6
    assert recovery_time(t, err, 7.0, 10.0, 0.1) == 0.0
    assert math.isinf(recovery_time(t, err, 3.0, 5.9, 0.1))
    with pytest.raises(ValueError):
        recovery_time(t, err, 20.0, 30.0, 0.1)


def test_rejoin_blends_from_held_at_rest_to_live():
    from iasbrr_common.holdover import Rejoin
    held = np.array([1.0, 2.0])
    r = Rejoin(held, t0=10.0, duration=4.0)

    def live(t):
        return np.array([3.0 + 0.5 * t, 2.0]), np.array([0.5, 0.0]), np.array([0.0, 0.0])

    x, v, a = r.blend(10.0, *live(10.0))
    np.testing.assert_allclose(x, held)                       # no jump in position,
    np.testing.assert_allclose(v, 0.0, atol=1e-12)            # rate
    np.testing.assert_allclose(a, 0.0, atol=1e-12)            # and acceleration
    x, v, a = r.blend(14.0, *live(14.0))
    np.testing.assert_allclose(x, live(14.0)[0])               # on the live input at the end
    np.testing.assert_allclose(v, live(14.0)[1])
    assert r.done(14.0) and not r.done(13.9)
    # The rates are the exact derivatives of the blended position.
    h = 1e-5
    for t in (10.7, 12.0, 13.3):
        xp, xm = r.blend(t + h, *live(t + h))[0], r.blend(t - h, *live(t - h))[0]
        vp, vm = r.blend(t + h, *live(t + h))[1], r.blend(t - h, *live(t - h))[1]
        x, v, a = r.blend(t, *live(t))
        np.testing.assert_allclose(v, (xp - xm) / (2 * h), atol=1e-6)
        np.testing.assert_allclose(a, (vp - vm) / (2 * h), atol=1e-5)
    # States carry no accelerations (empty effort): blended all the same.
    r = Rejoin(np.array([1.0, 2.0, 0.0, 0.0]), t0=10.0, duration=4.0)
    x, v, a = r.blend(12.0, [3.0, 2.0, 0.1, 0.0], [0.5, 0.0, 0.0, 0.0])
    assert x.shape == (4,) and v.shape == (4,) and a.shape == (0,)


def test_rejoin_sized_to_the_gap():
    from iasbrr_common.holdover import Rejoin
    r = Rejoin.sized([0.0, 0.0], [0.9, 0.0], [0.5, 0.0], t0=0.0, accel=0.3)

    # peak acceleration of the blend ~ accel when the live input keeps its speed
    def live(t):
        return np.array([0.9 + 0.5 * t, 0.0]), np.array([0.5, 0.0]), np.zeros(2)

    peak = max(abs(r.blend(t, *live(t))[2][0]) for t in np.linspace(0, r.T, 400))
    assert 0.2 < peak < 0.45 and 8.0 < r.T < 20.0
    assert Rejoin.sized([1.0], [1.0], [0.0], 0.0, 0.3).T == 0.5     # nothing to catch up
