r"""Sub-band DFT adaptive estimator of the bending frequencies (DESIGN §3).

Input: the INS rate ``q[n]`` of one plane at the graph rate ``fs`` (optionally the
actuator command ``delta[n]``, see "Rigid-body removal" and step 7).  Output per mode ``j``: the
frequency estimate ``omega_hat_j`` (rad/s), the mode's amplitude in ``q`` (rad/s), a lock
flag and the band SNR (dB).  The per-sample :meth:`SubbandEstimator.update` is the
reference implementation; it is deterministic (no clock, no randomness) and uses plain
Python float/complex arithmetic, so the offline simulator and the ROS node get
bit-identical results from the same sample sequence.

Algorithm
---------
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
   amplitude (step 5).  Measured: band SNR at 20 dB from 37/23/21 dB to 41/39/37 dB; a
   mode anywhere in its band keeps its neighbours locked (property test, full bands).
   An optional transient annihilator (``annihilate=1``: FIR zeros on the slowest
   decimated pole pair of ``h_b`` ahead of the predictor) is off by default: it removes
   the channel's onset transient but its SNR loss and image/leakage gain delay the lock.

3. **Per-band adaptive estimator: one-pole complex linear predictor at lag ``L_b``.**
   In band ``b`` the dominant mode is ``z_b[m] ~ (A/2)|H| e^{j(Delta m D/fs + phi)}``
   with ``Delta = omega - omega_c,b``.  The one-pole predictor
   ``z_b[m] = a_b z_b[m - L_b]``, fitted by least squares over a sliding window of
   ``M`` decimated samples (the RLS solution with a rectangular window), is::

       a_b = R_b / P_b,  R_b[m] = sum_{i=m-M+1}^{m} z_b[i] conj(z_b[i - L_b])
                         P_b[m] = sum_i |z_b[i - L_b]|^2

   and the frequency follows from the pole angle::

       omega_hat_b = clip(omega_c,b + arg(R_b) / tau_b, lo_b, hi_b),  tau_b = L_b D / fs

   The lag ``L_b`` is chosen at construction, subject to ``W_b tau_b <= 2.2 rad`` (no
   phase wrap inside the band), as the one where the normalised autocorrelation of the
   channel's noise, ``rho_n(k) = sum h_b[i] h_b[i+k] / sum h_b[i]^2``, is smallest:
   white noise then adds (almost) nothing to ``R_b`` and the estimate is unbiased
   (an ordinary lag-1 predictor is biased toward the band centre by ~``rho_n/SNR``).
   The sums are kept in ring buffers (add newest, subtract oldest) and re-summed from
   the buffer each time it wraps, so round-off is bounded.

3b. **Variable (two-timescale) window: long-lag levels with a change detector.**  The
   short window above (``M`` = 0.5 s, lag ``tau`` ~ 0.1-0.24 s) is fast but far from the
   Cramer-Rao bound of a long stationary record.  Per band, levels ``l`` = 1, 2 with lags
   ``K_l`` (``long_lags`` = 0.5, 1.5 s) keep *growing* sums over the products since the
   last change, ``m_l`` = 1 .. ``M_l`` (``long_windows`` = 1.5, 4 s), then sliding::

       R_l = sum_{i = n - m_l + 1}^{n} z[i] conj(z[i - K_l]),   (both samples after the change)
       omega_l = omega_c + (arg R_l + 2 pi k_l) / tau_l,         tau_l = K_l D / fs

   ``k_l`` (phase unwrapping) is the integer that puts ``omega_l`` nearest the best lower
   level's estimate; a level is only used when that reference's standard deviation times
   ``tau_l`` is <= 0.25 rad (no wrong wrap).  With the channel noise's normalised
   autocorrelation ``r(k)`` at decimated lags and band SNR ``s``, the phase error of
   ``R_l`` is ``(1/m) sum_i (dphi_i - dphi_{i-K})`` (+ a noise x noise term), so::

       var(omega_l) = [lin(m, K)/s + nn(m, K)/s^2] / tau_l^2
       lin(m, K) = (1/(2 m^2)) sum_k r(k) [2 T_m(k) - T_m(k - K) - T_m(k + K)]
       nn(m, K)  = (1/(2 m^2)) sum_k T_m(k) r(k)^2,         T_m(k) = max(0, m - |k|)

   (for white decimated noise: ``lin = 1/m`` for ``m <= K``, ``K/m^2`` beyond; with
   ``K`` ~ 1.5 s and ``m`` ~ 4 s this is within ~10 % of the CRB ``12/(s S^3)`` of a span
   ``S = m + K``, against ~``1/(m tau^2)`` for the short window).  The tables are computed
   at construction; the output is the minimum-variance level (short window included).
   ``s`` = max(lock-window SNR, short-window SNR - 6 dB): the lock-window coherence drops
   under a frequency drift, which would inflate the predicted variance and blind the
   detector below.

   Change detector: once the short window holds only post-change data
   (``n_since > L + M``), a change (step, onset, or a drift the long window can no longer
   follow) is declared when::

       (omega_short - omega_level)^2 > change_sigma^2 (var_short + var_level) + (2e-3 omega_c)^2

   (``change_sigma`` = 4.5: with the neighbours cancelled the band SNR is higher and the
   variance model tighter, 4 gave false changes at 6-10 dB); all long levels then
   restart and the output falls back to the short window, which re-settles a step in
   < 1 s.  Under a linear drift ``wdot`` the long level lags the short one by
   ``wdot (delay_l - delay_short)``; the detector restarts it
   as soon as that exceeds the bound, so drift tracking stays at the short window's
   accuracy while a stationary mode gets the 4 s estimate.  Lock acquisition is a change
   too.  A rejected sample at a decimation instant leaves a gap in the decimated sequence:
   the levels restart and the output is held for the channel settling time plus the short
   window (the held long estimate is better than any from the corrupted channel output).

4. **Lock detector (band SNR).**  With ``Pbar = 1/2 sum (|z[i]|^2 + |z[i-L]|^2)``
   (``|R| <= Pbar`` always), the lag coherence ``c = |R|/Pbar`` is 1 for a pure tone
   and ~``|rho_n|`` for noise; for a tone of power ``S`` in noise ``N``,
   ``c = S/(S+N)``, so::

       band_snr = (c - |rho_n|) / (1 - c)       [snr_db = 10 log10 band_snr]

   computed on the estimation window (``window`` = 0.5 s) and on a longer lock window
   of ``lock_tw / W_b`` s (equal time-bandwidth product in every band, ``lock_tw`` = 25,
   so the noise-only statistic has the same spread in every band).  Lock is acquired
   when the lock-window SNR is >= ``lock_on_db`` (9 dB: noise-only maxima 5.5/5.7/7.2 dB
   over 8 min; 8.7 dB seen once in a band next to a cancelled neighbour), raised by
   ``fill_penalty_db`` per decade while that window is still filling after a reset, and
   lost when it falls below ``lock_off_db`` (hysteresis).  A band whose dominant tone
   lies outside the band is not locked: the check uses the coarse, unambiguous
   lag-1 estimate ``omega_c + arg(R1) fs/D``, ``R1[m] = lambda R1[m-1] + z[m] conj(z[m-1])``
   (``lambda = exp(-D/(fs window))``; the lag-``L`` phase may wrap for out-of-band tones),
   beyond ``[lo, hi]`` by more than 2 % of the band width (5 % with ``cancel=True``): that
   is a neighbour's
   leakage through the channel skirt (an absent mode next to a strong one), not a mode
   of this band.  With the neighbour cancellation on (``cancel=True``; with it off,
   steps 1-4 stay exactly as :mod:`flv_ros.core.batch` reproduces them) two more rules
   hold: a locked band keeps its lock up to 10 % of the width outside, and acquires up to
   5 % outside (a mode at the band edge next to a neighbour reads up to 3.7 % outside:
   75 rad/s next to 60 reads 73.3-74.1), and the first ``settle_b``
   products after a reset (the decimated samples holding 99.9 % of the channel's
   impulse-response energy) are left out of the sums (zero products, and the fill count
   starts after them): the filters start from rest, and their start-up transient is not
   a tone (it held a mode at a band edge next to a neighbour unlocked until 2.6 s).
   Adaptation of
   ``omega_hat`` is frozen while unlocked: before the first lock the band's nominal
   value is output; after a loss of lock the last locked estimate is held
   (``on_lock_loss="hold"``, the default: when the vibration control suppresses a mode,
   its frequency must not jump back) or the nominal value (``"nominal"``).

5. **Amplitude.**  ``A_hat = 2 sqrt(|R_b|/M) / |H_hp(omega_hat) H_b(omega_hat -
   omega_c,b)|`` (the tone's complex amplitude is ``A/2`` after demodulation; the
   filter gain is tabulated at construction).

6. **Fast onset path.**  After a mode switches on, the main channel of its band rings
   (the order-4 Butterworth low-pass of step 2, excited by the mode's own onset and by
   its neighbours', plus the high-pass of step 1) for ~0.9 s in the narrowest band, and
   the short window then needs ``M + L`` decimated samples of clean data: mode 1 settled
   0.67-1.18 s after a 20 dB onset.  The fast path is a second, finite-memory channel
   per band, used from an acquisition that follows an onset until the main short window
   is clear.  (``fast=False`` or ``cancel=False``: off, the estimator is steps 1-5.)

   *Channel.*  Block sums of the *raw* rate over each decimation interval (no IIR
   high-pass: its own onset transient would last ~0.5 s), then two boxcars of ``K_b``
   blocks, ``K_b = round(fast_tw fs_d / W_b)`` (``fs_d = fs/D``), i.e. a triangular FIR of
   ``2 K_b - 1`` blocks whose onset transient ends after its span::

       B_b[m] = sum_{n=(m-1)D+1}^{mD} q[n] W_N^{k_b n}
       s_b[m] = (1/(K_b^2 D)) sum_{i=0}^{K_b-1} sum_{l=0}^{K_b-1} B_b[m-i-l]

   (ring sums, re-summed at each wrap).  Remodulated to the common frame and cleared of
   the rigid-body content by a double comb with its zero at 0 rad/s::

       v_b[m] = (1 - z^-C_b)^2 [s_b[m] W_N^{-k_b n_m}]
       C_b = min(round(pi fs_d / omega_c,b), round(fast_comb fs_d),
                 floor(2 pi fs_d / (1.2 hi_b)))

   (comb peak near the band centre, its next zero above the band; transient ``2 C_b``).

   *Separation.*  The FIR skirts are wide, so every channel holds every mode.  A tone of
   frequency ``w_c`` and complex amplitude ``p_c`` gives ``v_b = G_bc(w_c) p_c`` with::

       G_bc(w) = H_b(w - omega_c,b) (1 - exp(-j w C_b D/fs))^2
       H_b(d) = sum_i h_b[i] exp(-j d i/fs)

   (tabulated over band ``c``, 257 points; the images, <= -30 dB, are neglected).  With
   ``g_b`` the row ``b`` of ``G^-1`` at the current column frequencies ``w_c``, the
   separated band signal is ``a_b[m] = W_N^{k_b n_m} g_b . v[m]``.  Its lagged products
   are quadratic forms of the sliding cross-sums ``S_l[m] = sum_{i=m-M_f+1}^{m} v[i]
   v[i-l]^H`` (``n x n``, ``M_f`` = ``fast_window``), so the whole window is re-separated
   with the current columns at every step (a wrong early column leaves no history)::

       R_b  = e^{-j omega_c,b L_b D/fs} g_b S_{L_b}[m] g_b^H      (lag L_b)
       P_b  = g_b S_0[m] g_b^H,   P_b' = g_b S_0[m - L_b] g_b^H     (power now, one lag back)
       R1_b = e^{-j omega_c,b D/fs} g_b S_1[m] g_b^H               (lag 1, coarse)
       omega_f,b = omega_c,b + arg(R_b) / (L_b D/fs),   omega1_f,b = omega_c,b + arg(R1_b) fs_d

   ``L_b = min(max lag of step 3, 2 K_b - 1)`` (the FIR's noise is uncorrelated beyond its
   span); the band SNR ``s_f`` follows from ``c = |R_b| / ((P_b + P_b')/2)`` as in step 4.
   The window is *clean* ("ok") when ``1/2 <= P_b / P_b' <= 2`` (flat power over the lag)
   and ``omega1_f,b`` (within the edge tolerance of step 4) and ``omega_f,b`` lie in the
   band and agree, ``|omega_f,b - omega1_f,b| <= (hi_b - lo_b)/4`` (a mixture of leaking
   neighbours has inconsistent lag-1 and lag-L phase rates).  Column frequencies:
   ``w_c = omega_f,c`` when band ``c`` is ok with ``s_f >= fast_on_db``, else the locked
   estimate outside a fast period, else held (nominal at the start).

   *Noise-floor reference and fast lock.*  The floor ``F_b`` is the running mean (time
   constant ``fast_floor``) of ``|a_b|^2`` delayed by ``fast_delay``, updated only while
   the band is unlocked; a *rise* is ``P_b >= M_f 10^(fast_jump_db/10) F_b`` (after
   ``fast_floor/4`` of floor history).  Noise cannot rise 15 dB over its own mean, which
   the lag coherence of a short window alone cannot exclude (step 4: 22 dB in noise), so
   ``ok AND rise AND s_f >= fast_on_db`` acquires lock at once.

   *Fast period.*  An acquisition (either test) while a rise is on starts a fast period
   that lasts until ``n_hold`` (the gap hold of step 3b: ``L + M`` + channel settling)
   after the first instant of the rise.  While it lasts the output is ``omega_f,b`` when
   ok with the floor-referenced band SNR ``10 log10(P_b / (M_f F_b) - 1) >= fast_use_db``
   (30 dB: reached at ~20 dB per mode; the lag coherence ``s_f`` of so short a window
   saturates near 25 dB and cannot tell 20 from 10 dB; below it the fast estimate is the
   noisier one) and else the short window; lock is kept while the
   lock-window SNR or ``s_f`` is ``>= lock_off_db``, and it ends early once
   ``|omega_short - omega_f,b| <= fast_agree_tol omega_c,b`` for ``fast_agree`` s in a
   row (the main window is clear).  The long levels restart at its end.  Without a rise
   (modes present from the start, low SNR, a slow growth) there is no fast period and
   steps 1-5 act alone.  While every band is locked outside a fast period the fast path
   idles (not computed); on resuming, its filters restart and it is unusable for its
   fill time ``2 K_b - 1 + 2 C_b + L_b + M_f`` samples.
   Measured (20 dB, onset at 1 s, seeds 0-99): mode 1 settles in 0.52-0.74 s (median
   0.67), mode 2 within 0.65 s, mode 3 within 0.43 s (steps 1-5 alone: mode 1 0.74-1.73 s
   with the start-up rule of step 4, 0.67-1.24 s without); see docs/estimator.md.

7. **Input-output (actuator-referenced) estimate** (``reference="arx"`` or ``"iv"``;
   off by default, and then ``delta`` is ignored and steps 1-6 are unchanged bit for
   bit).  Why: in closed loop the oscillation in ``q`` is at the *closed-loop* pole, moved
   by the autopilot's feedback (default scenario, mode none: -1.6 / +2.0 / -1.1 % from the
   plant's omega_j), and steps 1-6 measure that pole.  The command ``u`` (``delta``) is run
   through the same high-pass, heterodyne channel, decimation and neighbour combination
   (step 2b, the same ratios) as ``q``; the channel is linear and the plant LTI over the
   window, so the channel outputs obey the plant's frequency-shifted dynamics.  Near the
   band the mode is one complex pole ``a = exp((-zeta omega + j(omega_d - omega_c)) T)``
   (``T = D/fs``) and the rest of the plant (servo, delay, rigid body, the other modes'
   skirts) a short FIR, so per band::

       z[m] = a z[m-1] + sum_{k=1}^{n_b} b_k u_b[m - d - k + 1] + e[m]
       phi[m] = [z[m-1], u_b[m-d], ..., u_b[m-d-n_b+1]]^T,   theta = [a, b_1..b_n_b]^T

   fitted by exponentially weighted least squares (RLS with forgetting
   ``lambda = exp(-T/reference_memory)``, solved exactly from the normal equations)::

       R[m] = lambda R[m-1] + conj(zeta[m]) phi[m]^T,   r[m] = lambda r[m-1] + conj(zeta[m]) z[m]
       theta = R^{-1} r,        omega_ref = clip(omega_c + arg(a) / T, lo, hi)

   with ``zeta = phi`` (``"arx"``, equation error) or ``zeta = [u_b[m-d], ...,
   u_b[m-d-n_b]]`` (``"iv"``, the delayed inputs as instruments); defaults ``n_b = 3``,
   ``d = 1``, memory 2 s.  The fit starts after the channel's start-up products, restarts
   on a gap, and is considered once it holds one memory time constant of data.  Its
   predicted standard deviation (LS covariance ``sigma_e^2 R^-1``, the equation error
   taken white)::

       sigma_e^2 = (S_zz - Re(r^H theta)) / (W - n_par),   S_zz = sum lambda^k |z|^2,
       W = sum lambda^k,     sigma_omega = sqrt(sigma_e^2 [R^-1]_00) / (|a| T)

   gates it: ``omega_ref`` is the output while the band is locked (lock detector of step
   4, unchanged) and ``sigma_omega <= reference_max_sigma * omega_c`` (1 %); otherwise
   the output-only estimate of steps 1-6 is output (the last used ``omega_ref`` is held
   after a loss of lock).  Measured, the prediction follows the actual error within a
   factor ~2-4 (0.48 / 0.31 / 0.23 % predicted, 0.52 / 0.19 / 0.21 % actual on the
   open-loop record below; 4-9 % predicted, 14-25 % actual in the closed loop).

   Identifiability (measured, docs/estimator.md): the fit separates ``a`` from the loop
   only through the part of ``u_b`` that is *not* a filtered copy of ``z``.  With the
   autopilot a static gain on the measured rate and angle and no in-band external input,
   that part is -19 / -35 / -36 dB of ``u_b``'s power in the three bands of the default
   closed-loop run (only the INS angle noise through ``k_theta``): the fit is then
   ill-conditioned, ``omega_ref`` is wrong by 14-25 %, the gate rejects it in every
   band and the output is the output-only one.  With an in-band excitation of the
   command (2 mrad RMS white dither) modes 2 and 3 pass the gate at 0.59 / 0.22 %
   (output-only IpDFT 1.8 / 1.2 %), mode 1 does not (predicted 2.5 %).  On open-loop
   input-output data (white input, 20 ms delay, 20 dB per mode) the error is 0.57 /
   0.17 / 0.17 % where steps 1-6 are at 3-7 % (a mode driven by a broadband input has
   broadband response in its band, which biases an output-only one-tone predictor).

Non-finite input samples are rejected: the sample clock advances (the sample is
missing, not absent in time, so the demodulator phase stays aligned) but no filter,
window or estimate state changes; the last output is returned with ``rejected``
incremented.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import signal

from flv_ros.core.errors import InputError

__all__ = ["Band", "EstimatorOutput", "SubbandEstimator", "bands_from_table"]

_FILL_PENALTY_DB = 20.0
"""Raise of the lock threshold per decade of missing lock-window fill, dB (the noise-only
band SNR of a window of k products falls ~25 dB per decade of k, measured)."""


_CHANGE_FLOOR = 2e-3
"""Relative floor of the change detector's bound: with the neighbours cancelled the band
SNR reaches ~40 dB, and residual (non-noise) short-window errors of ~0.1 % must not
count as a change."""

_EST_MARGIN_DB = 6.0
"""The short-window band SNR, less this margin, may raise the SNR used by the variance
model above the lock-window SNR (which a frequency drift lowers), dB."""


_KEEP_TOL = 0.1
"""Edge tolerance of the coarse in-band test for a band that is already locked, relative to
the band width (5 % to acquire): a mode at the band edge next to a neighbour reads up to
3.7 % of the width outside (measured 73.3-74.1 rad/s for a mode at 75 with one at 60)."""

_ACQ_TOL = 0.05
"""Edge tolerance of the coarse in-band test to acquire lock, relative to the band width,
with the neighbour cancellation on (``cancel=False``: 2 %, what core.batch reproduces):
a mode at 75 rad/s next to one at 60 reads 73.3-74.1 rad/s (3.7 % of the width below
the band; phases (2, 3, 0) never locked band 3 with 2 %)."""

_FAST_AGREE_COARSE = 0.25
"""Largest difference of the fast lag-L and lag-1 estimates, relative to the band width, for
a clean fast window (a mixture of leaking neighbours gives inconsistent phase rates)."""


@dataclass(frozen=True)
class Band:
    """Frequency band holding one bending mode.

    Parameters
    ----------
    lo, hi : float
        Band limits, rad/s, ``0 < lo < nominal < hi``.
    nominal : float
        Value output when the band has never locked, rad/s.
    """

    lo: float
    hi: float
    nominal: float

    def __post_init__(self) -> None:
        vals = (self.lo, self.hi, self.nominal)
        if not all(isinstance(v, (int, float, np.floating, np.integer)) for v in vals):
            raise InputError(f"band limits must be numbers, got {vals!r}", source="band")
        if not all(math.isfinite(float(v)) for v in vals):
            raise InputError(f"band limits must be finite, got {vals!r}", source="band")
        if not 0.0 < self.lo < self.nominal < self.hi:
            raise InputError(
                f"need 0 < lo < nominal < hi, got lo={self.lo:g}, nominal={self.nominal:g}, "
                f"hi={self.hi:g} rad/s",
                source="band",
            )
        object.__setattr__(self, "lo", float(self.lo))
        object.__setattr__(self, "hi", float(self.hi))
        object.__setattr__(self, "nominal", float(self.nominal))

    def contains(self, omega: float) -> bool:
        """Whether ``lo <= omega <= hi``."""
        return self.lo <= omega <= self.hi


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
    """

    omega_hat: np.ndarray
    amplitude: np.ndarray
    lock: np.ndarray
    snr_db: np.ndarray
    rejected: int


