"""3D pictures of a run (`iasbrr_studies.video`): the scene, the poses, the files, the errors.

The scene and pose tests need no GL. The rendering tests make a tiny video (a few frames, a
small size) and skip, with the reason, only when no offscreen GL context can be created here.
"""

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from iasbrr_studies import video
from iasbrr_bringup.inprocess import RunResult
from iasbrr_bringup.scenario import load_scenario
from iasbrr_sim.model import STATE_THETA, STATE_X, preset
from iasbrr_sim.orientation import tilts_from_quat, up_axis

from _infra import ROOT

SIMULATE = ROOT / "scripts" / "simulate.py"


def _run(scenario, steps: int = 41, seed: int = 0) -> RunResult:
    """A made-up run of ``scenario`` (no simulation): the robots drift and lean."""
    rng = np.random.default_rng(seed)
    n, k = scenario.n, len(scenario.obstacles)
    t = np.arange(steps) * scenario.dt
    leader = np.zeros((steps, 3, 2))
    leader[:, 0, 0] = 0.3 * t
    state = np.zeros((steps, n, 2, 4))
    state[:, :, :, STATE_X] = leader[:, None, 0] + scenario.offsets[None]
    state[:, :, :, STATE_THETA] = rng.uniform(-0.2, 0.2, (n, 2))[None]
    reference = state[:, :, :, STATE_X].copy()
    obstacles = np.broadcast_to(np.array([o.position for o in scenario.obstacles],
                                         dtype=float).reshape(k, 2), (steps, k, 2)).copy()
    return RunResult(scenario=scenario, t=t, state=state, u=np.zeros((steps, n, 2)),
                     motors=np.zeros((steps, n, 3)), diag=np.zeros((steps, n, 2, 1)),
                     reference=reference, target=reference, leader=leader, obstacles=obstacles,
                     steps_done=steps, wall_time_s=0.0, fell=False)


@pytest.fixture(scope="module")
def obstacles_scenario():
    return load_scenario("circle_obstacles")


@pytest.mark.parametrize("robot", ["kugle", "cmu"])
@pytest.mark.parametrize("n", [1, 4])
@pytest.mark.parametrize("obstacles", [(), ((0.3, 1.2), (0.0, 0.9))])
def test_the_scene_builds_for_any_team_with_and_without_obstacles(robot, n, obstacles):
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(video.scene_xml(preset(robot), n, obstacles))
    names = {model.body(b).name for b in range(model.nbody) if model.body(b).mocapid[0] >= 0}
    assert names == ({f"{p}{i}" for i in range(n) for p in ("ball", "body", "target")}
                     | {f"obstacle{j}" for j in range(len(obstacles))} | {"leader", "lamp"})
    ball = model.geom(model.body("ball0").geomadr[0])
    assert ball.size[0] == pytest.approx(preset(robot).planes[0].r_k)
    # The flywheel disc is as wide as the robot's footprint; the safe radius is drawn.
    disc_radii = model.geom_size[model.geom_bodyid == model.body("body0").id][:, 0]
    assert disc_radii.max() == pytest.approx(preset(robot).body_radius)
    for j, (_, safe) in enumerate(obstacles):
        radii = model.geom_size[model.geom_bodyid == model.body(f"obstacle{j}").id][:, 0]
        assert np.isclose(radii, safe).any()


def test_a_scene_without_robots_is_refused():
    with pytest.raises(video.VideoError, match="at least one robot"):
        video.scene_xml(preset("kugle"), 0)


def test_a_posed_robot_leans_by_its_tilts_on_its_ball(obstacles_scenario):
    scene = video.TeamScene(obstacles_scenario, 320, 180)
    run = _run(obstacles_scenario)
    k = 7
    scene.pose(run, k, np.tile([1.0, 0.0, 0.0, 0.0], (obstacles_scenario.n, 1)))
    d = scene.data
    r_k = obstacles_scenario.nominal.planes[0].r_k
    for i in range(obstacles_scenario.n):
        body = scene.model.body(f"body{i}").id
        ball = scene.model.body(f"ball{i}").id
        x, y = run.state[k, i, :, STATE_X]
        np.testing.assert_allclose(d.xpos[ball], [x, y, r_k], atol=1e-12)
        np.testing.assert_allclose(d.xpos[body], [x, y, r_k], atol=1e-12)
        np.testing.assert_allclose(tilts_from_quat(d.xquat[body]), run.state[k, i, :, STATE_THETA],
                                   atol=1e-9)
        # The body's drawn axis is its z axis: the hull's centre lies along it.
        np.testing.assert_allclose(d.xmat[body].reshape(3, 3)[:, 2], up_axis(d.xquat[body]),
                                   atol=1e-12)
        lean_x = run.state[k, i, 0, STATE_THETA]
        assert np.sign(d.xmat[body].reshape(3, 3)[0, 2]) == np.sign(lean_x)    # toward +x
    np.testing.assert_allclose(d.xpos[scene.model.body("leader").id][:2], run.leader[k, 0])
    np.testing.assert_allclose(d.xpos[scene.model.body("obstacle0").id][:2],
                               run.obstacles[k, 0])


