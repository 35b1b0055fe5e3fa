"""Tests for iasbrr_control.orfbls (ORFBLs, paper Sec. III-A, eqs 3-9, 35)."""

import itertools

import numpy as np
import pytest

from _infra import assert_gradient_matches_central_differences

from _orfbls_ref import Orfbls, adaptation, orfbls_output
from iasbrr_control.bundles import Adaptation
from iasbrr_control.orfbls import (
    ACTIVATIONS,
    LearningRates,
    OrfblsConfig,
    OrfblsLayout,
    _offsets,
    adapt,
    init_params,
    orfbls_output_and_grad,
    orfbls_output_ws,
    orfbls_step,
    rates_vector,
)

COMBOS = list(itertools.product([0, 1], ["tanh", "sigmoid"]))
COMBO_IDS = [f"order{o}-{a}" for o, a in COMBOS]


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------
def random_params(cfg, rng):
    """Non-trivial parameters: W_o, alpha nonzero, sigma in [0.5, 1.5]."""
    lay = cfg.layout()
    p = np.empty(lay.size)
    p[lay.c] = rng.uniform(-1.0, 1.0, lay.n_c)
    p[lay.sigma] = rng.uniform(0.5, 1.5, lay.n_c)
    p[lay.alpha] = rng.normal(0.0, 1.0, lay.n_alpha)
    p[lay.W_sub] = rng.uniform(-1.0, 1.0, lay.n_W_sub)
    p[lay.beta] = rng.uniform(-1.0, 1.0, cfg.n_enhancement)
    p[lay.W_out] = rng.uniform(-1.0, 1.0, cfg.n_enhancement)
    p[lay.W_o] = rng.normal(0.0, 1.0, cfg.n_subsystems + cfg.n_enhancement)
    return p


def reference_forward(p, x, y_prev, cfg):
    """Independent vectorised numpy implementation straight from eqs (3)-(9)."""
    lay = cfg.layout()
    n1, M, m, H = cfg.n_subsystems, cfg.n_rules, cfg.n_inputs, cfg.n_enhancement
    c = p[lay.c].reshape(n1, M, m)
    sig = p[lay.sigma].reshape(n1, M, m)
    mu = np.exp(-(((x[None, None, :] - c) / sig) ** 2))           # (3)
    tau = mu.prod(axis=2)                                          # (4)
    w = tau / tau.sum(axis=1, keepdims=True)
    if cfg.consequent_order == 0:
        f = p[lay.alpha].reshape(n1, M)
    else:
        f = p[lay.alpha].reshape(n1, M, m) @ x
    z = w * f
    y_def = z.sum(axis=1)                                          # (5)
    Z = z.reshape(-1)
    x_enh = Z @ p[lay.W_sub].reshape(n1 * M, H) + p[lay.beta] + p[lay.W_out] * y_prev  # (7)
    if cfg.activation == "tanh":
        y_enh = np.tanh(x_enh)                                     # (6)
    else:
        y_enh = 1.0 / (1.0 + np.exp(-x_enh))
    xo = np.concatenate([y_def, y_enh])                            # (8)
    return float(p[lay.W_o] @ xo), xo, w                           # (9)


def cfg_for(order, act, **kw):
    return OrfblsConfig(consequent_order=order, activation=act, **kw)


# ---------------------------------------------------------------------------
# layout
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("order", [0, 1])
def test_layout_matches_kernel_offsets(order):
    lay = OrfblsLayout(4, 5, 3, 5, order)
    m, n1, M, H = 4, 5, 3, 5
    nk = n1 * M
    expected = {
        "c": nk * m, "sigma": nk * m, "alpha": nk * (m if order else 1),
        "W_sub": nk * H, "beta": H, "W_out": H, "W_o": n1 + H,
    }
    sl = lay.slices
    assert list(sl) == ["c", "sigma", "alpha", "W_sub", "beta", "W_out", "W_o"]
    start = 0
    for name, n in expected.items():
        assert sl[name] == slice(start, start + n), name
        start += n
    assert lay.size == start
    offs = _offsets(lay.dims("tanh"))
    assert offs == tuple(sl[k].start for k in sl) + (lay.size,)
    d = lay.dims("sigmoid")
    assert d.dtype == np.int64 and list(d) == [4, 5, 3, 5, order, 1]
    assert list(lay.dims(0)) == [4, 5, 3, 5, order, 0]
    with pytest.raises(ValueError):
        lay.dims("relu")


