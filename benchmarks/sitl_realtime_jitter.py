"""Real-time pacing: the exchange period's deviation from nominal (p50 / p99), measured by the mock.

Run: ``python benchmarks/sitl_realtime_jitter.py [--seconds S] [--period S]``. A pymavlink client
streams attitude setpoints at 50 Hz meanwhile, so the loop also decodes traffic.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "integration"))

from gcs_client import Gcs

from sitl_mock.process import MockProcess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--period", default="0.004")
    args = ap.parse_args()
    mock = MockProcess("--stats", "--period", args.period)
    gcs = Gcs(mock.api_port)
    try:
        gcs.heartbeat()
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            gcs.attitude_target(0.0, 0.0, 0.0, 0.0)
            gcs.conn.recv_match(blocking=True, timeout=0.02)
    finally:
        gcs.close()
        _, err = mock.stop()
    stats = json.loads(err.strip().splitlines()[-1])
    print(f"real time, period {args.period} s: {stats['exchanges']} exchanges, deviation "
          f"p50 {stats['period_dev_p50_us']:.0f} µs, p99 {stats['period_dev_p99_us']:.0f} µs, "
          f"max {stats['period_dev_max_us']:.0f} µs")  # fmt: skip


if __name__ == "__main__":
    main()
