"""Each safety case driven for real: separate processes, free ports, bounded waits.

The mock runs in real time (PX4 flavour, 4 ms exchanges) unless a case needs lockstep; the
companion flies ``hover`` at 250 Hz. A second pymavlink client on the mock's ground-station
link watches (and, for the mode case, takes over).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import signal
import socket
import threading
import time

import numpy as np
import pytest
from companion_helpers import CONFIG, Companion, finish, stop, wait_line
from gcs_client import Gcs
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.process import free_udp_port

pytestmark = pytest.mark.network

POSCTL = 3 << 16


def px4_mode(hb) -> tuple[int, int]:
    return (hb.custom_mode >> 16) & 0xFF, (hb.custom_mode >> 24) & 0xFF


def start(mock_factory, tmp_path, *fly_args, lockstep=False, mock_args=()):
    extra = ["--lockstep", "--lockstep-timeout", "1"] if lockstep else []
    mock = mock_factory("--config", str(CONFIG), *extra, *mock_args)
    run = tmp_path / "run"
    args = ["fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--config", str(CONFIG),
            "--trajectory", "hover", "--takeoff", "1.5", "--rate", "250", "--log", str(run),
            *(["--lockstep"] if lockstep else []), *fly_args]  # fmt: skip
    proc = Companion(*args)
    return mock, proc, run


@contextlib.contextmanager
def watched_flight(mock_factory, tmp_path, *fly_args):
    """``start`` a flight and a ground-station client on the mock; on exit the client is
    closed and the companion stopped (by PID)."""
    mock, proc, run = start(mock_factory, tmp_path, *fly_args)
    gcs = Gcs(mock.gcs_port)
    try:
        yield mock, proc, run, gcs
    finally:
        gcs.close()
        stop(proc)


def flying(proc, seen, timeout=30.0):
    line = wait_line(proc, "flying:", timeout, seen)
    assert line is not None, "\n".join(seen)


def test_sigint_lands_disarms_flushes_and_exits_0(mock_factory, tmp_path):
    _mock, proc, run = start(mock_factory, tmp_path, "--duration", "30")
    seen: list[str] = []
    try:
        flying(proc, seen)
        time.sleep(2.0)
        proc.send_signal(signal.SIGINT)
        code = finish(proc, 40.0, seen)
    finally:
        stop(proc)
    text = "\n".join(seen)
    assert code == 0, text
    assert "SIGINT: landing" in text and "disarmed" in text, text
    assert "Traceback" not in text
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["companion"]["exit_code"] == 0
    assert (run / "mavlink.tlog").stat().st_size > 0


@pytest.mark.parametrize("loss", ["keep", "land"])
def test_kill9_leaves_the_offboard_loss_failsafe_to_act(mock_factory, tmp_path, loss):
    """``--offboard-loss land`` sets COM_OBL_RC_ACT = 4 at connect and the vehicle lands
    after the kill; left as it is (0, Position mode, as PX4's default) the companion warns
    that it needs RC."""
    seen: list[str] = []
    args = ("--duration", "30", "--offboard-loss", loss)
    with watched_flight(mock_factory, tmp_path, *args) as (_, proc, _, gcs):
        flying(proc, seen)
        text = "\n".join(seen)
        if loss == "land":
            assert "offboard-loss failsafe: Land (COM_OBL_RC_ACT = 4)" in text, text
        else:
            assert "COM_OBL_RC_ACT = 0 (Position mode), which needs a pilot" in text, text
        time.sleep(1.5)
        hb = gcs.latest("HEARTBEAT", 3.0)
        assert hb is not None and px4_mode(hb)[0] == 6  # OFFBOARD while the companion flies
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        text = gcs.recv("STATUSTEXT", 6.0, lambda m: "offboard lost" in m.text)
        assert text is not None, "no offboard-loss failsafe"
        hb = gcs.latest("HEARTBEAT", 3.0)
        assert hb is not None and px4_mode(hb)[0] != 6
        if loss == "land":
            assert px4_mode(hb) == (4, 6)  # AUTO.LAND


def test_started_too_early_the_companion_waits_saying_why(mock_factory, tmp_path):
    """The mock's pre-arm checks fail for its first 15 s (``--boot``, as PX4's EKF2 aligns):
    the companion waits, names it, and flies once they pass; before this it was refused
    six times and exited 1 with no reason."""
    _mock, proc, _run = start(mock_factory, tmp_path, "--duration", "1", mock_args=["--boot", "15"])
    seen: list[str] = []
    try:
        code = finish(proc, 60.0, seen)
    finally:
        stop(proc)
    text = "\n".join(seen)
    assert code == 0, text
    assert "waiting for the vehicle: pre-arm checks failing" in text, text
    assert "refused" not in text and "the vehicle is ready" in text, text
    assert text.index("the vehicle is ready") < text.index("armed")


def test_not_ready_in_time_it_gives_up_and_leaves_the_vehicle_as_it_was(mock_factory, tmp_path):
    mock, proc, _run = start(
        mock_factory, tmp_path, "--ready-timeout", "3", mock_args=["--boot", "600"]
    )
    gcs = Gcs(mock.gcs_port)
    seen: list[str] = []
    try:
        code = finish(proc, 40.0, seen)
        hb = gcs.heartbeat()
    finally:
        gcs.close()
        stop(proc)
    text = "\n".join(seen)
    assert code == 1, text
    assert "not ready within 3 s: pre-arm checks failing" in text, text
    assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert px4_mode(hb)[0] != 6  # never put in OFFBOARD


def test_mode_change_by_a_ground_station_stops_commanding(mock_factory, tmp_path):
    seen: list[str] = []
    with watched_flight(mock_factory, tmp_path, "--duration", "30") as (_, proc, _, gcs):
        flying(proc, seen)
        time.sleep(1.5)
        assert gcs.heartbeat() is not None
        assert gcs.set_px4_mode(POSCTL) == mavlink.MAV_RESULT_ACCEPTED
        t0 = time.monotonic()
        # "At once": the companion reports the takeover (and stops sending) within a second;
        # writing the run folder afterwards may take longer on a loaded machine.
        line = wait_line(proc, "mode changed to POSCTL by someone else", 5.0, seen)
        took = time.monotonic() - t0
        assert line is not None, "\n".join(seen)
        assert took < 1.0
        code = finish(proc, 10.0, seen)
        assert code == 3, "\n".join(seen)
        # The companion does not fight it: the vehicle stays in POSCTL.
        time.sleep(1.0)
        hb = gcs.latest("HEARTBEAT", 3.0)
        assert hb is not None and px4_mode(hb) == (3, 0)


@pytest.mark.parametrize("lockstep", [False, True], ids=["realtime", "lockstep"])
def test_stale_telemetry_safe_command_then_resume(mock_factory, tmp_path, lockstep):
    # Lockstep runs faster than real time: a longer flight leaves time to stop the mock in it.
    duration = "20" if lockstep else "3"
    mock, proc, _run = start(mock_factory, tmp_path, "--duration", duration, "--hold-after", "5",
                             lockstep=lockstep)  # fmt: skip
    seen: list[str] = []
    try:
        flying(proc, seen)
        time.sleep(1.0)
        os.kill(mock.proc.pid, signal.SIGSTOP)  # the mock goes silent
        try:
            assert wait_line(proc, "telemetry stale", 5.0, seen) is not None, "\n".join(seen)
        finally:
            os.kill(mock.proc.pid, signal.SIGCONT)
        assert wait_line(proc, "telemetry back", 5.0, seen) is not None, "\n".join(seen)
        code = finish(proc, 40.0, seen)
    finally:
        stop(proc)
    text = "\n".join(seen)
    assert code == 0, text
    assert "Traceback" not in text


def test_persistent_stale_telemetry_asks_to_hold(mock_factory, tmp_path):
    seen: list[str] = []
    flight = watched_flight(mock_factory, tmp_path, "--duration", "30", "--hold-after", "0.5")
    with flight as (mock, proc, _, gcs):
        flying(proc, seen)
        time.sleep(1.0)
        os.kill(mock.proc.pid, signal.SIGSTOP)
        try:
            assert wait_line(proc, "asking the autopilot to hold", 5.0, seen) is not None
        finally:
            time.sleep(0.3)
            os.kill(mock.proc.pid, signal.SIGCONT)
        code = finish(proc, 10.0, seen)
        text = "\n".join(seen)
        assert code == 4, text
        assert "Traceback" not in text
        hb = gcs.recv("HEARTBEAT", 5.0, lambda m: px4_mode(m) == (4, 3))
        assert hb is not None, "vehicle not in AUTO.LOITER"


def test_nan_in_the_controller_output_is_never_sent(mock_factory, tmp_path):
    mock_dir = tmp_path / "mock"
    mock = mock_factory("--config", str(CONFIG), "--lockstep", "--lockstep-timeout", "1",
                        log_dir=mock_dir)  # fmt: skip
    run = tmp_path / "run"
    proc = Companion(
        "fly", "--connect", f"udpin:127.0.0.1:{mock.api_port}", "--config", str(CONFIG),
        "--trajectory", "hover", "--takeoff", "1.5", "--lockstep", "--log", str(run),
        "--inject-nan-at", "2.0", "--hold-after", "0.5", "--duration", "30",
    )  # fmt: skip
    gcs = Gcs(mock.gcs_port)
    seen: list[str] = []
    try:
        code = finish(proc, 60.0, seen)
        text = "\n".join(seen)
        assert code == 4, text
        assert "unsafe command (non-finite controller output)" in text, text
        assert "asking the autopilot to hold" in text
        hb = gcs.recv("HEARTBEAT", 5.0, lambda m: px4_mode(m) == (4, 3))
        assert hb is not None, "vehicle not in AUTO.LOITER"
    finally:
        gcs.close()
        stop(proc)
    mock.stop()
    truth = np.loadtxt(mock_dir / "truth.csv", delimiter=",", comments=("#", "t_s"))
    assert np.all(np.isfinite(truth))  # no NaN ever reached the vehicle
    with np.load(run / "log.npz") as z:
        assert np.isnan(z["wrench"]).any()  # the controller did produce NaN
        assert np.all(np.isfinite(z["setpoint"]))  # ... and only finite setpoints went out


PX4_PARAMS = {"MPC_THR_HOVER": 0.5, "COM_OF_LOSS_T": 1.0}


class Px4WithoutMockParams:
    """What the companion sees of a real PX4 1.14 on its offboard link, as far as the output
    choice goes: HEARTBEAT (PX4, quadrotor), AUTOPILOT_VERSION 1.14 on request, the PX4
    parameters it asks for, and silence for MOCK_THR_FS (PX4 does not answer unknown names).
    A pymavlink peer on real UDP, in a thread; bounded by ``close``."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1,
                                               source_component=1)  # fmt: skip
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        mav, next_beat = self.conn.mav, 0.0
        while not self.done.is_set():
            if time.monotonic() >= next_beat:
                next_beat = time.monotonic() + 0.1
                mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                   mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 0, 3)  # fmt: skip
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is None:
                continue
            if msg.get_type() == "PARAM_REQUEST_READ":
                name = msg.param_id if isinstance(msg.param_id, str) else msg.param_id.decode()
                if name in PX4_PARAMS:
                    mav.param_value_send(name.encode(), PX4_PARAMS[name],
                                         mavlink.MAV_PARAM_TYPE_REAL32, 2, 0)  # fmt: skip
            elif msg.get_type() == "COMMAND_LONG":
                mav.command_ack_send(msg.command, mavlink.MAV_RESULT_ACCEPTED)
                if msg.command == mavlink.MAV_CMD_REQUEST_MESSAGE and int(msg.param1) == 148:
                    version = (1 << 24) | (14 << 16) | (0 << 8) | 255
                    mav.autopilot_version_send(0, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8,
                                               0, 0, 0)  # fmt: skip

    def close(self) -> None:
        self.done.set()
        self.thread.join(5.0)
        self.conn.close()


