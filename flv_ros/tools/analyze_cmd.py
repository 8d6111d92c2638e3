"""``flv-ros analyze``: rigid-loop margins per flight-time point and mode, L1 small gain.

See :mod:`flv_ros.core.analysis` for the loops, the uncertainty and the definitions.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings

from flv_ros.core.analysis import FREQ_ERROR_BOUND, FREQ_ERROR_BOUND_CL, analyze
from flv_ros.core.errors import InputError
from flv_ros.core.linear_loop import LINEAR_MODES
from flv_ros.core.vehicle import PLANES, load_vehicle


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--json", action="store_true", help="print a JSON list of records")
    parser.add_argument("--plane", default="pitch", help="pitch or yaw (default pitch)")
    parser.add_argument("--rate", type=float, default=500.0, help="loop rate, Hz (default 500)")
    parser.add_argument("--bound", type=float, default=FREQ_ERROR_BOUND,
                        help="relative frequency-estimation error bound L (default 0.03)")


def _clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def run(args: argparse.Namespace) -> int:
    if args.plane not in PLANES:
        raise InputError(f"must be one of {', '.join(PLANES)}, got {args.plane!r}",
                         source="--plane")
    if not (math.isfinite(args.rate) and 50.0 <= args.rate <= 5000.0):
        raise InputError(f"must be in [50, 5000] Hz, got {args.rate}", source="--rate")
    if not (math.isfinite(args.bound) and 0.0 <= args.bound < 1.0):
        raise InputError(f"must be in [0, 1), got {args.bound}", source="--bound")
    vehicle = load_vehicle(args.vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        records = analyze(vehicle, modes=LINEAR_MODES, plane=args.plane, rate_hz=args.rate,
                          bound=args.bound)
    records = [{k: _clean(v) for k, v in r.items()} for r in records]
    if args.json:
        json.dump(records, sys.stdout, indent=1)
        print()
        return 0
    print(f"{'t[s]':>6} {'mode':15} {'GM[dB]':>7} {'PM[deg]':>8} {'cost':>6} {'DM[ms]':>7} "
          f"{'wc':>6} {'rho_flex':>9} {'L1':>8} {'L1 margin':>9} {'rho(N)':>7} {'eps*':>6} "
          f"{'margin':>7} {'m(L_cl)':>8}")
    for r in records:
        l1 = (f"{r['l1_norm']:8.2f} {r['l1_margin']:9.3f} {r['l1_structured']:7.2f} "
              f"{100 * r['l1_eps_star']:5.2f}% {r['l1_structured_margin']:7.3f} "
              f"{r['l1_structured_margin_cl']:8.3f}"
              if "l1_norm" in r else "")
        print(f"{r['t']:6.1f} {r['mode']:15} {r['gain_margin_db']:7.2f} "
              f"{r['phase_margin_deg']:8.2f} {r['pm_cost_deg']:6.2f} "
              f"{1e3 * r['delay_margin_s']:7.1f} {r['crossover_rad_s']:6.3f} "
              f"{r['flexible_spectral_radius']:9.6f} {l1}")
    print(f"L1 check: loop v -> z = dT/d(eps) q_T, |eps| <= L = {args.bound:g} "
          "(see flv_ros.core.analysis); rho(N): D-scaled per-mode norm, eps* = 1/rho(N), "
          "margin = 1 - rho(N) L; m(L_cl) = 1 - rho(diag(L_cl) N) with the measured "
          f"closed-loop bound L_cl = {', '.join(f'{100 * x:g} %' for x in FREQ_ERROR_BOUND_CL)}")
    return 0
