"""Every numeric node parameter and every controller_state entry states its unit."""

import re

import pytest

from _infra import ROOT

pytestmark = pytest.mark.static     # see pytest.ini


def _all_params():
    from formation_leader.leader_node import PARAMS as leader
    from iasbrr_control.controller_node import PARAMS as controller
    from iasbrr_common.ros_io import COMMON_PARAMS
    from iasbrr_sim.plant_node import PARAMS as plant
    from obstacle_field.obstacle_node import PARAMS as obstacle
    for node, params in [("common", COMMON_PARAMS), ("plant", plant),
                         ("controller", controller), ("leader", leader),
                         ("obstacle_field", obstacle)]:
        for key, p in params.items():
            yield pytest.param(key, p, id=f"{node}:{key}")


UNIT = re.compile(r"\[[^\]]+\]")


@pytest.mark.parametrize("key, param", list(_all_params()))
def test_numeric_parameters_state_their_unit(key, param):
    if param.kind in (float, "floats"):
        assert UNIT.search(param.description), f"{key}: no [unit] in {param.description!r}"
    # a description says more than the parameter's own name
    assert param.description.split(": ")[-1].strip() != key.split(".")[-1]


def test_every_controller_state_entry_has_a_unit_in_the_docs():
    from iasbrr_control.ihsmc import DIAG_NAMES, DIAG_UNITS
    assert len(DIAG_UNITS) == len(DIAG_NAMES) and all(DIAG_UNITS)
    row = next(line for line in (ROOT / "docs" / "topics.md").read_text().splitlines()
               if line.startswith("| `/<robot>/controller_state`"))
    for name, unit in zip(DIAG_NAMES, DIAG_UNITS):
        assert name in row, name
        shown = unit.replace("^2", "²")
        assert f"[{shown}]" in row, (name, unit)


def test_neighbours_and_trajectory_are_ros_parameter_arrays():
    """in_neighbours and the trajectory travel as typed ROS parameters, not JSON strings."""
    from iasbrr_bringup.node_params import node_specs
    from iasbrr_bringup.scenario import load_scenario
    sc = load_scenario("line", {"graph": {"edges": [["robot_1", "robot_2"],
                                                    ["robot_2", "robot_3"]],
                                          "pinned": ["robot_1"]}})
    specs = {s.key: s.params for s in node_specs(sc, "lockstep", "/tmp/unused")}
    assert "in_neighbours.names" not in specs["robot_1/controller"]     # none: left out
    c3 = specs["robot_3/controller"]
    assert c3["in_neighbours.names"] == ["robot_2"]
    assert c3["in_neighbours.weights"] == [1.0]
    assert c3["in_neighbours.offsets"] == [float(v) for v in sc.offsets[1]]
    leader = specs["leader"]
    assert leader["trajectory.type"] == "line"
    assert leader["trajectory.velocity"] == [float(v) for v in sc.trajectory.velocity]
    assert all(isinstance(leader[k], float) for k in ("trajectory.t0", "trajectory.ramp"))
    for params in specs.values():
        assert "in_neighbours" not in params and "trajectory" not in params
