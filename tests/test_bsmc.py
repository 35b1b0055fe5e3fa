"""BSMC baseline law (`iasbrr_control.bsmc`), the law dispatch (`iasbrr_control.laws`) and the
scenario keys of the BSMC controllers.

Closed loops as in tests/test_ihsmc.py: one Kugle robot pinned to a stationary leader at the
origin, the kernel called once per control period, the plant advanced with
`iasbrr_sim.plant.PlantWorkspace` (RK4). Diagnostic slots of the BSMC (module docstring):
``e1 = theta``, ``S1 = z2``, ``S2 = theta_f``, ``S3 = s``, ``Gamma = b_theta``.

The lumped uncertainty of this law enters the tilt channel only: the model is
``theta'' = g_theta + b_theta u + xi`` and ``s' = theta'' - theta_f'' + c3 (theta' - theta_f')``,
so ``xi`` is the extra ``theta''`` the true plant produces at the same state and command.
"""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose, assert_array_equal

from formation_leader.graph import CommunicationGraph
from iasbrr_bringup.scenario import ScenarioError, parse_scenario, scenario_dir
from iasbrr_control.bls import BlsConfig, BlsRates, bls_layout
from iasbrr_control.bsmc import BsmcGains, bsmc_robot, lean_map
from iasbrr_control.ihsmc import DIAG_NAMES, N_DIAG, IhsmcGains, ihsmc_robot
from iasbrr_control.bundles import (LAW_MEM, M_CLOCK, Command, Graph, Law, Neighbourhood,
                                    NeighbourMemory, TeamController, TeamInputs, TeamLaw)
from iasbrr_control.laws import (CONTROLLERS, LAW_BSMC, LAW_IHSMC, LAWS, robot_controller,
                                 robot_law)
from iasbrr_control.team import team_distributed
from iasbrr_control.learners import LEARNERS, learner_setup
from iasbrr_control.orfbls import OrfblsConfig
from iasbrr_sim.model import (PLANE_X, STATE_OMEGA, STATE_THETA, STATE_V, STATE_X, planar_accel,
                              planar_bg, preset)
from iasbrr_sim.omniwheel import Omniwheels
from iasbrr_sim.plant import (TARGET_BODY, Disturbance, PlantWorkspace, disturbance_array,
                              disturbance_torques)

from _infra import PACKAGES, ROOT, SRC, random_neighbourhood, random_own_state

D = {name: k for k, name in enumerate(DIAG_NAMES)}
DT = 1e-3
ROBOT = preset("kugle")
P_NOM = ROBOT.as_array()                                      # (2, N_PARAM), frictionless
P2M = Omniwheels.from_params(ROBOT).planar_to_motor
NO_LIMIT = 1e9
GAINS = BsmcGains()
ORF = OrfblsConfig()
BLS = BlsConfig()
FAST_BLS = BlsConfig(learning_rates=BlsRates(*(1e3,) * 6))

NO_W = np.empty(0)
NO_STATE = np.empty((0, 2, 4))
NO_ACC = np.empty((0, 2))
NO_OFF = np.empty((0, 3, 2))


def _setup(learner="none", bls=BLS, seed=0, robot=0):
    return learner_setup(learner, ORF, bls, seed, robot)


def _bsmc_call(own, *, gains=GAINS, offset=None, nb_w=NO_W, nb_state=NO_STATE,
               nb_accel=NO_ACC, nb_offset=NO_OFF, pin=1.0, leader=None, ls=None, ly=None,
               mem=None, tau_max=NO_LIMIT, dt=DT):
    """One `bsmc_robot` call; returns ``(u, motors, diag)`` (ls.p, ly, mem updated in place)."""
    ls = _setup() if ls is None else ls
    ly = np.zeros(2) if ly is None else ly
    mem = np.zeros((2, 2)) if mem is None else mem
    out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
    nbh = Neighbourhood(pin, np.zeros((3, 2)) if leader is None else leader, nb_w, nb_state,
                        nb_accel, nb_offset)
    bsmc_robot(_law(gains, tau_max, dt, mem), ls._replace(y=ly), np.asarray(own, float),
               np.zeros((3, 2)) if offset is None else offset, nbh, out)
    return out


def _law(gains, tau_max, dt, mem, code=LAW_BSMC):
    return Law(code, gains.as_array() if hasattr(gains, "as_array") else gains, P_NOM, P2M,
               tau_max, dt, mem)


def _pinned_loop(x0, theta0, duration, *, gains=GAINS, learner="none", bls=BLS, pulses=None,
                 tau_max=ROBOT.tau_max, dt=DT, true_params=P_NOM):
    """Single robot pinned to a stationary leader at 0, motion in plane x only.

    Returns ``(t, state, diag, motors, final)``, logged before each command is applied.
    """
    law = _law(gains, tau_max, dt, np.zeros((2, 2)))
    st = np.zeros((1, 2, 4))
    st[0, PLANE_X, STATE_X] = x0
    st[0, PLANE_X, STATE_THETA] = theta0
    zero = np.zeros((3, 2))
    ls = _setup(learner, bls)
    nbh = Neighbourhood(1.0, zero, NO_W, NO_STATE, NO_ACC, NO_OFF)
    u, motors, diag = out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
    plant, gyro = PlantWorkspace(1), np.zeros(1)
    params = np.asarray(true_params)[None]
    pulses = np.zeros((0, 6)) if pulses is None else pulses
    n = int(round(duration / dt))
    log_state, log_diag, log_motor = (np.empty((n, 2, 4)), np.empty((n, 2, N_DIAG)),
                                      np.empty((n, 3)))
    for k in range(n):
        bsmc_robot(law, ls, st[0], zero, nbh, out)
        log_state[k], log_diag[k], log_motor[k] = st[0], diag, motors
        disturbance_torques(k * dt, pulses, 0, plant.tau_ext)
        plant.step(params, gyro, st, u[None], dt, 1)
    return np.arange(n) * dt, log_state, log_diag, log_motor, st[0].copy()


