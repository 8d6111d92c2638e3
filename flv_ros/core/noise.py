"""White unit normals drawn from a seeded generator in blocks.

Row k of the stream is the k-th row of ``rng.standard_normal((NOISE_BLOCK, width))``
blocks drawn one after another.  numpy's generator fills row-major, so the sequence of
values is the one a single large draw would give: it does not depend on the block size,
and drawing in blocks only spares the per-tick call into numpy.
"""

from __future__ import annotations

import numpy as np

NOISE_BLOCK = 1024  # rows drawn per call into the generator


class BlockNormals:
    """Rows of ``width`` standard normals from ``rng``, one per :meth:`next` call."""

    __slots__ = ("_rng", "_width", "_rows", "_i")

    def __init__(self, rng: np.random.Generator, width: int):
        self._rng, self._width = rng, int(width)
        self._rows: list[list[float]] = []
        self._i = 0

    def next(self) -> list[float]:
        """The next row (plain floats, for per-tick scalar arithmetic)."""
        if self._i >= len(self._rows):
            self._rows = self._rng.standard_normal((NOISE_BLOCK, self._width)).tolist()
            self._i = 0
        row = self._rows[self._i]
        self._i += 1
        return row
