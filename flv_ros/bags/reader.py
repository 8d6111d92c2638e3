"""A bag's topics as numpy arrays (rosbags reader; mcap or sqlite3 storage).

Numeric fields of each message are flattened to dotted names (``vector.y``,
``twist.linear.x``, ``clock.sec``...), one float64 array per field, plus the log time
(``log_ns``, the recorder's clock on receipt) and, for stamped messages, the header
stamp (``stamp_ns``).  Messages with variable content (``DiagnosticArray``, ``String``)
are kept as decoded objects in :attr:`TopicData.messages`.

Speed: the fixed-layout types of the graph (``Vector3Stamped``, ``TwistStamped``,
``Clock``, the multi-arrays) are decoded in bulk with numpy straight from the CDR bytes
when every message of a topic has the same size (a fixed ``frame_id``); anything else
goes through the rosbags deserializer.  Both paths give the same values (tested).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.bags import runinfo, types
from flv_ros.core.errors import InputError

# fixed-layout types: names of the float64 fields that follow the header, in order
_STAMPED_DOUBLES = {
    "geometry_msgs/msg/Vector3Stamped": ("vector.x", "vector.y", "vector.z"),
    "geometry_msgs/msg/TwistStamped": tuple(f"twist.{a}.{c}" for a in ("linear", "angular")
                                            for c in "xyz"),
}
_KEEP_OBJECTS = ("diagnostic_msgs/msg/DiagnosticArray", "std_msgs/msg/String")
_ARRAYS = {"std_msgs/msg/Float64MultiArray": "<f8", "std_msgs/msg/Int64MultiArray": "<i8"}


@dataclass
class TopicData:
    """One topic of a bag."""

    name: str
    msgtype: str
    log_ns: np.ndarray
    stamp_ns: np.ndarray | None = None
    fields: dict[str, np.ndarray] = field(default_factory=dict)
    messages: list[Any] | None = None
    offered_qos: list = field(default_factory=list)
    type_hash: str = ""

    def __len__(self) -> int:
        return len(self.log_ns)


@dataclass
class BagData:
    """All topics of a bag, with its metadata."""

    path: Path
    storage: str
    topics: dict[str, TopicData]
    custom_data: dict[str, str]
    duration_ns: int
    start_ns: int
    message_count: int

    def run_info(self) -> dict[str, str]:
        """The flv_ros run info (custom_data, else the run-info topic)."""
        info = runinfo.from_custom_data(self.custom_data)
        if not info and runinfo.RUN_INFO_TOPIC in self.topics:
            msgs = self.topics[runinfo.RUN_INFO_TOPIC].messages or []
            if msgs:
                info = runinfo.from_json(msgs[0].data, source=str(self.path))
        return info

    def require(self, topic: str) -> TopicData:
        """A topic that must be present (InputError naming the bag otherwise)."""
        if topic not in self.topics or len(self.topics[topic]) == 0:
            raise InputError(f"the bag has no messages on {topic}", source=str(self.path))
        return self.topics[topic]


def open_reader(path: str | Path):
    """A rosbags rosbag2 reader of ``path`` (a bag folder, or its ``metadata.yaml``).

    Raises
    ------
    InputError
        If the path is not a finished rosbag2 bag.
    """
    from rosbags.rosbag2 import Reader
    from rosbags.rosbag2.errors import ReaderError

    p = Path(path)
    if p.name == "metadata.yaml":
        p = p.parent
    if not p.exists():
        raise InputError("no such bag", source=str(p))
    if p.is_dir() and not (p / "metadata.yaml").exists():
        hint = ("; the recording did not finish (killed?): run `flv-ros bag recover "
                f"{p}` to salvage it" if any(p.glob("*.mcap")) else "")
        raise InputError(f"not a rosbag2 bag (no metadata.yaml){hint}", source=str(p))
    try:
        reader = Reader(p)
        reader.open()
    except (ReaderError, OSError) as exc:
        raise InputError(f"cannot open bag: {exc}", source=str(p)) from None
    return reader


def read_metadata(path: str | Path) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of a bag's ``metadata.yaml``."""
    import yaml

    p = Path(path)
    p = p / "metadata.yaml" if p.is_dir() else p
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
        return dict(data["rosbag2_bagfile_information"])
    except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
        raise InputError(f"cannot read bag metadata: {exc}", source=str(p)) from None


def _flatten(obj: Any, prefix: str, out: dict[str, float]) -> None:
    for name in getattr(obj, "__dataclass_fields__", {}):
        if name == "__msgtype__":
            continue
        v = getattr(obj, name)
        key = f"{prefix}{name}"
        if isinstance(v, bool | int | float) and not isinstance(v, str):
            out[key] = float(v)
        elif hasattr(v, "__dataclass_fields__"):
            _flatten(v, key + ".", out)
        elif isinstance(v, np.ndarray) and v.ndim == 1 and v.dtype.kind in "fiu":
            for i, x in enumerate(v):
                out[f"{key}[{i}]"] = float(x)