def _h(P, theta, v):
    """Sustained-lean ball acceleration from the closed forms of eq. (1) (omega = 0)."""
    b_th, g_th, b_x, g_x = planar_bg(P, theta, 0.0, v)
    return g_x - b_x / b_th * g_th


def _theta_d(gains, P, v, acc, e3, e4, s_ii):
    """The lean reference written from the module docstring."""
    z2 = e4 + gains.c1 * e3
    a_req = (acc - gains.c1 * e4 - gains.c2 * z2 - e3) / s_ii
    h0, kappa = lean_map(P, v)
    return gains.tilt_max * np.tanh((a_req - h0) / (kappa * gains.tilt_max))


FRICTION = dict(b_m=0.005, b_k=0.01, b_b=0.005, c_m=0.02, c_k=0.01)


# --------------------------------------------------------------------------- lean map

@pytest.mark.parametrize("preset_name", ["kugle", "cmu"])
@pytest.mark.parametrize("friction", [False, True], ids=["frictionless", "friction"])
def test_lean_map_is_the_linearised_sustained_acceleration(preset_name, friction):
    robot = preset(preset_name)
    for plane in robot.planes:
        if friction:
            plane = dataclasses.replace(plane, **FRICTION)
        P = plane.as_array()
        for v in (0.0, 0.3, -1.2):
            h0, kappa = lean_map(P, v)
            assert h0 == pytest.approx(_h(P, 0.0, v), rel=1e-12, abs=1e-15)
            step = 1e-5
            fd = (_h(P, step, v) - _h(P, -step, v)) / (2 * step)
            assert kappa == pytest.approx(fd, rel=1e-5)
            assert kappa > 0                  # a forward lean accelerates the ball forward
            # linear near upright: h(theta) = h0 + kappa theta + O(theta^2)
            for th in (-0.01, 0.01):
                assert _h(P, th, v) == pytest.approx(h0 + kappa * th, rel=1e-3, abs=1e-6)
        # at rest the sustained acceleration of the upright robot is 0, friction or not
        assert lean_map(P, 0.0)[0] == 0.0
        if not friction:   # without friction g_x, g_theta vanish upright at any speed
            assert all(lean_map(P, v)[0] == 0.0 for v in (0.3, -1.2))
        else:              # friction at the ball/motor makes h0 oppose the motion
            assert lean_map(P, 0.3)[0] < 0 < lean_map(P, -1.2)[0]


@pytest.mark.parametrize("theta,v", [(0.03, 0.0), (-0.08, 0.5), (0.1, -1.0)])
def test_sustained_lean_gives_ball_acceleration_h(theta, v):
    """Holding the lean (theta'' = 0, theta' = 0) with the mass-matrix model: x'' = h."""
    for P in (P_NOM[0], dataclasses.replace(ROBOT.planes[1], **FRICTION).as_array()):
        b_th, g_th, _, _ = planar_bg(P, theta, 0.0, v)
        u_hold = -g_th / b_th
        x_dd, th_dd = planar_accel(P, np.array([0.0, theta, v, 0.0]), u_hold, 0.0, 0.0)
        assert th_dd == pytest.approx(0.0, abs=1e-12)
        assert x_dd == pytest.approx(_h(P, theta, v), rel=1e-10)
        h0, kappa = lean_map(P, v)
        assert x_dd == pytest.approx(h0 + kappa * theta, rel=0.01)   # |theta| <= tilt_max


# --------------------------------------------------------------------------- closed loop

@pytest.mark.parametrize("x0", [0.5, -1.0, 2.0])
def test_converges_on_kugle_with_motor_limit(x0):
    # Initial lean 0.05 rad away from the leader: the first transient runs into the per-motor
    # limit (measured peak = tau_max for all three starts), the rest is unsaturated.
    t, state, diag, motors, final = _pinned_loop(x0, 0.05 * np.sign(x0), 30.0)
    assert abs(final[PLANE_X, STATE_X]) < 0.02
    assert abs(final[PLANE_X, STATE_THETA]) < 1e-3
    assert abs(final[PLANE_X, STATE_V]) < 1e-3
    assert np.max(np.abs(motors)) <= ROBOT.tau_max * (1 + 1e-12)
    assert np.max(np.abs(motors)) > 0.99 * ROBOT.tau_max
    assert np.max(np.abs(diag[:, PLANE_X, D["S2"]])) <= GAINS.tilt_max
    assert np.max(np.abs(state[:, PLANE_X, STATE_THETA])) < 1.2 * GAINS.tilt_max
    # Measured 2 % settling: 4.4-5.5 s (the formation loop's c1 = 0.5, c2 = 1 /s).
    outside = np.flatnonzero(np.abs(state[:, PLANE_X, STATE_X]) > 0.02 * abs(x0))
    assert t[outside[-1]] < 10.0
    # plane y stays at rest
    assert np.all(state[:, 1] == 0.0)


