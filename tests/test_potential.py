"""Tests of the repulsive potential field, the shift filter and the team step (eqs. 38-42)."""

import math

import numpy as np
import pytest

from obstacle_field.potential import (
    N_PARAMS,
    STRATEGY_FORMATION,
    STRATEGY_INDEPENDENT,
    FieldConfig,
    Obstacle,
    clip_norm,
    FieldState,
    field_step,
    filter_step,
    obstacles_from_list,
    repulsive_shift,
    robot_robot_shift,
)

K, RHO0, RHO_MIN = 0.02, 0.6, 0.05
CENTRE = np.array([[1.0, -0.5]])
RADIUS = np.array([0.55])  # obstacle radius + robot radius
INF = math.inf


def shift_at(q, centres=CENTRE, radii=RADIUS, K=K, rho0=RHO0, rho_min=RHO_MIN):
    out = np.zeros(2)
    U = repulsive_shift(np.asarray(q, dtype=float), centres, radii, K, rho0, rho_min, out)
    return out, U


def point_at_clearance(rho, angle, centre=CENTRE[0], radius=RADIUS[0]):
    return centre + (radius + rho) * np.array([math.cos(angle), math.sin(angle)])


# ------------------------------------------------------------- obstacle field
def test_shift_points_away_inside_rho0():
    rng = np.random.default_rng(1)
    for _ in range(200):
        q = point_at_clearance(rng.uniform(0.0, RHO0), rng.uniform(-math.pi, math.pi))
        shift, U = shift_at(q)
        assert np.dot(shift, q - CENTRE[0]) > 0.0
        assert U > 0.0


def test_zero_beyond_rho0():
    rng = np.random.default_rng(2)
    for _ in range(100):
        q = point_at_clearance(RHO0 + rng.uniform(1e-9, 3.0), rng.uniform(-math.pi, math.pi))
        shift, U = shift_at(q)
        assert np.all(shift == 0.0) and U == 0.0
    shift, U = shift_at(point_at_clearance(RHO0, 0.3))
    assert np.linalg.norm(shift) < 1e-12 and U < 1e-12


def test_continuous_at_rho0():
    norms = [np.linalg.norm(shift_at(point_at_clearance(RHO0 - d, 1.0))[0])
             for d in 10.0 ** -np.arange(1, 10)]
    assert all(a > b for a, b in zip(norms, norms[1:]))
    # |shift| ~ K d / rho0^4 as d -> 0
    assert norms[-1] == pytest.approx(K * 1e-9 / RHO0**4, rel=1e-6)


def test_magnitude_matches_closed_form_and_u_non_negative():
    for rho in (0.06, 0.1, 0.3, 0.45, 0.59):
        shift, U = shift_at(point_at_clearance(rho, -2.0))
        assert np.linalg.norm(shift) == pytest.approx(K * (1 / rho - 1 / RHO0) / rho**2, rel=1e-9)
        assert U == pytest.approx(0.5 * K * (1 / rho - 1 / RHO0) ** 2, rel=1e-9)
        assert U >= 0.0


def test_shift_is_minus_gradient_of_u():
    centres = np.array([[0.0, 0.0], [1.1, 0.3]])
    radii = np.array([0.4, 0.3])
    rng = np.random.default_rng(3)
    h = 1e-6
    checked = 0
    while checked < 50:
        q = rng.uniform([-0.5, -0.8], [1.6, 1.0])
        clear = np.hypot(*(q - centres).T) - radii
        if np.any(clear < RHO_MIN + 0.02) or np.all(clear > RHO0):
            continue  # only the un-floored region with some field
        shift, _ = shift_at(q, centres, radii)
        grad = np.array([
            (shift_at(q + h * e, centres, radii)[1] - shift_at(q - h * e, centres, radii)[1])
            / (2 * h)
            for e in np.eye(2)
        ])
        np.testing.assert_allclose(shift, -grad, rtol=1e-6, atol=1e-9)
        checked += 1


def test_floor_and_coincident_centre():
    deep, U_deep = shift_at(point_at_clearance(-0.2, 0.7))
    floor, U_floor = shift_at(point_at_clearance(RHO_MIN, 0.7))
    np.testing.assert_allclose(deep, floor, rtol=1e-12)
    assert U_deep == pytest.approx(U_floor, rel=1e-12)
    centre_shift, _ = shift_at(CENTRE[0])
    assert centre_shift[0] > 0.0 and centre_shift[1] == 0.0 and np.all(np.isfinite(centre_shift))


