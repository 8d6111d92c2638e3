"""The wire layer: what travels on the graph's topics, without rclpy or ROS message classes.

Topic names and stamp arithmetic (:mod:`.topics`), the array layouts of the bundled
topics (:mod:`.layouts`), the integrity digests that bind a message to its tick
(:mod:`.digest`) and the tick-marker topics that carry them (:mod:`.markers`), the
hand-written CDR codecs (:mod:`.cdr`), the per-tick input joins of the estimator, the
controller (:mod:`.tick_inputs`) and the plant (:mod:`.pair_join`), the decoders of
bags of layout version 1 (:mod:`.legacy`) and the node registry (:mod:`.nodes`).  Both
:mod:`flv_ros.ros` (the nodes) and :mod:`flv_ros.bags` (recording, scoring) import it;
it imports only :mod:`flv_ros.core`, numpy, rosbags (CDR of foreign encodings) and the
standard library.

The package namespace gives the public names of the five contract modules, loaded on
first use (so that ``flv_ros.wire.topics`` and ``flv_ros.wire.nodes`` stay importable
with the standard library alone, e.g. from ``setup.py``): ``from flv_ros import wire``,
then ``wire.TOPIC_TRUTH``, ``wire.v3_cdr``.
"""

from __future__ import annotations

import importlib
from typing import Any

_CONTRACT = ("topics", "layouts", "digest", "markers", "cdr")
_MODULES = (*_CONTRACT, "legacy", "pair_join", "tick_inputs", "nodes")


def __getattr__(name: str) -> Any:
    if name in _MODULES:  # ``from flv_ros.wire import topics`` asks here first
        return importlib.import_module(f"{__name__}.{name}")
    if not name.startswith("_"):
        for sub in _CONTRACT:
            mod = importlib.import_module(f"{__name__}.{sub}")
            if hasattr(mod, name):
                value = getattr(mod, name)
                globals()[name] = value
                return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
