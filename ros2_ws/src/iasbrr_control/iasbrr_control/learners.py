"""The online estimators of the lumped uncertainty, behind one interface for every control law.

``LEARNERS`` names them; the kernels take the integer code. Each controller feeds its estimator
the same four inputs (tilt e1, tilt rate e2, formation errors e3, e4; divided by ``input_scale``)
and adapts it with its own sliding variable, so the estimators are compared on equal footing.
``LearnerSetup`` holds the arrays one robot's estimator needs (both planes).

Signal conditioning (``LearnerSetup.input_scale``, the array the kernels take as
``input_scale``): the four input scales, then the bound ``adapt_limit`` on the adaptation signal
(issue 13, ours; 0 = none, the paper's law): the estimator adapts with ``clip(s, -L, L)``
instead of ``s``. The tracking errors at the start of a run (metres of formation error) make
``s`` large for reasons no uncertainty estimate can explain; unbounded, a fast learner swings
with them, which shows as chattering (a bounded adaptation signal, as in robust adaptive
control's dead zones and saturations).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from .bls import BlsConfig, bls_dims, bls_init_params, bls_rates_vector, bls_step
from .orfbls import OrfblsConfig, init_params, orfbls_step, rates_vector

__all__ = ["LEARNERS", "N_INPUTS", "LearnerSetup", "check_inputs", "conditioning", "learner_setup",
           "xi_hat"]

LEARNERS = {"none": 0, "orfbls": 1, "bls": 2, "orbls": 3}
L_NONE, L_ORFBLS, L_BLS, L_ORBLS = range(4)
N_INPUTS = 4                  # e1, e2, e3, e4: what `xi_hat` feeds every estimator


def check_inputs(orfbls: OrfblsConfig, bls: BlsConfig) -> None:
    """Refuse estimators sized for another number of inputs than the controller feeds (the
    kernels would read past the four inputs)."""
    for prefix, cfg in (("orfbls", orfbls), ("bls", bls)):
        if cfg.n_inputs != N_INPUTS:
            raise ValueError(f"{prefix}.n_inputs: the estimators take the controller's "
                             f"{N_INPUTS} errors (e1, e2, e3, e4), got {cfg.n_inputs}")


@dataclass
class LearnerSetup:
    """One robot's estimator: parameters ``p`` (2, n_params) per plane, updated in place."""

    code: int
    p: np.ndarray
    rates: np.ndarray
    dims: np.ndarray
    leakage: float
    sigma_min: float
    input_scale: np.ndarray


def learner_setup(kind: str, orfbls: OrfblsConfig, bls: BlsConfig, seed: int,
                  robot: int) -> LearnerSetup:
    """Initial estimator of robot ``robot``: one seeded generator per robot and plane, so a
    controller node draws what the in-process run draws. ``none`` carries the (unused) ORFBLs
    arrays so that every kernel sees well-formed buffers."""
    code = LEARNERS[kind]
    check_inputs(orfbls, bls)
    if code in (L_BLS, L_ORBLS):
        recurrent = code == L_ORBLS
        p = np.array([bls_init_params(bls, recurrent, np.random.default_rng([seed, robot, plane]))
                      for plane in range(2)])
        return LearnerSetup(code, p, bls_rates_vector(bls, recurrent), bls_dims(bls, recurrent),
                            bls.leakage, 0.0, conditioning(bls.input_scale, bls.adapt_limit))
    p = np.array([init_params(orfbls, np.random.default_rng([seed, robot, plane]))
                  for plane in range(2)])
    return LearnerSetup(code, p, rates_vector(orfbls), orfbls.dims(), orfbls.leakage,
                        orfbls.sigma_min, conditioning(orfbls.input_scale, orfbls.adapt_limit))


def conditioning(input_scale, adapt_limit: float) -> np.ndarray:
    """The kernels' ``input_scale`` array: ``[scale_1..scale_4, adapt_limit]``."""
    return np.array([*input_scale, adapt_limit], dtype=float)


@numba.njit(cache=True)
def xi_hat(learner, lp, ly, plane, e1, e2, e3, e4, s, input_scale, rates, leakage, sigma_min,
           dt, dims, lx, grad):
    """Estimate of one plane's lumped uncertainty, then its adaptation with ``s`` (eq. 35).

    lp (2, n_params) and ly (2,) (the previous outputs, for the recurrent estimators) are
    updated in place; lx (4,) and grad (n_params,) are work buffers.
    """
    if learner == L_NONE:
        return 0.0
    lx[0] = e1 / input_scale[0]
    lx[1] = e2 / input_scale[1]
    lx[2] = e3 / input_scale[2]
    lx[3] = e4 / input_scale[3]
    if input_scale.shape[0] > 4 and input_scale[4] > 0.0:
        s = min(max(s, -input_scale[4]), input_scale[4])
    if learner == L_ORFBLS:
        y = orfbls_step(lp[plane], lx, ly[plane], s, rates, leakage, sigma_min, dt, dims, grad)
    else:
        y = bls_step(lp[plane], lx, ly[plane], s, rates, leakage, dt, dims, grad)
    ly[plane] = y
    return y