def test_reaching_law_holds_on_exact_nominal_plant():
    """True plant = nominal, no friction, no limit, no estimator: the logged s follows
    s' = -z3 - k4 s - k5 tanh(s / w), z3 = theta - theta_f, up to O(dt)."""
    g = GAINS
    worst = {}
    for dt in (1e-3, 5e-4):
        t, state, diag, motors, _ = _pinned_loop(0.1, 0.01, 1.5, dt=dt, tau_max=NO_LIMIT)
        s = diag[:, PLANE_X, D["S3"]]
        z3 = diag[:, PLANE_X, D["e1"]] - diag[:, PLANE_X, D["S2"]]
        assert_array_equal(diag[:, PLANE_X, D["e1"]], state[:, PLANE_X, STATE_THETA])
        assert abs(s[0]) > 2 * g.sgn_width                      # starts outside the layer
        assert abs(s[-1]) < 1e-3 * abs(s[0])
        fd = np.diff(s) / dt
        law = -z3[:-1] - g.k4 * s[:-1] - g.k5 * np.tanh(s[:-1] / g.sgn_width)
        err = np.abs(fd - law)
        # measured: 0.038 /s against |law| up to 7.1 /s at dt = 1 ms
        assert np.max(err) < 0.01 * np.max(np.abs(law))
        worst[dt] = np.max(err)
    assert 1.6 < worst[1e-3] / worst[5e-4] < 2.5               # first order in dt


# --------------------------------------------------------------------------- one-step algebra

def _random_bls(learner, rng, bls=BLS):
    ls = _setup(learner, bls)
    W_o = bls_layout(bls)["W_o"]
    ls.p[:, W_o] = rng.uniform(-1, 1, (2, W_o.stop - W_o.start))
    return ls


@pytest.mark.parametrize("learner", ["bls", "orbls"])
@pytest.mark.parametrize("seed", range(3))
def test_one_step_algebra_and_exact_reaching_law(seed, learner):
    """Errors, z2, lean reference, filter step, s, u = u_eq + u_sw + u_xi, Gamma = b_theta,
    and with this u the nominal model gives s' = -z3 - k4 s - k5 tanh(s/w) - xi_hat exactly
    (two weighted in-neighbours, moving leader and offsets, a running filter, xi_hat != 0)."""
    rng = np.random.default_rng(seed)
    g = BsmcGains(c1=0.7, c2=1.3, c3=12.0, k4=9.0, k5=4.0, sgn_width=0.05, tilt_max=0.15,
                  filter_omega=8.0)
    own, offset, nb_w, pin, nb_state, nb_accel, nb_offset, leader = random_neighbourhood(rng)
    s_ii = pin + nb_w.sum()
    ls = _random_bls(learner, rng)
    ly = rng.uniform(-0.5, 0.5, 2)
    mem0 = np.column_stack([rng.uniform(-0.05, 0.05, 2), rng.uniform(-0.1, 0.1, 2)])
    mem = mem0.copy()
    u, motors, diag = _bsmc_call(own, gains=g, offset=offset, nb_w=nb_w, nb_state=nb_state,
                                 nb_accel=nb_accel, nb_offset=nb_offset, pin=pin, leader=leader,
                                 ls=ls, ly=ly, mem=mem)
    assert_allclose(motors, P2M @ u, rtol=1e-12)
    for p in range(2):
        d = diag[p]
        x, v = own[p, STATE_X] - offset[0, p], own[p, STATE_V] - offset[1, p]
        e3 = pin * (x - leader[0, p]) + sum(
            w * (x - nb_state[j, p, STATE_X] + nb_offset[j, 0, p]) for j, w in enumerate(nb_w))
        e4 = pin * (v - leader[1, p]) + sum(
            w * (v - nb_state[j, p, STATE_V] + nb_offset[j, 1, p]) for j, w in enumerate(nb_w))
        acc = pin * (leader[2, p] + offset[2, p]) + sum(
            w * (nb_accel[j, p] + offset[2, p] - nb_offset[j, 2, p]) for j, w in enumerate(nb_w))
        theta, omega = own[p, STATE_THETA], own[p, STATE_OMEGA]
        assert_allclose(d[[D["e1"], D["e2"], D["e3"], D["e4"]]], [theta, omega, e3, e4],
                        rtol=1e-12, atol=1e-15)
        assert d[D["S1"]] == pytest.approx(e4 + g.c1 * e3, rel=1e-12)
        th_f, th_f_dot = mem0[p]
        assert d[D["S2"]] == th_f
        s = (omega - th_f_dot) + g.c3 * (theta - th_f)
        assert d[D["S3"]] == pytest.approx(s, rel=1e-12)
        b_th, g_th, _, _ = planar_bg(P_NOM[p], theta, omega, own[p, STATE_V])
        assert d[D["Gamma"]] == pytest.approx(b_th, rel=1e-12)
        assert abs(d[D["u_xi"]]) > 1e-3
        assert d[D["u_xi"]] == pytest.approx(-d[D["xi_hat"]] / b_th, rel=1e-12)
        assert d[D["xi_hat"]] == ly[p]                          # the estimator's stored output
        assert d[D["u"]] == u[p]
        assert u[p] == pytest.approx(d[D["u_eq"]] + d[D["u_sw"]] + d[D["u_xi"]], rel=1e-12,
                                     abs=1e-14)
        assert d[D["u_sw"]] == pytest.approx(
            -(g.k4 * s + g.k5 * np.tanh(s / g.sgn_width)) / b_th, rel=1e-12)
        # lean reference and the semi-implicit Euler step of the critically damped filter
        th_d = _theta_d(g, P_NOM[p], own[p, STATE_V], acc, e3, e4, s_ii)
        wf = g.filter_omega
        th_f_ddot = wf * wf * (th_d - th_f) - 2 * wf * th_f_dot
        assert mem[p, 1] == pytest.approx(th_f_dot + DT * th_f_ddot, rel=1e-12)
        assert mem[p, 0] == pytest.approx(th_f + DT * mem[p, 1], rel=1e-12)
        # s' under the nominal model with this command
        th_dd = b_th * u[p] + g_th
        s_dot = th_dd - th_f_ddot + g.c3 * (omega - th_f_dot)
        z3 = theta - th_f
        expected = -z3 - g.k4 * s - g.k5 * np.tanh(s / g.sgn_width) - d[D["xi_hat"]]
        assert s_dot == pytest.approx(expected, rel=1e-9, abs=1e-10)


