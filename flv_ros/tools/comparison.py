"""The report's comparison: designs x requirements and suppression against references.

Requirements table (issue 13 item 5): per design and requirement of
:mod:`flv_ros.core.requirements`, over the nine flight-time points of the vehicle table
(nominal plant, pitch): ``pass`` when every point meets it, else ``FAIL n/9``, with the
worst value over the points.

Suppression (item 2): the time-domain bending content of q_T per mode (band +-15 % around
each true mode, after the settle time, :func:`flv_ros.core.metrics.bending_content`) of
each design, in dB against two references: the structure's open-loop response to the same
buffet, bending not fed back and the rigid loop closed on q_r (the ``none`` autopilot
flown on the vehicle with sigma = 0 in the INS, its q_T re-scored with the true sigma:
:func:`open_loop_reference`), and each competent baseline (classical, robust).  ``none``
(the rigid autopilot with the bending in the loop, unstable) is kept as a column that
shows the problem.  The H2 figures at max-q (``h2_q_T`` against ``ref_h2_q_T``, the same
reference in the frequency domain) stand beside them.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.core.closed_loop import SimResult, simulate
from flv_ros.core.config import load_yaml_mapping
from flv_ros.core.metrics import bending_content, plant_rate, suppression_db
from flv_ros.core.requirements import Requirements
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PLANES, Vehicle, default_vehicle_path

# (record key, requirement attribute or None, label, "min" | "max": the worse direction)
COLUMNS = (
    ("gain_margin_low_db", "gain_margin_low", "GM low [dB]", "min"),
    ("gain_margin_high_db", "gain_margin_high", "GM high [dB]", "min"),
    ("phase_margin_deg", "phase_margin", "PM [deg]", "min"),
    ("delay_margin_s", "delay_margin", "DM [s]", "min"),
    ("flex_1", "flex_margin_1", "flex 1", "min"),
    ("flex_2", "flex_margin_2", "flex 2", "min"),
    ("flex_3", "flex_margin_3", "flex 3", "min"),
    ("zeta_min", "modal_damping", "ζ min", "min"),
    ("h2_q_T", "h2_q_T", "H2 q_T [rad/s]", "max"),
    ("h2_delta", "h2_delta", "H2 δ [rad]", "max"),
    ("h2_delta_rate", "actuator_duty", "δ̇ RMS [rad/s]", "max"),
)


def _value(rec: dict, key: str) -> float:
    if key.startswith("flex_"):
        return rec["flex_margin"][int(key[-1]) - 1]["value"]
    if key == "zeta_min":
        return min(rec["modal_damping"])
    return rec[key]


def _fmt(x: float) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "–" if x is None or math.isnan(x) else "∞"
    return f"{x:.3g}" if abs(x) >= 1e-2 else f"{x:.2e}"


def requirement_cells(records: list[dict], design: str) -> dict[str, dict[str, Any]]:
    """Per requirement: {"pass", "failed", "points", "worst", "kinds"} of one design."""
    recs = [r for r in records if r["mode"] == design]
    out = {"stable": {"pass": all(r["meets"]["stable"] for r in recs),
                      "failed": sum(not r["meets"]["stable"] for r in recs),
                      "points": len(recs), "worst": None, "kinds": ""}}
    for key, req_name, _, worse in COLUMNS:
        vals = [_value(r, key) for r in recs]
        finite = [v for v in vals if v is not None and math.isfinite(v)]
        worst = (min if worse == "min" else max)(finite) if finite else float("nan")
        kinds = ""
        if key.startswith("flex_"):
            kinds = "".join(sorted({r["flex_margin"][int(key[-1]) - 1]["type"][0] for r in recs}))
        failed = sum(not r["meets"][req_name] for r in recs)
        out[req_name] = {"pass": failed == 0, "failed": failed, "points": len(recs),
                         "worst": worst, "kinds": kinds}
    return out


def requirements_table(records: list[dict], designs: list[str], req: Requirements,
                       max_rate: float) -> list[str]:
    """Markdown lines of the designs x requirements table."""
    f = req.flex
    limits = [f"≥ {req.gain_margin_low_db:g}", f"≥ {req.gain_margin_high_db:g}",
              f"≥ {req.phase_margin_deg:g}", f"≥ {req.delay_margin_s:g}"]
    limits += [f"g ≥ {x.attenuation_db:g} dB / p ≥ {x.phase_margin_deg:g}°" for x in f]
    limits += [f"≥ {req.modal_damping_min:g}", f"≤ {req.h2_q_T_max:g}",
               f"≤ {req.h2_delta_max:g}", f"≤ {req.delta_rate_rms_fraction * max_rate:.3g}"]
    head = "| design | stable | " + " | ".join(
        f"{c[2]} ({lim})" for c, lim in zip(COLUMNS, limits, strict=True)) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for d in designs:
        cells = requirement_cells(records, d)
        st = cells["stable"]
        row = [d, "pass" if st["pass"] else f"FAIL {st['failed']}/{st['points']}"]
        for _, name, _, _ in COLUMNS:
            c = cells[name]
            verdict = "pass" if c["pass"] else f"FAIL {c['failed']}/{c['points']}"
            kind = f" ({c['kinds']})" if c["kinds"] else ""
            row.append(f"{verdict} {_fmt(c['worst'])}{kind}")
        lines.append("| " + " | ".join(row) + " |")
    return lines


def reference_vehicle(vehicle_path: str | None) -> Vehicle:
    """The vehicle with sigma = 0 at the INS: the bending is not fed back."""
    data, source = load_yaml_mapping(default_vehicle_path() if vehicle_path is None
                                     else vehicle_path)
    data = copy.deepcopy(data)
    for plane in PLANES:
        for mode in data["modes"][plane]:
            mode["sigma"] = 0.0
    return Vehicle(data, source=source + " (sigma = 0)")


def open_loop_reference(vehicle: Vehicle, vehicle_path: str | None, scenario: Scenario
                        ) -> np.ndarray:
    """(n, 2) q_T of the open-loop reference run (module docstring), true sigma."""
    r = simulate(reference_vehicle(vehicle_path), scenario, mode="none")
    sigma = np.stack([np.stack([np.interp(r.flight_time, vehicle.times,
                                          vehicle.modes[p]["sigma"][:, j]) for j in range(3)],
                               axis=1) for p in PLANES], axis=1)  # (n, 2, 3)
    q_b = np.einsum("npj,npj->np", sigma, r.g_dot)
    return plant_rate(r.q_r, q_b), r


def bending_rms(q_T: np.ndarray, result: SimResult, scenario: Scenario) -> list[float]:
    start = min(int(round(scenario.settle_s * result.rate_hz)), max(len(result.t) - 1, 0))
    return bending_content(q_T[:, 0], result.truth_omega[:, 0, :], fs=result.rate_hz,
                           start_index=start)


def suppression_table(rms: dict[str, list[float]], ref: list[float], h2: dict[str, tuple],
                      t_maxq: float) -> list[str]:
    """Markdown lines: bending RMS of q_T per mode against the references, dB."""
    def db(a: list[float], b: list[float]) -> str:
        return "/".join(f"{suppression_db(x, y):+.1f}" for x, y in zip(a, b, strict=True))

    lines = ["| design | q_T RMS [µrad/s] | vs open loop | vs classical | vs robust | "
             f"vs none (diverges) | H2 q_T vs open loop at {t_maxq:g} s |",
             "|---|---|---|---|---|---|---|"]
    lines.append("| open-loop reference | " + "/".join(f"{1e6 * x:.0f}" for x in ref)
                 + " | 0 | – | – | – | 0 |")
    for d, v in rms.items():
        h, hr = h2[d]
        h2db = f"{suppression_db(h, hr):+.1f}" if h and math.isfinite(h) else "unstable"
        lines.append(
            f"| {d} | " + "/".join(f"{1e6 * x:.0f}" for x in v) + f" | {db(v, ref)} | "
            + (db(v, rms["classical"]) if "classical" in rms else "–") + " | "
            + (db(v, rms["robust"]) if "robust" in rms else "–") + " | "
            + (db(v, rms["none"]) if "none" in rms else "–") + f" | {h2db} |")
    return lines


def write_markdown(path: Path, lines: list[str]) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
    tmp.replace(path)