def test_actuator_output_on_a_px4_is_refused_not_flown_blind(tmp_path):
    """PX4 1.14 and later decode and ignore SET_ACTUATOR_CONTROL_TARGET: asked for
    ``--output actuator`` on a PX4 that is not sitl-mock, the companion says so and exits 2
    without arming or sending a setpoint."""
    port = free_udp_port()
    proc = Companion("fly", "--connect", f"udpin:127.0.0.1:{port}", "--output", "actuator",
                     "--config", str(CONFIG), "--log", str(tmp_path / "run"))  # fmt: skip
    px4 = Px4WithoutMockParams(port)
    seen: list[str] = []
    try:
        code = finish(proc, 30.0, seen)
    finally:
        px4.close()
        stop(proc)
    text = "\n".join(seen)
    assert code == 2, text
    assert "PX4 1.14 decodes and ignores SET_ACTUATOR_CONTROL_TARGET" in text, text
    assert "--output attitude" in text and "Traceback" not in text
    assert "armed" not in text.lower()


def test_an_internal_error_asks_to_hold_and_keeps_the_run_folder(mock_factory, tmp_path):
    """A bug in the loop (an exception, injected by a test hook 1 s into the flight): the
    companion asks the vehicle to hold, writes the run folder and exits 5, reporting it."""
    seen: list[str] = []
    flight = watched_flight(mock_factory, tmp_path, "--duration", "30", "--inject-error-at", "1.0")
    with flight as (_, proc, run, gcs):
        code = finish(proc, 40.0, seen)
        text = "\n".join(seen)
        assert code == 5, text
        assert "internal error (RuntimeError: injected fault (test hook))" in text, text
        assert "the autopilot holds position" in text, text
        hb = gcs.recv("HEARTBEAT", 5.0, lambda m: px4_mode(m) == (4, 3))
        assert hb is not None, "vehicle not in AUTO.LOITER"
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["companion"]["exit_code"] == 5
    assert (run / "mavlink.tlog").stat().st_size > 0 and (run / "log.npz").exists()


