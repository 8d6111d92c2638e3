"""Generate ``docs/topics.md`` from the topic contract ``msg_schemas/topics.yaml``.

    python -m flv_ros.tools.topics_doc [--check]

``--check`` exits 1 when the page is out of date (a test runs it).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

import yaml

ROOT = Path(__file__).resolve().parents[2]
CONTRACT = ROOT / "msg_schemas" / "topics.yaml"
PAGE = ROOT / "docs" / "topics.md"


def _who(x: Any) -> str:
    if isinstance(x, list):
        return ", ".join(x) if x else "(any, e.g. recorder)"
    return str(x)


def render(contract: dict[str, Any]) -> str:
    """Markdown page of the contract."""
    lines = [
        "# Topic contract", "",
        "Generated from `msg_schemas/topics.yaml` by `python -m flv_ros.tools.topics_doc`;"
        " do not edit by hand.", "",
        f"Graph rate: {contract['rate_hz']:g} Hz (parameter `rate_hz`). Frame: "
        f"`{contract['frame_id']}`. SI units, radians; pitch about body y, yaw about body z.",
        "Every sample message carries the simulation time t_k = k / rate_hz of its sample "
        "(header stamp, or data[0] of an array), in both timing modes.", "",
        "The code of the contract is the rclpy-free wire layer `flv_ros/wire/`: topic names "
        "and stamps `topics.py`, array layouts `layouts.py`, digests `digest.py`, CDR codecs "
        "`cdr.py`, the per-tick input join `tick_inputs.py`, and the node registry "
        "`nodes.py` (which node publishes which topic; `tests/test_topics_contract.py` holds "
        "this file to it).", "",
        "## QoS profiles", "", "| profile | reliability | durability | history | depth |",
        "|---|---|---|---|---|",
    ]
    for name, q in contract["qos"].items():
        lines.append(f"| {name} | {q['reliability']} | {q['durability']} | {q['history']} | "
                     f"{q['depth']} |")
    lines += ["", "## Topics", "", "| topic | type | publisher | subscribers | rate | QoS |",
              "|---|---|---|---|---|---|"]
    for t in contract["topics"]:
        rate = "graph rate" if t["rate"] == "graph" else f"{t['rate']} Hz"
        lines.append(f"| `{t['name']}` | `{t['type']}` | {_who(t['publisher'])} | "
                     f"{_who(t['subscribers'])} | {rate} | {t['qos']} |")
    for t in contract["topics"]:
        lines += ["", f"### `{t['name']}`", "", f"`{t['type']}`, stamp: "
                  f"`{t.get('stamp', 'n/a')}`.", ""]
        if "meaning" in t:
            lines += [t["meaning"], ""]
        if "layout" in t:
            lines += _layout(t["layout"])
        else:
            lines += ["| field | units | meaning |", "|---|---|---|"]
            for name, f in t["fields"].items():
                lines.append(f"| `{name}` | {f.get('units', '')} | {f['meaning']} |")
        if "values" in t:
            lines += ["", "| node | values |", "|---|---|"]
            for node, keys in t["values"].items():
                lines.append(f"| {node} | " + ", ".join(f"`{k}`" for k in keys) + " |")
    return "\n".join(lines) + "\n"


def _layout(lay: dict) -> list[str]:
    """The lines describing a multi-array layout: a (plane, field...) array after a
    header, or (the tick markers, no header) a single labelled dimension of entries."""
    dims = " x ".join(f"`{d['label']}`({d['size']})" for d in lay["dims"])
    off, stride = lay["data_offset"], lay["dims"][0]["stride"]
    if "header" not in lay:
        lines = [f"One dimension {dims}: the entries in order, `data[i]`.", ""]
        place = "data[{}]"
    else:
        lines = [f"`layout.data_offset = {off}` header values, then a row-major {dims} "
                 f"array (plane 0 = pitch, 1 = yaw): value of field f of plane p at "
                 f"`data[{off} + p*{stride} + f]`.", ""]
        place = "field {}"
    lines += ["| index | name | units | meaning |", "|---|---|---|---|"]
    for h in lay.get("header", []):
        lines.append(f"| data[{h['index']}] | {h['name']} | {h['units']} | {h['meaning']} |")
    for f in lay["fields"]:
        lines.append(f"| {place.format(f['index'])} | {f['name']} | {f['units']} | "
                     f"{f['meaning']} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="fail if docs/topics.md is stale")
    args = parser.parse_args(argv)
    text = render(yaml.safe_load(CONTRACT.read_text(encoding="utf-8")))
    if args.check:
        ok = PAGE.is_file() and PAGE.read_text(encoding="utf-8") == text
        if not ok:
            print(f"{PAGE} is out of date: run python -m flv_ros.tools.topics_doc",
                  file=sys.stderr)
        return 0 if ok else 1
    PAGE.parent.mkdir(parents=True, exist_ok=True)
    PAGE.write_text(text, encoding="utf-8")
    print(f"wrote {PAGE}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
