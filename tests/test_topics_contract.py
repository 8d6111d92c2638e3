"""The topic contract (msg_schemas/topics.yaml) against the code, the docs, the config
and the launch file; exact message round trips; tick alignment.  No ROS graph."""

from __future__ import annotations

import ast
import importlib
import struct
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.helpers_wire import estimate_as_v2, estimate_read_as_v2, wire_estimates

ROOT = Path(__file__).resolve().parents[1]
CONTRACT = yaml.safe_load((ROOT / "msg_schemas" / "topics.yaml").read_text())

rclpy = pytest.importorskip("rclpy")  # message packages come with the ROS wheels


def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def test_contract_names_types_and_code_agree():
    from flv_ros import wire as m

    names = {t["name"]: t for t in CONTRACT["topics"]}
    code = {m.TOPIC_CLOCK, m.TOPIC_DIAGNOSTICS, m.TOPIC_TRUTH, m.TOPIC_DEFLECTION,
            m.TOPIC_INS_RATE, m.TOPIC_INS_ANGLE, m.TOPIC_ESTIMATE, m.TOPIC_COMMAND,
            m.TOPIC_INS_TICK, m.TOPIC_ESTIMATE_TICK, m.TOPIC_COMMAND_TICK,
            m.TOPIC_FREQUENCY_IN_USE}
    assert set(names) == code
    assert CONTRACT["version"] == m.LAYOUT_VERSION == 3
    assert names["/flv/ins/rate"]["type"] == "geometry_msgs/msg/Vector3Stamped"
    assert names["/flv/controller/command"]["type"] == "geometry_msgs/msg/Vector3Stamped"
    allowed = ("std_msgs", "geometry_msgs", "rosgraph_msgs", "diagnostic_msgs",
               "builtin_interfaces")
    for t in CONTRACT["topics"]:
        assert t["type"].split("/")[0] in allowed
        _msg_class(t["type"])  # importable
        assert t["qos"] in CONTRACT["qos"]
    truth = names[m.TOPIC_TRUTH]["layout"]
    assert [f["name"] for f in truth["fields"]] == list(m.TRUTH_FIELDS)
    assert [h["name"] for h in truth["header"]] == list(m.TRUTH_HEADER)
    assert truth["data_offset"] == m.TRUTH_OFFSET
    est = names[m.TOPIC_ESTIMATE]["layout"]
    assert [f["name"] for f in est["fields"]] == list(m.ESTIMATE_FIELDS)
    assert [h["name"] for h in est["header"]] == list(m.ESTIMATE_HEADER)
    assert [h["index"] for h in est["header"]] == list(range(m.ESTIMATE_OFFSET))
    assert est["data_offset"] == m.ESTIMATE_OFFSET
    assert est["data_offset"] + est["dims"][0]["stride"] == m.ESTIMATE_SIZE
    # the labelled dimensions on the wire are the contract's, and name every entry
    for topic, layout in ((m.TOPIC_TRUTH, m.TRUTH_LAYOUT), (m.TOPIC_ESTIMATE, m.ESTIMATE_LAYOUT),
                          (m.TOPIC_FREQUENCY_IN_USE, m.FREQUENCY_IN_USE_LAYOUT)):
        lay = names[topic]["layout"]
        assert [tuple(d.values()) for d in lay["dims"]] == list(layout.dims), topic
        labels = " ".join(d[0] for d in layout.dims)
        for f in lay["fields"]:
            assert f"{f['name']}" in labels or f["name"][:-1] in labels, (topic, f["name"])
            assert f["units"] in labels or f["units"] == "1", (topic, f["name"])
    assert [f["units"] for f in truth["fields"]] == list(m.TRUTH_UNITS)
    labels = " ".join(d[0] for d in m.ESTIMATE_LAYOUT.dims)
    for word in ("pitch", "yaw", *m.ESTIMATE_QUANTITIES, "rad/s", "dB", "t_k"):
        assert word in labels, word
    for topic, layout, fields in [
            (m.TOPIC_INS_TICK, m.INS_MARKER_LAYOUT, m.INS_MARKER_FIELDS),
            (m.TOPIC_ESTIMATE_TICK, m.ESTIMATE_MARKER_LAYOUT, m.ESTIMATE_MARKER_FIELDS),
            (m.TOPIC_COMMAND_TICK, m.COMMAND_MARKER_LAYOUT, m.COMMAND_MARKER_FIELDS)]:
        spec = names[topic]
        assert spec["type"] == "std_msgs/msg/Int64MultiArray", topic
        lay = spec["layout"]
        assert [tuple(d.values()) for d in lay["dims"]] == list(layout.dims), topic
        assert lay["data_offset"] == layout.data_offset == 0
        assert [f["name"] for f in lay["fields"]] == list(m.MARKER_COLUMNS[topic])
        assert len(fields) == len(m.MARKER_COLUMNS[topic])
    # the physical topics carry no integrity data: x of every Vector3 pair is unused
    for t in CONTRACT["topics"]:
        if t["type"] == "geometry_msgs/msg/Vector3Stamped":
            assert "vector.x" not in t["fields"] or "unused" in t["fields"]["vector.x"][
                "meaning"], t["name"]
    used = names[m.TOPIC_FREQUENCY_IN_USE]["layout"]
    assert [f["name"] for f in used["fields"]] == list(m.FREQUENCY_IN_USE_FIELDS)
    assert [h["name"] for h in used["header"]] == list(m.FREQUENCY_IN_USE_HEADER)
    assert used["data_offset"] == m.FREQUENCY_IN_USE_OFFSET
    assert used["data_offset"] + used["dims"][0]["stride"] == m.FREQUENCY_IN_USE_SIZE
    assert CONTRACT["qos"]["loop"]["depth"] == 1000


