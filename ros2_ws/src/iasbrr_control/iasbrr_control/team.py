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
The team's control step: every robot's command in the scenario's solve form, in one process.

`team_control` is step 3 of a control period of the in-process run (`iasbrr_bringup.inprocess`)
and of the comparison's cost measurement: either the paper's stacked solve
(`ihsmc.ihsmc_team_centralised`) or `team_distributed`, each robot's `laws.robot_law` with its
in-neighbours gathered from the team arrays, which is what the controller nodes compute one robot
each. `team_controller` builds the bundle (`bundles.TeamController`) from the robots'
controllers.
"""

from __future__ import annotations

from typing import Sequence

import numba
import numpy as np

from iasbrr_sim.model import N_STATE, RobotParams
from iasbrr_sim.omniwheel import Omniwheels

from .bundles import (LAW_MEM, Command, Estimator, Graph, Law, Neighbourhood, NeighbourMemory,
                      TeamController, TeamLaw)
from .ihsmc import ihsmc_team_centralised
from .laws import RobotController, nb_accel_options, robot_law
from .lean import neighbour_accel_update
from .learners import N_INPUTS, robot_estimator

__all__ = ["team_controller", "team_control", "team_distributed"]


def team_controller(robots: Sequence[RobotController], nominal: RobotParams, dt: float,
                    centralised: bool, graph: Graph) -> TeamController:
    """
    Bundle the robots' controllers (one law and estimator kind for all) for the team kernels.

    Every robot has the nominal model ``nominal``; the law state, the estimators' previous
    outputs and the neighbour-acceleration memory start at zero.
    """
    n = len(robots)
    first = robots[0]
    drive = Omniwheels.from_params(nominal)
    law = TeamLaw(first.law, centralised, first.gains, np.repeat(nominal.as_array()[None], n, 0),
                  np.repeat(drive.planar_to_motor[None], n, 0), np.full(n, nominal.tau_max), dt,
                  np.zeros((n, 2, LAW_MEM)))
    e = first.learner
    est = Estimator(e.code, np.array([r.learner.p for r in robots]), np.zeros((n, 2)), e.rule,
                    e.dims, e.conditioning, np.empty(N_INPUTS), np.empty(e.p.shape[1]))
    return TeamController(law, est, graph, NeighbourMemory(np.zeros((n, 2)), np.zeros((n, 2))))


@numba.njit(cache=True)
def _robot_law(law, i):
    """Return robot ``i``'s `bundles.Law` view of a `bundles.TeamLaw`."""
    return Law(law.code, law.gains, law.P_nom[i], law.planar_to_motor[i], law.tau_max[i],
               law.dt, law.mem[i])


@numba.njit(cache=True)
def team_distributed(ctrl, inputs, first, out):
    """
    Evaluate every robot's `laws.robot_law`, gathering its in-neighbours from the team arrays.

    ctrl: `bundles.TeamController`; its neighbour memory (every robot's acceleration estimate as
    its listeners see it, `lean.neighbour_accel_update`) is advanced here, from nothing when
    ``first``; inputs: `bundles.TeamInputs`; out: the team `bundles.Command`.
    """
    law = ctrl.law
    A, b = ctrl.graph.A, ctrl.graph.b
    v_prev, accel = ctrl.memory
    meas, offsets, leader = inputs
    n = meas.shape[0]
    options = nb_accel_options(law.code, law.gains)
    periods = 0 if first else 1
    for j in range(n):          # what every controller listening to j estimates, alike
        neighbour_accel_update(options, periods, law.dt, meas[j], v_prev[j], accel[j],
                               law.P_nom[j])
    nb_w = np.empty(n)
    nb_state = np.empty((n, 2, N_STATE))
    nb_accel = np.empty((n, 2))
    nb_offset = np.empty((n, 3, 2))
    for i in range(n):
        k = 0
        for j in range(n):
            if A[i, j] > 0.0:
                nb_w[k] = A[i, j]
                nb_state[k] = meas[j]
                for p in range(2):
                    nb_accel[k, p] = accel[j, p]
                nb_offset[k] = offsets[j]
                k += 1
        nbh = Neighbourhood(b[i], leader, nb_w[:k], nb_state[:k], nb_accel[:k], nb_offset[:k])
        robot_law(_robot_law(law, i), robot_estimator(ctrl.est, i), meas[i], offsets[i], nbh,
                  Command(out.u[i], out.motors[i], out.diag[i]))


@numba.njit(cache=True)
def team_control(ctrl, inputs, first, out):
    """Compute every robot's command in the scenario's solve form (``ctrl.law.centralised``)."""
    if ctrl.law.centralised:
        ihsmc_team_centralised(ctrl.law, ctrl.est, ctrl.graph, inputs, out)
    else:
        team_distributed(ctrl, inputs, first, out)