def test_no_obstacles_and_bad_floor():
    shift, U = shift_at([0.0, 0.0], np.zeros((0, 2)), np.zeros(0))
    assert np.all(shift == 0.0) and U == 0.0
    with pytest.raises(ValueError, match="rho_min < rho0"):
        shift_at([0.0, 0.0], rho_min=RHO0)


# ---------------------------------------------------------------- robot-robot
def test_robot_robot_antisymmetric():
    rng = np.random.default_rng(4)
    for _ in range(50):
        positions = rng.uniform(-0.6, 0.6, size=(2, 2))
        out0, out1 = np.zeros(2), np.zeros(2)
        U0 = robot_robot_shift(0, positions, 0.25, K, 0.3, RHO_MIN, out0)
        U1 = robot_robot_shift(1, positions, 0.25, K, 0.3, RHO_MIN, out1)
        np.testing.assert_array_equal(out0, -out1)
        assert U0 == U1 >= 0.0
        if np.any(out0):
            assert np.dot(out0, positions[0] - positions[1]) > 0.0
    same = np.zeros((2, 2))
    out0, out1 = np.zeros(2), np.zeros(2)
    robot_robot_shift(0, same, 0.25, K, 0.3, RHO_MIN, out0)
    robot_robot_shift(1, same, 0.25, K, 0.3, RHO_MIN, out1)
    np.testing.assert_array_equal(out0, -out1)
    assert out1[0] > 0.0


def test_robot_robot_matches_obstacle_formula():
    positions = np.array([[0.0, 0.0], [0.7, 0.1], [5.0, 5.0]])
    out = np.zeros(2)
    U = robot_robot_shift(0, positions, 0.25, K, 0.3, RHO_MIN, out)
    ref, U_ref = shift_at(positions[0], positions[1:], np.array([0.5, 0.5]), rho0=0.3)
    np.testing.assert_allclose(out, ref, rtol=1e-15)
    assert U == pytest.approx(U_ref, rel=1e-15)


def test_clip_norm():
    v = np.array([3.0, 4.0])
    assert clip_norm(v, 1.0) == 5.0
    np.testing.assert_allclose(v, [0.6, 0.8], rtol=1e-15)
    w = np.array([0.1, -0.2])
    clip_norm(w, 1.0)
    np.testing.assert_array_equal(w, [0.1, -0.2])


# --------------------------------------------------------------------- filter
def run_filter(u_seq, omega, dt, state=None, max_rate=INF, max_accel=INF):
    state = np.zeros((3, 2)) if state is None else state.copy()
    history = np.empty((len(u_seq), 3, 2))
    for k, u in enumerate(u_seq):
        filter_step(state, np.asarray(u, dtype=float), omega, dt, max_rate, max_accel)
        history[k] = state
    return history


def test_filter_matches_analytic_step_response():
    omega, dt = 2.0, 0.01
    u = np.array([0.7, -0.3])
    hist = run_filter([u] * 400, omega, dt)
    t = dt * np.arange(1, 401)[:, None]
    decay = np.exp(-omega * t)
    np.testing.assert_allclose(hist[:, 0], u * (1 - (1 + omega * t) * decay), rtol=0, atol=1e-14)
    np.testing.assert_allclose(hist[:, 1], u * omega**2 * t * decay, rtol=0, atol=1e-14)
    np.testing.assert_allclose(hist[:, 2], u * omega**2 * (1 - omega * t) * decay, rtol=0,
                               atol=1e-13)


def test_filter_converges_without_overshoot():
    hist = run_filter([[1.0, -2.0]] * 20000, 2.0, 0.001)
    c = hist[:, 0]
    assert np.all(np.diff(c[:, 0]) >= 0.0) and np.all(c[:, 0] <= 1.0)
    assert np.all(np.diff(c[:, 1]) <= 0.0) and np.all(c[:, 1] >= -2.0)
    np.testing.assert_allclose(c[-1], [1.0, -2.0], atol=1e-12)


def test_filter_step_size_consistent():
    rng = np.random.default_rng(5)
    omega, dt = 3.0, 0.02
    state = rng.normal(size=(3, 2))
    coarse, fine = state.copy(), state.copy()
    for _ in range(200):
        u = rng.normal(size=2)
        filter_step(coarse, u, omega, dt, INF, INF)
        filter_step(fine, u, omega, dt / 2, INF, INF)
        filter_step(fine, u, omega, dt / 2, INF, INF)
        np.testing.assert_allclose(fine, coarse, rtol=1e-12, atol=1e-13)


