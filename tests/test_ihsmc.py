"""IHSMC kernels (`iasbrr_control.ihsmc`): closed-loop behaviour and the algebra of eqs. (24)-(31).

The closed loops here are one Kugle robot pinned to a stationary leader at the origin, the
controller kernel called once per 1 ms control period and the plant advanced with
`iasbrr_sim.plant.PlantWorkspace` (RK4), exactly the order of the reference run. The
unsaturated numbers are those of docs/design.md "IHSMC" (gain signs); the kernels additionally
scale the command to the Kugle per-motor limit (`saturate_planar`), which the tests keep unless
they say otherwise.
"""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from formation_leader.graph import CommunicationGraph, tree
from iasbrr_control.bundles import (LAW_MEM, M_CLOCK, Adaptation, Command, Estimator, Graph, Law,
                                    Neighbourhood, NeighbourMemory, TeamController, TeamInputs,
                                    TeamLaw)
from iasbrr_control.ihsmc import (DIAG_NAMES, N_DIAG, IhsmcGains, ihsmc_robot, switching_gain,
                                  ihsmc_team_centralised)
from iasbrr_control.laws import LAW_IHSMC
from iasbrr_control.learners import L_NONE, L_ORFBLS
from iasbrr_control.team import team_distributed
from iasbrr_control.orfbls import LearningRates, OrfblsConfig, init_params, rates_vector
from iasbrr_sim.model import (PLANE_X, STATE_OMEGA, STATE_THETA, STATE_V, STATE_X, planar_accel,
                              planar_bg, preset)
from iasbrr_sim.omniwheel import Omniwheels
from iasbrr_sim.plant import (TARGET_BODY, Disturbance, PlantWorkspace, disturbance_array,
                              disturbance_torques)

from _infra import random_neighbourhood, random_own_state

D = {name: k for k, name in enumerate(DIAG_NAMES)}
DT = 1e-3
ROBOT = preset("kugle")
P_NOM = ROBOT.as_array()                                      # (2, N_PARAM)
P2M = Omniwheels.from_params(ROBOT).planar_to_motor
NO_LIMIT = 1e9                                               # tau_max that never saturates
ORF = OrfblsConfig()
N_PARAMS = ORF.layout().size

# Kernel buffers for a robot without in-neighbours.
NO_W = np.empty(0)
NO_STATE = np.empty((0, 2, 4))
NO_ACC = np.empty((0, 2))
NO_OFF = np.empty((0, 3, 2))


def _gains(policy="fixed", width=0.01):
    return IhsmcGains(sign_policy=policy, sgn_width=width)


def _orf_params(cfg=ORF, seed=0):
    return np.array([init_params(cfg, np.random.default_rng([seed, p])) for p in range(2)])


def _estimator(orf_p, orf_y, learn, cfg=ORF):
    """An ORFBLs `Estimator` on the given parameters (robot form; team form for (n, 2, ...))."""
    return Estimator(L_ORFBLS if learn else L_NONE, orf_p, orf_y,
                     Adaptation(rates_vector(cfg), cfg.leakage, cfg.sigma_min), cfg.dims(),
                     np.asarray(cfg.input_scale), np.empty(4), np.empty(orf_p.shape[-1]))


def _law(gains, tau_max=NO_LIMIT, dt=DT, mem=None):
    return Law(LAW_IHSMC, gains.as_array(), P_NOM, P2M, tau_max, dt,
               np.zeros((2, LAW_MEM)) if mem is None else mem)


def _robot_call(gains, own, *, offset=None, nb_w=NO_W, nb_state=NO_STATE, nb_accel=NO_ACC,
                nb_offset=NO_OFF, pin=1.0, leader=None, learn=False, orf_p=None, orf_y=None,
                cfg=ORF, tau_max=NO_LIMIT):
    """One `ihsmc_robot` call; returns ``(u, motors, diag)`` (orf_p/orf_y updated in place)."""
    out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
    orf_p = _orf_params(cfg) if orf_p is None else orf_p
    orf_y = np.zeros(2) if orf_y is None else orf_y
    nbh = Neighbourhood(pin, np.zeros((3, 2)) if leader is None else leader, nb_w, nb_state,
                        nb_accel, nb_offset)
    ihsmc_robot(_law(gains, tau_max), _estimator(orf_p, orf_y, learn, cfg),
                np.asarray(own, float), np.zeros((3, 2)) if offset is None else offset, nbh, out)
    return out


