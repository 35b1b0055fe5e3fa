"""Incremental hierarchical sliding-mode formation control (IHSMC), paper eqs. (14)-(32).

Per plane and robot (the paper designs one plane; both use the same law):

* ``e1 = theta - theta*``, ``e2 = theta' - theta*'`` with ``theta* = 0`` (virtual leader, eq. 2);
* ``e3 = (S (x - x*))_i``, ``e4 = (S (v - v*))_i`` (eqs. 18-21), ``S = L + B`` of
  `formation_leader.graph`; ``x_i* = x_L + p_i`` where ``p_i`` is robot i's formation offset
  (plus its potential-field shift) and ``x_L`` the (possibly shifted) leader reference;
* ``S1 = k1 e1 + e2``, ``S2 = k2 e3 + S1``, ``S3 = k3 e4 + S2`` (eqs. 24-26);
* ``u = u_eq + u_sw + u_xi`` (eqs. 29-31) in the consistent form of the research anchors
  Sec. 2.3: ``b_x`` (the paper's ``b_phi``) in ``e4'`` where eq. (23) writes ``b_theta``, and
  ``Gamma = K3 S B_x + B_theta``, an n x n matrix rather than a scalar division;
* ``xi_hat`` is the ORFBLs output, adapted with ``S3`` (eq. 35); ``ihsmc`` is the same law with
  ``xi_hat = 0`` (`learners` holds the estimators, `laws` the controller names).

Gain signs. ``fixed`` (default) uses ``k = +k_bar``, matched to the plant's sign pattern
``b_theta < 0 < b_x``. ``switching`` is the paper's literal rule ``k2 = k2_bar sgn(S1 e3)``
(eq. 25's circular ``sgn(S2 e3)`` reduces to it) and ``k3 = k3_bar sgn(S2 e4)``; it is kept for
comparison and stalls the position loop (anchors Sec. 2.4; `tests/test_ihsmc.py` pins that).
``sgn(S3)`` in eq. (30) is smoothed to ``tanh(S3 / width)``.

Lean reference (ours, issue 13; ``lean_reference: filtered``, default ``none`` = the paper's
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
  `laws.team_distributed`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from iasbrr_sim.model import STATE_OMEGA, STATE_THETA, STATE_V, STATE_X, planar_bg
from iasbrr_sim.omniwheel import saturate_planar

from .lean import NB_ACCEL, command_filter, lean_reference
from .learners import xi_hat
from .orfbls import is_real

__all__ = ["IhsmcGains", "SIGN_POLICIES", "DIAG_NAMES", "N_DIAG", "own_weight",
           "formation_errors", "ihsmc_robot", "ihsmc_team_centralised"]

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
    G_NB_TAU = range(12)


@dataclass(frozen=True)
class IhsmcGains:
    """Gains of eqs. (24)-(30); defaults are the paper's (Sec. IV)."""

    k1: float = 2.0
    k2: float = 0.3467
    k3: float = 0.8667
    k4: float = 10.5
    k5: float = 5.5
    sign_policy: str = "fixed"
    sgn_width: float = 0.05      # tanh width replacing sgn(S3) in eq. (30)
    lean_reference: str = "none"   # theta*: "none" (paper, 0) or "filtered" (ours)
    tilt_max: float = 0.1          # lean limit of the lean reference [rad]
    filter_omega: float = 10.0     # its command-filter bandwidth [rad/s]
    nb_accel: str = "difference"   # in-neighbours' accelerations (`lean.neighbour_accel`)
    nb_accel_tau: float = 0.0      # low-pass time constant of ``filtered`` [s]

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "k3", "k4", "k5", "sgn_width", "tilt_max", "filter_omega"):
            value = getattr(self, name)
            if not (is_real(value) and np.isfinite(value) and value > 0):
                raise ValueError(f"controller.gains.{name}: must be a positive finite number, "
                                 f"got {value!r}")
        if self.sign_policy not in SIGN_POLICIES:
            raise ValueError(f"controller.gains.sign_policy: unknown policy "
                             f"{self.sign_policy!r}; choose one of {sorted(SIGN_POLICIES)}")
        if self.lean_reference not in LEAN_REFERENCES:
            raise ValueError(f"controller.gains.lean_reference: unknown value "
                             f"{self.lean_reference!r}; choose one of {', '.join(LEAN_REFERENCES)}")
        if self.tilt_max >= 0.5 * np.pi:
            raise ValueError("controller.gains.tilt_max: must be below pi/2 rad")
        if self.nb_accel not in NB_ACCEL:
            raise ValueError(f"controller.gains.nb_accel: unknown source {self.nb_accel!r}; "
                             f"choose one of {', '.join(NB_ACCEL)}")
        if not (is_real(self.nb_accel_tau) and np.isfinite(self.nb_accel_tau)
                and self.nb_accel_tau >= 0):
            raise ValueError(f"controller.gains.nb_accel_tau: must be a finite number >= 0, "
                             f"got {self.nb_accel_tau!r}")

    def as_array(self) -> np.ndarray:
        return np.array([self.k1, self.k2, self.k3, self.k4, self.k5, self.sgn_width,
                         SIGN_POLICIES[self.sign_policy], LEAN_REFERENCES[self.lean_reference],
                         self.tilt_max, self.filter_omega, NB_ACCEL[self.nb_accel],
                         self.nb_accel_tau], dtype=np.float64)


