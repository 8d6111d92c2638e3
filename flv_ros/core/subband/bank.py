r"""DFT filter bank of the sub-band estimator: high-pass, heterodyne channels, decimation,
neighbour cancellation (steps 1, 2 and 2b of :mod:`flv_ros.core.estimator`).

1. **Rigid-body removal.**  A 2nd-order Butterworth high-pass at
   ``omega_hp = 0.5 min_j lo_j`` (biquad, direct form II transposed)::

       x[n] = HP{q}[n]

   Why not a rigid-model reference from ``delta``: the rigid model
   ``q/delta = (a1 s + a2)/(s^2 + a3 s + a4)`` is open-loop *unstable* where ``a4 < 0``
   (near max-q), so ``q - G_rigid delta`` run open loop diverges from any model or
   initial-state error, and a stabilised observer needs the full loop and the scheduled
   coefficients.  The rigid content sits below ~5 rad/s, a decade under the first band;
   the high-pass plus the channel low-pass below give > 45 dB rejection of it.
   ``delta`` is unused by steps 1-6; with ``reference`` it feeds the input-output
   estimate of step 7 (a per-band fit, not an open-loop rigid-model subtraction).

2. **DFT filter bank (analysis side, heterodyne form).**  The channel centres lie on the
   grid of an ``N``-point DFT, ``N = round(2 pi fs / grid)`` (``grid`` = 0.5 rad/s):
   ``omega_c,b = 2 pi fs k_b / N``, ``k_b`` the bin nearest to the band's midpoint.
   Channel ``b`` is the DFT-bank channel with prototype low-pass ``h_b``::

       u_b[n] = x[n] W_N^{k_b n},     W_N = exp(-2j pi / N)
       y_b[n] = (h_b * u_b)[n]

   The twiddle ``W_N^{k_b n}`` is read from one ``N``-entry table at the integer index
   ``(k_b n) mod N``: there is no recursive oscillator and no comb integrator, so
   nothing accumulates round-off over a long run (the usual sliding-DFT instability does
   not arise; the bench and a slow test run one hour).  ``h_b`` is an order-4
   Butterworth low-pass (two biquads, real coefficients, complex data) with cut-off
   ``omega_cut,b = 1.25 W_b``, ``W_b = max(hi_b - omega_c,b, omega_c,b - lo_b)`` the
   half-width of the band around its centre.  Only the channels holding a band are
   evaluated (a polyphase/FFT evaluation pays off only when all ``N`` channels are
   needed).  Decimation by ``D`` (common to all channels)::

       z_b[m] = y_b[m D],    D = max(1, floor(2 pi fs / (10 max_b omega_cut,b)))

   so the decimated Nyquist frequency is >= 5 omega_cut (Butterworth-4: > 55 dB alias
   rejection).

2b. **Neighbour cancellation.**  A mode ``c`` leaks into channel ``b`` through the skirt
   of ``h_b`` (a mode 1 near the top of 12:30 rad/s reaches ~-8 dB in the 35:60 channel).
   For a tone at ``w`` the two channel outputs differ by a known complex factor, so at
   every decimation instant::

       z_b[m] = y_b[mD] - sum_{c != b} rho_bc(w_c) y_c[mD] W_N^{(k_b - k_c) mD}
       rho_bc(w) = H_b(w - omega_c,b) / H_c(w - omega_c,c)

   (``H`` the channel low-pass responses, the common high-pass cancels; ``rho_bc``
   tabulated over band ``c``, 257 points, linear interpolation; the twiddle of the index
   difference ``(k_b n - k_c n) mod N`` from the same table).  ``w_c`` is band ``c``'s
   locked estimate, else its coarse lag-1 estimate (step 4).  This puts a zero of channel
   ``b`` at ``w_c`` without a sharper (longer-transient) filter; the own tone's gain
   becomes ``|H_b(w_b - omega_c,b) - sum_c rho_bc H_c(w_b - omega_c,c)|``, used by the
   amplitude (step 5).  It raises the band SNR of the bands next to a strong neighbour
   (docs/estimator.md), and a mode anywhere in its band keeps its neighbours locked
   (property test, full bands).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

from flv_ros.core.subband.bands import Band

__all__ = [
    "FilterBankMixin", "band_gain", "cascade", "channel_prototype", "highpass_sos",
    "highpass_step", "impulse_response", "neighbour_tables", "settle_count", "sos_response",
    "twiddle_table",
]

Biquad = tuple[float, float, float, float, float]
"""``(b0, b1, b2, a1, a2)`` of one second-order section (``a0 = 1``)."""


def sos_response(sos: np.ndarray, omega: np.ndarray, fs: float) -> np.ndarray:
    """Complex response of a SciPy ``sos`` filter at ``omega`` (rad/s), sample rate ``fs``."""
    _, h = signal.sosfreqz(sos, worN=np.asarray(omega, dtype=float) / fs)
    return h


def twiddle_table(n_dft: int) -> list[complex]:
    """``W_N^k = exp(-2j pi k / N)`` for ``k = 0 .. N-1`` (read at ``(k_b n) mod N``)."""
    ang = -2.0 * math.pi * np.arange(n_dft) / n_dft
    return [complex(c, s) for c, s in zip(np.cos(ang), np.sin(ang), strict=True)]


def highpass_sos(hp: float, nyq: float) -> tuple[np.ndarray, Biquad | None]:
    """Rigid-body high-pass (step 1): its ``sos`` array and its biquad (None when ``hp = 0``)."""
    if hp > 0:
        sos_hp = signal.butter(2, hp / nyq, btype="highpass", output="sos")
        return sos_hp, tuple(float(v) for v in (*sos_hp[0, :3], *sos_hp[0, 4:]))
    return np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]]), None


def highpass_step(hp: Biquad, x: float, s1: float, s2: float) -> tuple[float, float, float]:
    """One sample of a biquad, direct form II transposed: ``(output, s1', s2')``."""
    b0, b1, b2, a1, a2 = hp
    v = b0 * x + s1
    return v, b1 * x - a1 * v + s2, b2 * x - a2 * v


def cascade(sections: list[Biquad], st: list, u: complex) -> complex:
    """One sample of the channel low-pass ``h_b`` (biquads, DF-II transposed) on complex
    data (real data works the same: the comparison estimators use it); ``st`` holds two
    states per section and is updated in place."""
    k = 0
    for b0, b1, b2, a1, a2 in sections:
        v = b0 * u + st[k]
        st[k] = b1 * u - a1 * v + st[k + 1]
        st[k + 1] = b2 * u - a2 * v
        u = v
        k += 2
    return u


def channel_prototype(order: int, cut: float, nyq: float) -> np.ndarray:
    """Channel low-pass ``h_b`` (``sos``): Butterworth of order ``order`` and cut-off ``cut``
    rad/s, Nyquist ``nyq`` rad/s."""
    return signal.butter(order, min(cut / nyq, 0.99), output="sos")


def impulse_response(sos: np.ndarray, fs: float, cut: float) -> np.ndarray:
    """Impulse response of the channel low-pass, ``40 fs / cut + 64`` samples."""
    n_imp = int(40.0 * fs / cut) + 64
    imp = np.zeros(n_imp)
    imp[0] = 1.0
    return signal.sosfilt(sos, imp)


def settle_count(h: np.ndarray, energy: float, d: int) -> int:
    """Decimated samples holding 99.9 % of the impulse-response energy (``settle_b``)."""
    e_cum = np.cumsum(h * h) / energy
    return int(np.searchsorted(e_cum, 0.999)) // d + 1


def band_gain(sos: np.ndarray, sos_hp: np.ndarray, band: Band, centre: float, fs: float,
              d: int, a_w: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Gain ``|H_hp(w) H_b(w - omega_c,b) A(w)|`` over the band (257 points, for the
    amplitude of step 5; ``A`` the annihilator of step 3): ``(step, gain, |A|)``."""
    grid_w = np.linspace(band.lo, band.hi, 257)
    g = np.abs(sos_response(sos, grid_w - centre, fs)) * np.abs(sos_response(sos_hp, grid_w, fs))
    zz = np.exp(-1j * (grid_w - centre) * d / fs)
    g_ann = np.abs(np.polyval(a_w[::-1], zz))
    return float(grid_w[1] - grid_w[0]), g * g_ann, g_ann


