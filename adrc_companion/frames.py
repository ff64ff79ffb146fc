"""The companion's one conversion between the paper's frames and MAVLink's.

Paper (the controller): world z-up (x north, y west, z up), body FLU
(x forward, y left, z up), Z-Y-X Euler angles ``(phi, theta, psi)`` and
their *rates* (not body rates). MAVLink / PX4 / ArduPilot: world NED, body
FRD, quaternions ``[w, x, y, z]`` rotating FRD vectors into NED, body rates
(p, q, r) in FRD.

Both flips are the rotation by pi about x, ``D = diag(1, -1, -1)``:
``v_ned = D v_world`` and ``v_frd = D v_body``. Conjugating
``R = Rz(psi) Ry(theta) Rx(phi)`` by ``D`` gives ``Rz(-psi) Ry(-theta) Rx(phi)``,
so ``roll = phi``, ``pitch = -theta``, ``yaw = -psi``. Body rates and Euler
rates are related by Eq. 2 of the paper, ``omega_b = R_omega(phi, theta) * eta_dot``.

This module is written independently of ``sitl_mock.frames`` (the vehicle's
side): the companion never imports the mock at flight time.
"""

from __future__ import annotations

import math

import numpy as np

#: The reflection-free flip between the paper's z-up frames and NED / FRD.
FLIP = np.array([1.0, -1.0, -1.0])

#: Index of each quantity in the controller's state vector (12,).
STATE_LAYOUT = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "dphi", "dtheta", "dpsi")


def flip(v: np.ndarray) -> np.ndarray:
    """World z-up <-> NED, or body FLU <-> FRD, for any 3-vector (or (..., 3) array)."""
    return np.asarray(v, dtype=float) * FLIP


def nearest_branch(angle: float, near: float) -> float:
    """``angle + 2 pi k`` (rad) closest to ``near``: a yaw made continuous with another
    (``angle`` itself, bit for bit, when it already is)."""
    return angle + math.tau * round((near - angle) / math.tau)


