"""Real autopilot firmware as child processes: PX4 SIH and ArduCopter SITL, for the
``autopilot`` tests (and benchmarks: add ``tests/integration`` to ``sys.path``).

Where the builds are (``find_launcher``): ``$ADRC_PX4_SIH`` / ``$ADRC_ARDUCOPTER_SITL``
name a launcher each; else ``$ADRC_AUTOPILOTS/px4-sih`` and ``.../arducopter-sitl``; with
``ADRC_AUTOPILOTS`` unset, ``<repo>/../shared/autopilots``. ``required()`` is true when
``ADRC_AUTOPILOTS`` is set (``.ci/run`` sets it when ``../shared/autopilots`` exists): a
missing or broken launcher then fails the tests instead of skipping them.

``start_px4()`` / ``start_arducopter()`` pick a free instance number (from ``first``, 3 by
default, since other users of this machine run instances 0-2) at run time: the firmware's
ports are fixed offsets of its instance (``px4_ports``, ``arducopter_ports``), so choosing
the instance whose every port is free to bind (and claiming it with a lock) is how a test
gets free ports from a firmware that cannot be given arbitrary ones. It then starts the
firmware in a working folder of its own, waits (bounded) until it is ready to arm and
returns a
``Firmware``: ``url`` for ``adrc-companion fly --connect``, ``workdir`` (PX4's ULogs in
``workdir/log/**.ulg``, ArduPilot's in ``workdir/logs/``), ``console`` (its stdout and
stderr), ``stop()`` (SIGINT by PID, then SIGTERM, then SIGKILL, each after a bound).

PX4 and its copied ``bin`` folder: the ``px4-*`` module commands are symlinks to ``px4`` in
a build. In a copy that lost them they are 3-byte text files holding ``px4``, and PX4's
start-up script fails at its first ``px4-param`` ("Permission denied"). ``px4_shadow``
then builds a shadow tree in the working folder's parent (``bin/px4`` -> the real binary,
``bin/px4-*`` -> ``px4`` for those files, every other file linked as it is, ``etc`` -> the
real ``etc``) and PX4 is run from it exactly as ``px4-sih`` runs it. An intact folder is
run through ``px4-sih`` itself.

Readiness. PX4: a SYS_STATUS whose ``onboard_control_sensors_health`` has the pre-arm bit
(PX4 1.15 sets it there only, not in ``_present``), with a global position (a
GLOBAL_POSITION_INT with a non-zero latitude). It is read by listening, without sending,
on the very UDP port the companion will listen on (``udpin:127.0.0.1:14540+N``): PX4's
API link answers only the first peer that talks to it, and a listener that never talks
is not a peer; the companion, bound to the same address later, is. ArduCopter: over its
SERIAL1 TCP port (5762+10N; the companion gets SERIAL0, 5760+10N): LOCAL_POSITION_NED
streaming (the EKF has its origin) and the pre-arm bit in SYS_STATUS health.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")

REPO = Path(__file__).resolve().parents[2]
ENV_DIR = "ADRC_AUTOPILOTS"
ENV_LAUNCHER = {"px4": "ADRC_PX4_SIH", "arducopter": "ADRC_ARDUCOPTER_SITL"}
LAUNCHER_NAME = {"px4": "px4-sih", "arducopter": "arducopter-sitl"}
#: MAV_SYS_STATUS_PREARM_CHECK
PREARM_BIT = 1 << 28
#: The first instance number tried: other engineers run instances 0-2 on this machine.
FIRST_INSTANCE = 3
#: Instances tried before giving up.
INSTANCE_TRIES = 12
#: Bounds (s): PX4 SIH boots to "ready to arm" in 36-60 s here, ArduCopter in ~30 s; the
#: machine is shared, so allow about three times that.
PX4_READY_TIMEOUT_S = 180.0
ARDUCOPTER_READY_TIMEOUT_S = 150.0
#: The pre-arm bit must hold this long (s): right after PX4 first reports it, its checks
#: still flicker now and then ("Preflight Fail: horizontal velocity unstable").
READY_STABLE_S = 5.0
#: A start that fails (port or lock taken) shows within this many seconds.
EARLY_EXIT_S = 3.0


class FirmwareMissing(RuntimeError):
    """A launcher is absent or not runnable (its message says which and where)."""


class FirmwareError(RuntimeError):
    """A firmware did not start or did not get ready in time (message: why, console tail)."""


class InstanceTaken(FirmwareError):
    """The instance picked turned out to be in use (a collision): try the next one."""


def autopilots_dir() -> Path:
    """``$ADRC_AUTOPILOTS``, else ``<repo>/../shared/autopilots``."""
    value = os.environ.get(ENV_DIR)
    return Path(value) if value else REPO.parent / "shared" / "autopilots"


def required() -> bool:
    """True when the environment asks for the firmware tests (``ADRC_AUTOPILOTS`` set):
    a missing launcher is then a failure, not a skip."""
    return bool(os.environ.get(ENV_DIR))


def find_launcher(kind: str) -> Path:
    """The launcher of ``kind`` (``px4`` or ``arducopter``); FirmwareMissing if absent."""
    env = ENV_LAUNCHER[kind]
    value = os.environ.get(env)
    path = Path(value) if value else autopilots_dir() / LAUNCHER_NAME[kind]
    where = f"${env}" if value else f"${ENV_DIR}" if required() else "the default folder"
    if not path.is_file():
        raise FirmwareMissing(f"{LAUNCHER_NAME[kind]} not found at {path} (from {where})")
    if not os.access(path, os.X_OK):
        raise FirmwareMissing(f"{path} is not executable (from {where})")
    return path


# ---------------------------------------------------------------------------- ports, locks


def udp_free(port: int) -> bool:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return False
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


def tcp_free(port: int) -> bool:
    for host in ("127.0.0.1", "0.0.0.0"):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind((host, port))
            except OSError:
                return False
    return True


def px4_ports(n: int) -> dict[str, int]:
    """PX4 SITL's UDP ports for instance ``n`` (etc/init.d-posix/px4-rc.mavlink)."""
    return {
        "api_remote": 14540 + n,  # where PX4 pushes the API link: the companion listens here
        "api_local": 14580 + n,
        "gcs_local": 18570 + n,
        "payload_local": 14280 + n,
        "gimbal_local": 13030 + n,
        "sih_local": 19450 + n,
    }


