"""``adrc-companion reproduce``: the paper's three experiments, tables beside the paper's."""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path

from ..config import Config
from . import paper_values
from .eso import COLUMNS, ESO_NAMES, run_eso_comparison
from .plots import eso_figures, td_figures, tracking_figures
from .spectrum import CYCLE_MIN_HZ, attitude_oscillation
from .td import run_td_comparison
from .tracking import AXES, simulate_tracking

TABLE4_CONTROLLERS = ("Proposed", "ADRC")
QUICK_SECONDS = 5.0


def settings(cfg: Config, quick: bool) -> dict:
    """Every open choice and its value (PAPER_NOTES): the whole resolved config."""
    resolved = {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg) if f.name != "source"}
    return {
        "config": cfg.source,
        "quick": quick,
        **{name: dataclasses.asdict(value) for name, value in resolved.items()},
    }


def compute(cfg: Config, quick: bool, progress: Callable[[str], None]) -> tuple[dict, dict]:
    """Run everything; returns (results, runs) where runs holds the arrays for the plots."""
    progress("Section 4.2: tracking differentiators")
    td = run_td_comparison(cfg)
    progress("Section 4.3: extended state observers (Table 2)")
    eso = run_eso_comparison(cfg, duration=QUICK_SECONDS * 2 if quick else None)
    tracks = {}
    for name in TABLE4_CONTROLLERS:
        progress(f"Section 4.4: helix tracking with {name} (Table 4)")
        tracks[name] = simulate_tracking(cfg, name, duration=QUICK_SECONDS if quick else None)
    results = {
        "table2": eso.settling,
        "table4": {name: run.iae for name, run in tracks.items()},
        "attitude_oscillation": {name: attitude_oscillation(run) for name, run in tracks.items()},
        "td": td.measures,
        "paper": {
            "table2": {
                k: dict(zip(COLUMNS, v, strict=True)) for k, v in paper_values.TABLE2.items()
            },
            "table4": {
                k: dict(zip((*AXES, "sum"), v, strict=True)) for k, v in paper_values.TABLE4.items()
            },
        },
        "settings": settings(cfg, quick),
    }
    return results, {"td": td, "eso": eso, "tracking": tracks}


def _ratio(ours: float, theirs: float) -> str:
    return f"{ours / theirs:6.2f}" if theirs else "   n/a"


def format_tables(results: dict) -> str:
    lines = ["Table 2: settling time of the estimates (s): ours / paper (ratio)"]
    lines.append(f"{'':8s}" + "".join(f"{c:>22s}" for c in COLUMNS))
    for name in ESO_NAMES:
        ours, paper = results["table2"][name], results["paper"]["table2"][name]
        cells = [f"{ours[c]:7.3f}/{paper[c]:6.3f}({_ratio(ours[c], paper[c])})" for c in COLUMNS]
        lines.append(f"{name:8s}" + "".join(f"{x:>22s}" for x in cells))
    fastest = sum(
        min(ESO_NAMES, key=lambda n: results["table2"][n][c]) == "VGFESO" for c in COLUMNS
    )
    lines.append(f"VGFESO fastest in {fastest} of {len(COLUMNS)} columns (paper: 9 of 9)")
    lines.append("")
    lines.append("Table 4: IAE: ours / paper (ratio)")
    cols = (*AXES, "sum")
    lines.append(f"{'':9s}" + "".join(f"{c:>24s}" for c in cols))
    for name, ours in results["table4"].items():
        paper = results["paper"]["table4"].get(name, {})
        cells = [
            f"{ours[c]:8.4f}/{paper[c]:6.4f}({_ratio(ours[c], paper[c])})"
            if paper
            else f"{ours[c]:8.4f}"
            for c in cols
        ]
        lines.append(f"{name:9s}" + "".join(f"{x:>24s}" for x in cells))
    lines.append("")
    lines.append(
        f"Largest oscillation of the attitude command above {CYCLE_MIN_HZ:g} Hz "
        "(second half of the run; the limit cycle, PAPER_NOTES 5):"
    )
    for name, osc in results["attitude_oscillation"].items():
        if osc is None:  # the run's commands went non-finite (or it was too short)
            lines.append(f"{name:9s}     n/a")
            continue
        lines.append(
            f"{name:9s}{osc['amplitude_rad']:8.4f} rad at {osc['frequency_hz']:5.2f} Hz "
            f"in {osc['command']}"
        )
    return "\n".join(lines)


def reproduce(cfg: Config, out: Path, quick: bool = False) -> dict:
    """Run, write ``results.json`` and the PNG figures into ``out``, print the tables."""
    out.mkdir(parents=True, exist_ok=True)
    start = time.monotonic()

    def progress(msg: str) -> None:
        print(f"[{time.monotonic() - start:6.1f} s] {msg}", file=sys.stderr, flush=True)

    results, runs = compute(cfg, quick, progress)
    (out / "results.json").write_text(json.dumps(results, indent=2), encoding="utf-8")
    progress("plotting")
    figures = [
        *td_figures(runs["td"], out),
        *eso_figures(runs["eso"], out),
        *tracking_figures(runs["tracking"], out),
    ]
    print(format_tables(results))
    print(f"\nwrote {out / 'results.json'} and {len(figures)} figures in {out}")
    return results
