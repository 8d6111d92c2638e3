"""``flv-ros report``: run every vibration-control design and write ``report.md``.

Tables (:mod:`flv_ros.tools.comparison`): designs x absolute requirements over the nine
flight-time points (pass/fail per cell, worst value), and the suppression of the bending
content of q_T against the open-loop reference (bending not fed back) and the competent
baselines (classical, robust), with the H2 figures at max-q beside it.  The earlier table
(suppression against the diverging ``none`` run, PM cost, L1 margin, estimation error) is
kept, labelled for what it is.  Figures (PNG, pitch plane): attitude and command, q_T and
q_r, modal coordinates, deflection, omega_hat against the true omega, the Bode/Nichols plot
of the rigid loop at the start flight time, the Nichols plot of the flexible loop of each
design at max-q, and the margins over flight time of each design.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from flv_ros.core.analysis import ACQUISITION_S, analyze, dynamic_pressure, margins  # noqa: E402
from flv_ros.core.analysis.margins import grid_top  # noqa: E402
from flv_ros.core.closed_loop import simulate  # noqa: E402
from flv_ros.core.linear_loop import frozen_loop  # noqa: E402
from flv_ros.core.metrics import suppression_db  # noqa: E402
from flv_ros.core.requirements import load_requirements  # noqa: E402
from flv_ros.core.scenario import DEFAULT_RATE_HZ  # noqa: E402
from flv_ros.tools import comparison  # noqa: E402
from flv_ros.tools.analyze_cmd import json_clean  # noqa: E402
from flv_ros.tools.plots import loop_phase_deg, plot_margins_time, plot_nichols_flex  # noqa: E402
from flv_ros.tools.sim_cmd import check_out_dir, load_inputs, write_json  # noqa: E402
from flv_ros.tools.summary import summarize  # noqa: E402

MODES = ("none", "notch", "adaptive-notch", "proposed", "oracle", "classical", "robust")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--scenario", help="scenario YAML (default: the packaged scenario)")
    parser.add_argument("--requirements",
                        help="requirements YAML (default: the packaged requirements_default.yaml)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def _save(fig, path: Path) -> str:
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path.name


def figures(runs: dict, vehicle, t_flight: float, out: Path) -> list[str]:
    names = []
    fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.2 * len(runs)), sharex=True)
    for ax, (m, r) in zip(axes, runs.items(), strict=True):
        ax.plot(r.t, np.degrees(r.theta_cmd[:, 0]), "k--", lw=1, label="θ_c")
        ax.plot(r.t, np.degrees(r.rigid[:, 0, 2]), lw=1, label="θ")
        ax.set_ylabel(f"{m}\n[deg]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right")
    axes[-1].set_xlabel("time [s]")
    names.append(_save(fig, out / "theta.png"))
    for key, ylabel, fname in (("q", "rate [rad/s]", "rates.png"),
                               ("delta", "δ [deg]", "delta.png")):
        fig, axes = plt.subplots(len(runs), 1, figsize=(9, 2.2 * len(runs)), sharex=True)
        for ax, (m, r) in zip(axes, runs.items(), strict=True):
            if key == "q":
                ax.plot(r.t, r.ins_rate[:, 0], lw=0.5, label="q_T")
                ax.plot(r.t, r.q_r[:, 0], lw=1, label="q_r")
            else:
                ax.plot(r.t, np.degrees(r.delta[:, 0]), lw=0.6, label="δ")
            ax.set_ylabel(f"{m}\n{ylabel}")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("time [s]")
        names.append(_save(fig, out / fname))
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for j, ax in enumerate(axes):
        for m, r in runs.items():
            ax.plot(r.t, r.g[:, 0, j] * 1e3, lw=0.6, label=m)
        ax.set_ylabel(f"g{j + 1} [mm]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", ncol=4)
    axes[-1].set_xlabel("time [s]")
    names.append(_save(fig, out / "modes.png"))
    fig, axes = plt.subplots(3, 1, figsize=(9, 6), sharex=True)
    for j, ax in enumerate(axes):
        r0 = runs["none"]
        ax.plot(r0.t, r0.truth_omega[:, 0, j], "k", lw=1.2, label="true ω")
        for m in ("adaptive-notch", "proposed"):
            r = runs[m]
            if r.omega_hat is not None:
                ax.plot(r.t, np.where(r.lock[:, 0, j], r.omega_hat[:, 0, j], np.nan), lw=0.8,
                        label=f"ω̂ ({m}, locked)")
        ax.set_ylabel(f"mode {j + 1} [rad/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    names.append(_save(fig, out / "omega_hat.png"))
    w = np.logspace(-1, np.log10(grid_top(1.0 / DEFAULT_RATE_HZ)), 3000)  # frozen_loop's rate
    fig, (a_mag, a_ph, a_n) = plt.subplots(1, 3, figsize=(14, 4))
    for m in MODES:
        fl = frozen_loop(vehicle, t_flight, m)
        L = fl.loop(rigid=True)
        h = L.freqresp(w)[:, 0, 0]
        mg = margins(L)
        ph = loop_phase_deg(w, h)
        line, = a_mag.semilogx(w, 20 * np.log10(np.abs(h)), lw=1, label=m)
        a_ph.semilogx(w, ph, lw=1, color=line.get_color())
        a_n.plot(ph, 20 * np.log10(np.abs(h)), lw=1, color=line.get_color(),
                 label=f"{m}: PM {mg.phase_margin_deg:.2f}° @ {mg.crossover_rad_s:.2f} rad/s")
        a_ph.plot(mg.crossover_rad_s, mg.phase_margin_deg - 180.0, "o", color=line.get_color())
    a_mag.axhline(0, color="k", lw=0.5)
    a_ph.axhline(-180, color="k", lw=0.5)
    a_mag.set(xlabel="ω [rad/s]", ylabel="|L| [dB]", title=f"rigid loop at t = {t_flight:g} s")
    a_ph.set(xlabel="ω [rad/s]", ylabel="∠L [deg]", ylim=(-400, 0))
    a_n.set(xlabel="∠L [deg]", ylabel="|L| [dB]", xlim=(-270, -90), ylim=(-20, 20),
            title="Nichols (loop broken at the actuator input)")
    a_n.plot(-180, 0, "k+", ms=12)
    a_n.legend(fontsize=7)
    a_mag.legend(fontsize=8)
    for a in (a_mag, a_ph, a_n):
        a.grid(alpha=0.3)
    names.append(_save(fig, out / "bode_nichols.png"))
    return names


def run(args: argparse.Namespace) -> int:
    vehicle, scenario = load_inputs(args.vehicle, args.scenario)
    req = load_requirements(args.requirements)
    out = check_out_dir(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs, summaries = {}, {}
    for m in MODES:
        if not args.quiet:
            print(f"report: running {m} ...", file=sys.stderr, flush=True)
        runs[m] = simulate(vehicle, scenario, mode=m)
        summaries[m] = summarize(runs[m], scenario)
    t0 = scenario.flight_time_start_s
    ref_q, ref_run = comparison.open_loop_reference(vehicle, args.vehicle, scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        recs = {r["mode"]: r for r in analyze(vehicle, times=[t0], modes=MODES,
                                              requirements=req)}
        flight = analyze(vehicle, modes=MODES, requirements=req, with_l1=False)
    names = figures(runs, vehicle, t0, out)
    t_maxq = float(max(vehicle.times, key=lambda t: dynamic_pressure(vehicle, float(t))))
    loops = {m: frozen_loop(vehicle, t_maxq, m).loop(rigid=False) for m in MODES}
    names.append(plot_nichols_flex(loops, vehicle.at(t_maxq).pitch.omega, t_maxq,
                                   out / "nichols_flex.png").name)
    limits = {"gain_margin_low_db": req.gain_margin_low_db,
              "gain_margin_high_db": req.gain_margin_high_db,
              "phase_margin_deg": req.phase_margin_deg, "delay_margin_s": req.delay_margin_s,
              "zeta_min": req.modal_damping_min}
    names.append(plot_margins_time(flight, list(MODES), limits, out / "margins_time.png").name)
    rms = {m: comparison.bending_rms(runs[m].q_T, runs[m], scenario) for m in MODES}
    ref_rms = comparison.bending_rms(ref_q, ref_run, scenario)
    at_maxq = {r["mode"]: (r["h2_q_T"], r["ref_h2_q_T"]) for r in flight if r["t"] == t_maxq}
    max_rate = vehicle.servo.max_rate_rad_s
    base = summaries["none"]
    rows = []
    for m in MODES:
        s = summaries[m]
        sq = [suppression_db(a, b) for a, b in
              zip(s["bending_rms_q_T"], base["bending_rms_q_T"], strict=True)]
        sd = [suppression_db(a, b) for a, b in
              zip(s["bending_rms_delta"], base["bending_rms_delta"], strict=True)]
        r = recs[m]
        err = s.get("freq_error_rel")
        rows.append({
            "mode": m, "stable": s["stable"], "suppression_q_T_db": sq,
            "suppression_delta_db": sd, "pm_deg": r["phase_margin_deg"],
            "pm_cost_deg": r["pm_cost_deg"], "l1_margin": r.get("l1_margin"),
            "freq_error_rel": err,
            "used_freq_error_rel": s.get("used_freq_error_rel"),
        })

    def fmt(v):
        return "/".join("–" if x is None else f"{x:+.1f}" for x in v)

    lines = [
        f"# flv_ros comparison report — scenario `{scenario.name}`, vehicle `{vehicle.name}`",
        "",
        f"## Requirements (`{req.name}`), nine flight-time points, nominal plant, pitch",
        "",
        "Cell: `pass` when every point meets the requirement, else `FAIL n/9`; then the "
        "worst value over the points (flex: attenuation in dB of a gain-stabilised mode "
        "(g), phase distance to -180° of a phase-stabilised one (p); H2: RMS under the "
        "dynamic-pressure-scaled buffet). An unstable closed loop meets nothing.",
        "",
        *comparison.requirements_table(flight, list(MODES), req, max_rate),
        "",
        f"## Suppression, time domain ({scenario.duration_s:g} s from flight time {t0:g} s,"
        f" after {scenario.settle_s:g} s): bending RMS of q_T, modes 1/2/3",
        "",
        "dB = 20 log10(design / reference), negative = less bending. Open-loop reference: "
        "the same buffet with the bending not fed back (rigid loop on q_r). H2 column: "
        f"the same ratio from the buffet H2 at max-q ({t_maxq:g} s).",
        "",
        *comparison.suppression_table(rms, ref_rms, at_maxq, t_maxq),
        "",
        "## Earlier table: suppression against `none` (diverging: depends on run length)",
        "",
        f"Pitch plane, {scenario.duration_s:g} s from flight time {t0:g} s"
        f"{' (frozen)' if scenario.frozen_time else ''}; metrics after {scenario.settle_s:g} s.",
        "Suppression = 20 log10(content / content of `none`) of the bending content "
        "(band ±15 % around each true mode) per mode 1/2/3, dB (negative = reduced).",
        "PM cost = PM(none) − PM(mode) of the rigid loop at the start flight time;"
        " L1 margin = 1 − sup ‖(K(ω̂) − K(ω)) S‖_L1 over |ε_j| ≤ L_j = "
        + "/".join(f"{100 * x:g}" for x in recs["proposed"]["l1_bound"])
        + f" % (the measured bound at flight time {t0:g} s; exact frozen frequency error,"
        " see docs/robustness.md).",
        "",
        "| mode | stable | q_T supp. [dB] | δ supp. [dB] | PM [deg] | PM cost [deg] | "
        "L1 margin | estimator freq. error (median, locked) | controller freq. error "
        f"(max, from {ACQUISITION_S:g} s after on) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def pct(v):
        return "–" if v is None else "/".join("–" if e is None else f"{100 * e:.1f} %"
                                              for e in v)

    for r in rows:
        l1 = "–" if r["l1_margin"] is None else f"{r['l1_margin']:.3f}"
        lines.append(
            f"| {r['mode']} | {r['stable']} | {fmt(r['suppression_q_T_db'])} | "
            f"{fmt(r['suppression_delta_db'])} | {r['pm_deg']:.2f} | {r['pm_cost_deg']:.2f} | "
            f"{l1} | {pct(r['freq_error_rel'])} | {pct(r['used_freq_error_rel'])} |")
    lines += ["", "## Figures", ""]
    lines += [f"![{n}]({n})" for n in names]
    comparison.write_markdown(out / "report.md", lines)
    write_json(out / "report.json", {
        "rows": rows, "analysis": [{k: json_clean(v) for k, v in r.items()}
                                   for r in recs.values()],
        "requirements": {m: comparison.requirement_cells(flight, m) for m in MODES},
        "bending_rms_q_T": rms, "open_loop_reference_rms_q_T": ref_rms,
        "flight": [{k: json_clean(v) for k, v in r.items()} for r in flight]})
    if not args.quiet:
        print(f"report -> {out / 'report.md'}")
    return 0
