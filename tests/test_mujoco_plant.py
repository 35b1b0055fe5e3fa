"""The 3D plant (`iasbrr_sim.mujoco_plant`) against the planar model it must agree with.

With no uncertainty the MuJoCo robot linearised about upright (`mujoco.mjd_transitionFD`) has the
planar model's linearisation in each plane, its first half second (free fall from a small tilt,
a ball-torque step, the flywheel's cross-coupling) follows the planar plant, energy is kept with
friction off, the sensor contract gives the planar state, and a robot MuJoCo refuses is one
named error.
"""

import subprocess
import sys

import mujoco
import numpy as np
import pytest
import yaml

from iasbrr_bringup.scenario import ScenarioError, load_scenario, scenario_dir
from iasbrr_sim.backend import make_backend
from iasbrr_sim.model import (PLANE_X, PLANE_Y, PRESETS, STATE_OMEGA, STATE_THETA, STATE_V,
                              planar_bg, preset)
from iasbrr_sim.mujoco_plant import planar_state, set_planar_state
from iasbrr_sim.orientation import quat_from_tilts, tilts_from_quat, yaw_from_quat
from iasbrr_sim.plant import PlantSpec

from _infra import ROOT

DT, SUBSTEPS = 1e-3, 2
LINEAR_RTOL = 0.01          # linearisation per plane, MuJoCo against the planar model
RESPONSE_RTOL = 0.03        # 0.5 s responses, relative to the response's own peak


def _spec(name="kugle", gyro=0.0, initial=None):
    nominal = preset(name)
    return PlantSpec(nominal, nominal, gyro, DT, SUBSTEPS,
                     np.zeros((1, 2, 4)) if initial is None else initial[None])


@pytest.fixture(scope="module")
def settled():
    """Each preset's robot compiled once, resting upright on the floor."""
    out = {}
    for name in ("kugle", "cmu"):
        backend = make_backend("mujoco", _spec(name))
        for _ in range(200):
            mujoco.mj_step(backend.model, backend.datas[0])
        out[name] = backend
    return out


@pytest.mark.parametrize("name", ["kugle", "cmu"])
@pytest.mark.parametrize("plane", [PLANE_X, PLANE_Y])
def test_linearisation_about_upright_is_the_planar_one(settled, name, plane):
    backend = settled[name]
    m, d = backend.model, backend.datas[0]
    nv, h = m.nv, m.opt.timestep
    A, B = np.zeros((2 * nv, 2 * nv)), np.zeros((2 * nv, m.nu))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, A, B, None, None)
    # A lean toward +x turns the body about +y, toward +y about -x; the ball, not rolling,
    # turns back by as much relative to the body. Tangent layout: body (3 + 3), ball (3).
    axis, sign = (4, 1.0) if plane == PLANE_X else (3, -1.0)
    lean = np.zeros(2 * nv)
    lean[axis], lean[axis + 3] = sign, -sign
    per_tilt = (A @ lean - lean) / h
    nominal = preset(name)
    ratio = nominal.planes[0].r_k / nominal.planes[0].r_w
    torque = np.zeros(m.nu)                      # the body-frame ball torque of u = 1 N m
    torque[1 if plane == PLANE_X else 0] = ratio if plane == PLANE_X else -ratio
    per_u = B @ torque / h
    P, e = nominal.planes[plane].as_array(), 1e-6
    b_th, _, b_x, _ = planar_bg(P, 0.0, 0.0, 0.0)
    _, g_th_p, _, g_x_p = planar_bg(P, e, 0.0, 0.0)
    _, g_th_m, _, g_x_m = planar_bg(P, -e, 0.0, 0.0)
    got = [sign * per_tilt[nv + axis], per_tilt[nv + plane], sign * per_u[nv + axis],
           per_u[nv + plane]]
    want = [(g_th_p - g_th_m) / (2 * e), (g_x_p - g_x_m) / (2 * e), b_th, b_x]
    np.testing.assert_allclose(got, want, rtol=LINEAR_RTOL)


def _responses(spec, u, seconds=0.5):
    """Return the planar states (steps, 2, 4) of both plants under the held command ``u``."""
    out = []
    for model in ("planar", "mujoco"):
        backend = make_backend(model, spec._replace(initial=spec.initial.copy()))
        residual, tau = np.zeros((1, 2, 2)), np.zeros((1, 2, 2))
        log = []
        for _ in range(int(round(seconds / DT))):
            backend.step(np.array([u], dtype=float), tau, residual)
            log.append(backend.state[0].copy())
        out.append(np.array(log))
    return out


def _close(planar, mujoco_run, index):
    scale = np.abs(planar[..., index]).max()
    assert scale > 0
    np.testing.assert_allclose(mujoco_run[..., index], planar[..., index], rtol=0,
                               atol=RESPONSE_RTOL * scale)


def test_free_fall_from_a_small_tilt_follows_the_planar_plant():
    initial = np.zeros((2, 4))
    initial[PLANE_X, STATE_THETA], initial[PLANE_Y, STATE_THETA] = 0.02, -0.01
    planar, mj = _responses(_spec(initial=initial), [0.0, 0.0])
    assert abs(planar[-1, PLANE_X, STATE_THETA]) > 0.1        # it did fall
    for index in (STATE_THETA, STATE_OMEGA, STATE_V):
        _close(planar, mj, index)