def px4_instance_free(n: int) -> bool:
    # PX4 removes its lock at a clean exit but leaves its socket (px4-sock-N), which the
    # next PX4 on that instance replaces: the lock alone says the instance is taken.
    if (Path(tempfile.gettempdir()) / f"px4_lock-{n}").exists():
        return False
    return all(udp_free(p) for p in px4_ports(n).values())


def arducopter_ports(n: int) -> dict[str, int]:
    """ArduCopter SITL's TCP ports for instance ``n``: SERIAL0, SERIAL1, SERIAL2."""
    return {"serial0": 5760 + 10 * n, "serial1": 5762 + 10 * n, "serial2": 5763 + 10 * n}


def arducopter_instance_free(n: int) -> bool:
    # 5501+10N: SITL's UDP RC input.
    return all(tcp_free(p) for p in arducopter_ports(n).values()) and udp_free(5501 + 10 * n)


# ---------------------------------------------------------------------------- the process


@dataclass
class Firmware:
    """A running firmware: ``url`` for the companion, ``workdir``, ``console``, ``stop()``."""

    kind: str
    instance: int
    workdir: Path
    url: str
    proc: subprocess.Popen
    console: Path
    launcher: Path
    shadow: Path | None = None
    started: float = field(default_factory=time.monotonic)
    ready_after_s: float | None = None
    lock_fd: int | None = None

    def console_text(self) -> str:
        try:
            return self.console.read_text(errors="replace")
        except OSError:
            return ""

    def console_tail(self, chars: int = 1500) -> str:
        return self.console_text()[-chars:]

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, sigint_s: float = 15.0, sigterm_s: float = 5.0) -> int | None:
        """SIGINT by PID; SIGTERM after ``sigint_s`` s; SIGKILL after ``sigterm_s`` more."""
        for sig, bound in ((signal.SIGINT, sigint_s), (signal.SIGTERM, sigterm_s)):
            if self.proc.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                self.proc.send_signal(sig)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.proc.wait(bound)
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)
        if self.lock_fd is not None:
            os.close(self.lock_fd)
            self.lock_fd = None
        return self.proc.returncode

    def px4_command(self, *args: str, timeout: float = 20.0) -> subprocess.CompletedProcess:
        """A PX4 shell command (``px4_command("commander", "status")``) run in the working
        folder against this instance; bounded by ``timeout`` s."""
        if self.kind != "px4":
            raise ValueError("px4_command: not a PX4")
        bin_dir = (self.shadow or self.launcher.resolve().parent / "px4") / "bin"
        cmd = [str(bin_dir / f"px4-{args[0]}"), "--instance", str(self.instance), *args[1:]]
        return subprocess.run(
            cmd, cwd=self.workdir, capture_output=True, text=True, timeout=timeout, check=False
        )

    def heartbeat(self, timeout: float = 10.0):
        """The autopilot's next HEARTBEAT (None after ``timeout`` s), read the way the
        readiness check reads: PX4 by listening without sending on the companion's own
        port (so the companion stays PX4's peer), ArduCopter over SERIAL1. Only while no
        companion is connected (PX4: the port is the companion's)."""
        from pymavlink import mavutil

        if self.kind == "px4":
            url = f"udpin:127.0.0.1:{px4_ports(self.instance)['api_remote']}"
        else:
            url = f"tcp:127.0.0.1:{arducopter_ports(self.instance)['serial1']}"
        conn = mavutil.mavlink_connection(url, source_system=250, autoreconnect=False)
        try:
            deadline = time.monotonic() + timeout
            while (left := deadline - time.monotonic()) > 0:
                msg = conn.recv_match(type="HEARTBEAT", timeout=min(left, 0.5))
                if msg is not None and msg.get_srcComponent() == 1:
                    return msg
            return None
        finally:
            conn.close()

    def ulogs(self) -> list[Path]:
        """PX4's ULog files, oldest first."""
        return sorted((self.workdir / "log").rglob("*.ulg"), key=lambda p: p.stat().st_mtime)


