"""Tests for iasbrr_control.bls (online BLS / output-recurrent BLS) and its `learners` dispatch.

The reference forward pass below is written from the module docstring only:
``Z = tanh(W_f x + b_f)``, ``H = phi(Z W_sub + beta + W_out y_prev)`` (the recurrence only in
ORBLS), ``y = W_o . [Z ; H]``.
"""

import dataclasses
import itertools

import numpy as np
import pytest

from _infra import assert_gradient_matches_central_differences
from _orfbls_ref import orfbls_output
from iasbrr_control.bundles import Adaptation

from iasbrr_control.bls import (
    BlsConfig,
    BlsRates,
    _offsets,
    bls_dims,
    bls_init_params,
    bls_layout,
    bls_output_and_grad,
    bls_rates_vector,
    bls_step,
)
from iasbrr_control.learners import (
    L_BLS,
    L_NONE,
    L_ORBLS,
    L_ORFBLS,
    LEARNERS,
    learner_setup,
    xi_hat,
)
from iasbrr_control.orfbls import OrfblsConfig, adapt, init_params, rates_vector

COMBOS = list(itertools.product([False, True], ["tanh", "sigmoid"]))
COMBO_IDS = [f"{'orbls' if r else 'bls'}-{a}" for r, a in COMBOS]
GROUPS = ("W_f", "b_f", "W_sub", "beta", "W_out", "W_o")


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def random_params(cfg, rng, scale=1.0):
    """Every group non-zero (W_o too, unlike the initialisation)."""
    lay = bls_layout(cfg)
    p = np.empty(lay["W_o"].stop)
    for name, sl in lay.items():
        p[sl] = rng.uniform(-scale, scale, sl.stop - sl.start)
    return p


def reference_forward(p, x, y_prev, cfg, recurrent):
    """Independent vectorised numpy implementation from the module docstring."""
    lay = bls_layout(cfg)
    m, K, H = cfg.n_inputs, cfg.n_features, cfg.n_enhancement
    W_f = p[lay["W_f"]].reshape(K, m)
    Z = np.tanh(W_f @ x + p[lay["b_f"]])
    x_enh = Z @ p[lay["W_sub"]].reshape(K, H) + p[lay["beta"]]
    if recurrent:
        x_enh = x_enh + p[lay["W_out"]] * y_prev
    if cfg.activation == "tanh":
        Hn = np.tanh(x_enh)
    else:
        Hn = 0.5 * (1.0 + np.tanh(0.5 * x_enh))        # = 1 / (1 + e^-x), overflow-free
    xo = np.concatenate([Z, Hn])
    return float(p[lay["W_o"]] @ xo), xo


def output(p, x, y_prev, dims):
    return bls_output_and_grad(p, np.asarray(x, float), y_prev, dims, np.empty(p.shape[0]))


# ---------------------------------------------------------------------------
# layout
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("sizes", [(4, 5, 3, 5), (2, 1, 1, 1), (3, 2, 4, 6)])
def test_layout_matches_kernel_offsets(sizes):
    m, n1, M, H = sizes
    cfg = BlsConfig(n_inputs=m, n_groups=n1, n_nodes=M, n_enhancement=H)
    K = n1 * M
    assert cfg.n_features == K
    expected = {"W_f": K * m, "b_f": K, "W_sub": K * H, "beta": H, "W_out": H, "W_o": K + H}
    lay = bls_layout(cfg)
    assert list(lay) == list(GROUPS)
    start = 0
    for name, n in expected.items():
        assert lay[name] == slice(start, start + n), name
        start += n
    for recurrent in (False, True):
        for act, code in (("tanh", 0), ("sigmoid", 1)):
            d = bls_dims(dataclasses.replace(cfg, activation=act), recurrent)
            assert d.dtype == np.int64
            assert list(d) == [m, n1, M, H, int(recurrent), code]
            assert _offsets(d) == tuple(lay[k].start for k in GROUPS) + (start,)
    assert bls_init_params(cfg, True, np.random.default_rng(0)).shape == (start,)
    assert bls_rates_vector(cfg, True).shape == (start,)


