"""Smoothness indexes of the command: effort = int u^2 dt, chattering = total variation of u."""

import numpy as np
import pytest

from iasbrr_bringup.metrics import Tapes, smoothness, summarise


def test_effort_and_chattering_of_known_signals():
    t = np.linspace(0.0, 2.0, 2001)
    u = np.stack([np.full_like(t, 3.0), np.sign(np.sin(2 * np.pi * 5 * t + 0.1))], axis=1)
    m = smoothness(t, u)
    assert m["effort"][0] == pytest.approx(9.0 * 2.0)
    assert m["chattering"][0] == 0.0                     # a constant command does not chatter
    assert m["chattering"][1] == pytest.approx(2.0 * 20)  # 20 sign flips of height 2
    ramp = smoothness(t, t[:, None])                     # monotone: variation = range
    assert ramp["chattering"][0] == pytest.approx(2.0)


def test_chattering_hf_keeps_the_chatter_and_drops_the_manoeuvre():
    t = np.arange(0.0, 4.0, 0.001)
    move = 3.0 * np.sin(2 * np.pi * 0.5 * t)             # a 0.5 Hz torque profile
    chatter = 0.05 * np.sign(np.sin(2 * np.pi * 100 * t + 0.1))
    m = smoothness(t, np.stack([move, move + chatter, 0 * t], axis=1))
    assert m["chattering"][0] == pytest.approx(4 * 2 * 3.0, rel=1e-3)   # 2 periods, 4 x 3 N m
    assert m["chattering_hf"][0] < 0.01 * m["chattering"][0]          # the manoeuvre: ~0
    flips = 0.1 * 2 * 100 * 4                                         # 800 flips of 0.1 N m
    assert m["chattering_hf"][1] == pytest.approx(flips, rel=0.05)
    assert m["chattering_hf"][2] == 0.0


def test_summary_sums_smoothness_over_planes_and_robots():
    t = np.arange(100) * 0.01
    zeros = np.zeros((100, 2, 2))
    u = np.zeros((100, 2, 2))
    u[:, 0, 0], u[:, 1, 1] = 1.0, 2.0
    u[50:, 1, 1] = -2.0
    tapes = Tapes(t=t, position=zeros, reference=zeros, target=zeros, tilt=zeros, u=u,
                  obstacles=np.zeros((100, 0, 2)), obstacle_radii=np.zeros(0))
    report = summarise(tapes, scenario="s", controller="c", mode="inprocess", names=("a", "b"),
                       steps=100, wall_time_s=1.0, fell=False)
    assert report["robots"][0]["effort"] == pytest.approx(0.99)
    assert report["robots"][1]["chattering"] == pytest.approx(4.0)
    assert report["metrics"]["effort"] == pytest.approx(0.99 * 5)
    assert report["metrics"]["chattering"] == pytest.approx(4.0)
