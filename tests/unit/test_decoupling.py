"""Nonlinear decoupling, Eqs. 13-14: thrust/attitude <-> virtual acceleration V."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from adrc_companion.control.decoupling import thrust_and_attitude, virtual_acceleration

MASS = 1.65
G = 9.81


def rotation(phi, theta, psi):
    """R_b^e for the ZYX Euler angles (body FLU -> z-up world)."""
    rx = np.array(
        [[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]]
    )
    ry = np.array(
        [[math.cos(theta), 0, math.sin(theta)], [0, 1, 0], [-math.sin(theta), 0, math.cos(theta)]]
    )
    rz = np.array(
        [[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]]
    )
    return rz @ ry @ rx


def samples():
    grid = itertools.product(
        np.linspace(5.0, 30.0, 4),
        np.linspace(-0.5, 0.5, 5),
        np.linspace(-0.5, 0.5, 5),
        np.linspace(-math.pi, math.pi, 7),
    )
    rng = np.random.default_rng(0)
    random = zip(
        rng.uniform(5, 30, 200),
        rng.uniform(-0.5, 0.5, 200),
        rng.uniform(-0.5, 0.5, 200),
        rng.uniform(-math.pi, math.pi, 200),
        strict=True,
    )
    return [*grid, *random]


def test_virtual_acceleration_is_rotated_thrust():
    """Eq. 13 (with C_phi in V_y): V = R_b^e(phi, theta, psi) [0, 0, u_T / m], to 1e-12."""
    for u_t, phi, theta, psi in samples()[::7]:
        v = np.array(virtual_acceleration(u_t, phi, theta, psi, MASS))
        expected = rotation(phi, theta, psi) @ np.array([0.0, 0.0, u_t / MASS])
        np.testing.assert_allclose(v, expected, rtol=0, atol=1e-12)


def test_round_trip_thrust_and_angles():
    """u_T in [5, 30] N, roll/pitch in [-0.5, 0.5], yaw in [-pi, pi] (grid of 700 + 200 random):
    Eq. 13 then Eq. 14 (vz_min = 1e-6, tilt_max = 1.5) gives back u_T, phi, theta to 1e-9."""
    for u_t, phi, theta, psi in samples():
        vx, vy, vz = virtual_acceleration(u_t, phi, theta, psi, MASS)
        u2, phi2, theta2, limited = thrust_and_attitude(vx, vy, vz, psi, MASS, 1e-6, 1.5)
        assert not limited
        assert u2 == pytest.approx(u_t, abs=1e-9)
        assert phi2 == pytest.approx(phi, abs=1e-9)
        assert theta2 == pytest.approx(theta, abs=1e-9)


def test_hover_demand_is_level_hover_thrust():
    u_t, phi, theta, limited = thrust_and_attitude(0.0, 0.0, G, 0.7, MASS, 1.0, 0.6)
    assert (u_t, phi, theta, limited) == (MASS * G, 0.0, 0.0, False)


def test_horizontal_demand_signs_in_flu():
    """z-up world, FLU body, psi = 0: +x acceleration needs theta > 0 (pitch about +y tilts the
    thrust to +x), +y acceleration needs phi < 0 (roll about +x tilts the thrust to -y)."""
    _, phi, theta, _ = thrust_and_attitude(1.0, 0.0, G, 0.0, MASS, 1.0, 0.6)
    assert theta > 0.0
    assert phi == 0.0
    _, phi, theta, _ = thrust_and_attitude(0.0, 1.0, G, 0.0, MASS, 1.0, 0.6)
    assert phi < 0.0
    assert theta == 0.0


@pytest.mark.parametrize("psi", [0.0, 1.0, -2.5])
@pytest.mark.parametrize(("vx", "vy"), [(20.0, 0.0), (-8.0, 15.0), (3.0, -30.0)])
def test_tilt_limited_to_tilt_max(vx, vy, psi):
    """A horizontal demand beyond tan(tilt_max) V_z is scaled (same direction, same V_z) so the
    thrust tilt acos(cos phi cos theta) equals tilt_max (to 1e-12); the flag is set."""
    vz, tilt_max = G, 0.6
    u_t, phi, theta, limited = thrust_and_attitude(vx, vy, vz, psi, MASS, 1.0, tilt_max)
    assert limited
    tilt = math.acos(math.cos(phi) * math.cos(theta))
    assert tilt == pytest.approx(tilt_max, abs=1e-12)
    achieved = np.array(virtual_acceleration(u_t, phi, theta, psi, MASS))
    assert achieved[2] == pytest.approx(vz, abs=1e-12)
    horizontal = achieved[:2]
    demanded = np.array([vx, vy])
    assert np.linalg.norm(horizontal) == pytest.approx(vz * math.tan(tilt_max), rel=1e-12)
    cosine = horizontal @ demanded / (np.linalg.norm(horizontal) * np.linalg.norm(demanded))
    assert cosine == pytest.approx(1.0, abs=1e-12)


def test_tilt_just_inside_limit_is_not_flagged():
    vz, tilt_max = G, 0.6
    vx = 0.999 * vz * math.tan(tilt_max)
    _, _phi, theta, limited = thrust_and_attitude(vx, 0.0, vz, 0.0, MASS, 1.0, tilt_max)
    assert not limited
    assert theta == pytest.approx(math.atan2(vx, vz), abs=1e-15)


@pytest.mark.parametrize("vz", [0.5, 0.0, -3.0, -50.0])
def test_vz_below_floor_is_raised_and_flagged(vz):
    """V_z < vz_min is replaced by vz_min: level attitude, thrust m vz_min, flag set."""
    vz_min = 1.0
    u_t, phi, theta, limited = thrust_and_attitude(0.0, 0.0, vz, 0.3, MASS, vz_min, 0.6)
    assert limited
    assert u_t == pytest.approx(MASS * vz_min, rel=1e-15)
    assert phi == 0.0
    assert theta == 0.0


def test_vz_floor_also_bounds_tilt():
    """With V_z raised to vz_min the tilt bound uses the raised V_z (not a negative one)."""
    u_t, _phi, theta, limited = thrust_and_attitude(5.0, 0.0, -2.0, 0.0, MASS, 1.0, 0.6)
    assert limited
    assert theta == pytest.approx(0.6, abs=1e-12)
    assert u_t == pytest.approx(MASS / math.cos(0.6), rel=1e-12)


@pytest.mark.parametrize("vz_min", [1.0, 1e-9])
def test_zero_demand_no_division_by_zero(vz_min):
    u_t, phi, theta, limited = thrust_and_attitude(0.0, 0.0, 0.0, 0.0, MASS, vz_min, 0.6)
    assert all(math.isfinite(x) for x in (u_t, phi, theta))
    assert limited
    assert u_t == pytest.approx(MASS * vz_min, rel=1e-12)
    assert (phi, theta) == (0.0, 0.0)