def test_default_sizes_match_the_orfbls():
    cfg = BlsConfig()
    orf = OrfblsConfig()
    assert (cfg.n_inputs, cfg.n_groups, cfg.n_nodes, cfg.n_enhancement) == (
        orf.n_inputs, orf.n_subsystems, orf.n_rules, orf.n_enhancement) == (4, 5, 3, 5)
    assert cfg.activation == "tanh" and cfg.leakage == 0.0
    assert cfg.input_scale == (1.0,) * 4
    assert cfg.learning_rates == BlsRates()
    assert all(getattr(cfg.learning_rates, f) == 0.05 for f in GROUPS)
    assert BlsConfig(n_inputs=2, input_scale=[2, 3]).input_scale == (2.0, 3.0)
    assert BlsConfig(learning_rates={"W_f": 0.5}).learning_rates == BlsRates(W_f=0.5)


# ---------------------------------------------------------------------------
# forward
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("recurrent,act", COMBOS, ids=COMBO_IDS)
def test_forward_matches_numpy_reference(recurrent, act):
    cfg = BlsConfig(activation=act)
    dims = bls_dims(cfg, recurrent)
    lay = bls_layout(cfg)
    rng = np.random.default_rng(123 + recurrent)
    grad = np.empty(lay["W_o"].stop)
    for _ in range(20):
        p = random_params(cfg, rng)
        x = rng.uniform(-1.5, 1.5, cfg.n_inputs)
        y_prev = rng.uniform(-2.0, 2.0)
        y_ref, xo_ref = reference_forward(p, x, y_prev, cfg, recurrent)
        y = bls_output_and_grad(p, x, y_prev, dims, grad)
        assert y == pytest.approx(y_ref, rel=1e-12, abs=1e-13)
        # dy/dW_o = [Z ; H]
        np.testing.assert_allclose(grad[lay["W_o"]], xo_ref, rtol=1e-12, atol=1e-13)


@pytest.mark.parametrize("recurrent", [False, True])
def test_sigmoid_is_finite_for_extreme_enhancement_inputs(recurrent):
    # Both branches of the overflow-safe logistic; x_enh ~ +-1e3.
    cfg = BlsConfig(activation="sigmoid", n_groups=1, n_nodes=1, n_enhancement=2)
    lay = bls_layout(cfg)
    dims = bls_dims(cfg, recurrent)
    p = random_params(cfg, np.random.default_rng(0))
    p[lay["W_sub"]] = 0.0
    p[lay["W_out"]] = 0.0
    p[lay["beta"]] = [800.0, -800.0]
    grad = np.empty(lay["W_o"].stop)
    y = bls_output_and_grad(p, np.ones(4), 0.3, dims, grad)
    assert np.all(np.isfinite(grad)) and np.isfinite(y)
    np.testing.assert_allclose(grad[lay["W_o"]][1:], [1.0, 0.0], atol=1e-300)
    assert y == pytest.approx(reference_forward(p, np.ones(4), 0.3, cfg, recurrent)[0], rel=1e-12)


def test_nan_input_propagates():
    cfg = BlsConfig()
    p = random_params(cfg, np.random.default_rng(1))
    assert np.isnan(output(p, [np.nan, 0, 0, 0], 0.0, bls_dims(cfg, False)))


# ---------------------------------------------------------------------------
# gradient vs central finite differences, every parameter
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("recurrent,act", COMBOS, ids=COMBO_IDS)
def test_gradient_matches_finite_differences(recurrent, act):
    cfg = BlsConfig(activation=act)
    dims = bls_dims(cfg, recurrent)
    lay = bls_layout(cfg)
    size = lay["W_o"].stop
    rng = np.random.default_rng(7 + 10 * recurrent + (act == "sigmoid"))
    for trial in range(3):
        p = random_params(cfg, rng)
        x = rng.uniform(-1.0, 1.0, cfg.n_inputs)
        y_prev = rng.uniform(-1.0, 1.0)
        grad = np.full(size, np.nan)
        y0 = bls_output_and_grad(p, x, y_prev, dims, grad)
        assert np.all(np.isfinite(grad))
        fd = assert_gradient_matches_central_differences(
            lambda q: output(q, x, y_prev, dims), grad, p, label=f"trial {trial}")
        for name, sl in lay.items():
            if name == "W_out" and not recurrent:
                # plain BLS: y does not depend on W_out at all
                assert np.all(grad[sl] == 0.0) and np.all(fd[sl] == 0.0)
            else:
                assert np.max(np.abs(grad[sl])) > 1e-6, name
        assert y0 == output(p, x, y_prev, dims)       # the gradient call leaves p alone