class CorruptingRelay:
    """Between the mock's API link and the companion, in a thread: every ``every``-th
    ODOMETRY reaches the companion re-encoded (valid CRC) with x = NaN, y = +inf; all else
    passes as it came. Bounded by ``close``."""

    def __init__(self, mock, every: int = 5) -> None:
        self.listen = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.listen.bind(("127.0.0.1", mock.api_port))  # where the mock pushes
        self.to_mock = ("127.0.0.1", mock.api_local)
        self.port = free_udp_port()  # where the companion listens
        self.every, self.odometry, self.corrupted = every, 0, 0
        self.mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True
        self.back: tuple[str, int] | None = None
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.out = out
        while not self.done.is_set():
            ready, _, _ = select.select([self.listen, out], [], [], 0.1)
            if out in ready:  # the companion's setpoints and commands: to the mock
                data, _ = out.recvfrom(4096)
                self.listen.sendto(data, self.to_mock)
            if self.listen in ready:
                data, _ = self.listen.recvfrom(4096)
                for msg in self.parser.parse_buffer(data) or []:
                    out.sendto(self._maybe_corrupt(msg), ("127.0.0.1", self.port))
        out.close()

    def _maybe_corrupt(self, msg) -> bytes:
        if msg.get_type() != "ODOMETRY":
            return bytes(msg.get_msgbuf())
        self.odometry += 1
        if self.odometry % self.every:
            return bytes(msg.get_msgbuf())
        self.corrupted += 1
        fields = {name: getattr(msg, name) for name in msg.get_fieldnames()}
        fields.update(x=math.nan, y=math.inf)
        bad = mavlink.MAVLink_odometry_message(**fields)
        self.mav.seq = msg.get_seq()
        return bytes(bad.pack(self.mav))

    def close(self) -> None:
        self.done.set()
        self.thread.join(5.0)
        self.listen.close()