# ---------------------------------------------------------------------------
# forward
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("order,act", COMBOS, ids=COMBO_IDS)
def test_forward_matches_numpy_reference(order, act):
    cfg = cfg_for(order, act)
    dims = cfg.dims()
    rng = np.random.default_rng(123)
    grad = np.empty(cfg.layout().size)
    for _ in range(20):
        p = random_params(cfg, rng)
        x = rng.uniform(-1.5, 1.5, cfg.n_inputs)
        y_prev = rng.uniform(-1.0, 1.0)
        y_ref, xo_ref, _ = reference_forward(p, x, y_prev, cfg)
        y = orfbls_output(p, x, y_prev, dims)
        assert y == pytest.approx(y_ref, rel=1e-12, abs=1e-13)
        y2 = orfbls_output_and_grad(p, x, y_prev, dims, grad)
        assert y2 == pytest.approx(y_ref, rel=1e-12, abs=1e-13)
        # dy/dW_o = [y_def; y_enh]
        np.testing.assert_allclose(grad[cfg.layout().W_o], xo_ref, rtol=1e-12, atol=1e-13)


def test_output_ws_matches_the_reference_whatever_the_work_array_holds():
    """The work array is scratch: garbage in it (NaN, or a previous call's values) changes
    nothing, and the output is the numpy reference's."""
    cfg = cfg_for(1, "tanh")
    rng = np.random.default_rng(5)
    ws = np.full(cfg.layout().size, np.nan)
    for _ in range(5):
        p = random_params(cfg, rng)
        x = rng.uniform(-1, 1, cfg.n_inputs)
        y_ref = reference_forward(p, x, 0.2, cfg)[0]
        assert orfbls_output_ws(p, x, 0.2, cfg.dims(), ws) == pytest.approx(
            y_ref, rel=1e-12, abs=1e-13)
        ws[:] = rng.uniform(-1e3, 1e3, ws.shape)


# ---------------------------------------------------------------------------
# gradient vs central finite differences, every parameter
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("order,act", COMBOS, ids=COMBO_IDS)
def test_gradient_matches_finite_differences(order, act):
    cfg = cfg_for(order, act)
    dims = cfg.dims()
    size = cfg.layout().size
    rng = np.random.default_rng(7 + 10 * order + (act == "sigmoid"))
    for trial in range(3):
        p = random_params(cfg, rng)
        x = rng.uniform(-1.0, 1.0, cfg.n_inputs)
        y_prev = rng.uniform(-1.0, 1.0)
        grad = np.full(size, np.nan)
        y0 = orfbls_output_and_grad(p, x, y_prev, dims, grad)
        assert np.all(np.isfinite(grad))
        assert_gradient_matches_central_differences(
            lambda q: orfbls_output(q, x, y_prev, dims), grad, p, label=f"trial {trial}")
        # the gradient is not trivially zero in any group
        for name, sl in cfg.layout().slices.items():
            assert np.max(np.abs(grad[sl])) > 1e-6, name
        # forward unchanged by the gradient call
        assert y0 == orfbls_output(p, x, y_prev, dims)


def test_initial_gradient_only_enhancement_output_weights():
    """alpha = W_o = 0 at init: only dy/dW_o,enh is nonzero (documented)."""
    cfg = OrfblsConfig()
    lay = cfg.layout()
    p = init_params(cfg, np.random.default_rng(0))
    grad = np.empty(lay.size)
    y = orfbls_output_and_grad(p, np.array([0.3, -0.2, 0.5, 0.1]), 0.0, cfg.dims(), grad)
    assert y == 0.0
    mask = np.zeros(lay.size, bool)
    mask[lay.W_o_enh] = True
    assert np.all(grad[~mask] == 0.0)
    assert np.all(grad[mask] != 0.0)


# ---------------------------------------------------------------------------
# recurrence
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("act", ["tanh", "sigmoid"])
def test_recurrence_through_W_out(act):
    cfg = cfg_for(0, act)
    lay = cfg.layout()
    dims = cfg.dims()
    rng = np.random.default_rng(11)
    p = random_params(cfg, rng)
    x = rng.uniform(-1, 1, 4)
    ys = [orfbls_output(p, x, yp, dims) for yp in (-1.0, 0.0, 0.5, 2.0)]
    assert len(set(ys)) == 4
    # reference agrees on the dependence
    assert ys[2] == pytest.approx(reference_forward(p, x, 0.5, cfg)[0], rel=1e-12)
    p[lay.W_out] = 0.0
    ys0 = [orfbls_output(p, x, yp, dims) for yp in (-1.0, 0.0, 0.5, 2.0)]
    assert ys0[0] == ys0[1] == ys0[2] == ys0[3]
    grad = np.empty(lay.size)
    orfbls_output_and_grad(p, x, 0.0, dims, grad)
    assert np.all(grad[lay.W_out] == 0.0)       # dy/dW_out = g * y_prev = 0


