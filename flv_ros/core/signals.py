"""Synthetic test signals for the bending-frequency estimators.

A test signal is the INS rate of one plane made of up to three bending modes plus white
noise (and optionally a slow rigid-body component)::

    q[n] = r(t_n) + sum_j A_j(t_n) cos(phi_j(t_n)) + w[n],     w[n] ~ N(0, sigma^2)
    phi_j(t) = phi_j0 + integral_0^t omega_j(s) ds

The per-mode SNR follows DESIGN §7: ``SNR_j = (A_j^2 / 2) / sigma^2`` with sigma^2 the
variance of the white noise at the sample rate.  When all modes share one SNR the noise
is set from the first mode's amplitude (the amplitudes are equal by default).

All randomness comes from one seeded :class:`numpy.random.Generator`, so a signal is a
pure function of its arguments.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

DEFAULT_OMEGA = (18.0, 46.0, 94.0)
"""Modal frequencies (rad/s) of the default three-mode test vehicle."""

DEFAULT_BANDS = ((12.0, 30.0), (35.0, 60.0), (75.0, 120.0))
"""Band limits (rad/s) matching :data:`DEFAULT_OMEGA`."""


@dataclass(frozen=True)
class TestSignal:
    """A synthetic INS-rate record with its truth.

    Attributes
    ----------
    t : ndarray (n,)
        Sample times, s.
    q : ndarray (n,)
        Measured rate, rad/s.
    omega : ndarray (n, n_modes)
        True modal frequency at each sample, rad/s.
    amplitude : ndarray (n, n_modes)
        True modal amplitude in ``q`` at each sample (0 where the mode is absent), rad/s.
    sigma : float
        Standard deviation of the white noise, rad/s.
    fs : float
        Sample rate, Hz.
    """

    __test__ = False  # not a pytest test class

    t: np.ndarray
    q: np.ndarray
    omega: np.ndarray
    amplitude: np.ndarray
    sigma: float
    fs: float


def noise_sigma(amplitude: float, snr_db: float) -> float:
    """White-noise standard deviation giving ``snr_db`` for a mode of ``amplitude``.

    ``SNR = (A^2/2)/sigma^2``, so ``sigma = A / sqrt(2 * 10**(snr_db/10))``.
    """
    return float(amplitude) / np.sqrt(2.0 * 10.0 ** (snr_db / 10.0))


def modal_signal(
    *,
    fs: float = 500.0,
    duration: float = 10.0,
    omega: Sequence[float] = DEFAULT_OMEGA,
    amplitude: float | Sequence[float] = 0.01,
    snr_db: float | None = 20.0,
    seed: int = 0,
    onset: float | Sequence[float] = 0.0,
    step_time: float | None = None,
    step_fraction: float = 0.10,
    drift_start: float | None = None,
    drift_duration: float = 10.0,
    drift_fraction: float = 0.20,
    absent: Sequence[int] = (),
    phase: Sequence[float] | None = None,
    rigid_amplitude: float = 0.0,
    rigid_omega: float = 1.0,
) -> TestSignal:
    """Generate a multi-mode test signal.

    Parameters
    ----------
    fs : float
        Sample rate, Hz.
    duration : float
        Length, s.
    omega : sequence of float
        Initial modal frequencies, rad/s.
    amplitude : float or sequence of float
        Modal amplitudes in the rate, rad/s.
    snr_db : float or None
        Per-mode SNR ``(A^2/2)/sigma^2`` in dB, referred to the first present mode's
        amplitude; ``None`` gives a noise-free signal.
    seed : int
        Seed of the noise generator (and of random phases when ``phase`` is None).
    onset : float or sequence of float
        Time at which each mode appears (amplitude 0 before), s.
    step_time : float or None
        If set, all frequencies jump by ``step_fraction`` at this time.
    step_fraction : float
        Relative size of the frequency step.
    drift_start : float or None
        If set, all frequencies ramp linearly by ``drift_fraction`` over ``drift_duration``
        starting here, then stay.
    drift_duration, drift_fraction : float
        Ramp length (s) and relative size.
    absent : sequence of int
        Indices of modes left out (amplitude 0 all the time).
    phase : sequence of float or None
        Initial phases, rad; random (from ``seed``) when None.
    rigid_amplitude, rigid_omega : float
        A slow sinusoidal rigid-body rate component, rad/s and rad/s.

    Returns
    -------
    TestSignal
    """
    if fs <= 0 or duration <= 0:
        raise ValueError("fs and duration must be positive")
    rng = np.random.default_rng(seed)
    omega0 = np.asarray(omega, dtype=float)
    n_modes = omega0.size
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_modes,)).copy()
    onsets = np.broadcast_to(np.asarray(onset, dtype=float), (n_modes,))
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    factor = np.ones(n)
    if step_time is not None:
        factor = factor * np.where(t >= step_time, 1.0 + step_fraction, 1.0)
    if drift_start is not None:
        ramp = np.clip((t - drift_start) / drift_duration, 0.0, 1.0)
        factor = factor * (1.0 + drift_fraction * ramp)
    omega_t = factor[:, None] * omega0[None, :]
    if phase is None:
        phase0 = rng.uniform(0.0, 2.0 * np.pi, n_modes)
    else:
        phase0 = np.asarray(phase, dtype=float)
    # phase = integral of omega (trapezoid, exact for piecewise-linear omega)
    dphi = np.zeros_like(omega_t)
    dphi[1:] = 0.5 * (omega_t[1:] + omega_t[:-1]) / fs
    phi = phase0[None, :] + np.cumsum(dphi, axis=0)
    amp_t = np.where(t[:, None] >= onsets[None, :], amp[None, :], 0.0)
    for j in absent:
        amp_t[:, j] = 0.0
    q = np.sum(amp_t * np.cos(phi), axis=1)
    if rigid_amplitude:
        q = q + rigid_amplitude * np.sin(rigid_omega * t)
    sigma = 0.0
    if snr_db is not None:
        present = [j for j in range(n_modes) if j not in set(absent)]
        ref = amp[present[0]] if present else amp[0]
        sigma = noise_sigma(ref, snr_db)
        q = q + rng.normal(0.0, sigma, n)
    return TestSignal(t=t, q=q, omega=omega_t, amplitude=amp_t, sigma=sigma, fs=float(fs))
