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

Speed (the batch benchmark): the kernel multiplies by reciprocals computed once with the
parameters, and takes the later RK4 stages' sines and cosines from the first stage's by
angle addition (``_stage_trig``); both agree with the direct forms to about an ulp, and
hover thrust still gives an exact equilibrium. Vehicles are integrated in groups of
``LANES``, laid out lane by lane so that the compiler vectorises the RK4 across them; a
vehicle whose stages turn by more than ``SMALL_TURN`` is redone alone with sin/cos. The
result is the same, bit for bit, as integrating each vehicle alone.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from .config import DisturbanceConfig, VehicleConfig
from .disturbances import SinusoidalDisturbance, evaluate

STATE_SIZE = 12
(P_MASS, P_G, P_JX, P_JY, P_JZ, P_JR, P_KX, P_KY, P_KZ, P_ARM, P_KAPPA, P_CN, P_FMAX, P_TAU) = (
    range(14)
)
P_POS_FORCE, P_ATT_TORQUE, P_FMIN = 14, 15, 16
# Derived once with the parameters: the kernel multiplies where the equations divide (a
# division costs several multiplications, and RK4 makes some forty a step).
(P_INV_MASS, P_INV_JX, P_INV_JY, P_INV_JZ, P_INV_TAU, P_INV_KAPPA) = range(17, 23)
P_YAW_RATIO, P_HALF_INV_ARM, P_QUARTER_INV_YAW_RATIO = 23, 24, 25
N_PARAMS = 26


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
    p[P_INV_MASS] = 1.0 / vehicle.mass
    p[P_INV_JX : P_INV_JZ + 1] = [1.0 / j for j in vehicle.inertia]
    p[P_INV_TAU] = 1.0 / vehicle.motor_time_constant if vehicle.motor_time_constant > 0 else 0.0
    p[P_INV_KAPPA] = 1.0 / vehicle.thrust_coefficient
    p[P_YAW_RATIO] = vehicle.moment_coefficient / vehicle.thrust_coefficient
    p[P_HALF_INV_ARM] = 0.5 / vehicle.arm_length
    p[P_QUARTER_INV_YAW_RATIO] = 0.25 / p[P_YAW_RATIO]
    return p


#: Batches of at least this many vehicles are integrated on all threads (numba ``prange``);
#: smaller ones in the calling thread (as the cascade's ``PARALLEL_MIN_BATCH``). Every
#: vehicle is computed alike either way.
PARALLEL_MIN_BATCH = 256


@njit(cache=True, forceinline=True)
def allocate(u_t, t_phi, t_theta, t_psi, p):
    """Rotor thrusts (N) for a wrench, Eq. 6 inverted and clipped to [min, max]."""
    h, q = p[P_HALF_INV_ARM], p[P_QUARTER_INV_YAW_RATIO]
    lo, hi = p[P_FMIN], p[P_FMAX]
    f0 = 0.25 * u_t - h * t_theta + q * t_psi
    f1 = 0.25 * u_t - h * t_phi - q * t_psi
    f2 = 0.25 * u_t + h * t_theta + q * t_psi
    f3 = 0.25 * u_t + h * t_phi - q * t_psi
    return (
        min(max(f0, lo), hi),
        min(max(f1, lo), hi),
        min(max(f2, lo), hi),
        min(max(f3, lo), hi),
    )


@njit(cache=True, forceinline=True)
def _rotor_wrench(f, p):
    """Thrust, torques (Eq. 6) and the gyroscopic rotor speed of the 4 rotor thrusts ``f``."""
    arm, inv_kappa = p[P_ARM], p[P_INV_KAPPA]
    u_t = f[0] + f[1] + f[2] + f[3]
    t_phi = arm * (f[3] - f[1])
    t_theta = arm * (f[2] - f[0])
    t_psi = p[P_YAW_RATIO] * (f[0] - f[1] + f[2] - f[3])
    # An RK4 stage of a fast motor lag can dip below zero thrust; a rotor cannot spin faster
    # than 0 in reverse here, so the gyroscopic speed uses the thrust clipped at zero.
    omega_r = (
        np.sqrt(max(f[0], 0.0) * inv_kappa)
        - np.sqrt(max(f[1], 0.0) * inv_kappa)
        + np.sqrt(max(f[2], 0.0) * inv_kappa)
        - np.sqrt(max(f[3], 0.0) * inv_kappa)
    )
    return u_t, t_phi, t_theta, t_psi, omega_r


