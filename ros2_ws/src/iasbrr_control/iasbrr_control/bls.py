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
Broad learning system (BLS) and its output-recurrent form (ORBLS), adapted online.

The estimators of the two baseline controllers (``bls_bsmc``, ``orbls_bsmc``; the paper's
BLS-BSMFC [18] and ORBLS-BSMFC [16], whose equations it does not give). Structure after Chen &
Liu (2018), made online and adaptive the way the seed paper adapts its ORFBLs (eq. 35):

* mapped feature nodes, N1 groups of M nodes: ``Z_k = tanh(sum_i W_f[k, i] x_i + b_f[k])``;
* enhancement nodes: ``x_enh,h = sum_k Z_k W_sub[k, h] + beta_h + W_out,h y(t-1)``,
  ``H_h = phi(x_enh,h)`` (tanh or logistic); the ``W_out y(t-1)`` term is the output recurrence
  of ORBLS and is absent (``W_out = 0``, never adapted) in plain BLS;
* output: ``y = W_o . [Z ; H]`` (every feature node reaches the output, as in BLS, where the
  ORFBLs sends only one defuzzified value per subsystem).

Every weight follows ``p' = r (s dy/dp - leakage p)``, ``s`` being the sliding variable of the
controller: `orfbls.adapt`, the same implementation of eq. (35) as the ORFBLs's (the Lyapunov
derivation is in docs/design.md, "Baselines").
Batch BLS learns its output weights by a ridge pseudo-inverse over a data set; a controller has
no data set, so the gradient law replaces it. Feature weights start random (as BLS's random
feature windows) and are adapted too, at the same rate as the ORFBLs's membership parameters.

Same sizes as the ORFBLs by default (5 groups of 3 nodes, 5 enhancement nodes), same learning
rate 0.05, same zero output layer at start, so the estimate starts at exactly 0.

Flat parameter vector p: ``W_f`` (K*m, index [k, i]), ``b_f`` (K), ``W_sub`` (K*H, [k, h]),
``beta`` (H), ``W_out`` (H), ``W_o`` (K + H), with K = N1*M. ``dims`` = [m, N1, M, H,
recurrent, activation code].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Mapping, Optional, Union

import numba
import numpy as np

from iasbrr_common.params import setting
from iasbrr_common.validate import at_most, count

from .orfbls import (ACTIVATIONS, FAST, RATE_UNIT, adapt, adapt_limit_setting,
                     input_scale_setting, is_real, leakage_setting)

__all__ = ["BlsRates", "BlsConfig", "bls_layout", "bls_dims", "bls_rates_vector",
           "bls_init_params", "bls_output_and_grad", "bls_step"]


@dataclass(frozen=True)
class BlsRates:
    """
    Learning rates per weight group.

    0.05 each: the paper's ORFBLs rate; ``W_f``/``b_f`` play the role of the ORFBLs's
    ``c``/``sigma``.
    """

    W_o: float = setting("learning rate of W_o", RATE_UNIT, 0.05)
    W_sub: float = setting("learning rate of W_sub", RATE_UNIT, 0.05)
    W_out: float = setting("learning rate of W_out", RATE_UNIT, 0.05)
    beta: float = setting("learning rate of beta", RATE_UNIT, 0.05)
    W_f: float = setting("learning rate of W_f", RATE_UNIT, 0.05)
    b_f: float = setting("learning rate of b_f", RATE_UNIT, 0.05)


_RATE_NAMES = tuple(f.name for f in fields(BlsRates))