def test_the_ball_rolls_with_its_travel():
    r_k = 0.1
    # Along +x by a quarter turn, in small steps: a rotation by pi/2 about +y.
    xy = np.zeros((201, 2, 2))
    xy[:, 0, 0] = np.linspace(0.0, 0.5 * math.pi * r_k, 201)
    xy[:, 1, 1] = np.linspace(0.0, -2.0 * math.pi * r_k, 201)       # a full turn along -y
    q = video.roll_ball(xy, r_k)
    np.testing.assert_allclose(q[0], [[1, 0, 0, 0]] * 2)
    half = math.sqrt(0.5)
    np.testing.assert_allclose(q[-1, 0], [half, 0.0, half, 0.0], atol=1e-9)
    np.testing.assert_allclose(abs(q[-1, 1, 0]), 1.0, atol=1e-9)     # back to where it was
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("bad, match", [
    (dict(width=321), "video width: must be an even number in 16..7680"),
    (dict(height=100_000), "video height: must be an even number in 16..4320"),
    (dict(fps=0.0), "video fps: must be a positive number"),
    (dict(camera="drone"), "video camera: must be one of follow, overview"),
])
def test_bad_options_are_named(bad, match):
    with pytest.raises(video.VideoError, match=match):
        video.VideoOptions(**bad)


# --------------------------------------------------------------------------- rendering

SMALL = video.VideoOptions(width=160, height=96, fps=100.0)


@pytest.fixture(scope="module")
def renderer(obstacles_scenario):
    try:
        r = video.TeamRenderer(obstacles_scenario, SMALL)
    except video.VideoError as exc:
        pytest.skip(f"no offscreen GL here: {exc}")
    yield r
    r.close()


def test_a_tiny_render_is_a_valid_mp4_of_the_expected_frames(renderer, obstacles_scenario,
                                                             tmp_path):
    av = pytest.importorskip("av")
    run = _run(obstacles_scenario, steps=41)           # 0.04 s at 100 fps: 5 frames
    path = video.write_video(run, tmp_path / "run.mp4", SMALL, renderer)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mp4"]
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        assert stream.codec_context.name == "h264"
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 5
    assert frames[0].shape == (96, 160, 3)
    assert frames[0].std() > 5.0                        # a picture, not a blank


def test_a_still_is_a_png_of_the_frame_size(renderer, obstacles_scenario, tmp_path):
    from matplotlib.image import imread
    path = video.write_still(_run(obstacles_scenario), tmp_path / "still.png", 0.02, SMALL,
                             renderer)
    assert imread(path).shape[:2] == (96, 160)
    with pytest.raises(video.VideoError, match="outside the run"):
        video.write_still(_run(obstacles_scenario), tmp_path / "late.png", 99.0, SMALL, renderer)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["still.png"]


def test_a_render_that_fails_halfway_leaves_nothing(renderer, obstacles_scenario, tmp_path):
    def stop(done, total):
        if done == 2:
            raise KeyboardInterrupt

    target = tmp_path / "run.mp4"
    with pytest.raises(KeyboardInterrupt):
        video.write_video(_run(obstacles_scenario), target, SMALL, renderer, stop)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- the command line

def _simulate(tmp_path, *args, env=None):
    return subprocess.run([sys.executable, str(SIMULATE), "p2p", "--duration", "0.01",
                           "--quiet", *args], capture_output=True, text=True, timeout=300,
                          cwd=tmp_path, env={**os.environ, **(env or {})})


@pytest.mark.parametrize("target, match", [
    ("missing/run.mp4", "folder missing does not exist"),
    (".", "is a directory"),
])
def test_an_unwritable_video_path_is_one_line_and_exit_2(tmp_path, target, match):
    proc = _simulate(tmp_path, "--video", target)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and match in proc.stderr, proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("env", [
    {"MUJOCO_GL": "disable"},                                    # GL switched off
    {"MUJOCO_GL": "egl", "__EGL_VENDOR_LIBRARY_FILENAMES": "/nonexistent/egl_vendor.json"},
], ids=["gl-disabled", "egl-without-driver"])
def test_no_gl_is_one_line_and_exit_2(tmp_path, env):
    proc = _simulate(tmp_path, "--video", "run.mp4", env=env)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: no OpenGL context for offscreen rendering"), \
        proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_render_ended_by_sigterm_leaves_nothing(tmp_path):
    """The temporary file exists while frames are written; SIGTERM then removes it."""
    with subprocess.Popen([sys.executable, str(SIMULATE), "p2p", "--duration", "2", "--quiet",
                           "--video", "run.mp4", "--video-size", "160x96"],
                          cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True) as proc:
        try:
            for _ in range(6000):                           # up to 10 min on a loaded machine
                if proc.poll() is not None or list(tmp_path.glob(".run.mp4.*")):
                    break
                time.sleep(0.1)
            if proc.poll() is not None:
                err = proc.stderr.read()
                if "no OpenGL context" in err:
                    pytest.skip(err.strip())
                pytest.fail(f"the render ended before it could be stopped: {err}")
            proc.send_signal(signal.SIGTERM)
            assert proc.wait(timeout=60) == 128 + signal.SIGTERM
        finally:
            if proc.poll() is None:
                proc.kill()
    assert list(tmp_path.iterdir()) == []
