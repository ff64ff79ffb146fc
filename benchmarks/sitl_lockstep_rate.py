"""Lockstep exchanges per second between sitl-mock and a trivial pymavlink client (loopback).

Run: ``python benchmarks/sitl_lockstep_rate.py [--exchanges N] [--period S]``.
The client answers every ODOMETRY sample with SET_ACTUATOR_CONTROL_TARGET (time_usec echoed).
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil

from sitl_mock.process import MockProcess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--exchanges", type=int, default=5000)
    ap.add_argument("--period", default="0.001")
    args = ap.parse_args()
    mock = MockProcess("--lockstep", "--period", args.period, gcs=False)
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{mock.api_port}", source_system=255)
    try:
        last, t0, n = -1, None, 0
        deadline = time.monotonic() + 120
        while n < args.exchanges and time.monotonic() < deadline:
            odo = conn.recv_match(type="ODOMETRY", blocking=True, timeout=1.0)
            if odo is None or odo.time_usec <= last:
                continue
            last = odo.time_usec
            if t0 is None:
                t0 = time.perf_counter()
            conn.mav.set_actuator_control_target_send(odo.time_usec, 0, 1, 1, [0.0] * 8)
            n += 1
        wall = time.perf_counter() - t0
        rate = n / wall
        factor = rate * float(args.period)
        print(f"lockstep: {n} exchanges in {wall:.2f} s = {rate:.0f} exchanges/s "
              f"(period {args.period} s -> {factor:.2f}x real time)")  # fmt: skip
    finally:
        conn.close()
        mock.stop()


if __name__ == "__main__":
    main()
