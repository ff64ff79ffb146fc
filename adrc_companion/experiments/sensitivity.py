"""``adrc-companion sensitivity``: Tables 2 and 4 under the other reading of each open point.

Every point of PAPER_NOTES where the paper is wrong or silent has a reading
chosen in ``configs/paper.yaml``; ``ALTERNATIVES`` lists the other readings as
config overrides (dotted paths into ``Config``). Each one is re-run on top of
the loaded config and compared with the baseline (the config as loaded):
Table 2 is summarised by the number of columns where VGFESO settles fastest
and VGFESO's own settling times, Table 4 by the IAE of Proposed and ADRC.
A table is only re-run when the override can change it (``affects_table2``,
``affects_table4``); otherwise the baseline's is reused.
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from ..config import Config, ConfigError, override
from .eso import COLUMNS, ESO_NAMES, run_eso_comparison
from .reproduce import QUICK_SECONDS, TABLE4_CONTROLLERS
from .tracking import simulate_tracking

#: What ``run_eso_comparison`` reads (``nominal.inertia`` scales torque disturbances).
TABLE2_PREFIXES = ("observers.", "experiments.eso.", "disturbance.", "nominal.")
#: Keys read by the ESO experiment only; every other override re-runs the tracking.
TABLE2_ONLY_PREFIX = "experiments.eso."
QUICK_ALTERNATIVES = 3


@dataclasses.dataclass(frozen=True)
class Alternative:
    """Another reading of a PAPER_NOTES point (``point`` is None for other open choices)."""

    key: str
    point: int | None
    description: str
    overrides: dict[str, Any]


#: In the order of the PAPER_NOTES points.
ALTERNATIVES: tuple[Alternative, ...] = (
    Alternative(
        "istd_terminal",
        1,
        "ISTD attractor alpha sig^sigma(e), a terminal attractor",
        {"differentiators.istd.attractor": "terminal"},
    ),
    Alternative(
        "vgfeso_outside",
        3,
        "VGFESO dL/dt = k|e1| while |e1| > eps",
        {"observers.vgfeso.rule": "outside"},
    ),
    Alternative(
        "vgfeso_closed_form",
        3,
        "VGFESO L = k' e1^2 / 2 (the text after Eq. 30)",
        {"observers.vgfeso.rule": "closed_form"},
    ),
    Alternative(
        "vgfeso_L0_zero",
        3,
        "VGFESO L(0) = 0",
        {"observers.vgfeso.L0": 0.0},
    ),
    Alternative(
        "vgfeso_L0_theorem2",
        3,
        "VGFESO L(0) = 3.30 (Theorem 2's bound)",
        {"observers.vgfeso.L0": 3.30},
    ),
    Alternative(
        "vgfeso_outside_L0_theorem2",
        3,
        "VGFESO rule outside with L(0) = 3.30",
        {"observers.vgfeso.rule": "outside", "observers.vgfeso.L0": 3.30},
    ),
    Alternative(
        "position_w_table3",
        5,
        "position super-twisting w = 5.5625 as Table 3 prints it",
        {"controllers.proposed.position.w": 5.5625},
    ),
    Alternative(
        "no_vgfeso_linear_zone",
        5,
        "VGFESO without the linear zone (Eq. 29's powers down to e1 = 0)",
        {"observers.vgfeso.linear_zone": 0.0},
    ),
    Alternative(
        "no_boundary_layer",
        5,
        "position super-twisting without the boundary layer (Eqs. 50-51 down to sigma = 0)",
        {"controllers.proposed.position.boundary_layer": 0.0},
    ),
    Alternative(
        "exact_laws",
        5,
        "neither: Eqs. 29 and 50-51 exactly",
        {"observers.vgfeso.linear_zone": 0.0, "controllers.proposed.position.boundary_layer": 0.0},
    ),
    Alternative(
        "law_as_printed",
        5,
        "Eq. 49 without the feed-forward c e' + x_d'' (sign of Z corrected)",
        {
            "controllers.proposed.position.feedforward": False,
            "controllers.proposed.attitude.feedforward": False,
        },
    ),
    Alternative(
        "ideal_actuators_w_table3",
        5,
        "ideal actuators and position w = 5.5625 (Table 3)",
        {
            "vehicle.min_rotor_thrust": -math.inf,
            "controllers.limits.torque_max": (1e3, 1e3, 1e3),
            "controllers.proposed.position.w": 5.5625,
        },
    ),
    Alternative(
        "velocity_observer",
        5,
        "velocity error from the ESO's z2, not the measured velocity",
        {"controllers.options.velocity_from": "observer"},
    ),
    Alternative(
        "gravity_in_disturbance",
        6,
        "gravity left in the lumped disturbance (not compensated)",
        {"controllers.options.compensate_gravity": False},
    ),
    Alternative(
        "drag_kz_zero",
        7,
        "drag k_z = 0 (k_x = k_y = 0.005567)",
        {"vehicle.drag": (0.005567, 0.005567, 0.0)},
    ),
    Alternative(
        "attitude_disturbance_torque",
        8,
        "Eq. 65 disturbances are torques: /J, 5.6x (roll, pitch) and 31x (yaw) larger",
        {"disturbance.attitude_units": "torque"},
    ),
    Alternative(
        "position_disturbance_force",
        8,
        "Eq. 66 disturbances are forces (divided by m)",
        {"disturbance.position_units": "force"},
    ),
    Alternative(
        "settle_relative_5pct",
        10,
        "settling band 5 % of the signal's peak, no floor",
        {"experiments.eso.settle_band": 0.05, "experiments.eso.settle_floor": 0.0},
    ),
    Alternative(
        "settle_floor_0.005",
        10,
        "settling band |error| <= 0.005",
        {"experiments.eso.settle_floor": 0.005},
    ),
    Alternative(
        "settle_floor_0.02",
        10,
        "settling band |error| <= 0.02",
        {"experiments.eso.settle_floor": 0.02},
    ),
    Alternative(
        "eso_dt_1e-3",
        10,
        "ESO experiment step 1 ms",
        {"experiments.eso.dt": 0.001},
    ),
    Alternative(
        "start_origin",
        11,
        "tracking starts at rest at the origin",
        {"experiments.tracking.start": "origin"},
    ),
    Alternative(
        "attitude_error_raw",
        11,
        "Table 4 attitude error against the raw command",
        {"experiments.tracking.attitude_error_against": "raw"},
    ),
    Alternative(
        "position_error_filtered",
        11,
        "Table 4 position error against the ISTD-filtered helix",
        {"experiments.tracking.position_error_against": "filtered"},
    ),
    Alternative(
        "torque_max_20",
        11,
        "torque limits +-(20, 20, 5) N m",
        {"controllers.limits.torque_max": (20.0, 20.0, 5.0)},
    ),
    Alternative(
        "ideal_actuators",
        11,
        "rotors may pull (the wrench of Eq. 7 applied as is), no torque limit",
        {"vehicle.min_rotor_thrust": -math.inf, "controllers.limits.torque_max": (1e3, 1e3, 1e3)},
    ),
    Alternative(
        "td_start_zero",
        12,
        "TDs start at zero, not on the reference",
        {"controllers.options.td_start": "zero"},
    ),
)


def affects_table2(alt: Alternative) -> bool:
    """Whether the override can change the ESO experiment (Table 2)."""
    return any(path.startswith(TABLE2_PREFIXES) for path in alt.overrides)


def affects_table4(alt: Alternative) -> bool:
    """Whether the override can change the tracking experiment (Table 4)."""
    return any(not path.startswith(TABLE2_ONLY_PREFIX) for path in alt.overrides)


def _require_finite(values: Mapping[str, float], what: str) -> None:
    bad = [k for k, v in values.items() if not math.isfinite(v)]
    if bad:
        raise ValueError(f"non-finite {what}: {', '.join(bad)}")


def table2_summary(cfg: Config, duration: float | None) -> dict:
    """Table 2 reduced to VGFESO: in how many columns it is strictly fastest, and its times."""
    settling = run_eso_comparison(cfg, duration=duration).settling
    for name in ESO_NAMES:
        _require_finite(settling[name], f"{name} settling time")
    others = [n for n in ESO_NAMES if n != "VGFESO"]
    fastest = sum(settling["VGFESO"][c] < min(settling[n][c] for n in others) for c in COLUMNS)
    return {"vgfeso_fastest": fastest, "vgfeso": settling["VGFESO"]}


def table4_iae(cfg: Config, duration: float | None) -> dict[str, dict[str, float]]:
    """Table 4's IAE (six axes and ``sum``) of each controller of ``TABLE4_CONTROLLERS``."""
    iae = {}
    for name in TABLE4_CONTROLLERS:
        iae[name] = simulate_tracking(cfg, name, duration=duration).iae
        _require_finite(iae[name], f"{name} IAE")
    return iae


