"""Shared machinery of the flv_ros nodes: parameters, QoS, tick alignment, health, main loop.

Nothing here computes anything about the vehicle: the nodes are thin adapters over
:mod:`flv_ros.core`, and this module is the adapter plumbing they share.

* :class:`ParamSpec` / :func:`declare_parameters`: parameters declared with descriptors
  (description, range or choices, read-only), validated with a message that names the
  parameter and the allowed range; a bad value raises :class:`InputError` before the
  node creates a single publisher (the node never starts half-configured).
* :func:`loop_qos`: the QoS of the 500 Hz loop topics (reliable, volatile, keep-last with
  a deep queue so that a stall shorter than ``qos_depth`` ticks loses nothing).
* :class:`TickSync`: joins the messages of several topics that describe the same tick
  (FIFO per topic, aligned on the stamps, so a lost message costs one tick, not the run).
* :class:`FlvNode`: the base node: common parameters, core objects loaded from the
  vehicle and scenario files, health on ``/diagnostics`` (also the readiness handshake
  the plant waits for before tick 0).
* :func:`run_node`: ``main()`` of every node: init, spin in a timeout loop, SIGINT/SIGTERM,
  always destroy the node and shut down.
"""

from __future__ import annotations

import bisect
import contextlib
import gc
import math
import os
import signal
import sys
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from flv_ros.core.errors import InputError
from flv_ros.core.scenario import Scenario, load_scenario
from flv_ros.core.vehicle import Vehicle, load_vehicle
from flv_ros.ros import messages as m
from flv_ros.ros.messages import TOPIC_DIAGNOSTICS

TIMING_MODES = ("real-time", "lockstep")
EXECUTORS = ("events", "single")
HEALTH_PERIOD_S = 1.0
SPIN_CHECK_S = 0.05  # run_node: longest time between checks of the signal flag, s
READY_MARK = "flv_ros: graph up"  # logged by the plant when tick 0 goes out
DONE_MARK = "flv_ros: run complete"


# ------------------------------------------------------------------ parameters
@dataclass(frozen=True)
class ParamSpec:
    """One node parameter: name, default (its type is the parameter's type), limits."""

    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = True

    def allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.minimum is not None or self.maximum is not None:
            lo = "-inf" if self.minimum is None else f"{self.minimum:g}"
            hi = "inf" if self.maximum is None else f"{self.maximum:g}"
            return f"[{lo}, {hi}]"
        return f"a {type(self.default).__name__}"

    def descriptor(self) -> ParameterDescriptor:
        d = ParameterDescriptor(
            description=f"{self.description} (allowed: {self.allowed()})",
            read_only=self.read_only,
            dynamic_typing=isinstance(self.default, float),  # accept 500 for 500.0
        )
        if self.choices is not None:
            d.additional_constraints = "one of: " + ", ".join(self.choices)
        bounded = self.minimum is not None or self.maximum is not None
        if isinstance(self.default, float) and bounded:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(-sys.float_info.max if self.minimum is None else self.minimum),
                to_value=float(sys.float_info.max if self.maximum is None else self.maximum),
                step=0.0,
            )]
        elif isinstance(self.default, int) and not isinstance(self.default, bool) and (
            self.minimum is not None or self.maximum is not None
        ):
            d.integer_range = [IntegerRange(
                from_value=int(-(2**62) if self.minimum is None else self.minimum),
                to_value=int(2**62 if self.maximum is None else self.maximum),
                step=1,
            )]
        return d

    def check(self, value: Any, node_name: str) -> Any:
        """The validated value (ints accepted for floats); :class:`InputError` otherwise."""

        def bad(why: str) -> InputError:
            return InputError(
                f"parameter {self.name!r} = {value!r} {why}; allowed: {self.allowed()}",
                source=f"node {node_name}",
            )

        want = type(self.default)
        if want is float:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise bad(f"has type {type(value).__name__}, expected a number")
            value = float(value)
            if not math.isfinite(value):
                raise bad("is not finite")
        elif want is bool:
            if not isinstance(value, bool):
                raise bad(f"has type {type(value).__name__}, expected a bool")
        elif want is int:
            if isinstance(value, bool) or not isinstance(value, int):
                raise bad(f"has type {type(value).__name__}, expected an integer")
        elif want is str and not isinstance(value, str):
            raise bad(f"has type {type(value).__name__}, expected a string")
        if self.choices is not None and value not in self.choices:
            raise bad("is not allowed")
        if self.minimum is not None and value < self.minimum:
            raise bad("is below the range")
        if self.maximum is not None and value > self.maximum:
            raise bad("is above the range")
        return value


