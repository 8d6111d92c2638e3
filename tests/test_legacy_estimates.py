"""Estimates of the older layouts: a bag of layout version 2 (25-value estimates with
today's markers) or 1 (digest at data[2]) scores as recorded, a stream of version 2 is
upgraded for replay (:mod:`flv_ros.bags.verified`, :mod:`flv_ros.bags.upgrade`)."""

from __future__ import annotations

import numpy as np

from tests.helpers_wire import array_bag, estimate_as_v2, estimate_read_as_v2, wire_estimates


def test_bag_scoring_reads_estimates_of_both_layouts():
    """``bags.verified.estimates``: a bag of layout version 3 (or 2, 25-value estimates)
    takes each tick's first estimate a ``/flv/estimator/tick`` marker vouches for (foreign
    ones of the same tick, before it, or foreign markers are left out); a bag of version
    1 (no marker topics) is read in its own layout (the first estimate whose data[2] digest
    verifies), converted to today's, bit for bit."""
    from flv_ros import wire as m
    from flv_ros.bags import verified

    rows = wire_estimates(20)
    f64, i64 = "std_msgs/msg/Float64MultiArray", "std_msgs/msg/Int64MultiArray"
    msgs, marks = [], []
    for k, r in enumerate(rows):
        if k % 3 == 1:  # an intruder stamped with the tick, first, and a foreign marker
            fake = r.copy()
            fake[m.ESTIMATE_OFFSET:] = 1.0
            msgs.append(fake)
            marks.append(np.array([k, 12345]))
        if k % 5 == 2:  # a version-1-width intruder
            msgs.append(np.append(r, [0.0] * 4))
        msgs.append(r)
        marks.append(np.array([k, m.estimate_digest_of(k, r)]))
    bag = array_bag({m.TOPIC_ESTIMATE: (f64, msgs), m.TOPIC_ESTIMATE_TICK: (i64, marks),
                m.TOPIC_COMMAND_TICK: (i64, [np.array([0, 0])])})
    assert verified.layout_version(bag) == 2
    got = verified.estimates(bag, len(rows), 500.0)
    assert got.tobytes() == np.array(rows).tobytes()
    # layout version 2 (25 values, the same markers over them)
    v2 = [estimate_as_v2(r) for r in rows]
    fake = v2[3].copy()
    fake[1:] = 1.0
    bag = array_bag({m.TOPIC_ESTIMATE: (f64, [*v2[:3], fake, *v2[3:]]),
                m.TOPIC_ESTIMATE_TICK: (i64, [np.array([k, m.estimate_digest_of(k, r)])
                                              for k, r in enumerate(v2)]),
                m.TOPIC_COMMAND_TICK: (i64, [np.array([0, 0])])})
    got = verified.estimates(bag, len(rows), 500.0)
    assert got.tobytes() == np.array([estimate_read_as_v2(r) for r in rows]).tobytes()
    v1 = []
    for k, r in enumerate(rows):
        a = estimate_as_v2(r)[1:].reshape(2, 12)
        d = np.concatenate([[r[0], float(k), 0.0], np.column_stack([a, [0.0, 0.0]]).ravel()])
        d[2] = m.estimate_digest(k, d[0], d[3:])
        v1.append(d)
    nodigest = v1[5].copy()
    nodigest[2] = 5.0
    bag = array_bag({m.TOPIC_ESTIMATE: (f64, [*v1[:5], nodigest, *v1[5:]])})
    assert verified.layout_version(bag) == 1
    got = verified.estimates(bag, len(rows), 500.0)
    assert got.tobytes() == np.array([estimate_read_as_v2(r) for r in rows]).tobytes()


def test_replay_upgrades_version_2_estimates():
    """``bags.upgrade``: a stream of layout version 2 (25-value estimates and their
    markers) is rewritten for today's graph: each estimate its marker vouches for in
    today's layout (:func:`flv_ros.wire.legacy.v2_estimate_to_current`) followed by its
    new marker, the old markers dropped, a foreign estimate left as it is."""
    from flv_ros import wire as m
    from flv_ros.bags.upgrade import Stream, upgrade
    from flv_ros.wire import legacy
    from flv_ros.wire.cdr import ArrayCodec
    from flv_ros.wire.layouts import ArrayLayout

    v2_cdr = ArrayCodec(ArrayLayout((), 0), legacy.V2_ESTIMATE_SIZE).encode
    rows = [estimate_as_v2(r) for r in wire_estimates(6)]
    fake = rows[2].copy()
    fake[1:] = 1.0
    names = [m.TOPIC_ESTIMATE, m.TOPIC_ESTIMATE_TICK]
    s = Stream(names=list(names), topics={n: ("t", []) for n in names})
    for k, r in enumerate(rows):
        if k == 2:  # a foreign estimate stamped with tick 2, before the estimator's
            s.log.append(k), s.ti.append(0), s.data.append(v2_cdr(fake))
        for t, raw in ((0, v2_cdr(r)),
                       (1, m.estimate_marker_cdr(k, m.estimate_digest_of(k, r)))):
            s.log.append(k), s.ti.append(t), s.data.append(raw)
    assert upgrade("mem", s, 500.0) > 0
    est = [m.f64_from_cdr(s.data[i]) for i in s.of(m.TOPIC_ESTIMATE)]
    marks = [m.tick_marker_of(m.i64_from_cdr(s.data[i])) for i in s.of(m.TOPIC_ESTIMATE_TICK)]
    assert len(marks) == len(rows) and len(est) == len(rows) + 1
    assert est[2].tobytes() == fake.tobytes()  # foreign: left as it is, not vouched for
    today = [e for e in est if e.size == m.ESTIMATE_SIZE]
    assert np.array(today).tobytes() == np.array(
        [legacy.v2_estimate_to_current(r) for r in rows]).tobytes()
    assert [d for _k, d in marks] == [m.estimate_digest_of(k, e) for k, e in enumerate(today)]