def _attempt(run: Callable[[], dict]) -> dict | str:
    """``run()``, or ``"failed: <message>"`` if it raises."""
    try:
        return run()
    except Exception as exc:
        return f"failed: {type(exc).__name__}: {exc}"


def _deltas(table4: dict | str, baseline: dict | str | None) -> dict[str, float] | None:
    """Change of each controller's IAE sum against the baseline (None for the baseline
    itself, or if either failed)."""
    if baseline is None or isinstance(baseline, str) or isinstance(table4, str):
        return None
    return {name: table4[name]["sum"] - baseline[name]["sum"] for name in TABLE4_CONTROLLERS}


def evaluate(cfg: Config, alt: Alternative, baseline: dict | None, quick: bool) -> dict:
    """One row: the alternative's Table 2 summary and Table 4 IAE (or the baseline's if
    unaffected; ``baseline`` None means this row is the baseline itself)."""
    eso_s, track_s = (2 * QUICK_SECONDS, QUICK_SECONDS) if quick else (None, None)
    rerun2 = baseline is None or affects_table2(alt)
    rerun4 = baseline is None or affects_table4(alt)
    table2 = (
        _attempt(lambda: table2_summary(override(cfg, alt.overrides), eso_s))
        if rerun2
        else baseline["table2"]
    )
    table4 = (
        _attempt(lambda: table4_iae(override(cfg, alt.overrides), track_s))
        if rerun4
        else baseline["table4"]
    )
    return {
        **dataclasses.asdict(alt),
        "table2": table2,
        "table2_from": "run" if rerun2 else "baseline",
        "table4": table4,
        "table4_from": "run" if rerun4 else "baseline",
        "delta_sum": _deltas(table4, None if baseline is None else baseline["table4"]),
    }


