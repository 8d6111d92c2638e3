r"""Construction-time tables of the fast onset path (step 6, :mod:`~flv_ros.core.subband.onset`).

From the bands, the channel centres and half-widths of :func:`~flv_ros.core.subband.design.
design_channels`, the rate, the decimation ``D`` and the config, once per estimator (the
equations are those of the onset module's docstring; ``fs_d = fs/D``):

* the double comb of the rigid-body removal, ``C_b = min(round(pi fs_d / omega_c,b),
  round(fast_comb fs_d), floor(2 pi fs_d / (1.2 hi_b)))`` (its peak near the band centre,
  its next zero above the band);
* the finite-memory channel: ``K_b = round(fast_tw fs_d / W_b)`` blocks, the triangular
  FIR ``h_b`` of ``2 K_b - 1`` blocks (unit sum), its lag ``L_b = min(max lag of step 3,
  2 K_b - 1)`` and the normalised noise autocorrelation ``|rho_b|`` of ``h_b`` at ``L_b D``;
* the demodulation rotations ``e^{-j omega_c,b L_b D/fs}`` and ``e^{-j omega_c,b D/fs}``;
* the leakage matrix ``G_bc(w) = H_b(w - omega_c,b) (1 - e^{-j w C_b D/fs})^2``
  tabulated over band ``c`` on ``LEAKAGE_GRID`` points.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from flv_ros.core.subband.bands import Band
from flv_ros.core.subband.config import EstimatorConfig

__all__ = ["LEAKAGE_GRID", "FastDesign", "design_fast"]

LEAKAGE_GRID = 257
"""Points of the leakage matrix's table over each band (linear in frequency)."""


@dataclass(frozen=True)
class FastDesign:
    """The fast path's constants (module docstring); counts in decimated samples."""

    agree_n: int  # samples of agreement that end a fast period
    comb_n: tuple[int, ...]  # C_b
    jump: float  # the rise threshold as a power ratio, 10^(fast_jump_db/10)
    window_n: int  # M_f
    n_floor: int  # samples of the floor's time constant
    box: tuple[int, ...]  # K_b
    lags: tuple[int, ...]  # L_b
    rho: tuple[float, ...]  # |rho_b|
    tau: tuple[float, ...]  # L_b D / fs, s
    norm: tuple[float, ...]  # 1 / sum(h_b)
    n_delay: tuple[int, ...]  # samples of the floor's delay, per band
    lagset: tuple[int, ...]  # distinct lags of the products: 0, 1 and each L_b
    lag_index: tuple[int, ...]  # index of L_b in lagset
    n_ring: int  # length of the ring of remodulated outputs (max L_b + 1)
    rot: tuple[complex, ...]  # e^{-j omega_c,b L_b D/fs}
    rot1: tuple[complex, ...]  # e^{-j omega_c,b D/fs}
    dirty_n: tuple[int, ...]  # fill time 2 K_b - 1 + 2 C_b + L_b + M_f after a restart
    leakage: list[list[list[complex]]]  # G_bc on the band-c grid, [b][c][point]


def design_fast(bands: tuple[Band, ...], centres: tuple[float, ...],
                half_width: tuple[float, ...], fs: float, d: int,
                cfg: EstimatorConfig) -> FastDesign:
    """The fast path's tables of one estimator (module docstring; validated config)."""
    nb = len(bands)
    fs_d = fs / d
    comb_n = tuple(
        max(1, min(int(round(math.pi * fs_d / c)), int(round(cfg.fast_comb * fs_d)),
                   int(2.0 * math.pi * fs_d / (1.2 * b.hi))))
        for b, c in zip(bands, centres, strict=True))
    window_n = max(3, int(round(cfg.fast_window * fs_d)))
    n_delay = max(1, int(round(cfg.fast_delay * fs_d)))
    boxes, lags, rhos, spans, norms, taps = [], [], [], [], [], []
    for j in range(nb):
        k = max(1, int(round(cfg.fast_tw / half_width[j] * fs_d)))
        h = np.zeros((2 * k - 1) * d)
        for i in range(k):  # boxcar of k blocks (k D samples) times a comb of k blocks
            h[i * d:(i + k) * d] += 1.0
        norm = 1.0 / float(h.sum())
        h *= norm
        max_lag = max(1, int(cfg.max_phase / (half_width[j] * d / fs)))
        lag = min(max_lag, 2 * k - 1)
        rho = float(np.dot(h[:-lag * d], h[lag * d:]) / np.dot(h, h)) if lag * d < h.size \
            else 0.0
        boxes.append(k)
        lags.append(lag)
        rhos.append(abs(rho))
        spans.append(2 * k - 1)
        norms.append(norm)
        taps.append(h)
    lagset = tuple(sorted({0, 1, *lags}))
    leakage: list[list[list[complex]]] = []
    for b in range(nb):
        n = np.arange(taps[b].size)
        rows = []
        for c in range(nb):
            grid_c = np.linspace(bands[c].lo, bands[c].hi, LEAKAGE_GRID)
            e = np.exp(-1j * np.outer(grid_c - centres[b], n) / fs) @ taps[b]
            e = e * (1.0 - np.exp(-1j * grid_c * comb_n[b] * d / fs)) ** 2
            rows.append([complex(v) for v in e])
        leakage.append(rows)
    return FastDesign(
        agree_n=max(1, int(round(cfg.fast_agree * fs / d))),
        comb_n=comb_n,
        jump=10.0 ** (0.1 * float(cfg.fast_jump_db)),
        window_n=window_n,
        n_floor=max(2, int(round(cfg.fast_floor * fs_d))),
        box=tuple(boxes),
        lags=tuple(lags),
        rho=tuple(rhos),
        tau=tuple(lag * d / fs for lag in lags),
        norm=tuple(norms),
        n_delay=tuple(n_delay for _ in lags),
        lagset=lagset,
        lag_index=tuple(lagset.index(lag) for lag in lags),
        n_ring=max(lags) + 1,
        rot=tuple(complex(np.exp(-1j * centres[j] * lags[j] * d / fs)) for j in range(nb)),
        rot1=tuple(complex(np.exp(-1j * centres[j] * d / fs)) for j in range(nb)),
        dirty_n=tuple(sp + lag + window_n + 2 * k for sp, lag, k in
                      zip(spans, lags, comb_n, strict=True)),
        leakage=leakage,
    )
