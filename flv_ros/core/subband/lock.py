r"""Lock detector of the sub-band estimator: band SNR from the lag coherence, hysteresis,
fill penalty and the coarse in-band test (step 4 of :mod:`flv_ros.core.estimator`).

4. **Lock detector (band SNR).**  With ``Pbar = 1/2 sum (|z[i]|^2 + |z[i-L]|^2)``
   (``|R| <= Pbar`` always), the lag coherence ``c = |R|/Pbar`` is 1 for a pure tone
   and ~``|rho_n|`` for noise; for a tone of power ``S`` in noise ``N``,
   ``c = S/(S+N)``, so::

       band_snr = (c - |rho_n|) / (1 - c)       [snr_db = 10 log10 band_snr]

   computed on the estimation window (``window`` = 0.5 s) and on a longer lock window of
   ``lock_tw / W_b`` s (equal time-bandwidth product in every band, ``lock_tw`` = 25, so
   the noise-only statistic has the same spread in every band).  Lock is acquired when the
   lock-window SNR is >= ``lock_on_db`` (9 dB, above the noise-only maxima of the
   statistic: docs/estimator.md), raised by ``fill_penalty_db`` per decade while that
   window is still filling after a reset, and lost when it falls below ``lock_off_db``
   (hysteresis).  A band whose dominant tone lies outside the band is not locked: the check
   uses the coarse, unambiguous lag-1 estimate ``omega_c + arg(R1) fs/D``,
   ``R1[m] = lambda R1[m-1] + z[m] conj(z[m-1])`` (``lambda = exp(-D/(fs window))``; the
   lag-``L`` phase may wrap for out-of-band tones), beyond ``[lo, hi]`` by more than
   ``ACQ_TOL_PLAIN`` (2 %) of the band width (``ACQ_TOL``, 5 %, with ``cancel=True``): that
   is a neighbour's leakage through the channel skirt (an absent mode next to a strong one),
   not a mode of this band.  With the neighbour cancellation on (``cancel=True``; with it
   off, steps 1-4 stay exactly as :mod:`flv_ros.core.batch` reproduces them) two more
   rules hold: a locked band keeps its lock up to ``KEEP_TOL`` (10 %) of the width
   outside, and acquires up to 5 % outside (a mode at the band edge next to a neighbour
   reads a few percent of the width outside), and the first ``settle_b`` products after a
   reset (the decimated samples holding 99.9 % of the channel's impulse-response energy)
   are left out of the sums (zero products, and the fill count starts after them): the
   filters start from rest, and their start-up transient is not a tone.  Adaptation of
   ``omega_hat`` is frozen while unlocked: before the first lock the band's nominal value
   is output; after a loss of lock the last locked estimate is held (when the vibration
   control suppresses a mode, its frequency must not jump back).
"""

from __future__ import annotations

import math

__all__ = ["ACQ_TOL", "ACQ_TOL_PLAIN", "FILL_PENALTY_DB", "KEEP_TOL", "LockMixin",
           "snr_db_of"]

FILL_PENALTY_DB = 20.0
"""Raise of the lock threshold per decade of missing lock-window fill, dB (the noise-only
band SNR of a window of k products falls by about as much per decade of k)."""

KEEP_TOL = 0.1
"""Edge tolerance of the coarse in-band test for a band that is already locked, relative to
the band width (``ACQ_TOL`` to acquire): a mode at the band edge next to a neighbour reads
a few percent of the width outside (docs/estimator.md)."""

ACQ_TOL = 0.05
"""Edge tolerance of the coarse in-band test to acquire lock, relative to the band width,
with the neighbour cancellation on: a mode at a band edge next to a neighbour reads a few
percent of the width outside, more than ``ACQ_TOL_PLAIN`` (docs/estimator.md)."""
ACQ_TOL_PLAIN = 0.02
"""The same tolerance with the neighbour cancellation off (``cancel=False``, the setting
core.batch reproduces)."""


SNR_FLOOR_DB = -30.0
"""Lowest band SNR reported (dB): no signal, or an empty window (also the start value)."""
SNR_CEIL_DB = 60.0
"""Highest band SNR reported (dB): the estimate of |R|/Pbar saturates near 1."""


def snr_db_of(r_abs: float, p: float, rho_n: float) -> float:
    """Band SNR (dB) from ``|R|``, ``Pbar`` and the noise's ``|rho_n|``: ``c = |R|/Pbar``,
    ``10 log10((c - rho_n)/(1 - c))``, clipped to [SNR_FLOOR_DB, SNR_CEIL_DB]."""
    if p <= 0.0:
        return SNR_FLOOR_DB
    c = r_abs / p
    if c >= 1.0:
        return SNR_CEIL_DB
    snr = (c - rho_n) / (1.0 - c)
    if snr <= 1e-3:
        return SNR_FLOOR_DB
    db = 10.0 * math.log10(snr)
    return SNR_CEIL_DB if db > SNR_CEIL_DB else db


class LockMixin:
    """Lock decision of :class:`~flv_ros.core.subband.estimator.SubbandEstimator` (step 4)."""

    def _lock_test(self, j: int, z: complex, snr_lock: float, filled: int,
                   fl: int) -> tuple[bool, bool]:
        """Lock of band ``j`` after the decimated sample ``z`` (lock-window SNR ``snr_lock``,
        ``filled`` products, ``fl`` samples left of a fast period); advances the coarse
        lag-1 estimate.  Returns ``(locked, acquired by the fast path)``."""
        was = self._lock[j]
        fast = self.fast
        band = self.bands[j]
        n_lock = self.n_lock[j]
        fast_acq = False
        if was:
            locked = snr_lock >= self.lock_off_db or (
                fl > 0 and self._fsnr[j] >= self.lock_off_db)
        else:
            locked = False
            # a part-filled window has fewer degrees of freedom: raise the bar
            if filled >= self.n_window:
                need = self.lock_on_db + self.fill_penalty_db * math.log10(n_lock / filled)
                locked = snr_lock >= need
            if not locked and fast and self._facq[j]:
                locked = fast_acq = True  # fast path: a jump over the noise floor (step 6)
        # coarse, unambiguous estimate from the lag-1 (one decimated sample) product
        zp1 = self._zprev[j]
        self._zprev[j] = z
        r1 = self._coarse_lambda * self._r1[j] + z * zp1.conjugate()
        self._r1[j] = r1
        om1 = self.centres[j] + math.atan2(r1.imag, r1.real) * self._fs_dec
        self._coarse[j] = om1
        tol = self._edge_tol[j]
        if was and self._keep_tol is not None:
            tol = self._keep_tol * (band.hi - band.lo)  # hysteresis: a mode at the band edge
        if locked and fl == 0 and not fast_acq and not (band.lo - tol <= om1 <= band.hi + tol):
            # the band's dominant tone lies outside the band: a neighbour's leakage (or a
            # mode that left its band), not a lock
            locked = False
        return locked, fast_acq
