"""The tick-marker topics: the integrity data of the loop, off the physical topics.

Each producer of a physical per-tick topic publishes, after that tick's messages, a
marker (``std_msgs/Int64MultiArray``, one dimension whose label names the entries) that
binds the tick to the exact values it sent (:mod:`flv_ros.wire.digest`), so a consumer
tells the producer's message from a foreign one stamped with the same tick:

* ``/flv/ins/tick`` = ``[k, sample_k, digest]``: the INS's tick ``k``; ``sample_k`` the
  tick of the sample it put on ``/flv/ins/rate`` and ``/flv/ins/angle`` (``k -
  latency``; the previous sample's tick when the sensor is stuck), or -1 for a dropout;
  ``digest`` = :func:`flv_ros.wire.digest.marker_digest` (``crc26(rate) 2**26 +
  crc26(angle)``, or the CRC of the tick alone for a dropout).  It also clocks the
  estimator and the controller.
* ``/flv/estimator/tick`` = ``[k, digest]``: the estimate of tick ``k``
  (:func:`flv_ros.wire.layouts.estimate_digest_of`).
* ``/flv/controller/tick`` = ``[k, digest]``: the command of tick ``k``
  (:func:`flv_ros.wire.digest.command_digest`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from flv_ros.wire.digest import MARKER_Z_MAX, marker_digest
from flv_ros.wire.layouts import ArrayLayout
from flv_ros.wire.topics import TOPIC_COMMAND_TICK, TOPIC_ESTIMATE_TICK, TOPIC_INS_TICK

INS_MARKER_FIELDS = ("k", "sample_k (-1: dropout)", "digest of rate and angle")
ESTIMATE_MARKER_FIELDS = ("k", "digest of /flv/estimator/modes k")
COMMAND_MARKER_FIELDS = ("k", "digest of /flv/controller/command k")


def marker_layout(fields: Sequence[str]) -> ArrayLayout:
    """One dimension labelled ``[field, field, ...]`` over the marker's values."""
    return ArrayLayout(((f"[{', '.join(fields)}]", len(fields), len(fields)),), 0)


INS_MARKER_LAYOUT = marker_layout(INS_MARKER_FIELDS)
ESTIMATE_MARKER_LAYOUT = marker_layout(ESTIMATE_MARKER_FIELDS)
COMMAND_MARKER_LAYOUT = marker_layout(COMMAND_MARKER_FIELDS)
INS_MARKER_SIZE = len(INS_MARKER_FIELDS)
# the markers' column names (CSV export)
MARKER_COLUMNS = {TOPIC_INS_TICK: ("k", "sample_k", "digest"),
                  TOPIC_ESTIMATE_TICK: ("k", "digest"), TOPIC_COMMAND_TICK: ("k", "digest")}
TICK_MARKER_SIZE = 2  # the estimator's and the controller's markers


def ins_marker_ints(k: int, sample_k: int | None, rate: Sequence[float] | None = None,
                    angle: Sequence[float] | None = None) -> tuple[int, int, int]:
    """``(k, sample_k, digest)`` of INS marker ``k`` announcing the (pitch, yaw) ``rate``
    and ``angle`` samples stamped ``sample_k`` (None: dropout, ``sample_k`` -1)."""
    if sample_k is None:
        return k, -1, marker_digest(k, None)
    return k, sample_k, marker_digest(k, sample_k, rate, angle)


def ins_marker_checked(k: int, s: int, z: int) -> tuple[int, int | None, int] | None:
    """(tick, sample tick or None, digest) of an INS marker's three values; None if
    malformed (a negative tick, a sample tick not in [-1, k], a digest out of range)."""
    k, s, z = int(k), int(s), int(z)
    if k < 0 or not 0 <= z < MARKER_Z_MAX or not -1 <= s <= k:
        return None
    return k, (None if s < 0 else s), z


def ins_marker_of(d: np.ndarray | None) -> tuple[int, int | None, int] | None:
    """:func:`ins_marker_checked` of an INS marker's data; None if not 3 values."""
    if d is None or d.size != INS_MARKER_SIZE:
        return None
    return ins_marker_checked(*d)


def tick_marker_checked(k: int, z: int) -> tuple[int, int] | None:
    """(tick, digest) of an estimator or controller marker's two values; None if one is
    negative."""
    if k < 0 or z < 0:
        return None
    return int(k), int(z)


def tick_marker_of(d: np.ndarray | None) -> tuple[int, int] | None:
    """(tick, digest) of an estimator or controller marker's data; None if malformed."""
    if d is None or d.size != TICK_MARKER_SIZE:
        return None
    return tick_marker_checked(d[0], d[1])


def marker_rows(data: Sequence[np.ndarray] | np.ndarray, size: int) -> np.ndarray:
    """(m, size) int64 rows of recorded marker data, malformed ones dropped."""
    rows = [np.asarray(r) for r in data]
    rows = [r for r in rows if r.size == size]
    return np.array(rows, dtype=np.int64).reshape(-1, size)


def verified_by_markers(ticks: Sequence[int], digests: Sequence[int],
                        markers: np.ndarray) -> np.ndarray:
    """Which messages (their ticks and digests) a marker ``[k, digest]`` of
    ``markers`` (m, 2) vouches for: the consumers' rule applied to recorded arrays."""
    pairs = {(int(a), int(b)) for a, b in np.asarray(markers, dtype=np.int64).reshape(-1, 2)}
    return np.array([(int(k), int(d)) in pairs for k, d in zip(ticks, digests, strict=True)],
                    dtype=bool)
