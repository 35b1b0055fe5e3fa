"""Plant model: closed forms, linearisation, energy, omniwheel map, uncertainty, integration."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from iasbrr_sim.model import (PLANE_X, PLANE_Y, PlanarParams, planar_accel, planar_bg,
                              planar_energy, preset)
from iasbrr_sim.omniwheel import Omniwheels, saturate_planar
from iasbrr_sim.plant import (Disturbance, Friction, PlantWorkspace, Uncertainty,
                              disturbance_array, disturbance_torques, true_params)


def _random_states(rng, n):
    return np.column_stack([rng.uniform(-1, 1, n), rng.uniform(-0.4, 0.4, n),
                            rng.uniform(-1, 1, n), rng.uniform(-2, 2, n)])


@pytest.mark.parametrize("name", ["kugle", "cmu"])
def test_closed_forms_equal_mass_matrix_solve(name):
    rng = np.random.default_rng(1)
    fr = Friction(b_m=0.02, b_k=0.03, b_b=0.01, c_m=0.05, c_k=0.02)
    robot = true_params(preset(name), Uncertainty(friction=fr))
    for plane in robot.planes:
        P = plane.as_array()
        for state, u in zip(_random_states(rng, 20), rng.uniform(-3, 3, 20)):
            x_dd, th_dd = planar_accel(P, state, u, 0.0, 0.0)
            b_th, g_th, b_x, g_x = planar_bg(P, state[1], state[3], state[2])
            assert_allclose([b_th * u + g_th, b_x * u + g_x], [th_dd, x_dd], rtol=1e-12,
                            atol=1e-12)


def _linearisation(P):
    b_th, _, b_x, _ = planar_bg(P, 0.0, 0.0, 0.0)
    h = 1e-6
    dg_th = (planar_bg(P, h, 0.0, 0.0)[1] - planar_bg(P, -h, 0.0, 0.0)[1]) / (2 * h)
    dg_x = (planar_bg(P, h, 0.0, 0.0)[3] - planar_bg(P, -h, 0.0, 0.0)[3]) / (2 * h)
    return b_th, b_x, dg_th, dg_x


def test_upright_linearisation_matches_research_tables():
    # The research table of docs/design.md "Robot model"; the Kugle row uses J_b = 1.2947 kg m^2
    # (J_xx, the plane of motion along y), the CMU row is the rshum19 linearisation
    # B = [.., 5.0686, -0.4913].
    kugle = preset("kugle").planes[PLANE_Y].as_array()
    b_th, b_x, dg_th, dg_x = _linearisation(kugle)
    assert b_th == pytest.approx(-4.733, abs=2e-3)
    assert b_x == pytest.approx(2.593, abs=2e-3)
    assert dg_th == pytest.approx(33.99, rel=0.01)
    assert dg_x == pytest.approx(-11.36, rel=0.01)
    cmu = preset("cmu").planes[PLANE_X].as_array()
    b_th, b_x, dg_th, dg_x = _linearisation(cmu)
    assert b_th == pytest.approx(-0.4913, abs=1e-4)
    assert b_x == pytest.approx(0.4845, abs=1e-3)
    assert dg_th == pytest.approx(24.36, rel=0.01)


def test_sign_convention_push_forward_tilts_back():
    for name in ("kugle", "cmu"):
        for plane in preset(name).planes:
            b_th, _, b_x, _ = planar_bg(plane.as_array(), 0.0, 0.0, 0.0)
            assert b_th < 0.0 < b_x
            # a body leaning toward +x falls further toward +x
            _, th_dd = planar_accel(plane.as_array(), np.array([0, 0.05, 0, 0.0]), 0.0, 0, 0)
            assert th_dd > 0.0


@pytest.mark.parametrize("gyro", [0.0, 0.8])
def test_energy_conserved_without_friction_or_input(gyro):
    robot = preset("kugle")
    params = robot.as_array()[None]
    state = np.array([[[0.0, 0.3, 0.2, -0.5], [0.1, -0.2, -0.3, 0.4]]])
    ws = PlantWorkspace(1)
    u = np.zeros((1, 2))

    def energy(s):
        return sum(planar_energy(params[0, p], s[0, p]) for p in range(2))

    e0 = energy(state)
    for _ in range(500):                 # 0.5 s, the body swings well away from upright
        ws.step(params, np.array([gyro]), state, u, 1e-3, 4)
    assert abs(state[0, 0, 1] - 0.3) > 0.05
    assert energy(state) == pytest.approx(e0, rel=1e-7)


def test_gyro_couples_the_planes_and_nothing_else_does():
    params = preset("kugle").as_array()[None]
    ws = PlantWorkspace(1)
    for gyro, coupled in ((0.0, False), (0.8, True)):
        state = np.zeros((1, 2, 4))
        state[0, PLANE_X, 3] = 0.5           # only the x-plane tilt rate is nonzero
        ws.step(params, np.array([gyro]), state, np.zeros((1, 2)), 1e-3, 2)
        assert (abs(state[0, PLANE_Y, 3]) > 1e-6) == coupled


def test_friction_dissipates():
    fr = Friction(b_m=0.05, b_k=0.05, b_b=0.05, c_m=0.05, c_k=0.05)
    robot = true_params(preset("kugle"), Uncertainty(friction=fr))
    P = robot.planes[0].as_array()
    state = np.array([[[0.0, 0.0, 0.5, 0.0], [0, 0, 0, 0]]])
    ws = PlantWorkspace(1)
    e0 = planar_energy(P, state[0, 0])
    ws.step(robot.as_array()[None], np.zeros(1), state, np.zeros((1, 2)), 1e-2, 4)
    assert planar_energy(P, state[0, 0]) < e0


def test_rk4_converges_at_fourth_order():
    params = preset("kugle").as_array()[None]
    u = np.array([[0.3, -0.2]])

    def run(n_sub):
        s = np.array([[[0.0, 0.1, 0.0, 0.0], [0.0, -0.05, 0.1, 0.0]]])
        PlantWorkspace(1).step(params, np.array([0.5]), s, u, 0.2, n_sub)
        return s

    ref = run(256)
    e1, e2 = np.abs(run(8) - ref).max(), np.abs(run(16) - ref).max()
    assert 12 < e1 / e2 < 20


def test_uncertainty_changes_only_what_it_names():
    nom = preset("kugle")
    unc = Uncertainty(body_mass=0.2, com_height=-0.1, body_inertia=0.3, ball_mass=0.1,
                      friction=Friction(b_m=0.01))
    tru = true_params(nom, unc)
    for a, b in zip(nom.planes, tru.planes):
        assert b.M_b == pytest.approx(1.2 * a.M_b)
        assert b.l == pytest.approx(0.9 * a.l)
        assert b.J_b == pytest.approx(1.3 * a.J_b)
        assert b.M_k == pytest.approx(1.1 * a.M_k)
        assert b.b_m == 0.01 and b.r_k == a.r_k and b.J_w == a.J_w


def test_disturbance_pulses():
    pulses = disturbance_array((Disturbance(robot=1, plane=PLANE_Y, target=1, start=1.0,
                                            duration=0.5, torque=2.0),))
    out = np.zeros((3, 2, 2))
    for t, expected in ((0.99, 0.0), (1.0, 2.0), (1.49, 2.0), (1.5, 0.0)):
        disturbance_torques(t, pulses, 0, out)
        assert out[1, PLANE_Y, 1] == expected
        assert np.count_nonzero(out) == (expected != 0.0)
    one = np.zeros((1, 2, 2))                    # the plant node of robot 1 alone
    disturbance_torques(1.2, pulses, 1, one)
    assert one[0, PLANE_Y, 1] == 2.0


def test_bad_planar_params_are_refused():
    good = preset("kugle").planes[0]
    with pytest.raises(ValueError, match="M_b"):
        PlanarParams(**{**good.__dict__, "M_b": -1.0})
    with pytest.raises(ValueError, match="l"):
        PlanarParams(**{**good.__dict__, "l": float("nan")})
    with pytest.raises(ValueError, match="unknown preset"):
        preset("segway")


# ---------------------------------------------------------------- omniwheels

def _drive():
    robot = preset("kugle")
    return Omniwheels.from_params(robot), robot


def test_pure_T_y_moves_the_ball_along_plus_x():
    drive, robot = _drive()
    T = drive.ball_from_planar @ np.asarray([1.0, 0.0])
    assert T[1] > 0 and abs(T[0]) < 1e-12 and abs(T[2]) < 1e-12
    # a ball spinning about +y with no slip rolls toward +x: v = omega x (r z)
    omega = np.array([0.0, 1.0, 0.0])
    v = np.cross(omega, [0.0, 0.0, robot.planes[0].r_k])
    assert v[0] > 0 and abs(v[1]) < 1e-12
    # and a positive planar u_y moves the ball toward +y
    T = drive.ball_from_planar @ np.asarray([0.0, 1.0])
    assert np.cross(T, [0.0, 0.0, 1.0])[1] > 0


def test_motor_map_inverts_and_balances_power():
    drive, _ = _drive()
    rng = np.random.default_rng(3)
    for _ in range(10):
        u = rng.normal(size=2)
        tau = drive.planar_to_motor @ np.asarray(u)
        assert_allclose(drive.W @ tau, drive.ball_from_planar @ np.asarray(u), atol=1e-12)
        omega = rng.normal(size=3)
        assert tau @ (drive.W.T @ omega) == pytest.approx(drive.W @ tau @ omega)
    assert abs((drive.planar_to_motor @ np.asarray([1.0, 0.0])).sum()) < 1e-12   # no yaw torque


def test_saturation_keeps_direction_and_limits_every_motor():
    drive, robot = _drive()
    motors = np.zeros(3)
    u = np.array([3.0, -2.0])
    scale = saturate_planar(u, drive.planar_to_motor, robot.tau_max, motors)
    assert scale < 1.0
    assert np.abs(motors).max() == pytest.approx(robot.tau_max)
    assert_allclose(u, scale * np.array([3.0, -2.0]))
    assert_allclose(motors, drive.planar_to_motor @ np.asarray(u))
    small = np.array([0.1, 0.05])
    assert saturate_planar(small, drive.planar_to_motor, robot.tau_max, motors) == 1.0
    assert_allclose(small, [0.1, 0.05])
