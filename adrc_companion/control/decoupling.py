"""Nonlinear decoupling, Eqs. 13-14: virtual accelerations <-> thrust and desired roll/pitch.

``V = (V_x, V_y, V_z)`` is the acceleration the thrust must produce (m/s^2,
z-up world, gravity included in ``V_z``)::

    V = R_b^e(phi, theta, psi) [0, 0, u_T / m]                       (13)

Eq. 13 prints ``S_phi`` in ``V_y`` where ``B_1`` under Eq. 10 (and Eq. 9)
has ``C_phi``; this uses ``C_phi`` (PAPER_NOTES 4). The inverse (Eq. 14) is
written with ``atan2`` and ``sqrt`` so it cannot divide by zero, with
``V_z`` held above ``vz_min`` and the tilt bounded by ``tilt_max``.
"""

from __future__ import annotations

import math

from numba import njit

from .lane_math import atan2, select, sqrt


@njit(cache=True, error_model="numpy")
def virtual_acceleration(
    u_t: float, phi: float, theta: float, psi: float, mass: float
) -> tuple[float, float, float]:
    """Eq. 13 (with ``C_phi`` in ``V_y``): the acceleration (m/s^2) thrust ``u_t`` (N) produces."""
    a = u_t / mass
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    sp, cp = math.sin(psi), math.cos(psi)
    return (cp * st * cf + sp * sf) * a, (sp * st * cf - cp * sf) * a, ct * cf * a


@njit(cache=True, error_model="numpy")
def thrust_and_attitude(
    vx: float, vy: float, vz: float, psi: float, mass: float, vz_min: float, tilt_max: float
) -> tuple[float, float, float, bool]:
    """Eq. 14: thrust (N), desired roll and pitch (rad) for ``V``; flag set if ``V`` was limited.

    ``theta_d = atan2(C_psi V_x + S_psi V_y, V_z)`` and
    ``phi_d = atan2(S_psi V_x - C_psi V_y, sqrt((C_psi V_x + S_psi V_y)^2 + V_z^2))``,
    equal to Eq. 14's ``arctan(C_theta (S_psi V_x - C_psi V_y) / V_z)`` where that is defined.
    """
    return thrust_and_attitude_sc(
        vx, vy, vz, math.sin(psi), math.cos(psi), mass, vz_min, math.tan(tilt_max)
    )


@njit(cache=True, forceinline=True, error_model="numpy")
def thrust_and_attitude_sc(
    vx: float,
    vy: float,
    vz: float,
    sin_psi: float,
    cos_psi: float,
    mass: float,
    vz_min: float,
    tan_tilt_max: float,
) -> tuple[float, float, float, bool]:
    """``thrust_and_attitude`` given ``sin psi``, ``cos psi`` and ``tan tilt_max`` (a caller
    that has them, such as the cascade kernel, saves three transcendental calls)."""
    limited = vz < vz_min
    vz = max(vz, vz_min)
    sp, cp = sin_psi, cos_psi
    a_fwd = cp * vx + sp * vy
    a_side = sp * vx - cp * vy
    horizontal = sqrt(a_fwd * a_fwd + a_side * a_side)
    bound = vz * tan_tilt_max
    tilted = horizontal > bound
    scale = select(tilted, bound / horizontal, 1.0)
    a_fwd *= scale
    a_side *= scale
    limited = limited | tilted
    theta_d = atan2(a_fwd, vz)
    phi_d = atan2(a_side, sqrt(a_fwd * a_fwd + vz * vz))
    u_t = mass * sqrt(a_fwd * a_fwd + a_side * a_side + vz * vz)
    return u_t, phi_d, theta_d, limited