@dataclass(frozen=True)
class BlsConfig:
    """One BLS/ORBLS instance. ``recurrent`` is set by the controller (ORBLS or BLS), not here."""

    n_inputs: int = setting("inputs of the network (e1..e4)", "-", 4, limit="learner_dim")
    n_groups: int = setting("feature-node groups", "-", 5, limit="learner_dim")
    n_nodes: int = setting("feature nodes per group", "-", 3, limit="learner_dim")
    n_enhancement: int = setting("enhancement nodes", "-", 5, limit="learner_dim")
    activation: str = setting("activation of the enhancement nodes (tanh or sigmoid)", "", "tanh")
    learning_rates: Union[BlsRates, Mapping[str, float]] = field(default_factory=BlsRates)
    leakage: float = leakage_setting()
    input_scale: Optional[tuple] = input_scale_setting()
    init_feature_scale: float = setting(
        "random feature windows W_f, b_f ~ U(-s, s)", "scaled input units, -", 1.0)
    init_weight_scale: float = setting(
        "initial W_sub, beta, W_out ~ U(-s, s)",
        "the weights' units; the output xi_hat is in rad/s^2", 0.1)
    adapt_limit: float = adapt_limit_setting()

    def __post_init__(self) -> None:
        for name in ("n_inputs", "n_groups", "n_nodes", "n_enhancement"):
            count(getattr(self, name), name, "learner_dim")
        size = bls_layout(self)["W_o"].stop
        at_most(size, "n_groups", "learner_params", f"{size} weights")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation must be one of {sorted(ACTIVATIONS)}, "
                             f"got {self.activation!r}")
        lr = self.learning_rates
        if isinstance(lr, Mapping):
            unknown = set(lr) - set(_RATE_NAMES)
            if unknown:
                raise ValueError(f"learning_rates has unknown keys {sorted(unknown)}; "
                                 f"allowed {_RATE_NAMES}")
            lr = BlsRates(**dict(lr))
        elif not isinstance(lr, BlsRates):
            raise ValueError(f"learning_rates must be BlsRates or a mapping, "
                             f"got {type(lr).__name__}")
        for name in _RATE_NAMES:
            v = getattr(lr, name)
            if not is_real(v) or not math.isfinite(v) or v < 0:
                raise ValueError(f"learning_rates.{name} must be a finite number >= 0, got {v!r}")
        object.__setattr__(self, "learning_rates", lr)
        for name in ("leakage", "init_feature_scale", "init_weight_scale", "adapt_limit"):
            v = getattr(self, name)
            if not is_real(v) or not math.isfinite(v) or v < 0:
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        scale = (1.0,) * self.n_inputs if self.input_scale is None else self.input_scale
        try:
            scale = tuple(float(s) for s in scale)
        except (TypeError, ValueError):
            raise ValueError(f"input_scale must be a sequence of {self.n_inputs} floats, "
                             f"got {self.input_scale!r}") from None
        if len(scale) != self.n_inputs or not all(math.isfinite(s) and s > 0 for s in scale):
            raise ValueError(f"input_scale must be {self.n_inputs} finite numbers > 0, "
                             f"got {scale!r}")
        object.__setattr__(self, "input_scale", scale)

    @property
    def n_features(self) -> int:
        return self.n_groups * self.n_nodes


def bls_layout(cfg: BlsConfig) -> dict[str, slice]:
    """Map name -> slice of the six weight groups in p, in storage order."""
    m, K, H = cfg.n_inputs, cfg.n_features, cfg.n_enhancement
    sizes = (("W_f", K * m), ("b_f", K), ("W_sub", K * H), ("beta", H), ("W_out", H),
             ("W_o", K + H))
    out, a = {}, 0
    for name, size in sizes:
        out[name] = slice(a, a + size)
        a += size
    return out


def bls_dims(cfg: BlsConfig, recurrent: bool) -> np.ndarray:
    return np.array([cfg.n_inputs, cfg.n_groups, cfg.n_nodes, cfg.n_enhancement,
                     int(recurrent), ACTIVATIONS[cfg.activation]], dtype=np.int64)


def bls_rates_vector(cfg: BlsConfig, recurrent: bool) -> np.ndarray:
    """Per-parameter rates aligned with p; ``W_out`` has rate 0 in plain BLS."""
    lay = bls_layout(cfg)
    r = np.empty(lay["W_o"].stop)
    for name, sl in lay.items():
        r[sl] = getattr(cfg.learning_rates, name)
    if not recurrent:
        r[lay["W_out"]] = 0.0
    return r


