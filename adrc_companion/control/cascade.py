"""The whole pipeline as one controller object (Figure 2)::

    reference -> TD -> position loop (ESO + law) -> decoupling (Eqs. 13-14)
              -> TD on the attitude command -> attitude loop (ESO + law) -> torques

One compiled kernel steps every vehicle of a batch through both loops, ``LANES``
vehicles at a time laid out in rows so that each stage is a loop the compiler
vectorises across them, on all threads from ``PARALLEL_MIN_BATCH`` vehicles on. The
blocks it calls (``td_update``, ``eso_update``, ``law_update``: pure, state in and
state out) are the same functions the block classes use, and
``thrust_and_attitude_sc`` is the core of ``thrust_and_attitude``. A controller (the
paper's "Proposed", the ADRC baseline, ...) is a ``CascadeSpec``: which TD, ESO and law
each loop uses, with their parameters.

Units: position m, angles rad, thrust N, torques N m, time s. Frames: the
paper's z-up world and FLU body (see ``sitl_mock.plant`` for the state
layout the controller reads).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit, prange

from .decoupling import thrust_and_attitude_sc
from .differentiators import N_TD_PARAMS, TD_HAN, TD_ISTD, TD_SIGMOID, td_tail_reach, td_update
from .feedback import LAW_PD, LAW_SUPER_TWISTING, N_LAW_PARAMS, law_update
from .lane_math import TANH_RATIONAL_MAX, load, select, sincos, store
from .nonlinear import sat
from .observers import (
    ESO_FINITE_TIME,
    ESO_FIXED_TIME,
    ESO_LINEAR,
    ESO_VARIABLE_GAIN,
    N_ESO_PARAMS,
    eso_needs_tails,
    eso_update,
)

# Controller state per vehicle: TDs hold (x1, x2), ESOs (z1, z2, z3, L), laws an integrator.
POS_TD, POS_ESO, POS_ETA = 0, 6, 18
ATT_TD, ATT_ESO, ATT_ETA = 21, 27, 39
U_PREV = 42
STATE_SIZE = 46

(N_MASS, N_G, N_JX, N_JY, N_JZ, N_TMIN, N_TMAX, N_TQX, N_TQY, N_TQZ) = range(10)
N_TILT, N_VZMIN, N_COMP_G, N_VEL_MEAS = 10, 11, 12, 13
#: Nonzero: the autopilot closes the vertical loop (ArduCopter's climb-rate thrust); see
#: ``external_vertical``.
N_EXT_VERT = 14
N_NOMINAL = 15

#: Names of the ``internals`` columns, written every step (units as their blocks').
INTERNALS = (
    *(f"{q}_ref_{a}" for q in ("pos", "vel", "acc") for a in "xyz"),
    *(f"eso_{q}_{a}" for q in ("pos", "vel", "dist", "gain") for a in "xyz"),
    *(f"sigma_{a}" for a in "xyz"),
    *(f"v_{a}" for a in "xyz"),
    *(f"cmd_{a}" for a in ("phi", "theta", "psi")),
    *(f"{q}_ref_{a}" for q in ("att", "rate", "angacc") for a in ("phi", "theta", "psi")),
    *(f"eso_{q}_{a}" for q in ("att", "rate", "dist", "gain") for a in ("phi", "theta", "psi")),
    *(f"sigma_{a}" for a in ("phi", "theta", "psi")),
    "sat_tilt",
    "sat_thrust",
    "sat_torque",
)
COLUMN = {name: i for i, name in enumerate(INTERNALS)}
N_INTERNALS = len(INTERNALS)


@dataclasses.dataclass(frozen=True)
class CascadeSpec:
    """Which blocks a cascade uses and their parameters (all arrays float64).

    ``kinds``: (TD, ESO, law) codes for the position and attitude loops;
    ``td`` (2, N_TD_PARAMS), ``eso`` (2, N_ESO_PARAMS), ``law`` (2, 3,
    N_LAW_PARAMS) per loop (and per axis for the law); ``nominal`` the
    controller's model and limits (``nominal_vector``).
    """

    name: str
    kinds: np.ndarray
    td: np.ndarray
    eso: np.ndarray
    law: np.ndarray
    nominal: np.ndarray
    td_from_reference: bool = True


def nominal_vector(
    mass: float,
    gravity: float,
    inertia: tuple[float, float, float],
    thrust_range: tuple[float, float],
    torque_max: tuple[float, float, float],
    tilt_max: float,
    vz_min: float,
    compensate_gravity: bool,
    measured_velocity: bool,
    external_vertical: bool = False,
) -> np.ndarray:
    """Pack the controller's nominal model and limits for the kernel."""
    v = np.zeros(N_NOMINAL)
    v[N_EXT_VERT] = external_vertical
    v[N_MASS], v[N_G] = mass, gravity
    v[N_JX : N_JZ + 1] = inertia
    v[N_TMIN], v[N_TMAX] = thrust_range
    v[N_TQX : N_TQZ + 1] = torque_max
    v[N_TILT], v[N_VZMIN] = tilt_max, vz_min
    v[N_COMP_G], v[N_VEL_MEAS] = compensate_gravity, measured_velocity
    return v