def test_backstepping_virtual_law_makes_V1_decrease():
    """If the ball had exactly the requested acceleration (v' = a_req, in the linear range of
    the lean limit), V1 = (z1^2 + z2^2)/2 obeys V1' = -c1 z1^2 - c2 z2^2: checked through the
    reference lean and the lean map, theta_d = (a_req - h0) / kappa."""
    g = GAINS
    rng = np.random.default_rng(5)
    for _ in range(10):
        e3, e4 = rng.uniform(-0.02, 0.02, 2)
        own = np.zeros((2, 4))
        own[:, STATE_X], own[:, STATE_V] = e3, e4
        mem = np.zeros((2, 2))
        _bsmc_call(own, mem=mem)
        th_d = mem[0, 1] / (DT * g.filter_omega ** 2)          # first filter step from rest
        h0, kappa = lean_map(P_NOM[0], e4)
        a_req = h0 + kappa * g.tilt_max * np.arctanh(th_d / g.tilt_max)   # invert the limit
        assert th_d == pytest.approx((a_req - h0) / kappa, rel=0.01)      # nearly linear here
        z1, z2 = e3, e4 + g.c1 * e3
        v1_dot = z1 * e4 + z2 * (a_req + g.c1 * e4)            # e4' = v' (pinned, leader at 0)
        assert v1_dot == pytest.approx(-g.c1 * z1 ** 2 - g.c2 * z2 ** 2, rel=1e-9, abs=1e-15)


def test_diag_u_is_the_saturated_command_when_the_limit_binds():
    own = np.zeros((2, 4))
    own[:, STATE_THETA] = [0.08, -0.06]                         # big lean error: |s| ~ 1
    mem = np.zeros((2, 2))
    u, motors, diag = _bsmc_call(own, tau_max=ROBOT.tau_max, mem=mem)
    parts = diag[:, D["u_eq"]] + diag[:, D["u_sw"]] + diag[:, D["u_xi"]]
    assert np.max(np.abs(motors)) == pytest.approx(ROBOT.tau_max, rel=1e-12)
    scale = u / parts
    assert 0 < scale[0] < 1 and scale[0] == pytest.approx(scale[1], rel=1e-12)
    assert_allclose(diag[:, D["u"]], u, rtol=0, atol=0)
    u_free, _, _ = _bsmc_call(own, tau_max=NO_LIMIT)
    assert_allclose(u_free, parts, rtol=1e-12)


# --------------------------------------------------------------------------- command filter

def _held_state_filter(own, steps, dt, gains=GAINS):
    """Call the kernel ``steps`` times on a frozen state (constant theta_d): theta_f(k dt)."""
    mem = np.zeros((2, 2))
    th_f = np.empty((steps, 2))
    for k in range(steps):
        _, _, diag = _bsmc_call(own, gains=gains, mem=mem, dt=dt)
        th_f[k] = diag[:, D["S2"]]
    return th_f, mem


def test_command_filter_step_response_is_critically_damped():
    own = np.zeros((2, 4))
    own[:, STATE_X] = [0.01, -0.02]
    own[:, STATE_V] = [0.005, 0.0]
    w = GAINS.filter_omega
    th_d = np.array([_theta_d(GAINS, P_NOM[p], own[p, STATE_V], 0.0, own[p, STATE_X],
                              own[p, STATE_V], 1.0) for p in range(2)])
    assert np.all(np.abs(th_d) > 1e-3) and th_d[0] * th_d[1] < 0
    worst = {}
    for dt in (1e-3, 5e-4):
        n = int(round(1.0 / dt))
        th_f, _ = _held_state_filter(own, n, dt)
        t = np.arange(n) * dt
        exact = th_d[None] * (1 - (1 + w * t[:, None]) * np.exp(-w * t[:, None]))
        err = np.max(np.abs(th_f - exact) / np.abs(th_d))
        # semi-implicit Euler, first order: measured 0.31 w dt relative to theta_d
        assert err < 0.5 * w * dt
        worst[dt] = err
        # monotone approach, never beyond theta_d
        assert np.all(np.diff(th_f / th_d, axis=0) >= -1e-15)
        assert np.all(th_f / th_d <= 1.0 + 1e-12)
    assert 1.6 < worst[1e-3] / worst[5e-4] < 2.5