def test_generated_docs_up_to_date():
    from flv_ros.tools import topics_doc

    assert topics_doc.main(["--check"]) == 0


def test_config_defaults_equal_parameter_defaults():
    from flv_ros.ros.controller_node import controller_params
    from flv_ros.ros.params import COMMON_PARAMS
    from flv_ros.ros.plant_node import PLANT_PARAMS

    cfg = yaml.safe_load((ROOT / "config" / "flv_ros.yaml").read_text())
    common = cfg["/**"]["ros__parameters"]
    assert common == {p.name: p.default for p in COMMON_PARAMS}
    assert cfg["plant"]["ros__parameters"] == {p.name: p.default for p in PLANT_PARAMS}
    assert cfg["controller"]["ros__parameters"] == {
        p.name: p.default for p in controller_params()}


def test_launch_file_setup_and_node_cmd_take_the_node_registry():
    from flv_ros.tools import node_cmd
    from flv_ros.wire import nodes

    text = (ROOT / "launch" / "flv_sil.launch.py").read_text()
    tree = ast.parse(text)
    params = None
    imports = [(n.module, a.name, a.asname) for n in tree.body
               if isinstance(n, ast.ImportFrom) for a in n.names]
    assert ("flv_ros.wire.nodes", "LOOP_NODES", "NODES") in imports
    for node in tree.body:
        if isinstance(node, ast.Assign) and isinstance(node.targets[0], ast.Name) \
                and node.targets[0].id == "PARAMS_FILE":
            params = [ast.literal_eval(a) for a in node.value.args]
    assert nodes.LOOP_NODES == ("plant", "ins", "estimator", "controller")
    assert tuple(reversed(nodes.STOP_ORDER)) == nodes.START_ORDER
    assert (ROOT.joinpath(*params)).is_file()
    setup = (ROOT / "setup.py").read_text()
    assert "from flv_ros.wire.nodes import console_scripts" in setup
    assert "console_scripts(bare)" in setup
    assert sorted(node_cmd.available()) == sorted(nodes.node_names())
    for n in nodes.NODES:  # each executable's entry point exists
        mod = importlib.import_module(n.module)
        assert callable(mod.main)
        assert f"{n.name} = {n.module}:main" in nodes.console_scripts(True)
        assert f"{n.name} = {n.module}:main" not in nodes.console_scripts(False)
    # installed where the launch file looks for it
    assert "share/flv_ros/config" in setup and "share/flv_ros/launch" in setup


def test_contract_publishers_are_the_registry_s():
    """Every contract topic is published, with its type, by the nodes the registry says;
    the recorder's default topic list is the registry's."""
    from flv_ros.ros.recorder_node import default_topics
    from flv_ros.wire import nodes

    published = nodes.published_topics()
    assert {t["name"]: t["type"] for t in CONTRACT["topics"]} == published
    for t in CONTRACT["topics"]:
        pub = t["publisher"]
        want = tuple(pub) if isinstance(pub, list) else (pub,)
        assert nodes.publishers(t["name"]) == want, t["name"]
    assert default_topics() == published


