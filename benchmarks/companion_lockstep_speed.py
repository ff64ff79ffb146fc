"""Lockstep flight speed as a multiple of real time (companion + sitl-mock, loopback).

Run: ``python benchmarks/companion_lockstep_speed.py [--rate 500] [--seconds 20] [--repeat N]
[--busy-poll]``.
Flies the helix with the torque-level pipeline against ``sitl-mock --lockstep --period
1/rate``; speed = simulated time of the flight part / its wall time (the sum of the loop
periods), the mean time per exchange on the companion's side and on the vehicle's, plus
the same for a trivial client (the mock alone) for comparison. With
``--repeat N`` the flight and the trivial client run N times (alternating) and the median is
printed beside the runs. On a shared virtual machine the figures move with its load: ``load``
is the 1-minute load average and ``steal_cpus`` the CPU time the hypervisor took meanwhile.
``--busy-poll`` runs the companion, the mock and the trivial client waiting spinning, not
asleep (each keeps a CPU busy; ``sitl_mock.scheduling.wait_readable``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

import numpy as np
from machine import steal_s
from pymavlink import mavutil

from adrc_companion.config import load_config
from adrc_companion.runtime.loop import FlyOptions, flight_log, fly
from sitl_mock.process import MockProcess
from sitl_mock.scheduling import wait_readable


def trivial(period: float, exchanges: int, busy: list[str]) -> float:
    """Exchanges/s of a client that answers each sample with zeros (the mock's own ceiling)."""
    mock = MockProcess("--lockstep", "--period", f"{period:g}", *busy, gcs=False)
    conn = mavutil.mavlink_connection(mock.url, source_system=255)
    try:
        last, n, t0 = -1, 0, None
        deadline = time.monotonic() + 60
        while n < exchanges and time.monotonic() < deadline:
            if busy and not wait_readable([conn.port], 1.0, spin=True):
                continue
            odo = conn.recv_match(type="ODOMETRY", blocking=not busy, timeout=1.0)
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


def flight(cfg, rate: float, seconds: float, busy: list[str]) -> dict:
    """One lockstep flight of ``seconds``: its speed and loop figures."""
    period = 1.0 / rate
    mock = MockProcess("--lockstep", "--period", f"{period:g}", "--lockstep-timeout", "5",
                       *busy, config=cfg.source, gcs=False)  # fmt: skip
    t0, s0 = time.monotonic(), steal_s()
    try:
        folder = Path(tempfile.mkdtemp(prefix="companion_ls_"))
        opts = FlyOptions(connect=mock.url, duration=seconds, rate_hz=rate,
                          lockstep=True, log_dir=folder, quiet=True,
                          busy_poll=bool(busy))  # fmt: skip
        code, flown, _ = fly(cfg, opts)
    finally:
        mock.stop()
    log, _ = flight_log(flown)
    sim = float(log.t[-1] - log.t[0])
    wall = float(np.nansum(log.period_s))
    return {
        "exit": code, "sim_s": sim, "wall_s": wall, "speed_x_real_time": sim / wall,
        "latency_p50_ms": float(np.nanpercentile(log.latency_s, 50) * 1e3),
        # One exchange = the companion's part (sample arrival -> setpoint sent) + the
        # vehicle's (setpoint sent -> next sample's arrival: the mock's step, both wake-ups).
        "companion_ms_mean": float(np.nanmean(log.latency_s) * 1e3),
        "vehicle_ms_mean": float(np.nanmean(log.period_s - log.latency_s) * 1e3),
        "load": os.getloadavg()[0], "steal_cpus": (steal_s() - s0) / (time.monotonic() - t0),
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rate", type=float, default=500.0)
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--repeat", type=int, default=1, help="runs (median printed)")
    ap.add_argument("--busy-poll", action="store_true", help="all wait spinning, not asleep")
    args = ap.parse_args()
    cfg = load_config()
    period = 1.0 / args.rate
    runs, bases = [], []
    for _ in range(max(args.repeat, 1)):
        busy = ["--busy-poll"] if args.busy_poll else []
        runs.append(flight(cfg, args.rate, args.seconds, busy))
        bases.append(trivial(period, 3000, busy))
    speeds = [r["speed_x_real_time"] for r in runs]
    base = statistics.median(bases)
    out = {
        "machine": f"{platform.machine()} {os.cpu_count()} cpus",
        "exit": max(r["exit"] for r in runs), "rate_hz": args.rate, "busy_poll": args.busy_poll,
        "sim_s": runs[0]["sim_s"], "wall_s": statistics.median(r["wall_s"] for r in runs),
        "speed_x_real_time": statistics.median(speeds),
        "mock_alone_exchanges_per_s": base, "mock_alone_x_real_time": base * period,
        "latency_p50_ms": statistics.median(r["latency_p50_ms"] for r in runs),
        "companion_ms_mean": statistics.median(r["companion_ms_mean"] for r in runs),
        "vehicle_ms_mean": statistics.median(r["vehicle_ms_mean"] for r in runs),
    }  # fmt: skip
    if len(runs) > 1:
        out["runs"] = [
            {**{k: round(v, 3) for k, v in r.items()}, "mock_alone_x": round(b * period, 3)}
            for r, b in zip(runs, bases, strict=True)
        ]
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
