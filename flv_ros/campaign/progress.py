"""Progress of a campaign: a tqdm bar on a terminal, plain periodic lines otherwise.

Counts runs (not tasks): done and total, the rate of this invocation's runs (runs per
wall second since the start) and the ETA of the remaining runs at that rate.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO


class Progress:
    """Runs done of ``total`` (``done`` already in the store when started)."""

    def __init__(self, total: int, done: int = 0, *, stream: TextIO | None = None,
                 every_s: float = 10.0, tty: bool | None = None):
        self.stream = sys.stderr if stream is None else stream
        self.total, self.done, self.start_done = total, done, done
        self.failed = 0
        self.every_s = every_s
        self.t0 = self.last = time.perf_counter()
        isatty = getattr(self.stream, "isatty", lambda: False)
        self.bar = None
        if isatty() if tty is None else tty:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=done, unit="run", file=self.stream,
                            dynamic_ncols=True, desc="montecarlo")

    def rate(self) -> float:
        el = time.perf_counter() - self.t0
        return (self.done - self.start_done) / el if el > 0 else 0.0

    def line(self) -> str:
        r = self.rate()
        left = self.total - self.done - self.failed
        eta = f"{left / r:.0f} s" if r > 0 else "?"
        fail = f", {self.failed} failed" if self.failed else ""
        return (f"montecarlo: {self.done}/{self.total} runs ({100 * self.done / self.total:.1f} "
                f"%){fail}, {r:.2f} runs/s, eta {eta}")

    def update(self, n: int, *, failed: bool = False) -> None:
        """``n`` more runs finished (``failed``: their task raised)."""
        if failed:
            self.failed += n
        else:
            self.done += n
        if self.bar is not None:
            self.bar.update(n)
            if failed:
                self.bar.set_postfix(failed=self.failed)
            return
        now = time.perf_counter()
        if now - self.last >= self.every_s or self.done + self.failed >= self.total:
            self.last = now
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
