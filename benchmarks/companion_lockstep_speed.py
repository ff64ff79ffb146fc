"""Lockstep flight speed as a multiple of real time (companion + sitl-mock, loopback).

Run: ``python benchmarks/companion_lockstep_speed.py [--rate 500] [--seconds 20]``.
Flies the helix with the torque-level pipeline against ``sitl-mock --lockstep --period
1/rate``; speed = simulated time of the flight part / its wall time (the sum of the loop
periods), plus the same for a trivial client (the mock alone) for comparison.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from pymavlink import mavutil

from adrc_companion.config import load_config
from adrc_companion.runtime.loop import FlyOptions, flight_log, fly
from sitl_mock.process import MockProcess


def trivial(period: float, exchanges: int) -> float:
    """Exchanges/s of a client that answers each sample with zeros (the mock's own ceiling)."""
    mock = MockProcess("--lockstep", "--period", f"{period:g}", gcs=False)
    conn = mavutil.mavlink_connection(mock.url, source_system=255)
    try:
        last, n, t0 = -1, 0, None
        deadline = time.monotonic() + 60
        while n < exchanges and time.monotonic() < deadline:
            odo = conn.recv_match(type="ODOMETRY", blocking=True, timeout=1.0)
            if odo is None or odo.time_usec <= last:
                continue
            last = odo.time_usec
            t0 = time.perf_counter() if t0 is None else t0
            conn.mav.set_actuator_control_target_send(odo.time_usec, 0, 1, 1, [0.0] * 8)
            n += 1
        return n / (time.perf_counter() - t0)
    finally:
        conn.close()
        mock.stop()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    args = ap.parse_args()
    cfg = load_config()
    period = 1.0 / args.rate
    mock = MockProcess("--lockstep", "--period", f"{period:g}", "--lockstep-timeout", "5",
                       config=cfg.source, gcs=False)  # fmt: skip
    try:
        folder = Path(tempfile.mkdtemp(prefix="companion_ls_"))
        opts = FlyOptions(connect=mock.url, duration=args.seconds, rate_hz=args.rate,
                          lockstep=True, log_dir=folder, quiet=True)  # fmt: skip
        code, flight, _ = fly(cfg, opts)
    finally:
        mock.stop()
    log, _ = flight_log(flight)
    sim = float(log.t[-1] - log.t[0])
    wall = float(np.nansum(log.period_s))
    base = trivial(period, 3000)
    print(json.dumps({
        "exit": code, "rate_hz": args.rate, "sim_s": sim, "wall_s": wall,
        "speed_x_real_time": sim / wall,
        "mock_alone_exchanges_per_s": base, "mock_alone_x_real_time": base * period,
        "latency_p50_ms": float(np.nanpercentile(log.latency_s, 50) * 1e3),
    }, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