# ---------------------------------------------------------------------------
# normalisation
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("order_act", ["tanh", "sigmoid"])
def test_rule_weights_sum_to_one(order_act):
    cfg = OrfblsConfig(activation=order_act)
    lay = cfg.layout()
    dims = cfg.dims()
    rng = np.random.default_rng(3)
    p = random_params(cfg, rng)
    p[lay.alpha] = 1.0
    p[lay.W_o_def] = 1.0
    p[lay.W_o_enh] = 0.0
    for _ in range(10):
        x = rng.uniform(-2, 2, 4)
        assert orfbls_output(p, x, 0.3, dims) == pytest.approx(cfg.n_subsystems, abs=1e-12)


def test_all_underflow_case_is_exact_and_finite():
    """Input far from every rule with small sigma: every literal tau_r
    underflows to 0 (eq. 4 would be 0/0); the kernel still returns the exact
    normalised weights (sum 1, winner = nearest rule) and finite gradients."""
    cfg = OrfblsConfig(n_subsystems=1, n_rules=3, n_inputs=2, n_enhancement=2)
    lay = cfg.layout()
    dims = cfg.dims()
    p = np.zeros(lay.size)
    p[lay.c] = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0]]).ravel()
    p[lay.sigma] = 0.05
    x = np.array([30.0, 30.0])
    with np.errstate(invalid="ignore"):
        tau = np.exp(-(((x - p[lay.c].reshape(3, 2)) / 0.05) ** 2)).prod(axis=1)
    assert np.all(tau == 0.0)          # the literal formula underflows
    p[lay.alpha] = [1.0, 1.0, 1.0]
    p[lay.W_o_def] = 1.0
    assert orfbls_output(p, x, 0.0, dims) == pytest.approx(1.0, abs=1e-12)
    # the nearest rule (centre (2,2)) takes all the weight: y = alpha of rule 3
    p[lay.alpha] = [5.0, 7.0, -3.0]
    assert orfbls_output(p, x, 0.0, dims) == pytest.approx(-3.0, abs=1e-12)
    grad = np.empty(lay.size)
    orfbls_output_and_grad(p, x, 0.0, dims, grad)
    assert np.all(np.isfinite(grad))
    # non-finite input: uniform fallback, finite zero-order output
    y_inf = orfbls_output(p, np.array([np.inf, 0.0]), 0.0, dims)
    assert y_inf == pytest.approx((5.0 + 7.0 - 3.0) / 3.0, abs=1e-12)
    # NaN input propagates
    assert np.isnan(orfbls_output(p, np.array([np.nan, 0.0]), 0.0, dims))


# ---------------------------------------------------------------------------
# adaptation
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("order,act", COMBOS, ids=COMBO_IDS)
def test_learns_a_constant(order, act):
    rates = LearningRates(**{k: 50.0
                             for k in ("W_o", "W_sub", "W_out", "beta", "alpha", "c", "sigma")})
    cfg = cfg_for(order, act, learning_rates=rates)
    net = Orfbls(cfg, np.random.default_rng(1))
    x = np.array([0.4, -0.3, 0.2, 0.6])
    target = 0.7
    y = net.output(x)
    assert y == 0.0
    for _ in range(6000):
        y = net.step(x, target - y, 1e-3)     # s3 stands in for the sliding variable
    assert abs(net.output(x) - target) < 1e-3
    assert np.all(np.isfinite(net.p))


def test_positive_s3_increases_output():
    """Sign convention of (35): theta_dot = +r S3 dy/dtheta raises y for S3 > 0."""
    cfg = cfg_for(0, "tanh")
    dims = cfg.dims()
    rng = np.random.default_rng(2)
    p = random_params(cfg, rng)
    x = rng.uniform(-1, 1, 4)
    rates = rates_vector(cfg)
    grad = np.empty_like(p)
    for s3 in (1.0, -1.0):
        q = p.copy()
        y0 = orfbls_step(q, x, 0.0, s3, 1e-3, Adaptation(rates, 0.0, 0.05), dims, grad)
        y1 = orfbls_output(q, x, 0.0, dims)
        assert np.sign(y1 - y0) == np.sign(s3)


