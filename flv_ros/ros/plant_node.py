"""``plant`` node: the vehicle plant (:class:`flv_ros.core.plant.Plant`) on the graph.

Publishes, for every tick k (stamp t_k = k / rate_hz): ``/clock`` = t_k, the truth
``/flv/plant/truth`` (rigid states, modal coordinates and velocities, true frequencies,
mode slopes at the INS, actual deflection and rate, wind; see ``msg_schemas/topics.yaml``)
and ``/flv/plant/deflection``; subscribes to ``/flv/controller/command``.

Timing (parameter ``timing``):

* ``lockstep``: tick k+1 is computed only once the command answering tick k is held, so
  the run is deterministic and equals :func:`flv_ros.core.closed_loop.simulate`.
* ``real-time``: a steady wall-clock timer at ``rate_hz``; each tick applies the latest
  command received (zero-order hold; a tick whose command has not arrived counts a
  ``late_command``).  Tick k goes out at wall time t0 + k / rate_hz: a late timer call
  catches up (counted in ``overruns``), so the rate holds on average.  When more than
  1 % of the commands so far were late (checked every second and at the end), the plant
  warns once per run with the share and the remedy
  (:func:`flv_ros.ros.graph_node.late_warning`).

In both modes tick 0 goes out only once the graph is up: the plant's own endpoints are
matched and the ins, controller (and, if the controller needs it, estimator) nodes
report ready on ``/diagnostics``.

Faults: the plant faults of the scenario (actuator limit, mode shift, frequency jump)
act inside the core :class:`Plant`; commands are clamped to the (reduced) actuator
limits and the clamps counted (``command_clamps``, ``servo_clamps``).  A command is used
only if it is finite, stamped with the tick it must answer (lockstep: exactly the
current tick; real time: newer than the last one used and not ahead of the current
tick) and the controller's marker ``/flv/controller/tick`` of that tick carries its
digest (:class:`flv_ros.wire.pair_join.PairJoin`, either arrival order: a foreign command
stamped with the tick due cannot take the controller's place); otherwise it is rejected
and counted (``rejected_nonfinite``, ``rejected_stale``, ``rejected_future``,
``rejected_unverified``; markers malformed or not for a pending tick: ``foreign_markers``).
With ``hold_for_restarts`` (set by ``flv-ros launch`` in lockstep
when the scenario has ``node_restart`` faults) the plant holds before the first tick at
or after each restart time, logs ``HOLD_MARK`` so the launcher kills and restarts the
node, and resumes once a new instance of that node reports ready.

After ``duration_s`` the plant stops; with ``exit_when_done`` the process exits 0 (how
``flv-ros launch`` knows the run is over).
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Sequence

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rclpy.duration import Duration
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from flv_ros import wire as m
from flv_ros.core.plant import Plant
from flv_ros.ros.health import diagnostic_values
from flv_ros.ros.node_base import DONE_MARK, READY_MARK, FlvNode
from flv_ros.ros.params import ParamSpec
from flv_ros.ros.qos import CLOCK_PUBLISH_DEPTH, clock_qos, diagnostics_qos
from flv_ros.ros.runner import run_node
from flv_ros.wire.pair_join import PairJoin

PLANT_PARAMS = (
    ParamSpec("duration_s", 0.0, "simulated run length, s; 0: the scenario's duration",
              minimum=0.0, maximum=1.0e6),
    ParamSpec("start_timeout_s", 60.0, "longest wait for the graph to come up before tick 0, s",
              minimum=0.1, maximum=3600.0),
    ParamSpec("settle_s", 0.2, "wait after every peer reports ready, before tick 0, s",
              minimum=0.0, maximum=10.0),
    ParamSpec("exit_when_done", True, "exit the process once duration_s has run"),
    ParamSpec("wait_for", "ins,controller",
              "nodes that must report ready on /diagnostics before tick 0 (comma "
              "separated; the estimator is added when the controller needs it)"),
    ParamSpec("hold_for_restarts", False,
              "lockstep: hold the tick at each node_restart fault of the scenario until a "
              "new instance of the node reports ready (set by flv-ros launch)"),
)
HOLD_MARK = "flv_ros: hold for restart"  # + " of NODE at tick K"
RESUME_MARK = "flv_ros: resumed"


MAX_CATCH_UP = 10  # ticks one late timer call may advance (real time)
RESTART_SETTLE_S = 0.5  # lockstep: wait after a restarted node is back, before resuming
DRAIN_S = 1.0  # real time: longest wait for the last ticks' commands after the last tick


class PlantNode(FlvNode):
    """The plant adapter (see the module docstring)."""

    def __init__(self) -> None:
        super().__init__("plant")

    def configure(self) -> None:
        self.setup(PLANT_PARAMS)
        vehicle, scenario = self.load_core_inputs()
        self.scenario = scenario
        self.plant = Plant(vehicle, scenario)
        dur = self.params["duration_s"] or scenario.duration_s
        self.n_ticks = int(round(dur * self.rate_hz))
        self.wait_for = [w.strip() for w in self.params["wait_for"].split(",") if w.strip()]
        qos = self.qos()
        self.clock_pub = self.create_publisher(Clock, m.TOPIC_CLOCK,
                                              clock_qos(CLOCK_PUBLISH_DEPTH))
        self.truth_pub = self.create_publisher(Float64MultiArray, m.TOPIC_TRUTH, qos)
        self.deflection_pub = self.create_publisher(Vector3Stamped, m.TOPIC_DEFLECTION, qos)
        self.cmd_sub = self.create_subscription(
            Vector3Stamped, m.TOPIC_COMMAND, self._on_command, qos, raw=True)
        self.marker_sub = self.create_subscription(
            Int64MultiArray, m.TOPIC_COMMAND_TICK, self._on_marker, qos, raw=True)
        self.join = PairJoin(lambda k, u: m.command_digest(k, u), self._join_drop)
        self.track_inputs([self.cmd_sub, self.marker_sub])
        self.track_outputs([self.truth_pub])
        self.peers: dict[str, dict[str, str]] = {}
        self.diag_sub = self.create_subscription(
            DiagnosticArray, m.TOPIC_DIAGNOSTICS, self._on_diagnostics, diagnostics_qos())
        self.counters = {"tick": 0, "commands": 0, "late_commands": 0, "overruns": 0,
                         "command_clamps": 0, "servo_clamps": 0, "rejected_nonfinite": 0,
                         "rejected_stale": 0, "rejected_future": 0, "rejected_unverified": 0,
                         "foreign_markers": 0, "restarts": 0}
        self.restarts: list[tuple[int, str]] = []
        if self.lockstep and self.params["hold_for_restarts"]:
            self.restarts = sorted(
                (int(round(f.start_s * self.rate_hz)), f.node) for f in scenario.faults
                if f.kind == "node_restart" and f.node != "plant"
                and round(f.start_s * self.rate_hz) < self.n_ticks)
        self._hold: tuple[int, str, str] | None = None  # (tick, node, old instance)
        self.state = "waiting"
        self._ready_since: float | None = None
        self._t_start = self._steady.now().nanoseconds * 1e-9
        self._command = None  # latest command (real time)
        self._command_k = -1
        self.start_health()
        self._start_timer = self.create_timer(0.02, self._try_start, clock=self._steady)
        self.get_logger().info(
            f"plant up: {self.params['timing']}, {self.rate_hz:g} Hz, {self.n_ticks} ticks, "
            f"scenario {scenario.name}")

    # ------------------------------------------------------------ start handshake
    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.startswith("flv_ros: "):
                self.peers[st.name[len("flv_ros: "):]] = diagnostic_values(st)

    def _required_peers(self) -> list[str]:
        need = list(self.wait_for)
        ctrl = self.peers.get("controller", {})
        if ctrl.get("needs_estimator") == "true" and "estimator" not in need:
            need.append("estimator")
        return need

    def missing_peers(self) -> list[str]:
        return [p for p in self._required_peers()
                if self.peers.get(p, {}).get("ready") != "true"]

    def _try_start(self) -> None:
        if self.state != "waiting":
            return
        now = self._steady.now().nanoseconds * 1e-9
        if self.ready() and not self.missing_peers():
            if self._ready_since is None:
                self._ready_since = now
            if now - self._ready_since >= self.params["settle_s"]:
                self._start()
            return
        self._ready_since = None
        if now - self._t_start > self.params["start_timeout_s"]:
            missing = self.missing_peers() or ["plant endpoints not matched"]
            self.get_logger().error(
                f"graph not up after {self.params['start_timeout_s']:g} s; waiting for: "
                f"{', '.join(missing)}")
            self.exit_code = 3
            self.finished = True

    def _start(self) -> None:
        self._start_timer.cancel()
        self._start_matched = {(peer, key): v for peer, vals in self.peers.items()
                               for key, v in vals.items() if key.startswith("matched:")}
        self._start_own = self.truth_pub.get_subscription_count()
        self.state = "running"
        self._t_last_cmd = self._steady.now().nanoseconds * 1e-9
        if self.lockstep:
            self.create_timer(1.0, self._stall_check, clock=self._steady)
        self.get_logger().info(f"{READY_MARK} ({self.params['timing']})")
        if self.n_ticks == 0:
            self._finish()
            return
        self.publish_tick(self.plant.truth())
        if not self.lockstep:
            self._t0_ns = self._steady.now().nanoseconds
            self.create_timer(1.0 / self.rate_hz, self._on_timer, clock=self._steady)

    # ------------------------------------------------------------ the loop
    def publish_tick(self, truth) -> None:
        """Publish tick ``truth.k``: truth, ``/clock`` = t_k, deflection (the composed
        graph delivers the three in this order, :meth:`IntraProcessBus.batched`)."""
        self.truth_pub.publish(m.truth_cdr(truth))  # the INS input first: it paces the loop
        ns = m.tick_to_stamp_ns(truth.k, self.rate_hz)
        self.clock_pub.publish(m.clock_cdr(ns))
        self.deflection_pub.publish(m.v3_cdr(ns, 0.0, float(truth.delta[0]),
                                             float(truth.delta[1])))
        self.counters["tick"] = truth.k

    def _advance(self, command) -> None:
        truth = self.plant.step(command)
        self.counters["command_clamps"] = self.plant.command_clamps
        self.counters["servo_clamps"] = self.plant.servo_clamps
        if truth.k >= self.n_ticks:
            self._finish()
        elif self.restarts and truth.k >= self.restarts[0][0]:
            self._start_hold(truth)
        else:
            self.publish_tick(truth)

    # ------------------------------------------------------------ node restart (lockstep)
    def _start_hold(self, truth) -> None:
        k, node = self.restarts.pop(0)
        old = self.peers.get(node, {}).get("instance", "")
        self._hold = (k, node, old)
        # every loop writer must match at least as many readers again as when the run
        # started (the killed node's readers may linger until DDS drops its participant)
        self._hold_matched = dict(self._start_matched)
        self._hold_own = self._start_own
        self._held_truth = truth
        self.state = "holding"
        self._ready_since = None
        self._hold_t0 = self._steady.now().nanoseconds * 1e-9
        self.get_logger().info(f"{HOLD_MARK} of {node} at tick {truth.k}")
        self.publish_health()
        self._hold_timer = self.create_timer(0.02, self._check_hold, clock=self._steady)

    def _check_hold(self) -> None:
        _k, node, old = self._hold
        peer = self.peers.get(node, {})
        now = self._steady.now().nanoseconds * 1e-9
        back = (peer.get("instance", old) != old and peer.get("ready") == "true"
                and self.ready() and not self.missing_peers()
                and self.truth_pub.get_subscription_count() >= self._hold_own
                and all(int(self.peers.get(p, {}).get(key, "0")) >= int(v)
                        for (p, key), v in self._hold_matched.items()))
        if not back:
            self._ready_since = None
            if now - self._hold_t0 > self.params["start_timeout_s"]:
                short = {f"{p}.{key}": (self.peers.get(p, {}).get(key), v)
                         for (p, key), v in self._hold_matched.items()
                         if int(self.peers.get(p, {}).get(key, "0")) < int(v)}
                self.get_logger().error(
                    f"{node} did not come back after {self.params['start_timeout_s']:g} s "
                    f"(instance {peer.get('instance')} ready {peer.get('ready')}; missing "
                    f"{self.missing_peers()}; readers short (now, before): {short})")
                self.exit_code = 3
                self.finished = True
                self._hold_timer.cancel()
            return
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < max(self.params["settle_s"], RESTART_SETTLE_S):
            return
        self._hold_timer.cancel()
        self.destroy_timer(self._hold_timer)
        self._hold = None
        self.state = "running"
        self.counters["restarts"] += 1
        self._t_last_cmd = now
        self.get_logger().info(f"{RESUME_MARK} at tick {self._held_truth.k} ({node} is back)")
        self.publish_tick(self._held_truth)

    def _stall_check(self) -> None:
        """Lockstep: a tick whose command never comes fails the run instead of hanging."""
        now = self._steady.now().nanoseconds * 1e-9
        if self.state == "running" and now - self._t_last_cmd > self.params["start_timeout_s"]:
            self.get_logger().error(
                f"lockstep stalled: no command for tick {self.plant.k} in "
                f"{self.params['start_timeout_s']:g} s")
            self.exit_code = 3
            self.finished = True

    def _command_problem(self, msg: m.Stamped3, k_cmd: int) -> str:
        if not (math.isfinite(msg.y) and math.isfinite(msg.z)):
            return "nonfinite"
        if self.lockstep:
            if k_cmd != self.plant.k:
                return "stale" if k_cmd < self.plant.k else "future"
        elif k_cmd <= self._command_k:
            return "stale"
        elif k_cmd > self.plant.k:
            return "future"
        return ""

    def _on_command(self, raw: bytes) -> None:
        if self.state not in ("running", "draining"):
            return
        msg = m.v3_from_cdr(raw)
        if msg is None:  # not a Vector3Stamped at all: as malformed as a NaN
            self.counters["rejected_nonfinite"] += 1
            return
        k_cmd = m.stamp_ns_to_tick(msg.ns, self.rate_hz)
        why = self._command_problem(msg, k_cmd)
        if why:
            self.counters[f"rejected_{why}"] += 1
            return
        u = self.join.on_payload(k_cmd, (msg.y, msg.z))
        if u is not None:
            self._use(k_cmd, u)

    def _on_marker(self, raw: bytes) -> None:
        if self.state not in ("running", "draining"):
            return
        mk = m.tick_marker_from_cdr(raw, m.COMMAND_MARKER_CODEC)
        if mk is None or mk[0] > self.plant.k:  # malformed, or for a tick not yet due
            self.counters["foreign_markers"] += 1
            return
        u = self.join.on_marker(*mk)
        if u is not None:
            self._use(mk[0], u)

    def _join_drop(self, what: str, n: int) -> None:
        self.counters["rejected_unverified" if what == "payload" else "foreign_markers"] += n

    def _use(self, k_cmd: int, cmd: tuple[float, float]) -> None:
        """The verified command of tick ``k_cmd``: advance (lockstep) or hold it."""
        u = np.array(cmd)
        self.counters["commands"] += 1
        if self.lockstep:
            self._t_last_cmd = time.monotonic()  # CLOCK_MONOTONIC, as the steady clock
            self._advance(u)  # the command answering the current tick: advance
        else:
            self._command = u
            self._command_k = k_cmd

    def _on_timer(self) -> None:
        """Advance to the tick the wall clock is due at (catching up after a late call,
        at most MAX_CATCH_UP ticks per call), so the average rate is exactly rate_hz."""
        elapsed = (self._steady.now().nanoseconds - self._t0_ns) * 1e-9
        due = int(elapsed * self.rate_hz)
        if due - self.plant.k > 1:
            self.counters["overruns"] = self.counters.get("overruns", 0) + 1
        for _ in range(MAX_CATCH_UP):
            if self.state != "running" or self.plant.k >= due:
                return
            if self._command_k != self.plant.k:
                self.counters["late_commands"] += 1
                self.join.drop_through(self.plant.k - int(self.rate_hz))  # bound memory
            self._advance(self._command if self._command is not None else (0.0, 0.0))
            if self.plant.k % int(self.rate_hz) == 0:
                self._warn_late()

    def _warn_late(self) -> None:
        """Real time: warn once per run when commands miss their tick (share, remedy)."""
        from flv_ros.ros.graph_node import late_warning

        text = None if getattr(self, "_late_warned", False) else late_warning(
            self.counters["late_commands"], self.plant.k, self.counters["overruns"],
            self.rate_hz, getattr(self, "composed", False), int(self.params["rt_priority"]))
        if text:
            self._late_warned = True
            self.get_logger().warning(text)

    def _finish(self) -> None:
        if not self.lockstep and self.state == "running" and self._command_k < self.n_ticks - 1:
            # real time: the last ticks' commands are still on their way; take them (they
            # count in ``commands``) for at most DRAIN_S, then finish
            self.state = "draining"
            self._drain_t0 = self._steady.now().nanoseconds * 1e-9
            self._drain_timer = self.create_timer(0.005, self._drain, clock=self._steady)
            return
        self.state = "done"
        if not self.lockstep:
            self._warn_late()
        self.publish_health()
        for pub in (self.truth_pub, self.deflection_pub):  # let the last samples reach
            if pub.get_subscription_count() > 0:         # every reader (e.g. a recorder)
                pub.wait_for_all_acked(Duration(seconds=1.0))
        self.get_logger().info(f"{DONE_MARK}: {self.plant.k} ticks, counters {self.counters}")
        if self.params["exit_when_done"]:
            self.finished = True

    def _drain(self) -> None:
        now = self._steady.now().nanoseconds * 1e-9
        if self._command_k >= self.n_ticks - 1 or now - self._drain_t0 > DRAIN_S:
            self._drain_timer.cancel()
            self.state = "done"
            self._finish()

    def health_values(self) -> dict:
        v = dict(self.counters)
        v["state"] = self.state
        v["n_ticks"] = self.n_ticks
        return v


def main(args: Sequence[str] | None = None) -> int:
    """Console entry point: ``plant [--ros-args ...]``."""
    return run_node(PlantNode, args)


if __name__ == "__main__":
    sys.exit(main())
