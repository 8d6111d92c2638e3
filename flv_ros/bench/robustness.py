"""Robustness speed: ``flv-ros robustness`` for one design at the nine flight-time points.

Printed: the wall time of the full search (corners, coordinate sweep and Powell, with the
μ bound; target <= 5 min) and of ``--quick`` (corners only; target <= 30 s) for
``--design`` (default proposed), and the ratio of the batched corner evaluation
(:meth:`LoopEvaluator.damping`, stacked eigenvalues) to the loop-by-loop evaluation with
:func:`flv_ros.core.analysis.modal_damping` on the same 512 corners at t = 72 s,
measured in this run.  On a shared machine the wall times vary with the load; the CPU
time of the process and the ratio less so.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from flv_ros.core.analysis import modal_damping
from flv_ros.core.freq_bound import load_bound
from flv_ros.core.linear_loop import FrozenLoop, plant_ss
from flv_ros.core.robustness import UncertaintyBox, robustness
from flv_ros.core.robustness.box import corners
from flv_ros.core.robustness.evaluate import LoopEvaluator
from flv_ros.core.vehicle import load_vehicle


def _one_by_one(ev: LoopEvaluator, U: np.ndarray) -> np.ndarray:
    """modal_damping of each perturbed frozen loop in turn (the unbatched baseline)."""
    fl = ev.nominal
    out = []
    for u in U:
        pm, ps, w_hat = ev.box.perturb(fl.model, fl.servo, u)
        loop = FrozenLoop(t=fl.t, mode=fl.mode, model=pm, servo=ps, gains=fl.gains, dt=fl.dt,
                          plant=plant_ss(pm, ps, fl.dt), rigid_plant=fl.rigid_plant,
                          ctrl=ev.controller(w_hat), omega_c=fl.omega_c)
        out.append(modal_damping(loop))
    return np.array(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench robustness")
    ap.add_argument("--design", default="proposed")
    ap.add_argument("--no-full", action="store_true", help="skip the full search")
    args = ap.parse_args(argv)
    vehicle = load_vehicle()
    ev = LoopEvaluator(vehicle, 72.0, args.design,
                       UncertaintyBox(eps_bound=load_bound().at(72.0)))
    U = corners(ev.active)
    t0 = time.perf_counter()
    ev.damping(U)
    t_batch = time.perf_counter() - t0
    t0 = time.perf_counter()
    _one_by_one(ev, U)
    t_loop = time.perf_counter() - t0
    print(f"{U.shape[0]} corners at t = 72 s ({args.design}): batched {t_batch:.3f} s, "
          f"loop by loop {t_loop:.3f} s -> ratio {t_loop / t_batch:.2f}")
    runs = [("--quick (corners only)", True, 30.0)]
    if not args.no_full:
        runs.append(("full (corners + sweep + Powell)", False, 300.0))
    for name, quick, target in runs:
        t0, c0 = time.perf_counter(), time.process_time()
        recs = robustness(vehicle, designs=[args.design], quick=quick)
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        loops = sum(r["worst"]["evaluations"]["loops"] for r in recs)
        print(f"flv-ros robustness --design {args.design} {name}: {len(recs)} points, "
              f"{loops} loops, {wall:.1f} s wall, {cpu:.1f} s CPU (target <= {target:g} s; "
              "on a shared machine the CPU time is the figure to compare)")
    return 0
