"""``flv-ros sim``: the offline closed loop; writes summary.json, timeseries.npz, PNGs.

Everything is validated before anything is written; files are written to temporary
names and renamed, so an error never leaves a half-written output.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.core.closed_loop import SimResult, simulate
from flv_ros.core.controller import VIBRATION_MODES
from flv_ros.core.errors import InputError
from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import Vehicle, load_vehicle
from flv_ros.tools.summary import summarize


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--scenario", help="scenario YAML (default: the packaged scenario)")
    parser.add_argument("--mode", "--vibration-control", dest="mode", default="none",
                        help="vibration control: none, notch, oracle, classical, robust, "
                        "adaptive-notch, proposed (those that exist)")
    parser.add_argument("--duration", type=float, help="run length in s (default: scenario's)")
    parser.add_argument("--dispersion-file", help="replay one campaign run: its dispersion "
                        "file (DIR/failed/run-N.json of flv-ros montecarlo); the window, "
                        "noise and plant are the run's")
    parser.add_argument("--seed", type=int, help="noise seed (default: the scenario's, or the "
                        "dispersion file's)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress output")


def load_inputs(vehicle_path: str | None, scenario_path: str | None) -> tuple[Vehicle, Scenario]:
    vehicle = load_vehicle(vehicle_path)
    scenario = load_scenario(scenario_path, vehicle=vehicle)
    return vehicle, scenario


def check_out_dir(out: str) -> Path:
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise InputError("exists and is not a folder", source="--out", key=out)
    parent = path if path.exists() else path.parent
    while not parent.exists():
        parent = parent.parent
    if not os.access(parent, os.W_OK):
        raise InputError("folder is not writable", source="--out", key=out)
    return path


def write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n", encoding="utf-8")
    tmp.replace(path)


def save_timeseries(result: SimResult, path: Path) -> None:
    arrays = {
        k: v for k, v in vars(result).items() if isinstance(v, np.ndarray)
    }
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, mode=np.array(result.mode), **arrays)
    tmp.replace(path)


def progress_printer(label: str):
    if not sys.stderr.isatty():
        return None

    def show(fraction: float) -> None:
        bar = "#" * int(fraction * 30)
        print(f"\r{label} [{bar:<30}] {fraction * 100:5.1f}%", end="", file=sys.stderr, flush=True)

    return show


def run(args: argparse.Namespace) -> int:
    if args.mode not in VIBRATION_MODES:
        raise InputError(
            f"unknown or not yet available mode {args.mode!r}; available: "
            f"{', '.join(VIBRATION_MODES)}", source="--mode")
    if args.duration is not None and not args.duration > 0:
        raise InputError(f"must be > 0, got {args.duration}", source="--duration")
    if args.seed is not None and args.seed < 0:
        raise InputError(f"must be >= 0, got {args.seed}", source="--seed")
    replay: dict = {}
    if args.dispersion_file:
        from flv_ros.core.mc_replay import load_dispersion_file, replay_inputs

        rec = load_dispersion_file(args.dispersion_file)
        vehicle, plant, scenario, est = replay_inputs(rec, args.vehicle, args.scenario,
                                                      args.seed)
        replay = {"plant_vehicle": plant, "estimators": est}
    else:
        vehicle, scenario = load_inputs(args.vehicle, args.scenario)
        if args.seed is not None:
            scenario = scenario.with_overrides(seed=args.seed)
    if args.duration is not None:
        scenario = scenario.with_overrides(duration_s=float(args.duration))
        from flv_ros.core.scenario import check_window

        check_window(scenario, vehicle)
    out = check_out_dir(args.out)
    show = None if args.quiet else progress_printer(f"sim {args.mode}")
    result = simulate(vehicle, scenario, mode=args.mode, progress=show, **replay)
    if show is not None:
        print(file=sys.stderr)
    summary = summarize(result, scenario)
    out.mkdir(parents=True, exist_ok=True)
    save_timeseries(result, out / "timeseries.npz")
    if not args.no_plots:
        from flv_ros.tools.plots import plot_run

        plot_run(result, out)
    write_json(out / "summary.json", summary)
    if not args.quiet:
        q = ", ".join(f"{x:.2e}" for x in summary["bending_rms_q_T"])
        d = ", ".join(f"{x:.2e}" for x in summary["bending_rms_delta"])
        print(f"mode {summary['mode']}: stable={summary['stable']} bending RMS q_T [{q}] rad/s, "
              f"delta [{d}] rad; peak delta {summary['peak_delta_rad']:.4f} rad -> {out}")
    return 0
