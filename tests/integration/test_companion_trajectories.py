"""The other trajectories and links, flown for real against ``sitl-mock --lockstep``.

figure8 and a waypoint CSV in the NED frame: the companion's flight equals the offline
replay (``experiments.mirror``) of the same trajectory exactly, as the helix does in
``test_companion_lockstep.py``, so the trajectory the companion builds from the command
line is the one the offline code flies. Links: the mock listening on ``tcpin`` and the
companion connecting with ``tcp:`` (mavutil's TCP path, not the UDP fast path); the mock
listening on ``udpin`` and the companion sending first with ``udpout:``; serial
(``DEVICE,BAUD``) through a pseudo-terminal bridged to the mock's UDP link.
"""

from __future__ import annotations

import json
import math
import os
import select
import socket
import threading
import time

import numpy as np
import pytest
from companion_helpers import CONFIG, flight_normalisation, load_log, run_companion
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from adrc_companion.config import load_config
from adrc_companion.experiments.mirror import mirror_flight
from adrc_companion.trajectories import make_trajectory
from sitl_mock.process import free_tcp_port, free_udp_port

pytestmark = pytest.mark.network

PERIOD_US = 2000
#: t, x, y, z (NED: north, east, down), yaw (NED, about +down): up to 1.2 m, east, back
#: (quintic segments, at rest at each waypoint).
WAYPOINTS_NED = """# frame: ned
t,x,y,z,yaw
0,0,0,-1.0,0
2,0.5,0.3,-1.2,0.3
4,0.0,0.6,-1.0,0
"""


def fly_lockstep(mock_factory, tmp_path, trajectory, duration, link="udpin"):
    """Fly ``trajectory`` in lockstep over ``link`` (the companion's side: ``udpin`` where
    the mock pushes, ``udpout`` to where the mock listens, ``tcp``); returns (exit code,
    output lines, run folder)."""
    if link == "tcp":
        port = free_tcp_port()
        mock_link = ["--api", "none", "--bind", f"tcpin:127.0.0.1:{port}"]
        url = f"tcp:127.0.0.1:{port}"
    elif link == "udpout":
        port = free_udp_port()
        mock_link = ["--api", "none", "--bind", f"udpin:127.0.0.1:{port}"]
        url = f"udpout:127.0.0.1:{port}"
    else:
        mock_link, url = [], None
    mock = mock_factory("--config", str(CONFIG), "--lockstep", "--period", "0.002",
                        "--lockstep-timeout", "5", *mock_link)  # fmt: skip
    run = tmp_path / "run"
    code, seen = run_companion(
        "fly", "--connect", url or f"udpin:127.0.0.1:{mock.api_port}", "--lockstep",
        "--rate", "500", "--trajectory", trajectory, "--duration", str(duration),
        "--log", str(run), "--config", str(CONFIG),
        timeout=90.0,
    )  # fmt: skip
    return code, seen, run


def mirrored(run, trajectory, duration):
    """The offline replay of the flight in ``run`` (same normalisation, engagement)."""
    cfg = load_config(CONFIG)
    metrics = json.loads((run / "metrics.json").read_text())
    norm = flight_normalisation(metrics, cfg)
    log = load_log(run)
    traj = make_trajectory(trajectory, cfg.experiments.tracking.yaw, duration)
    return log, metrics, mirror_flight(cfg, traj, norm, PERIOD_US, round(log["t"][0] * 1e6))


@pytest.mark.parametrize("kind", ["figure8", "waypoints_ned"])
def test_trajectory_flight_equals_its_offline_replay(mock_factory, tmp_path, kind):
    if kind == "figure8":
        trajectory, duration = "figure8", 6.0
    else:
        path = tmp_path / "waypoints.csv"
        path.write_text(WAYPOINTS_NED)
        trajectory, duration = str(path), 5.0
    code, seen, run = fly_lockstep(mock_factory, tmp_path, trajectory, duration)
    assert code == 0, "\n".join(seen)
    log, metrics, mirror = mirrored(run, trajectory, duration)
    assert len(mirror.t) == len(log["t"])
    np.testing.assert_array_equal(mirror.observed, log["state"])
    np.testing.assert_array_equal(mirror.wrench, log["wrench"])
    track = np.load(run / "segment.npy") == "track"
    ref = log["reference"][track]
    assert np.ptp(ref[:, 0]) > 0.3 and np.ptp(ref[:, 1]) > 0.3  # it went somewhere
    if kind == "waypoints_ned":
        # NED -> the paper's world frame: y and z flip; the 2 s waypoint, 1.2 m up, west.
        at2 = np.argmin(np.abs(log["t"][track] - (log["t"][track][0] + 2.0)))
        np.testing.assert_allclose(ref[at2], [0.5, -0.3, 1.2, -0.3], atol=2e-3)
    # rms / max measured: 0.040 / 0.10 m (figure8), 0.032 / 0.053 m (waypoints)
    assert metrics["rms_error_m"] < 0.07 and metrics["max_error_m"] < 0.2


