"""The per-tick input join (:class:`flv_ros.wire.tick_inputs.TickInputs`) without a graph.

Pure logic, no rclpy: the INS's stream of one run is fed as the serialized messages the
nodes' raw subscriptions deliver (:func:`flv_ros.wire.cdr.v3_cdr`, the markers
``Int64MultiArray``), with intruders
(foreign samples, forged markers, foreign estimates) between them; every tick must be
the INS's (and the estimator's), every intruder counted by reason.
"""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.wire.cdr import INS_MARKER_CODEC, v3_cdr
from flv_ros.wire.markers import ins_marker_ints
from flv_ros.wire.topics import tick_to_stamp_ns

RATE = 500.0


def sample(s: int, pair) -> tuple[int, float, float, float]:
    """(stamp ns, x, y, z) of an INS sample stamped tick ``s`` with (pitch, yaw) ``pair``."""
    return tick_to_stamp_ns(s, RATE), 0.0, float(pair[0]), float(pair[1])


def marker(k: int, s: int | None, rate=None, angle=None) -> tuple[int, int, int]:
    """(k, sample_k, digest) of the INS's marker ``k`` announcing samples stamped ``s``."""
    return ins_marker_ints(k, s, rate, angle)


def _ins_stream(n: int, dropouts=(), latency: int = 0):
    """The INS's messages of ticks 0..n-1 as (topic, msg) in publishing order."""
    out = []
    for k in range(n):
        if k in dropouts:
            out.append(("tick", marker(k, None)))
            continue
        s = max(k - latency, 0)
        rate, angle = (0.01 * s, -0.02 * s), (0.1 * s, 0.2 * s)
        out += [("rate", sample(s, rate)), ("angle", sample(s, angle)),
                ("tick", marker(k, s, rate, angle))]
    return out


def _feed(inputs, stream):
    for topic, msg in stream:  # serialized, as the nodes' subscriptions deliver them
        if topic == "tick":
            inputs.on_marker(INS_MARKER_CODEC.encode(np.array(msg)))
        else:
            {"rate": inputs.on_rate, "angle": inputs.on_angle}[topic](v3_cdr(*msg))


@pytest.mark.parametrize("angle", [True, False], ids=["controller", "estimator"])
def test_intruder_with_pending_tick_never_paired(angle):
    """No graph: intruders stamped with ticks still pending (same stamp as the INS's next
    samples, forged markers of those ticks, delivered and dropout) arrive before the INS's
    own messages; every tick is still the INS's sample, and every intruder is counted."""
    from flv_ros.wire.tick_inputs import TickInputs

    got = {}
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.__setitem__(
        k, None if r is None else (r.y, r.z, a.y if a else None)), angle=angle)
    stream = _ins_stream(40, dropouts=(12, 13), latency=1)
    _feed(inputs, stream[:30])  # ticks 0..9 produced
    assert inputs.last_tick == 9
    n_intruders = 0
    for k in range(10, 16):  # intruders first, for ticks 10..15 (pending)
        fake = sample(k - 1, (1.0, 1.0))
        forged = marker(k, k - 1, (1.0, 1.0), (1.0, 1.0))
        forged = (*forged[:2], k)  # a foreign publisher's own count, not the digest
        fake_drop = marker(k, None)
        fake_drop = (*fake_drop[:2], fake_drop[2] + 1)
        intr = [("rate", fake), ("angle", fake), ("tick", forged)]
        if k <= 12:  # within FUTURE_TICKS of the newest marker held: held as candidates
            intr.append(("tick", fake_drop))
        _feed(inputs, intr)
        n_intruders += 3 + (k <= 12) - (not angle)
    _feed(inputs, stream[30:])
    want = {k: None if k in (12, 13) else (0.01 * max(k - 1, 0), -0.02 * max(k - 1, 0),
                                           0.1 * max(k - 1, 0) if angle else None)
            for k in range(40)}
    assert got == want
    assert inputs.lost == 0
    # the intruders fed to a topic the consumer does not read are not seen at all
    assert sum(inputs.foreign.values()) == n_intruders, inputs.foreign