def external_vertical(spec: CascadeSpec) -> CascadeSpec:
    """``spec`` for a vehicle whose autopilot closes the vertical loop itself.

    ArduCopter's SET_ATTITUDE_TARGET without GUID_OPTIONS bit 3 takes a climb rate, not a
    thrust: the thrust the cascade computes is never applied. Left alone, the z ESO sees an
    input that does nothing, the z law drives ``V_z`` down to ``vz_min`` (instead of g) and
    the decoupling (Eq. 14) divides the horizontal accelerations by it: the tilt command sits
    at ``tilt_max``. With this flag ``V_z = g + `` the reference's vertical acceleration
    (what the autopilot's height loop produces while it tracks the climb rate), so the tilt,
    the thrust ``u_T = m |V|`` and the position ESOs' known input match what the vehicle does;
    the z ESO and law still run (logged) but do not act.
    """
    nominal = spec.nominal.copy()
    nominal[N_EXT_VERT] = 1.0
    return dataclasses.replace(spec, nominal=nominal)


#: Batches of at least this many vehicles are stepped on all threads (numba ``prange``);
#: smaller ones in the calling thread: their step is short enough that handing it to the
#: threads costs about what it saves, and much more when other processes contend for the
#: CPUs. Every vehicle is computed alike either way (bit for bit).
PARALLEL_MIN_BATCH = 256

#: Vehicles stepped together: the kernel keeps a block of them in rows, one row of
#: ``LANES`` values per quantity, and runs each stage of the cascade as a loop along the
#: rows, which the compiler vectorises across the vehicles.
LANES = 64
# A block's rows: the controller state, the internals, the inputs, and what one stage
# passes to the next (sin/cos of the measured yaw, the position ESOs' known input, the
# torque limits' flags).
R_STATE, R_INT = 0, STATE_SIZE
R_MEAS = R_INT + N_INTERNALS
R_REF = R_MEAS + 12
R_YAW = R_REF + 4
R_BU = R_YAW + 2
R_LIM = R_BU + 3
ROWS = R_LIM + 3

# The kernel hands the blocks their parameters as tuples (values, not arrays: an array
# passed to a compiled call is reference-counted, and inside a loop those calls keep it
# from vectorising).
assert (N_TD_PARAMS, N_ESO_PARAMS, N_LAW_PARAMS) == (6, 10, 7)


@njit(cache=True, forceinline=True, error_model="numpy")
def _td_params(tdp, r):
    return (tdp[r, 0], tdp[r, 1], tdp[r, 2], tdp[r, 3], tdp[r, 4], tdp[r, 5])


@njit(cache=True, forceinline=True, error_model="numpy")
def _eso_params(esop, r):
    return (
        esop[r, 0], esop[r, 1], esop[r, 2], esop[r, 3], esop[r, 4], esop[r, 5], esop[r, 6],
        esop[r, 7], esop[r, 8], esop[r, 9],
    )  # fmt: skip


@njit(cache=True, forceinline=True, error_model="numpy")
def _law_params(lawp, r, j):
    return (
        lawp[r, j, 0], lawp[r, j, 1], lawp[r, j, 2], lawp[r, j, 3], lawp[r, j, 4],
        lawp[r, j, 5], lawp[r, j, 6],
    )  # fmt: skip