@njit(cache=True, forceinline=True)
def _derivative(s, trig, w, f, f_cmd, d, p):
    """d/dt of [state(12), rotor thrusts(4)]: ``s`` the 12 state values, ``trig`` the sines
    and cosines of its three angles (``_angle_trig``), ``f`` and ``f_cmd`` the 4 actual and
    commanded rotor thrusts, ``w = _rotor_wrench(f, p)``, ``d`` the 6 disturbance values;
    returns 16."""
    inv_m = p[P_INV_MASS]
    u_t, t_phi, t_theta, t_psi, omega_r = w
    sf, cf, st, ct, sp, cp = trig
    pos_scale = inv_m if p[P_POS_FORCE] else 1.0
    a = u_t / p[P_MASS]  # divided: hover thrust m g then gives exactly g, an exact equilibrium
    ax = -p[P_KX] * inv_m * s[3] + (cf * st * cp + sf * sp) * a + pos_scale * d[0]
    ay = -p[P_KY] * inv_m * s[4] + (cf * st * sp - sf * cp) * a + pos_scale * d[1]
    az = -p[P_KZ] * inv_m * s[5] - p[P_G] + cf * ct * a + pos_scale * d[2]
    jx, jy, jz, jr = p[P_JX], p[P_JY], p[P_JZ], p[P_JR]
    dphi, dtheta, dpsi = s[9], s[10], s[11]
    att_torque = p[P_ATT_TORQUE] != 0.0
    n_phi = d[3] if att_torque else d[3] * jx
    n_theta = d[4] if att_torque else d[4] * jy
    n_psi = d[5] if att_torque else d[5] * jz
    ddphi = (dtheta * dpsi * (jy - jz) - jr * omega_r * dtheta + t_phi + n_phi) * p[P_INV_JX]
    ddtheta = (dphi * dpsi * (jz - jx) + jr * omega_r * dphi + t_theta + n_theta) * p[P_INV_JY]
    ddpsi = (dphi * dtheta * (jx - jy) + t_psi + n_psi) * p[P_INV_JZ]
    inv_tau = p[P_INV_TAU]
    lag = inv_tau > 0.0
    return (
        s[3], s[4], s[5], ax, ay, az,
        dphi, dtheta, dpsi, ddphi, ddtheta, ddpsi,
        (f_cmd[0] - f[0]) * inv_tau if lag else 0.0,
        (f_cmd[1] - f[1]) * inv_tau if lag else 0.0,
        (f_cmd[2] - f[2]) * inv_tau if lag else 0.0,
        (f_cmd[3] - f[3]) * inv_tau if lag else 0.0,
    )  # fmt: skip


#: Largest angle step (rad) of an RK4 stage that is taken by angle addition (``_turned``); the
#: truncation of its series there is below 1e-20, far under the rounding of the sum itself.
SMALL_TURN = 0.02


@njit(cache=True, forceinline=True)
def _angle_trig(s):
    """``(sf, cf, st, ct, sp, cp)``: sines and cosines of the state's three angles."""
    return np.sin(s[6]), np.cos(s[6]), np.sin(s[7]), np.cos(s[7]), np.sin(s[8]), np.cos(s[8])


@njit(cache=True, forceinline=True)
def _rotated(s, c, d):
    """``sin(a + d), cos(a + d)`` from ``s = sin a``, ``c = cos a`` for ``|d| <= SMALL_TURN``:
    angle addition with the Taylor series of ``sin d`` to d^7 and ``cos d`` to d^6."""
    d2 = d * d
    sd = d * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0)))
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0))
    return s * cd + c * sd, c * cd - s * sd


@njit(cache=True, forceinline=True)
def _turned(s, c, angle, d):
    """``sin, cos`` of ``angle = a + d`` given ``s = sin a``, ``c = cos a``: ``_rotated`` for
    ``|d| <= SMALL_TURN``, else from ``angle`` itself."""
    if abs(d) > SMALL_TURN:
        return np.sin(angle), np.cos(angle)
    return _rotated(s, c, d)


