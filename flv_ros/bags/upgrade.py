"""A bag of an older layout version, rewritten for replay into today's graph.

``flv-ros replay`` republishes a bag's raw messages; today's estimator, controller and
plant accept only layout version 3 (:mod:`flv_ros.wire.markers`).  A bag of version 2,
1 (or 0) is rewritten in memory, message by message, in the recorded order:

* ``/flv/estimator/modes`` of version 2 (25 values) that its marker vouches for becomes
  today's layout (:func:`flv_ros.wire.legacy.v2_estimate_to_current`) followed by its
  new ``/flv/estimator/tick`` marker; the old markers are dropped;

* ``/flv/ins/tick`` (``Vector3Stamped``, :func:`flv_ros.wire.legacy.v1_marker_of`) becomes
  the ``Int64MultiArray`` ``[k, sample_k, digest]``; a version 0 bag (the digest field
  was the INS's sample count) gets each tick's digest computed from its own rate and
  angle messages the tick's first marker announces (the rule those bags were scored by);
  malformed markers are dropped;
* ``/flv/estimator/modes`` of version 1 (digest at data[2], verified) or 0 (the tick
  sequence) becomes today's layout, each followed by its ``/flv/estimator/tick`` marker
  (so is a version 2 estimate replayed without its marker topic);
* ``/flv/controller/command`` of version 1 (digest in ``vector.x``, verified) gets
  ``x`` = 0 and is followed by its ``/flv/controller/tick`` marker.

Other messages (foreign input recorded then) are left as they are.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flv_ros import wire as m
from flv_ros.wire import legacy
from flv_ros.wire.nodes import INT64_ARRAY, VECTOR3_STAMPED


@dataclass
class Stream:
    """Messages to replay, in order: per message the log time, topic index and bytes;
    ``topics`` maps a topic to (type, offered QoS)."""

    names: list[str]
    topics: dict[str, tuple[str, list]]
    log: list[int] = field(default_factory=list)
    ti: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def of(self, topic: str) -> list[int]:
        """Indices of the messages of ``topic``."""
        if topic not in self.names:
            return []
        i = self.names.index(topic)
        return [j for j, t in enumerate(self.ti) if t == i]

    def added_topic(self, topic: str, like: str) -> int:
        """Index of ``topic`` (an Int64MultiArray marker), added with ``like``'s QoS."""
        if topic not in self.names:
            self.names.append(topic)
            self.topics[topic] = (INT64_ARRAY, self.topics[like][1])
        return self.names.index(topic)

    def rewrite(self, new: dict[int, list[tuple[int, bytes]]]) -> None:
        """Replace message i by the (topic index, bytes) list ``new[i]`` (empty: drop)."""
        log, ti, data = [], [], []
        for i, (a, b, c) in enumerate(zip(self.log, self.ti, self.data, strict=True)):
            for t, raw in new.get(i, [(b, c)]):
                log.append(a)
                ti.append(t)
                data.append(raw)
        self.log, self.ti, self.data = log, ti, data


def upgrade(bag: str | Path, s: Stream, rate_hz: float) -> int:
    """Rewrite a version 2, 1 (or 0) stream for today's graph (see the module docstring);
    a version 3 stream is left as it is.  Returns the number of messages rewritten."""
    n = 0
    if m.TOPIC_INS_TICK in s.names and s.topics[m.TOPIC_INS_TICK][0] == VECTOR3_STAMPED:
        n += _markers(bag, s, rate_hz)
    if m.TOPIC_ESTIMATE in s.names:
        n += _estimates(s, rate_hz)
    if m.TOPIC_COMMAND in s.names and m.TOPIC_COMMAND_TICK not in s.names:
        n += _commands(s, rate_hz)
    return n


def _v0_digests(bag: str | Path, firsts: list[tuple[int, int, int | None]],
                rate_hz: float) -> dict[int, int]:
    """Version 0: message index -> the digest of each tick's first marker (tick k,
    sample s), computed from the bag's INS messages it announces (the next message of
    stamp s on each topic)."""
    from flv_ros.bags.reader import read_bag

    ins = read_bag(bag, topics={m.TOPIC_INS_RATE, m.TOPIC_INS_ANGLE}).topics
    if m.TOPIC_INS_RATE not in ins or m.TOPIC_INS_ANGLE not in ins:
        return {}
    streams = []
    for topic in (m.TOPIC_INS_RATE, m.TOPIC_INS_ANGLE):
        td = ins[topic]
        streams.append((np.rint(td.stamp_ns * rate_hz / 1e9).astype(np.int64),
                        td.fields["vector.y"], td.fields["vector.z"]))
    pos, out = [0, 0], {}
    for i, k, smp in firsts:
        if smp is None:
            out[i] = m.marker_digest(k, None)
            continue
        vec = []
        for j, (ks, ys, zs) in enumerate(streams):
            p = pos[j]
            while p < ks.size and ks[p] != smp:
                p += 1
            if p >= ks.size:
                break
            vec.append((float(ys[p]), float(zs[p])))
            pos[j] = p + 1
        if len(vec) == 2:
            out[i] = m.marker_digest(k, smp, vec[0], vec[1])
    return out