def bands_from_table(
    times: Sequence[float] | np.ndarray,
    omega_table: Sequence[Sequence[float]] | np.ndarray,
    *,
    margin: float = 0.15,
) -> tuple[Band, ...]:
    """Bands from modal frequencies tabulated over flight time.

    Band ``j`` is ``[min_t omega_j (1 - margin), max_t omega_j (1 + margin)]`` with
    ``nominal = omega_j`` at the first time point (lift-off, where the estimator starts).
    Where two neighbouring widened bands overlap, both are cut at the geometric mean of
    the adjacent *tabulated* range edges, ``sqrt(max_t omega_j * min_t omega_{j+1})``, so
    each keeps its whole tabulated range and shares the margin.

    Parameters
    ----------
    times : array (n_times,)
        Flight-time points, s (strictly increasing).
    omega_table : array (n_times, n_modes)
        Modal frequencies, rad/s, ordered by mode at every time.
    margin : float
        Relative dispersion margin, ``0 <= margin < 1``.

    Raises
    ------
    InputError
        Shapes disagree, values are not finite/positive, modes are not ordered, or two
        tabulated ranges overlap (no band split can separate them).
    """
    t = np.asarray(times, dtype=float)
    w = np.asarray(omega_table, dtype=float)
    if w.ndim != 2 or t.ndim != 1 or w.shape[0] != t.size or t.size < 1 or w.shape[1] < 1:
        raise InputError(
            f"need times (n,) and omega_table (n, n_modes), got {t.shape} and {w.shape}",
            source="omega_table",
        )
    if not (np.all(np.isfinite(w)) and np.all(np.isfinite(t))):
        raise InputError("non-finite value in the modal table", source="omega_table")
    if np.any(w <= 0.0):
        raise InputError("modal frequencies must be positive", source="omega_table")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise InputError("times must be strictly increasing", source="times")
    if not 0.0 <= margin < 1.0:
        raise InputError(f"margin must be in [0, 1), got {margin}", source="margin")
    wmin, wmax = w.min(axis=0), w.max(axis=0)
    lo = wmin * (1.0 - margin)
    hi = wmax * (1.0 + margin)
    if margin == 0.0:  # a band needs lo < nominal < hi
        lo, hi = wmin * (1.0 - 1e-6), wmax * (1.0 + 1e-6)
    for j in range(w.shape[1] - 1):
        if wmax[j] >= wmin[j + 1]:
            raise InputError(
                f"tabulated ranges of modes {j + 1} ({wmin[j]:g}..{wmax[j]:g} rad/s) and "
                f"{j + 2} ({wmin[j + 1]:g}..{wmax[j + 1]:g} rad/s) overlap",
                source="omega_table",
                key=f"mode {j + 1}",
            )
        if hi[j] > lo[j + 1]:
            cut = math.sqrt(wmax[j] * wmin[j + 1])
            hi[j] = cut
            lo[j + 1] = cut
    nominal = w[0]
    bands = []
    for j in range(w.shape[1]):
        nom = float(nominal[j])
        # a constant tabulated frequency with a split edge on it cannot happen (strict
        # ordering above); keep nominal strictly inside for margin > 0
        bands.append(Band(float(lo[j]), float(hi[j]), nom))
    return tuple(bands)


