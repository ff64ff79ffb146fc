"""The batch benchmark repeated over time: how its figure moves with the machine's load.

Run: ``python benchmarks/batch_speed_over_time.py [--minutes 30] [--interval 60]
[--batch 10000] [--seconds 1.5] [--target 3e6] [--spread 0] [--json]``.
Every ``--interval`` seconds, one run of ``adrc-companion bench``'s batch measurement
(Proposed pipeline + plant, Table 4 helix, 1 ms steps) for ``--batch`` vehicles, with the
1-minute load average and the CPU time the hypervisor took meanwhile (``steal``, as a
share of the run's CPU time); one line per run as it ends, then the median, the range and
how many runs reached ``--target`` vehicle-steps/s. On a shared virtual machine the figure
moves with what the other tenants do, and the guest may see no steal while it does.

Example: ``python benchmarks/batch_speed_over_time.py --minutes 10 --interval 30``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

from machine import steal_s

from adrc_companion.bench import steps_per_second
from adrc_companion.config import Config, load_config


def one_run(cfg: Config, batch: int, seconds: float, spread: float = 0.0) -> dict:
    """One batch measurement, with the load average and the steal share during it."""
    t0, s0 = time.monotonic(), steal_s()
    rate = steps_per_second(cfg, batch, seconds, spread=spread) * batch
    wall = time.monotonic() - t0
    return {
        "utc": time.strftime("%H:%M:%S", time.gmtime()),
        "vehicle_steps_per_s": rate,
        "load": os.getloadavg()[0],
        "steal_share": (steal_s() - s0) / (wall * (os.cpu_count() or 1)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog="example:\n  python benchmarks/batch_speed_over_time.py --minutes 10 --interval 30",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("--minutes", type=float, default=30.0, help="how long to keep measuring")
    ap.add_argument("--interval", type=float, default=60.0, help="s from a run's start to the next")
    ap.add_argument("--batch", type=int, default=10000, help="vehicles in the batch")
    ap.add_argument("--seconds", type=float, default=1.5, help="length of one run (s)")
    ap.add_argument("--target", type=float, default=3e6, help="vehicle-steps/s to count runs by")
    ap.add_argument(
        "--spread", type=float, default=0.0, help="as adrc-companion bench --spread (default 0)"
    )
    ap.add_argument("--json", action="store_true", help="write the runs and summary as JSON")
    args = ap.parse_args()
    cfg = load_config()
    runs, end = [], time.monotonic() + 60.0 * args.minutes
    while not runs or time.monotonic() < end:
        start = time.monotonic()
        runs.append(one_run(cfg, args.batch, args.seconds, args.spread))
        r = runs[-1]
        print(
            f"{r['utc']}  {r['vehicle_steps_per_s'] / 1e6:5.2f} M vehicle-steps/s  "
            f"load {r['load']:4.2f}  steal {100 * r['steal_share']:4.1f} %",
            file=sys.stderr if args.json else sys.stdout,
            flush=True,
        )
        pause = min(args.interval - (time.monotonic() - start), end - time.monotonic())
        time.sleep(max(0.0, pause))
    rates = [r["vehicle_steps_per_s"] for r in runs]
    summary = {
        "batch": args.batch,
        "spread": args.spread,
        "runs": len(runs),
        "median": statistics.median(rates),
        "min": min(rates),
        "max": max(rates),
        "target": args.target,
        "at_or_above_target": sum(v >= args.target for v in rates),
    }
    if args.json:
        print(json.dumps({"summary": summary, "runs": runs}, indent=2))
    else:
        print(
            f"{len(runs)} runs of N = {args.batch}: median {summary['median'] / 1e6:.2f} M, "
            f"{summary['min'] / 1e6:.2f}-{summary['max'] / 1e6:.2f} M; "
            f"{summary['at_or_above_target']} of {len(runs)} at or above {args.target / 1e6:g} M"
        )


if __name__ == "__main__":
    main()
