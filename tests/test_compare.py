"""Controller comparison (scripts/compare.py, Table I, Figs. 5-6) and the robustness study
(scripts/robustness.py): output contracts, table content, figures, bad input, case construction.
Short runs only (durations of 0.5-2 s through overrides)."""

import csv
import io
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from formation_leader.trajectory import trajectory_from_dict
from iasbrr_studies import cases
from iasbrr_studies import compare as cmp
from iasbrr_studies import robustness as rob
from iasbrr_bringup.metrics import NAMES as INDEXES, SMOOTHNESS
from iasbrr_bringup.inprocess import build_setup, simulate
from iasbrr_studies.cases import controller_overrides
from iasbrr_bringup.scenario import CONTROLLERS, ScenarioError, load_scenario
from iasbrr_sim.plant import true_params

from _infra import ROOT

COMPARE = str(ROOT / "scripts" / "compare.py")
ROBUST = str(ROOT / "scripts" / "robustness.py")


def _run(script, *args, timeout=240):
    return subprocess.run([sys.executable, script, *args], capture_output=True, text=True,
                          timeout=timeout)


# --------------------------------------------------------------------------- compare.py

@pytest.fixture(scope="module")
def compare_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    proc = _run(COMPARE, "--out", str(out), "--json", "--tasks", "line,p2p", "--jobs", "1",
                "--duration", "0.3", "--controllers", ",".join(cases.controllers()[:3]))
    assert proc.returncode == 0, proc.stderr
    return out, proc


def test_json_contract(compare_run):
    _, proc = compare_run
    doc = json.loads(proc.stdout)                     # the whole stdout is one object
    assert isinstance(doc, dict) and isinstance(doc["table"], list)
    names = cases.controllers()[:3]
    assert [(r["task"], r["controller"]) for r in doc["table"]] == \
        [(t, c) for t in ("line", "p2p") for c in names]
    for row in doc["table"]:
        assert set(row) == set(cmp.ROW_KEYS)
        for key in INDEXES:
            assert isinstance(row[key], float) and row[key] > 0.0
        assert row["ITAE"] < row["IAE"] * 0.3           # t <= 0.3 s weights every sample
        assert 0.0 < row["compute_us_per_step"] < 1e4
    assert "progress" not in proc.stdout and "ISE" in proc.stderr   # progress on stderr


def test_json_rows_equal_the_in_process_run(compare_run):
    _, proc = compare_run
    row = json.loads(proc.stdout)["table"][0]
    sc = load_scenario(row["task"], {"duration": 0.3,
                                     "controller": controller_overrides(row["controller"])})
    from iasbrr_bringup.inprocess import summary
    m = summary(simulate(sc))["metrics"]
    for key in INDEXES + SMOOTHNESS:
        assert row[key] == pytest.approx(m[key], rel=1e-12)


def test_csv_and_markdown_hold_the_table(compare_run):
    out, proc = compare_run
    table = json.loads(proc.stdout)["table"]
    rows = list(csv.DictReader(io.StringIO((out / "table.csv").read_text())))
    assert list(rows[0])[:len(cmp.ROW_KEYS)] == list(cmp.ROW_KEYS)
    assert len(rows) == len(table)
    for r, j in zip(rows, table):
        assert (r["task"], r["controller"]) == (j["task"], j["controller"])
        for key in INDEXES + SMOOTHNESS + ("compute_us_per_step",):
            assert float(r[key]) == j[key]                      # repr round-trips exactly
        assert r["fell"] == "False"
    md = (out / "table.md").read_text()
    table_md, won_md = md.split("Table I cells won")
    lines = [ln for ln in table_md.splitlines() if ln.startswith("| ")]
    assert all(k in lines[0] for k in INDEXES) and "µs" in lines[0]
    body = lines[1:]
    assert len(body) == len(table)
    # per task and index exactly the lowest value(s) are bold
    for task in ("p2p", "line"):
        trows = [j for j in table if j["task"] == task]
        for key in cmp.MARKED:
            col = cmp.ROW_KEYS.index(key)
            low = min(j[key] for j in trows)
            for j, line in zip(table, body):
                if j["task"] != task:
                    continue
                cell = line.strip("|").split("|")[col].strip()
                assert cell.startswith("**") == (j[key] <= low * (1 + 1e-12)), (task, key, cell)
    assert "sum over robots" in md                  # the aggregation is stated next to it
    won = json.loads(proc.stdout)["cells_won"]
    for name, w in won.items():
        assert f"| {name} | {CONTROLLERS[name].law} | {w['best']} | {w['beats_other_law']} |" \
            in won_md


