"""A campaign definition: a YAML file (``--campaign FILE``) and the command-line shorthands.

The file (every key optional; paths relative to the file)::

    designs: [notch, adaptive-notch, proposed]   # control modes; none is always flown
    runs: 1000
    seed: 1
    window: {start_s: 60, duration_s: 30}        # or: window: whole (the vehicle's table)
    dispersion: {omega: 0.30, zeta_log2: 1.0, sigma: 0.20, f: 0.20, aero: 0.20,
                 noise_log2: 1.0}                # half-ranges (flv_ros.core.montecarlo)
    dispersions: joint-box                       # add the joint box (flv_ros.core.mc_joint)
    vehicle: vehicle.yaml
    scenario: scenario.yaml
    task_size: 125                               # runs per task (default min(250, runs/8))
    band_margin: 0.30
    target_failure: 0.001                        # bound for the runs-needed column

A command-line flag given explicitly overrides the file's key.  Every error names the
file and the key (or the flag), and is raised before anything is written.
"""

from __future__ import annotations

import argparse
import hashlib
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from flv_ros.core.batch import MODES
from flv_ros.core.config import Reader, load_yaml_mapping
from flv_ros.core.errors import InputError
from flv_ros.core.mc_joint import JointBox
from flv_ros.core.montecarlo import Campaign, Dispersion, campaign_scenario
from flv_ros.core.scenario import check_window
from flv_ros.core.vehicle import load_vehicle

TOP_KEYS = ("designs", "runs", "seed", "window", "dispersion", "dispersions", "vehicle",
            "scenario", "task_size", "band_margin", "target_failure")
DISPERSION_SETS = ("monte-carlo", "joint-box")  # values of `dispersions` (default the first)
TASK_SIZE_MAX = 250  # runs per task by default: at most, and n_runs / 8 when smaller


