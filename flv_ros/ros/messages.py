"""Conversions between the core's dataclasses and the standard messages of the contract.

The topic contract (names, types, field meanings) is ``msg_schemas/topics.yaml``; this
module holds the same names as constants (``TOPIC_*``) and the only code that packs and
unpacks message fields.  Everything is float64 and copied verbatim, so a value survives a
message round trip bit for bit: the graph adds nothing to the numerics.

Stamps.  Every sample message is stamped with the simulation time of the sample it
describes, ``t_k = k / rate_hz`` (integer nanoseconds, :func:`tick_to_stamp_ns`), in both
timing modes; the plant publishes the same time on ``/clock``.  A receiver recovers the
tick with :func:`stamp_ns_to_tick` and the core's float time with :func:`tick_time`,
which is computed exactly as :class:`flv_ros.core.plant.Plant` computes it.

Axis conventions (REP 103): a per-plane scalar pair travels in a ``Vector3`` as
``y = pitch``, ``z = yaw`` (``x`` = roll, unused, 0).  The two bundles that carry many
values per tick (plant truth, estimator output) are ``std_msgs/Float64MultiArray``
with a (plane, field) layout; their first ``layout.data_offset`` values are the sample
header (time t_k in s and tick k as float64, exact below 2**53; the estimate also its
digest, :func:`estimate_digest`).  One message per hop
and tick keeps the multi-process loop fast (each message costs tens of microseconds).
"""

from __future__ import annotations

import array
import math
import struct
import zlib
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

from flv_ros.core.estimator import EstimatorOutput
from flv_ros.core.plant import PlantTruth

PLANES = ("pitch", "yaw")
FRAME_ID = "flv_body"  # body frame of the vehicle, x forward, y/z pitch/yaw axes

TOPIC_CLOCK = "/clock"
TOPIC_DIAGNOSTICS = "/diagnostics"
TOPIC_TRUTH = "/flv/plant/truth"
TOPIC_DEFLECTION = "/flv/plant/deflection"
TOPIC_INS_RATE = "/flv/ins/rate"
TOPIC_INS_ANGLE = "/flv/ins/angle"
TOPIC_ESTIMATE = "/flv/estimator/modes"
TOPIC_COMMAND = "/flv/controller/command"
TOPIC_INS_TICK = "/flv/ins/tick"
TOPIC_FREQUENCY_IN_USE = "/flv/controller/frequency_in_use"


# ------------------------------------------------------------------ time and stamps
def tick_to_stamp_ns(k: int, rate_hz: float) -> int:
    """Stamp (ns) of tick ``k``: ``round(k 1e9 / rate_hz)``."""
    return int(round(k * 1e9 / rate_hz))


def stamp_ns_to_tick(ns: int, rate_hz: float) -> int:
    """Tick of a stamp (ns), the inverse of :func:`tick_to_stamp_ns`."""
    return int(round(ns * rate_hz / 1e9))


def tick_time(k: int, rate_hz: float) -> float:
    """The core's float time of tick ``k`` (s), exactly ``k * (1.0 / rate_hz)`` as the plant."""
    return k * (1.0 / float(rate_hz))


def time_msg(ns: int) -> Time:
    """``builtin_interfaces/Time`` of ``ns`` nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def stamp_ns(msg) -> int:
    """Stamp of a stamped message (ns)."""
    s = msg.header.stamp
    return s.sec * 1_000_000_000 + s.nanosec


def clock_msg(ns: int) -> Clock:
    return Clock(clock=time_msg(ns))


def _vec_yz(pitch: float, yaw: float) -> Vector3:
    return Vector3(x=0.0, y=float(pitch), z=float(yaw))


def planes_stamped(stamp: Time, pair: Sequence[float]) -> Vector3Stamped:
    """A (pitch, yaw) pair as ``Vector3Stamped`` ``y = pitch, z = yaw``."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME_ID
    msg.vector = _vec_yz(pair[0], pair[1])
    return msg


def planes_of(msg: Vector3Stamped) -> np.ndarray:
    """(pitch, yaw) of a ``y = pitch, z = yaw`` message."""
    return np.array((msg.vector.y, msg.vector.z))


