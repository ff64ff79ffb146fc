"""What the benchmarks read about the machine they run on."""

from __future__ import annotations

import os


def steal_s() -> float:
    """CPU time (s, all CPUs) the hypervisor has taken from this machine (/proc/stat)."""
    try:
        with open("/proc/stat") as f:
            return int(f.readline().split()[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")