@njit(cache=True, forceinline=True, error_model="numpy")
def _row(r, i):
    return r * LANES + i


@njit(cache=True, forceinline=True, error_model="numpy")
def _td_reach(w, m, kind, p, x_row, v_row):
    reach = 0.0
    for i in range(m):
        reach = max(
            reach,
            td_tail_reach(
                kind, p, load(w, _row(x_row, i)), load(w, _row(x_row + 1, i)),
                load(w, _row(v_row, i)),
            ),
        )  # fmt: skip
    return reach


@njit(cache=True, forceinline=True, error_model="numpy")
def _td_lanes(w, m, kind, p, x_row, v_row, out, dt, tails):
    for i in range(m):
        x1, x2, acc = td_update(
            kind, p, load(w, _row(x_row, i)), load(w, _row(x_row + 1, i)), load(w, _row(v_row, i)),
            dt, tails,
        )  # fmt: skip
        store(w, _row(x_row, i), x1)
        store(w, _row(x_row + 1, i), x2)
        store(w, _row(out, i), x1)
        store(w, _row(out + 3, i), x2)
        store(w, _row(out + 6, i), acc)


@njit(cache=True, forceinline=True, error_model="numpy")
def _td_block(w, m, kind, p, x_row, v_row, out, dt):
    if _td_reach(w, m, kind, p, x_row, v_row) > TANH_RATIONAL_MAX:
        _td_lanes(w, m, kind, p, x_row, v_row, out, dt, True)
    else:
        _td_lanes(w, m, kind, p, x_row, v_row, out, dt, False)


@njit(cache=True, error_model="numpy")
def _td_stage(w, m, kind, p, x_row, v_row, out, dt):
    """One axis's TD for the block: state rows ``x_row``, ``x_row + 1``, input ``v_row``,
    internals (x1, x2, dx2/dt) at ``out``, ``out + 3``, ``out + 6``. A loop per kind, so
    that in each the kind is a constant and the loop vectorises. A block whose sigmoids all
    stay in ``tanh``'s rational range (steady flight) runs without the ``exp`` of its tails:
    the same values, bit for bit."""
    if kind == TD_ISTD:
        _td_block(w, m, TD_ISTD, p, x_row, v_row, out, dt)
    elif kind == TD_HAN:  # no sigmoid, no tails
        _td_lanes(w, m, TD_HAN, p, x_row, v_row, out, dt, False)
    else:
        _td_block(w, m, TD_SIGMOID, p, x_row, v_row, out, dt)


@njit(cache=True, forceinline=True, error_model="numpy")
def _eso_reach(w, m, z_row, y_row):
    reach = 0.0
    for i in range(m):
        reach = max(reach, abs(load(w, _row(z_row, i)) - load(w, _row(y_row, i))))
    return reach


@njit(cache=True, forceinline=True, error_model="numpy")
def _eso_lanes(w, m, kind, p, z_row, y_row, u_row, gain, out, dt, tails):
    for i in range(m):
        z1, z2, z3, L = eso_update(
            kind, p, load(w, _row(z_row, i)), load(w, _row(z_row + 1, i)),
            load(w, _row(z_row + 2, i)), load(w, _row(z_row + 3, i)), load(w, _row(y_row, i)),
            load(w, _row(u_row, i)) / gain, dt, tails,
        )  # fmt: skip
        store(w, _row(z_row, i), z1)
        store(w, _row(z_row + 1, i), z2)
        store(w, _row(z_row + 2, i), z3)
        store(w, _row(z_row + 3, i), L)
        store(w, _row(out + 9, i), z1)
        store(w, _row(out + 12, i), z2)
        store(w, _row(out + 15, i), z3)
        store(w, _row(out + 18, i), L)


@njit(cache=True, forceinline=True, error_model="numpy")
def _eso_block(w, m, kind, p, z_row, y_row, u_row, gain, out, dt):
    if eso_needs_tails(kind, p, _eso_reach(w, m, z_row, y_row)):
        _eso_lanes(w, m, kind, p, z_row, y_row, u_row, gain, out, dt, True)
    else:
        _eso_lanes(w, m, kind, p, z_row, y_row, u_row, gain, out, dt, False)