def test_figures_written(compare_run):
    out, proc = compare_run
    for name in ("fig5_p2p.png", "fig6_p2p.png", "fig5_line.png", "fig6_line.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
    assert sorted(json.loads(proc.stdout)["figures"]) == sorted(
        str(out / n) for n in ("fig5_p2p.png", "fig6_p2p.png", "fig5_line.png",
                               "fig6_line.png"))


@pytest.mark.parametrize("args, key", [
    (["--controllers", "pid"], "--controllers"),
    (["--tasks", "p2p,square"], "--tasks"),
    (["--controllers", ","], "--controllers"),
    (["--mode", "realtime"], "--mode"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, key):
    proc = _run(COMPARE, "--out", str(tmp_path), *args, timeout=60)
    assert proc.returncode == 2
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {key}")


def test_best_marks_skip_fallen_runs_and_keep_ties():
    a, b, c = "ihsmc", "bsmc", "orfbls_ihsmc"
    rows = [{"task": "p2p", "controller": n, "ISE": v, "IAE": 1.0, "ITAE": 1.0, "ITSE": 1.0,
             "compute_us_per_step": w} for n, v, w in
            ((a, 2.0, 5.0), (b, 3.0, 1.0), (c, 0.1, 0.5))]
    marks = cmp.best_marks(rows, {("p2p", c): True})
    assert ("p2p", a, "ISE") in marks and ("p2p", c, "ISE") not in marks
    assert ("p2p", b, "compute_us_per_step") in marks
    assert {("p2p", a, "IAE"), ("p2p", b, "IAE")} <= marks       # tie: both bold
    md = cmp.table_markdown(rows, [{"task": "p2p", "controller": n, "fell": n == c,
                                    "sim_time_s": 0.4, "max_abs_tilt_rad": 0.1,
                                    "final_formation_error_m": 0.01} for n in (a, b, c)])
    assert "yes (t = 0.40 s)" in md and "| **2** |" in md
    assert "| ihsmc | ihsmc | 4 | 1 |" in md           # ties are best, not below the other law


def test_cells_won_count_best_rows_and_wins_over_the_other_law():
    def row(task, name, ise, iae):
        return {"task": task, "controller": name, "ISE": ise, "IAE": iae, "ITAE": 1.0,
                "ITSE": 1.0}
    rows = [row("p2p", "ihsmc", 1.0, 3.0), row("p2p", "ihsmc_ff", 2.0, 1.0),
            row("p2p", "bsmc", 1.5, 2.0), row("line", "ihsmc", 9.0, 9.0),
            row("line", "ihsmc_ff", 0.5, 0.5), row("line", "bsmc", 1.0, 1.0)]
    won = cmp.cells_won(rows, {("line", "ihsmc_ff"): True})
    # p2p: ihsmc lowest ISE, ihsmc_ff lowest IAE, ITAE and ITSE tied by all three (a tie is
    # lowest for each, below nobody). line: ihsmc_ff fell, so it wins nothing there and is
    # not counted against the others; bsmc is lowest on ISE and IAE, tied on ITAE, ITSE.
    assert won["ihsmc"] == {"best": 3 + 2, "beats_other_law": 1}
    assert won["ihsmc_ff"] == {"best": 3, "beats_other_law": 1}
    assert won["bsmc"] == {"best": 2 + 4, "beats_other_law": 2}


def test_controller_cost_counts_the_learner():
    """The in-process cost re-runs only the control kernel: the ORFBLs forward pass and
    gradient make orfbls_ihsmc dearer than the learner-free ihsmc (about 4x on an idle machine;
    interleaved best-of timings so that load from other processes cancels)."""
    runs = {}
    for name in ("orfbls_ihsmc", "ihsmc"):
        sc = load_scenario("p2p", {"duration": 1.0, "controller": {"name": name}})
        runs[name] = (sc, simulate(sc))
    cost = {name: math.inf for name in runs}
    for _ in range(4):
        for name in runs:
            cost[name] = min(cost[name], cmp.control_cost_us(*runs[name], repeats=3))
    assert 0.0 < cost["ihsmc"] < cost["orfbls_ihsmc"] < 1e3


def test_lockstep_cost_reads_the_nodes_compute_ns(tmp_path):
    sc = load_scenario("p2p", {"duration": 0.01})
    for k, name in enumerate(sc.robot_names):
        np.savez(tmp_path / f"{name}__controller.npz", u=np.zeros((10, 2)),
                 compute_ns=np.full(10, 1000 * (k + 1), dtype=np.int64))
    assert cmp.lockstep_compute_us(sc, tmp_path) == pytest.approx(2.0)
    np.savez(tmp_path / f"{sc.robot_names[0]}__controller.npz", u=np.zeros((10, 2)))
    assert math.isnan(cmp.lockstep_compute_us(sc, tmp_path))


def test_parse_list():
    assert cases.parse_list(None, ("a", "b"), "x") == ("a", "b")
    assert cases.parse_list(" b ,a", ("a", "b"), "x") == ("b", "a")
    for bad in ("c", "a,a", ""):
        with pytest.raises(ScenarioError, match="^--x: "):
            cases.parse_list(bad, ("a", "b"), "x")


# --------------------------------------------------------------------------- robustness

def test_mass_case_changes_the_true_plant_only():
    base = load_scenario("line")
    for case, factor in (("mass_+30", 1.30), ("mass_-30", 0.70)):
        sc = cases.build_case(case, "line", "ihsmc")
        assert sc.uncertainty.body_mass == pytest.approx(factor - 1.0)
        true = true_params(sc.nominal, sc.uncertainty)
        for p_true, p_nom, p_base in zip(true.planes, sc.nominal.planes, base.nominal.planes):
            assert p_true.M_b == pytest.approx(factor * p_nom.M_b)
            assert p_nom.M_b == p_base.M_b                  # the controller's model is unchanged
        setup = build_setup(sc)
        assert not np.array_equal(setup.plant.params, build_setup(base).plant.params)
        assert np.array_equal(setup.controller.law.P_nom, build_setup(base).controller.law.P_nom)
        # everything else stays the shipped scenario
        assert sc.uncertainty.friction == base.uncertainty.friction
        assert sc.uncertainty.gyro_momentum == base.uncertainty.gyro_momentum


def test_friction_gyro_noise_pulses_and_switching_cases():
    base = load_scenario("p2p")
    fr = cases.build_case("friction_x3", "p2p", "ihsmc").uncertainty.friction
    for key in cases.FRICTION_KEYS:
        assert getattr(fr, key) == pytest.approx(3 * getattr(base.uncertainty.friction, key))
    assert fr.coulomb_eps == base.uncertainty.friction.coulomb_eps
    assert base.uncertainty.gyro_momentum > 0
    assert cases.build_case("gyro_off", "p2p", "ihsmc").uncertainty.gyro_momentum == 0.0
    assert cases.build_case("gyro_x3", "p2p", "ihsmc").uncertainty.gyro_momentum == \
        pytest.approx(3 * base.uncertainty.gyro_momentum)
    noisy = cases.build_case("noise", "p2p", "ihsmc")
    assert np.all(noisy.sensor_noise > 0) and not np.any(base.sensor_noise)
    pulses = cases.build_case("pulses", "p2p", "ihsmc").uncertainty.disturbances
    assert len(pulses) == 3 and {d.robot for d in pulses} == {0, 1, 2}
    assert all(d.start + d.duration < base.duration for d in pulses)
    sw = cases.build_case("sign_switching", "p2p", "orfbls_ihsmc")
    assert sw.controller.gains.sign_policy == "switching"
    assert CONTROLLERS[sw.controller.name].learner != "none"
    for name in cases.controllers():
        case = cases.build_case("sign_switching", "p2p", name)
        assert (case is None) == (not cases.uses_ihsmc_gains(name))
    assert cases.uses_ihsmc_gains("ihsmc") and not cases.uses_ihsmc_gains("bls_bsmc")


@pytest.mark.parametrize("n", [6, 12])
def test_team_cases_build_a_reachable_spanning_tree(n):
    sc = cases.build_case(f"team_{n}", "circle", "orfbls_ihsmc")
    assert sc.n == n and sc.robot_names[0] == "robot_1"
    g = sc.graph
    assert g.reachable_from_leader().all()
    assert list(np.flatnonzero(g.b)) == [0]                     # only robot_1 hears the leader
    assert (g.A > 0).sum(axis=1).tolist() == [0] + [1] * (n - 1)  # a tree: one parent each
    depth = [0] * n
    for i in range(1, n):
        depth[i] = depth[int(np.flatnonzero(g.A[i])[0])] + 1
    assert max(depth) == int(math.log2(n))
    d = np.linalg.norm(sc.offsets[:, None] - sc.offsets[None], axis=2) + 9 * np.eye(n)
    assert d.min() == pytest.approx(1.0)                     # lattice spacing
    assert np.allclose(sc.offsets.mean(axis=0), 0.0)
    start = sc.initial_states[:, :, 0]
    x0 = trajectory_from_dict({"type": "circle", "center": [-2.0, 0.0], "radius": 2.0,
                               "angular_speed": 0.1, "t0": 1.0, "ramp": 4.0}).sample(
        np.zeros(1))[0][0]
    assert np.allclose(np.linalg.norm(start - x0 - sc.offsets, axis=1), 0.2)
    ds = np.linalg.norm(start[:, None] - start[None], axis=2) + 9 * np.eye(n)
    assert ds.min() > 2 * sc.nominal.body_radius                   # no robots overlap at t = 0


def test_every_case_builds_for_every_controller_and_task():
    for task in cases.TASKS:
        for case in cases.case_names():
            for name in cases.controllers():
                sc = cases.build_case(case, task, name, {"duration": 1.0})
                assert sc is None or (sc.controller.name == name and sc.duration == 1.0)


def test_study_rows_flag_falls_and_non_applicable_cases():
    bsmc_like = [c for c in cases.controllers() if not cases.uses_ihsmc_gains(c)][:1]
    names = ("ihsmc", *bsmc_like)
    kick = {"duration": 1.5, "plant": {"uncertainty": {"disturbances": [
        {"robot": "robot_2", "plane": "x", "target": "body", "start": 0.2, "duration": 0.3,
         "torque": 60.0}]}}}
    rows = rob.study(names, ("p2p",), ("nominal", "sign_switching"), overrides=kick)
    assert [(r["case"], r["controller"]) for r in rows] == \
        [(c, n) for c in ("nominal", "sign_switching") for n in names]
    for r in rows:
        assert set(r) == set(rob.ROW_KEYS)
        if not r["applicable"]:
            assert r["controller"] in bsmc_like and r["case"] == "sign_switching"
            assert all(r[k] is None for k in INDEXES)
            continue
        assert r["fell"] and not r["upright"] and not r["passed"] and r["fall_time_s"] < 1.5
    md = rob.rows_markdown(rows)
    assert "✗ fell at" in md and ("n/a" in md) == bool(bsmc_like)


def test_robustness_script_json_and_files(tmp_path):
    proc = _run(ROBUST, "--out", str(tmp_path), "--json", "--tasks", "p2p", "--jobs", "1",
                "--cases", "nominal,team_6", "--controllers", "ihsmc", "--duration", "2",
                "--threshold", "10")
    assert proc.returncode == 0, proc.stderr
    doc = json.loads(proc.stdout)
    assert doc["threshold_m"] == 10 and set(doc["cases"]) == {"nominal", "team_6"}
    assert [(r["case"], r["controller"]) for r in doc["rows"]] == \
        [("nominal", "ihsmc"), ("team_6", "ihsmc")]
    assert all(r["passed"] and r["upright"] and r["ISE"] > 0 for r in doc["rows"])
    rows = list(csv.DictReader(io.StringIO((tmp_path / "robustness.csv").read_text())))
    assert [r["case"] for r in rows] == ["nominal", "team_6"]
    assert float(rows[1]["ISE"]) == doc["rows"][1]["ISE"]
    assert "| team_6 | ✓" in (tmp_path / "robustness.md").read_text()
    bad = _run(ROBUST, "--out", str(tmp_path), "--cases", "earthquake", timeout=60)
    assert bad.returncode == 2 and bad.stdout == ""
    assert bad.stderr.strip().splitlines() == [bad.stderr.strip()]
    assert bad.stderr.startswith("error: --cases")


def test_splice_doc_replaces_only_its_block(tmp_path):
    doc = tmp_path / "results.md"
    doc.write_text("intro\n<!-- BEGIN table1 -->\nold\n<!-- END table1 -->\n"
                   "<!-- BEGIN robustness -->\nkeep\n<!-- END robustness -->\n")
    cmp.splice_doc(doc, "table1", "| new |\n")
    cmp.splice_doc(doc, "table1")                              # check only
    assert doc.read_text() == ("intro\n<!-- BEGIN table1 -->\n| new |\n<!-- END table1 -->\n"
                               "<!-- BEGIN robustness -->\nkeep\n<!-- END robustness -->\n")
    with pytest.raises(ScenarioError, match="^--update-doc: "):
        cmp.splice_doc(doc, "fig7", "x")
    proc = _run(COMPARE, "--update-doc", str(tmp_path / "missing.md"), "--tasks", "p2p",
                timeout=60)
    assert proc.returncode == 2 and proc.stderr.startswith("error: --update-doc: cannot read")
