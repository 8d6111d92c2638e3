"""Transition shim: the names of the former ``ros/common.py``, now in their own modules.

Parameters :mod:`flv_ros.ros.params`, QoS :mod:`flv_ros.ros.qos`, health
:mod:`flv_ros.ros.health`, the base node :mod:`flv_ros.ros.node_base`, the main loop
:mod:`flv_ros.ros.runner`, the per-tick input join :mod:`flv_ros.wire.tick_inputs`.
"""

from flv_ros.ros.health import HEALTH_PERIOD_S, Overruns, diagnostic_values  # noqa: F401
from flv_ros.ros.node_base import DONE_MARK, READY_MARK, FlvNode  # noqa: F401
from flv_ros.ros.params import (  # noqa: F401
    COMMON_PARAMS,
    EXECUTORS,
    TIMING_MODES,
    ParamSpec,
    declare_parameters,
)
from flv_ros.ros.qos import (  # noqa: F401
    CLOCK_PUBLISH_DEPTH,
    clock_qos,
    diagnostics_qos,
    loop_qos,
)
from flv_ros.ros.runner import SPIN_CHECK_S, make_executor, run_node  # noqa: F401
from flv_ros.wire.tick_inputs import (  # noqa: F401
    FOREIGN_REASONS,
    FUTURE_TICKS,
    LATENCY_SLACK_S,
    MAX_CANDIDATES,
    MAX_PENDING,
    TickInputs,
)