@pytest.mark.parametrize("link", ["tcp", "udpout"])
def test_tcp_and_udpout_links_fly_the_same_hover(mock_factory, tmp_path, link):
    code, seen, run = fly_lockstep(mock_factory, tmp_path, "hover", 3.0, link=link)
    assert code == 0, "\n".join(seen)
    assert any(f"connected to px4 1.15.4 sysid 1 on {link}:" in line for line in seen), seen
    log, metrics, mirror = mirrored(run, "hover", 3.0)
    np.testing.assert_array_equal(mirror.wrench, log["wrench"])  # bit for bit over TCP too
    assert metrics["rms_error_m"] < 0.05
    assert (run / "mavlink.tlog").stat().st_size > 0


class SerialBridge:
    """A pseudo-terminal standing in for an autopilot's serial port, joined to the mock's
    UDP API link: bytes from the mock go to the pty as they come; bytes from the companion
    are cut into whole MAVLink frames (one datagram each) for the mock."""

    def __init__(self, mock) -> None:
        self.master, slave = os.openpty()
        self.device = os.ttyname(slave)
        os.close(slave)  # the companion opens it by name
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind(("127.0.0.1", mock.api_port))  # where the mock pushes
        self.to_mock = ("127.0.0.1", mock.api_local)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self.done.is_set():
            ready, _, _ = select.select([self.udp, self.master], [], [], 0.1)
            if self.udp in ready:
                data, _ = self.udp.recvfrom(4096)
                os.write(self.master, data)
            if self.master in ready:
                try:
                    chunk = os.read(self.master, 4096)
                except OSError:  # no one has the pty open (yet, or any more)
                    time.sleep(0.01)
                    continue
                for msg in self.parser.parse_buffer(chunk) or []:
                    if msg.get_type() != "BAD_DATA":
                        self.udp.sendto(bytes(msg.get_msgbuf()), self.to_mock)

    def close(self) -> None:
        self.done.set()
        self.thread.join(5.0)
        self.udp.close()
        os.close(self.master)


def test_serial_link_flies_the_same_hover(mock_factory, tmp_path):
    """``--connect DEVICE,BAUD`` (mavutil's serial path) through a pseudo-terminal."""
    mock = mock_factory("--config", str(CONFIG), "--lockstep", "--period", "0.002",
                        "--lockstep-timeout", "5")  # fmt: skip
    bridge = SerialBridge(mock)
    run = tmp_path / "run"
    try:
        code, seen = run_companion(
            "fly", "--connect", f"{bridge.device},921600", "--lockstep", "--rate", "500",
            "--trajectory", "hover", "--duration", "2", "--log", str(run),
            "--config", str(CONFIG), timeout=90.0,
        )  # fmt: skip
    finally:
        bridge.close()
    assert code == 0, "\n".join(seen)
    assert any(f"on {bridge.device},921600" in line for line in seen), "\n".join(seen)
    log, metrics, mirror = mirrored(run, "hover", 2.0)
    np.testing.assert_array_equal(mirror.wrench, log["wrench"])  # bit for bit over serial too
    assert metrics["rms_error_m"] < 0.05


#: World frame (z up, yaw about +z): a yaw ramp from 2.9 to 3.4 rad, across +pi, on a point.
YAW_ACROSS_PI = """# frame: world
t,x,y,z,yaw
0,0,0,1.0,2.9
3,0,0,1.0,3.4
"""


def test_a_yaw_reference_across_pi_is_followed_the_short_way(mock_factory, tmp_path):
    """Telemetry yaw wraps at ±pi; the reference does not. Before the unwrapping the same
    flight gave 28 of yaw IAE and metres of excursion (the review's finding)."""
    path = tmp_path / "yaw.csv"
    path.write_text(YAW_ACROSS_PI)
    code, seen, run = fly_lockstep(mock_factory, tmp_path, str(path), 5.0)
    assert code == 0, "\n".join(seen)
    log = load_log(run)
    metrics = json.loads((run / "metrics.json").read_text())
    track = np.load(run / "segment.npy") == "track"
    psi, psi_ref = log["state"][track, 8], log["reference"][track, 3]
    assert psi_ref.max() > math.pi and psi.max() > math.pi  # it crossed, continuously
    assert np.max(np.abs(np.diff(psi))) < 0.05
    assert np.max(np.abs(psi - psi_ref)) < 0.1
    # measured: yaw IAE 0.0155, position rms 0.0030 m
    assert metrics["iae"]["psi"] < 0.1 and metrics["rms_error_m"] < 0.05
