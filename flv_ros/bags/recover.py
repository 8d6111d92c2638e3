"""Salvage of an unfinished mcap bag (recorder killed: no summary, no ``metadata.yaml``).

The recorder closes and flushes an mcap chunk every ``chunk_kb`` or ``flush_interval_s``,
so a killed recorder leaves: the file header, complete chunks (each holding the schema,
channel and message records it needs), and perhaps a torn last record.  :func:`recover`
reads the records in file order, keeps every message of every complete chunk (and any
complete top-level message record), stops at the first torn record, and writes a new,
finished rosbag2 bag (``metadata.yaml`` version 9, mcap, with the run info restored into
``custom_data`` from the run-info topic).  Documented in ``docs/bags.md``.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field
from pathlib import Path

from flv_ros.bags import runinfo
from flv_ros.bags.writer import BagWriter
from flv_ros.core.errors import InputError

MAGIC = b"\x89MCAP0\r\n"
OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x02, 0x03, 0x04, 0x05, 0x06


@dataclass
class Salvage:
    """What was read from a damaged mcap file."""

    schemas: dict[int, tuple[str, str, str]] = field(default_factory=dict)  # name, enc, data
    channels: dict[int, tuple[int, str, str, dict[str, str]]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # channel, log, data
    chunks: int = 0
    torn_bytes: int = 0
    complete: bool = False  # the file had its footer (nothing was lost)


def _string(buf: memoryview, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    return bytes(buf[pos + 4:pos + 4 + n]).decode("utf-8"), pos + 4 + n


def _map(buf: memoryview, pos: int) -> tuple[dict[str, str], int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    end = pos + 4 + n
    pos += 4
    out = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


def _records(buf: memoryview, sal: Salvage, *, top: bool) -> int:
    """Parse records of ``buf``; returns the offset where parsing stopped."""
    pos = 0
    n = len(buf)
    while pos + 9 <= n:
        op = buf[pos]
        (length,) = struct.unpack_from("<Q", buf, pos + 1)
        start, end = pos + 9, pos + 9 + length
        if end > n:
            break  # torn record
        body = buf[start:end]
        if op == OP_SCHEMA:
            (sid,) = struct.unpack_from("<H", body, 0)
            name, p = _string(body, 2)
            enc, p = _string(body, p)
            (dlen,) = struct.unpack_from("<I", body, p)
            data = bytes(body[p + 4:p + 4 + dlen]).decode("utf-8")
            sal.schemas[sid] = (name, enc, data)
        elif op == OP_CHANNEL:
            (cid, sid) = struct.unpack_from("<HH", body, 0)
            topic, p = _string(body, 4)
            enc, p = _string(body, p)
            meta, p = _map(body, p)
            sal.channels[cid] = (sid, topic, enc, meta)
        elif op == OP_MESSAGE:
            (cid, _seq, log_time, _pub) = struct.unpack_from("<HIQQ", body, 0)
            sal.messages.append((cid, log_time, bytes(body[22:])))
        elif op == OP_CHUNK and top:
            _chunk(body, sal)
        elif op == OP_FOOTER and top:
            sal.complete = True
        pos = end
    return pos


def _chunk(body: memoryview, sal: Salvage) -> None:
    _start, _end, _usize, _crc = struct.unpack_from("<QQQI", body, 0)
    comp, p = _string(body, 28)
    (clen,) = struct.unpack_from("<Q", body, p)
    data = body[p + 8:p + 8 + clen]
    if comp == "zstd":
        from rosbags.rosbag2.storage_mcap import zstd

        data = memoryview(zstd.decompress(bytes(data)))
    elif comp == "lz4":
        from lz4.frame import decompress

        data = memoryview(decompress(bytes(data)))
    elif comp:
        raise InputError(f"unsupported chunk compression {comp!r}", source="mcap")
    keep = len(sal.messages)
    try:
        _records(data, sal, top=False)
    except struct.error:  # a corrupt chunk: drop its messages, keep going
        del sal.messages[keep:]
        return
    sal.chunks += 1


def scan(path: str | Path) -> Salvage:
    """Read every complete record of an mcap file (see the module docstring).

    Raises
    ------
    InputError
        If the file is not an mcap file.
    """
    p = Path(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", source=str(p)) from None
    if not raw.startswith(MAGIC):
        raise InputError("not an mcap file (bad magic)", source=str(p))
    sal = Salvage()
    buf = memoryview(raw)[len(MAGIC):]
    stop = _records(buf, sal, top=True)
    sal.torn_bytes = len(buf) - stop
    if sal.complete:
        sal.torn_bytes = 0
    return sal


def find_mcap(bag: str | Path) -> Path:
    """The mcap file of a bag folder (or the file itself)."""
    p = Path(bag)
    if p.is_file():
        return p
    files = sorted(p.glob("*.mcap")) if p.is_dir() else []
    if not files:
        raise InputError("no .mcap file to recover (only mcap bags can be recovered)",
                         source=str(p))
    if len(files) > 1:
        raise InputError(f"{len(files)} mcap files; name one", source=str(p))
    return files[0]


def recover(bag: str | Path, out: str | Path | None = None) -> dict[str, object]:
    """Write the recoverable messages of ``bag`` into a new finished bag ``out``.

    ``out`` defaults to ``<bag>-recovered``.  Returns a report: messages per topic,
    chunks read, bytes lost at the end of the file.

    Raises
    ------
    InputError
        If ``bag`` holds no mcap file, nothing can be read, or ``out`` exists.
    """
    from rosbags.rosbag2.metadata import parse_qos

    src = find_mcap(bag)
    folder = src.parent
    dest = Path(out) if out else folder.with_name(folder.name + "-recovered")
    from flv_ros.bags.preflight import check_output_path

    check_output_path(dest, source="--out", min_free_mb=0.0)
    sal = scan(src)
    if not sal.channels:
        raise InputError("no complete chunk in the file: nothing to recover", source=str(src))
    writer = BagWriter(dest, storage="mcap")
    writer.open()
    keys: dict[int, int] = {}
    counts: dict[str, int] = {}
    info_json = None
    for cid, (sid, topic, _enc, meta) in sorted(sal.channels.items()):
        name = sal.schemas[sid][0] if sid in sal.schemas else None
        if name is None:
            continue
        qos = parse_qos(meta.get("offered_qos_profiles", "")) if meta.get(
            "offered_qos_profiles") else []
        keys[cid] = writer.add_topic(topic, name, offered_qos=qos,
                                     rihs01=meta.get("topic_type_hash") or None)
        counts[topic] = 0
    for cid, log_time, data in sal.messages:
        if cid not in keys:
            continue
        writer.write(keys[cid], log_time, data)
        topic = sal.channels[cid][1]
        counts[topic] += 1
        if topic == runinfo.RUN_INFO_TOPIC and info_json is None:
            from flv_ros.bags.types import deserialize

            info_json = deserialize(data, runinfo.RUN_INFO_TYPE).data
    if info_json:
        info = runinfo.from_json(info_json, source=str(src))
        for k, v in runinfo.to_custom_data(info).items():
            writer.set_custom_data(k, v)
    writer.set_custom_data("flv_ros.recovered_from", str(src))
    writer.close()
    if writer.error is not None:
        raise InputError(f"writing the recovered bag failed: {writer.error}", source=str(dest))
    return {"bag": str(dest), "source": str(src), "chunks": sal.chunks,
            "messages": sum(counts.values()), "topics": counts,
            "torn_bytes": sal.torn_bytes, "was_complete": sal.complete}


__all__ = ["Salvage", "scan", "recover", "find_mcap"]