def bls_init_params(cfg: BlsConfig, recurrent: bool, rng: np.random.Generator) -> np.ndarray:
    """
    Draw random feature windows and enhancement weights, zero output layer (output starts at 0).

    Draw order: W_f, b_f, W_sub, beta, W_out (drawn in BLS too, then zeroed: the same seed gives
    BLS and ORBLS the same features).
    """
    lay = bls_layout(cfg)
    p = np.zeros(lay["W_o"].stop)
    fs, ws = cfg.init_feature_scale, cfg.init_weight_scale
    for name, s in (("W_f", fs), ("b_f", fs), ("W_sub", ws), ("beta", ws), ("W_out", ws)):
        sl = lay[name]
        p[sl] = rng.uniform(-s, s, size=sl.stop - sl.start)
    if not recurrent:
        p[lay["W_out"]] = 0.0
    return p


@numba.njit(cache=True, fastmath=FAST)
def _offsets(dims):
    m, K, h = dims[0], dims[1] * dims[2], dims[3]
    off_wf = 0
    off_bf = K * m
    off_wsub = off_bf + K
    off_beta = off_wsub + K * h
    off_wout = off_beta + h
    off_wo = off_wout + h
    return off_wf, off_bf, off_wsub, off_beta, off_wout, off_wo, off_wo + K + h


@numba.njit(cache=True, fastmath=FAST)
def bls_output_and_grad(p, x, y_prev, dims, grad):
    """
    Run the forward pass and write the analytic dy/dp into ``grad`` (len(p)); return y.

    ``y_prev`` enters only when ``dims[4]`` (recurrent); like the ORFBLs it is an input, so the
    gradient is the static one (not back-propagated through time).
    """
    m, K, h, recurrent, act = dims[0], dims[1] * dims[2], dims[3], dims[4], dims[5]
    off_wf, off_bf, off_wsub, off_beta, off_wout, off_wo, size = _offsets(dims)
    yp = y_prev if recurrent == 1 else 0.0
    off_h = off_wo + K                      # grad[W_o] holds [Z ; H] = dy/dW_o
    for hh in range(h):
        grad[off_h + hh] = p[off_beta + hh] + p[off_wout + hh] * yp
    for k in range(K):
        a = p[off_bf + k]
        for i in range(m):
            a += p[off_wf + k * m + i] * x[i]
        z = math.tanh(a)
        grad[off_wo + k] = z
        for hh in range(h):
            grad[off_h + hh] += z * p[off_wsub + k * h + hh]
    y = 0.0
    for hh in range(h):
        v = grad[off_h + hh]
        if act == 0:
            e = math.tanh(v)
            dphi = 1.0 - e * e
        elif v >= 0.0:
            e = 1.0 / (1.0 + math.exp(-v))
            dphi = e * (1.0 - e)
        else:
            q = math.exp(v)
            e = q / (1.0 + q)
            dphi = e * (1.0 - e)
        grad[off_h + hh] = e
        g = p[off_h + hh] * dphi            # dy/dbeta_h = W_o,H,h phi'(x_enh,h)
        grad[off_beta + hh] = g
        grad[off_wout + hh] = g * yp if recurrent == 1 else 0.0
        y += p[off_h + hh] * e
    for k in range(K):
        z = grad[off_wo + k]
        y += p[off_wo + k] * z
        dz = p[off_wo + k]                  # dy/dZ_k: direct path plus through the enhancement
        for hh in range(h):
            grad[off_wsub + k * h + hh] = grad[off_beta + hh] * z
            dz += p[off_wsub + k * h + hh] * grad[off_beta + hh]
        delta = dz * (1.0 - z * z)
        grad[off_bf + k] = delta
        for i in range(m):
            grad[off_wf + k * m + i] = delta * x[i]
    return y


@numba.njit(cache=True, fastmath=FAST)
def bls_step(p, x, y_prev, s, dt, rule, dims, grad):
    """Run one control step: the output before adaptation, then `orfbls.adapt` of p in place."""
    y = bls_output_and_grad(p, x, y_prev, dims, grad)
    adapt(p, grad, s, rule, dt)
    return y
