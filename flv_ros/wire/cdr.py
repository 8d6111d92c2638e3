"""Hand-written CDR codecs of the loop topics' standard messages.

The nodes publish and take the loop topics as serialized messages (``publish(bytes)``,
subscriptions with ``raw=True``): the standard types encoded here in CDR (little endian,
encapsulation ``00 01 00 00``, ROS 2's wire format), which skips rclpy's per-field
conversion to and from Python message objects.  The bytes are exactly what rclpy would
send for the same message (padding zeroed); ``tests/test_topics_contract.py`` checks
every encoder and decoder against rclpy's own serialization.  Another encoding a
foreign publisher may use (big endian) is decoded by rosbags' CDR deserializer.

Layout of a little-endian ``Vector3Stamped``: encapsulation (4 bytes), stamp sec (int32),
nanosec (uint32), frame_id (uint32 length incl. NUL, bytes, NUL), padding to 8, then
x, y, z (float64).  ``Float64MultiArray``: dims (uint32 count, then per dim label,
padding to 4, size, stride), data_offset (uint32), data length (uint32), padding to 8,
the float64 data; ``Int64MultiArray`` (the tick markers, :mod:`flv_ros.wire.markers`)
is the same with int64 data.  The graph's own arrays (:class:`ArrayCodec`: one layout
and length per topic) are a fixed prefix and the values, so their decoders read the
values at that fixed offset (the markers as Python ints, with :mod:`struct`) and walk
the layout only for a message of any other layout, length or encoding.
"""

from __future__ import annotations

import math
import struct
from functools import lru_cache
from typing import Any

import numpy as np

from flv_ros.wire.layouts import (
    ESTIMATE_LAYOUT,
    ESTIMATE_SIZE,
    FREQUENCY_IN_USE_LAYOUT,
    FREQUENCY_IN_USE_SIZE,
    TRUTH_LAYOUT,
    TRUTH_SIZE,
    ArrayLayout,
    frequency_in_use_floats,
    truth_floats,
)
from flv_ros.wire.markers import (
    COMMAND_MARKER_LAYOUT,
    ESTIMATE_MARKER_LAYOUT,
    INS_MARKER_LAYOUT,
    INS_MARKER_SIZE,
    TICK_MARKER_SIZE,
    ins_marker_checked,
    ins_marker_ints,
    ins_marker_of,
    tick_marker_checked,
    tick_marker_of,
)
from flv_ros.wire.topics import FRAME_ID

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


@lru_cache(maxsize=1)
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_KILTED)


def _foreign(raw: bytes, msgtype: str) -> Any:
    """A message of another CDR encoding (big endian), decoded by rosbags."""
    return _typestore().deserialize_cdr(bytes(raw), msgtype)


def v3_cdr(ns: int, x: float, y: float, z: float) -> bytes:
    """Serialized ``Vector3Stamped`` (frame ``FRAME_ID``) stamped ``ns``."""
    sec, nanosec = divmod(ns, 1_000_000_000)
    return _V3S.pack(_ENCAP_LE, sec, nanosec, len(_FRAME), _FRAME, x, y, z)


def v3_from_cdr(raw: bytes) -> Stamped3 | None:
    """Decode a serialized ``Vector3Stamped``; None if it is not one."""
    try:
        if raw[:2] != b"\x00\x01":
            msg = _foreign(raw, "geometry_msgs/msg/Vector3Stamped")
            s, v = msg.header.stamp, msg.vector
            return Stamped3(s.sec * 1_000_000_000 + s.nanosec, v.x, v.y, v.z)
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


def clock_ns_from_cdr(raw: bytes) -> int | None:
    """The time (ns) of a little-endian serialized ``rosgraph_msgs/Clock``; None if it is
    not one."""
    if len(raw) != _CLOCK.size or raw[:2] != b"\x00\x01":
        return None
    _, sec, nanosec = _CLOCK.unpack(raw)
    return sec * 1_000_000_000 + nanosec


def _layout_cdr(layout: ArrayLayout) -> bytes:
    """CDR of a ``MultiArrayLayout`` (offsets relative to the start of the message)."""
    out = bytearray()
    out += _U32.pack(len(layout.dims))
    for label, size, stride in layout.dims:
        text = label.encode() + b"\x00"
        out += _U32.pack(len(text)) + text
        out += b"\x00" * ((-len(out)) % 4)
        out += struct.pack("<II", size, stride)
    out += _U32.pack(layout.data_offset)
    return bytes(out)


class ArrayCodec:
    """Serialized ``Float64MultiArray`` (``dtype`` ``<f8``) or ``Int64MultiArray``
    (``<i8``) messages of one layout and length.

    Such a message is its fixed ``prefix`` (encapsulation, layout, length, padding) and
    the values, so one of exactly this prefix and length is read at the fixed offset;
    any other (another layout, length or encoding) goes through the generic decoder."""

    def __init__(self, layout: ArrayLayout, size: int, dtype: str = "<f8"):
        head = _layout_cdr(layout) + _U32.pack(size)
        self.prefix = _ENCAP_LE + head + b"\x00" * ((-len(head)) % 8)
        self.size = size
        self.dtype = dtype
        self._values = struct.Struct(f"<{size}{'q' if dtype == '<i8' else 'd'}")
        self._nbytes = len(self.prefix) + self._values.size
        self._np_dtype = np.dtype(dtype)  # positional, not a string: frombuffer's fast call

    def encode(self, values: np.ndarray) -> bytes:
        return self.prefix + np.ascontiguousarray(values, dtype=self.dtype).tobytes()

    def pack(self, *values: float) -> bytes:
        """:meth:`encode` of ``size`` Python numbers (the same bytes, without numpy)."""
        return self.prefix + self._values.pack(*values)

    def _exact(self, raw: bytes) -> bool:
        return len(raw) == self._nbytes and raw[:len(self.prefix)] == self.prefix

    def decode(self, raw: bytes) -> np.ndarray | None:
        """:func:`f64_from_cdr` (or :func:`i64_from_cdr`) of ``raw``."""
        if self._exact(raw):
            return np.frombuffer(raw, self._np_dtype, self.size, len(self.prefix))
        return _array_from_cdr(raw, self.dtype)

    def unpack(self, raw: bytes) -> tuple | None:
        """The values as Python numbers if ``raw`` is exactly this codec's message, else
        None (it may still be another well-formed one: :meth:`decode`)."""
        return self._values.unpack_from(raw, len(self.prefix)) if self._exact(raw) else None


