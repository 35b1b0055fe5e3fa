"""Scenario loader (`iasbrr_bringup.scenario`) and the `scripts/simulate.py` command line."""

import copy
import dataclasses
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from formation_leader.graph import CommunicationGraph
from formation_leader.trajectory import Trajectory
from iasbrr_bringup.scenario import (ControllerConfig, Scenario, ScenarioError, load_scenario,
                                     parse_scenario, scenario_dir, shipped_scenarios,
                                     write_scenario)
from iasbrr_control.ihsmc import IhsmcGains
from iasbrr_control.laws import CONTROLLERS
from iasbrr_control.orfbls import OrfblsConfig
from iasbrr_sim.model import RobotParams
from iasbrr_sim.plant import Uncertainty

from _infra import PACKAGES, ROOT, SRC

SIMULATE = ROOT / "scripts" / "simulate.py"


def _p2p() -> dict:
    return yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())


# --------------------------------------------------------------------------- shipped files

def test_shipped_scenarios_are_found():
    names = shipped_scenarios()
    assert {"p2p", "line", "circle"} <= set(names)
    assert names == sorted(names)


@pytest.mark.parametrize("name", shipped_scenarios())
def test_every_shipped_scenario_loads(name):
    sc = load_scenario(name)
    assert isinstance(sc, Scenario)
    assert sc.name == name
    n = sc.n
    assert n >= 1 and len(sc.robot_names) == n
    assert all(isinstance(r, str) and r.isidentifier() for r in sc.robot_names)
    assert isinstance(sc.initial_states, np.ndarray) and sc.initial_states.shape == (n, 2, 4)
    assert sc.initial_states.dtype == np.float64 and np.all(np.isfinite(sc.initial_states))
    assert isinstance(sc.offsets, np.ndarray) and sc.offsets.shape == (n, 2)
    assert np.all(np.isfinite(sc.offsets))
    assert isinstance(sc.graph, CommunicationGraph) and sc.graph.names == sc.robot_names
    assert isinstance(sc.trajectory, Trajectory)
    assert isinstance(sc.nominal, RobotParams) and isinstance(sc.uncertainty, Uncertainty)
    assert sc.sensor_noise.shape == (4,) and np.all(sc.sensor_noise >= 0)
    assert isinstance(sc.controller, ControllerConfig)
    assert sc.controller.name in CONTROLLERS
    assert sc.controller.solve in ("distributed", "centralised")
    assert isinstance(sc.controller.gains, IhsmcGains)
    assert isinstance(sc.controller.orfbls, OrfblsConfig)
    assert isinstance(sc.seed, int) and isinstance(sc.plant_substeps, int)
    assert isinstance(sc.duration, float) and sc.duration > 0
    assert isinstance(sc.control_rate, float) and sc.control_rate > 0
    assert 0 < sc.fall_limit < math.pi / 2
    assert sc.steps == round(sc.duration * sc.control_rate) and sc.dt == 1.0 / sc.control_rate
    assert len(sc.obstacles) == 0 or sc.field is not None
    if name.endswith("_obstacles"):
        assert len(sc.obstacles) > 0


def test_p2p_values_are_read():
    raw = _p2p()
    sc = load_scenario("p2p")
    assert sc.robot_names == tuple(r["name"] for r in raw["robots"])
    for i, r in enumerate(raw["robots"]):
        init = r["initial"]
        assert sc.initial_states[i, :, 0].tolist() == init["position"]
        assert sc.initial_states[i, :, 1].tolist() == init.get("tilt", [0.0, 0.0])
        assert sc.initial_states[i, :, 2].tolist() == init.get("velocity", [0.0, 0.0])
        assert sc.initial_states[i, :, 3].tolist() == init.get("tilt_rate", [0.0, 0.0])
    assert sc.duration == raw["duration"]
    assert sc.controller.name == raw["controller"]["name"]
    for key, value in raw["controller"]["gains"].items():
        assert getattr(sc.controller.gains, key) == value
    friction = raw["plant"]["uncertainty"].get("friction", {})
    for key, value in friction.items():
        assert getattr(sc.uncertainty.friction, key) == value
    for name in raw["graph"]["pinned"]:
        assert sc.graph.b[sc.robot_names.index(name)] > 0
    for edge in raw["graph"]["edges"]:                 # [source, target]: target receives
        assert sc.graph.A[sc.robot_names.index(edge[1]), sc.robot_names.index(edge[0])] > 0
    if raw.get("formation", {}).get("shape", "triangle") == "triangle":
        assert np.allclose(sc.offsets.mean(axis=0), 0.0)               # leader at the centroid


