#!/usr/bin/env python3
"""
Draw where the 3D MuJoCo plant and the planar model part (docs/plant-3d.md's figure).

    scripts/plant_3d_figure.py [--out docs/plant_3d_models.png]

Open loop, nominal Kugle robot, no uncertainty, both plants from the same state: a diagonal lean
falling from growing initial tilts, a ball-torque step in both planes at once, the flywheel's
coupling from growing tilts, and the 3D body's yaw, which the planar model does not have.
"""

import argparse
import sys

import numpy as np

from iasbrr_common.console import run_main
from iasbrr_sim.backend import make_backend
from iasbrr_sim.model import PLANE_X, PLANE_Y, STATE_THETA, STATE_V, preset
from iasbrr_sim.plant import PlantSpec
from iasbrr_sim.orientation import yaw_from_quat

DT, SUBSTEPS = 1e-3, 2


def _run(model, initial, u, seconds, gyro=0.0):
    """Return times, planar states (steps, 2, 4) and the backend of one open-loop run."""
    nominal = preset("kugle")
    backend = make_backend(model, PlantSpec(nominal, nominal, gyro, DT, SUBSTEPS,
                                            np.array(initial, dtype=float)[None]))
    residual, tau = np.zeros((1, 2, 2)), np.zeros((1, 2, 2))
    states, yaws = [backend.state[0].copy()], [0.0]
    for _ in range(int(round(seconds / DT))):
        backend.step(np.array([u], dtype=float), tau, residual)
        states.append(backend.state[0].copy())
        if model == "mujoco":
            yaws.append(yaw_from_quat(backend.datas[0].qpos[3:7]))
        if np.abs(backend.state[0, :, STATE_THETA]).max() > 1.0:
            break
    return np.arange(len(states)) * DT, np.array(states), np.array(yaws)


def _lean(tx, ty):
    s = np.zeros((2, 4))
    s[PLANE_X, STATE_THETA], s[PLANE_Y, STATE_THETA] = tx, ty
    return s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--out", default="docs/plant_3d_models.png", help="image to write")
    args = parser.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 4, figsize=(17, 4.0))
    ax = axes[0]
    for a, colour in ((0.02, "C0"), (0.1, "C1"), (0.25, "C2")):
        for model, style in (("planar", "--"), ("mujoco", "-")):
            t, s, _ = _run(model, _lean(a, a), [0.0, 0.0], 0.8)
            ax.plot(t, s[:, PLANE_X, STATE_THETA], style, color=colour,
                    label=f"{model}, lean {a:g} rad in both planes")
    ax.set(title="free fall, diagonal lean", xlabel="t [s]", ylabel="tilt_x [rad]",
           ylim=(0, 1.0))
    ax.legend(fontsize=7)
    ax = axes[1]
    for model, style in (("planar", "--"), ("mujoco", "-")):
        t, s, _ = _run(model, _lean(0.0, 0.0), [0.4, -0.2], 0.6)
        ax.plot(t, s[:, PLANE_X, STATE_V], style, color="C0", label=f"{model} v_x")
        ax.plot(t, s[:, PLANE_Y, STATE_V], style, color="C3", label=f"{model} v_y")
    ax.set(title="ball-torque step u = (0.4, -0.2) N m", xlabel="t [s]", ylabel="ball velocity "
           "[m/s]")
    ax.legend(fontsize=7)
    ax = axes[2]
    for a, colour in ((0.02, "C0"), (0.1, "C1"), (0.25, "C2")):
        for model, style in (("planar", "--"), ("mujoco", "-")):
            t, on, _ = _run(model, _lean(a, 0.0), [0.0, 0.0], 0.6, gyro=0.3)
            _, off, _ = _run(model, _lean(a, 0.0), [0.0, 0.0], 0.6)
            k = min(len(on), len(off))
            ax.plot(t[:k], (on[:k, PLANE_Y, STATE_THETA] - off[:k, PLANE_Y, STATE_THETA]) / a,
                    style, color=colour, label=f"{model}, lean {a:g} rad in x")
    ax.set(title="flywheel h = 0.3 N m s: coupling into y", xlabel="t [s]",
           ylabel="tilt_y (on - off) / initial tilt_x [-]")
    ax.legend(fontsize=7)
    ax = axes[3]
    for a, colour in ((0.02, "C0"), (0.1, "C1"), (0.25, "C2")):
        t, _, yaw = _run("mujoco", _lean(a, a), [0.0, 0.0], 0.8, gyro=0.3)
        ax.plot(t, np.degrees(yaw), color=colour, label=f"lean {a:g} rad both planes, h = 0.3")
    ax.set(title="3D body yaw (drive-held; planar has none)", xlabel="t [s]",
           ylabel="yaw [deg]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=110)
    print(f"figure written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    run_main(main)
