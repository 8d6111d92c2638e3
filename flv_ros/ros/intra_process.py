"""In-process delivery for the composed graph: rclcpp's intra-process idea, in rclpy.

In one process the loop's messages need not cross DDS.  A serialized message that one of
the composed nodes publishes is handed straight to the *local* readers of its topic (the
raw subscriptions of the composed nodes), in publish order, and written to DDS only when
a reader outside them is matched::

    outside(topic) = publisher.get_subscription_count() - len(local readers of topic)
                     (asked at most every MATCHED_REFRESH_S)
    publish(raw):  deliver raw to every local reader;  DDS write  iff  outside > 0

so ``ros2 topic echo``, a recorder, a capture or a monitor in another process see every
message as before, and the graph's endpoints are the same DDS endpoints (``ros2 topic info``
and the readiness handshake, which counts matched endpoints, are unchanged).  A topic no
reader is matched to at all (``/flv/plant/deflection`` with nobody echoing it) is not
written.  A local reader that takes message objects (the ``/clock`` subscription of each
node's rclpy time source, with ``use_sim_time``) gets the message deserialized, once per
publish for all of them (a ``Clock`` is built from its two fields, a third of the cost of
rclpy's deserializer), so the nodes' sim time advances in publish order with the tick
instead of one DDS hop behind.
Messages published as message objects (``/diagnostics``) and messages from other
processes (a foreign publisher, a restarted node) take the DDS path as before.

These rules keep the delivery exact:

* **No duplicates.**  When a DDS write happens (an outside reader exists), the local
  readers, being matched DDS readers too, also get a DDS copy.  Each local reader
  remembers the bytes written to DDS since its local delivery (at most
  ``MAX_PENDING_COPIES``, oldest forgotten first) and drops exactly one DDS copy per
  write; every other DDS message reaches its callback as before (so foreign messages are
  still checked and counted).
* **No recursion, no starvation.**  A publish inside a delivered callback only queues;
  the outermost publish drains the queue (FIFO) for at most ``DRAIN_SLICE_S`` and then
  hands the rest to the executor as a task, so the nodes' timers, the parameter services
  and the spin loop's signal check keep running in a lockstep run that never waits.
* **A step's messages in order.**  :meth:`IntraProcessBus.batched` wraps a function that
  publishes several messages (the plant's tick: truth, ``/clock``, deflection) so that
  all of them are queued before the first is delivered.  Otherwise the first publish of
  a drain slice would run the whole loop, ticks ahead, before the step's next publish:
  a local reader of ``/clock`` (the recorder) and the DDS ``/clock`` would see t_k after
  t_k+1 ... t_k+6.

What it saves (``scripts/bench graph``): per message, the DDS write and read and the
executor's dispatch, about 15-30 us each on this machine, for the eleven loop messages of
a tick.
"""

from __future__ import annotations

import inspect
from collections import deque
from collections.abc import Callable, Iterable
from time import perf_counter
from typing import Any

from flv_ros.wire.cdr import clock_ns_from_cdr

DRAIN_SLICE_S = 0.005  # longest stretch of local deliveries before yielding to the executor
MAX_PENDING_COPIES = 4096  # DDS copies a local reader waits for at most (then forgets)
# how old the matched-reader count may be (asking DDS on every publish costs more than
# the rest of the local delivery; a reader that appears is seen within this, well inside
# the time DDS discovery itself takes)
MATCHED_REFRESH_S = 0.02


class _LocalReader:
    """A subscription of a composed node: local deliveries in, its DDS copies out.

    A raw subscription's callback gets the bytes; any other (``msg_type`` known) gets
    them deserialized, and its DDS copies are recognised by their serialized bytes.
    """

    def __init__(self, subscription: Any) -> None:
        self.subscription = subscription
        self.callback: Callable[[Any], None] = subscription.callback
        self.raw = bool(getattr(subscription, "raw", False))
        if self.raw:
            self.deliver: Callable[[bytes], None] = self.callback
        else:
            from rclpy.serialization import serialize_message

            decode, callback = _decoder(subscription.msg_type), self.callback
            self._serialize = serialize_message
            self.deliver = lambda raw: callback(decode(raw))
        self.pending: dict[bytes, int] = {}  # bytes written to DDS -> copies to drop
        subscription.callback = self._from_dds

    def expect_copy(self, raw: bytes) -> None:
        pending = self.pending
        pending[raw] = pending.get(raw, 0) + 1
        if len(pending) > MAX_PENDING_COPIES:  # a copy DDS never delivered: forget it
            del pending[next(iter(pending))]

    def _from_dds(self, msg: Any) -> None:
        pending = self.pending
        if not pending:
            self.callback(msg)  # not ours: a foreign or restarted publisher's message
            return
        raw = msg if self.raw else self._serialize(msg)
        n = pending.get(raw)
        if n is None:
            self.callback(msg)
        elif n > 1:
            pending[raw] = n - 1
        else:
            del pending[raw]

    def restore(self) -> None:
        self.subscription.callback = self.callback


_DECODERS: dict[Any, Callable[[bytes], Any]] = {}


def _clock_message(raw: bytes) -> Any:
    """The ``rosgraph_msgs/Clock`` of a little-endian serialized one (None otherwise):
    built from its two fields, a third of the cost of rclpy's generic deserializer."""
    from builtin_interfaces.msg import Time
    from rosgraph_msgs.msg import Clock

    ns = clock_ns_from_cdr(raw)
    if ns is None:
        return None
    sec, nanosec = divmod(ns, 1_000_000_000)
    return Clock(clock=Time(sec=sec, nanosec=nanosec))


