"""The companion's frame conversions (adrc_companion.frames), independent of sitl_mock's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from adrc_companion import frames
from adrc_companion.link.setpoints import Normalisation, ThrustModel

RNG = np.random.default_rng(7)


def random_state() -> np.ndarray:
    s = RNG.uniform(-1, 1, 12)
    s[6:8] = RNG.uniform(-0.6, 0.6, 2)
    s[8] = RNG.uniform(-3, 3)
    return s


@pytest.mark.parametrize("k", range(20))
def test_state_round_trip_through_ned_and_odometry(k):
    s = random_state()
    ned = frames.ned_from_state(s)
    back = frames.state_from_ned(ned["position"], ned["velocity"], tuple(ned["euler"]),
                                 ned["rates"])  # fmt: skip
    np.testing.assert_allclose(back, s, atol=1e-12)
    v_body = frames.dcm_from_quat(ned["q"]).T @ ned["velocity"]
    back = frames.state_from_odometry(ned["position"], ned["q"], v_body, ned["rates"])
    np.testing.assert_allclose(back, s, atol=1e-12)


def test_odometry_velocity_is_turned_by_the_dcm_of_a_non_unit_quaternion():
    q = frames.quat_from_euler(0.3, -0.2, 1.1) * 1.003  # float32 telemetry is not unit
    v_body = np.array([0.7, -0.4, 0.2])
    state = frames.state_from_odometry([0.0, 0.0, 0.0], q, v_body, [0.0, 0.0, 0.0])
    np.testing.assert_allclose(frames.flip(state[3:6]), frames.dcm_from_quat(q) @ v_body,
                               rtol=0, atol=1e-15)  # fmt: skip


def test_quaternion_is_w_x_y_z_and_round_trips():
    q = frames.quat_from_euler(0.0, 0.0, math.pi / 2)  # yaw 90 deg about NED down
    np.testing.assert_allclose(q, [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    for _ in range(20):
        e = (RNG.uniform(-1, 1), RNG.uniform(-1, 1), RNG.uniform(-3, 3))
        np.testing.assert_allclose(frames.euler_from_quat(frames.quat_from_euler(*e)), e,
                                   atol=1e-12)  # fmt: skip
    # float32-rounded quaternions are renormalised
    q32 = np.float32(frames.quat_from_euler(0.1, 0.2, 0.3)).astype(float) * 1.001
    np.testing.assert_allclose(frames.euler_from_quat(q32), (0.1, 0.2, 0.3), atol=1e-6)


def test_gravity_and_up():
    # NED z down is paper z up with the sign flipped: 1 m above ground is z_ned = -1.
    s = frames.state_from_ned(np.array([0, 0, -1.0]), np.array([0, 0, -0.5]), (0, 0, 0),
                              np.zeros(3))  # fmt: skip
    assert s[2] == 1.0 and s[5] == 0.5  # up, climbing
    g_world = np.array([0, 0, -9.81])  # paper: gravity along -z
    assert frames.flip(g_world)[2] == 9.81  # NED: gravity along +z (down)


def test_positive_thrust_climbs_on_the_wire():
    norm = Normalisation.from_params({"MOCK_THR_FS": 32.373, "MPC_THR_HOVER": 0.5}, 16.19,
                                     (2, 2, 0.5), 40.0)  # fmt: skip
    controls, sat, ok = norm.actuator_controls(np.array([20.0, 0, 0, 0]))
    assert ok and not sat.any()
    assert controls[3] == pytest.approx(20.0 / 32.373)  # throttle up: more than hover
    assert controls[3] > norm.thrust.normalise(16.19) - 1e-9 or controls[3] > 0.5


def test_positive_roll_command_rolls_right_and_yaw_sign():
    # Paper phi > 0 is a roll about +x (forward): right side down, as FRD roll > 0.
    roll, pitch, yaw = frames.ned_euler_from_paper(0.2, 0.1, 0.3)
    assert roll == 0.2 and pitch == -0.1 and yaw == -0.3
    norm = Normalisation.from_params({"MOCK_THR_FS": 32.0}, 16.0, (2, 2, 0.5), 40.0)
    c, _, _ = norm.actuator_controls(np.array([16.0, 0.5, 0.5, 0.1]))
    assert c[0] == pytest.approx(0.25)  # tau_phi > 0 -> FRD roll torque > 0 (rolls right)
    assert c[1] == pytest.approx(-0.25)  # tau_theta (about +y left) -> FRD pitch < 0
    assert c[2] == pytest.approx(-0.2)  # tau_psi (about +z up) -> FRD yaw < 0
    # Inverse: what the vehicle applies
    w = norm.wrench_from_controls(c)
    np.testing.assert_allclose(w, [16.0, 0.5, 0.5, 0.1], rtol=1e-6)
    # Yaw: psi = +90 deg (towards west) is NED yaw -90 deg.
    q = frames.attitude_quaternion(0.0, 0.0, math.pi / 2)
    assert frames.euler_from_quat(q)[2] == pytest.approx(-math.pi / 2)


def test_body_rates_eq2_inverse():
    for _ in range(20):
        phi, theta = RNG.uniform(-0.7, 0.7, 2)
        eta = RNG.uniform(-2, 2, 3)
        np.testing.assert_allclose(
            frames.euler_rates(phi, theta, frames.body_rates(phi, theta, eta)), eta, atol=1e-12
        )


def test_thrust_model_hover_point_and_saturation_reported():
    tm = ThrustModel(hover=0.4, weight=16.0, full_scale=40.0)
    assert tm.normalise(16.0) == pytest.approx(0.4)
    assert tm.normalise(40.0) == pytest.approx(1.0)
    assert tm.newtons(tm.normalise(25.0)) == pytest.approx(25.0)
    norm = Normalisation(40.0, (2, 2, 0.5), tm)
    u, sat, ok = norm.thrust_normalised(50.0)
    assert u == 1.0 and sat and ok
    u, sat, ok = norm.thrust_normalised(float("nan"))
    assert not ok