def neighbour_tables(
    bands: Sequence[Band], centres: Sequence[float], sections: list[list[Biquad]], fs: float,
    cancel: bool,
) -> tuple[list[list[tuple[int, list[complex]]]], list[tuple[list[complex], list[list[complex]]]]]:
    """Tables of the neighbour cancellation (step 2b), 257 points per band.

    Returns ``ratio[b] = [(c, rho_bc over band c), ...]`` and ``hown[b] = (H_b(w - omega_c,b),
    [H_c(w - omega_c,c), ...])`` over band ``b`` (the own tone's gain after cancellation).
    """
    ng = 257
    ratio: list[list[tuple[int, list[complex]]]] = []
    hown: list[tuple[list[complex], list[list[complex]]]] = []
    sos_np = [np.array([[b0, b1, b2, 1.0, a1, a2] for b0, b1, b2, a1, a2 in sj])
              for sj in sections]
    for j, b in enumerate(bands):
        grid_j = np.linspace(b.lo, b.hi, ng)
        rows = []
        hn = []
        for c in range(len(bands)):
            if c == j or not cancel:
                continue
            bc = bands[c]
            grid_c = np.linspace(bc.lo, bc.hi, ng)
            r = (sos_response(sos_np[j], grid_c - centres[j], fs)
                 / sos_response(sos_np[c], grid_c - centres[c], fs))
            rows.append((c, [complex(v) for v in r]))
            hn.append([complex(v) for v in sos_response(sos_np[c], grid_j - centres[c], fs)])
        ratio.append(rows)
        own = [complex(v) for v in sos_response(sos_np[j], grid_j - centres[j], fs)]
        hown.append((own, hn))
    return ratio, hown


