"""The controller options of ours: the lean reference, the neighbour-acceleration sources and
the named variants that bundle them (`iasbrr_control.laws.CONTROLLERS`)."""

import numpy as np
import pytest

from iasbrr_bringup.scenario import ScenarioError, load_scenario
from iasbrr_control.laws import CONTROLLERS, K5_SIZED
from iasbrr_control.lean import (NB_DIFFERENCE, NB_FILTERED, NB_LEAN, lean_map, lean_reference,
                                 neighbour_accel, neighbour_accel_update)
from iasbrr_sim.model import preset

P = preset("kugle").planes[0].as_array()


def test_filtered_with_zero_tau_is_the_difference_bit_for_bit():
    rng = np.random.default_rng(3)
    for diff, prev in rng.normal(size=(50, 2)) * [1e3, 1e-3]:
        assert neighbour_accel(NB_FILTERED, 0.0, 1e-3, diff, prev, P, 0.1, 0.01) == diff
        assert neighbour_accel(NB_DIFFERENCE, 0.5, 1e-3, diff, prev, P, 0.1, 0.01) == diff


@pytest.mark.parametrize("source,tau", [(NB_DIFFERENCE, 0.0), (NB_FILTERED, 0.02),
                                        (NB_LEAN, 0.0)])
def test_neighbour_accel_update_differences_over_the_periods_between_states(source, tau):
    """The one estimator of a neighbour's acceleration (the team loop and every controller
    node): nothing to difference on the first state, then the backward difference over the
    periods since the previous state (more than one when messages were lost), per plane."""
    planes = np.stack([P, P])
    dt = 1e-3
    state = np.zeros((2, 4))
    v_prev, accel = np.full(2, np.nan), np.zeros(2)
    state[:, 2], state[:, 1] = [0.1, -0.2], [0.01, 0.02]
    neighbour_accel_update((source, tau), 0, dt, state, v_prev, accel, planes)
    for p in range(2):
        assert accel[p] == neighbour_accel(source, tau, dt, 0.0, 0.0, P, state[p, 2],
                                           state[p, 1])
    np.testing.assert_array_equal(v_prev, state[:, 2])
    for periods in (1, 3):
        before, prev_v = accel.copy(), v_prev.copy()
        state[:, 2] += [0.002, 0.001]
        neighbour_accel_update((source, tau), periods, dt, state, v_prev, accel, planes)
        for p in range(2):
            span = periods * dt
            assert accel[p] == neighbour_accel(source, tau, span, (state[p, 2] - prev_v[p]) / span,
                                               before[p], P, state[p, 2], state[p, 1])
        np.testing.assert_array_equal(v_prev, state[:, 2])


def test_filtered_is_a_first_order_low_pass():
    dt, tau, a = 1e-3, 0.05, 0.0
    for _ in range(int(round(tau / dt))):                 # a unit step for one time constant
        a = neighbour_accel(NB_FILTERED, tau, dt, 1.0, a, P, 0.0, 0.0)
    assert a == pytest.approx(1.0 - np.exp(-1.0), abs=0.01)


def test_lean_source_is_the_acceleration_the_lean_sustains():
    h0, kappa = lean_map(P, 0.2)
    assert neighbour_accel(NB_LEAN, 0.0, 1e-3, 123.0, 0.0, P, 0.2, 0.03) == h0 + kappa * 0.03
    assert kappa > 5.0                       # about 7.3 m/s^2 per rad on the Kugle robot


def test_lean_reference_inverts_the_lean_map_and_is_limited():
    h0, kappa = lean_map(P, 0.0)
    theta = lean_reference(P, 0.0, h0 + kappa * 0.001, 0.1)   # tanh(0.01): linear to 3e-5
    assert theta == pytest.approx(0.001, rel=1e-4)
    assert abs(lean_reference(P, 0.0, 100.0, 0.1)) <= 0.1