def test_truth_and_estimate_round_trip_bit_for_bit():
    from flv_ros import wire as m
    from flv_ros.core.estimation import EstimationStage
    from flv_ros.core.ins import InsSample
    from flv_ros.core.plant import Plant
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.ros import messages as msgs

    v = load_vehicle()
    s = load_scenario(vehicle=v)
    plant = Plant(v, s)
    stage = EstimationStage(v, s, s.rate_hz)
    rng = np.random.default_rng(0)
    for _ in range(300):
        truth = plant.step(rng.normal(0, 1e-3, 2))
        back = m.truth_from_message(msgs.truth_message(truth))
        for f in ("rigid", "g", "g_dot", "omega", "sigma", "delta", "delta_rate", "wind"):
            assert np.array_equal(getattr(back, f), getattr(truth, f)), f
        assert (back.k, back.t, back.flight_time) == (truth.k, truth.t, truth.flight_time)
        outs = stage.update(InsSample(k=truth.k, t=truth.t, rate=truth.rigid[:, 1].copy(),
                                      angle=np.zeros(2)), k=truth.k)
        again = m.estimator_outputs_from(msgs.estimate_message(truth.t, outs))
        for a, b in zip(again, outs, strict=True):
            for f in ("omega_hat", "omega_subband", "amplitude", "lock", "snr_db", "acquired"):
                assert np.array_equal(getattr(a, f), getattr(b, f)), f
    k = 123457
    ns = m.tick_to_stamp_ns(k, 500.0)
    assert m.stamp_ns_to_tick(ns, 500.0) == k and m.tick_time(k, 500.0) == k * (1.0 / 500.0)


def test_truth_data_puts_each_field_where_its_label_says():
    """Each value of ``/flv/plant/truth`` is the truth's field its label names (checked
    field by field, not through the codec's own index tables); the rebuilt truth owns
    its values (a message changed afterwards does not change it) and the INS measures
    it as the plant's own, bit for bit."""
    from flv_ros import wire as m
    from flv_ros.core.ins import Ins
    from flv_ros.core.plant import Plant
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.ros import messages as msgs

    v = load_vehicle()
    s = load_scenario(vehicle=v)
    plant = Plant(v, s)
    ins_a = Ins(s.sensor, seed=s.seed, faults=s.faults)
    ins_b = Ins(s.sensor, seed=s.seed, faults=s.faults)
    rng = np.random.default_rng(5)
    for _ in range(40):
        truth = plant.step(rng.normal(0, 1e-3, 2))
        d = m.truth_values(truth)
        assert d.tobytes() == np.array(m.truth_floats(truth)).tobytes()
        assert d[:m.TRUTH_OFFSET].tolist() == [truth.t, truth.k, truth.flight_time]
        for p in (0, 1):
            row = d[m.TRUTH_OFFSET + p * m.NF_TRUTH:][:m.NF_TRUTH]
            want = {"alpha": truth.rigid[p, 0], "q": truth.rigid[p, 1],
                    "theta": truth.rigid[p, 2], "delta": truth.delta[p],
                    "delta_rate": truth.delta_rate[p], "wind": truth.wind[p]}
            for j in range(3):
                want |= {f"g{j + 1}": truth.g[p, j], f"g{j + 1}_dot": truth.g_dot[p, j],
                         f"omega{j + 1}": truth.omega[p, j], f"sigma{j + 1}": truth.sigma[p, j]}
            assert row.tobytes() == np.array([want[f] for f in m.TRUTH_FIELDS]).tobytes()
        msg = msgs.truth_message(truth)  # writeable data (rclpy's buffer)
        back = m.truth_from_message(msg)
        msg.data[m.TRUTH_OFFSET + 10] += 1.0  # omega2 of pitch
        msg.data[m.TRUTH_OFFSET + 1] += 1.0  # q of pitch
        for f in ("state", "omega", "sigma", "wind"):
            assert getattr(back, f).tobytes() == getattr(truth, f).tobytes(), f
        assert (back.k, back.t, back.flight_time) == (truth.k, truth.t, truth.flight_time)
        decoded = m.truth_from_message(m.TRUTH_CODEC.decode(m.truth_cdr(truth)))
        a, b = ins_a.measure(truth), ins_b.measure(decoded)
        assert (a is None) == (b is None)
        if a is not None:
            assert (a.k, a.floats()) == (b.k, b.floats())


