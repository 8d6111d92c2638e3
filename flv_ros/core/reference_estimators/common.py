"""What the comparison estimators share: input checks, the high-pass, the output record.

Every comparison estimator (:mod:`~flv_ros.core.reference_estimators`) takes the bands of
:class:`flv_ros.core.estimator.SubbandEstimator`, removes the rigid body with the same
2nd-order Butterworth high-pass (default corner ``0.5 min(lo)``), streams sample by
sample in deterministic Python floats, rejects non-finite samples (counted, no state
change, the last output repeated), and holds its outputs in read-only arrays.

:class:`StreamingOutput` keeps the per-band output state (``omega`` nominal until a lock,
``amp``, ``lock``, ``snr``, the rejection count); :class:`HannWindowEstimator` adds the
ring buffer of the high-passed rate and the Hann window that the DFT-based estimators
analyse every ``hop``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from scipy import signal

from flv_ros.core.errors import InputError
from flv_ros.core.estimator import Band, EstimatorOutput
from flv_ros.core.subband.bank import cascade

__all__ = ["Biquads", "HannWindowEstimator", "StreamingOutput", "check_bands", "freeze",
           "highpass_sos"]


def highpass_sos(bands: Sequence[Band], fs: float, highpass: float | None) -> np.ndarray | None:
    """The rigid-body high-pass (corner ``highpass`` rad/s, default ``0.5 min(lo)``)."""
    hp = 0.5 * min(b.lo for b in bands) if highpass is None else float(highpass)
    if hp <= 0:
        return None
    return signal.butter(2, hp / (math.pi * fs), btype="highpass", output="sos")


def check_bands(bands: Sequence[Band], fs: float) -> tuple[Band, ...]:
    """The bands as a tuple; InputError for an empty or foreign sequence or fs <= 0."""
    bands = tuple(bands)
    if not bands or not all(isinstance(b, Band) for b in bands):
        raise InputError("need a non-empty sequence of Band", source="bands")
    if not fs > 0:
        raise InputError("fs must be positive", source="fs")
    return bands


class Biquads:
    """Streaming real SOS filter (DF-II transposed), deterministic Python floats."""

    def __init__(self, sos: np.ndarray | None):
        self.sec = [] if sos is None else [
            (float(s[0]), float(s[1]), float(s[2]), float(s[4]), float(s[5])) for s in sos
        ]
        self.reset()

    def reset(self) -> None:
        self.st = [0.0] * (2 * len(self.sec))

    def __call__(self, x: float) -> float:
        return cascade(self.sec, self.st, x)  # the same DF-II loop, on real data


def freeze(omega, amp, lock, snr, rejected) -> EstimatorOutput:
    """An :class:`EstimatorOutput` of read-only copies of the per-band lists."""
    arrays = (np.array(omega, dtype=float), np.array(amp, dtype=float),
              np.array(lock, dtype=bool), np.array(snr, dtype=float))
    for a in arrays:
        a.flags.writeable = False
    return EstimatorOutput(*arrays, rejected=rejected)


class StreamingOutput:
    """Per-band output state of a comparison estimator (``self.bands`` set by the owner)."""

    bands: tuple[Band, ...]

    def _reset_output(self) -> None:
        p = len(self.bands)
        self._omega = [b.nominal for b in self.bands]
        self._amp = [0.0] * p
        self._lock = [False] * p
        self._snr = [0.0] * p
        self._rejected = 0
        self._out = freeze(self._omega, self._amp, self._lock, self._snr, 0)

    def _publish(self) -> EstimatorOutput:
        """The current state as the output (also returned by later samples)."""
        self._out = freeze(self._omega, self._amp, self._lock, self._snr, self._rejected)
        return self._out

    def _reject(self) -> EstimatorOutput:
        """A non-finite sample: counted, nothing else changes."""
        self._rejected += 1
        return self._publish()

    def _reset_stream(self) -> None:
        """The input filter, the sample counters (``_n`` input, ``_m`` decimated) and the
        output back to rest."""
        self._filt.reset()
        self._n = 0
        self._m = 0
        self._reset_output()

    def _decimated(self, q: float) -> float | None:
        """The band-filtered ``q`` (``self._filt``) when it completes a step of
        ``self.decimation`` samples (counted in ``self._n``), else None; a non-finite
        sample is rejected (counted) and gives None."""
        x = float(q)
        if not math.isfinite(x):
            self._reject()
            return None
        y = self._filt(x)
        self._n += 1
        return None if self._n % self.decimation else y


class HannWindowEstimator(StreamingOutput):
    """A Hann-windowed ring buffer of the high-passed rate, analysed every ``hop``.

    Subclasses call :meth:`_init_window` and implement ``_analyse`` on the buffer
    ``np.roll(self._buf, -self._pos)`` (oldest sample first) times ``self._hann``.
    """

    def _init_window(self, bands: Sequence[Band], fs: float, window: float, hop: float,
                     highpass: float | None) -> None:
        self.bands = check_bands(bands, fs)
        self.fs = float(fs)
        self.n_win = int(round(window * fs))
        self.n_hop = max(1, int(round(hop * fs)))
        self._filt = Biquads(highpass_sos(self.bands, fs, highpass))
        self._hann = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(self.n_win) / self.n_win)
        self.bin_w = 2.0 * math.pi * fs / self.n_win

    def reset(self) -> None:
        self._filt.reset()
        self._buf = np.zeros(self.n_win)
        self._pos = 0
        self._count = 0
        self._reset_output()

    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample (non-finite samples are rejected)."""
        x = float(q)
        if not math.isfinite(x):
            return self._reject()
        self._buf[self._pos] = self._filt(x)
        self._pos = (self._pos + 1) % self.n_win
        self._count += 1
        if self._count >= self.n_win and self._count % self.n_hop == 0:
            self._analyse()
            self._publish()
        return self._out
