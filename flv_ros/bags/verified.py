"""A bag's per-tick messages by the graph consumers' rules, in the bag's layout version.

Layout version 2 (today's, ``msg_schemas/topics.yaml``): the commands, estimates and INS
samples are vouched for by their producers' tick markers (:mod:`flv_ros.wire.markers`);
a tick's message is its first one a marker of the tick vouches for.  Bags of version 1
(digests inside the physical messages) and 0 (no digests) are read with
:mod:`flv_ros.wire.legacy`'s decoders, picked by the bag's own topic set and types
(:func:`layout_version`), so an old bag scores as it did when it was recorded.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from flv_ros import wire as m
from flv_ros.bags.reader import BagData, TopicData
from flv_ros.core.errors import InputError
from flv_ros.wire import legacy
from flv_ros.wire.nodes import INT64_ARRAY


def layout_version(bag: BagData) -> int:
    """2 if the bag has today's tick markers (``Int64MultiArray`` ``/flv/ins/tick`` or
    the controller's ``/flv/controller/tick``: version 2 or 3, which differ in the
    estimate's width only), else 1 (version 0 bags read as 1)."""
    ins = bag.topics.get(m.TOPIC_INS_TICK)
    if (ins is not None and ins.msgtype == INT64_ARRAY) or m.TOPIC_COMMAND_TICK in bag.topics:
        return 2
    return 1


def by_tick(ticks: np.ndarray, values: np.ndarray, n: int, topic: str) -> np.ndarray:
    """Rows of ticks 0..n-1 (first message of each tick); InputError naming the topic
    and the first tick if one is missing."""
    out = np.full((n, *values.shape[1:]), np.nan)
    seen = np.zeros(n, dtype=bool)
    for i, k in enumerate(ticks):
        if 0 <= k < n and not seen[k]:
            out[k] = values[i]
            seen[k] = True
    if not seen.all():
        missing = int(n - seen.sum())
        first = int(np.argmin(seen))
        raise InputError(f"{topic}: {missing} of {n} ticks missing (first: tick {first})",
                         source="bag")
    return out


