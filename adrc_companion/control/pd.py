"""PD feedback with disturbance compensation: the law of the paper's ADRC baseline (Table 3)."""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, forceinline=True, error_model="numpy")
def pd_update(
    p: np.ndarray,
    eta: float,
    e: float,
    de: float,
    acc_ref: float,
    d_hat: float,
    dt: float,
) -> tuple[float, float, float]:
    """``a = f x_d'' + kp e + kd e' - d_hat`` with ``p = [kp, kd, f]``; returns
    (a, kp e + kd e', eta) (no integrator: ``eta`` passes through).

    Classic ADRC (Han) feeds back only the TD's ``x1, x2``: ``f = 0``; the
    acceleration of a bang-bang TD (Eq. 60) switches by ``±R`` every step.
    """
    s = p[0] * e + p[1] * de
    return p[2] * acc_ref + s - d_hat, s, eta
