"""The ``fly`` and ``demo`` subcommands of ``adrc-companion`` (parsers and entry points)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sitl_mock.scheduling import add_loop_arguments

from ..config import add_config_arguments
from ..link.ardupilot import GCS_FAILSAFE_ACTIONS

FLY_EPILOG = """examples:
  adrc-companion fly --connect udpin:0.0.0.0:14540                      # PX4 SITL / sitl-mock
  adrc-companion fly --connect udpin:0.0.0.0:14540 --output attitude --trajectory hover
  adrc-companion fly --connect /dev/ttyACM0,921600 --output attitude --rate 250
  adrc-companion fly --connect udpin:127.0.0.1:14540 --lockstep        # sitl-mock --lockstep
  adrc-companion fly --connect tcp:127.0.0.1:5760 --frame absolute     # ArduCopter, EKF frame
  adrc-companion fly --connect udpin:0.0.0.0:14540 --offboard-loss land  # PX4 lands if we die
  adrc-companion fly --connect tcp:127.0.0.1:5760 --gcs-failsafe land  # ArduCopter SITL
exit codes: 0 flown and landed (also after Ctrl-C / SIGTERM), 1 the autopilot refused,
2 usage or connection error, 3 another client took control, 4 persistent fault (HOLD asked),
5 internal error (HOLD asked, traceback on stderr, run folder written)
"""
DEMO_EPILOG = """examples:
  adrc-companion demo                        # lockstep, torque-level pipeline, < 30 s
  adrc-companion demo --realtime             # real time at 500 Hz
  adrc-companion demo --output attitude      # through the mock's PX4-like attitude loop
