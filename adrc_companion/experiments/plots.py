"""The figures a reader compares with the paper's Figs. 4-9, written as PNG."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from ..control.cascade import COLUMN
from .eso import COLUMNS, ESORun
from .spectrum import COMMANDS, amplitude_spectrum, second_half
from .td import TDRun
from .tracking import AXES, TrackingRun


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def td_figures(run: TDRun, out: Path) -> list[Path]:
    paths = []
    for name, series in (("fig4_istd_R", run.by_R), ("fig5_td_compare", run.compared)):
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
        a1.plot(run.t, run.noisy, color="0.8", lw=0.5, label="input + noise")
        a1.plot(run.t, run.clean, "k--", lw=1, label="square wave")
        for key, (x1, x2) in series.items():
            label = f"R = {key:g}" if isinstance(key, float) else key
            a1.plot(run.t, x1, lw=1, label=label)
            a2.plot(run.t, x2, lw=0.8, label=label)
        a1.set_ylabel("tracked x1")
        a2.set_ylabel("derivative x2 (1/s)")
        a2.set_xlabel("t (s)")
        a2.set_ylim(-5, 5)
        a1.legend(fontsize=7, ncol=4)
        paths.append(_save(fig, out / f"{name}.png"))
    return paths


def eso_figures(run: ESORun, out: Path) -> list[Path]:
    paths = []
    for name, cols in (("fig6_eso_attitude", range(0, 3)), ("fig7_eso_rate_dist", range(3, 9))):
        fig, axes = plt.subplots(len(cols), 2, figsize=(11, 2.1 * len(cols)), sharex=True)
        for row, j in enumerate(cols):
            axes[row, 0].plot(run.t, run.truth[:, j], "k--", lw=1, label="true")
            for eso, est in run.estimate.items():
                axes[row, 0].plot(run.t, est[:, j], lw=0.8, label=eso)
                axes[row, 1].plot(run.t, est[:, j] - run.truth[:, j], lw=0.8, label=eso)
            axes[row, 0].set_ylabel(COLUMNS[j])
            axes[row, 1].set_ylabel(f"error {COLUMNS[j]}")
            lim = 3 * np.abs(run.truth[:, j]).max() + 0.1
            axes[row, 0].set_ylim(-lim, lim)
            axes[row, 1].set_ylim(-0.5 * lim, 0.5 * lim)
        axes[0, 0].legend(fontsize=7, ncol=5)
        axes[-1, 0].set_xlabel("t (s)")
        axes[-1, 1].set_xlabel("t (s)")
        paths.append(_save(fig, out / f"{name}.png"))
    return paths


def tracking_figures(runs: dict[str, TrackingRun], out: Path) -> list[Path]:
    any_run = next(iter(runs.values()))
    t = any_run.t
    fig, axes = plt.subplots(3, 2, figsize=(11, 7), sharex=True)
    for j, axis in enumerate(AXES):
        ax = axes[j % 3, j // 3]
        if j < 3:
            ax.plot(t, any_run.reference[:, j], "k--", lw=1, label="reference")
        for name, r in runs.items():
            ax.plot(t, r.state[:, j if j < 3 else 3 + j], lw=0.9, label=name)
            if j >= 3:
                ax.plot(
                    t,
                    r.internals[:, COLUMN["cmd_phi"] + j - 3],
                    lw=0.5,
                    alpha=0.6,
                    label=f"{name} command",
                )
        ax.set_ylabel(f"{axis} ({'m' if j < 3 else 'rad'})")
    axes[0, 0].legend(fontsize=7)
    axes[0, 1].legend(fontsize=7)
    axes[2, 0].set_xlabel("t (s)")
    axes[2, 1].set_xlabel("t (s)")
    paths = [_save(fig, out / "fig8_tracking.png")]

    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for k, label in enumerate(("u_T (N)", "tau_phi (N m)", "tau_theta (N m)", "tau_psi (N m)")):
        for name, r in runs.items():
            axes[k].plot(t, r.wrench[:, k], lw=0.8, label=name)
        axes[k].set_ylabel(label)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t (s)")
    paths.append(_save(fig, out / "fig9a_inputs.png"))

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*any_run.reference[:, :3].T, "k--", lw=1, label="reference")
    for name, r in runs.items():
        ax.plot(*r.state[:, :3].T, lw=0.9, label=name)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out / "fig9b_path3d.png"))

    fig, ax = plt.subplots(figsize=(9, 4))
    for name, r in runs.items():
        half = second_half(r.t)
        for col in COMMANDS:
            f, amplitude = amplitude_spectrum(r.t[half], r.internals[half, COLUMN[col]])
            ax.semilogy(f[1:], amplitude[1:] + 1e-12, lw=0.8, label=f"{name} {col}")
    ax.set_xlim(0, 20)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("amplitude of the attitude command (rad)")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out / "attitude_command_spectrum.png"))
    return paths
