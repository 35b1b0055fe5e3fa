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
The lumped uncertainty xi each control law's estimate cancels: the ground truth of the learner.

The simulator knows the true plant, so it knows what the controller's nominal model (paper
eq. 1) misses in each row, ``d_theta = theta''_true - (g_theta + b_theta u)`` and
``d_x = x''_true - (g_x + b_x u)`` at the applied ``u`` (`iasbrr_sim.plant.team_model_residual`).
Each law's estimate enters its own sliding dynamics; the slot it cancels is a weighted sum of the
two rows, ``xi = d_theta + w d_x``:

* IHSMC, distributed (`ihsmc.ihsmc_robot`): ``S3' = k3 e4' + k2 e4 + k1 e2 + theta''`` with
  ``e4' = s_ii v_i' - acc``. With ``v_i' = g_x + b_x u + d_x`` and ``theta'' = g_theta + b_theta
  u + d_theta`` the law (29)-(31) leaves ``S3' = -k4 S3 - k5 tanh(S3/w) + xi - xi_hat`` with
  ``xi = d_theta + k3 s_ii d_x`` (the neighbours' accelerations enter ``acc`` as measured, so
  their model errors have no slot; their estimation lag is not part of xi). ``k3`` carries the
  gain-sign policy's sign of the step and, with ``e4_bound``, the bound's slope at the step's
  ``e4``.
* IHSMC, centralised: ``xi = d_theta + k3 (S d_x)_i`` (every robot's ``x''`` enters row i).
* BSMC (`bsmc.bsmc_robot`): ``s' = theta'' - theta_f'' + c3 (theta' - theta_f')``, and the law
  leaves ``s' = -z3 - k4 s - k5 tanh(s/w) + xi - xi_hat`` with ``xi = d_theta`` (``w = 0``).

Both identities hold exactly in continuous time when the command is not saturated; with
saturation ``S3'`` gains ``Gamma (u_applied - u_cmd)``. `tests/test_uncertainty.py` checks them on
the discrete logs.
"""

from __future__ import annotations

import numpy as np

from iasbrr_sim.plant import lumped

from .ihsmc import D_E4, D_S2, G_E4_BOUND, G_K3, G_POLICY

__all__ = ["lumped", "slot_weights", "xi_true"]


def slot_weights(law: str, gains: np.ndarray, S: np.ndarray, diag: np.ndarray,
                 centralised: bool = False) -> np.ndarray:
    """
    Return the weights ``w`` (N, n, 2) of the ``d_x`` row per logged step, robot and plane.

    For the centralised IHSMC, the matrices (N, n, n, 2) applied to the team's ``d_x``.
    law: ``"ihsmc"`` or ``"bsmc"``; gains: the law's gain array (`IhsmcGains.as_array`);
    S = L + B; diag (N, n, 2, N_DIAG) the logged diagnostics (for the sign of k3).
    """
    steps, n = diag.shape[:2]
    if law != "ihsmc":
        return np.zeros((steps, n, 2))
    k3 = np.full((steps, n, 2), gains[G_K3])
    if gains[G_POLICY] == 1.0:             # k3 = k3_bar sgn(S2 e4), sgn(0) = +1 (ihsmc._sgn)
        k3 = np.where(diag[..., D_S2] * diag[..., D_E4] >= 0.0, k3, -k3)
    if gains[G_E4_BOUND] > 0.0:            # the slope of ihsmc._bounded
        k3 = k3 * (1.0 - np.tanh(diag[..., D_E4] / gains[G_E4_BOUND]) ** 2)
    if centralised:
        return k3[:, :, None, :] * S[None, :, :, None]
    return k3 * np.diag(S)[None, :, None]


def xi_true(law: str, gains: np.ndarray, S: np.ndarray, diag: np.ndarray,
            residual: np.ndarray, centralised: bool = False) -> np.ndarray:
    """Return the lumped uncertainty (N, n, 2) of the logged run; residual (N, n, 2, 2)."""
    w = slot_weights(law, gains, S, diag, centralised)
    if centralised:
        return residual[..., 0] + np.einsum("kijp,kjp->kip", w, residual[..., 1])
    return lumped(residual, w)
