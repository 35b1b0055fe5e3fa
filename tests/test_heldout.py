"""The held-out family (iasbrr_studies.heldout) and scripts/validate_gains.py."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from formation_leader.trajectory import trajectory_from_dict, triangle_offsets
from iasbrr_bringup.scenario import load_scenario
from iasbrr_studies import tuning
from iasbrr_studies.cases import NOISE, TASKS, scenario_data
from iasbrr_studies.engine import EngineConfig, map_runs
from iasbrr_studies.heldout import (FORMATIONS, GATE_SEED, GRAPHS, MAX_DEPTH, N_CASES, SEED,
                                    case_scenario, draw_case, family, run_case, run_key,
                                    summarise, table_markdown, write_family)

from _infra import ROOT

SCRIPT = str(ROOT / "scripts" / "validate_gains.py")
FAMILY = family()


def test_the_family_is_deterministic_and_each_case_stands_alone():
    assert len(FAMILY) == N_CASES
    again = family()
    assert [c.data for c in again] == [c.data for c in FAMILY]
    assert draw_case(SEED, 17).data == FAMILY[17].data            # not tied to the count
    assert family(SEED, 3) == FAMILY[:3]
    assert family(GATE_SEED, 3)[0].data != FAMILY[0].data


def _depths(graph: dict, names: list[str]) -> dict:
    parents = {}
    for src, dst, _ in graph["edges"]:
        parents.setdefault(dst, []).append(src)
    depth = {name: 1 for name in graph["pinned"]}
    for _ in names:
        for name in names:
            if name not in depth:
                known = [depth[p] for p in parents.get(name, []) if p in depth]
                if known:
                    depth[name] = min(known) + 1
    return depth


def test_the_family_stays_within_its_stated_ranges():
    shipped = scenario_data("p2p")["plant"]["uncertainty"]
    assert {c.task for c in FAMILY} == set(TASKS)
    assert {c.graph for c in FAMILY} == set(GRAPHS)
    assert {c.formation for c in FAMILY} == set(FORMATIONS)
    assert {c.noise for c in FAMILY} == {True, False}
    assert 4 == min(c.n for c in FAMILY) and max(c.n for c in FAMILY) <= 12
    assert max(c.n for c in FAMILY) > MAX_DEPTH                     # trees are larger
    for c in FAMILY:
        d = c.data
        names = [r["name"] for r in d["robots"]]
        assert len(names) == c.n
        offsets = np.array([d["formation"]["offsets"][n] for n in names])
        gaps = [np.hypot(*(a - b)) for i, a in enumerate(offsets) for b in offsets[i + 1:]]
        assert min(gaps) >= 0.8 - 1e-9 and np.allclose(offsets.mean(axis=0), 0.0)
        start = trajectory_from_dict(d["trajectory"]).sample(np.zeros(1))[0][0]
        assert np.allclose(start, 0.0)
        for r, f in zip(d["robots"], offsets):
            assert np.hypot(*(np.array(r["initial"]["position"]) - f)) <= 1.5
            assert np.hypot(*r["initial"]["tilt"]) <= 0.5 * d["fall_limit"]
        assert max(_depths(d["graph"], names).values()) <= MAX_DEPTH
        assert len(_depths(d["graph"], names)) == c.n                # all reach the leader
        unc = d["plant"]["uncertainty"]
        assert abs(unc["body_mass"]) <= 0.4 and abs(unc["com_height"]) <= 0.15
        assert 0.0 <= unc["gyro_momentum"] <= 2 * shipped["gyro_momentum"]
        for k, v in unc["friction"].items():
            assert 0.0 <= v <= (5 if k != "coulomb_eps" else 1) * shipped["friction"][k] + 1e-12
        assert d["plant"]["sensor_noise"] == (NOISE if c.noise else {k: 0.0 for k in NOISE})


def test_no_case_is_a_tuning_or_gate_case():
    for c in FAMILY:
        assert c.n >= 4 and c.data["formation"]["shape"] == "offsets"
        offsets = np.array(list(c.data["formation"]["offsets"].values()))
        assert not np.allclose(offsets, triangle_offsets(c.n))
    assert tuning.DRAWN_GATE, "the gate holds cases of the held-out generator"
    family_data = [c.data for c in FAMILY]
    for case in tuning.DRAWN_GATE:
        assert case.name.startswith("gate_") and case.data not in family_data


def test_every_case_loads_from_its_file_as_simulate_py_would(tmp_path):
    paths = write_family(FAMILY, tmp_path)
    assert [p.stem for p in paths] == [c.name for c in FAMILY]
    for case, path in zip(FAMILY, paths):
        sc = load_scenario(path)
        assert sc.n == case.n and sc.controller.name == "orfbls_ihsmc"
        assert sc.data == case_scenario(case, "orfbls_ihsmc", "shipped").data


def test_gain_sets_reach_the_controller():
    case = FAMILY[0]
    tuned = case_scenario(case, "ihsmc", "tuned").controller.gains
    shipped = case_scenario(case, "ihsmc", "shipped").controller.gains
    learning = case_scenario(case, "ihsmc", "learning").controller.gains
    assert shipped.k1 == 2.0 and tuned.k1 != shipped.k1
    assert learning.k5 == 0.0055 and learning.lean_reference == "filtered"
    assert learning.e3_bound > 0 and learning.e4_bound > 0 and learning.k5_initial > learning.k5


# Held-out cases the paper's sliding surfaces topple within half a second: a four-robot chain
# (p2p, wedge) whose second robot starts 1 m off, and a five-robot chain on a circle.
TOPPLED = (18, 47)
PAPER_SURFACES = {"e3_bound": 0.0, "e4_bound": 0.0, "k5_initial": 0.0}


@pytest.mark.parametrize("k", TOPPLED)
def test_the_learning_design_stays_up_where_the_paper_surfaces_fall(k):
    """The bounded surfaces and the decaying switching gain are what keeps the team up."""
    case = FAMILY[k]
    safe = run_case((case, "orfbls_ihsmc", "learning", {"duration": 3.0}))
    paper = run_case((case, "orfbls_ihsmc", "learning",
                      {"duration": 3.0, "controller": {"gains": PAPER_SURFACES}}))
    assert paper["fell"] and paper["fall_time_s"] < 1.0
    assert not safe["fell"]


def test_the_engine_gives_the_runs_in_case_order(tmp_path):
    """Through the study engine (its cluster equals serial: tests/test_engine.py), cached."""
    items = [(c, "ihsmc", "shipped", {"duration": 0.2}) for c in FAMILY[:3]]
    config = EngineConfig(jobs=1, cache=tmp_path, progress=False)
    rows = map_runs(run_case, items, config=config, key=run_key)
    assert rows == [run_case(item) for item in items]
    assert [r["case"] for r in rows] == [c.name for c in FAMILY[:3]]
    assert len(list(tmp_path.iterdir())) == 3
    assert map_runs(run_case, items, config=config, key=run_key) == rows


def test_summary_counts_falls_formation_and_ihsmc_comparison():
    def row(case, name, fell, itae, err=0.01):
        return {"case": case, "controller": name, "fell": fell, "ITAE": itae,
                "final_formation_error_m": err, "in_formation": not fell and err < 0.05}
    rows = [row("heldout_00_a", "ihsmc", False, 2.0), row("heldout_00_a", "x", False, 1.0),
            row("heldout_01_b", "ihsmc", True, 9.0), row("heldout_01_b", "x", False, 3.0, 0.2),
            row("heldout_02_c", "ihsmc", False, 1.0), row("heldout_02_c", "x", True, 0.5)]
    base, mine = summarise(rows)
    assert base == {"controller": "ihsmc", "cases": 3, "falls": 1, "in_formation": 2,
                    "ITAE_median": 1.5, "ITAE_below_ihsmc": None}
    assert mine["falls"] == 1 and mine["in_formation"] == 1 and mine["ITAE_median"] == 2.0
    assert math.isclose(mine["ITAE_below_ihsmc"], 2 / 3)
    shipped = [dict(r, fell=False) for r in rows]
    table = table_markdown([{"gains": "tuned", "cases": rows, "summary": summarise(rows)},
                            {"gains": "shipped", "cases": shipped,
                             "summary": summarise(shipped)}])
    assert "| x | tuned | 3 | 1 | 1 | 2 | 67% | 02 |" in table


def test_script_prints_the_documented_json_and_writes_the_cases(tmp_path):
    proc = subprocess.run([sys.executable, SCRIPT, "--limit", "2", "--controllers", "ihsmc",
                           "--json", "--duration", "0.3", "--out", str(tmp_path), "--quiet"],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert set(out) == {"gains", "cases", "summary"} and out["gains"] == "tuned"
    assert [c["case"] for c in out["cases"]] == [c.name for c in FAMILY[:2]]
    for c in out["cases"]:
        assert {"case", "controller", "fell", "ITAE", "final_formation_error_m"} <= set(c)
    (s,) = out["summary"]
    assert {"controller", "falls", "in_formation", "ITAE_median"} <= set(s)
    assert s["controller"] == "ihsmc" and s["cases"] == 2
    for case in FAMILY[:2]:
        assert load_scenario(tmp_path / f"{case.name}.yaml").n == case.n
    assert json.loads((tmp_path / "validation_tuned.json").read_text()) == out


def test_bad_options_are_one_line_and_exit_2(tmp_path):
    for extra in (["--jobs", "0"], ["--limit", "0"], ["--gains", "best"]):
        proc = subprocess.run([sys.executable, SCRIPT, "--out", str(tmp_path), *extra],
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and proc.stdout == ""
        assert len(proc.stderr.strip().splitlines()) == 1 or "--gains" in extra
