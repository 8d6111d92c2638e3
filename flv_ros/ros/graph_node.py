"""``graph``: the four loop nodes composed in one process (``ros2 run flv_ros graph``).

The same node classes as the four processes (:class:`ControllerNode`,
:class:`EstimatorNode`, :class:`InsNode`, :class:`PlantNode`), with the same names,
parameters and topics (``ros2 topic echo`` sees them as usual), built consumers first in
one rclpy context and spun on one executor (the plant's ``executor`` parameter: the
EventsExecutor where this rclpy has it, else the SingleThreadedExecutor; both are
spun with ``spin_until_future_complete(plant.done_future, timeout)``, never a bare
``spin()``, so a signal is seen within ``SPIN_CHECK_S``).  The nodes' messages then go
through one DDS participant, without a process hop per message: a lockstep tick is
four callbacks in one thread instead of four context switches.  With the plant's
``intra_process`` parameter (default true) the loop messages between the process's nodes
do not cross DDS at all (:mod:`flv_ros.ros.intra_process`): they are handed over
directly and written to DDS only while a reader outside the process is matched.

Parameters come from the usual ``--ros-args``: ``--params-file`` sections per node name
(``plant:``, ``ins:``, ...) and ``-p`` for every node.  The process runs until the plant
finishes (or a node fails, or SIGINT/SIGTERM) and exits with the plant's status
(0 done, 2 bad parameter, 3 graph not up/stalled, 130/143 after a signal).

With ``--capture FILE`` (before ``--ros-args``; what ``flv-ros launch --compose --out``
uses) a :class:`~flv_ros.ros.capture.Capture` node is spun on the same executor: it sees
every message in tick order (a capture in another process can fall behind and lose
messages beyond the queue depth), and its record (``rate_hz``, ``data``, ``arrival``,
``health``) is pickled to FILE when the run ends (written to ``FILE.part``, then
renamed: no half-written file).  :func:`load_capture` reads it back.

With ``--record`` (what ``flv-ros launch --compose --bag`` and ``scripts/run`` use) the
:class:`~flv_ros.ros.recorder_node.RecorderNode` is one more node of the process, its
parameters from the ``recorder:`` section of the params files (a ``-p`` would reach
every node).  Its raw subscriptions are local readers of the bus, so recording writes
nothing to DDS.  A bad ``bag_path`` exits 2 before tick 0 (the plant waits for the
recorder); at the end the loop nodes' final health goes out, the recorder takes
everything (:func:`~flv_ros.ros.recorder_node.drain_and_finish`) and finishes the bag
before any node is destroyed; a write failure stops the run and exits 1 with the
recorder's one-line error.  The last line of the process, ``[graph] intra-process: ...``,
gives the bus's local deliveries and its DDS writes per topic.
"""

from __future__ import annotations

import contextlib
import gc
import json
import pickle
import signal
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import rclpy

from flv_ros.core.errors import InputError
from flv_ros.ros.intra_process import IntraProcessBus
from flv_ros.ros.rt_sched import set_rt_priority
from flv_ros.ros.runner import SPIN_CHECK_S, freeze_setup, make_executor
from flv_ros.wire.nodes import START_ORDER
from flv_ros.wire.nodes import node as node_spec

LOOP_NODES = START_ORDER  # built consumers first (the node registry)
LATE_WARN_SHARE = 0.01  # real time: the plant warns once when more commands are late


def late_warning(late: int, ticks: int, overruns: int, rate_hz: float,
                 composed: bool, rt_priority: int = 0) -> str | None:
    """The plant's once-per-run warning when real time does not hold, or ``None``.

    Parameters
    ----------
    late, ticks, overruns : int
        Commands late for their tick, ticks run, timer overruns so far.
    rate_hz : float
        The graph rate.
    composed : bool
        The plant runs in the composed graph (the advice differs).
    rt_priority : int
        The nodes' SCHED_FIFO priority (0: the normal scheduler, which is then advised).
    """
    if ticks <= 0 or late <= LATE_WARN_SHARE * ticks:
        return None
    head = (f"{100.0 * late / ticks:.1f} % of commands late for their tick ({late} of "
            f"{ticks}, {overruns} timer overruns): this host cannot hold {rate_hz:g} Hz")
    fifo = "" if rt_priority else ", run under SCHED_FIFO (rt_priority, --rt-priority 20)"
    if composed:
        return f"{head} even with the nodes composed in one process; lower rate_hz{fifo}"
    return (f"{head} with 4 processes; use the composed graph (ros2 run flv_ros graph, "
            f"flv-ros launch --compose, compose:=true){fifo} or lower rate_hz")


