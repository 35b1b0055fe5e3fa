"""Tests of the virtual-leader references and formation offsets."""

import math

import numpy as np
import pytest

from formation_leader.trajectory import (
    Circle,
    Line,
    PointToPoint,
    Stationary,
    formation_radius,
    triangle_offsets,
    trajectory_from_dict,
)

TRAJECTORIES = {
    "p2p": PointToPoint(start=(0.5, -1.0), goal=(3.0, 2.0), t0=1.0, T=4.0),
    "line": Line(start=(0.0, 1.0), velocity=(0.4, -0.3), t0=0.5, ramp=2.0),
    "line_no_ramp": Line(start=(0.0, 1.0), velocity=(0.4, -0.3), t0=0.5, ramp=0.0),
    "circle": Circle(center=(1.0, -2.0), radius=1.5, angular_speed=0.6, phase0=0.3, t0=1.0,
                     ramp=3.0),
    "circle_cw": Circle(center=(0.0, 0.0), radius=2.0, angular_speed=-0.5, t0=0.0, ramp=1.0),
    "stationary": Stationary(position=(2.0, -1.0)),
}

#: Times where a piece of the trajectory starts or ends.
BOUNDARIES = {
    "p2p": (1.0, 5.0),
    "line": (0.5, 2.5),
    "line_no_ramp": (),  # velocity step at t0 by design
    "circle": (1.0, 4.0),
    "circle_cw": (0.0, 1.0),
    "stationary": (),
}


def smooth_grid(name):
    """Fine grid over the interesting time span; for ramp=0 it excludes the step at t0."""
    t = np.linspace(-1.0, 9.0, 4001)
    if name == "line_no_ramp":
        t = t[np.abs(t - 0.5) > 1e-3]
    return np.concatenate((t, np.asarray(BOUNDARIES[name], dtype=float)))


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_derivatives_match_central_differences(name):
    traj = TRAJECTORIES[name]
    t = smooth_grid(name)
    h = 1e-6
    x, v, a = traj.sample(t)
    xp, vp, _ = traj.sample(t + h)
    xm, vm, _ = traj.sample(t - h)
    # error bound: O(h * jerk jump) at the blend ends plus rounding |x| eps / h
    np.testing.assert_allclose((xp - xm) / (2 * h), v, rtol=0, atol=2e-6)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, rtol=0, atol=2e-6)


@pytest.mark.parametrize("name", [k for k, b in BOUNDARIES.items() if b])
def test_continuity_at_boundaries(name):
    traj = TRAJECTORIES[name]
    eps = 1e-9
    for tb in BOUNDARIES[name]:
        before = traj.sample(tb - eps)
        after = traj.sample(tb + eps)
        for lo, hi in zip(before, after):
            np.testing.assert_allclose(lo, hi, rtol=0, atol=1e-7)


@pytest.mark.parametrize("name", TRAJECTORIES)
def test_scalar_matches_vector(name):
    traj = TRAJECTORIES[name]
    t = np.linspace(-0.5, 12.0, 257)
    vec = traj.sample(t)
    for k in range(t.size):
        one = traj.sample(float(t[k]))
        for s_arr, v_arr in zip(one, vec):
            assert s_arr.shape == (2,)
            np.testing.assert_allclose(s_arr, v_arr[k], rtol=1e-15, atol=1e-15)
    for arr in vec:
        assert arr.shape == (t.size, 2)


def test_p2p_starts_and_ends_at_rest_exactly():
    traj = PointToPoint(start=(0.1, -0.7), goal=(0.3, 2.9), t0=2.0, T=3.0)
    for t, where in ((1.0, traj.start), (2.0, traj.start), (5.0, traj.goal), (7.0, traj.goal)):
        x, v, a = traj.sample(t)
        assert tuple(x) == where
        assert np.all(v == 0.0) and np.all(a == 0.0)


def test_line_cruise():
    traj = TRAJECTORIES["line"]
    x, v, a = traj.sample(np.array([3.0, 6.0]))
    np.testing.assert_allclose(v, [[0.4, -0.3]] * 2, rtol=1e-15)
    np.testing.assert_array_equal(a, 0.0)
    # x = start + velocity (t - t0 - ramp/2)
    np.testing.assert_allclose(x[1],
                               np.array([0.0, 1.0]) + np.array([0.4, -0.3]) * (6.0 - 0.5 - 1.0),
                               rtol=1e-14)
    x0, v0, a0 = traj.sample(0.5)
    assert tuple(x0) == (0.0, 1.0) and np.all(v0 == 0.0) and np.all(a0 == 0.0)


def test_line_without_ramp_is_immediate():
    traj = TRAJECTORIES["line_no_ramp"]
    x, v, a = traj.sample(np.array([0.0, 0.5, 2.5]))
    np.testing.assert_array_equal(v, [[0.0, 0.0], [0.4, -0.3], [0.4, -0.3]])
    np.testing.assert_allclose(x[2], [0.8, 0.4], rtol=1e-14)
    np.testing.assert_array_equal(a, 0.0)


