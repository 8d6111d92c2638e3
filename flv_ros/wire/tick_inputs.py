"""The inputs of one tick of the estimator or the controller, joined deterministically.

Pure logic (no rclpy): the nodes feed it the serialized messages their raw
subscriptions deliver, and it calls back once per tick with that tick's INS sample (or
None in a dropout) and, for the controller, the estimate.  See :class:`TickInputs` for
the rule; the digests it verifies are those of :mod:`flv_ros.wire.digest`.
"""

from __future__ import annotations

import bisect
from collections import deque
from collections.abc import Callable
from typing import Any

from flv_ros.wire.cdr import (
    ESTIMATE_CODEC,
    ESTIMATE_MARKER_CODEC,
    Stamped3,
    ins_marker_from_cdr,
    tick_marker_from_cdr,
    v3_from_cdr,
)
from flv_ros.wire.digest import angle_matches, marker_digest, rate_matches
from flv_ros.wire.layouts import estimate_check, estimate_digest_of
from flv_ros.wire.pair_join import PairJoin

FUTURE_TICKS = 2  # a marker further ahead than this (beyond the tick due) is "future"
MAX_PENDING = 50  # markers waiting for a sample that never comes: the oldest is given up
LATENCY_SLACK_S = 0.05  # real time: delivery latency allowed for in the tick due, s
MAX_CANDIDATES = 8  # markers held for one pending tick (the INS's and foreign ones)
FOREIGN_REASONS = ("shape", "nonfinite", "stale", "future", "unverified")


def _stamp_tick(msg: Any, rate_hz: float) -> int:
    return int(round(msg.ns * rate_hz / 1e9))


