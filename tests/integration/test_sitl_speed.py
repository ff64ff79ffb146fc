"""``--speed X``: simulated time (SYSTEM_TIME, ODOMETRY stamps) runs X times the wall clock."""

from __future__ import annotations

import time

import pytest
from gcs_client import Gcs

pytestmark = pytest.mark.network

WINDOW_S = 2.0
BAND = (0.75, 1.25)  # of the requested factor: generous, the machine has 2 loaded cores


def fresh(gcs: Gcs, kind: str) -> tuple[float, float]:
    """(wall time of receipt, simulated time in s) of a message sent just now."""
    msg = gcs.latest(kind, 3.0)  # drains what is queued, so the one returned is fresh
    assert msg is not None, f"no {kind}"
    sim = msg.time_boot_ms * 1e-3 if kind == "SYSTEM_TIME" else msg.time_usec * 1e-6
    return time.monotonic(), sim


@pytest.mark.parametrize("speed", [1.0, 4.0])
def test_speed_scales_simulated_time(mock_factory, speed):
    mock = mock_factory("--speed", f"{speed:g}")
    gcs = Gcs(mock.api_port)
    try:
        s0, o0 = fresh(gcs, "SYSTEM_TIME"), fresh(gcs, "ODOMETRY")
        time.sleep(WINDOW_S)
        s1, o1 = fresh(gcs, "SYSTEM_TIME"), fresh(gcs, "ODOMETRY")
    finally:
        gcs.close()
    code, err = mock.stop()
    assert code == 0, err
    for kind, (w0, t0), (w1, t1) in (("SYSTEM_TIME", s0, s1), ("ODOMETRY", o0, o1)):
        assert w1 - w0 >= WINDOW_S
        rate = (t1 - t0) / (w1 - w0)
        assert BAND[0] * speed <= rate <= BAND[1] * speed, f"{kind}: {rate:.2f}x at --speed {speed}"
