r"""Summary of a Monte Carlo campaign's results: per design the stable fraction, the failure
interval (:mod:`flv_ros.core.mc_stats`), the damping and suppression distributions, and,
for a joint-box campaign (:mod:`flv_ros.core.mc_joint`), the linearised criterion.

Failure criteria of a joint-box campaign, per design and run:

* ``failure`` -- the envelope criterion (not *stable*, :mod:`flv_ros.core.montecarlo`);
* ``linear_failure`` -- the linearised loops along the flight: spectral radius >= 1 or a
  mode's closed-loop damping below ``modal_damping_min`` at some table point;
* ``either_failure`` -- a run failing either criterion.
"""

from __future__ import annotations

import numpy as np

from flv_ros.core.mc_joint import linear_failure
from flv_ros.core.mc_stats import failure_record
from flv_ros.core.montecarlo import DAMPING_MIN, GROWTH_DB, Campaign
from flv_ros.core.requirements import load_requirements


def _dist(x: np.ndarray) -> dict:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {"n": 0}
    q = np.percentile(x, [0, 5, 50, 95, 100])
    return {"n": int(x.size), "min": float(q[0]), "p5": float(q[1]), "median": float(q[2]),
            "p95": float(q[3]), "max": float(q[4]), "mean": float(np.mean(x))}


def summarize_campaign(c: Campaign, res: dict) -> dict:
    """Stable fractions, failure intervals and suppression distributions per control mode
    over the runs of ``res`` (JSON-able)."""
    modes = list(c.modes)
    i0 = modes.index("none") if "none" in modes else None
    out = {"n_runs": len(res["runs"]), "seed": c.seed, "duration_s": c.duration_s,
           "flight_time_start_s": c.flight_time_start_s, "dispersion": vars(c.dispersion),
           "band_margin": c.band_margin, "modes": {}}
    content = res["content"]
    for m, name in enumerate(modes):
        st = res["stable"][:, m]
        rec = {"stable_fraction": float(np.mean(st)), "n_unstable": int(np.sum(~st)),
               "failure": failure_record(st, c.target_failure),
               "bounded_fraction": float(np.mean(res["bounded"][:, m])),
               "servo_limit_late_fraction": float(np.mean(res["limit_late"][:, m])),
               "unstable_runs": [int(res["runs"][i]) for i in np.flatnonzero(~st)][:50],
               "no_servo_limit_fraction": float(np.mean(res["clamps"][:, m] == 0)),
               "growing_fraction": [float(np.mean(res["growth_db"][:, m, j] > GROWTH_DB))
                                    for j in range(3)],
               "growing_fraction_5s": [float(np.mean(res["growth_5s_db"][:, m, j] > GROWTH_DB))
                                       for j in range(3)],
               "negative_damping_fraction": [
                   float(np.mean(res["damping"][:, m, j] < DAMPING_MIN)) for j in range(3)],
               "damping_estimate": [_dist(res["damping"][:, m, j]) for j in range(3)]}
        if i0 is not None and name != "none":
            with np.errstate(divide="ignore", invalid="ignore"):
                s = 20.0 * np.log10(content[:, m] / content[:, i0])
            rec["suppression_q_T_db"] = [_dist(s[:, 0, j]) for j in range(3)]
            rec["suppression_delta_db"] = [_dist(s[:, 1, j]) for j in range(3)]
        rec["bending_rms_q_T"] = [_dist(content[:, m, 0, j]) for j in range(3)]
        if "lin_damping" in res:
            rec.update(_linear(c, res, m, st))
        out["modes"][name] = rec
    return out


def _linear(c: Campaign, res: dict, m: int, stable: np.ndarray) -> dict:
    """The linearised criterion's records of design index ``m`` (module docstring)."""
    zmin = load_requirements().modal_damping_min
    zeta, radius = res["lin_damping"][:, m], res["lin_radius"][:, m]
    lin_fail = linear_failure(zeta, radius, zmin)
    worst = np.min(zeta, axis=(1, 2))
    return {"modal_damping_min": zmin,
            "linear_failure": failure_record(~lin_fail, c.target_failure),
            "either_failure": failure_record(stable & ~lin_fail, c.target_failure),
            "linear_failed_runs": [int(res["runs"][i]) for i in np.flatnonzero(lin_fail)][:50],
            "linear_damping_worst": _dist(worst),
            "spectral_radius_max": _dist(np.max(radius, axis=1))}


def failed_runs(c: Campaign, res: dict) -> dict[str, list[int]]:
    """Per design other than ``none`` the runs it failed (either criterion), run order."""
    out = {}
    for m, name in enumerate(c.modes):
        if name == "none":
            continue
        bad = ~res["stable"][:, m]
        if "lin_damping" in res:
            bad |= linear_failure(res["lin_damping"][:, m], res["lin_radius"][:, m],
                                  load_requirements().modal_damping_min)
        out[name] = [int(res["runs"][i]) for i in np.flatnonzero(bad)]
    return out


def fmt_table(summary: dict) -> str:
    """Markdown table of a campaign summary."""
    lines = [f"| mode | stable | ζ̂ < {DAMPING_MIN:g} (modes 1/2/3) | servo limit in last 10 s | "
             "q_T supp. median [p95] dB (modes 1/2/3) | δ supp. median [p95] dB |",
             "|---|---|---|---|---|---|"]
    for name, rec in summary["modes"].items():
        def col(key: str, rec: dict = rec) -> str:
            if key not in rec:
                return "–"
            return " / ".join(f"{d['median']:.1f} [{d['p95']:.1f}]" if d.get("n") else "–"
                              for d in rec[key])
        neg = " / ".join(f"{100 * x:.1f}" for x in rec.get("negative_damping_fraction", []))
        lines.append(f"| {name} | {100 * rec['stable_fraction']:.1f} % | {neg} % | "
                     f"{100 * rec['servo_limit_late_fraction']:.1f} % | "
                     f"{col('suppression_q_T_db')} | {col('suppression_delta_db')} |")
    return "\n".join(lines)


def fmt_criteria(summary: dict) -> str:
    """Markdown table of a joint-box campaign: per design and criterion (envelope,
    linearised, either) the failures, their fraction and the 95 % Clopper-Pearson upper
    bound; empty when the campaign has no linearised score."""
    rows = [(n, r) for n, r in summary["modes"].items() if "linear_failure" in r]
    if not rows:
        return ""
    lines = ["| design | envelope: failures, rate, CP95 upper | linearised: failures, rate, "
             "CP95 upper | either: failures, rate, CP95 upper | worst linearised ζ (median) |",
             "|---|---|---|---|---|"]

    def cell(f: dict) -> str:
        return (f"{f['failures']} / {f['n']}, {100 * f['failure_fraction']:.2f} %, "
                f"≤ {100 * f['interval'][1]:.2f} %")

    for name, rec in rows:
        w = rec["linear_damping_worst"]
        lines.append(f"| {name} | {cell(rec['failure'])} | {cell(rec['linear_failure'])} | "
                     f"{cell(rec['either_failure'])} | "
                     f"{w.get('min', float('nan')):.4f} ({w.get('median', float('nan')):.4f}) |")
    return "\n".join(lines)
