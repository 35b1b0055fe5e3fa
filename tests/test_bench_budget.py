"""scripts/bench_distributed.py: the nodes' own CPU per node-period (``node_us_per_period``),
real less barrier per process kind, from the rows it measures (synthetic here)."""

import importlib.util

import pytest

from _infra import ROOT


def _bench():
    spec = importlib.util.spec_from_file_location("bench_distributed",
                                                  ROOT / "scripts" / "bench_distributed.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


bench = _bench()


def _row(cpu_per_step_us: dict, kind_nodes: dict) -> dict:
    return {"cpu_per_step_us": cpu_per_step_us, "kind_nodes": kind_nodes}


def test_process_kinds_count_their_nodes():
    keys = [["robot_1/plant", "robot_1/controller"], ["robot_2/plant", "robot_2/controller"],
            ["leader"], ["obstacle_field"], ["recorder"]]
    assert bench._kind_nodes(keys) == {"controller+plant": 4, "leader": 1, "obstacle": 1,
                                       "recorder": 1}
    assert bench._kind_nodes([["leader", "obstacle_field", "robot_1/plant"]]) == {
        "leader+obstacle+plant": 3}


def test_node_us_per_period_is_real_less_barrier_per_node_of_each_kind():
    # one process per node, 3 robots: plants 3 x 200 us per step real, 3 x 60 barrier
    real = [_row({"plant": 600.0, "controller": 900.0, "leader": 150.0, "obstacle": 250.0,
                  "recorder": 999.0},
                 {"plant": 3, "controller": 3, "leader": 1, "obstacle": 1, "recorder": 1})]
    barrier = [_row({"plant": 180.0, "controller": 210.0, "leader": 50.0, "obstacle": 70.0},
                    {"plant": 3, "controller": 3, "leader": 1, "obstacle": 1})]
    assert bench.node_us_per_period(real, barrier) == {
        "controller": 230.0, "leader": 100.0, "obstacle": 180.0, "plant": 140.0}  # no recorder


def test_node_us_per_period_pairs_repetitions_and_takes_the_median():
    kinds = {"controller+leader+obstacle+plant": 8}
    real = [_row({"controller+leader+obstacle+plant": us}, kinds) for us in (1600, 2000, 1200)]
    barrier = [_row({"controller+leader+obstacle+plant": us}, kinds) for us in (400, 800, 400)]
    # per pair: (1600-400)/8 = 150, (2000-800)/8 = 150, (1200-400)/8 = 100: median 150
    assert bench.node_us_per_period(real, barrier) == {
        "controller+leader+obstacle+plant": pytest.approx(150.0)}
    assert bench.node_us_per_period(real, []) is None            # --only real
    assert bench.node_us_per_period([], barrier) is None


def test_the_json_row_carries_node_us_per_period():
    class Args:
        robots, compose, rate, plant = [3], ["robot"], 200.0, "planar"

    def run(cpu, kinds, nodes):
        return {"steps_per_s": 500.0, "rtf": 2.5, "cpu_total_per_step_us": sum(cpu.values()),
                "nodes": nodes, "cores_busy": 1.0, "cpu_per_step_us": cpu, "kind_nodes": kinds}

    kinds = {"controller+plant": 6, "leader": 1, "obstacle": 1}
    results = {("robot", 3, "real"): [run({"controller+plant": 1800.0, "leader": 120.0,
                                           "obstacle": 200.0}, kinds, 8)],
               ("robot", 3, "barrier"): [run({"controller+plant": 600.0, "leader": 60.0,
                                              "obstacle": 80.0}, kinds, 8)]}
    (row,) = bench._table(results, {}, Args, ["real", "barrier"])
    assert row["node_us_per_period"] == {"controller+plant": 200.0, "leader": 60.0,
                                         "obstacle": 120.0}
    assert row["cpu_us_per_node_period"] == pytest.approx(2120.0 / 8)      # kept as it was
    assert row["plant_model"] == "planar"
