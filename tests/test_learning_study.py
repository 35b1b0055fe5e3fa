"""The learning study (scripts/learning_study.py): its cases, ratios and JSON contract."""

import math
import subprocess
import sys

import numpy as np
import pytest

from iasbrr_bringup.inprocess import simulate
from iasbrr_bringup.metrics import ESTIMATION_WARMUP_S
from iasbrr_sim.model import STATE_X
from iasbrr_studies import learning_study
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


def _itae(result) -> float:
    """ITAE of a run from its raw tapes: sum over robots and planes of int t |x - x_ref| dt."""
    f = result.t[:, None, None] * np.abs(result.state[:, :, :, STATE_X] - result.reference)
    dt = result.t[1] - result.t[0]
    return float(dt * (f.sum(axis=0) - 0.5 * (f[0] + f[-1])).sum())


def _r2_mean(result) -> float:
    """Mean over robots and planes of 1 - mse(xi_hat - xi) / var(xi), after the warm-up."""
    keep = result.t >= ESTIMATION_WARMUP_S
    hat, truth = result.xi_hat[keep], result.xi_true[keep]
    return float(np.mean(1.0 - ((hat - truth) ** 2).mean(axis=0) / truth.var(axis=0)))


def test_ratios_and_fit_against_the_raw_runs(monkeypatch):
    """The study's ITAE ratio and r2 are those of its runs' time series, and on the p2p
    learning case the estimator both tracks the uncertainty and lowers the ITAE (12 s: past
    the first seconds, where the decaying switching gain carries the estimator-free run too)."""
    raw = []

    def keep(sc):
        raw.append(simulate(sc))
        return raw[-1]
    monkeypatch.setattr(learning_study, "simulate", keep)
    rows = [run_case(Case("p2p", c, "learning", r, 0.001, "shipped"), duration=12.0)
            for c, r in (("ihsmc", math.nan), ("orfbls_ihsmc", 1000.0))]
    (r,) = with_ratios(rows)
    baseline, learner = raw
    assert not np.any(baseline.xi_hat)                                  # no estimator
    assert math.isnan(rows[0]["r2"])
    ratio = _itae(learner) / _itae(baseline)
    assert r["itae_ratio"] == pytest.approx(ratio, rel=1e-6)
    assert r["r2"] == pytest.approx(_r2_mean(learner), rel=1e-6)
    assert ratio < 0.5 and _r2_mean(learner) > 0.8


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, "--out", str(tmp_path), "--tasks", "square"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.strip().splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith("error: --tasks")