"""


def add_parsers(sub) -> None:
    f = sub.add_parser(
        "fly",
        help="fly a trajectory over MAVLink (PX4, ArduPilot or sitl-mock)",
        epilog=FLY_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    f.add_argument("--connect", required=True, metavar="URL",
                   help="pymavlink connection string: udpin:0.0.0.0:14540, udpout:HOST:PORT, "
                   "tcp:HOST:PORT, /dev/ttyACM0,921600")  # fmt: skip
    add_config_arguments(f)
    f.add_argument(
        "--trajectory",
        default="helix",
        help="helix (Eq. 66), hover, figure8, or a waypoint FILE.csv / FILE.yaml",
    )
    f.add_argument("--duration", type=float, help="s of trajectory (default: its own)")
    f.add_argument("--rate", type=float, default=500.0, help="control rate, 250..1000 Hz")
    f.add_argument(
        "--output",
        choices=("auto", "actuator", "attitude", "rates"),
        default="auto",
        help="what goes on the wire (auto: actuator on sitl-mock, else attitude)",
    )
    f.add_argument("--autopilot", choices=("auto", "px4", "ardupilot"), default="auto")
    f.add_argument("--log", type=Path, metavar="DIR", help="run folder (default runs/<date-time>)")
    f.add_argument(
        "--lockstep",
        action="store_true",
        help="the vehicle is sitl-mock --lockstep: answer every sample",
    )
    f.add_argument(
        "--frame",
        choices=("relative", "absolute"),
        default="relative",
        help="the trajectory's positions from the take-off point (default) or in the "
        "autopilot's local frame as they are",
    )
    f.add_argument("--takeoff", type=float, metavar="S", help="s of take-off segment")
    f.add_argument(
        "--stale-timeout",
        type=float,
        default=0.25,
        metavar="S",
        help="no fresh telemetry for S s -> safe command (default 0.25)",
    )
    f.add_argument(
        "--gap",
        type=float,
        default=0.05,
        metavar="S",
        help="a hole of more than S s between two samples restarts the observers (default 0.05)",
    )
    f.add_argument(
        "--offboard-loss",
        choices=("keep", "land", "hold", "return"),
        default="keep",
        help="PX4: set COM_OBL_RC_ACT, what the vehicle does if the companion stops (default "
        "keep: leave it, with a warning when it needs RC)",
    )
    f.add_argument(
        "--ready-timeout",
        type=float,
        default=120.0,
        metavar="S",
        help="wait up to S s for the pre-arm checks and a state estimate (default 120)",
    )
    f.add_argument(
        "--hold-after",
        type=float,
        default=1.0,
        metavar="S",
        help="a fault lasting S s -> ask the autopilot to hold (default 1)",
    )
    f.add_argument("--controller", default="Proposed", help="Proposed or ADRC")
    f.add_argument(
        "--gcs-failsafe",
        choices=tuple(GCS_FAILSAFE_ACTIONS),
        help="ArduPilot: make the companion the vehicle's GCS (SYSID_MYGCS) and set "
        "FS_GCS_ENABLE to this action, taken when the companion's HEARTBEAT stops",
    )
    f.add_argument(
        "--gcs-failsafe-timeout",
        type=float,
        default=3.0,
        metavar="S",
        help="FS_GCS_TIMEOUT with --gcs-failsafe, 2..120 s (default 3)",
    )
    add_loop_arguments(f, "telemetry")
    f.add_argument("--inject-nan-at", type=float, help=argparse.SUPPRESS)  # test hook
    f.add_argument("--inject-error-at", type=float, help=argparse.SUPPRESS)  # test hook
    d = sub.add_parser(
        "demo",
        help="sitl-mock + the helix over MAVLink, IAE beside the offline run (< 30 s)",
        epilog=DEMO_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(d)
    d.add_argument("--realtime", action="store_true", help="real time at 500 Hz, not lockstep")
    d.add_argument("--output", choices=("actuator", "attitude"), default="actuator")
    d.add_argument("--rate", type=float, default=500.0, help="control rate (Hz, whole ms period)")
    d.add_argument("--duration", type=float, help="s of helix (default 20)")
    d.add_argument("--log", type=Path, metavar="DIR", help="run folder (default runs/<date-time>)")


def _folder(path: Path | None) -> Path:
    from .runlog import default_run_folder

    if path is None:
        return default_run_folder()
    path.mkdir(parents=True, exist_ok=True)
    return path


def run_fly(cfg, args) -> int:
    from .loop import FlightError, FlyOptions, fly

    for name, value, lo in (("--stale-timeout", args.stale_timeout, 0.01),
                            ("--gap", args.gap, 0.001),
                            ("--ready-timeout", args.ready_timeout, 0.0),
                            ("--hold-after", args.hold_after, 0.0)):  # fmt: skip
        if not value >= lo:
            print(f"adrc-companion: {name} must be >= {lo}", file=sys.stderr)
            return 2
    if args.duration is not None and not args.duration > 0:
        print("adrc-companion: --duration must be > 0", file=sys.stderr)
        return 2
    if not 0 <= args.rt_priority <= 99:
        print("adrc-companion: --rt-priority must be in 0..99", file=sys.stderr)
        return 2
    opts = FlyOptions(
        connect=args.connect, trajectory=args.trajectory, duration=args.duration,
        rate_hz=args.rate, output=args.output, autopilot=args.autopilot,
        lockstep=args.lockstep, frame=args.frame, log_dir=None, controller=args.controller,
        takeoff_s=args.takeoff, stale_s=args.stale_timeout, gap_s=args.gap,
        hold_after_s=args.hold_after, ready_timeout_s=args.ready_timeout,
        offboard_loss=args.offboard_loss,
        inject_nan_at=args.inject_nan_at, inject_error_at=args.inject_error_at,
        rt_priority=args.rt_priority, busy_poll=args.busy_poll,
        gcs_failsafe=args.gcs_failsafe, gcs_failsafe_timeout_s=args.gcs_failsafe_timeout,
    )  # fmt: skip
    try:
        from ..link.connection import LinkError, parse_url
        from .loop import Flight

        try:
            parse_url(args.connect)
        except LinkError as exc:
            print(f"adrc-companion: {exc}", file=sys.stderr)
            return 2
        Flight(cfg, opts)  # validate options before creating a folder
        opts.log_dir = _folder(args.log)
        code, _, _ = fly(cfg, opts)
    except FlightError as exc:
        print(f"adrc-companion: {exc}", file=sys.stderr)
        return exc.code
    return code


def run_demo(cfg, args) -> int:
    from .demo import demo

    folder = _folder(args.log)
    try:
        return demo(cfg, folder, realtime=args.realtime, output=args.output,
                    rate_hz=args.rate, duration=args.duration)  # fmt: skip
    except (RuntimeError, ValueError) as exc:
        print(f"adrc-companion demo: {exc}", file=sys.stderr)
        return 1