def test_frequency_in_use_round_trip_and_rclpy_bit_for_bit():
    """The controller's frequencies survive the message bit for bit; off (NaN in the core)
    travels as 0.0 (a finite message) and comes back as NaN; rclpy reads the node's CDR
    as the message it builds."""
    from rclpy.serialization import deserialize_message
    from std_msgs.msg import Float64MultiArray

    from flv_ros import wire as m
    from flv_ros.ros import messages as msgs

    rng = np.random.default_rng(3)
    for k in (0, 1, 4999, 123457):
        w = rng.uniform(5.0, 120.0, size=(2, 3))
        w[rng.random((2, 3)) < 0.4] = np.nan
        t = m.tick_time(k, 500.0)
        vals = m.frequency_in_use_values(k, t, list(w))
        assert np.all(np.isfinite(vals)) and (vals[0], vals[1]) == (t, float(k))
        back = m.frequency_in_use_from(vals[None, :])[0]
        assert np.array_equal(back, w, equal_nan=True)
        msg = deserialize_message(m.frequency_in_use_cdr(k, t, list(w)), Float64MultiArray)
        assert np.asarray(msg.data).tobytes() == vals.tobytes()
        assert msg.layout == msgs.frequency_in_use_message(k, t, list(w)).layout


def test_estimate_digest_binds_tick_time_and_every_value():
    """The estimator's marker digest verifies its own estimate and no change of one bit
    of the tick, the time or any value; an estimate of layout version 1 (digest at
    data[2]) or 0 converts to today's layout with the same outputs, bit for bit."""
    from flv_ros import wire as m
    from flv_ros.wire import legacy

    rows = wire_estimates()
    for k, d in enumerate(rows):
        assert m.estimate_tick(d, 500.0) == k and not m.estimate_problem(d, 500.0)
        digest = m.estimate_digest_of(k, d)
        assert 0 <= digest < 2**32
        back = m.f64_from_cdr(m.estimate_cdr_of(d))
        assert m.estimate_digest_of(k, back) == digest
        assert m.tick_marker_of(m.i64_from_cdr(m.estimate_marker_cdr(k, digest))) == (k, digest)
    k, d = len(rows) - 1, rows[-1]
    digest = m.estimate_digest_of(k, d)
    assert m.estimate_digest_of(k - 1, d) != digest
    bits = d.view(np.uint64)
    for i in range(m.ESTIMATE_SIZE):
        for b in (0, 1, 31, 52, 63):
            x = bits.copy()
            x[i] ^= np.uint64(1 << b)
            assert m.estimate_digest_of(k, x.view(np.float64)) != digest, (i, b)
    assert m.estimate_problem(d[:-1], 500.0) == "shape"
    assert m.estimate_problem(np.append(d, 0.0), 500.0) == "shape"
    off_grid = d.copy()
    off_grid[0] += 1e-4  # not the time of a tick
    assert m.estimate_problem(off_grid, 500.0) == "shape"
    # layout version 2: (t) and 12 fields per plane, omega_hat the sub-band's
    v2 = estimate_as_v2(d)
    assert v2.size == legacy.V2_ESTIMATE_SIZE
    assert legacy.v2_estimate_to_current(v2).tobytes() == estimate_read_as_v2(d).tobytes()
    assert m.estimate_problem(v2, 500.0) == "shape"
    assert not m.estimate_problem(v2, 500.0, legacy.V2_ESTIMATE_SIZE)
    # layout version 1: (t, k, digest) and 13 fields per plane (the 13th: rejected)
    a = v2[1:].reshape(2, legacy.V2_NF_ESTIMATE)
    v1 = np.concatenate([[d[0], float(k), 0.0],
                         np.column_stack([a, [3.0, 4.0]]).ravel()])
    v1[2] = m.estimate_digest(k, v1[0], v1[3:])
    assert v1.size == legacy.V1_ESTIMATE_SIZE and legacy.v1_estimate_verifies(v1)
    assert legacy.v1_estimate_to_current(v1).tobytes() == estimate_read_as_v2(d).tobytes()
    v0 = np.delete(v1, 2)
    assert v0.size == legacy.V0_ESTIMATE_SIZE and not legacy.v1_estimate_verifies(v0)
    assert legacy.v1_estimate_to_current(v0).tobytes() == estimate_read_as_v2(d).tobytes()
    bad = v1.copy()
    bad[5] += 1.0
    assert not legacy.v1_estimate_verifies(bad)
    with pytest.raises(ValueError, match="values"):
        m.estimator_outputs_from(d[:-2])