def _bulk(msgtype: str, raw: list[bytes]) -> tuple[np.ndarray, dict[str, np.ndarray]] | None:
    """Bulk decode of a fixed-layout topic: (stamp_ns, fields), or None if not possible."""
    if not raw:
        return None
    size = len(raw[0])
    if any(len(r) != size for r in raw) or raw[0][:2] != b"\x00\x01":
        return None  # only little-endian CDR of one size
    buf = np.frombuffer(b"".join(raw), dtype=np.uint8).reshape(len(raw), size)
    if msgtype == "rosgraph_msgs/msg/Clock":
        if size != 12:
            return None
        sec = buf[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
        nsec = buf[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
        stamp = sec * 1_000_000_000 + nsec
        return stamp, {"clock.sec": sec.astype(float), "clock.nanosec": nsec.astype(float)}
    if msgtype in _ARRAYS:
        return _bulk_array(raw, buf, msgtype)
    names = _STAMPED_DOUBLES.get(msgtype)
    if names is None:
        return None
    strlen = int.from_bytes(raw[0][12:16], "little")
    if np.any(buf[:, 12:16].copy().view("<u4")[:, 0] != strlen):
        return None
    body = 12 + strlen  # end of frame_id relative to the CDR data start (byte 4)
    off = 4 + ((body + 7) // 8) * 8
    if off + 8 * len(names) != size:
        return None
    sec = buf[:, 4:8].copy().view("<i4")[:, 0].astype(np.int64)
    nsec = buf[:, 8:12].copy().view("<u4")[:, 0].astype(np.int64)
    doubles = buf[:, off:off + 8 * len(names)].copy().view("<f8")
    return sec * 1_000_000_000 + nsec, {n: doubles[:, i].copy() for i, n in enumerate(names)}


def _bulk_array(raw: list[bytes], buf: np.ndarray, msgtype: str):
    """Float64MultiArray (Int64MultiArray) of one size: the data are the last 8 L bytes
    (fields float64, as the slow path gives them)."""
    first = types.deserialize(raw[0], msgtype)
    last = types.deserialize(raw[-1], msgtype)
    n = len(first.data)
    size = buf.shape[1]
    if n == 0 or len(last.data) != n or (size - 8 * n - 4) % 8 != 0:
        return None
    values = buf[:, size - 8 * n:].copy().view(_ARRAYS[msgtype])
    if not (np.array_equal(values[0], first.data, equal_nan=True)
            and np.array_equal(values[-1], last.data, equal_nan=True)):
        return None
    return None, {f"data[{i}]": values[:, i].astype(float) for i in range(n)}


def read_bag(path: str | Path, *, topics: set[str] | None = None) -> BagData:
    """Read a bag (all topics, or ``topics``) into :class:`BagData`.

    Raises
    ------
    InputError
        If the bag cannot be opened.
    """
    reader = open_reader(path)
    try:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        by_id: dict[int, tuple[list[int], list[bytes]]] = {c.id: ([], []) for c in conns}
        for conn, ts, data in (reader.messages(connections=conns) if conns else ()):
            lst = by_id[conn.id]
            lst[0].append(ts)
            lst[1].append(bytes(data))
        out: dict[str, TopicData] = {}
        for c in conns:
            log, raw = by_id[c.id]
            msgtype = types.normalize_type(c.msgtype)
            td = TopicData(name=c.topic, msgtype=msgtype, log_ns=np.asarray(log, dtype=np.int64),
                           offered_qos=list(c.ext.offered_qos_profiles), type_hash=c.digest)
            bulk = _bulk(msgtype, raw)
            if bulk is not None:
                td.stamp_ns, td.fields = bulk
                if msgtype in _ARRAYS:
                    td.stamp_ns = None
            else:
                _decode_slow(td, msgtype, raw)
            if c.topic in out:  # a topic recorded with two types/QoS: keep both, merged
                raise InputError(f"topic {c.topic} has more than one connection",
                                 source=str(path))
            out[c.topic] = td
        meta = read_metadata(reader.path)
        custom = {str(k): str(v) for k, v in (meta.get("custom_data") or {}).items()}
        return BagData(path=Path(reader.path), storage=str(meta["storage_identifier"]),
                       topics=out, custom_data=custom,
                       duration_ns=int(meta["duration"]["nanoseconds"]),
                       start_ns=int(meta["starting_time"]["nanoseconds_since_epoch"]),
                       message_count=int(meta["message_count"]))
    finally:
        reader.close()


def _decode_slow(td: TopicData, msgtype: str, raw: list[bytes]) -> None:
    msgs = [types.deserialize(r, msgtype) for r in raw]
    if msgtype in _KEEP_OBJECTS:
        td.messages = msgs
    rows: list[dict[str, float]] = []
    for m in msgs:
        flat: dict[str, float] = {}
        _flatten(m, "", flat)
        rows.append(flat)
    keys = list(rows[0]) if rows else []
    if msgtype not in _KEEP_OBJECTS:
        td.fields = {k: np.array([r.get(k, np.nan) for r in rows]) for k in keys}
    if rows and "header.stamp.sec" in rows[0]:
        td.stamp_ns = np.array([int(r["header.stamp.sec"]) * 1_000_000_000
                                + int(r["header.stamp.nanosec"]) for r in rows], dtype=np.int64)
        for k in ("header.stamp.sec", "header.stamp.nanosec"):
            td.fields.pop(k, None)
    if msgtype == "rosgraph_msgs/msg/Clock" and rows:
        td.stamp_ns = np.array([int(r["clock.sec"]) * 1_000_000_000 + int(r["clock.nanosec"])
                                for r in rows], dtype=np.int64)