def _markers(bag: str | Path, s: Stream, rate_hz: float) -> int:
    parsed, firsts, seen = {}, [], set()
    for i in s.of(m.TOPIC_INS_TICK):
        v = m.v3_from_cdr(s.data[i])
        mk = None if v is None else legacy.v1_marker_of(v.ns, v.x, v.y, v.z, rate_hz)
        parsed[i] = mk
        if mk is not None and mk[0] not in seen:
            seen.add(mk[0])
            firsts.append((i, mk[0], mk[1]))
    computed = _v0_digests(bag, firsts, rate_hz)
    v1 = any(computed.get(i) == parsed[i][2] for i, _k, _s in firsts)
    t = s.names.index(m.TOPIC_INS_TICK)
    s.topics[m.TOPIC_INS_TICK] = (INT64_ARRAY, s.topics[m.TOPIC_INS_TICK][1])
    new: dict[int, list[tuple[int, bytes]]] = {}
    for i, mk in parsed.items():
        if mk is None:
            new[i] = []
            continue
        k, smp, z = mk
        z = z if v1 else computed.get(i, z)
        new[i] = [(t, m.INS_MARKER_CODEC.encode(np.array((k, -1 if smp is None else smp, z))))]
    s.rewrite(new)
    return len(new)


def _v2_estimates(s: Stream, rows: dict[int, np.ndarray | None], rate_hz: float) -> int:
    """Version 2 with its markers: each estimate a marker vouches for in today's layout
    with its new marker; the old markers dropped, foreign estimates left as they are."""
    marks: dict[int, set[int]] = {}
    new: dict[int, list[tuple[int, bytes]]] = {}
    for i in s.of(m.TOPIC_ESTIMATE_TICK):
        d = m.i64_from_cdr(s.data[i])
        if d is not None and d.size == 2:
            marks.setdefault(int(d[0]), set()).add(int(d[1]))
        new[i] = []
    t, tm = s.names.index(m.TOPIC_ESTIMATE), s.names.index(m.TOPIC_ESTIMATE_TICK)
    for i, d in rows.items():
        if d is None or m.estimate_problem(d, rate_hz, legacy.V2_ESTIMATE_SIZE):
            continue
        k = m.estimate_tick(d, rate_hz)
        if m.estimate_digest_of(k, d) in marks.get(k, ()):
            cur = legacy.v2_estimate_to_current(d)
            new[i] = [(t, m.estimate_cdr_of(cur)),
                      (tm, m.estimate_marker_cdr(k, m.estimate_digest_of(k, cur)))]
    s.rewrite(new)
    return len(new)


def _estimates(s: Stream, rate_hz: float) -> int:
    rows = {i: m.f64_from_cdr(s.data[i]) for i in s.of(m.TOPIC_ESTIMATE)}
    v2 = any(d is not None and d.size == m.ESTIMATE_SIZE for d in rows.values())
    if m.TOPIC_ESTIMATE_TICK in s.names:
        if v2:
            return 0  # today's layout with its markers
        if any(d is not None and d.size == legacy.V2_ESTIMATE_SIZE for d in rows.values()):
            return _v2_estimates(s, rows, rate_hz)
    v1 = any(d is not None and legacy.v1_estimate_verifies(d) for d in rows.values())
    t = s.names.index(m.TOPIC_ESTIMATE)
    tm = s.added_topic(m.TOPIC_ESTIMATE_TICK, m.TOPIC_ESTIMATE)
    new, expect = {}, 0
    for i, d in rows.items():
        if d is None:
            continue
        if v2:  # replayed without its markers: the markers of the well-formed ones
            if not m.estimate_problem(d, rate_hz):
                k = m.estimate_tick(d, rate_hz)
                new[i] = [(t, s.data[i]),
                          (tm, m.estimate_marker_cdr(k, m.estimate_digest_of(k, d)))]
            continue
        if v1:
            ok = legacy.v1_estimate_verifies(d)
        else:  # version 0: the tick sequence of well-formed messages
            ok = d.size == legacy.V0_ESTIMATE_SIZE and np.isfinite(d).all() \
                and d[1] == expect
        if not ok:
            continue
        k = int(d[1])
        expect = k + 1
        cur = legacy.v1_estimate_to_current(d)
        new[i] = [(t, m.estimate_cdr_of(cur)),
                  (tm, m.estimate_marker_cdr(k, m.estimate_digest_of(k, cur)))]
    s.rewrite(new)
    return len(new)


def _commands(s: Stream, rate_hz: float) -> int:
    t = s.names.index(m.TOPIC_COMMAND)
    idx = s.of(m.TOPIC_COMMAND)
    tm = s.added_topic(m.TOPIC_COMMAND_TICK, m.TOPIC_COMMAND)
    new = {}
    for i in idx:
        v = m.v3_from_cdr(s.data[i])
        k = -1 if v is None else m.stamp_ns_to_tick(v.ns, rate_hz)
        if v is None or not (v.x == 0.0 or legacy.v1_command_verifies(k, v.x, v.y, v.z)):
            continue
        u = (v.y, v.z)
        new[i] = [(t, m.v3_cdr(v.ns, 0.0, *u)),
                  (tm, m.command_marker_cdr(k, m.command_digest(k, u)))]
    s.rewrite(new)
    return len(new)
