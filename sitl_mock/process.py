"""``sitl-mock`` as a child process on free loopback ports, for tools, tests and benchmarks.

A child's output is read on a thread (``OutputReader``): a ``select`` followed by a
buffered ``readline`` loses every line that arrived in the same burst as the first (they
sit in Python's buffer while ``select`` waits on the empty pipe), and a pipe nobody reads
blocks a chatty child once 64 KiB are waiting.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO

#: How long to wait for the ready line (s). The first start after an install compiles the
#: plant (numba caches it for later starts): 28.5 s alone on this 2-CPU machine in a slow
#: hour, and longer with other first starts compiling beside it. A child that exits is seen
#: at once, whatever this is.
READY_TIMEOUT_S = 300.0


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


class OutputReader:
    """Every line of a text stream, read on a daemon thread until end of file.

    ``next_line`` hands the lines out in order (a cursor); ``lines`` keeps them all.
    """

    def __init__(self, stream: IO[str]) -> None:
        self.lines: list[str] = []
        self.closed = False
        self._cursor = 0
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._run, args=(stream,), daemon=True)
        self._thread.start()

    def _run(self, stream: IO[str]) -> None:
        try:
            for line in stream:
                with self._cond:
                    self.lines.append(line.rstrip("\n"))
                    self._cond.notify_all()
        except (OSError, ValueError):  # the stream was closed under us
            pass
        finally:
            with self._cond:
                self.closed = True
                self._cond.notify_all()

    def next_line(self, timeout: float) -> str | None:
        """The next unread line, waiting up to ``timeout`` s; None on timeout or at the end."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while self._cursor >= len(self.lines) and not self.closed:
                left = deadline - time.monotonic()
                if left <= 0.0:
                    return None
                self._cond.wait(left)
            if self._cursor >= len(self.lines):
                return None
            self._cursor += 1
            return self.lines[self._cursor - 1]

    def join(self, timeout: float) -> None:
        """Wait up to ``timeout`` s for the end of the stream (the child exited)."""
        self._thread.join(timeout)

    def text(self) -> str:
        with self._cond:
            return "\n".join(self.lines) + ("\n" if self.lines else "")


class MockProcess:
    """A ``sitl-mock`` child on free loopback ports, started and ready.

    ``api_port``/``gcs_port`` are where it pushes (a client listens there: ``url``),
    ``api_local``/``gcs_local`` where it listens. ``gcs=False`` turns the ground-station
    link off. Raises RuntimeError (with the mock's stderr) if no ready line comes.
    """

    def __init__(
        self,
        *extra: str,
        config: str | None = None,
        log_dir: Path | None = None,
        gcs: bool = True,
        ready_timeout: float = READY_TIMEOUT_S,
    ) -> None:
        self.api_port, self.api_local = free_udp_port(), free_udp_port()
        self.gcs_port, self.gcs_local = free_udp_port(), free_udp_port()
        gcs_args = (
            ["--gcs", f"udpout:127.0.0.1:{self.gcs_port}", "--gcs-port", str(self.gcs_local)]
            if gcs
            else ["--gcs", "none"]
        )
        cmd = [
            sys.executable, "-m", "sitl_mock.cli",
            "--api", f"udpout:127.0.0.1:{self.api_port}", "--api-port", str(self.api_local),
            *gcs_args, *extra,
        ]  # fmt: skip
        if config is not None:
            cmd += ["--config", config]
        if log_dir is not None:
            cmd += ["--log", str(log_dir)]
        env = dict(os.environ, MAVLINK20="1")
        self.proc = subprocess.Popen(
            cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env
        )
        self.stdout = OutputReader(self.proc.stdout)
        self.stderr = OutputReader(self.proc.stderr)
        self.ready_line = self.stdout.next_line(ready_timeout) or ""
        if "ready" not in self.ready_line:
            # Its stdout ends when it exits; poll() may not have seen the exit yet.
            exited = self.stdout.closed
            code, err = self.stop()
            why = f"exited ({code})" if exited else f"printed no ready line in {ready_timeout:g} s"
            raise RuntimeError(f"sitl-mock {why}: {err.strip()[-500:]}")

    @property
    def url(self) -> str:
        """The connection string a companion uses for the API link."""
        return f"udpin:127.0.0.1:{self.api_port}"

    def stop(self, timeout: float = 10.0) -> tuple[int, str]:
        """SIGTERM by PID, SIGKILL after ``timeout`` s; returns (exit code, all of stderr)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout)
        self.stdout.join(2.0)
        self.stderr.join(2.0)
        return self.proc.returncode, self.stderr.text()
