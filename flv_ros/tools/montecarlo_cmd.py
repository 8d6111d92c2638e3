"""``flv-ros montecarlo [--campaign FILE] [-n N] [--workers W | --scheduler ADDR] --out DIR``.

A dispersed-vehicle campaign on Dask (:mod:`flv_ros.campaign`; the numerics are
:mod:`flv_ros.core.montecarlo`): every run flies every design (control mode), paired.
The campaign is the file's keys (:mod:`flv_ros.campaign.spec`) overridden by the flags
given.  Each finished task goes to the store under ``DIR`` as it arrives;
``--resume`` continues an interrupted campaign with the missing tasks only.  From the
store: ``DIR/montecarlo.json`` (stable fractions, failure intervals, suppression
distributions per design, failed tasks with their seeds) and ``DIR/montecarlo.md``.
Progress on stderr (a bar on a terminal, a line every 10 s otherwise).  Exit 0 when
every run is stored, 1 when some task failed (the report is still written), 2 for bad
input (nothing written), 130 when interrupted (the store keeps the finished tasks).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from flv_ros.campaign.progress import Progress
from flv_ros.campaign.runner import dask_client, run_tasks
from flv_ros.campaign.spec import CampaignSpec, from_args
from flv_ros.campaign.store import Store
from flv_ros.core.batch import MODES
from flv_ros.core.errors import InputError
from flv_ros.core.mc_replay import FAILED_DIR, write_dispersion_files
from flv_ros.core.mc_stats import fmt_failures
from flv_ros.core.mc_summary import failed_runs, fmt_criteria, fmt_table, summarize_campaign
from flv_ros.core.montecarlo import campaign_scenario
from flv_ros.core.requirements import load_requirements
from flv_ros.core.vehicle import load_vehicle


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--campaign", help="campaign YAML (docs/campaigns.md); flags override")
    parser.add_argument("-n", "--runs", type=int, help="number of runs (default 1000)")
    parser.add_argument("--workers", type=int, default=1,
                        help="processes of the embedded Dask cluster (default 1)")
    parser.add_argument("--scheduler", help="address of a running Dask scheduler "
                        "(tcp://host:8786) instead of the embedded cluster")
    parser.add_argument("--out", required=True, help="output directory (the store)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the campaign stored in --out (missing tasks only)")
    parser.add_argument("--seed", type=int, help="campaign seed (default 1)")
    parser.add_argument("--duration", type=float, help="run length, s (default 30)")
    parser.add_argument("--start", type=float, help="flight time at start, s (default 60)")
    parser.add_argument("--modes", help=f"comma-separated designs from {', '.join(MODES)} "
                        "(none is always included; default none, notch, adaptive-notch, proposed)")
    parser.add_argument("--chunk", "--task-size", dest="chunk", type=int,
                        help="runs per task, the batch width (default min(250, runs / 8))")
    parser.add_argument("--target-failure", type=float,
                        help="failure-probability bound: report the runs needed to show it")
    parser.add_argument("--vehicle", help="vehicle YAML (default: the packaged vehicle)")
    parser.add_argument("--scenario", help="scenario YAML (default: the packaged scenario; "
                        "its window is replaced by the campaign's)")


def report(spec: CampaignSpec, store: Store, extra: dict) -> tuple[dict, str] | None:
    """montecarlo.json's content and montecarlo.md's text, from the store."""
    res = store.read()
    failures = store.failures()
    if res is None:
        return None
    c = spec.campaign
    summary = summarize_campaign(c, res)
    summary.update({"n_runs_planned": c.n_runs, "task_size": c.chunk,
                    "vehicle": spec.vehicle_path, "scenario": spec.scenario_path,
                    "failed_tasks": failures, **extra})
    summary["failed_runs"] = sum(len(f["runs"]) for f in failures)
    failed = failed_runs(c, res)
    vehicle = load_vehicle(spec.vehicle_path)
    rate = campaign_scenario(c, vehicle, spec.scenario_path).rate_hz
    files = write_dispersion_files(store.root, c, sorted({r for v in failed.values() for r in v}),
                                   rate)
    summary["replay"] = {"failed_runs": failed, "dispersion_files": len(files),
                         "command": "flv-ros sim --mode M --dispersion-file "
                                    f"{store.root}/{FAILED_DIR}/run-NNNNNN.json --out OUT"}
    md = [f"# Monte Carlo: {summary['n_runs']} of {c.n_runs} runs of {c.duration_s:g} s from "
          f"t = {c.flight_time_start_s:g} s, seed {c.seed}", "",
          fmt_table(summary), "", "Failure (not stable) per design:", "", fmt_failures(summary)]
    if fmt_criteria(summary):
        md += ["", f"Joint box: failures per criterion (linearised: closed-loop ζ < "
               f"{load_requirements().modal_damping_min:g} or unstable at a table point):",
               "", fmt_criteria(summary)]
    if failures:
        md += ["", f"{len(failures)} task(s) failed; their runs are not in the statistics:", ""]
        md += [f"- runs {f['runs'][0]}-{f['runs'][-1]} (campaign seed {f['campaign_seed']}, "
               f"noise seeds {f['noise_seeds'][:3]}...): {f['error']}" for f in failures]
    if "wall_s" in extra:
        md += ["", f"this invocation: {extra['computed_runs']} runs computed in "
               f"{extra['wall_s']:.1f} s ({extra['runs_per_s']:.2f} runs/s"
               + (f", {extra['runs_per_core_s']:.3f} runs per core-second"
                  if extra.get("runs_per_core_s") else "")
               + f") on {extra['cluster']}"]
    return summary, "\n".join(md) + "\n"


def run(args: argparse.Namespace) -> int:
    if args.workers < 1:
        raise InputError(f"must be >= 1, got {args.workers}", source="--workers")
    spec = from_args(args)
    store = Store(args.out)
    identity = spec.identity()
    store.check(identity, resume=args.resume)
    before = store.stored_runs() if store.exists() else 0
    cluster = args.scheduler or f"an embedded LocalCluster of {args.workers} worker(s)"
    progress = Progress(spec.campaign.n_runs, before)
    t0 = time.perf_counter()
    try:
        with dask_client(args.workers, args.scheduler) as client:
            store.create(identity)  # after connecting: a bad address writes nothing
            out = run_tasks(client, spec, store, progress)
    except KeyboardInterrupt:
        progress.close()
        print(f"interrupted: {store.stored_runs()} of {spec.campaign.n_runs} runs stored in "
              f"{args.out}; continue with --resume", file=sys.stderr)
        return 130
    progress.close()
    wall = time.perf_counter() - t0
    extra = {"wall_s": wall, "computed_runs": out["computed_runs"], "stored_before": before,
             "runs_per_s": out["computed_runs"] / wall, "cluster": cluster,
             "runs_per_core_s": (None if args.scheduler
                                 else out["computed_runs"] / (wall * args.workers)),
             "tasks_per_worker": out["tasks_per_worker"],
             "workers": None if args.scheduler else args.workers}
    made = report(spec, store, extra)
    if made is None:
        print(f"no run finished: {len(out['failed'])} task(s) failed, first: "
              f"{out['failed'][0]['error']}", file=sys.stderr)
        return 1
    summary, md = made
    Path(args.out, "montecarlo.json").write_text(json.dumps(summary, indent=1) + "\n")
    Path(args.out, "montecarlo.md").write_text(md)
    print(fmt_table(summary))
    print(fmt_failures(summary))
    if fmt_criteria(summary):
        print(fmt_criteria(summary))
    per_core = (f", {extra['runs_per_core_s']:.3f} runs per core-second"
                if extra["runs_per_core_s"] else "")
    print(f"{out['computed_runs']} runs computed in {wall:.1f} s "
          f"({extra['runs_per_s']:.2f} runs/s{per_core}), {summary['n_runs']} of "
          f"{spec.campaign.n_runs} in the store; wrote {args.out}/montecarlo.json")
    if out["failed"] or store.failures():
        print(f"{summary['failed_runs']} runs failed (see montecarlo.md)", file=sys.stderr)
        return 1
    return 0
