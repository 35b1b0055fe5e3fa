"""The learning study (scripts/learning_study.py): its cases, ratios and JSON contract."""

import math
import subprocess
import sys

from iasbrr_studies.learning_study import (Case, UNCERTAINTIES, case_scenario, run_case,
                                           study_cases, with_ratios)

from _infra import ROOT

SCRIPT = str(ROOT / "scripts" / "learning_study.py")


def test_grid_has_a_baseline_for_every_learner_case():
    cases = study_cases(tasks=("p2p",))
    learners = [c for c in cases if c.controller == "orfbls_ihsmc" and c.setup == "learning"]
    for c in learners:
        assert any(b.controller == "ihsmc" and b.k5_scale == c.k5_scale
                   and b.uncertainty == c.uncertainty for b in cases)
    assert {c.uncertainty for c in cases} == set(UNCERTAINTIES)


def test_cases_patch_what_they_say():
    sc = case_scenario(Case("line", "orfbls_ihsmc", "learning", 100.0, 0.1, "all"))
    assert sc.controller.gains.k5 == 0.55
    assert sc.controller.orfbls.learning_rates.W_o == 5.0
    assert sc.controller.orfbls.learning_rates.c == 0.05          # centres keep the paper's
    assert sc.uncertainty.body_mass == 0.5
    assert len(sc.uncertainty.disturbances) == 2 * sc.n            # slope + body torque
    paper = case_scenario(Case("line", "orfbls_ihsmc", "paper", 1.0, 1.0, "shipped"))
    assert paper.controller.gains.k5 == 5.5 and paper.controller.gains.lean_reference == "none"


def test_ratios_against_the_estimator_free_run():
    rows = [run_case(Case("p2p", c, "learning", r, 0.001, "shipped"), duration=0.3)
            for c, r in (("ihsmc", math.nan), ("orfbls_ihsmc", 1000.0))]
    (r,) = with_ratios(rows)
    assert r["itae_ratio"] == r["ITAE"] / rows[0]["ITAE"]
    assert math.isnan(rows[0]["r2"]) and math.isfinite(r["r2"])


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, "--out", str(tmp_path), "--tasks", "square"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("error: --tasks")
