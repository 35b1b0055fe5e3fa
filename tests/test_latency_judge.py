"""The machine judgement of the realtime tests (tests/_latency.py): what a slow machine may turn
into a skip, and what it may not."""

from types import SimpleNamespace

import pytest

from iasbrr_bringup.launcher import NodeFailed

import _latency
from _latency import MACHINE_SKIP, Judge, judged_by_the_machine


def _launch(tmp_path, log: str, record: bool = False):
    path = tmp_path / "robot_2__plant.log"
    path.write_text(log)
    return SimpleNamespace(children=[SimpleNamespace(log_path=path, label="node /robot_2/plant")],
                           record=record)


def _judge(tmp_path, log: str) -> Judge:
    judge = Judge(probe=None)
    judge.watch(_launch(tmp_path, log))
    return judge


FELL = NodeFailed("node /robot_2/plant stopped (the robot fell); last lines of its log x:")


def test_a_fall_or_a_failed_assertion_with_clean_logs_may_be_excused(tmp_path):
    judge = _judge(tmp_path, "[ERROR] fell at t = 0.85 s: tilt 0.5 rad\n")
    judge.held(FELL)
    judge.held(AssertionError("ISE 20 % above lockstep"))


def test_what_a_slow_machine_cannot_excuse_is_raised(tmp_path):
    with pytest.raises(AssertionError, match="raised; its log"):
        _judge(tmp_path, "Traceback (most recent call last):\n  KeyError: 'x'\n").held(FELL)
    with pytest.raises(AssertionError, match="exit code 1"):
        _judge(tmp_path, "").held(NodeFailed("node /robot_2/plant stopped (exit code 1); ..."))
    with pytest.raises(TypeError):                 # an error of the test's own code
        _judge(tmp_path, "").held(TypeError("unsupported operand"))


def test_on_a_slow_machine_a_failure_is_a_skip_that_says_so(monkeypatch):
    monkeypatch.setattr(_latency.Lateness, "reason", lambda self: "too slow (figures)")
    monkeypatch.setattr(_latency, "JUDGED", set())     # not a realtime test of the closing line
    with pytest.raises(pytest.skip.Exception, match=f"^{MACHINE_SKIP}too slow"):
        with judged_by_the_machine(0.005, fifo=False):
            assert False, "tracking"
    with pytest.raises(ValueError):
        with judged_by_the_machine(0.005, fifo=False):
            raise ValueError("not the machine's doing")
