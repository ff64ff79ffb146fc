"""``adrc_companion.experiments.truth`` on a synthetic ArduPilot run: a tlog of ATTITUDE,
SIM_STATE and GPS_GLOBAL_ORIGIN with known true positions, a log.npz with a known estimate
and reference; the metrics must come out as constructed."""

from __future__ import annotations

import json
import math
import os
import struct

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from adrc_companion.cli import main
from adrc_companion.experiments.truth import EARTH_RADIUS_M, TruthError, add_truth, read_tlog

LAT0, LON0, ALT0 = -35.3632621, 149.1652374, 584.09
#: The autopilot's boot clock minus the tlog's wall clock, and the link delay (s).
BOOT_OFFSET, DELAY = -1000.0, 0.002


def true_ned(t: np.ndarray) -> np.ndarray:
    """A climb to 1 m with a slow circle: NED (m) at boot times ``t``."""
    return np.column_stack([np.sin(0.5 * t), 1 - np.cos(0.5 * t), -np.minimum(t - 1000.5, 1.0)])


class _Buf:
    def __init__(self) -> None:
        self.data = b""


def write_run(folder, bias=(0.0, 0.0, 0.1)):
    folder.mkdir()
    mav = mavlink.MAVLink(_Buf(), srcSystem=1, srcComponent=1)
    records = []

    def add(msg, wall):
        records.append(struct.pack(">Q", int(wall * 1e6)) + msg.pack(mav))

    add(mavlink.MAVLink_gps_global_origin_message(int(LAT0 * 1e7), int(LON0 * 1e7),
                                                  int(ALT0 * 1e3), 0), 2000.0)  # fmt: skip
    boot = np.arange(1000.5, 1010.0, 0.01)
    for tb in boot:
        wall = tb - BOOT_OFFSET + DELAY
        add(mavlink.MAVLink_attitude_message(round(tb * 1e3), 0, 0, 0, 0, 0, 0), wall)
        if round(tb * 100) % 2 == 0:  # SIM_STATE at 50 Hz, sent with the attitude
            n, e, d = true_ned(np.array([tb]))[0]
            lat = LAT0 + math.degrees(n / EARTH_RADIUS_M)
            lon = LON0 + math.degrees(e / (EARTH_RADIUS_M * math.cos(math.radians(LAT0))))
            add(mavlink.MAVLink_sim_state_message(
                1, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, lat, lon, ALT0 - d, 0, 0, 0, 0, 0,
                round(lat * 1e7), round(lon * 1e7)), wall + 1e-4)  # fmt: skip
    (folder / "mavlink.tlog").write_bytes(b"".join(records))
    t = boot[50:-50]
    ned = true_ned(t)
    paper = ned * [1, -1, -1]
    state = np.zeros((len(t), 12))
    state[:, :3] = paper + np.array(bias)
    ref = np.zeros((len(t), 4))
    ref[:, :3] = paper + np.array([0.05, 0.0, 0.0])  # the truth misses the reference by 5 cm in x
    np.savez(folder / "log.npz", t=t, state=state, reference=ref)
    segment = np.array(["takeoff"] * 100 + ["track"] * (len(t) - 100), dtype="U8")
    np.save(folder / "segment.npy", segment)
    (folder / "metrics.json").write_text(json.dumps({"rms_error_m": 0.1}))
    return t


def test_tlog_truth_recovers_the_constructed_errors(tmp_path):
    folder = tmp_path / "run"
    write_run(folder)
    truth = read_tlog(folder / "mavlink.tlog")
    assert "GPS_GLOBAL_ORIGIN" in truth.source
    # timed on the boot clock to within the link delay
    np.testing.assert_allclose(truth.pos, true_ned(truth.t) * [1, -1, -1], atol=0.01)
    section = add_truth(folder)
    assert section["rows_covered"] == section["rows"] > 0
    assert section["rms_error_m"] == pytest.approx(0.05, abs=0.005)
    assert section["estimate_rms_m"] == pytest.approx(0.1, abs=0.005)
    assert section["estimate_mean_axis_m"][2] == pytest.approx(0.1, abs=0.005)
    assert section["height_m"]["max"] == pytest.approx(1.0, abs=0.01)
    assert section["clock_check_m"] is None
    saved = json.loads((folder / "metrics.json").read_text())
    assert saved["rms_error_m"] == 0.1 and saved["truth"]["rows"] == section["rows"]


def test_truth_command(tmp_path, capsys):
    folder = tmp_path / "run"
    write_run(folder)
    assert main(["truth", str(folder)]) == 0
    assert "position error against truth: rms 0.050 m" in capsys.readouterr().out
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["truth", str(empty)]) == 2
    assert "no metrics.json" in capsys.readouterr().err


def test_tlog_without_sim_state_is_a_clear_error(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "mavlink.tlog").write_bytes(b"")
    with pytest.raises(TruthError, match="no SIM_STATE"):
        read_tlog(folder / "mavlink.tlog")
