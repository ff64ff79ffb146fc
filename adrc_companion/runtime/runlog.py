"""The run folder: a flight's log at the control rate, its metrics, plots and config.

``write_run(folder, cfg, log, metrics)`` writes

======================  ================================================================
``config.yaml``         the config's source file, verbatim, under a header comment naming
                        its resolved path
``config_resolved.yaml`` every value the run used (after ``--set`` overrides); loads with
                        ``--config``
``log.npz``             the ``FlightLog`` arrays under their field names, plus ``output``
                        and ``internals_columns`` (``cascade.INTERNALS``); lossless
``log.csv``             the same rows as text (``%.10g``), one header row, columns below
``metrics.json``        ``compute_metrics``' result merged with ``extra``; NaN -> null
``path.png``            3-D path against the reference
``tracking_errors.png`` the six errors the IAE integrates, against time
``inputs.png``          thrust, torques and the normalised setpoints against time
======================  ================================================================

Rows: one per control step ``k``, in the paper's frames (z-up world, FLU body), SI.
``log.csv`` columns, in order:

* ``t_s``: the data timestamp of the state (s; the mock's simulated time in lockstep).
* state as the controller saw it: ``x_m y_m z_m vx_m_s vy_m_s vz_m_s phi_rad theta_rad
  psi_rad dphi_rad_s dtheta_rad_s dpsi_rad_s`` (Euler angles and their rates).
* raw reference at ``t``: ``x_ref_m y_ref_m z_ref_m psi_ref_rad``.
* controller output: ``u_T_N tau_phi_N_m tau_theta_N_m tau_psi_N_m``.
* setpoint on the wire, always in the order thrust, roll, pitch, yaw (``FlightLog.output``):

  - ``actuator``: ``sp_thrust_norm sp_roll_norm sp_pitch_norm sp_yaw_norm`` =
    SET_ACTUATOR_CONTROL_TARGET ``controls[3], [0], [1], [2]``: throttle 0..1, torques
    -1..1 about the FRD body axes, as sent.
  - ``attitude``: ``sp_thrust_norm sp_roll_rad sp_pitch_rad sp_yaw_rad`` = the
    SET_ATTITUDE_TARGET thrust 0..1 and the roll, pitch, yaw (FRD body in NED) of its
    quaternion.
  - ``rates``: ``sp_thrust_norm sp_roll_rad_s sp_pitch_rad_s sp_yaw_rad_s`` = thrust
    0..1 and the FRD body rates sent.

* loop: ``period_s`` wall-clock time since the previous step's start, ``latency_s``
  telemetry receipt to setpoint sent (wall clock; NaN where not measured, e.g. the first
  period), ``missed`` the deadlines missed at this step (the sample's own, and those of
  the ``skipped`` samples superseded before it was read), ``clip_thrust clip_roll
  clip_pitch clip_yaw`` 1 where normalisation clipped that setpoint component.
* the cascade's internals under their ``cascade.INTERNALS`` names: ``pos/vel/acc_ref_*``
  (m, m/s, m/s^2: the position TD), ``eso_pos/vel/dist_*`` (m, m/s, m/s^2),
  ``eso_gain_*`` (the observer gain L), ``sigma_x..z`` (m/s), ``v_*`` (m/s^2, virtual
  control), ``cmd_*`` (rad, attitude command of Eq. 14, yaw = reference),
  ``att/rate/angacc_ref_*`` (rad, rad/s, rad/s^2: the attitude TD),
  ``eso_att/rate/dist_*`` (rad, rad/s, rad/s^2), ``sigma_phi..psi`` (rad/s),
  ``sat_tilt sat_thrust sat_torque`` (1 where the controller's own limits acted).

Metrics (``compute_metrics``): IAE as Table 4 takes it (``tracking.tracking_error``:
position against the raw reference or the filtered one, attitude against the TD-filtered
or raw command, per ``experiments.tracking``), pairing step ``k``'s internals with the
state and reference of sample ``k + 1`` exactly as ``simulate_tracking`` does (the state
a step produced), rectangle rule with the actual steps ``t[k+1] - t[k]``; so a flight
fed the offline run's states reproduces its IAE. ``rms_error_m`` / ``max_error_m``: the
3-D norm of the same position errors. ``attitude_oscillation``: the largest spectral
peak above 0.3 Hz of ``cmd_phi`` / ``cmd_theta`` over the second half of the rows
(``spectrum.largest_oscillation``; a limit cycle shows here, docs/tuning.md), None for
fewer than 64 rows. Loop figures use the finite samples only. A metric
whose inputs hold NaN or Inf is NaN, written as null; ``nan_rows`` counts the rows with a
non-finite value in ``t``, state, reference, wrench, setpoint or internals.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..config import Config, resolved_yaml
from ..control.cascade import INTERNALS, N_INTERNALS
from ..experiments.spectrum import largest_oscillation
from ..experiments.tracking import AXES, tracking_error

OUTPUTS = ("actuator", "attitude", "rates")
CHANNELS = ("thrust", "roll", "pitch", "yaw")
STATE_COLUMNS = (
    *("x_m", "y_m", "z_m", "vx_m_s", "vy_m_s", "vz_m_s"),
    *("phi_rad", "theta_rad", "psi_rad", "dphi_rad_s", "dtheta_rad_s", "dpsi_rad_s"),
)
REFERENCE_COLUMNS = ("x_ref_m", "y_ref_m", "z_ref_m", "psi_ref_rad")
WRENCH_COLUMNS = ("u_T_N", "tau_phi_N_m", "tau_theta_N_m", "tau_psi_N_m")
#: Unit suffix of the roll, pitch and yaw setpoint columns per output mode.
_SETPOINT_UNIT = {"actuator": "norm", "attitude": "rad", "rates": "rad_s"}
LOOP_COLUMNS = ("period_s", "latency_s", "missed", "skipped", *(f"clip_{c}" for c in CHANNELS))
#: The array fields of ``FlightLog`` and each one's shape after the row axis.
FIELD_SHAPES = {
    "t": (),
    "state": (12,),
    "reference": (4,),
    "wrench": (4,),
    "setpoint": (4,),
    "internals": (N_INTERNALS,),
    "period_s": (),
    "latency_s": (),
    "missed": (),
    "saturated": (4,),
    "skipped": (),
}
#: Fields whose non-finite values make a row a "NaN row" (loop timings may be unmeasured).
_FLIGHT_FIELDS = ("t", "state", "reference", "wrench", "setpoint", "internals")
CSV_FORMAT = "%.10g"


@dataclasses.dataclass
class FlightLog:
    """One row per control step; arrays; paper frame, SI (columns: module docstring)."""

    t: np.ndarray  # (n,) s, data timestamps (simulated time against the mock)
    state: np.ndarray  # (n, 12) measured state as the controller saw it
    reference: np.ndarray  # (n, 4) raw reference (x, y, z, psi)
    wrench: np.ndarray  # (n, 4) controller output, N and N m
    setpoint: np.ndarray  # (n, 4) on the wire: thrust, roll, pitch, yaw (see ``output``)
    internals: np.ndarray  # (n, K) cascade internals (COLUMN names)
    period_s: np.ndarray  # (n,) wall-clock loop period
    latency_s: np.ndarray  # (n,) telemetry receipt -> setpoint sent, wall clock
    missed: np.ndarray  # (n,) deadlines missed at this step (0, 1, ...; bool accepted)
    saturated: np.ndarray  # (n, 4) bool, thrust / roll / pitch / yaw setpoint clipped
    output: str = "actuator"  # what ``setpoint`` holds: one of OUTPUTS
    skipped: np.ndarray | None = None  # (n,) samples superseded before this one; None: 0

    def __post_init__(self) -> None:
        if self.skipped is None:
            self.skipped = np.zeros(len(self.t), dtype=int)
        if self.output not in OUTPUTS:
            raise ValueError(f"FlightLog.output must be one of {OUTPUTS}, got {self.output!r}")
        n = len(self.t)
        for name, shape in FIELD_SHAPES.items():
            arr = np.asarray(getattr(self, name))
            if arr.shape != (n, *shape):
                raise ValueError(f"FlightLog.{name} must have shape {(n, *shape)}, got {arr.shape}")
            setattr(self, name, arr)

    def __len__(self) -> int:
        return len(self.t)

    def select(self, rows: slice | np.ndarray) -> FlightLog:
        """The log of some rows only (a slice, indices or a bool mask), e.g. the tracking
        phase of a flight for ``compute_metrics``."""
        arrays = {name: getattr(self, name)[rows] for name in FIELD_SHAPES}
        return FlightLog(**arrays, output=self.output)

    def nan_rows(self) -> np.ndarray:
        """(n,) bool: rows with a NaN or Inf in t, state, reference, wrench, setpoint or
        internals."""
        bad = np.zeros(len(self), dtype=bool)
        for name in _FLIGHT_FIELDS:
            finite = np.isfinite(getattr(self, name))
            bad |= ~finite.all(axis=tuple(range(1, finite.ndim)))
        return bad


def setpoint_columns(output: str) -> tuple[str, ...]:
    """CSV names of the four setpoint components for an output mode (module docstring)."""
    return (
        "sp_thrust_norm",
        *(f"sp_{c}_{_SETPOINT_UNIT[output]}" for c in CHANNELS[1:]),
    )


def csv_columns(output: str) -> tuple[str, ...]:
    """Every ``log.csv`` column name, in order."""
    return (
        "t_s",
        *STATE_COLUMNS,
        *REFERENCE_COLUMNS,
        *WRENCH_COLUMNS,
        *setpoint_columns(output),
        *LOOP_COLUMNS,
        *INTERNALS,
    )


def paired_errors(cfg: Config, log: FlightLog) -> tuple[np.ndarray, np.ndarray]:
    """Table 4's |errors| (n - 1, 6) at samples 1..n-1 and their steps (n - 1,) in s.

    Step ``k``'s internals go with the state and reference of sample ``k + 1``, the
    state the step produced, as in ``simulate_tracking``.
    """
    error = tracking_error(cfg, log.state[1:], log.internals[:-1], log.reference[1:])
    return error, np.diff(log.t)


def _number(x: float) -> float | None:
    """``x`` as a float, or None when it is NaN or infinite."""
    x = float(x)
    return x if math.isfinite(x) else None


def _iae(error: np.ndarray, steps: np.ndarray) -> dict[str, float | None]:
    """Per-axis IAE (rectangle rule, steps in s) and their sum; None where undefined."""
    if len(steps) == 0:
        return {a: None for a in (*AXES, "sum")}
    per_axis = (error * steps[:, None]).sum(axis=0)
    iae = {a: _number(v) for a, v in zip(AXES, per_axis, strict=True)}
    iae["sum"] = _number(per_axis.sum())
    return iae


def _position_error(error: np.ndarray) -> dict[str, float | None]:
    """RMS and max of the 3-D position error (m)."""
    if len(error) == 0:
        return {"rms_error_m": None, "max_error_m": None}
    norm = np.sqrt((error[:, :3] ** 2).sum(axis=1))
    return {
        "rms_error_m": _number(np.sqrt(np.mean(norm**2))),
        "max_error_m": _number(norm.max()),
    }


def _percentile_ms(seconds: np.ndarray, q: float) -> float | None:
    """The ``q``-th percentile (ms) of the finite samples (s); None if there are none."""
    finite = seconds[np.isfinite(seconds)]
    return float(np.percentile(finite, q) * 1e3) if finite.size else None


def _percent(flags: np.ndarray) -> float | None:
    """Share of True in ``flags`` (%); None if empty."""
    return float(100.0 * np.mean(flags)) if flags.size else None


def _loop(log: FlightLog, rate_hz: float) -> dict[str, float | None]:
    return {
        "rate_hz": _number(rate_hz),
        "period_p50_ms": _percentile_ms(log.period_s, 50),
        "period_p99_ms": _percentile_ms(log.period_s, 99),
        "latency_p50_ms": _percentile_ms(log.latency_s, 50),
        "latency_p99_ms": _percentile_ms(log.latency_s, 99),
        "missed_deadlines_pct": _missed_pct(log),
        "samples_skipped": int(np.sum(log.skipped)),
    }


def _missed_pct(log: FlightLog) -> float | None:
    """Deadlines missed (%) of all samples that arrived: the answered and the superseded."""
    total = len(log) + int(np.sum(log.skipped))
    return float(100.0 * np.sum(log.missed) / total) if total else None


def _saturation(log: FlightLog) -> dict[str, float | None]:
    sat = log.saturated.astype(bool)
    out = {f"{c}_pct": _percent(sat[:, j]) for j, c in enumerate(CHANNELS)}
    out["any_pct"] = _percent(sat.any(axis=1))
    return out


def compute_metrics(cfg: Config, log: FlightLog, rate_hz: float) -> dict:
    """The run's metrics (module docstring); ``rate_hz`` the nominal control rate (Hz).

    Never raises on NaN or Inf: a metric they reach is None (null in JSON).
    """
    tr = cfg.experiments.tracking
    error, steps = paired_errors(cfg, log)
    return {
        "iae": _iae(error, steps),
        **_position_error(error),
        "loop": _loop(log, rate_hz),
        "saturation": _saturation(log),
        "attitude_oscillation": largest_oscillation(log.t, log.internals),
        "iae_against": {
            "position": tr.position_error_against,
            "attitude": tr.attitude_error_against,
        },
        "output": log.output,
        "samples": len(log),
        "duration_s": _number(log.t[-1] - log.t[0]) if len(log) else None,
        "nan_rows": int(log.nan_rows().sum()),
    }


def _json_ready(value: Any) -> Any:
    """``value`` with numpy scalars and arrays as Python values and NaN / Inf as None."""
    if isinstance(value, dict):
        return {str(k): _json_ready(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_json_ready(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return _number(value)
    return value


def _write_config(folder: Path, cfg: Config) -> list[Path]:
    """``config.yaml`` (the source file verbatim under a header) and
    ``config_resolved.yaml`` (every value used, loadable with ``--config``)."""
    source = Path(cfg.source)
    try:
        header = (
            f"# Config of this run: {source.resolve()} (given as {cfg.source}),"
            " copied verbatim below.\n"
        )
        body = source.read_text()
    except OSError as exc:
        header, body = f"# Config source {cfg.source!r} not readable ({exc}).\n", ""
    header += "# The values the run used, after any overrides: config_resolved.yaml.\n"
    verbatim = folder / "config.yaml"
    verbatim.write_text(header + body)
    full = folder / "config_resolved.yaml"
    full.write_text(resolved_yaml(cfg))
    return [verbatim, full]


def _write_arrays(folder: Path, log: FlightLog) -> list[Path]:
    """``log.npz`` (lossless) and ``log.csv`` (text, header row)."""
    arrays = {name: getattr(log, name) for name in FIELD_SHAPES}
    npz = folder / "log.npz"
    np.savez(npz, **arrays, output=np.array(log.output), internals_columns=np.array(INTERNALS))
    table = np.column_stack(
        [
            log.t,
            log.state,
            log.reference,
            log.wrench,
            log.setpoint,
            log.period_s,
            log.latency_s,
            log.missed,
            log.skipped,
            log.saturated,
            log.internals,
        ]
    ).astype(float)
    csv = folder / "log.csv"
    np.savetxt(
        csv,
        table,
        fmt=CSV_FORMAT,
        delimiter=",",
        header=",".join(csv_columns(log.output)),
        comments="",
    )
    return [npz, csv]


def _save(fig: Figure, path: Path) -> Path:
    FigureCanvasAgg(fig)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    return path


def _plot_path(log: FlightLog, path: Path) -> Path:
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*log.reference[:, :3].T, "k--", lw=1, label="reference")
    ax.plot(*log.state[:, :3].T, lw=0.9, label="flown")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    return _save(fig, path)


def _plot_errors(cfg: Config, log: FlightLog, path: Path) -> Path:
    error, _ = paired_errors(cfg, log)
    tr = cfg.experiments.tracking
    fig = Figure(figsize=(11, 7))
    axes = fig.subplots(3, 2, sharex=True)
    for j, axis in enumerate(AXES):
        ax = axes[j % 3, j // 3]
        ax.plot(log.t[1:], error[:, j], lw=0.8)
        against = tr.position_error_against if j < 3 else tr.attitude_error_against
        ax.set_ylabel(f"|e_{axis}| ({'m' if j < 3 else 'rad'})")
        ax.set_title(f"{axis} against the {against} reference", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    return _save(fig, path)


def _plot_inputs(log: FlightLog, path: Path) -> Path:
    fig = Figure(figsize=(9, 8))
    ax_u, ax_tau, ax_sp = fig.subplots(3, 1, sharex=True)
    ax_u.plot(log.t, log.wrench[:, 0], lw=0.8)
    ax_u.set_ylabel("u_T (N)")
    for j, name in enumerate(("tau_phi", "tau_theta", "tau_psi"), start=1):
        ax_tau.plot(log.t, log.wrench[:, j], lw=0.8, label=name)
    ax_tau.set_ylabel("torque (N m)")
    ax_tau.legend(fontsize=7)
    for j, name in enumerate(setpoint_columns(log.output)):
        (line,) = ax_sp.plot(log.t, log.setpoint[:, j], lw=0.8, label=name)
        clipped = log.saturated[:, j].astype(bool)
        ax_sp.plot(log.t[clipped], log.setpoint[clipped, j], "x", ms=3, color=line.get_color())
    ax_sp.set_ylabel(f"setpoint ({log.output}; x = clipped)")
    ax_sp.set_xlabel("t (s)")
    ax_sp.legend(fontsize=7)
    return _save(fig, path)


def write_run(
    folder: Path, cfg: Config, log: FlightLog, metrics: dict, extra: dict | None = None
) -> list[Path]:
    """Write the run folder (module docstring); ``extra`` is merged into ``metrics.json``
    (e.g. the demo's ``"offline_iae"``). Returns the paths written."""
    folder.mkdir(parents=True, exist_ok=True)
    paths = [*_write_config(folder, cfg), *_write_arrays(folder, log)]
    metrics_path = folder / "metrics.json"
    document = _json_ready({**metrics, **(extra or {})})
    metrics_path.write_text(json.dumps(document, indent=2, allow_nan=False, default=str) + "\n")
    paths.append(metrics_path)
    with np.errstate(invalid="ignore"):
        paths.append(_plot_path(log, folder / "path.png"))
        paths.append(_plot_errors(cfg, log, folder / "tracking_errors.png"))
        paths.append(_plot_inputs(log, folder / "inputs.png"))
    return paths


def _cell(value: float | None, fmt: str) -> str:
    return "n/a" if value is None else format(value, fmt)


def format_summary(metrics: dict) -> str:
    """A few console lines: Table-4-style IAE (beside ``offline_iae`` when present),
    position error, loop timing, saturation, the attitude command's oscillation and NaN
    rows."""
    names = (*AXES, "sum")
    lines = ["IAE (Table 4)  " + "".join(f"{a:>9s}" for a in names)]
    for label, key in (("this run", "iae"), ("offline", "offline_iae")):
        if key in metrics:
            row = "".join(f"{_cell(metrics[key].get(a), '.4f'):>9s}" for a in names)
            lines.append(f"  {label:<13s}{row}")
    lines.append(
        f"position error: rms {_cell(metrics['rms_error_m'], '.4f')} m, "
        f"max {_cell(metrics['max_error_m'], '.4f')} m"
    )
    loop = metrics["loop"]
    asked = loop.get("requested_hz")
    asked = "" if asked is None else f" ({asked:g} asked)"
    lines.append(
        f"loop {_cell(loop['rate_hz'], '.4g')} Hz measured{asked}: period p50 "
        f"{_cell(loop['period_p50_ms'], '.3f')}"
        f" / p99 {_cell(loop['period_p99_ms'], '.3f')} ms, latency p50 "
        f"{_cell(loop['latency_p50_ms'], '.3f')} / p99 {_cell(loop['latency_p99_ms'], '.3f')} ms"
        f", missed deadlines {_cell(loop['missed_deadlines_pct'], '.2f')} %"
    )
    sat = metrics["saturation"]
    lines.append(
        "setpoint clipped: "
        + ", ".join(f"{c} {_cell(sat[f'{c}_pct'], '.1f')} %" for c in (*CHANNELS, "any"))
    )
    osc = metrics.get("attitude_oscillation")
    if osc:
        lines.append(
            f"attitude command: largest oscillation {osc['amplitude_rad']:.4f} rad at "
            f"{osc['frequency_hz']:.1f} Hz ({osc['command']}; a limit cycle shows here)"
        )
    if metrics.get("nan_rows"):
        lines.append(f"rows with NaN or Inf: {metrics['nan_rows']} (their metrics are n/a)")
    return "\n".join(lines)


def default_run_folder(root: Path = Path("runs")) -> Path:
    """Create and return ``root/<YYYYmmdd-HHMMSS>`` (local time), with ``-2``, ``-3``, ...
    appended when that folder exists, so two runs never share one."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    root.mkdir(parents=True, exist_ok=True)
    folder, n = root / stamp, 1
    while True:
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            n += 1
            folder = root / f"{stamp}-{n}"