@pytest.mark.parametrize("recurrent", [False, True])
def test_gradient_buffer_is_fully_overwritten(recurrent):
    cfg = BlsConfig(activation="sigmoid")
    dims = bls_dims(cfg, recurrent)
    p = random_params(cfg, np.random.default_rng(3))
    x = np.array([0.2, -0.4, 0.9, 0.1])
    g1 = np.full(p.shape[0], np.nan)
    g2 = np.full(p.shape[0], 1e30)
    assert bls_output_and_grad(p, x, 0.4, dims, g1) == bls_output_and_grad(p, x, 0.4, dims, g2)
    np.testing.assert_array_equal(g1, g2)


# ---------------------------------------------------------------------------
# recurrence: ORBLS uses y_prev, plain BLS ignores it
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("act", ["tanh", "sigmoid"])
def test_orbls_uses_y_prev_bls_ignores_it(act):
    cfg = BlsConfig(activation=act)
    lay = bls_layout(cfg)
    rng = np.random.default_rng(11)
    p = random_params(cfg, rng)                       # W_out non-zero in both
    x = rng.uniform(-1, 1, 4)
    prevs = (-1.0, 0.0, 0.5, 2.0)
    ys_r = [output(p, x, yp, bls_dims(cfg, True)) for yp in prevs]
    assert len(set(ys_r)) == 4
    assert ys_r[2] == pytest.approx(reference_forward(p, x, 0.5, cfg, True)[0], rel=1e-12)
    ys_b = [output(p, x, yp, bls_dims(cfg, False)) for yp in prevs]
    assert ys_b[0] == ys_b[1] == ys_b[2] == ys_b[3] == ys_r[1]   # = ORBLS at y_prev = 0
    grad = np.empty(lay["W_o"].stop)
    bls_output_and_grad(p, x, 2.0, bls_dims(cfg, False), grad)
    assert np.all(grad[lay["W_out"]] == 0.0)
    bls_output_and_grad(p, x, 0.0, bls_dims(cfg, True), grad)
    assert np.all(grad[lay["W_out"]] == 0.0)          # dy/dW_out = g y_prev = 0
    bls_output_and_grad(p, x, 2.0, bls_dims(cfg, True), grad)
    assert np.all(grad[lay["W_out"]] != 0.0)


def test_plain_bls_never_adapts_W_out():
    cfg = BlsConfig(learning_rates=BlsRates(*(20.0,) * 6), leakage=0.1)
    lay = bls_layout(cfg)
    r = bls_rates_vector(cfg, False)
    assert np.all(r[lay["W_out"]] == 0.0)
    assert np.all(np.delete(r, np.r_[lay["W_out"]]) == 20.0)
    assert np.all(bls_rates_vector(cfg, True) == 20.0)
    p = bls_init_params(cfg, False, np.random.default_rng(5))
    assert np.all(p[lay["W_out"]] == 0.0)
    dims = bls_dims(cfg, False)
    rng = np.random.default_rng(6)
    grad = np.empty_like(p)
    p0 = p.copy()
    y = 0.0
    for _ in range(300):
        y = bls_step(p, rng.uniform(-1, 1, 4), y, rng.normal() * 5, 1e-2,
                     Adaptation(r, cfg.leakage, 0.0), dims, grad)
    assert np.all(p[lay["W_out"]] == 0.0)
    for name in ("W_f", "b_f", "W_sub", "beta", "W_o"):
        assert not np.array_equal(p[lay[name]], p0[lay[name]]), name