def _hold_lock(kind: str, n: int) -> int | None:
    path = Path(tempfile.gettempdir()) / f"adrc-firmware-{kind}-{n}.lock"
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        return None
    return fd


def _spawn(cmd: list[str], cwd: Path, env: dict[str, str], console: Path) -> subprocess.Popen:
    with open(console, "wb") as out:
        return subprocess.Popen(
            cmd,
            cwd=cwd,
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=out,
            stderr=subprocess.STDOUT,
            start_new_session=True,  # a Ctrl-C at the terminal reaches it only through stop()
        )


# ---------------------------------------------------------------------------- PX4


def px4_broken_commands(bin_dir: Path) -> list[Path]:
    """The ``px4-*`` files of ``bin_dir`` that are 3-byte ``px4`` texts, not symlinks."""
    broken = []
    for path in sorted(bin_dir.glob("px4-*")):
        if path.is_symlink() or not path.is_file():
            continue
        if path.stat().st_size == 3 and path.read_bytes() == b"px4":
            broken.append(path)
    return broken


def px4_shadow(px4_root: Path, into: Path) -> Path:
    """A shadow of ``px4_root`` (holding ``bin/`` and ``etc/``) in ``into``: ``bin/px4`` ->
    the real binary, ``bin/px4-*`` -> ``px4`` where the copy holds the 3-byte ``px4`` text,
    every other file of ``bin`` linked as it is, ``etc`` -> the real ``etc``."""
    real_bin = px4_root / "bin"
    broken = {p.name for p in px4_broken_commands(real_bin)}
    bin_dir = into / "bin"
    bin_dir.mkdir(parents=True)
    for path in sorted(real_bin.iterdir()):
        target = "px4" if path.name in broken else path.resolve()
        (bin_dir / path.name).symlink_to(target)
    (into / "etc").symlink_to((px4_root / "etc").resolve())
    return into


