"""``flv-ros analyze``: rigid-loop margins per flight-time point and mode, L1 small gain.

See :mod:`flv_ros.core.analysis` for the loops, the uncertainty and the definitions.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings

from flv_ros.core.analysis import FREQ_ERROR_BOUND, L1_GRID, analyze
from flv_ros.core.errors import InputError
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.linear_loop import LINEAR_MODES
from flv_ros.core.requirements import load_requirements
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import PLANES, load_vehicle


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--json", action="store_true", help="print a JSON list of records")
    parser.add_argument("--plane", default="pitch", help="pitch or yaw (default pitch)")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ,
                        help=f"loop rate, Hz (default {DEFAULT_RATE_HZ:g})")
    parser.add_argument(
        "--bound",
        help="bound L of the controller's relative frequency error at every point: one "
             "value or three (modes 1,2,3), comma-separated (default: the measured table "
             "L(t), see --bound-file)")
    parser.add_argument(
        "--bound-file",
        help="table L(t) per flight-time point, as written by 'flv-ros bound --write' "
             "(default: the packaged freq_error_bound.yaml, measured on the packaged vehicle)")
    parser.add_argument("--requirements",
                        help="requirements YAML (default: the packaged requirements_default.yaml)")
    parser.add_argument("--modes", help="comma-separated designs (default: all of "
                        + ", ".join(LINEAR_MODES) + ")")
    parser.add_argument("--no-l1", action="store_true", help="skip the L1 check of proposed")
    parser.add_argument("--grid", type=int, default=L1_GRID,
                        help=f"points per axis of the error box, odd >= 3 (default {L1_GRID})")


def json_clean(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, list):
        return [json_clean(v) for v in x]
    if isinstance(x, dict):
        return {k: json_clean(v) for k, v in x.items()}
    return x


def _num(x, width: int, prec: int, kind: str = "f") -> str:
    return f"{x:{width}.{prec}{kind}}" if isinstance(x, float) else f"{str(x):>{width}}"


def _parse_bound(text: str) -> list[float]:
    try:
        bound = [float(x) for x in text.split(",")]
    except ValueError:
        raise InputError(f"must be 1 or 3 numbers, got {text!r}", source="--bound") from None
    if len(bound) not in (1, 3) or not all(math.isfinite(b) and 0.0 <= b < 1.0
                                           for b in bound):
        raise InputError(f"must be 1 or 3 numbers in [0, 1), got {text!r}", source="--bound")
    return bound * 3 if len(bound) == 1 else bound


def check_plane_and_rate(args: argparse.Namespace) -> None:
    """InputError naming ``--plane`` or ``--rate`` (Hz, in [50, 5000]) when invalid."""
    if args.plane not in PLANES:
        raise InputError(f"must be one of {', '.join(PLANES)}, got {args.plane!r}",
                         source="--plane")
    if not (math.isfinite(args.rate) and 50.0 <= args.rate <= 5000.0):
        raise InputError(f"must be in [50, 5000] Hz, got {args.rate}", source="--rate")


def run(args: argparse.Namespace) -> int:
    check_plane_and_rate(args)
    if args.bound is not None and args.bound_file is not None:
        raise InputError("give --bound or --bound-file, not both", source="--bound")
    bound = _parse_bound(args.bound) if args.bound is not None else load_bound(args.bound_file)
    if args.grid < 3 or args.grid % 2 == 0:
        raise InputError(f"must be odd and >= 3, got {args.grid}", source="--grid")
    modes = LINEAR_MODES if args.modes is None else tuple(args.modes.split(","))
    bad = [m for m in modes if m not in LINEAR_MODES]
    if bad:
        raise InputError(f"unknown design {bad[0]!r}; available: {', '.join(LINEAR_MODES)}",
                         source="--modes")
    req = load_requirements(args.requirements)
    vehicle = load_vehicle(args.vehicle)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        records = analyze(vehicle, modes=modes, plane=args.plane, rate_hz=args.rate,
                          bound=bound, n_grid=args.grid, requirements=req,
                          with_l1=not args.no_l1)
    records = [{k: json_clean(v) for k, v in r.items()} for r in records]
    if args.json:
        json.dump(records, sys.stdout, indent=1)
        print()
        return 0
    print(f"{'t[s]':>6} {'mode':15} {'GMlo':>6} {'GMhi':>6} {'PM[deg]':>8} {'cost':>6} "
          f"{'DM[ms]':>7} {'wc':>6} {'rho_flex':>9} {'zeta_min':>8} {'flex 1/2/3':>22} "
          f"{'H2 qT':>8} {'H2 d':>8} {'H2 dd':>8} {'fails':>5}")
    for r in records:
        fm = "/".join(f"{m['type'][0]}{m['value']:.1f}" if m["value"] is not None else "-"
                      for m in r["flex_margin"])
        fails = [k for k, ok in r["meets"].items() if not ok]
        zmin = min((z for z in r["modal_damping"] if z is not None), default=float("nan"))
        print(f"{r['t']:6.1f} {r['mode']:15} {_num(r['gain_margin_low_db'], 6, 1)} "
              f"{_num(r['gain_margin_high_db'], 6, 1)} {r['phase_margin_deg']:8.2f} "
              f"{r['pm_cost_deg']:6.2f} {1e3 * r['delay_margin_s']:7.1f} "
              f"{r['crossover_rad_s']:6.3f} {r['flexible_spectral_radius']:9.6f} "
              f"{zmin:8.4f} {fm:>22} {_num(r['h2_q_T'], 8, 1, 'e')} "
              f"{_num(r['h2_delta'], 8, 1, 'e')} {_num(r['h2_delta_rate'], 8, 1, 'e')} "
              f"{','.join(fails) or '-'}")
    print(f"requirements: {req.source}; H2: RMS under the buffet (qbar-scaled), "
          "fails: requirements not met (flv_ros.core.requirements)")
    if not any("l1_norm" in r for r in records):
        return 0
    print(f"{'t[s]':>6} {'mode':15} {'GM[dB]':>7} {'PM[deg]':>8} {'cost':>6} {'DM[ms]':>7} "
          f"{'wc':>6} {'rho_flex':>9} {'L1':>6} {'margin':>7} {'grid':>6} {'rem':>6} "
          f"{'resolve':>7} {'G1st':>6} {'rho(N)':>6} {'L[%]':>13}")
    for r in (r for r in records if "l1_norm" in r):
        l1 = (f"{r['l1_norm']:6.3f} {r['l1_margin']:7.3f} {r['l1_grid_max']:6.3f} "
              f"{r['l1_interp_remainder']:6.3f} {r['l1_resolve_term']:7.3f} "
              f"{r['l1_first_order_norm']:6.2f} {r['l1_structured']:6.2f} "
              + "/".join(f"{100 * x:.1f}" for x in r["l1_bound"])
              if "l1_norm" in r else "")
        print(f"{r['t']:6.1f} {r['mode']:15} {r['gain_margin_db']:7.2f} "
              f"{r['phase_margin_deg']:8.2f} {r['pm_cost_deg']:6.2f} "
              f"{1e3 * r['delay_margin_s']:7.1f} {r['crossover_rad_s']:6.3f} "
              f"{r['flexible_spectral_radius']:9.6f} {l1}")
    print("L1 check (flv_ros.core.analysis, docs/robustness.md): loop H = (K(omega_hat) - "
          "K(omega)) S at the actuator input, frozen omega_hat_j = omega_j (1 + eps_j), "
          "|eps_j| <= L_j (the l1_bound of each record, " + (
              ", ".join(f"{100 * x:g} %" for x in bound) if isinstance(bound, list)
              else "the measured table L(t)") + "); L1 = sup over the "
          "box of ||H||_L1 (grid max + interpolation remainder + gain re-solve term), "
          "margin = 1 - L1. G1st, rho(N): the first-order check (dT/d eps, unscaled and "
          f"D-scaled), for L = {100 * FREQ_ERROR_BOUND:g} %.")
    return 0