def test_rates_vector_alignment():
    lr = BlsRates(W_o=1.0, W_sub=2.0, W_out=3.0, beta=4.0, W_f=5.0, b_f=6.0)
    cfg = BlsConfig(learning_rates=lr)
    for recurrent in (False, True):
        r = bls_rates_vector(cfg, recurrent)
        for name, sl in bls_layout(cfg).items():
            want = 0.0 if (name == "W_out" and not recurrent) else getattr(lr, name)
            assert np.all(r[sl] == want), name


# ---------------------------------------------------------------------------
# initialisation
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("recurrent,act", COMBOS, ids=COMBO_IDS)
def test_output_is_exactly_zero_at_init_and_only_W_o_has_gradient(recurrent, act):
    cfg = BlsConfig(activation=act)
    lay = bls_layout(cfg)
    dims = bls_dims(cfg, recurrent)
    p = bls_init_params(cfg, recurrent, np.random.default_rng(0))
    assert np.all(p[lay["W_o"]] == 0.0)
    rng = np.random.default_rng(1)
    grad = np.empty_like(p)
    for _ in range(5):
        y = bls_output_and_grad(p, rng.uniform(-3, 3, 4), rng.uniform(-5, 5), dims, grad)
        assert y == 0.0
        mask = np.zeros(p.shape[0], bool)
        mask[lay["W_o"]] = True
        assert np.all(grad[~mask] == 0.0)              # every path to y goes through W_o
        assert np.all(grad[mask] != 0.0)


def test_init_is_seeded_and_shares_features_between_bls_and_orbls():
    cfg = BlsConfig(init_feature_scale=2.0, init_weight_scale=0.3)
    lay = bls_layout(cfg)
    a = bls_init_params(cfg, False, np.random.default_rng(42))
    b = bls_init_params(cfg, False, np.random.default_rng(42))
    c = bls_init_params(cfg, False, np.random.default_rng(43))
    r = bls_init_params(cfg, True, np.random.default_rng(42))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    for name in ("W_f", "b_f", "W_sub", "beta", "W_o"):
        np.testing.assert_array_equal(a[lay[name]], r[lay[name]], err_msg=name)
    assert np.all(a[lay["W_out"]] == 0.0)
    assert np.all(r[lay["W_out"]] != 0.0)
    for name, s in (("W_f", 2.0), ("b_f", 2.0), ("W_sub", 0.3), ("beta", 0.3)):
        v = a[lay[name]]
        assert np.all(np.abs(v) <= s) and np.max(np.abs(v)) > 0.5 * s, name
    assert np.all(np.abs(r[lay["W_out"]]) <= 0.3)
    # feature weights are drawn with the feature scale, the rest with the weight scale
    assert np.max(np.abs(a[lay["W_f"]])) > 0.3


# ---------------------------------------------------------------------------
# adaptation
# ---------------------------------------------------------------------------
def test_adapt_is_the_documented_law():
    rng = np.random.default_rng(4)
    n = 50
    p = rng.normal(size=n)
    grad = rng.normal(size=n)
    rates = rng.uniform(0, 3, n)
    s, leak, dt = -1.7, 0.4, 0.01
    q = p.copy()
    adapt(q, grad, s, Adaptation(rates, leak, 0.0), dt)
    np.testing.assert_allclose(q, p + dt * rates * (s * grad - leak * p), rtol=1e-14, atol=1e-15)


def test_step_returns_pre_adaptation_output_and_adapts_along_the_gradient():
    cfg = BlsConfig(activation="sigmoid")
    dims = bls_dims(cfg, True)
    rng = np.random.default_rng(8)
    p = random_params(cfg, rng)
    x = rng.uniform(-1, 1, 4)
    rates = bls_rates_vector(cfg, True) * 10
    grad = np.empty_like(p)
    for s in (1.0, -1.0):
        q = p.copy()
        g_ref = np.empty_like(p)
        y_ref = bls_output_and_grad(p, x, 0.3, dims, g_ref)
        y0 = bls_step(q, x, 0.3, s, 1e-3, Adaptation(rates, 0.0, 0.0), dims, grad)
        assert y0 == y_ref
        np.testing.assert_array_equal(grad, g_ref)
        np.testing.assert_allclose(q, p + 1e-3 * rates * s * g_ref, rtol=1e-14, atol=1e-16)
        # p' = r s dy/dp raises y for s > 0 (sign convention of eq. 35)
        assert np.sign(output(q, x, 0.3, dims) - y0) == np.sign(s)


