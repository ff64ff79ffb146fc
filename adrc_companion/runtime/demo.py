"""``adrc-companion demo``: sitl-mock as a child process, the helix over MAVLink, offline beside.

Starts ``sitl-mock --lockstep`` (or real time with ``realtime=True``) on free loopback
ports, flies the helix with the companion (``--output actuator``: the paper's torques;
``attitude``: the mock's PX4-like attitude loop), then compares with the same config run
without MAVLink:

* ``offline_iae``: for the actuator output, ``experiments.mirror.mirror_flight`` — the
  same engagement time, take-off segment, control period, float32 telemetry and
  normalisation round trip, so it should equal the flight's IAE to rounding; for the
  attitude output, ``simulate_tracking`` at the same control period (the mock's attitude
  loop is not in it, so the two differ by design).
* ``offline_paper_iae``: ``simulate_tracking`` as Table 4 runs it (on the reference at
  t = 0), at the flight's control period with the normalisation round trip as its
  wrench filter.

The mock is stopped by its PID (SIGTERM, then SIGKILL after 10 s).
"""

from __future__ import annotations

import time
from pathlib import Path

from sitl_mock.process import MockProcess

from ..config import Config, resolved_yaml
from .loop import FlyOptions, fly


def offline_paper_iae(cfg: Config, period_s: float, norm) -> dict | None:
    """``simulate_tracking`` (Table 4's run) at ``period_s`` with the normalisation round
    trip as its wrench filter; None if that experiment is unavailable."""
    try:
        from ..experiments.tracking import simulate_tracking

        run = simulate_tracking(
            cfg,
            "Proposed",
            control_period=period_s,
            wrench_filter=lambda w: norm.wrench_from_controls(norm.actuator_controls(w)[0]),
        )
    except TypeError:
        return None
    return run.iae


def demo(
    cfg: Config,
    log_dir: Path,
    realtime: bool = False,
    output: str = "actuator",
    rate_hz: float = 500.0,
    duration: float | None = None,
    quiet: bool = False,
) -> int:
    """Run the demo (module docstring); returns the exit code."""
    from ..experiments.mirror import mirror_flight, mirror_log
    from ..trajectories import make_trajectory
    from .runlog import compute_metrics

    t0 = time.monotonic()
    period_s = 1.0 / rate_hz
    period_ms = round(period_s * 1e3)
    if abs(period_ms * 1e-3 - period_s) > 1e-9:
        raise ValueError("the demo's rate must give a whole number of ms per period")
    pace = ["--period", f"{period_s:g}"] + ([] if realtime else ["--lockstep"])
    # The mock flies the world of this config, --set overrides included.
    log_dir.mkdir(parents=True, exist_ok=True)
    world = log_dir / "sitl_mock_config.yaml"
    world.write_text(resolved_yaml(cfg))
    mock = MockProcess(*pace, "--lockstep-timeout", "5", config=str(world), gcs=False)
    if not quiet:
        print(f"adrc-companion demo: {mock.ready_line}", flush=True)
    try:
        opts = FlyOptions(
            connect=mock.url, trajectory="helix", duration=duration, rate_hz=rate_hz,
            output=output, lockstep=not realtime, log_dir=log_dir, quiet=quiet,
        )  # fmt: skip
        extra: dict = {}
        code, flight, metrics = fly(cfg, opts, extra)
    finally:
        mock_code, _err = mock.stop()
    if code != 0 or metrics is None:
        return code or 1
    if not realtime and output == "actuator":
        traj = make_trajectory("helix", cfg.experiments.tracking.yaw, duration)
        engage_us = round(metrics["companion"]["engaged_at_s"] * 1e6)
        run = mirror_flight(cfg, traj, flight.norm, round(period_s * 1e6), engage_us=engage_us)
        log = mirror_log(run)
        track = run.segment == "track"
        offline = compute_metrics(cfg, log.select(track), rate_hz)["iae"]
        offline_src = "mirror (same timeline, float32 telemetry, normalisation round trip)"
    else:
        offline = offline_paper_iae(cfg, period_s, flight.norm) or {}
        offline_src = "simulate_tracking at the control period (no onboard loop)"
    paper = offline_paper_iae(cfg, period_s, flight.norm)
    _rewrite_metrics(log_dir, offline, offline_src, paper)
    wall = time.monotonic() - t0
    if not quiet:
        _print_table(metrics["iae"], offline, paper)
        print(f"adrc-companion demo: offline = {offline_src}")
        print(f"adrc-companion demo: done in {wall:.1f} s wall; sitl-mock exit {mock_code}; "
              f"run folder {log_dir}")  # fmt: skip
    return 0


def _rewrite_metrics(folder: Path, offline: dict, source: str, paper: dict | None) -> None:
    import json

    path = folder / "metrics.json"
    doc = json.loads(path.read_text())
    doc["offline_iae"] = offline
    doc["offline_source"] = source
    if paper is not None:
        doc["offline_paper_iae"] = paper
    if offline and doc.get("iae", {}).get("sum") and offline.get("sum"):
        doc["offline_iae_rel_diff"] = abs(doc["iae"]["sum"] - offline["sum"]) / offline["sum"]
    path.write_text(json.dumps(doc, indent=2) + "\n")


def _print_table(iae: dict, offline: dict, paper: dict | None) -> None:
    axes = ("x", "y", "z", "phi", "theta", "psi", "sum")
    print("IAE (Table 4)       " + "".join(f"{a:>9s}" for a in axes))
    rows = [("over MAVLink", iae), ("offline", offline)]
    if paper is not None:
        rows.append(("offline, paper run", paper))
    for label, values in rows:
        cells = "".join(
            f"{values.get(a, float('nan')) if values.get(a) is not None else float('nan'):9.4f}"
            for a in axes
        )
        print(f"  {label:<18s}{cells}")
    if offline and iae.get("sum") and offline.get("sum"):
        rel = abs(iae["sum"] - offline["sum"]) / offline["sum"]
        print(f"  MAVLink vs offline: {100 * rel:.4f} % (sum)")