@njit(cache=True, error_model="numpy")
def _eso_stage(w, m, kind, p, z_row, y_row, u_row, gain, out, dt):
    """One axis's ESO: state rows ``z_row`` .. ``z_row + 3``, measurement ``y_row``, known
    input ``u_row / gain``; internals (z1, z2, z3, L) at ``out + 9`` .. ``out + 18``. A
    VGFESO block whose errors are all inside the linear zone runs without the powers
    outside it: the same values, bit for bit."""
    if kind == ESO_VARIABLE_GAIN:
        _eso_block(w, m, ESO_VARIABLE_GAIN, p, z_row, y_row, u_row, gain, out, dt)
    elif kind == ESO_LINEAR:  # the kinds whose powers (if any) have no zone: always tails
        _eso_lanes(w, m, ESO_LINEAR, p, z_row, y_row, u_row, gain, out, dt, True)
    elif kind == ESO_FINITE_TIME:
        _eso_lanes(w, m, ESO_FINITE_TIME, p, z_row, y_row, u_row, gain, out, dt, True)
    else:
        _eso_lanes(w, m, ESO_FIXED_TIME, p, z_row, y_row, u_row, gain, out, dt, True)


@njit(cache=True, forceinline=True, error_model="numpy")
def _law_lanes(w, m, kind, p, eta_row, y_row, vel_row, use_meas, out, a_row, flag_row, scale, dt):
    inertia, limit = scale
    for i in range(m):
        e = load(w, _row(out, i)) - load(w, _row(y_row, i))
        rate = select(use_meas, load(w, _row(vel_row, i)), load(w, _row(out + 12, i)))
        acc, sigma, eta = law_update(
            kind, p, load(w, _row(eta_row, i)), e, load(w, _row(out + 3, i)) - rate,
            load(w, _row(out + 6, i)), load(w, _row(out + 15, i)), dt,
        )  # fmt: skip
        store(w, _row(eta_row, i), eta)
        store(w, _row(out + 21, i), sigma)
        wanted = inertia * acc
        applied = sat(wanted, -limit, limit)
        store(w, _row(a_row, i), applied)
        store(w, _row(flag_row, i), select(applied != wanted, 1.0, 0.0))


@njit(cache=True, error_model="numpy")
def _law_stage(w, m, kind, p, eta_row, y_row, vel_row, use_meas, out, a_row, flag_row, scale, dt):
    """One axis's law on its TD's and ESO's internals at ``out``: ``inertia * acc``
    (``scale = (inertia, limit)``) clipped to ``+-limit`` into ``a_row``, whether it was
    clipped into ``flag_row``."""
    if kind == LAW_SUPER_TWISTING:
        _law_lanes(
            w, m, LAW_SUPER_TWISTING, p, eta_row, y_row, vel_row, use_meas, out, a_row, flag_row,
            scale, dt,
        )  # fmt: skip
    else:
        _law_lanes(
            w, m, LAW_PD, p, eta_row, y_row, vel_row, use_meas, out, a_row, flag_row, scale, dt
        )


@njit(cache=True, error_model="numpy")
def _known_thrust_input(w, m, mass, g_comp):
    """The position ESOs' known input, what the last thrust does at the measured attitude,
    and sin/cos of the measured yaw for the decoupling."""
    for i in range(m):
        sf, cf = sincos(load(w, _row(R_MEAS + 6, i)))
        st, ct = sincos(load(w, _row(R_MEAS + 7, i)))
        sp, cp = sincos(load(w, _row(R_MEAS + 8, i)))
        store(w, _row(R_YAW, i), sp)
        store(w, _row(R_YAW + 1, i), cp)
        a_cmd = load(w, _row(U_PREV, i)) / mass
        store(w, _row(R_BU, i), (cf * st * cp + sf * sp) * a_cmd)
        store(w, _row(R_BU + 1, i), (cf * st * sp - sf * cp) * a_cmd)
        store(w, _row(R_BU + 2, i), cf * ct * a_cmd - g_comp)