def _columns(td: TopicData, width: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, width) values of an array topic (fields ``data[i]``) and which rows have
    exactly ``width`` finite values (shorter or longer messages are not)."""
    n = len(td)
    if n and not any(f"data[{i}]" in td.fields for i in range(width)):
        raise InputError(f"{td.name}: messages do not have {width} values", source="bag")
    cols = [td.fields.get(f"data[{i}]", np.full(n, np.nan)) for i in range(width)]
    values = np.column_stack(cols) if n else np.zeros((0, width))
    ok = np.isfinite(values).all(axis=1) if n else np.zeros(0, dtype=bool)
    for key in td.fields:
        if key.startswith("data[") and int(key[5:-1]) >= width:
            ok &= ~np.isfinite(td.fields[key])
    return values, ok


def array_rows(td: TopicData, width: int, *,
               verify: Callable[[np.ndarray], bool] | None = None) -> np.ndarray:
    """(n, width) values of a ``Float64MultiArray`` topic, keeping only the rows that
    form the tick sequence 0, 1, 2, ... (``data[1]`` = tick): well-formed, finite, each
    the next tick, and passing ``verify`` if given.  Foreign messages on the topic
    (wrong length, NaN, ticks out of sequence) are left out, as the graph's consumers
    leave them out."""
    values, ok = _columns(td, width)
    keep = []
    for i in np.flatnonzero(ok):
        row = values[i]
        if row[1] == len(keep) and (verify is None or verify(row)):
            keep.append(i)
    return values[keep]


def _marker_rows(bag: BagData, topic: str, size: int) -> np.ndarray:
    td = bag.topics.get(topic)
    if td is None or not len(td):
        return np.zeros((0, size), dtype=np.int64)
    values, ok = _columns(td, size)
    return values[ok].astype(np.int64)


def commands(bag: BagData, n: int, rate_hz: float) -> np.ndarray:
    """(n, 2) commands of ticks 0..n-1 by the plant's rule: version 2, the first of tick
    k a ``/flv/controller/tick`` marker vouches for; version 1, the first carrying its
    digest in ``vector.x``; version 0 (every ``x`` 0), the first."""
    td = bag.require(m.TOPIC_COMMAND)
    k = np.rint(td.stamp_ns * rate_hz / 1e9).astype(np.int64)
    v = np.column_stack([td.fields["vector.y"], td.fields["vector.z"]])
    x = np.asarray(td.fields["vector.x"], dtype=float)
    if layout_version(bag) == 2:
        ok = m.verified_by_markers(k, [m.command_digest(int(a), b) for a, b in zip(k, v,
                                                                                  strict=True)],
                                   _marker_rows(bag, m.TOPIC_COMMAND_TICK, 2))
        k, v = k[ok], v[ok]
    elif np.any(x != 0.0):
        ok = np.array([legacy.v1_command_verifies(int(a), xi, b[0], b[1])
                       for a, b, xi in zip(k, v, x, strict=True)], dtype=bool)
        k, v = k[ok], v[ok]
    return by_tick(k, v, n, m.TOPIC_COMMAND)


def estimates(bag: BagData, n: int, rate_hz: float) -> np.ndarray:
    """(n, ESTIMATE_SIZE) estimates of ticks 0..n-1 in today's layout, by the
    controller's rule of the bag's version: with tick markers (version 3, and version 2
    with its 25-value estimates, converted by :func:`flv_ros.wire.legacy.
    v2_estimate_to_current`), the first of tick k an ``/flv/estimator/tick`` marker
    vouches for; version 1, the first carrying its digest at data[2]; version 0, the
    tick sequence of well-formed messages (the older two converted by
    :func:`flv_ros.wire.legacy.v1_estimate_to_current`)."""
    td = bag.require(m.TOPIC_ESTIMATE)
    if layout_version(bag) == 2:
        width = (m.ESTIMATE_SIZE if f"data[{m.ESTIMATE_SIZE - 1}]" in td.fields
                 else legacy.V2_ESTIMATE_SIZE)
        values, ok = _columns(td, width)
        rows = values[ok]
        if len(rows):
            rows = rows[[not m.estimate_problem(r, rate_hz, width) for r in rows]]
        k = np.array([m.estimate_tick(r, rate_hz) for r in rows], dtype=np.int64)
        good = m.verified_by_markers(
            k, [m.estimate_digest_of(int(a), r) for a, r in zip(k, rows, strict=True)],
            _marker_rows(bag, m.TOPIC_ESTIMATE_TICK, 2))
        out = by_tick(k[good], rows[good], n, m.TOPIC_ESTIMATE)
        if width == m.ESTIMATE_SIZE:
            return out
        return np.array([legacy.v2_estimate_to_current(r) for r in out]).reshape(
            n, m.ESTIMATE_SIZE)
    rows = np.zeros((0, legacy.V1_ESTIMATE_SIZE))
    if f"data[{legacy.V1_ESTIMATE_SIZE - 1}]" in td.fields:
        rows = array_rows(td, legacy.V1_ESTIMATE_SIZE, verify=legacy.v1_estimate_verifies)
    if not len(rows):
        rows = array_rows(td, legacy.V0_ESTIMATE_SIZE)
    rows = by_tick(rows[:, 1].astype(np.int64), rows, n, m.TOPIC_ESTIMATE)
    return np.array([legacy.v1_estimate_to_current(r) for r in rows]).reshape(
        n, m.ESTIMATE_SIZE)


def ins_per_tick(bag: BagData, n: int, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """(rate, angle) the INS delivered at ticks 0..n-1, paired by its tick markers.

    The graph consumers' rule (:func:`flv_ros.wire.digest.pair_ins_by_markers`): a
    tick's marker is its first one whose digest verifies, and its sample the queued
    message of the announced stamp whose values match; version 1 markers are
    ``Vector3Stamped`` (:func:`flv_ros.wire.legacy.v1_marker_of`); bags of version 0
    (every digest 0) take a tick's first marker.  NaN where none was delivered.
    """
    rate, angle = bag.require(m.TOPIC_INS_RATE), bag.require(m.TOPIC_INS_ANGLE)
    markers = bag.topics[m.TOPIC_INS_TICK]

    def ticks(td: TopicData) -> np.ndarray:
        return np.rint(td.stamp_ns * rate_hz / 1e9).astype(np.int64)

    def values(td: TopicData) -> np.ndarray:
        return np.column_stack([td.fields["vector.y"], td.fields["vector.z"]])

    if markers.msgtype == INT64_ARRAY:
        mk = _marker_rows(bag, m.TOPIC_INS_TICK, m.INS_MARKER_SIZE)
        k, x, y, z = mk[:, 0], (mk[:, 1] >= 0).astype(float), mk[:, 1], mk[:, 2]
    else:
        k, x, y = ticks(markers), markers.fields["vector.x"], markers.fields["vector.y"]
        z = np.asarray(markers.fields["vector.z"], dtype=float)
    digests = z if np.any(z != 0) else None  # version 0: first-marker rule
    return m.pair_ins_by_markers(k, x, y, ticks(rate), values(rate), ticks(angle),
                                 values(angle), n, marker_z=digests)