# ------------------------------------------------------------------ plant truth
# /flv/plant/truth: std_msgs/Float64MultiArray.  data[0:TRUTH_OFFSET] is the sample
# header (t_k s, k, flight time s); then a (plane, field) array, fields TRUTH_FIELDS.
TRUTH_HEADER = ("t", "k", "flight_time")
TRUTH_FIELDS = (
    "alpha", "q", "theta", "g1", "g2", "g3", "g1_dot", "g2_dot", "g3_dot",
    "omega1", "omega2", "omega3", "sigma1", "sigma2", "sigma3", "delta", "delta_rate", "wind",
)
TRUTH_OFFSET = len(TRUTH_HEADER)
NF_TRUTH = len(TRUTH_FIELDS)


def _layout(offset: int, n_fields: int) -> MultiArrayLayout:
    return MultiArrayLayout(
        dim=[MultiArrayDimension(label="plane", size=2, stride=2 * n_fields),
             MultiArrayDimension(label="field", size=n_fields, stride=n_fields)],
        data_offset=offset,
    )


_TRUTH_LAYOUT = _layout(TRUTH_OFFSET, NF_TRUTH)


def _f64(values: np.ndarray) -> array.array:
    """float64 values as ``array.array('d')``: rclpy takes it without a per-element check."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def truth_message(truth: PlantTruth) -> Float64MultiArray:
    """The ``/flv/plant/truth`` message of one tick (layout: :data:`TRUTH_FIELDS`)."""
    return Float64MultiArray(layout=_TRUTH_LAYOUT, data=_f64(truth_values(truth)))


def _data(msg: Float64MultiArray | np.ndarray) -> np.ndarray:
    if isinstance(msg, np.ndarray):
        return msg
    d = msg.data
    return np.frombuffer(d, dtype=np.float64) if isinstance(d, array.array) \
        else np.asarray(d, dtype=float)


def array_tick(msg: Float64MultiArray) -> int:
    """Tick ``k`` of a sample array message (data[1])."""
    return int(msg.data[1])


def array_problem(msg: Float64MultiArray | np.ndarray, size: int) -> str:
    """Why a sample array (a message or its data) is unusable: ``shape`` (wrong length),
    ``nonfinite`` (NaN/Inf in the header or the values), or ``""`` when well formed."""
    d = _data(msg)
    if d.size != size:
        return "shape"
    if not np.isfinite(d).all():
        return "nonfinite"
    t, k = d[0], d[1]
    if k != math.floor(k) or k < 0 or t < 0:
        return "shape"
    return ""


def truth_from_message(msg: Float64MultiArray | np.ndarray) -> PlantTruth:
    """Rebuild the :class:`PlantTruth` of a ``/flv/plant/truth`` message (or its data),
    bit for bit."""
    d = _data(msg)
    if d.size != TRUTH_OFFSET + 2 * NF_TRUTH:
        raise ValueError(f"truth message has {d.size} values, expected "
                         f"{TRUTH_OFFSET + 2 * NF_TRUTH}")
    a = d[TRUTH_OFFSET:].reshape(2, NF_TRUTH)
    return PlantTruth(
        k=int(d[1]), t=float(d[0]), flight_time=float(d[2]),
        rigid=a[:, 0:3].copy(), g=a[:, 3:6].copy(), g_dot=a[:, 6:9].copy(),
        omega=a[:, 9:12].copy(), sigma=a[:, 12:15].copy(),
        delta=a[:, 15].copy(), delta_rate=a[:, 16].copy(), wind=a[:, 17].copy(),
    )


# ------------------------------------------------------------------ estimator
# /flv/estimator/modes: std_msgs/Float64MultiArray.  data[0:3] = (t_k s, k, digest) of
# the tick; then a (plane, field) array, fields ESTIMATE_FIELDS.  The digest
# (:func:`estimate_digest`) binds the message to its tick and to its values, so the
# controller tells the estimator's estimate from a foreign message stamped with the
# same tick.  Bags recorded before the digest carry the legacy layout: data[0:2] =
# (t_k, k), then the same array (``LEGACY_ESTIMATE_*``).
ESTIMATE_HEADER = ("t", "k", "digest")
ESTIMATE_FIELDS = (
    "omega_hat1", "omega_hat2", "omega_hat3", "amplitude1", "amplitude2", "amplitude3",
    "snr_db1", "snr_db2", "snr_db3", "lock1", "lock2", "lock3", "rejected",
)
ESTIMATE_OFFSET = len(ESTIMATE_HEADER)
NF_ESTIMATE = len(ESTIMATE_FIELDS)
ESTIMATE_SIZE = ESTIMATE_OFFSET + 2 * NF_ESTIMATE
ESTIMATE_DIGEST = 2  # index of the digest in data
LEGACY_ESTIMATE_OFFSET = 2  # bags recorded before the digest: data[0:2] = (t_k, k)
LEGACY_ESTIMATE_SIZE = LEGACY_ESTIMATE_OFFSET + 2 * NF_ESTIMATE
_ESTIMATE_LAYOUT = _layout(ESTIMATE_OFFSET, NF_ESTIMATE)
_TAG_ESTIMATE = 5
_ESTIMATE_HEAD = struct.Struct("<Bqd")


def estimate_digest(k: int, t: float, values: np.ndarray) -> int:
    """``data[2]`` of the estimate of tick ``k``: the CRC-32 (an integer < 2**32, exact in
    float64) of (tag, k, the float64 bits of ``t`` and of the 2 x 13 values in their
    order), so a message verifies only if its tick, its time and every value are those
    the digest was computed from, bit for bit."""
    head = _ESTIMATE_HEAD.pack(_TAG_ESTIMATE, k, t)
    return zlib.crc32(np.ascontiguousarray(values, dtype="<f8").tobytes(), zlib.crc32(head))


def estimate_verifies(msg: Float64MultiArray | np.ndarray) -> bool:
    """Whether an estimate (message or data) has the current layout and carries the
    digest of its own tick, time and values (the controller's rule for taking it)."""
    d = _data(msg)
    if d.size != ESTIMATE_SIZE:
        return False
    k = d[1]
    if not (math.isfinite(k) and k == math.floor(k) and 0 <= k < 2**62):
        return False
    return float(d[ESTIMATE_DIGEST]) == estimate_digest(int(k), float(d[0]),
                                                        d[ESTIMATE_OFFSET:])


def estimate_offset(size: int) -> int:
    """``data_offset`` of an estimate of ``size`` values: the current or the legacy layout
    (ValueError for any other size)."""
    if size == ESTIMATE_SIZE:
        return ESTIMATE_OFFSET
    if size == LEGACY_ESTIMATE_SIZE:
        return LEGACY_ESTIMATE_OFFSET
    raise ValueError(f"estimate message has {size} values, expected {ESTIMATE_SIZE} "
                     f"(or {LEGACY_ESTIMATE_SIZE} before the digest)")


def upgraded_estimate(d: np.ndarray) -> np.ndarray:
    """A legacy estimate's data (no digest) in the current layout, with its digest."""
    d = np.asarray(d, dtype=float)
    if d.size != LEGACY_ESTIMATE_SIZE:
        raise ValueError(f"legacy estimate has {d.size} values, expected "
                         f"{LEGACY_ESTIMATE_SIZE}")
    out = np.empty(ESTIMATE_SIZE)
    out[0:2] = d[0:2]
    out[ESTIMATE_OFFSET:] = d[LEGACY_ESTIMATE_OFFSET:]
    out[ESTIMATE_DIGEST] = estimate_digest(int(d[1]), float(d[0]), out[ESTIMATE_OFFSET:])
    return out


def estimate_message(sample_t: float, k: int, outs: Sequence[EstimatorOutput]) -> Float64MultiArray:
    """The ``/flv/estimator/modes`` message of both planes' outputs at tick ``k``."""
    return Float64MultiArray(layout=_ESTIMATE_LAYOUT,
                             data=_f64(estimate_values(sample_t, k, outs)))


def estimator_outputs_from(msg: Float64MultiArray | np.ndarray) -> list[EstimatorOutput]:
    """Rebuild both planes' :class:`EstimatorOutput` (read-only arrays), bit for bit, from
    an estimate of the current layout (or the legacy one, without the digest)."""
    d = _data(msg)
    off = estimate_offset(d.size)
    if d.flags.writeable:  # a message's own buffer: copy (a decoded one is read-only)
        d = d.copy()
        d.flags.writeable = False
    a = d[off:].reshape(2, NF_ESTIMATE)
    outs = []
    for i in (0, 1):
        lock = a[i, 9:12] > 0.5
        lock.flags.writeable = False
        outs.append(EstimatorOutput(a[i, 0:3], a[i, 3:6], lock, a[i, 6:9],
                                    rejected=int(a[i, 12])))
    return outs


# ------------------------------------------------------------------ INS tick marker
# /flv/ins/tick: geometry_msgs/Vector3Stamped, one per tick the INS handled, published
# after that tick's rate and angle messages.  header.stamp = t_k of the tick (the truth
# tick the INS measured); vector.x = 1.0 when a sample went out on /flv/ins/rate and
# /flv/ins/angle for this tick, 0.0 when none did (dropout); vector.y = tick of that
# sample's stamp (k - latency; the previous sample's tick when the sensor is stuck;
# -1 when none); vector.z = the tick's digest (:func:`marker_digest`): an integer that
# binds the marker to the exact rate and angle messages it announces, so a consumer
# tells the INS's sample from a foreign message with the same stamp.
DIGEST_BITS = 26  # per topic; the two halves of vector.z (exact in float64)
_DIGEST_MASK = (1 << DIGEST_BITS) - 1
_TAG_RATE, _TAG_ANGLE, _TAG_NONE = 1, 2, 3
_DIGEST_FMT = struct.Struct("<Bqqdd")


def _crc(tag: int, k: int, s: int, a: float, b: float) -> int:
    return zlib.crc32(_DIGEST_FMT.pack(tag, k, s, a, b)) & _DIGEST_MASK


def marker_digest(k: int, sample_k: int | None, rate: Sequence[float] | None = None,
                  angle: Sequence[float] | None = None) -> int:
    """``vector.z`` of marker ``k``: for a delivered sample stamped ``sample_k`` with
    (pitch, yaw) values ``rate`` and ``angle``, ``crc(rate) * 2**26 + crc(angle)`` (26-bit
    CRC-32 of the tick, the sample tick and the two values' bits, one per topic); for a
    dropout the CRC of the tick alone.  Deterministic (the same run gives the same bag),
    and a message of either topic matches its half only if its stamp and both values are
    the INS's, bit for bit."""
    if sample_k is None:
        return _crc(_TAG_NONE, k, -1, 0.0, 0.0)
    return ((_crc(_TAG_RATE, k, sample_k, rate[0], rate[1]) << DIGEST_BITS)
            | _crc(_TAG_ANGLE, k, sample_k, angle[0], angle[1]))


def rate_matches(digest: int, k: int, sample_k: int, msg: Stamped3) -> bool:
    """Whether ``msg`` is the ``/flv/ins/rate`` message marker ``k`` (digest) announces."""
    return digest >> DIGEST_BITS == _crc(_TAG_RATE, k, sample_k, msg.y, msg.z)


def angle_matches(digest: int, k: int, sample_k: int, msg: Stamped3) -> bool:
    """Whether ``msg`` is the ``/flv/ins/angle`` message marker ``k`` (digest) announces."""
    return digest & _DIGEST_MASK == _crc(_TAG_ANGLE, k, sample_k, msg.y, msg.z)


# ------------------------------------------------------------------ controller
_TAG_COMMAND = 4


def command_digest(k: int, command: Sequence[float]) -> int:
    """``vector.x`` of the command answering tick ``k``: the low 26 bits of the CRC-32 of
    (tag, k, the pitch and yaw commands' float64 bits), so the plant tells the
    controller's command from a foreign message stamped with the same tick."""
    return _crc(_TAG_COMMAND, k, k, command[0], command[1])


def tick_marker(k: int, rate_hz: float, sample_k: int | None,
                rate: Vector3Stamped | None = None,
                angle: Vector3Stamped | None = None) -> Vector3Stamped:
    """Marker ``k`` announcing the (rate, angle) messages stamped ``sample_k`` (None: dropout)."""
    msg = Vector3Stamped()
    msg.header.stamp = time_msg(tick_to_stamp_ns(k, rate_hz))
    msg.header.frame_id = FRAME_ID
    if sample_k is None:
        msg.vector = Vector3(x=0.0, y=-1.0, z=float(marker_digest(k, None)))
    else:
        z = marker_digest(k, sample_k, (rate.vector.y, rate.vector.z),
                          (angle.vector.y, angle.vector.z))
        msg.vector = Vector3(x=1.0, y=float(sample_k), z=float(z))
    return msg


_Z_MAX = float(1 << (2 * DIGEST_BITS))


def marker_of(msg: Stamped3, rate_hz: float) -> tuple[int, int | None, int] | None:
    """(tick, sample tick or None, digest) of a marker; None if the marker is malformed."""
    x, y, z = msg.x, msg.y, msg.z
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z)) \
            or x not in (0.0, 1.0) or not 0.0 <= z < _Z_MAX or z != math.floor(z):
        return None
    k = stamp_ns_to_tick(msg.ns, rate_hz)
    if x == 0.0:
        return k, None, int(z)
    if y != math.floor(y) or y < 0 or y > k:
        return None
    return k, int(y), int(z)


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
    foreign and ignored.  NaN where no sample was delivered.  Used by the live capture
    and by the bag scoring, so both pair the samples the same way.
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


