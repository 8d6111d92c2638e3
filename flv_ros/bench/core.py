"""Core speed: the offline closed loop's real-time factor, and plant stepping vs lsim.

Both figures are ratios measured in this run: simulated seconds per wall second of
``simulate()`` on the default scenario (mode none; target >= 100), and the plant's
per-tick stepping against ``scipy.signal.lsim`` computing the same frozen-time response
over the same samples (target >= 1).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy import signal

from flv_ros.core.closed_loop import simulate
from flv_ros.core.plant import NX, Plant, plane_matrices
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="bench core")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    vehicle = load_vehicle()
    scenario = load_scenario(vehicle=vehicle)

    wall = best_of(lambda: simulate(vehicle, scenario, mode="none"), args.repeat)
    rtf = scenario.duration_s / wall
    print(f"offline closed loop (none, {scenario.duration_s:g} s at {scenario.rate_hz:g} Hz): "
          f"{wall:.3f} s wall, real-time factor {rtf:.1f}x (target >= 100x)")

    frozen = scenario.with_overrides(frozen_time=True, modal_excitation=np.zeros(3),
                                     turbulence_rad=0.0, gusts=())
    n = 10000
    cmd = 0.003 * np.random.default_rng(0).standard_normal((n, 2))

    def plant_run():
        plant = Plant(vehicle, frozen, substeps=1, limits=False)
        for k in range(n):
            plant.step(cmd[k])

    A, b_u, _ = plane_matrices(vehicle.at(frozen.flight_time_start_s).pitch, vehicle.servo)
    big_a = np.kron(np.eye(2), A)
    big_b = np.kron(np.eye(2), b_u[:, None])
    lti = signal.StateSpace(big_a, big_b, np.eye(2 * NX), np.zeros((2 * NX, 2)))
    t = np.arange(n) / scenario.rate_hz

    def lsim_run():
        signal.lsim(lti, cmd, t, interp=False)

    t_plant = best_of(plant_run, args.repeat)
    t_lsim = best_of(lsim_run, args.repeat)
    print(f"plant stepping, {n} ticks, 22 states: plant {t_plant * 1e6 / n:.1f} us/tick, "
          f"lsim {t_lsim * 1e6 / n:.1f} us/sample -> ratio lsim/plant {t_lsim / t_plant:.2f} "
          f"(target >= 1)")
    return 0
