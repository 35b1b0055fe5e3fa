"""Bounded input: every size a scenario or a node parameter sets is checked against
`iasbrr_common.validate.LIMITS` before anything is sized by it, and refused as one named
error (`ScenarioError` in the loader, one ``error:`` line and exit 2 on the command line and in
a node)."""

import copy
import re
import subprocess
import sys

import pytest
import yaml

from iasbrr_bringup.node_params import node_specs, write_params_file
from iasbrr_bringup.scenario import ScenarioError, load_scenario, parse_scenario, scenario_dir
from iasbrr_control.bls import BlsConfig
from iasbrr_control.orfbls import OrfblsConfig
from iasbrr_common.validate import LIMITS

from _infra import ROOT

SIMULATE = ROOT / "scripts" / "simulate.py"
P2P = yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())
INT64_PLUS_ONE = 2**63


def _with(path: str, value):
    data = copy.deepcopy(P2P)
    *parents, leaf = path.split(".")
    node = data
    for key in parents:
        node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
    node[int(leaf) if isinstance(node, list) else leaf] = value
    return data


def _robots(n: int) -> list[dict]:
    return [{"name": f"r{i}", "initial": {"position": [float(i), 0.0]}} for i in range(n)]


OVER = [
    # (id, document, message)
    ("n_inputs_beyond_int64", _with("controller.orfbls.n_inputs", INT64_PLUS_ONE),
     r"^controller\.orfbls\.n_inputs: must be an integer in 1\.\.256"),
    ("n_inputs_hundred_million", _with("controller.orfbls.n_inputs", 10**8),
     r"^controller\.orfbls\.n_inputs: must be an integer in 1\.\.256"),
    ("n_inputs_not_the_controllers_four", _with("controller.orfbls.n_inputs", 5),
     r"^controller\.orfbls\.n_inputs: the estimators take the controller's 4 errors"),
    ("bls_inputs_not_four", _with("controller.bls.n_inputs", 3), r"^controller\.bls\.n_inputs: "),
    ("n_rules_huge", _with("controller.orfbls.n_rules", INT64_PLUS_ONE),
     r"^controller\.orfbls\.n_rules: must be an integer in 1\.\.256"),
    ("orfbls_weights_beyond_limit", _with("controller.orfbls", {"n_subsystems": 256,
                                                                "n_rules": 256}),
     r"^controller\.orfbls\.n_subsystems: \d+ weights is more than the limit of 100000"),
    ("bls_weights_beyond_limit", _with("controller.bls", {"n_groups": 256, "n_nodes": 256}),
     r"^controller\.bls\.n_groups: \d+ weights is more than the limit"),
    ("no_learner_seed", _with("controller.orfbls.seed", 0),
     r"^controller\.orfbls\.seed: unknown key"),       # the scenario seed seeds the weights
    ("seed_beyond_int64", _with("seed", INT64_PLUS_ONE), r"^seed: must be an integer in 0\.\."),
    ("substeps_huge", _with("plant_substeps", 10**12), r"^plant_substeps: must be an integer in"),
    ("control_rate_beyond_limit", _with("control_rate", 1e6), r"^control_rate: 1e\+06 Hz is more"),
    ("duration_beyond_limit", _with("duration", 1e7), r"^duration: 1e\+07 s is more"),
    ("tiny_rate_long_duration", {**_with("duration", 1e300), "control_rate": 1e-300},
     r"^duration: 1e\+300 s is more"),
    ("steps_beyond_limit", {**_with("duration", 2e4), "control_rate": 1000.0},
     r"^duration: 20000 s at 1000 Hz, 20000000 periods, is more than the limit of 10000000"),
    ("too_many_robots", {**_with("robots", _robots(65)),
                         "graph": {"edges": [], "pinned": [f"r{i}" for i in range(65)]}},
     r"^robots: 65 robots is more than the limit of 64"),
    ("robot_name_too_long", _with("robots.0.name", "r" * 65), r"^robots\[0\]\.name: a name of 65"),
    ("more_edges_than_pairs", _with("graph.edges", [["robot_1", "robot_2"]] * 10),
     r"^graph\.edges: 10 edges, but 3 robots make only n\^2 = 9 ordered pairs"),
    ("more_pinned_than_robots", _with("graph.pinned", ["robot_1"] * 4),
     r"^graph\.pinned: 4 entries for 3 robots"),
    ("edge_weight_beyond_float", _with("graph.edges", [["robot_1", "robot_2", 10**400],
                                                       ["robot_1", "robot_3"]]),
     r"^graph: edge robot_1 -> robot_2: weight must be a number"),
    ("pinned_weight_beyond_float", _with("graph.pinned", {"robot_1": 10**400}),
     r"^graph: pinned robot_1: weight must be a number"),
    ("too_many_disturbances", _with("plant.uncertainty.disturbances", [
        {"robot": "robot_1", "plane": "x", "start": 0.0, "duration": 0.1, "torque": 0.1}] * 1001),
     r"^plant\.uncertainty\.disturbances: 1001 disturbances is more than the limit of 1000"),
    ("too_many_obstacles", _with("obstacles", {"list": [
        {"position": [9.0, float(k)], "radius": 0.1} for k in range(1001)]}),
     r"^obstacles\.list: 1001 obstacles is more than the limit of 1000"),
    ("initial_tilt_past_fall_limit", _with("robots.2.initial.tilt", [0, -1000]),
     r"^robots\[2\]\.initial\.tilt\[1\]: -1000 rad is already past fall_limit \(0\.5 rad\)"),
    ("initial_tilt_at_fall_limit", _with("robots.0.initial.tilt", [0.5, 0.0]),
     r"^robots\[0\]\.initial\.tilt\[0\]: 0\.5 rad is already past fall_limit"),
]