def _half(digest: int, tag: int) -> int:
    return digest >> DIGEST_BITS if tag == _TAG_RATE else digest & _DIGEST_MASK


# ------------------------------------------------------------------ serialized messages
# The nodes publish and take the loop topics as serialized messages (``publish(bytes)``,
# subscriptions with ``raw=True``): the standard types, encoded here in CDR (little
# endian, ROS 2's wire format), which skips rclpy's per-field conversion to and from
# Python message objects.  The bytes are exactly what rclpy would send for the same
# message (padding zeroed); ``tests/test_topics_contract.py`` checks every encoder and
# decoder against rclpy's own serialization.  Any other encoding a foreign publisher
# may use (big endian, XCDR2) is decoded by rclpy.
_ENCAP_LE = b"\x00\x01\x00\x00"
_FRAME = FRAME_ID.encode() + b"\x00"
_V3S = struct.Struct(f"<4siII{len(_FRAME)}s{(-(12 + len(_FRAME))) % 8}xddd")
_CLOCK = struct.Struct("<4siI")
_U32 = struct.Struct("<I")
_IIU = struct.Struct("<iII")
_DDD = struct.Struct("<ddd")


class Stamped3:
    """A decoded ``geometry_msgs/Vector3Stamped``: stamp (ns) and the vector."""

    __slots__ = ("ns", "x", "y", "z")

    def __init__(self, ns: int, x: float, y: float, z: float):
        self.ns, self.x, self.y, self.z = ns, x, y, z

    def finite(self) -> bool:
        return math.isfinite(self.x) and math.isfinite(self.y) and math.isfinite(self.z)