@numba.njit(cache=True)
def _sgn(x):
    return 1.0 if x >= 0.0 else -1.0


@numba.njit(cache=True)
def _surfaces(gains, e1, e2, e3, e4):
    """Eqs. (24)-(26) with the gain-sign policy: returns ``(k3, S1, S2, S3)``."""
    k2 = gains[G_K2]
    k3 = gains[G_K3]
    s1 = gains[G_K1] * e1 + e2
    if gains[G_POLICY] == 1.0:
        k2 = k2 * _sgn(s1 * e3)
    s2 = k2 * e3 + s1
    if gains[G_POLICY] == 1.0:
        k3 = k3 * _sgn(s2 * e4)
    return k2, k3, s1, s2, k3 * e4 + s2


@numba.njit(cache=True)
def own_weight(pin, nb_w):
    """``s_ii = b_i + sum_j a_ij``, the diagonal of ``S`` for robot i."""
    s_ii = pin
    for j in range(nb_w.shape[0]):
        s_ii += nb_w[j]
    return s_ii


@numba.njit(cache=True)
def formation_errors(p, own, own_offset, nb_w, nb_state, nb_accel, nb_offset, pin, leader):
    """Plane ``p`` of eqs. (20)-(21) for robot i: ``(e3, e4, acc)``, ``acc`` being the known
    part of ``e4'`` (``(S v*')_i`` and the in-neighbours' accelerations), so that
    ``e4' = s_ii v_i' - acc``. Shared by every formation law."""
    x = own[p, STATE_X] - own_offset[0, p]
    v = own[p, STATE_V] - own_offset[1, p]
    e3 = 0.0
    e4 = 0.0
    acc = 0.0
    if pin > 0.0:
        e3 = pin * (x - leader[0, p])
        e4 = pin * (v - leader[1, p])
        acc = pin * (leader[2, p] + own_offset[2, p])
    for j in range(nb_w.shape[0]):
        w = nb_w[j]
        e3 += w * (x - (nb_state[j, p, STATE_X] - nb_offset[j, 0, p]))
        e4 += w * (v - (nb_state[j, p, STATE_V] - nb_offset[j, 1, p]))
        acc += w * (nb_accel[j, p] + own_offset[2, p] - nb_offset[j, 2, p])
    return e3, e4, acc


