"""The controllers this project ships, each a control law and an estimator, behind one kernel.

=================  ======================================  =========================
name               law                                     estimator of xi
=================  ======================================  =========================
``orfbls_ihsmc``   IHSMC, paper eqs. (24)-(31) (`ihsmc`)   ORFBLs (the paper's)
``ihsmc``          IHSMC                                   none
``orbls_bsmc``     backstepping SMC (`bsmc`)               output-recurrent BLS
``bls_bsmc``       backstepping SMC                        BLS
``bsmc``           backstepping SMC                        none
=================  ======================================  =========================

Variants (ours, issue 13): the same laws and estimators with the options of `VARIANT_SETTINGS`
applied over the scenario's controller section (`Controller.settings`):
``ihsmc_ff`` (lean reference and lean-based neighbour accelerations, no estimator),
``orfbls_ihsmc_learn`` (the learner options and k5 sized to the residual, lean-based neighbour
accelerations, ``theta* = 0``), ``orfbls_ihsmc_ff`` (both: the ``*_learning`` scenarios),
``orfbls_ihsmc_ff_k5`` (both, but the law's own k5 instead of the sized one),
``bsmc_lean`` (the BSMC with the same neighbour accelerations) and ``orbls_bsmc_learn`` (that,
with its estimator given the same learner options).

`robot_law` evaluates robot i's command whatever the controller, so the in-process run, the
ROS controller node and the comparison scripts share one call.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from iasbrr_sim.model import N_STATE, STATE_THETA, STATE_V

from .bls import BlsConfig
from .bsmc import B_NB, BsmcGains, bsmc_robot
from .ihsmc import G_NB, IhsmcGains, ihsmc_robot
from .lean import neighbour_accel
from .learners import LearnerSetup, learner_setup
from .orfbls import OrfblsConfig

__all__ = ["Controller", "CONTROLLERS", "LAWS", "RobotController", "robot_controller",
           "robot_law", "nb_accel_options", "team_distributed"]

LAWS = {"ihsmc": 0, "bsmc": 1}
LAW_IHSMC, LAW_BSMC = range(2)


@dataclass(frozen=True)
class Controller:
    law: str       # key of LAWS
    learner: str   # key of learners.LEARNERS
    # controller-section settings a variant imposes over the scenario's ({"gains": {...}, ...})
    settings: dict = field(default_factory=dict)


_LEAN = {"lean_reference": "filtered", "nb_accel": "lean"}
_LEARN = {"input_scale": [0.02, 0.05, 0.2, 0.1], "init_output_weight": 1.0,
          "init_alpha_scale": 0.01, "adapt_limit": 0.005, "leakage": 1e-4,
          "learning_rates": {"W_o": 50.0, "W_sub": 50.0, "W_out": 50.0, "beta": 50.0,
                             "alpha": 50.0, "c": 0.05, "sigma": 0.05}}
_LEARN_BLS = {"input_scale": [0.02, 0.05, 0.2, 0.1], "adapt_limit": 0.005, "leakage": 1e-4,
              "learning_rates": {"W_o": 50.0, "W_sub": 50.0, "beta": 50.0, "W_out": 50.0,
                                 "W_f": 0.05, "b_f": 0.05}}     # as the ORFBLs's c, sigma
K5_SIZED = 0.0055          # the paper's 5.5 x 0.001: sized to the residual after learning

CONTROLLERS = {
    "orfbls_ihsmc": Controller("ihsmc", "orfbls"),
    "ihsmc": Controller("ihsmc", "none"),
    "orbls_bsmc": Controller("bsmc", "orbls"),
    "bls_bsmc": Controller("bsmc", "bls"),
    "bsmc": Controller("bsmc", "none"),
    "ihsmc_ff": Controller("ihsmc", "none", {"gains": dict(_LEAN)}),
    "orfbls_ihsmc_learn": Controller("ihsmc", "orfbls", {
        "gains": {"nb_accel": "lean", "k5": K5_SIZED}, "orfbls": _LEARN}),
    "orfbls_ihsmc_ff": Controller("ihsmc", "orfbls", {
        "gains": {**_LEAN, "k5": K5_SIZED}, "orfbls": _LEARN}),
    "orfbls_ihsmc_ff_k5": Controller("ihsmc", "orfbls", {"gains": dict(_LEAN), "orfbls": _LEARN}),
    "bsmc_lean": Controller("bsmc", "none", {"bsmc": {"nb_accel": "lean"}}),
    "orbls_bsmc_learn": Controller("bsmc", "orbls", {
        "bsmc": {"nb_accel": "lean"}, "bls": _LEARN_BLS}),
}


@dataclass
class RobotController:
    """Everything `robot_law` needs for one robot besides its inputs."""

    law: int
    gains: np.ndarray
    learner: LearnerSetup
    mem: np.ndarray          # (2, 2) law state (BSMC command filter), updated in place


def robot_controller(name: str, ihsmc: IhsmcGains, bsmc: BsmcGains, orfbls: OrfblsConfig,
                     bls: BlsConfig, seed: int, robot: int) -> RobotController:
    if name not in CONTROLLERS:
        raise ValueError(f"controller.name: unknown controller {name!r}; choose one of "
                         f"{', '.join(CONTROLLERS)}")
    spec = CONTROLLERS[name]
    gains = ihsmc.as_array() if spec.law == "ihsmc" else bsmc.as_array()
    return RobotController(LAWS[spec.law], gains,
                           learner_setup(spec.learner, orfbls, bls, seed, robot), np.zeros((2, 2)))


@numba.njit(cache=True)
def nb_accel_options(law, gains):
    """``(source, tau)`` of the in-neighbour acceleration estimate (`lean.neighbour_accel`)
    in either law's gain array."""
    k = G_NB if law == LAW_IHSMC else B_NB
    return int(gains[k]), gains[k + 1]


