"""Real-time scheduling of the node processes (``rt_priority``, :mod:`flv_ros.ros.rt_sched`).

Each thread's policy is read back from /proc (``stat`` fields 40 and 41), independently
of the module; the refusal is the kernel's own, in a process without CAP_SYS_NICE
(``setpriv``, when this user is root).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from flv_ros.core.errors import InputError
from flv_ros.ros.rt_sched import rt_priority_refused, set_rt_priority

ROOT = Path(__file__).resolve().parents[1]
FIFO = 1  # SCHED_FIFO in /proc/<pid>/task/<tid>/stat
needs_fifo = pytest.mark.skipif(rt_priority_refused(20) is not None,
                                reason=f"SCHED_FIFO refused here: {rt_priority_refused(20)}")

# a child process: threads before and after, then each thread's (policy, priority)
THREADS = """
import sys, threading, time
from pathlib import Path
sys.path.insert(0, {root!r})
from flv_ros.ros import rt_sched
gate = threading.Event()
def policies():
    out = {{}}
    for t in Path("/proc/self/task").iterdir():
        f = (t / "stat").read_text().rsplit(")", 1)[1].split()
        out[int(t.name)] = (int(f[38]), int(f[37]))
    return out
before = threading.Thread(target=gate.wait); before.start()
{body}
gate.set()
"""


def _child(body: str) -> str:
    code = THREADS.format(root=str(ROOT), body=body)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_zero_and_lockstep_change_nothing():
    assert set_rt_priority(0, timing="real-time", source="node x") is False
    assert set_rt_priority(20, timing="lockstep", source="node x") is False
    assert os.sched_getscheduler(0) == os.SCHED_OTHER


@needs_fifo
def test_node_process_every_thread_fifo_and_later_ones_inherit():
    out = _child("""
assert rt_sched.set_rt_priority(20, timing="real-time", source="node x")
after = threading.Thread(target=gate.wait); after.start()
print(sorted(set(policies().values())), len(policies()))
""")
    seen, n = out.split("] ")
    assert seen + "]" == "[(1, 20)]" and int(n) == 3, out  # main, before, after


@needs_fifo
def test_monitor_threads_fifo_for_the_block_only():
    out = _child("""
import threading
me = threading.get_native_id()
with rt_sched.monitor_threads_fifo(20, source="--rt-priority"):
    inside = policies()
print(inside[me], inside[before.native_id], policies()[before.native_id])
""")
    assert out.split() == ["(0,", "0)", "(1,", "20)", "(0,", "0)"], out


def test_refusal_is_one_clear_error(monkeypatch):
    def refuse(*_a):
        raise PermissionError(1, "Operation not permitted")

    monkeypatch.setattr(os, "sched_setscheduler", refuse)
    why = rt_priority_refused(20)
    assert why is not None and "CAP_SYS_NICE" in why and "Operation not permitted" in why
    with pytest.raises(InputError, match=r"node plant.*rt_priority 20: SCHED_FIFO refused"):
        set_rt_priority(20, timing="real-time", source="node plant")


def _without_cap_sys_nice() -> list[str]:
    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to drop CAP_SYS_NICE")
    return ["setpriv", "--bounding-set=-sys_nice", "--inh-caps=-sys_nice"]


def test_node_without_cap_sys_nice_exits_2_naming_it(ros_domain):
    p = subprocess.run(
        [*_without_cap_sys_nice(), sys.executable, "-m", "flv_ros.ros.ins_node", "--ros-args",
         "-p", "timing:=real-time", "-p", "rt_priority:=20"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode == 2, p.stderr
    assert "[ins] error: node ins: rt_priority 20: SCHED_FIFO refused" in p.stderr, p.stderr


@pytest.mark.parametrize(("args", "said"), [
    (["--mode", "lockstep", "--rt-priority", "20"], "real time only"),
    (["--mode", "real-time", "--rt-priority", "99"], "must be in [1, 98]"),
])
def test_launch_refuses_bad_rt_priority(args, said):
    p = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "launch", *args],
                       capture_output=True, text=True, timeout=60,
                       env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode == 2 and "--rt-priority" in p.stderr and said in p.stderr, p.stderr


def test_launch_without_cap_sys_nice_refuses_before_starting(ros_domain):
    p = subprocess.run(
        [*_without_cap_sys_nice(), sys.executable, "-m", "flv_ros.tools.cli", "launch",
         "--mode", "real-time", "--rt-priority", "20", "--duration", "1", "--quiet"],
        capture_output=True, text=True, timeout=60, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert p.returncode == 2, p.stderr
    assert "--rt-priority: SCHED_FIFO refused" in p.stderr and "graph up" not in p.stderr


def _policies(pid: int | str) -> set[tuple[int, int]]:
    out = set()
    for t in Path(f"/proc/{pid}/task").iterdir():
        try:
            f = (t / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:  # a thread that just ended
            continue
        out.add((int(f[38]), int(f[37])))
    return out


@needs_fifo
@pytest.mark.graph
@pytest.mark.parametrize("compose", [False, True], ids=["4-process", "composed"])
def test_launch_real_time_runs_every_node_thread_fifo(ros_domain, compose):
    pytest.importorskip("rclpy")
    from flv_ros.tools.launch_cmd import launch

    seen: dict[str, set] = {}

    def on_up(graph, cap):
        for name, proc in graph.procs.items():
            seen[name] = _policies(proc.proc.pid)
        seen["launcher caller"] = {(os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)}

    res = launch(timing="real-time", duration=3.0, echo=False, capture=True, on_up=on_up,
                 compose=compose, rt_priority=20)
    try:
        assert res["status"] == 0, res.get("error")
        names = ["graph"] if compose else ["controller", "estimator", "ins", "plant"]
        for name in names:
            assert seen[name] == {(FIFO, 20)}, (name, seen[name])
        # the launcher's own thread starts the nodes: it keeps the normal policy
        assert seen["launcher caller"] == {(os.SCHED_OTHER, 0)}
        cap = res["capture"]
        assert int(cap.health["plant"]["commands"]) == 1500
    finally:
        import rclpy

        if res.get("capture") is not None:
            res["capture"].destroy_node()
        rclpy.try_shutdown()
    assert _policies("self") == {(0, 0)}, "the launcher's threads are back to normal"
