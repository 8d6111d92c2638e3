"""Integrity digests: what binds a message to its tick and to the sender's values.

All digests are CRC-32s (:func:`zlib.crc32`) of a tag, the tick and the float64 bits of
the values, so they are deterministic (the same run gives the same bag) and a message
matches only if its tick and every value are the sender's, bit for bit.

* INS tick marker ``k`` (``/flv/ins/tick``, :mod:`flv_ros.wire.markers`):
  :func:`marker_digest`: ``crc26(rate) * 2**26 + crc26(angle)`` (one 26-bit half per
  topic, below 2**52: exact in the float64 of layout version 1 too), the CRC of the
  tick alone for a dropout.
* Command of tick ``k``: :func:`command_digest`, 26 bits of the CRC of (k, the pitch
  and yaw commands).
* Estimate of tick ``k``: :func:`estimate_digest`, the full CRC-32 of (k, t_k, the
  values).

The command's and the estimate's digests travel on their producers' tick markers
(``/flv/controller/tick``, ``/flv/estimator/tick``), not in the physical messages.

:func:`pair_ins_by_markers` is the consumers' pairing rule applied to recorded arrays
(the live capture and the bag scoring), so both pair the samples as the nodes do.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Sequence

import numpy as np

DIGEST_BITS = 26  # per topic; the two halves of the marker's vector.z (exact in float64)
_DIGEST_MASK = (1 << DIGEST_BITS) - 1
MARKER_Z_MAX = float(1 << (2 * DIGEST_BITS))
_TAG_RATE, _TAG_ANGLE, _TAG_NONE, _TAG_COMMAND, _TAG_ESTIMATE = 1, 2, 3, 4, 5
_DIGEST_FMT = struct.Struct("<Bqqdd")
_ESTIMATE_HEAD = struct.Struct("<Bqd")


def _crc(tag: int, k: int, s: int, a: float, b: float) -> int:
    return zlib.crc32(_DIGEST_FMT.pack(tag, k, s, a, b)) & _DIGEST_MASK


def estimate_digest(k: int, t: float, values: np.ndarray) -> int:
    """The digest of the estimate of tick ``k``: the CRC-32 (an integer < 2**32, exact in
    float64) of (tag, k, the float64 bits of ``t`` and of the values in their order)."""
    head = _ESTIMATE_HEAD.pack(_TAG_ESTIMATE, k, t)
    return zlib.crc32(np.ascontiguousarray(values, dtype="<f8").tobytes(), zlib.crc32(head))


def marker_digest(k: int, sample_k: int | None, rate: Sequence[float] | None = None,
                  angle: Sequence[float] | None = None) -> int:
    """``vector.z`` of marker ``k``: for a delivered sample stamped ``sample_k`` with
    (pitch, yaw) values ``rate`` and ``angle``, ``crc(rate) * 2**26 + crc(angle)``; for a
    dropout the CRC of the tick alone."""
    if sample_k is None:
        return _crc(_TAG_NONE, k, -1, 0.0, 0.0)
    return ((_crc(_TAG_RATE, k, sample_k, rate[0], rate[1]) << DIGEST_BITS)
            | _crc(_TAG_ANGLE, k, sample_k, angle[0], angle[1]))


def rate_matches(digest: int, k: int, sample_k: int, msg) -> bool:
    """Whether ``msg`` (y, z) is the ``/flv/ins/rate`` message marker ``k`` announces."""
    return digest >> DIGEST_BITS == _crc(_TAG_RATE, k, sample_k, msg.y, msg.z)


def angle_matches(digest: int, k: int, sample_k: int, msg) -> bool:
    """Whether ``msg`` (y, z) is the ``/flv/ins/angle`` message marker ``k`` announces."""
    return digest & _DIGEST_MASK == _crc(_TAG_ANGLE, k, sample_k, msg.y, msg.z)


def command_digest(k: int, command: Sequence[float]) -> int:
    """The digest of the command answering tick ``k``: the low 26 bits of the CRC-32 of
    (tag, k, the pitch and yaw commands' float64 bits)."""
    return _crc(_TAG_COMMAND, k, k, command[0], command[1])


def _half(digest: int, tag: int) -> int:
    return digest >> DIGEST_BITS if tag == _TAG_RATE else digest & _DIGEST_MASK


def pair_ins_by_markers(
    marker_k: Sequence[int], marker_x: Sequence[float], marker_y: Sequence[float],
    rate_k: Sequence[int], rate_values: np.ndarray,
    angle_k: Sequence[int], angle_values: np.ndarray, n: int, *,
    marker_z: Sequence[float] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(rate, angle) the INS delivered at ticks 0..n-1, paired by its tick markers.

    Plain arrays in arrival order: the markers' ticks (from their stamps), ``vector.x``
    and ``vector.y`` (and ``vector.z``, the digest); for the rate and the angle topic the
    stamp ticks and the (m, 2) pitch/yaw values.  With ``marker_z`` (the graph
    consumers' rule) a tick's marker is its first one that verifies: a dropout marker
    (``x`` 0) carrying its tick's digest, or a delivered one (``x`` 1) whose sample
    (stamp tick ``y``) is found, on each topic, as the next queued message of that stamp
    whose values match the digest's half; messages skipped over are dropped.  Without
    ``marker_z`` (bags recorded before the digest) a tick's first marker is taken and
    paired with the next queued message of the announced stamp.  Other markers are
    foreign and ignored.  NaN where no sample was delivered.
    """
    out = (np.full((n, 2), np.nan), np.full((n, 2), np.nan))
    topics = ((np.asarray(rate_k, dtype=np.int64), np.asarray(rate_values, dtype=float),
               _TAG_RATE),
              (np.asarray(angle_k, dtype=np.int64), np.asarray(angle_values, dtype=float),
               _TAG_ANGLE))
    pos = [0, 0]
    seen = np.zeros(n, dtype=bool)
    zs = [None] * len(marker_k) if marker_z is None else marker_z
    for k, x, y, z in zip(marker_k, marker_x, marker_y, zs, strict=True):
        k = int(k)
        if not 0 <= k < n or seen[k] or x not in (0.0, 1.0):
            continue
        if x != 1.0:
            if z is None or z == _crc(_TAG_NONE, k, -1, 0.0, 0.0):
                seen[k] = True
            continue
        s = int(y)
        for j, (ks, vals, tag) in enumerate(topics):
            p = pos[j]
            while p < ks.size and not (ks[p] == s and (
                    z is None or _half(int(z), tag) == _crc(tag, k, s, vals[p, 0], vals[p, 1]))):
                p += 1
            if p < ks.size:
                out[j][k] = vals[p]
                pos[j] = p + 1
                seen[k] = True
        if z is None:
            seen[k] = True
    return out
