"""Decoders of layout versions 2 and 1: bags recorded before today's estimate layout.

Layout version 2 had today's tick markers; its ``/flv/estimator/modes`` carried 4
quantities per plane and mode (t, then ``omega_hat, amplitude, snr_db, lock`` x 3 per
plane, 25 values), ``omega_hat`` being the sub-band estimate: read today, it is both
``omega_hat`` and ``omega_subband``, and ``acquired`` is 0 (those bags do not say; the
frequency a ``proposed`` run acted at is on their ``/flv/controller/frequency_in_use``).

Layout version 1 (``msg_schemas/topics.yaml`` version 1) put integrity data inside the
physical messages; version 0 bags predate even that.  The bag scoring
(:mod:`flv_ros.bags.result`) and the replay (:mod:`flv_ros.bags.upgrade`) pick these
decoders by the bag's own topic set and types, so an old bag scores and replays as it
did:

* ``/flv/ins/tick`` was a ``Vector3Stamped`` stamped t_k: ``x`` 1 (sample delivered) or
  0 (dropout), ``y`` the sample's tick (-1: none), ``z`` the digest
  (:func:`flv_ros.wire.digest.marker_digest`, exact in float64; version 0: the INS's
  sample count);
* ``/flv/controller/command`` carried its digest in ``vector.x``
  (:func:`flv_ros.wire.digest.command_digest`; version 0: 0);
* ``/flv/estimator/modes`` had the header ``(t, k, digest)`` and 13 fields per plane
  (the current 12 and ``rejected``, a count now on ``/diagnostics``); version 0 the
  header ``(t, k)``.
"""

from __future__ import annotations

import math

import numpy as np

from flv_ros.wire.digest import MARKER_Z_MAX, command_digest, estimate_digest
from flv_ros.wire.layouts import ESTIMATE_OFFSET, ESTIMATE_SIZE, NF_ESTIMATE, estimate_slice
from flv_ros.wire.topics import TOPIC_ESTIMATE, stamp_ns_to_tick

V2_ESTIMATE_QUANTITIES = ("omega_hat", "amplitude", "snr_db", "lock")
V2_ESTIMATE_FIELDS = tuple(f"{q}{j}" for q in V2_ESTIMATE_QUANTITIES for j in (1, 2, 3))
V2_NF_ESTIMATE = len(V2_ESTIMATE_FIELDS)
V2_ESTIMATE_SIZE = 1 + 2 * V2_NF_ESTIMATE  # 25: (t) and 12 fields per plane
V1_ESTIMATE_HEADER = ("t", "k", "digest")
V1_ESTIMATE_FIELDS = (*V2_ESTIMATE_FIELDS, "rejected")
V1_NF_ESTIMATE = len(V1_ESTIMATE_FIELDS)
V1_ESTIMATE_SIZE = len(V1_ESTIMATE_HEADER) + 2 * V1_NF_ESTIMATE  # 29
V0_ESTIMATE_SIZE = V1_ESTIMATE_SIZE - 1  # 28: no digest
# column names of the version 1, 0 and 2 estimates (CSV export): header, then plane.field
LEGACY_ARRAY_LAYOUTS = {TOPIC_ESTIMATE: ((V1_ESTIMATE_HEADER, V1_ESTIMATE_FIELDS),
                                     (V1_ESTIMATE_HEADER[:2], V1_ESTIMATE_FIELDS),
                                     (("t",), V2_ESTIMATE_FIELDS))}


def v1_estimate_verifies(d: np.ndarray) -> bool:
    """Whether a version-1 estimate (29 values) carries the digest of its tick and
    values at data[2] (the version-1 controller's rule)."""
    d = np.asarray(d, dtype=float)
    if d.size != V1_ESTIMATE_SIZE or not np.isfinite(d).all():
        return False
    k = d[1]
    if not (k == math.floor(k) and 0 <= k < 2**62):
        return False
    return float(d[2]) == estimate_digest(int(k), float(d[0]), d[3:])


def v1_estimate_offset(size: int) -> int:
    """``data_offset`` of a version-1 (29) or version-0 (28) estimate (ValueError else)."""
    if size in (V1_ESTIMATE_SIZE, V0_ESTIMATE_SIZE):
        return size - 2 * V1_NF_ESTIMATE
    raise ValueError(f"estimate message has {size} values, expected {ESTIMATE_SIZE} "
                     f"(or {V1_ESTIMATE_SIZE}/{V0_ESTIMATE_SIZE} in bags of layout "
                     "version 1/0)")


def v2_estimate_to_current(d: np.ndarray) -> np.ndarray:
    """A version-2 estimate's data (25 values) in the current layout: each value bit for
    bit, its ``omega_hat`` as both ``omega_hat`` and ``omega_subband``, ``acquired`` 0."""
    d = np.asarray(d, dtype=float)
    if d.size != V2_ESTIMATE_SIZE:
        raise ValueError(f"estimate message has {d.size} values, expected {ESTIMATE_SIZE} "
                         f"(or {V2_ESTIMATE_SIZE} in bags of layout version 2)")
    a = d[1:].reshape(2, V2_NF_ESTIMATE)
    out = np.zeros(ESTIMATE_SIZE)
    out[0] = d[0]
    b = out[ESTIMATE_OFFSET:].reshape(2, NF_ESTIMATE)
    for i, q in enumerate(V2_ESTIMATE_QUANTITIES):
        b[:, estimate_slice(q)] = a[:, 3 * i:3 * i + 3]
    b[:, estimate_slice("omega_subband")] = a[:, 0:3]
    return out


def v1_estimate_to_current(d: np.ndarray) -> np.ndarray:
    """A version-1 or -0 estimate's data in the current layout (via version 2:
    ``rejected`` dropped)."""
    d = np.asarray(d, dtype=float)
    a = d[v1_estimate_offset(d.size):].reshape(2, V1_NF_ESTIMATE)
    v2 = np.empty(V2_ESTIMATE_SIZE)
    v2[0] = d[0]
    v2[1:] = a[:, :V2_NF_ESTIMATE].ravel()
    return v2_estimate_to_current(v2)


def v1_marker_of(ns: int, x: float, y: float, z: float,
                 rate_hz: float) -> tuple[int, int | None, int] | None:
    """(tick, sample tick or None, digest) of a version-1 ``Vector3Stamped`` marker
    (stamp ``ns``); None if malformed."""
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)) \
            or x not in (0.0, 1.0) or not 0.0 <= z < MARKER_Z_MAX or z != math.floor(z):
        return None
    k = stamp_ns_to_tick(ns, rate_hz)
    if x == 0.0:
        return k, None, int(z)
    if y != math.floor(y) or y < 0 or y > k:
        return None
    return k, int(y), int(z)


def v1_command_verifies(k: int, x: float, y: float, z: float) -> bool:
    """Whether a version-1 command (``vector.x`` the digest) verifies for tick ``k``."""
    return x == command_digest(int(k), (y, z))
