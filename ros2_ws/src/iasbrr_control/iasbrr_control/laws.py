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
The controllers this project ships, each a control law and an estimator, behind one kernel.

=================  ======================================  =========================
name               law                                     estimator of xi
=================  ======================================  =========================
``orfbls_ihsmc``   IHSMC, paper eqs. (24)-(31) (`ihsmc`)   ORFBLs (the paper's)
``ihsmc``          IHSMC                                   none
``orbls_bsmc``     backstepping SMC (`bsmc`)               output-recurrent BLS
``bls_bsmc``       backstepping SMC                        BLS
``bsmc``           backstepping SMC                        none
=================  ======================================  =========================

Variants (ours): the same laws and estimators with the options of `VARIANT_SETTINGS`
applied over the scenario's controller section (`Controller.settings`):
``ihsmc_ff`` (lean reference and lean-based neighbour accelerations, no estimator),
``orfbls_ihsmc_learn`` (the learner options and k5 sized to the residual, lean-based neighbour
accelerations, ``theta* = 0``), ``orfbls_ihsmc_ff`` (both: the ``*_learning`` scenarios),
``orfbls_ihsmc_ff_k5`` (both, but the law's own k5 instead of the sized one),
``bsmc_lean`` (the BSMC with the same neighbour accelerations) and ``orbls_bsmc_learn`` (that,
with its estimator given the same learner options).

`robot_law` evaluates robot i's command whatever the controller, so the in-process run, the
ROS controller node and the comparison scripts share one call (the team loop is `team`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba
import numpy as np

from iasbrr_sim.model import RobotParams
from iasbrr_sim.omniwheel import Omniwheels

from .bls import BlsConfig
from .bsmc import B_NB, BsmcGains, bsmc_robot
from .bundles import LAW_MEM, Estimator, Law
from .ihsmc import D_S3, G_NB, IhsmcGains, ihsmc_robot
from .learners import learner_setup
from .orfbls import OrfblsConfig

__all__ = ["Controller", "CONTROLLERS", "LAWS", "RobotController", "robot_controller",
           "robot_law", "nb_accel_options", "lyapunov"]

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
    """One robot's controller, before it meets a robot model (`RobotController.bundle`)."""

    law: int                 # LAWS code
    gains: np.ndarray        # the law's gain array
    learner: Estimator       # its estimator (`learners.learner_setup`), updated in place
    mem: np.ndarray          # (2, LAW_MEM) law state (`bundles.LAW_MEM`), updated in place

    def bundle(self, nominal: RobotParams, dt: float) -> Law:
        """Return the kernels' `bundles.Law` of this controller on a robot of model ``nominal``."""
        drive = Omniwheels.from_params(nominal)
        return Law(self.law, self.gains, nominal.as_array(), drive.planar_to_motor,
                   nominal.tau_max, dt, self.mem)


def robot_controller(name: str, ihsmc: IhsmcGains, bsmc: BsmcGains, orfbls: OrfblsConfig,
                     bls: BlsConfig, seed: int, robot: int) -> RobotController:
    """
    Build robot ``robot``'s controller ``name`` (a key of `CONTROLLERS`).

    The estimator's initial weights are drawn from the scenario ``seed`` and the robot index
    (`learners.learner_setup`).
    """
    if name not in CONTROLLERS:
        raise ValueError(f"controller.name: unknown controller {name!r}; choose one of "
                         f"{', '.join(CONTROLLERS)}")
    spec = CONTROLLERS[name]
    gains = ihsmc.as_array() if spec.law == "ihsmc" else bsmc.as_array()
    return RobotController(LAWS[spec.law], gains,
                           learner_setup(spec.learner, orfbls, bls, seed, robot),
                           np.zeros((2, LAW_MEM)))


@numba.njit(cache=True)
def nb_accel_options(law, gains):
    """
    Return ``(source, tau)`` of the in-neighbour acceleration estimate in a law's gains.

    ``law`` is the `LAWS` code of the gain array (`lean.neighbour_accel_update`).
    """
    k = G_NB if law == LAW_IHSMC else B_NB
    return int(gains[k]), gains[k + 1]


@numba.njit(cache=True)
def robot_law(law, est, own, own_offset, nbh, out):
    """Evaluate robot i's command for either law (arguments as `ihsmc.ihsmc_robot`)."""
    if law.code == LAW_IHSMC:
        ihsmc_robot(law, est, own, own_offset, nbh, out)
    else:
        bsmc_robot(law, est, own, own_offset, nbh, out)


@numba.njit(cache=True)
def lyapunov(diag: np.ndarray) -> float:
    """
    Return ``V = 1/2 S3^T S3`` of one robot (both planes) from its diagnostics (2, N_DIAG).

    The sliding part of eq. (33), without the learner's weight errors (which no controller
    knows); the BSMC laws log their sliding variable ``s`` in the ``S3`` slot.
    """
    return 0.5 * float(diag[0, D_S3] ** 2 + diag[1, D_S3] ** 2)     # eq. (33), first term
