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
The named bundles the control kernels take: shapes and meaning stated once.

Every kernel of `ihsmc`, `bsmc`, `laws`, `learners` and `team` takes a few of these instead of
dozens of positional arrays. They are named tuples of arrays and scalars: numba compiles a
kernel per bundle type and mutates the bundles' arrays in place, so a field documented as
"in place" is state the kernel advances. The robot form is what one controller node holds; the
team form (``Team*`` or, for `Estimator` and `Command`, the same fields with a leading robot
axis) is what the in-process run holds, and `team` takes robot views of it.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__ = ["LAW_MEM", "M_CLOCK", "Adaptation", "Estimator", "Law", "Neighbourhood", "Command",
           "TeamLaw", "Graph", "TeamInputs", "NeighbourMemory", "TeamController"]


# A law's state per plane (`Law.mem`): slots 0-1 the lean reference's command filter
# (`lean.command_filter`), slot M_CLOCK the time of the IHSMC's switching-gain schedule.
LAW_MEM = 3
M_CLOCK = 2


class Adaptation(NamedTuple):
    """The constants of the gradient law of eq. (35) (`orfbls.adapt`)."""

    rates: np.ndarray       # (n_params,) learning rate r of every parameter
    leakage: float          # sigma-modification l in p' = r (s dy/dp - l p); 0: the paper's
    sigma_min: float        # floor of the ORFBLs widths (unused by the BLS estimators)


class Estimator(NamedTuple):
    """One robot's estimator of the lumped uncertainty, both planes (`learners.xi_hat`)."""

    code: int               # learners.LEARNERS
    p: np.ndarray           # (2, n_params) parameters per plane, in place; team (n, 2, ...)
    y: np.ndarray           # (2,) previous outputs y(t-1) per plane, in place; team (n, 2)
    rule: Adaptation
    dims: np.ndarray        # int64 structure of the network (orfbls / bls ``dims``)
    conditioning: np.ndarray  # (5,) input scales of e1..e4, then the adaptation bound
    x: np.ndarray           # (4,) work: the scaled inputs
    grad: np.ndarray        # (n_params,) work: dy/dp


class Law(NamedTuple):
    """One robot's control law: its constants and its state."""

    code: int               # laws.LAWS
    gains: np.ndarray       # the law's gain array (IhsmcGains / BsmcGains.as_array)
    P_nom: np.ndarray       # (2, N_PARAM) nominal model per plane (eq. 1, `model.planar_bg`)
    planar_to_motor: np.ndarray  # (3, 2) the drive (`Omniwheels.planar_to_motor`)
    tau_max: float          # per-motor torque limit [N m]
    dt: float               # control period [s]
    mem: np.ndarray         # (2, LAW_MEM) law state per plane, in place


class Neighbourhood(NamedTuple):
    """What robot i hears: the leader when pinned, and its k in-neighbours."""

    pin: float              # b_i (0: not pinned)
    leader: np.ndarray      # (3, 2) rows [x_L, v_L, a_L] (read only when pin > 0)
    w: np.ndarray           # (k,) weights a_ij
    state: np.ndarray       # (k, 2, 4) measured states
    accel: np.ndarray       # (k, 2) acceleration estimates (`lean.neighbour_accel_update`)
    offset: np.ndarray      # (k, 3, 2) rows [f_j, f_j', f_j''] incl. field shifts


class Command(NamedTuple):
    """What a law writes: the command and its internals."""

    u: np.ndarray           # (2,) planar torques after saturation [N m]; team (n, 2)
    motors: np.ndarray      # (3,) motor torques [N m]; team (n, 3)
    diag: np.ndarray        # (2, N_DIAG) per plane (ihsmc.DIAG_NAMES); team (n, 2, N_DIAG)


class TeamLaw(NamedTuple):
    """The team's control law: `Law` with a leading robot axis, plus the solve form."""

    code: int
    centralised: bool       # the paper's stacked solve (IHSMC only) instead of per robot
    gains: np.ndarray       # shared by every robot
    P_nom: np.ndarray       # (n, 2, N_PARAM)
    planar_to_motor: np.ndarray  # (n, 3, 2)
    tau_max: np.ndarray     # (n,)
    dt: float
    mem: np.ndarray         # (n, 2, LAW_MEM), in place


class Graph(NamedTuple):
    """The communication graph (`formation_leader.graph`)."""

    A: np.ndarray           # (n, n) a_ij > 0 iff robot i receives from j
    b: np.ndarray           # (n,) pinning gains b_i
    S: np.ndarray           # (n, n) S = L + B


class TeamInputs(NamedTuple):
    """What the team's controllers see in one period."""

    meas: np.ndarray        # (n, 2, 4) measured states
    offsets: np.ndarray     # (n, 3, 2) rows [f_i, f_i', f_i''] incl. field shifts
    leader: np.ndarray      # (3, 2) the (shifted) leader reference [x_L, v_L, a_L]


class NeighbourMemory(NamedTuple):
    """Every robot's acceleration estimate as its listeners form it, and its inputs."""

    v_prev: np.ndarray      # (n, 2) last period's measured velocities, in place
    accel: np.ndarray       # (n, 2) the estimates, in place


class TeamController(NamedTuple):
    """Everything the team's control step needs besides its inputs (`team.team_control`)."""

    law: TeamLaw
    est: Estimator          # team form
    graph: Graph
    memory: NeighbourMemory