class FilterBankMixin:
    """Per-sample filter bank of :class:`~flv_ros.core.subband.estimator.SubbandEstimator`
    (steps 1, 2, 2b); the tables and states are attributes of the estimator."""

    def _filter_bank(self, x: float, fast: bool) -> list[complex]:
        """High-pass, heterodyne and channel low-pass of one sample: the channel outputs
        ``y_b[n]`` (the raw ``x`` is also accumulated into the fast path's blocks)."""
        xf = x  # the fast path takes the raw rate (step 6)
        hp = self._hp
        if hp is not None:
            x, self._hs1, self._hs2 = highpass_step(hp, x, self._hs1, self._hs2)
        tw = self._twiddle
        idx = self._idx
        ys = self._y
        facc = self._facc
        for j in range(self.n_modes):
            tj = tw[idx[j]]
            if fast:
                facc[j] += xf * tj
            ys[j] = cascade(self._sos[j], self._fs_state[j], x * tj)
        return ys

    def _ratio_at(self, c: int, table: list[complex]) -> complex:
        band = self.bands[c]
        # the neighbour's locked estimate, else its coarse lag-1 estimate
        om = self._omega[c] if self._lock[c] else self._coarse[c]
        pos = (om - band.lo) / (band.hi - band.lo) * (len(table) - 1)
        i0 = int(pos)
        if i0 >= len(table) - 1:
            i0 = len(table) - 2
        elif i0 < 0:
            i0 = 0
            pos = 0.0
        frac = pos - i0
        if frac > 1.0:
            frac = 1.0
        return table[i0] + frac * (table[i0 + 1] - table[i0])

    def _combine(self, ys: list[complex]) -> list[complex]:
        """``z_b = y_b - sum_c rho_bc y_c W_N^{(k_b - k_c) n}`` with the current ratios."""
        idx = self._idx
        tw = self._twiddle
        n_dft = self.n_dft
        out = []
        ratios = self._ratio_now
        for j in range(self.n_modes):
            zj = ys[j]
            rr = ratios[j]
            for k, (c, _) in enumerate(self._ratio[j]):
                i = idx[j] - idx[c]
                zj -= rr[k] * ys[c] * tw[i + n_dft if i < 0 else i]
            out.append(zj)
        return out

    def _cancel_neighbours(self, ys: list[complex]) -> list[complex]:
        """Step 2b at a decimation instant: the ratios at the neighbours' estimates, then
        the combination."""
        for j in range(self.n_modes):
            rr = self._ratio_now[j]
            for k, (c, table) in enumerate(self._ratio[j]):
                rr[k] = self._ratio_at(c, table)
        return self._combine(ys)

    def _cancelled_gain(self, j: int, gain: float, i0: int, frac: float) -> float:
        """Channel gain ``gain`` of band ``j`` corrected for the cancellation's effect on
        the own tone, ``|H_b - sum_c rho_bc H_c| / |H_b|`` (at table point ``i0 + frac``)."""
        own, hn = self._hown[j]
        h = own[i0] + frac * (own[i0 + 1] - own[i0])
        rr = self._ratio_now[j]
        for k in range(len(hn)):
            tab = hn[k]
            h -= rr[k] * (tab[i0] + frac * (tab[i0 + 1] - tab[i0]))
        ho = abs(own[i0] + frac * (own[i0 + 1] - own[i0]))
        if ho > 0:
            gain *= abs(h) / ho
        return gain