@njit(cache=True, error_model="numpy")
def _decouple(w, m, nom, g_comp, tan_tilt):
    """Eqs. 13-14 for the block: the position laws' accelerations -> thrust and the
    attitude command."""
    mass, g = nom[N_MASS], nom[N_G]
    # With the autopilot holding the height (its own loop on a climb rate), the thrust it
    # applies produces the reference's vertical acceleration, so the tilt (and the thrust
    # the position ESOs assume) follow from that, not from the z law.
    ext = nom[N_EXT_VERT] != 0.0
    for i in range(m):
        vz = select(ext, load(w, _row(R_INT + 8, i)) + g, load(w, _row(R_INT + 26, i)) + g_comp)
        store(w, _row(R_INT + 26, i), vz)
        u_t, phi_d, theta_d, tilt_limited = thrust_and_attitude_sc(
            load(w, _row(R_INT + 24, i)), load(w, _row(R_INT + 25, i)), vz,
            load(w, _row(R_YAW, i)), load(w, _row(R_YAW + 1, i)), mass, nom[N_VZMIN], tan_tilt,
        )  # fmt: skip
        u_sat = sat(u_t, nom[N_TMIN], nom[N_TMAX])
        store(w, _row(R_INT + 27, i), phi_d)
        store(w, _row(R_INT + 28, i), theta_d)
        store(w, _row(R_INT + 29, i), load(w, _row(R_REF + 3, i)))
        store(w, _row(U_PREV, i), u_sat)
        store(w, _row(R_INT + 54, i), select(tilt_limited, 1.0, 0.0))
        store(w, _row(R_INT + 55, i), select(u_sat != u_t, 1.0, 0.0))


@njit(cache=True, error_model="numpy")
def _torque_flags(w, m):
    for i in range(m):
        clipped = (
            load(w, _row(R_LIM, i)) + load(w, _row(R_LIM + 1, i)) + load(w, _row(R_LIM + 2, i))
        )
        store(w, _row(R_INT + 56, i), select(clipped > 0.0, 1.0, 0.0))


@njit(cache=True, error_model="numpy")
def _cascade_block(lo, kinds, tdp, esop, lawp, nom, tan_tilt, ref, meas, dt, wrench, w):
    """Step vehicles ``lo`` .. ``lo + LANES - 1`` (those there are) through both loops: their
    rows ``w`` (ROWS * LANES) hold their state and internals from step to step."""
    m = min(LANES, meas.shape[0] - lo)
    for i in range(m):
        for k in range(12):
            w[_row(R_MEAS + k, i)] = meas[lo + i, k]
        for k in range(4):
            w[_row(R_REF + k, i)] = ref[lo + i, k]
    g_comp = nom[N_G] if nom[N_COMP_G] != 0.0 else 0.0
    use_meas = nom[N_VEL_MEAS] != 0.0
    _known_thrust_input(w, m, nom[N_MASS], g_comp)
    td_pos, eso_pos = _td_params(tdp, 0), _eso_params(esop, 0)
    for j in range(3):
        out = R_INT + j
        _td_stage(w, m, kinds[0], td_pos, POS_TD + 2 * j, R_REF + j, out, dt)
        _eso_stage(w, m, kinds[1], eso_pos, POS_ESO + 4 * j, R_MEAS + j, R_BU + j, 1.0, out, dt)
        _law_stage(
            w, m, kinds[2], _law_params(lawp, 0, j), POS_ETA + j, R_MEAS + j, R_MEAS + 3 + j,
            use_meas, out, R_INT + 24 + j, R_LIM + j, (1.0, np.inf), dt,
        )  # fmt: skip
    _decouple(w, m, nom, g_comp, tan_tilt)
    td_att, eso_att = _td_params(tdp, 1), _eso_params(esop, 1)
    for j in range(3):
        out, torque, inertia = R_INT + 30 + j, U_PREV + 1 + j, nom[N_JX + j]
        _td_stage(w, m, kinds[3], td_att, ATT_TD + 2 * j, R_INT + 27 + j, out, dt)
        _eso_stage(
            w, m, kinds[4], eso_att, ATT_ESO + 4 * j, R_MEAS + 6 + j, torque, inertia, out, dt
        )
        _law_stage(
            w, m, kinds[5], _law_params(lawp, 1, j), ATT_ETA + j, R_MEAS + 6 + j, R_MEAS + 9 + j,
            use_meas, out, torque, R_LIM + j, (inertia, nom[N_TQX + j]), dt,
        )  # fmt: skip
    _torque_flags(w, m)
    for i in range(m):
        for k in range(4):
            wrench[lo + i, k] = w[_row(U_PREV + k, i)]


