"""A threaded rosbag2 writer on top of :class:`rosbags.rosbag2.Writer`.

Why not rosbags' writer as is:

* the recorder's subscription callbacks must never wait for the disk, so every call
  here only enqueues; one writer thread does the file work (:class:`BagWriter`);
* rosbags' mcap writer keeps a chunk in memory until it holds 1 MiB; here a chunk is
  closed and flushed to the file every ``chunk_bytes`` or ``flush_interval_s``, so a
  SIGKILL loses at most that much (``flv-ros bag recover`` salvages the rest);
  the sqlite3 storage is committed on the same schedule;
* a write error mid-run (disk full, file size limit) stops the writing, truncates the
  mcap file back to its last complete chunk, and still tries to finish the bag (summary,
  ``metadata.yaml``), so what was written stays readable; the error is kept in
  :attr:`BagWriter.error` and reported to ``on_error``.

Bag format: rosbag2 metadata version 9 (as Jazzy and Kilted write it), mcap storage by
default, sqlite3 on request.  rosbags' private storage attributes used here are pinned
by the tests (``tests/test_bag_writer.py``).
"""

from __future__ import annotations

import contextlib
import os
import queue
import threading
import time
from collections import defaultdict
from collections.abc import Callable, Sequence
from io import BytesIO
from pathlib import Path

from rosbags.interfaces import Qos
from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
from rosbags.rosbag2.storage_mcap import (
    Channel,
    McapWriter,
    PendingChunk,
    write_channel,
    write_string,
)

from flv_ros.bags import types
from flv_ros.core.errors import InputError

BAG_VERSION = 9
STORAGES = {"mcap": StoragePlugin.MCAP, "sqlite3": StoragePlugin.SQLITE3}
COMPRESSIONS = ("none", "zstd")
_STOP = object()


class FlushingMcapWriter(McapWriter):
    """rosbags' mcap storage with small chunks flushed to the file as they close.

    Each channel record also carries ``topic_type_hash`` in its metadata, as rosbag2's
    own mcap plugin writes it.
    """

    chunk_bytes = 256 * 1024

    def __init__(self, path: Path, compression) -> None:
        super().__init__(path, compression)
        self.bio.flush()
        self.good_offset = self.bio.tell()  # end of the last complete chunk (+ indexes)
        self._good_chunks = 0  # chunk indexes whose chunk is entirely on disk
        self._history: list[tuple[int, dict[int, int]]] = []  # (start offset, counts)
        self._unflushed: list[dict[int, int]] = []  # per-channel counts not yet on disk

    def add_connection(self, connection, offered_qos_profiles: str) -> None:
        metadata = BytesIO()
        write_string(metadata, "offered_qos_profiles")
        write_string(metadata, offered_qos_profiles)
        write_string(metadata, "topic_type_hash")
        write_string(metadata, connection.digest)
        self.channels.append(Channel(
            connection.id, connection.msgtype, connection.topic,
            connection.ext.serialization_format, metadata.getvalue()))
        self.channel_stats[connection.id] = 0
        write_channel(self.chunk.bio, self.channels[-1], self.schemas)

    def write(self, connection, timestamp: int, data: bytes | memoryview) -> None:
        super().write(connection, timestamp, data)
        if self.chunk.bio.tell() > self.chunk_bytes:
            self.close_chunk()

    def close_chunk(self) -> None:
        # the chunk's index is appended before the buffered bytes reach the disk: a flush
        # that fails must not leave an index pointing past the last good offset
        counts = {cid: len(m) for cid, m in self.chunk.msgs.items()}
        start = self.good_offset
        super().close_chunk()  # raising here leaves the chunk pending (counted there)
        self._unflushed.append(counts)
        self.bio.flush()
        self._history.append((start, counts))
        self.good_offset = self.bio.tell()
        self._good_chunks = len(self.chunks)
        self._unflushed.clear()

    @property
    def pending(self) -> bool:
        """True if the open chunk holds messages."""
        return bool(self.chunk.msgs)

    def drop_last_chunk(self) -> dict[int, int]:
        """Give up the last complete chunk too (when even the summary no longer fits):
        truncate to its start and forget its index.  Returns its per-channel counts."""
        if not self._history:
            raise OSError("no complete chunk left to drop")
        start, counts = self._history.pop()
        self.good_offset = start
        self._good_chunks -= 1
        del self.chunks[self._good_chunks:]
        for cid, n in counts.items():
            self.channel_stats[cid] -= n
        with contextlib.suppress(OSError):
            self.bio.close()
        os.truncate(self.path, start)
        self.bio = self.path.open("r+b")
        self.bio.seek(start)
        return counts

    def rewind_to_good(self) -> dict[int, int]:
        """After a failed write: drop the pending chunk, truncate the file to the last
        complete chunk and reopen it for the summary.  Returns the per-channel counts of
        the messages dropped."""
        dropped = {cid: len(m) for cid, m in self.chunk.msgs.items()}
        for counts in self._unflushed:  # chunks closed but never flushed completely
            for cid, n in counts.items():
                dropped[cid] = dropped.get(cid, 0) + n
        self._unflushed.clear()
        del self.chunks[self._good_chunks:]
        for cid, n in dropped.items():
            self.channel_stats[cid] -= n
        with contextlib.suppress(OSError):
            self.bio.close()
        os.truncate(self.path, self.good_offset)
        self.bio = self.path.open("r+b")
        self.bio.seek(self.good_offset)
        self.chunk = PendingChunk(2**63 - 1, 0, BytesIO(), defaultdict(list))
        return dropped


