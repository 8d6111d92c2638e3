"""``recorder`` node: records the graph's topics to a rosbag2 bag (mcap by default).

What it does (see ``docs/bags.md``):

* subscribes, from the start (before any publisher exists, so tick 0 is not missed), to
  every topic of ``msg_schemas/topics.yaml`` (without a contract: the topics of the node
  registry, :func:`flv_ros.wire.nodes.published_topics`; parameter ``topics`` for an
  explicit comma-separated list; ``record_all`` adds every other topic that appears),
  as raw serialized messages (no deserialization), with deep keep-last queues; the QoS
  is the contract's (reliable, volatile by default), or for discovered topics the one
  compatible with the offer;
* stamps each message with the node clock on receipt; in sim time (with ``timing:
  lockstep`` the node turns ``use_sim_time`` on) with the latest ``/clock`` it recorded
  itself, so stamps follow the order in which it received the messages (rclpy's own
  best-effort ``/clock`` subscription is read by the executor on its own schedule): a
  message of tick k is stamped t_k, or t_k-1 when it came before that tick's ``/clock``
  (the plant's truth);
* stores each topic's offered QoS profiles and RIHS01 type hash as the publishers report
  them (``get_publishers_info_by_topic``), and the run info of
  :mod:`flv_ros.bags.runinfo` (vehicle and scenario files, parameters,
  vibration-control mode, software version) in ``custom_data`` and on
  ``/flv/recorder/run_info``;
* writes on a separate thread (:class:`flv_ros.bags.writer.BagWriter`); the bag is
  finished (``metadata.yaml``) on SIGINT, SIGTERM and normal shutdown
  (:func:`drain_and_finish`, also what the composed graph runs with ``graph --record``);
* refuses an existing or unwritable ``bag_path`` or a full disk before subscribing
  (exit 2); a write failure mid-run publishes an ERROR status on ``/diagnostics`` and
  exits 1, keeping what was written readable;
* reports ``ready`` on ``/diagnostics`` (``flv_ros: recorder``) once every publisher of
  its topics is matched, so the plant can wait for it before tick 0.

Exit status: 0 after a clean stop (SIGINT/SIGTERM or shutdown), 1 write failure or
crash, 2 bad parameter or output path.
"""

from __future__ import annotations

import json
import sys
import time
from collections.abc import Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from std_msgs.msg import String

from flv_ros.bags import runinfo, types
from flv_ros.bags.preflight import check_output_path
from flv_ros.bags.writer import COMPRESSIONS, STORAGES, BagWriter
from flv_ros.core.errors import InputError
from flv_ros.ros.params import COMMON_PARAMS, ParamSpec, declare_parameters
from flv_ros.ros.qos import diagnostics_qos
from flv_ros.ros.runner import run_node
from flv_ros.wire.cdr import clock_ns_from_cdr

NODE_NAME = "recorder"
DIAG_NAME = f"flv_ros: {NODE_NAME}"
SKIP = ("/rosout", "/parameter_events")

RECORDER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("bag_path", "", "bag folder to create (must not exist)"),
    ParamSpec("storage", "mcap", "storage plugin", choices=tuple(STORAGES)),
    ParamSpec("compression", "none", "mcap chunk compression", choices=COMPRESSIONS),
    ParamSpec("topics", "", "comma-separated topics to record; empty: every topic of the "
              "contract (msg_schemas/topics.yaml; without one, the graph's topics)"),
    ParamSpec("record_all", False, "also record every other topic that appears (like "
              "ros2 bag record -a)"),
    ParamSpec("contract_file", "", "topic contract YAML; empty: msg_schemas/topics.yaml"),
    ParamSpec("queue_depth", 5000, "keep-last depth of each subscription, messages",
              minimum=10, maximum=1000000),
    ParamSpec("min_free_mb", 50.0, "refuse to start with less free disk space, MB",
              minimum=0.0, maximum=1.0e9),
    ParamSpec("chunk_kb", 256, "mcap chunk size at which a chunk is flushed to the file, KiB",
              minimum=4, maximum=65536),
    ParamSpec("flush_interval_s", 0.5, "longest time a message waits in memory before it is "
              "on the file (bounds the loss on SIGKILL), s", minimum=0.01, maximum=60.0),
    ParamSpec("discovery_period_s", 0.2, "how often new topics/publishers are looked for, s",
              minimum=0.01, maximum=10.0),
    ParamSpec("vibration_control", "", "vibration-control mode of the run (stored in the "
              "bag); empty: taken from the controller's /diagnostics"),
    ParamSpec("duration_s", 0.0, "run length of the run, s (stored); 0: the scenario's",
              minimum=0.0, maximum=1.0e6),
    ParamSpec("params_files", "", "comma-separated parameter YAML files of the run, stored "
              "verbatim in the bag"),
)