@numba.njit(cache=True)
def ihsmc_robot(gains, P_nom, planar_to_motor, tau_max, own, own_offset, nb_w, nb_state,
                nb_accel, nb_offset, pin, leader, learner, orf_p, orf_y, orf_rates, leakage,
                sigma_min, input_scale, dims, dt, ctrl_mem, u_out, motor_out, diag, orf_x, grad):
    """Distributed IHSMC of robot i (both planes); writes ``u_out`` (2,) and ``diag`` (2, N_DIAG).

    own (2, 4) measured state; own_offset (3, 2) rows ``[p, p', p'']`` of the robot's formation
    offset (plus field shift); nb_w (k,) weights a_ij of the in-neighbours, nb_state (k, 2, 4),
    nb_accel (k, 2) their acceleration estimates, nb_offset (k, 3, 2); pin = b_i; leader (3, 2)
    rows ``[x_L, v_L, a_L]`` (ignored when ``pin == 0``). orf_p (2, n_params), orf_y (2,) are the
    estimator's parameters and previous outputs (`learners.xi_hat`, code ``learner``), updated
    in place; ctrl_mem (2, 2) the lean reference's filter state per plane.
    """
    s_ii = own_weight(pin, nb_w)
    for p in range(2):
        e3, e4, acc = formation_errors(p, own, own_offset, nb_w, nb_state, nb_accel, nb_offset,
                                       pin, leader)
        e1 = own[p, STATE_THETA]
        e2 = own[p, STATE_OMEGA]
        th_ddot_ref = 0.0
        if gains[G_LEAN] == 1.0:                  # ours: theta* from the needed acceleration
            theta_d = lean_reference(P_nom[p], own[p, STATE_V], acc / s_ii, gains[G_TILT_MAX])
            th_ref, th_dot_ref, th_ddot_ref = command_filter(ctrl_mem[p], theta_d,
                                                             gains[G_OMEGA_F], dt)
            e1 -= th_ref
            e2 -= th_dot_ref
        b_th, g_th, b_x, g_x = planar_bg(P_nom[p], own[p, STATE_THETA], own[p, STATE_OMEGA],
                                         own[p, STATE_V])
        k2, k3, s1, s2, s3 = _surfaces(gains, e1, e2, e3, e4)
        gamma = k3 * s_ii * b_x + b_th
        xi = xi_hat(learner, orf_p, orf_y, p, e1, e2, e3, e4, s3, input_scale, orf_rates,
                    leakage, sigma_min, dt, dims, orf_x, grad)
        u_eq = (k3 * (acc - s_ii * g_x) - k2 * e4 - gains[G_K1] * e2 - g_th
                + th_ddot_ref) / gamma                                                   # (29)
        u_sw = -(gains[G_K4] * s3 + gains[G_K5] * np.tanh(s3 / gains[G_WIDTH])) / gamma  # (30)
        u_xi = -xi / gamma                                                               # (31)
        u_out[p] = u_eq + u_sw + u_xi
        d = diag[p]
        d[D_E1], d[D_E2], d[D_E3], d[D_E4] = e1, e2, e3, e4
        d[D_S1], d[D_S2], d[D_S3] = s1, s2, s3
        d[D_UEQ], d[D_USW], d[D_UXI], d[D_XI], d[D_GAMMA] = u_eq, u_sw, u_xi, xi, gamma
    saturate_planar(u_out, planar_to_motor, tau_max, motor_out)
    diag[0, D_U] = u_out[0]
    diag[1, D_U] = u_out[1]


@numba.njit(cache=True)
def ihsmc_team_centralised(gains, P_nom, planar_to_motor, tau_max, meas, offsets, S, leader,
                           learner, orf_p, orf_y, orf_rates, leakage, sigma_min, input_scale,
                           dims, dt, u, motors, diag):
    """The paper's stacked solve: per plane ``u = Gamma^-1 [...]`` with ``Gamma = K3 S B_x + B_th``."""
    n = meas.shape[0]
    orf_x = np.empty(4)
    grad = np.empty(orf_p.shape[2])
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
        e3v = S @ ex                                          # (20)
        e4v = S @ ev                                          # (21)
        sa = S @ a_star
        gamma_b = np.empty(n)
        for i in range(n):
            e1 = meas[i, p, STATE_THETA]
            e2 = meas[i, p, STATE_OMEGA]
            b_th, g_th, bx, g_x = planar_bg(P_nom[i, p], e1, e2, meas[i, p, STATE_V])
            k2, k3, s1, s2, s3 = _surfaces(gains, e1, e2, e3v[i], e4v[i])
            k3v[i] = k3
            b_x[i] = bx
            gamma_b[i] = b_th
            xi = xi_hat(learner, orf_p[i], orf_y[i], p, e1, e2, e3v[i], e4v[i], s3, input_scale,
                        orf_rates, leakage, sigma_min, dt, dims, orf_x, grad)
            # K3 S (v*' - g_x) needs the whole row of S: accumulate it below.
            rhs[i, 0] = -k2 * e4v[i] - gains[G_K1] * e2 - g_th
            rhs[i, 1] = -(gains[G_K4] * s3 + gains[G_K5] * np.tanh(s3 / gains[G_WIDTH]))
            rhs[i, 2] = -xi
            d = diag[i, p]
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
        parts = np.linalg.solve(gamma, rhs)
        for i in range(n):
            u[i, p] = parts[i, 0] + parts[i, 1] + parts[i, 2]
            d = diag[i, p]
            d[D_UEQ], d[D_USW], d[D_UXI], d[D_GAMMA] = parts[i, 0], parts[i, 1], parts[i, 2], \
                gamma[i, i]
    for i in range(n):
        saturate_planar(u[i], planar_to_motor[i], tau_max[i], motors[i])
        diag[i, 0, D_U] = u[i, 0]
        diag[i, 1, D_U] = u[i, 1]
