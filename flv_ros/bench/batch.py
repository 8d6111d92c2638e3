"""Benchmark: the batched closed loop against its implementation before issue 16.

``scripts/bench batch [-- --runs R --duration S --repeat K --baseline REV]`` times
:func:`flv_ros.core.batch.simulate_batch` (R dispersed runs, all four control modes, S s)
in this checkout and in the checkout of ``--baseline`` (default :data:`BASELINE_REV`, the
last commit of the single-module ``core/batch.py``), extracted with ``git archive`` into a
temporary directory.  Each timing runs in its own process (imports excluded), the two
implementations alternate ``--repeat`` times and the best of each is kept, so the printed
throughput ratio is measured on the same machine and load.  The two results are also
compared bit for bit.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

BASELINE_REV = "286460a"
"""The commit before the batch loop became the composition of kernels (issue 16)."""

_RUN = r"""
import hashlib, sys, time
import numpy as np
from flv_ros.core.batch import simulate_batch
from flv_ros.core.config import load_yaml_mapping
from flv_ros.core.estimator import bands_from_table
from flv_ros.core.montecarlo import Dispersion, batch_vehicle, draw, run_scenario
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import default_vehicle_path, load_vehicle
runs, duration = int(sys.argv[1]), float(sys.argv[2])
v = load_vehicle()
sc = load_scenario(vehicle=v)
raw, _ = load_yaml_mapping(default_vehicle_path())
bands = [bands_from_table(v.times, v.modal_omega(p)) for p in ("pitch", "yaw")]
drs = [draw(11, r, Dispersion()) for r in range(runs)]
bv = batch_vehicle(v, drs, raw=raw)
scs = [run_scenario(sc, d) for d in drs]
t0 = time.perf_counter()
br = simulate_batch(bv, v, scs, bands=bands, duration=duration)
wall = time.perf_counter() - t0
h = hashlib.sha256()
for a in (br.rate_truth, br.delta, br.stable, br.servo_clamps):
    h.update(np.ascontiguousarray(a).tobytes())
print(wall, h.hexdigest())
"""


def _time(root: Path, runs: int, duration: float) -> tuple[float, str]:
    """(wall s, digest of the results) of one batch run with the package under ``root``."""
    out = subprocess.run([sys.executable, "-c", _RUN, str(runs), str(duration)], cwd=root,
                         env={**os.environ, "PYTHONPATH": str(root)},
                         capture_output=True, text=True, check=True)
    wall, digest = out.stdout.split()
    return float(wall), digest


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench batch")
    ap.add_argument("--runs", type=int, default=16)
    ap.add_argument("--duration", type=float, default=4.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline", default=BASELINE_REV)
    a = ap.parse_args(argv)
    here = Path(__file__).resolve().parents[2]
    with tempfile.TemporaryDirectory(prefix="flv_bench_batch_") as tmp:
        old = Path(tmp)
        archive = subprocess.run(["git", "-C", str(here), "archive", a.baseline, "flv_ros"],
                                 capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
        best = {"old": float("inf"), "new": float("inf")}
        digests = {}
        for _ in range(a.repeat):
            for name, root in (("old", old), ("new", here)):
                wall, digest = _time(root, a.runs, a.duration)
                best[name] = min(best[name], wall)
                digests[name] = digest
    sim = a.runs * 4 * a.duration
    print(f"batch loop: {a.runs} runs x 4 modes x {a.duration:g} s, best of {a.repeat}")
    for name in ("old", "new"):
        label = f"baseline {a.baseline}" if name == "old" else "this checkout"
        print(f"  {label:18} {best[name]:.2f} s wall, {sim / best[name]:.1f} simulated "
              f"run-mode-s per s")
    ratio = best["old"] / best["new"]
    print(f"  throughput new/old {ratio:.3f} (target >= 0.90); results bit-identical: "
          f"{digests['old'] == digests['new']}")
    return 0