@pytest.mark.parametrize("tilt_max", [0.1, 0.04])
def test_lean_reference_never_exceeds_tilt_max(tilt_max):
    gains = dataclasses.replace(GAINS, tilt_max=tilt_max)
    for big in (1e2, 1e4, 1e8):
        own = np.zeros((2, 4))
        own[:, STATE_X] = [big, -big]
        own[:, STATE_V] = [big, -0.5 * big]
        mem = np.zeros((2, 2))
        u, _, diag = _bsmc_call(own, gains=gains, mem=mem, tau_max=ROBOT.tau_max)
        th_d = mem[:, 1] / (DT * gains.filter_omega ** 2)
        assert np.all(np.abs(th_d) <= tilt_max)
        assert th_d[0] == pytest.approx(-tilt_max, rel=1e-12)  # errors forward: lean back
        assert th_d[1] == pytest.approx(tilt_max, rel=1e-12)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(diag))
    th_f, _ = _held_state_filter(own, 3000, DT, gains)
    assert np.max(np.abs(th_f)) <= tilt_max
    assert_allclose(np.abs(th_f[-1]), tilt_max, rtol=1e-6)


def test_lean_limited_in_closed_loop_from_far_away():
    # 20 m from the leader: the formation loop asks for far more than tilt_max for seconds.
    t, state, diag, motors, final = _pinned_loop(-20.0, 0.0, 12.0)
    th_f = diag[:, PLANE_X, D["S2"]]
    assert np.max(np.abs(th_f)) <= GAINS.tilt_max
    assert np.max(np.abs(th_f)) > 0.999 * GAINS.tilt_max           # the limit is reached
    assert np.max(np.abs(state[:, PLANE_X, STATE_THETA])) < 1.05 * GAINS.tilt_max
    assert np.max(np.abs(motors)) <= ROBOT.tau_max * (1 + 1e-12)
    assert final[PLANE_X, STATE_X] > -20.0 + 5.0                   # well on its way


# --------------------------------------------------------------------------- learning

def test_estimators_learn_a_constant_body_torque():
    """A constant 0.5 N m body torque: xi is the extra theta'' it causes (the model of this law
    is theta'' = g_theta + b_theta u + xi); BLS and ORBLS with rates 1e3 learn it and |s|
    collapses. With the default rates (0.05) the estimate barely moves in 10 s."""
    torque = 0.5
    pulses = disturbance_array((Disturbance(robot=0, plane=PLANE_X, target=TARGET_BODY,
                                            start=0.0, duration=1e6, torque=torque),))
    P = P_NOM[PLANE_X]

    def xi_at(state):
        # theta'' is affine in the body torque: the difference does not depend on u
        return (planar_accel(P, state, 0.3, 0.0, torque)[1]
                - planar_accel(P, state, 0.3, 0.0, 0.0)[1])

    xi_true = xi_at(np.zeros(4))
    assert xi_true > 0.2
    g = GAINS
    runs = {}
    for label, learner, cfg in (("off", "none", BLS), ("bls", "bls", FAST_BLS),
                                ("orbls", "orbls", FAST_BLS), ("paper", "bls", BLS)):
        t, _, diag, _, final = _pinned_loop(0.0, 0.0, 10.0, learner=learner, bls=cfg,
                                            pulses=pulses)
        last = t > 8.0
        runs[label] = (np.mean(np.abs(diag[last, PLANE_X, D["S3"]])),
                       diag[-1, PLANE_X, D["xi_hat"]], final)
    s_off, xi_off, _ = runs["off"]
    assert xi_off == 0.0
    # Without an estimate: s' = -z3 - k4 s - k5 tanh(s/w) + xi, z3' = s - c3 z3 settle at
    # s = xi / (1/c3 + k4 + k5/w).
    assert s_off == pytest.approx(xi_true / (1 / g.c3 + g.k4 + g.k5 / g.sgn_width), rel=0.02)
    for label in ("bls", "orbls"):
        s_l, xi_l, final = runs[label]
        assert xi_l == pytest.approx(xi_at(final[PLANE_X]), rel=1e-3)      # measured 6e-5
        assert xi_l == pytest.approx(xi_true, rel=1e-3)           # the lean changes xi a bit
        assert s_l < 1e-3 * s_off                                 # measured ~1e-7
    assert 0 < runs["paper"][1] < 0.05 * xi_true                  # 0.0036 at 10 s
    # Every run settles at the lean that balances the torque (theta'' = x'' = 0: u = 0,
    # M_b g l sin(theta) = -torque) and, with z3 -> 0, at the position the formation loop
    # needs to ask for that lean (no integral action on e3):
    # theta_f = tilt_max tanh(a_req / (kappa tilt_max)), a_req = -(1 + c1 c2) e3.
    plane = ROBOT.planes[PLANE_X]
    theta_eq = -np.arcsin(torque / (plane.M_b * plane.g * plane.l))
    _, kappa = lean_map(P, 0.0)
    x_eq = -kappa * g.tilt_max * np.arctanh(theta_eq / g.tilt_max) / (1 + g.c1 * g.c2)
    for label in ("off", "bls", "orbls"):
        final = runs[label][2]
        assert final[PLANE_X, STATE_THETA] == pytest.approx(theta_eq, rel=1e-4)
    for label in ("bls", "orbls"):
        assert runs[label][2][PLANE_X, STATE_X] == pytest.approx(x_eq, rel=1e-3)


# --------------------------------------------------------------------------- laws dispatch

def _controllers(name, robot=0, seed=1):
    return robot_controller(name, IhsmcGains(), GAINS, ORF, BLS, seed, robot)


