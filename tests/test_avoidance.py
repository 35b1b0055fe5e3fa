"""Closed-loop obstacle avoidance (paper Sec. III-C, Sec. IV second simulation).

Runs the shipped ``*_obstacles`` scenarios in-process (robot dynamics, IHSMC
controller, potential field) and checks that the team stays upright, keeps
clear of the obstacles and of itself, avoids as a whole (the virtual leader's
shift moves the formation) and ends in formation.  A short custom scenario
checks the ``independent`` strategy: only the robot next to the obstacle has
its reference shifted.  Each run takes a few seconds (the numba kernels
compile once, ~20 s, and are cached).
"""

import numpy as np
import pytest

from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import load_scenario

OBSTACLE_SCENARIOS = ("p2p_obstacles", "line_obstacles", "circle_obstacles")
BODY_RADIUS = 0.25  # [m]; metrics' clearance subtracts it

_runs = {}


def run(name, overrides=None):
    """(scenario, result, summary) of a run, cached per name for the shipped ones."""
    if overrides is None and name in _runs:
        return _runs[name]
    sc = load_scenario(name, overrides)
    result = simulate(sc)
    out = (sc, result, summary(result))
    if overrides is None:
        _runs[name] = out
    return out


def leader_shift(sc, result):
    """c_L(t) (N, 2): modified minus nominal leader position [m]."""
    return result.leader[:, 0] - sc.trajectory.sample(result.t)[0]


def robot_shifts(sc, result):
    """c_i(t) (N, n, 2): robot-level shifts, reference = x_L + c_L + f_i + c_i [m]."""
    return result.reference - result.leader[:, None, 0] - sc.offsets[None]


@pytest.mark.parametrize("name", OBSTACLE_SCENARIOS)
def test_same_trajectory_and_start_as_obstacle_free(name):
    sc = load_scenario(name)
    free = load_scenario(name.removesuffix("_obstacles"))
    assert sc.duration >= free.duration
    t = np.linspace(0.0, sc.duration, 2001)
    for a, b in zip(sc.trajectory.sample(t), free.trajectory.sample(t)):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(sc.initial_states, free.initial_states)
    np.testing.assert_array_equal(sc.offsets, free.offsets)
    assert sc.field.strategy == "formation"


def test_a_moving_obstacle_is_shipped():
    motions = {o.motion for name in OBSTACLE_SCENARIOS for o in load_scenario(name).obstacles}
    assert motions & {"linear", "circle"}


@pytest.mark.parametrize("name", OBSTACLE_SCENARIOS)
def test_formation_avoids_obstacles(name):
    sc, result, s = run(name)
    assert not s["fell"] and result.steps_done == sc.steps
    assert s["max_abs_tilt_rad"] < 0.2
    assert s["min_obstacle_distance_m"] > 0.05          # no robot body touches an obstacle
    assert s["min_robot_distance_m"] > 2 * BODY_RADIUS  # nor another robot
    assert s["final_formation_error_m"] < 0.05          # back in formation at the end
    # The avoidance is done by the virtual leader: its shift moves the whole triangle ...
    c_l = np.linalg.norm(leader_shift(sc, result), axis=1)
    assert c_l.max() > 0.3
    assert c_l[-1] < 1e-3                               # ... and has decayed at the end
    # ... while the robots keep their formation offsets (no robot-level shift).
    assert np.abs(robot_shifts(sc, result)).max() < 0.02
    # The obstacles are out of the field's reach at the end (moving ones have passed).
    reach = sc.field.rho0_oa + sc.field.robot_radius + sc.field.leader_margin
    radii = np.array([o.radius for o in sc.obstacles])
    gap = np.linalg.norm(result.obstacles[-1] - result.leader[-1, 0], axis=1) - radii
    assert gap.min() > reach


def _independent_overrides():
    """1.5 m triangle driving along +x at 0.3 m/s; a post 0.35 m outside robot_2's lane (y = 0.75).

    The wider triangle keeps the other robots out of the post's field (robot_1's
    clearance to it is >= 0.65 m > rho0_oa) and out of each other's (spacing
    1.5 m), so any shift they got would be a bug.
    """
    offsets = 1.5 * load_scenario("line").offsets
    return {
        "duration": 24.0,
        "formation": {"shape": "triangle", "side": 1.5, "heading": 0.0},
        "robots": [{"name": f"robot_{i + 1}", "initial": {"position": offsets[i].tolist()}}
                   for i in range(3)],
        "trajectory": {"type": "line", "start": [0.0, 0.0], "velocity": [0.3, 0.0],
                       "t0": 1.0, "ramp": 3.0},
        "obstacles": {
            "field": {"strategy": "independent",
                      "rho0_oa": 0.4, "K_oa": 0.016,  # 1.0 m shift at clearance rho0_oa/2
                      "filter_omega": 1.5, "max_rate": 0.4, "max_accel": 0.3},
            "list": [{"name": "post", "position": [3.5, 1.1], "radius": 0.2}],
        },
    }


def test_independent_strategy_shifts_only_the_robot_near_the_obstacle():
    sc, result, s = run("line", _independent_overrides())
    assert not s["fell"] and s["max_abs_tilt_rad"] < 0.2
    np.testing.assert_array_equal(leader_shift(sc, result), 0.0)   # leader untouched
    shift = np.linalg.norm(robot_shifts(sc, result), axis=2).max(axis=0)  # (n,)
    assert shift[1] > 0.1                        # robot_2 is steered around the post ...
    # ... the others keep their references (rounding only)
    assert shift[0] < 1e-9 and shift[2] < 1e-9
    dist = np.linalg.norm(result.state[:, :, :, 0] - result.obstacles[:, :1], axis=2)
    clearance = dist - sc.obstacles[0].radius - BODY_RADIUS      # (N, n)
    assert clearance[:, 1].min() > 0.05
    assert clearance[:, 1].min() < 0.5           # it really had to pass close to the post
    assert s["min_robot_distance_m"] > 2 * BODY_RADIUS
    assert s["final_formation_error_m"] < 0.05