def v3_cdr(ns: int, x: float, y: float, z: float) -> bytes:
    """Serialized ``Vector3Stamped`` (frame ``FRAME_ID``) stamped ``ns``."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return _V3S.pack(_ENCAP_LE, sec, nanosec, len(_FRAME), _FRAME, x, y, z)


def v3_from_cdr(raw: bytes) -> Stamped3 | None:
    """Decode a serialized ``Vector3Stamped``; None if it is not one."""
    try:
        if raw[:2] != b"\x00\x01":
            from rclpy.serialization import deserialize_message

            msg = deserialize_message(raw, Vector3Stamped)
            v = msg.vector
            return Stamped3(stamp_ns(msg), v.x, v.y, v.z)
        sec, nanosec, n = _IIU.unpack_from(raw, 4)
        rel = 12 + n
        x, y, z = _DDD.unpack_from(raw, 4 + rel + (-rel) % 8)
        return Stamped3(sec * 1_000_000_000 + nanosec, x, y, z)
    except Exception:  # noqa: BLE001 - whatever it is, it is not a well-formed message
        return None


def clock_cdr(ns: int) -> bytes:
    """Serialized ``rosgraph_msgs/Clock`` of ``ns``."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return _CLOCK.pack(_ENCAP_LE, sec, nanosec)


