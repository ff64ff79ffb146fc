"""The companion against ``sitl-mock --autopilot ardupilot``: GUIDED, arm, NAV_TAKEOFF, fly
``--output attitude``, LAND, with both meanings of SET_ATTITUDE_TARGET.thrust.

* GUID_OPTIONS = 0 (bit 3 clear, ArduCopter's default): thrust is a climb rate,
  ``0.5 + v_z / (2 WPNAV_SPEED_UP|DN)``; the vehicle holds its height and the cascade runs
  with ``external_vertical`` (tilt planned for the reference's vertical acceleration).
* GUID_OPTIONS = 8 (bit 3 set): thrust is a thrust, normalised through MOT_THST_HOVER and
  multiplied by cos(roll) cos(pitch) (ArduCopter's ATC_ANGLE_BOOST divides it out again).

Bounds reached (lockstep, 2 ms exchanges, paper config with its disturbances; position error
against the raw reference over the trajectory part):

| flight | rms | max | z rms |
|---|---|---|---|
| hover 4 s, climb rate | 0.009 m | 0.014 m | 0.008 m |
| helix 8 s, climb rate | 0.028 m | 0.039 m | 0.015 m |
| hover 4 s, thrust | 0.006 m | 0.016 m | 0.004 m |
| helix 8 s, thrust | 0.026 m | 0.039 m | 0.012 m |

Asserted with margin: hover rms < 0.025 m and max < 0.04 m; helix rms < 0.04 m and max
< 0.07 m; z rms < 0.025 m. Before the fix the climb-rate hover had rms ~2 m (lockstep;
0.94 m in real time): the cascade's z loop, whose thrust was never applied, held V_z at
vz_min instead of g and the tilt command sat at tilt_max. The two flights of one meaning
run at the same time (lockstep makes them independent of the CPU they get).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from companion_helpers import CONFIG, Companion, finish, load_log, stop
from gcs_client import Gcs
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from adrc_companion.config import load_config

pytestmark = pytest.mark.network

#: (trajectory, duration s, rms bound m, max bound m)
FLIGHTS = (("hover", 4.0, 0.025, 0.04), ("helix", 8.0, 0.04, 0.07))
Z_RMS_BOUND = 0.025
#: The mock's ArduCopter defaults (cm/s) the climb-rate mapping uses.
WPNAV_SPEED_UP, WPNAV_SPEED_DN = 250.0, 150.0
#: The companion's gain (1/s) on the height error in the climb rate.
CLIMB_GAIN = 1.0


def set_guid_options(gcs: Gcs, value: int) -> None:
    """PARAM_SET GUID_OPTIONS over the ground-station link, before the companion connects."""
    assert gcs.heartbeat() is not None
    gcs.mav.param_set_send(
        gcs.conn.target_system, 1, b"GUID_OPTIONS", float(value), mavlink.MAV_PARAM_TYPE_INT32
    )
    echo = gcs.recv("PARAM_VALUE", 5.0, lambda m: m.param_id == "GUID_OPTIONS")
    assert echo is not None and echo.param_value == value


def start_flight(mock_factory, tmp_path, guid: int, trajectory: str, duration: float):
    folder = tmp_path / f"{trajectory}-{guid}"
    mock = mock_factory(
        "--autopilot", "ardupilot", "--config", str(CONFIG), "--lockstep", "--period", "0.002",
        "--lockstep-timeout", "10", log_dir=folder / "mock",
    )  # fmt: skip
    gcs = Gcs(mock.gcs_port)
    set_guid_options(gcs, guid)
    proc = Companion(
        "fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--config", str(CONFIG),
        "--lockstep", "--output", "attitude", "--trajectory", trajectory,
        "--duration", str(duration), "--log", str(folder / "run"),
    )  # fmt: skip
    return mock, gcs, proc, folder


def expected_thrust(log: dict[str, np.ndarray], climb: bool, hover: float) -> np.ndarray:
    """What the thrust field must be, recomputed from the logged controller state."""
    cols = {str(n): i for i, n in enumerate(log["internals_columns"])}
    internals, state = log["internals"], log["state"]
    if climb:
        vz = internals[:, cols["vel_ref_z"]] + CLIMB_GAIN * (
            internals[:, cols["pos_ref_z"]] - state[:, 2]
        )
        speed = np.where(vz >= 0, WPNAV_SPEED_UP, WPNAV_SPEED_DN) / 100.0
        return np.clip(0.5 + vz / (2.0 * speed), 0.0, 1.0)
    # Linear through (0, 0) and (MOT_THST_HOVER, m g) (the mock's MOCK_THR_FS = 2 m g is on
    # the same line), then ArduCopter's angle boost taken out.
    nom = load_config(CONFIG).nominal
    u = np.clip(log["wrench"][:, 0] * hover / (nom.mass * nom.gravity), 0.0, 1.0)
    return u * np.cos(state[:, 6]) * np.cos(state[:, 7])


@pytest.mark.parametrize("guid", [0, 8], ids=["climb-rate", "thrust"])
def test_companion_flies_ardupilot_guided(mock_factory, tmp_path, guid):
    started = [start_flight(mock_factory, tmp_path, guid, t, d) for t, d, _, _ in FLIGHTS]
    try:
        for (trajectory, _, rms_bound, max_bound), (mock, gcs, proc, folder) in zip(
            FLIGHTS, started, strict=True
        ):
            seen: list[str] = []
            code = finish(proc, 90.0, seen)
            text = "\n".join(seen)
            assert code == 0, text
            assert "Traceback" not in text
            # It read GUID_OPTIONS (else it would say "unreadable") and says what it sends.
            assert "GUID_OPTIONS unreadable" not in text
            if guid == 0:
                assert "GUID_OPTIONS = 0 (bit 3 clear)" in text, text
                assert "thrust is a climb rate" in text and "WPNAV_SPEED_UP" in text
            else:
                assert "GUID_OPTIONS = 8 (bit 3 set)" in text, text
                assert "thrust is a thrust" in text and "ATC_ANGLE_BOOST on" in text
            assert "ArduPilot taking off in GUIDED" in text
            assert "disarmed" in text, text

            m = json.loads((folder / "run" / "metrics.json").read_text())
            assert m["output"] == "attitude"
            assert m["companion"]["autopilot"] == "ardupilot"
            assert m["companion"]["exit_code"] == 0
            assert m["companion"]["safe_command_steps"] == 0
            assert m["companion"]["thrust_field"] == {
                "guid_options": guid,
                "meaning": "climb_rate" if guid == 0 else "thrust",
                "wpnav_speed_up_dn_m_s": [WPNAV_SPEED_UP / 100.0, WPNAV_SPEED_DN / 100.0],
                "angle_boost_compensated": guid != 0,
            }
            assert m["rms_error_m"] < rms_bound, (trajectory, m["rms_error_m"])
            assert m["max_error_m"] < max_bound, (trajectory, m["max_error_m"])
            assert m["saturation"]["any_pct"] < 1.0

            log = load_log(folder / "run")
            track = np.load(folder / "run" / "segment.npy") == "track"
            z_err = log["state"][track, 2] - log["reference"][track, 2]
            assert math.sqrt(float(np.mean(z_err**2))) < Z_RMS_BOUND, trajectory
            # The thrust field on the wire follows the semantics announced.
            sent = log["setpoint"][:, 0]
            want = expected_thrust(log, guid == 0, m["companion"]["normalisation"]["hover"])
            assert np.allclose(sent, want, atol=1e-9), float(np.max(np.abs(sent - want)))

            # Landed and disarmed: the mock's ground truth ends on the ground, its heartbeat
            # says disarmed.
            hb = gcs.latest("HEARTBEAT", 5.0)
            assert hb is not None and not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            mock.stop()
            truth = np.loadtxt(folder / "mock" / "truth.csv", delimiter=",", skiprows=2)
            assert truth[:, 3].max() > 0.8 and truth[-1, 3] < 0.05
    finally:
        for _, gcs, proc, _ in started:
            stop(proc)
            gcs.close()
