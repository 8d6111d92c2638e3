"""Synthetic test signals for the bending-frequency estimators.

A test signal is the INS rate of one plane made of up to three bending modes plus white
noise (and optionally a slow rigid-body component)::

    q[n] = r(t_n) + sum_j A_j(t_n) cos(phi_j(t_n)) + w[n],     w[n] ~ N(0, sigma^2)
    phi_j(t) = phi_j0 + integral_0^t omega_j(s) ds

The per-mode SNR follows DESIGN §7: ``SNR_j = (A_j^2 / 2) / sigma^2`` with sigma^2 the
variance of the white noise at the sample rate.  When all modes share one SNR the noise
is set from the first mode's amplitude (the amplitudes are equal by default).

Buffet-driven narrowband family (:func:`buffet_signal`).  Each mode is a lightly damped
resonance driven by white noise, its pole pair at s = -zeta_j omega_j(t) +- j omega_j(t)
sqrt(1 - zeta_j^2) moving along a flight profile, realised exactly at the sample rate as
the real part of a complex one-pole recursion (the pole of the mode, z = e^{s dt})::

    c_j[n] = z_j[n] c_j[n-1] + e_j[n],   z_j = e^{s_j(t_n) dt},  E|e_j|^2 = 1 - |z_j|^2
    q[n]   = sum_j A_j(t_n) Re c_j[n] + w[n]

started in its stationary law, E|c_j|^2 = 1 and E (Re c_j)^2 = 1/2, so the mode's power
is A_j^2 / 2, the same as a tone of amplitude A_j (the SNR of DESIGN §7 applies
unchanged).  A_j(t) is a piecewise-linear
envelope (fades in and out, 0 while the mode is absent).  The truth is omega_j(t), the
undamped frequency of the pole; |s_j| = omega_j.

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


DEFAULT_FADES: tuple[tuple[tuple[float, float], ...], ...] = (
    ((0.0, 1.0), (1.0, 1.0)),
    ((0.0, 1.0), (0.35, 1.0), (0.4, 0.0), (0.6, 0.0), (0.65, 1.0), (1.0, 1.0)),
    ((0.0, 0.0), (0.15, 0.0), (0.2, 1.0), (0.75, 1.0), (0.8, 0.3), (1.0, 0.3)),
)
"""Envelope keyframes per mode, (fraction of the duration, level): mode 1 always on,
mode 2 absent over 40-60 %, mode 3 fades in at 15-20 % and down to 0.3 at 75-80 %."""


def buffet_signal(
    *,
    fs: float = 500.0,
    duration: float = 20.0,
    profile_times: Sequence[float] | None = None,
    profile_omega: Sequence[Sequence[float]] | None = None,
    zeta: float | Sequence[float] | None = None,
    amplitude: float | Sequence[float] = 0.01,
    snr_db: float | None = 10.0,
    fades: Sequence[Sequence[tuple[float, float]]] = DEFAULT_FADES,
    seed: int = 0,
) -> TestSignal:
    """Buffet-driven, lightly damped three-mode resonances (module docstring).

    Parameters
    ----------
    fs, duration : float
        Sample rate (Hz) and length (s).
    profile_times, profile_omega : array (m,), array (m, n_modes) or None
        Modal frequencies (rad/s) over a flight profile, mapped linearly onto the signal
        (first row at t = 0, last at t = duration); ``None``: :data:`DEFAULT_OMEGA`
        drifting up by 10 % over the signal.
    zeta : float, sequence or None
        Modal damping; ``None``: drawn per mode from U(0.005, 0.02) with ``seed``.
    amplitude : float or sequence
        Equivalent tone amplitude A_j of each mode while fully on (power A_j^2 / 2), rad/s.
    snr_db : float or None
        Per-mode SNR (A^2/2)/sigma^2 of the first mode at full level, dB; None: no noise.
    fades : sequence of keyframe lists
        Per mode, (fraction of ``duration``, level) pairs of the piecewise-linear envelope.
    seed : int
        Seed of every random draw (drive, noise, damping).
    """
    if fs <= 0 or duration <= 0:
        raise ValueError("fs and duration must be positive")
    rng = np.random.default_rng(seed)
    n = int(round(duration * fs))
    t = np.arange(n) / fs
    if profile_omega is None:
        w0 = np.asarray(DEFAULT_OMEGA, dtype=float)
        omega_t = w0[None, :] * (1.0 + 0.10 * t[:, None] / duration)
    else:
        tab = np.asarray(profile_omega, dtype=float)
        pt = np.asarray(profile_times, dtype=float)
        tau = pt[0] + (pt[-1] - pt[0]) * t / duration
        omega_t = np.column_stack([np.interp(tau, pt, tab[:, j]) for j in range(tab.shape[1])])
    n_modes = omega_t.shape[1]
    zetas = (rng.uniform(0.005, 0.02, n_modes) if zeta is None
             else np.broadcast_to(np.asarray(zeta, dtype=float), (n_modes,)))
    amp = np.broadcast_to(np.asarray(amplitude, dtype=float), (n_modes,))
    env = np.column_stack([
        np.interp(t / duration, [k[0] for k in fades[j]], [k[1] for k in fades[j]])
        for j in range(n_modes)])
    dt = 1.0 / fs
    s_pole = omega_t * (-zetas[None, :] + 1j * np.sqrt(1.0 - zetas[None, :] ** 2))
    z = np.exp(s_pole * dt)
    drive = (rng.standard_normal((n, n_modes)) + 1j * rng.standard_normal((n, n_modes)))
    drive *= np.sqrt((1.0 - np.abs(z) ** 2) / 2.0)  # unit stationary E|c|^2
    c = np.empty((n, n_modes), dtype=complex)
    state = drive[0] / np.sqrt(1.0 - np.abs(z[0]) ** 2)  # start in the stationary law
    zl, dl = z.tolist(), drive.tolist()
    st = state.tolist()
    for k in range(n):
        zk, dk = zl[k], dl[k]
        st = [zk[j] * st[j] + dk[j] for j in range(n_modes)]
        c[k] = st
    amp_t = env * amp[None, :]
    q = np.sum(amp_t * c.real, axis=1)
    sigma = 0.0
    if snr_db is not None:
        sigma = noise_sigma(float(amp[0]), snr_db)
        q = q + rng.normal(0.0, sigma, n)
    return TestSignal(t=t, q=q, omega=omega_t, amplitude=amp_t, sigma=sigma, fs=float(fs))
