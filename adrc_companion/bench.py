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
#: The batch (one of BATCHES) whose steps are also timed kernel by kernel: one thread (below
#: PARALLEL_MIN_BATCH), large enough that the Python around each call is a small part.
SPLIT_BATCH = 100


def steps_per_second(
    cfg: Config,
    batch: int | None,
    seconds: float,
    split: list | None = None,
    spread: float = 0.0,
) -> float:
    """Closed-loop steps (controller + plant, 1 ms) per second of wall time, tracking the
    Table 4 helix (from its start, Eqs. 65-66 disturbances on). Every vehicle starts alike,
    or with ``spread`` each of a batch's 12 states offset by its own normal draw of that
    standard deviation (m, m/s, rad, rad/s; seeded): the kernel leaves out what none of a
    block's vehicles needs, which vehicles alike need together least often.
    With ``split``, each step's (controller, plant) seconds are appended to it."""
    n = 1 if batch is None else batch
    yaw = cfg.experiments.tracking.yaw
    ctrl = CascadeController(CONTROLLERS["Proposed"](cfg), batch)
    plant = QuadrotorPlant(cfg.vehicle, cfg.disturbance, batch)
    start = initial_state(cfg)
    if batch is not None and spread > 0.0:
        start = start + np.random.default_rng(0).normal(0.0, spread, (n, 12))
    plant.reset(start)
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
            if split is None:
                plant.step(ctrl.step(rows[k], plant.state, DT), steps * DT, DT)
            else:
                t_start = time.perf_counter()
                wrench = ctrl.step(rows[k], plant.state, DT)
                t_mid = time.perf_counter()
                plant.step(wrench, steps * DT, DT)
                split.append((t_mid - t_start, time.perf_counter() - t_mid))
            steps += 1
        elapsed = time.perf_counter() - t0
        if elapsed >= seconds:
            return (steps - 1) / elapsed


def run_bench(cfg: Config, seconds: float = 1.0, repeat: int = 3, spread: float = 0.0) -> dict:
    """Every figure measured ``repeat`` times, the repeats interleaved (one pass over all
    figures, then the next). The headline figures are the best run of each, as ``timeit``
    reports: other processes only ever slow a run down. All runs are in ``runs``."""
    singles: list[float] = []
    batches: dict[int, list[float]] = {n: [] for n in BATCHES}
    # The split is timed during the SPLIT_BATCH runs themselves (its two extra clock reads
    # cost well under 1 % of that batch's step).
    split: list[tuple[float, float]] = []
    for _ in range(repeat):
        singles.append(1e6 / steps_per_second(cfg, None, seconds))
        for n in BATCHES:
            rate = steps_per_second(cfg, n, seconds, split if n == SPLIT_BATCH else None, spread)
            batches[n].append(rate * n)
    controller, plant = np.median(np.array(split), axis=0) / SPLIT_BATCH * 1e9
    best = min(singles)
    return {
        "single_us_per_step": best,
        "realtime_factor": DT * 1e6 / best,
        "batch_vehicle_steps_per_s": {n: max(runs) for n, runs in batches.items()},
        "repeat": repeat,
        "spread": spread,
        "runs": {"single_us_per_step": singles, "batch_vehicle_steps_per_s": batches},
        "split_ns_per_vehicle_step": {
            "batch": SPLIT_BATCH,
            "controller": float(controller),
            "plant": float(plant),
        },
        "machine": {
            "python": platform.python_version(),
            "processor": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
        },
    }


def format_bench(result: dict) -> str:
    runs = result["runs"]
    single = runs["single_us_per_step"]
    lines = [
        f"best of {result['repeat']} runs (median, range)"
        + (f"; batches started with spread {result['spread']:g}:" if result["spread"] else ":"),
        f"single vehicle: {result['single_us_per_step']:.1f} us per 1 ms step "
        f"({result['realtime_factor']:.0f}x real time; median {np.median(single):.1f}, "
        f"{min(single):.1f}-{max(single):.1f} us)",
        "batch:",
    ]
    for n, v in result["batch_vehicle_steps_per_s"].items():
        r = runs["batch_vehicle_steps_per_s"][n]
        lines.append(
            f"  N = {n:>6}: {v:14,.0f} vehicle-steps/s "
            f"(median {np.median(r) / 1e6:.2f} M, {min(r) / 1e6:.2f}-{max(r) / 1e6:.2f} M)"
        )
    split = result["split_ns_per_vehicle_step"]
    lines.append(
        f"per vehicle-step at N = {split['batch']} (one thread, medians): controller "
        f"{split['controller']:.0f} ns, plant {split['plant']:.0f} ns"
    )
    return "\n".join(lines)
