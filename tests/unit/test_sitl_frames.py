"""The paper (NWU/FLU, Euler rates) <-> MAVLink (NED/FRD, quaternions) conversions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl_mock.config import VehicleConfig
from sitl_mock.frames import (
    NedState,
    body_rates_from_euler_rates,
    dcm_to_quat,
    euler_rates_from_body_rates,
    euler_to_quat,
    flip,
    ned_to_plant,
    plant_to_ned,
    quat_to_dcm,
    quat_to_euler,
    wrench_frd_to_flu,
)
from sitl_mock.plant import QuadrotorPlant

RNG = np.random.default_rng(3)


def random_state() -> np.ndarray:
    s = RNG.uniform(-1, 1, 12)
    s[6:9] = RNG.uniform([-1.2, -1.2, -3.0], [1.2, 1.2, 3.0])
    return s


def test_state_round_trip():
    for _ in range(200):
        s = random_state()
        np.testing.assert_allclose(ned_to_plant(plant_to_ned(s)), s, atol=1e-12)


def test_quaternion_round_trips():
    for _ in range(200):
        roll, pitch, yaw = RNG.uniform([-3, -1.5, -3], [3, 1.5, 3])
        q = euler_to_quat(roll, pitch, yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_to_euler(q), (roll, pitch, yaw), atol=1e-9)
        q2 = dcm_to_quat(quat_to_dcm(q))
        np.testing.assert_allclose(q2 * np.sign(q2[0]), q * np.sign(q[0]), atol=1e-12)


def test_attitude_matches_the_paper_rotation():
    # Paper Eq. 9: thrust direction in NWU is the third column of Rz(psi) Ry(theta) Rx(phi).
    phi, theta, psi = 0.3, -0.2, 1.1
    ned = plant_to_ned(np.array([0, 0, 0, 0, 0, 0, phi, theta, psi, 0, 0, 0.0]))
    thrust_nwu = np.array(
        [
            math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
            math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
            math.cos(phi) * math.cos(theta),
        ]
    )
    up_body_in_ned = quat_to_dcm(ned.q) @ np.array([0.0, 0.0, -1.0])  # -z FRD is "up"
    np.testing.assert_allclose(up_body_in_ned, flip(thrust_nwu), atol=1e-12)


def test_body_rates_eq2_and_inverse():
    for _ in range(100):
        phi, theta = RNG.uniform(-1.2, 1.2, 2)
        rates = RNG.uniform(-2, 2, 3)
        omega = body_rates_from_euler_rates(phi, theta, *rates)
        np.testing.assert_allclose(euler_rates_from_body_rates(phi, theta, *omega), rates)
    # Level: body rates are the Euler rates; FRD flips pitch and yaw.
    ned = plant_to_ned(np.array([0, 0, 0, 0, 0, 0, 0, 0, 0, 0.1, 0.2, 0.3]))
    np.testing.assert_allclose(ned.rates, [0.1, -0.2, -0.3])


def test_gravity_and_positive_thrust_climbs():
    plant = QuadrotorPlant(VehicleConfig())
    for _ in range(100):
        plant.step(np.zeros(4), 0.0, 1e-3)
    falling = plant_to_ned(plant.state)
    assert falling.position[2] > 0 and falling.velocity[2] > 0  # gravity is +z NED
    plant.reset()
    for _ in range(100):
        plant.step(wrench_frd_to_flu(2 * 1.65 * 9.81, np.zeros(3)), 0.0, 1e-3)
    assert plant_to_ned(plant.state).position[2] < 0  # positive thrust climbs: NED z decreases


@pytest.mark.parametrize(
    ("axis", "sign_check"),
    [
        (0, lambda e: e[0] > 0),  # positive roll torque (FRD x) rolls right
        (1, lambda e: e[1] > 0),  # positive pitch torque (FRD y) pitches nose up
        (2, lambda e: e[2] > 0),  # positive yaw torque (FRD z, down) turns clockwise: N -> E
    ],
)
def test_torque_signs(axis, sign_check):
    plant = QuadrotorPlant(VehicleConfig())
    plant.reset(np.array([0, 0, 10.0, 0, 0, 0, 0, 0, 0, 0, 0, 0]))
    torque = np.zeros(3)
    torque[axis] = 0.05
    for _ in range(200):
        plant.step(wrench_frd_to_flu(1.65 * 9.81, torque), 0.0, 1e-3)
    ned = plant_to_ned(plant.state)
    assert sign_check(ned.euler)
    assert sign_check(ned.rates)


def test_right_roll_moves_east():
    plant = QuadrotorPlant(VehicleConfig())
    q_ned = euler_to_quat(0.2, 0.0, 0.0)  # rolled right in NED/FRD
    s = ned_to_plant(NedState(np.zeros(3), np.zeros(3), quat_to_euler(q_ned), q_ned, np.zeros(3)))
    s[2] = 10.0
    plant.reset(s)
    for _ in range(300):
        plant.step(np.array([1.65 * 9.81 / math.cos(0.2), 0, 0, 0]), 0.0, 1e-3)
    assert plant_to_ned(plant.state).velocity[1] > 0  # east
