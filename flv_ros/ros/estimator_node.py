"""``estimator`` node: the estimation stage (:class:`flv_ros.core.estimation.EstimationStage`).

The sub-band frequency estimators and frequency trackers of both planes behind the core's
input guard (the trackers on the vehicle's schedule of the scenario's flight), built and
called exactly as :func:`flv_ros.core.closed_loop.simulate` does: once per tick k,
``stage.update(sample_or_None, k=k)``.  The tick is clocked by the INS marker
``/flv/ins/tick``; the sample is the ``/flv/ins/rate`` message the marker announces, or
None in a dropout (see :class:`flv_ros.wire.tick_inputs.TickInputs`).  A non-finite, stale
(stuck sensor) or missing sample is rejected by the guard, adaptation freezes and the
estimates are held until samples return, as offline.  Both planes' outputs (omega_hat the
tracked frequency, omega_subband, amplitude, band SNR, lock, acquired) go out in one
labelled ``/flv/estimator/modes`` message
(data[0] = t_k, then plane x quantity x mode), and after it the marker
``/flv/estimator/tick`` ``[k, digest]`` that binds it to its tick and values
(:func:`flv_ros.wire.layouts.estimate_digest_of`), which the controller checks.

Health (``/diagnostics``): ``rejected_<reason>`` of the guard (missing, nonfinite,
stale, future, shape), ``foreign_<reason>`` (messages that are not the INS's), locked
modes per plane, lock acquisitions and losses, fixed-rate ``overruns``.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from flv_ros import wire as m
from flv_ros.core.estimation import EstimationStage
from flv_ros.core.input_guard import REASONS
from flv_ros.core.ins import InsSample
from flv_ros.ros.health import Overruns
from flv_ros.ros.node_base import FlvNode
from flv_ros.ros.runner import run_node
from flv_ros.wire.tick_inputs import TickInputs

ZERO2 = np.zeros(2)
ZERO2.flags.writeable = False


class EstimatorNode(FlvNode):
    """The estimator adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("estimator")

    def configure(self) -> None:
        self.setup()
        vehicle, scenario = self.load_core_inputs()
        self.stage = EstimationStage(vehicle, scenario, self.rate_hz)
        qos = self.qos()
        self.pub = self.create_publisher(Float64MultiArray, m.TOPIC_ESTIMATE, qos)
        self.marker_pub = self.create_publisher(Int64MultiArray, m.TOPIC_ESTIMATE_TICK, qos)
        now = None if self.lockstep else (lambda: self._steady.now().nanoseconds * 1e-9)
        self.inputs = TickInputs(self.rate_hz, self._on_tick, angle=False, now=now)
        subs = [
            self.create_subscription(Vector3Stamped, m.TOPIC_INS_RATE, self.inputs.on_rate, qos,
                                     raw=True),
            self.create_subscription(Int64MultiArray, m.TOPIC_INS_TICK, self.inputs.on_marker,
                                     qos, raw=True),
        ]
        self.track_inputs(subs)
        self.track_outputs([self.pub])  # the marker's reader is the estimate's
        self.overruns = Overruns(self.rate_hz)
        self._locked = np.zeros((2, 3), dtype=bool)
        self._lock_key = b""
        self.counters = {"ticks": 0, "lock_acquired": 0, "lock_lost": 0}
        self.start_health()
        self.get_logger().info(f"estimator up: {self.params['timing']}, {self.rate_hz:g} Hz")

    def _on_tick(self, k: int, rate: m.Stamped3 | None, _angle, _est) -> None:
        self.overruns.start()
        sample = None
        if rate is not None:
            s = m.stamp_ns_to_tick(rate.ns, self.rate_hz)
            sample = InsSample(k=s, t=m.tick_time(s, self.rate_hz),
                               rate=np.array((rate.y, rate.z)), angle=ZERO2,
                               values=(rate.y, rate.z, 0.0, 0.0))
        outs = self.stage.update(sample, k=k)
        values = m.estimate_values(m.tick_time(k, self.rate_hz), outs)
        self.pub.publish(m.estimate_cdr_of(values))
        self.marker_pub.publish(m.estimate_marker_cdr(k, m.estimate_digest_of(k, values)))
        key = outs[0].lock.tobytes() + outs[1].lock.tobytes()
        if key != self._lock_key:  # lock transitions (rare): count them
            lock = np.array([outs[0].lock, outs[1].lock], dtype=bool)
            self.counters["lock_acquired"] += int(np.count_nonzero(lock & ~self._locked))
            self.counters["lock_lost"] += int(np.count_nonzero(~lock & self._locked))
            self._locked, self._lock_key = lock, key
        self.counters["ticks"] += 1
        self.overruns.stop()

    def health_values(self) -> dict:
        v = dict(self.counters)
        rej = self.stage.counters
        for r in ("missing", *REASONS):
            v[f"rejected_{r}"] = int(rej.get(r, 0))
        v.update(self.inputs.health_values())
        for i, p in enumerate(m.PLANES):
            v[f"locked_{p}"] = int(np.count_nonzero(self._locked[i]))
        v.update(self.overruns.values())
        v["last_tick"] = self.inputs.last_tick
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``estimator [--ros-args ...]``."""
    return run_node(EstimatorNode, args)


if __name__ == "__main__":
    sys.exit(main())