@pytest.mark.parametrize("u", [[0.4, 0.0], [0.0, -0.3]])
def test_a_ball_torque_step_follows_the_planar_plant(u):
    """One plane at a time: with both, the tilts of 0.1-0.2 rad couple the planes (3D)."""
    planar, mj = _responses(_spec(), u)
    for index in (STATE_THETA, STATE_V):
        _close(planar, mj, index)


def test_the_flywheel_couples_the_planes_as_in_the_planar_plant():
    """A lean in x with the flywheel on moves the y plane; without it, it does not."""
    initial = np.zeros((2, 4))
    initial[PLANE_X, STATE_THETA] = 0.02
    on = _responses(_spec(gyro=0.3, initial=initial), [0.0, 0.0])
    off = _responses(_spec(initial=initial), [0.0, 0.0])
    assert np.abs(off[1][:, PLANE_Y, STATE_THETA]).max() < 1e-4
    coupling = [run_on[:, PLANE_Y] - run_off[:, PLANE_Y] for run_on, run_off in zip(on, off)]
    assert np.abs(coupling[0][:, STATE_THETA]).max() > 1e-3
    _close(coupling[0], coupling[1], STATE_THETA)


def test_energy_is_kept_with_friction_off():
    """No friction, no command: the fall from a tilt, with the flywheel on, keeps its energy."""
    initial = np.zeros((2, 4))
    initial[PLANE_X, STATE_THETA], initial[PLANE_Y, STATE_THETA] = 0.05, 0.03
    backend = make_backend("mujoco", _spec(gyro=0.3, initial=initial))
    m, d = backend.model, backend.datas[0]
    m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    mujoco.mj_forward(m, d)
    start = d.energy.sum()
    swing = []
    for _ in range(int(round(0.4 / m.opt.timestep))):
        mujoco.mj_step(m, d)
        swing.append(d.energy[1])
    mujoco.mj_forward(m, d)
    gained = max(swing) - swing[0]
    assert gained > 0.5                                        # joules moved from height
    assert abs(d.energy.sum() - start) < 0.01 * gained


def test_the_state_is_the_planar_state_it_was_put_in():
    nominal = preset("kugle")
    backend = make_backend("mujoco", _spec())
    state = np.array([[0.3, 0.2, 0.5, -0.4], [-0.1, -0.15, 0.2, 0.3]])
    set_planar_state(backend.model, backend.datas[0], state, backend.height, 0.0)
    out = np.zeros((2, 4))
    planar_state(backend.datas[0], out)
    np.testing.assert_allclose(out, state, atol=1e-12)
    # the ball rolls without slip: its contact point is at rest
    d = backend.datas[0]
    spin = np.zeros(6)
    mujoco.mj_objectVelocity(backend.model, d, mujoco.mjtObj.mjOBJ_BODY, 2, spin, 0)
    contact_velocity = spin[3:] + np.cross(spin[:3], [0.0, 0.0, -nominal.planes[0].r_k])
    np.testing.assert_allclose(contact_velocity[:2], 0.0, atol=1e-12)
    assert tilts_from_quat(d.qpos[3:7]) == pytest.approx(tuple(state[:, STATE_THETA]))


def test_a_robot_mujoco_refuses_is_one_named_error(tmp_path):
    """An inertia that breaks the triangle inequality: a scenario error, one line, exit 2."""
    bad = {"plant": {"model": "mujoco", "uncertainty": {"body_inertia": -0.9}}}
    with pytest.raises(ScenarioError, match=r"^plant\.model: MuJoCo refused the robot model"):
        load_scenario("p2p", bad)
    data = yaml.safe_load((scenario_dir() / "p2p.yaml").read_text())
    data["plant"] = {**data["plant"], "model": "mujoco",
                     "uncertainty": {**data["plant"]["uncertainty"], "body_inertia": -0.9}}
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    run = subprocess.run([sys.executable, str(ROOT / "scripts" / "simulate.py"), str(path),
                          "--quiet"], capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and run.stdout == ""
    lines = run.stderr.strip().splitlines()
    assert len(lines) == 1 and "plant.model: MuJoCo refused the robot model" in lines[0]


def test_the_mujoco_plant_keeps_every_preset_up_briefly():
    """Every preset compiles and stands upright on its ball, nothing missed by the nominal."""
    for name in PRESETS:
        backend = make_backend("mujoco", _spec(name))
        residual = np.zeros((1, 2, 2))
        for _ in range(20):
            backend.step(np.zeros((1, 2)), np.zeros((1, 2, 2)), residual)
        assert np.all(np.abs(backend.state[0]) < 1e-3)
        assert np.all(np.abs(residual) < 0.05)       # nothing the nominal model misses at rest


def test_yaw_is_the_turn_about_the_body_axis_whatever_the_tilts():
    for tx, ty, yaw in ((0.0, 0.0, 0.4), (0.3, -0.2, 0.0), (0.25, 0.25, -1.1)):
        assert yaw_from_quat(quat_from_tilts(tx, ty, yaw)) == pytest.approx(yaw, abs=1e-12)
