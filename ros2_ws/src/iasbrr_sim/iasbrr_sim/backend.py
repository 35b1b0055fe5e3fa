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
The plant backend contract: what the plant node and the in-process run call to move a team.

A backend holds the true state of ``n`` robots and advances it one control period at a time.
Whatever it integrates, it shows the planar state of `iasbrr_sim.model` (``state``, (n, 2, 4):
x, tilt, v, tilt rate per world plane, tilts by `iasbrr_sim.orientation`), so the controller,
the learner, the topics and the bag do not know which plant runs. One period is::

    backend.step(u, tau_ext, residual)     # [t_k, t_k+1) with u held

``u`` (n, 2) is the planar command after the controller's per-motor saturation; on return it
holds the command the plant applied (a backend may scale it further, e.g. for its own motor
limit). ``tau_ext`` (n, 2, 2) are the external torques of `plant.disturbance_torques`;
``residual`` (n, 2, 2) receives what the nominal model misses at the period's start state under
the applied ``u`` (`plant.team_model_residual`'s definition). Backends are picked by name
(`make_backend`, ``plant.model`` in a scenario): ``planar`` integrates `plant.team_rk4`,
``mujoco`` the 3D rigid-body robot of `iasbrr_sim.mujoco_plant`.

The same period in compiled code (the in-process run's loop) is::

    plant.team_step(backend.team, u, tau_ext, residual)

``team`` is the backend's bundle (a NamedTuple whose ``state`` is ``backend.state``); each
backend registers its bundle's step with `plant.register_team_step`.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from .model import N_STATE
from .plant import PlantSpec, Rk4Work, register_team_step, team_model_residual, team_rk4

__all__ = ["PLANT_MODELS", "PlanarTeam", "PlanarBackend", "make_backend"]

PLANT_MODELS = ("planar", "mujoco")


class PlanarTeam(NamedTuple):
    """The planar team as `team_step` takes it."""

    params: np.ndarray       # (n, N_PARAMS) true parameters
    nominal: np.ndarray      # (n, N_PARAMS) the controllers' nominal parameters
    gyro: np.ndarray         # (n,) flywheel momenta [N m s]
    dt: float                # control period [s]
    substeps: int
    state: np.ndarray        # (n, 2, 4)
    work: Rk4Work


@numba.njit(cache=True)
def _planar_step(team, u, tau_ext, residual):
    """Integrate the planar ``team`` one control period (`PlanarBackend.step`)."""
    team_model_residual(team.params, team.nominal, team.gyro, team.state, u, tau_ext, residual)
    team_rk4(team.params, team.gyro, team.state, u, tau_ext, team.dt, team.substeps, team.work)


register_team_step(PlanarTeam, _planar_step)


class PlanarBackend:
    """The planar Lagrangian plant (`plant.team_rk4`), the numbers of the fused in-process run."""

    name = "planar"

    def __init__(self, spec: PlantSpec) -> None:
        n = spec.initial.shape[0]
        self.dt, self.substeps = spec.dt, spec.substeps
        self.state = np.array(spec.initial, dtype=float)
        self.team = PlanarTeam(np.repeat(spec.true.as_array()[None], n, axis=0),
                               np.repeat(spec.nominal.as_array()[None], n, axis=0),
                               np.full(n, spec.gyro), spec.dt, spec.substeps, self.state,
                               Rk4Work(*(np.zeros((n, 2, N_STATE)) for _ in range(5))))

    def step(self, u: np.ndarray, tau_ext: np.ndarray, residual: np.ndarray) -> None:
        """Integrate one control period with ``u`` held (see the module docstring)."""
        _planar_step(self.team, u, tau_ext, residual)

    def shutdown(self) -> None:
        """Release what the backend holds (nothing for the planar plant)."""


def make_backend(name: str, spec: PlantSpec):
    """Return the backend ``name`` (one of `PLANT_MODELS`) for the team ``spec``."""
    if name == "planar":
        return PlanarBackend(spec)
    if name == "mujoco":
        from .mujoco_plant import MujocoBackend      # imports MuJoCo only when it is used
        return MujocoBackend(spec)
    raise ValueError(f"plant.model: unknown plant {name!r}; choose one of {PLANT_MODELS}")