def test_serialized_messages_are_rclpys_bit_for_bit():
    """The nodes' CDR encoders give what rclpy deserializes to the intended message, the
    decoders read what rclpy serializes (any frame_id, layout, length; big endian and
    other encodings through rclpy); values survive bit for bit (NaN payloads too)."""
    from geometry_msgs.msg import Vector3Stamped
    from rclpy.serialization import deserialize_message, serialize_message
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension

    from flv_ros import wire as m
    from flv_ros.core.estimation import EstimationStage
    from flv_ros.core.ins import InsSample
    from flv_ros.core.plant import Plant
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.ros import messages as msgs

    rng = np.random.default_rng(1)
    nan = np.frombuffer(np.uint64(0x7FF8_0000_DEAD_BEEF).tobytes(), dtype=np.float64)[0]
    for ns, x, y, z in [(0, 0.0, 1.0, -2.0), (123_456_789_012, 1.0, 5.0, 1e300),
                        (2_000_000_000, float(nan), -0.0, 3.5)]:
        raw = m.v3_cdr(ns, x, y, z)
        msg = deserialize_message(raw, Vector3Stamped)
        assert (m.stamp_ns(msg), msg.header.frame_id) == (ns, m.FRAME_ID)
        assert np.array([msg.vector.x, msg.vector.y, msg.vector.z]).tobytes() == \
            np.array([x, y, z]).tobytes()
        want = (ns, np.array([x, y, z]).tobytes())
        for frame in ("", "a", "flv_body", "a_longer_frame_name"):
            msg.header.frame_id = frame
            d = m.v3_from_cdr(serialize_message(msg))
            assert (d.ns, np.array([d.x, d.y, d.z]).tobytes()) == want
        sec, nanosec = divmod(ns, 10**9)  # big endian: decoded by rclpy
        big = (b"\x00\x00\x00\x00" + struct.pack(">iII", sec, nanosec, 2) + b"a\x00"
               + b"\x00" * 2 + struct.pack(">ddd", x, y, z))
        d = m.v3_from_cdr(big)
        assert (d.ns, np.array([d.x, d.y, d.z]).tobytes()) == want
    assert m.v3_from_cdr(b"\x00\x01\x00\x00\x01") is None
    clock = deserialize_message(m.clock_cdr(2_500_000_001), Clock)
    assert (clock.clock.sec, clock.clock.nanosec) == (2, 500_000_001)

    v = load_vehicle()
    s = load_scenario(vehicle=v)
    plant = Plant(v, s)
    stage = EstimationStage(v, s, s.rate_hz)
    for _ in range(50):
        truth = plant.step(rng.normal(0, 1e-3, 2))
        msg = deserialize_message(m.truth_cdr(truth), Float64MultiArray)
        assert msg.layout == msgs.truth_message(truth).layout
        assert np.asarray(msg.data).tobytes() == m.truth_values(truth).tobytes()
        back = m.truth_from_message(m.f64_from_cdr(serialize_message(msgs.truth_message(truth))))
        for f in ("rigid", "g", "g_dot", "omega", "sigma", "delta", "delta_rate", "wind"):
            assert np.array_equal(getattr(back, f), getattr(truth, f)), f
        outs = stage.update(InsSample(k=truth.k, t=truth.t, rate=truth.rigid[:, 1].copy(),
                                      angle=np.zeros(2)), k=truth.k)
        raw = m.estimate_cdr_of(m.estimate_values(truth.t, outs))
        msg = deserialize_message(raw, Float64MultiArray)
        assert np.asarray(msg.data).tobytes() == m.estimate_values(truth.t, outs).tobytes()
        assert msg.layout == msgs.estimate_message(truth.t, outs).layout
    for dims, n in [([], 0), ([("x", 3, 3)], 3), ([("ab", 2, 4), ("cde", 2, 2)], 5)]:
        msg = Float64MultiArray(data=list(rng.normal(size=n)))
        msg.layout.dim = [MultiArrayDimension(label=a, size=b, stride=c) for a, b, c in dims]
        msg.layout.data_offset = 1
        got = m.f64_from_cdr(serialize_message(msg))
        assert got.tobytes() == np.asarray(msg.data, dtype=float).tobytes()
    assert m.f64_from_cdr(b"\x00\x01\x00\x00\xff\xff\xff\xff") is None
    # the tick markers (Int64MultiArray): labelled layout and values as rclpy reads them
    for raw, layout, want in [
            (m.ins_marker_cdr(7, 6, (0.1, 0.2), (0.3, 0.4)), m.INS_MARKER_LAYOUT,
             m.ins_marker_ints(7, 6, (0.1, 0.2), (0.3, 0.4))),
            (m.ins_marker_cdr(8, None), m.INS_MARKER_LAYOUT, m.ins_marker_ints(8, None)),
            (m.estimate_marker_cdr(9, 2**32 - 1), m.ESTIMATE_MARKER_LAYOUT, [9, 2**32 - 1]),
            (m.command_marker_cdr(2**40, 5), m.COMMAND_MARKER_LAYOUT, [2**40, 5])]:
        msg = deserialize_message(raw, Int64MultiArray)
        assert list(msg.data) == [int(v) for v in want]
        assert msg.layout == msgs.multiarray_layout(layout)
        assert m.i64_from_cdr(serialize_message(msg)).tolist() == list(msg.data)
    assert m.ins_marker_of(m.i64_from_cdr(m.ins_marker_cdr(8, None)))[1] is None
    for bad in ([1, 2], [5, 6, 0], [-1, -1, 0], [5, -2, 0], [5, 4, 2**52]):
        assert m.ins_marker_of(np.array(bad)) is None, bad


