"""The obstacle node's compiled period (obstacle_field.node_period) reads the robots' states and
the reference from their bytes, steps the field exactly as `potential.field_step` called from
Python, and writes exactly the bytes `JointCdr.encode` writes for the shifts."""

import numpy as np
import pytest

from iasbrr_common.cdr import JointCdr
from iasbrr_common.kernels import decoder, template_views
from iasbrr_common.topics import STATE_NAMES, XY_NAMES, stamp_of
from obstacle_field.node_period import FieldInputs, FieldOutputs, advance, read_inputs
from obstacle_field.potential import (FieldConfig, FieldState, centres, field_step,
                                      obstacles_from_list)

DT_NS = 5_000_000
DT = DT_NS * 1e-9
STEPS = 40
RNG = np.random.default_rng(11)
OBSTACLES = obstacles_from_list([
    {"position": [1.0, 0.2], "radius": 0.3},
    {"position": [2.0, -0.5], "radius": 0.2, "motion": "linear", "velocity": [-0.5, 0.1]}])


def _kernel_arrays(n: int, strategy: int):
    field = FieldConfig()
    io = FieldInputs(np.zeros((n, 2)), np.zeros(2),
                     centres(OBSTACLES, np.arange(STEPS) * DT),
                     np.array([o.radius for o in OBSTACLES]), field.as_array(), strategy, DT,
                     decoder(DT_NS))
    msg, at = JointCdr(XY_NAMES).template((2, 2, 2))
    msgs = np.stack([msg] * (n + 1))
    out = FieldOutputs(FieldState.zeros(n), np.zeros((STEPS, n, 3, 2)), np.zeros((STEPS, 3, 2)),
                       *template_views(msgs), np.array(at, dtype=np.int64), DT_NS)
    return io, out, msgs


def _inputs(k: int, positions, reference):
    stamp = stamp_of(k, DT_NS)
    states = [JointCdr(STATE_NAMES).encode(*stamp, np.r_[p, RNG.normal(size=2)],
                                           RNG.normal(size=4), np.zeros(0)) for p in positions]
    ref = JointCdr(XY_NAMES).encode(*stamp, reference, RNG.normal(size=2), RNG.normal(size=2))
    return tuple(states) + (ref,)


@pytest.mark.parametrize("strategy", [0, 1, -1], ids=["formation", "independent", "off"])
def test_a_period_of_the_kernel_is_the_field_step_and_the_encoded_shifts(strategy):
    n = 3
    io, out, msgs = _kernel_arrays(n, strategy)
    state = FieldState.zeros(n)
    for k in range(STEPS - 1):
        positions = np.array([[0.3 * i + 0.05 * k, 0.1 * i] for i in range(n)])
        reference = np.array([0.04 * k, 0.0])
        assert read_inputs(io, _inputs(k, positions, reference)) == -1
        np.testing.assert_array_equal(io.positions, positions)
        np.testing.assert_array_equal(io.reference, reference)
        advance(io, out, k)
        if strategy >= 0:
            field_step(strategy, reference, positions, io.centres[k], io.radii, io.params, DT,
                       state)
        stamp = stamp_of(k + 1, DT_NS)
        rows = list(state.robot_filters) + [state.leader_filter]
        for msg, row in zip(msgs, rows):
            assert msg.tobytes() == JointCdr(XY_NAMES).encode(*stamp, *row)
        np.testing.assert_array_equal(out.log_corr[k + 1], state.robot_filters)
        np.testing.assert_array_equal(out.log_shift[k + 1], state.leader_filter)
    if strategy >= 0:
        assert np.abs(out.log_corr).max() > 0      # the field acted
    else:
        assert not out.log_corr.any() and not out.log_shift.any()


def test_read_inputs_names_the_first_bad_message():
    io, _, _ = _kernel_arrays(2, 0)
    good = _inputs(0, np.zeros((2, 2)), np.zeros(2))
    short_state = JointCdr(STATE_NAMES).encode(0, 0, np.zeros(3), np.zeros(4), np.zeros(0))
    assert read_inputs(io, (good[0], short_state, good[2])) == 1
    assert read_inputs(io, good[:2] + (good[2][:20],)) == 2


def test_centres_are_each_obstacle_s_positions():
    t = np.arange(STEPS) * DT
    c = centres(OBSTACLES, t)
    assert c.shape == (STEPS, 2, 2)
    for j, o in enumerate(OBSTACLES):
        np.testing.assert_array_equal(c[:, j], o.positions(t))
    assert centres((), t).shape == (STEPS, 0, 2)
