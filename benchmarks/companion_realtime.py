"""Real-time companion loop against sitl-mock: period, telemetry-to-setpoint latency, misses.

Run: ``python benchmarks/companion_realtime.py [--rate 500] [--seconds 20] [--output actuator]
[--rt-priority N]``.
Starts ``sitl-mock`` in real time with ``--period 1/rate`` on free loopback ports, flies
``hover`` for ``--seconds`` after the take-off and prints the ``loop`` metrics of the run
(over the tracking part): period p50/p99, latency p50/p99 (receipt of ODOMETRY -> setpoint
sent, wall clock), missed deadlines (a setpoint later than 1.5 periods after the previous,
or a latency above one period). ``misses`` splits them: ``period_only`` (the period was
long but the answer was prompt: the sample itself came late), ``latency`` (the companion
was slow), ``skipped_samples`` (data-time gaps: samples never answered); ``mock`` is the
mock's own pacing (``sitl-mock --stats``): the deviation of its exchange period and the
share of its exchanges that came more than 1.5 periods after the previous one.
``--rt-priority N`` runs both the companion (this process) and the mock under SCHED_FIFO
priority N (root or CAP_SYS_NICE): on a loaded machine the normal scheduler wakes either one
up milliseconds late now and then, which is most of the misses.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np

from adrc_companion.config import load_config
from adrc_companion.runtime.loop import FlyOptions, flight_log, fly
from sitl_mock.process import MockProcess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--output", default="actuator", choices=("actuator", "attitude"))
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="SCHED_FIFO priority of the companion and the mock (0: off)")  # fmt: skip
    args = ap.parse_args()
    cfg = load_config()
    rt = []
    if args.rt_priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(args.rt_priority))
        except OSError as exc:
            raise SystemExit(f"--rt-priority: {exc.strerror} (root or CAP_SYS_NICE)") from None
        rt = ["--rt-priority", str(args.rt_priority)]
    mock = MockProcess("--period", f"{1.0 / args.rate:g}", "--stats", *rt, config=cfg.source,
                       gcs=False)  # fmt: skip
    err = ""
    try:
        folder = Path(tempfile.mkdtemp(prefix="companion_rt_"))
        opts = FlyOptions(connect=mock.url, trajectory="hover", duration=args.seconds,
                          rate_hz=args.rate, output=args.output, log_dir=folder, quiet=True,
                          takeoff_s=2.0)  # fmt: skip
        code, flight, metrics = fly(cfg, opts)
    finally:
        _, err = mock.stop()
    loop = metrics["loop"] if metrics else {}
    out = {"exit": code, "machine": f"{platform.machine()} {os.cpu_count()} cpus",
           "rt_priority": args.rt_priority, "load": os.getloadavg()[0],
           "samples": metrics and metrics["samples"], **loop}  # fmt: skip
    if flight.rec.t:
        log, segment = flight_log(flight)
        track = segment == "track"
        nominal = 1.0 / args.rate
        period, latency = log.period_s[track], log.latency_s[track]
        gaps = np.diff(np.round(log.t[track] * 1e6))
        slow = latency > nominal
        out["misses"] = {
            "period_only": int(np.sum((period > 1.5 * nominal) & ~slow)),
            "latency": int(np.sum(slow)),
            "skipped_samples": int(np.sum(np.maximum(np.round(gaps * 1e-6 / nominal) - 1, 0))),
        }
    try:
        stats = json.loads(err.strip().splitlines()[-1])
        keys = ("period_dev_p50_us", "period_dev_p99_us", "period_dev_max_us",
                "period_over_1p5_pct")  # fmt: skip
        out["mock"] = {k: stats[k] for k in keys}
    except (ValueError, IndexError, KeyError):
        pass
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