class _Writer(Writer):
    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: FlushingMcapWriter}


class BagWriter:
    """Thread-backed bag writer: callers enqueue, one thread writes.

    Parameters
    ----------
    path:
        The bag folder to create (must not exist).
    storage:
        ``"mcap"`` (default) or ``"sqlite3"``.
    chunk_bytes:
        mcap chunk size at which a chunk is closed and flushed.
    flush_interval_s:
        A chunk holding messages is closed (sqlite3: committed) at least this often.
    compression:
        ``"none"`` (default) or ``"zstd"``: mcap chunk compression.
    on_error:
        Called once, from the writer thread, with the exception of a failed write.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        storage: str = "mcap",
        chunk_bytes: int = 256 * 1024,
        flush_interval_s: float = 0.5,
        compression: str = "none",
        on_error: Callable[[BaseException], None] | None = None,
    ) -> None:
        if storage not in STORAGES:
            raise InputError(f"unknown storage {storage!r}; choose from {', '.join(STORAGES)}",
                             source="storage")
        if compression not in COMPRESSIONS:
            raise InputError(f"unknown compression {compression!r}; choose from "
                             f"{', '.join(COMPRESSIONS)}", source="compression")
        if compression != "none" and storage != "mcap":
            raise InputError("chunk compression needs the mcap storage", source="compression")
        self.compression = compression
        self.path = Path(path)
        self.storage = storage
        self.chunk_bytes = int(chunk_bytes)
        self.flush_interval_s = float(flush_interval_s)
        self.on_error = on_error
        self.error: BaseException | None = None
        self.custom_data: dict[str, str] = {}
        self.counts: dict[str, int] = {}
        self.dropped_after_error = 0
        self._topics: list[str] = []
        self._queue: queue.SimpleQueue = queue.SimpleQueue()
        self._writer: _Writer | None = None
        self._thread: threading.Thread | None = None
        self._closed = False

    # ------------------------------------------------------------------ caller side
    def open(self) -> None:
        """Create the bag folder and storage file and start the writer thread.

        The storage is opened on the writer thread (sqlite3 connections belong to the
        thread that made them); an error opening it is raised here.
        """
        opened = threading.Event()
        self._open_error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, args=(opened,), name="bag-writer",
                                        daemon=True)
        self._thread.start()
        opened.wait()
        if self._open_error is not None:
            self._thread.join()
            raise self._open_error

    def _open_storage(self) -> None:
        self._writer = _Writer(self.path, version=BAG_VERSION,
                               storage_plugin=STORAGES[self.storage])
        if self.compression == "zstd":  # mcap chunk compression (ros2 bag reads it natively)
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        st = self._writer.storage
        if isinstance(st, FlushingMcapWriter):
            st.chunk_bytes = self.chunk_bytes

    def set_custom_data(self, key: str, value: str) -> None:
        """Set a ``custom_data`` entry of ``metadata.yaml`` (written at close)."""
        self.custom_data[str(key)] = str(value)

    def add_topic(
        self, topic: str, msgtype: str, *, offered_qos: Sequence[Qos] = (),
        rihs01: str | None = None,
    ) -> int:
        """Register a topic; returns the key for :meth:`write`.

        ``rihs01`` is the publisher's type hash; by default the typestore's.
        """
        msgtype = types.normalize_type(msgtype)
        msgdef, digest = types.definition(msgtype)
        key = len(self._topics)
        self._topics.append(topic)
        self.counts[topic] = 0
        self._queue.put(("topic", key, topic, msgtype, msgdef, rihs01 or digest,
                         tuple(offered_qos)))
        return key

    def write(self, key: int, timestamp_ns: int, data: bytes | memoryview) -> None:
        """Enqueue one serialized message (never blocks)."""
        self._queue.put((key, timestamp_ns, data))

    def close(self, timeout_s: float = 30.0) -> None:
        """Write everything queued, finish the bag (summary, ``metadata.yaml``)."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            self._queue.put(_STOP)
            self._thread.join(timeout_s)

    @property
    def alive(self) -> bool:
        """True while the writer thread runs and no error occurred."""
        return self.error is None and self._thread is not None and self._thread.is_alive()

    def backlog(self) -> int:
        """Items queued but not yet written (approximate)."""
        return self._queue.qsize()

    # ------------------------------------------------------------------ writer thread
    def _run(self, opened: threading.Event) -> None:
        try:
            self._open_storage()
        except BaseException as exc:  # noqa: BLE001 - re-raised by open()
            self._open_error = exc
            opened.set()
            return
        opened.set()
        w = self._writer
        assert w is not None
        conns: dict[int, object] = {}
        last_flush = time.monotonic()
        q = self._queue
        stop = False
        try:
            while not stop:
                try:
                    item = q.get(timeout=self.flush_interval_s / 2)
                except queue.Empty:
                    item = None
                batch = [] if item is None else [item]
                while len(batch) < 4096:
                    try:
                        batch.append(q.get_nowait())
                    except queue.Empty:
                        break
                for item in batch:
                    if item is _STOP:
                        stop = True
                        break
                    if item[0] == "topic":
                        _, key, topic, msgtype, msgdef, digest, qos = item
                        conns[key] = w.add_connection(
                            topic, msgtype, msgdef=msgdef, rihs01=digest,
                            offered_qos_profiles=list(qos))
                        continue
                    key, ts, data = item
                    w.write(conns[key], ts, data)
                    self.counts[self._topics[key]] += 1
                now = time.monotonic()
                if now - last_flush >= self.flush_interval_s:
                    self._flush()
                    last_flush = now
        except BaseException as exc:  # noqa: BLE001 - reported, then the bag is finished
            self._fail(exc)
            return
        self._finish()

    def _flush(self) -> None:
        st = self._writer.storage
        if isinstance(st, FlushingMcapWriter):
            if st.pending:
                st.close_chunk()
        elif st is not None and hasattr(st, "conn"):
            st.conn.commit()

    def _finish(self) -> None:
        w = self._writer
        for k, v in self.custom_data.items():
            w.set_custom_data(k, v)
        try:
            w.close()
        except BaseException as exc:  # noqa: BLE001
            self._fail(exc)

    def _fail(self, exc: BaseException) -> None:
        """Stop writing; keep what is on disk readable (see the module notes)."""
        if self.error is None:
            self.error = exc
            if self.on_error is not None:
                with contextlib.suppress(Exception):
                    self.on_error(exc)
        w = self._writer
        st = w.storage if w is not None else None
        # drain what is still queued: it cannot be written any more
        while True:
            try:
                item = self._queue.get_nowait()
            except queue.Empty:
                break
            if item is not _STOP and item[0] != "topic":
                self.dropped_after_error += 1
        if isinstance(st, FlushingMcapWriter):
            for attempt in range(4):  # the summary must fit too: give up chunks until it does
                try:
                    dropped = st.rewind_to_good() if attempt == 0 else st.drop_last_chunk()
                    for cid, n in dropped.items():
                        w.counts[cid] -= n
                        self.counts[self._topics[cid - 1]] -= n
                        self.dropped_after_error += n
                    for k, v in self.custom_data.items():
                        w.set_custom_data(k, v)
                    w.set_custom_data("flv_ros.write_error", f"{type(exc).__name__}: {exc}")
                    w.close()
                    break
                except BaseException:  # noqa: BLE001 - retry with one chunk less
                    with contextlib.suppress(OSError):
                        os.truncate(st.path, st.good_offset)
        elif st is not None:
            with contextlib.suppress(BaseException):
                w.close()
