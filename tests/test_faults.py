"""Application-level message faults (loss, latency) of the realtime mode."""

import os

import pytest

from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.scenario import load_scenario
from iasbrr_common.faults import LinkFaults


def test_loss_rate_and_repeatable_pattern():
    def pattern(seed):
        faults = LinkFaults(drop=0.1, seed=seed)
        for i in range(5000):
            faults.offer(0.0, i)
        return [item for item in faults.due(0.0)]

    kept = pattern(3)
    assert 0.08 < 1 - len(kept) / 5000 < 0.12
    assert kept == pattern(3) and kept != pattern(4)
    assert kept == sorted(kept)                              # order is kept


def test_delay_holds_messages_until_due():
    faults = LinkFaults(delay=0.02)
    faults.offer(1.000, "a")
    faults.offer(1.010, "b")
    assert faults.due(1.019) == []
    assert faults.due(1.020) == ["a"]
    assert faults.due(1.100) == ["b"]
    assert faults.dropped == 0 and faults.passed == 2


@pytest.mark.parametrize("kw, match", [({"drop": 1.0}, "fault.drop"),
                                       ({"drop": -0.1}, "fault.drop"),
                                       ({"delay": -1.0}, "fault.delay")])
def test_bad_fault_settings(kw, match):
    with pytest.raises(ValueError, match=match):
        LinkFaults(**kw)


def test_faults_need_realtime(tmp_path):
    with pytest.raises(ValueError, match="realtime"):
        Launch(load_scenario("p2p", {"duration": 1.0}), tmp_path, drop=0.1,
               domain_id=int(os.environ["ROS_DOMAIN_ID"]))