_ARRAY_TYPES = {"<f8": "std_msgs/msg/Float64MultiArray", "<i8": "std_msgs/msg/Int64MultiArray"}


def f64_from_cdr(raw: bytes) -> np.ndarray | None:
    """The ``data`` of a serialized ``Float64MultiArray`` (read-only float64 array);
    None if it is not one."""
    return _array_from_cdr(raw, "<f8")


def i64_from_cdr(raw: bytes) -> np.ndarray | None:
    """The ``data`` of a serialized ``Int64MultiArray`` (read-only int64 array); None if
    it is not one."""
    return _array_from_cdr(raw, "<i8")


def _array_from_cdr(raw: bytes, dtype: str) -> np.ndarray | None:
    try:
        if raw[:2] != b"\x00\x01":
            msg = _foreign(raw, _ARRAY_TYPES[dtype])
            return np.asarray(msg.data, dtype=dtype[1:])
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
        return np.frombuffer(raw, dtype=dtype, count=n, offset=4 + rel)
    except Exception:  # noqa: BLE001 - whatever it is, it is not a well-formed message
        return None


TRUTH_CODEC = ArrayCodec(TRUTH_LAYOUT, TRUTH_SIZE)
ESTIMATE_CODEC = ArrayCodec(ESTIMATE_LAYOUT, ESTIMATE_SIZE)
FREQUENCY_IN_USE_CODEC = ArrayCodec(FREQUENCY_IN_USE_LAYOUT, FREQUENCY_IN_USE_SIZE)
INS_MARKER_CODEC = ArrayCodec(INS_MARKER_LAYOUT, INS_MARKER_SIZE, "<i8")
ESTIMATE_MARKER_CODEC = ArrayCodec(ESTIMATE_MARKER_LAYOUT, TICK_MARKER_SIZE, "<i8")
COMMAND_MARKER_CODEC = ArrayCodec(COMMAND_MARKER_LAYOUT, TICK_MARKER_SIZE, "<i8")


def truth_cdr(truth) -> bytes:
    """Serialized ``/flv/plant/truth`` message of one tick."""
    return TRUTH_CODEC.pack(*truth_floats(truth))


def estimate_cdr_of(values: np.ndarray) -> bytes:
    """Serialized ``/flv/estimator/modes`` message of ready data (current layout)."""
    if np.size(values) != ESTIMATE_SIZE:
        raise ValueError(f"estimate has {np.size(values)} values, expected {ESTIMATE_SIZE}")
    return ESTIMATE_CODEC.encode(values)


def frequency_in_use_cdr(k: int, t: float, omega_used) -> bytes:
    """Serialized ``/flv/controller/frequency_in_use`` message of tick ``k``."""
    return FREQUENCY_IN_USE_CODEC.pack(*frequency_in_use_floats(k, t, omega_used))


def ins_marker_cdr(k: int, sample_k: int | None, rate=None, angle=None) -> bytes:
    """Serialized ``/flv/ins/tick`` marker ``k``
    (:func:`flv_ros.wire.markers.ins_marker_ints`)."""
    return INS_MARKER_CODEC.pack(*ins_marker_ints(k, sample_k, rate, angle))


def estimate_marker_cdr(k: int, digest: int) -> bytes:
    """Serialized ``/flv/estimator/tick`` marker: (tick ``k``, the estimate's digest)."""
    return ESTIMATE_MARKER_CODEC.pack(k, digest)


def command_marker_cdr(k: int, digest: int) -> bytes:
    """Serialized ``/flv/controller/tick`` marker: (tick ``k``, the command's digest)."""
    return COMMAND_MARKER_CODEC.pack(k, digest)


def ins_marker_from_cdr(raw: bytes) -> tuple[int, int | None, int] | None:
    """:func:`flv_ros.wire.markers.ins_marker_of` of a serialized ``/flv/ins/tick``."""
    v = INS_MARKER_CODEC.unpack(raw)
    return ins_marker_of(i64_from_cdr(raw)) if v is None else ins_marker_checked(*v)


def tick_marker_from_cdr(raw: bytes, codec: ArrayCodec) -> tuple[int, int] | None:
    """:func:`flv_ros.wire.markers.tick_marker_of` of a serialized estimator or controller
    marker (``codec``: the producer's, :data:`ESTIMATE_MARKER_CODEC` or
    :data:`COMMAND_MARKER_CODEC`; a marker of another layout decodes too)."""
    v = codec.unpack(raw)
    return tick_marker_of(i64_from_cdr(raw)) if v is None else tick_marker_checked(*v)
