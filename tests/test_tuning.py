"""The one tuning procedure every controller gets (`iasbrr_studies.tuning`)."""

import math
import subprocess
import sys

import pytest
import yaml

from iasbrr_bringup.scenario import load_scenario
from iasbrr_sim.model import planar_bg
from iasbrr_studies import tuning
from iasbrr_studies.engine import Engine
from iasbrr_studies.cases import TUNABLE, controller_overrides, load_tuned, tuned_space
from iasbrr_studies.tuning import (GATE, gate_names, load_record, objective, pooled_starts,
                                   regated, save_tuned, tune)
from iasbrr_control.laws import CONTROLLERS

from _infra import ROOT


@pytest.fixture
def without_drawn_gate(monkeypatch):
    """The search's mechanics without the drawn gate cases (up to 36 runs of 4-12 robots per
    evaluation); `test_the_drawn_gate_refuses_gains_that_topple_a_team_the_shipped_gains_keep_up`
    tests the cases."""
    monkeypatch.setattr(tuning, "DRAWN_GATE", ())


def test_every_controller_searches_its_laws_gains_but_those_its_design_fixes():
    sc = load_scenario("p2p")
    for name, spec in CONTROLLERS.items():
        section, names = tuned_space(name)
        assert section == TUNABLE[spec.law][0] and set(names) <= set(TUNABLE[spec.law][1])
        obj = sc.controller.gains if section == "gains" else getattr(sc.controller, section)
        assert all(isinstance(getattr(obj, n), float) for n in names)
        fixed = spec.settings.get(section, {})
        assert set(names) | (set(TUNABLE[spec.law][1]) & set(fixed)) == set(TUNABLE[spec.law][1])
    assert "k5" not in tuned_space("orfbls_ihsmc_ff")[1]        # residual-sized by design
    assert "k5" in tuned_space("orfbls_ihsmc_ff_k5")[1]


def test_objective_is_the_mean_log_index_and_a_fall_is_infinite(without_drawn_gate):
    good = objective("bsmc_lean", {}, tasks=("p2p",))
    m = good.metrics["p2p"]
    assert good.score == pytest.approx(
        sum(math.log(m[k]) for k in ("ISE", "IAE", "ITAE", "ITSE")) / 4)
    fell = objective("bsmc", {"tilt_max": 0.45}, tasks=("p2p",))   # shipped model errors
    assert fell.score == math.inf and "fell" in fell.note


def test_the_gate_holds_sensor_noise_and_the_large_team():
    assert ("team_12", "p2p") in GATE
    assert {task for case, task in GATE if case == "noise"} == {"p2p", "line", "circle"}
    # The BSMC's shipped gains pass the 3-robot tasks, but with sensor noise their differenced
    # neighbour accelerations leave the formation far off: the gate refuses them.
    refused = objective("bsmc", {}, tasks=("p2p",))
    assert refused.metrics["p2p"] and refused.score == math.inf
    assert refused.note.startswith("noise on p2p: final formation error")


def test_the_drawn_gate_refuses_gains_that_topple_a_team_the_shipped_gains_keep_up(
        monkeypatch):
    """Gains an earlier gate let through (they pass the tasks and the fixed gate) topple the
    drawn four-robot p2p chain gate_09, which the paper's gains keep up; the paper's gains
    topple the six-robot tree gate_30, so that case asks nothing of ihsmc."""
    monkeypatch.setattr(tuning, "GATE", ())
    chain, tree = (case for case in tuning.DRAWN_GATE if case.name.startswith(("gate_09_",
                                                                               "gate_30_")))
    monkeypatch.setattr(tuning, "DRAWN_GATE", (chain, tree))
    assert chain.name.startswith("gate_09_p2p_chain") and tree.name.startswith("gate_30_p2p_tree")
    assert tuning.shipped_survivors("ihsmc", Engine()) == (chain,)
    toppling = {"k1": 2.67076, "k2": 0.641587, "k3": 0.76217, "k4": 4.44278, "k5": 9.90344}
    refused = objective("ihsmc", toppling, tasks=("p2p",))
    assert refused.score == math.inf and refused.note.startswith(f"{chain.name}: fell at ")
    paper = objective("ihsmc", {}, tasks=("p2p",))
    assert math.isfinite(paper.score), paper.note


