"""``adrc-companion bench``: speed of the Proposed pipeline + plant (a benchmark, not a test)."""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from sitl_mock.plant import QuadrotorPlant

from .config import Config
from .control.baselines import CONTROLLERS
from .control.cascade import CascadeController
from .experiments.tracking import initial_state
from .trajectories import helix

DT = 0.001
BATCHES = (1, 100, 1000, 10000)
CHUNK = 50


def _steps_per_second(cfg: Config, batch: int | None, seconds: float) -> float:
    """Closed-loop steps (controller + plant, 1 ms) per second of wall time, tracking the
    Table 4 helix (from its start, Eqs. 65-66 disturbances on; every vehicle alike)."""
    n = 1 if batch is None else batch
    yaw = cfg.experiments.tracking.yaw
    ctrl = CascadeController(CONTROLLERS["Proposed"](cfg), batch)
    plant = QuadrotorPlant(cfg.vehicle, cfg.disturbance, batch)
    plant.reset(initial_state(cfg))
    ref, rate = helix(0.0, yaw)
    ctrl.reset(plant.state, ref, rate)
    chunk = np.arange(CHUNK) * DT
    first = ref if batch is None else np.broadcast_to(ref, (n, 4))
    plant.step(ctrl.step(first, plant.state, DT), 0.0, DT)  # compile before timing
    steps, t0 = 1, time.perf_counter()
    while True:
        # The references of the next CHUNK steps, the same for every vehicle (views, no copy).
        refs, _ = helix(steps * DT + chunk, yaw)
        rows = refs if batch is None else np.broadcast_to(refs[:, None, :], (CHUNK, n, 4))
        for k in range(CHUNK):
            plant.step(ctrl.step(rows[k], plant.state, DT), steps * DT, DT)
            steps += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return (steps - 1) / elapsed


def run_bench(cfg: Config, seconds: float = 1.0) -> dict:
    single = _steps_per_second(cfg, None, seconds)
    batch = {n: _steps_per_second(cfg, n, seconds) * n for n in BATCHES}
    return {
        "single_us_per_step": 1e6 / single,
        "realtime_factor": single * DT,
        "batch_vehicle_steps_per_s": batch,
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        },
    }


def format_bench(result: dict) -> str:
    lines = [
        f"single vehicle: {result['single_us_per_step']:.1f} us per 1 ms step "
        f"({result['realtime_factor']:.0f}x real time)",
        "batch:",
    ]
    for n, v in result["batch_vehicle_steps_per_s"].items():
        lines.append(f"  N = {n:>6}: {v:14,.0f} vehicle-steps/s")
    return "\n".join(lines)