# --------------------------------------------------------------------------- bad input

def _at(data, path):
    """The container holding the last element of a dotted path (list indices as integers)."""
    keys = path.split(".")
    node = data
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    return node, int(last) if isinstance(node, list) else last


def _set(path, value):
    def mutate(data):
        node, key = _at(data, path)
        node[key] = copy.deepcopy(value)
    return mutate


def _del(path):
    def mutate(data):
        node, key = _at(data, path)
        del node[key]
    return mutate


YAML_NAN = yaml.safe_load(".nan")
YAML_INF = yaml.safe_load(".inf")
DIST = {"robot": "robot_1", "plane": "x", "start": 1.0, "duration": 0.5, "torque": 1.0}

BAD = [
    # (id, mutation, match)
    ("unknown_top_level_key", _set("colour", "red"), r"^colour: unknown key"),
    ("unknown_nested_key", _set("controller.gains.kk", 1.0),
     r"^controller\.gains\.kk: unknown key"),
    ("missing_duration", _del("duration"), r"^duration: missing"),
    ("duration_as_string", _set("duration", "20"), r"^duration: expected a number"),
    ("nan_gain", _set("controller.gains.k4", YAML_NAN), r"^controller\.gains\.k4: must be finite"),
    ("inf_duration", _set("duration", YAML_INF), r"^duration: must be finite"),
    ("nan_initial_position", _set("robots.1.initial.position", [0.0, YAML_NAN]),
     r"^robots\[1\]\.initial\.position\[1\]: must be finite"),
    ("inf_trajectory_field", _set("trajectory.T", -YAML_INF), r"^trajectory\.T: "),
    ("nan_friction", _set("plant.uncertainty.friction.b_k", YAML_NAN),
     r"^plant\.uncertainty\.friction\.b_k: must be finite"),
    ("body_mass_variation_minus_one", _set("plant.uncertainty.body_mass", -1.0),
     r"^plant\.uncertainty\.body_mass: .*> -1"),
    ("ball_mass_variation_below_minus_one", _set("plant.uncertainty.ball_mass", -1.5),
     r"^plant\.uncertainty\.ball_mass: "),
    ("negative_gain", _set("controller.gains.k2", -0.3),
     r"^controller\.gains\.k2: must be a positive"),
    ("zero_gain_width", _set("controller.gains.sgn_width", 0.0),
     r"^controller\.gains\.sgn_width: "),
    ("zero_control_rate", _set("control_rate", 0), r"^control_rate: must be positive"),
    ("non_integer_substeps", _set("plant_substeps", 1.5), r"^plant_substeps: expected an integer"),
    ("zero_substeps", _set("plant_substeps", 0), r"^plant_substeps: must be positive"),
    ("unknown_controller", _set("controller.name", "pid"),
     r"^controller\.name: unknown value 'pid'"),
    ("unknown_solve_form", _set("controller.solve", "both"), r"^controller\.solve: unknown value"),
    ("unknown_sign_policy", _set("controller.gains.sign_policy", "flip"),
     r"^controller\.gains\.sign_policy: unknown policy 'flip'"),
    ("unknown_preset", _set("plant.preset", "segway"), r"^plant\.preset: unknown preset 'segway'"),
    ("duplicate_robot_names", _set("robots.2.name", "robot_1"),
     r"^robots\[2\]\.name: duplicate robot name 'robot_1'"),
    ("robot_name_not_identifier", _set("robots.1.name", "robot-2"),
     r"^robots\[1\]\.name: 'robot-2' is not a valid"),
    ("robot_name_not_string", _set("robots.0.name", 7), r"^robots\[0\]\.name: expected a string"),
    ("robot_without_position", _set("robots.0.initial", {}),
     r"^robots\[0\]\.initial\.position: missing"),
    ("robot_unreachable_from_leader", _set("graph.edges", [["robot_1", "robot_2"]]),
     r"^graph: .*robot_3"),
    ("self_loop", _set("graph.edges", [["robot_1", "robot_2"], ["robot_1", "robot_3"],
                                       ["robot_3", "robot_3"]]),
     r"^graph: .*self-loop on robot_3"),
    ("edge_to_unknown_robot",
     _set("graph.edges", [["robot_1", "robot_2"], ["robot_1", "robot_9"]]),
     r"^graph: .*unknown robot 'robot_9'"),
    ("edge_not_a_pair", _set("graph.edges", [["robot_1"]]), r"^graph\.edges: expected a list"),
    ("no_pinned_robot", _set("graph.pinned", []), r"^graph: .*no robot is pinned"),
    ("pinned_unknown_robot", _set("graph.pinned", ["robot_7"]),
     r"^graph: .*unknown robot 'robot_7'"),
    ("missing_graph", _del("graph"), r"^graph: missing"),
    ("bad_trajectory_type", _set("trajectory.type", "spiral"),
     r"^trajectory\.type: unknown 'spiral'"),
    ("circle_without_radius", _set("trajectory", {"type": "circle", "center": [0.0, 0.0],
                                                  "angular_speed": 0.1}),
     r"^trajectory\.radius: missing"),
    ("unknown_trajectory_key", _set("trajectory.speed", 1.0), r"^trajectory\.speed: unknown key"),
    ("fall_limit_half_pi", _set("fall_limit", math.pi / 2), r"^fall_limit: must be below pi/2"),
    ("fall_limit_above_half_pi", _set("fall_limit", 2.0), r"^fall_limit: "),
    ("empty_robot_list", _set("robots", []), r"^robots: expected a non-empty list"),
    ("wrong_fileversion", _set("fileversion", 2), r"^fileversion: .*got 2"),
    ("missing_fileversion", _del("fileversion"), r"^fileversion: missing"),
    ("disturbance_on_unknown_robot",
     _set("plant.uncertainty.disturbances", [{**DIST, "robot": "robot_9"}]),
     r"^plant\.uncertainty\.disturbances\[0\]\.robot: unknown robot 'robot_9'"),
    ("disturbance_bad_plane", _set("plant.uncertainty.disturbances", [{**DIST, "plane": "z"}]),
     r"^plant\.uncertainty\.disturbances\[0\]\.plane: unknown value 'z'"),
    ("disturbance_unknown_key", _set("plant.uncertainty.disturbances", [{**DIST, "when": 1}]),
     r"^plant\.uncertainty\.disturbances\[0\]\.when: unknown key"),
    # These two gave a TypeError traceback / passed silently before the loader fix.
    ("disturbances_not_a_list", _set("plant.uncertainty.disturbances", 5),
     r"^plant\.uncertainty\.disturbances: expected a list"),
    ("negative_friction", _set("plant.uncertainty.friction.b_m", -0.1),
     r"^plant\.uncertainty\.friction\.b_m: must be non-negative"),
    ("friction_as_string", _set("plant.uncertainty.friction.c_k", "high"),
     r"^plant\.uncertainty\.friction\.c_k: expected a number"),
    ("zero_coulomb_eps", _set("plant.uncertainty.friction.coulomb_eps", 0.0),
     r"^plant\.uncertainty\.friction\.coulomb_eps: must be positive"),
    ("unknown_friction_key", _set("plant.uncertainty.friction.b_x", 0.1),
     r"^plant\.uncertainty\.friction\.b_x: unknown key"),
    ("negative_sensor_noise", _set("plant.sensor_noise.theta", -1e-3),
     r"^plant\.sensor_noise\.theta: must be non-negative"),
    ("negative_learning_rate", _set("controller.orfbls.learning_rates", {"W_o": -1.0}),
     r"^controller\.orfbls\.learning_rates\.W_o"),
    ("unknown_orfbls_key", _set("controller.orfbls.n_layers", 2),
     r"^controller\.orfbls\.n_layers: unknown key"),
    ("gains_not_a_mapping", _set("controller.gains", "fast"),
     r"^controller\.gains: expected a mapping"),
    ("boolean_as_number", _set("controller.gains.k1", True),
     r"^controller\.gains\.k1: expected a number"),
    ("negative_seed", _set("seed", -1), r"^seed: must be non-negative"),
    ("duration_below_one_period", _set("duration", 1e-5), r"^duration: shorter than one"),
    ("offsets_missing_a_robot",
     _set("formation", {"shape": "offsets", "offsets": {"robot_1": [0, 0], "robot_2": [1, 0]}}),
     r"^formation\.offsets\.robot_3: missing"),
]


