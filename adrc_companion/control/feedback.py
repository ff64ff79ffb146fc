"""The feedback laws a cascade can use, selected by a code (one compiled dispatch)."""

from __future__ import annotations

import numpy as np
from numba import njit

from .pd import pd_update
from .smc import super_twisting_update

LAW_SUPER_TWISTING, LAW_PD = 0, 1
N_LAW_PARAMS = 7


@njit(cache=True, forceinline=True, error_model="numpy")
def law_update(
    kind: int,
    p: np.ndarray,
    eta: float,
    e: float,
    de: float,
    acc_ref: float,
    d_hat: float,
    dt: float,
) -> tuple[float, float, float]:
    """Commanded acceleration, the law's sliding/feedback variable and its new integrator."""
    if kind == LAW_SUPER_TWISTING:
        return super_twisting_update(p, eta, e, de, acc_ref, d_hat, dt)
    return pd_update(p, eta, e, de, acc_ref, d_hat, dt)
