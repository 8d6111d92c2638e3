"""``summary.json`` of a run (offline or from a bag): the DESIGN §7 metrics.

Bending content is computed from plant truth: q_T = q_r - q_b (``SimResult.q_T``,
:func:`flv_ros.core.metrics.plant_rate`) and the actual deflection delta, so sensor noise
and INS dropouts do not enter the score.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from flv_ros.core.analysis import ACQUISITION_S
from flv_ros.core.closed_loop import SimResult
from flv_ros.core.metrics import bending_content, used_frequency_error
from flv_ros.core.scenario import Scenario

PLANE_NAMES = ("pitch", "yaw")
# keys a bag recorded before /flv/controller/frequency_in_use cannot have (the
# controller's frequency in use); a bag with the topic has them as the offline run does
OFFLINE_ONLY_KEYS = ("used_freq_error_rel", "yaw_used_freq_error_rel")


def only_in_offline(what: str) -> bool:
    """True for a metric difference that is only a key an older bag cannot carry, present
    in the newer (offline) summary: a counter added after the bag was recorded, or one of
    :data:`OFFLINE_ONLY_KEYS` (``what`` as in :class:`flv_ros.bags.compare.Difference`)."""
    if "only in new" not in what:
        return False
    key = what.split()[1]
    return key.startswith("counters.") or key.split("[")[0] in OFFLINE_ONLY_KEYS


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
            result.q_T[:, p], om, fs=fs, start_index=start)
        out[f"{prefix}bending_rms_delta"] = bending_content(
            result.delta[:, p], om, fs=fs, start_index=start)
        out[f"{prefix}peak_delta_rad"] = float(np.max(np.abs(result.delta[:, p])))
        err = result.theta_cmd[start:, p] - result.rigid[start:, p, 2]
        out[f"{prefix}attitude_error_rms_rad"] = float(np.sqrt(np.mean(err**2)))
        out[f"{prefix}q_b_rms_rad_s"] = float(np.sqrt(np.mean(result.q_b[start:, p] ** 2)))
        if result.omega_hat is not None:
            err, settle = frequency_error(result, p, start)
            out[f"{prefix}freq_error_rel"] = err
            out[f"{prefix}settle_time_s"] = settle
        if result.omega_used is not None:
            # the controller's own frequency error, what the L1 bound L must cover
            out[f"{prefix}used_freq_error_rel"] = used_frequency_error(
                result.omega_used[:, p, :], om, fs=fs, after_on_s=ACQUISITION_S)
    out["counters"] = dict(result.counters)
    return out


SETTLE_TOLERANCE = 0.03


def frequency_error(result: SimResult, plane: int, start: int) -> tuple[list, list]:
    """Per mode: median |omega_hat - omega|/omega over locked samples after ``start``, and
    the settle time: the first time from which every locked sample's relative error stays
    within 3 % (``None`` when never locked / never settled)."""
    errs, settles = [], []
    for j in range(result.truth_omega.shape[2]):
        w = result.truth_omega[:, plane, j]
        e = np.abs(result.omega_hat[:, plane, j] - w) / w
        lock = result.lock[:, plane, j]
        sel = lock[start:]
        errs.append(float(np.median(e[start:][sel])) if np.any(sel) else None)
        bad = np.flatnonzero(lock & (e > SETTLE_TOLERANCE))
        first_lock = np.flatnonzero(lock)
        if first_lock.size == 0:
            settles.append(None)
            continue
        k = int(bad[-1]) + 1 if bad.size else int(first_lock[0])
        k = max(k, int(first_lock[0]))
        settles.append(float(result.t[k]) if k < len(result.t) else None)
    return errs, settles