def test_filter_acceleration_row_is_ode_and_continuous():
    rng = np.random.default_rng(6)
    omega, dt = 2.0, 0.001
    u_seq = np.cumsum(rng.normal(scale=1e-3, size=(3000, 2)), axis=0)  # continuous input
    hist = run_filter(u_seq, omega, dt)
    np.testing.assert_allclose(
        hist[:, 2], omega**2 * (u_seq - hist[:, 0]) - 2 * omega * hist[:, 1], rtol=1e-12,
        atol=1e-15
    )
    assert np.max(np.abs(np.diff(hist[:, 0], axis=0))) < 1e-4
    assert np.max(np.abs(np.diff(hist[:, 1], axis=0))) < 1e-3


def test_filter_clamps_respected():
    rng = np.random.default_rng(7)
    # large steps every 0.5 s
    u_seq = np.repeat(rng.choice([-3.0, 3.0], size=(10, 2)), 500, axis=0)
    hist = run_filter(u_seq, 4.0, 0.001, max_rate=0.5, max_accel=1.5)
    speed = np.hypot(*hist[:, 1].T)
    accel = np.hypot(*hist[:, 2].T)
    assert speed.max() <= 0.5 + 1e-12 and accel.max() <= 1.5 + 1e-12
    dv = np.hypot(*np.diff(hist[:, 1], axis=0).T)
    assert dv.max() <= 1.5 * 0.001 * (1 + 1e-9)
    step = np.hypot(*np.diff(hist[:, 0], axis=0).T)
    assert step.max() <= 0.5 * 0.001 * (1 + 1e-9)


# ---------------------------------------------------------------- team step
def team(cfg, strategy, leader_pos, robots, centres, radii, steps=1, dt=0.001):
    n = len(robots)
    rf, lf = np.zeros((n, 3, 2)), np.zeros((3, 2))
    rr, lr = np.zeros((n, 2)), np.zeros(2)
    params = cfg.as_array()
    assert params.shape == (N_PARAMS,)
    for _ in range(steps):
        field_step(strategy, np.asarray(leader_pos, float), np.asarray(robots, float),
                   np.asarray(centres, float).reshape(-1, 2), np.asarray(radii, float), params, dt,
                   FieldState(rf, lf, rr, lr))
    return rf, lf, rr, lr


TRIANGLE = np.array([[0.577, 0.0], [-0.289, 0.5], [-0.289, -0.5]])


def test_formation_strategy_shifts_leader_only():
    cfg = FieldConfig(leader_margin=0.577)
    obstacle = ([[1.5, 0.1]], [0.3])  # on the leader's path, inside its enlarged range
    rf, lf, rr, lr = team(cfg, STRATEGY_FORMATION, [0.0, 0.0], TRIANGLE, *obstacle, steps=10)
    assert np.linalg.norm(lr) > 0.0 and lr[0] < 0.0  # pushed away (-x)
    assert np.linalg.norm(lf[0]) > 0.0
    # robots 1 m apart: no inter-robot shift, no obstacle shift
    np.testing.assert_array_equal(rr, 0.0)
    np.testing.assert_array_equal(rf, 0.0)


def test_formation_strategy_margin_sets_range():
    obstacle = ([[2.0, 0.0]], [0.3])  # |x_L - c| = 2.0
    near = FieldConfig(leader_margin=0.577)  # reach 0.3 + 0.25 + 0.577 + 0.6 = 1.727 < 2.0
    wide = FieldConfig(leader_margin=1.0)  # reach 2.15
    assert np.all(team(near, STRATEGY_FORMATION, [0, 0], TRIANGLE, *obstacle)[3] == 0.0)
    assert team(wide, STRATEGY_FORMATION, [0, 0], TRIANGLE, *obstacle)[3][0] < 0.0


def test_independent_strategy_per_robot():
    cfg = FieldConfig(strategy="independent")
    robots = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 3.0]])
    rf, lf, rr, lr = team(cfg, STRATEGY_INDEPENDENT, [0.0, 0.0], robots, [[0.0, 0.8]], [0.2],
                          steps=10)
    assert rr[0, 1] < 0.0 and rr[0, 0] == 0.0  # robot 0 pushed away from the obstacle above it
    np.testing.assert_array_equal(rr[1:], 0.0)
    np.testing.assert_array_equal(lr, 0.0)
    np.testing.assert_array_equal(lf, 0.0)
    assert rf[0, 0, 1] < 0.0