def test_foreign_estimate_with_pending_tick_never_used():
    """No graph: the controller's lockstep join (``estimate="join"``); before the
    estimator's estimate of each pending tick arrive foreign estimates stamped with it
    (values no marker vouches for, a foreign marker, the layout of version 1), and the
    estimator's marker arrives before or after its estimate; every tick takes the
    estimator's, every intruder is counted, and a second verified estimate of a tick
    already produced is stale."""
    from flv_ros import wire as m
    from flv_ros.wire.cdr import ArrayCodec
    from flv_ros.wire.layouts import ArrayLayout
    from flv_ros.wire.tick_inputs import TickInputs

    got = {}
    inputs = TickInputs(RATE, lambda k, _r, _a, e: got.__setitem__(k, e), angle=True,
                        estimate="join")

    def estimate(k: int, x: float) -> np.ndarray:
        d = np.full(m.ESTIMATE_SIZE, x)
        d[0] = m.tick_time(k, RATE)
        return d

    def feed_est(d: np.ndarray, *, marker: bool = True, first: bool = False) -> None:
        k = m.estimate_tick(d, RATE)
        mk = m.estimate_marker_cdr(k, m.estimate_digest_of(k, d))
        if marker and first:
            inputs.on_estimate_marker(mk)
        if d.size == m.ESTIMATE_SIZE:
            inputs.on_estimate(m.estimate_cdr_of(d))
        else:
            inputs.on_estimate(ArrayCodec(ArrayLayout((), 0), d.size).encode(d))
        if marker and not first:
            inputs.on_estimate_marker(mk)

    stream = _ins_stream(30)
    n_intruders = 0
    for k in range(30):
        _feed(inputs, stream[3 * k:3 * k + 3])  # the INS's tick k: waits for the estimate
        if k % 2:
            feed_est(estimate(k, 2.0), marker=False)  # no marker vouches for it
            inputs.on_estimate_marker(m.estimate_marker_cdr(k, k))  # a foreign marker
            v1 = np.full(29, 1.0)
            v1[0], v1[1] = m.tick_time(k, RATE), k
            v1[2] = m.estimate_digest(k, v1[0], v1[3:])  # version 1: digest inside
            feed_est(v1, marker=False)
            n_intruders += 3
            assert k not in got
        feed_est(estimate(k, 0.5 + k), first=k % 3 == 0)
        assert k in got
        if k % 5 == 4:  # a verified duplicate of the tick just produced
            feed_est(estimate(k, 9.0))
            n_intruders += 2  # the estimate and its marker
    assert sorted(got) == list(range(30))
    for k, e in got.items():
        assert e.tobytes() == estimate(k, 0.5 + k).tobytes(), k
    assert inputs.lost == 0
    assert sum(inputs.foreign.values()) == n_intruders, inputs.foreign
    assert (inputs.foreign["unverified"], inputs.foreign["shape"], inputs.foreign["stale"]) \
        == (2 * 15, 15, 2 * 6)

    # real time (estimate="latest"): the newest estimate that verifies is the one used
    got.clear()
    inputs = TickInputs(RATE, lambda k, _r, _a, e: got.__setitem__(k, e), angle=True,
                        estimate="latest")
    for k in range(10):
        feed_est(estimate(k, 0.5 + k))
        feed_est(estimate(k + 1, 2.0), marker=False)
        inputs.on_estimate_marker(m.estimate_marker_cdr(k + 1, 1))
        _feed(inputs, stream[3 * k:3 * k + 3])
    assert [got[k].tobytes() for k in range(10)] == \
        [estimate(k, 0.5 + k).tobytes() for k in range(10)]
    # each foreign pair is dropped once the estimator's estimate of its tick verifies
    # (the last one, of tick 10, is still held)
    assert inputs.foreign["unverified"] == 2 * 9


def test_forged_markers_cannot_stall_or_drop_a_tick():
    """Forged markers of a pending tick whose samples never come do not make the INS's
    tick be given up (MAX_PENDING counts only ticks whose marker verifies)."""
    from flv_ros.wire.tick_inputs import MAX_PENDING, TickInputs

    got = []
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.append((k, r is not None)), angle=True)
    stream = _ins_stream(5 + MAX_PENDING)
    _feed(inputs, stream[:15])  # ticks 0..4
    k = 5  # its rate arrives late; forged markers keep arriving meanwhile
    for i in range(2 * MAX_PENDING):  # each within FUTURE_TICKS of the newest held
        forged = (*marker(k + 2 + 2 * i, k, (1.0, 1.0), (1.0, 1.0))[:2], 7)
        _feed(inputs, [("tick", forged)])
    rate5, angle5, tick5 = stream[15:18]
    _feed(inputs, [angle5, tick5])
    assert inputs.last_tick == 4
    assert len(inputs._ticks) > MAX_PENDING
    _feed(inputs, [rate5, *stream[18:]])
    assert got == [(j, True) for j in range(5 + MAX_PENDING)]
    assert inputs.lost == 0


