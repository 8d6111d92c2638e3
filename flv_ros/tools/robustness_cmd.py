"""``flv-ros robustness``: worst case over the joint uncertainty box, and a μ bound.

Per design and flight-time point: the worst closed-loop modal damping, rigid-loop gain,
phase and delay margins over the box of :mod:`flv_ros.core.robustness.box`, with the
parameters at which each occurs, and the D-scaled μ upper bound of the loop's
first-order LFT (:mod:`flv_ros.core.robustness.mu`); ``agree`` marks where the two
disagree.  ``--quick``: corners only, no local optimiser.  docs/robustness.md.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import warnings

from flv_ros.core.errors import InputError
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.linear_loop import LINEAR_MODES
from flv_ros.core.robustness import robustness
from flv_ros.core.robustness.box import UncertaintyBox
from flv_ros.core.scenario import DEFAULT_RATE_HZ
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.analyze_cmd import check_plane_and_rate, json_clean


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--design", action="append",
                        help=f"design, repeatable (default all: {', '.join(LINEAR_MODES)})")
    parser.add_argument("--quick", action="store_true", help="corners only (no local search)")
    parser.add_argument("--json", action="store_true", help="print a JSON list of records")
    parser.add_argument("--plane", default="pitch", help="pitch or yaw (default pitch)")
    parser.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ,
                        help=f"loop rate, Hz (default {DEFAULT_RATE_HZ:g})")
    parser.add_argument("--time", type=float, action="append",
                        help="flight time, s, repeatable (default: the vehicle's table points)")
    parser.add_argument("--bound-file",
                        help="table L(t) of the controller's frequency error (default: the "
                             "packaged freq_error_bound.yaml)")
    parser.add_argument("--no-mu", action="store_true", help="skip the μ upper bound")


def run(args: argparse.Namespace) -> int:
    check_plane_and_rate(args)
    designs = args.design or list(LINEAR_MODES)
    for d in designs:
        if d not in LINEAR_MODES:
            raise InputError(f"must be one of {', '.join(LINEAR_MODES)}, got {d!r}",
                             source="--design")
    vehicle = load_vehicle(args.vehicle)
    times = args.time
    for t in times or []:
        if not (math.isfinite(t) and vehicle.t_start <= t <= vehicle.t_end):
            raise InputError(f"must be inside the vehicle table [{vehicle.t_start:g}, "
                             f"{vehicle.t_end:g}] s, got {t}", source="--time")
    bound = load_bound(args.bound_file)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        records = robustness(vehicle, designs=designs, times=times, plane=args.plane,
                             rate_hz=args.rate, quick=args.quick, bound=bound,
                             with_mu=not args.no_mu)
    records = [json_clean(r) for r in records]
    if args.json:
        json.dump(records, sys.stdout, indent=1)
        print()
        return 0
    print(f"{'t[s]':>6} {'design':15} {'zeta_min':>9} {'@mode':>5} {'rho_max':>9} "
          f"{'GM[dB]':>7} {'PM[deg]':>8} {'DM[ms]':>7} {'mu':>8} agree")
    for r in records:
        w = r["worst"]
        z = [w[f"modal_damping_{j}"]["value"] for j in (1, 2, 3)]
        jm = 1 + min(range(3), key=lambda j: z[j])
        mu = r.get("mu", {}).get("mu_peak")
        dm = w["delay_margin_s"]["value"]
        dm_txt = f"{1e3 * dm:7.1f}" if isinstance(dm, float) else f"{dm!s:>7}"
        print(f"{r['t']:6.1f} {r['design']:15} {min(z):9.5f} {jm:5d} "
              f"{w['spectral_radius']['value']:9.6f} {w['gain_margin_db']['value']:7.2f} "
              f"{w['phase_margin_deg']['value']:8.2f} {dm_txt} "
              f"{mu if mu is None else format(mu, '8.3g')!s:>8} "
              f"{r.get('agree', '-')!s}")
    print(f"Worst case over the box (docs/robustness.md): {UncertaintyBox().describe()}, "
          "eps = +-L_j(t) for designs that use frequency estimates; " +
          ("corners only." if args.quick else "corners, then a bounded local optimiser.") +
          " mu: D-scaled upper bound of the first-order LFT (complex, frequency-gridded).")
    return 0
