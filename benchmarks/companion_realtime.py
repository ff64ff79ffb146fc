"""Real-time companion loop against sitl-mock: period, telemetry-to-setpoint latency, misses.

Run: ``python benchmarks/companion_realtime.py [--rate 500] [--seconds 20] [--output actuator]
[--rt-priority N] [--busy-poll]``.
Starts ``sitl-mock`` in real time with ``--period 1/rate`` on free loopback ports, flies
``hover`` for ``--seconds`` after the take-off and prints the ``loop`` metrics of the run
(over the tracking part): period p50/p99 (between setpoints sent), latency p50/p99 (the
kernel's arrival stamp of ODOMETRY -> setpoint sent), missed deadlines (a sample not
answered within one period of its arrival, ``adrc_companion.runtime.loop``). ``misses``
splits them: ``late_answers`` (answered late), ``superseded_late`` (superseded by a newer
sample and not answered in time); ``late_samples`` counts the samples that came more than
1.5 periods after the previous one (the mock's pacing, not a companion miss), and ``mock``
is the mock's own view (``sitl-mock --stats``): the deviation of its exchange period and
the share of its exchanges more than 1.5 periods after the previous one.
``arrival_to_controller_ms`` and ``controller_to_sent_ms`` split the latency at the moment
the controller starts on the sample (p50 / p99 over the tracking part).
``--rt-priority N`` runs both the companion and the mock under SCHED_FIFO priority N
(root or CAP_SYS_NICE): on a loaded machine the normal scheduler wakes either one up
milliseconds late now and then. ``--busy-poll`` runs the companion with ``--busy-poll`` (it
keeps a CPU busy waiting, ``sitl_mock.scheduling.wait_readable``); the mock, which stands in
for the autopilot's own computer, paces as usual (spinning too, the two would hold both CPUs
of a 2-CPU machine and every other task would have to preempt one of them).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np

from adrc_companion.config import load_config
from adrc_companion.runtime.loop import Flight, FlyOptions, flight_log, fly
from sitl_mock.process import MockProcess


def time_the_controller(split: list[tuple[float, float]]) -> None:
    """Wrap ``Flight._fly`` to note, per sample, (arrival -> the controller starts, the
    controller starts -> setpoint sent) in s: where the latency goes."""
    step = Flight._fly

    def timed(self, s, dt, now):
        start = time.monotonic()
        step(self, s, dt, now)
        split.append((start - s.received, self.last_send - start))

    Flight._fly = timed


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--output", default="actuator", choices=("actuator", "attitude"))
    ap.add_argument("--rt-priority", type=int, default=0, metavar="N",
                    help="SCHED_FIFO priority of the companion and the mock (0: off)")  # fmt: skip
    ap.add_argument("--busy-poll", action="store_true", help="the companion waits spinning")
    args = ap.parse_args()
    cfg = load_config()
    split: list[tuple[float, float]] = []
    time_the_controller(split)
    rt = ["--rt-priority", str(args.rt_priority)] if args.rt_priority else []
    mock = MockProcess("--period", f"{1.0 / args.rate:g}", "--stats", *rt, config=cfg.source,
                       gcs=False)  # fmt: skip
    err = ""
    try:
        folder = Path(tempfile.mkdtemp(prefix="companion_rt_"))
        opts = FlyOptions(connect=mock.url, trajectory="hover", duration=args.seconds,
                          rate_hz=args.rate, output=args.output, log_dir=folder, quiet=True,
                          takeoff_s=2.0, rt_priority=args.rt_priority,
                          busy_poll=args.busy_poll)  # fmt: skip
        code, flight, metrics = fly(cfg, opts)
    finally:
        _, err = mock.stop()
    loop = metrics["loop"] if metrics else {}
    out = {"exit": code, "machine": f"{platform.machine()} {os.cpu_count()} cpus",
           "rt_priority": args.rt_priority, "busy_poll": args.busy_poll, "load": os.getloadavg()[0],
           "samples": metrics and metrics["samples"], **loop}  # fmt: skip
    if flight.rec.t:
        log, segment = flight_log(flight)
        track = segment == "track"
        nominal = 1.0 / args.rate
        latency = log.latency_s[track]
        late = latency > nominal
        # arrival = sent - latency, and period_s is the time between sends
        arrival_gaps = log.period_s[track][1:] - latency[1:] + latency[:-1]
        wait, work = np.array(split[-int(np.sum(track)) :]).T * 1e3
        out["arrival_to_controller_ms"] = {"p50": np.median(wait), "p99": np.percentile(wait, 99)}
        out["controller_to_sent_ms"] = {"p50": np.median(work), "p99": np.percentile(work, 99)}
        out["misses"] = {
            "late_answers": int(np.sum(late)),
            "superseded_late": int(np.sum(log.missed[track]) - np.sum(late)),
            "late_samples": int(np.sum(arrival_gaps > 1.5 * nominal)),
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
