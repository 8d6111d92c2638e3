r"""One record per design and flight-time point: ``flv-ros analyze --json``.

Per record (design x flight time): the rigid margins (:mod:`.margins`: both-sided gain
margins, phase and delay margins, crossover), the flex-mode margins and the closed-loop
modal damping on the flexible loop, the buffet RMS responses (:mod:`.h2`, at the
requirements' dynamic-pressure-scaled intensity W_j(qbar), qbar = rho U0^2 / 2), the same
for the open-loop reference (``ref_h2_*``: bending not fed back, rigid loop on q_r), the
judgement ``meets`` against :mod:`flv_ros.core.requirements`, and for ``proposed`` the
L1 small-gain check (:mod:`.l1`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from flv_ros.core.analysis.h2 import buffet_response
from flv_ros.core.analysis.l1 import (
    FREQ_ERROR_BOUND,
    FREQ_ERROR_BOUND_20DB,
    L1_GRID,
    eigen_check_eps,
    exact_l1,
    l1_loop,
    structured_l1,
)
from flv_ros.core.analysis.l1_norm import l1_norm
from flv_ros.core.analysis.margins import flex_margins, margins, modal_damping, spectral_radius
from flv_ros.core.freq_bound import FrequencyErrorBound, load_bound
from flv_ros.core.linear_loop import LINEAR_MODES, FrozenLoop, frozen_loop
from flv_ros.core.requirements import Requirements, evaluate, load_requirements
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import Vehicle
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedDesign


def dynamic_pressure(vehicle: Vehicle, t: float) -> float:
    """qbar = rho U0^2 / 2 (Pa) of the vehicle table at flight time ``t``."""
    rho = float(np.interp(t, vehicle.times, vehicle.rigid["rho"]))
    u0 = float(np.interp(t, vehicle.times, vehicle.rigid["U0"]))
    return 0.5 * rho * u0 * u0


def requirement_fields(fl: FrozenLoop, req: Requirements, qbar: float) -> dict[str, Any]:
    """The margins, damping and buffet fields of one record (module docstring)."""
    m = margins(fl.loop(rigid=True))
    W = req.buffet_intensity(qbar)
    h2 = buffet_response(fl, W)
    ref = buffet_response(fl, W, open_loop_reference=True)
    return {
        "gain_margin_db": m.gain_margin_db,
        "gain_margin_low_db": m.gain_margin_low_db,
        "gain_margin_high_db": m.gain_margin_high_db,
        "phase_margin_deg": m.phase_margin_deg,
        "delay_margin_s": m.delay_margin_s,
        "crossover_rad_s": m.crossover_rad_s,
        "flexible_spectral_radius": spectral_radius(fl.closed().A),
        "modal_damping": modal_damping(fl).tolist(),
        "flex_margin": flex_margins(fl.loop(rigid=False), fl.model.omega),
        "qbar_pa": qbar,
        "h2_q_T": h2.q_T, "h2_delta": h2.delta, "h2_delta_rate": h2.delta_rate,
        "ref_h2_q_T": ref.q_T, "ref_h2_delta": ref.delta,
        "ref_h2_delta_rate": ref.delta_rate,
    }


def analyze(
    vehicle: Vehicle, *, times: Sequence[float] | None = None,
    modes: Sequence[str] = LINEAR_MODES, plane: str = "pitch", rate_hz: float = DEFAULT_RATE_HZ,
    bound: FrequencyErrorBound | Sequence[float] | float | None = None,
    design: ProposedDesign = DEFAULT_DESIGN, with_l1: bool = True, n_grid: int = L1_GRID,
    requirements: Requirements | None = None,
) -> list[dict]:
    """One record per flight-time point and mode (``flv-ros analyze --json``).

    ``bound``: L of the exact frozen-error L1 check, whose result is ``l1_norm`` /
    ``l1_margin`` (``l1_bound``: the L used at that point): a table L_j(t)
    (:class:`~flv_ros.core.freq_bound.FrequencyErrorBound`; default ``None``: the packaged
    measured table), or one L per mode (or one value for all) at every point.  The
    first-order check of the earlier analysis is kept as ``l1_first_order_*`` (at the
    estimator's 3 %) and ``l1_structured*``.  ``requirements``: the absolute
    requirements (default: the packaged file); every record carries the fields of
    :func:`requirement_fields` and ``meets``.
    """
    table = load_bound() if bound is None else bound
    req = load_requirements() if requirements is None else requirements
    records = []
    for t in vehicle.times if times is None else times:
        qbar = dynamic_pressure(vehicle, float(t))
        L = np.asarray(table.at(float(t)) if isinstance(table, FrequencyErrorBound)
                       else np.broadcast_to(np.asarray(table, dtype=float), (3,)), dtype=float)
        for mode in modes:
            fl = frozen_loop(vehicle, float(t), mode, plane=plane, rate_hz=rate_hz,
                             design=design)
            rec = {"t": float(t), "mode": mode, "plane": plane}
            rec.update(requirement_fields(fl, req, qbar))
            if mode == "proposed" and with_l1:
                ex = exact_l1(fl, L, design, n_grid=n_grid)
                fo_norm, sums, steps, tail = l1_norm(l1_loop(fl, design))
                rho, _ = structured_l1(sums)
                rho_l = float(max(abs(np.linalg.eigvals(L[:, None] * np.asarray(sums)))))
                rec.update({
                    # the defended formulation: exact frozen error, loop gain at the actuator
                    "l1_norm": ex.sup_bound, "l1_margin": ex.margin,
                    "l1_bound": L.tolist(),
                    "l1_grid_max": ex.grid_max, "l1_worst_eps": list(ex.worst_eps),
                    "l1_interp_remainder": ex.remainder,
                    "l1_resolve_term": ex.resolve_term,
                    "l1_tail_rel": ex.tail,
                    "l1_grid_spectral_radius": float(ex.spectral_radius.max()),
                    "l1_grid_points": int(ex.grid.size),
                    "l1_two_factor": list(ex.nominal_two_factor),
                    # the first-order formulation (v -> z = dT/d eps q_T, Delta = diag eps)
                    "l1_first_order_norm": fo_norm,
                    "l1_first_order_margin_3pct": 1.0 - fo_norm * FREQ_ERROR_BOUND,
                    "l1_entrywise": sums.tolist(), "l1_structured": rho,
                    "l1_structured_margin": 1.0 - rho * FREQ_ERROR_BOUND,
                    "l1_eps_star": 1.0 / rho,
                    "l1_structured_margin_20db": 1.0 - rho * FREQ_ERROR_BOUND_20DB,
                    "l1_structured_margin_cl": 1.0 - rho_l,
                    "l1_steps": steps, "l1_tail_bound": tail,
                    "eps_check_spectral_radius": max(
                        eigen_check_eps(vehicle, float(t), e, plane=plane, rate_hz=rate_hz,
                                        design=design)
                        for e in (-FREQ_ERROR_BOUND, FREQ_ERROR_BOUND)),
                })
            rec["meets"] = evaluate(req, rec, vehicle.servo.max_rate_rad_s)
            records.append(rec)
    none = {r["t"]: r["phase_margin_deg"] for r in records if r["mode"] == "none"}
    for r in records:
        if r["t"] in none:
            r["pm_cost_deg"] = none[r["t"]] - r["phase_margin_deg"]
    return records