@njit(cache=True, forceinline=True)
def _stage_trig(s, trig0, k, h):
    """``_angle_trig`` of the stage state ``s = s0 + h k``, turned from ``trig0`` (that of
    ``s0``): the stages' angles differ from the step's start by a rate times at most ``dt``,
    and four sines and cosines of three angles per step were a third of the plant's time."""
    sf, cf = _turned(trig0[0], trig0[1], s[6], h * k[6])
    st, ct = _turned(trig0[2], trig0[3], s[7], h * k[7])
    sp, cp = _turned(trig0[4], trig0[5], s[8], h * k[8])
    return sf, cf, st, ct, sp, cp


@njit(cache=True, forceinline=True)
def _small_stage_trig(s, trig0, k, h):
    """``_stage_trig`` for stages whose angles all moved by at most SMALL_TURN (no libm call:
    the lanes' loop vectorises); ``_rk4`` reports when that did not hold."""
    sf, cf = _rotated(trig0[0], trig0[1], h * k[6])
    st, ct = _rotated(trig0[2], trig0[3], h * k[7])
    sp, cp = _rotated(trig0[4], trig0[5], h * k[8])
    return sf, cf, st, ct, sp, cp


@njit(cache=True, forceinline=True)
def _stage(s0, f0, k, h):
    """``(s0, f0) + h k``: the state (12) and rotor thrusts (4) at an RK4 stage."""
    return (
        (
            s0[0] + h * k[0], s0[1] + h * k[1], s0[2] + h * k[2], s0[3] + h * k[3],
            s0[4] + h * k[4], s0[5] + h * k[5], s0[6] + h * k[6], s0[7] + h * k[7],
            s0[8] + h * k[8], s0[9] + h * k[9], s0[10] + h * k[10], s0[11] + h * k[11],
        ),
        (f0[0] + h * k[12], f0[1] + h * k[13], f0[2] + h * k[14], f0[3] + h * k[15]),
    )  # fmt: skip


@njit(cache=True, forceinline=True)
def _disturbance(dist, r):
    return (dist[r, 0], dist[r, 1], dist[r, 2], dist[r, 3], dist[r, 4], dist[r, 5])


assert N_PARAMS == 26


@njit(cache=True, forceinline=True)
def _params(p):
    """The parameter vector as a tuple (a value: an array passed to a compiled call is
    reference-counted, an atomic operation per call)."""
    return (
        p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7], p[8],
        p[9], p[10], p[11], p[12], p[13], p[14], p[15], p[16], p[17],
        p[18], p[19], p[20], p[21], p[22], p[23], p[24], p[25],
    )  # fmt: skip