COMMON_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("rate_hz", 500.0, "graph rate: every node publishes at this rate, Hz",
              minimum=10.0, maximum=5000.0),
    ParamSpec("timing", "real-time", "timing mode: real-time (the plant ticks on a wall-clock "
              "timer) or lockstep (the plant advances only once it holds the command)",
              choices=TIMING_MODES),
    ParamSpec("vehicle_file", "", "vehicle YAML file; empty: the packaged default"),
    ParamSpec("scenario_file", "", "scenario YAML file; empty: the packaged default"),
    ParamSpec("qos_depth", 1000, "queue depth of the loop topics (reliable, keep-last), "
              "messages", minimum=10, maximum=100000),
    ParamSpec("executor", "events", "rclpy executor: events (EventsExecutor, cheaper) or "
              "single (SingleThreadedExecutor)", choices=EXECUTORS),
)


def declare_parameters(node: Node, specs: Sequence[ParamSpec]) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` and return their validated values.

    Raises
    ------
    InputError
        A value of the wrong type or outside its range, naming the parameter and range.
    """
    values: dict[str, Any] = {}
    name = node.get_name()
    for spec in specs:
        try:
            p = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except Exception as exc:  # rclpy's type/range exceptions, refused with our message
            raise InputError(
                f"parameter {spec.name!r} refused ({exc.__class__.__name__}: "
                f"{str(exc).strip()}); allowed: {spec.allowed()}",
                source=f"node {name}",
            ) from None
        values[spec.name] = spec.check(p.value, name)
    return values


# ------------------------------------------------------------------ QoS
def loop_qos(depth: int) -> QoSProfile:
    """QoS of the fixed-rate sample topics: reliable, volatile, keep-last ``depth``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=int(depth),
        reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
    )


CLOCK_PUBLISH_DEPTH = 1000  # the plant's /clock history: a recorder stalled for up to
# this many ticks still gets every tick (keep-last 10 lost ~2 % of a lockstep run's ticks
# in a recorder that also took the controller's 500 Hz frequency topic)


def clock_qos(depth: int = 10) -> QoSProfile:
    """QoS of ``/clock`` (reliable keep-last ``depth``, volatile; rclpy's time source
    reads best effort).  Readers keep the last 10; the plant publishes with
    :data:`CLOCK_PUBLISH_DEPTH`."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def diagnostics_qos() -> QoSProfile:
    """QoS of ``/diagnostics`` (reliable keep-last 100, volatile)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


# ------------------------------------------------------------------ tick alignment
class TickSync:
    """Join one message per topic for each tick, in arrival order, aligned on stamps.

    Messages of each input wait in a FIFO; when every FIFO holds one, the heads are
    emitted together if their stamps agree, otherwise the older heads are dropped
    (counted in :attr:`dropped`): a lost message costs one tick, never the alignment.
    Equal stamps in sequence (an INS with latency repeats its first sample) stay paired
    by their order.

    Parameters
    ----------
    keys : sequence of callable
        One per input: the tick (int) a message describes.
    callback : callable
        Called with the list of the tick's messages, in input order.
    max_queue : int
        A FIFO longer than this loses its oldest message (counted in ``dropped``).
    """

    def __init__(
        self, keys: Sequence[Callable[[Any], int]], callback: Callable[[list], None], *,
        max_queue: int = 10000,
    ):
        self._keys = list(keys)
        self._queues = [deque() for _ in self._keys]
        self._callback = callback
        self._max = max_queue
        self.dropped = 0
        self.emitted = 0

    def put(self, index: int, msg: Any) -> None:
        q = self._queues[index]
        q.append(msg)
        if len(q) > self._max:
            q.popleft()
            self.dropped += 1
        queues = self._queues
        while all(queues):
            stamps = [key(qq[0]) for key, qq in zip(self._keys, queues, strict=True)]
            newest = max(stamps)
            if min(stamps) == newest:
                items = [qq.popleft() for qq in queues]
                self.emitted += 1
                self._callback(items)
            else:
                for qq, s in zip(queues, stamps, strict=False):
                    if s < newest:
                        qq.popleft()
                        self.dropped += 1

    def subscriber(self, index: int) -> Callable[[Any], None]:
        """A subscription callback feeding input ``index``."""
        return lambda msg: self.put(index, msg)


# ------------------------------------------------------------------ per-tick input join
FUTURE_TICKS = 2  # a marker further ahead than this (beyond the tick due) is "future"
MAX_PENDING = 50  # markers waiting for a sample that never comes: the oldest is given up
LATENCY_SLACK_S = 0.05  # real time: delivery latency allowed for in the tick due, s
MAX_CANDIDATES = 8  # markers held for one pending tick (the INS's and foreign ones)
FOREIGN_REASONS = ("shape", "nonfinite", "stale", "future", "unverified")


def _stamp_tick(msg: Any, rate_hz: float) -> int:
    return int(round(msg.ns * rate_hz / 1e9))


class TickInputs:
    """The inputs of one tick of the estimator or the controller, joined deterministically.

    The INS publishes, per tick k, its sample on ``/flv/ins/rate`` and ``/flv/ins/angle``
    (unless it delivers none: a dropout) and then the marker ``/flv/ins/tick`` (stamp
    t_k; which sample tick went out, if any, and the tick's digest, see
    :func:`flv_ros.ros.messages.marker_digest`).  The marker clocks the consumer: tick k
    is emitted once a marker k that verifies is held: a dropout marker carrying the
    digest of its tick, or a delivered one together with the rate (and angle) message
    stamped s whose values match its digest; with ``estimate="join"`` also
    ``/flv/estimator/modes`` of tick k.  Nothing depends on arrival order across topics
    or on the wall clock, so a lockstep run is deterministic, and a dropout still
    produces tick k (sample None).

    Foreign input cannot take the INS's place: a foreign marker or sample only becomes
    part of tick k if it reproduces the INS's digest, so a message stamped with a tick
    that is still pending waits beside the INS's and is dropped when the tick is
    produced.  Messages that cannot belong to the INS's stream are dropped and counted in
    :attr:`foreign` by reason (``shape``, ``nonfinite``, ``stale``, ``future``,
    ``unverified``: a marker whose digest does not verify, a sample with the stamp of
    the one used but other values, or an estimate without its digest): marker ticks must
    be newer than the newest tick taken and at most ``FUTURE_TICKS`` + 1 beyond the
    newest marker held; sample stamps must not be older than the last sample used nor
    more than one second of ticks ahead of the tick due; a queued message found ahead of
    the one used is dropped when its tick is processed.  A tick none of whose markers has
    verified while ``MAX_PENDING`` later ticks have one that does is given up (produced
    with no sample, counted in :attr:`lost`), so a forged marker cannot stall the
    stream.  A real sample with NaN (the ``ins_nonfinite`` fault) is announced by its
    marker and reaches the core's input guard, which rejects it exactly as offline.

    An estimate is taken only if it carries the digest of its own tick and values
    (:func:`flv_ros.ros.messages.estimate_verifies`; ``unverified`` otherwise), so a
    foreign estimate stamped with a pending tick never takes the estimator's place; of
    the estimates of one tick the first that verifies is used, later ones are ``stale``.
    ``estimate="latest"`` (real time): the newest verified estimate received is used,
    the controller never waits for the estimator.  ``now`` (real time) gives steady
    seconds, so that after a gap the tick due advances with the wall clock.
    """

    def __init__(
        self, rate_hz: float, callback: Callable[[int, Any, Any, Any], None], *,
        angle: bool, estimate: str = "none", estimate_size: int = 0,
        now: Callable[[], float] | None = None, max_queue: int = 10000,
    ):
        self.rate_hz = float(rate_hz)
        self._cb = callback
        self._use_angle = angle
        self._estimate = estimate  # none | join | latest
        self._est_size = estimate_size
        self._now = now
        self._max = max_queue
        self._pending: dict[int, list[tuple[int | None, int]]] = {}  # tick -> markers
        self._ticks: list[int] = []  # the pending ticks, ascending
        self._rates: deque = deque()
        self._angles: deque = deque()
        self._ests: deque = deque()
        # the join's memory, so a waiting head does not re-scan every pending tick
        # against the sample queues on every message (that was O(ticks x queue) per
        # message and starved the controller after a real-time INS restart):
        # * pending ticks found to verify, with the queue generation they were found at
        #   (a removal from a sample queue bumps it; an arrival cannot undo one);
        # * pending ticks found not to verify, until a sample with a stamp one of their
        #   markers announces arrives (``_waiting``: stamp -> ticks) or a new marker of
        #   theirs does (a removal cannot make a tick verify)
        self._queue_gen = 0
        self._verified: dict[int, int] = {}
        self._unverified: set[int] = set()
        self._waiting: dict[int, set[int]] = {}
        self.resolve_calls = 0  # _resolve evaluations (the join's work, for tests)
        self.latest_estimate: Any = None
        self._latest_k = -1
        self.last_marker = -1  # newest marker tick held
        self.t_marker = 0.0
        self.last_sample = -1  # newest sample tick used
        self.last_tick = -1  # newest tick emitted
        self._resolved = -1  # newest tick whose inputs were taken (or given up)
        self.foreign: dict[str, int] = {r: 0 for r in FOREIGN_REASONS}
        self.overflow = 0
        self.lost = 0
        self._horizon = int(self.rate_hz)  # one second of ticks

    def _reject(self, reason: str) -> None:
        self.foreign[reason] += 1

    def _due(self) -> int:
        """The newest tick that may legitimately be announced now (real time: plus the
        wall-clock advance since the newest marker held arrived, and ``LATENCY_SLACK_S``
        for that marker's own delivery latency, which a restarted INS need not share)."""
        due = self.last_marker + 1 + FUTURE_TICKS
        if self._now is not None and self.last_marker >= 0:
            due += int((self._now() - self.t_marker + LATENCY_SLACK_S) * self.rate_hz)
        return due

    # ------------------------------------------------------------ inputs
    def on_marker(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/tick`` message."""
        msg = m.v3_from_cdr(raw)
        mk = None if msg is None else m.marker_of(msg, self.rate_hz)
        if mk is None:
            self._reject("shape")
            return
        k, s, z = mk
        if k <= self._resolved:
            self._reject("stale")
            return
        if self.last_marker >= 0 and k > self._due():
            self._reject("future")
            return
        if s is None and z != m.marker_digest(k, None):
            self._reject("unverified")
            return
        cands = self._pending.get(k)
        if cands is None:
            cands = self._pending[k] = []
            bisect.insort(self._ticks, k)
        elif len(cands) >= MAX_CANDIDATES:
            self._reject("unverified")
            return
        cands.append((s, z))
        self._unverified.discard(k)
        if k > self.last_marker:
            self.last_marker = k
        if self._now is not None:
            self.t_marker = self._now()
        self._pump()

    def _sample(self, raw: bytes) -> m.Stamped3 | None:
        msg = m.v3_from_cdr(raw)
        if msg is None:
            self._reject("shape")
            return None
        k = _stamp_tick(msg, self.rate_hz)
        if k < self.last_sample:
            self._reject("nonfinite" if not msg.finite() else "stale")
            return None
        if self.last_marker >= 0 and k > self._due() + self._horizon:
            self._reject("nonfinite" if not msg.finite() else "future")
            return None
        return msg

    def on_rate(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/rate`` message."""
        msg = self._sample(raw)
        if msg is not None:
            self._put(self._rates, msg)
            self._wake(msg)
            self._pump()

    def on_angle(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/angle`` message."""
        msg = self._sample(raw)
        if msg is not None:
            self._put(self._angles, msg)
            self._wake(msg)
            self._pump()

    def on_estimate(self, raw: bytes) -> None:
        """A serialized ``/flv/estimator/modes`` message (kept as its data array)."""
        msg = m.f64_from_cdr(raw)
        why = "shape" if msg is None else m.array_problem(msg, self._est_size)
        if why:
            self._reject(why)
            return
        k = int(msg[1])
        newest = self._latest_k if self._estimate == "latest" else self.last_tick
        if k <= newest:
            self._reject("stale")
            return
        if self.last_marker >= 0 and k > self._due():
            self._reject("future")
            return
        if not m.estimate_verifies(msg):  # not the estimator's: no digest of its values
            self._reject("unverified")
            return
        if self._estimate == "latest":
            self.latest_estimate, self._latest_k = msg, k
            return
        self._put(self._ests, msg)
        self._pump()

    def _put(self, q: deque, msg: Any) -> None:
        q.append(msg)
        if len(q) > self._max:
            q.popleft()
            self.overflow += 1
            self._queue_gen += 1

    def _wake(self, msg: Any) -> None:
        """A sample stamped s arrived: the ticks waiting for stamp s may verify now."""
        for j in self._waiting.pop(_stamp_tick(msg, self.rate_hz), ()):
            self._unverified.discard(j)

    # ------------------------------------------------------------ the join
    def _verifies(self, k: int) -> bool:
        """Whether pending tick ``k`` has a marker that verifies (:meth:`_resolve`),
        remembered until something that could change the answer arrives or leaves."""
        if self._verified.get(k) == self._queue_gen:
            return True
        if k in self._unverified:
            return False
        ok = self._resolve(k)[0]
        if ok:
            self._verified[k] = self._queue_gen
        else:
            self._note_unverified(k)
        return ok

    def _forget(self, k: int, cands: list[tuple[int | None, int]]) -> None:
        """Drop what the join remembers of tick ``k`` (its markers ``cands``)."""
        self._verified.pop(k, None)
        self._unverified.discard(k)
        for s, _z in cands:
            waiting = self._waiting.get(s) if s is not None else None
            if waiting is not None:
                waiting.discard(k)
                if not waiting:
                    del self._waiting[s]

    def _note_unverified(self, k: int) -> None:
        self._unverified.add(k)
        for s, _z in self._pending[k]:
            if s is not None:
                self._waiting.setdefault(s, set()).add(k)

    def _find(self, q: deque, k: int, s: int, z: int, matches: Callable) -> int:
        """Index in ``q`` of the first message stamped ``s`` that matches digest ``z``
        of marker ``k``; -1 if none is queued."""
        rate_hz = self.rate_hz
        for i, msg in enumerate(q):
            if _stamp_tick(msg, rate_hz) == s and matches(z, k, s, msg):
                return i
        return -1

    def _drop_before(self, q: deque, i: int, s: int) -> None:
        """Drop the ``i`` messages queued before the one used (stamp ``s``), counted."""
        self._queue_gen += 1
        for _ in range(i):
            bad = q.popleft()
            k = _stamp_tick(bad, self.rate_hz)
            self._reject("nonfinite" if not bad.finite() else
                         "stale" if k < s else "future" if k > s else "unverified")
        q.popleft()

    def _resolve(self, k: int) -> tuple[bool, int | None, int, int]:
        """(verified, sample tick, rate index, angle index) of pending tick ``k``: its
        first marker that verifies (see the class docstring)."""
        self.resolve_calls += 1
        for s, z in self._pending[k]:
            if s is None:
                return True, None, -1, -1
            ir = self._find(self._rates, k, s, z, m.rate_matches)
            if ir < 0:
                continue
            ia = self._find(self._angles, k, s, z, m.angle_matches) if self._use_angle else -1
            if self._use_angle and ia < 0:
                continue
            return True, s, ir, ia
        return False, None, -1, -1

    def _pump(self) -> None:
        while self._ticks:
            k = self._ticks[0]
            ok, s, ir, ia = (False, None, -1, -1) if k in self._unverified \
                else self._resolve(k)
            if not ok:
                self._note_unverified(k)
                if not self._stalled():
                    return
                self.lost += 1  # never coming: produce the tick without a sample
                self.foreign["unverified"] += len(self._pending[k]) - 1
                self._forget(k, self._pending[k])
                self._pending[k] = [(None, 0)]
                continue
            est = None
            if self._estimate == "join":
                while self._ests and int(self._ests[0][1]) < k:
                    self._ests.popleft()
                    self._reject("stale")
                if not self._ests:
                    if not self._stalled():
                        return
                    self.lost += 1  # produce the tick without an estimate
                elif int(self._ests[0][1]) > k:  # cannot be ours (ours come in order)
                    self._ests.popleft()
                    self._reject("future")
                    continue
                else:
                    est = self._ests.popleft()
            elif self._estimate == "latest":
                est = self.latest_estimate
            self._ticks.pop(0)
            self._resolved = k
            cands = self._pending.pop(k)
            self._forget(k, cands)
            self.foreign["unverified"] += len(cands) - 1  # the markers not used
            rate = angle = None
            if s is not None:
                rate = self._rates[ir]
                self._drop_before(self._rates, ir, s)
                if self._use_angle:
                    angle = self._angles[ia]
                    self._drop_before(self._angles, ia, s)
                self.last_sample = s
            if k <= self.last_tick:  # already produced (real-time watchdog): late input
                continue
            self.last_tick = k
            self._cb(k, rate, angle, est)

    def _stalled(self) -> bool:
        """The head tick waits in vain: ``MAX_PENDING`` later ticks have a marker that
        verifies (forged markers alone cannot make the INS's tick be given up)."""
        if len(self._ticks) <= MAX_PENDING:
            return False
        later = self._ticks[1:]
        found = 0
        for i, j in enumerate(later):
            found += self._verifies(j)
            if found >= MAX_PENDING:
                return True
            if found + len(later) - 1 - i < MAX_PENDING:
                return False
        return False

    def emit_missing(self, k: int) -> None:
        """Produce tick ``k`` with no sample (real-time watchdog: the INS went silent)."""
        if k <= self.last_tick:
            return
        self.last_tick = k
        est = self.latest_estimate if self._estimate == "latest" else None
        self._cb(k, None, None, est)


class Overruns:
    """Counts handler calls that took longer than one period of the fixed rate (and the
    mean handler time, ``mean_us``)."""

    def values(self) -> dict[str, Any]:
        return {"overruns": self.count, "max_tick_ms": round(self.max_s * 1e3, 3),
                "mean_tick_us": round(1e6 * self.busy_s / max(self.calls, 1), 1)}

    def __init__(self, rate_hz: float):
        import time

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


# ------------------------------------------------------------------ the base node
class FlvNode(Node):
    """Base of the flv_ros nodes (see the module docstring).

    Subclasses implement :meth:`configure`: call :meth:`setup` with their own parameter
    specs, create their
    publishers/subscriptions, then register the loop endpoints whose matching makes the
    node ready (:meth:`track_inputs`, :meth:`track_outputs`).
    """

    def __init__(self, name: str, **kwargs: Any):
        super().__init__(name, **kwargs)
        self.params: dict[str, Any] = {}
        from rclpy.task import Future

        self.done_future = Future()  # completed when ``finished`` is set: ends the spin
        self.finished = False
        self.exit_code = 0
        self._inputs: list = []
        self._outputs: list = []
        self.counters: dict[str, Any] = {}
        self._health_pub = None
        self._was_ready = False
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        # identifies this process's incarnation (the plant waits for a new one on restart)
        self.instance = f"{os.getpid()}-{self._steady.now().nanoseconds}"

    @property
    def finished(self) -> bool:
        """The node is done: :func:`run_node` stops spinning and exits."""
        return self._finished

    @finished.setter
    def finished(self, value: bool) -> None:
        self._finished = bool(value)
        if self._finished and not self.done_future.done():
            self.done_future.set_result(True)

    def configure(self) -> None:
        """Declare parameters, load the core objects, create endpoints (subclasses)."""
        raise NotImplementedError

    def setup(self, specs: Sequence[ParamSpec] = ()) -> None:
        """Declare and validate the common and the node's parameters (raises InputError)."""
        self.params = declare_parameters(self, tuple(COMMON_PARAMS) + tuple(specs))

    @property
    def rate_hz(self) -> float:
        return float(self.params["rate_hz"])

    @property
    def lockstep(self) -> bool:
        return self.params["timing"] == "lockstep"

    def load_core_inputs(self) -> tuple[Vehicle, Scenario]:
        """Vehicle and scenario from the file parameters, the scenario at ``rate_hz``."""
        vehicle = load_vehicle(self.params["vehicle_file"] or None)
        scenario = load_scenario(self.params["scenario_file"] or None, vehicle=vehicle)
        if scenario.rate_hz != self.rate_hz:
            scenario = scenario.with_overrides(rate_hz=self.rate_hz)
        return vehicle, scenario

    def qos(self) -> QoSProfile:
        return loop_qos(self.params["qos_depth"])

    # ------------------------------------------------------------ health / readiness
    def start_health(self) -> None:
        """Publish health on /diagnostics every second (steady clock) and on readiness."""
        self._health_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS,
                                                 diagnostics_qos())
        self.create_timer(0.1, self._health_tick, clock=self._steady)
        self._last_health = -1e18

    def track_inputs(self, subs: Sequence) -> None:
        self._inputs.extend(subs)

    def track_outputs(self, pubs: Sequence) -> None:
        self._outputs.extend(pubs)

    def inputs_matched(self) -> bool:
        return all(s.get_publisher_count() >= 1 for s in self._inputs)

    def outputs_matched(self) -> bool:
        return all(p.get_subscription_count() >= 1 for p in self._outputs)

    def ready(self) -> bool:
        return self.inputs_matched() and self.outputs_matched()

    def health_values(self) -> dict[str, Any]:
        """Key/values published on /diagnostics (subclasses extend)."""
        return dict(self.counters)

    def health_level(self) -> tuple[int, str]:
        """(DiagnosticStatus level, message) of the node's health (subclasses refine)."""
        return DiagnosticStatus.OK, "running"

    def matched(self) -> dict[str, int]:
        """Readers matched by each of the node's loop publishers (``matched:<topic>``)."""
        return {f"matched:{p.topic_name}": p.get_subscription_count() for p in self._outputs}

    def _health_tick(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        ready = self.ready()
        sig = (ready, tuple(self.matched().values()))
        if sig != getattr(self, "_sig", None) or now - self._last_health >= HEALTH_PERIOD_S:
            self._sig = sig
            self._was_ready = ready
            self._last_health = now
            self.publish_health(ready)

    def publish_health(self, ready: bool | None = None) -> None:
        if self._health_pub is None:
            return
        ready = self.ready() if ready is None else ready
        values = {
            "ready": ready, "inputs_matched": self.inputs_matched(),
            "outputs_matched": self.outputs_matched(), "timing": self.params.get("timing"),
            "rate_hz": self.params.get("rate_hz"), "instance": self.instance,
        }
        values.update(self.matched())
        values.update(self.health_values())
        level, text = self.health_level()
        status = DiagnosticStatus(
            level=level, name=f"flv_ros: {self.get_name()}",
            message=text if ready else "waiting for peers", hardware_id="flv_ros",
            values=[KeyValue(key=str(k), value=_kv(v)) for k, v in values.items()],
        )
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._health_pub.publish(arr)

    def publish_final_health(self) -> None:
        """Last health message at shutdown, waited for until every reader acknowledged it."""
        if self._health_pub is None:
            return
        self.publish_health()
        from rclpy.duration import Duration

        with contextlib.suppress(Exception):
            self._health_pub.wait_for_all_acked(Duration(seconds=1.0))


def _kv(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def diagnostic_values(status: DiagnosticStatus) -> dict[str, str]:
    """Key/values of one DiagnosticStatus as a dict."""
    return {kv.key: kv.value for kv in status.values}


# ------------------------------------------------------------------ main loop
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
        # what exists now (modules, the core's tables) lives as long as the process: keep
        # it out of the collector's full passes (no multi-ms pauses in the tick loop)
        gc.collect()
        gc.freeze()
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