def _inverse(a: list[list[complex]]) -> list[list[complex]] | None:
    """Inverse of a small complex matrix (Gauss-Jordan, partial pivoting); None if singular."""
    n = len(a)
    m = [list(row) + [1.0 + 0j if i == j else 0j for j in range(n)] for i, row in enumerate(a)]
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[piv][col]) < 1e-9:
            return None
        m[col], m[piv] = m[piv], m[col]
        inv_p = 1.0 / m[col][col]
        row_c = [v * inv_p for v in m[col]]
        m[col] = row_c
        for r in range(n):
            if r != col:
                f = m[r][col]
                if f != 0:
                    row_r = m[r]
                    m[r] = [row_r[i] - f * row_c[i] for i in range(2 * n)]
    return [row[n:] for row in m]


def _qform(g: list[complex], gc: list[complex], m: list[complex]) -> complex:
    """``sum_cd g_c m[c n + d] gc_d`` (``gc = conj(g)``) for a flattened ``n x n`` ``m``."""
    if len(g) == 3:  # the usual three bands, unrolled
        c0, c1, c2 = gc
        return (g[0] * (m[0] * c0 + m[1] * c1 + m[2] * c2)
                + g[1] * (m[3] * c0 + m[4] * c1 + m[5] * c2)
                + g[2] * (m[6] * c0 + m[7] * c1 + m[8] * c2))
    n = len(g)
    acc = 0j
    for c in range(n):
        row = m[c * n:(c + 1) * n]
        acc += g[c] * sum([x * y for x, y in zip(row, gc, strict=True)], 0j)
    return acc


def _solve(a: list[complex], b: list[complex], n: int) -> list[complex] | None:
    """Solve ``A x = b`` (``A`` flattened ``n x n``, complex) by Gaussian elimination with
    partial pivoting; None when a pivot is below ``1e-12`` of the largest entry."""
    m = [list(a[r * n:(r + 1) * n]) + [b[r]] for r in range(n)]
    scale = max(abs(v) for v in a)
    if not scale > 0.0:
        return None
    tol = 1e-12 * scale
    for col in range(n):
        piv = max(range(col, n), key=lambda r: abs(m[r][col]))
        if abs(m[piv][col]) <= tol:
            return None
        m[col], m[piv] = m[piv], m[col]
        inv_p = 1.0 / m[col][col]
        for r in range(col + 1, n):
            f = m[r][col] * inv_p
            if f != 0:
                row_r, row_c = m[r], m[col]
                for c in range(col, n + 1):
                    row_r[c] -= f * row_c[c]
    x = [0j] * n
    for r in range(n - 1, -1, -1):
        acc = m[r][n]
        for c in range(r + 1, n):
            acc -= m[r][c] * x[c]
        x[r] = acc / m[r][r]
    return x


def _lag_variance(r_dec: np.ndarray, lag: int, m_max: int) -> tuple[list[float], list[float]]:
    """Variance coefficients of ``arg sum_{i<m} z[i] conj(z[i-lag])`` for m = 1..m_max.

    ``r_dec`` is the normalised autocorrelation of the channel noise at decimated lags.
    Returns ``lin[m-1]``, ``nn[m-1]`` with ``var(arg) = lin/snr + nn/snr^2`` (module
    docstring, step 3b).
    """
    kc = r_dec.size - 1
    ks = np.arange(-kc, kc + 1)
    r = r_dec[np.abs(ks)]
    lin, nn = [], []
    for m in range(1, m_max + 1):
        def tri(shift: int, m: int = m) -> np.ndarray:
            return np.maximum(0.0, m - np.abs(ks - shift))
        cw = 2.0 * tri(0) - tri(lag) - tri(-lag)
        lin.append(float(max(np.dot(r, cw), 1e-12) / (2.0 * m * m)))
        nn.append(float(np.dot(r * r, tri(0)) / (2.0 * m * m)))
    return lin, nn


def _sos_response(sos: np.ndarray, omega: np.ndarray, fs: float) -> np.ndarray:
    _, h = signal.sosfreqz(sos, worN=np.asarray(omega, dtype=float) / fs)
    return h