def test_leakage_pulls_parameters_to_zero():
    cfg = cfg_for(1, "tanh", sigma_min=0.05)
    lay = cfg.layout()
    dims = cfg.dims()
    rng = np.random.default_rng(4)
    p = random_params(cfg, rng)
    x = rng.uniform(-1, 1, 4)
    rates = np.full(lay.size, 2.0)
    leak, dt = 0.5, 0.01
    grad = np.empty_like(p)
    q = p.copy()
    rule = Adaptation(rates, leak, 0.05)
    orfbls_step(q, x, 0.0, 0.0, dt, rule, dims, grad)
    expected = p * (1.0 - dt * 2.0 * leak)
    expected[lay.sigma] = np.maximum(expected[lay.sigma], 0.05)
    np.testing.assert_allclose(q, expected, rtol=1e-15, atol=0)
    for _ in range(5000):
        orfbls_step(q, x, 0.0, 0.0, dt, rule, dims, grad)
    non_sigma = np.ones(lay.size, bool)
    non_sigma[lay.sigma] = False
    assert np.max(np.abs(q[non_sigma])) < 1e-9 * np.max(np.abs(p))
    np.testing.assert_array_equal(q[lay.sigma], 0.05)     # held by the floor


def test_sigma_floor_enforced():
    cfg = OrfblsConfig(sigma_min=0.2, init_sigma=0.5)
    lay = cfg.layout()
    dims = cfg.dims()
    p = init_params(cfg, np.random.default_rng(0))
    p[lay.alpha] = -1.0
    grad = np.zeros(lay.size)
    grad[lay.sigma] = -1.0
    grad[lay.alpha] = -1.0
    q = p.copy()
    adapt(q, grad, 1e3, adaptation(cfg), 1e-1)               # eq. (35) itself has no floor
    np.testing.assert_allclose(q[lay.sigma], 0.5 - 0.1 * 0.05 * 1e3)
    np.testing.assert_allclose(q[lay.alpha], -1.0 - 0.1 * 0.05 * 1e3)
    # the step floors sigma after the adaptation (here none: s3 = 0), and only sigma: alpha
    # stays below sigma_min
    r = p.copy()
    r[lay.sigma] = 0.01
    orfbls_step(r, np.zeros(4), 0.0, 0.0, 1e-1, adaptation(cfg), dims, grad)
    np.testing.assert_array_equal(r[lay.sigma], 0.2)
    np.testing.assert_array_equal(r[lay.alpha], -1.0)
    # through step with real gradients too
    net = Orfbls(OrfblsConfig(sigma_min=0.3, init_sigma=0.3,
                              learning_rates=dict(sigma=1e4, W_o=10.0)),
                 np.random.default_rng(0))
    for k in range(200):
        net.step([0.5, -0.5, 1.0, 0.0], 5.0 * (-1) ** k, 1e-2)
        assert np.all(net.p[net.layout.sigma] >= 0.3)


def test_zero_rates_leave_params_unchanged():
    zero = LearningRates(0, 0, 0, 0, 0, 0, 0)
    cfg = OrfblsConfig(learning_rates=zero, leakage=0.7)
    assert np.all(rates_vector(cfg) == 0.0)
    net = Orfbls(cfg, np.random.default_rng(9))
    p0 = net.p.copy()
    rng = np.random.default_rng(10)
    for _ in range(50):
        net.step(rng.uniform(-1, 1, 4), rng.normal() * 10, 1e-3)
    np.testing.assert_array_equal(net.p, p0)


def test_step_returns_pre_adaptation_output_and_reset():
    cfg = OrfblsConfig(learning_rates=dict(W_o=5.0))
    net = Orfbls(cfg, np.random.default_rng(0))
    x = np.array([0.1, 0.2, -0.3, 0.4])
    for _ in range(20):
        before = net.output(x)
        p_before = net.p.copy()
        y = net.step(x, 1.0, 1e-2)
        assert y == before
        assert net.y_prev == y
        assert not np.array_equal(net.p, p_before)
    net.reset()
    np.testing.assert_array_equal(net.p, init_params(cfg, np.random.default_rng(0)))
    assert net.y_prev == 0.0
    with pytest.raises(ValueError):
        net.output([1.0, 2.0])