def test_search_is_seeded_starts_at_the_shipped_gains_and_keeps_the_best(
        tmp_path, without_drawn_gate):
    a = tune("bsmc_lean", budget=3, seed=4, tasks=("p2p",))
    b = tune("bsmc_lean", budget=3, seed=4, tasks=("p2p",))
    assert [e.gains for e in a] == [e.gains for e in b]
    shipped = load_scenario("p2p").controller.bsmc
    assert a[0].gains == {n: getattr(shipped, n) for n in TUNABLE["bsmc"][1]}
    path = save_tuned("bsmc_lean", a, tmp_path, seed=4, tasks=("p2p",))
    best = min(a, key=lambda e: e.score)
    section = load_tuned("bsmc_lean", tmp_path)
    assert section["name"] == "bsmc_lean"
    assert section["bsmc"] == pytest.approx(best.gains, rel=1e-5)
    load_scenario("p2p", {"controller": section})      # the loader accepts it
    assert path.name == "bsmc_lean.yaml" and load_tuned("bsmc", tmp_path) is None


def _vanishing_k3(sc) -> float:
    """The k3 at which Gamma = k3 s_11 b_x + b_theta of the first robot's x plane is 0."""
    b_th, _, b_x, _ = planar_bg(sc.nominal.planes[0].as_array(), 0.0, 0.0, 0.0)
    return -b_th / (sc.graph.S[0, 0] * b_x)


def test_gains_the_loader_refuses_cost_no_evaluation(monkeypatch, without_drawn_gate):
    """The first draw is given the k3 at which Gamma vanishes: the loader refuses it, and the
    search draws again instead of spending an evaluation on it."""
    k3 = _vanishing_k3(load_scenario("p2p", {"controller": {"name": "ihsmc"}}))
    calls = []

    def first_draw_refused(controller, gains, tasks, engine=None):
        if len(calls) == 1:                 # calls[0] is the shipped gains
            gains = {**gains, "k3": k3}
        calls.append(objective(controller, gains, tasks, engine))
        return calls[-1]
    monkeypatch.setattr(tuning, "objective", first_draw_refused)
    history = tune("ihsmc", budget=3, seed=1, tasks=("p2p",))
    refused = calls[1]
    assert not refused.metrics and refused.score == math.inf
    assert refused.note.startswith("controller.gains.k3: Gamma"), refused.note
    assert len(calls) == 4 and refused not in history
    assert len(history) == 3 and all(e.metrics for e in history)


def test_cli_refuses_unknown_controller():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"),
                           "--controllers", "pid"], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "unknown name 'pid'" in proc.stderr


def test_every_controller_ships_its_own_tuned_gains():
    shipped = load_scenario("p2p", {"controller": controller_overrides("orfbls_ihsmc",
                                                                       "shipped")})
    for name in CONTROLLERS:
        tuned = load_tuned(name)
        assert tuned is not None, name
        section, names = tuned_space(name)
        assert set(tuned[section]) == set(names)
        sc = load_scenario("p2p", {"controller": controller_overrides(name)})
        assert sc.controller.name == name
        obj = sc.controller.gains if section == "gains" else sc.controller.bsmc
        assert {n: getattr(obj, n) for n in names} == tuned[section]
    ff = load_scenario("p2p", {"controller": controller_overrides("orfbls_ihsmc_ff")})
    assert ff.controller.gains.k5 == CONTROLLERS["orfbls_ihsmc_ff"].settings["gains"]["k5"]
    assert load_tuned("ihsmc")["gains"]["k5"] != shipped.controller.gains.k5
    with pytest.raises(ValueError, match="--gains"):
        controller_overrides("ihsmc", "best")