@pytest.mark.parametrize("mutate, match", [c[1:] for c in BAD], ids=[c[0] for c in BAD])
def test_bad_scenario_is_one_named_error(mutate, match):
    data = _p2p()
    mutate(data)
    with pytest.raises(ScenarioError, match=match) as info:
        parse_scenario(data)
    assert "\n" not in str(info.value)
    assert info.value.__cause__ is None or isinstance(info.value.__cause__, ScenarioError)


@pytest.mark.parametrize("data", [None, [], "p2p", 3])
def test_scenario_that_is_not_a_mapping(data):
    with pytest.raises(ScenarioError, match=r"^scenario: expected a mapping"):
        parse_scenario(data)


def test_unmodified_p2p_parses():
    # The table above only means something if the unmutated dict is valid.
    assert parse_scenario(_p2p(), name="p2p").n == 3


# --------------------------------------------------------------------------- load_scenario

def test_unknown_shipped_name_lists_the_shipped_names():
    with pytest.raises(ScenarioError, match=r"no shipped scenario named 'p2q'") as info:
        load_scenario("p2q")
    for name in shipped_scenarios():
        assert name in str(info.value)


def test_nonexistent_path(tmp_path):
    missing = tmp_path / "nowhere.yaml"
    with pytest.raises(ScenarioError, match=r"^scenario: cannot read .*nowhere\.yaml"):
        load_scenario(missing)