def test_non_finite_telemetry_is_rejected_counted_and_never_stepped(mock_factory, tmp_path):
    """A fifth of the ODOMETRY samples carry NaN/inf positions in valid frames: each is
    rejected (``rejected_samples`` in metrics.json), never stepped, and no setpoint sent is
    non-finite. Not asserted, measured: the hover is lost (2.6 m rms, torques saturated
    from 0.5 s): with every fifth step 8 ms instead of 4 the torque-level cascade (actuator
    output, 250 Hz) does not hold; the cause is not yet isolated (issue 19)."""
    mock = mock_factory("--config", str(CONFIG))
    relay = CorruptingRelay(mock)
    run = tmp_path / "run"
    proc = Companion(
        "fly", "--connect", f"udpin:127.0.0.1:{relay.port}", "--config", str(CONFIG),
        "--trajectory", "hover", "--takeoff", "1.5", "--duration", "3", "--rate", "250",
        "--log", str(run),
    )  # fmt: skip
    seen: list[str] = []
    try:
        code = finish(proc, 60.0, seen)
    finally:
        stop(proc)
        relay.close()
    text = "\n".join(seen)
    assert code == 0, text
    metrics = json.loads((run / "metrics.json").read_text())
    rejected = metrics["companion"]["rejected_samples"]
    # The relay goes on corrupting after the companion has closed its link: <= its count.
    assert 100 < rejected <= relay.corrupted, (rejected, relay.corrupted)
    with np.load(run / "log.npz") as z:
        assert np.all(np.isfinite(z["state"])) and np.all(np.isfinite(z["setpoint"]))
