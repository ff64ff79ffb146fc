"""The paper's quadrotor: Eqs. 5-7 (attitude) and Eq. 9 (position), fixed-step RK4.

State (12,) or, for a batch of N vehicles, (N, 12), in the paper's frames
(world z-up: x north, y west, z up; body FLU: x forward, y left, z up)::

    [x, y, z, vx, vy, vz, phi, theta, psi, dphi, dtheta, dpsi]
     m  m  m  m/s m/s m/s rad  rad    rad  rad/s rad/s  rad/s

Input: the commanded wrench ``[u_T, tau_phi, tau_theta, tau_psi]`` in N and
N m. It is allocated to the four rotors of the "+" layout of Eq. 6 (rotor 1
at +x, 2 at -y, 3 at -x, 4 at +y; 1 and 3 turn so that their reaction
torque is +z), each rotor thrust clipped to
``[min_rotor_thrust, max_rotor_thrust]`` and optionally lagged by a first-order motor model;
the rotors' speeds give the gyroscopic term of Eq. 5.

The attitude equations are Eq. 7 (Euler-angle accelerations under the
paper's small-rotation assumption), with the gyroscopic signs of Eq. 5
(Eq. 7 prints the pitch term with the opposite sign). The disturbances of
Eqs. 65-66 enter as configured: position ones as accelerations (Eq. 9) or
forces; attitude ones as torques (Eq. 7) or angular accelerations.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .config import DisturbanceConfig, VehicleConfig
from .disturbances import SinusoidalDisturbance, evaluate

STATE_SIZE = 12
(P_MASS, P_G, P_JX, P_JY, P_JZ, P_JR, P_KX, P_KY, P_KZ, P_ARM, P_KAPPA, P_CN, P_FMAX, P_TAU) = (
    range(14)
)
P_POS_FORCE, P_ATT_TORQUE, P_FMIN = 14, 15, 16
N_PARAMS = 17


def params_vector(vehicle: VehicleConfig, disturbance: DisturbanceConfig | None) -> np.ndarray:
    """Pack the vehicle (and the disturbance units) into the kernel's float vector."""
    p = np.zeros(N_PARAMS)
    p[P_MASS], p[P_G] = vehicle.mass, vehicle.gravity
    p[P_JX : P_JZ + 1] = vehicle.inertia
    p[P_JR] = vehicle.rotor_inertia
    p[P_KX : P_KZ + 1] = vehicle.drag
    p[P_ARM], p[P_KAPPA], p[P_CN] = (
        vehicle.arm_length,
        vehicle.thrust_coefficient,
        vehicle.moment_coefficient,
    )
    p[P_FMIN], p[P_FMAX] = vehicle.min_rotor_thrust, vehicle.max_rotor_thrust
    p[P_TAU] = vehicle.motor_time_constant
    if disturbance is not None:
        p[P_POS_FORCE] = disturbance.position_units == "force"
        p[P_ATT_TORQUE] = disturbance.attitude_units == "torque"
    return p


@njit(cache=True, inline="always")
def allocate(u_t, t_phi, t_theta, t_psi, p, out):
    """Rotor thrusts (N) for a wrench, Eq. 6 inverted and clipped to [min, max]."""
    arm, c = p[P_ARM], p[P_CN] / p[P_KAPPA]
    out[0] = 0.25 * u_t - 0.5 * t_theta / arm + 0.25 * t_psi / c
    out[1] = 0.25 * u_t - 0.5 * t_phi / arm - 0.25 * t_psi / c
    out[2] = 0.25 * u_t + 0.5 * t_theta / arm + 0.25 * t_psi / c
    out[3] = 0.25 * u_t + 0.5 * t_phi / arm - 0.25 * t_psi / c
    for k in range(4):
        out[k] = min(max(out[k], p[P_FMIN]), p[P_FMAX])


@njit(cache=True)
def _derivative(s, f, f_cmd, d, p, out):
    """d/dt of the 16-vector [state(12), rotor thrusts(4)]."""
    m, arm, kappa = p[P_MASS], p[P_ARM], p[P_KAPPA]
    u_t = f[0] + f[1] + f[2] + f[3]
    t_phi = arm * (f[3] - f[1])
    t_theta = arm * (f[2] - f[0])
    t_psi = p[P_CN] / kappa * (f[0] - f[1] + f[2] - f[3])
    # An RK4 stage of a fast motor lag can dip below zero thrust; a rotor cannot spin faster
    # than 0 in reverse here, so the gyroscopic speed uses the thrust clipped at zero.
    omega_r = (
        np.sqrt(max(f[0], 0.0) / kappa)
        - np.sqrt(max(f[1], 0.0) / kappa)
        + np.sqrt(max(f[2], 0.0) / kappa)
        - np.sqrt(max(f[3], 0.0) / kappa)
    )
    sf, cf = np.sin(s[6]), np.cos(s[6])
    st, ct = np.sin(s[7]), np.cos(s[7])
    sp, cp = np.sin(s[8]), np.cos(s[8])
    pos_scale = 1.0 / m if p[P_POS_FORCE] else 1.0
    a = u_t / m
    for k in range(3):
        out[k] = s[3 + k]
    out[3] = -p[P_KX] / m * s[3] + (cf * st * cp + sf * sp) * a + pos_scale * d[0]
    out[4] = -p[P_KY] / m * s[4] + (cf * st * sp - sf * cp) * a + pos_scale * d[1]
    out[5] = -p[P_KZ] / m * s[5] - p[P_G] + cf * ct * a + pos_scale * d[2]
    jx, jy, jz, jr = p[P_JX], p[P_JY], p[P_JZ], p[P_JR]
    dphi, dtheta, dpsi = s[9], s[10], s[11]
    att_torque = p[P_ATT_TORQUE] != 0.0
    n_phi = d[3] if att_torque else d[3] * jx
    n_theta = d[4] if att_torque else d[4] * jy
    n_psi = d[5] if att_torque else d[5] * jz
    for k in range(3):
        out[6 + k] = s[9 + k]
    out[9] = (dtheta * dpsi * (jy - jz) - jr * omega_r * dtheta + t_phi + n_phi) / jx
    out[10] = (dphi * dpsi * (jz - jx) + jr * omega_r * dphi + t_theta + n_theta) / jy
    out[11] = (dphi * dtheta * (jx - jy) + t_psi + n_psi) / jz
    tau_m = p[P_TAU]
    for k in range(4):
        out[12 + k] = (f_cmd[k] - f[k]) / tau_m if tau_m > 0.0 else 0.0


