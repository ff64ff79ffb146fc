"""Shared helpers of the companion's integration tests: run ``adrc-companion`` as a child."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from adrc_companion.link.setpoints import Normalisation
from sitl_mock.process import OutputReader

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs" / "paper.yaml"


class Companion(subprocess.Popen):
    """``adrc-companion ARGS`` as a child (stdout+stderr merged, text), its lines read on a
    thread (``output``) so that none is lost in a burst."""

    def __init__(self, *args: str) -> None:
        env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
        super().__init__(
            [sys.executable, "-m", "adrc_companion.cli", *args],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=REPO,
        )
        self.output = OutputReader(self.stdout)


def wait_line(proc: Companion, needle: str, timeout: float, seen: list[str]) -> str | None:
    """Read lines until one contains ``needle`` (returned) or ``timeout`` s; all go to ``seen``."""
    deadline = time.monotonic() + timeout
    while True:
        line = proc.output.next_line(max(deadline - time.monotonic(), 0.0))
        if line is None:
            return None
        seen.append(line)
        if needle in line:
            return line


def finish(proc: Companion, timeout: float, seen: list[str]) -> int:
    """Wait for exit (reading output); kill by PID after ``timeout`` s. Returns the code."""
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
    proc.output.join(5.0)
    while (line := proc.output.next_line(0.0)) is not None:
        seen.append(line)
    return proc.returncode


def run_companion(*args: str, timeout: float) -> tuple[int, list[str]]:
    """Run ``adrc-companion ARGS`` to its end (killed by PID after ``timeout`` s): the exit
    code and every line it printed."""
    proc = Companion(*args)
    seen: list[str] = []
    try:
        code = finish(proc, timeout, seen)
    finally:
        stop(proc)
    return code, seen


def stop(proc: subprocess.Popen) -> None:
    """Make sure a child is gone (SIGKILL by PID if it still runs)."""
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)


def load_log(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "log.npz") as z:
        return {k: z[k] for k in z.files}


def flight_normalisation(metrics: dict, cfg) -> Normalisation:
    """The setpoint normalisation a flight used, rebuilt from its ``metrics.json``."""
    n = metrics["companion"]["normalisation"]
    params = {"MOCK_THR_FS": n["thrust_fs_N"], "MPC_THR_HOVER": n["hover"]}
    params.update({f"MOCK_TRQ_FS_{a}": v for a, v in zip("RPY", n["torque_fs_N_m"], strict=True)})
    limits = cfg.controllers.limits
    return Normalisation.from_params(
        params, cfg.nominal.mass * cfg.nominal.gravity, tuple(limits.torque_max), limits.thrust_max
    )
