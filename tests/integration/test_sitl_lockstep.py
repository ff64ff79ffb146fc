"""Lockstep: each ODOMETRY sample waits for the SET_ACTUATOR_CONTROL_TARGET that names it."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from gcs_client import PX4_OFFBOARD, Gcs
from pymavlink.dialects.v20 import ardupilotmega as mavlink

pytestmark = pytest.mark.network

SAMPLES = 800
OFFBOARD_AT = 300  # 1.2 s of 4 ms samples: past the 1 s warm-up
MASS, G = 1.65, 9.81
THRUST_FS = 2 * MASS * G


def controls_for(k: int, z_ned: float) -> list[float]:
    """A deterministic closed loop on the received altitude: climb to 1 m, small roll torque."""
    throttle = 0.5 + 0.2 * (z_ned + 1.0) if k >= OFFBOARD_AT else 0.0
    return [0.01 if k >= OFFBOARD_AT else 0.0, 0.0, 0.0, min(max(throttle, 0.0), 1.0), 0, 0, 0, 0]


def fly(mock_factory, log_dir: Path) -> list[tuple[int, list[float]]]:
    """Answer SAMPLES samples; arm at the first, OFFBOARD at OFFBOARD_AT; returns what was sent."""
    mock = mock_factory("--lockstep", "--lockstep-timeout", "5", log_dir=log_dir)
    gcs = Gcs(mock.api_port)
    sent = []
    try:
        for k in range(SAMPLES):
            # A sample is repeated while the vehicle waits: answer each time_usec once.
            odo = gcs.recv("ODOMETRY", 5.0, lambda m, k=k: m.time_usec >= k * 4000)
            assert odo is not None, f"no sample {k}"
            assert odo.time_usec == k * 4000  # one sample per exchange, simulated time
            if k == 1:
                assert gcs.heartbeat() is not None
                assert gcs.arm() == mavlink.MAV_RESULT_ACCEPTED
            if k == OFFBOARD_AT:
                assert gcs.set_px4_mode(PX4_OFFBOARD) == mavlink.MAV_RESULT_ACCEPTED
            c = controls_for(k, odo.z)
            gcs.mav.set_actuator_control_target_send(odo.time_usec, 0, 1, 1, c)
            sent.append((odo.time_usec, c))
        # The next sample proves the last answer was integrated; the vehicle now waits.
        assert gcs.recv("ODOMETRY", 5.0, lambda m: m.time_usec == SAMPLES * 4000) is not None
    finally:
        gcs.close()
        code, err = mock.stop()
    assert code == 0, err
    return sent


def read_truth(path: Path) -> np.ndarray:
    with open(path) as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith(("#", "t_s"))]
    return np.array(rows, dtype=float)


def test_lockstep_is_deterministic_and_zero_order_hold(mock_factory, tmp_path):
    sent = fly(mock_factory, tmp_path / "a")
    fly(mock_factory, tmp_path / "b")
    a = (tmp_path / "a" / "truth.csv").read_bytes()
    assert a == (tmp_path / "b" / "truth.csv").read_bytes()  # bit-identical
    assert (tmp_path / "a" / "mavlink.tlog").stat().st_size > 0
    truth = read_truth(tmp_path / "a" / "truth.csv")
    # Simulated time advanced exactly as far as the samples were answered.
    assert truth[-1, 0] == pytest.approx(SAMPLES * 0.004 - 0.001)
    # Zero-order hold: over [t, t + 4 ms) every plant step uses exactly denormalise(controls).
    k = OFFBOARD_AT + 50
    t_us, c = sent[k]
    (i,) = np.flatnonzero(np.isclose(truth[:, 0], t_us * 1e-6, atol=1e-9))
    c32 = np.float32(c[:4]).astype(float)
    expected = [c32[3] * THRUST_FS, c32[0] * 2.0, -c32[1] * 2.0, -c32[2] * 0.5]  # FRD -> FLU
    for j in range(4):
        np.testing.assert_array_equal(truth[i + j, 13:17], expected)
    assert truth[-1, 3] > 0.2  # climbed (paper frame z up)
    assert truth[-1, 7] > 0.0  # positive roll torque rolls right (phi > 0)
