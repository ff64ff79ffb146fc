"""Reference trajectories in the paper's z-up world frame (m, rad)."""

from __future__ import annotations

import math

import numpy as np


def helix(t: float | np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 66's helix and Eq. 65's constant yaw: ``(x, y, z, psi)`` and its time derivative.

    ``x = 0.5 cos(pi t / 10)``, ``y = 0.5 sin(pi t / 10)``, ``z = 0.8 + t / 20``;
    one turn takes 20 s.
    """
    t = np.asarray(t, dtype=float)
    w = math.pi / 10.0
    ref = np.stack(
        [0.5 * np.cos(w * t), 0.5 * np.sin(w * t), 0.8 + t / 20.0, np.full_like(t, yaw)], -1
    )
    rate = np.stack(
        [-0.5 * w * np.sin(w * t), 0.5 * w * np.cos(w * t), np.full_like(t, 0.05), 0.0 * t], -1
    )
    return ref, rate