def _node_class(name: str) -> type:
    import importlib

    module = importlib.import_module(node_spec(name).module)
    return getattr(module, f"{name.capitalize()}Node")


class ComposedGraph:
    """The loop nodes (and ``extra`` nodes) of one process on one executor.

    Parameters
    ----------
    extra : sequence of rclpy nodes
        Nodes already built (e.g. a capture) spun with the loop; not destroyed here.

    Raises
    ------
    flv_ros.core.errors.InputError
        A node refused a parameter (the nodes built so far are destroyed).
    """

    def __init__(self, extra: Sequence[Any] = ()) -> None:
        self.nodes: list[Any] = []
        self.extra = list(extra)
        self.executor = None
        self.bus: IntraProcessBus | None = None
        self.nodes_reported = False
        try:
            for name in LOOP_NODES:
                node = _node_class(name)()
                self.nodes.append(node)
                node.configure()
        except BaseException:
            self.close()
            raise
        self.plant = self.nodes[-1]
        self.plant.composed = True  # its real-time warning names the right remedy
        self.executor = make_executor(self.plant.params.get("executor", "events"))
        for node in self.nodes + self.extra:
            self.executor.add_node(node)
        if self.plant.params.get("intra_process", True):
            self.bus = IntraProcessBus(self.executor)
            self.bus.add_nodes(self.nodes + self.extra)
            self.bus.batched(self.plant, "publish_tick")  # a tick's messages in order

    def add(self, node: Any) -> None:
        """Spin an extra node (not destroyed here) with the loop."""
        self.extra.append(node)
        self.executor.add_node(node)
        if self.bus is not None:
            self.bus.add_node(node)

    def failed(self) -> list[str]:
        """Loop nodes that finished with a non-zero status."""
        return [n.get_name() for n in self.nodes if n.finished and n.exit_code != 0]

    def spin(self, stop: Callable[[], bool]) -> None:
        """Spin until the plant is done, a node failed, or ``stop()`` is true (looked at
        every ``SPIN_CHECK_S`` by a steady timer: a lockstep loop keeps the executor busy,
        and a busy EventsExecutor does not return at the spin's timeout)."""
        from rclpy.clock import Clock, ClockType
        from rclpy.task import Future

        # what exists now lives as long as the run: keep it out of full collections
        gc.collect()
        gc.freeze()
        halt = Future()

        def check(*_: Any) -> None:
            if not halt.done() and (stop() or self.plant.finished or self.failed()):
                halt.set_result(True)

        self.plant.done_future.add_done_callback(check)
        timer = self.plant.create_timer(SPIN_CHECK_S, check,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        try:
            while not halt.done() and rclpy.ok():
                self.executor.spin_until_future_complete(halt, timeout_sec=SPIN_CHECK_S)
                check()
        finally:
            self.plant.destroy_timer(timer)

    def exit_code(self, signum: int = 0) -> int:
        """The plant's status when it finished, a failed node's, else 128 + signal."""
        if self.plant.finished:
            return self.plant.exit_code
        bad = [n for n in self.nodes if n.finished and n.exit_code != 0]
        if bad:
            return bad[0].exit_code
        return 128 + signum if signum else 0

    def final_health(self) -> None:
        """The loop nodes' last health reports (once; e.g. before the recorder ends)."""
        for node in self.nodes:
            if rclpy.ok() and hasattr(node, "publish_final_health"):
                with contextlib.suppress(Exception):
                    node.publish_final_health()
        self.nodes_reported = True

    def bus_report(self) -> str:
        """One line: the bus's local deliveries and DDS writes per topic (or that it is off)."""
        if self.bus is None:
            return "intra-process: off"
        writes = json.dumps(self.bus.dds_writes_by_topic, sort_keys=True)
        return (f"intra-process: {self.bus.local_deliveries} local deliveries, "
                f"DDS writes {writes}")

    def close(self) -> None:
        """Final health reports (unless done), then destroy the loop nodes (before any
        shutdown)."""
        if not self.nodes_reported:
            self.final_health()
        if self.bus is not None:
            self.bus.close()
            self.bus = None
        if self.executor is not None:
            for node in self.nodes + self.extra:
                with contextlib.suppress(Exception):
                    self.executor.remove_node(node)
        for node in reversed(self.nodes):
            with contextlib.suppress(Exception):
                node.destroy_node()
        self.nodes = []
        if self.executor is not None:
            with contextlib.suppress(Exception):
                self.executor.shutdown(timeout_sec=1.0)
            self.executor = None


CAPTURE_FIELDS = ("data", "arrival", "health", "health_log")


def save_capture(capture: Any, path: Path) -> None:
    """Pickle a capture's record to ``path`` (via ``path.part``, then renamed)."""
    rec = {"rate_hz": capture.rate_hz, **{k: getattr(capture, k) for k in CAPTURE_FIELDS}}
    part = path.with_name(path.name + ".part")
    with open(part, "wb") as f:
        pickle.dump(rec, f, protocol=pickle.HIGHEST_PROTOCOL)
    part.replace(path)


def load_capture(path: str | Path) -> Any:
    """A :class:`~flv_ros.ros.capture.Capture` holding the record saved at ``path``
    (needs an initialised rclpy context; the node subscribes to nothing)."""
    from flv_ros.ros.capture import Capture

    with open(path, "rb") as f:
        rec = pickle.load(f)  # noqa: S301 - our own file, written by save_capture
    cap = Capture("capture_record", topics=[], rate_hz=rec["rate_hz"])
    for k in CAPTURE_FIELDS:
        setattr(cap, k, rec[k])
    return cap


def _split_options(argv: list[str]) -> tuple[list[str], Path | None, bool]:
    """``--capture FILE`` and ``--record`` (before ``--ros-args``) out of ``argv``."""
    end = argv.index("--ros-args") if "--ros-args" in argv else len(argv)
    record = "--record" in argv[:end]
    if record:
        argv = [a for i, a in enumerate(argv) if i >= end or a != "--record"]
        end -= 1
    if "--capture" in argv[:end]:
        i = argv.index("--capture")
        if i + 1 >= end:
            raise InputError("expected a file name", source="--capture")
        return argv[:i] + argv[i + 2:], Path(argv[i + 1]), record
    return argv, None, record


def _start_recorder(graph: ComposedGraph, nodes: list[Any]) -> Any:
    """The recorder, configured (a bad parameter raises before tick 0) and spun with the
    loop; appended to ``nodes`` (destroyed by the caller)."""
    from flv_ros.ros.recorder_node import RecorderNode

    rec = RecorderNode()
    nodes.append(rec)
    rec.configure()
    graph.add(rec)
    return rec


def _end_run(graph: ComposedGraph, rc: int, cap: Any, capture_path: Path | None, rec: Any,
             signum: int) -> int:
    """After the spin: final health, the capture saved, the bag finished; the status."""
    graph.final_health()  # the bag's graph_diagnostics and the capture hold the last values
    if cap is not None:
        t_end = time.monotonic() + 0.2  # the plant's last /diagnostics report
        while time.monotonic() < t_end:
            graph.executor.spin_once(timeout_sec=0.02)
        save_capture(cap, capture_path)
    if rec is not None:
        from flv_ros.ros.recorder_node import drain_and_finish

        rec_rc = drain_and_finish(rec, graph.executor, signum)
        rc = rec_rc or rc
    print(f"[graph] {graph.bus_report()}", file=sys.stderr, flush=True)
    return rc


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``graph [--capture FILE] [--record] [--ros-args ...]``;
    returns the exit status."""
    from rclpy.signals import SignalHandlerOptions

    try:
        argv, capture_path, record = _split_options(list(sys.argv if args is None else args))
    except InputError as exc:
        print(f"[graph] error: {exc}", file=sys.stderr, flush=True)
        return 2
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = {"signal": 0}

    def on_signal(signum: int, _frame: Any) -> None:
        stop["signal"] = signum

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    graph = cap = rec = None
    extra: list[Any] = []  # nodes of the process besides the loop (destroyed here)
    rc = 0
    try:
        graph = ComposedGraph()
        if capture_path is not None:
            from flv_ros.ros.capture import Capture

            cap = Capture(rate_hz=graph.plant.rate_hz,
                          qos_depth=int(graph.plant.params["qos_depth"]))
            extra.append(cap)
            graph.add(cap)
        if record:
            rec = _start_recorder(graph, extra)
        plant = graph.plant.params
        set_rt_priority(int(plant.get("rt_priority", 0)), timing=str(plant.get("timing")),
                        source="node plant")
        freeze_setup()
        graph.spin(lambda: bool(stop["signal"]) or (rec is not None and rec.failed is not None))
        rc = _end_run(graph, graph.exit_code(stop["signal"]), cap, capture_path, rec,
                      stop["signal"])
    except InputError as exc:
        print(f"[graph] error: {exc}", file=sys.stderr, flush=True)
        rc = 2
    except Exception:
        traceback.print_exc()
        if rec is not None:
            from flv_ros.ros.recorder_node import close_writer

            with contextlib.suppress(Exception):
                close_writer(rec)
        rc = 1
    finally:
        if graph is not None:
            graph.close()
        for node in extra:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return rc


if __name__ == "__main__":
    sys.exit(main())
