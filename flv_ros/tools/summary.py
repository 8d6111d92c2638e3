"""``summary.json`` of a run (offline or from a bag): the DESIGN §7 metrics."""

from __future__ import annotations

from typing import Any

import numpy as np

from flv_ros.core.closed_loop import SimResult
from flv_ros.core.metrics import bending_content
from flv_ros.core.scenario import Scenario

PLANE_NAMES = ("pitch", "yaw")


def summarize(result: SimResult, scenario: Scenario) -> dict[str, Any]:
    """Summary of one run; per-mode lists are for the pitch plane unless prefixed ``yaw_``."""
    fs = result.rate_hz
    start = min(int(round(scenario.settle_s * fs)), max(len(result.t) - 1, 0))
    out: dict[str, Any] = {
        "mode": result.mode,
        "scenario": scenario.name,
        "rate_hz": fs,
        "duration_s": float(len(result.t) / fs),
        "stable": bool(result.stable),
        "settle_s": scenario.settle_s,
    }
    for p in range(len(PLANE_NAMES)):
        prefix = "" if p == 0 else "yaw_"
        om = result.truth_omega[:, p, :]
        out[f"{prefix}bending_rms_q_T"] = bending_content(
            result.ins_rate[:, p], om, fs=fs, start_index=start)
        out[f"{prefix}bending_rms_delta"] = bending_content(
            result.delta[:, p], om, fs=fs, start_index=start)
        out[f"{prefix}peak_delta_rad"] = float(np.max(np.abs(result.delta[:, p])))
        err = result.theta_cmd[start:, p] - result.rigid[start:, p, 2]
        out[f"{prefix}attitude_error_rms_rad"] = float(np.sqrt(np.mean(err**2)))
        out[f"{prefix}q_b_rms_rad_s"] = float(np.sqrt(np.mean(result.q_b[start:, p] ** 2)))
    out["counters"] = dict(result.counters)
    return out