def default_topics() -> dict[str, str]:
    """The graph's topics and types (the node registry's), used without a contract."""
    from flv_ros.wire.nodes import published_topics

    return published_topics()


class RecorderNode(Node):
    """The recorder (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__(NODE_NAME)
        self.params: dict[str, Any] = {}
        self.writer: BagWriter | None = None
        self.failed: BaseException | None = None
        self._subs: dict[str, Any] = {}
        self._keys: dict[str, int] = {}
        self._wanted: dict[str, str | None] = {}  # topic -> type (None: discover)
        self._contract_qos: dict[str, dict] = {}
        self._explicit = False
        self._peers: dict[str, dict[str, str]] = {}
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_pub = None
        self._was_ready = False
        self._last_health = -1e18
        self._clock_ns: int | None = None  # sim time: the latest /clock recorded

    # ------------------------------------------------------------------ set-up
    def configure(self) -> None:
        """Validate parameters and the output path, open the bag, subscribe."""
        self.params = declare_parameters(self, tuple(COMMON_PARAMS) + RECORDER_PARAMS)
        p = self.params
        if p["timing"] == "lockstep" and not self.get_parameter("use_sim_time").value:
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        path = check_output_path(p["bag_path"], min_free_mb=p["min_free_mb"],
                                 source="parameter bag_path")
        self._resolve_topics()
        info = runinfo.collect(
            vehicle_file=p["vehicle_file"], scenario_file=p["scenario_file"],
            vibration_control=p["vibration_control"], timing_mode=p["timing"],
            rate_hz=p["rate_hz"], duration_s=p["duration_s"] or None,
            params_files=[f.strip() for f in p["params_files"].split(",") if f.strip()],
            recorder={k: v for k, v in p.items()},
        )
        self.info = info
        self.writer = BagWriter(path, storage=p["storage"], chunk_bytes=p["chunk_kb"] * 1024,
                                flush_interval_s=p["flush_interval_s"],
                                compression=p["compression"], on_error=self._on_error)
        self.writer.open()
        key = self.writer.add_topic(runinfo.RUN_INFO_TOPIC, runinfo.RUN_INFO_TYPE,
                                    offered_qos=[runinfo.RUN_INFO_QOS])
        self.writer.write(key, self._now(), serialize_message(String(data=runinfo.to_json(info))))
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics",
                                               diagnostics_qos())
        for topic, msgtype in self._wanted.items():
            if msgtype is not None:
                self._subscribe(topic, msgtype)
        self.create_timer(p["discovery_period_s"], self._discover, clock=self._steady)
        self.create_timer(0.1, self._health_tick, clock=self._steady)
        self._discover()
        self.get_logger().info(
            f"recording {len(self._wanted) or 'all'} topics to {path} ({p['storage']}, "
            f"{'sim' if self.get_parameter('use_sim_time').value else 'wall'} time)")
        _record_peers(self)  # the graph's latest health, stored in the bag at the end

    def _resolve_topics(self) -> None:
        p = self.params
        explicit = [t.strip() for t in p["topics"].split(",") if t.strip()]
        specs = {}
        try:
            from flv_ros.bags.contract import load_contract

            specs = {s.name: s.type for s in load_contract(p["contract_file"] or None)}
            for s in load_contract(p["contract_file"] or None):
                self._contract_qos[s.name] = s.qos
        except InputError:
            if p["contract_file"]:
                raise
        known = {**default_topics(), **specs}
        if explicit:
            for t in explicit:
                name = t if t.startswith("/") else "/" + t
                self._wanted[name] = known.get(name)
        else:  # the contract, and the graph's topics in case the contract lags behind
            self._wanted.update({**default_topics(), **specs})
        self._explicit = bool(explicit)

    def _accepts(self, topic: str) -> bool:
        if topic in self._wanted:
            return True
        if self._explicit or not self.params["record_all"]:
            return False
        return topic not in SKIP and not topic.startswith("/_")

    def _discover(self) -> None:
        for topic, type_names in self.get_topic_names_and_types():
            if topic in self._subs or not self._accepts(topic) or not type_names:
                continue
            if topic == runinfo.RUN_INFO_TOPIC:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            self._subscribe(topic, type_names[0])

    def _subscribe(self, topic: str, msgtype: str) -> None:
        from flv_ros.ros import bag_qos as rosqos

        depth = int(self.params["queue_depth"])
        if topic in self._contract_qos:
            qos = rosqos.from_contract(self._contract_qos[topic], depth=depth)
        else:
            offered = [rosqos.to_bag_qos(i.qos_profile)
                       for i in self.get_publishers_info_by_topic(topic)]
            qos = rosqos.offered_to_subscription(offered, depth=depth) if offered else \
                rosqos.from_contract({}, depth=depth)
        cls = types.message_class(msgtype)
        state = {"key": None}
        writer = self.writer
        now = self._now
        sim_clock = topic == "/clock" and self.get_parameter("use_sim_time").value

        def first(data: bytes) -> None:
            # first message: the publishers exist, take their offered QoS and type hash
            infos = self.get_publishers_info_by_topic(topic)
            offered = [rosqos.to_bag_qos(i.qos_profile) for i in infos]
            digest = next((str(i.topic_type_hash) for i in infos
                           if str(i.topic_type_hash).startswith("RIHS01_")), None)
            state["key"] = writer.add_topic(topic, msgtype, offered_qos=offered, rihs01=digest)
            self._keys[topic] = state["key"]
            writer.write(state["key"], now(), data)

        def callback(data: bytes) -> None:
            if sim_clock:
                ns = clock_ns_from_cdr(data)
                if ns is not None:
                    self._clock_ns = ns
            key = state["key"]
            if key is None:
                first(data)
            else:
                writer.write(key, now(), data)

        sub = self.create_subscription(cls, topic, callback, qos, raw=True)
        self._subs[topic] = sub

    def _now(self) -> int:
        if self._clock_ns is not None:
            return self._clock_ns
        return self.get_clock().now().nanoseconds

    # ------------------------------------------------------------------ health
    def ready(self) -> bool:
        """Every wanted topic subscribed with a publisher matched, and every publisher of
        a subscribed topic matched (the plant waits for this before tick 0)."""
        if self.failed is not None:
            return False
        for topic in self._wanted:
            sub = self._subs.get(topic)
            if sub is None or sub.get_publisher_count() < 1:
                return False
        for topic, sub in self._subs.items():
            if sub.get_publisher_count() < len(self.get_publishers_info_by_topic(topic)):
                return False
        return True

    def _health_tick(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        ready = self.ready()
        if ready != self._was_ready or now - self._last_health >= 1.0:
            self._was_ready = ready
            self._last_health = now
            self.publish_health(ready)

    def publish_health(self, ready: bool | None = None) -> None:
        if self._diag_pub is None:
            return
        w = self.writer
        ready = self.ready() if ready is None else ready
        values = {
            "ready": "true" if ready else "false",
            "bag_path": str(w.path) if w else "",
            "topics": str(len(self._subs)),
            "messages": str(sum(w.counts.values())) if w else "0",
            "backlog": str(w.backlog()) if w else "0",
        }
        if self.failed is not None:
            level, message = DiagnosticStatus.ERROR, f"write failed: {self.failed}"
            values["error"] = str(self.failed)
        else:
            level, message = DiagnosticStatus.OK, "recording" if ready else "waiting for peers"
        status = DiagnosticStatus(level=level, name=DIAG_NAME, message=message,
                                  hardware_id="flv_ros",
                                  values=[KeyValue(key=k, value=v) for k, v in values.items()])
        arr = DiagnosticArray(status=[status])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._diag_pub.publish(arr)

    def tell_failure(self, executor) -> None:
        """Publish the ERROR status and wait until the graph acknowledged it (<= 2 s)."""
        self.get_logger().error(f"bag write failed: {self.failed}; the recorder stops")
        for _ in range(3):
            self.publish_health(False)
            executor.spin_once(timeout_sec=0.02)
        if self._diag_pub is not None:
            self._diag_pub.wait_for_all_acked(Duration(seconds=2.0))

    def _on_error(self, exc: BaseException) -> None:
        self.failed = exc  # the main loop sees it and stops

    # ------------------------------------------------------------------ shutdown
    def finish(self) -> dict[str, int]:
        """Finish the bag (drains the queue, writes the summary and metadata.yaml)."""
        w = self.writer
        if w is None:
            return {}
        w.set_custom_data("flv_ros.graph_diagnostics", json.dumps(self._peers, sort_keys=True))
        for k, v in runinfo.to_custom_data(self.info).items():
            w.set_custom_data(k, v)
        if not self.info.get("vibration_control"):
            mode = self._peers.get("controller", {}).get("vibration_control", "")
            w.set_custom_data(runinfo.PREFIX + "vibration_control", mode)
        w.close()
        return dict(w.counts)


def _record_peers(node: RecorderNode) -> None:
    """Keep the graph's latest health values (stored in the bag at the end)."""

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.startswith("flv_ros: ") and st.name != DIAG_NAME:
                node._peers[st.name[len("flv_ros: "):]] = {kv.key: kv.value for kv in st.values}

    node._diag_sub = node.create_subscription(DiagnosticArray, "/diagnostics", on_diag,
                                              diagnostics_qos())