@njit(cache=True, forceinline=True)
def _rk4(s0, f0, fc, trig0, d0, d1, d2, p, dt, stage_trig):
    """Classical RK4 from the state ``s0`` (12) and rotor thrusts ``f0`` (4) under the
    commanded thrusts ``fc``; ``trig0 = _angle_trig(s0)``, ``d0, d1, d2`` the disturbance at
    t, t + dt/2, t + dt, ``stage_trig`` the later stages' trig (``_stage_trig`` or
    ``_small_stage_trig``). Returns the new state, thrusts and the largest angle step of a
    stage (rad)."""
    h = 0.5 * dt
    k1 = _derivative(s0, trig0, _rotor_wrench(f0, p), f0, fc, d0, p)
    s, f = _stage(s0, f0, k1, h)
    w = _rotor_wrench(f, p)
    k2 = _derivative(s, stage_trig(s, trig0, k1, h), w, f, fc, d1, p)
    # Without motor lag the thrusts' derivatives are 0.0: the three later stages have the
    # same f = f0 + h * 0.0 (bit for bit, h = dt/2 or dt), so the same rotor wrench.
    lag = p[P_TAU] > 0.0
    s, f = _stage(s0, f0, k2, h)
    if lag:
        w = _rotor_wrench(f, p)
    k3 = _derivative(s, stage_trig(s, trig0, k2, h), w, f, fc, d1, p)
    s, f = _stage(s0, f0, k3, dt)
    if lag:
        w = _rotor_wrench(f, p)
    k4 = _derivative(s, stage_trig(s, trig0, k3, dt), w, f, fc, d2, p)
    turn = max(
        abs(h * k1[6]), abs(h * k1[7]), abs(h * k1[8]), abs(h * k2[6]), abs(h * k2[7]),
        abs(h * k2[8]), abs(dt * k3[6]), abs(dt * k3[7]), abs(dt * k3[8]),
    )  # fmt: skip
    c = dt / 6.0
    return (
        (
            s0[0] + c * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
            s0[1] + c * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
            s0[2] + c * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
            s0[3] + c * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
            s0[4] + c * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
            s0[5] + c * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
            s0[6] + c * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6]),
            s0[7] + c * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7]),
            s0[8] + c * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8]),
            s0[9] + c * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9]),
            s0[10] + c * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
            s0[11] + c * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
        ),
        (
            f0[0] + c * (k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]),
            f0[1] + c * (k1[13] + 2.0 * k2[13] + 2.0 * k3[13] + k4[13]),
            f0[2] + c * (k1[14] + 2.0 * k2[14] + 2.0 * k3[14] + k4[14]),
            f0[3] + c * (k1[15] + 2.0 * k2[15] + 2.0 * k3[15] + k4[15]),
        ),
        turn,
    )


@njit(cache=True, forceinline=True)
def _commanded(wrench, i, rotor, p):
    """The commanded rotor thrusts of vehicle ``i`` and its thrusts at the step's start
    (the commanded ones at once without motor lag)."""
    fc = allocate(wrench[i, 0], wrench[i, 1], wrench[i, 2], wrench[i, 3], p)
    if p[P_TAU] <= 0.0:
        return fc, fc
    return fc, (rotor[i, 0], rotor[i, 1], rotor[i, 2], rotor[i, 3])


@njit(cache=True, forceinline=True)
def _row_state(state, i):
    """Row ``i`` of ``state`` as a tuple of its 12 values."""
    return (
        state[i, 0], state[i, 1], state[i, 2], state[i, 3], state[i, 4], state[i, 5],
        state[i, 6], state[i, 7], state[i, 8], state[i, 9], state[i, 10], state[i, 11],
    )  # fmt: skip


@njit(cache=True, forceinline=True)
def _rk4_vehicle(i, state, rotor, wrench, d0, d1, d2, p, dt):
    """Advance vehicle ``i`` by ``dt`` (any rates): reads and writes row ``i`` only."""
    fc, f0 = _commanded(wrench, i, rotor, p)
    s0 = _row_state(state, i)
    s1, f1, _ = _rk4(s0, f0, fc, _angle_trig(s0), d0, d1, d2, p, dt, _stage_trig)
    for j in range(12):
        state[i, j] = s1[j]
    for j in range(4):
        rotor[i, j] = f1[j]


#: Vehicles integrated together by ``_rk4_block``: their values are laid out lane by lane in
#: a scratch vector (row ``r`` of lane ``i`` at ``r * LANES + i``), so that the compiler
#: vectorises the RK4 across vehicles (4 or 8 per instruction).
LANES = 64
#: Rows 0-11 hold the state, then (first row of each):
_ROW_ROTOR, _ROW_COMMAND, _ROW_TRIG, _ROW_TURN = 12, 16, 20, 26
_ROWS = 27


