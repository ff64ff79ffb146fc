"""A pymavlink ground station against sitl-mock: heartbeat, params, arm, offboard climb, land."""

from __future__ import annotations

import struct

import pytest
from gcs_client import PX4_OFFBOARD, Gcs, stream_attitude
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.network


@pytest.fixture
def gcs(mock_factory):
    mock = mock_factory()
    client = Gcs(mock.api_port)
    try:
        assert client.heartbeat() is not None
        yield client
    finally:
        client.close()


def test_heartbeat_fields(mock_factory):
    mock = mock_factory("--sysid", "7")
    assert "sysid=7" in mock.ready_line and "AUTO.LOITER" in mock.ready_line
    client = Gcs(mock.gcs_port)
    try:
        hb = client.heartbeat()
        assert hb.get_srcSystem() == 7 and hb.get_srcComponent() == 1
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == (4 << 16) | (3 << 24)  # AUTO.LOITER
        assert hb.system_status == mavlink.MAV_STATE_STANDBY
        assert hb.get_msgbuf()[0] == 0xFD  # MAVLink 2 framing
    finally:
        client.close()


def test_params_list_and_set(gcs):
    params = gcs.params()
    assert {"MAV_SYS_ID", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_THR_HOVER"} <= set(params)
    assert len(params) == params["MAV_SYS_ID"].param_count
    sysid = params["MAV_SYS_ID"]
    assert sysid.param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert struct.unpack("<i", struct.pack("<f", sysid.param_value))[0] == 1  # bytewise
    assert params["COM_OF_LOSS_T"].param_value == pytest.approx(1.0)
    gcs.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 0.5, mavlink.MAV_PARAM_TYPE_REAL32)
    echo = gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "COM_OF_LOSS_T")
    assert echo.param_value == pytest.approx(0.5)
    bytewise = struct.unpack("<f", struct.pack("<i", 4))[0]
    gcs.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", bytewise, mavlink.MAV_PARAM_TYPE_INT32)
    echo = gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "COM_OBL_RC_ACT")
    assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 4
    gcs.mav.param_set_send(1, 1, b"MPC_THR_HOVER", float("nan"), mavlink.MAV_PARAM_TYPE_REAL32)
    echo = gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "MPC_THR_HOVER")
    assert echo.param_value == pytest.approx(0.5)  # refused: the old value is re-announced
    gcs.mav.param_request_read_send(1, 1, b"COM_OF_LOSS_T", -1)
    assert gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "COM_OF_LOSS_T") is not None


def test_commands_always_acked(gcs):
    assert gcs.command(31999) == mavlink.MAV_RESULT_UNSUPPORTED
    msg_id = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
    assert gcs.command(mavlink.MAV_CMD_REQUEST_MESSAGE, msg_id) == mavlink.MAV_RESULT_ACCEPTED
    version = gcs.recv("AUTOPILOT_VERSION", 3)
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    assert version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    assert not version.capabilities & mavlink.MAV_PROTOCOL_CAPABILITY_FTP
    imu = mavlink.MAVLINK_MSG_ID_HIGHRES_IMU
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, -1) == 0
    gcs.latest("HEARTBEAT")
    assert gcs.recv("HIGHRES_IMU", 0.5) is None
    assert gcs.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, imu, 100_000) == 0
    assert gcs.recv("HIGHRES_IMU", 1.0) is not None
    ftp = bytes(12).ljust(251, b"\0")
    ftp = bytearray(ftp)
    ftp[3] = 4  # OpenFileRO
    gcs.mav.file_transfer_protocol_send(0, 1, 1, list(ftp))
    nak = gcs.recv("FILE_TRANSFER_PROTOCOL", 2)
    assert nak is not None and nak.payload[3] == 129  # NAK at once


def test_arm_offboard_attitude_climb_land_disarm(gcs):
    assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
    assert gcs.set_px4_mode(PX4_OFFBOARD) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    stream_attitude(gcs, 1.2, 0.0, 0.0, 0.6)
    assert gcs.set_px4_mode(PX4_OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
    stream_attitude(gcs, 1.5, 0.0, 0.0, 0.6)
    pos = gcs.latest("LOCAL_POSITION_NED")
    assert pos.z < -0.5 and pos.vz < 0  # NED: climbing means z decreasing
    hb = gcs.latest("HEARTBEAT")
    assert hb.custom_mode == PX4_OFFBOARD and hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert gcs.arm(False) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # in the air
    assert gcs.command(mavlink.MAV_CMD_NAV_LAND) == mavlink.MAV_RESULT_ACCEPTED
    disarmed = gcs.recv(
        "HEARTBEAT", 20, lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    )
    assert disarmed is not None
    assert gcs.latest("EXTENDED_SYS_STATE").landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def test_tcp_link(mock_factory):
    from pymavlink import mavutil

    from sitl_mock.process import free_tcp_port

    port = free_tcp_port()
    mock_factory("--bind", f"tcpin:127.0.0.1:{port}")
    conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{port}", source_system=255)
    try:
        assert conn.wait_heartbeat(timeout=10) is not None
    finally:
        conn.close()
