"""``--autopilot ardupilot``: ArduCopter's heartbeat, modes, parameters and GUIDED thrust."""

from __future__ import annotations

import time

import pytest
from gcs_client import Gcs
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.network
GUIDED, STABILIZE = 4, 0


def hold_attitude(gcs: Gcs, thrust: float, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        gcs.attitude_target(0.0, 0.0, 0.0, thrust)
        gcs.conn.recv_match(blocking=True, timeout=0.02)


def test_ardupilot_flavour(mock_factory):
    mock = mock_factory("--autopilot", "ardupilot")
    gcs = Gcs(mock.api_port)
    try:
        hb = gcs.heartbeat()
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        assert hb.custom_mode == STABILIZE  # ArduCopter's boot mode
        params = gcs.params()
        assert {"SYSID_THISMAV", "GUID_OPTIONS", "MOT_THST_HOVER"} <= set(params)
        assert params["SYSID_THISMAV"].param_value == 1.0  # C cast, not bytewise
        assert gcs.command(mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == 0  # no warm-up needed
        assert gcs.arm() == 0
        assert gcs.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0) == 0
        assert gcs.recv("LOCAL_POSITION_NED", 8, lambda m: m.z < -1.8) is not None
        # Default GUID_OPTIONS: thrust is a climb rate; 0.5 holds altitude, 0.8 climbs.
        hold_attitude(gcs, 0.5, 1.5)
        assert abs(gcs.latest("LOCAL_POSITION_NED").vz) < 0.2
        hold_attitude(gcs, 0.8, 1.5)
        assert gcs.latest("LOCAL_POSITION_NED").vz < -1.0
        assert gcs.latest("HEARTBEAT").custom_mode == GUIDED
        # GUID_OPTIONS bit 3: thrust is thrust (hover at MOT_THST_HOVER = 0.5).
        gcs.mav.param_set_send(1, 1, b"GUID_OPTIONS", 8.0, mavlink.MAV_PARAM_TYPE_INT32)
        assert gcs.recv("PARAM_VALUE", 3, lambda m: m.param_id == "GUID_OPTIONS").param_value == 8
        hold_attitude(gcs, 0.3, 1.0)
        assert gcs.latest("LOCAL_POSITION_NED").vz > 0.5  # well below hover: sinks
    finally:
        gcs.close()
