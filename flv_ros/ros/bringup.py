"""Process management of the node graph: start, wait for it, stop in order, clean up.

Used by ``flv-ros launch``, the main job, the graph tests and the graph benchmark.
Every node runs as its own process (``python -m flv_ros.ros.<name>_node --ros-args ...``),
or, composed, the four in one process (``python -m flv_ros.ros.graph_node``, named
``graph``; it logs the plant's marks), the recorder too with ``recorder=``.
Start order is consumers first (controller, estimator, ins, plant), stop order is
producers first (plant, ins, estimator, controller), each with SIGINT, then SIGTERM,
then SIGKILL after a grace period.  FastDDS shared-memory files in ``/dev/shm`` that
appeared during the run and that no live process still maps are removed afterwards
(a killed process cannot remove its own).

Node restarts (scenario fault ``node_restart``): in lockstep the plant holds the tick at
the restart time and logs ``HOLD_MARK``; the graph then kills the node (SIGKILL, as a
crash) and starts it again with the same command line, and the plant resumes once the
new instance reports ready.  In real time the graph kills and restarts the node at the
restart time after the graph came up (wall clock = sim time there) and the plant keeps
ticking meanwhile.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

from flv_ros.ros.node_base import DONE_MARK, READY_MARK
from flv_ros.wire.nodes import START_ORDER
from flv_ros.wire.nodes import STOP_ORDER as LOOP_STOP_ORDER

HOLD_MARK = "flv_ros: hold for restart"  # the plant's log line (plant_node.HOLD_MARK)

NODES = START_ORDER  # start order: consumers first (the node registry)
COMPOSED = "graph"  # the one process of the composed graph (flv_ros.ros.graph_node)
STOP_ORDER = (COMPOSED, *LOOP_STOP_ORDER)  # producers first
SHM_DIR = Path("/dev/shm")


def default_params_file() -> Path | None:
    """``config/flv_ros.yaml``: from the source tree, the install prefix or ament."""
    candidates = [Path(str(resources.files("flv_ros"))).parent / "config" / "flv_ros.yaml",
                  Path(sys.prefix) / "share" / "flv_ros" / "config" / "flv_ros.yaml"]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory("flv_ros")) / "config" / "flv_ros.yaml")
    except Exception:  # no ament index (pip install) or package not found
        pass
    for c in candidates:
        if c.is_file():
            return c
    return None


def node_command(name: str) -> list[str]:
    """Command line that starts node ``name`` (or the composed ``graph``) with this
    interpreter."""
    return [sys.executable, "-m", f"flv_ros.ros.{name}_node"]


# ------------------------------------------------------------------ shared memory
def shm_files() -> set[str]:
    """Names of the FastDDS files in /dev/shm."""
    try:
        return {p.name for p in SHM_DIR.iterdir() if "fastdds" in p.name}
    except OSError:
        return set()


def _files_in_use() -> set[str]:
    used: set[str] = set()
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit():
            continue
        try:
            with open(proc / "maps", encoding="utf-8", errors="replace") as f:
                for line in f:
                    if "/dev/shm/" in line:
                        used.add(line.rsplit("/", 1)[-1].strip())
            for fd in (proc / "fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("/dev/shm/"):
                    used.add(target.rsplit("/", 1)[-1])
        except OSError:
            continue
    return used


def clean_shm(before: set[str]) -> list[str]:
    """Remove FastDDS files created since ``before`` that no live process uses."""
    new = shm_files() - before
    if not new:
        return []
    used = _files_in_use()
    removed = []
    for name in sorted(new):
        if name in used or name.replace("sem.", "", 1) in used:
            continue
        try:
            (SHM_DIR / name).unlink()
            removed.append(name)
        except OSError:
            pass
    return removed


# ------------------------------------------------------------------ the graph
@dataclass
class NodeProc:
    name: str
    proc: subprocess.Popen
    log_path: Path | None
    lines: list[str] = field(default_factory=list)
    stopped_by_us: bool = False


class GraphError(RuntimeError):
    """A node failed to start or exited with an error."""


class Graph:
    """The four node processes of one run.

    Parameters
    ----------
    timing : {"real-time", "lockstep"}
    duration_s : float
        Simulated run length, s (0: the scenario's); the plant stops after it.
    vibration_control : str
        Controller mode.
    params_file : path or None
        ROS parameter file for every node (default: the packaged ``config/flv_ros.yaml``).
    overrides : mapping
        ``{node: {param: value}}`` set with ``-p`` after the file (``"*"``: every node).
    log_dir : path or None
        Where each node's output goes (``<name>.log``); also echoed with ``echo``.
    env : mapping
        Extra environment of the node processes.
    wait_for_extra : sequence of str
        Extra ``/diagnostics`` names the plant waits for (e.g. ``capture``).
    restarts : sequence of (time s, node)
        ``node_restart`` faults to carry out (see the module docstring).
    wrappers : mapping
        ``{node: [argv prefix]}``: start that node under a wrapper command, e.g.
        ``["ip", "netns", "exec", "ns_b"]`` (another network namespace) or an ``ssh``.
    compose : bool
        Run the four nodes in one process (``graph``, :mod:`flv_ros.ros.graph_node`)
        instead of four; same parameters, same topics.  ``node_restart`` faults need
        the four processes.
    node_args : mapping
        ``{node: [args]}``: extra arguments after the node's module, before
        ``--ros-args`` (e.g. ``{"graph": ["--capture", FILE]}``).
    recorder : mapping or None
        Composed only: run the recorder inside the ``graph`` process (``--record``) with
        these parameters (:func:`flv_ros.bags.launch_hook.recorder_params`), written to a
        ``recorder:`` section of the override file; the plant waits for it.
    """

    def __init__(
        self, *, timing: str = "lockstep", duration_s: float = 0.0,
        vibration_control: str = "none", params_file: str | Path | None = None,
        overrides: Mapping[str, Mapping[str, object]] | None = None,
        log_dir: str | Path | None = None, env: Mapping[str, str] | None = None,
        wait_for_extra: Sequence[str] = (), echo: bool = False,
        nodes: Sequence[str] = NODES, restarts: Sequence[tuple[float, str]] = (),
        wrappers: Mapping[str, Sequence[str]] | None = None, compose: bool = False,
        node_args: Mapping[str, Sequence[str]] | None = None,
        recorder: Mapping[str, object] | None = None,
    ):
        self.timing = timing
        self.duration_s = float(duration_s)
        self.vibration_control = vibration_control
        self.params_file = Path(params_file) if params_file else default_params_file()
        self.overrides = {k: dict(v) for k, v in (overrides or {}).items()}
        self.log_dir = Path(log_dir) if log_dir else None
        self.env = dict(os.environ)
        self.env.update({"PYTHONUNBUFFERED": "1", "RCUTILS_LOGGING_BUFFERED_STREAM": "0",
                         "RCUTILS_COLORIZED_OUTPUT": "0"})
        self.env.update(env or {})
        self.wait_for_extra = list(wait_for_extra)
        self.echo = echo
        self.nodes = [n for n in NODES if n in nodes]
        self.compose = bool(compose)
        if self.compose:
            if restarts:
                raise GraphError("node_restart faults need the 4-process graph (the "
                                 "composed graph is one process)")
            self.nodes = [COMPOSED]
        self.main = COMPOSED if self.compose else "plant"  # the process that logs the marks
        self.node_args = {k: list(v) for k, v in (node_args or {}).items()}
        self.sections = list(NODES)  # of the override file
        if recorder is not None:
            if not self.compose:
                raise GraphError("the in-process recorder needs the composed graph")
            self.overrides["recorder"] = {**self.overrides.get("recorder", {}), **recorder}
            self.node_args.setdefault(COMPOSED, []).append("--record")
            if "recorder" not in self.wait_for_extra:
                self.wait_for_extra.append("recorder")
            self.sections.append("recorder")
        self.procs: dict[str, NodeProc] = {}
        self.shm_before = shm_files()
        self.up = threading.Event()
        self.done = threading.Event()
        self.t_up: float | None = None
        self.t_done: float | None = None
        self.done_line = ""
        self.restarts = sorted((float(t), str(n)) for t, n in restarts)
        self.restarted: list[dict] = []  # {"node", "t_kill", "t_started", "old_pid", "pid"}
        self._cmds: dict[str, list[str]] = {}
        self.wrappers = {k: list(v) for k, v in (wrappers or {}).items()}

    def node_overrides(self, name: str) -> dict[str, object]:
        """The parameters the bring-up sets on node ``name`` (over the params file)."""
        p: dict[str, object] = {"timing": self.timing}
        if name != "plant" and self.timing == "lockstep":
            p["use_sim_time"] = True
        if name == "plant":
            p["duration_s"] = self.duration_s
            wait = ["ins", "controller", *self.wait_for_extra]
            p["wait_for"] = ",".join(wait)
            if self.restarts and self.timing == "lockstep":
                p["hold_for_restarts"] = True
        if name == "controller":
            p["vibration_control"] = self.vibration_control
        p.update(self.overrides.get("*", {}))
        p.update(self.overrides.get(name, {}))
        return p

    def ros_args(self, name: str) -> list[str]:
        """``--ros-args`` of node ``name``: the params file, then the run's overrides.

        The overrides go in a second, node-specific params file: a ``-p`` on the command
        line is a wildcard entry and would lose against the file's ``plant:`` section.
        """
        args = ["--ros-args"]
        if self.params_file is not None:
            args += ["--params-file", str(self.params_file)]
        args += ["--params-file", str(self._override_file())]
        return args

    def _override_file(self) -> Path:
        if getattr(self, "_override_path", None) is None:
            import tempfile

            import yaml

            doc = {n: {"ros__parameters": self.node_overrides(n)} for n in self.sections}
            folder = self.log_dir or Path(tempfile.mkdtemp(prefix="flv_ros_launch_"))
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / "launch_overrides.yaml"
            path.write_text(yaml.safe_dump(doc, sort_keys=False), encoding="utf-8")
            self._override_path = path
        return self._override_path

    def start(self) -> None:
        """Start every node process (consumers first)."""
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for name in self.nodes:
            self._cmds[name] = (self.wrappers.get(name, []) + node_command(name)
                                + self.node_args.get(name, []) + self.ros_args(name))
            self._spawn(name, "w")
        if self.restarts and self.timing != "lockstep":
            threading.Thread(target=self._timed_restarts, daemon=True).start()

    def _spawn(self, name: str, log_mode: str) -> NodeProc:
        proc = subprocess.Popen(
            self._cmds[name], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=self.env,
            text=True, bufsize=1, start_new_session=True,
        )
        log = self.log_dir / f"{name}.log" if self.log_dir is not None else None
        np_ = NodeProc(name, proc, log)
        self.procs[name] = np_
        threading.Thread(target=self._pump, args=(np_, log_mode), daemon=True).start()
        return np_

    def restart(self, name: str) -> None:
        """Kill node ``name`` (SIGKILL, like a crash) and start it again."""
        old = self.procs[name]
        old.stopped_by_us = True
        rec = {"node": name, "t_kill": time.perf_counter(), "old_pid": old.proc.pid}
        with contextlib.suppress(ProcessLookupError):
            os.killpg(old.proc.pid, signal.SIGKILL)
        old.proc.wait(10)
        if self.done.is_set():
            return
        new = self._spawn(name, "a")
        rec.update(t_started=time.perf_counter(), pid=new.proc.pid)
        self.restarted.append(rec)

    def _timed_restarts(self) -> None:
        """Real time: restart each node at its time after the graph came up."""
        while not self.up.wait(0.05):
            if self.done.is_set():
                return
        for t, name in self.restarts:
            delay = self.t_up + t - time.perf_counter()
            if self.done.wait(max(0.0, delay)):
                return
            if name in self.procs:
                self.restart(name)

    def _pump(self, np_: NodeProc, log_mode: str = "w") -> None:
        f = open(np_.log_path, log_mode, encoding="utf-8") if np_.log_path else None  # noqa: SIM115
        try:
            for line in np_.proc.stdout:
                np_.lines.append(line)
                if f is not None:
                    f.write(line)
                    f.flush()
                if self.echo:
                    sys.stderr.write(f"[{np_.name}] {line}")
                if np_.name == self.main:
                    if READY_MARK in line and not self.up.is_set():
                        self.t_up = time.perf_counter()
                        self.up.set()
                    if DONE_MARK in line:
                        self.done_line = line.strip()  # the plant's own record of the run
                        self.t_done = time.perf_counter()
                        self.done.set()
                    if HOLD_MARK in line:  # "... of NODE at tick K"
                        node = line.split(HOLD_MARK + " of ", 1)[1].split()[0]
                        if node in self.procs and node != "plant":
                            threading.Thread(target=self.restart, args=(node,),
                                             daemon=True).start()
        finally:
            if f is not None:
                f.close()

    def failed(self) -> list[str]:
        """Nodes that exited on their own with a non-zero status."""
        return [n.name for n in self.procs.values()
                if n.proc.poll() not in (None, 0) and not n.stopped_by_us]

    def wait_up(self, timeout: float = 60.0) -> None:
        """Block until the plant reports the graph up; :class:`GraphError` otherwise."""
        t_end = time.monotonic() + timeout
        while not self.up.wait(0.05):
            bad = self.failed()
            if bad:
                raise GraphError(self.describe_failure(bad))
            plant = self.procs.get(self.main)
            if plant is not None and plant.proc.poll() is not None:
                raise GraphError(self.describe_failure([self.main]))
            if time.monotonic() > t_end:
                raise GraphError(f"graph not up after {timeout:g} s")

    def wait_done(self, timeout: float | None = None, stop: threading.Event | None = None) -> bool:
        """Block until the plant has finished its run (or ``stop`` is set / timeout)."""
        t_end = None if timeout is None else time.monotonic() + timeout
        plant = self.procs[self.main]
        while True:
            if self.done.is_set() and plant.proc.poll() is not None:
                return True
            bad = self.failed()
            if bad:
                raise GraphError(self.describe_failure(bad))
            if plant.proc.poll() is not None and not self.done.is_set():
                raise GraphError(self.describe_failure([self.main]))
            if stop is not None and stop.is_set():
                return False
            if t_end is not None and time.monotonic() > t_end:
                return False
            time.sleep(0.02)

    def describe_failure(self, names: Sequence[str]) -> str:
        parts = []
        for n in names:
            np_ = self.procs[n]
            rc = np_.proc.poll()
            tail = "".join(np_.lines[-5:]).strip().replace("\n", " | ")
            parts.append(f"node {n} exited with status {rc}: {tail}")
        return "; ".join(parts)

    def stop(self, grace_s: float = 5.0) -> dict[str, int | None]:
        """Stop every node, producers first; returns the exit statuses."""
        for name in STOP_ORDER:
            np_ = self.procs.get(name)
            if np_ is None:
                continue
            p = np_.proc
            if p.poll() is None:
                np_.stopped_by_us = True
                for sig, wait in ((signal.SIGINT, grace_s), (signal.SIGTERM, 2.0),
                                  (signal.SIGKILL, 2.0)):
                    try:
                        os.killpg(p.pid, sig)
                    except ProcessLookupError:
                        break
                    try:
                        p.wait(wait)
                        break
                    except subprocess.TimeoutExpired:
                        continue
        self.removed_shm = clean_shm(self.shm_before)
        return {n: p.proc.poll() for n, p in self.procs.items()}

    def __enter__(self) -> Graph:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
