"""``flv-ros bag info|metrics|export|recover BAG``: inspect, score, export and salvage bags.

* ``info``: storage, duration, per-topic type, count, rate, QoS and type hash, and the
  run the bag holds (flv_ros version, commit, mode, timing, scenario, vehicle);
* ``metrics``: the DESIGN §7 summary from the bag's truth and measured topics, the
  same JSON keys and values as ``flv-ros sim``'s ``summary.json`` for the same lockstep
  scenario (``--out FILE`` also writes it);
* ``export --out DIR``: a CSV per topic (``--topics`` to choose);
* ``recover [--out NEWBAG]``: a finished bag from a killed recorder's mcap file.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from flv_ros.core.errors import InputError

ACTIONS = ("info", "metrics", "export", "recover")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=ACTIONS, help="what to do with the bag")
    parser.add_argument("bag", metavar="BAG", help="bag folder (rosbag2: metadata.yaml + "
                        "storage file)")
    parser.add_argument("--out", help="metrics: JSON file; export: CSV folder; recover: the "
                        "new bag (default BAG-recovered)")
    parser.add_argument("--topics", nargs="+", metavar="TOPIC", help="export: only these")
    parser.add_argument("--json", action="store_true", help="info: machine-readable JSON")


def info_dict(bag_path: str) -> dict:
    """What ``flv-ros bag info`` prints, as a mapping."""
    from flv_ros.bags.reader import open_reader, read_metadata

    reader = open_reader(bag_path)
    meta = read_metadata(bag_path)
    try:
        dur = max(int(meta["duration"]["nanoseconds"]), 1) / 1e9
        topics = {}
        for c in reader.connections:
            q = c.ext.offered_qos_profiles
            topics[c.topic] = {
                "type": c.msgtype, "count": c.msgcount,
                "rate_hz": round(c.msgcount / dur, 3) if c.msgcount > 1 else None,
                "qos": [f"{x.reliability.name.lower()}/{x.durability.name.lower()}" for x in q],
                "type_hash": c.digest,
            }
    finally:
        reader.close()
    from flv_ros.bags.runinfo import from_custom_data

    run = from_custom_data(meta.get("custom_data"))
    scen = ""
    if run.get("scenario_yaml"):
        import yaml

        scen = str((yaml.safe_load(run["scenario_yaml"]) or {}).get("name", ""))
    return {
        "bag": str(Path(bag_path)), "version": meta.get("version"),
        "storage": meta.get("storage_identifier"),
        "files": meta.get("relative_file_paths"),
        "duration_s": int(meta["duration"]["nanoseconds"]) / 1e9,
        "start_ns": int(meta["starting_time"]["nanoseconds_since_epoch"]),
        "messages": int(meta["message_count"]),
        "topics": topics,
        "run": {k: run.get(k, "") for k in ("version", "git_commit", "vibration_control",
                                            "timing_mode", "rate_hz", "duration_s",
                                            "vehicle_file", "scenario_file")}
        | {"scenario": scen, "write_error": run.get("write_error", ""),
           "recovered_from": run.get("recovered_from", "")},
    }


def print_info(d: dict) -> None:
    print(f"bag:       {d['bag']}  (rosbag2 v{d['version']}, {d['storage']}: "
          f"{', '.join(d['files'] or [])})")
    print(f"duration:  {d['duration_s']:.3f} s   messages: {d['messages']}")
    r = d["run"]
    if any(r.values()):
        print(f"run:       flv_ros {r['version']} ({r['git_commit'] or 'no commit'}), "
              f"mode {r['vibration_control'] or '?'}, {r['timing_mode'] or '?'}, "
              f"{r['rate_hz'] or '?'} Hz, scenario {r['scenario'] or '?'}")
        print(f"           vehicle {r['vehicle_file']}, scenario file {r['scenario_file']}")
        if r["write_error"]:
            print(f"           WRITE ERROR during recording: {r['write_error']}")
        if r["recovered_from"]:
            print(f"           recovered from {r['recovered_from']}")
    width = max((len(t) for t in d["topics"]), default=5)
    print(f"{'topic':<{width}}  {'count':>7}  {'rate Hz':>8}  {'qos':<20} type")
    for t, v in d["topics"].items():
        rate = f"{v['rate_hz']:.1f}" if v["rate_hz"] else "-"
        print(f"{t:<{width}}  {v['count']:>7}  {rate:>8}  {','.join(v['qos']) or '-':<20} "
              f"{v['type']}")


def run(args: argparse.Namespace) -> int:
    if args.action == "recover":
        from flv_ros.bags.recover import recover

        rep = recover(args.bag, args.out)
        lost = "" if rep["was_complete"] else f", {rep['torn_bytes']} torn bytes at the end"
        print(f"recovered {rep['messages']} messages on {len(rep['topics'])} topics from "
              f"{rep['chunks']} complete chunks{lost} -> {rep['bag']}", file=sys.stderr)
        print(json.dumps(rep["topics"], indent=2))
        return 0
    if not Path(args.bag).exists():
        raise InputError("no such bag", source=args.bag)
    if args.action == "info":
        d = info_dict(args.bag)
        if args.json:
            print(json.dumps(d, indent=2))
        else:
            print_info(d)
        return 0
    if args.action == "metrics":
        from flv_ros.bags.result import load_run
        from flv_ros.tools.summary import summarize

        bag_run = load_run(args.bag)
        summary = summarize(bag_run.result, bag_run.scenario)
        text = json.dumps(summary, indent=2, sort_keys=False)
        if args.out:
            from flv_ros.tools.sim_cmd import write_json

            write_json(Path(args.out), summary)
        print(text)
        return 0
    # export
    if not args.out:
        raise InputError("export needs --out DIR", source="--out")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise InputError("exists and is not a folder", source="--out", key=str(out))
    from flv_ros.bags.export import export_csv
    from flv_ros.bags.reader import read_bag

    bag = read_bag(args.bag, topics=set(args.topics) if args.topics else None)
    if args.topics:
        missing = [t for t in args.topics if t not in bag.topics]
        if missing:
            raise InputError(f"not in the bag: {', '.join(missing)}", source="--topics")
    done = export_csv(bag, out, topics=args.topics)
    for topic, (path, rows) in done.items():
        print(f"{topic}: {rows} rows -> {path}")
    return 0
