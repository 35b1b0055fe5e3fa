"""The one tuning procedure every controller gets (`iasbrr_studies.tuning`)."""

import math
import subprocess
import sys

import pytest

from iasbrr_bringup.scenario import load_scenario
from iasbrr_studies.cases import TUNABLE, controller_overrides, load_tuned, tuned_dir
from iasbrr_studies.tuning import TUNED_ON, objective, save_tuned, tune
from iasbrr_control.laws import CONTROLLERS

from _infra import ROOT


def test_every_law_has_a_tuning_space_of_real_gain_fields():
    sc = load_scenario("p2p")
    for spec in CONTROLLERS.values():
        section, names = TUNABLE[spec.law]
        assert CONTROLLERS[TUNED_ON[spec.law]].law == spec.law
        obj = sc.controller.gains if section == "gains" else getattr(sc.controller, section)
        assert all(isinstance(getattr(obj, n), float) for n in names)


def test_objective_is_the_mean_log_index_and_a_fall_is_infinite():
    good = objective("bsmc", {}, tasks=("p2p",))
    m = good.metrics["p2p"]
    assert good.score == pytest.approx(
        sum(math.log(m[k]) for k in ("ISE", "IAE", "ITAE", "ITSE")) / 4)
    fell = objective("bsmc", {"tilt_max": 0.45}, tasks=("p2p",))   # shipped model errors
    assert fell.score == math.inf and "fell" in fell.note


def test_search_is_seeded_starts_at_the_shipped_gains_and_keeps_the_best(tmp_path):
    a = tune("bsmc", budget=3, seed=4, tasks=("p2p",))
    b = tune("bsmc", budget=3, seed=4, tasks=("p2p",))
    assert [e.gains for e in a] == [e.gains for e in b]
    shipped = load_scenario("p2p").controller.bsmc
    assert a[0].gains == {n: getattr(shipped, n) for n in TUNABLE["bsmc"][1]}
    path = save_tuned("bsmc", a, tmp_path, seed=4, tasks=("p2p",))
    best = min(a, key=lambda e: e.score)
    for controller in ("bsmc", "bls_bsmc", "orbls_bsmc"):     # every controller of the law
        section = load_tuned(controller, tmp_path)
        assert section["name"] == controller
        assert section["bsmc"] == pytest.approx(best.gains, rel=1e-5)
        load_scenario("p2p", {"controller": section})      # the loader accepts it
    assert path.name == "bsmc.yaml" and load_tuned("orfbls_ihsmc", tmp_path) is None


def test_gains_the_loader_refuses_cost_no_evaluation():
    """k3 large enough that Gamma vanishes is refused by the loader: it is redrawn, so every
    evaluation in the history ran the plant."""
    history = tune("ihsmc", budget=3, seed=1, tasks=("p2p",))
    assert len(history) == 3 and all(e.metrics for e in history)


def test_cli_refuses_unknown_law():
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "tune.py"), "--laws", "pid"],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and "unknown law pid" in proc.stderr


def test_the_shipped_tuned_files_give_every_controller_its_laws_gains():
    for law in TUNABLE:
        assert (tuned_dir() / f"{law}.yaml").exists()
    ihsmc = load_scenario("p2p", {"controller": controller_overrides("orfbls_ihsmc")})
    bsmc = load_scenario("p2p", {"controller": controller_overrides("bls_bsmc")})
    shipped = load_scenario("p2p", {"controller": controller_overrides("orfbls_ihsmc",
                                                                       "shipped")})
    assert ihsmc.controller.name == "orfbls_ihsmc" and bsmc.controller.name == "bls_bsmc"
    assert ihsmc.controller.gains.k5 == load_tuned("ihsmc")["gains"]["k5"] != \
        shipped.controller.gains.k5
    assert bsmc.controller.bsmc.c3 == load_tuned("bsmc")["bsmc"]["c3"]
    with pytest.raises(ValueError, match="--gains"):
        controller_overrides("ihsmc", "best")