def _layout_cdr(layout: MultiArrayLayout) -> bytes:
    """CDR of a ``MultiArrayLayout`` (offsets relative to the start of the message)."""
    out = bytearray()
    out += _U32.pack(len(layout.dim))
    for d in layout.dim:
        label = d.label.encode() + b"\x00"
        out += _U32.pack(len(label)) + label
        out += b"\x00" * ((-len(out)) % 4)
        out += struct.pack("<II", d.size, d.stride)
    out += _U32.pack(layout.data_offset)
    return bytes(out)


class _ArrayCodec:
    """Serialized ``Float64MultiArray`` messages of one layout and length."""

    def __init__(self, layout: MultiArrayLayout, size: int):
        head = _layout_cdr(layout) + _U32.pack(size)
        self.prefix = _ENCAP_LE + head + b"\x00" * ((-len(head)) % 8)
        self.size = size

    def encode(self, values: np.ndarray) -> bytes:
        return self.prefix + np.ascontiguousarray(values, dtype="<f8").tobytes()


def f64_from_cdr(raw: bytes) -> np.ndarray | None:
    """The ``data`` of a serialized ``Float64MultiArray`` (read-only float64 array);
    None if it is not one."""
    try:
        if raw[:2] != b"\x00\x01":
            from rclpy.serialization import deserialize_message

            return np.asarray(deserialize_message(raw, Float64MultiArray).data, dtype=float)
        (ndim,) = _U32.unpack_from(raw, 4)
        if ndim > 64:
            return None
        rel = 4
        for _ in range(ndim):
            (n,) = _U32.unpack_from(raw, 4 + rel)
            rel += 4 + n
            rel += (-rel) % 4 + 8  # size, stride
        (n,) = _U32.unpack_from(raw, 4 + rel + 4)  # after data_offset
        rel += 8
        rel += (-rel) % 8
        return np.frombuffer(raw, dtype="<f8", count=n, offset=4 + rel)
    except Exception:  # noqa: BLE001 - whatever it is, it is not a well-formed message
        return None