@numba.njit(cache=True)
def robot_law(law, gains, P_nom, planar_to_motor, tau_max, own, own_offset, nb_w, nb_state,
              nb_accel, nb_offset, pin, leader, learner, lp, ly, rates, leakage, sigma_min,
              input_scale, dims, dt, ctrl_mem, u_out, motor_out, diag, lx, grad):
    """Robot i's command for either law (arguments as `ihsmc.ihsmc_robot`, plus ``ctrl_mem``)."""
    if law == LAW_IHSMC:
        ihsmc_robot(gains, P_nom, planar_to_motor, tau_max, own, own_offset, nb_w, nb_state,
                    nb_accel, nb_offset, pin, leader, learner, lp, ly, rates, leakage, sigma_min,
                    input_scale, dims, dt, ctrl_mem, u_out, motor_out, diag, lx, grad)
    else:
        bsmc_robot(gains, P_nom, planar_to_motor, tau_max, own, own_offset, nb_w, nb_state,
                   nb_accel, nb_offset, pin, leader, learner, lp, ly, rates, leakage, sigma_min,
                   input_scale, dims, dt, ctrl_mem, u_out, motor_out, diag, lx, grad)


@numba.njit(cache=True)
def team_distributed(law, gains, P_nom, planar_to_motor, tau_max, meas, v_prev, nb_est, offsets,
                     A, b, leader, learner, lp, ly, rates, leakage, sigma_min, input_scale, dims,
                     dt, first, ctrl_mem, u, motors, diag):
    """Every robot's `robot_law`, gathering its in-neighbours from the team arrays.

    meas (n, 2, 4) measured states; v_prev (n, 2) last step's measured velocities and nb_est
    (n, 2) every robot's acceleration estimate as its listeners see it (both updated here);
    offsets (n, 3, 2); A (n, n), b (n,) the graph; lp (n, 2, n_params), ly (n, 2),
    ctrl_mem (n, 2, 2); u (n, 2), motors (n, 3), diag (n, 2, N_DIAG) outputs.
    """
    n = meas.shape[0]
    source, tau = nb_accel_options(law, gains)
    for j in range(n):          # what every controller listening to j estimates, alike
        for p in range(2):
            v = meas[j, p, STATE_V]
            diff = 0.0 if first else (v - v_prev[j, p]) / dt
            nb_est[j, p] = neighbour_accel(source, tau, dt, diff, nb_est[j, p], P_nom[j, p], v,
                                           meas[j, p, STATE_THETA])
    nb_w = np.empty(n)
    nb_state = np.empty((n, 2, N_STATE))
    nb_accel = np.empty((n, 2))
    nb_offset = np.empty((n, 3, 2))
    lx = np.empty(4)
    grad = np.empty(lp.shape[2])
    for i in range(n):
        k = 0
        for j in range(n):
            if A[i, j] > 0.0:
                nb_w[k] = A[i, j]
                nb_state[k] = meas[j]
                for p in range(2):
                    nb_accel[k, p] = nb_est[j, p]
                nb_offset[k] = offsets[j]
                k += 1
        robot_law(law, gains, P_nom[i], planar_to_motor[i], tau_max[i], meas[i], offsets[i],
                  nb_w[:k], nb_state[:k], nb_accel[:k], nb_offset[:k], b[i], leader, learner,
                  lp[i], ly[i], rates, leakage, sigma_min, input_scale, dims, dt, ctrl_mem[i],
                  u[i], motors[i], diag[i], lx, grad)
    for j in range(n):
        for p in range(2):
            v_prev[j, p] = meas[j, p, STATE_V]