def quat_from_euler(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` of Z-Y-X Euler angles (rad)."""
    hr, hp, hy = 0.5 * roll, 0.5 * pitch, 0.5 * yaw
    cr, sr = math.cos(hr), math.sin(hr)
    cp, sp = math.cos(hp), math.sin(hp)
    cy, sy = math.cos(hy), math.sin(hy)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def euler_from_quat(q: np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles ``(roll, pitch, yaw)`` (rad) of a quaternion ``[w, x, y, z]``.

    The quaternion is normalised first (telemetry arrives as float32).
    """
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    if not n > 0.0:
        raise ValueError("zero quaternion")
    w, x, y, z = w / n, x / n, y / n, z / n
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def dcm_from_quat(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3), body -> world, of a unit quaternion ``[w, x, y, z]``."""
    w, x, y, z = (float(c) for c in q)
    n2 = w * w + x * x + y * y + z * z
    s = 2.0 / n2
    return np.array(
        [
            [1 - s * (y * y + z * z), s * (x * y - w * z), s * (x * z + w * y)],
            [s * (x * y + w * z), 1 - s * (x * x + z * z), s * (y * z - w * x)],
            [s * (x * z - w * y), s * (y * z + w * x), 1 - s * (x * x + y * y)],
        ]
    )


def body_rates(phi: float, theta: float, euler_rates: np.ndarray) -> np.ndarray:
    """Eq. 2: body rates (rad/s, in the frame of the angles) from Z-Y-X Euler rates."""
    dphi, dtheta, dpsi = (float(v) for v in euler_rates)
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([dphi - st * dpsi, cf * dtheta + ct * sf * dpsi, -sf * dtheta + ct * cf * dpsi])


def euler_rates(phi: float, theta: float, omega: np.ndarray) -> np.ndarray:
    """Inverse of Eq. 2 (singular at theta = +-90 deg): Euler rates from body rates."""
    p, q, r = omega
    sf, cf = math.sin(phi), math.cos(phi)
    ct = math.cos(theta)
    tt = math.tan(theta)
    return np.array([p + (sf * q + cf * r) * tt, cf * q - sf * r, (sf * q + cf * r) / ct])


def paper_euler_from_ned(roll: float, pitch: float, yaw: float) -> tuple[float, float, float]:
    """FRD-in-NED Euler angles -> the paper's ``(phi, theta, psi)``."""
    return roll, -pitch, -yaw


def ned_euler_from_paper(phi: float, theta: float, psi: float) -> tuple[float, float, float]:
    """The paper's ``(phi, theta, psi)`` -> FRD-in-NED ``(roll, pitch, yaw)``."""
    return phi, -theta, -psi


def state_from_ned(
    position_ned: np.ndarray,
    velocity_ned: np.ndarray,
    euler_ned: tuple[float, float, float],
    rates_frd: np.ndarray,
) -> np.ndarray:
    """The controller's state (12,) from NED position and velocity, FRD-in-NED Euler angles
    (rad) and FRD body rates (rad/s). On Python floats: it runs on every telemetry sample."""
    phi, theta, psi = paper_euler_from_ned(*euler_ned)
    x, y, z = position_ned
    vx, vy, vz = velocity_ned
    p, q, r = rates_frd
    eta_dot = euler_rates(phi, theta, (p, -q, -r)).tolist()  # FRD -> FLU
    return np.array([x, -y, -z, vx, -vy, -vz, phi, theta, psi, *eta_dot], dtype=float)


def state_from_odometry(
    position_ned: np.ndarray, q: np.ndarray, velocity_frd: np.ndarray, rates_frd: np.ndarray
) -> np.ndarray:
    """State (12,) from ODOMETRY (frame LOCAL_NED, child BODY_FRD): velocity in body FRD,
    turned to NED by ``dcm_from_quat(q)`` (written out: this runs on every sample)."""
    w, x, y, z = q
    s = 2.0 / (w * w + x * x + y * y + z * z)
    u, v, t = velocity_frd
    velocity_ned = (
        (1 - s * (y * y + z * z)) * u + s * (x * y - w * z) * v + s * (x * z + w * y) * t,
        s * (x * y + w * z) * u + (1 - s * (x * x + z * z)) * v + s * (y * z - w * x) * t,
        s * (x * z - w * y) * u + s * (y * z + w * x) * v + (1 - s * (x * x + y * y)) * t,
    )
    return state_from_ned(position_ned, velocity_ned, euler_from_quat(q), rates_frd)


def ned_from_state(state: np.ndarray) -> dict[str, np.ndarray]:
    """Inverse of ``state_from_ned``: ``position``, ``velocity`` (NED), ``euler`` (roll, pitch,
    yaw), ``q`` ``[w, x, y, z]`` and ``rates`` (FRD)."""
    s = np.asarray(state, dtype=float)
    phi, theta, psi = s[6], s[7], s[8]
    euler = np.array(ned_euler_from_paper(phi, theta, psi))
    return {
        "position": flip(s[0:3]),
        "velocity": flip(s[3:6]),
        "euler": euler,
        "q": quat_from_euler(*euler),
        "rates": flip(body_rates(phi, theta, s[9:12])),
    }


def attitude_quaternion(phi: float, theta: float, psi: float) -> np.ndarray:
    """SET_ATTITUDE_TARGET quaternion ``[w, x, y, z]`` (FRD -> NED) of a paper attitude."""
    return quat_from_euler(*ned_euler_from_paper(phi, theta, psi))


def torques_frd(wrench: np.ndarray) -> np.ndarray:
    """Body torques (N m) about FRD axes of the paper wrench ``[u_T, tau_phi, tau_theta, tau_psi]``.

    FLU torques flip like any body vector: ``(tau_phi, -tau_theta, -tau_psi)``.
    """
    w = np.asarray(wrench, dtype=float)
    return flip(w[1:4])


def rates_frd_from_paper(phi: float, theta: float, euler_rate: np.ndarray) -> np.ndarray:
    """Desired Euler rates (paper) -> FRD body rates for SET_ATTITUDE_TARGET (rates mode)."""
    return flip(body_rates(phi, theta, euler_rate))