@pytest.mark.parametrize("data, match", [c[1:] for c in OVER], ids=[c[0] for c in OVER])
def test_a_size_beyond_its_limit_is_one_named_error(data, match):
    with pytest.raises(ScenarioError, match=match) as info:
        parse_scenario(data)
    assert "\n" not in str(info.value)


def test_initial_tilt_within_fall_limit_and_sizes_at_their_limits_parse():
    data = _with("robots.2.initial.tilt", [0.0, -0.49])
    data["controller"]["orfbls"].update(n_rules=256)
    data["seed"] = LIMITS["seed"].maximum
    data["plant_substeps"] = LIMITS["substeps"].maximum
    sc = parse_scenario(data)
    assert sc.initial_states[2, 1, 1] == -0.49 and sc.controller.orfbls.n_rules == 256


def test_a_scenario_file_beyond_its_limit_is_refused_unread(tmp_path):
    path = tmp_path / "big.yaml"
    path.write_text((scenario_dir() / "p2p.yaml").read_text()
                    + "#" * LIMITS["scenario_bytes"].maximum + "\n")
    with pytest.raises(ScenarioError, match=r"^scenario: .* more than the limit of 1048576"):
        load_scenario(path)


def test_core_configs_check_their_sizes_before_allocating():
    """The node path builds the same configs from parameters: no OverflowError/MemoryError."""
    for cfg, key in ((OrfblsConfig, "n_inputs"), (OrfblsConfig, "n_rules"),
                     (BlsConfig, "n_inputs"), (BlsConfig, "n_groups")):
        for value in (INT64_PLUS_ONE, 10**8):
            with pytest.raises(ValueError, match=rf"^{key}: must be an integer in 1\.\.256"):
                cfg(**{key: value})


@pytest.mark.static
def test_the_running_guide_prints_the_limits_table():
    text = (ROOT / "docs" / "running.md").read_text()
    rows = dict(re.findall(r"^\| `(\w+)` \| (\d+) \| .* \|$", text, re.M))
    assert rows == {key: str(limit.maximum) for key, limit in LIMITS.items()}


# --------------------------------------------------------------------------- command line

REFUSED_CASES = [
    ("n_inputs_beyond_int64", "controller.orfbls.n_inputs", INT64_PLUS_ONE,
     "controller.orfbls.n_inputs: "),
    ("n_inputs_hundred_million", "controller.orfbls.n_inputs", 10**8,
     "controller.orfbls.n_inputs: "),
    ("initial_tilt_past_fall_limit", "robots.2.initial.tilt", [0, -1000],
     "robots[2].initial.tilt[1]: "),
]


@pytest.mark.parametrize("path, value, key", [c[1:] for c in REFUSED_CASES],
                         ids=[c[0] for c in REFUSED_CASES])
def test_cli_refuses_out_of_range_values_with_exit_2(tmp_path, path, value, key):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(_with(path, value)))
    proc = subprocess.run([sys.executable, str(SIMULATE), str(scenario), "--json"],
                          capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [proc.stderr.strip()]
    assert proc.stderr.startswith(f"error: {key}"), proc.stderr
    assert proc.stdout == ""


# --------------------------------------------------------------------------- nodes

@pytest.mark.parametrize("key, value, match", [
    ("steps", 10**12, "error: steps: must be an integer in 1..10000000, got 1000000000000"),
    ("plant_substeps", 10**9, "error: plant_substeps: must be an integer in 1..100"),
    ("initial_state", [0.0, 0.0, 0.0, -1000.0, 0.0, 0.0, 0.0, 0.0],
     "error: initial_state: expected 8 numbers with |tilt| below fall_limit (0.5 rad)"),
    ("steps", "many", "error: steps: "),
    ("plant_substeps", 2.5, "error: plant_substeps: "),
])
def test_a_node_given_an_oversized_value_is_one_named_error(tmp_path, env, key, value, match):
    sc = load_scenario("p2p", {"duration": 0.01})
    spec = next(s for s in node_specs(sc, "lockstep", tmp_path) if s.key == "robot_1/plant")
    spec.params[key] = value
    params = write_params_file([spec], tmp_path / "params.yaml")
    proc = subprocess.run([sys.executable, "-m", spec.module, "--ros-args", "-r",
                           f"__ns:={spec.namespace}", "--params-file", str(params)],
                          capture_output=True, text=True, env=env, cwd=ROOT, timeout=120)
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert errors == [errors[0]] and errors[0].startswith(match), proc.stderr
    assert "Traceback" not in proc.stderr and "MemoryError" not in proc.stderr


def _alias_bomb(levels: int = 8) -> str:
    lines = ["x_0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"x_{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]"
              for i in range(1, levels + 1)]
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("key", ["duration", "robots", "trajectory"])
def test_nested_yaml_aliases_are_refused_before_any_value_is_used(tmp_path, key):
    """2 kB of aliases stand for 10^9 values: refused as a whole, not expanded by an error's repr
    (this hung the loader)."""
    text = (scenario_dir() / "p2p.yaml").read_text()
    text = re.sub(rf"^{key}:.*(\n[ -].*)*", f"{key}: *a8", text, count=1, flags=re.M)
    path = tmp_path / "aliases.yaml"
    path.write_text(_alias_bomb() + text)
    with pytest.raises(ScenarioError, match=r"^scenario: more than 100000 keys and values"):
        load_scenario(path)


def test_an_override_of_a_section_that_is_no_mapping_names_the_section(tmp_path):
    data = copy.deepcopy(P2P)
    data["controller"] = [1, 2]             # gave a TypeError with --controller before
    path = tmp_path / "list.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ScenarioError, match=r"^controller: expected a mapping, got list"):
        load_scenario(path, {"controller": {"name": "ihsmc"}})
