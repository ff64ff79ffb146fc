"""MAVProxy detects sitl-mock, falls back from FTP to the plain parameter list, and arms it."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sitl_mock.config import VehicleConfig
from sitl_mock.params import ParamTable
from sitl_mock.process import OutputReader

pytestmark = pytest.mark.network

MAVPROXY = Path(sys.executable).with_name("mavproxy.py")


@pytest.mark.skipif(not MAVPROXY.exists(), reason="MAVProxy is not installed")
def test_mavproxy_detects_downloads_params_and_arms(mock_factory, tmp_path):
    mock = mock_factory()
    cmd = [
        sys.executable, str(MAVPROXY), f"--master=udpin:127.0.0.1:{mock.gcs_port}",
        f"--state-basedir={tmp_path}", "--default-modules=param,ftp,arm,mode,cmdlong",
    ]  # fmt: skip
    proc = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True, cwd=tmp_path, env=dict(os.environ, MAVLINK20="1"),
    )  # fmt: skip
    seen: list[str] = []
    output = OutputReader(proc.stdout)
    try:
        deadline = time.monotonic() + 40.0
        while time.monotonic() < deadline and not any("ARMED" in s for s in seen):
            line = output.next_line(max(deadline - time.monotonic(), 0.0))
            if line is None:
                break
            seen.append(line)
            if "Received" in line and "parameters" in line:
                proc.stdin.write("arm throttle\n")
                proc.stdin.flush()
    finally:
        if proc.poll() is None:
            try:
                proc.stdin.write("exit\n")
                proc.stdin.flush()
                proc.wait(3)
            except (OSError, subprocess.TimeoutExpired):
                proc.kill()
                proc.wait(5)
    text = "\n".join(seen)
    assert "Detected vehicle 1:1" in text
    vc = VehicleConfig()
    count = len(ParamTable("px4", vc.mass, vc.gravity, vc.max_rotor_thrust))
    assert f"Received {count} parameters" in text  # every one, after the FTP refusal
    assert "ARMED" in text
