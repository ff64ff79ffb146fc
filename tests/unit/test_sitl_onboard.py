"""PX4-like onboard loops, thrust curve, actuator normalisation and the commander."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from sitl_mock.autopilot import denormalise
from sitl_mock.config import VehicleConfig
from sitl_mock.frames import euler_to_quat, quat_to_euler
from sitl_mock.modes import Mode, custom_mode, mode_from_custom, px4_custom_mode
from sitl_mock.onboard import (
    AttitudeControl,
    AttitudeGains,
    PositionSetpoint,
    RateControl,
    RateGains,
    ThrustCurve,
    attitude_from_thrust_vector,
)
from sitl_mock.params import ParamTable
from sitl_mock.setpoints import AttitudeSetpoint
from sitl_mock.simulation import Simulation
from sitl_mock.vehicle import ACCEPTED, REJECTED, Vehicle

VC = VehicleConfig()


def world(flavour: str = "px4") -> tuple[ParamTable, Vehicle, Simulation]:
    params = ParamTable(flavour, VC.mass, VC.gravity, VC.max_rotor_thrust)
    commander = Vehicle(params, flavour)
    return params, commander, Simulation(VC, None, params, commander)


def test_thrust_curve_hover_and_inverse():
    curve = ThrustCurve(hover=0.4, weight=16.0, full_scale=40.0)
    assert curve.newtons(0.4) == pytest.approx(16.0)
    assert curve.newtons(1.0) == pytest.approx(40.0) and curve.newtons(2.0) == pytest.approx(40.0)
    for u in np.linspace(0, 1, 11):
        assert curve.normalised(curve.newtons(u)) == pytest.approx(u)


def test_denormalise_is_exact_frd_to_flu():
    params = ParamTable("px4", VC.mass, VC.gravity, VC.max_rotor_thrust)
    w = denormalise(np.array([0.5, -0.25, 0.1, 0.5]), params)
    np.testing.assert_array_equal(w, [0.5 * 2 * VC.mass * VC.gravity, 1.0, 0.5, -0.05])
    assert params["MOCK_THR_FS"] == pytest.approx(2 * VC.mass * VC.gravity)


def test_rate_control_pushes_towards_setpoint_and_saturates():
    rc = RateControl(RateGains((1.0, 1.0, 1.0), (0.5,) * 3, (0.0,) * 3, (0.3,) * 3))
    u = rc.step(np.array([1.0, -1.0, 0.0]), np.zeros(3), 1e-3, landed=False)
    assert u[0] > 0 > u[1] and u[2] == 0
    assert np.all(np.abs(rc.step(np.full(3, 100.0), np.zeros(3), 1e-3, False)) <= 1.0)


def test_attitude_control_error_direction():
    ac = AttitudeControl(AttitudeGains((6.5, 6.5, 2.8), (3.8, 3.8, 3.5)))
    rate = ac.step(euler_to_quat(0, 0, 0), euler_to_quat(0.1, -0.1, 0.2))
    assert rate[0] > 0 and rate[1] < 0 and rate[2] > 0


def test_thrust_vector_to_attitude():
    q = attitude_from_thrust_vector(np.array([0.1, 0.0, -1.0]), 0.0)  # accelerate north
    roll, pitch, yaw = quat_to_euler(q)
    assert pitch < 0 and roll == pytest.approx(0.0, abs=1e-12) and yaw == pytest.approx(0.0)


def test_takeoff_hold_and_land_disarms():
    _, commander, sim = world()
    assert commander.arm(0.0, sim.nav) == ACCEPTED
    assert commander.takeoff(0.0, sim.nav, None) == ACCEPTED
    sim.advance(6_000_000)
    assert commander.mode is Mode.HOLD and sim.ned.position[2] == pytest.approx(-2.5, abs=0.2)
    assert commander.disarm(sim.t, sim.nav) == REJECTED  # in the air
    assert commander.set_mode(Mode.LAND, sim.t, sim.nav) == ACCEPTED
    sim.advance(sim.t_us + 9_000_000)
    assert not commander.armed and sim.nav.landed


def test_offboard_needs_a_second_of_setpoints_then_loss_failsafe():
    params, commander, sim = world()
    commander.arm(0.0, sim.nav)
    assert commander.set_mode(Mode.OFFBOARD, 0.0, sim.nav) == REJECTED
    sp = AttitudeSetpoint(euler_to_quat(0, 0, 0), np.full(3, np.nan), 0.6)
    for _ in range(12):
        commander.setpoint(sp, sim.t)
        sim.advance(sim.t_us + 100_000)
    assert commander.set_mode(Mode.OFFBOARD, sim.t, sim.nav) == ACCEPTED
    sim.advance(sim.t_us + 500_000)
    assert commander.mode is Mode.OFFBOARD and sim.ned.position[2] < -0.1
    params.set("COM_OBL_RC_ACT", 4)  # land
    sim.advance(sim.t_us + 1_500_000)
    assert commander.mode is Mode.LAND


def test_arming_refused_when_unsafe():
    _, commander, sim = world()
    assert commander.set_mode(Mode.LAND, 0.0, sim.nav) == ACCEPTED
    assert commander.arm(0.0, sim.nav) == REJECTED
    assert commander.set_mode(Mode.MANUAL, 0.0, sim.nav) == REJECTED


def test_position_setpoint_flies_there():
    _, commander, sim = world()
    commander.arm(0.0, sim.nav)
    sp = PositionSetpoint(position=np.array([1.0, -1.0, -2.0]), yaw=0.5)
    for _ in range(12):
        commander.setpoint(sp, sim.t)
        sim.advance(sim.t_us + 100_000)
    commander.set_mode(Mode.OFFBOARD, sim.t, sim.nav)
    for _ in range(80):
        commander.setpoint(sp, sim.t)
        sim.advance(sim.t_us + 100_000)
    np.testing.assert_allclose(sim.ned.position, [1.0, -1.0, -2.0], atol=0.1)
    assert sim.ned.euler[2] == pytest.approx(0.5, abs=0.05)


def test_mode_encodings():
    assert px4_custom_mode(Mode.OFFBOARD) == 6 << 16
    assert px4_custom_mode(Mode.LAND) == (4 << 16) | (6 << 24)
    for mode in Mode:
        if mode is not Mode.LOITER:  # ArduCopter's only
            assert mode_from_custom("px4", custom_mode("px4", mode)) is mode
    assert mode_from_custom("ardupilot", 5) is Mode.LOITER
    assert custom_mode("ardupilot", Mode.LOITER) == 5
    assert custom_mode("ardupilot", Mode.OFFBOARD) == 4  # GUIDED
    assert mode_from_custom("ardupilot", 9) is Mode.LAND


def test_params_bytewise_and_ranges():
    params = ParamTable("px4", VC.mass, VC.gravity, VC.max_rotor_thrust)
    _, spec = params.lookup("COM_OBL_RC_ACT")
    raw = params.encode(spec)
    assert params.decode(raw, params.mav_type(spec)) == 0
    assert not params.set("COM_OBL_RC_ACT", 99) and not params.set("MPC_THR_HOVER", float("inf"))
    ardu = ParamTable("ardupilot", VC.mass, VC.gravity, VC.max_rotor_thrust)
    assert (
        ardu.lookup("SYSID_THISMAV")
        and ardu.lookup("GUID_OPTIONS")
        and ardu.lookup("MOT_THST_HOVER")
    )
    assert ardu.encode(ardu.lookup("SYSID_THISMAV")[1]) == 1.0  # C cast


class _AttitudeTarget:
    """A decoded SET_ATTITUDE_TARGET stand-in for ``inbound.attitude_target``."""

    type_mask = 0b111  # body rates ignored
    body_roll_rate = body_pitch_rate = body_yaw_rate = 0.0
    q = (1.0, 0.0, 0.0, 0.0)
    time_boot_ms = 0

    def __init__(self, thrust: float) -> None:
        self.thrust = thrust


def test_ardupilot_climb_rate_scales_by_wpnav_speeds_not_pilot_speeds():
    """ArduCopter (GCS_Mavlink.cpp): 0.5 holds, 1 climbs at WPNAV_SPEED_UP, 0 sinks at
    WPNAV_SPEED_DN; PILOT_SPEED_UP/DN play no part. GUID_OPTIONS bit 3: thrust is thrust."""
    from sitl_mock.inbound import attitude_target

    params = ParamTable("ardupilot", VC.mass, VC.gravity, VC.max_rotor_thrust)
    assert params["PILOT_SPEED_DN"] == 0.0  # ArduCopter's default: a divisor it must not be
    params.set("PILOT_SPEED_UP", 100.0)
    rates = {u: attitude_target(_AttitudeTarget(u), params)[0].climb_rate for u in (0, 0.5, 1)}
    assert rates == {0: pytest.approx(-1.5), 0.5: 0.0, 1: pytest.approx(2.5)}
    params.set("WPNAV_SPEED_UP", 400.0)
    assert attitude_target(_AttitudeTarget(0.75), params)[0].climb_rate == pytest.approx(2.0)
    params.set("GUID_OPTIONS", 8)
    sp = attitude_target(_AttitudeTarget(0.3), params)[0]
    assert sp.climb_rate is None and sp.thrust == pytest.approx(0.3)


def test_ardupilot_angle_boost():
    """ATC_ANGLE_BOOST: thrust / (cos roll cos pitch), fading out beyond ~84 deg, at most 1."""
    from sitl_mock.autopilot import angle_boost

    assert angle_boost(0.4, 0.0, 0.0) == 0.4
    c = np.cos(0.3) * np.cos(-0.2)
    assert angle_boost(0.4, 0.3, -0.2) == pytest.approx(0.4 / c)
    assert angle_boost(0.9, 1.0, 0.5) == 1.0
    assert angle_boost(0.5, np.pi / 2, 0.0) == pytest.approx(0.0, abs=1e-12)  # on its side


def test_ardupilot_climb_rate_moves_a_height_target_that_is_held():
    """Under the paper's disturbances (Eq. 66, z: 0.1 + 0.2 sin(0.1 t + 3 pi / 4) m/s^2):
    climb at 1 m/s for 1 s, then 0.5 (no climb) for 8 s. ArduCopter's climb rate moves a
    height target that its height loop holds: from 3 s on the vehicle stays within 2 cm of
    the 1 m the rate integrated to (measured 0.989..1.011 m, after an overshoot to 1.13 m at
    the abrupt stop; the bare velocity PI loop the mock had before wandered 1.04..1.13 m)."""
    from sitl_mock.config import load_world

    vehicle, disturbance = load_world(Path(__file__).resolve().parents[2] / "configs/paper.yaml")
    params = ParamTable("ardupilot", vehicle.mass, vehicle.gravity, vehicle.max_rotor_thrust)
    commander = Vehicle(params, "ardupilot")
    sim = Simulation(vehicle, disturbance, params, commander)
    assert commander.set_mode(Mode.OFFBOARD, 0.0, sim.nav) == ACCEPTED  # GUIDED
    assert commander.arm(0.0, sim.nav) == ACCEPTED
    level = np.array([1.0, 0.0, 0.0, 0.0])
    heights = []
    for climb, seconds in ((1.0, 1.0), (0.0, 8.0)):
        for _ in range(round(seconds / 0.1)):
            commander.setpoint(AttitudeSetpoint(level, np.full(3, np.nan), None, climb), sim.t)
            sim.advance(sim.t_us + 100_000)
            heights.append(-sim.ned.position[2])
    held = np.array(heights[30:])
    assert np.abs(held - 1.0).max() < 0.02, (held.min(), held.max())