def test_variants_impose_their_settings_over_the_scenario():
    sc = load_scenario("p2p", {"controller": {"name": "orfbls_ihsmc_ff"}})
    g, o = sc.controller.gains, sc.controller.orfbls
    assert (g.lean_reference, g.nb_accel, g.k5) == ("filtered", "lean", K5_SIZED)
    assert g.k1 == 2.0                                   # the scenario's other gains stay
    assert o.adapt_limit > 0 and o.learning_rates.W_o == 50.0 and o.learning_rates.c == 0.05
    plain = load_scenario("p2p", {"controller": {"name": "orfbls_ihsmc"}})
    assert (plain.controller.gains.lean_reference, plain.controller.gains.k5) == ("none", 5.5)
    assert load_scenario("p2p", {"controller": {"name": "bsmc_lean"}}).controller.bsmc.nb_accel \
        == "lean"
    for name in CONTROLLERS:
        if CONTROLLERS[name].learner == "orfbls":
            assert name.startswith("orfbls_ihsmc")


def test_the_learning_scenarios_load_with_the_recommended_settings():
    for task in ("p2p", "line", "circle"):
        sc = load_scenario(f"{task}_learning")
        assert sc.controller.name == "orfbls_ihsmc"
        assert sc.controller.gains.lean_reference == "filtered"
        assert sc.controller.orfbls.input_scale == (0.02, 0.05, 0.2, 0.1)


def test_a_bounded_e4_needs_gamma_of_b_thetas_sign():
    """The bound's slope scales k3 toward 0: a Gamma of the other sign would pass through 0."""
    load_scenario("p2p", {"controller": {"name": "ihsmc", "gains": {"e4_bound": 0.1}}})
    load_scenario("p2p", {"controller": {"name": "ihsmc", "gains": {"k3": 3.0}}})
    with pytest.raises(ScenarioError, match="controller.gains.e4_bound: Gamma"):
        load_scenario("p2p", {"controller": {"name": "ihsmc",
                                             "gains": {"k3": 3.0, "e4_bound": 0.1}}})


def test_bad_options_name_their_key():
    with pytest.raises(ScenarioError, match="controller.gains.nb_accel"):
        load_scenario("p2p", {"controller": {"gains": {"nb_accel": "guess"}}})
    with pytest.raises(ScenarioError, match="controller.bsmc.nb_accel_tau"):
        load_scenario("p2p", {"controller": {"name": "bsmc", "bsmc": {"nb_accel_tau": -1.0}}})
    with pytest.raises(ScenarioError, match="lean_reference"):
        load_scenario("p2p", {"controller": {"solve": "centralised",
                                             "gains": {"lean_reference": "filtered"}}})


def test_adapt_limit_bounds_the_adaptation_signal():
    """With the bound, a large sliding variable adapts like one at the bound; 0 means none."""
    from iasbrr_control.bundles import Adaptation, Estimator
    from iasbrr_control.learners import L_ORFBLS, conditioning, xi_hat
    from iasbrr_control.orfbls import OrfblsConfig, init_params, rates_vector
    cfg = OrfblsConfig(init_output_weight=1.0, init_alpha_scale=0.01)
    p0 = np.array([init_params(cfg, np.random.default_rng(1))] * 2)

    def adapted(s, limit):
        p, y = p0.copy(), np.array([0.3, 0.0])       # y(t-1) != 0: W_out has a gradient
        est = Estimator(L_ORFBLS, p, y, Adaptation(rates_vector(cfg), 0.0, cfg.sigma_min),
                        cfg.dims(), conditioning(cfg.input_scale, limit), np.empty(4),
                        np.empty(p.shape[1]))
        xi_hat(est, 0, 0.1, 0.2, 0.3, 0.4, s, 1e-3)
        return p
    np.testing.assert_array_equal(adapted(5.0, 0.01), adapted(0.01, 0.01))
    np.testing.assert_array_equal(adapted(-5.0, 0.01), adapted(-0.01, 0.0))
    assert not np.array_equal(adapted(5.0, 0.0), adapted(0.01, 0.0))
    moved = (adapted(0.01, 0.0) - p0)[0] != 0.0          # with this init every group moves
    for name, sl in cfg.layout().slices.items():
        assert moved[sl].any(), name