def test_codec_fast_paths_equal_the_generic_decoders():
    """Each codec reads a message of exactly its prefix and length at the fixed offset
    and sends anything else (another layout, a longer message, big endian) to the
    generic decoder: every codec decoder gives what the generic one gives, a truncated
    message is rejected by both, and ``pack`` gives ``encode``'s (rclpy's) bytes."""
    from rclpy.serialization import deserialize_message, serialize_message
    from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension

    from flv_ros import wire as m
    from flv_ros.wire.cdr import _typestore

    rng = np.random.default_rng(3)
    ts = _typestore()

    def variants(raw: bytes, kind) -> list[bytes]:
        """The codec's own message, a foreign layout, longer, truncated, big endian."""
        msg = deserialize_message(raw, kind)
        foreign = deserialize_message(raw, kind)
        foreign.layout.dim = [MultiArrayDimension(label="foreign", size=len(msg.data),
                                                  stride=len(msg.data))]
        name = f"std_msgs/msg/{kind.__name__}"
        cls, lay, dim = (ts.types[n] for n in (name, "std_msgs/msg/MultiArrayLayout",
                                              "std_msgs/msg/MultiArrayDimension"))
        big = ts.serialize_cdr(cls(layout=lay(dim=[dim(label="x", size=1, stride=1)],
                                              data_offset=0),
                                   data=np.asarray(msg.data, dtype=np.asarray(msg.data).dtype)),
                               name, little_endian=False)
        return [raw, serialize_message(foreign), raw + bytes(8), raw[:-1], raw[:-8],
                bytes(big)]

    floats = [(m.TRUTH_CODEC, rng.normal(size=m.TRUTH_SIZE)),
              (m.ESTIMATE_CODEC, rng.normal(size=m.ESTIMATE_SIZE)),
              (m.FREQUENCY_IN_USE_CODEC, rng.normal(size=m.FREQUENCY_IN_USE_SIZE))]
    for codec, values in floats:
        raw = codec.encode(values)
        assert codec.pack(*values.tolist()) == raw
        assert codec.unpack(raw) == tuple(values.tolist())
        for i, v in enumerate(variants(raw, Float64MultiArray)):
            got, want = codec.decode(v), m.f64_from_cdr(v)
            assert (got is None) == (want is None) == (i in (3, 4)), i
            if want is not None:
                assert got.tobytes() == want.tobytes(), i
                assert got.flags.writeable == want.flags.writeable, i
            assert (codec.unpack(v) is None) == (i != 0), i
    # (values, well formed): the INS's [k, sample_k, digest], the others' [k, digest]
    markers = [(m.INS_MARKER_CODEC, [((7, 6, 2**51), True), ((8, -1, 5), True),
                                     ((-1, -1, 0), False), ((5, -2, 0), False),
                                     ((5, 6, 0), False), ((5, 4, 2**52), False),
                                     ((2**62, 0, 1), True)]),
               (m.ESTIMATE_MARKER_CODEC, [((9, 2**32 - 1), True), ((-1, 0), False),
                                          ((0, -5), False), ((2**40, 0), True)]),
               (m.COMMAND_MARKER_CODEC, [((9, 5), True), ((-3, 5), False), ((3, -5), False)])]
    for codec, cases in markers:
        for values, ok in cases:
            raw = codec.encode(np.array(values))
            assert codec.pack(*values) == raw
            for i, v in enumerate(variants(raw, Int64MultiArray)):
                d = m.i64_from_cdr(v)
                assert (d is None) == (i in (3, 4)), i
                if d is not None:
                    assert codec.decode(v).tobytes() == d.tobytes(), i
                if codec is m.INS_MARKER_CODEC:
                    got, want = m.ins_marker_from_cdr(v), m.ins_marker_of(d)
                else:
                    got, want = m.tick_marker_from_cdr(v, codec), m.tick_marker_of(d)
                assert got == want, (values, i)
                assert (want is not None) == (ok and d is not None), (values, i)
    # a marker of the other producer's layout still decodes (the generic path)
    raw = m.command_marker_cdr(4, 7)
    assert m.tick_marker_from_cdr(raw, m.ESTIMATE_MARKER_CODEC) == (4, 7)
    assert m.ins_marker_from_cdr(raw) is None  # 2 values: not an INS marker