def _px4_root(launcher: Path) -> Path:
    """The ``px4`` folder (``bin``, ``etc``) beside a ``px4-sih`` launcher."""
    return launcher.resolve().parent / "px4"


def launch_px4(
    instance: int, workdir: Path, launcher: Path, model: str = "sihsim_quadx", speed: float = 1
) -> Firmware:
    """Start PX4 (no readiness wait) on ``instance`` in ``workdir`` (created)."""
    workdir.mkdir(parents=True, exist_ok=True)
    console = workdir / "console.log"
    env = dict(os.environ)
    if speed != 1:
        env["PX4_SIM_SPEED_FACTOR"] = f"{speed:g}"
    root = _px4_root(launcher)
    shadow = None
    if (root / "bin" / "px4").is_file() and px4_broken_commands(root / "bin"):
        shadow = px4_shadow(root, workdir.parent / f"{workdir.name}-shadow")
        (workdir / "etc").symlink_to(shadow / "etc")
        env["PX4_SIM_MODEL"] = model
        if model.startswith("sihsim_"):
            env["PX4_SIMULATOR"] = "sihsim"
        else:
            env.pop("PX4_SIMULATOR", None)
        cmd = [str(shadow / "bin" / "px4"), "-d", "-i", str(instance), str(workdir)]
    else:
        cmd = [str(launcher), "-i", str(instance), "-w", str(workdir), "-m", model]
    proc = _spawn(cmd, workdir, env, console)
    url = f"udpin:127.0.0.1:{px4_ports(instance)['api_remote']}"
    return Firmware("px4", instance, workdir, url, proc, console, launcher, shadow)


def _early_failure(fw: Firmware, taken_markers: tuple[str, ...]) -> None:
    """Raise InstanceTaken / FirmwareError if ``fw`` exited within EARLY_EXIT_S."""
    deadline = time.monotonic() + EARLY_EXIT_S
    while time.monotonic() < deadline and fw.alive():
        time.sleep(0.1)
    text = fw.console_text()
    if any(m in text for m in taken_markers):
        fw.stop()
        raise InstanceTaken(f"{fw.kind} instance {fw.instance} taken: {fw.console_tail(300)}")
    if not fw.alive():
        code = fw.stop()
        raise FirmwareError(
            f"{fw.kind} ({fw.launcher}) exited with {code} at start-up:\n{fw.console_tail()}"
        )


PX4_TAKEN = ("already running for instance", "bind failed", "Address already in use")


class _Readiness:
    """Ready: the pre-arm bit in SYS_STATUS health held for ``READY_STABLE_S`` (it flickers
    as the estimator settles) and an estimate seen."""

    def __init__(self) -> None:
        self.prearm = self.estimate = False
        self.since: float | None = None  # when the pre-arm bit came on (and stayed)

    def feed(self, msg, is_estimate: bool) -> bool:
        if msg.get_type() == "SYS_STATUS":
            self.prearm = bool(msg.onboard_control_sensors_health & PREARM_BIT)
            self.since = (self.since or time.monotonic()) if self.prearm else None
        self.estimate = self.estimate or is_estimate
        held = self.since is not None and time.monotonic() - self.since >= READY_STABLE_S
        return self.estimate and held


