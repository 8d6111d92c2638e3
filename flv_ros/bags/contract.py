"""The recorder's topic list from the topic contract ``msg_schemas/topics.yaml``.

Only the parts the recorder needs are read: each topic's name, type and QoS
(reliability, durability, depth).  The contract is found next to the package (source
tree) or in the ROS 2 share folder (``share/flv_ros/msg_schemas``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from flv_ros.bags.types import normalize_type
from flv_ros.core.errors import InputError

CONTRACT_NAME = "topics.yaml"


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the contract."""

    name: str
    type: str
    qos: dict[str, Any] = field(default_factory=dict)
    rate_hz: float | None = None


def default_contract_path() -> Path | None:
    """``msg_schemas/topics.yaml`` of the source tree, else of the ROS 2 share folder."""
    here = Path(__file__).resolve().parents[2] / "msg_schemas" / CONTRACT_NAME
    if here.is_file():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        share = Path(get_package_share_directory("flv_ros")) / "msg_schemas" / CONTRACT_NAME
        return share if share.is_file() else None
    except Exception:  # noqa: BLE001 - no ament index: no installed contract
        return None


def _entries(data: Any, source: str) -> list[tuple[str, dict]]:
    topics = data.get("topics", data) if isinstance(data, dict) else data
    out: list[tuple[str, dict]] = []
    if isinstance(topics, dict):
        for name, spec in topics.items():
            if isinstance(spec, dict):
                out.append((str(spec.get("name", name)), spec))
    elif isinstance(topics, list):
        for i, spec in enumerate(topics):
            if not isinstance(spec, dict) or "name" not in spec:
                raise InputError("each topic needs a name", source=source, key=f"topics[{i}]")
            out.append((str(spec["name"]), spec))
    else:
        raise InputError("expected a 'topics' list or mapping", source=source)
    return out


def load_contract(path: str | Path | None = None) -> list[TopicSpec]:
    """The topics of the contract file (default: :func:`default_contract_path`).

    Raises
    ------
    InputError
        If the file is missing or a topic lacks a name or type.
    """
    p = Path(path) if path else default_contract_path()
    if p is None or not p.is_file():
        raise InputError("topic contract not found", source=str(p or "msg_schemas/topics.yaml"))
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise InputError(f"cannot read: {exc}", source=str(p)) from None
    profiles = data.get("qos", {}) if isinstance(data, dict) else {}
    specs = []
    for name, spec in _entries(data, str(p)):
        msgtype = spec.get("type") or spec.get("msg_type") or spec.get("message_type")
        if not msgtype:
            raise InputError("no message type", source=str(p), key=f"topics.{name}.type")
        qos = spec.get("qos") or {}
        if isinstance(qos, str):  # a named profile of the top-level ``qos`` mapping
            qos = {"profile": qos, **(profiles.get(qos) or {})}
        rate = spec.get("rate_hz", spec.get("rate"))
        specs.append(TopicSpec(
            name=name if name.startswith("/") else "/" + name,
            type=normalize_type(str(msgtype)),
            qos=dict(qos),
            rate_hz=float(rate) if isinstance(rate, int | float) else None,
        ))
    return specs
