"""External disturbances of Eqs. 65-66 as sums of sinusoids, evaluated at a time."""

from __future__ import annotations

import numpy as np
from numba import njit

from .config import DisturbanceConfig, Vector3Disturbance

#: Channel order of a disturbance vector: position x, y, z then attitude phi, theta, psi.
CHANNELS = ("x", "y", "z", "phi", "theta", "psi")


class SinusoidalDisturbance:
    """``d_j(t) = offset_j + sum_k a_jk sin(w_jk t + p_jk)`` for the six channels.

    Position channels are in the paper's z-up world frame; attitude channels
    act on the Euler-angle dynamics of Eq. 7. The units are stated by the
    config (``position_units``, ``attitude_units``); the plant applies them.
    """

    def __init__(self, config: DisturbanceConfig) -> None:
        self.config = config
        axes = [*_axes(config.position), *_axes(config.attitude)]
        n_terms = max([len(a.terms) for a in axes] + [1])
        self.offset = np.array([a.offset for a in axes], dtype=float)
        self.terms = np.zeros((6, n_terms, 3))
        for j, axis in enumerate(axes):
            for k, term in enumerate(axis.terms):
                self.terms[j, k] = term
        if not config.enabled:
            self.offset[:] = 0.0
            self.terms[:] = 0.0

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Disturbance at time(s) ``t`` (s): shape (6,) or (len(t), 6)."""
        times = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((times.size, 6))
        evaluate(self.offset, self.terms, times.ravel(), out)
        return out[0] if np.ndim(t) == 0 else out.reshape((*np.shape(t), 6))


@njit(cache=True)
def evaluate(offset, terms, times, out):
    """``out[i, j] = offset[j] + sum_k a sin(w times[i] + p)`` with ``terms[j, k] = (a, w, p)``."""
    for i in range(times.shape[0]):
        for j in range(offset.shape[0]):
            acc = offset[j]
            for k in range(terms.shape[1]):
                acc += terms[j, k, 0] * np.sin(terms[j, k, 1] * times[i] + terms[j, k, 2])
            out[i, j] = acc


def _axes(v: Vector3Disturbance):
    return (v.x, v.y, v.z)
