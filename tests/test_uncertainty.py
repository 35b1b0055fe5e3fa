"""Ground truth of the learner: xi_true sits exactly in the slot each law's xi_hat cancels.

The check is the discrete sliding dynamics of the logged run: for the IHSMC
``(S3_k+1 - S3_k)/dt = -k4 S3 - k5 tanh(S3/w) + xi - xi_hat + Gamma (u_applied - u_cmd)``, for the
BSMC the same with ``s`` and an extra ``-z3``. With xi_true the residual is a small fraction of
xi (discretisation and the neighbours' acceleration lag); with a wrong slot it is not.
"""

import numpy as np
import pytest

from iasbrr_bringup.metrics import estimation
from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import load_scenario
from iasbrr_control.ihsmc import DIAG_NAMES
from iasbrr_control.uncertainty import lumped, slot_weights

IDX = {name: k for k, name in enumerate(DIAG_NAMES)}
WARM = 20           # steps: the first, saturated periods are left out


def _sliding_residual(result, xi):
    sc = result.scenario
    d = result.diag
    gains = sc.controller.gains if sc.controller.law == "ihsmc" else sc.controller.bsmc
    s = d[..., IDX["S3"]]
    u_cmd = d[..., IDX["u_eq"]] + d[..., IDX["u_sw"]] + d[..., IDX["u_xi"]]
    k5 = gains.k5
    if getattr(gains, "k5_initial", 0.0):                     # the schedule of switching_gain
        k5 = gains.k5 + (gains.k5_initial - gains.k5) * np.exp(-result.t / gains.k5_decay)
        k5 = k5[:, None, None]
    pred = (-gains.k4 * s - k5 * np.tanh(s / gains.sgn_width) + xi - result.xi_hat
            + d[..., IDX["Gamma"]] * (result.u - u_cmd))
    if sc.controller.law == "bsmc":
        pred -= d[..., IDX["e1"]] - d[..., IDX["S2"]]          # -z3, z3 = theta - theta_f
    ds = np.diff(s, axis=0) / sc.dt
    return (ds - pred[:-1])[WARM:]


# Ours: bounded surfaces and the switching-gain schedule; xi's weight carries the bound's slope.
BOUNDED = {"name": "orfbls_ihsmc", "gains": {"e3_bound": 0.05, "e4_bound": 0.05,
                                             "k5_initial": 8.0, "k5_decay": 1.0}}


@pytest.fixture(scope="module", params=[{"name": "orfbls_ihsmc"}, {"name": "bsmc"}, BOUNDED],
                ids=["orfbls_ihsmc", "bsmc", "bounded"])
def run(request):
    sc = load_scenario("p2p", {"duration": 4.0, "controller": request.param})
    return simulate(sc)


def _rms(a):
    return float(np.sqrt(np.mean(a ** 2)))


def test_xi_true_closes_the_discrete_sliding_dynamics(run):
    xi = run.xi_true
    assert xi.shape == run.xi_hat.shape == (run.steps_done, run.scenario.n, 2)
    scale = _rms(xi[WARM:])
    assert scale > 0.05                                  # the shipped plant is uncertain
    assert _rms(_sliding_residual(run, xi)) < 0.08 * scale
    assert _rms(_sliding_residual(run, np.zeros_like(xi))) > 0.5 * scale


def test_a_wrong_slot_breaks_the_identity(run):
    """Only the tilt row (the BSMC's slot) for the IHSMC, the IHSMC's weights for the BSMC."""
    sc = run.scenario
    if sc.controller.law == "ihsmc":
        wrong = lumped(run.model_residual, 0.0)
    else:
        w = slot_weights("ihsmc", sc.controller.gains.as_array(), sc.graph.S, run.diag)
        wrong = lumped(run.model_residual, w)
    right = _rms(_sliding_residual(run, run.xi_true))
    assert _rms(_sliding_residual(run, wrong)) > 3 * right


def test_switching_sign_policy_flips_the_weight():
    sc = load_scenario("p2p", {"duration": 1.0, "controller": {
        "name": "ihsmc", "gains": {"sign_policy": "switching"}}})
    diag = np.zeros((2, sc.n, 2, len(DIAG_NAMES)))
    diag[0, :, :, IDX["S2"]], diag[0, :, :, IDX["e4"]] = 1.0, -1.0
    w = slot_weights("ihsmc", sc.controller.gains.as_array(), sc.graph.S, diag)
    k3 = sc.controller.gains.k3
    np.testing.assert_allclose(w[0], -k3 * np.diag(sc.graph.S)[:, None] * np.ones((1, 2)))
    np.testing.assert_allclose(w[1], +k3 * np.diag(sc.graph.S)[:, None] * np.ones((1, 2)))


def test_estimation_report():
    t = np.arange(400) * 0.01
    truth = np.sin(t)[:, None, None] * np.ones((1, 2, 2))
    good = estimation(t, truth.copy(), truth, ("a", "b"))
    assert good["r2_mean"] == pytest.approx(1.0)
    assert good["robots"][0]["x"]["nrmse"] == pytest.approx(0.0)
    assert good["robots"][1]["y"]["corr"] == pytest.approx(1.0)
    none = estimation(t, np.zeros_like(truth), truth, ("a", "b"))
    assert none["robots"][0]["x"]["nrmse"] == pytest.approx(1.0)
    assert none["robots"][0]["x"]["corr"] == 0.0
    assert none["r2_mean"] < 0.0


def test_summary_and_timeseries_carry_the_truth(run, tmp_path):
    from iasbrr_bringup.inprocess import save
    report = summary(run)
    est = report["estimation"]
    assert [r["name"] for r in est["robots"]] == list(run.scenario.robot_names)
    assert set(est["robots"][0]["x"]) == {"r2", "nrmse", "corr"}
    assert {"effort", "chattering"} <= set(report["metrics"])
    with np.load(save(run, tmp_path)) as data:
        np.testing.assert_array_equal(data["xi_true"], run.xi_true)
        np.testing.assert_array_equal(data["xi_hat"], run.xi_hat)
