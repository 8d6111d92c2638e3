"""Health of a node: handler overruns and the ``/diagnostics`` key/values.

:class:`Overruns` counts the handler calls that took longer than one period of the fixed
rate (``dt > 1 / rate_hz``), with the longest and the mean handler time.
:func:`health_status` builds the node's ``DiagnosticStatus`` (name ``flv_ros: <node>``,
hardware id ``flv_ros``, every value as a string); :func:`diagnostic_values` reads one
back.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

HEALTH_PERIOD_S = 1.0  # health is published at least this often (and on every change)


class Overruns:
    """Counts handler calls that took longer than one period of the fixed rate (and the
    mean handler time, ``mean_us``)."""

    def values(self) -> dict[str, Any]:
        return {"overruns": self.count, "max_tick_ms": round(self.max_s * 1e3, 3),
                "mean_tick_us": round(1e6 * self.busy_s / max(self.calls, 1), 1)}

    def __init__(self, rate_hz: float):
        self._clock = time.perf_counter
        self.period = 1.0 / float(rate_hz)
        self.count = 0
        self.max_s = 0.0
        self.busy_s = 0.0
        self.calls = 0
        self._t0 = 0.0

    def start(self) -> None:
        self._t0 = self._clock()

    def stop(self) -> None:
        dt = self._clock() - self._t0
        self.busy_s += dt
        self.calls += 1
        if dt > self.period:
            self.count += 1
        if dt > self.max_s:
            self.max_s = dt




def _kv(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """Key/values of one DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}




def health_status(node_name: str, level: int, message: str,
                  values: Mapping[str, Any]) -> DiagnosticStatus:
    """The ``DiagnosticStatus`` of node ``node_name`` with ``values`` as strings."""
    return DiagnosticStatus(
        level=level, name=f"flv_ros: {node_name}", message=message, hardware_id="flv_ros",
        values=[KeyValue(key=str(k), value=_kv(v)) for k, v in values.items()],
    )
