r"""Construction-time tables of the sub-band estimator: bands checked, channels designed.

From the bands, the sample rate and the :class:`~flv_ros.core.subband.config.
EstimatorConfig`, once per estimator (the equations are those of the step modules):

* the DFT grid (step 2): ``n_dft = round(2 pi fs / grid)``, channel centre ``c_b`` the bin
  nearest the band centre, half-width ``W_b = max(hi - c_b, c_b - lo)``;
* the high-pass corner (step 1, default ``0.5 min(lo)``), the channel low-passes
  (Butterworth, cut-off ``W_b (1 + passband_margin)``) and the decimation ``D`` (default:
  ten samples per period of the widest cut-off);
* per channel the noise autocorrelation at decimated lags, the optional annihilator and
  its noise gain, the predictor lag ``L`` and ``|rho_n|`` (step 3), the start-up count, the
  band-gain table of the amplitude (step 5) and the SNR correction ``kappa`` (step 2b).

:func:`check_bands` is the input validation of the bands and the rate.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from flv_ros.core.errors import InputError
from flv_ros.core.subband.bands import Band
from flv_ros.core.subband.bank import (
    band_gain,
    channel_prototype,
    highpass_sos,
    impulse_response,
    settle_count,
    twiddle_table,
)
from flv_ros.core.subband.config import EstimatorConfig
from flv_ros.core.subband.lock import ACQ_TOL, ACQ_TOL_PLAIN
from flv_ros.core.subband.predictor import (
    annihilated_autocorrelation,
    annihilator,
    best_lag,
    noise_autocorrelation,
)

__all__ = ["ChannelDesign", "check_bands", "design_channels"]

Biquad = tuple[float, float, float, float, float]


def check_bands(bands: Sequence[Band], fs: float) -> tuple[tuple[Band, ...], float]:
    """Validated (bands, fs): a non-empty increasing sequence of non-overlapping Band below
    0.8 Nyquist, and a positive finite rate (Hz).  Raises InputError."""
    bands = tuple(bands)
    if not bands or not all(isinstance(b, Band) for b in bands):
        raise InputError("need a non-empty sequence of Band", source="bands")
    if not (isinstance(fs, (int, float)) and math.isfinite(fs) and fs > 0):
        raise InputError(f"fs must be a positive number, got {fs!r}", source="fs")
    fs = float(fs)
    nyq = math.pi * fs
    for j, b in enumerate(bands):
        if b.hi >= 0.8 * nyq:
            raise InputError(
                f"band {j + 1} upper limit {b.hi:g} rad/s is too close to Nyquist "
                f"({nyq:g} rad/s)",
                source="bands",
            )
        if j and b.lo < bands[j - 1].hi:
            raise InputError(
                f"bands {j} and {j + 1} overlap or are not in increasing order",
                source="bands",
            )
    return bands, fs


@dataclass(frozen=True)
class ChannelDesign:
    """The tables :func:`design_channels` computes (module docstring)."""

    n_dft: int
    twiddle: list
    bins: tuple[int, ...]
    centres: tuple[float, ...]
    highpass: float  # rad/s
    sos_hp: np.ndarray
    hp: Biquad | None  # the high-pass as used per sample (None: off)
    half_width: tuple[float, ...]
    decimation: int
    sos: list[list[Biquad]]
    n_window: int
    n_lock: tuple[int, ...]
    lags: tuple[int, ...]
    rho_n: tuple[float, ...]
    r_dec: list[np.ndarray]
    r_w: list[np.ndarray]
    settles: tuple[int, ...]
    gain: list
    kappa_db: list[list[float]]
    annihilator: tuple[tuple[float, ...], ...]
    edge_tol: tuple[float, ...]  # rad/s, acquisition edge tolerance of the coarse test
    fs_dec: float  # decimated rate, Hz
    coarse_lambda: float  # forgetting factor of the coarse lag-1 product


def design_channels(bands: tuple[Band, ...], fs: float, cfg: EstimatorConfig) -> ChannelDesign:
    """The construction-time tables of one estimator (module docstring)."""
    nyq = math.pi * fs
    # --- DFT grid and twiddle table (step 2)
    n_dft = max(8, int(round(2.0 * math.pi * fs / cfg.grid)))
    twiddle = twiddle_table(n_dft)
    bin_w = 2.0 * math.pi * fs / n_dft
    bins = tuple(int(round(0.5 * (b.lo + b.hi) / bin_w)) for b in bands)
    centres = tuple(k * bin_w for k in bins)
    # --- high-pass (step 1)
    hp = 0.5 * min(b.lo for b in bands) if cfg.highpass is None else float(cfg.highpass)
    if hp < 0 or hp >= min(b.lo for b in bands):
        raise InputError("highpass corner must be in [0, min(lo))", source="highpass")
    sos_hp, hp_coef = highpass_sos(hp, nyq)
    # --- channel prototypes
    half_width = tuple(max(b.hi - c, c - b.lo) for b, c in zip(bands, centres, strict=True))
    cut = [w * (1.0 + cfg.passband_margin) for w in half_width]
    decimation = cfg.decimation
    if decimation is None:
        decimation = max(1, int(2.0 * math.pi * fs // (10.0 * max(cut))))
    d = int(decimation)
    sos_all: list[list[Biquad]] = []
    lags, rho_n, gain_tables, r_decs, settles = [], [], [], [], []
    r_ws, ann, kappa_tabs = [], [], []
    n_window = max(2, int(round(cfg.window * fs / d)))
    n_lock = tuple(max(n_window, int(round(cfg.lock_tw / w * fs / d))) for w in half_width)
    for j, b in enumerate(bands):
        sos = channel_prototype(cfg.filter_order, cut[j], nyq)
        sos_all.append([
            (float(s[0]), float(s[1]), float(s[2]), float(s[4]), float(s[5])) for s in sos
        ])
        # noise autocorrelation of the channel from its impulse response
        h = impulse_response(sos, fs, cut[j])
        energy = float(np.dot(h, h))
        max_lag = max(1, int(cfg.max_phase / (half_width[j] * d / fs)))
        kmax = min((h.size - 1) // d, 400)
        r_dec = noise_autocorrelation(h, energy, d, kmax)
        r_decs.append(r_dec)
        # transient annihilator: FIR zeros on the slowest decimated pole pair(s)
        a_w = annihilator(sos, d, cfg.annihilate)
        ann.append(tuple(float(v) for v in a_w[1:]))
        # autocorrelation of the annihilated channel noise at decimated lags
        r_w, noise_gain = annihilated_autocorrelation(r_dec, a_w, kmax)
        r_ws.append(r_w)
        lag, rho = best_lag(r_w, max_lag)
        lags.append(lag)
        rho_n.append(rho)
        settles.append(settle_count(h, energy, d))
        # gain of high-pass x channel low-pass across the band, for the amplitude
        step_g, g, g_ann = band_gain(sos, sos_hp, b, centres[j], fs, d, a_w)
        # band SNR of the plain channel = band SNR of the annihilated one * kappa
        kappa_tabs.append([float(v) for v in 10.0 * np.log10(noise_gain / g_ann**2)])
        gain_tables.append((float(b.lo), step_g, [float(v) for v in g]))
    return ChannelDesign(
        n_dft=n_dft, twiddle=twiddle, bins=bins, centres=centres, highpass=hp, sos_hp=sos_hp,
        hp=hp_coef, half_width=half_width, decimation=d, sos=sos_all, n_window=n_window,
        n_lock=n_lock, lags=tuple(lags), rho_n=tuple(rho_n), r_dec=r_decs, r_w=r_ws,
        settles=tuple(settles), gain=gain_tables, kappa_db=kappa_tabs, annihilator=tuple(ann),
        # acquisition edge tolerance of the coarse in-band test (step 4, subband.lock)
        edge_tol=tuple((ACQ_TOL if cfg.cancel else ACQ_TOL_PLAIN) * (b.hi - b.lo)
                       for b in bands),
        fs_dec=fs / d, coarse_lambda=math.exp(-d / (fs * cfg.window)),
    )
