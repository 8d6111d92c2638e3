"""Real-time scheduling of the node processes (the nodes' ``rt_priority`` parameter).

With ``rt_priority`` = P > 0 in real time, every thread of a node process runs under
SCHED_FIFO at priority P: a runnable loop thread then preempts every normal (CFS) task
at once instead of waiting for its share, and no FIFO thread at P is preempted by an
equal one.  Every thread, not only the one spinning the executor: a message reaches the
callback through the DDS middleware's receive threads, and with only the spinning
thread raised the 4-process graph was as late as with none (docs/graph.md).  Threads
started later inherit the policy.  Lockstep has no deadline: nothing is changed there.

A launcher that also monitors the run (``flv-ros launch --out``, ``scripts/bench graph``)
raises its monitor's threads for the run only (:func:`monitor_threads_fifo`), so that
arrival times it stamps are as prompt as the loop's; its own thread, which starts the
node processes, keeps the normal policy (a child inherits the policy of the thread that
forks it).
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Iterator

from flv_ros.core.errors import InputError

NEEDS = "it needs CAP_SYS_NICE or an rtprio limit (limits.conf)"


def _threads() -> list[int]:
    return sorted(int(t) for t in os.listdir("/proc/self/task"))


def _set(tids: list[int], policy: int, priority: int) -> list[int]:
    """Set ``policy`` on the threads ``tids`` still alive; the ones set."""
    done = []
    for tid in tids:
        with contextlib.suppress(ProcessLookupError):  # a thread that just ended
            os.sched_setscheduler(tid, policy, os.sched_param(priority))
            done.append(tid)
    return done


def rt_priority_refused(priority: int) -> str | None:
    """Why SCHED_FIFO at ``priority`` would be refused to this process, or ``None``
    (tried on a short-lived thread of its own, so nothing else changes)."""
    if not hasattr(os, "SCHED_FIFO") or not os.path.isdir("/proc/self/task"):
        return "SCHED_FIFO needs Linux"
    why: list[str] = []

    def probe() -> None:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        except OSError as exc:
            why.append(f"SCHED_FIFO refused ({exc.strerror}); {NEEDS}")

    t = threading.Thread(target=probe, name="rt-probe")
    t.start()
    t.join()
    return why[0] if why else None


def _checked(priority: int, source: str) -> None:
    why = rt_priority_refused(priority)
    if why is not None:
        raise InputError(f"rt_priority {priority}: {why}", source=source)


def set_rt_priority(priority: int, *, timing: str, source: str) -> bool:
    """A node process: every thread under SCHED_FIFO at ``priority`` (real time, P > 0);
    True if set.

    Raises
    ------
    InputError
        The kernel refuses (no CAP_SYS_NICE and no rtprio limit), naming ``source``.
    """
    if priority <= 0 or timing != "real-time":
        return False
    _checked(priority, source)
    _set(_threads(), os.SCHED_FIFO, priority)
    return True


@contextlib.contextmanager
def monitor_threads_fifo(priority: int, *, source: str) -> Iterator[None]:
    """A launcher's monitor: the process's other threads under SCHED_FIFO at ``priority``
    for the block (P > 0), then back to the normal policy; the calling thread is left
    alone.

    Raises
    ------
    InputError
        The kernel refuses, naming ``source``.
    """
    if priority <= 0:
        yield
        return
    _checked(priority, source)
    me = threading.get_native_id()
    raised = _set([t for t in _threads() if t != me], os.SCHED_FIFO, priority)
    try:
        yield
    finally:
        _set(raised, os.SCHED_OTHER, 0)