@pytest.mark.parametrize("name", ["circle", "circle_cw"])
def test_circle_after_ramp(name):
    traj = TRAJECTORIES[name]
    t = np.linspace(traj.t0 + traj.ramp, traj.t0 + traj.ramp + 20.0, 500)
    x, v, a = traj.sample(t)
    rel = x - np.asarray(traj.center)
    np.testing.assert_allclose(np.hypot(*rel.T), traj.radius, rtol=1e-14)
    np.testing.assert_allclose(np.hypot(*v.T), traj.radius * abs(traj.angular_speed), rtol=1e-14)
    # centripetal acceleration, direction of rotation from the cross product
    np.testing.assert_allclose(a, -traj.angular_speed**2 * rel, atol=1e-13)
    cross = rel[:, 0] * v[:, 1] - rel[:, 1] * v[:, 0]
    assert np.all(np.sign(cross) == np.sign(traj.angular_speed))


def test_circle_rest_before_start():
    traj = TRAJECTORIES["circle"]
    x, v, a = traj.sample(0.0)
    np.testing.assert_allclose(x, np.asarray(traj.center)
                               + 1.5 * np.array([math.cos(0.3), math.sin(0.3)]))
    assert np.all(v == 0.0) and np.all(a == 0.0)


def test_stationary():
    x, v, a = Stationary((1.0, 2.0)).sample(np.arange(3.0))
    np.testing.assert_array_equal(x, [[1.0, 2.0]] * 3)
    np.testing.assert_array_equal(v, 0.0)
    np.testing.assert_array_equal(a, 0.0)


def test_from_dict_builds_each_type():
    assert trajectory_from_dict({"type": "p2p", "start": [0, 0], "goal": [1, 2], "T": 5}) == (
        PointToPoint((0.0, 0.0), (1.0, 2.0), T=5.0)
    )
    assert trajectory_from_dict({"type": "line", "start": [0, 0], "velocity": [1, 0]}) == Line(
        (0, 0), (1, 0))
    circle = trajectory_from_dict({"type": "circle", "center": [0, 0], "radius": 2,
                                   "angular_speed": 0.2})
    assert circle == Circle((0.0, 0.0), 2.0, 0.2)
    assert trajectory_from_dict({"type": "stationary", "position": [1, 1]}) == Stationary(
        (1.0, 1.0))


@pytest.mark.parametrize(
    "d, match",
    [
        ({"start": [0, 0]}, r"^trajectory\.type: missing"),
        ({"type": "spiral"}, r"^trajectory\.type: unknown 'spiral'"),
        ({"type": "circle", "center": [0, 0], "angular_speed": 1.0},
         r"^trajectory\.radius: missing"),
        ({"type": "circle", "center": [0, 0], "radius": -1.0, "angular_speed": 1.0},
         r"^trajectory\.radius: must be > 0"),
        ({"type": "circle", "center": [0, 0], "radius": 1.0, "angular_speed": 0.0},
         r"^trajectory\.angular_speed"),
        ({"type": "circle", "center": [0, 0], "radius": float("nan"), "angular_speed": 1.0},
         r"^trajectory\.radius: must be finite"),
        ({"type": "p2p", "start": [0, 0], "goal": [1, 1], "T": 0.0},
         r"^trajectory\.T: must be > 0"),
        ({"type": "p2p", "start": [0, 0], "goal": [1, 1], "T": float("inf")},
         r"^trajectory\.T: must be finite"),
        ({"type": "p2p", "start": [0, 0]}, r"^trajectory\.goal: missing"),
        ({"type": "p2p", "start": [0, 0], "goal": [1, 1], "speed": 2},
         r"^trajectory\.speed: unknown key"),
        ({"type": "p2p", "start": [0], "goal": [1, 1]},
         r"^trajectory\.start: expected 2 numbers"),
        ({"type": "p2p", "start": [0, "a"], "goal": [1, 1]},
         r"^trajectory\.start\[1\]: expected a number"),
        ({"type": "line", "start": [0, 0], "velocity": [1, 0], "ramp": -1},
         r"^trajectory\.ramp: must be >= 0"),
        ({"type": "line", "start": [0, 0], "velocity": [1, 0], "t0": True},
         r"^trajectory\.t0: expected a number"),
        ("circle", r"^trajectory: expected a mapping"),
    ],
)
def test_from_dict_refusals(d, match):
    with pytest.raises(ValueError, match=match):
        trajectory_from_dict(d)


def test_triangle_offsets_three():
    f = triangle_offsets(["robot_1", "robot_2", "robot_3"], side=1.2, heading=0.4)
    assert f.shape == (3, 2)
    np.testing.assert_allclose(f.mean(axis=0), 0.0, atol=1e-15)
    sides = [np.linalg.norm(f[i] - f[(i + 1) % 3]) for i in range(3)]
    np.testing.assert_allclose(sides, 1.2, rtol=1e-14)
    # robot 0 at the front, counter-clockwise order
    np.testing.assert_allclose(f[0], 1.2 / math.sqrt(3) * np.array([math.cos(0.4), math.sin(0.4)]),
                               rtol=1e-14)
    e1, e2 = f[1] - f[0], f[2] - f[0]
    assert e1[0] * e2[1] - e1[1] * e2[0] > 0
    assert formation_radius(f) == pytest.approx(1.2 / math.sqrt(3), rel=1e-14)


@pytest.mark.parametrize("n", [1, 2, 4, 5, 7, 10, 19, 30])
def test_lattice_offsets_many(n):
    f = triangle_offsets(n, side=0.8)
    assert f.shape == (n, 2)
    np.testing.assert_allclose(f.mean(axis=0), 0.0, atol=1e-14)
    if n > 1:
        d = np.linalg.norm(f[:, None] - f[None], axis=2)[~np.eye(n, dtype=bool)]
        assert d.min() >= 0.9 * 0.8
