"""The 3D plant in both runs: lockstep on MuJoCo equals the in-process MuJoCo run, for every
placement of the nodes, and the planar backend stepped from Python equals the fused kernel."""

import os

import numpy as np
import pytest

from iasbrr_bringup.inprocess import simulate
from iasbrr_bringup.launcher import Launch
from iasbrr_bringup.run_logs import result_from_logs
from iasbrr_bringup.scenario import load_scenario

from _infra import BUSY

FIELDS = ("state", "u", "motors", "diag", "reference", "target", "leader", "obstacles",
          "model_residual", "xi_true")


def test_the_planar_backend_stepped_from_python_is_the_fused_run():
    """The backend contract adds nothing to the planar plant's numbers."""
    sc = load_scenario("p2p", {**BUSY, "duration": 0.3})
    fused, stepped = simulate(sc), simulate(sc, stepwise=True)
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(stepped, name), getattr(fused, name),
                                      err_msg=name)


@pytest.fixture(scope="module")
def mujoco_reference():
    sc = load_scenario("p2p", {**BUSY, "duration": 0.3,
                               "plant": {**BUSY["plant"], "model": "mujoco"}})
    return sc, simulate(sc)


@pytest.mark.parametrize("compose", ["none", "robot", "all"])
def test_lockstep_on_mujoco_reproduces_the_in_process_run(tmp_path, mujoco_reference, compose):
    sc, ref = mujoco_reference
    assert sc.plant_model == "mujoco" and not ref.fell
    launch = Launch(sc, tmp_path, domain_id=int(os.environ["ROS_DOMAIN_ID"]), compose=compose,
                    record=False)
    wall = launch.run(timeout_s=120)
    dist = result_from_logs(sc, launch.log_dir, wall)
    assert dist.steps_done == ref.steps_done == sc.steps
    for name in FIELDS:     # as the planar lockstep tests: the nodes' numbers to 1e-9
        np.testing.assert_allclose(getattr(dist, name), getattr(ref, name), rtol=0, atol=1e-9,
                                   err_msg=name)
    for name in ("state", "u", "model_residual"):       # the plant's own: bit for bit
        np.testing.assert_array_equal(getattr(dist, name), getattr(ref, name), err_msg=name)
