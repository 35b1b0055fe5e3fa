"""The in-process reference run: its accuracy targets, determinism, and the two solve forms."""

import copy
import dataclasses

import numpy as np
import pytest

from iasbrr_bringup.inprocess import simulate, summary
from iasbrr_bringup.scenario import load_scenario, parse_scenario

FINAL_ERROR_LIMIT = {"p2p": 0.02, "line": 0.02, "circle": 0.05}     # [m], final formation error


@pytest.fixture(scope="module")
def runs():
    """Each obstacle-free shipped scenario with the shipped controller (run once per module)."""
    out = {}
    for name in FINAL_ERROR_LIMIT:
        result = simulate(load_scenario(name))
        out[name] = (result, summary(result))
    return out


@pytest.mark.parametrize("name", sorted(FINAL_ERROR_LIMIT))
def test_team_stays_upright_apart_and_in_formation(runs, name):
    result, report = runs[name]
    assert result.scenario.controller.name == "orfbls_ihsmc"
    assert not report["fell"] and result.steps_done == result.scenario.steps
    assert report["max_abs_tilt_rad"] < 0.2
    assert report["min_robot_distance_m"] > 2 * result.scenario.nominal.body_radius
    assert report["final_formation_error_m"] < FINAL_ERROR_LIMIT[name]
    assert np.isfinite(result.state).all()


# The negative control of the learning claim: the same ``*_learning`` scenario with every
# learning rate at 0. The estimator still runs (the same inputs, initial weights and output in
# the same slot of the law) but cannot adapt, so only the learning differs between the two.
RATE_GROUPS = ("W_o", "W_sub", "W_out", "beta", "alpha", "c", "sigma")


def _frozen(sc):
    data = copy.deepcopy(sc.data)
    data["controller"]["orfbls"]["learning_rates"] = {group: 0.0 for group in RATE_GROUPS}
    frozen = parse_scenario(data)
    assert dataclasses.replace(frozen.controller.orfbls, learning_rates=sc.controller.orfbls
                               .learning_rates) == sc.controller.orfbls     # nothing else
    return frozen


def _nrmse(report: dict) -> float:
    est = report["estimation"]
    return float(np.mean([r[p]["nrmse"] for r in est["robots"] for p in ("x", "y")]))


@pytest.fixture(scope="module")
def learning_runs():
    """Each ``*_learning`` scenario as shipped and frozen (`_frozen`), full length."""
    out = {}
    for name in FINAL_ERROR_LIMIT:
        sc = load_scenario(f"{name}_learning")
        out[name, "learned"] = summary(simulate(sc))
        out[name, "frozen"] = summary(simulate(_frozen(sc)))
    return out


@pytest.mark.parametrize("name", sorted(FINAL_ERROR_LIMIT))
def test_learning_lowers_the_error_and_estimates_the_uncertainty(learning_runs, name):
    learned, frozen = learning_runs[name, "learned"], learning_runs[name, "frozen"]
    assert not learned["fell"] and not frozen["fell"]
    for index, most in (("ITAE", 0.5), ("ISE", 0.8)):
        ratio = learned["metrics"][index] / frozen["metrics"][index]
        assert ratio <= most, (index, ratio)
    fit, frozen_fit = learned["estimation"], frozen["estimation"]
    assert fit["r2_mean"] >= 0.8 or _nrmse(learned) <= 0.2, (fit["r2_mean"], _nrmse(learned))
    # the frozen estimate explains nothing of the uncertainty
    assert frozen_fit["r2_mean"] <= 0.05, frozen_fit["r2_mean"]


def test_same_scenario_twice_gives_identical_arrays():
    sc = load_scenario("line", {"duration": 3.0, "plant": {
        "preset": "kugle", "sensor_noise": {"x": 1e-4, "theta": 1e-4, "v": 1e-4, "omega": 1e-4}}})
    a, b = simulate(sc), simulate(sc)
    for field in ("state", "u", "motors", "diag", "reference", "leader"):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)


def test_sensor_noise_and_seed_change_the_run():
    base = {"plant": {"preset": "kugle", "sensor_noise": {"theta": 1e-3}}, "duration": 1.0}
    a = simulate(load_scenario("p2p", {**base, "seed": 1}))
    b = simulate(load_scenario("p2p", {**base, "seed": 2}))
    assert not np.array_equal(a.u, b.u)


def test_distributed_form_stays_close_to_centralised():
    """The distributed solve replaces the neighbours' simultaneous accelerations by last period's
    measured ones; on the shipped p2p run (saturated start) positions differ by about 4 mm."""
    dist = simulate(load_scenario("p2p", {"duration": 10.0}))
    cent = simulate(load_scenario("p2p", {"duration": 10.0,
                                          "controller": {"solve": "centralised"}}))
    pos = np.s_[:, :, :, 0]
    gap = np.abs(dist.state[pos] - cent.state[pos]).max()
    assert 0.0 < gap < 1e-2
    # the pinned robot has no neighbours: its own command only differs through the plant
    assert np.abs(dist.u[:, 0] - cent.u[:, 0]).max() < 0.05
    # followers differ most at the first step, where the neighbour accelerations are unknown
    follower_gap = np.abs(dist.u[:, 1:] - cent.u[:, 1:]).max(axis=(1, 2))
    assert follower_gap.argmax() < 10 and follower_gap[1000:].max() < 0.05


def test_a_fall_stops_the_run_and_is_reported():
    sc = load_scenario("p2p", {"duration": 5.0, "fall_limit": 0.03})
    result = simulate(sc)
    assert result.fell and result.steps_done < sc.steps
    report = summary(result)
    assert report["fell"] and report["steps"] == result.steps_done
