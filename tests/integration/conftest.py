"""Fixtures that start ``sitl-mock`` as a separate process on free loopback ports."""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import selectors
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

READY_TIMEOUT_S = 30.0


def free_udp_port() -> int:
    """A UDP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def free_tcp_port() -> int:
    """A TCP port free on 127.0.0.1 right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Mock:
    """A running sitl-mock: ``api_port``/``gcs_port`` are where it pushes (clients listen there),
    ``api_local``/``gcs_local`` where it listens."""

    proc: subprocess.Popen
    api_port: int
    gcs_port: int
    api_local: int
    gcs_local: int
    ready_line: str

    def stop(self, timeout: float = 10.0) -> tuple[int, str]:
        """SIGTERM, wait, SIGKILL if needed; returns (exit code, stderr)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        err = self.proc.stderr.read() if self.proc.stderr else ""
        return self.proc.returncode, err


def start_mock(*extra: str, log_dir: Path | None = None) -> Mock:
    """Start the mock on free ports and wait for its ready line."""
    api, gcs, api_local, gcs_local = (free_udp_port() for _ in range(4))
    cmd = [
        sys.executable, "-m", "sitl_mock.cli",
        "--api", f"udpout:127.0.0.1:{api}", "--api-port", str(api_local),
        "--gcs", f"udpout:127.0.0.1:{gcs}", "--gcs-port", str(gcs_local),
        *extra,
    ]  # fmt: skip
    if log_dir is not None:
        cmd += ["--log", str(log_dir)]
    env = dict(os.environ, MAVLINK20="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + READY_TIMEOUT_S
    line = ""
    while time.monotonic() < deadline and proc.poll() is None:
        if sel.select(timeout=0.2):
            line = proc.stdout.readline()
            break
    sel.close()
    mock = Mock(proc, api, gcs, api_local, gcs_local, line.strip())
    if "ready" not in line:
        code, err = mock.stop()
        raise RuntimeError(f"sitl-mock did not start (exit {code}): {err}")
    return mock


@pytest.fixture
def mock_factory() -> Iterator[Callable[..., Mock]]:
    """Start mocks with ``mock_factory(*args)``; every one is stopped at teardown."""
    started: list[Mock] = []

    def factory(*extra: str, log_dir: Path | None = None) -> Mock:
        mock = start_mock(*extra, log_dir=log_dir)
        started.append(mock)
        return mock

    try:
        yield factory
    finally:
        for mock in started:
            mock.stop()