def _pinned_loop(gains, x0, theta0, duration, *, true_params=P_NOM, pulses=None, learn=False,
                 cfg=ORF, tau_max=ROBOT.tau_max, dt=DT):
    """Single robot pinned to a stationary leader at 0; motion in plane x only.

    Returns ``(t, state, diag, motors)`` logged before each command is applied and the final
    state.
    """
    law = _law(gains, tau_max, dt)
    est = _estimator(_orf_params(cfg), np.zeros(2), learn, cfg)
    st = np.zeros((1, 2, 4))
    st[0, PLANE_X, STATE_X] = x0
    st[0, PLANE_X, STATE_THETA] = theta0
    offset = np.zeros((3, 2))
    nbh = Neighbourhood(1.0, np.zeros((3, 2)), NO_W, NO_STATE, NO_ACC, NO_OFF)
    u, motors, diag = out = Command(np.zeros(2), np.zeros(3), np.zeros((2, N_DIAG)))
    plant, gyro = PlantWorkspace(1), np.zeros(1)
    params = np.asarray(true_params)[None]
    pulses = np.zeros((0, 6)) if pulses is None else pulses
    n = int(round(duration / dt))
    log_state, log_diag, log_motor = (np.empty((n, 2, 4)), np.empty((n, 2, N_DIAG)),
                                      np.empty((n, 3)))
    for k in range(n):
        ihsmc_robot(law, est, st[0], offset, nbh, out)
        log_state[k], log_diag[k], log_motor[k] = st[0], diag, motors
        disturbance_torques(k * dt, pulses, 0, plant.tau_ext)
        plant.step(params, gyro, st, u[None], dt, 1)
    return np.arange(n) * dt, log_state, log_diag, log_motor, st[0].copy()


# --------------------------------------------------------------------------- closed loop

@pytest.mark.parametrize("x0", [0.5, -1.0, 2.0])
def test_fixed_sign_policy_converges_on_kugle(x0):
    t, state, diag, motors, final = _pinned_loop(_gains("fixed"), x0, 0.05, 30.0)
    assert abs(final[PLANE_X, STATE_X]) < 0.02
    assert abs(final[PLANE_X, STATE_THETA]) < 1e-3
    assert np.all(np.abs(state[:, PLANE_X, STATE_THETA]) < 0.3)       # never near a fall
    # Unsaturated (docs/design.md "IHSMC"): |x| < 2 % of x(0) at about 9.2 s. The Kugle motor limit
    # is active during the first transient (|u| is capped at tau_max / max|planar_to_motor|
    # ~ 2.43 N m; unsaturated it would reach 2.8-6.1 N m), yet the settling time stays within
    # a second of the unsaturated value for all three starts.
    outside = np.flatnonzero(np.abs(state[:, PLANE_X, STATE_X]) > 0.02 * abs(x0))
    assert 8.0 < t[outside[-1]] < 10.5
    assert np.max(np.abs(motors)) <= ROBOT.tau_max * (1 + 1e-12)


def test_paper_literal_switching_rule_stalls_position_loop():
    """Documents the paper's eq. (25)-(26) sign rule: tilt settles, position never does.

    Unsaturated it parks at x ~ 1.24 m with S3 stuck (docs/design.md "IHSMC"; the state sits where
    either direction of motion increases |S3|). With the Kugle motor limit the kernel applies,
    it is worse: the command sits on the limit and the robot drifts away (x ~ 3.7 m at 30 s).
    Either way |x| stays well above 0.3 m; if this test starts failing, the switching rule was
    changed and the finding of docs/design.md needs revisiting.
    """
    t, state, diag, _, final = _pinned_loop(_gains("switching"), 0.5, 0.05, 30.0)
    last = t > 25.0
    assert np.max(np.abs(state[last, PLANE_X, STATE_THETA])) < 0.01
    assert abs(final[PLANE_X, STATE_THETA]) < 1e-3
    assert np.min(np.abs(state[last, PLANE_X, STATE_X])) > 0.3
    # ... unlike the fixed-sign policy, S3 never reaches the boundary layer.
    assert np.min(np.abs(diag[last, PLANE_X, D["S3"]])) > 10 * 0.01

    # The unsaturated number.
    _, state_u, _, _, final_u = _pinned_loop(_gains("switching"), 0.5, 0.05, 30.0,
                                             tau_max=NO_LIMIT)
    assert abs(final_u[PLANE_X, STATE_THETA]) < 1e-3
    assert final_u[PLANE_X, STATE_X] == pytest.approx(1.24, abs=0.05)