@pytest.mark.parametrize("markers_first", [False, True], ids=["in-order", "markers-first"])
def test_lost_sample_given_up_with_linear_work(markers_first):
    """A tick whose rate message never comes (lost, e.g. around an INS restart) while the
    INS goes on delivering: it is given up once MAX_PENDING later ticks verify, every
    other tick keeps its sample, and the join's work (``_resolve`` evaluations) stays
    linear in the messages, also when the later ticks' markers all arrive before their
    samples.  Before the join remembered its results, the waiting head re-checked every
    later tick against the whole sample queue on every message (measured: 356 / 32 705
    evaluations for these streams; now 206 / 504), and after a real-time INS restart a
    controller was found still busy in that loop 7 s after SIGINT (py-spy), killed by the
    launcher."""
    from flv_ros.wire.tick_inputs import MAX_PENDING, TickInputs

    got = []
    inputs = TickInputs(RATE, lambda k, r, a, _e: got.append((k, r is not None)), angle=True)
    n = 5 + 3 * MAX_PENDING
    stream = _ins_stream(n)
    lost = 5
    del stream[3 * lost]  # tick 5's rate message
    if markers_first:  # from tick 6 on: every marker, then every sample
        head, tail = stream[:3 * lost + 1], stream[3 * lost + 1:]
        stream = head + [x for x in tail if x[0] == "tick"] + [x for x in tail if x[0] != "tick"]
    _feed(inputs, stream)
    assert sorted(got) == [(k, k != lost) for k in range(n)]
    assert inputs.lost == 1
    assert inputs.resolve_calls <= 3 * len(stream), inputs.resolve_calls


def test_watchdog_ticks_without_sample_then_late_input_ignored():
    """Real time: the controller's watchdog produces overdue ticks with no sample
    (``emit_missing``) and the newest estimate; the INS's messages of those ticks arriving
    later are not produced again, and the ticks after them take their samples."""
    from flv_ros.wire.tick_inputs import TickInputs

    got = []
    inputs = TickInputs(RATE, lambda k, r, _a, e: got.append((k, None if r is None else r.y)),
                        angle=True, now=lambda: 0.0)
    stream = _ins_stream(12)
    _feed(inputs, stream[:15])  # ticks 0..4
    for k in (5, 6, 7):  # the INS is silent: the watchdog's ticks
        inputs.emit_missing(k)
    inputs.emit_missing(6)  # already produced: nothing
    _feed(inputs, stream[15:])  # the INS's ticks 5..11 arrive late
    assert got == [(k, 0.01 * k) for k in range(5)] + [(5, None), (6, None), (7, None)] \
        + [(k, 0.01 * k) for k in range(8, 12)]
    assert inputs.last_tick == 11 and inputs.lost == 0


@pytest.mark.parametrize("marker_first", [False, True], ids=["command-first", "marker-first"])
def test_pair_join_takes_the_vouched_payload_in_either_order(marker_first):
    """The plant's join of commands with the controller's markers
    (:class:`flv_ros.wire.pair_join.PairJoin`): for each tick the command a marker of the
    tick vouches for is taken, in either arrival order; foreign commands of the tick
    (before it) and foreign markers, repeated ones too, are dropped and counted once
    each; a marker of a tick already taken is foreign."""
    from flv_ros.wire.digest import command_digest
    from flv_ros.wire.pair_join import MAX_CANDIDATES, PairJoin

    dropped = {"payload": 0, "marker": 0}
    join = PairJoin(command_digest, lambda what, n: dropped.__setitem__(what, dropped[what] + n))
    used = {}
    for k in range(20):
        u = (0.001 * k, -0.002 * k)
        got = []
        if k % 2:
            got += [join.on_payload(k, (1.0, 1.0)), join.on_marker(k, 99), join.on_marker(k, 99)]
        pair = [("payload", u), ("marker", command_digest(k, u))]
        for what, x in (pair[::-1] if marker_first else pair):
            got.append(join.on_payload(k, x) if what == "payload" else join.on_marker(k, x))
        taken = [g for g in got if g is not None]
        assert len(taken) == 1
        used[k] = taken[0]
    assert used == {k: (0.001 * k, -0.002 * k) for k in range(20)}
    assert dropped == {"payload": 10, "marker": 20}
    assert join.on_marker(5, 1) is None and dropped["marker"] == 21  # tick already taken
    for i in range(MAX_CANDIDATES + 2):  # a flood of one tick is bounded
        join.on_payload(30, (float(i), 0.0))
    assert dropped["payload"] == 12
    join.drop_through(30)
    assert dropped["payload"] == 12 + MAX_CANDIDATES