def drain_and_finish(node: RecorderNode, executor: Any, _signum: int = 0) -> int:
    """After the spin: take what DDS still holds (unless writing failed), finish the bag
    and report; the exit status (0 after a clean stop, signal included; 1 on a write
    failure).  ``executor`` spins the recorder (its own, or the composed graph's)."""
    if node.failed is None:
        # take what DDS still holds for us: spin until quiet for 0.2 s (at most 3 s)
        t_end = time.monotonic() + 3.0
        last = sum(node.writer.counts.values()) + node.writer.backlog()
        quiet_since = time.monotonic()
        while time.monotonic() < t_end and time.monotonic() - quiet_since < 0.2:
            executor.spin_once(timeout_sec=0.02)
            n = sum(node.writer.counts.values()) + node.writer.backlog()
            if n != last:
                last, quiet_since = n, time.monotonic()
    if node.failed is not None:
        node.tell_failure(executor)
    counts = node.finish()
    if node.failed is not None:
        w = node.writer
        print(f"[recorder] error: writing {w.path} failed: {node.failed}; stopped. "
              f"{sum(counts.values())} messages kept "
              f"({w.dropped_after_error} lost)", file=sys.stderr, flush=True)
        return 1
    print(f"[recorder] wrote {sum(counts.values())} messages on {len(counts)} topics "
          f"to {node.writer.path}", file=sys.stderr, flush=True)
    return 0


def close_writer(node: RecorderNode) -> None:
    """After a crash: finish what can be finished."""
    if node.writer is not None:
        node.writer.close()


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``recorder [--ros-args ...]``; returns the exit status."""
    return run_node(RecorderNode, args, done=lambda node: node.failed is not None,
                    after_spin=drain_and_finish, on_error=close_writer)


if __name__ == "__main__":
    sys.exit(main())