@njit(cache=True)
def rk4_batch(state, rotor, wrench, dist, p, dt, scratch):
    """Advance every vehicle by ``dt`` (s) with classical RK4, in place.

    ``state`` (N, 12), ``rotor`` (N, 4) actual rotor thrusts, ``wrench``
    (N, 4) commanded, ``dist`` (3, 6) the disturbance at t, t + dt/2, t + dt,
    ``scratch`` (N, 6, 16) work space.
    """
    for i in range(state.shape[0]):
        y, k1, k2, k3, k4, fc = (
            scratch[i, 0],
            scratch[i, 1],
            scratch[i, 2],
            scratch[i, 3],
            scratch[i, 4],
            scratch[i, 5],
        )
        allocate(wrench[i, 0], wrench[i, 1], wrench[i, 2], wrench[i, 3], p, fc)
        if p[P_TAU] <= 0.0:
            rotor[i, :] = fc[:4]
        y[:12] = state[i]
        y[12:] = rotor[i]
        _derivative(y[:12], y[12:], fc, dist[0], p, k1)
        _stage(state[i], rotor[i], k1, 0.5 * dt, y)
        _derivative(y[:12], y[12:], fc, dist[1], p, k2)
        _stage(state[i], rotor[i], k2, 0.5 * dt, y)
        _derivative(y[:12], y[12:], fc, dist[1], p, k3)
        _stage(state[i], rotor[i], k3, dt, y)
        _derivative(y[:12], y[12:], fc, dist[2], p, k4)
        for j in range(16):
            incr = dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
            if j < 12:
                state[i, j] += incr
            else:
                rotor[i, j - 12] += incr


@njit(cache=True, inline="always")
def _stage(s0, f0, k, h, y):
    for j in range(12):
        y[j] = s0[j] + h * k[j]
    for j in range(4):
        y[12 + j] = f0[j] + h * k[12 + j]


class QuadrotorPlant:
    """N quadrotors of Eqs. 7 and 9 integrated with RK4 (one vehicle when ``batch`` is None).

    ``step(wrench, t, dt)`` advances from ``t`` to ``t + dt``; ``dt`` is
    always an argument (the default plant step is 1 ms, set by the caller).
    """

    def __init__(
        self,
        vehicle: VehicleConfig,
        disturbance: DisturbanceConfig | None = None,
        batch: int | None = None,
    ) -> None:
        self.vehicle = vehicle
        self.batch = batch
        n = 1 if batch is None else batch
        self.params = params_vector(vehicle, disturbance)
        self.disturbance = SinusoidalDisturbance(disturbance) if disturbance else None
        self._state = np.zeros((n, STATE_SIZE))
        self._rotor = np.zeros((n, 4))
        self._wrench = np.zeros((n, 4))
        self._scratch = np.zeros((n, 6, 16))
        self._dist = np.zeros((3, 6))
        self._times = np.zeros(3)
        self.reset()

    @property
    def state(self) -> np.ndarray:
        """Current state, (12,) or (N, 12); a view, do not write to it."""
        return self._state[0] if self.batch is None else self._state

    @property
    def rotor_thrust(self) -> np.ndarray:
        """Actual rotor thrusts in N, (4,) or (N, 4)."""
        return self._rotor[0] if self.batch is None else self._rotor

    def reset(self, state: np.ndarray | None = None) -> None:
        """Set the state (default: at rest at the origin) with the rotors at hover thrust."""
        self._state[:] = 0.0 if state is None else np.broadcast_to(state, self._state.shape)
        self._rotor[:] = 0.25 * self.vehicle.mass * self.vehicle.gravity

    def step(self, wrench: np.ndarray, t: float, dt: float) -> np.ndarray:
        """Apply ``wrench`` [u_T (N), tau (N m) x3] over [t, t + dt] and return the new state."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self._wrench[:] = wrench
        if self.disturbance is not None:
            self._times[0], self._times[1], self._times[2] = t, t + 0.5 * dt, t + dt
            evaluate(self.disturbance.offset, self.disturbance.terms, self._times, self._dist)
        rk4_batch(
            self._state, self._rotor, self._wrench, self._dist, self.params, dt, self._scratch
        )
        return self.state