@njit(cache=True, parallel=True, error_model="numpy")
def cascade_batch(kinds, tdp, esop, lawp, nom, rows, ref, meas, dt, wrench):
    """Step every vehicle's cascade by ``dt``: ``ref`` (N, 4) = (x, y, z, psi) desired,
    ``meas`` (N, 12) the plant state; writes ``wrench`` (N, 4). ``rows`` (blocks, ROWS *
    LANES): each block's state, internals and scratch, vehicle ``i`` in lane ``i % LANES``
    of block ``i // LANES``.

    One vehicle and N vehicles run the same blocks; from ``PARALLEL_MIN_BATCH`` vehicles
    on, the blocks are shared out among the threads.
    """
    n = meas.shape[0]
    blocks = (n + LANES - 1) // LANES
    tan_tilt = math.tan(nom[N_TILT])
    if n < PARALLEL_MIN_BATCH:
        for b in range(blocks):
            _cascade_block(
                b * LANES, kinds, tdp, esop, lawp, nom, tan_tilt, ref, meas, dt, wrench, rows[b]
            )
    else:
        for b in prange(blocks):
            _cascade_block(
                b * LANES, kinds, tdp, esop, lawp, nom, tan_tilt, ref, meas, dt, wrench, rows[b]
            )


def _readable(value: np.ndarray, buffer: np.ndarray) -> np.ndarray:
    """``value`` itself if the kernel can read it as it is (an aligned, writeable, C-ordered
    float64 array of the buffer's shape: the type the kernel is compiled for), else ``value``
    copied into ``buffer``. The kernel only reads it."""
    if (
        type(value) is np.ndarray
        and value.shape == buffer.shape
        and value.dtype == np.float64
        and value.flags.c_contiguous
        and value.flags.writeable
        and value.flags.aligned
    ):
        return value
    buffer[:] = value
    return buffer


