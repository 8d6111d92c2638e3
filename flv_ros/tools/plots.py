"""PNG figures of a run: attitude, rates, modal coordinates, deflection."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flv_ros.core.closed_loop import SimResult  # noqa: E402


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    tmp.replace(path)
    return path


def plot_run(result: SimResult, out_dir: Path, *, plane: int = 0) -> list[Path]:
    """Write theta.png, rates.png, modes.png and delta.png into ``out_dir``."""
    t = result.t
    name = "pitch" if plane == 0 else "yaw"
    sym = "θ" if plane == 0 else "ψ"
    paths = []

    fig, ax = plt.subplots(figsize=(9, 3.6))
    ax.plot(t, np.rad2deg(result.theta_cmd[:, plane]), "k--", lw=1, label=f"{sym} command")
    ax.plot(t, np.rad2deg(result.rigid[:, plane, 2]), lw=1.2, label=f"{sym} rigid")
    ax.plot(t, np.rad2deg(result.ins_angle[:, plane]), lw=0.6, alpha=0.7, label=f"{sym}_T (INS)")
    ax.set(xlabel="time [s]", ylabel="angle [deg]", title=f"{name} attitude — mode {result.mode}")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "theta.png"))

    fig, ax = plt.subplots(figsize=(9, 3.6))
    ax.plot(t, result.ins_rate[:, plane], lw=0.6, label="q_T (INS)")
    ax.plot(t, result.q_r[:, plane], lw=1.2, label="q_r (rigid)")
    ax.set(xlabel="time [s]", ylabel="rate [rad/s]", title=f"{name} rate: measured vs rigid")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "rates.png"))

    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for j, ax in enumerate(axes):
        ax.plot(t, result.g[:, plane, j] * 1e3, lw=0.7)
        ax.set_ylabel(f"g{j + 1} [mm]")
        ax.grid(alpha=0.3)
    axes[0].set_title(f"{name} bending modal coordinates")
    axes[-1].set_xlabel("time [s]")
    paths.append(_save(fig, out_dir / "modes.png"))

    fig, ax = plt.subplots(figsize=(9, 3.6))
    ax.plot(t, np.rad2deg(result.command[:, plane]), lw=0.6, alpha=0.7, label="command")
    ax.plot(t, np.rad2deg(result.delta[:, plane]), lw=1.0, label="δ actual")
    ax.set(xlabel="time [s]", ylabel="deflection [deg]", title=f"{name} TVC deflection")
    ax.legend(loc="best")
    ax.grid(alpha=0.3)
    paths.append(_save(fig, out_dir / "delta.png"))
    return paths