class SubbandEstimator:
    """Streaming sub-band DFT adaptive estimator (see the module docstring).

    Parameters
    ----------
    bands : sequence of Band
        One band per mode, in increasing frequency, not overlapping.
    fs : float
        Sample rate, Hz.
    window : float
        Estimation window of the predictor sums, s.
    lock_tw : float
        Time-bandwidth product ``T W_b`` of the lock window (``T`` >= ``window``).
    lock_on_db, lock_off_db : float
        Band-SNR thresholds (dB) to acquire and to keep lock.
    highpass : float or None
        High-pass corner, rad/s; ``None``: ``0.5 * min(lo)``; ``0``: no high-pass.
    passband_margin : float
        Channel low-pass cut-off relative to the band half-width, minus one.
    filter_order : int
        Order of the channel low-pass (even).
    decimation : int or None
        Decimation factor ``D``; ``None``: from the widest channel (module docstring).
    grid : float
        DFT grid spacing of the channel centres, rad/s.
    on_lock_loss : {"hold", "nominal"}
        What ``omega_hat`` does after lock is lost.
    max_phase : float
        Largest predictor phase ``W tau`` allowed when choosing the lag, rad.
    fill_penalty_db : float
        Lock-threshold raise per decade of missing lock-window fill after a reset, dB.
    prototype : {"butter", "bessel"}
        Channel low-pass family.
    long_lags, long_windows : sequence of float
        Lags and maximum windows of the long-lag levels (step 3b), s.
    change_sigma : float
        Change-detector threshold (step 3b), standard deviations.
    annihilate : int
        FIR zeros on this many slowest decimated pole pairs ahead of the predictor
        (step 2b; 0: off).
    cancel : bool
        Neighbour cancellation (step 2b).
    fast : bool
        Fast onset path (step 6); needs ``cancel``.
    fast_tw : float
        Boxcar length of the fast channel times the band half-width (time-bandwidth).
    fast_window : float
        Sliding window of the fast sums, s.
    fast_jump_db, fast_on_db, fast_use_db : float
        Rise over the noise floor and fast band SNR (lag coherence) to acquire; band SNR
        over the noise floor to output the fast estimate, dB.
    fast_delay, fast_floor : float
        Delay and time constant of the noise-floor reference, s.
    fast_comb : float
        Largest comb lag of the fast path's rigid-body removal, s.
    fast_agree, fast_agree_tol : float
        Hand-over test to the main path: agreement time (s) and relative tolerance.
    reference : {None, "arx", "iv"}
        Input-output (actuator-referenced) estimate, step 7: ``None`` (default) ignores
        ``delta``; ``"arx"`` fits ``z[m] = a z[m-1] + sum_k b_k u[m-d-k]`` per band by
        exponentially weighted least squares; ``"iv"`` the instrumental-variable form
        (instruments: the delayed inputs).
    reference_inputs : int
        Number of input taps ``n_b`` of the per-band model (step 7).
    reference_delay : int
        First input lag ``d`` (decimated samples; 1: the plant's transport delay and
        servo put the response of ``u`` at least one decimated sample later).
    reference_memory : float
        Time constant of the forgetting factor of the input-output fit, s.
    reference_max_sigma : float
        Gate of the input-output estimate: its predicted standard deviation relative to
        the band centre (step 7).
    """

    def __init__(
        self,
        bands: Sequence[Band],
        fs: float = 500.0,
        *,
        window: float = 0.5,
        lock_tw: float = 25.0,
        lock_on_db: float = 9.0,
        lock_off_db: float = 4.0,
        highpass: float | None = None,
        passband_margin: float = 0.25,
        filter_order: int = 4,
        decimation: int | None = None,
        grid: float = 0.5,
        on_lock_loss: str = "hold",
        max_phase: float = 2.2,
        fill_penalty_db: float = _FILL_PENALTY_DB,
        prototype: str = "butter",
        long_lags: Sequence[float] = (0.5, 1.5),
        long_windows: Sequence[float] = (1.5, 4.0),
        change_sigma: float = 4.5,
        annihilate: int = 0,
        cancel: bool = True,
        fast: bool = True,
        fast_tw: float = 1.4,
        fast_window: float = 0.11,
        fast_jump_db: float = 15.0,
        fast_on_db: float = 8.0,
        fast_use_db: float = 30.0,
        fast_delay: float = 0.6,
        fast_floor: float = 2.0,
        fast_comb: float = 0.088,
        fast_agree: float = 0.22,
        fast_agree_tol: float = 0.01,
        reference: str | None = None,
        reference_inputs: int = 3,
        reference_delay: int = 1,
        reference_memory: float = 2.0,
        reference_max_sigma: float = 0.01,
    ) -> None:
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
        if not window > 0.0:
            raise InputError("need window > 0", source="window")
        if not lock_tw > 0.0:
            raise InputError("need lock_tw > 0", source="lock_tw")
        if lock_off_db > lock_on_db:
            raise InputError("need lock_off_db <= lock_on_db", source="lock_off_db")
        if filter_order < 2 or filter_order % 2:
            raise InputError("filter_order must be even and >= 2", source="filter_order")
        if on_lock_loss not in ("hold", "nominal"):
            raise InputError("on_lock_loss must be 'hold' or 'nominal'", source="on_lock_loss")
        if grid <= 0:
            raise InputError("grid must be positive", source="grid")
        long_lags = tuple(float(v) for v in long_lags)
        long_windows = tuple(float(v) for v in long_windows)
        if len(long_lags) != len(long_windows) or not all(
            v > 0 for v in long_lags + long_windows
        ):
            raise InputError(
                "long_lags and long_windows need equal lengths and positive values",
                source="long_lags",
            )
        if not change_sigma > 0:
            raise InputError("need change_sigma > 0", source="change_sigma")
        self.change_sigma = float(change_sigma)
        if not (fast_tw > 0 and fast_window > 0 and fast_delay > 0 and fast_floor > 0):
            raise InputError("fast_tw, fast_window, fast_delay and fast_floor must be positive",
                             source="fast_tw")

        self.bands = bands
        self.fs = fs
        self.n_modes = len(bands)
        self.window = float(window)
        self.lock_tw = float(lock_tw)
        self.lock_on_db = float(lock_on_db)
        self.lock_off_db = float(lock_off_db)
        self.on_lock_loss = on_lock_loss
        self.fill_penalty_db = float(fill_penalty_db)

        # --- DFT grid and twiddle table
        n_dft = max(8, int(round(2.0 * math.pi * fs / grid)))
        self.n_dft = n_dft
        ang = -2.0 * math.pi * np.arange(n_dft) / n_dft
        self._twiddle = [complex(c, s) for c, s in zip(np.cos(ang), np.sin(ang), strict=True)]
        bin_w = 2.0 * math.pi * fs / n_dft
        self.bins = tuple(int(round(0.5 * (b.lo + b.hi) / bin_w)) for b in bands)
        self.centres = tuple(k * bin_w for k in self.bins)

        # --- high-pass
        hp = 0.5 * min(b.lo for b in bands) if highpass is None else float(highpass)
        if hp < 0 or hp >= min(b.lo for b in bands):
            raise InputError("highpass corner must be in [0, min(lo))", source="highpass")
        self.highpass = hp
        if hp > 0:
            sos_hp = signal.butter(2, hp / nyq, btype="highpass", output="sos")
            self._hp = tuple(float(v) for v in (*sos_hp[0, :3], *sos_hp[0, 4:]))
        else:
            sos_hp = np.array([[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]])
            self._hp = None

        # --- channel prototypes
        self.half_width = tuple(
            max(b.hi - c, c - b.lo) for b, c in zip(bands, self.centres, strict=True)
        )
        cut = [w * (1.0 + passband_margin) for w in self.half_width]
        if decimation is None:
            decimation = max(1, int(2.0 * math.pi * fs // (10.0 * max(cut))))
        if int(decimation) < 1:
            raise InputError("decimation must be >= 1", source="decimation")
        self.decimation = d = int(decimation)
        self._sos: list[list[tuple[float, float, float, float, float]]] = []
        lags, rho_n, gain_tables, r_decs, settles = [], [], [], [], []
        r_ws, ann, kappa_tabs = [], [], []
        if annihilate not in (0, 1, 2):
            raise InputError("annihilate must be 0, 1 or 2", source="annihilate")
        self.n_window = max(2, int(round(window * fs / d)))
        self.n_lock = tuple(
            max(self.n_window, int(round(lock_tw / w * fs / d))) for w in self.half_width
        )
        self.lock_window = tuple(n * d / fs for n in self.n_lock)
        for j, b in enumerate(bands):
            if prototype == "butter":
                sos = signal.butter(filter_order, min(cut[j] / nyq, 0.99), output="sos")
            elif prototype == "bessel":
                sos = signal.bessel(
                    filter_order, min(cut[j] / nyq, 0.99), output="sos", norm="mag"
                )
            else:
                raise InputError("prototype must be 'bessel' or 'butter'", source="prototype")
            self._sos.append([
                (float(s[0]), float(s[1]), float(s[2]), float(s[4]), float(s[5])) for s in sos
            ])
            # noise autocorrelation of the channel from its impulse response
            n_imp = int(40.0 * fs / cut[j]) + 64
            imp = np.zeros(n_imp)
            imp[0] = 1.0
            h = signal.sosfilt(sos, imp)
            energy = float(np.dot(h, h))
            max_lag = max(1, int(max_phase / (self.half_width[j] * d / fs)))
            kmax = min((n_imp - 1) // d, 400)
            r_dec = np.array([1.0] + [float(np.dot(h[:-k * d], h[k * d:]) / energy)
                                      for k in range(1, kmax + 1)])
            r_decs.append(r_dec)
            # transient annihilator: FIR zeros on the slowest decimated pole pair(s)
            lam = np.asarray(signal.sos2zpk(sos)[1], dtype=complex) ** d
            lam = lam[np.argsort(-np.abs(lam), kind="stable")]
            a_w = np.array([1.0])
            for pr in range(annihilate):
                pair = lam[2 * pr:2 * pr + 2]
                a_w = np.convolve(a_w, np.real(np.poly(pair)))
            ann.append(tuple(float(v) for v in a_w[1:]))
            # autocorrelation of the annihilated channel noise at decimated lags
            na = a_w.size
            r_full = np.concatenate([r_dec[:0:-1], r_dec])
            rw = np.convolve(np.convolve(r_full, a_w), a_w[::-1])
            rw = rw[kmax + na - 1:]
            noise_gain = float(rw[0])
            r_w = rw[:kmax + 1 - na] / noise_gain
            r_ws.append(r_w)
            best, best_r = 1, None
            for lag in range(1, min(max_lag, r_w.size - 1) + 1):
                r = float(r_w[lag])
                if best_r is None or abs(r) < abs(best_r) - 1e-12:
                    best, best_r = lag, r
            lags.append(best)
            rho_n.append(float(best_r))
            e_cum = np.cumsum(h * h) / energy
            settles.append(int(np.searchsorted(e_cum, 0.999)) // d + 1)
            # gain of high-pass x channel low-pass across the band, for the amplitude
            grid_w = np.linspace(b.lo, b.hi, 257)
            g = np.abs(_sos_response(sos, grid_w - self.centres[j], fs)) * np.abs(
                _sos_response(sos_hp, grid_w, fs)
            )
            zz = np.exp(-1j * (grid_w - self.centres[j]) * d / fs)
            g_ann = np.abs(np.polyval(a_w[::-1], zz))
            g = g * g_ann
            # band SNR of the plain channel = band SNR of the annihilated one * kappa
            kappa_tabs.append([float(v) for v in 10.0 * np.log10(noise_gain / g_ann**2)])
            gain_tables.append((float(b.lo), float(grid_w[1] - grid_w[0]), [float(v) for v in g]))
        # acquisition edge tolerance of the coarse in-band test (step 4); with the
        # neighbour cancellation a mode at a band edge next to a neighbour reads up to
        # ~3.7 % of the width outside (75 rad/s next to 60: 73.35), so 5 %
        self._edge_tol = tuple((_ACQ_TOL if cancel else 0.02) * (b.hi - b.lo) for b in bands)
        self._fs_dec = fs / d
        self._coarse_lambda = math.exp(-d / (fs * window))
        self.lags = tuple(lags)
        self.rho_n = tuple(rho_n)
        self.tau = tuple(lag * d / fs for lag in lags)
        self._gain = gain_tables
        self._kappa_db = kappa_tabs
        # --- neighbour cancellation: channel b subtracts channel c's output times
        # H_b(w - c_b) / H_c(w - c_c) at c's estimated frequency w (module docstring)
        self.cancel = bool(cancel) and self.n_modes > 1
        ng = 257
        self._ratio: list[list[tuple[int, list[complex]]]] = []
        self._hown: list[tuple[list[complex], list[list[complex]]]] = []
        sos_np = [np.array([[b0, b1, b2, 1.0, a1, a2] for b0, b1, b2, a1, a2 in sj])
                  for sj in self._sos]
        for j, b in enumerate(bands):
            grid_j = np.linspace(b.lo, b.hi, ng)
            rows = []
            hn = []
            for c in range(self.n_modes):
                if c == j or not self.cancel:
                    continue
                bc = bands[c]
                grid_c = np.linspace(bc.lo, bc.hi, ng)
                r = (_sos_response(sos_np[j], grid_c - self.centres[j], fs)
                     / _sos_response(sos_np[c], grid_c - self.centres[c], fs))
                rows.append((c, [complex(v) for v in r]))
                hn.append([complex(v) for v in
                           _sos_response(sos_np[c], grid_j - self.centres[c], fs)])
            self._ratio.append(rows)
            own = [complex(v) for v in _sos_response(sos_np[j], grid_j - self.centres[j], fs)]
            self._hown.append((own, hn))
        self.annihilator = tuple(ann)
        # --- long-lag levels (variable window), their variance tables
        fs_d = fs / d
        self.levels: list[tuple[tuple[int, int], ...]] = []
        self._lvl_var: list[list[tuple[list[float], list[float], float]]] = []
        self._var0: list[tuple[float, float, float]] = []
        for j in range(self.n_modes):
            r_dec = r_decs[j]
            specs = []
            prev = lags[j]
            for lag_s, win_s in zip(long_lags, long_windows, strict=True):
                k_l = max(prev + 1, int(round(lag_s * fs_d)))
                specs.append((k_l, max(2, int(round(win_s * fs_d)))))
                prev = k_l
            self.levels.append(tuple(specs))
            tabs = []
            for k_l, m_max in specs:
                lin, nn = _lag_variance(r_dec, k_l, m_max)
                tau_l = k_l * d / fs
                tabs.append((lin, nn, 1.0 / tau_l**2))
            self._lvl_var.append(tabs)
            lin0, nn0 = _lag_variance(r_ws[j], lags[j], self.n_window)
            self._var0.append((lin0[-1], nn0[-1], 1.0 / self.tau[j] ** 2))
        # after a gap (rejected sample at a decimation instant) the output is held while
        # the channel transient and the short window clear
        self._n_hold = tuple(lags[j] + self.n_window + settles[j] for j in range(self.n_modes))
        # start-up exclusion and lock hysteresis (step 4) belong to the cancelling
        # estimator: with cancel=False steps 1-4 stay as flv_ros.core.batch reproduces them
        self._settle_n = tuple(settles) if cancel else (0,) * self.n_modes
        self._keep_tol = _KEEP_TOL if cancel else None
        self._hist_len = tuple(max(k for k, _ in sp) + 1 for sp in self.levels)
        # --- fast path (module docstring, step 6); it relies on the separation of the
        # neighbours, so it is part of the cancelling estimator (cancel=False: off)
        self.fast = bool(fast) and bool(cancel)
        if not (fast_comb > 0 and fast_agree > 0 and fast_agree_tol > 0):
            raise InputError("need fast_comb, fast_agree and fast_agree_tol > 0",
                             source="fast_comb")
        self.fast_agree_n = max(1, int(round(fast_agree * fs / self.decimation)))
        self.fast_agree_tol = float(fast_agree_tol)
        self._init_fast(fast_tw, fast_window, fast_jump_db, fast_on_db, fast_use_db,
                        fast_delay, fast_floor, max_phase, fast_comb)
        # --- input-output reference (step 7)
        if reference not in (None, "arx", "iv"):
            raise InputError("reference must be None, 'arx' or 'iv'", source="reference")
        if not (isinstance(reference_inputs, int) and reference_inputs >= 1):
            raise InputError("need reference_inputs >= 1", source="reference_inputs")
        if not (isinstance(reference_delay, int) and reference_delay >= 0):
            raise InputError("need reference_delay >= 0", source="reference_delay")
        if not reference_memory > 0:
            raise InputError("need reference_memory > 0", source="reference_memory")
        self.reference = reference
        self.reference_inputs = int(reference_inputs)
        self.reference_delay = int(reference_delay)
        self.reference_memory = float(reference_memory)
        self._ref_lambda = math.exp(-self.decimation / (fs * self.reference_memory))
        # warm-up: the fit is used once its weight sum exceeds one time constant's worth
        self._ref_min_n = max(4 * (self.reference_inputs + 1),
                              int(round(self.reference_memory * fs / self.decimation)))
        self._ref_skip0 = tuple(settles)  # channel start-up products left out
        if not reference_max_sigma > 0:
            raise InputError("need reference_max_sigma > 0", source="reference_max_sigma")
        self.reference_max_sigma = float(reference_max_sigma)
        self._ref_max_sigma = tuple(self.reference_max_sigma * c for c in self.centres)

        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Return to the initial state (nominal estimates, no lock, zero counters)."""
        nb = self.n_modes
        self._n = 0
        self._last_dec_n = 0
        self._dcount = 0
        self._idx = [0] * nb
        self._hs1 = 0.0
        self._hs2 = 0.0
        self._fs_state = [[0j, 0j] * len(self._sos[j]) for j in range(nb)]
        self._y = [0j] * nb
        self._zring = [[0j] * self.lags[j] for j in range(nb)]
        self._zpos = [0] * nb
        self._pring = [[0j] * self.n_lock[j] for j in range(nb)]
        self._wring = [[0.0] * self.n_lock[j] for j in range(nb)]
        self._ppos = [0] * nb
        self._zprev = [0j] * nb
        self._coarse = [b.nominal for b in self.bands]
        self._ratio_now = [[0j] * len(self._ratio[j]) for j in range(nb)]
        self._zpast = [[0j] * len(self.annihilator[j]) for j in range(nb)]
        self._r1 = [0j] * nb
        self._filled = [-lag - n for lag, n in zip(self.lags, self._settle_n, strict=True)]
        self._startup = list(self._settle_n)  # start-up products left out (step 4)
        self._r_est = [0j] * nb
        self._p_est = [0.0] * nb
        self._r_lock = [0j] * nb
        self._p_lock = [0.0] * nb
        self._omega = [b.nominal for b in self.bands]
        self._amp = [0.0] * nb
        self._lock = [False] * nb
        self._ever_locked = [False] * nb
        self._snr_db = [-30.0] * nb
        self._rejected = 0
        self._out: EstimatorOutput | None = None
        self._hist = [[0j] * self._hist_len[j] for j in range(nb)]
        self._hpos = [0] * nb
        self._nsince = [0] * nb
        self._lring = [[[0j] * m for _, m in self.levels[j]] for j in range(nb)]
        self._lpos = [[0] * len(self.levels[j]) for j in range(nb)]
        self._lcnt = [[0] * len(self.levels[j]) for j in range(nb)]
        self._lsum = [[0j] * len(self.levels[j]) for j in range(nb)]
        self._hold = [0] * nb  # output held while nsince <= hold (after a gap)
        self._level = [-1] * nb  # level in use: -1 the short window, else a long level
        self.changes = [0] * nb
        self._reset_fast()
        self._reset_reference()

    def _init_fast(self, tw: float, window: float, jump_db: float, on_db: float,
                   use_db: float, delay: float, floor: float, max_phase: float,
                   comb: float) -> None:
        """Constants of the fast path (module docstring, step 6)."""
        fs, d, nb = self.fs, self.decimation, self.n_modes
        fs_d = fs / d
        # rigid-body removal: comb 1 - q^-K per channel (a zero at 0 rad/s), its peak
        # pi fs_d / K near the band centre, its next zero 2 pi fs_d / K at least
        # 1.2 hi_b (above the band), K D / fs <= comb
        self.fast_comb_n = tuple(
            max(1, min(int(round(math.pi * fs_d / c)), int(round(comb * fs_d)),
                       int(2.0 * math.pi * fs_d / (1.2 * b.hi))))
            for b, c in zip(self.bands, self.centres, strict=True))
        self.fast_jump = 10.0 ** (0.1 * float(jump_db))
        self.fast_on_db = float(on_db)
        self.fast_use_db = float(use_db)
        self.fast_window_n = max(3, int(round(window * fs_d)))
        mf = self.fast_window_n
        n_delay = max(1, int(round(delay * fs_d)))
        self._fast_n_floor = max(2, int(round(floor * fs_d)))
        boxes, lags, rhos, spans, norms, taps = [], [], [], [], [], []
        for j in range(nb):
            k = max(1, int(round(tw / self.half_width[j] * fs_d)))
            h = np.zeros((2 * k - 1) * d)
            for i in range(k):  # boxcar of k blocks (k D samples) times a comb of k blocks
                h[i * d:(i + k) * d] += 1.0
            norm = 1.0 / float(h.sum())
            h *= norm
            max_lag = max(1, int(max_phase / (self.half_width[j] * d / fs)))
            lag = min(max_lag, 2 * k - 1)
            rho = float(np.dot(h[:-lag * d], h[lag * d:]) / np.dot(h, h)) if lag * d < h.size \
                else 0.0
            boxes.append(k)
            lags.append(lag)
            rhos.append(abs(rho))
            spans.append(2 * k - 1)
            norms.append(norm)
            taps.append(h)
        self.fast_box = tuple(boxes)
        self.fast_lags = tuple(lags)
        self.fast_rho = tuple(rhos)
        self.fast_tau = tuple(lag * d / fs for lag in lags)
        self._fast_norm = tuple(norms)
        self._fast_npw = tuple(n_delay for _ in lags)
        # distinct lags of the products: 0 (power), 1 (coarse) and each band's lag
        self._fast_lagset = tuple(sorted({0, 1, *lags}))
        self._fast_lagi = tuple(self._fast_lagset.index(lag) for lag in lags)
        self._fast_nv = max(lags) + 1
        self._fast_ns0 = max(lags) + 1
        # e^{-j c_b tau}: the own demodulation over the lag (the products are in the
        # common frame), and over one decimated sample for the coarse estimate
        self._fast_rot = tuple(
            complex(np.exp(-1j * self.centres[j] * lags[j] * d / fs)) for j in range(nb))
        self._fast_rot1 = tuple(complex(np.exp(-1j * self.centres[j] * d / fs))
                                for j in range(nb))
        self._fast_dirty_n = tuple(sp + lag + mf + 2 * k for sp, lag, k in
                                   zip(spans, lags, self.fast_comb_n, strict=True))
        # leakage matrix: v_b = sum_c G_bc(w_c) p_c, tabulated over band c
        ng = 257
        self._fast_ng = ng
        self._fast_g: list[list[list[complex]]] = []
        for b in range(nb):
            n = np.arange(taps[b].size)
            rows = []
            for c in range(nb):
                grid_c = np.linspace(self.bands[c].lo, self.bands[c].hi, ng)
                e = np.exp(-1j * np.outer(grid_c - self.centres[b], n) / fs) @ taps[b]
                e = e * (1.0 - np.exp(-1j * grid_c * self.fast_comb_n[b] * d / fs)) ** 2
                rows.append([complex(v) for v in e])
            self._fast_g.append(rows)

    def _resume_fast(self) -> None:
        """Clear the fast path's filters and sums after it idled (its floor is kept)."""
        keep = (self._ffloor, self._ffloor_n, self._fcol, self._fleft)
        self._reset_fast()
        self._ffloor, self._ffloor_n, self._fcol, self._fleft = keep
        self._fdirty = list(self._fast_dirty_n)

    def _reset_fast(self) -> None:
        nb = self.n_modes
        self._factive = self.fast
        nn = nb * nb
        mf = self.fast_window_n
        lags = self._fast_lagset
        self._facc = [0j] * nb
        self._fc1 = [[0j] * k for k in self.fast_comb_n]
        self._fc2 = [[0j] * k for k in self.fast_comb_n]
        self._fcp = [0] * nb
        self._fr1 = [[0j] * k for k in self.fast_box]
        self._fr2 = [[0j] * k for k in self.fast_box]
        self._fp1 = [0] * nb
        self._fp2 = [0] * nb
        self._fs1 = [0j] * nb
        self._fs2 = [0j] * nb
        self._fv = [[0j] * nb for _ in range(self._fast_nv)]  # remodulated outputs, ring
        self._fvpos = 0
        self._fprod = [[[0j] * nn for _ in range(mf)] for _ in lags]  # products, per lag
        self._fsum = [[0j] * nn for _ in lags]  # their sliding sums over mf
        self._fpos = 0
        self._fs0h = [[0j] * nn for _ in range(self._fast_ns0)]  # lag-0 sums, history
        self._fs0p = 0
        self._fn = 0
        self._fpw = [[0.0] * n for n in self._fast_npw]
        self._fq = [0] * nb
        self._ffloor = [0.0] * nb
        self._ffloor_n = [0] * nb
        self._fleft = [0] * nb
        self._fcoarse = [b.nominal for b in self.bands]
        self._fcol = [b.nominal for b in self.bands]
        self._fom = [b.nominal for b in self.bands]
        self._fsnr = [-30.0] * nb
        self._fsnrf = [-30.0] * nb
        self._fdirty = [0] * nb
        self._facq = [False] * nb
        self._fjump = [-1] * nb
        self._fagree = [0] * nb
        self._fok = [False] * nb
        self._fgi: list[list[complex]] = [[0j] * nb for _ in range(nb)]

    @property
    def rejected(self) -> int:
        """Number of non-finite samples rejected since the last reset."""
        return self._rejected

    def state_snapshot(self) -> tuple:
        """A deep copy of the numerical state (filters, windows, estimates), for tests."""
        return (
            self._hs1, self._hs2,
            [list(s) for s in self._fs_state], list(self._y),
            [list(r) for r in self._zring], list(self._zpos),
            [list(r) for r in self._pring], [list(r) for r in self._wring], list(self._ppos),
            list(self._zprev), list(self._r1), [list(v) for v in self._zpast],
            list(self._coarse), [list(v) for v in self._ratio_now],
            list(self._r_est), list(self._p_est), list(self._r_lock), list(self._p_lock),
            list(self._omega), list(self._amp), list(self._lock), list(self._snr_db),
            [list(r) for r in self._hist], list(self._hpos), list(self._nsince),
            [[list(r) for r in rr] for rr in self._lring], [list(v) for v in self._lpos],
            [list(v) for v in self._lcnt], [list(v) for v in self._lsum], list(self._level),
            list(self._hold),
            list(self._facc), [list(r) for r in self._fr1], [list(r) for r in self._fr2],
            [list(r) for r in self._fc1], [list(r) for r in self._fc2],
            [list(r) for r in self._fv], [list(r) for r in self._fsum],
            [list(r) for r in self._fpw], list(self._ffloor), list(self._fleft),
            list(self._fcol), self._factive,
        )

    def _output(self) -> EstimatorOutput:
        out = self._out
        if out is None:
            omega = self._omega
            if self.reference is not None:
                omega = list(omega)
                for j in range(self.n_modes):
                    if self._lock[j] and self._ref_ok[j]:
                        omega[j] = self._ref_last[j] = self._ref_omega[j]
                        self._ref_used[j] = True
                    elif self._ref_used[j] and not self._lock[j] and self.on_lock_loss == "hold":
                        omega[j] = self._ref_last[j]
            arrays = (
                np.array(omega, dtype=float),
                np.array(self._amp, dtype=float),
                np.array(self._lock, dtype=bool),
                np.array(self._snr_db, dtype=float),
            )
            for a in arrays:
                a.flags.writeable = False
            out = EstimatorOutput(*arrays, rejected=self._rejected)
            self._out = out
        return out

    # ------------------------------------------------------------------ hot path
    def update(self, q: float, delta: float | None = None) -> EstimatorOutput:
        """Process one sample of the INS rate.

        Parameters
        ----------
        q : float
            INS rate, rad/s.  A non-finite value is rejected (module docstring).
        delta : float or None
            Actuator command (or deflection), rad.  Unused unless the estimator was built
            with ``reference`` (module docstring, step 7); then a non-finite value rejects
            the sample like a non-finite ``q``, and ``None`` (no command for this sample)
            restarts the input-output fit at the next decimation instant.

        Returns
        -------
        EstimatorOutput
            The estimates after this sample (the same object until they change).
        """
        x = float(q)
        n_dft = self.n_dft
        self._n += 1
        bins = self.bins
        idx = self._idx
        nb = self.n_modes
        for j in range(nb):  # the sample clock advances even for a rejected sample
            i = idx[j] + bins[j]
            idx[j] = i - n_dft if i >= n_dft else i
        dc = self._dcount + 1
        if dc >= self.decimation:
            dc = 0
        self._dcount = dc
        ref = self.reference is not None and delta is not None
        if self.reference is not None and delta is None:
            self._ref_gap = True  # a sample without delta: the fit restarts (step 7)
        if ref:
            dv = float(delta)
            if not math.isfinite(dv):
                x = dv  # rejected below: the reference must not see a gap either
        if not math.isfinite(x):
            self._rejected += 1
            self._out = None
            return self._output()
        if ref:
            self._reference_filter(dv)
        fast = self._factive
        xf = x  # the fast path takes the raw rate (module docstring, step 6)
        # high-pass (DF-II transposed)
        hp = self._hp
        if hp is not None:
            b0, b1, b2, a1, a2 = hp
            v = b0 * x + self._hs1
            self._hs1 = b1 * x - a1 * v + self._hs2
            self._hs2 = b2 * x - a2 * v
            x = v
        tw = self._twiddle
        ys = self._y
        facc = self._facc
        for j in range(nb):
            tj = tw[idx[j]]
            u = x * tj
            if fast:
                facc[j] += xf * tj
            st = self._fs_state[j]
            k = 0
            for b0, b1, b2, a1, a2 in self._sos[j]:
                v = b0 * u + st[k]
                st[k] = b1 * u - a1 * v + st[k + 1]
                st[k + 1] = b2 * u - a2 * v
                u = v
                k += 2
            ys[j] = u
        if dc == 0:
            # a rejected sample at a decimation instant leaves a gap in the decimated
            # sequence: the long lags would span one more interval than assumed
            gap = self._n - self._last_dec_n != self.decimation
            self._last_dec_n = self._n
            zs = self._cancel_neighbours(ys) if self.cancel else ys
            if fast:
                self._fast_step(gap)
            for j in range(nb):
                if gap:
                    self._restart_levels(j)
                    self._hold[j] = self._n_hold[j]
                self._decimated_update(j, zs[j])
            if ref:
                self._reference_step(zs, gap)
            if self.fast:
                # the fast path idles while every band is locked outside a fast period
                act = not all(self._lock) or any(self._fleft)
                if act and not fast:
                    self._resume_fast()
                elif fast and not act:
                    self._facq = [False] * nb
                    self._fok = [False] * nb
                    self._fjump = [-1] * nb
                self._factive = act
            self._out = None
        return self._output()

    def _fast_step(self, gap: bool) -> None:
        """Fast path at a decimation instant (module docstring, step 6)."""
        nb = self.n_modes
        idx = self._idx
        tw = self._twiddle
        v = [0j] * nb
        for b in range(nb):
            blk = self._facc[b]
            self._facc[b] = 0j
            r = self._fr1[b]
            k = self._fp1[b]
            s1 = self._fs1[b] + blk - r[k]
            r[k] = blk
            k += 1
            if k >= len(r):  # wrapped: re-sum (bounded round-off)
                k = 0
                s1 = sum(r, 0j)
            self._fp1[b] = k
            self._fs1[b] = s1
            r = self._fr2[b]
            k = self._fp2[b]
            s2 = self._fs2[b] + s1 - r[k]
            r[k] = s1
            k += 1
            if k >= len(r):
                k = 0
                s2 = sum(r, 0j)
            self._fp2[b] = k
            self._fs2[b] = s2
            v[b] = s2 * self._fast_norm[b] * tw[idx[b]].conjugate()
        # double comb: the rigid-body content (0 rad/s in this frame) removed
        for b in range(nb):
            cp = self._fcp[b]
            r1c, r2c = self._fc1[b], self._fc2[b]
            d1 = v[b] - r1c[cp]
            r1c[cp] = v[b]
            v[b] = d1 - r2c[cp]
            r2c[cp] = d1
            self._fcp[b] = cp + 1 if cp + 1 < len(r1c) else 0
        # lagged cross-products of the remodulated outputs, sliding sums over mf
        vh = self._fv
        vp = self._fvpos
        vh[vp] = v
        self._fvpos = vp + 1 if vp + 1 < len(vh) else 0
        mf = self.fast_window_n
        k = self._fpos
        prods = []
        for li, lag in enumerate(self._fast_lagset):
            vl = [x.conjugate() for x in vh[vp - lag]]
            prod = [vc * vd for vc in v for vd in vl]
            prods.append(prod)
            ring = self._fprod[li]
            self._fsum[li] = [a + b - c for a, b, c in zip(self._fsum[li], prod, ring[k],
                                                            strict=True)]
            ring[k] = prod
        k += 1
        if k >= mf:  # wrapped: re-sum
            k = 0
            for li in range(len(self._fast_lagset)):
                self._fsum[li] = [sum(col, 0j) for col in zip(*self._fprod[li], strict=True)]
        self._fpos = k
        s0 = self._fsum[0]
        s0h = self._fs0h
        sp = self._fs0p
        s0h[sp] = s0
        self._fs0p = sp + 1 if sp + 1 < len(s0h) else 0
        s1sum = self._fsum[1]
        fn = self._fn
        if fn < 1 << 30:
            fn += 1
            self._fn = fn
        # separation with the current columns (quadratic forms of the sums)
        ng = self._fast_ng
        g = [[0j] * nb for _ in range(nb)]
        for c in range(nb):
            band = self.bands[c]
            om = self._fcol[c]
            pos = (om - band.lo) / (band.hi - band.lo) * (ng - 1)
            if pos < 0.0:
                pos = 0.0
            elif pos > ng - 1:
                pos = ng - 1.0
            i0 = int(pos)
            if i0 >= ng - 1:
                i0 = ng - 2
            frac = pos - i0
            for b in range(nb):
                t = self._fast_g[b][c]
                g[b][c] = t[i0] + frac * (t[i0 + 1] - t[i0])
        gi = _inverse(g)
        if gi is None:  # (numerically) singular: no separation
            gi = [[1.0 + 0j if c == b else 0j for c in range(nb)] for b in range(nb)]
        self._fgi = gi
        for b in range(nb):
            if gap:
                self._fdirty[b] = self._fast_dirty_n[b]
            elif self._fdirty[b] > 0:
                self._fdirty[b] -= 1
            if self._lock[b] and self._fleft[b] == 0:
                # a band locked outside a fast period needs no fast statistics
                self._fok[b] = self._facq[b] = False
                self._fjump[b] = -1
                continue
            gr = gi[b]
            gc = [x.conjugate() for x in gr]
            lag = self.fast_lags[b]
            li = self._fast_lagi[b]
            rl = self._fast_rot[b] * _qform(gr, gc, self._fsum[li])
            p0 = _qform(gr, gc, s0).real
            pl = _qform(gr, gc, s0h[sp - lag]).real
            r1 = self._fast_rot1[b] * _qform(gr, gc, s1sum)
            ab = sum(gr[c] * v[c] for c in range(nb))
            e = ab.real * ab.real + ab.imag * ab.imag
            ring = self._fpw[b]
            q = self._fq[b]
            old = ring[q]
            ring[q] = e
            self._fq[b] = q + 1 if q + 1 < len(ring) else 0
            if not self._lock[b] and self._fdirty[b] == 0 and fn > len(ring):
                nf = self._ffloor_n[b] + 1
                self._ffloor_n[b] = nf
                self._ffloor[b] += (old - self._ffloor[b]) / min(nf, self._fast_n_floor)
            band = self.bands[b]
            centre = self.centres[b]
            om = centre + math.atan2(rl.imag, rl.real) / self.fast_tau[b]
            snr = self._snr_db_of(abs(rl), 0.5 * (p0 + pl), self.fast_rho[b])
            coarse = centre + math.atan2(r1.imag, r1.real) * self._fs_dec
            self._fcoarse[b] = coarse
            self._fom[b] = om
            self._fsnr[b] = snr
            tol = self._edge_tol[b]
            stat = (self._fdirty[b] == 0 and fn > lag + mf and pl > 0.0
                    and 0.5 * pl <= p0 <= 2.0 * pl)
            ok = (stat and band.lo - tol <= coarse <= band.hi + tol and band.lo <= om <= band.hi
                  and abs(om - coarse) <= _FAST_AGREE_COARSE * (band.hi - band.lo))
            self._fok[b] = ok
            floor_ok = self._ffloor_n[b] >= self._fast_n_floor // 4 and self._ffloor[b] > 0.0
            jump = floor_ok and p0 >= mf * self.fast_jump * self._ffloor[b]
            # band SNR against the noise floor (the lag coherence saturates, ~25 dB)
            rise = p0 / (mf * self._ffloor[b]) - 1.0 if floor_ok else 0.0
            self._fsnrf[b] = 10.0 * math.log10(rise) if rise > 1e-3 else -30.0
            if not jump:
                self._fjump[b] = -1
            elif self._fjump[b] < 0:
                self._fjump[b] = fn  # first instant of this rise over the noise floor
            self._facq[b] = ok and jump and snr >= self.fast_on_db
        for b in range(nb):  # the columns of the next separation
            if self._fok[b] and self._fsnr[b] >= self.fast_on_db:
                self._fcol[b] = self._fom[b]
            elif self._lock[b] and self._fleft[b] == 0:
                self._fcol[b] = self._omega[b]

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

    def _cancel_neighbours(self, ys: list[complex]) -> list[complex]:
        idx = self._idx
        tw = self._twiddle
        n_dft = self.n_dft
        out = []
        ratios = self._ratio_now
        for j in range(self.n_modes):
            zj = ys[j]
            rr = ratios[j]
            for k, (c, table) in enumerate(self._ratio[j]):
                r = self._ratio_at(c, table)
                rr[k] = r
                i = idx[j] - idx[c]
                zj -= r * ys[c] * tw[i + n_dft if i < 0 else i]
            out.append(zj)
        return out

    def _decimated_update(self, j: int, z: complex) -> None:
        # transient annihilator (module docstring, step 3)
        past = self._zpast[j]
        w = z
        if past:
            coef = self.annihilator[j]
            for i in range(len(past)):
                w += coef[i] * past[i]
            past.pop()
            past.insert(0, z)
        zr = self._zring[j]
        zp = self._zpos[j]
        zl = zr[zp]
        zr[zp] = w
        zp += 1
        self._zpos[j] = 0 if zp >= len(zr) else zp
        prod = w * zl.conjugate()
        pw = abs(prod)
        if self._startup[j] > 0:
            # the channel filters start from rest: their start-up transient is not a tone
            self._startup[j] -= 1
            prod = 0j
            pw = 0.0
        pring = self._pring[j]
        wring = self._wring[j]
        n_lock = self.n_lock[j]
        n_win = self.n_window
        k = self._ppos[j]
        ke = k - n_win
        if ke < 0:
            ke += n_lock
        r_est = self._r_est[j] + prod - pring[ke]
        p_est = self._p_est[j] + pw - wring[ke]
        r_lock = self._r_lock[j] + prod - pring[k]
        p_lock = self._p_lock[j] + pw - wring[k]
        pring[k] = prod
        wring[k] = pw
        k += 1
        if k >= n_lock:  # ring wrapped: re-sum exactly so round-off cannot accumulate
            k = 0
            r_lock = sum(pring, 0j)
            p_lock = math.fsum(wring)
            r_est = sum(pring[n_lock - n_win:], 0j)
            p_est = math.fsum(wring[n_lock - n_win:])
        self._ppos[j] = k
        self._r_est[j] = r_est
        self._p_est[j] = p_est
        self._r_lock[j] = r_lock
        self._p_lock[j] = p_lock

        rho_n = abs(self.rho_n[j])
        a_est = abs(r_est)
        filled = self._filled[j]
        if filled < n_lock:
            filled += 1
            self._filled[j] = filled
        band = self.bands[j]
        lo_g, step_g, table = self._gain[j]
        pos = (self._omega[j] - lo_g) / step_g
        i0 = int(pos)
        if i0 >= len(table) - 1:
            i0 = len(table) - 2
        elif i0 < 0:
            i0 = 0
        frac = pos - i0
        gain = table[i0] + frac * (table[i0 + 1] - table[i0])
        kt = self._kappa_db[j]
        kap = kt[i0] + frac * (kt[i0 + 1] - kt[i0])
        snr_est = self._snr_db_of(a_est, p_est, rho_n) + kap
        snr_lock = self._snr_db_of(abs(r_lock), p_lock, rho_n) + kap
        self._snr_db[j] = snr_lock
        was = self._lock[j]
        fast = self.fast
        fl = self._fleft[j] if fast else 0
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
        centre = self.centres[j]
        om = centre + math.atan2(r_est.imag, r_est.real) / self.tau[j]
        if locked and not was:
            self._restart_levels(j)  # acquisition is a change: long levels start afresh
            if fast:
                # until the main windows are clear of the onset transient: n_hold after
                # the onset (the rise over the noise floor, when one was seen)
                # (only after a rise over the noise floor: an onset from noise)
                self._fagree[j] = 0
                fl = 0
                if self._fjump[j] >= 0:
                    fl = max(0, self._n_hold[j] - (self._fn - self._fjump[j]))
        om_best, level = self._long_levels(j, z, om, max(snr_lock, snr_est - _EST_MARGIN_DB))
        if locked and fl > 0:
            # fast period after an acquisition: the transient-free fast estimate
            if self._fok[j] and self._fsnrf[j] >= self.fast_use_db:
                # hand over to the main path once its short window agrees with the fast
                # estimate (its transient has cleared) for fast_agree consecutive samples
                if abs(om - self._fom[j]) <= self.fast_agree_tol * centre:
                    self._fagree[j] += 1
                else:
                    self._fagree[j] = 0
                if self._fagree[j] >= self.fast_agree_n:
                    fl = 1
                else:
                    om = self._fom[j]
            else:
                self._fagree[j] = 0
            fl -= 1
            if fl == 0:
                self._restart_levels(j)  # the main windows are clear of the transient
            if om < band.lo:
                om = band.lo
            elif om > band.hi:
                om = band.hi
            self._omega[j] = om
            self._ever_locked[j] = True
            level = -1
        elif locked and snr_est >= self.lock_off_db:
            om = om_best
            if om < band.lo:
                om = band.lo
            elif om > band.hi:
                om = band.hi
            self._omega[j] = om
            self._ever_locked[j] = True
        elif was and self.on_lock_loss == "nominal":
            self._omega[j] = band.nominal
        if fast:
            if not locked:
                fl = 0
            self._fleft[j] = fl
        self._lock[j] = locked
        self._level[j] = level if locked else -1
        # amplitude (gain at the estimate before this update), with the neighbour
        # cancellation's effect on the own tone
        if self.cancel:
            own, hn = self._hown[j]
            h = own[i0] + frac * (own[i0 + 1] - own[i0])
            rr = self._ratio_now[j]
            for k in range(len(hn)):
                tab = hn[k]
                h -= rr[k] * (tab[i0] + frac * (tab[i0 + 1] - tab[i0]))
            ho = abs(own[i0] + frac * (own[i0 + 1] - own[i0]))
            if ho > 0:
                gain *= abs(h) / ho
        self._amp[j] = 2.0 * math.sqrt(a_est / n_win) / gain if gain > 0 else 0.0

    # ------------------------------------------------------------------ reference (step 7)
    def _reset_reference(self) -> None:
        nb = self.n_modes
        npar = self.reference_inputs + 1
        self._ru_hs1 = 0.0
        self._ru_hs2 = 0.0
        self._ru_state = [[0j, 0j] * len(self._sos[j]) for j in range(nb)]
        self._ru_y = [0j] * nb
        self._ru_hist = [[0j] * (self.reference_delay + npar) for _ in range(nb)]
        self._rz_prev = [0j] * nb
        self._ref_r = [[0j] * (npar * npar) for _ in range(nb)]
        self._ref_v = [[0j] * npar for _ in range(nb)]
        self._ref_n = [0] * nb
        self._ref_zz = [0.0] * nb
        self._ref_w = [0.0] * nb
        self._ref_sigma = [math.inf] * nb
        self._ref_skip = list(self._ref_skip0)
        self._ref_omega = [bd.nominal for bd in self.bands]
        self._ref_ok = [False] * nb
        self._ref_last = [b.nominal for b in self.bands]
        self._ref_used = [False] * nb
        self._ref_gap = False

    def _ref_restart(self, j: int) -> None:
        npar = self.reference_inputs + 1
        self._ref_r[j] = [0j] * (npar * npar)
        self._ref_v[j] = [0j] * npar
        self._ref_n[j] = 0
        self._ref_zz[j] = 0.0
        self._ref_w[j] = 0.0
        self._ref_sigma[j] = math.inf
        self._ref_ok[j] = False

    def _reference_filter(self, dv: float) -> None:
        """High-pass and channel filters of step 1-2 applied to ``delta`` (step 7)."""
        hp = self._hp
        if hp is not None:
            b0, b1, b2, a1, a2 = hp
            v = b0 * dv + self._ru_hs1
            self._ru_hs1 = b1 * dv - a1 * v + self._ru_hs2
            self._ru_hs2 = b2 * dv - a2 * v
            dv = v
        tw = self._twiddle
        idx = self._idx
        for j in range(self.n_modes):
            u = dv * tw[idx[j]]
            st = self._ru_state[j]
            k = 0
            for b0, b1, b2, a1, a2 in self._sos[j]:
                v = b0 * u + st[k]
                st[k] = b1 * u - a1 * v + st[k + 1]
                st[k + 1] = b2 * u - a2 * v
                u = v
                k += 2
            self._ru_y[j] = u

    def _reference_step(self, zs: list[complex], gap: bool) -> None:
        """Input-output fit of every band at a decimation instant (step 7)."""
        nb = self.n_modes
        gap = gap or self._ref_gap
        self._ref_gap = False
        us = list(self._ru_y)
        if self.cancel:  # the same combination as the rate's channels (step 2b)
            idx, tw, n_dft = self._idx, self._twiddle, self.n_dft
            ys = self._ru_y
            for j in range(nb):
                uj = ys[j]
                rr = self._ratio_now[j]
                for k, (c, _) in enumerate(self._ratio[j]):
                    i = idx[j] - idx[c]
                    uj -= rr[k] * ys[c] * tw[i + n_dft if i < 0 else i]
                us[j] = uj
        lam = self._ref_lambda
        nbi = self.reference_inputs
        npar = nbi + 1
        d = self.reference_delay
        iv = self.reference == "iv"
        t_dec = self.decimation / self.fs
        for j in range(nb):
            hist = self._ru_hist[j]
            hist.pop()
            hist.insert(0, us[j])  # hist[k] = u[m - k]
            z = zs[j]
            zp = self._rz_prev[j]
            self._rz_prev[j] = z
            if gap:
                self._ref_restart(j)
                self._ref_skip[j] = self._ref_skip0[j] + d + npar
                continue
            if self._ref_skip[j] > 0:
                self._ref_skip[j] -= 1
                continue
            phi = [zp] + hist[d:d + nbi]
            ins = hist[d:d + npar] if iv else phi
            rm = self._ref_r[j]
            rv = self._ref_v[j]
            for r in range(npar):
                ic = ins[r].conjugate()
                row = r * npar
                for c in range(npar):
                    rm[row + c] = lam * rm[row + c] + ic * phi[c]
                rv[r] = lam * rv[r] + ic * z
            self._ref_zz[j] = lam * self._ref_zz[j] + (z.real * z.real + z.imag * z.imag)
            self._ref_w[j] = lam * self._ref_w[j] + 1.0
            self._ref_n[j] += 1
            if self._ref_n[j] < self._ref_min_n:
                continue
            theta = _solve(rm, rv, npar)
            e0 = [1.0 + 0j] + [0j] * nbi
            col = None if theta is None else _solve(rm, e0, npar)
            if theta is None or col is None:
                self._ref_ok[j] = False
                self._ref_sigma[j] = math.inf
                continue
            a = theta[0]
            band = self.bands[j]
            om = self.centres[j] + math.atan2(a.imag, a.real) / t_dec
            self._ref_omega[j] = band.lo if om < band.lo else band.hi if om > band.hi else om
            # standard deviation of omega_ref from the LS covariance sigma_e^2 R^-1
            # (ARX: e white assumed; the channel colours e, so this is a figure of merit)
            res = self._ref_zz[j] - sum((rv[k].conjugate() * theta[k]).real
                                        for k in range(npar))
            dof = self._ref_w[j] - npar
            var_a = (max(res, 0.0) / dof) * abs(col[0].real) if dof > 0 else math.inf
            aa = abs(a)
            self._ref_sigma[j] = (math.sqrt(var_a) / (aa * t_dec) if aa > 0 and
                                  math.isfinite(var_a) else math.inf)
            self._ref_ok[j] = self._ref_sigma[j] <= self._ref_max_sigma[j]
        self._out = None

    @property
    def reference_sigma(self) -> np.ndarray:
        """Predicted standard deviation of :attr:`reference_omega`, rad/s (inf: no fit)."""
        return np.array(self._ref_sigma, dtype=float)

    @property
    def reference_omega(self) -> np.ndarray:
        """The input-output (step 7) estimates, rad/s (nominal until a fit exists)."""
        return np.array(self._ref_omega, dtype=float)

    def _restart_levels(self, j: int) -> None:
        self._nsince[j] = 0
        cnt, sums, pos = self._lcnt[j], self._lsum[j], self._lpos[j]
        for lv in range(len(cnt)):
            cnt[lv] = 0
            sums[lv] = 0j
            pos[lv] = 0

    def _long_levels(self, j: int, z: complex, om0: float, snr_db: float) -> tuple[float, int]:
        """Advance the long-lag sums of band ``j``; the minimum-variance estimate.

        ``om0`` is the short-window estimate.  Returns ``(omega, level)``, level -1 for
        the short window.  A change (``|om0 - omega| > change_sigma * sigma``) restarts
        the long levels (module docstring, step 3b).
        """
        hist = self._hist[j]
        n_hist = len(hist)
        hp = self._hpos[j]
        hist[hp] = z
        ns = self._nsince[j] + 1
        self._nsince[j] = ns
        specs = self.levels[j]
        cnt, sums, pos, rings = self._lcnt[j], self._lsum[j], self._lpos[j], self._lring[j]
        for lv in range(len(specs)):
            k_l, m_max = specs[lv]
            if ns <= k_l:
                break  # longer lags are not post-change either
            i = hp - k_l
            zl = hist[i + n_hist if i < 0 else i]
            prod = z * zl.conjugate()
            ring = rings[lv]
            p = pos[lv]
            c = cnt[lv]
            if c < m_max:
                sm = sums[lv] + prod
                cnt[lv] = c + 1
            else:
                sm = sums[lv] + prod - ring[p]
            ring[p] = prod
            p += 1
            if p >= m_max:  # wrapped (ring full): re-sum, bounded round-off
                p = 0
                sm = sum(ring, 0j)
            sums[lv] = sm
            pos[lv] = p
        hp += 1
        self._hpos[j] = 0 if hp >= n_hist else hp
        if not self._lock[j]:
            return om0, -1
        if ns <= self._hold[j]:
            return self._omega[j], self._level[j]
        snr = 10.0 ** (0.1 * snr_db)
        if snr < 1e-3:
            snr = 1e-3
        lin0, nn0, it0 = self._var0[j]
        v0 = (lin0 / snr + nn0 / (snr * snr)) * it0
        best, v_best, level = om0, v0, -1
        centre = self.centres[j]
        tabs = self._lvl_var[j]
        two_pi = 2.0 * math.pi
        for lv in range(len(specs)):
            c = cnt[lv]
            if c == 0:
                break
            lin, nn, it = tabs[lv]
            v = (lin[c - 1] / snr + nn[c - 1] / (snr * snr)) * it
            if v >= v_best or v_best > 0.0625 * it:  # not better, or ambiguous phase
                continue
            sm = sums[lv]
            a = math.atan2(sm.imag, sm.real)
            tau_l = specs[lv][0] * self.decimation / self.fs
            n_wrap = round(((best - centre) * tau_l - a) / two_pi)
            best, v_best, level = centre + (a + two_pi * n_wrap) / tau_l, v, lv
        if level >= 0 and ns > self.lags[j] + self.n_window:
            d = om0 - best
            tol = self.change_sigma**2 * (v0 + v_best) + (_CHANGE_FLOOR * centre) ** 2
            if d * d > tol:  # the short window disagrees: a change, restart
                self._restart_levels(j)
                self.changes[j] += 1
                return om0, -1
        return best, level

    @staticmethod
    def _snr_db_of(r_abs: float, p: float, rho_n: float) -> float:
        if p <= 0.0:
            return -30.0
        c = r_abs / p
        if c >= 1.0:
            return 60.0
        snr = (c - rho_n) / (1.0 - c)
        if snr <= 1e-3:
            return -30.0
        db = 10.0 * math.log10(snr)
        return 60.0 if db > 60.0 else db

    # ------------------------------------------------------------------ batch
    def process(
        self, q: Sequence[float] | np.ndarray, delta: Sequence[float] | np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Run :meth:`update` over a record (exactly the per-sample loop).

        Returns
        -------
        dict
            ``omega_hat``, ``amplitude``, ``snr_db`` (n, n_modes) float, ``lock`` (n,
            n_modes) bool and ``rejected`` (n,) int, one row per sample.
        """
        q = np.asarray(q, dtype=float)
        n, m = q.size, self.n_modes
        omega = np.empty((n, m))
        amp = np.empty((n, m))
        lock = np.empty((n, m), dtype=bool)
        snr = np.empty((n, m))
        rej = np.empty(n, dtype=np.int64)
        upd = self.update
        last = None
        dl = None if delta is None else np.asarray(delta, dtype=float).tolist()
        if dl is not None and len(dl) != n:
            raise InputError(f"delta has {len(dl)} samples, q has {n}", source="delta")
        for i, qi in enumerate(q.tolist()):
            out = upd(qi) if dl is None else upd(qi, dl[i])
            if out is not last:
                last = out
                row = (out.omega_hat, out.amplitude, out.lock, out.snr_db, out.rejected)
            omega[i], amp[i], lock[i], snr[i], rej[i] = row
        return {"omega_hat": omega, "amplitude": amp, "lock": lock, "snr_db": snr,
                "rejected": rej}