class CascadeController:
    """The cascade for one vehicle (``batch=None``) or N vehicles, stepped on data timestamps.

    ``step(reference, state, dt)`` takes the desired ``(x, y, z, psi)`` (4,)
    or (N, 4) and the measured state (12,) or (N, 12) and returns the wrench
    ``[u_T, tau_phi, tau_theta, tau_psi]``. Everything a log needs is in
    ``internals`` (columns ``INTERNALS``) after each step.
    """

    def __init__(self, spec: CascadeSpec, batch: int | None = None) -> None:
        for name, arr, shape in (
            ("td", spec.td, (2, N_TD_PARAMS)),
            ("eso", spec.eso, (2, N_ESO_PARAMS)),
            ("law", spec.law, (2, 3, N_LAW_PARAMS)),
        ):
            if arr.shape != shape:
                raise ValueError(f"CascadeSpec.{name} must have shape {shape}, got {arr.shape}")
        self.spec = spec
        self.batch = batch
        n = 1 if batch is None else batch
        self._ref = np.zeros((n, 4))
        self._meas = np.zeros((n, 12))
        self._wrench = np.zeros((n, 4))
        self._rows = np.zeros(((n + LANES - 1) // LANES, ROWS * LANES))

    def reset(
        self,
        state: np.ndarray,
        reference: np.ndarray,
        reference_rate: np.ndarray | None = None,
    ) -> None:
        """Start the TDs on the reference (or at zero, ``td_from_reference=False``), the
        ESOs on the measured state with a zero disturbance estimate, thrust at hover."""
        st = np.broadcast_to(np.asarray(state, dtype=float), self._meas.shape)
        ref = np.broadcast_to(np.asarray(reference, dtype=float), self._ref.shape)
        rate = np.zeros_like(ref) if reference_rate is None else reference_rate
        rate = np.broadcast_to(np.asarray(rate, dtype=float), self._ref.shape)
        s = np.zeros((len(self._meas), STATE_SIZE))
        if self.spec.td_from_reference:
            s[:, POS_TD : POS_TD + 6 : 2] = ref[:, :3]
            s[:, POS_TD + 1 : POS_TD + 6 : 2] = rate[:, :3]
            s[:, ATT_TD : ATT_TD + 6 : 2] = st[:, 6:9]
            s[:, ATT_TD + 4] = ref[:, 3]
            s[:, ATT_TD + 5] = rate[:, 3]
        s[:, POS_ESO : POS_ESO + 12 : 4] = st[:, 0:3]
        s[:, POS_ESO + 1 : POS_ESO + 12 : 4] = st[:, 3:6]
        s[:, ATT_ESO : ATT_ESO + 12 : 4] = st[:, 6:9]
        s[:, ATT_ESO + 1 : ATT_ESO + 12 : 4] = st[:, 9:12]
        for loop, base in enumerate((POS_ESO, ATT_ESO)):
            if self.spec.kinds[3 * loop + 1] == ESO_VARIABLE_GAIN:
                s[:, base + 3 : base + 12 : 4] = max(self.spec.eso[loop, 3], self.spec.eso[loop, 4])
        s[:, U_PREV] = self.spec.nominal[N_MASS] * self.spec.nominal[N_G]
        self._rows[:] = 0.0
        lanes = self._lanes(R_STATE, STATE_SIZE)
        padded = np.zeros((lanes.shape[0] * LANES, STATE_SIZE))
        padded[: len(s)] = s
        lanes[:] = padded.reshape(lanes.shape[0], LANES, STATE_SIZE).transpose(0, 2, 1)

    def restart_observers(self, state: np.ndarray) -> None:
        """After a hole in the data: both ESOs restart on the measured ``state`` (their
        z1, z2 set to the measured positions/angles and rates), keeping their disturbance
        estimates z3 and gains; the TDs and laws go on from where they were."""
        st = np.broadcast_to(np.asarray(state, dtype=float), self._meas.shape)
        lanes = self._lanes(R_STATE, STATE_SIZE)
        block, lane = np.divmod(np.arange(len(st)), LANES)
        for base, first in ((POS_ESO, 0), (ATT_ESO, 6)):
            for axis in range(3):
                lanes[block, base + 4 * axis, lane] = st[:, first + axis]
                lanes[block, base + 4 * axis + 1, lane] = st[:, first + 3 + axis]

    def _lanes(self, first: int, count: int) -> np.ndarray:
        """Rows ``first`` .. ``first + count - 1`` of every block: a (blocks, count, LANES) view."""
        return self._rows.reshape(-1, ROWS, LANES)[:, first : first + count, :]

    def _per_vehicle(self, first: int, count: int) -> np.ndarray:
        """Those rows as (count,) for one vehicle (a view) or (N, count) for a batch (a copy)."""
        lanes = self._lanes(first, count)
        if self.batch is None:
            return lanes[0, :, 0]
        return lanes.transpose(0, 2, 1).reshape(-1, count)[: len(self._meas)]

    def step(self, reference: np.ndarray, state: np.ndarray, dt: float) -> np.ndarray:
        """One control step of ``dt`` seconds (> 0); returns the wrench (a view, copy to keep)."""
        if not dt > 0.0:
            raise ValueError(f"dt must be > 0, got {dt}")
        if self.batch is None:
            self._ref[:] = reference
            self._meas[:] = state
            ref, meas = self._ref, self._meas
        else:  # a large batch's arrays are read in place when they can be (no copy a step)
            ref, meas = _readable(reference, self._ref), _readable(state, self._meas)
        sp = self.spec
        cascade_batch(
            sp.kinds,
            sp.td,
            sp.eso,
            sp.law,
            sp.nominal,
            self._rows,
            ref,
            meas,
            dt,
            self._wrench,
        )
        return self._wrench[0] if self.batch is None else self._wrench

    @property
    def internals(self) -> np.ndarray:
        """Per-step internals, (K,) or (N, K) (a copy for a batch, taken when asked);
        column names in ``INTERNALS``."""
        return self._per_vehicle(R_INT, N_INTERNALS)

    @property
    def state(self) -> np.ndarray:
        """The controller's state, (STATE_SIZE,) or (N, STATE_SIZE) (a copy for a batch)."""
        return self._per_vehicle(R_STATE, STATE_SIZE)
