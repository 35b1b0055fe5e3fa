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
Incremental hierarchical sliding-mode formation control (IHSMC), paper eqs. (14)-(32).

Per plane and robot (the paper designs one plane; both use the same law):

* ``e1 = theta - theta*``, ``e2 = theta' - theta*'`` with ``theta* = 0`` (virtual leader, eq. 2);
* ``e3 = (S (x - x*))_i``, ``e4 = (S (v - v*))_i`` (eqs. 18-21), ``S = L + B`` of
  `formation_leader.graph`; ``x_i* = x_L + p_i`` where ``p_i`` is robot i's formation offset
  (plus its potential-field shift) and ``x_L`` the (possibly shifted) leader reference;
* ``S1 = k1 e1 + e2``, ``S2 = k2 e3 + S1``, ``S3 = k3 e4 + S2`` (eqs. 24-26);
* ``u = u_eq + u_sw + u_xi`` (eqs. 29-31) in the consistent form of docs/design.md "IHSMC":
  ``b_x`` (the paper's ``b_phi``) in ``e4'`` where eq. (23) writes ``b_theta``, and
  ``Gamma = K3 S B_x + B_theta``, an n x n matrix rather than a scalar division;
* ``xi_hat`` is the ORFBLs output, adapted with ``S3`` (eq. 35); ``ihsmc`` is the same law with
  ``xi_hat = 0`` (`learners` holds the estimators, `laws` the controller names).

Gain signs. ``fixed`` (default) uses ``k = +k_bar``, matched to the plant's sign pattern
``b_theta < 0 < b_x``. ``switching`` is the paper's literal rule ``k2 = k2_bar sgn(S1 e3)``
(eq. 25's circular ``sgn(S2 e3)`` reduces to it) and ``k3 = k3_bar sgn(S2 e4)``; it is kept for
comparison and stalls the position loop (docs/design.md "IHSMC", gain signs;
`tests/test_ihsmc.py` pins that).
``sgn(S3)`` in eq. (30) is smoothed to ``tanh(S3 / width)``.

Lean reference (ours; ``lean_reference: filtered``, default ``none`` = the paper's
``theta* = 0``): the acceleration robot i must have for ``e4' = 0``, ``a = acc / s_ii``, asks for
the lean that sustains it (`lean.lean_reference`, limited to ``tilt_max``), a command filter of
bandwidth ``filter_omega`` gives ``theta*, theta*', theta*''``; then ``e1 = theta - theta*``,
``e2 = theta' - theta*'`` and ``theta*''`` enters ``u_eq`` (``e2' = theta'' - theta*''``). The
filter state lives in ``ctrl_mem``. xi's slot is unchanged (`uncertainty`).

Two solve forms:

* ``centralised``: the paper's stacked solve, ``u = Gamma^-1 [...]`` for all robots of a plane at
  once; every robot's command depends on every robot's model and state.
* ``distributed`` (shipped default, what the ROS nodes run): robot i uses its own state, its
  in-neighbours' states and offsets, and the leader's reference only when pinned. Row i of
  ``e4' = S (v' - v*')`` is ``s_ii v_i' - sum_j a_ij v_j' - (S v*')_i``: robot i solves for its own
  ``v_i'`` with the scalar ``Gamma_i = k3 s_ii b_x,i + b_theta,i`` and takes the neighbours'
  accelerations ``v_j'`` as the backward difference of their last two measured velocities (one
  control period old). The difference to the centralised solve is therefore one period of
  neighbour jerk; `tests/test_reference_run.py` measures it. The team loop of this form is
  `team.team_distributed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X, planar_bg
from iasbrr_sim.omniwheel import saturate_planar

from iasbrr_common.params import setting

from .bundles import M_CLOCK
from .lean import NB_ACCEL, check_nb_accel, command_filter, lean_reference
from .learners import robot_estimator, xi_hat
from .orfbls import is_real

__all__ = ["IhsmcGains", "SIGN_POLICIES", "DIAG_NAMES", "N_DIAG", "own_weight",
           "formation_errors", "reaching_law", "ihsmc_robot", "ihsmc_team_centralised"]

SIGN_POLICIES = {"fixed": 0, "switching": 1}
LEAN_REFERENCES = {"none": 0, "filtered": 1}

# Per-plane diagnostics the kernels write (and the ROS controller node publishes).
DIAG_NAMES = ("e1", "e2", "e3", "e4", "S1", "S2", "S3", "u_eq", "u_sw", "u_xi", "xi_hat",
              "Gamma", "u")
(D_E1, D_E2, D_E3, D_E4, D_S1, D_S2, D_S3, D_UEQ, D_USW, D_UXI, D_XI, D_GAMMA,
 D_U) = range(len(DIAG_NAMES))
N_DIAG = len(DIAG_NAMES)
# Their units in the IHSMC laws (the BSMC laws reuse slots: see `bsmc`).
DIAG_UNITS = ("rad", "rad/s", "m", "m/s", "rad/s", "rad/s", "rad/s", "N m", "N m", "N m",
              "rad/s^2", "rad/(s^2 N m)", "N m")

# Layout of the gains array the kernels read.
G_K1, G_K2, G_K3, G_K4, G_K5, G_WIDTH, G_POLICY, G_LEAN, G_TILT_MAX, G_OMEGA_F, G_NB, \
    G_NB_TAU, G_E3_BOUND, G_E4_BOUND, G_K5_INITIAL, G_K5_DECAY = range(16)


@dataclass(frozen=True)
class IhsmcGains:
    """Gains of eqs. (24)-(30); defaults are the paper's (Sec. IV)."""

    k1: float = setting("k1 in S1 = k1 e1 + e2, eq. (24)", "1/s", 2.0)
    k2: float = setting("k2 in S2 = k2 e3 + S1, eq. (25)", "rad/(m s)", 0.3467)
    k3: float = setting("k3 in S3 = k3 e4 + S2, eq. (26)", "rad/m", 0.8667)
    k4: float = setting("k4 of the reaching law -(k4 S3 + k5 sgn S3), eq. (30)", "1/s", 10.5)
    k5: float = setting("k5 of the reaching law, eq. (30)", "rad/s^2", 5.5)
    sign_policy: str = setting(
        "signs of k2, k3: fixed (default) or switching (the paper's literal rule)", "", "fixed")
    sgn_width: float = setting(
        "width w of tanh(S3 / w) replacing sgn(S3) in eq. (30)", "rad/s", 0.05)
    lean_reference: str = setting(
        "theta*: none (the paper's theta* = 0) or filtered (ours: the lean the reference "
        "acceleration needs, command-filtered, docs/design.md)", "", "none")
    tilt_max: float = setting("lean limit of the filtered lean reference", "rad", 0.1)
    filter_omega: float = setting(
        "bandwidth of the lean reference's command filter", "rad/s", 10.0)
    nb_accel: str = setting(
        "neighbour accelerations: difference (of velocities), filtered (that difference "
        "low-passed) or lean (from the neighbour's measured lean)", "", "difference")
    nb_accel_tau: float = setting(
        "time constant of the filtered difference; 0: the difference", "s", 0.0)
    e3_bound: float = setting(
        "ours: e3 enters S2 as e3_bound tanh(e3 / e3_bound), which bounds the lean the surface "
        "asks for (docs/design.md, bounded surfaces); 0: e3 itself (the paper's)", "m", 0.0)
    e4_bound: float = setting(
        "ours: e4 enters S3 as e4_bound tanh(e4 / e4_bound); 0: e4 itself (the paper's)",
        "m/s", 0.0)
    k5_initial: float = setting(
        "ours: the switching gain at t = 0, decaying to k5 as k5 + (k5_initial - k5) "
        "exp(-t / k5_decay) while the estimate converges; 0: k5 throughout (the paper's)",
        "rad/s^2", 0.0)
    k5_decay: float = setting("time constant of that decay", "s", 2.0)

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4", "k5", "sgn_width", "tilt_max", "filter_omega",
                     "k5_decay"):
            value = getattr(self, name)
            if not (is_real(value) and np.isfinite(value) and value > 0):
                raise ValueError(f"controller.gains.{name}: must be a positive finite number, "
                                 f"got {value!r}")
        for name in ("e3_bound", "e4_bound", "k5_initial"):
            value = getattr(self, name)
            if not (is_real(value) and np.isfinite(value) and value >= 0):
                raise ValueError(f"controller.gains.{name}: must be a finite number >= 0 "
                                 f"(0: off), got {value!r}")
        if self.sign_policy not in SIGN_POLICIES:
            raise ValueError(f"controller.gains.sign_policy: unknown policy "
                             f"{self.sign_policy!r}; choose one of {sorted(SIGN_POLICIES)}")
        if self.lean_reference not in LEAN_REFERENCES:
            raise ValueError(f"controller.gains.lean_reference: unknown value "
                             f"{self.lean_reference!r}; choose one of "
                             f"{', '.join(LEAN_REFERENCES)}")
        if self.tilt_max >= 0.5 * np.pi:
            raise ValueError("controller.gains.tilt_max: must be below pi/2 rad")
        check_nb_accel(self.nb_accel, self.nb_accel_tau, "controller.gains")

    def as_array(self) -> np.ndarray:
        return np.array([self.k1, self.k2, self.k3, self.k4, self.k5, self.sgn_width,
                         SIGN_POLICIES[self.sign_policy], LEAN_REFERENCES[self.lean_reference],
                         self.tilt_max, self.filter_omega, NB_ACCEL[self.nb_accel],
                         self.nb_accel_tau, self.e3_bound, self.e4_bound, self.k5_initial,
                         self.k5_decay], dtype=np.float64)


@numba.njit(cache=True)
def _sgn(x):
    return 1.0 if x >= 0.0 else -1.0


@numba.njit(cache=True)
def _bounded(e, bound):
    """Return ``(bound tanh(e / bound), its slope in e)``; ``(e, 1)`` when ``bound`` is 0."""
    if bound <= 0.0:
        return e, 1.0
    t = np.tanh(e / bound)
    return bound * t, 1.0 - t * t


@numba.njit(cache=True)
def _surfaces(gains, e1, e2, e3, e4):
    """
    Return ``(k2, k3, S1, S2, S3)`` of eqs. (24)-(26), k2 and k3 after the gain-sign policy.

    With ``e3_bound``/``e4_bound`` the surfaces take the bounded errors, and the returned k2, k3
    are multiplied by the bounds' slopes: the factors of ``e3' = e4`` and ``e4'`` in ``S3'``,
    which is all `ihsmc_robot` and the stacked solve need of them.
    """
    k2 = gains[G_K2]
    k3 = gains[G_K3]
    e3b, d3 = _bounded(e3, gains[G_E3_BOUND])
    e4b, d4 = _bounded(e4, gains[G_E4_BOUND])
    s1 = gains[G_K1] * e1 + e2                                  # eq. (24)
    if gains[G_POLICY] == 1.0:
        k2 = k2 * _sgn(s1 * e3)
    s2 = k2 * e3b + s1                                          # eq. (25)
    if gains[G_POLICY] == 1.0:
        k3 = k3 * _sgn(s2 * e4)
    return k2 * d3, k3 * d4, s1, s2, k3 * e4b + s2              # eq. (26)


@numba.njit(cache=True)
def reaching_law(k4, k5, width, s):
    """
    Return the reaching term ``k4 s + k5 tanh(s / width)`` of a sliding variable ``s``.

    The numerator of ``u_sw`` in eq. (30), ``sgn`` smoothed to ``tanh``; the BSMC laws use the
    same term on their own sliding variable.
    """
    return k4 * s + k5 * np.tanh(s / width)                     # eq. (30)


@numba.njit(cache=True)
def switching_gain(gains, mem, dt):
    """
    Return this period's k5 and advance the schedule's clock ``mem[M_CLOCK]`` by ``dt``.

    k5 itself, or (``k5_initial > 0``, ours) ``k5 + (k5_initial - k5) exp(-t / k5_decay)``:
    a switching gain sized to the whole uncertainty while the estimate has not converged,
    shrinking to the residual-sized k5. The clock only runs when the schedule is on.
    """
    k5 = gains[G_K5]
    if gains[G_K5_INITIAL] <= 0.0:
        return k5
    t = mem[M_CLOCK]
    mem[M_CLOCK] = t + dt
    return k5 + (gains[G_K5_INITIAL] - k5) * np.exp(-t / gains[G_K5_DECAY])


@numba.njit(cache=True)
def own_weight(pin, nb_w):
    """Return ``s_ii = b_i + sum_j a_ij``, the diagonal of ``S`` for robot i."""
    s_ii = pin
    for j in range(nb_w.shape[0]):
        s_ii += nb_w[j]
    return s_ii


@numba.njit(cache=True)
def formation_errors(p, own, own_offset, nbh):
    """
    Return ``(e3, e4, acc)`` of robot i in plane ``p``: eqs. (18)-(19), leader as node 0.

    ``nbh`` is the robot's `bundles.Neighbourhood`; ``acc`` is the known part of ``e4'``
    (``(S v*')_i`` and the in-neighbours' accelerations, eq. (23) row i in its consistent form,
    docs/design.md "IHSMC"), so that ``e4' = s_ii v_i' - acc``. Shared by every formation law.
    """
    x = own[p, STATE_X] - own_offset[0, p]
    v = own[p, STATE_V] - own_offset[1, p]
    pin = nbh.pin
    leader = nbh.leader
    e3 = 0.0
    e4 = 0.0
    acc = 0.0
    if pin > 0.0:
        e3 = pin * (x - leader[0, p])
        e4 = pin * (v - leader[1, p])
        acc = pin * (leader[2, p] + own_offset[2, p])         # eq. (23), row i: known part
    nb_w, nb_state, nb_accel, nb_offset = nbh.w, nbh.state, nbh.accel, nbh.offset
    for j in range(nb_w.shape[0]):                              # eqs. (18)-(19)
        w = nb_w[j]
        e3 += w * (x - (nb_state[j, p, STATE_X] - nb_offset[j, 0, p]))
        e4 += w * (v - (nb_state[j, p, STATE_V] - nb_offset[j, 1, p]))
        acc += w * (nb_accel[j, p] + own_offset[2, p] - nb_offset[j, 2, p])
    return e3, e4, acc


@numba.njit(cache=True)
def ihsmc_robot(law, est, own, own_offset, nbh, out):
    """
    Evaluate the distributed IHSMC of robot i (both planes) into ``out``.

    law: the robot's `bundles.Law` (its ``mem`` is the lean reference's filter state per plane);
    est: its `bundles.Estimator` (`learners.xi_hat`), updated in place; own (2, 4) its measured
    state; own_offset (3, 2) rows ``[p, p', p'']`` of its formation offset (plus field shift);
    nbh: its `bundles.Neighbourhood`; out: a `bundles.Command`.
    """
    gains = law.gains
    s_ii = own_weight(nbh.pin, nbh.w)
    for p in range(2):
        e3, e4, acc = formation_errors(p, own, own_offset, nbh)
        e1 = own[p, STATE_THETA]                  # eqs. (14)-(15) with theta* = 0 (the paper's)
        e2 = own[p, STATE_OMEGA]
        th_ddot_ref = 0.0
        if gains[G_LEAN] == 1.0:                  # ours: theta* from the needed acceleration
            theta_d = lean_reference(law.P_nom[p], own[p, STATE_V], acc / s_ii,
                                     gains[G_TILT_MAX])
            th_ref, th_dot_ref, th_ddot_ref = command_filter(law.mem[p], theta_d,
                                                             gains[G_OMEGA_F], law.dt)
            e1 -= th_ref
            e2 -= th_dot_ref
        b_th, g_th, b_x, g_x = planar_bg(law.P_nom[p], own[p, STATE_THETA], own[p, STATE_OMEGA],
                                         own[p, STATE_V])
        k2, k3, s1, s2, s3 = _surfaces(gains, e1, e2, e3, e4)
        gamma = k3 * s_ii * b_x + b_th
        xi = xi_hat(est, p, e1, e2, e3, e4, s3, law.dt)
        # Row i of the stacked solve (`ihsmc_team_centralised`), scalar Gamma_i (docs/design.md
        # "IHSMC", distributed form):
        u_eq = (k3 * (acc - s_ii * g_x) - k2 * e4 - gains[G_K1] * e2 - g_th
                + th_ddot_ref) / gamma
        k5 = switching_gain(gains, law.mem[p], law.dt)
        u_sw = -reaching_law(gains[G_K4], k5, gains[G_WIDTH], s3) / gamma
        u_xi = -xi / gamma
        out.u[p] = u_eq + u_sw + u_xi
        d = out.diag[p]
        d[D_E1], d[D_E2], d[D_E3], d[D_E4] = e1, e2, e3, e4
        d[D_S1], d[D_S2], d[D_S3] = s1, s2, s3
        d[D_UEQ], d[D_USW], d[D_UXI], d[D_XI], d[D_GAMMA] = u_eq, u_sw, u_xi, xi, gamma
    saturate_planar(out.u, law.planar_to_motor, law.tau_max, out.motors)
    out.diag[0, D_U] = out.u[0]
    out.diag[1, D_U] = out.u[1]


@numba.njit(cache=True)
def ihsmc_team_centralised(law, est, graph, inputs, out):
    """
    Evaluate the paper's stacked solve: per plane ``u = Gamma^-1 [...]``, eqs. (29)-(31).

    ``Gamma = K3 S B_x + B_th`` (eq. (23) in its consistent form, docs/design.md "IHSMC"); law
    a `bundles.TeamLaw`, est the team `bundles.Estimator`, graph a `bundles.Graph`, inputs
    `bundles.TeamInputs`, out the team `bundles.Command`.
    """
    gains = law.gains
    meas = inputs.meas
    offsets = inputs.offsets
    leader = inputs.leader
    S = graph.S
    n = meas.shape[0]
    ex = np.empty(n)
    ev = np.empty(n)
    a_star = np.empty(n)
    k3v = np.empty(n)
    b_x = np.empty(n)
    rhs = np.empty((n, 3))          # columns: u_eq, u_sw, u_xi numerators
    for p in range(2):
        for i in range(n):
            ex[i] = meas[i, p, STATE_X] - leader[0, p] - offsets[i, 0, p]
            ev[i] = meas[i, p, STATE_V] - leader[1, p] - offsets[i, 1, p]
            a_star[i] = leader[2, p] + offsets[i, 2, p]
        e3v = S @ ex                                          # eq. (20)
        e4v = S @ ev                                          # eq. (21)
        sa = S @ a_star
        gamma_b = np.empty(n)
        for i in range(n):
            e1 = meas[i, p, STATE_THETA]
            e2 = meas[i, p, STATE_OMEGA]
            b_th, g_th, bx, g_x = planar_bg(law.P_nom[i, p], e1, e2, meas[i, p, STATE_V])
            k2, k3, s1, s2, s3 = _surfaces(gains, e1, e2, e3v[i], e4v[i])
            k3v[i] = k3
            b_x[i] = bx
            gamma_b[i] = b_th
            xi = xi_hat(robot_estimator(est, i), p, e1, e2, e3v[i], e4v[i], s3, law.dt)
            # K3 S (v*' - g_x) needs the whole row of S: accumulate it below.
            rhs[i, 0] = -k2 * e4v[i] - gains[G_K1] * e2 - g_th
            k5 = switching_gain(gains, law.mem[i, p], law.dt)
            rhs[i, 1] = -reaching_law(gains[G_K4], k5, gains[G_WIDTH], s3)
            rhs[i, 2] = -xi
            d = out.diag[i, p]
            d[D_E1], d[D_E2], d[D_E3], d[D_E4] = e1, e2, e3v[i], e4v[i]
            d[D_S1], d[D_S2], d[D_S3], d[D_XI] = s1, s2, s3, xi
            ex[i] = g_x                                       # reuse as the g_x vector
        sg = S @ ex
        gamma = np.empty((n, n))
        for i in range(n):
            rhs[i, 0] += k3v[i] * (sa[i] - sg[i])
            for j in range(n):
                gamma[i, j] = k3v[i] * S[i, j] * b_x[j]
            gamma[i, i] += gamma_b[i]
        parts = np.linalg.solve(gamma, rhs)                   # eqs. (29)-(31)
        for i in range(n):
            out.u[i, p] = parts[i, 0] + parts[i, 1] + parts[i, 2]
            d = out.diag[i, p]
            d[D_UEQ], d[D_USW], d[D_UXI], d[D_GAMMA] = parts[i, 0], parts[i, 1], parts[i, 2], \
                gamma[i, i]
    for i in range(n):
        saturate_planar(out.u[i], law.planar_to_motor[i], law.tau_max[i], out.motors[i])
        out.diag[i, 0, D_U] = out.u[i, 0]
        out.diag[i, 1, D_U] = out.u[i, 1]