def test_inter_robot_in_both_strategies_and_clipping():
    # clearance 0.02 < rho_min: floored, huge, clipped
    robots = np.array([[0.0, 0.0], [0.52, 0.0]])
    for strategy, code in (("formation", STRATEGY_FORMATION),
                           ("independent", STRATEGY_INDEPENDENT)):
        cfg = FieldConfig(strategy=strategy, max_shift=0.4)
        _, _, rr, _ = team(cfg, code, [10.0, 10.0], robots, np.zeros((0, 2)), np.zeros(0))
        np.testing.assert_allclose(rr, [[-0.4, 0.0], [0.4, 0.0]], rtol=1e-15)


def test_default_gains_give_design_shift():
    cfg = FieldConfig()
    shift, _ = shift_at([0.3, 0.0], np.zeros((1, 2)), np.array([0.0]), cfg.K_oa, cfg.rho0_oa,
                        cfg.rho_min)
    assert shift[0] == pytest.approx(0.3, rel=1e-12)
    assert 2.0 * cfg.robot_radius + cfg.rho0_ca == pytest.approx(0.8)   # no repulsion beyond


def test_formation_passes_obstacle_with_clearance():
    """Kinematic check: perfect tracking of the modified references keeps every robot clear.

    The obstacle is 0.15 m off the leader's straight path.  (Exactly head-on
    the repulsion has no lateral component: a pure potential field cannot
    steer around it; not tested.)
    """
    cfg = FieldConfig(leader_margin=0.577)
    params = cfg.as_array()
    dt, speed = 0.001, 0.3
    centres, radii = np.array([[4.0, 0.15]]), np.array([0.3])
    rf, lf = np.zeros((3, 3, 2)), np.zeros((3, 2))
    rr, lr = np.zeros((3, 2)), np.zeros(2)
    robots = TRIANGLE.copy()
    worst = INF
    for k in range(int(26.0 / dt)):
        x_leader = np.array([speed * k * dt, 0.0])
        field_step(STRATEGY_FORMATION, x_leader, robots, centres, radii, params, dt,
                   FieldState(rf, lf, rr, lr))
        robots = x_leader + lf[0] + TRIANGLE + rf[:, 0]
        worst = min(worst,
                    np.min(np.hypot(*(robots - centres[0]).T) - radii[0] - cfg.robot_radius))
        assert (np.hypot(*lf[1]) <= cfg.max_rate + 1e-12
                and np.hypot(*lf[2]) <= cfg.max_accel + 1e-12)
    assert worst > 0.2
    assert robots[0, 0] > 6.0  # the team got past the obstacle


# ------------------------------------------------------------------ obstacles
def test_obstacle_motion():
    t = np.array([0.0, 1.0, 2.5])
    static = Obstacle("s", (1.0, 2.0), 0.3)
    np.testing.assert_array_equal(static.positions(t), [[1.0, 2.0]] * 3)
    linear = Obstacle("l", (1.0, 2.0), 0.3, velocity=(0.5, -1.0), motion="linear")
    np.testing.assert_allclose(linear.positions(t), [[1.0, 2.0], [1.5, 1.0], [2.25, -0.5]],
                               rtol=1e-15)
    circle = Obstacle("c", (2.0, 0.0), 0.3, motion="circle", circle_center=(1.0, 0.0),
                      angular_speed=math.pi / 2)
    np.testing.assert_allclose(circle.positions(t),
                               [[2.0, 0.0], [1.0, 1.0], [1.0 - math.sqrt(0.5), -math.sqrt(0.5)]],
                               atol=1e-15)
    bigger = Obstacle("c2", (1.0, 1.0), 0.3, motion="circle", circle_center=(1.0, 0.0),
                      circle_radius=2.0, angular_speed=1.0)
    # phase from position
    np.testing.assert_allclose(bigger.positions(0.0), [1.0, 2.0], atol=1e-15)
    for obstacle in (static, linear, circle):
        vec = obstacle.positions(t)
        for k, tk in enumerate(t):
            np.testing.assert_array_equal(obstacle.positions(float(tk)), vec[k])
    centres = np.array([o.positions(1.0) for o in (static, linear)])
    np.testing.assert_allclose(centres, [[1.0, 2.0], [1.5, 1.0]])


