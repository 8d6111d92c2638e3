"""CSV export of a bag: one file per topic.

Columns: ``log_time_ns`` (the recorder's clock on receipt), ``stamp_ns`` (the sample's
header stamp, for stamped messages), then every numeric field by its dotted name
(``vector.y``...).  The graph's array topics get the contract's column names
(``t, k, flight_time, pitch.alpha, ...`` from :mod:`flv_ros.wire.layouts`).
``DiagnosticArray`` becomes one row per status (name, level, message, values as JSON);
``String`` one row per message.  Floats are written with ``repr`` (round-trip exact).
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

from flv_ros.bags.reader import BagData, TopicData
from flv_ros.wire.layouts import ARRAY_LAYOUTS
from flv_ros.wire.legacy import LEGACY_ARRAY_LAYOUTS
from flv_ros.wire.markers import MARKER_COLUMNS
from flv_ros.wire.topics import PLANES


def csv_name(topic: str) -> str:
    """File name of a topic's CSV: ``/flv/ins/rate`` -> ``flv__ins__rate.csv``."""
    return topic.strip("/").replace("/", "__") + ".csv"


def _array_labels(topic: str, n: int) -> list[str] | None:
    """Column names of an array topic of ``n`` values: today's layout, a layout of
    version 1 or 0 (the estimate), or a tick marker's entries."""
    layouts = [ARRAY_LAYOUTS[topic]] if topic in ARRAY_LAYOUTS else []
    for head, fields in layouts + list(LEGACY_ARRAY_LAYOUTS.get(topic, ())):
        labels = list(head) + [f"{p}.{f}" for p in PLANES for f in fields]
        if len(labels) == n:
            return labels
    labels = list(MARKER_COLUMNS.get(topic, ()))
    return labels if labels and len(labels) == n else None


def _fmt(x: float) -> str:
    return repr(float(x))


def write_topic(td: TopicData, path: Path) -> int:
    """Write one topic's CSV; returns the number of rows."""
    rows = 0
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        if td.msgtype == "diagnostic_msgs/msg/DiagnosticArray":
            w.writerow(["log_time_ns", "stamp_ns", "name", "level", "message", "values"])
            for i, arr in enumerate(td.messages or []):
                for st in arr.status:
                    lvl = st.level if isinstance(st.level, int) else int.from_bytes(
                        bytes(st.level), "little")
                    w.writerow([int(td.log_ns[i]), int(td.stamp_ns[i]) if td.stamp_ns is not
                                None else "", st.name, lvl, st.message,
                                json.dumps({kv.key: kv.value for kv in st.values})])
                    rows += 1
            return rows
        if td.msgtype == "std_msgs/msg/String":
            w.writerow(["log_time_ns", "data"])
            for i, msg in enumerate(td.messages or []):
                w.writerow([int(td.log_ns[i]), msg.data])
                rows += 1
            return rows
        names = list(td.fields)
        labels = names
        if names and all(n.startswith("data[") for n in names):
            labels = _array_labels(td.name, len(names)) or names
        head = ["log_time_ns"] + (["stamp_ns"] if td.stamp_ns is not None else []) + labels
        w.writerow(head)
        cols = [td.fields[n] for n in names]
        for i in range(len(td)):
            row = [int(td.log_ns[i])]
            if td.stamp_ns is not None:
                row.append(int(td.stamp_ns[i]))
            row += [_fmt(c[i]) for c in cols]
            w.writerow(row)
            rows += 1
    return rows


def export_csv(bag: BagData, out_dir: str | Path, *, topics: Sequence[str] | None = None
               ) -> dict[str, tuple[str, int]]:
    """Write a CSV per topic into ``out_dir``; returns ``{topic: (file, rows)}``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    done: dict[str, tuple[str, int]] = {}
    for name, td in sorted(bag.topics.items()):
        if topics and name not in topics:
            continue
        path = out / csv_name(name)
        done[name] = (str(path), write_topic(td, path))
    return done