def test_zero_rates_leave_params_unchanged():
    cfg = BlsConfig(learning_rates=BlsRates(0, 0, 0, 0, 0, 0), leakage=0.7)
    for recurrent in (False, True):
        rates = bls_rates_vector(cfg, recurrent)
        assert np.all(rates == 0.0)
        p = bls_init_params(cfg, recurrent, np.random.default_rng(9))
        p[bls_layout(cfg)["W_o"]] = 0.5                # non-zero output, leakage would act
        p0 = p.copy()
        dims = bls_dims(cfg, recurrent)
        rng = np.random.default_rng(10)
        grad = np.empty_like(p)
        y = 0.0
        for _ in range(50):
            y = bls_step(p, rng.uniform(-1, 1, 4), y, rng.normal() * 10, 1e-3,
                         Adaptation(rates, cfg.leakage, 0.0), dims, grad)
        np.testing.assert_array_equal(p, p0)


def test_leakage_pulls_parameters_to_zero():
    cfg = BlsConfig()
    dims = bls_dims(cfg, True)
    rng = np.random.default_rng(4)
    p = random_params(cfg, rng)
    x = rng.uniform(-1, 1, 4)
    rates = np.full(p.shape[0], 2.0)
    leak, dt = 0.5, 0.01
    grad = np.empty_like(p)
    q = p.copy()
    rule = Adaptation(rates, leak, 0.0)
    bls_step(q, x, 0.2, 0.0, dt, rule, dims, grad)
    np.testing.assert_allclose(q, p * (1.0 - dt * 2.0 * leak), rtol=1e-15, atol=0)
    for _ in range(5000):
        bls_step(q, x, 0.2, 0.0, dt, rule, dims, grad)
    assert np.max(np.abs(q)) < 1e-9 * np.max(np.abs(p))


@pytest.mark.parametrize("recurrent,act", COMBOS, ids=COMBO_IDS)
def test_learns_a_constant(recurrent, act):
    cfg = BlsConfig(activation=act, learning_rates=BlsRates(*(50.0,) * 6))
    dims = bls_dims(cfg, recurrent)
    rates = bls_rates_vector(cfg, recurrent)
    p = bls_init_params(cfg, recurrent, np.random.default_rng(1))
    grad = np.empty_like(p)
    x = np.array([0.4, -0.3, 0.2, 0.6])
    target = 0.7
    y = bls_output_and_grad(p, x, 0.0, dims, grad)
    assert y == 0.0
    for _ in range(6000):
        y = bls_step(p, x, y, target - y, 1e-3, Adaptation(rates, 0.0, 0.0), dims,
                     grad)                                          # s = target - y
    assert abs(output(p, x, y, dims) - target) < 1e-3
    assert np.all(np.isfinite(p))


# ---------------------------------------------------------------------------
# config validation
# ---------------------------------------------------------------------------
BAD_CONFIGS = [
    (dict(n_inputs=0), "n_inputs"),
    (dict(n_inputs=2.0), "n_inputs"),
    (dict(n_groups=-1), "n_groups"),
    (dict(n_nodes=0), "n_nodes"),
    (dict(n_nodes=True), "n_nodes"),
    (dict(n_enhancement=0), "n_enhancement"),
    (dict(activation="relu"), "activation"),
    (dict(learning_rates=BlsRates(W_o=-0.1)), "learning_rates.W_o"),
    (dict(learning_rates={"W_f": -1.0}), "learning_rates.W_f"),
    (dict(learning_rates={"b_f": float("nan")}), "learning_rates.b_f"),
    (dict(learning_rates={"W_out": float("inf")}), "learning_rates.W_out"),
    (dict(learning_rates={"W_sub": "fast"}), "learning_rates.W_sub"),
    (dict(learning_rates={"sigma": 1.0}), "learning_rates"),
    (dict(learning_rates=0.05), "learning_rates"),
    (dict(leakage=-0.1), "leakage"),
    (dict(leakage=float("nan")), "leakage"),
    (dict(init_feature_scale=float("inf")), "init_feature_scale"),
    (dict(init_weight_scale=-1.0), "init_weight_scale"),
    (dict(input_scale=(1.0, 1.0, 1.0)), "input_scale"),
    (dict(input_scale=(1.0, 1.0, 1.0, 0.0)), "input_scale"),
    (dict(input_scale=(1.0, 1.0, 1.0, float("inf"))), "input_scale"),
    (dict(input_scale=("a", 1.0, 1.0, 1.0)), "input_scale"),
    (dict(input_scale=5.0), "input_scale"),
]