# ------------------------------------------------------------------ controller frequency
# /flv/controller/frequency_in_use: std_msgs/Float64MultiArray, published by the
# controller in ``proposed`` mode, one per command.  data[0:2] = (t_k s, k); then a
# (plane, mode) array of the frequency each vibration component acts at (rad/s), 0.0
# where the component is off (NaN would make the message non-finite, which the bag
# scoring drops).  This is the eps of the L1 check (``used_freq_error_rel``).
FREQUENCY_IN_USE_HEADER = ("t", "k")
FREQUENCY_IN_USE_FIELDS = ("omega_used1", "omega_used2", "omega_used3")
FREQUENCY_IN_USE_OFFSET = len(FREQUENCY_IN_USE_HEADER)
NF_FREQUENCY_IN_USE = len(FREQUENCY_IN_USE_FIELDS)
FREQUENCY_IN_USE_SIZE = FREQUENCY_IN_USE_OFFSET + 2 * NF_FREQUENCY_IN_USE
_FREQUENCY_IN_USE_LAYOUT = _layout(FREQUENCY_IN_USE_OFFSET, NF_FREQUENCY_IN_USE)


def frequency_in_use_values(k: int, t: float, omega_used: Sequence[np.ndarray]) -> np.ndarray:
    """The ``/flv/controller/frequency_in_use`` data of tick ``k`` (``omega_used``: per
    plane the (3,) frequencies, NaN = off, as :meth:`VibrationControl.frequency_in_use`)."""
    out = np.empty(FREQUENCY_IN_USE_SIZE)
    out[0], out[1] = float(t), float(k)
    w = np.asarray(omega_used, dtype=float).reshape(2, NF_FREQUENCY_IN_USE)
    out[FREQUENCY_IN_USE_OFFSET:] = np.where(np.isfinite(w), w, 0.0).ravel()
    return out