def test_invalid_yaml_is_one_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("fileversion: 1\nrobots: [\n  - name: a\n")
    with pytest.raises(ScenarioError,
                       match=r"^scenario: .*broken\.yaml is not valid YAML") as info:
        load_scenario(path)
    assert "\n" not in str(info.value)


def test_file_scenario_takes_its_name_from_the_file(tmp_path):
    data = _p2p()
    del data["name"]
    path = tmp_path / "my_run.yaml"
    path.write_text(yaml.safe_dump(data))
    assert load_scenario(path).name == "my_run"
    assert load_scenario(str(path)).name == "my_run"


def test_overrides_merge_into_sections():
    base = load_scenario("p2p")
    sc = load_scenario("p2p", {"controller": {"name": "ihsmc"}, "duration": 2.5})
    assert sc.controller.name == "ihsmc" and CONTROLLERS["ihsmc"].learner == "none"
    assert sc.controller.gains == base.controller.gains          # merged, not replaced
    assert sc.controller.solve == base.controller.solve
    assert sc.controller.orfbls == base.controller.orfbls
    assert sc.duration == 2.5 and base.duration == _p2p()["duration"] != 2.5
    # Overrides are validated like the file.
    with pytest.raises(ScenarioError, match=r"^controller\.gains\.kk: unknown key"):
        load_scenario("p2p", {"controller": {"gains": {"kk": 1}}})
    with pytest.raises(ScenarioError, match=r"^duration: must be positive"):
        load_scenario("p2p", {"duration": -1.0})


# --------------------------------------------------------------------------- command line

def _env():
    env = dict(os.environ)
    paths = [str(SRC / pkg) for pkg in PACKAGES]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


def _simulate(*args, timeout=240):
    return subprocess.run([sys.executable, str(SIMULATE), *map(str, args)], capture_output=True,
                          text=True, env=_env(), cwd=ROOT, timeout=timeout)


def _assert_one_line_error(proc):
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr


def test_cli_bad_scenario_file(tmp_path):
    data = _p2p()
    data["controller"]["gains"]["k4"] = -2.0
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    proc = _simulate(path, "--json")
    _assert_one_line_error(proc)
    assert "controller.gains.k4" in proc.stderr


