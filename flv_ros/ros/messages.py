"""ROS message objects of the contract: builders of the standard messages the graph uses.

The wire format itself (topic names, stamps, array layouts, digests, CDR codecs) is the
rclpy-free :mod:`flv_ros.wire`; this module builds the same messages as rclpy objects
(tests, the bare-loop benchmark, foreign publishers); the nodes themselves publish the
wire layer's serialized bytes.
"""

from __future__ import annotations

import array
from collections.abc import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Vector3, Vector3Stamped
from rosgraph_msgs.msg import Clock
from std_msgs.msg import (
    Float64MultiArray,
    MultiArrayDimension,
    MultiArrayLayout,
)

from flv_ros.core.estimator import EstimatorOutput
from flv_ros.core.plant import PlantTruth
from flv_ros.wire.layouts import (
    ESTIMATE_LAYOUT,
    FREQUENCY_IN_USE_LAYOUT,
    TRUTH_LAYOUT,
    ArrayLayout,
    estimate_values,
    frequency_in_use_values,
    truth_values,
)
from flv_ros.wire.topics import FRAME_ID


def time_msg(ns: int) -> Time:
    """``builtin_interfaces/Time`` of ``ns`` nanoseconds."""
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def clock_msg(ns: int) -> Clock:
    """``rosgraph_msgs/Clock`` of ``ns`` nanoseconds."""
    return Clock(clock=time_msg(ns))


def planes_stamped(stamp: Time, pair: Sequence[float]) -> Vector3Stamped:
    """A (pitch, yaw) pair as ``Vector3Stamped`` ``y = pitch, z = yaw``."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = FRAME_ID
    msg.vector = Vector3(x=0.0, y=float(pair[0]), z=float(pair[1]))
    return msg


def multiarray_layout(layout: ArrayLayout) -> MultiArrayLayout:
    """The ``MultiArrayLayout`` of a wire layout."""
    return MultiArrayLayout(
        dim=[MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in layout.dims],
        data_offset=layout.data_offset,
    )


def _f64(values: np.ndarray) -> array.array:
    """float64 values as ``array.array('d')``: rclpy takes it without a per-element check."""
    out = array.array("d")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float64).tobytes())
    return out


def truth_message(truth: PlantTruth) -> Float64MultiArray:
    """The ``/flv/plant/truth`` message of one tick."""
    return Float64MultiArray(layout=multiarray_layout(TRUTH_LAYOUT),
                             data=_f64(truth_values(truth)))


def estimate_message(sample_t: float, outs: Sequence[EstimatorOutput]) -> Float64MultiArray:
    """The ``/flv/estimator/modes`` message of both planes' outputs at time ``sample_t``."""
    return Float64MultiArray(layout=multiarray_layout(ESTIMATE_LAYOUT),
                             data=_f64(estimate_values(sample_t, outs)))


def frequency_in_use_message(k: int, t: float,
                             omega_used: Sequence[np.ndarray]) -> Float64MultiArray:
    """The ``/flv/controller/frequency_in_use`` message of tick ``k``."""
    return Float64MultiArray(layout=multiarray_layout(FREQUENCY_IN_USE_LAYOUT),
                             data=_f64(frequency_in_use_values(k, t, omega_used)))