@njit(cache=True, error_model="numpy")
def _rk4_lanes(work, m, d0, d1, d2, p, dt):
    """RK4 for the ``m`` lanes of ``work`` in place, for stages that turn by at most
    SMALL_TURN; each lane's largest turn goes to row ``_ROW_TURN`` (a larger one is redone
    by ``_rk4_vehicle``). No call in the loop: it vectorises."""
    for i in range(m):
        s0 = (
            work[i], work[LANES + i], work[2 * LANES + i], work[3 * LANES + i],
            work[4 * LANES + i], work[5 * LANES + i], work[6 * LANES + i],
            work[7 * LANES + i], work[8 * LANES + i], work[9 * LANES + i],
            work[10 * LANES + i], work[11 * LANES + i],
        )  # fmt: skip
        r, c, t = _ROW_ROTOR * LANES + i, _ROW_COMMAND * LANES + i, _ROW_TRIG * LANES + i
        f0 = (work[r], work[r + LANES], work[r + 2 * LANES], work[r + 3 * LANES])
        fc = (work[c], work[c + LANES], work[c + 2 * LANES], work[c + 3 * LANES])
        trig0 = (
            work[t], work[t + LANES], work[t + 2 * LANES], work[t + 3 * LANES],
            work[t + 4 * LANES], work[t + 5 * LANES],
        )  # fmt: skip
        s1, f1, turn = _rk4(s0, f0, fc, trig0, d0, d1, d2, p, dt, _small_stage_trig)
        # Written out: a loop over a tuple index is a switch, which does not vectorise.
        work[i], work[LANES + i], work[2 * LANES + i] = s1[0], s1[1], s1[2]
        work[3 * LANES + i], work[4 * LANES + i], work[5 * LANES + i] = s1[3], s1[4], s1[5]
        work[6 * LANES + i], work[7 * LANES + i], work[8 * LANES + i] = s1[6], s1[7], s1[8]
        work[9 * LANES + i], work[10 * LANES + i], work[11 * LANES + i] = s1[9], s1[10], s1[11]
        work[r], work[r + LANES], work[r + 2 * LANES], work[r + 3 * LANES] = f1
        work[_ROW_TURN * LANES + i] = turn


@njit(cache=True, error_model="numpy")
def _rk4_block(lo, state, rotor, wrench, d0, d1, d2, p, dt):
    """Advance vehicles ``lo .. lo + LANES - 1`` (those that exist) by ``dt``."""
    m = min(LANES, state.shape[0] - lo)
    work = np.empty(_ROWS * LANES)
    for i in range(m):
        fc, f0 = _commanded(wrench, lo + i, rotor, p)
        s0 = _row_state(state, lo + i)
        trig0 = _angle_trig(s0)
        for j in range(12):
            work[j * LANES + i] = s0[j]
        for j in range(4):
            work[(_ROW_ROTOR + j) * LANES + i] = f0[j]
            work[(_ROW_COMMAND + j) * LANES + i] = fc[j]
        for j in range(6):
            work[(_ROW_TRIG + j) * LANES + i] = trig0[j]
    _rk4_lanes(work, m, d0, d1, d2, p, dt)
    for i in range(m):
        if work[_ROW_TURN * LANES + i] > SMALL_TURN:
            _rk4_vehicle(lo + i, state, rotor, wrench, d0, d1, d2, p, dt)
        else:
            for j in range(12):
                state[lo + i, j] = work[j * LANES + i]
            for j in range(4):
                rotor[lo + i, j] = work[(_ROW_ROTOR + j) * LANES + i]


@njit(cache=True, parallel=True, error_model="numpy")
def rk4_batch(state, rotor, wrench, dist, params, dt):
    """Advance every vehicle by ``dt`` (s) with classical RK4, in place.

    ``state`` (N, 12), ``rotor`` (N, 4) actual rotor thrusts, ``wrench``
    (N, 4) commanded, ``dist`` (3, 6) the disturbance at t, t + dt/2, t + dt.
    Vehicles go through ``_rk4_block`` in groups of LANES; one vehicle and N vehicles
    are computed alike, bit for bit. From ``PARALLEL_MIN_BATCH`` vehicles on, the groups
    are shared out among the threads.
    """
    p = _params(params)
    d0, d1, d2 = _disturbance(dist, 0), _disturbance(dist, 1), _disturbance(dist, 2)
    n = state.shape[0]
    blocks = (n + LANES - 1) // LANES
    if n < PARALLEL_MIN_BATCH:
        for b in range(blocks):
            _rk4_block(b * LANES, state, rotor, wrench, d0, d1, d2, p, dt)
    else:
        for b in prange(blocks):
            _rk4_block(b * LANES, state, rotor, wrench, d0, d1, d2, p, dt)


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
        rk4_batch(self._state, self._rotor, self._wrench, self._dist, self.params, dt)
        return self.state
