"""``main()`` of every node: init rclpy, build and configure the node, spin, clean up.

:func:`run_node` spins in a timeout loop (returning to Python at most every
``SPIN_CHECK_S`` for the signal flag), turns SIGINT/SIGTERM into exit 130/143, a bad
parameter (:class:`InputError`) into exit 2 with one line, and always destroys the node
and shuts rclpy down.
"""

from __future__ import annotations

import contextlib
import gc
import signal
import sys
import traceback
from collections.abc import Callable, Sequence
from typing import Any

import rclpy
from rclpy.node import Node

from flv_ros.core.errors import InputError
from flv_ros.ros.rt_sched import set_rt_priority

SPIN_CHECK_S = 0.05  # run_node: longest time between checks of the signal flag, s


def freeze_setup() -> None:
    """Keep what exists after set-up (modules, the core's tables, the nodes) out of the
    cyclic collector's full passes: it lives as long as the process, and a full pass over
    it pauses the tick loop for tens of ms (50 ms measured in the composed graph)."""
    gc.collect()
    gc.freeze()


def make_executor(kind: str):
    """EventsExecutor (``events``, when this rclpy has it) or SingleThreadedExecutor."""
    if kind == "events":
        try:
            from rclpy.experimental.events_executor import EventsExecutor

            return EventsExecutor()
        except ImportError:  # older rclpy (e.g. an early Jazzy) has no EventsExecutor
            pass
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def _default_exit(node: Any, _executor: Any, signum: int) -> int:
    """The exit status of a node that stopped: its own when it finished, else 128 + signal."""
    if node.finished:
        return node.exit_code
    return 128 + signum if signum else 0


def run_node(
    node_class: Callable[[], Node], args: Sequence[str] | None = None, *,
    done: Callable[[Any], bool] | None = None,
    after_spin: Callable[[Any, Any, int], int] | None = None,
    on_error: Callable[[Any], None] | None = None,
) -> int:
    """Init rclpy, build and configure the node, spin until done or a signal; clean up.

    ``node_class()`` builds the bare node, ``node.configure()`` declares and validates
    its parameters and creates its endpoints (raising :class:`InputError` on a bad
    value, in which case nothing is published).  Hooks (defaults: an :class:`FlvNode`):

    * ``done(node)``: the node is done, stop spinning (default ``node.finished``; a node
      with a ``done_future`` is spun in ``spin_until_future_complete``, others in
      ``spin_once``, returning at most every ``SPIN_CHECK_S`` for the signal flag);
    * ``after_spin(node, executor, signum)``: runs once the spin stopped (``signum`` 0
      unless a SIGINT/SIGTERM stopped it), may still spin ``executor``; returns the exit
      status (default: the node's ``exit_code`` if it finished, else 128 + signal);
    * ``on_error(node)``: after an unexpected exception, before the clean-up.

    Returns the process exit status: 0 normal, 2 bad parameter/input, 1 any other
    failure, 130/143 after SIGINT/SIGTERM (by default).
    """
    from rclpy.signals import SignalHandlerOptions

    done = done or (lambda n: n.finished)
    after_spin = after_spin or _default_exit
    argv = list(sys.argv if args is None else args)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"signal": 0}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node: Any = None
    executor = None
    rc = 0
    try:
        node = node_class()
        node.configure()
        set_rt_priority(int(node.params.get("rt_priority", 0)),
                        timing=str(node.params.get("timing")), source=f"node {node.get_name()}")
        freeze_setup()
        executor = make_executor(node.params.get("executor", "events"))
        executor.add_node(node)
        # spin inside the executor (C++) until the node finishes, returning to Python
        # at most every SPIN_CHECK_S for the signal flag (a spin_once per event costs
        # about 5 % more CPU per lockstep tick across the four nodes)
        future = getattr(node, "done_future", None)
        while not stop["signal"] and not done(node) and rclpy.ok():
            if future is not None:
                executor.spin_until_future_complete(future, timeout_sec=SPIN_CHECK_S)
            else:
                executor.spin_once(timeout_sec=SPIN_CHECK_S)
        rc = after_spin(node, executor, stop["signal"])
    except InputError as exc:
        name = node.get_name() if node is not None else "node"
        print(f"[{name}] error: {exc}", file=sys.stderr, flush=True)
        rc = 2
    except Exception:  # report, clean up, exit non-zero
        traceback.print_exc()
        if node is not None and on_error is not None:
            with contextlib.suppress(Exception):
                on_error(node)
        rc = 1
    finally:
        if node is not None and rclpy.ok() and hasattr(node, "publish_final_health"):
            with contextlib.suppress(Exception):
                node.publish_final_health()
        if executor is not None and node is not None:
            with contextlib.suppress(Exception):
                executor.remove_node(node)
        if node is not None:
            node.destroy_node()
        if executor is not None:
            with contextlib.suppress(Exception):
                executor.shutdown(timeout_sec=1.0)
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return rc
