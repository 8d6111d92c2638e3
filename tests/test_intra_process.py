"""The composed graph's in-process bus (:mod:`flv_ros.ros.intra_process`), on stand-ins
for rclpy's publishers, subscriptions and executor (no ROS needed): local readers get
every serialized message in publish order without recursion; DDS is written only while a
reader outside the process is matched, and the local readers drop exactly their DDS
copies while foreign messages still reach them, and the DDS writes are counted per topic;
a long drain yields to the executor and resumes; a batched step (the plant's tick) has its
messages delivered in publish order even when a delivery runs the next step; closing
restores the plain endpoints."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from flv_ros.ros import intra_process
from flv_ros.ros.intra_process import IntraProcessBus


class FakeSub:
    def __init__(self, topic: str, callback, raw: bool = True):
        self.topic_name, self.callback, self.raw = topic, callback, raw


class FakePub:
    """A publisher whose DDS write hands the bytes to every matched subscription later
    (as the executor would), counting matched readers like get_subscription_count."""

    def __init__(self, topic: str, dds: list, matched: list):
        self.topic_name, self._dds, self._matched = topic, dds, matched
        self.written: list = []

    def publish(self, msg) -> None:
        self.written.append(msg)
        self._dds.extend((s, msg) for s in self._matched)

    def get_subscription_count(self) -> int:
        return len(self._matched)


class FakeExecutor:
    def __init__(self):
        self.tasks: list = []

    def create_task(self, fn) -> None:
        self.tasks.append(fn)


def _node(subs=(), pubs=()):
    return SimpleNamespace(subscriptions=list(subs), publishers=list(pubs))


def _pipeline(outside: int = 0):
    """a publishes on /x; b reads /x and publishes on /y; c reads /y.  ``outside``
    extra DDS readers are matched on both topics."""
    dds: list = []
    log: list = []
    outside_x = [FakeSub("/x", lambda r: log.append(("out_x", r))) for _ in range(outside)]
    outside_y = [FakeSub("/y", lambda r: log.append(("out_y", r))) for _ in range(outside)]
    sub_b = FakeSub("/x", None)
    sub_c = FakeSub("/y", lambda r: log.append(("c", r)))
    pub_a = FakePub("/x", dds, [sub_b, *outside_x])
    pub_b = FakePub("/y", dds, [sub_c, *outside_y])

    def on_b(raw: bytes) -> None:
        log.append(("b", raw))
        pub_b.publish(raw + b"'")  # inside a delivery: must only queue

    sub_b.callback = on_b
    ex = FakeExecutor()
    bus = IntraProcessBus(ex)
    bus.add_nodes([_node(pubs=[pub_a]), _node(subs=[sub_b], pubs=[pub_b]), _node(subs=[sub_c])])
    return bus, pub_a, pub_b, dds, log, ex


def _run_dds(dds: list) -> None:
    while dds:
        sub, msg = dds.pop(0)
        sub.callback(msg)


def test_local_delivery_in_publish_order_and_no_dds_without_outside_readers():
    bus, pub_a, pub_b, dds, log, _ex = _pipeline()
    pub_a.publish(b"1")
    pub_a.publish(b"2")
    assert log == [("b", b"1"), ("c", b"1'"), ("b", b"2"), ("c", b"2'")]
    assert pub_a.written == [] and pub_b.written == [] and dds == []
    assert bus.local_deliveries == 4 and bus.dds_writes == 0


def test_outside_reader_gets_every_message_and_local_readers_drop_their_copies():
    bus, pub_a, pub_b, dds, log, _ex = _pipeline(outside=1)
    pub_a.publish(b"1")
    assert pub_a.written == [b"1"] and pub_b.written == [b"1'"]
    _run_dds(dds)  # the DDS copies arrive: b and c have theirs already
    assert log == [("b", b"1"), ("c", b"1'"), ("out_x", b"1"), ("out_y", b"1'")]
    assert bus.dds_writes == 2


def test_foreign_message_on_dds_reaches_the_local_reader():
    bus, pub_a, _pub_b, dds, log, _ex = _pipeline(outside=1)
    pub_a.publish(b"1")
    _run_dds(dds)
    sub_b = bus.readers["/x"][0].subscription
    sub_b.callback(b"1")  # the same bytes again, from another process: not a copy now
    sub_b.callback(b"foreign")
    assert [e for e in log if e[0] == "b"] == [("b", b"1"), ("b", b"1"), ("b", b"foreign")]


def test_message_objects_go_to_dds_and_unread_topics_are_not_written(monkeypatch):
    monkeypatch.setattr(intra_process, "MATCHED_REFRESH_S", -1.0)  # ask DDS every time
    dds: list = []
    outside = FakeSub("/z", lambda r: None)
    pub = FakePub("/diagnostics", dds, [])
    sub = FakeSub("/diagnostics", lambda m, info: None, raw=False)  # takes info: not local
    pub2 = FakePub("/z", dds, [])
    bus = IntraProcessBus(FakeExecutor())
    bus.add_nodes([_node(subs=[sub], pubs=[pub, pub2])])
    obj = object()
    pub.publish(obj)
    pub2.publish(b"nobody reads this")
    pub2._matched.append(outside)  # a reader appears on /z
    pub2.publish(b"raw")
    assert pub.written == [obj] and pub2.written == [b"raw"]
    assert bus.local_deliveries == 0 and bus.dds_writes == 1


def test_message_object_readers_get_the_message_deserialized_and_drop_their_copies():
    from rclpy.serialization import deserialize_message
    from rosgraph_msgs.msg import Clock

    from flv_ros.wire.cdr import clock_cdr

    dds: list = []
    got: list = []
    sub = FakeSub("/clock", got.append, raw=False)
    sub.msg_type = Clock
    outside = FakeSub("/clock", lambda r: None)
    pub = FakePub("/clock", dds, [sub, outside])
    bus = IntraProcessBus(FakeExecutor())
    bus.add_nodes([_node(subs=[sub]), _node(pubs=[pub])])
    pub.publish(clock_cdr(1_500_000_002))
    assert [(m.clock.sec, m.clock.nanosec) for m in got] == [(1, 500_000_002)]
    for reader, raw in dds:  # the DDS copies: rclpy hands the local reader an object
        reader.callback(raw if reader is outside else deserialize_message(raw, Clock))
    assert len(got) == 1  # its own copy dropped
    sub.callback(Clock())  # a foreign clock message still reaches it
    assert len(got) == 2 and bus.dds_writes == 1


@pytest.mark.parametrize("ns", [0, 1, 999_999_999, 1_000_000_000, 1_500_000_002,
                                (1 << 31) * 1_000_000_000 - 1])
def test_the_bus_builds_clock_messages_as_rclpy_deserializes_them(ns):
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock

    from flv_ros.wire.cdr import clock_cdr

    raw = clock_cdr(ns)
    built = intra_process._decoder(Clock)(raw)
    assert built == deserialize_message(raw, Clock)
    assert serialize_message(built) == raw
    # a big-endian clock (another publisher's encoding) takes rclpy's deserializer
    big = b"\x00\x00\x00\x00" + (ns // 1_000_000_000).to_bytes(4, "big", signed=True) \
        + (ns % 1_000_000_000).to_bytes(4, "big")
    assert intra_process._clock_message(big) is None
    assert intra_process._decoder(Clock)(big) == deserialize_message(big, Clock)


def test_long_drain_yields_to_the_executor_and_resumes(monkeypatch):
    bus, pub_a, _pub_b, _dds, log, ex = _pipeline()
    clock = iter(range(1000))
    monkeypatch.setattr(intra_process, "perf_counter", lambda: next(clock))
    monkeypatch.setattr(intra_process, "DRAIN_SLICE_S", 0.5)
    pub_a.publish(b"1")  # b runs, then the slice is over with c's delivery queued
    assert log == [("b", b"1")] and len(ex.tasks) == 1
    pub_a.publish(b"2")  # queued behind; one resume task only
    assert len(ex.tasks) == 1
    while ex.tasks:
        ex.tasks.pop(0)()
    assert log == [("b", b"1"), ("c", b"1'"), ("b", b"2"), ("c", b"2'")]


def test_pending_copies_are_bounded(monkeypatch):
    monkeypatch.setattr(intra_process, "MAX_PENDING_COPIES", 3)
    bus, pub_a, _pub_b, dds, _log, _ex = _pipeline(outside=1)
    for i in range(10):
        pub_a.publish(str(i).encode())
    dds.clear()  # DDS lost every copy
    assert len(bus.readers["/x"][0].pending) == 3


def test_close_restores_the_plain_endpoints():
    bus, pub_a, _pub_b, dds, log, _ex = _pipeline()
    sub_b = bus.readers["/x"][0].subscription
    bus.close()
    pub_a.publish(b"1")
    assert pub_a.written == [b"1"] and log == []
    _run_dds(dds)
    assert log[0] == ("b", b"1")
    assert sub_b.callback.__name__ == "on_b"


@pytest.mark.parametrize("n", [1, 3])
def test_every_local_reader_of_a_topic_gets_the_message(n):
    dds: list = []
    got: list = []
    subs = [FakeSub("/x", lambda r, i=i: got.append((i, r))) for i in range(n)]
    pub = FakePub("/x", dds, subs)
    bus = IntraProcessBus(FakeExecutor())
    bus.add_nodes([_node(pubs=[pub]), _node(subs=subs)])
    pub.publish(b"m")
    assert got == [(i, b"m") for i in range(n)] and dds == []


class _Stepper:
    """The plant's tick, stand-in: ``step(k)`` publishes k on /t, then on /c; the local
    reader of /t answers with ``step(k + 1)`` (the lockstep loop, inside the drain)."""

    def __init__(self, bus: IntraProcessBus, ticks: int):
        self.dds: list = []
        self.clock: list[int] = []
        sub_t = FakeSub("/t", lambda r: int(r) + 1 < ticks and self.step(int(r) + 1))
        sub_c = FakeSub("/c", lambda r: self.clock.append(int(r)))
        self.pub_t = FakePub("/t", self.dds, [sub_t])
        self.pub_c = FakePub("/c", self.dds, [sub_c])
        bus.add_nodes([_node(pubs=[self.pub_t, self.pub_c]), _node(subs=[sub_t, sub_c])])

    def step(self, k: int) -> None:
        self.pub_t.publish(str(k).encode())
        self.pub_c.publish(str(k).encode())


def test_a_batched_step_delivers_its_messages_in_tick_order():
    bus = IntraProcessBus(FakeExecutor())
    plain = _Stepper(bus, ticks=5)
    plain.step(0)
    # unbatched, the first publish runs the loop ahead: /c of tick 0 comes last
    assert plain.clock == [1, 2, 3, 4, 0]
    bus = IntraProcessBus(FakeExecutor())
    s = _Stepper(bus, ticks=5)
    bus.batched(s, "step")
    s.step(0)
    assert s.clock == [0, 1, 2, 3, 4] and s.dds == []
    bus.close()
    assert "step" not in vars(s)  # the class's method again
    s.step(7)
    assert s.clock == [0, 1, 2, 3, 4] and len(s.dds) == 2  # plain DDS after close


def test_dds_writes_are_counted_per_topic():
    bus, pub_a, _pub_b, dds, _log, _ex = _pipeline(outside=1)
    for i in range(3):
        pub_a.publish(str(i).encode())
    assert bus.dds_writes_by_topic == {"/x": 3, "/y": 3} and bus.dds_writes == 6