def test_reaching_law_holds_on_exact_nominal_plant():
    # Small errors, no friction, true == nominal, no motor limit: the logged S3 sequence must
    # follow S3' = -k4 S3 - k5 tanh(S3 / width) (eq. 30 with xi = xi_hat = 0).
    # The limit has to be lifted: outside the boundary layer |u_sw| >= k5 tanh(5) / |Gamma|
    # ~ 5.5 / 2.5 ~ 2.2 N m however small the errors, close to the Kugle planar limit
    # (2.43 N m), so even this start saturates the real drive for the first ~0.1 s.
    gains = _gains("fixed", width=0.01)
    worst = {}
    for dt in (1e-3, 5e-4):
        t, state, diag, motors, _ = _pinned_loop(gains, 0.1, 0.01, 1.5, dt=dt,
                                                 tau_max=NO_LIMIT)
        assert np.max(np.abs(state[:, PLANE_X, STATE_THETA])) < 0.05
        s3 = diag[:, PLANE_X, D["S3"]]
        assert abs(s3[0]) > 5 * gains.sgn_width              # starts outside the boundary layer
        assert abs(s3[-1]) < 1e-3 * abs(s3[0])
        fd = np.diff(s3) / dt
        law = -gains.k4 * s3[:-1] - gains.k5 * np.tanh(s3[:-1] / gains.sgn_width)
        # u is held over the period, so the forward difference is the period average of S3':
        # exact up to O(dt) terms from the state moving within the period, not from the stiff
        # tanh (rate k5 / width = 550 / s would give errors of order 1 at dt = 1 ms).
        # Measured: max error 0.011 /s against |law| up to 6 /s at dt = 1 ms. Near S3 = 0 the
        # error does not shrink with the law (it is dt/2 times S3'' of the sliding motion, u held),
        # so the bound is absolute, plus the first-order check below.
        err = np.abs(fd - law)
        assert np.max(err) < 0.005 * np.max(np.abs(law))
        worst[dt] = np.max(err)
    assert 1.6 < worst[1e-3] / worst[5e-4] < 2.5               # first order in dt


# --------------------------------------------------------------------------- one-step algebra

def _bounded(e, bound):
    """The bounded error and its slope, written out independently of `ihsmc._bounded`."""
    if bound == 0.0:
        return e, 1.0
    return bound * np.tanh(e / bound), 1.0 / np.cosh(e / bound) ** 2


# Ours: bounded errors in the surfaces and the switching-gain schedule, bounds small enough that
# the random errors reach the tanh's curved part.
BOUNDED = {"e3_bound": 0.05, "e4_bound": 0.04, "k5_initial": 8.0, "k5_decay": 1.5}