def test_controllers_table():
    assert set(CONTROLLERS) == {"orfbls_ihsmc", "ihsmc", "orbls_bsmc", "bls_bsmc", "bsmc",
                                # the variants (tests/test_variants.py)
                                "ihsmc_ff", "orfbls_ihsmc_learn", "orfbls_ihsmc_ff",
                                "orfbls_ihsmc_ff_k5", "bsmc_lean", "orbls_bsmc_learn"}
    assert LAWS == {"ihsmc": LAW_IHSMC, "bsmc": LAW_BSMC}
    for name, spec in CONTROLLERS.items():
        assert spec.law in LAWS and spec.learner in LEARNERS
        rc = _controllers(name)
        assert rc.law == LAWS[spec.law]
        assert rc.learner.code == LEARNERS[spec.learner]
        want = IhsmcGains().as_array() if spec.law == "ihsmc" else GAINS.as_array()
        assert_array_equal(rc.gains, want)
        assert rc.mem.shape == (2, LAW_MEM) and np.all(rc.mem == 0.0)
    assert CONTROLLERS["orbls_bsmc"].learner == "orbls"
    assert CONTROLLERS["bls_bsmc"].learner == "bls"
    assert CONTROLLERS["bsmc"].learner == "none"


def test_unknown_controller_name_lists_the_choices():
    with pytest.raises(ValueError, match=r"^controller\.name: .*'bls_ihsmc'") as exc:
        _controllers("bls_ihsmc")
    for name in CONTROLLERS:
        assert name in str(exc.value)


def _law_inputs(rng):
    own = random_own_state(rng, 0.3)
    return dict(own=own, own_offset=rng.uniform(-0.5, 0.5, (3, 2)), nb_w=np.array([0.6]),
                nb_state=random_own_state(rng, 0.3)[None], nb_accel=rng.uniform(-0.2, 0.2, (1, 2)),
                nb_offset=rng.uniform(-0.5, 0.5, (1, 3, 2)), pin=0.5,
                leader=rng.uniform(-0.5, 0.5, (3, 2)))


def _nbh(inp):
    return Neighbourhood(inp["pin"], inp["leader"], inp["nb_w"], inp["nb_state"], inp["nb_accel"],
                         inp["nb_offset"])


def _robot_law(rc, inp, ly, tau_max=NO_LIMIT):
    out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
    robot_law(_law(rc.gains, tau_max, DT, rc.mem, rc.law), rc.learner._replace(y=ly), inp["own"],
              inp["own_offset"], _nbh(inp), out)
    return out


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_robot_law_dispatches_to_the_law_kernel(name):
    rng = np.random.default_rng(2)
    inp = _law_inputs(rng)
    a, b = _controllers(name), _controllers(name)
    ly_a, ly_b = np.zeros(2), np.zeros(2)
    for step in range(3):                      # a few steps: estimator and filter state move
        u, motors, diag = _robot_law(a, inp, ly_a, tau_max=ROBOT.tau_max)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(motors))
        assert np.all(np.isfinite(diag))
        assert np.max(np.abs(motors)) <= ROBOT.tau_max * (1 + 1e-12)
        u2, m2, d2 = out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
        args = (_law(b.gains, ROBOT.tau_max, DT, b.mem, b.law), b.learner._replace(y=ly_b),
                inp["own"], inp["own_offset"], _nbh(inp), out)
        if CONTROLLERS[name].law == "ihsmc":
            ihsmc_robot(*args)
        else:
            bsmc_robot(*args)
        assert_array_equal(u, u2)
        assert_array_equal(diag, d2)
        assert_array_equal(a.learner.p, b.learner.p)
        assert_array_equal(ly_a, ly_b)
        assert_array_equal(a.mem, b.mem)
        inp["own"] = inp["own"] + 0.01
    if CONTROLLERS[name].law == "ihsmc":
        assert np.all(a.mem == 0.0)            # IHSMC: no lean filter, no k5 schedule here
    else:
        assert np.all(a.mem[:, :M_CLOCK] != 0.0)     # the lean filter moved
        assert np.all(a.mem[:, M_CLOCK] == 0.0)      # the IHSMC's schedule clock is not used
    if CONTROLLERS[name].learner == "none":
        assert np.all(diag[:, D["xi_hat"]] == 0.0)


GRAPH = CommunicationGraph.from_edges(
    ["r0", "r1", "r2"], [("r0", "r1", 0.6), ("r1", "r2", 0.5), ("r0", "r2", 0.4)],
    {"r0": 1.0, "r1": 0.3})


def _team(name, n):
    rcs = [_controllers(name, robot=i) for i in range(n)]
    lp = np.stack([rc.learner.p for rc in rcs])
    return rcs[0], lp


def _team_call(name, meas, v_prev, offsets, leader, lp, ly, mem, first):
    n = meas.shape[0]
    rc, _ = _team(name, 1)
    law = TeamLaw(rc.law, False, rc.gains, np.repeat(P_NOM[None], n, 0),
                  np.repeat(P2M[None], n, 0), np.full(n, ROBOT.tau_max), DT, mem)
    ctrl = TeamController(law, rc.learner._replace(p=lp, y=ly), Graph(GRAPH.A, GRAPH.b, GRAPH.S),
                          NeighbourMemory(v_prev, np.zeros((n, 2))))
    out = Command(np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, 2, N_DIAG)))
    team_distributed(ctrl, TeamInputs(meas, offsets, leader), first, out)
    return out


def _team_state(rng, n):
    meas = np.array([random_own_state(rng, 0.5) for _ in range(n)])
    return meas, rng.uniform(-0.5, 0.5, (n, 3, 2)), rng.uniform(-0.5, 0.5, (3, 2))