def test_cli_invalid_yaml(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("fileversion: [1\n")
    _assert_one_line_error(_simulate(path))


def test_cli_unknown_shipped_name():
    proc = _simulate("no_such_scenario", "--quiet")
    _assert_one_line_error(proc)
    assert "p2p" in proc.stderr


@pytest.mark.parametrize("value", ["-1", "0", "nan"])
def test_cli_bad_duration(value):
    proc = _simulate("p2p", "--duration", value, "--json", "--quiet")
    _assert_one_line_error(proc)
    assert "--duration" in proc.stderr


ROBOT_KEYS = {"name", "ISE", "IAE", "ITAE", "ITSE", "max_abs_tilt_rad", "final_position_error_m"}
TOP_KEYS = {"scenario", "controller", "mode", "sim_time_s", "steps", "wall_time_s",
            "real_time_factor", "metrics", "max_abs_tilt_rad", "final_formation_error_m", "fell",
            "robots"}


def test_cli_short_run_prints_one_json_object():
    proc = _simulate("p2p", "--duration", "0.5", "--json", "--quiet")
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    report = json.loads(proc.stdout)                 # the whole stdout is one JSON document
    assert isinstance(report, dict)
    assert TOP_KEYS <= set(report)
    assert report["scenario"] == "p2p"
    assert report["controller"] == "orfbls_ihsmc"
    assert report["mode"] == "inprocess"
    assert report["sim_time_s"] == pytest.approx(0.5)
    assert report["steps"] == 500
    assert report["wall_time_s"] > 0 and report["real_time_factor"] > 0
    assert set(report["metrics"]) == {"ISE", "IAE", "ITAE", "ITSE", "effort", "chattering",
                                      "chattering_hf"}
    assert report["estimation"]["robots"][0]["x"].keys() == {"r2", "nrmse", "corr"}
    # the robots start away from their targets: every index of the run is a positive number
    assert all(isinstance(v, float) and 0 < v < math.inf for v in report["metrics"].values())
    assert report["fell"] is False
    assert 0 < report["max_abs_tilt_rad"] < 0.5
    assert 0 < report["final_formation_error_m"] < 2.0
    names = [r["name"] for r in report["robots"]]
    assert names == ["robot_1", "robot_2", "robot_3"]
    for r in report["robots"]:
        assert ROBOT_KEYS <= set(r)
        assert all(isinstance(r[k], float) and math.isfinite(r[k]) for k in ROBOT_KEYS - {"name"})
    for k in ("ISE", "IAE", "ITAE", "ITSE"):
        assert report["metrics"][k] == pytest.approx(sum(r[k] for r in report["robots"]))
    assert report["max_abs_tilt_rad"] == pytest.approx(
        max(r["max_abs_tilt_rad"] for r in report["robots"]))
    assert report["final_formation_error_m"] == pytest.approx(
        max(r["final_position_error_m"] for r in report["robots"]))


def test_gains_that_make_gamma_vanish_are_refused():
    # Kugle: Gamma = 2.25 s_ii - 4.73 crosses zero near s_ii = 2.1 (docs/design.md "IHSMC")
    data = _p2p()
    data["graph"]["edges"].append(["robot_2", "robot_3"])         # s_33 = 2 -> Gamma = -0.24
    with pytest.raises(ScenarioError, match=r"controller\.gains\.k3: .*robot_3"):
        parse_scenario(data)
    data = _p2p()
    data["plant"]["preset"] = "cmu"                                # Gamma = 0.42 - 0.49
    with pytest.raises(ScenarioError, match=r"controller\.gains\.k3: .*cmu"):
        parse_scenario(data)
    data["controller"]["gains"]["k3"] = 0.2
    assert parse_scenario(data).nominal_name == "cmu"


def test_a_run_too_long_to_log_is_refused():
    data = _p2p()
    data["duration"] = 9000.0             # 9e6 periods of 3 robots: within the step limit
    with pytest.raises(ScenarioError, match=r"^duration: .*GiB"):
        parse_scenario(data)


@pytest.mark.parametrize("name", shipped_scenarios())
def test_the_written_scenario_loads_back_as_the_same_scenario(name, tmp_path):
    """`write_scenario` (what the launcher puts in a run folder) saves the resolved scenario:
    overrides merged, and every field of the loaded copy equal to the original."""
    sc = load_scenario(name, {"controller": {"name": "bsmc"}, "duration": 3.0, "seed": 7})
    back = load_scenario(write_scenario(sc, tmp_path / "scenario.yaml"))
    assert back.data == sc.data and back.name == name
    assert (back.controller.name, back.duration, back.seed) == ("bsmc", 3.0, 7)
    for f in dataclasses.fields(sc):
        a, b = getattr(sc, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b, f.name)
        else:
            assert a == b, f.name