def default_task_size(n_runs: int) -> int:
    """Runs per task when not given: ``min(250, ceil(n_runs / 8))``, so a campaign has at
    least 8 tasks (progress, load balance, little work lost with a worker) and a task is
    wide enough for the batch loop's per-tick overhead (the benchmark)."""
    return min(TASK_SIZE_MAX, max(1, -(-n_runs // 8)))


@dataclass(frozen=True)
class CampaignSpec:
    """What a campaign runs: the core ``Campaign`` and its vehicle and scenario files."""

    campaign: Campaign
    vehicle_path: str | None = None
    scenario_path: str | None = None

    def identity(self) -> dict:
        """What makes two campaigns the same (a store resumes only its own campaign)."""
        c = asdict(self.campaign)
        c["modes"] = list(c["modes"])
        del c["target_failure"]  # a reporting setting: a resume may change it
        if c["joint"] is None:  # stores written before the joint box existed resume
            del c["joint"]
        return {"campaign": c, "vehicle_sha256": _sha(self.vehicle_path),
                "scenario_sha256": _sha(self.scenario_path)}

    def file_bytes(self) -> tuple[bytes | None, bytes | None]:
        """The vehicle and scenario files' contents, shipped to the workers (remote hosts
        need not share the client's file system)."""
        return tuple(None if p is None else Path(p).read_bytes()
                     for p in (self.vehicle_path, self.scenario_path))


def _sha(path: str | None) -> str | None:
    return None if path is None else hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _unknown(r: Reader, allowed: tuple[str, ...]) -> None:
    for k in r.data:
        if k not in allowed:
            raise r.error(str(k), f"unknown key; known: {', '.join(allowed)}")


def _modes(names: list, where: str, key: str | None = None) -> tuple[str, ...]:
    for m in names:
        if m not in MODES:
            raise InputError(f"unknown design {m!r}; available: {', '.join(MODES)}",
                             source=where, key=key)
    return tuple(m for m in MODES if m in names or m == "none")


def read_file(path: str) -> dict:
    """The campaign file's settings as keyword overrides (validated, paths resolved)."""
    data, source = load_yaml_mapping(path)
    r = Reader(data, source=source)
    _unknown(r, TOP_KEYS)
    base = Path(path).resolve().parent
    out: dict = {}
    if r.has("designs"):
        names = r.raw("designs")
        if not isinstance(names, list) or not all(isinstance(m, str) for m in names):
            raise r.error("designs", "must be a list of control-mode names")
        out["modes"] = _modes(names, source, "designs")
    if r.has("runs"):
        out["n_runs"] = r.integer("runs", minimum=1)
    if r.has("seed"):
        out["seed"] = r.integer("seed", minimum=0)
    if r.has("task_size"):
        out["chunk"] = r.integer("task_size", minimum=1)
    if r.has("band_margin"):
        out["band_margin"] = r.number("band_margin", minimum=0.0, maximum=1.0)
    if r.has("target_failure"):
        out["target_failure"] = r.number("target_failure", positive=True, maximum=0.999999)
    if r.has("window"):
        if r.raw("window") == "whole":
            out["window"] = "whole"
        else:
            w = r.child("window")
            _unknown(w, ("start_s", "duration_s"))
            if w.has("start_s"):
                out["flight_time_start_s"] = w.number("start_s", minimum=0.0)
            if w.has("duration_s"):
                out["duration_s"] = w.number("duration_s", positive=True)
    if r.has("dispersion"):
        d = r.child("dispersion")
        names = tuple(Dispersion.__dataclass_fields__)
        _unknown(d, names)
        out["dispersion"] = Dispersion(**{k: d.number(k, getattr(Dispersion(), k), minimum=0.0)
                                          for k in names})
        for k in ("omega", "sigma", "f", "aero"):
            if getattr(out["dispersion"], k) >= 1.0:
                raise d.error(k, "must be < 1 (a factor 1 +- x must stay positive)")
    if r.has("dispersions"):
        v = r.raw("dispersions")
        if v not in DISPERSION_SETS:
            raise r.error("dispersions", f"must be one of {', '.join(DISPERSION_SETS)}")
        if v == "joint-box":
            out["joint"] = JointBox()
    for k in ("vehicle", "scenario"):
        if r.has(k):
            p = (base / r.string(k)).resolve()
            if not p.is_file():
                raise r.error(k, f"file not found: {p}")
            out[k] = str(p)
    return out


def from_args(args: argparse.Namespace) -> CampaignSpec:
    """The campaign of a command line: the file's keys, then the flags given."""
    kw = read_file(args.campaign) if args.campaign else {}
    flags = {"n_runs": args.runs, "seed": args.seed, "duration_s": args.duration,
             "flight_time_start_s": args.start, "chunk": args.chunk,
             "target_failure": args.target_failure}
    for name, flag in (("n_runs", "-n"), ("chunk", "--chunk"), ("seed", "--seed")):
        v = flags[name]
        if v is not None and v < (0 if name == "seed" else 1):
            raise InputError(f"must be >= {0 if name == 'seed' else 1}, got {v}", source=flag)
    if args.target_failure is not None and not 0.0 < args.target_failure < 1.0:
        raise InputError(f"must lie in (0, 1), got {args.target_failure}",
                         source="--target-failure")
    if args.modes is not None:
        out = _modes([m.strip() for m in args.modes.split(",") if m.strip()], "--modes")
        kw["modes"] = out
    kw.update({k: v for k, v in flags.items() if v is not None})
    for k in ("vehicle", "scenario"):
        if getattr(args, k) is not None:
            kw[k] = getattr(args, k)
    vehicle_path, scenario_path = kw.pop("vehicle", None), kw.pop("scenario", None)
    whole = kw.pop("window", None) == "whole" and args.start is None and args.duration is None
    vehicle = load_vehicle(vehicle_path)
    if whole:
        kw["flight_time_start_s"] = vehicle.t_start
        kw["duration_s"] = vehicle.t_end - vehicle.t_start
    c = replace(Campaign(), **kw)
    if "chunk" not in kw:
        c = replace(c, chunk=default_task_size(c.n_runs))
    sc = campaign_scenario(c, vehicle, scenario_path)
    where = args.campaign or "--duration"
    if not c.duration_s > sc.settle_s:
        raise InputError(f"the run ({c.duration_s:g} s) must be longer than the settle time "
                         f"({sc.settle_s:g} s)", source=where,
                         key="window.duration_s" if args.campaign else None)
    try:
        check_window(sc, vehicle)
    except InputError as exc:
        if not args.campaign or args.start is not None or args.duration is not None:
            raise
        raise InputError(exc.message, source=args.campaign, key="window") from None
    if sc.faults or sc.sensor.latency_samples:
        raise InputError("faults and INS latency are not simulated in a campaign (batched "
                         "loop)", source=scenario_path or "scenario",
                         key="faults" if sc.faults else "sensor.latency_samples")
    return CampaignSpec(c, vehicle_path, scenario_path)