@pytest.mark.parametrize("kwargs,field", BAD_CONFIGS,
                         ids=[f"{f}-{i}" for i, (_, f) in enumerate(BAD_CONFIGS)])
def test_config_validation(kwargs, field):
    with pytest.raises(ValueError, match="^" + field.replace(".", r"\.")):
        BlsConfig(**kwargs)


# ---------------------------------------------------------------------------
# learners: setup and the xi_hat dispatch
# ---------------------------------------------------------------------------
def test_learner_codes():
    assert LEARNERS == {"none": L_NONE, "orfbls": L_ORFBLS, "bls": L_BLS, "orbls": L_ORBLS}


@pytest.mark.parametrize("kind", ["bls", "orbls"])
def test_learner_setup_bls_kinds(kind):
    bls = BlsConfig(leakage=0.02, input_scale=(0.1, 0.5, 1.0, 2.0),
                    learning_rates=BlsRates(W_o=3.0))
    ls = learner_setup(kind, OrfblsConfig(), bls, seed=7, robot=2)
    recurrent = kind == "orbls"
    assert ls.code == LEARNERS[kind]
    assert ls.p.shape == (2, bls_layout(bls)["W_o"].stop)
    for plane in range(2):
        np.testing.assert_array_equal(
            ls.p[plane], bls_init_params(bls, recurrent, np.random.default_rng([7, 2, plane])))
    assert not np.array_equal(ls.p[0], ls.p[1])
    np.testing.assert_array_equal(ls.rule.rates, bls_rates_vector(bls, recurrent))
    np.testing.assert_array_equal(ls.dims, bls_dims(bls, recurrent))
    assert ls.rule.leakage == 0.02 and ls.rule.sigma_min == 0.0
    np.testing.assert_array_equal(ls.conditioning, [0.1, 0.5, 1.0, 2.0, 0.0])  # + adapt_limit
    other = learner_setup(kind, OrfblsConfig(), bls, seed=7, robot=3)
    assert not np.array_equal(other.p, ls.p)


@pytest.mark.parametrize("kind", ["orfbls", "bls", "orbls"])
def test_initial_weights_follow_the_scenario_seed(kind):
    """The scenario seed and the robot index alone fix an estimator's initial weights (there
    is no learner seed of its own): the same seed draws the same weights, another seed and
    another robot other weights."""
    a = learner_setup(kind, OrfblsConfig(), BlsConfig(), 4, 1)
    np.testing.assert_array_equal(a.p, learner_setup(kind, OrfblsConfig(), BlsConfig(), 4, 1).p)
    assert not np.array_equal(a.p, learner_setup(kind, OrfblsConfig(), BlsConfig(), 5, 1).p)
    assert not np.array_equal(a.p, learner_setup(kind, OrfblsConfig(), BlsConfig(), 4, 2).p)
    assert "seed" not in {f.name for f in dataclasses.fields(OrfblsConfig)}


def test_bls_and_orbls_setups_share_features():
    bls = BlsConfig()
    a = learner_setup("bls", OrfblsConfig(), bls, 3, 1)
    b = learner_setup("orbls", OrfblsConfig(), bls, 3, 1)
    lay = bls_layout(bls)
    keep = np.ones(a.p.shape[1], bool)
    keep[lay["W_out"]] = False
    np.testing.assert_array_equal(a.p[:, keep], b.p[:, keep])