def frequency_in_use_from(values: np.ndarray) -> np.ndarray:
    """(n, 2, 3) frequencies in use from (n, FREQUENCY_IN_USE_SIZE) data rows, NaN = off."""
    v = np.asarray(values, dtype=float)[:, FREQUENCY_IN_USE_OFFSET:]
    v = v.reshape(-1, 2, NF_FREQUENCY_IN_USE)
    return np.where(v > 0.0, v, np.nan)


def frequency_in_use_message(k: int, t: float,
                             omega_used: Sequence[np.ndarray]) -> Float64MultiArray:
    """The ``/flv/controller/frequency_in_use`` message of tick ``k``."""
    return Float64MultiArray(layout=_FREQUENCY_IN_USE_LAYOUT,
                             data=_f64(frequency_in_use_values(k, t, omega_used)))


_TRUTH_CODEC = _ArrayCodec(_TRUTH_LAYOUT, TRUTH_OFFSET + 2 * NF_TRUTH)
_FREQUENCY_IN_USE_CODEC = _ArrayCodec(_FREQUENCY_IN_USE_LAYOUT, FREQUENCY_IN_USE_SIZE)


def frequency_in_use_cdr(k: int, t: float, omega_used: Sequence[np.ndarray]) -> bytes:
    """Serialized ``/flv/controller/frequency_in_use`` message of tick ``k``."""
    return _FREQUENCY_IN_USE_CODEC.encode(frequency_in_use_values(k, t, omega_used))
_ESTIMATE_CODEC = _ArrayCodec(_ESTIMATE_LAYOUT, ESTIMATE_SIZE)


def truth_values(truth: PlantTruth) -> np.ndarray:
    """The ``/flv/plant/truth`` data of one tick (layout: :data:`TRUTH_FIELDS`)."""
    out = np.empty(TRUTH_OFFSET + 2 * NF_TRUTH)
    out[0:TRUTH_OFFSET] = (float(truth.t), float(truth.k), float(truth.flight_time))
    rows = out[TRUTH_OFFSET:].reshape(2, NF_TRUTH)
    rows[:, 0:3] = truth.rigid
    rows[:, 3:6] = truth.g
    rows[:, 6:9] = truth.g_dot
    rows[:, 9:12] = truth.omega
    rows[:, 12:15] = truth.sigma
    rows[:, 15] = truth.delta
    rows[:, 16] = truth.delta_rate
    rows[:, 17] = truth.wind
    return out


def truth_cdr(truth: PlantTruth) -> bytes:
    """Serialized ``/flv/plant/truth`` message of one tick."""
    return _TRUTH_CODEC.encode(truth_values(truth))


def estimate_values(sample_t: float, k: int, outs: Sequence[EstimatorOutput]) -> np.ndarray:
    """The ``/flv/estimator/modes`` data of both planes' outputs at tick ``k`` (with the
    digest, :func:`estimate_digest`)."""
    out = np.empty(ESTIMATE_SIZE)
    out[0], out[1] = float(sample_t), float(k)
    a = out[ESTIMATE_OFFSET:].reshape(2, NF_ESTIMATE)
    for i, o in enumerate(outs):
        a[i, 0:3] = o.omega_hat
        a[i, 3:6] = o.amplitude
        a[i, 6:9] = o.snr_db
        a[i, 9:12] = o.lock
        a[i, 12] = o.rejected
    out[ESTIMATE_DIGEST] = estimate_digest(int(k), out[0], out[ESTIMATE_OFFSET:])
    return out


def estimate_cdr(sample_t: float, k: int, outs: Sequence[EstimatorOutput]) -> bytes:
    """Serialized ``/flv/estimator/modes`` message at tick ``k``."""
    return _ESTIMATE_CODEC.encode(estimate_values(sample_t, k, outs))


def estimate_cdr_of(values: np.ndarray) -> bytes:
    """Serialized ``/flv/estimator/modes`` message of ready data (current layout)."""
    if np.size(values) != ESTIMATE_SIZE:
        raise ValueError(f"estimate has {np.size(values)} values, expected {ESTIMATE_SIZE}")
    return _ESTIMATE_CODEC.encode(values)