def test_rounds_restart_around_the_best_and_resuming_gives_the_same_search(
        tmp_path, without_drawn_gate):
    both = tune("bsmc_lean", budget=2, rounds=2, seed=3, tasks=("p2p",))
    assert len(both) == 4
    first = tune("bsmc_lean", budget=2, seed=3, tasks=("p2p",))
    assert [e.gains for e in first] == [e.gains for e in both[:2]]
    save_tuned("bsmc_lean", first, tmp_path, seed=3, tasks=("p2p",))
    record = load_record("bsmc_lean", tmp_path)
    rest = tune("bsmc_lean", budget=2, seed=3, tasks=("p2p",), resume=record)
    for a, b in zip(rest, both[2:], strict=True):        # the file keeps 6 digits
        assert a.gains == pytest.approx(b.gains, rel=1e-5)
    path = save_tuned("bsmc_lean", rest, tmp_path / "2", seed=3, tasks=("p2p",), resumed=record)
    doc = load_record("bsmc_lean", tmp_path / "2")
    assert doc["rounds"] == 2 and doc["budget"] == 4 and path.exists()
    assert doc["best_score"] == pytest.approx(min(e.score for e in both), rel=1e-4)


def test_a_round_resumed_under_another_gate_rescores_the_shipped_and_resumed_gains(
        tmp_path, without_drawn_gate):
    first = tune("bsmc_lean", budget=2, seed=3, tasks=("p2p",))
    save_tuned("bsmc_lean", first, tmp_path, seed=3, tasks=("p2p",))
    path = tmp_path / "bsmc_lean.yaml"
    doc = yaml.safe_load(path.read_text())
    doc["tuning"]["gate"] = ["an older gate"]
    doc["tuning"]["best_score"] = -100.0          # a score no gate of today gave
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    record = load_record("bsmc_lean", tmp_path)
    assert regated(record) and not regated(load_record("bsmc_lean", tmp_path)
                                           | {"gate": gate_names()})
    rest = tune("bsmc_lean", budget=3, seed=3, tasks=("p2p",), resume=record)
    assert len(rest) == 3
    assert rest[0].gains == first[0].gains                     # the shipped gains, re-scored
    assert rest[1].gains == pytest.approx(record["gains"])    # the resumed gains, re-scored
    assert rest[0].score == pytest.approx(first[0].score)
    save_tuned("bsmc_lean", rest, tmp_path / "2", seed=3, tasks=("p2p",), resumed=record)
    out = load_record("bsmc_lean", tmp_path / "2")
    assert out["gate"] == gate_names() and out["budget"] == 5 and out["rounds"] == 2
    assert out["best_score"] == pytest.approx(min(e.score for e in rest), rel=1e-4)
    assert out["shipped_score"] == pytest.approx(rest[0].score)


def test_pooled_starts_are_the_other_tuned_optima_of_the_same_law(tmp_path):
    def write(name, section, gains, score=0.0):
        doc = {section: gains, "tuning": {"best_score": score, "budget": 1, "seed": 0,
                                          "shipped_score": score, "fell": 0}}
        (tmp_path / f"{name}.yaml").write_text(yaml.safe_dump(doc))
    ihsmc = {"k1": 2.0, "k2": 0.3, "k3": 0.8, "k4": 10.0, "k5": 5.0}
    write("orfbls_ihsmc_ff_k5", "gains", ihsmc)
    write("ihsmc", "gains", dict(ihsmc))                             # the same: left out
    write("ihsmc_ff", "gains", {**ihsmc, "k1": 3.0})
    write("orfbls_ihsmc_ff", "gains", {k: v for k, v in ihsmc.items() if k != "k5"})  # no k5
    write("orfbls_ihsmc", "gains", {**ihsmc, "k1": 9.0}, score=math.inf)             # refused
    write("bsmc_lean", "bsmc", {"c1": 1.0})                                           # other law
    assert pooled_starts("orfbls_ihsmc_ff_k5", tmp_path) == ({**ihsmc, "k1": 3.0},)
    # a controller whose design fixes k5 takes the others' gains without it (and, without k5,
    # orfbls_ihsmc_ff_k5's and ihsmc's are its own)
    assert pooled_starts("orfbls_ihsmc_ff", tmp_path) == ({"k1": 3.0, "k2": 0.3, "k3": 0.8,
                                                           "k4": 10.0},)