@pytest.mark.parametrize("name", list(CONTROLLERS))
def test_team_distributed_runs_every_controller(name):
    rng = np.random.default_rng(4)
    n = GRAPH.n
    meas, offsets, leader = _team_state(rng, n)
    _, lp = _team(name, n)
    ly, mem, v_prev = np.zeros((n, 2)), np.zeros((n, 2, 2)), np.full((n, 2), np.nan)
    for step in range(3):
        u, motors, diag = _team_call(name, meas, v_prev, offsets, leader, lp, ly, mem, step == 0)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(motors))
        assert np.all(np.isfinite(diag)) and np.all(np.isfinite(lp)) and np.all(np.isfinite(ly))
        assert np.max(np.abs(motors)) <= ROBOT.tau_max * (1 + 1e-12)
        assert_array_equal(v_prev, meas[:, :, STATE_V])
        meas = meas + rng.uniform(-1e-3, 1e-3, meas.shape)


@pytest.mark.parametrize("name", ["bsmc", "bls_bsmc", "orbls_bsmc"])
def test_team_distributed_is_per_robot_robot_law(name):
    """Each robot's row equals `robot_law` with its in-neighbours gathered by hand, including
    the neighbour accelerations differenced from v_prev (0 on the first step) and the per-robot
    estimator and filter state."""
    rng = np.random.default_rng(9)
    n = GRAPH.n
    meas, offsets, leader = _team_state(rng, n)
    _, lp = _team(name, n)
    lp[:, :, bls_layout(BLS)["W_o"]] = rng.uniform(-1, 1, lp[:, :, bls_layout(BLS)["W_o"]].shape)
    ly = rng.uniform(-0.3, 0.3, (n, 2))
    mem = rng.uniform(-0.05, 0.05, (n, 2, 2))
    v_prev = np.full((n, 2), np.nan)
    lp_r, ly_r, mem_r = lp.copy(), ly.copy(), mem.copy()
    rc, _ = _team(name, 1)
    for step in range(3):
        first = step == 0
        v_prev_in = v_prev.copy()
        u, motors, diag = _team_call(name, meas, v_prev, offsets, leader, lp, ly, mem, first)
        for i in range(n):
            nbrs = np.flatnonzero(GRAPH.A[i] > 0)
            accel = (np.zeros((len(nbrs), 2)) if first
                     else (meas[nbrs][:, :, STATE_V] - v_prev_in[nbrs]) / DT)
            u_i, m_i, d_i = out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
            nbh = Neighbourhood(GRAPH.b[i], leader, GRAPH.A[i, nbrs], meas[nbrs], accel,
                                offsets[nbrs])
            robot_law(_law(rc.gains, ROBOT.tau_max, DT, mem_r[i], rc.law),
                      rc.learner._replace(p=lp_r[i], y=ly_r[i]), meas[i], offsets[i], nbh, out)
            assert_allclose(u[i], u_i, rtol=1e-14, atol=1e-15)
            assert_allclose(motors[i], m_i, rtol=1e-14, atol=1e-15)
            assert_allclose(diag[i], d_i, rtol=1e-14, atol=1e-15)
        assert_allclose(lp, lp_r, rtol=1e-14, atol=1e-15)
        assert_allclose(ly, ly_r, rtol=1e-14, atol=1e-15)
        assert_allclose(mem, mem_r, rtol=1e-14, atol=1e-15)
        if not first:                         # the differenced accelerations are exercised
            assert np.max(np.abs(meas[:, :, STATE_V] - v_prev_in)) > 0
        meas = meas.copy()
        meas[:, :, STATE_V] += rng.uniform(-1e-3, 1e-3, (n, 2))
        meas[:, :, STATE_X] += DT * meas[:, :, STATE_V]


def test_unpinned_robot_ignores_leader_even_if_nan():
    rng = np.random.default_rng(11)
    own = random_own_state(rng, 0.3)
    kwargs = dict(nb_w=np.array([0.7]), nb_state=random_own_state(rng, 0.3)[None],
                  nb_accel=rng.uniform(-0.2, 0.2, (1, 2)), nb_offset=rng.uniform(-1, 1, (1, 3, 2)),
                  offset=rng.uniform(-1, 1, (3, 2)), pin=0.0)
    u_nan, _, diag_nan = _bsmc_call(own, leader=np.full((3, 2), np.nan), **kwargs)
    u_ref, _, diag_ref = _bsmc_call(own, leader=np.zeros((3, 2)), **kwargs)
    assert np.all(np.isfinite(diag_nan))
    assert_array_equal(u_nan, u_ref)
    assert_array_equal(diag_nan, diag_ref)
    u_pin, _, _ = _bsmc_call(own, leader=np.full((3, 2), np.nan), **{**kwargs, "pin": 1.0})
    assert np.all(np.isnan(u_pin))


# --------------------------------------------------------------------------- gains

@pytest.mark.parametrize("field", ["c1", "c2", "c3", "k4", "k5", "sgn_width", "tilt_max",
                                   "filter_omega"])
@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf"), "1"])
def test_gain_validation_names_the_field(field, value):
    with pytest.raises(ValueError, match=rf"^controller\.bsmc\.{field}: "):
        BsmcGains(**{field: value})


def test_tilt_max_below_a_right_angle():
    with pytest.raises(ValueError, match=r"^controller\.bsmc\.tilt_max: "):
        BsmcGains(tilt_max=1.6)
    assert BsmcGains(tilt_max=1.5).tilt_max == 1.5


