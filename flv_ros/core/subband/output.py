"""Output type of the sub-band estimator: one record per processed sample."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["EstimatorOutput"]


@dataclass(frozen=True)
class EstimatorOutput:
    """Estimator output after one sample (arrays are read-only).

    Attributes
    ----------
    omega_hat : ndarray (n_modes,)
        Frequency estimates, rad/s, each inside its band.
    amplitude : ndarray (n_modes,)
        Amplitude of each mode in ``q``, rad/s.
    lock : ndarray of bool (n_modes,)
        Whether the band is locked on a mode.
    snr_db : ndarray (n_modes,)
        Band SNR (short window), dB.
    rejected : int
        Number of non-finite samples rejected so far.
    omega_subband : ndarray (n_modes,) or None
        Set by the estimation stage (:mod:`flv_ros.core.estimation`), whose output is the
        tracked estimate: ``omega_hat`` is then the tracked frequency omega_track
        (:mod:`flv_ros.core.subband.tracker`) and ``omega_subband`` the sub-band
        estimator's own omega_hat.  None: ``omega_hat`` is the sub-band's.
    acquired : ndarray of bool (n_modes,) or None
        Set with ``omega_subband``: whether the tracker has acquired each mode.
    """

    omega_hat: np.ndarray
    amplitude: np.ndarray
    lock: np.ndarray
    snr_db: np.ndarray
    rejected: int
    omega_subband: np.ndarray | None = None
    acquired: np.ndarray | None = None
