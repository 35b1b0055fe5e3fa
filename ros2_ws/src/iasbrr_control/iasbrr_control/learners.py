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
The online estimators of the lumped uncertainty, behind one interface for every control law.

``LEARNERS`` names them; the kernels take the integer code. Each controller feeds its estimator
the same four inputs (tilt e1, tilt rate e2, formation errors e3, e4; divided by ``input_scale``)
and adapts it with its own sliding variable, so the estimators are compared on equal footing.
`bundles.Estimator` holds the arrays one robot's estimator needs (both planes).

Signal conditioning (``Estimator.conditioning``): the four input scales, then the bound
``adapt_limit`` on the adaptation signal (ours; 0 = none, the paper's law): the
estimator adapts with ``clip(s, -L, L)`` instead of ``s``. The tracking errors at the start of
a run (metres of formation error) make ``s`` large for reasons no uncertainty estimate can
explain; unbounded, a fast learner swings with them, which shows as chattering (a bounded
adaptation signal, as in robust adaptive control's dead zones and saturations).
"""

from __future__ import annotations

import numba
import numpy as np

from .bls import BlsConfig, bls_dims, bls_init_params, bls_rates_vector, bls_step
from .bundles import Adaptation, Estimator
from .orfbls import OrfblsConfig, init_params, orfbls_step, rates_vector

__all__ = ["LEARNERS", "N_INPUTS", "check_inputs", "conditioning", "learner_setup",
           "robot_estimator", "xi_hat"]

LEARNERS = {"none": 0, "orfbls": 1, "bls": 2, "orbls": 3}
L_NONE, L_ORFBLS, L_BLS, L_ORBLS = range(4)
N_INPUTS = 4                  # e1, e2, e3, e4: what `xi_hat` feeds every estimator


def check_inputs(orfbls: OrfblsConfig, bls: BlsConfig) -> None:
    """
    Refuse estimators sized for another number of inputs than the controller feeds.

    The kernels would read past the four inputs.
    """
    for prefix, cfg in (("orfbls", orfbls), ("bls", bls)):
        if cfg.n_inputs != N_INPUTS:
            raise ValueError(f"{prefix}.n_inputs: the estimators take the controller's "
                             f"{N_INPUTS} errors (e1, e2, e3, e4), got {cfg.n_inputs}")


def learner_setup(kind: str, orfbls: OrfblsConfig, bls: BlsConfig, seed: int,
                  robot: int) -> Estimator:
    """
    Build the initial estimator of robot ``robot`` (`bundles.Estimator`, robot form).

    One generator per robot and plane, seeded from the scenario seed, the robot index and the
    plane (``default_rng([seed, robot, plane])``), so a controller node draws what the in-process
    run draws. ``none`` carries the (unused) ORFBLs arrays so that every kernel sees well-formed
    buffers.
    """
    code = LEARNERS[kind]
    check_inputs(orfbls, bls)
    if code in (L_BLS, L_ORBLS):
        recurrent = code == L_ORBLS
        p = np.array([bls_init_params(bls, recurrent, np.random.default_rng([seed, robot, plane]))
                      for plane in range(2)])
        rule = Adaptation(bls_rates_vector(bls, recurrent), bls.leakage, 0.0)
        dims, scale = bls_dims(bls, recurrent), conditioning(bls.input_scale, bls.adapt_limit)
    else:
        p = np.array([init_params(orfbls, np.random.default_rng([seed, robot, plane]))
                      for plane in range(2)])
        rule = Adaptation(rates_vector(orfbls), orfbls.leakage, orfbls.sigma_min)
        dims = orfbls.dims()
        scale = conditioning(orfbls.input_scale, orfbls.adapt_limit)
    return Estimator(code, p, np.zeros(2), rule, dims, scale, np.empty(N_INPUTS),
                     np.empty(p.shape[1]))


def conditioning(input_scale, adapt_limit: float) -> np.ndarray:
    """Return the kernels' conditioning array ``[scale_1..scale_4, adapt_limit]``."""
    return np.array([*input_scale, adapt_limit], dtype=float)


@numba.njit(cache=True)
def robot_estimator(est, i):
    """Return robot ``i``'s view of a team `bundles.Estimator` (it shares the work buffers)."""
    return Estimator(est.code, est.p[i], est.y[i], est.rule, est.dims, est.conditioning, est.x,
                     est.grad)


@numba.njit(cache=True)
def xi_hat(est, plane, e1, e2, e3, e4, s, dt):
    """
    Estimate one plane's lumped uncertainty, then adapt the estimator with ``s`` (eq. 35).

    ``est`` is a robot's `bundles.Estimator`: its parameters and previous outputs (for the
    recurrent estimators) of ``plane`` are updated in place.
    """
    if est.code == L_NONE:
        return 0.0
    scale = est.conditioning
    lx = est.x
    lx[0] = e1 / scale[0]
    lx[1] = e2 / scale[1]
    lx[2] = e3 / scale[2]
    lx[3] = e4 / scale[3]
    if scale.shape[0] > 4 and scale[4] > 0.0:
        s = min(max(s, -scale[4]), scale[4])
    if est.code == L_ORFBLS:
        y = orfbls_step(est.p[plane], lx, est.y[plane], s, dt, est.rule, est.dims, est.grad)
    else:
        y = bls_step(est.p[plane], lx, est.y[plane], s, dt, est.rule, est.dims, est.grad)
    est.y[plane] = y
    return y
