"""Delay compensation (iasbrr_control.predictor): identity at zero delay, exact on the nominal
model, and a smaller error than the stale input on a delayed closed-loop trajectory."""

import numpy as np
import pytest

from iasbrr_bringup.inprocess import simulate
from iasbrr_bringup.scenario import load_scenario
from iasbrr_control.predictor import StatePredictor, extrapolate_rows, extrapolate_state
from iasbrr_sim.model import STATE_V, STATE_X, preset
from iasbrr_sim.plant import PlantWorkspace

DT = 1.0 / 200.0
P_NOM = preset("kugle").as_array()


@pytest.fixture(scope="module")
def closed_loop():
    """A real closed-loop run of p2p at 200 Hz on the uncertain plant (friction, gyro, masses)."""
    sc = load_scenario("p2p", {"control_rate": 200.0, "duration": 3.0})
    result = simulate(sc)
    assert not result.fell
    return sc, result


def test_zero_age_is_the_identity():
    rng = np.random.default_rng(1)
    state = rng.normal(size=(2, 4))
    pred = StatePredictor(P_NOM, DT, cmd_delay=0)
    pred.record(0, np.array([0.3, -0.2]))
    out = pred.predict(state, 7, 7, pred.cmd_delay())
    assert out is not state and np.array_equal(out, state)
    assert np.array_equal(extrapolate_state(state, np.array([1.0, 2.0]), 0.0), state)
    rows = rng.normal(size=(3, 2))
    assert np.array_equal(extrapolate_rows(rows, 0.0), rows)


def test_exact_on_the_nominal_model():
    """A nominal plant driven by commands that arrive ``d`` periods late: predicting from the
    state of period k_s over the periods up to k + d with the issued commands gives the
    plant's state of period k + d bit for bit (same kernel, same commands)."""
    d, steps = 3, 60
    rng = np.random.default_rng(2)
    issued = 0.05 * rng.normal(size=(steps, 2))
    x = np.zeros((1, 2, 4))
    x[0, :, 1] = [0.02, -0.01]
    ws, log = PlantWorkspace(1), [x[0].copy()]
    for j in range(steps + d):
        u = issued[j - d] if 0 <= j - d < steps else np.zeros(2)
        ws.step(P_NOM[None], np.zeros(1), x, u[None].copy(), DT, 2)
        log.append(x[0].copy())
    pred = StatePredictor(P_NOM, DT, substeps=2, cmd_delay=d)
    for k in range(steps):
        pred.record(k, issued[k])
    for k_s in range(0, steps, 2):                # every other measurement arrives
        pred.observe(log[k_s], k_s, d)
    assert not np.any(pred.residual)                 # the nominal model has no mismatch
    for k_s, k in [(0, 0), (10, 14), (30, 31), (50, 59)]:
        out = pred.predict(log[k_s], k_s, k + d, pred.cmd_delay())
        assert np.array_equal(out, log[k + d]), (k_s, k)


def test_missed_ticks_hold_the_previous_command():
    """Ticks the controller missed (no command issued) count as the previous command held, as
    the plant holds it; before the first command the plant had zero."""
    pred = StatePredictor(P_NOM, DT, cmd_delay=1)
    pred.record(3, np.array([0.5, -0.5]))
    pred.record(40, np.array([1.0, 2.0]))           # the controller stalled for 36 ticks
    assert np.array_equal(pred.applied(3, 1), np.zeros(2))
    assert np.array_equal(pred.applied(4, 1), [0.5, -0.5])
    assert np.array_equal(pred.applied(40, 1), [0.5, -0.5])
    assert np.array_equal(pred.applied(41, 1), [1.0, 2.0])
    assert np.array_equal(pred.applied(45, 1), [1.0, 2.0])     # the latest is still held


def test_forward_delay_estimate_follows_the_own_state_age():
    pred = StatePredictor(P_NOM, DT)
    assert pred.cmd_delay() == 1                    # realtime: one period at least
    for age in [4, 3, 4, 4, 5, 4, 3]:
        pred.observe_age(age)
    assert pred.cmd_delay() == 5
    assert StatePredictor(P_NOM, DT, cmd_delay=2).cmd_delay() == 2
    with pytest.raises(ValueError, match="predictor.cmd_delay"):
        StatePredictor(P_NOM, DT, cmd_delay=-1)


@pytest.mark.parametrize("age, d", [(4, 5), (6, 7)])
def test_prediction_beats_the_stale_state_on_a_delayed_trajectory(closed_loop, age, d):
    """On the uncertain plant's closed-loop trajectory, the own state predicted over the age of
    the measurement plus the forward delay (nominal model, issued commands, filtered residual)
    is far closer to the truth at k + d than the stale measurement; without the residual the
    model mismatch makes the predicted rates worse than the stale ones."""
    sc, res = closed_loop
    for robot in range(sc.n):
        pred = StatePredictor(preset(sc.nominal_name).as_array(), DT, cmd_delay=d)
        err_pred, err_stale = [], []
        for k in range(res.u.shape[0] - d):
            pred.record(k + d, res.u[k, robot])     # u applied in period k, issued d earlier
        for k in range(res.u.shape[0] - d):
            k_s = k - age
            if k_s < 0:
                continue
            pred.observe(res.state[k_s, robot], k_s, d)       # the measurement arriving now
            if k < age + 20:
                continue
            truth = res.state[k + d, robot]
            out = pred.predict(res.state[k_s, robot], k_s, k + d, d)
            err_pred.append(np.abs(out - truth).max(axis=0))
            err_stale.append(np.abs(res.state[k_s, robot] - truth).max(axis=0))
        # position, tilt: at least 10x better; velocity, tilt rate (where the model mismatch
        # acts directly) at least 1.5x, in the mean and the median
        for stat in (np.mean, np.median):
            p, s = stat(err_pred, axis=0), stat(err_stale, axis=0)
            factor = np.array([10, 10, 1.5, 1.5])
            assert np.all(p < s / factor), (robot, stat.__name__, p, s)


def test_neighbour_extrapolation_beats_the_stale_state(closed_loop):
    """A neighbour's state moved over its age with its velocity and its backward-differenced
    acceleration is closer to the truth in position and velocity than the stale one."""
    sc, res = closed_loop
    age = 9
    err_ex, err_stale = [], []
    for k in range(age + 20, res.u.shape[0], 3):
        k_s = k - age
        s, s_prev = res.state[k_s, 1], res.state[k_s - 1, 1]
        accel = (s[:, STATE_V] - s_prev[:, STATE_V]) / DT
        truth = res.state[k, 1]
        out = extrapolate_state(s, accel, age * DT)
        cols = [STATE_X, STATE_V]
        err_ex.append(np.abs(out - truth)[:, cols].max(axis=0))
        err_stale.append(np.abs(s - truth)[:, cols].max(axis=0))
    assert np.all(np.mean(err_ex, axis=0) < 0.5 * np.mean(err_stale, axis=0))


def test_reference_rows_extrapolate_a_parabola_exactly():
    a, v0, p0, tau = np.array([0.3, -0.1]), np.array([1.0, 0.5]), np.array([2.0, -1.0]), 0.04
    rows = np.stack([p0, v0, a])
    out = extrapolate_rows(rows, tau)
    assert np.allclose(out[0], p0 + v0 * tau + 0.5 * a * tau ** 2, rtol=0, atol=1e-15)
    assert np.allclose(out[1], v0 + a * tau, rtol=0, atol=1e-15)
    assert np.array_equal(out[2], a)
