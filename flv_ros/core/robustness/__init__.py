r"""Worst case of the frozen loops over the joint uncertainty box, and a μ upper bound.

* :mod:`~flv_ros.core.robustness.box` -- the box (issue 14) and the perturbed plant;
* :mod:`~flv_ros.core.robustness.evaluate` -- batched damping and rigid-loop margins;
* :mod:`~flv_ros.core.robustness.search` -- corners, then a bounded local optimiser;
* :mod:`~flv_ros.core.robustness.mu` -- the first-order LFT and the D-scaled bound;
* :func:`robustness` -- one record per design and flight-time point, with the two
  compared: ``agree`` is False where the search finds an unstable loop and mu < 1 (the
  first-order LFT misses it) or where mu >= 1 and the search finds none (conservatism
  of the bound, or a miss of the search).
"""

from __future__ import annotations

from collections.abc import Sequence

from flv_ros.core.freq_bound import FrequencyErrorBound, load_bound
from flv_ros.core.linear_loop import LINEAR_MODES
from flv_ros.core.robustness.box import PARAMS, UncertaintyBox
from flv_ros.core.robustness.evaluate import LoopEvaluator
from flv_ros.core.robustness.mu import loop_mu
from flv_ros.core.robustness.search import nominal_point, worst_case
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import Vehicle

__all__ = ["PARAMS", "UncertaintyBox", "LoopEvaluator", "robustness", "compare"]


def compare(worst: dict, mu: dict) -> tuple[bool, str]:
    """(agree, reason) of the search and the μ bound (module docstring)."""
    unstable = worst["spectral_radius"]["value"] >= 1.0 or \
        worst["modal_damping_min"]["value"] < 0.0
    peak = mu.get("mu_peak")
    if peak is None:
        return unstable, ("nominal unstable; search finds unstable loops" if unstable else
                          "nominal unstable but the search found no unstable loop")
    if unstable and peak < 1.0:
        return False, "search finds an unstable loop, mu < 1: the first-order LFT misses it"
    if not unstable and peak >= 1.0:
        return False, (f"mu = {peak:.3g} >= 1 but no unstable loop found: conservatism of the "
                       "first-order complex-mu bound (or a miss of the search)")
    return True, "both robustly stable" if not unstable else "both not robustly stable"


def robustness(vehicle: Vehicle, *, designs: Sequence[str] | None = None,
               times: Sequence[float] | None = None, plane: str = "pitch",
               rate_hz: float = DEFAULT_RATE_HZ, quick: bool = False,
               bound: FrequencyErrorBound | None = None, with_mu: bool = True) -> list[dict]:
    """One record per design and flight-time point (``flv-ros robustness --json``).

    ``designs``: default every design of :data:`flv_ros.core.linear_loop.LINEAR_MODES`;
    ``bound``: the table L_j(t) of the controller's frequency error (default the
    packaged measured table)."""
    table = load_bound() if bound is None else bound
    out = []
    for t in (vehicle.times if times is None else times):
        L = tuple(float(x) for x in table.at(float(t)))
        box = UncertaintyBox(eps_bound=L)
        for design in (LINEAR_MODES if designs is None else designs):
            ev = LoopEvaluator(vehicle, float(t), design, box, plane=plane, rate_hz=rate_hz)
            u0 = nominal_point(ev)
            zeta0, rho0 = ev.damping(u0)
            m0 = ev.margins(u0)
            worst = worst_case(ev, quick=quick)
            rec = {
                "t": float(t), "design": design, "plane": plane, "quick": bool(quick),
                "box": {"omega_rel": box.omega_rel, "zeta_scale": [0.5, 2.0],
                        "sigma_rel": box.sigma_rel, "kf_rel": box.kf_rel,
                        "malpha_rel": box.malpha_rel, "zalpha_rel": box.zalpha_rel,
                        "servo_omega_rel": box.servo_rel,
                        "extra_delay_s": [0.0, box.delay_max_s],
                        "eps_bound": list(L) if ev.uses_estimates else [0.0, 0.0, 0.0]},
                "active": [p for p, a in zip(PARAMS, ev.active, strict=True) if a],
                "nominal": {"modal_damping": zeta0[0].tolist(),
                            "spectral_radius": float(rho0[0]),
                            "gain_margin_db": m0.gain_margin_db,
                            "phase_margin_deg": m0.phase_margin_deg,
                            "delay_margin_s": m0.delay_margin_s},
                "worst": worst,
            }
            if with_mu:
                mu = loop_mu(ev, n_theta=150 if quick else 500, with_dg=not quick)
                agree, reason = compare(worst, mu)
                rec.update({"mu": mu, "agree": agree, "agreement": reason})
            out.append(rec)
    return out
