# Copyright 2026 IASBRR developers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
Pictures of a run: the team in 3D, rendered offscreen with MuJoCo, as an mp4 or a still.

The rendering is kinematic: a MuJoCo scene (MJCF built here from the scenario) whose robots are
posed from a run's recorded states, nothing is simulated. Any `RunResult` can be shown, the
in-process run's (`scripts/simulate.py --video`) or one rebuilt from a bag
(`iasbrr_studies.analysis.run_result`, `scripts/analyze.py --video`).

What is drawn
-------------
* each robot with the sizes of its preset (`iasbrr_sim.model`): the ball (radius ``r_k``, a
  checker texture that rolls without slip with the ball's travel), the body (up to ``2 l`` above
  the ball centre, ``l`` the COM height, ``body_radius`` wide at its flywheel disc), the three
  omniwheels where `iasbrr_sim.omniwheel` puts them, tilted by the recorded planar tilts
  (`iasbrr_sim.orientation.quat_from_tilts`; yaw is not part of the state and is drawn as 0);
* the virtual leader (gold, incl. its avoidance shift) and each robot's reference, the formation
  target it tracks (a disc in the robot's colour, joined to the leader);
* the obstacles as grey pillars with their field's safe radius translucent on the floor
  (`obstacle_field.potential.FieldConfig.obstacle_safe_radius`);
* the trails of the robots' and the leader's paths; a floor with a 1 m grid.

The camera follows the team: it looks at the centroid of the robots and the leader from a fixed
azimuth and elevation and zooms with the team's spread, widening to take in obstacles the team
is about to pass (``camera="follow"``); ``camera="overview"`` frames the whole run at once.

Rendering needs an OpenGL context: ``MUJOCO_GL=egl`` (headless) is set when this module is
imported unless the environment sets it (MuJoCo reads it when it is first imported, so import
this module first). Videos are H.264 mp4 through PyAV (``av``). A missing GL, an option out of
range or a path that cannot be written raise `VideoError` (a one-line `InputError`); nothing is
left half-written (the file is written beside the target and renamed at the end).
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import tempfile
import threading
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Iterator

import numpy as np

from iasbrr_common.console import InputError
from iasbrr_sim.model import STATE_THETA, STATE_X, RobotParams
from iasbrr_sim.omniwheel import Omniwheels
from iasbrr_sim.orientation import quat_from_tilts

os.environ.setdefault("MUJOCO_GL", "egl")       # headless, unless the user chose a backend

__all__ = ["VideoError", "VideoOptions", "CAMERAS", "scene_xml", "roll_ball", "robot_pose",
           "camera_path", "TeamScene", "TeamRenderer", "write_video", "write_still",
           "check_target", "add_video_arguments", "options_from_args", "renderer_from_args",
           "render_from_args"]

CAMERAS = ("follow", "overview")
MAX_SIZE = (7680, 4320)         # the largest frame [px]
MAX_FRAMES = 100_000            # the most frames a video may have
TRAIL_PERIOD_S = 0.1            # one trail segment per this much sim time, at most
MAX_GEOM = 20_000               # geoms the renderer's scene holds, trails included
TRAIL_GEOMS = 15_000            # of which the trails take at most (coarser on long runs)
ROLL_PERIOD_S = 0.005           # the ball's rolling is integrated over steps of this length
CAMERA_TAU_S = 1.0              # time constant of the camera's smoothing [s of sim time]
FLOOR_HALF_SIZE = 200.0         # [m]
LAMP_DIR = (0.15, 0.3, -1.0)    # the lamp's direction; it hangs LAMP_HEIGHT x distance up
LAMP_HEIGHT = 2.0
LOOK_HEIGHT = 0.3               # the camera looks at this height above the floor [m]
MIN_DISTANCE = 2.5              # the camera comes no closer [m]
FOVY_DEG = 40.0                 # the camera's vertical field of view
# Robot colours (matplotlib's tab10, as the analysis figures use), RGB in [0, 1].
COLORS = ((0.122, 0.467, 0.706), (1.000, 0.498, 0.055), (0.173, 0.627, 0.173),
          (0.839, 0.153, 0.157), (0.580, 0.404, 0.741), (0.549, 0.337, 0.294),
          (0.890, 0.467, 0.761), (0.498, 0.498, 0.498), (0.737, 0.741, 0.133),
          (0.090, 0.745, 0.812))
LEADER_RGBA = (0.95, 0.70, 0.10, 1.0)


class VideoError(InputError):
    """A picture cannot be made: no GL, a bad option, a path that cannot be written."""


@dataclass(frozen=True)
class VideoOptions:
    """How a run is filmed."""

    fps: float = 30.0               # frames per second of the video
    width: int = 1280               # [px], even (H.264 in yuv420p)
    height: int = 720               # [px], even
    speed: float = 1.0              # sim seconds per video second
    camera: str = "follow"          # one of CAMERAS
    azimuth: float = 90.0           # [deg]: 90 looks along +y, x to the right
    elevation: float = -35.0        # [deg] below the horizon
    crf: int = 23                   # x264 constant rate factor (0-51, lower is better)

    def __post_init__(self) -> None:
        checks = [("fps", self.fps > 0 and math.isfinite(self.fps), "a positive number"),
                  ("speed", self.speed > 0 and math.isfinite(self.speed), "a positive number"),
                  ("width", 16 <= self.width <= MAX_SIZE[0] and self.width % 2 == 0,
                   f"an even number in 16..{MAX_SIZE[0]}"),
                  ("height", 16 <= self.height <= MAX_SIZE[1] and self.height % 2 == 0,
                   f"an even number in 16..{MAX_SIZE[1]}"),
                  ("camera", self.camera in CAMERAS, f"one of {', '.join(CAMERAS)}"),
                  ("azimuth", math.isfinite(self.azimuth), "a finite number of degrees"),
                  ("elevation", -90.0 < self.elevation < 0.0, "between -90 and 0 degrees"),
                  ("crf", 0 <= self.crf <= 51, "an integer 0-51")]
        for name, ok, what in checks:
            if not ok:
                raise VideoError(f"video {name}: must be {what}, got {getattr(self, name)!r}")


# --------------------------------------------------------------------------- the scene

def _rgba(rgb, alpha: float = 1.0) -> str:
    return " ".join(f"{c:.3g}" for c in (*rgb[:3], alpha))


def _vec(*values: float) -> str:
    return " ".join(f"{v:.6g}" for v in values)


def _robot_geoms(body: ET.Element, robot: RobotParams, rgb) -> None:
    """Add the geoms of one robot's body (frame: ball centre, z along the body axis)."""
    plane = robot.planes[0]
    r_k, l, r_b = plane.r_k, plane.l, robot.body_radius
    wheels = Omniwheels.from_params(robot)
    r_w = min(plane.r_w, 0.4 * r_k)     # a direct drive (r_w = r_k) is drawn as a small wheel
    top_of_wheels = 0.0
    for contact, drive in zip(wheels.contacts, wheels.drives):
        normal = contact / r_k
        centre = (r_k + r_w) * normal
        ET.SubElement(body, "geom", type="cylinder", size=_vec(r_w, 0.3 * r_w),
                      pos=_vec(*centre), zaxis=_vec(*np.cross(normal, drive)),
                      rgba="0.15 0.15 0.17 1")
        top_of_wheels = max(top_of_wheels, centre[2] + r_w)
    bottom = max(top_of_wheels, r_k) + 0.01
    hull = 0.55 * r_b
    ET.SubElement(body, "geom", type="cylinder", size=_vec(0.8 * r_b, 0.012),
                  pos=_vec(0, 0, bottom), rgba="0.25 0.25 0.28 1")
    ET.SubElement(body, "geom", type="cylinder", size=_vec(hull, 0.5 * (2 * l - bottom)),
                  pos=_vec(0, 0, 0.5 * (2 * l + bottom)), rgba=_rgba(rgb))
    ET.SubElement(body, "geom", type="ellipsoid", size=_vec(hull, hull, 0.35 * hull),
                  pos=_vec(0, 0, 2 * l), rgba=_rgba(rgb))
    # The flywheel: a disc about the body axis at the COM height, as wide as the footprint.
    ET.SubElement(body, "geom", type="cylinder", size=_vec(r_b, 0.015), pos=_vec(0, 0, l),
                  rgba="0.78 0.80 0.84 1")
    ET.SubElement(body, "geom", type="box", size=_vec(0.98 * r_b, 0.02, 0.016),
                  pos=_vec(0, 0, l), rgba=_rgba(rgb))


def scene_xml(robot: RobotParams, n: int, obstacles: tuple[tuple[float, float], ...] = (),
              width: int = 1280, height: int = 720) -> str:
    """
    Return the MJCF of the scene: ``n`` robots of model ``robot``, the leader, the obstacles.

    ``obstacles`` are ``(radius, safe_radius)`` pairs [m]. Every moving thing is a mocap body
    (`TeamScene.pose` places them): ``ball<i>``, ``body<i>``, ``target<i>`` (i from 0),
    ``leader``, ``obstacle<j>`` and the ``lamp``. The model is for rendering only (nothing is
    simulated). ``width`` and ``height`` size the offscreen framebuffer.
    """
    if n < 1:
        raise VideoError(f"the scene needs at least one robot, got {n}")
    r_k = robot.planes[0].r_k
    root = ET.Element("mujoco", model="iasbrr_team")
    ET.SubElement(root, "compiler", angle="radian")
    visual = ET.SubElement(root, "visual")
    ET.SubElement(visual, "global", offwidth=str(width), offheight=str(height),
                  fovy=f"{FOVY_DEG:g}")
    ET.SubElement(visual, "quality", shadowsize="4096", offsamples="4")
    ET.SubElement(visual, "headlight", ambient="0.3 0.3 0.3", diffuse="0.3 0.3 0.3",
                  specular="0.1 0.1 0.1")
    ET.SubElement(visual, "map", znear="0.01", zfar="500", haze="0.2")
    ET.SubElement(visual, "rgba", haze="0.80 0.85 0.92 1")
    asset = ET.SubElement(root, "asset")
    ET.SubElement(asset, "texture", name="sky", type="skybox", builtin="gradient",
                  rgb1="0.80 0.85 0.92", rgb2="0.35 0.45 0.60", width="256", height="256")
    ET.SubElement(asset, "texture", name="grid", type="2d", builtin="checker", mark="edge",
                  rgb1="0.86 0.86 0.85", rgb2="0.80 0.80 0.80", markrgb="0.55 0.57 0.60",
                  width="512", height="512")
    # texuniform: texrepeat counts repetitions per metre; a checker repetition is 2 x 2 cells.
    ET.SubElement(asset, "material", name="floor", texture="grid", texuniform="true",
                  texrepeat="0.5 0.5")
    ET.SubElement(asset, "texture", name="ball", type="cube", builtin="checker",
                  rgb1="0.12 0.12 0.14", rgb2="0.92 0.92 0.92", width="64", height="64")
    ET.SubElement(asset, "material", name="ball", texture="ball", specular="0.4",
                  shininess="0.6")
    world = ET.SubElement(root, "worldbody")
    # The lamp travels with the camera (`TeamRenderer.frame`): its shadow map covers the view.
    rig = ET.SubElement(world, "body", name="lamp", mocap="true")
    ET.SubElement(rig, "light", name="lamp", mode="fixed", directional="false",
                  castshadow="true", pos="0 0 0", dir=_vec(*LAMP_DIR), cutoff="40",
                  exponent="1", diffuse="0.55 0.55 0.55", specular="0.2 0.2 0.2",
                  attenuation="1 0 0")
    # Translucent floor marks (safe radii, halos) sit with their top face just above the
    # floor: lower, they are hidden; higher, they shadow themselves.
    ET.SubElement(world, "geom", name="floor", type="plane", material="floor",
                  size=_vec(FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.1))
    for i in range(n):
        rgb = COLORS[i % len(COLORS)]
        ball = ET.SubElement(world, "body", name=f"ball{i}", mocap="true")
        ET.SubElement(ball, "geom", type="sphere", size=_vec(r_k), material="ball")
        body = ET.SubElement(world, "body", name=f"body{i}", mocap="true")
        _robot_geoms(body, robot, rgb)
        target = ET.SubElement(world, "body", name=f"target{i}", mocap="true")
        ET.SubElement(target, "geom", type="cylinder", size=_vec(0.07, 0.003),
                      pos=_vec(0, 0, 0.003), rgba=_rgba(rgb))
        ET.SubElement(target, "geom", type="cylinder", size=_vec(0.12, 0.001),
                      pos=_vec(0, 0, -0.0005), rgba=_rgba(rgb, 0.35))
    leader = ET.SubElement(world, "body", name="leader", mocap="true")
    top = 2.0 * robot.planes[0].l + r_k + 0.3       # above the robots' heads
    ET.SubElement(leader, "geom", type="sphere", size=_vec(0.06), pos=_vec(0, 0, top),
                  rgba=_rgba(LEADER_RGBA))
    ET.SubElement(leader, "geom", type="cylinder", size=_vec(0.006, 0.5 * top),
                  pos=_vec(0, 0, 0.5 * top), rgba=_rgba(LEADER_RGBA, 0.5))
    ET.SubElement(leader, "geom", type="cylinder", size=_vec(0.05, 0.003),
                  pos=_vec(0, 0, 0.003), rgba=_rgba(LEADER_RGBA))
    ET.SubElement(leader, "geom", type="cylinder", size=_vec(0.12, 0.001),
                  pos=_vec(0, 0, -0.0005), rgba=_rgba(LEADER_RGBA, 0.35))
    for j, (radius, safe) in enumerate(obstacles):
        ob = ET.SubElement(world, "body", name=f"obstacle{j}", mocap="true")
        ET.SubElement(ob, "geom", type="cylinder", size=_vec(max(radius, 0.02), 0.5),
                      pos=_vec(0, 0, 0.5), rgba="0.45 0.45 0.50 1")
        ET.SubElement(ob, "geom", type="cylinder", size=_vec(safe, 0.001),
                      pos=_vec(0, 0, -0.0005), rgba="0.85 0.15 0.15 0.25")
    return ET.tostring(root, encoding="unicode")


# --------------------------------------------------------------------------- poses

def _quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton products ``a b`` of quaternions (..., 4) in (w, x, y, z)."""
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def roll_ball(xy: np.ndarray, r_k: float) -> np.ndarray:
    """
    Return the ball orientations (M, n, 4) along the ball-centre path ``xy`` (M, n, 2) [m].

    Rolling without slip: a travel ``d`` turns the ball by ``|d| / r_k`` about ``z x d``, in
    the world frame; the first orientation is the identity.
    """
    xy = np.asarray(xy, dtype=float)
    quats = np.empty(xy.shape[:2] + (4,))
    q = np.zeros(xy.shape[1:2] + (4,))
    q[:, 0] = 1.0
    quats[0] = q
    for m in range(1, xy.shape[0]):
        d = xy[m] - xy[m - 1]
        dist = np.hypot(d[:, 0], d[:, 1])
        half = 0.5 * dist / r_k
        safe = np.where(dist > 0.0, dist, 1.0)
        s = np.sin(half) / safe
        turn = np.stack([np.cos(half), -d[:, 1] * s, d[:, 0] * s, np.zeros_like(s)], axis=-1)
        q = _quat_mul(turn, q)
        q /= np.linalg.norm(q, axis=-1, keepdims=True)
        quats[m] = q
    return quats


def robot_pose(state: np.ndarray, r_k: float) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the ball centre (3,) [m] and the body orientation (4,) of a robot state (2, 4).

    The ball sits on the floor at ``(x, y, r_k)``; the body turns about the ball centre by the
    planar tilts (`iasbrr_sim.orientation.quat_from_tilts`, yaw 0).
    """
    x, y = state[:, STATE_X]
    return (np.array([x, y, r_k]),
            quat_from_tilts(float(state[0, STATE_THETA]), float(state[1, STATE_THETA])))


def _smooth(values: np.ndarray, alpha: float) -> np.ndarray:
    """Zero-lag smoothing over axis 0: a first-order low-pass run forward, then backward."""
    out = np.array(values, dtype=float)
    for m in range(1, len(out)):
        out[m] = alpha * out[m - 1] + (1.0 - alpha) * out[m]
    for m in range(len(out) - 2, -1, -1):
        out[m] = alpha * out[m + 1] + (1.0 - alpha) * out[m]
    return out


@dataclass(frozen=True)
class CameraPath:
    """Where the camera looks (F, 3) [m] and from how far (F,) [m], per frame."""

    lookat: np.ndarray
    distance: np.ndarray


def camera_path(result, frames: np.ndarray, options: VideoOptions,
                safe_radii: np.ndarray) -> CameraPath:
    """
    Return the camera of each frame (step indexes ``frames``) of ``result``.

    ``follow``: the box around the robots, their targets and the leader, widened by every
    obstacle disc (its safe radius ``safe_radii``) within a metre of it, smoothed over
    `CAMERA_TAU_S`. ``overview``: the box around the whole run. The camera looks at the box's
    centre from far enough to see a circle round the box in the narrower field of view.
    """
    state, leader = result.state[:, :, :, STATE_X], result.leader[:, None, 0]
    if options.camera == "overview":
        every = np.concatenate([state, result.reference, leader], axis=1).reshape(-1, 2)
        lo = np.broadcast_to(every.min(axis=0), (len(frames), 2)).copy()
        hi = np.broadcast_to(every.max(axis=0), (len(frames), 2)).copy()
    else:
        points = np.concatenate([state[frames], result.reference[frames], leader[frames]],
                                axis=1)
        lo, hi = points.min(axis=1), points.max(axis=1)
    for j, r in enumerate(safe_radii):
        if options.camera == "overview":
            c = result.obstacles[:, j]
            lo, hi = np.minimum(lo, c.min(axis=0) - r), np.maximum(hi, c.max(axis=0) + r)
            continue
        c = result.obstacles[frames, j]
        near = (np.maximum(lo - (c + r), (c - r) - hi).max(axis=1) < 1.0)[:, None]
        lo = np.where(near, np.minimum(lo, c - r), lo)
        hi = np.where(near, np.maximum(hi, c + r), hi)
    centre = 0.5 * (lo + hi)
    # The box (0.4 m wider for the bodies, up to the robots' tops) in the camera's axes.
    az, el = math.radians(options.azimuth), math.radians(options.elevation)
    forward = np.array([math.cos(az) * math.cos(el), math.sin(az) * math.cos(el), math.sin(el)])
    right = np.array([math.sin(az), -math.cos(az), 0.0])
    up = np.cross(right, forward)
    half = 0.5 * (hi - lo) + 0.4
    height = 2.0 * result.scenario.nominal.planes[0].l + 0.3
    corners = np.array([(sx, sy, z) for sx in (-1, 1) for sy in (-1, 1)
                        for z in (0.0, height)])                     # (8, 3) unit box
    box = corners[None] * np.concatenate([half, np.ones((len(frames), 1))], axis=1)[:, None]
    box[..., 2] -= LOOK_HEIGHT

    # A perspective camera at lookat - d forward sees p (relative to lookat) at the screen
    # offsets (p.right, p.up) / (d + p.forward): the least d that keeps every corner in view.
    depth = box @ forward
    vfov = math.radians(FOVY_DEG)
    hfov = 2.0 * math.atan(math.tan(vfov / 2.0) * options.width / options.height)
    distance = np.maximum(np.abs(box @ right) / math.tan(hfov / 2.0) - depth,
                          np.abs(box @ up) / math.tan(vfov / 2.0) - depth).max(axis=1)
    distance = np.maximum(1.05 * distance, MIN_DISTANCE)
    if options.camera == "follow":
        # Widen the view ahead of need (a running maximum over one time constant each side),
        # then smooth.
        frames_tau = options.fps * CAMERA_TAU_S / options.speed
        wide = distance.copy()
        for shift in range(1, int(math.ceil(frames_tau)) + 1):
            wide[shift:] = np.maximum(wide[shift:], distance[:-shift])
            wide[:-shift] = np.maximum(wide[:-shift], distance[shift:])
        alpha = math.exp(-1.0 / frames_tau)
        centre, distance = _smooth(centre, alpha), _smooth(wide, alpha)
    lookat = np.concatenate([centre, np.full((len(frames), 1), LOOK_HEIGHT)], axis=1)
    return CameraPath(lookat=lookat, distance=distance)


# --------------------------------------------------------------------------- rendering

def _mujoco():
    """Import MuJoCo (its GL backend is chosen from ``MUJOCO_GL`` on its first import)."""
    try:
        import mujoco
    except Exception as exc:                # e.g. an invalid MUJOCO_GL
        raise VideoError(f"MuJoCo cannot be loaded for rendering: {exc}") from None
    return mujoco


class TeamScene:
    """The MuJoCo model and data of one scenario's scene (no GL): poses it from a run."""

    def __init__(self, scenario, width: int = 1280, height: int = 720) -> None:
        mujoco = _mujoco()
        self.mujoco, self.scenario = mujoco, scenario
        field = scenario.field
        self.safe_radii = np.array([field.obstacle_safe_radius(o.radius) if field is not None
                                    else o.radius for o in scenario.obstacles], dtype=float)
        self.r_k = scenario.nominal.planes[0].r_k
        xml = scene_xml(scenario.nominal, scenario.n,
                        tuple(zip((o.radius for o in scenario.obstacles), self.safe_radii)),
                        width, height)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.data = mujoco.MjData(self.model)
        bodies = [self.model.body(b) for b in range(self.model.nbody)]
        self.mocap = {b.name: int(b.mocapid[0]) for b in bodies if b.mocapid[0] >= 0}

    def pose(self, result, k: int, ball_quat: np.ndarray, lamp=(0.0, 0.0, 10.0)) -> None:
        """
        Place the mocap bodies as at step ``k`` of ``result``.

        The balls turned by ``ball_quat`` (n, 4) (`roll_ball`), the lamp at ``lamp`` [m].
        """
        d, mocap = self.data, self.mocap
        for i in range(result.state.shape[1]):
            centre, body = robot_pose(result.state[k, i], self.r_k)
            d.mocap_pos[mocap[f"ball{i}"]] = centre
            d.mocap_quat[mocap[f"ball{i}"]] = ball_quat[i]
            d.mocap_pos[mocap[f"body{i}"]] = centre
            d.mocap_quat[mocap[f"body{i}"]] = body
            d.mocap_pos[mocap[f"target{i}"]] = (*result.reference[k, i], 0.0)
        d.mocap_pos[mocap["leader"]] = (*result.leader[k, 0], 0.0)
        for j in range(result.obstacles.shape[1]):
            d.mocap_pos[mocap[f"obstacle{j}"]] = (*result.obstacles[k, j], 0.0)
        d.mocap_pos[mocap["lamp"]] = lamp
        self.mujoco.mj_kinematics(self.model, d)
        self.mujoco.mj_camlight(self.model, d)      # the lamp follows its mocap body


class TeamRenderer:
    """A `TeamScene` with its offscreen GL context: renders the frames of a run."""

    def __init__(self, scenario, options: VideoOptions = VideoOptions()) -> None:
        self.scene = TeamScene(scenario, options.width, options.height)
        mujoco = self.mujoco = self.scene.mujoco
        self.options, self.safe_radii, self.r_k = options, self.scene.safe_radii, self.scene.r_k
        try:
            self.renderer = mujoco.Renderer(self.scene.model, options.height, options.width,
                                            max_geom=MAX_GEOM)
        except Exception as exc:            # no GL: the backend's own words say which part
            backend = os.environ.get("MUJOCO_GL", "")
            raise VideoError(f"no OpenGL context for offscreen rendering "
                             f"(MUJOCO_GL={backend}): {str(exc).splitlines()[0]}") from None
        self.camera = mujoco.MjvCamera()
        self.camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        self.camera.azimuth, self.camera.elevation = options.azimuth, options.elevation

    def close(self) -> None:
        """Free the GL context."""
        self.renderer.close()

    def _segment(self, a, b, width: float, rgba) -> None:
        scn = self.renderer.scene
        if scn.ngeom >= scn.maxgeom:
            return
        g = scn.geoms[scn.ngeom]
        self.mujoco.mjv_initGeom(g, self.mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3),
                                 np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
        self.mujoco.mjv_connector(g, self.mujoco.mjtGeom.mjGEOM_CAPSULE, width,
                                  np.asarray(a, dtype=float), np.asarray(b, dtype=float))
        g.category = self.mujoco.mjtCatBit.mjCAT_DECOR
        scn.ngeom += 1

    def _trails(self, result, k: int) -> None:
        n = result.state.shape[1]
        every = max(1, int(round(TRAIL_PERIOD_S / result.scenario.dt)),
                    int(math.ceil(k * (n + 1) / TRAIL_GEOMS)))
        ks = np.append(np.arange(0, k, every), k)
        z = 0.006
        tracks = [(result.state[ks, i, :, STATE_X], COLORS[i % len(COLORS)]) for i in range(n)]
        tracks.append((result.leader[ks, 0], LEADER_RGBA[:3]))
        for xy, rgb in tracks:
            for a, b in zip(xy[:-1], xy[1:]):
                if np.hypot(*(b - a)) > 1e-4:
                    self._segment((a[0], a[1], z), (b[0], b[1], z), 0.012, (*rgb, 1.0))
        for i in range(n):                          # the formation: leader to each target
            a, b = result.leader[k, 0], result.reference[k, i]
            self._segment((a[0], a[1], 0.008), (b[0], b[1], 0.008), 0.007,
                          (*COLORS[i % len(COLORS)], 1.0))

    def frame(self, result, k: int, ball_quat: np.ndarray, lookat, distance: float) -> np.ndarray:
        """Return the image (height, width, 3) uint8 of step ``k`` seen from the given camera."""
        self.camera.lookat[:] = lookat
        self.camera.distance = distance
        back = np.asarray(LAMP_DIR) / np.linalg.norm(LAMP_DIR)
        self.scene.pose(result, k, ball_quat, np.asarray(lookat) - back * LAMP_HEIGHT * distance)
        self.renderer.update_scene(self.scene.data, camera=self.camera)
        self._trails(result, k)
        return self.renderer.render()


def _frames(result, options: VideoOptions) -> np.ndarray:
    """Step indexes of the video's frames: real time times ``speed``, from 0 to the last step."""
    dt, last = result.scenario.dt, len(result.t) - 1
    count = int(math.floor(last * dt * options.fps / options.speed + 1e-9)) + 1
    if count > MAX_FRAMES:
        raise VideoError(f"video: {count} frames is more than the limit of {MAX_FRAMES}; "
                         f"raise the speed or lower the frame rate")
    return np.minimum(np.round(np.arange(count) * options.speed / (options.fps * dt)),
                      last).astype(int)


def _ball_turns(result, frames: np.ndarray, r_k: float) -> np.ndarray:
    """Ball orientations (F, n, 4) at the frames, rolled along the path at `ROLL_PERIOD_S`."""
    every = max(1, int(round(ROLL_PERIOD_S / result.scenario.dt)))
    grid = np.union1d(np.arange(0, int(frames.max()) + 1, every), frames)
    quats = roll_ball(result.state[grid][:, :, :, STATE_X], r_k)
    return quats[np.searchsorted(grid, frames)]


# --------------------------------------------------------------------------- files

def check_target(path: str | os.PathLike) -> Path:
    """Return ``path`` as a Path if a file can be created there, else raise `VideoError`."""
    target = Path(path)
    parent = target.parent
    if target.is_dir():
        raise VideoError(f"{target}: is a directory, not a file name")
    if not parent.is_dir():
        raise VideoError(f"{target}: cannot be written: folder {parent} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise VideoError(f"{target}: cannot be written: folder {parent} is not writable")
    return target


def _terminate(signum, frame):
    raise SystemExit(128 + signum)


@contextmanager
def _atomic(path: str | os.PathLike) -> Iterator[Path]:
    """
    Yield a temporary file beside ``path``; rename it to ``path`` on success, else remove it.

    A SIGTERM meanwhile (in the main thread) ends the program as usual, after the removal.
    """
    target = check_target(path)
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix,
                                   dir=target.parent)
    except OSError as exc:
        raise VideoError(f"{target}: cannot be written: {exc.strerror}") from None
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    main = threading.current_thread() is threading.main_thread()
    before = signal.signal(signal.SIGTERM, _terminate) if main else None
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~umask)           # as a plain open() would have made it
        os.replace(tmp, target)
    except OSError as exc:
        raise VideoError(f"{target}: cannot be written: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
        if main:
            signal.signal(signal.SIGTERM, before)


def write_video(result, path: str | os.PathLike, options: VideoOptions = VideoOptions(),
                renderer: TeamRenderer | None = None, progress=None) -> Path:
    """
    Render ``result`` (a `RunResult`) to an H.264 mp4 at ``path``; return the path.

    ``renderer``: one made for ``result.scenario`` with ``options`` (default: made here).
    ``progress(done, total)`` is called after each frame.
    """
    import av
    own = renderer is None
    renderer = TeamRenderer(result.scenario, options) if own else renderer
    try:
        frames = _frames(result, options)
        cam = camera_path(result, frames, options, renderer.safe_radii)
        turns = _ball_turns(result, frames, renderer.r_k)
        with _atomic(path) as tmp:
            with av.open(str(tmp), mode="w", format="mp4") as container:
                stream = container.add_stream(
                    "libx264", rate=Fraction(options.fps).limit_denominator(1001),
                    options={"crf": str(options.crf), "preset": "medium"})
                stream.width, stream.height, stream.pix_fmt = (options.width, options.height,
                                                               "yuv420p")
                for f, k in enumerate(frames):
                    image = renderer.frame(result, int(k), turns[f], cam.lookat[f],
                                           float(cam.distance[f]))
                    container.mux(stream.encode(av.VideoFrame.from_ndarray(image,
                                                                           format="rgb24")))
                    if progress is not None:
                        progress(f + 1, len(frames))
                container.mux(stream.encode())
    finally:
        if own:
            renderer.close()
    return Path(path)


def write_still(result, path: str | os.PathLike, time_s: float | None = None,
                options: VideoOptions = VideoOptions(),
                renderer: TeamRenderer | None = None) -> Path:
    """
    Render one frame of ``result`` at ``time_s`` (default: mid-run) to a PNG at ``path``.

    The camera is the video's at that instant (``follow``: smoothed over the frames before and
    after it, as in the video).
    """
    from matplotlib.image import imsave
    own = renderer is None
    renderer = TeamRenderer(result.scenario, options) if own else renderer
    try:
        frames = _frames(result, options)
        t_end = float(result.t[-1])
        t = 0.5 * t_end if time_s is None else float(time_s)
        if not 0.0 <= t <= t_end + 1e-9:
            raise VideoError(f"still time {t:g} s: outside the run (0 to {t_end:g} s)")
        f = int(np.argmin(np.abs(frames * result.scenario.dt - t)))
        cam = camera_path(result, frames, options, renderer.safe_radii)
        turns = _ball_turns(result, frames[:f + 1], renderer.r_k)
        image = renderer.frame(result, int(frames[f]), turns[f], cam.lookat[f],
                               float(cam.distance[f]))
        with _atomic(path) as tmp:
            imsave(tmp, image, format="png")
    finally:
        if own:
            renderer.close()
    return Path(path)


# --------------------------------------------------------------------------- command line

def add_video_arguments(parser: argparse.ArgumentParser) -> None:
    """Add --video, --still and their options to a command's ``parser``."""
    d = VideoOptions()
    g = parser.add_argument_group("pictures (3D, rendered offscreen with MuJoCo)")
    g.add_argument("--video", metavar="FILE.mp4", help="render the run to an H.264 mp4")
    g.add_argument("--still", metavar="FILE.png", help="render one frame of the run to a PNG")
    g.add_argument("--still-time", type=float, metavar="S",
                   help="sim time of the still [s] (default: mid-run)")
    g.add_argument("--video-size", default=f"{d.width}x{d.height}", metavar="WxH",
                   help=f"frame size in pixels, even numbers (default {d.width}x{d.height})")
    g.add_argument("--video-fps", type=float, default=d.fps, metavar="FPS",
                   help=f"frames per second (default {d.fps:g})")
    g.add_argument("--video-speed", type=float, default=d.speed, metavar="X",
                   help="sim seconds per video second (default 1: real time)")
    g.add_argument("--camera", choices=CAMERAS, default=d.camera,
                   help="follow the team (default) or show the whole run at once")
    g.add_argument("--camera-azimuth", type=float, default=d.azimuth, metavar="DEG",
                   help=f"direction the camera looks in, from +x toward +y (default "
                        f"{d.azimuth:g}: along +y, x to the right)")
    g.add_argument("--camera-elevation", type=float, default=d.elevation, metavar="DEG",
                   help=f"how far the camera looks down, -90..0 (default {d.elevation:g})")


def options_from_args(args: argparse.Namespace) -> VideoOptions:
    """Return the `VideoOptions` of parsed `add_video_arguments` options."""
    try:
        width, height = (int(v) for v in args.video_size.lower().split("x"))
    except ValueError:
        raise VideoError(f"--video-size: expected WxH, e.g. 1280x720, got "
                         f"{args.video_size!r}") from None
    return VideoOptions(fps=args.video_fps, width=width, height=height, speed=args.video_speed,
                        camera=args.camera, azimuth=args.camera_azimuth,
                        elevation=args.camera_elevation)


def renderer_from_args(args: argparse.Namespace, scenario) -> TeamRenderer | None:
    """
    Check the ``--video`` / ``--still`` targets and open the scenario's renderer.

    None when neither is asked for. Call it before a long run: a bad path or a missing GL
    fails at once.
    """
    if not (args.video or args.still):
        return None
    for path in (args.video, args.still):
        if path:
            check_target(path)
    return TeamRenderer(scenario, options_from_args(args))


def render_from_args(args: argparse.Namespace, result, renderer: TeamRenderer | None,
                     quiet: bool = False) -> None:
    """Write the ``--video`` / ``--still`` of ``result`` with ``renderer``, then close it."""
    if renderer is None:
        return

    def progress(done: int, total: int) -> None:
        if not quiet and (done == total or done % max(1, total // 10) == 0):
            print(f"video: frame {done} / {total}", file=sys.stderr, flush=True)

    try:
        if args.video:
            path = write_video(result, args.video, renderer.options, renderer, progress)
            print(f"video written to {path}", file=sys.stderr)
        if args.still:
            path = write_still(result, args.still, args.still_time, renderer.options, renderer)
            print(f"still written to {path}", file=sys.stderr)
    finally:
        renderer.close()