def select(only: list[str] | None, quick: bool) -> tuple[Alternative, ...]:
    """The alternatives named by ``only`` (all by default; the first few with ``quick``)."""
    if not only:
        return ALTERNATIVES[:QUICK_ALTERNATIVES] if quick else ALTERNATIVES
    known = {alt.key: alt for alt in ALTERNATIVES}
    unknown = [key for key in only if key not in known]
    if unknown:
        raise ConfigError(f"unknown alternative {unknown[0]!r}; known: {', '.join(known)}")
    return tuple(known[key] for key in only)


def _cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def _fastest_cell(row: dict) -> str:
    t2 = row["table2"]
    if isinstance(t2, str):
        return _cell(t2)
    text = f"{t2['vgfeso_fastest']}/{len(COLUMNS)}"
    return text if row["table2_from"] == "run" else f"_{text}_"


def _sum_cells(row: dict, name: str) -> tuple[str, str]:
    t4 = row["table4"]
    if isinstance(t4, str):
        return _cell(t4), ""
    value = f"{t4[name]['sum']:.4f}"
    if row["table4_from"] == "baseline":
        return f"_{value}_", ""
    if row["delta_sum"] is None:
        return value, "—"
    delta = row["delta_sum"][name]
    base = t4[name]["sum"] - delta
    rel = f" ({100 * delta / base:+.0f} %)" if base else ""
    return value, f"{delta:+.4f}{rel}"


def format_markdown(rows: list[dict]) -> str:
    """The sensitivity table in Markdown, one row per alternative, the baseline first."""
    header = [
        "point",
        "key",
        "description",
        "VGFESO fastest",
        "Proposed sum",
        "Δ Proposed",
        "ADRC sum",
        "Δ ADRC",
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        proposed, d_proposed = _sum_cells(row, "Proposed")
        adrc, d_adrc = _sum_cells(row, "ADRC")
        point = "—" if row["point"] is None else str(row["point"])
        cells = [point, f"`{row['key']}`", _cell(row["description"]), _fastest_cell(row)]
        lines.append("| " + " | ".join([*cells, proposed, d_proposed, adrc, d_adrc]) + " |")
    lines.append("")
    lines.append(
        "VGFESO fastest: Table 2 columns (of 9) where VGFESO settles strictly first; "
        "sums: Table 4 IAE; Δ against the baseline row. "
        "_Italic_: the baseline's value, reused because the override cannot change it."
    )
    return "\n".join(lines)


def sensitivity(cfg: Config, out: Path, quick: bool = False, only: list[str] | None = None) -> dict:
    """Run the baseline and the selected alternatives; write ``sensitivity.{md,json}``."""
    alternatives = select(only, quick)
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()
    todo = [Alternative("baseline", None, f"as read from {cfg.source}", {}), *alternatives]
    rows: list[dict] = []
    for i, alt in enumerate(todo, 1):
        print(f"[{i}/{len(todo)}] {alt.key} ...", end="", file=sys.stderr, flush=True)
        t0 = time.monotonic()
        rows.append(evaluate(cfg, alt, rows[0] if rows else None, quick))
        rows[-1]["seconds"] = time.monotonic() - t0
        print(f" {rows[-1]['seconds']:.1f} s", file=sys.stderr, flush=True)
    table = format_markdown(rows)
    results = {
        "config": cfg.source,
        "quick": quick,
        "durations": {
            "eso": 2 * QUICK_SECONDS if quick else cfg.experiments.eso.duration,
            "tracking": QUICK_SECONDS if quick else cfg.experiments.tracking.duration,
        },
        "wall_seconds": time.monotonic() - start,
        "rows": rows,
    }
    (out / "sensitivity.md").write_text(table + "\n", encoding="utf-8")
    (out / "sensitivity.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    print(table)
    print(f"wrote {out / 'sensitivity.md'} and {out / 'sensitivity.json'}", file=sys.stderr)
    return results