@pytest.mark.parametrize("options", [{}, BOUNDED], ids=["paper", "bounded"])
@pytest.mark.parametrize("seed", range(4))
def test_command_decomposition_gamma_and_exact_reaching_law(seed, options):
    """u = u_eq + u_sw + u_xi, Gamma = k3 s_ii b_x + b_theta, and with this u the nominal model
    gives S3' = -k4 S3 - k5 tanh(S3/w) - xi_hat exactly (two weighted in-neighbours, moving
    leader and offsets, non-zero xi_hat). With bounded errors S3 holds the bounded errors, their
    slopes enter Gamma and S3', and k5 at t = 0 is k5_initial."""
    rng = np.random.default_rng(seed)
    gains = IhsmcGains(sgn_width=0.05, **options)
    g = gains
    own, offset, nb_w, pin, nb_state, nb_accel, nb_offset, leader = random_neighbourhood(rng)
    s_ii = pin + nb_w.sum()
    orf_p = _orf_params(seed=seed)
    orf_p[:, ORF.layout().W_o] = rng.uniform(-1, 1, (2, ORF.layout().W_o.stop
                                                     - ORF.layout().W_o.start))
    u, motors, diag = _robot_call(gains, own, offset=offset, nb_w=nb_w, nb_state=nb_state,
                                  nb_accel=nb_accel, nb_offset=nb_offset, pin=pin,
                                  leader=leader, learn=True, orf_p=orf_p, tau_max=NO_LIMIT)
    assert_allclose(motors, P2M @ u, rtol=1e-12)
    for p in range(2):
        d = diag[p]
        assert abs(d[D["u_xi"]]) > 1e-4                      # the learning term is exercised
        assert d[D["u"]] == u[p]
        assert d[D["u"]] == pytest.approx(d[D["u_eq"]] + d[D["u_sw"]] + d[D["u_xi"]],
                                          rel=1e-12, abs=1e-14)
        b_th, g_th, b_x, g_x = planar_bg(P_NOM[p], own[p, STATE_THETA], own[p, STATE_OMEGA],
                                         own[p, STATE_V])
        # Errors (18)-(21), built by hand.
        x, v = own[p, STATE_X] - offset[0, p], own[p, STATE_V] - offset[1, p]
        e3 = pin * (x - leader[0, p]) + sum(
            w * (x - nb_state[j, p, STATE_X] + nb_offset[j, 0, p]) for j, w in enumerate(nb_w))
        e4 = pin * (v - leader[1, p]) + sum(
            w * (v - nb_state[j, p, STATE_V] + nb_offset[j, 1, p]) for j, w in enumerate(nb_w))
        assert_allclose(d[[D["e1"], D["e2"], D["e3"], D["e4"]]],
                        [own[p, STATE_THETA], own[p, STATE_OMEGA], e3, e4], rtol=1e-12,
                        atol=1e-15)
        e3b, d3 = _bounded(e3, g.e3_bound)
        e4b, d4 = _bounded(e4, g.e4_bound)
        if options:
            assert d3 < 0.99 and d4 < 0.99                  # the bounds bite
        assert d[D["Gamma"]] == pytest.approx(g.k3 * d4 * s_ii * b_x + b_th, rel=1e-12)
        assert d[D["u_xi"]] == pytest.approx(-d[D["xi_hat"]] / d[D["Gamma"]], rel=1e-12)
        s3 = g.k3 * e4b + g.k2 * e3b + g.k1 * own[p, STATE_THETA] + own[p, STATE_OMEGA]
        assert d[D["S3"]] == pytest.approx(s3, rel=1e-12)
        # S3' under the nominal model with this command (neighbour accelerations as given).
        th_dd = b_th * u[p] + g_th
        v_dd = b_x * u[p] + g_x
        e4_dot = s_ii * (v_dd - offset[2, p]) - pin * leader[2, p] - sum(
            w * (nb_accel[j, p] - nb_offset[j, 2, p]) for j, w in enumerate(nb_w))
        s3_dot = g.k3 * d4 * e4_dot + g.k2 * d3 * e4 + g.k1 * own[p, STATE_OMEGA] + th_dd
        k5 = g.k5_initial if g.k5_initial else g.k5
        expected = -g.k4 * s3 - k5 * np.tanh(s3 / g.sgn_width) - d[D["xi_hat"]]
        assert s3_dot == pytest.approx(expected, rel=1e-9, abs=1e-10)


def test_k5_schedule_decays_from_k5_initial_and_its_clock_runs_only_when_on():
    dt = 1e-3
    on = IhsmcGains(k5=0.01, k5_initial=5.0, k5_decay=0.5).as_array()
    mem = np.zeros(LAW_MEM)
    seen = [switching_gain(on, mem, dt) for _ in range(2000)]
    t = np.arange(2000) * dt
    assert_allclose(seen, 0.01 + (5.0 - 0.01) * np.exp(-t / 0.5), rtol=1e-12)
    assert mem[M_CLOCK] == pytest.approx(2000 * dt)
    off = IhsmcGains(k5=0.01).as_array()
    mem = np.zeros(LAW_MEM)
    assert [switching_gain(off, mem, dt) for _ in range(3)] == [0.01] * 3
    assert np.all(mem == 0.0)


