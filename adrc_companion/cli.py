"""The ``adrc-companion`` command."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .config import ConfigError, add_config_arguments, load_config, override, parse_set

EPILOG = """examples:
  adrc-companion demo                                # sitl-mock + the helix over MAVLink
  adrc-companion fly --connect udpin:0.0.0.0:14540   # fly a PX4 / sitl-mock vehicle
  adrc-companion reproduce --out runs/paper          # the paper's tables and figures
  adrc-companion reproduce --out runs/quick --quick  # a shortened run (< 1 min)
  adrc-companion sensitivity --out runs/sensitivity  # Tables 2/4 under the other readings
  adrc-companion bench --json > bench.json           # speed of the pipeline
  adrc-companion truth runs/px4 --ulog px4work/log/2026-12-21/18_45_13.ulg  # vs ground truth
"""


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def _non_negative_float(text: str) -> float:
    value = float(text)
    if not value >= 0.0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text}")
    return value


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="adrc-companion",
        description="Improved ADRC (ISTD + VGFESO + STW-SMC) for quadrotors (Zhu et al. 2022).",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser(
        "reproduce",
        help="run the paper's experiments (Tables 2 and 4, Figs. 4-9)",
        epilog="example:\n  adrc-companion reproduce --out runs/paper --config configs/paper.yaml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    r.add_argument("--out", type=Path, required=True, help="folder for results.json and PNGs")
    add_config_arguments(r)
    r.add_argument("--quick", action="store_true", help="shortened run for tests (< 1 min)")
    s = sub.add_parser(
        "sensitivity",
        help="re-run Tables 2 and 4 under each alternative reading of the paper (PAPER_NOTES)",
        epilog="examples:\n"
        "  adrc-companion sensitivity --out runs/sensitivity\n"
        "  adrc-companion sensitivity --out runs/sens --quick --only istd_terminal td_start_zero",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    s.add_argument("--out", type=Path, required=True, help="folder for sensitivity.{md,json}")
    add_config_arguments(s)
    s.add_argument(
        "--quick", action="store_true", help="short runs; the first 3 alternatives unless --only"
    )
    s.add_argument("--only", nargs="+", metavar="KEY", help="run only these alternatives")
    b = sub.add_parser(
        "bench",
        help="time the Proposed pipeline + plant, single and batched",
        epilog="examples:\n  adrc-companion bench\n"
        "  adrc-companion bench --json --repeat 5 > bench.json\n"
        "  adrc-companion bench --spread 0.05   # batches of vehicles started apart",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(b)
    b.add_argument("--json", action="store_true", help="write one JSON object to stdout")
    b.add_argument("--seconds", type=float, default=1.0, help="time per measurement (s)")
    b.add_argument(
        "--repeat",
        type=_positive_int,
        default=3,
        help="runs of each measurement; the best is reported, all are in the JSON (default 3)",
    )
    b.add_argument(
        "--spread",
        type=_non_negative_float,
        default=0.0,
        help="start each batch vehicle's states off by normal draws of this standard "
        "deviation (m, m/s, rad, rad/s; default 0: all alike)",
    )
    from .runtime.commands import add_parsers

    add_parsers(sub)
    t = sub.add_parser(
        "truth",
        help="add errors against the simulator's ground truth to a run's metrics.json",
        description="Interpolate the simulator's true position at a run's sample times and add "
        "'truth' to RUN_DIR/metrics.json: position error against truth (rms, max), the "
        "estimate's error against truth, true heights. PX4: vehicle_local_position_groundtruth "
        "from the flight's ULog (--ulog). ArduPilot SITL: SIM_STATE from the run's own "
        "mavlink.tlog (no --ulog).",
        epilog="examples:\n"
        "  adrc-companion truth runs/px4-helix --ulog WORKDIR/log/2026-12-21/18_45_13.ulg\n"
        "  adrc-companion truth runs/arducopter-helix      # SIM_STATE in runs/.../mavlink.tlog",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    t.add_argument("run_dir", type=Path, metavar="RUN_DIR", help="a run folder of `fly`")
    t.add_argument("--ulog", type=Path, metavar="FILE.ulg", help="PX4's ULog of the flight")
    t.add_argument("--json", action="store_true", help="print the section as JSON")
    return p


def _truth(args: argparse.Namespace) -> int:
    from .experiments.truth import TruthError, add_truth, format_truth

    try:
        section = add_truth(args.run_dir, args.ulog)
    except TruthError as exc:
        print(f"adrc-companion truth: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(section, indent=2) if args.json else format_truth(section))
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.command == "truth":  # no config: it reads a finished run
        return _truth(args)
    try:
        cfg = override(load_config(args.config), parse_set(args.set))
    except ConfigError as exc:
        print(f"adrc-companion: {exc}", file=sys.stderr)
        return 2
    if args.command in ("fly", "demo"):
        from .runtime.commands import run_demo, run_fly

        return run_fly(cfg, args) if args.command == "fly" else run_demo(cfg, args)
    if args.command == "reproduce":
        from .experiments.reproduce import reproduce

        reproduce(cfg, args.out, quick=args.quick)
        return 0
    if args.command == "sensitivity":
        from .experiments.sensitivity import sensitivity

        try:
            sensitivity(cfg, args.out, quick=args.quick, only=args.only)
        except ConfigError as exc:
            print(f"adrc-companion: {exc}", file=sys.stderr)
            return 2
        return 0
    from .bench import format_bench, run_bench

    result = run_bench(cfg, args.seconds, args.repeat, args.spread)
    print(json.dumps(result, indent=2) if args.json else format_bench(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
