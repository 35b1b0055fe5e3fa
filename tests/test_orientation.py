"""The 3D tilt convention (`iasbrr_sim.orientation`) against the planar one and itself."""

import math

import numpy as np
import pytest

from iasbrr_sim.orientation import quat_from_tilts, tilt_rates, tilts_from_quat, up_axis


def _rot_axis(axis, angle):
    axis = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


@pytest.mark.parametrize("tx, ty, yaw", [(0.1, 0.0, 0.0), (0.0, -0.2, 0.3), (0.3, 0.25, -2.0),
                                         (-0.7, 0.6, 1.0), (1.2, -1.3, 3.0)])
def test_round_trip(tx, ty, yaw):
    q = quat_from_tilts(tx, ty, yaw)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    assert tilts_from_quat(q) == pytest.approx((tx, ty), abs=1e-12)


def test_lean_toward_positive_axis_is_positive_tilt():
    # a rotation about +y tips the body's top toward +x: theta_x > 0 (model.py convention)
    tx, ty = tilts_from_quat(_rot_axis([0, 1, 0], 0.1))
    assert tx == pytest.approx(0.1) and ty == pytest.approx(0.0)
    # a rotation about -x tips it toward +y: theta_y > 0
    tx, ty = tilts_from_quat(_rot_axis([-1, 0, 0], 0.1))
    assert ty == pytest.approx(0.1) and tx == pytest.approx(0.0)


def test_yaw_does_not_change_tilts():
    q = quat_from_tilts(0.2, -0.1, 0.0)
    for yaw in (0.5, 2.0, -3.0):
        assert tilts_from_quat(quat_from_tilts(0.2, -0.1, yaw)) == pytest.approx((0.2, -0.1))
    assert up_axis(q) == pytest.approx(up_axis(quat_from_tilts(0.2, -0.1, 1.0)))


def _integrate(q, omega_world, dt):
    # exact rotation by omega_world dt, applied in the world frame
    angle = np.linalg.norm(omega_world) * dt
    dq = _rot_axis(omega_world, angle)
    w1, v1 = dq[0], dq[1:]
    w2, v2 = q[0], q[1:]
    return np.concatenate([[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)])


@pytest.mark.parametrize("omega", [(0.3, -0.2, 0.0), (0.0, 0.5, 1.0), (-0.4, 0.1, -2.0)])
def test_rates_match_finite_difference(omega):
    q = quat_from_tilts(0.3, -0.2, 0.7)
    omega = np.array(omega)
    h = 1e-6
    a = np.array(tilts_from_quat(_integrate(q, omega, -h)))
    b = np.array(tilts_from_quat(_integrate(q, omega, h)))
    assert tilt_rates(q, omega) == pytest.approx((b - a) / (2 * h), rel=1e-6, abs=1e-9)