class TickInputs:
    """The inputs of one tick of the estimator or the controller, joined deterministically.

    The INS publishes, per tick k, its sample on ``/flv/ins/rate`` and ``/flv/ins/angle``
    (unless it delivers none: a dropout) and then the marker ``/flv/ins/tick`` (``[k,
    sample_k, digest]``: which sample tick went out, if any, and the tick's digest, see
    :mod:`flv_ros.wire.markers`).  The marker clocks the consumer: tick k
    is emitted once a marker k that verifies is held: a dropout marker carrying the
    digest of its tick, or a delivered one together with the rate (and angle) message
    stamped s whose values match its digest; with ``estimate="join"`` also
    ``/flv/estimator/modes`` of tick k (t = t_k), taken once the estimator's marker
    ``/flv/estimator/tick`` of tick k carries its digest (:class:`PairJoin`).  Nothing
    depends on arrival order across topics or on the wall clock, so a lockstep run is
    deterministic, and a dropout still produces tick k (sample None).

    Foreign input cannot take the INS's place: a foreign marker or sample only becomes
    part of tick k if it reproduces the INS's digest, so a message stamped with a tick
    that is still pending waits beside the INS's and is dropped when the tick is
    produced.  Messages that cannot belong to the INS's stream are dropped and counted in
    :attr:`foreign` by reason (``shape``, ``nonfinite``, ``stale``, ``future``,
    ``unverified``: a marker whose digest does not verify, a sample with the stamp of
    the one used but other values, or an estimate without its digest): marker ticks must
    be newer than the newest tick taken and at most ``FUTURE_TICKS`` + 1 beyond the
    newest marker held; sample stamps must not be older than the last sample used nor
    more than one second of ticks ahead of the tick due; a queued message found ahead of
    the one used is dropped when its tick is processed.  A tick none of whose markers has
    verified while ``MAX_PENDING`` later ticks have one that does is given up (produced
    with no sample, counted in :attr:`lost`), so a forged marker cannot stall the
    stream.  A real sample with NaN (the ``ins_nonfinite`` fault) is announced by its
    marker and reaches the core's input guard, which rejects it exactly as offline.

    An estimate is taken only once a marker of its tick carries the digest of its tick
    and values (:func:`flv_ros.wire.layouts.estimate_digest_of`; estimates and markers
    left unmatched are ``unverified``), so a foreign estimate stamped with a pending
    tick never takes the estimator's place; of the estimates of one tick the first that
    verifies is used, later ones are ``stale``.
    ``estimate="latest"`` (real time): the newest verified estimate received is used,
    the controller never waits for the estimator.  ``now`` (real time) gives steady
    seconds, so that after a gap the tick due advances with the wall clock.
    """

    def __init__(
        self, rate_hz: float, callback: Callable[[int, Any, Any, Any], None], *,
        angle: bool, estimate: str = "none",
        now: Callable[[], float] | None = None, max_queue: int = 10000,
    ):
        self.rate_hz = float(rate_hz)
        self._cb = callback
        self._use_angle = angle
        self._estimate = estimate  # none | join | latest
        self._est_join = PairJoin(estimate_digest_of, lambda _what, n: self._reject(
            "unverified", n))
        self._now = now
        self._max = max_queue
        self._pending: dict[int, list[tuple[int | None, int]]] = {}  # tick -> markers
        self._ticks: list[int] = []  # the pending ticks, ascending
        # the queued samples as (stamp tick, message), estimates as (tick, data)
        self._rates: deque[tuple[int, Stamped3]] = deque()
        self._angles: deque[tuple[int, Stamped3]] = deque()
        self._ests: deque[tuple[int, Any]] = deque()
        # the join's memory, so a waiting head does not re-scan every pending tick
        # against the sample queues on every message (O(ticks x queue) per message, too
        # slow for a backlog of pending ticks, e.g. after a real-time INS restart):
        # * pending ticks found to verify, with the queue generation they were found at
        #   (a removal from a sample queue bumps it; an arrival cannot undo one);
        # * pending ticks found not to verify, until a sample with a stamp one of their
        #   markers announces arrives (``_waiting``: stamp -> ticks) or a new marker of
        #   theirs does (a removal cannot make a tick verify)
        self._queue_gen = 0
        self._verified: dict[int, int] = {}
        self._unverified: set[int] = set()
        self._waiting: dict[int, set[int]] = {}
        self.resolve_calls = 0  # _resolve evaluations (the join's work, for tests)
        self.latest_estimate: Any = None
        self._latest_k = -1
        self.last_marker = -1  # newest marker tick held
        self.t_marker = 0.0
        self.last_sample = -1  # newest sample tick used
        self.last_tick = -1  # newest tick emitted
        self._resolved = -1  # newest tick whose inputs were taken (or given up)
        self.foreign: dict[str, int] = {r: 0 for r in FOREIGN_REASONS}
        self.overflow = 0  # samples pushed out of a full queue
        self.lost = 0  # ticks produced without a sample or estimate that never came
        self._horizon = int(self.rate_hz)  # one second of ticks

    def health_values(self) -> dict[str, int]:
        """The join's counters for the node's diagnostics: ``foreign_<reason>``,
        ``inputs_overflow`` and ``inputs_lost``."""
        return {**{f"foreign_{r}": n for r, n in self.foreign.items()},
                "inputs_overflow": self.overflow, "inputs_lost": self.lost}

    def _reject(self, reason: str, n: int = 1) -> None:
        self.foreign[reason] += n

    def _due(self) -> int:
        """The newest tick that may legitimately be announced now (real time: plus the
        wall-clock advance since the newest marker held arrived, and ``LATENCY_SLACK_S``
        for that marker's own delivery latency, which a restarted INS need not share)."""
        due = self.last_marker + 1 + FUTURE_TICKS
        if self._now is not None and self.last_marker >= 0:
            due += int((self._now() - self.t_marker + LATENCY_SLACK_S) * self.rate_hz)
        return due

    # ------------------------------------------------------------ inputs
    def on_marker(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/tick`` message."""
        mk = ins_marker_from_cdr(raw)
        if mk is None:
            self._reject("shape")
            return
        k, s, z = mk
        if k <= self._resolved:
            self._reject("stale")
            return
        if self.last_marker >= 0 and k > self._due():
            self._reject("future")
            return
        if s is None and z != marker_digest(k, None):
            self._reject("unverified")
            return
        cands = self._pending.get(k)
        if cands is None:
            cands = self._pending[k] = []
            bisect.insort(self._ticks, k)
        elif len(cands) >= MAX_CANDIDATES:
            self._reject("unverified")
            return
        cands.append((s, z))
        self._unverified.discard(k)
        if k > self.last_marker:
            self.last_marker = k
        if self._now is not None:
            self.t_marker = self._now()
        self._pump()

    def _sample(self, raw: bytes) -> tuple[int, Stamped3] | None:
        """(stamp tick, message) of a sample that may be the INS's; None if not."""
        msg = v3_from_cdr(raw)
        if msg is None:
            self._reject("shape")
            return None
        k = _stamp_tick(msg, self.rate_hz)
        if k < self.last_sample:
            self._reject("nonfinite" if not msg.finite() else "stale")
            return None
        if self.last_marker >= 0 and k > self._due() + self._horizon:
            self._reject("nonfinite" if not msg.finite() else "future")
            return None
        return k, msg

    def on_rate(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/rate`` message."""
        sample = self._sample(raw)
        if sample is not None:
            self._put(self._rates, sample)
            self._wake(sample[0])
            self._pump()

    def on_angle(self, raw: bytes) -> None:
        """A serialized ``/flv/ins/angle`` message."""
        sample = self._sample(raw)
        if sample is not None:
            self._put(self._angles, sample)
            self._wake(sample[0])
            self._pump()

    def _estimate_tick_problem(self, k: int) -> str:
        """Why an estimate or estimator marker of tick ``k`` cannot be taken now."""
        newest = self._latest_k if self._estimate == "latest" else self.last_tick
        if k <= newest:
            return "stale"
        if self.last_marker >= 0 and k > self._due():
            return "future"
        return ""

    def on_estimate(self, raw: bytes) -> None:
        """A serialized ``/flv/estimator/modes`` message (kept as its data array)."""
        msg = ESTIMATE_CODEC.decode(raw)
        why, k = ("shape", -1) if msg is None else estimate_check(msg, self.rate_hz)
        why = why or self._estimate_tick_problem(k)
        if why:
            self._reject(why)
            return
        self._take_estimate(k, self._est_join.on_payload(k, msg))

    def on_estimate_marker(self, raw: bytes) -> None:
        """A serialized ``/flv/estimator/tick`` message."""
        mk = tick_marker_from_cdr(raw, ESTIMATE_MARKER_CODEC)
        why = "shape" if mk is None else self._estimate_tick_problem(mk[0])
        if why:
            self._reject(why)
            return
        self._take_estimate(mk[0], self._est_join.on_marker(*mk))

    def _take_estimate(self, k: int, est: Any) -> None:
        """The estimate of tick ``k`` once verified (None: not yet)."""
        if est is None:
            return
        if self._estimate == "latest":
            self.latest_estimate, self._latest_k = est, k
            return
        self._put(self._ests, (k, est))
        self._pump()

    def _put(self, q: deque, item: tuple[int, Any]) -> None:
        q.append(item)
        if len(q) > self._max:
            q.popleft()
            self.overflow += 1
            self._queue_gen += 1

    def _wake(self, s: int) -> None:
        """A sample stamped s arrived: the ticks waiting for stamp s may verify now."""
        for j in self._waiting.pop(s, ()):
            self._unverified.discard(j)

    # ------------------------------------------------------------ the join
    def _verifies(self, k: int) -> bool:
        """Whether pending tick ``k`` has a marker that verifies (:meth:`_resolve`),
        remembered until something that could change the answer arrives or leaves."""
        if self._verified.get(k) == self._queue_gen:
            return True
        if k in self._unverified:
            return False
        ok = self._resolve(k)[0]
        if ok:
            self._verified[k] = self._queue_gen
        else:
            self._note_unverified(k)
        return ok

    def _forget(self, k: int, cands: list[tuple[int | None, int]]) -> None:
        """Drop what the join remembers of tick ``k`` (its markers ``cands``)."""
        self._verified.pop(k, None)
        self._unverified.discard(k)
        for s, _z in cands:
            waiting = self._waiting.get(s) if s is not None else None
            if waiting is not None:
                waiting.discard(k)
                if not waiting:
                    del self._waiting[s]

    def _note_unverified(self, k: int) -> None:
        self._unverified.add(k)
        for s, _z in self._pending[k]:
            if s is not None:
                self._waiting.setdefault(s, set()).add(k)

    def _find(self, q: deque, k: int, s: int, z: int, matches: Callable) -> int:
        """Index in ``q`` of the first message stamped ``s`` that matches digest ``z``
        of marker ``k``; -1 if none is queued."""
        for i, (stamp, msg) in enumerate(q):
            if stamp == s and matches(z, k, s, msg):
                return i
        return -1

    def _drop_before(self, q: deque, i: int, s: int) -> None:
        """Drop the ``i`` messages queued before the one used (stamp ``s``), counted."""
        self._queue_gen += 1
        for _ in range(i):
            k, bad = q.popleft()
            self._reject("nonfinite" if not bad.finite() else
                         "stale" if k < s else "future" if k > s else "unverified")
        q.popleft()

    def _resolve(self, k: int) -> tuple[bool, int | None, int, int]:
        """(verified, sample tick, rate index, angle index) of pending tick ``k``: its
        first marker that verifies (see the class docstring)."""
        self.resolve_calls += 1
        for s, z in self._pending[k]:
            if s is None:
                return True, None, -1, -1
            ir = self._find(self._rates, k, s, z, rate_matches)
            if ir < 0:
                continue
            ia = self._find(self._angles, k, s, z, angle_matches) if self._use_angle else -1
            if self._use_angle and ia < 0:
                continue
            return True, s, ir, ia
        return False, None, -1, -1

    def _pump(self) -> None:
        while self._ticks:
            k = self._ticks[0]
            ok, s, ir, ia = (False, None, -1, -1) if k in self._unverified \
                else self._resolve(k)
            if not ok:
                self._note_unverified(k)
                if not self._stalled():
                    return
                self.lost += 1  # never coming: produce the tick without a sample
                self.foreign["unverified"] += len(self._pending[k]) - 1
                self._forget(k, self._pending[k])
                self._pending[k] = [(None, 0)]
                continue
            est = None
            if self._estimate == "join":
                while self._ests and self._ests[0][0] < k:
                    self._ests.popleft()
                    self._reject("stale")
                if not self._ests:
                    if not self._stalled():
                        return
                    self.lost += 1  # produce the tick without an estimate
                    self._est_join.drop_through(k)
                elif self._ests[0][0] > k:  # cannot be ours (ours come in order)
                    self._ests.popleft()
                    self._reject("future")
                    continue
                else:
                    est = self._ests.popleft()[1]
            elif self._estimate == "latest":
                est = self.latest_estimate
            self._ticks.pop(0)
            self._resolved = k
            cands = self._pending.pop(k)
            self._forget(k, cands)
            self.foreign["unverified"] += len(cands) - 1  # the markers not used
            rate = angle = None
            if s is not None:
                rate = self._rates[ir][1]
                self._drop_before(self._rates, ir, s)
                if self._use_angle:
                    angle = self._angles[ia][1]
                    self._drop_before(self._angles, ia, s)
                self.last_sample = s
            if k <= self.last_tick:  # already produced (real-time watchdog): late input
                continue
            self.last_tick = k
            self._cb(k, rate, angle, est)

    def _stalled(self) -> bool:
        """The head tick waits in vain: ``MAX_PENDING`` later ticks have a marker that
        verifies (forged markers alone cannot make the INS's tick be given up)."""
        if len(self._ticks) <= MAX_PENDING:
            return False
        later = self._ticks[1:]
        found = 0
        for i, j in enumerate(later):
            found += self._verifies(j)
            if found >= MAX_PENDING:
                return True
            if found + len(later) - 1 - i < MAX_PENDING:
                return False
        return False

    def emit_missing(self, k: int) -> None:
        """Produce tick ``k`` with no sample (real-time watchdog: the INS went silent)."""
        if k <= self.last_tick:
            return
        self.last_tick = k
        est = self.latest_estimate if self._estimate == "latest" else None
        self._cb(k, None, None, est)