@pytest.mark.parametrize("e3", [0.3, 3.0, 30.0, -300.0])
def test_bounded_surface_caps_the_position_share_of_s3(e3):
    # S3 - S1 = k2 e3b + k3 e4b is at most k2 e3_bound + k3 e4_bound however far the robot is:
    # on S3 = 0 the lean the surface asks for is bounded.
    gains = IhsmcGains(e3_bound=0.3, e4_bound=0.15)
    own = np.zeros((2, 4))
    own[:, STATE_X] = e3
    own[:, STATE_V] = 10.0 * e3
    diag = _robot_call(gains, own).diag
    share = diag[:, D["S3"]] - diag[:, D["S1"]]
    bound = gains.k2 * 0.3 + gains.k3 * 0.15
    assert np.all(np.abs(share) <= bound * (1 + 1e-12))
    assert np.all(np.abs(share) > 0.2 * bound)
    paper = _robot_call(IhsmcGains(), own).diag
    assert_allclose(paper[:, D["S3"]] - paper[:, D["S1"]], gains.k2 * e3 + gains.k3 * 10 * e3)


@pytest.mark.parametrize("bad", [{"e3_bound": -0.1}, {"e4_bound": float("nan")},
                                 {"k5_initial": -1.0}, {"k5_decay": 0.0}])