# message types the bus builds itself (one per tick: the nodes' /clock time sources)
_BUILDERS: dict[str, Callable[[bytes], Any]] = {"rosgraph_msgs/msg/Clock": _clock_message}


def _type_name(msg_type: Any) -> str:
    """``pkg/msg/Name`` of a message class."""
    return f"{msg_type.__module__.split('.')[0]}/msg/{msg_type.__name__}"


def _decoder(msg_type: Any) -> Callable[[bytes], Any]:
    """Deserializer of ``msg_type`` that decodes each published message once: the readers
    of one publish share the message object (rclcpp's intra-process ``const`` message;
    the rclpy time source only reads it)."""
    if msg_type not in _DECODERS:
        from rclpy.serialization import deserialize_message

        build = _BUILDERS.get(_type_name(msg_type))
        last: list[Any] = [None, None]  # the bytes last decoded, their message

        def decode(raw: bytes) -> Any:
            if raw is not last[0]:
                msg = build(raw) if build is not None else None
                last[0], last[1] = raw, (msg if msg is not None
                                         else deserialize_message(raw, msg_type))
            return last[1]

        _DECODERS[msg_type] = decode
    return _DECODERS[msg_type]


def _message_only(sub: Any) -> bool:
    """``sub`` takes deserialized messages with a one-argument callback."""
    if getattr(sub, "msg_type", None) is None:
        return False
    try:
        inspect.signature(sub.callback).bind(object())
    except TypeError:
        return False
    return True


class IntraProcessBus:
    """Local delivery between the nodes of one process (see the module docstring).

    Parameters
    ----------
    executor : rclpy executor
        The executor spinning the nodes (takes the rest of a long drain as a task).
    """

    def __init__(self, executor: Any) -> None:
        self.executor = executor
        self.readers: dict[str, list[_LocalReader]] = {}
        self._queue: deque[tuple[Callable[[bytes], None], bytes]] = deque()
        self._draining = False
        self._scheduled = False
        self._wrapped: list[Any] = []
        self._batched: list[tuple[Any, str, Any]] = []
        self.local_deliveries = 0  # messages handed to a local reader
        # serialized messages also written to DDS, per topic (an outside reader was matched)
        self.dds_writes_by_topic: dict[str, int] = {}

    @property
    def dds_writes(self) -> int:
        """Serialized messages with local readers also written to DDS, all topics."""
        return sum(self.dds_writes_by_topic.values())

    def add_node(self, node: Any) -> None:
        """Make ``node``'s subscriptions local readers and its publishers local-first
        (a callback that also takes the message info stays a plain DDS reader)."""
        for sub in node.subscriptions:
            if getattr(sub, "raw", False) or _message_only(sub):
                self.readers.setdefault(sub.topic_name, []).append(_LocalReader(sub))
        for pub in node.publishers:
            self._wrap(pub)

    def add_nodes(self, nodes: Iterable[Any]) -> None:
        for node in nodes:
            self.add_node(node)

    def _wrap(self, pub: Any) -> None:
        topic = pub.topic_name
        readers = self.readers.setdefault(topic, [])
        dds_publish = pub.publish
        queue = self._queue
        drain = self.drain
        writes = self.dds_writes_by_topic
        matched = [0, -1.0]  # readers matched on DDS, when last asked (perf_counter s)

        def publish(msg: Any) -> None:
            if not isinstance(msg, bytes):
                dds_publish(msg)
                return
            now = perf_counter()
            if now - matched[1] > MATCHED_REFRESH_S:
                matched[0], matched[1] = pub.get_subscription_count(), now
            if matched[0] > len(readers):  # a reader outside the process
                dds_publish(msg)
                writes[topic] = writes.get(topic, 0) + 1
                for r in readers:
                    r.expect_copy(msg)
            if readers:
                for r in readers:
                    queue.append((r.deliver, msg))
                drain()

        pub.publish = publish  # the node's own publisher object, local-first
        self._wrapped.append(pub)

    def batched(self, owner: Any, name: str) -> None:
        """Make ``owner.name()`` deliver its publishes after it returns, in order.

        Inside a drain (nested) the call only queues anyway; called from outside, the
        deliveries are held until it returns and then drained.
        """
        step = getattr(owner, name)

        def call(*args: Any, **kwargs: Any) -> Any:
            if self._draining:
                return step(*args, **kwargs)
            self._draining = True
            try:
                return step(*args, **kwargs)
            finally:
                self._draining = False
                self.drain()

        self._batched.append((owner, name, owner.__dict__.get(name)))
        setattr(owner, name, call)

    def drain(self) -> None:
        """Run the queued local deliveries (FIFO); the outermost call only."""
        if self._draining:
            return
        self._draining = True
        queue = self._queue
        end = perf_counter() + DRAIN_SLICE_S
        try:
            while queue:
                deliver, raw = queue.popleft()
                self.local_deliveries += 1
                deliver(raw)
                if queue and perf_counter() > end:
                    self._yield()
                    break
        finally:
            self._draining = False

    def _yield(self) -> None:
        if not self._scheduled:
            self._scheduled = True
            self.executor.create_task(self._resume)

    def _resume(self) -> None:
        self._scheduled = False
        self.drain()

    def close(self) -> None:
        """Back to plain DDS endpoints (queued deliveries are dropped)."""
        self._queue.clear()
        for pub in self._wrapped:
            pub.__dict__.pop("publish", None)
        for owner, name, own in self._batched:  # the instance's own attribute, if any
            if own is None:
                owner.__dict__.pop(name, None)
            else:
                setattr(owner, name, own)
        for readers in self.readers.values():
            for r in readers:
                r.restore()
        self._wrapped, self._batched, self.readers = [], [], {}
