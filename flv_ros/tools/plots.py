"""PNG figures of a run: attitude, rates, modal coordinates, deflection."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flv_ros.core.analysis.margins import grid_top  # noqa: E402
from flv_ros.core.closed_loop import SimResult  # noqa: E402
from flv_ros.core.vehicle import DEFAULT_CROSSOVER_RAD_S  # noqa: E402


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


PHASE_ANCHOR_DEG = -140.0  # the rigid loop's phase near its crossover (PM 40 deg)


def loop_phase_deg(w: np.ndarray, h: np.ndarray) -> np.ndarray:
    """Unwrapped phase of ``h`` on ``w`` (deg), on the branch nearest ``PHASE_ANCHOR_DEG``
    at the design crossover ``DEFAULT_CROSSOVER_RAD_S``, so every design's curve is drawn on
    the same branch (the -180 deg line that the margins refer to)."""
    ph = np.degrees(np.unwrap(np.angle(h)))
    k = np.argmin(abs(w - DEFAULT_CROSSOVER_RAD_S))
    return ph - 360.0 * np.round((ph[k] - PHASE_ANCHOR_DEG) / 360.0)


def plot_nichols_flex(loops: dict, omega: np.ndarray, t_flight: float, path: Path) -> Path:
    """Nichols plot of the flexible loop (broken at the actuator input) of each design at
    one flight time, the bending-mode peaks marked; ``loops``: design -> StateSpace."""
    n = len(loops)
    cols = min(4, n)
    rows = (n + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 3.2 * rows), squeeze=False)
    w = np.logspace(-1, np.log10(grid_top(next(iter(loops.values())).dt)), 4000)
    for ax, (name, loop) in zip(axes.ravel(), loops.items(), strict=False):
        h = loop.freqresp(w)[:, 0, 0]
        ph = loop_phase_deg(w, h)
        mag = 20 * np.log10(np.abs(h))
        ax.plot(ph, mag, lw=0.8)
        for j, wj in enumerate(omega):
            k = int(np.argmin(abs(w - wj)))
            lo, hi = max(k - 60, 0), min(k + 60, w.size - 1)
            i = lo + int(np.argmax(mag[lo:hi]))
            ax.plot(ph[i], mag[i], "o", ms=4, label=f"mode {j + 1}")
        ax.plot(-180, 0, "k+", ms=12)
        for c in range(-900, 181, 360):
            ax.axvline(c, color="k", lw=0.3)
        ax.set(title=f"{name} (t = {t_flight:g} s)", xlabel="∠L [deg]", ylabel="|L| [dB]",
               ylim=(-60, 30))
        ax.grid(alpha=0.3)
    axes.ravel()[0].legend(fontsize=7)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    return _save(fig, path)


def plot_margins_time(records: list[dict], designs: list[str], limits: dict[str, float],
                      path: Path) -> Path:
    """Rigid margins (GM low/high, PM, DM) and the worst modal damping over flight time,
    one line per design; the requirement as a dashed line."""
    keys = (("gain_margin_low_db", "GM low [dB]"), ("gain_margin_high_db", "GM high [dB]"),
            ("phase_margin_deg", "PM [deg]"), ("delay_margin_s", "DM [s]"),
            ("zeta_min", "min ζ (flex)"))
    fig, axes = plt.subplots(len(keys), 1, figsize=(9, 2.0 * len(keys)), sharex=True)
    for ax, (key, label) in zip(axes, keys, strict=True):
        for d in designs:
            rs = [r for r in records if r["mode"] == d]
            t = [r["t"] for r in rs]
            y = [min(r["modal_damping"]) if key == "zeta_min" else r[key] for r in rs]
            y = [v if v is not None and np.isfinite(v) else np.nan for v in y]
            ax.plot(t, y, "o-", ms=3, lw=1, label=d)
        if key in limits:
            ax.axhline(limits[key], color="k", ls="--", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xlabel("flight time [s]")
    return _save(fig, path)
