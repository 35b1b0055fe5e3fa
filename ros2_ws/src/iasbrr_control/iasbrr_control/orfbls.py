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
Output-Recurrent Fuzzy Broad Learning system (ORFBLs), online-adapted.

Purpose
-------
The ORFBLs-IHSMFC controller of the seed paper ("Formation Control Using
Output Recurrent Fuzzy Broad Learning System and Incremental Hierarchical
Sliding Mode Control ...", Sec. III-A) uses one small neuro-fuzzy network per
robot and per axis to estimate the lumped uncertainty xi online; its output
xi_hat enters the control law through u_xi = -Gamma^{-1} xi_hat (eq. 31) and all
its parameters follow the gradient laws (35) driven by the sliding variable S3.

This module is the numerical core: pure numpy + numba, no ROS.  The hot
functions are ``@numba.njit(cache=True, fastmath=FAST)`` functions on flat float64 arrays so
that they can be called from inside a numba-compiled simulation loop
(1 kHz, up to 30 robots x 2 axes); they never allocate and take their
work/gradient buffers as arguments.

Model (one instance; paper eq. numbers)
---------------------------------------
m inputs x_i, N1 fuzzy subsystems with M rules each, H enhancement nodes.

* (3)  mu_ri^s  = exp(-((x_i - c_ri^s) / sigma_ri^s)^2)
* (4)  tau_r^s  = prod_i mu_ri^s,   w_r^s = tau_r^s / sum_r tau_r^s,
       z_r^s    = w_r^s f_r^s,  f_r^s = alpha_r^s            (zero order, default)
                                f_r^s = sum_i alpha_ri^s x_i (first order, option)
* (5)  y_def,s  = sum_r z_r^s
* (7)  x_enh,h  = sum_k Z_k W_sub[k, h] + beta_h + W_out,h * y_prev,
       k = s*M + r, y_prev = y_out(t-1) of this instance
* (6)  y_enh,h  = phi(x_enh,h),  phi = tanh (code 0, default) | logistic (code 1)
* (8,9) y       = W_o . [y_def ; y_enh]
* (35) d(theta)/dt = r_theta * S3 * dy/d(theta)  for every parameter group,
       here optionally with sigma-modification leakage (see ``adapt``).

Parameter vector layout (``OrfblsLayout``), one flat float64 vector p:
``c`` (N1*M*m, index [s, r, i] row-major), ``sigma`` (same), ``alpha``
(N1*M, or N1*M*m with index [s, r, i] for first order), ``W_sub``
(N1*M*H, index [k, h]), ``beta`` (H), ``W_out`` (H), ``W_o`` (N1 + H; first
the N1 defuzzification weights, then the H enhancement weights).

Choices made where the paper is silent or ambiguous
---------------------------------------------------
* Rules per subsystem: the paper allows M_s to differ per subsystem; we use
  the same M for all subsystems (keeps the layout a dense [s, r, i] block).
* Consequent: the paper writes z = w*alpha with alpha adapted; whether alpha is
  a scalar (zero-order TSK) or a linear function of the inputs (first-order,
  as in Feng & Chen's FBLS) is not stated -> ``consequent_order`` 0 (default)
  or 1 (f = sum_i alpha_i x_i, no constant term, as in FBLS).
* Activation phi: not given; tanh by default (BLS/FBLS convention), logistic
  sigmoid as option.
* Recurrence: y_prev = y_out(t-1) is treated as an *input*; the gradients are
  static (not back-propagated through time), which is what (35) uses.
* Normalisation (4): computed as w_r = exp(-(d_r - d_min)) / sum_q
  exp(-(d_q - d_min)) with d_r = sum_i ((x_i - c_ri)/sigma_ri)^2.  This is
  *algebraically identical* to (4) (the common factor exp(-d_min) cancels; no
  approximation, no temperature, not a log-sum-exp surrogate), but the
  denominator is >= 1, so it never divides by zero and it stays exact in the
  regime where every literal tau_r underflows to 0 (input far from all rule
  centres, small sigma), where the literal formula would give 0/0.  Only if
  every d_r is +inf (non-finite or overflowing inputs) do we fall back to
  uniform weights 1/M; gradients are then meaningless and such inputs must
  not be fed to ``orfbls_step``.  NaN inputs propagate NaN.
* sigma floor: after every adaptation step every sigma is clamped to
  >= sigma_min (the paper has no projection; sigma -> 0 would blow up (3)).
* Leakage: optional sigma-modification, p_dot = r (S3 dy/dp - leakage p);
  leakage = 0 reproduces (35) exactly.  Note it is applied to every group
  including c and sigma (sigma is then held up by the floor).
* Learning rates: the paper gives 0.05 for r_Wo, r_Wenh, r_Wout, r_alpha,
  r_beta, r_c and lists no r_sigma, r_Wsub (its (35) also names a
  "W^(enh)" that does not exist in the structure (3)-(9); we read it as the
  enhancement part of W_o).  We default every rate, including sigma and W_sub,
  to 0.05.
* Initialisation (the paper gives none): rule centres evenly spread
  (linspace) over [-spread, +spread] per input, each subsystem's centres
  shifted per input by U(-spread/M, +spread/M) so the N1 subsystems differ;
  sigma = init_sigma; alpha = 0; W_sub, beta, W_out ~ U(-s, s) with
  s = init_weight_scale; W_o = 0.  Hence the output starts at exactly 0 ("no
  knowledge").  With W_o = 0 and alpha = 0, every gradient except dy/dW_o is
  zero at t = 0, and dy/dW_o,def = y_def = 0 too, so only the enhancement
  part of W_o moves in the first step; the other groups join once W_o != 0.
  This is normal for a gradient-adapted network with zero output layer.
  Option (ours): ``init_output_weight`` w0 > 0 sets every W_o entry to w0 and
  ``init_alpha_scale`` a > 0 draws alpha ~ U(-a, a) (after the draws above, so the defaults
  0, 0 keep today's parameters bit for bit). Then every group has a gradient from the first
  step (alpha through W_o,def; c and sigma through alpha; beta, W_out and W_sub through
  W_o,enh; W_out once y(t-1) != 0, i.e. from the second step), at the price of a small
  non-zero initial output.
* Input scaling: ``OrfblsConfig.input_scale`` is only stored here; the
  controller divides its inputs by it before calling these functions (none of
  the functions in this module scale inputs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Mapping, Optional, Union

import numba
import numpy as np

from iasbrr_common.params import setting
from iasbrr_common.validate import at_most, count

__all__ = [
    "ACTIVATIONS",
    "LearningRates",
    "OrfblsConfig",
    "OrfblsLayout",
    "rates_vector",
    "init_params",
    "orfbls_output_ws",
    "orfbls_output_and_grad",
    "adapt",
    "orfbls_step",
]

#: activation name -> code used in ``dims[5]``
ACTIVATIONS = {"tanh": 0, "sigmoid": 1}
# LLVM fast-math for the ORFBLs kernels (about 15 % of a team step): reassociation, contraction
# and reciprocals, but NaN and infinity keep their meaning (no "nnan"/"ninf"), so the guards
# below still work. The same compiled kernels serve the reference run and the nodes.
FAST = {"reassoc", "contract", "arcp", "nsz"}

# dims array positions
_D_M, _D_N1, _D_R, _D_H, _D_ORDER, _D_ACT = 0, 1, 2, 3, 4, 5


# ---------------------------------------------------------------------------
# Layout
# ---------------------------------------------------------------------------
@dataclass(frozen=True)
class OrfblsLayout:
    """Offsets of the parameter groups inside the flat vector p."""

    n_inputs: int
    n_subsystems: int
    n_rules: int
    n_enhancement: int
    consequent_order: int = 0

    # sizes -------------------------------------------------------------
    @property
    def n_rule_total(self) -> int:
        """N1*M, the length of Z."""
        return self.n_subsystems * self.n_rules

    @property
    def n_c(self) -> int:
        return self.n_rule_total * self.n_inputs

    @property
    def n_alpha(self) -> int:
        return self.n_rule_total * (self.n_inputs if self.consequent_order == 1 else 1)

    @property
    def n_W_sub(self) -> int:
        return self.n_rule_total * self.n_enhancement

    # slices ------------------------------------------------------------
    @property
    def c(self) -> slice:
        return slice(0, self.n_c)

    @property
    def sigma(self) -> slice:
        return slice(self.n_c, 2 * self.n_c)

    @property
    def alpha(self) -> slice:
        a = 2 * self.n_c
        return slice(a, a + self.n_alpha)

    @property
    def W_sub(self) -> slice:
        a = self.alpha.stop
        return slice(a, a + self.n_W_sub)

    @property
    def beta(self) -> slice:
        a = self.W_sub.stop
        return slice(a, a + self.n_enhancement)

    @property
    def W_out(self) -> slice:
        a = self.beta.stop
        return slice(a, a + self.n_enhancement)

    @property
    def W_o(self) -> slice:
        a = self.W_out.stop
        return slice(a, a + self.n_subsystems + self.n_enhancement)

    @property
    def W_o_def(self) -> slice:
        a = self.W_o.start
        return slice(a, a + self.n_subsystems)

    @property
    def W_o_enh(self) -> slice:
        a = self.W_o.start + self.n_subsystems
        return slice(a, a + self.n_enhancement)

    @property
    def size(self) -> int:
        return self.W_o.stop

    @property
    def slices(self) -> dict:
        """Map name -> slice of the seven parameter groups, in storage order."""
        return {
            "c": self.c,
            "sigma": self.sigma,
            "alpha": self.alpha,
            "W_sub": self.W_sub,
            "beta": self.beta,
            "W_out": self.W_out,
            "W_o": self.W_o,
        }

    def dims(self, activation: Union[str, int] = "tanh") -> np.ndarray:
        """Return the int64 array [m, N1, M, H, consequent_order, activation_code]."""
        if isinstance(activation, str):
            if activation not in ACTIVATIONS:
                raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, "
                                 f"got {activation!r}")
            code = ACTIVATIONS[activation]
        else:
            code = int(activation)
            if code not in ACTIVATIONS.values():
                raise ValueError(f"activation code must be 0 or 1, got {activation!r}")
        return np.array(
            [self.n_inputs, self.n_subsystems, self.n_rules, self.n_enhancement,
             self.consequent_order, code],
            dtype=np.int64,
        )


# ---------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------
RATE_UNIT = "[p]^2 s^2/rad^2, [p] the unit of the group's parameters"   # of every rate


def leakage_setting():
    """Return the ``leakage`` field of every estimator config (ORFBLs and BLS alike)."""
    return setting("sigma-modification l in p' = r (S3 dxi/dp - l p); 0: eq. (35) exactly",
                   "rad^2/(s^3 [p]^2)", 0.0)


def input_scale_setting():
    """Return the ``input_scale`` field of every estimator config."""
    return setting("divisors of the inputs [e1, e2, e3, e4]", "rad, rad/s, m, m/s", None)


def adapt_limit_setting():
    """Return the ``adapt_limit`` field of every estimator config."""
    return setting("bound L of the adaptation signal: the learner adapts with clip(S3, -L, L); "
                   "0: unbounded, eq. (35)", "rad/s", 0.0)


@dataclass(frozen=True)
class LearningRates:
    """
    Learning rates r of (35), one per parameter group.

    The paper gives 0.05 for r_Wo, r_Wenh, r_Wout, r_alpha, r_beta, r_c and
    omits r_sigma and r_Wsub; we default all of them to 0.05.
    """

    W_o: float = setting("learning rate r of W_o in eq. (35)", RATE_UNIT, 0.05)
    W_sub: float = setting("learning rate r of W_sub in eq. (35)", RATE_UNIT, 0.05)
    W_out: float = setting("learning rate r of W_out in eq. (35)", RATE_UNIT, 0.05)
    beta: float = setting("learning rate r of beta in eq. (35)", RATE_UNIT, 0.05)
    alpha: float = setting("learning rate r of alpha in eq. (35)", RATE_UNIT, 0.05)
    c: float = setting("learning rate r of c in eq. (35)", RATE_UNIT, 0.05)
    sigma: float = setting("learning rate r of sigma in eq. (35)", RATE_UNIT, 0.05)


_RATE_NAMES = tuple(f.name for f in fields(LearningRates))


def is_int(v) -> bool:
    """Tell whether ``v`` is an integer, not a bool (YAML's ``true`` is no count)."""
    return isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_))


def is_real(v) -> bool:
    """Tell whether ``v`` is a real number, not a bool (YAML's ``true`` is no gain)."""
    return (isinstance(v, (int, float, np.integer, np.floating))
            and not isinstance(v, (bool, np.bool_)))


@dataclass(frozen=True)
class OrfblsConfig:
    """
    Configuration of one ORFBLs instance (paper defaults where given).

    Paper: 4 inputs, 5 fuzzy subsystems, 5 enhancement nodes, 1 output, all
    rates 0.05.  Rules per subsystem (3), activation, consequent order,
    sigma floor, leakage and initialisation are our choices (module doc).

    ``learning_rates`` may be a ``LearningRates`` or a mapping with (a subset
    of) its field names; it is normalised to ``LearningRates``.
    ``input_scale`` (default all 1.0) is only stored: the controller divides
    its inputs by it before calling the ORFBLs.
    """

    n_inputs: int = setting("inputs of the network (e1..e4)", "-", 4, limit="learner_dim")
    n_subsystems: int = setting("fuzzy subsystems N1", "-", 5, limit="learner_dim")
    n_rules: int = setting("rules per subsystem", "-", 3, limit="learner_dim")
    n_enhancement: int = setting("enhancement nodes", "-", 5, limit="learner_dim")
    consequent_order: int = setting("TSK consequent order (0: constant, 1: linear)", "-", 0)
    activation: str = setting("activation of the enhancement nodes (tanh or sigmoid)", "", "tanh")
    learning_rates: Union[LearningRates, Mapping[str, float]] = field(
        default_factory=LearningRates)
    sigma_min: float = setting("floor of the Gaussian widths sigma", "scaled input units, -", 0.05)
    leakage: float = leakage_setting()
    input_scale: Optional[tuple] = input_scale_setting()
    init_center_spread: float = setting(
        "initial centres c ~ U(-s, s)", "scaled input units, -", 1.0)
    init_sigma: float = setting("initial widths sigma", "scaled input units, -", 1.0)
    init_weight_scale: float = setting(
        "initial W_sub, beta, W_out ~ U(-s, s)",
        "the weights' units; the output xi_hat is in rad/s^2", 0.1)
    init_output_weight: float = setting(
        "initial value w0 of every W_o entry (0: the paper's zero start)", "rad/s^2", 0.0)
    init_alpha_scale: float = setting(
        "initial recurrent weights alpha ~ U(-a, a) (0: zero)", "-", 0.0)
    adapt_limit: float = adapt_limit_setting()

    def __post_init__(self):
        for name in ("n_inputs", "n_subsystems", "n_rules", "n_enhancement"):
            count(getattr(self, name), name, "learner_dim")
        if not is_int(self.consequent_order) or self.consequent_order not in (0, 1):
            raise ValueError(f"consequent_order must be 0 or 1, got {self.consequent_order!r}")
        at_most(self.layout().size, "n_subsystems", "learner_params",
                f"{self.layout().size} weights")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.activation!r}")

        # learning rates
        lr = self.learning_rates
        if isinstance(lr, Mapping):
            unknown = set(lr) - set(_RATE_NAMES)
            if unknown:
                raise ValueError(f"learning_rates has unknown keys {sorted(unknown)}; "
                                 f"allowed {_RATE_NAMES}")
            lr = LearningRates(**dict(lr))
        elif not isinstance(lr, LearningRates):
            raise ValueError(f"learning_rates must be LearningRates or a mapping, "
                             f"got {type(lr).__name__}")
        for name in _RATE_NAMES:
            v = getattr(lr, name)
            if not is_real(v) or not math.isfinite(v) or v < 0:
                raise ValueError(f"learning_rates.{name} must be a finite number >= 0, got {v!r}")
        object.__setattr__(self, "learning_rates", lr)

        for name, positive in (("sigma_min", True), ("leakage", False),
                               ("init_center_spread", False), ("init_sigma", True),
                               ("init_weight_scale", False), ("init_output_weight", False),
                               ("init_alpha_scale", False), ("adapt_limit", False)):
            v = getattr(self, name)
            if not is_real(v) or not math.isfinite(v) or (v <= 0 if positive else v < 0):
                rel = "> 0" if positive else ">= 0"
                raise ValueError(f"{name} must be a finite number {rel}, got {v!r}")
        if self.init_sigma < self.sigma_min:
            raise ValueError(f"init_sigma ({self.init_sigma}) must be >= sigma_min "
                             f"({self.sigma_min})")

        scale = self.input_scale
        if scale is None:
            scale = (1.0,) * self.n_inputs
        try:
            scale = tuple(float(s) for s in scale)
        except (TypeError, ValueError):
            raise ValueError(f"input_scale must be a sequence of {self.n_inputs} floats, "
                             f"got {self.input_scale!r}")
        if len(scale) != self.n_inputs:
            raise ValueError(f"input_scale must have n_inputs={self.n_inputs} entries, "
                             f"got {len(scale)}")
        if not all(math.isfinite(s) and s > 0 for s in scale):
            raise ValueError(f"input_scale entries must be finite and > 0, got {scale!r}")
        object.__setattr__(self, "input_scale", scale)

    def layout(self) -> OrfblsLayout:
        return OrfblsLayout(self.n_inputs, self.n_subsystems, self.n_rules,
                            self.n_enhancement, self.consequent_order)

    def dims(self) -> np.ndarray:
        return self.layout().dims(self.activation)


def rates_vector(config: OrfblsConfig) -> np.ndarray:
    """Per-parameter learning-rate vector aligned with p."""
    lay = config.layout()
    r = np.empty(lay.size, dtype=np.float64)
    for name, sl in lay.slices.items():
        r[sl] = getattr(config.learning_rates, name)
    return r


def init_params(config: OrfblsConfig, rng: np.random.Generator) -> np.ndarray:
    """
    Draw the initial parameter vector (deterministic given the generator state).

    Draw order: centre shifts (N1, m), W_sub, beta, W_out.  See the module
    docstring for why alpha = W_o = 0.
    """
    lay = config.layout()
    m, n1, nr, h = config.n_inputs, config.n_subsystems, config.n_rules, config.n_enhancement
    spread = float(config.init_center_spread)
    ws = float(config.init_weight_scale)
    p = np.zeros(lay.size, dtype=np.float64)

    base = np.linspace(-spread, spread, nr) if nr > 1 else np.zeros(1)
    shift = rng.uniform(-spread / nr, spread / nr, size=(n1, m))
    c = base[None, :, None] + shift[:, None, :]          # (N1, M, m)
    p[lay.c] = c.reshape(-1)
    p[lay.sigma] = config.init_sigma
    p[lay.alpha] = 0.0
    p[lay.W_sub] = rng.uniform(-ws, ws, size=lay.n_W_sub)
    p[lay.beta] = rng.uniform(-ws, ws, size=h)
    p[lay.W_out] = rng.uniform(-ws, ws, size=h)
    p[lay.W_o] = config.init_output_weight
    if config.init_alpha_scale > 0.0:
        a = float(config.init_alpha_scale)
        p[lay.alpha] = rng.uniform(-a, a, size=lay.n_alpha)
    return p


# ---------------------------------------------------------------------------
# numba kernels
# ---------------------------------------------------------------------------
@numba.njit(cache=True, fastmath=FAST)
def _offsets(dims):
    """(off_c, off_sigma, off_alpha, off_W_sub, off_beta, off_W_out, off_W_o, size)."""
    m = dims[0]
    n1 = dims[1]
    nr = dims[2]
    h = dims[3]
    nk = n1 * nr
    n_c = nk * m
    off_c = 0
    off_sigma = n_c
    off_alpha = 2 * n_c
    n_alpha = nk * m if dims[4] == 1 else nk
    off_wsub = off_alpha + n_alpha
    off_beta = off_wsub + nk * h
    off_wout = off_beta + h
    off_wo = off_wout + h
    size = off_wo + n1 + h
    return off_c, off_sigma, off_alpha, off_wsub, off_beta, off_wout, off_wo, size


@numba.njit(cache=True, fastmath=FAST)
def _consequent(p, x, k, m, order, off_alpha):
    if order == 1:
        f = 0.0
        base = off_alpha + k * m
        for i in range(m):
            f += p[base + i] * x[i]
        return f
    return p[off_alpha + k]


@numba.njit(cache=True, fastmath=FAST)
def orfbls_output_ws(p, x, y_prev, dims, ws):
    """
    Run the forward pass of eqs. (3)-(9), allocation-free; ``ws`` is a work array of len(p).

    On return ws holds (and ``orfbls_output_and_grad`` relies on this):
      ws[W_o slice]          = [y_def ; y_enh]      (= dy/dW_o)
      ws[alpha + k*stride]   = normalised weight w_k, stride = m (order 1) or 1
    Other entries are scratch.  Returns y.
    """
    m = dims[0]
    n1 = dims[1]
    nr = dims[2]
    nh = dims[3]
    order = dims[4]
    act = dims[5]
    off_c, off_sigma, off_alpha, off_wsub, off_beta, off_wout, off_wo, size = _offsets(dims)
    astride = m if order == 1 else 1
    off_enh = off_wo + n1

    for hh in range(nh):                    # eq. (7): beta + W_out y(t-1), Z W_sub added below
        ws[off_enh + hh] = p[off_beta + hh] + p[off_wout + hh] * y_prev

    for s in range(n1):
        # pass 1: d_r = -log tau_r, and its minimum; eq. (3): mu = exp(-u^2)
        dmin = np.inf
        for r in range(nr):
            k = s * nr + r
            d = 0.0
            base = k * m
            for i in range(m):
                u = (x[i] - p[off_c + base + i]) / p[off_sigma + base + i]
                d += u * u
            ws[off_alpha + k * astride] = d
            if d < dmin:
                dmin = d
        # pass 2: shifted firing strengths tau_r * exp(d_min); sum >= 1; eq. (4)
        if dmin < np.inf:
            tsum = 0.0
            for r in range(nr):
                j = off_alpha + (s * nr + r) * astride
                t = math.exp(dmin - ws[j])
                ws[j] = t
                tsum += t
            inv = 1.0 / tsum
            for r in range(nr):
                j = off_alpha + (s * nr + r) * astride
                ws[j] = ws[j] * inv
        else:
            # every d_r is +inf (or NaN): literal (4) is 0/0 -> uniform weights
            for r in range(nr):
                j = off_alpha + (s * nr + r) * astride
                if ws[j] != ws[j]:
                    ws[j] = np.nan
                else:
                    ws[j] = 1.0 / nr
        # pass 3: z, y_def (eq. (5)), enhancement pre-activation
        ydef = 0.0
        for r in range(nr):
            k = s * nr + r
            z = ws[off_alpha + k * astride] * _consequent(p, x, k, m, order, off_alpha)
            ydef += z
            wrow = off_wsub + k * nh
            for hh in range(nh):
                ws[off_enh + hh] += z * p[wrow + hh]
        ws[off_wo + s] = ydef

    for hh in range(nh):                    # eq. (6)
        v = ws[off_enh + hh]
        if act == 0:
            ws[off_enh + hh] = math.tanh(v)
        else:
            if v >= 0.0:
                ws[off_enh + hh] = 1.0 / (1.0 + math.exp(-v))
            else:
                e = math.exp(v)
                ws[off_enh + hh] = e / (1.0 + e)

    y = 0.0
    for j in range(n1 + nh):                # eqs. (8)-(9)
        y += p[off_wo + j] * ws[off_wo + j]
    return y


@numba.njit(cache=True, fastmath=FAST)
def orfbls_output_and_grad(p, x, y_prev, dims, grad):
    """
    Run the forward pass and write the analytic dy/dp into ``grad`` (len(p)).

    y_prev = y_out(t-1) is treated as an external input: the gradient is the
    static one used by the paper's (35), not back-propagated through time.
    Returns y.
    """
    m = dims[0]
    n1 = dims[1]
    nr = dims[2]
    nh = dims[3]
    order = dims[4]
    act = dims[5]
    off_c, off_sigma, off_alpha, off_wsub, off_beta, off_wout, off_wo, size = _offsets(dims)
    astride = m if order == 1 else 1
    off_enh = off_wo + n1

    y = orfbls_output_ws(p, x, y_prev, dims, grad)
    # grad[W_o] already = [y_def; y_enh]; grad[alpha + k*astride] = w_k.

    # enhancement: g_h = W_o,enh,h * phi'(x_enh,h)  (= dy/dbeta_h)
    for hh in range(nh):
        ye = grad[off_enh + hh]
        if act == 0:
            dphi = 1.0 - ye * ye
        else:
            dphi = ye * (1.0 - ye)
        g = p[off_enh + hh] * dphi
        grad[off_beta + hh] = g
        grad[off_wout + hh] = g * y_prev

    for s in range(n1):
        wod = p[off_wo + s]
        acc = 0.0   # sum_r dz_r f_r w_r
        for r in range(nr):
            k = s * nr + r
            w = grad[off_alpha + k * astride]
            f = _consequent(p, x, k, m, order, off_alpha)
            z = w * f
            wrow = off_wsub + k * nh
            dz = wod
            for hh in range(nh):
                g = grad[off_beta + hh]
                dz += p[wrow + hh] * g
                grad[wrow + hh] = z * g
            acc += dz * f * w
            # scratch: keep dz_k and w_k in the first c / sigma slot of rule k
            grad[off_c + k * m] = dz
            grad[off_sigma + k * m] = w
            if order == 1:
                base = off_alpha + k * m
                for i in range(m):
                    grad[base + i] = dz * w * x[i]
            else:
                grad[off_alpha + k] = dz * w
        for q in range(nr):
            k = s * nr + q
            base = k * m
            dz = grad[off_c + base]
            w = grad[off_sigma + base]
            f = _consequent(p, x, k, m, order, off_alpha)
            # (dy/dtau_q) * tau_q = w_q (dz_q f_q - sum_r dz_r f_r w_r)
            e = w * (dz * f - acc)
            for i in range(m):
                inv = 1.0 / p[off_sigma + base + i]
                diff = x[i] - p[off_c + base + i]
                t = 2.0 * e * diff * inv * inv
                grad[off_c + base + i] = t
                grad[off_sigma + base + i] = t * diff * inv
    return y


@numba.njit(cache=True, fastmath=FAST)
def adapt(p, grad, s, rule, dt):
    """
    Advance the parameters ``p`` in place by the gradient law of eq. (35).

    Explicit Euler with the optional sigma-modification of ``rule`` (`bundles.Adaptation`):
    ``p += dt r (s dy/dp - l p)``, ``grad`` = dy/dp. The one implementation of eq. (35): every
    estimator (ORFBLs, BLS, ORBLS) adapts with it. Sign convention: the controller applies
    u_xi = -Gamma^{-1} xi_hat, so dS3/dt = ... + (xi - xi_hat); with theta_dot = +r S3
    d(xi_hat)/d(theta) a positive S3 (xi > xi_hat) increases xi_hat, i.e. xi_hat moves toward xi.
    """
    rates = rule.rates
    leakage = rule.leakage
    for j in range(p.shape[0]):
        p[j] += dt * rates[j] * (s * grad[j] - leakage * p[j])      # eq. (35)


@numba.njit(cache=True, fastmath=FAST)
def orfbls_step(p, x, y_prev, s3, dt, rule, dims, grad):
    """
    Run one control step: the output with its gradient, then the adaptation of ``p``.

    Returns y computed BEFORE the adaptation (the value the controller uses this step);
    ``grad`` (len(p)) holds dy/dp at the pre-update p on return. After `adapt`, every width
    sigma is floored at ``rule.sigma_min``.
    """
    y = orfbls_output_and_grad(p, x, y_prev, dims, grad)
    adapt(p, grad, s3, rule, dt)
    offsets = _offsets(dims)
    sigma_min = rule.sigma_min
    for j in range(offsets[1], offsets[2]):         # the sigma group
        if p[j] < sigma_min:
            p[j] = sigma_min
    return y