def test_parameter_spec_refuses_with_name_and_range():
    from flv_ros.core.errors import InputError
    from flv_ros.ros.params import COMMON_PARAMS

    rate = next(p for p in COMMON_PARAMS if p.name == "rate_hz")
    assert rate.check(500, "plant") == 500.0
    with pytest.raises(InputError, match=r"rate_hz.*\[10, 5000\]"):
        rate.check(1e6, "plant")
    timing = next(p for p in COMMON_PARAMS if p.name == "timing")
    with pytest.raises(InputError, match="timing.*lockstep"):
        timing.check("fast", "plant")


@pytest.mark.parametrize("name", ["plant", "controller"])
def test_parameters_are_described_with_allowed_values(name, monkeypatch):
    """What ``ros2 param describe /<node> <param>`` shows (the node's own descriptors,
    which its describe_parameters service returns): every parameter has a description
    naming what is allowed, read-only; choices also as constraints, numbers with a range."""
    import rclpy

    from flv_ros.wire.nodes import node

    monkeypatch.setenv("ROS_DOMAIN_ID", "231")  # no discovery needed: nothing is spun
    mod = importlib.import_module(node(name).module)
    cls = next(v for v in vars(mod).values() if isinstance(v, type)
               and v.__module__ == mod.__name__ and v.__name__.endswith("Node"))
    rclpy.init(args=[name])
    try:
        n = cls()
        n.configure()
        names = list(n.params)  # the node's own (ParamSpec) parameters
        assert {"rate_hz", "timing", "qos_depth"} <= set(names)
        for p in names:
            d = n.describe_parameter(p)
            assert "(allowed: " in d.description, (p, d.description)
            assert d.read_only, p
            value = n.get_parameter(p).value
            if isinstance(value, float) and "[" in d.description:
                assert d.floating_point_range, p
            if isinstance(value, int) and not isinstance(value, bool) and "[" in d.description:
                assert d.integer_range, p
        if name == "controller":
            d = n.describe_parameter("vibration_control")
            assert d.description.startswith("vibration-control mode (allowed: one of 'none'")
            assert d.additional_constraints.startswith("one of: none, ")
        if name == "plant":
            r = n.describe_parameter("rate_hz").floating_point_range[0]
            assert (r.from_value, r.to_value) == (10.0, 5000.0)
        n.destroy_node()
    finally:
        rclpy.try_shutdown()