def test_rates_vector_alignment():
    lr = LearningRates(W_o=1.0, W_sub=2.0, W_out=3.0, beta=4.0, alpha=5.0, c=6.0, sigma=7.0)
    cfg = OrfblsConfig(consequent_order=1, learning_rates=lr)
    r = rates_vector(cfg)
    for name, sl in cfg.layout().slices.items():
        assert np.all(r[sl] == getattr(lr, name)), name
    assert r.shape == (cfg.layout().size,)
    assert OrfblsConfig(learning_rates={"c": 0.5}).learning_rates == LearningRates(c=0.5)
    assert np.all(rates_vector(OrfblsConfig()) == 0.05)


# ---------------------------------------------------------------------------
# initialisation / determinism
# ---------------------------------------------------------------------------
def test_init_params_deterministic_and_documented_values():
    cfg = OrfblsConfig()
    lay = cfg.layout()
    a = init_params(cfg, np.random.default_rng(42))
    b = init_params(cfg, np.random.default_rng(42))
    c = init_params(cfg, np.random.default_rng(43))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert np.all(a[lay.alpha] == 0.0) and np.all(a[lay.W_o] == 0.0)
    assert np.all(a[lay.sigma] == cfg.init_sigma)
    for name in ("W_sub", "beta", "W_out"):
        v = a[lay.slices[name]]
        assert np.all(np.abs(v) <= cfg.init_weight_scale) and np.std(v) > 0
    cc = a[lay.c].reshape(cfg.n_subsystems, cfg.n_rules, cfg.n_inputs)
    spread, M = cfg.init_center_spread, cfg.n_rules
    shift = cc - np.linspace(-spread, spread, M)[None, :, None]
    assert np.all(np.abs(shift) <= spread / M)
    assert np.allclose(shift, shift[:, :1, :])                 # one shift per (s, i)
    assert len({tuple(cc[s].ravel()) for s in range(cfg.n_subsystems)}) == cfg.n_subsystems
    # rules of a subsystem are ordered centres
    assert np.all(np.diff(cc, axis=1) > 0)
    # output starts at 0
    assert orfbls_output(a, np.ones(4), 0.0, cfg.dims()) == 0.0


# ---------------------------------------------------------------------------
# config validation
# ---------------------------------------------------------------------------
BAD_CONFIGS = [
    (dict(n_inputs=0), "n_inputs"),
    (dict(n_inputs=2.0), "n_inputs"),
    (dict(n_subsystems=-1), "n_subsystems"),
    (dict(n_rules=0), "n_rules"),
    (dict(n_enhancement=0), "n_enhancement"),
    (dict(consequent_order=2), "consequent_order"),
    (dict(activation="relu"), "activation"),
    (dict(learning_rates=LearningRates(W_o=-0.1)), "learning_rates.W_o"),
    (dict(learning_rates={"sigma": -1.0}), "learning_rates.sigma"),
    (dict(learning_rates={"c": float("nan")}), "learning_rates.c"),
    (dict(learning_rates={"gamma": 1.0}), "learning_rates"),
    (dict(learning_rates=0.05), "learning_rates"),
    (dict(sigma_min=0.0), "sigma_min"),
    (dict(sigma_min=float("inf")), "sigma_min"),
    (dict(leakage=-0.1), "leakage"),
    (dict(leakage=float("nan")), "leakage"),
    (dict(input_scale=(1.0, 1.0, 1.0)), "input_scale"),
    (dict(input_scale=(1.0, 1.0, 1.0, 0.0)), "input_scale"),
    (dict(input_scale=(1.0, 1.0, 1.0, float("inf"))), "input_scale"),
    (dict(init_center_spread=-1.0), "init_center_spread"),
    (dict(init_sigma=0.0), "init_sigma"),
    (dict(init_sigma=0.01), "init_sigma"),           # below sigma_min
    (dict(init_weight_scale=float("nan")), "init_weight_scale"),
]


@pytest.mark.parametrize("kwargs,field", BAD_CONFIGS, ids=[f for _, f in BAD_CONFIGS])
def test_config_validation(kwargs, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        OrfblsConfig(**kwargs)


def test_config_defaults():
    cfg = OrfblsConfig()
    assert (cfg.n_inputs, cfg.n_subsystems, cfg.n_rules, cfg.n_enhancement) == (4, 5, 3, 5)
    assert cfg.input_scale == (1.0, 1.0, 1.0, 1.0)
    assert OrfblsConfig(n_inputs=2, input_scale=[2, 3]).input_scale == (2.0, 3.0)
    assert cfg.learning_rates == LearningRates()
    assert ACTIVATIONS[cfg.activation] == 0 and cfg.sigma_min == 0.05 and cfg.leakage == 0.0
