"""The one place where the paper's frames meet MAVLink's.

Paper (plant): world NWU (x north, y west, z up), body FLU (x forward,
y left, z up), Z-Y-X Euler angles ``(phi, theta, psi)`` and their *rates*.
MAVLink / PX4: world NED, body FRD, quaternions ``[w, x, y, z]`` rotating
FRD vectors into NED, body rates in FRD.

Both world and body conversions are the same reflection-free rotation by pi
about x, ``D = diag(1, -1, -1)``: ``v_ned = D v_nwu`` and ``v_frd = D v_flu``.
Conjugating ``R = Rz(psi) Ry(theta) Rx(phi)`` by ``D`` gives
``Rz(-psi) Ry(-theta) Rx(phi)``, hence roll is unchanged and pitch and yaw
flip sign. Body rates come from Euler rates through Eq. 2 of the paper.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: The reflection-free flip between the paper's z-up frames and NED / FRD.
FLIP = np.array([1.0, -1.0, -1.0])


def flip(v: np.ndarray) -> np.ndarray:
    """NWU <-> NED and FLU <-> FRD for any vector (position, velocity, rate, torque)."""
    return np.asarray(v, dtype=float) * FLIP


def euler_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Quaternion ``[w, x, y, z]`` of Z-Y-X Euler angles (rad) of a right-handed frame pair."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def quat_to_euler(q: np.ndarray) -> tuple[float, float, float]:
    """Z-Y-X Euler angles ``(roll, pitch, yaw)`` in rad of a quaternion ``[w, x, y, z]``."""
    w, x, y, z = (float(c) for c in q)
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``[w, x, y, z]`` (body -> world)."""
    w, x, y, z = (float(c) for c in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def dcm_to_quat(r: np.ndarray) -> np.ndarray:
    """Unit quaternion ``[w, x, y, z]`` (w >= 0) of a rotation matrix (Shepperd's method)."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = [0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s]
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = [(r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s]
    elif r[1, 1] > r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = [(r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = [(r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s]
    out = np.array(q)
    return out if out[0] >= 0.0 else -out


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of quaternions ``[w, x, y, z]``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ]
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Inverse of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def body_rates_from_euler_rates(
    phi: float, theta: float, dphi: float, dtheta: float, dpsi: float
) -> np.ndarray:
    """Eq. 2: body rates (rad/s, in the body frame of the angles) from Z-Y-X Euler rates."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    return np.array([dphi - st * dpsi, cf * dtheta + ct * sf * dpsi, -sf * dtheta + ct * cf * dpsi])


def euler_rates_from_body_rates(
    phi: float, theta: float, p: float, q: float, r: float
) -> np.ndarray:
    """Inverse of Eq. 2 (singular at theta = +-90 deg): Z-Y-X Euler rates from body rates."""
    sf, cf = math.sin(phi), math.cos(phi)
    tt, ct = math.tan(theta), math.cos(theta)
    return np.array([p + (sf * q + cf * r) * tt, cf * q - sf * r, (sf * q + cf * r) / ct])


@dataclass(frozen=True)
class NedState:
    """The plant state as MAVLink reports it (SI units, rad).

    ``position``/``velocity`` (3,) NED; ``euler`` (roll, pitch, yaw) of FRD
    in NED; ``q`` (4,) ``[w, x, y, z]``; ``rates`` (3,) FRD body rates.
    """

    position: np.ndarray
    velocity: np.ndarray
    euler: tuple[float, float, float]
    q: np.ndarray
    rates: np.ndarray


def plant_to_ned(state: np.ndarray) -> NedState:
    """Convert a plant state (12,) ``[x, y, z, vx, vy, vz, phi, theta, psi, dphi, dth, dpsi]``."""
    # Runs at every 1 ms plant step: Python floats (the same values) and ``flip`` written out.
    x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi = np.asarray(state).tolist()
    omega_flu = body_rates_from_euler_rates(phi, theta, dphi, dtheta, dpsi)
    euler = (phi, -theta, -psi)
    return NedState(
        position=np.array([x, -y, -z]),
        velocity=np.array([vx, -vy, -vz]),
        euler=euler,
        q=euler_to_quat(*euler),
        rates=omega_flu * FLIP,
    )


def ned_to_plant(ned: NedState) -> np.ndarray:
    """Inverse of ``plant_to_ned`` (uses ``euler``; ``q`` is not read)."""
    roll, pitch, yaw = ned.euler
    phi, theta, psi = roll, -pitch, -yaw
    p, q, r = flip(ned.rates)
    rates = euler_rates_from_body_rates(phi, theta, p, q, r)
    return np.concatenate([flip(ned.position), flip(ned.velocity), [phi, theta, psi], rates])


def wrench_frd_to_flu(thrust: float, torque_frd: np.ndarray) -> np.ndarray:
    """Plant wrench ``[u_T, tau_phi, tau_theta, tau_psi]`` (FLU).

    ``thrust`` in N along -z FRD, ``torque_frd`` (3,) in N m.
    """
    t = flip(torque_frd)
    return np.array([thrust, t[0], t[1], t[2]])
