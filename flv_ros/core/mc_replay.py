r"""One campaign run, replayed by the scalar loop: its dispersion file and the sim's inputs.

A campaign writes, for each run a design failed, ``DIR/failed/run-NNNNNN.json``
(:func:`write_dispersion_files`): the campaign seed and run index, the run's window, its
noise seed, and its dispersion factors (:func:`flv_ros.core.montecarlo.draw`, and
:func:`flv_ros.core.mc_joint.draw_joint` for a joint-box campaign), as drawn, so the file
needs no generator to be read.  ``flv-ros sim --dispersion-file F [--seed N] --mode M``
then flies that run in :func:`flv_ros.core.closed_loop.simulate` (:func:`replay_inputs`):

* the plant on the run's dispersed vehicle (:class:`~flv_ros.core.batch.BatchVehicle`
  ``vehicle(0)``: the same numbers as the batch), the controller on the nominal one;
* the scenario over the run's window with its noise seed (``--seed`` overrides it),
  sensor noise and buffet level (:func:`flv_ros.core.montecarlo.run_scenario`);
* the Monte Carlo's estimator (:func:`flv_ros.core.batch.short_window_estimator` on the
  window's bands, :func:`flv_ros.core.montecarlo.window_bands`).

So the replay is the batch run to rounding (tests/test_campaign_joint.py), every design
(the ``oracle`` takes its truth from the plant's dispersed vehicle, as in the batch).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from flv_ros.core.batch import short_window_estimator
from flv_ros.core.config import load_yaml_mapping
from flv_ros.core.errors import InputError
from flv_ros.core.mc_joint import draw_joint
from flv_ros.core.montecarlo import (
    AERO_KEYS,
    Campaign,
    batch_vehicle,
    campaign_scenario,
    draw,
    run_scenario,
    window_bands,
)
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import Vehicle, default_vehicle_path, load_vehicle

FAILED_DIR = "failed"
MODAL_KEYS = ("omega", "zeta", "sigma", "f")
JOINT_FIELDS = ("servo", "delay_s", "x_ac", "buffet")


def dispersion_record(c: Campaign, r: int, rate_hz: float) -> dict:
    """The dispersion file's content of run ``r`` (module docstring)."""
    dr = draw(c.seed, r, c.dispersion)
    rec = {"campaign_seed": c.seed, "run": int(r), "noise_seed": dr["seed"],
           "window": {"start_s": c.flight_time_start_s, "duration_s": c.duration_s},
           "band_margin": c.band_margin,
           "draw": {**{k: [float(x) for x in dr[k]] for k in MODAL_KEYS},
                    "aero": {k: float(v) for k, v in dr["aero"].items()},
                    "noise": float(dr["noise"])}}
    if c.joint is not None:
        rec["joint"] = draw_joint(c.seed, r, c.joint, rate_hz)
    return rec


def write_dispersion_files(out: Path, c: Campaign, runs: Sequence[int], rate_hz: float
                           ) -> list[str]:
    """One dispersion file per run of ``runs`` under ``out/failed``; their names."""
    d = Path(out) / FAILED_DIR
    d.mkdir(parents=True, exist_ok=True)
    names = []
    for r in sorted(set(int(x) for x in runs)):
        p = d / f"run-{r:06d}.json"
        p.write_text(json.dumps(dispersion_record(c, r, rate_hz), indent=1) + "\n")
        names.append(str(p))
    return names


def load_dispersion_file(path: str) -> dict:
    """A dispersion file, validated: every key present and numeric (InputError naming the
    file and the key)."""
    data, source = load_yaml_mapping(path)

    def need(m: dict, key: str, where: str, n: int | None = None):
        if not isinstance(m, dict) or key not in m:
            raise InputError("missing key", source=source, key=f"{where}{key}")
        v = m[key]
        vals = v if n is not None else [v]
        if (n is not None and (not isinstance(v, list) or len(v) != n)) or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
                for x in vals):
            raise InputError(f"must be {'a list of ' + str(n) + ' numbers' if n else 'a number'}",
                             source=source, key=f"{where}{key}")
        return v

    need(data, "noise_seed", "")
    for k in ("start_s", "duration_s"):
        need(data.get("window"), k, "window.")
    need(data, "band_margin", "")
    dr = data.get("draw")
    for k in MODAL_KEYS:
        need(dr, k, "draw.", 3)
    need(dr, "noise", "draw.")
    for k in AERO_KEYS:
        need(dr.get("aero"), k, "draw.aero.")
    if "joint" in data:
        for k in JOINT_FIELDS:
            need(data["joint"], k, "joint.")
    return data


def replay_inputs(rec: dict, vehicle_path: str | None, scenario_path: str | None,
                  seed: int | None = None) -> tuple[Vehicle, Vehicle, Scenario, list]:
    """(controller's vehicle, plant's vehicle, scenario, estimators) of a replay."""
    vehicle = load_vehicle(vehicle_path)
    raw, _ = load_yaml_mapping(vehicle_path or default_vehicle_path())
    w = rec["window"]
    c = Campaign(duration_s=float(w["duration_s"]), flight_time_start_s=float(w["start_s"]),
                 band_margin=float(rec["band_margin"]))
    dr = {**{k: np.asarray(rec["draw"][k], dtype=float) for k in MODAL_KEYS},
          "aero": rec["draw"]["aero"], "noise": rec["draw"]["noise"],
          "seed": int(rec["noise_seed"] if seed is None else seed)}
    joint = rec.get("joint")
    plant = batch_vehicle(vehicle, [dr], raw=raw,
                          joint=None if joint is None else [joint]).vehicle(0)
    sc = run_scenario(campaign_scenario(c, vehicle, scenario_path), dr, joint)
    bands = window_bands(vehicle, c.flight_time_start_s,
                         c.flight_time_start_s + c.duration_s, c.band_margin)
    est = [short_window_estimator(b, sc.rate_hz, c.duration_s) for b in bands]
    return vehicle, plant, sc, est
