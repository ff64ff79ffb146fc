"""``sitl-mock``: start the PX4-compatible SITL vehicle.

Exit codes: 0 after SIGINT/SIGTERM (last stdout line "sitl-mock stopped ..."), 2 for a bad
command line or config.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

# pymavlink picks its wire version at import; the mock speaks MAVLink 2.
os.environ.setdefault("MAVLINK20", "1")

from .config import ConfigError, DisturbanceConfig, VehicleConfig, load_world
from .links import LinkError
from .scheduling import add_loop_arguments
from .server import Server, ServerOptions
from .telemetry import Home

DEFAULT_CONFIG = Path("configs/paper.yaml")


def _home(text: str) -> Home:
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected LAT,LON,ALT (deg, deg, m), got {text!r}"
        ) from None
    if not (abs(lat) <= 90 and abs(lon) <= 180 and -500 <= alt <= 10000):
        raise argparse.ArgumentTypeError(f"home {text!r} is out of range")
    return Home(lat, lon, alt)


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not 0.0 < value < 1e6:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def build_parser() -> argparse.ArgumentParser:
    """The command line."""
    p = argparse.ArgumentParser(prog="sitl-mock", description=__doc__.splitlines()[0])
    p.add_argument("--config", type=Path, help=f"world config (default {DEFAULT_CONFIG} if any)")
    p.add_argument("--instance", type=int, default=0, help="shift PX4's ports by N (0..99)")
    p.add_argument("--sysid", type=int, help="MAVLink system id (default 1 + instance)")
    p.add_argument("--autopilot", choices=("px4", "ardupilot"), default="px4")
    p.add_argument("--api", help="API/offboard link (default udpout:127.0.0.1:14540+N, 'none' off)")
    p.add_argument("--api-port", type=int, help="local UDP port of an udpout API link (14580+N)")
    p.add_argument("--gcs", help="ground-station link (default udpout:127.0.0.1:14550, 'none' off)")
    p.add_argument("--gcs-port", type=int, help="local UDP port of an udpout GCS link (18570+N)")
    p.add_argument("--bind", action="append", default=[], metavar="URL",
                   help="extra link (udpin:/udpout:/tcpin:/tcp:HOST:PORT), repeatable")  # fmt: skip
    pace = p.add_mutually_exclusive_group()
    pace.add_argument("--lockstep", action="store_true", help="advance only as setpoints answer")
    pace.add_argument("--speed", type=_positive, default=1.0, help="real-time factor (default 1)")
    p.add_argument("--period", "--lockstep-period", dest="period", type=_positive, default=0.004,
                   help="exchange period in s, a multiple of 0.001 (default 0.004)")  # fmt: skip
    p.add_argument("--lockstep-timeout", type=_positive, default=1.0,
                   help="wall-clock s of silence before real-time pacing resumes")  # fmt: skip
    p.add_argument("--boot", type=float, default=0.0, metavar="S",
                   help="simulated s before the pre-arm checks pass, as a real autopilot's "
                   "estimator aligns (default 0)")  # fmt: skip
    p.add_argument("--home", type=_home, default=Home(), help="LAT,LON,ALT of the local origin")
    p.add_argument("--log", type=Path, metavar="DIR", help="write truth.csv and mavlink.tlog here")
    p.add_argument("--stats", action="store_true", help="print pacing statistics (JSON) on exit")
    add_loop_arguments(p, "setpoints and ticks")
    return p


def _world(path: Path | None) -> tuple[VehicleConfig, DisturbanceConfig | None]:
    if path is None and DEFAULT_CONFIG.exists():
        path = DEFAULT_CONFIG
    if path is None:
        return VehicleConfig(), DisturbanceConfig()
    return load_world(path)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``sitl-mock`` console script."""
    args = build_parser().parse_args(argv)
    if not 0 <= args.instance <= 99:
        print("sitl-mock: --instance must be in 0..99", file=sys.stderr)
        return 2
    sysid = args.sysid if args.sysid is not None else 1 + args.instance
    period_us = round(args.period * 1e6)
    if not 1 <= sysid <= 250 or period_us % 1000 or abs(period_us - args.period * 1e6) > 1e-3:
        print("sitl-mock: need --sysid in 1..250, --period a multiple of 0.001 s", file=sys.stderr)
        return 2
    if not 0 <= args.rt_priority <= 99:
        print("sitl-mock: --rt-priority must be in 0..99", file=sys.stderr)
        return 2
    if not args.boot >= 0.0:
        print("sitl-mock: --boot must be >= 0", file=sys.stderr)
        return 2
    try:
        vehicle, disturbance = _world(args.config)
        opts = ServerOptions(
            flavour=args.autopilot,
            sysid=sysid,
            instance=args.instance,
            api=args.api,
            gcs=args.gcs,
            api_port=args.api_port,
            gcs_port=args.gcs_port,
            extra=tuple(args.bind),
            lockstep=args.lockstep,
            speed=args.speed,
            period_us=period_us,
            lockstep_timeout=args.lockstep_timeout,
            boot_s=args.boot,
            log_dir=args.log,
            home=args.home,
            stats=args.stats,
            rt_priority=args.rt_priority,
            busy_poll=args.busy_poll,
        )
        server = Server(opts, vehicle, disturbance)
    except (ConfigError, LinkError, OSError) as exc:
        print(f"sitl-mock: {exc}", file=sys.stderr)
        return 2
    stopped_by: list[str] = []

    def on_signal(signum: int, _frame: object) -> None:
        stopped_by.append(signal.Signals(signum).name)
        server.stop()

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    print(server.describe(), flush=True)
    try:
        server.run()
    finally:
        server.close()
        if args.stats:
            print(json.dumps(server.stats()), file=sys.stderr, flush=True)
    logs = f", logs flushed to {args.log}" if args.log is not None else ""
    cause = stopped_by[0] if stopped_by else "stop"
    print(f"sitl-mock stopped ({cause}) at t={server.sim.t:.3f} s simulated{logs}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