@pytest.mark.parametrize("kind", ["none", "orfbls"])
def test_learner_setup_orfbls_arrays(kind):
    orf = OrfblsConfig(leakage=0.01)
    ls = learner_setup(kind, orf, BlsConfig(), seed=5, robot=0)
    assert ls.code == LEARNERS[kind]
    for plane in range(2):
        np.testing.assert_array_equal(ls.p[plane],
                                      init_params(orf, np.random.default_rng([5, 0, plane])))
    np.testing.assert_array_equal(ls.rule.rates, rates_vector(orf))
    np.testing.assert_array_equal(ls.dims, orf.dims())
    assert ls.rule.sigma_min == orf.sigma_min and ls.rule.leakage == 0.01


def _xi_call(ls, e, s, ly, dt=1e-3, plane=0):
    est = ls._replace(y=ly)
    y = xi_hat(est, plane, *e, s, dt)
    return y, est.x


@pytest.mark.parametrize("kind", ["bls", "orbls"])
def test_xi_hat_scales_inputs_steps_one_plane_and_stores_output(kind):
    bls = BlsConfig(input_scale=(0.1, 0.5, 1.0, 2.0))
    ls = learner_setup(kind, OrfblsConfig(), bls, 0, 0)
    recurrent = kind == "orbls"
    lay = bls_layout(bls)
    ls.p[:, lay["W_o"]] = np.random.default_rng(2).uniform(-1, 1, lay["W_o"].stop
                                                           - lay["W_o"].start)
    e = (0.02, -0.1, 0.3, 0.5)
    ly = np.array([0.4, -0.6])
    p_before = ls.p.copy()
    p_ref = ls.p[1].copy()
    y_ref = bls_step(p_ref, np.array(e) / np.array(bls.input_scale), -0.6, 0.8, 1e-3, ls.rule,
                     ls.dims, np.empty(p_ref.shape[0]))
    y, lx = _xi_call(ls, e, 0.8, ly, plane=1)
    np.testing.assert_allclose(lx, np.array(e) / np.array(bls.input_scale), rtol=1e-15)
    assert y == y_ref and ly[1] == y and ly[0] == 0.4
    np.testing.assert_array_equal(ls.p[1], p_ref)
    np.testing.assert_array_equal(ls.p[0], p_before[0])
    assert y != 0.0
    # the recurrence really reads ly[plane]
    ls2 = learner_setup(kind, OrfblsConfig(), bls, 0, 0)
    ls2.p[:] = p_before
    y2, _ = _xi_call(ls2, e, 0.8, np.array([0.4, 3.0]), plane=1)
    assert (y2 != y) == recurrent


def test_xi_hat_none_is_zero_and_touches_nothing():
    ls = learner_setup("none", OrfblsConfig(), BlsConfig(), 0, 0)
    p0 = ls.p.copy()
    ly = np.array([0.3, 0.2])
    y, _ = _xi_call(ls, (0.1, 0.2, 0.3, 0.4), 5.0, ly)
    assert y == 0.0
    np.testing.assert_array_equal(ls.p, p0)
    np.testing.assert_array_equal(ly, [0.3, 0.2])


def test_xi_hat_orfbls_dispatch():
    orf = OrfblsConfig(input_scale=(0.2, 1.0, 1.0, 4.0))
    ls = learner_setup("orfbls", orf, BlsConfig(), 0, 0)
    lay = orf.layout()
    ls.p[:, lay.W_o] = 0.5
    ls.p[:, lay.alpha] = 0.3
    e = (0.05, 0.1, -0.2, 0.4)
    y_ref = orfbls_output(ls.p[0].copy(), np.array(e) / np.array(orf.input_scale), 0.1,
                          orf.dims())
    ly = np.array([0.1, 0.0])
    y, _ = _xi_call(ls, e, 0.0, ly)
    assert y == pytest.approx(y_ref, rel=1e-14) and ly[0] == y