@pytest.mark.parametrize("make", [lambda: BsmcGains(k4=True), lambda: IhsmcGains(k1=True),
                                  lambda: BlsConfig(leakage=True),
                                  lambda: BlsConfig(learning_rates={"W_o": False})])
def test_a_bool_is_no_gain(make):
    with pytest.raises(ValueError):
        make()


def test_gains_array_order():
    g = BsmcGains(c1=1, c2=2, c3=3, k4=4, k5=5, sgn_width=0.06, tilt_max=0.07, filter_omega=8,
                  nb_accel="filtered", nb_accel_tau=0.02)
    assert_array_equal(g.as_array(), [1, 2, 3, 4, 5, 0.06, 0.07, 8, 1, 0.02])
    assert g.as_array().dtype == np.float64


# --------------------------------------------------------------------------- scenario keys

def _p2p() -> dict:
    return yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())


@pytest.mark.parametrize("name", ["bsmc", "bls_bsmc", "orbls_bsmc"])
def test_centralised_solve_refused_for_bsmc_laws(name):
    data = _p2p()
    data["controller"] = {"name": name, "solve": "centralised"}
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(data)
    assert str(exc.value).startswith("controller.solve")
    assert name in str(exc.value)
    data["controller"]["solve"] = "distributed"
    assert parse_scenario(data).controller.name == name
    data["controller"] = {"name": "ihsmc", "solve": "centralised"}
    assert parse_scenario(data).controller.solve == "centralised"


@pytest.mark.parametrize("section,patch,key", [
    ("bsmc", {"c1": -0.5}, "controller.bsmc.c1"),
    ("bsmc", {"tilt_max": 2.0}, "controller.bsmc.tilt_max"),
    ("bsmc", {"filter_omega": "fast"}, "controller.bsmc.filter_omega"),
    ("bsmc", {"c4": 1.0}, "controller.bsmc.c4"),
    ("bls", {"n_nodes": 0}, "controller.bls.n_nodes"),
    ("bls", {"n_groups": 2.5}, "controller.bls.n_groups"),
    ("bls", {"activation": "relu"}, "controller.bls.activation"),
    ("bls", {"leakage": -1.0}, "controller.bls.leakage"),
    ("bls", {"input_scale": [1.0, 1.0]}, "controller.bls.input_scale"),
    ("bls", {"learning_rates": {"W_o": -1.0}}, "controller.bls.learning_rates.W_o"),
    ("bls", {"learning_rates": {"alpha": 1.0}}, "controller.bls.learning_rates.alpha"),
    # YAML's true is no number (bool is an int subclass in Python)
    ("bsmc", {"k4": True}, "controller.bsmc.k4"),
    ("bls", {"leakage": True}, "controller.bls.leakage"),
    ("bls", {"learning_rates": {"W_o": True}}, "controller.bls.learning_rates.W_o"),
    ("gains", {"k5": True}, "controller.gains.k5"),
])
def test_bad_bsmc_and_bls_keys_are_named(section, patch, key):
    data = _p2p()
    data["controller"] = {"name": "orbls_bsmc", section: patch}
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(data)
    assert str(exc.value).startswith(key + ":"), str(exc.value)


def test_bsmc_and_bls_sections_are_read():
    data = _p2p()
    data["controller"] = {
        "name": "orbls_bsmc",
        "bsmc": {"c1": 0.4, "c3": 12, "tilt_max": 0.08, "filter_omega": 12.0},
        "bls": {"n_groups": 4, "n_nodes": 2, "activation": "sigmoid", "leakage": 0.01,
                "input_scale": [0.1, 0.5, 1.0, 1.0], "learning_rates": {"W_o": 2.0}},
    }
    c = parse_scenario(data).controller
    assert c.law == "bsmc" and CONTROLLERS[c.name].learner != "none"
    assert c.bsmc == BsmcGains(c1=0.4, c3=12.0, tilt_max=0.08, filter_omega=12.0)
    assert c.bls == BlsConfig(n_groups=4, n_nodes=2, activation="sigmoid", leakage=0.01,
                              input_scale=(0.1, 0.5, 1.0, 1.0),
                              learning_rates=BlsRates(W_o=2.0))
    defaults = parse_scenario(_p2p()).controller
    assert defaults.bsmc == BsmcGains() and defaults.bls == BlsConfig()


def test_bsmc_law_skips_the_ihsmc_gamma_check():
    # The graph that makes the IHSMC's Gamma vanish (test_scenario) is fine for a BSMC law.
    data = _p2p()
    data["graph"]["edges"].append(["robot_2", "robot_3"])
    with pytest.raises(ScenarioError, match=r"^controller\.gains\.k3"):
        parse_scenario(data)
    data["controller"]["name"] = "bls_bsmc"
    assert parse_scenario(data).controller.name == "bls_bsmc"


def _env():
    env = dict(os.environ)
    paths = [str(SRC / pkg) for pkg in PACKAGES]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


def test_cli_runs_bls_bsmc():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), "p2p",
                           "--controller", "bls_bsmc", "--duration", "1", "--json", "--quiet"],
                          capture_output=True, text=True, env=_env(), cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    report = json.loads(proc.stdout)
    assert report["controller"] == "bls_bsmc"
    assert report["scenario"] == "p2p" and report["steps"] == 1000
    assert report["fell"] is False
    assert 0 < report["max_abs_tilt_rad"] < 0.5
    assert all(np.isfinite(v) for v in report["metrics"].values())