def wait_px4_ready(fw: Firmware, timeout: float = PX4_READY_TIMEOUT_S) -> float:
    """Wait until PX4 is ready to arm (module docstring), listening without sending on the
    companion's port; the seconds since start. FirmwareError on timeout or exit."""
    from pymavlink import mavutil

    port = px4_ports(fw.instance)["api_remote"]
    deadline = fw.started + timeout
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=250)
    ready = _Readiness()
    try:
        while time.monotonic() < deadline:
            if not fw.alive():
                raise FirmwareError(f"PX4 exited ({fw.proc.returncode}):\n{fw.console_tail()}")
            msg = conn.recv_match(type=["SYS_STATUS", "GLOBAL_POSITION_INT"], timeout=0.5)
            if msg is None:
                continue
            if ready.feed(msg, msg.get_type() == "GLOBAL_POSITION_INT" and msg.lat != 0):
                fw.ready_after_s = time.monotonic() - fw.started
                return fw.ready_after_s
    finally:
        conn.close()
    raise FirmwareError(
        f"PX4 instance {fw.instance} not ready to arm within {timeout:g} s (pre-arm bit "
        f"{ready.prearm}, global position {ready.estimate}):\n{fw.console_tail()}"
    )


# ---------------------------------------------------------------------------- ArduCopter


def launch_arducopter(instance: int, workdir: Path, launcher: Path, speed: float = 1) -> Firmware:
    workdir.mkdir(parents=True, exist_ok=True)
    console = workdir / "console.log"
    cmd = [str(launcher), "-I", str(instance), "-w", str(workdir), "-s", f"{speed:g}"]
    proc = _spawn(cmd, workdir, dict(os.environ), console)
    url = f"tcp:127.0.0.1:{arducopter_ports(instance)['serial0']}"
    return Firmware("arducopter", instance, workdir, url, proc, console, launcher)


ARDUCOPTER_TAKEN = ("Address already in use", "bind failed", "Failed to bind")


def wait_arducopter_ready(fw: Firmware, timeout: float = ARDUCOPTER_READY_TIMEOUT_S) -> float:
    """Wait (over SERIAL1) until the EKF has its origin (LOCAL_POSITION_NED streams) and the
    pre-arm checks pass; the seconds since start. FirmwareError on timeout or exit."""
    from pymavlink import mavutil
    from pymavlink.dialects.v20 import ardupilotmega as mavlink

    port = arducopter_ports(fw.instance)["serial1"]
    deadline = fw.started + timeout
    conn = None
    while conn is None and time.monotonic() < deadline:
        if not fw.alive():
            raise FirmwareError(f"ArduCopter exited ({fw.proc.returncode}):\n{fw.console_tail()}")
        try:
            conn = mavutil.mavlink_connection(
                f"tcp:127.0.0.1:{port}", source_system=250, autoreconnect=False, retries=1
            )
        except OSError:
            time.sleep(0.5)
    if conn is None:
        raise FirmwareError(f"ArduCopter SERIAL1 (TCP {port}) never accepted:\n{fw.console_tail()}")
    ready = _Readiness()
    asked = 0.0
    try:
        while time.monotonic() < deadline:
            if not fw.alive():
                code = fw.proc.returncode
                raise FirmwareError(f"ArduCopter exited ({code}):\n{fw.console_tail()}")
            now = time.monotonic()
            if now - asked > 5.0:  # until it streams: ask again now and then
                asked = now
                for msg_id in (
                    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                    mavlink.MAVLINK_MSG_ID_SYS_STATUS,
                ):
                    conn.mav.command_long_send(
                        1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 2e5, 0, 0, 0, 0, 0
                    )
            msg = conn.recv_match(type=["SYS_STATUS", "LOCAL_POSITION_NED"], timeout=0.5)
            if msg is None:
                continue
            if ready.feed(msg, msg.get_type() == "LOCAL_POSITION_NED"):
                fw.ready_after_s = time.monotonic() - fw.started
                return fw.ready_after_s
    finally:
        conn.close()
    raise FirmwareError(
        f"ArduCopter instance {fw.instance} not ready within {timeout:g} s (pre-arm bit "
        f"{ready.prearm}, LOCAL_POSITION_NED {ready.estimate}):\n{fw.console_tail()}"
    )


# ---------------------------------------------------------------------------- start


