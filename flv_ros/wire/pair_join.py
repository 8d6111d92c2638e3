"""A payload and its producer's tick marker, joined per tick (pure logic, no rclpy).

Used twice: the plant joins ``/flv/controller/command`` with ``/flv/controller/tick``,
the controller ``/flv/estimator/modes`` with ``/flv/estimator/tick``
(:mod:`flv_ros.wire.markers`).  A payload of tick ``k`` is taken once some marker of
``k`` carries ``digest(k, payload)``; the two topics may arrive in either order.  A
foreign payload stamped with a pending tick therefore waits beside the producer's and is
dropped when the tick is taken; a foreign marker vouches for nothing unless it carries
the digest of a payload held.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

MAX_CANDIDATES = 8  # payloads (or markers) held for one tick


class PairJoin:
    """Payloads and markers ``(k, digest)`` held per tick until one pair verifies.

    ``digest(k, payload)`` is the producer's digest; ``drop(what, n)`` is called for
    ``n`` payloads (``what`` = ``"payload"``) or markers (``"marker"``) dropped: for a
    tick already taken or given up, beyond ``MAX_CANDIDATES`` for one tick, or left
    unmatched when their tick was taken.
    """

    def __init__(self, digest: Callable[[int, Any], int],
                 drop: Callable[[str, int], None]) -> None:
        self._digest = digest
        self._drop = drop
        self._payloads: dict[int, list[Any]] = {}
        self._marks: dict[int, list[int]] = {}  # every marker counts, repeats too
        self.taken = -1  # newest tick whose payload was taken (or given up)

    def on_payload(self, k: int, payload: Any) -> Any | None:
        """A well-formed payload of tick ``k``; the payload to use for ``k`` if it now
        verifies, else None."""
        cands = self._payloads.setdefault(k, []) if k > self.taken else None
        if cands is None or len(cands) >= MAX_CANDIDATES:
            self._drop("payload", 1)
            return None
        cands.append(payload)
        return self._match(k)

    def on_marker(self, k: int, digest: int) -> Any | None:
        """A marker (tick ``k``, ``digest``); the payload to use for ``k`` if one held
        now verifies, else None."""
        marks = self._marks.setdefault(k, []) if k > self.taken else None
        if marks is None or len(marks) >= MAX_CANDIDATES:
            self._drop("marker", 1)
            return None
        marks.append(int(digest))
        return self._match(k)

    def _match(self, k: int) -> Any | None:
        marks = self._marks.get(k)
        if not marks:
            return None
        for p in self._payloads.get(k, ()):
            if self._digest(k, p) in marks:
                self.drop_through(k, used=True)
                return p
        return None

    def drop_through(self, k: int, *, used: bool = False) -> None:
        """Give up every tick up to ``k`` (the consumer moved past them); with ``used``,
        one payload and one marker of tick ``k`` were taken and are not counted."""
        if k <= self.taken:
            return
        self.taken = k
        for j in [j for j in self._payloads if j <= k]:
            n = len(self._payloads.pop(j)) - (used and j == k)
            if n:
                self._drop("payload", n)
        for j in [j for j in self._marks if j <= k]:
            n = len(self._marks.pop(j)) - (used and j == k)
            if n:
                self._drop("marker", n)
