"""A convenience wrapper of one ORFBLs instance, for the tests only (not a test module).

Not part of `iasbrr_control.orfbls`: the controllers call the kernels on the
bundles of `iasbrr_control.learners`; the tests of the network itself are easier to read with one
object holding ``p``, ``y_prev`` and a gradient buffer. No math here.
"""

import numpy as np

from iasbrr_control.bundles import Adaptation
from iasbrr_control.orfbls import (OrfblsConfig, init_params, orfbls_output_ws, orfbls_step,
                                   rates_vector)


def orfbls_output(p, x, y_prev, dims):
    """The forward pass y = ORFBLs(x, y_prev) (eqs. 3-9) with a fresh work array."""
    return orfbls_output_ws(p, x, y_prev, dims, np.empty(p.shape[0]))


def adaptation(cfg: OrfblsConfig, rates=None, leakage=None, sigma_min=None) -> Adaptation:
    """The `Adaptation` of ``cfg``, each field overridable."""
    return Adaptation(rates_vector(cfg) if rates is None else np.asarray(rates, float),
                      float(cfg.leakage if leakage is None else leakage),
                      float(cfg.sigma_min if sigma_min is None else sigma_min))


class Orfbls:
    """One ORFBLs instance holding p, y_prev and a gradient buffer.

    Inputs are used as given (apply ``config.input_scale`` before calling). ``output`` is a pure
    query; ``step`` returns the pre-adaptation output, adapts p and stores the output as the next
    y_prev.
    """

    def __init__(self, config: OrfblsConfig, rng: np.random.Generator):
        self.config = config
        self.layout = config.layout()
        self.dims = config.dims()
        self.rule = adaptation(config)
        self._p0 = init_params(config, rng)
        self.p = self._p0.copy()
        self.grad = np.zeros(self.layout.size)
        self.y_prev = 0.0

    def _x(self, x) -> np.ndarray:
        xa = np.ascontiguousarray(x, dtype=np.float64).reshape(-1)
        if xa.shape[0] != self.config.n_inputs:
            raise ValueError(f"expected {self.config.n_inputs} inputs, got {xa.shape[0]}")
        return xa

    def output(self, x) -> float:
        return float(orfbls_output(self.p, self._x(x), float(self.y_prev), self.dims))

    def step(self, x, s3: float, dt: float) -> float:
        y = orfbls_step(self.p, self._x(x), float(self.y_prev), float(s3), float(dt), self.rule,
                        self.dims, self.grad)
        self.y_prev = float(y)
        return float(y)

    def reset(self) -> None:
        """Back to the initial parameters, y_prev = 0, zero gradient."""
        self.p[:] = self._p0
        self.grad[:] = 0.0
        self.y_prev = 0.0
