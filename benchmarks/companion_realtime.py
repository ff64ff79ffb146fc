"""Real-time companion loop against sitl-mock: period, telemetry-to-setpoint latency, misses.

Run: ``python benchmarks/companion_realtime.py [--rate 500] [--seconds 20] [--output actuator]``.
Starts ``sitl-mock`` in real time with ``--period 1/rate`` on free loopback ports, flies
``hover`` for ``--seconds`` after the take-off and prints the ``loop`` metrics of the run
(over the tracking part): period p50/p99, latency p50/p99 (receipt of ODOMETRY -> setpoint
sent, wall clock), missed deadlines (a setpoint later than 1.5 periods after the previous,
or a latency above one period).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

from adrc_companion.config import load_config
from adrc_companion.runtime.loop import FlyOptions, fly
from sitl_mock.process import MockProcess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--output", default="actuator", choices=("actuator", "attitude"))
    args = ap.parse_args()
    cfg = load_config()
    mock = MockProcess("--period", f"{1.0 / args.rate:g}", config=cfg.source, gcs=False)
    try:
        folder = Path(tempfile.mkdtemp(prefix="companion_rt_"))
        opts = FlyOptions(connect=mock.url, trajectory="hover", duration=args.seconds,
                          rate_hz=args.rate, output=args.output, log_dir=folder, quiet=True,
                          takeoff_s=2.0)  # fmt: skip
        code, _flight, metrics = fly(cfg, opts)
    finally:
        mock.stop()
    loop = metrics["loop"] if metrics else {}
    print(json.dumps({"exit": code, "machine": f"{platform.machine()} {os.cpu_count()} cpus",
                      "samples": metrics and metrics["samples"], **loop}, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