def _start(kind: str, base: Path | None, first: int, tries: int, wait: bool, **kw) -> Firmware:
    launcher = find_launcher(kind)
    base = Path(tempfile.mkdtemp(prefix=f"adrc-{kind}-", dir=base))
    free = px4_instance_free if kind == "px4" else arducopter_instance_free
    launch = launch_px4 if kind == "px4" else launch_arducopter
    taken = PX4_TAKEN if kind == "px4" else ARDUCOPTER_TAKEN
    tried = []
    for n in range(first, first + tries):
        if not free(n):
            continue
        fd = _hold_lock(kind, n)
        if fd is None:
            continue
        tried.append(n)
        fw = launch(n, base / f"i{n}", launcher, **kw)
        fw.lock_fd = fd
        try:
            _early_failure(fw, taken)
        except InstanceTaken:
            continue  # a collision: somebody took it between our check and the start
        if not wait:
            return fw
        try:
            (wait_px4_ready if kind == "px4" else wait_arducopter_ready)(fw)
        except BaseException:
            fw.stop()
            raise
        return fw
    raise FirmwareError(
        f"no free {kind} instance in {first}..{first + tries - 1} (started on {tried or 'none'})"
    )


def start_px4(
    base: Path | None = None, first: int = FIRST_INSTANCE, tries: int = INSTANCE_TRIES,
    wait: bool = True, model: str = "sihsim_quadx", speed: float = 1,
) -> Firmware:  # fmt: skip
    """PX4 SIH on a free instance >= ``first``, in a new folder under ``base`` (default the
    system's temp folder), ready to arm unless ``wait`` is false. Stop it with ``stop()``."""
    return _start("px4", base, first, tries, wait, model=model, speed=speed)


def start_arducopter(
    base: Path | None = None, first: int = FIRST_INSTANCE, tries: int = INSTANCE_TRIES,
    wait: bool = True, speed: float = 1,
) -> Firmware:  # fmt: skip
    """ArduCopter SITL on a free instance >= ``first`` (see ``start_px4``)."""
    return _start("arducopter", base, first, tries, wait, speed=speed)


def remove_tree(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)


class Booted:
    """One firmware booting on a thread: ``get()`` waits (bounded by the launchers' own
    ready timeouts) and returns it or raises what the boot raised."""

    def __init__(self, kind: str, base: Path) -> None:
        self.kind, self.fw, self.error = kind, None, None
        self.thread = threading.Thread(target=self._run, args=(base,), daemon=True)

    def _run(self, base: Path) -> None:
        try:
            start = start_px4 if self.kind == "px4" else start_arducopter
            self.fw = start(base=base)
        except BaseException as exc:  # handed to the test that asks
            self.error = exc

    def get(self) -> Firmware:
        self.thread.join(PX4_READY_TIMEOUT_S + 60.0)
        if self.error is not None:
            raise self.error
        if self.fw is None:
            raise FirmwareError(f"{self.kind}: boot did not finish in time")
        return self.fw


def missing(kind: str) -> str | None:
    try:
        find_launcher(kind)
    except FirmwareMissing as exc:
        return str(exc)
    return None


def require(kind: str) -> None:
    """Skip (no builds here) or fail (``$ADRC_AUTOPILOTS`` set: they are required) a test
    whose firmware's launcher is missing."""
    import pytest

    why = missing(kind)
    if why is not None:
        if required():
            pytest.fail(f"{why}; ${ENV_DIR} is set, so the firmware tests are required")
        pytest.skip(f"{why}; set ${ENV_DIR} to the folder of the builds")


@contextlib.contextmanager
def booted(wanted: list[tuple[str, str | None]], base: Path) -> Iterator[dict]:
    """Each ``(kind, label)`` in ``wanted`` whose launcher is found booting at once, on a
    thread of its own: ``{(kind, label): Booted}``; every firmware started is stopped at
    the end."""
    boots = {}
    for kind, label in wanted:
        if missing(kind) is None:
            boots[kind, label] = Booted(kind, base)
            boots[kind, label].thread.start()
    try:
        yield boots
    finally:
        for boot in boots.values():
            boot.thread.join(PX4_READY_TIMEOUT_S + 60.0)
            if boot.fw is not None:
                boot.fw.stop()
