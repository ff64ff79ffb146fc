"""Shared helpers of the companion's integration tests: run ``adrc-companion`` as a child."""

from __future__ import annotations

import os
import selectors
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "configs" / "paper.yaml"


def companion(*args: str) -> subprocess.Popen:
    """Start ``adrc-companion ARGS`` (stdout+stderr merged, text)."""
    env = dict(os.environ, MAVLINK20="1", PYTHONUNBUFFERED="1")
    return subprocess.Popen(
        [sys.executable, "-m", "adrc_companion.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
        cwd=REPO,
    )


def wait_line(proc: subprocess.Popen, needle: str, timeout: float, seen: list[str]) -> str | None:
    """Read lines until one contains ``needle`` (returned) or ``timeout`` s; all go to ``seen``."""
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            if not sel.select(timeout=min(0.2, max(deadline - time.monotonic(), 0.0))):
                if proc.poll() is not None:
                    break
                continue
            line = proc.stdout.readline()
            if not line:
                break
            seen.append(line.rstrip("\n"))
            if needle in line:
                return line
    finally:
        sel.close()
    return None


def finish(proc: subprocess.Popen, timeout: float, seen: list[str]) -> int:
    """Wait for exit (reading output); kill by PID after ``timeout`` s. Returns the code."""
    wait_line(proc, "\0never\0", timeout, seen)
    try:
        proc.wait(max(0.1, 1.0))
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(10)
    rest = proc.stdout.read() if proc.stdout else ""
    seen.extend(rest.splitlines())
    if proc.stdout:
        proc.stdout.close()
    return proc.returncode


def stop(proc: subprocess.Popen) -> None:
    """Make sure a child is gone (SIGKILL by PID if it still runs)."""
    if proc.poll() is None:
        proc.kill()
        proc.wait(10)


def load_log(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "log.npz") as z:
        return {k: z[k] for k in z.files}