def test_obstacles_from_list():
    obstacles = obstacles_from_list([
        {"position": [1, 2], "radius": 0.5},
        {"name": "mover", "position": [0, 0], "radius": 0.2, "motion": "linear",
         "velocity": [0.1, 0]},
    ])
    assert [o.name for o in obstacles] == ["obstacle_0", "mover"]
    assert obstacles[0] == Obstacle("obstacle_0", (1.0, 2.0), 0.5)


@pytest.mark.parametrize(
    "items, match",
    [
        ({"position": [0, 0]}, r"^obstacles: expected a list"),
        ([{"position": [0, 0]}], r"^obstacles\[0\]\.radius: missing"),
        ([{"radius": 1.0}], r"^obstacles\[0\]\.position: missing"),
        ([{"position": [0, 0], "radius": -1.0}], r"^obstacles\[0\]\.radius: must be >= 0"),
        ([{"position": [0, 0], "radius": 1.0, "colour": "red"}],
         r"^obstacles\[0\]\.colour: unknown key"),
        ([{"position": [0, 0], "radius": 1.0, "motion": "orbit"}],
         r"^obstacles\[0\]\.motion: unknown 'orbit'"),
        ([{"position": [0, 0], "radius": 1.0, "velocity": [1, 0]}],
         r"^obstacles\[0\]\.velocity: only allowed"),
        ([{"position": [0, 0], "radius": 1.0, "motion": "circle", "angular_speed": 1.0}],
         r"^obstacles\[0\]\.circle_center: missing"),
        ([{"position": [1, 0], "radius": 1.0, "motion": "circle", "circle_center": [0, 0]}],
         r"^obstacles\[0\]\.angular_speed: missing"),
        ([{"position": [0, 0], "radius": 1.0, "motion": "circle", "circle_center": [0, 0],
           "angular_speed": 1.0}],
         r"^obstacles\[0\]\.position: must differ from circle_center"),
        ([{"position": [1, 0], "radius": 1.0, "motion": "circle", "circle_center": [0, 0],
           "angular_speed": 1.0, "circle_radius": 0.0}],
         r"^obstacles\[0\]\.circle_radius: must be > 0"),
        ([{"position": [0, 0], "radius": 1.0, "circle_radius": 1.0}],
         r"^obstacles\[0\]\.circle_radius: only allowed"),
        ([{"position": [0, float("nan")], "radius": 1.0}], r"^obstacles\[0\]\.position\[1\]"),
        ([{"position": [0, 0], "radius": 1.0},
          {"name": "obstacle_0", "position": [1, 1], "radius": 1.0}],
         r"^obstacles\[1\]\.name: duplicate"),
        ([{"name": "", "position": [0, 0], "radius": 1.0}],
         r"^obstacles\[0\]\.name: expected a non-empty"),
    ],
)
def test_obstacles_refusals(items, match):
    with pytest.raises(ValueError, match=match):
        obstacles_from_list(items)


@pytest.mark.parametrize(
    "d, match",
    [
        ({"K_oa": 0.0}, r"^field\.K_oa: must be > 0"),
        ({"rho0_ca": float("inf")}, r"^field\.rho0_ca: must be finite"),
        ({"rho_min": 0.3}, r"^field\.rho_min: must be < rho0_oa and rho0_ca"),
        ({"strategy": "swarm"}, r"^field\.strategy: unknown 'swarm'"),
        ({"max_rate": -1.0}, r"^field\.max_rate: must be > 0"),
        ({"max_accel": float("nan")}, r"^field\.max_accel: must not be NaN"),
        ({"leader_margin": -0.1}, r"^field\.leader_margin: must be >= 0"),
        ({"robot_radius": "0.25"}, r"^field\.robot_radius: expected a number"),
        ({"omega": 2.0}, r"^field\.omega: unknown key"),
    ],
)
def test_field_config_refusals(d, match):
    with pytest.raises(ValueError, match=match):
        FieldConfig.from_dict(d)


def test_field_config_roundtrip():
    cfg = FieldConfig.from_dict({"strategy": "independent", "max_rate": float("inf"),
                                 "leader_margin": 0.5})
    assert cfg.strategy_code == STRATEGY_INDEPENDENT and cfg.max_rate == INF
    params = cfg.as_array()
    assert params.dtype == np.float64 and params[-1] == 0.5