def test_bounds_and_schedule_refuse_bad_values(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        IhsmcGains(**bad)


def test_diag_u_is_the_saturated_command_when_the_limit_binds():
    # Large errors: the sum of the parts exceeds the motor limit; u (and diag u) is scaled down
    # uniformly, the parts are logged unscaled.
    own = np.zeros((2, 4))
    own[:, STATE_X] = [3.0, -2.0]
    u, motors, diag = _robot_call(_gains(), own, tau_max=ROBOT.tau_max)
    parts = diag[:, D["u_eq"]] + diag[:, D["u_sw"]] + diag[:, D["u_xi"]]
    assert np.max(np.abs(motors)) == pytest.approx(ROBOT.tau_max, rel=1e-12)
    scale = u / parts
    assert 0 < scale[0] < 1 and scale[0] == pytest.approx(scale[1], rel=1e-12)
    assert_allclose(diag[:, D["u"]], u, rtol=0, atol=0)


def _team_arrays(n):
    p_nom = np.repeat(P_NOM[None], n, axis=0)
    p2m = np.repeat(P2M[None], n, axis=0)
    return p_nom, p2m


def _team(gains, n, graph, centralised, v_prev):
    p_nom, p2m = _team_arrays(n)
    law = TeamLaw(LAW_IHSMC, centralised, gains.as_array(), p_nom, p2m, np.full(n, NO_LIMIT), DT,
                  np.zeros((n, 2, LAW_MEM)))
    est = _estimator(np.repeat(_orf_params()[None], n, axis=0), np.zeros((n, 2)), False)
    est = est._replace(conditioning=np.ones(4))
    return TeamController(law, est, graph, NeighbourMemory(v_prev, np.zeros((n, 2))))


def _team_out(n):
    return Command(np.zeros((n, 2)), np.zeros((n, 3)), np.zeros((n, 2, N_DIAG)))


def _run_centralised(gains, meas, offsets, S, leader):
    n = meas.shape[0]
    out = _team_out(n)
    ctrl = _team(gains, n, Graph(np.zeros_like(S), np.zeros(n), S), True, np.zeros((n, 2)))
    ihsmc_team_centralised(ctrl.law, ctrl.est, ctrl.graph, TeamInputs(meas, offsets, leader), out)
    return out.u, out.diag


def _run_distributed_first(gains, meas, offsets, A, b, leader):
    n = meas.shape[0]
    out = _team_out(n)
    v_prev = np.full((n, 2), np.nan)                 # must not be read on the first step
    ctrl = _team(gains, n, Graph(A, b, np.zeros_like(A)), False, v_prev)
    team_distributed(ctrl, TeamInputs(meas, offsets, leader), True, out)
    assert_allclose(v_prev, meas[:, :, STATE_V], rtol=0, atol=0)
    return out.u, out.diag


def _team_state(rng, n):
    meas = np.array([random_own_state(rng, 0.5) for _ in range(n)])
    offsets = rng.uniform(-0.5, 0.5, (n, 3, 2))
    leader = rng.uniform(-0.5, 0.5, (3, 2))
    return meas, offsets, leader


GRAPHS = {
    "tree": tree(["r0", "r1", "r2"]),
    "weighted": CommunicationGraph.from_edges(
        ["r0", "r1", "r2"], [("r0", "r1", 0.6), ("r1", "r2", 0.5), ("r0", "r2", 0.4)],
        {"r0": 1.0, "r1": 0.3}),
}


@pytest.mark.parametrize("policy", ["fixed", "switching"])
@pytest.mark.parametrize("graph_name", sorted(GRAPHS))
def test_distributed_is_row_form_of_centralised(graph_name, policy):
    graph = GRAPHS[graph_name]
    gains = _gains(policy, width=0.05)
    rng = np.random.default_rng(7)
    meas, offsets, leader = _team_state(rng, graph.n)
    u_c, diag_c = _run_centralised(gains, meas, offsets, graph.S, leader)
    u_d, diag_d = _run_distributed_first(gains, meas, offsets, graph.A, graph.b, leader)
    # Same errors and surfaces either way ...
    for name in ("e1", "e2", "e3", "e4", "S1", "S2", "S3"):
        assert_allclose(diag_d[:, :, D[name]], diag_c[:, :, D[name]], rtol=1e-12, atol=1e-14)
    # ... the pinned root has no in-neighbours and agrees already; the others do not, because
    # the first distributed step takes the neighbours' accelerations as 0.
    root = int(np.flatnonzero(graph.A.sum(axis=1) == 0)[0])
    others = [i for i in range(graph.n) if i != root]
    assert_allclose(u_d[root], u_c[root], rtol=1e-12, atol=1e-12)
    assert np.min(np.abs(u_d[others] - u_c[others])) > 1e-3

    # Feed each robot the neighbour accelerations the centralised command implies (nominal
    # model b_x u + g_x): then every row agrees, i.e. the distributed algebra is row i of the
    # stacked solve u = Gamma^-1 [...].
    accel = np.empty((graph.n, 2))
    for j in range(graph.n):
        for p in range(2):
            _, _, b_x, g_x = planar_bg(P_NOM[p], meas[j, p, STATE_THETA],
                                       meas[j, p, STATE_OMEGA], meas[j, p, STATE_V])
            accel[j, p] = b_x * u_c[j, p] + g_x
    for i in range(graph.n):
        nbrs = np.flatnonzero(graph.A[i] > 0)
        u_i, _, diag_i = _robot_call(gains, meas[i], offset=offsets[i], nb_w=graph.A[i, nbrs],
                                     nb_state=meas[nbrs], nb_accel=accel[nbrs],
                                     nb_offset=offsets[nbrs], pin=graph.b[i], leader=leader)
        assert_allclose(u_i, u_c[i], rtol=1e-9, atol=1e-9)
        assert_allclose(diag_i[:, D["Gamma"]], diag_c[i, :, D["Gamma"]], rtol=1e-12)
        # Only the sum agrees: the centralised parts are columns of Gamma^-1 [...], so robot i's
        # u_sw there also carries its neighbours' reaching terms.


@pytest.mark.parametrize("pin", [1.0, 0.4])
def test_single_pinned_robot_both_forms_agree(pin):
    rng = np.random.default_rng(3)
    meas, offsets, leader = _team_state(rng, 1)
    gains = _gains("fixed", width=0.05)
    u_c, diag_c = _run_centralised(gains, meas, offsets, np.array([[pin]]), leader)
    u_d, diag_d = _run_distributed_first(gains, meas, offsets, np.zeros((1, 1)),
                                         np.array([pin]), leader)
    assert_allclose(u_d, u_c, rtol=1e-12, atol=1e-12)
    assert_allclose(diag_d, diag_c, rtol=1e-12, atol=1e-12)


# --------------------------------------------------------------------------- learning

def test_orfbls_learns_constant_body_torque():
    """A constant 0.5 N m body torque over the whole run: the lumped xi in S3' is constant near
    upright. With learning, xi_hat converges to it and the residual |S3| collapses.

    With the paper's rates (0.05) nothing measurable happens within seconds: S3 is held at
    ~xi / (k4 + k5/width) ~ 3e-4, so the gradient drive r S3 dy/dp is tiny (xi_hat ~ 1e-5 after
    20 s). The test uses rates 1e3 for every group.
    """
    torque = 0.5
    pulses = disturbance_array((Disturbance(robot=0, plane=PLANE_X, target=TARGET_BODY,
                                            start=0.0, duration=1e6, torque=torque),))
    # xi = (theta''_true - theta''_nom) + k3 (x''_true - x''_nom) at the upright rest state.
    upright = np.zeros(4)
    a_dist = planar_accel(P_NOM[PLANE_X], upright, 0.0, 0.0, torque)
    a_free = planar_accel(P_NOM[PLANE_X], upright, 0.0, 0.0, 0.0)
    gains = _gains("fixed", width=0.01)
    xi_true = (a_dist[1] - a_free[1]) + gains.k3 * (a_dist[0] - a_free[0])
    assert xi_true > 0.1

    fast = OrfblsConfig(learning_rates=LearningRates(*(1e3,) * 7))
    runs = {}
    for label, learn, cfg in (("off", False, ORF), ("paper", True, ORF), ("fast", True, fast)):
        t, _, diag, _, final = _pinned_loop(gains, 0.0, 0.0, 10.0, pulses=pulses, learn=learn,
                                            cfg=cfg)
        last = t > 8.0
        runs[label] = (np.mean(np.abs(diag[last, PLANE_X, D["S3"]])),
                       diag[-1, PLANE_X, D["xi_hat"]], final)
    s3_off, xi_off, final_off = runs["off"]
    s3_fast, xi_fast, final_fast = runs["fast"]
    assert xi_off == 0.0
    # Without learning the reaching law absorbs xi in its boundary layer: S3 ~ xi / (k4 + k5/w).
    assert s3_off == pytest.approx(xi_true / (gains.k4 + gains.k5 / gains.sgn_width), rel=0.1)
    assert abs(runs["paper"][1]) < 1e-3 * xi_true
    assert xi_fast == pytest.approx(xi_true, rel=0.05)       # 0.175 vs 0.180 at 10 s
    assert s3_fast < 0.1 * s3_off                            # measured: 17x smaller at 8-10 s
    # Structural: S3 -> 0 does not remove the position offset (no integral action on e3; the
    # body must lean to balance the torque, S3 = k2 e3 + k1 e1 = 0 then needs e3 != 0).
    for final in (final_off, final_fast):
        assert final[PLANE_X, STATE_THETA] < -1e-3
        assert final[PLANE_X, STATE_X] == pytest.approx(
            -gains.k1 * final[PLANE_X, STATE_THETA] / gains.k2, rel=0.05)


# --------------------------------------------------------------------------- inputs

def test_unpinned_robot_ignores_leader_even_if_nan():
    rng = np.random.default_rng(11)
    own = random_own_state(rng, 0.3)
    kwargs = dict(nb_w=np.array([0.7]), nb_state=random_own_state(rng, 0.3)[None],
                  nb_accel=rng.uniform(-0.2, 0.2, (1, 2)), nb_offset=rng.uniform(-1, 1, (1, 3, 2)),
                  offset=rng.uniform(-1, 1, (3, 2)), pin=0.0)
    u_nan, m_nan, diag_nan = _robot_call(_gains(), own, leader=np.full((3, 2), np.nan), **kwargs)
    u_ref, m_ref, diag_ref = _robot_call(_gains(), own, leader=np.zeros((3, 2)), **kwargs)
    assert np.all(np.isfinite(diag_nan)) and np.all(np.isfinite(m_nan))
    assert_allclose(u_nan, u_ref, rtol=0, atol=0)
    assert_allclose(diag_nan, diag_ref, rtol=0, atol=0)
    # A pinned robot does use it (so the test above is not vacuous).
    u_pin, _, _ = _robot_call(_gains(), own, leader=np.full((3, 2), np.nan),
                              **{**kwargs, "pin": 1.0})
    assert np.all(np.isnan(u_pin))


@pytest.mark.parametrize("s1_sign", [1, -1])
@pytest.mark.parametrize("e3_sign", [1, -1])
@pytest.mark.parametrize("e4_sign", [1, -1])
def test_switching_rule_signs(s1_sign, e3_sign, e4_sign):
    """k2 = k2_bar sgn(S1 e3), k3 = k3_bar sgn(S2 e4) (paper eqs. 25-26), read through S2, S3."""
    g = _gains("switching")
    e1, e2 = 0.02 * s1_sign, 0.01 * s1_sign           # S1 = k1 e1 + e2 has sign s1_sign
    e3, e4 = 0.3 * e3_sign, 0.4 * e4_sign
    own = np.zeros((2, 4))
    own[:, STATE_THETA], own[:, STATE_OMEGA] = e1, e2
    own[:, STATE_X], own[:, STATE_V] = e3, e4         # pinned, weight 1, leader at rest at 0
    _, _, diag = _robot_call(g, own)
    s1 = g.k1 * e1 + e2
    k2 = g.k2 * np.sign(s1 * e3)
    s2 = k2 * e3 + s1
    k3 = g.k3 * np.sign(s2 * e4)
    for p in range(2):
        assert diag[p, D["S1"]] == pytest.approx(s1, rel=1e-12)
        assert diag[p, D["S2"]] == pytest.approx(s2, rel=1e-12)
        assert diag[p, D["S3"]] == pytest.approx(k3 * e4 + s2, rel=1e-12)
        # Consequence (docs/design.md "IHSMC"): |S3| >= |S2| >= |S1| with a common sign.
        assert np.sign(diag[p, D["S3"]]) == np.sign(diag[p, D["S2"]]) == np.sign(s1)
        assert abs(diag[p, D["S3"]]) >= abs(diag[p, D["S2"]]) >= abs(s1)
        b_th, _, b_x, _ = planar_bg(P_NOM[p], e1, e2, e4)
        assert diag[p, D["Gamma"]] == pytest.approx(k3 * b_x + b_th, rel=1e-12)
    # The fixed policy ignores the signs.
    _, _, diag_f = _robot_call(_gains("fixed"), own)
    assert diag_f[0, D["S3"]] == pytest.approx(g.k3 * e4 + g.k2 * e3 + s1, rel=1e-12)


def test_switching_rule_tie_break_is_positive():
    # sgn(0) = +1: with e3 = 0 (and e4 = 0) the gains keep their nominal sign, never 0.
    g = _gains("switching")
    own = np.zeros((2, 4))
    own[:, STATE_THETA] = -0.02
    own[:, STATE_V] = 0.1
    _, _, diag = _robot_call(g, own)
    s1 = g.k1 * -0.02
    # e3 = 0 -> k2 = +k2_bar (irrelevant for S2); S2 = S1 < 0, e4 > 0 -> k3 = -k3_bar.
    assert diag[0, D["S2"]] == pytest.approx(s1)
    assert diag[0, D["S3"]] == pytest.approx(-g.k3 * 0.1 + s1)
    b_th, _, b_x, _ = planar_bg(P_NOM[0], -0.02, 0.0, 0.1)
    assert diag[0, D["Gamma"]] == pytest.approx(-g.k3 * b_x + b_th)
    own[:, STATE_V] = 0.0
    _, _, diag = _robot_call(g, own)
    b_th, _, b_x, _ = planar_bg(P_NOM[0], -0.02, 0.0, 0.0)
    assert diag[0, D["Gamma"]] == pytest.approx(g.k3 * b_x + b_th)   # k3 = +k3_bar at e4 = 0
