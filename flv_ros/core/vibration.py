r"""Proposed vibration control: input components built from the estimated frequencies.

The seed's idea (DESIGN §4): do not put a filter in series in the rigid feedback path;
construct, per bending mode, a component of the control input from the estimated
frequency ``omega_hat_j`` and the vehicle's own model ("the anti-virus from the virus").

Per plane and tick k (dt = 1/fs), with the INS rate ``q_T[k]``::

    x[k]      = HP{q_T}[k]                        2nd-order Butterworth high-pass, omega_hp
    phi_j[k]  = phi_j[k-1] + omega_hat_j dt        demodulation phase (mod 2 pi)
    y_j,0[k]  = x[k] e^{-j phi_j[k]}               shift mode j to 0 rad/s
    y_j,i[k]  = y_j,i[k-1] + a_j (y_j,i-1[k] - y_j,i[k-1]),  i = 1..n,  a_j = 1 - e^{-b_j dt}
    zhat_j[k] = 2 y_j,n[k] e^{j phi_j[k]}          analytic (complex) component of mode j
    u_j[k]    = alpha_j[k] Re{c_j zhat_j[k]}       delta = rigid law + sum_j u_j

so at frozen ``omega_hat`` the map q_T -> u_j is the LTI band-pass (exact, discrete)::

    T_j(z) = HP(z) [c_j LP_j(z e^{-j omega_hat dt}) + conj(c_j) LP_j(z e^{+j omega_hat dt})]
    LP_j(z) = (a_j / (1 - (1 - a_j) z^-1))^n,   LP_j(1) = 1,   b_j = beta omega_hat_j

Choice of c_j (model-based, "AFC with the model's phase at omega_hat").  Near mode j the
deflection command reaches q_T through the bending path and the rigid path::

    P_j(s) = -sigma_j K_j f_j s H(s) / (s^2 + 2 zeta_j omega_j s + omega_j^2)
    G_r(s) = H(s) (a1 s + a2) / (s^2 + a3 s + a4),   H = servo e^{-s tau} ZOH(s)

With the total feedback u = F(s) q_T (the rigid law gives F_0 = -C(s)/s,
C = K_theta + K_q s) the first-order shift of the mode's pole is::

    s = j omega - zeta omega - sigma K f H(j omega) F_eff(j omega) / 2,
    F_eff = F / (1 - F G_r)
    =>  zeta_eff = zeta + Re{sigma K f H(j omega) F_eff(j omega)} / (2 omega)

We ask F_eff(j omega_hat) = 2 omega_hat (zeta_t - zeta_j) / (sigma K f H(j omega_hat)), a
real, positive modal damping injection to the target ``zeta_t``: F = F_eff/(1 + F_eff G_r),
and the vibration component supplies T_j(j omega_hat) = F + C(j omega_hat)/(j omega_hat),
i.e. it (i) cancels the rigid autopilot's reaction to the bending at omega_hat (the term
C/(j omega) that destabilises the modes near max-q) and (ii) injects the damping::

    c_j = [F_eff/(1 + F_eff G_r) + C(j omega_hat)/(j omega_hat)] / HP(e^{j omega_hat dt})

(LP_j = 1 at the demodulated frequency; the image term conj(c_j) LP_j(e^{2j omega dt})
is below 1e-3 and is kept in the analysis, not in c_j).  The phase of the residue
sigma K f H(j omega) changes slowly with omega (servo, delay, ZOH: ~0.04 rad per rad/s),
so an error in omega_hat rotates the injected damping by a few degrees, plus the band-pass
phase n atan(d omega / b_j): with beta = b_j/omega = 0.5 and n = 2 a 5 % error costs
~11 deg from the band-pass alone (full frozen loop, mode 1 at t = 70 s on a dispersed
plant: the damping at omega_hat off by -4 / +4 % is 0.83 / 1.11 of that at the exact
omega).  Mode 3 uses beta_3 = 1.0: its band-pass phase at the edge of the +-15 % metric band,
2 atan(0.15/beta), drops from 33 to 17 deg, which keeps the injected damping in phase over
the band (measured, docs/vibration.md: frozen/default suppression margin 0.37 -> 0.74 dB,
exact L1 margin at L = (9.5, 4.5, 2.5) % positive at t = 0 ... 130 s instead of only at
110/130 s; 150 s -0.042 -> -0.058, +0.098 with the damping schedule below).  A
Bodson-type integral AFC, by contrast, needs the phase of P_j(j omega_hat) itself, which
swings by 180 deg within +-zeta omega.

Damping target where the autopilot already damps the mode.  With the rigid law alone
(mode ``none``) the first-order modal damping is (:func:`autopilot_damping_v`, computed
from the same model, servo and gains as c_j, at the frequency in use omega_hat_j)::

    zeta_0,j = zeta_j + Re{sigma K f H F0_eff} / (2 omega),  F0 = -C/s,  F0_eff = F0/(1 - F0 G_r)

Early in the flight zeta_0 < 0 on every mode (0-60 s; the autopilot destabilises the
bending) and the fixed target zeta_t = (0.035, 0.035, 0.024) is what sets the q_T / delta
balance (docs/vibration.md).  Late in the flight zeta_0 > 0 (mode 3 from ~72 s, all modes
at 150 s): the suppression against ``none`` is then bounded by the buffet front (docs/
vibration.md, frozen-time table: 90-150 s are beyond any controller), none's delta is only
the autopilot's small reaction, and every extra unit of injected damping costs delta
content and frequency-error sensitivity (the component's gain grows with
omega_hat (zeta_t - zeta), and its error term Delta_eps = K(omega_hat) - K(omega) with it).
The target is therefore credited with the damping the autopilot already supplies::

    zeta_t,j = zeta_t,j^0 - kappa max(zeta_0,j, 0),     kappa = 1   (``zeta_credit``)

continuous at zeta_0 = 0, identical to the fixed target wherever ``none`` is undamped, and
never below zeta_0 while zeta_0 <= zeta_t^0 / 2 (150 s: zeta_0 = 0.0041/0.0019/0.0088,
zeta_t = 0.0309/0.0331/0.0152).  Measured (docs/robustness.md): at 150 s the exact L1
loop gain sup ||Delta_eps S||_L1 at L = (9.5, 4.5, 2.5) % is driven by the mode-1 error
(single-mode corners 0.70/0.45/0.21 for eps_1/eps_2/eps_3, worst corner +9.5/-4.5/-2.5 %)
through mode 1's injected damping (zeta_t,1 0.035 -> 0.025 alone: 1.002 -> 0.848; beta_1
0.35 ... 0.7: 1.001 ... 0.975); with the schedule the corner maximum is 0.858 at 150 s,
0.691 at 130 s, unchanged at 0-60 s.

Rigid crossover: T_j(j omega_c) with omega_c ~ 2.5 rad/s is attenuated by the band-pass
(|LP(j(omega_c - omega_j))| ~ (b_j/(omega_j - omega_c))^n) and by the high-pass
(|HP(j omega_c)| ~ (omega_c/omega_hp)^2), to |T(j omega_c)| ~ 1e-2 (a ~1 deg PM cost).
The remaining leak is known exactly at frozen omega_hat, so the rigid gains are
corrected so that the rigid loop's value at the design crossover is unchanged: with
T_c = sum_j alpha_j T_j(e^{j omega_c dt}) the law becomes
delta = (K_theta + dK_theta)(theta_c - theta_T) - (K_q + dK_q) q_T + sum_j u_j with::

    dK_q + dK_theta / (j omega_c) = T_c   =>   dK_q = Re T_c,  dK_theta = -omega_c Im T_c

(theta_T is the integral of q_T, so -dK_theta/s - dK_q cancels T_c at omega_c: the same
"two real gains meet one complex condition" as the autopilot's own design rule).
|dK| / |K| ~ 1 %; :mod:`flv_ros.core.analysis` computes the exact phase-margin cost.

Lock interplay: a mode without lock contributes nothing.  The fade factor alpha_j ramps to
1 in ``fade_s`` while the estimator holds lock, is held for ``hold_s`` after a loss of
lock, then ramps to 0 in ``fade_s``.  Once the control suppresses a mode its content in
q_T drops toward the noise floor and the estimator's band SNR falls under its lock-off
threshold (measured on the default scenario: losses of 1-6 s); switching the damping off
then would let a destabilised mode regrow and limit-cycle in and out of lock.  While
unlocked the estimate is held as the ratio r_j = omega_hat_j / omega_nom_j(t_lock) to the
model's frequency schedule and propagated, omega_j = r_j omega_nom_j(t), so the held value
follows the burn (the schedule moves up to 0.8 %/s late in the flight) instead of going
stale.

Frequency used (why a frequency-locked loop).  Measured in closed loop (default scenario,
frozen t = 0-72 s): the estimator's locked mode-1 estimate at band SNR 9-13 dB is biased
5-9 % low, and the ratio taken from it at first lock is off by 6-14 %.  It is not a
water-bed side peak of the controlled spectrum: the closed-loop q_T PSD in band 1 peaks
+2 to +4 % from the true omega while the estimate sits on the other side, pulled by the
tilted floor of the wide band at low SNR.  Once the mode is suppressed its SNR stays below
20 dB, so an "acquire at high SNR only" rule never re-acquires.  The controller therefore
measures the residual frequency itself on its own demodulator: v = x e^{-j phi} is passed
through two narrow one-pole stages (bandwidth b_f = 0.08 omega), the lag-1 product
w[k] conj(w[k-1]) is averaged over ``fll_avg_s`` and its angle / dt is the offset
omega_true - omega of the dominant residual within +-b_f; the held ratio integrates it::

    r <- r + (dt / fll_tau_s) (arg <w[k] w*[k-1]>) / (dt omega_nom)      (after first lock)

The fixed point is the centroid of the closed-loop residual inside the narrow window,
i.e. the damped closed-loop mode.  (With the wide b = 0.5 omega baseband itself as the
discriminator the loop ran to the ratio limit: the wide window's centroid is dominated by
the floor.)  After the first lock estimator samples move the ratio (the 2 s filter) only
when locked with band SNR >= 20 dB, the estimator's 0.5 % regime.

First lock (refinement on the controller's own record).  The FLL pulls in only what lies
within its narrow window (+-b_f), so the ratio set at the first lock decides where it
rests.  Mode 1 is first locked late and at the lock threshold (band SNR 9.0-9.2 dB):
once modes 2 and 3 are controlled, the skirts of their components already damp it
(frozen loop, modes 2/3 on: mode-1 pole at 0.97 omega_1 with zeta +0.010 ... +0.014 at
t = 0-72 s, against -0.009 ... -0.014 with the autopilot alone), and the estimator's
short-window estimate there is off by -16 ... +4 % (100 runs, 10 seeds), from which the
FLL did not always recover (rest -7 ... -10 %).  A buffet-driven mode at zeta ~ 0.01 is a
line of width 2 zeta omega ~ 0.02 omega: over a long record it stands far above the floor
even where the band SNR is 9 dB (the band is ~25x wider than the line).  At a first lock
the controller therefore takes the peak of the periodogram of its own record of the
high-passed rate (the last ``refine_window_s`` = 8 s, every 4th sample, Hann window)::

    X(w) = sum_n h[n] x[4n] e^{-j w 4 n dt},   w on 101 points of w_hat (1 +- 0.25)

clipped to the midpoints to the neighbouring modes' estimates (so two close modes are not
merged), with a parabolic fit of log |X|^2 at the peak; that frequency sets the ratio.
It is the closed-loop frequency (0.97 omega_1 above); the FLL takes it the remaining few
percent once the component is on.

Two estimates close together (ridge on the joint solve).  The components of all active
modes are solved jointly so that their sum meets D(omega_k) at every active omega_k.  When
two estimates are closer than the sub-band bandwidth (b = 0.5 omega ~ 30 rad/s for modes 2
and 3), the two components' responses are nearly collinear and the exact solve asks for
large, opposite gains: measured with the nominal model at t = 70 s, omega_2 x 1.3 and
omega_3 x 0.7 (61.6 and 66.0 rad/s): |c_2|, |c_3| = 36 (2.3 and 2.0 well apart), |T| = 2.8
between modes 1 and 2 and a crossover leak |T(j omega_c)| = 1.3 (0.05 apart).  In the Monte
Carlo such runs (modes 2 and 3 dispersed to within ~10 %) cycled on the servo limits.  The
real system M x = b is therefore solved with a ridge on its column-normalized form::

    x = argmin |M x - b|^2 + r^2 sum_i |M_:i|^2 x_i^2 = (M^T M + r^2 diag(M^T M))^{-1} M^T b

r = 0.03: apart, the gains move by 0.3 % (the damping target is met to 0.3 %); at
61.6 / 66.0 rad/s they are |c| = 5.3 / 4.7 with |T(omega_k)| = 1.57 / 1.49 against
|D| = 2.08 / 1.08, the leak 0.18.  The ridge is part of the gains, so the linearized loop
(:func:`flv_ros.core.linear_loop.proposed_component_ss`) contains it.

Everything is a deterministic function of the INS samples and the EstimatorOutput fields.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from flv_ros.core.autopilot import AutopilotGains
from flv_ros.core.vehicle import PlaneModel, Servo, VehicleState

N_MODES = 3


@dataclass(frozen=True)
class ProposedDesign:
    """Tuning of the proposed vibration control (see module docstring).

    Attributes
    ----------
    target_zeta : tuple of float
        Target modal damping ratio zeta_t per mode.
    bandwidth_ratio : tuple of float
        beta_j = b_j / omega_hat_j, the sub-band low-pass bandwidth relative to the mode.
    lp_order : int
        n, the number of one-pole stages of the sub-band low-pass.
    highpass_rad_s : float
        Corner of the 2nd-order Butterworth high-pass in front of the demodulators.
    fade_s, hold_s : float
        Fade-in/out time and hold time after a loss of lock, s (inf: never fade out
        once acquired).
    zeta_gain : float
        Damping schedule: zeta_t = max(target_zeta, zeta_gain |zeta_0|) (0: off).
    zeta_credit : float
        kappa of the late-flight schedule (:func:`target_zeta_v`, module docstring
        "Damping target where the autopilot already damps the mode"):
        zeta_t = target_zeta - kappa max(zeta_0, 0) (0: off).
    ratio_tau_s : float
        Time constant of the frequency-ratio filter (s).
    snr_gate_db : float
        Band SNR below which a locked estimate does not update the ratio.
    fll_bandwidth_ratio : float
        Bandwidth (relative to omega) of the two narrow one-pole stages of the frequency
        discriminator on the demodulated rate (0: no FLL).
    fll_avg_s, fll_tau_s : float
        Averaging time of the discriminator's lag-1 product and time constant of the
        frequency-locked loop on the held ratio (module docstring, "Frequency used").
    fll_holdoff_s : float
        After a first lock the discriminator restarts empty, its first ``fll_holdoff_s``
        are ignored (the demodulation jump and the fade-in, s), and the loop listens once
        the average has filled for a further ``fll_avg_s``.
    ratio_limit : float
        The held ratio omega/omega_nom is kept in [1 - limit, 1 + limit].
    refine_window_s, refine_span, refine_decimate, refine_grid : float, float, int, int
        First-lock refinement (module docstring, "First lock"): the last ``refine_window_s``
        of the high-passed rate, every ``refine_decimate``-th sample, Hann-windowed; its
        DFT on ``refine_grid`` points over omega_hat (1 +- ``refine_span``) (clipped to the
        midpoints to the neighbouring modes' estimates); the peak, interpolated, sets the
        first-lock ratio (window 0: off).  ``refine_min_s``: a first lock on a shorter
        record is postponed (retried).
    refine_agree : float
        ... and one whose peak is more than this (relative) from the estimator's estimate
        (0: no such check).
    refine_prominence_db, refine_retry_s : float
        A first lock whose periodogram peak stands less than this above the median of the
        span is refused (no line there: module docstring, "First lock"); the next
        attempt for that mode waits ``refine_retry_s``.
    refine_every_s : float
        First locks are taken (and refined) only every ``refine_every_s`` of the record,
        so the decision does not depend on the tick at which an estimate arrived.
    resolve_tol : float
        The joint gains of a plane are re-solved only when one of its frequencies moved by
        more than this (relative) since the last solve, its active set changed, or the model
        was updated (the demodulation always uses the exact omega).
    gain_ridge : float
        r of the ridge on the joint solve (:func:`plane_gains_v`, module docstring "Two
        estimates close together"); 0: the exact solve.
    """

    # the q_T / delta balance of the buffet-driven bands (docs/vibration.md, "The q_T /
    # delta trade"): 0.05/0.04/0.022 met q_T but not delta at 72 s and q_T mode 3 by 0.03 dB
    target_zeta: tuple[float, float, float] = (0.035, 0.035, 0.024)
    # beta_3 = 1.0: mode 3's band-pass phase over the metric band (module docstring)
    bandwidth_ratio: tuple[float, float, float] = (1.0, 0.5, 1.0)
    lp_order: int = 2
    highpass_rad_s: float = 8.0
    fade_s: float = 0.5
    hold_s: float = math.inf
    zeta_gain: float = 0.0
    zeta_credit: float = 1.0
    ratio_tau_s: float = 2.0
    snr_gate_db: float = 20.0
    match_slope: bool = False
    resolve_tol: float = 2e-3
    fll_bandwidth_ratio: float = 0.08
    fll_avg_s: float = 2.0
    fll_tau_s: float = 6.0
    fll_holdoff_s: float = 1.0
    ratio_limit: float = 0.35
    gain_ridge: float = 0.03
    refine_window_s: float = 8.0
    refine_span: float = 0.25
    refine_decimate: int = 4
    refine_grid: int = 101
    refine_min_s: float = 2.0
    refine_prominence_db: float = 10.0
    refine_agree: float = 0.06
    refine_retry_s: float = 0.5
    refine_every_s: float = 0.1


DEFAULT_DESIGN = ProposedDesign()


def butter_highpass2(omega_hp: float, dt: float) -> tuple[float, float, float, float, float]:
    """2nd-order Butterworth high-pass, Tustin with prewarp at omega_hp: (b0, b1, b2, a1, a2).

    H(s) = s^2 / (s^2 + sqrt(2) w s + w^2), same as ``scipy.signal.butter(2, ..., 'high')``.
    """
    k = math.tan(0.5 * omega_hp * dt)
    r2 = math.sqrt(2.0)
    den = 1.0 + r2 * k + k * k
    b0 = 1.0 / den
    return (b0, -2.0 * b0, b0, 2.0 * (k * k - 1.0) / den, (1.0 - r2 * k + k * k) / den)


def biquad_response(coef: Sequence[float], z: complex) -> complex:
    """Frequency response of a biquad (b0, b1, b2, a1, a2) at ``z``."""
    b0, b1, b2, a1, a2 = coef
    zi = 1.0 / z
    return (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)


def zoh_servo_response(servo: Servo, omega: float, dt: float) -> complex:
    """H(j omega): servo, transport delay and the zero-order hold of the command."""
    s = 1j * omega
    wn, z = servo.omega_n, servo.zeta
    zoh = cmath.exp(-0.5 * s * dt) * (math.sin(0.5 * omega * dt) / (0.5 * omega * dt)
                                      if omega > 0 else 1.0)
    return wn * wn / (s * s + 2.0 * z * wn * s + wn * wn) * cmath.exp(-s * servo.delay_s) * zoh


def modal_gain(
    model: PlaneModel, servo: Servo, gains: AutopilotGains, j: int, omega_hat: float,
    *, dt: float, design: ProposedDesign = DEFAULT_DESIGN,
) -> complex:
    """Complex gain c_j of mode ``j`` at the estimate ``omega_hat`` (module docstring)."""
    s = 1j * omega_hat
    h = zoh_servo_response(servo, omega_hat, dt)
    a1, a2, a3, a4 = model.tf_coefficients
    g_r = h * (a1 * s + a2) / (s * s + a3 * s + a4)
    residue = model.sigma[j] * model.kf[j] * h
    f_eff = 2.0 * omega_hat * (design.target_zeta[j] - model.zeta[j]) / residue
    f_tot = f_eff / (1.0 + f_eff * g_r)
    c_over_s = gains.k_q + gains.k_theta / s
    hp = biquad_response(butter_highpass2(design.highpass_rad_s, dt), cmath.exp(s * dt))
    return (f_tot + c_over_s) / hp


def lowpass_coefficient(j: int, omega_hat: float, dt: float, design: ProposedDesign) -> float:
    """a_j = 1 - exp(-b_j dt) of the one-pole stages, b_j = beta_j omega_hat."""
    return 1.0 - math.exp(-design.bandwidth_ratio[j] * omega_hat * dt)


def component_response(c: complex, omega_hat: float, a: float, n: int, hp: Sequence[float],
                       omega: float, dt: float) -> complex:
    """T_j(e^{j omega dt}) of one component at frozen omega_hat (module docstring)."""
    z = cmath.exp(1j * omega * dt)

    def lp(zz: complex) -> complex:
        return (a / (1.0 - (1.0 - a) / zz)) ** n

    return biquad_response(hp, z) * (c * lp(z * cmath.exp(-1j * omega_hat * dt))
                                     + c.conjugate() * lp(z * cmath.exp(1j * omega_hat * dt)))


def crossover_correction(leak: complex, omega_c: float) -> tuple[float, float]:
    """(dK_theta, dK_q) that keep L(j omega_c) of the rigid design: dK_q + dK_theta/(j w_c)
    = T(j w_c), i.e. dK_q = Re T, dK_theta = -w_c Im T (module docstring)."""
    return -omega_c * leak.imag, leak.real


class ProposedPlane:
    """Streaming proposed vibration control of one plane (module docstring)."""

    def __init__(self, rate_hz: float, design: ProposedDesign = DEFAULT_DESIGN,
                 crossover_rad_s: float = 2.5):
        self.omega_c = float(crossover_rad_s)
        self.dt = 1.0 / rate_hz
        self.design = design
        self.hp = butter_highpass2(design.highpass_rad_s, self.dt)
        self.model: PlaneModel | None = None
        self.servo: Servo | None = None
        self.gains: AutopilotGains | None = None
        self._ma: ModelArrays | None = None
        self.reset()

    def reset(self) -> None:
        self._h1 = 0.0
        self._h2 = 0.0
        n = self.design.lp_order
        self._y = np.zeros((n, N_MODES), dtype=complex)
        self._phi = np.zeros(N_MODES)
        self._alpha = np.zeros(N_MODES)
        self._hold = np.zeros(N_MODES)
        self._ratio = np.full(N_MODES, np.nan)  # omega_hat / nominal (nan: never locked)
        self._fw = np.zeros((3, N_MODES), dtype=complex)  # FLL: 2 narrow stages, previous
        self._fr = np.zeros(N_MODES, dtype=complex)  # FLL: averaged lag-1 product
        self._buf = np.zeros(refine_buffer_len(self.design, self.dt))  # x history, ring
        self._bi = 0  # samples written to the ring so far
        self._retry = np.zeros(N_MODES)  # wait before the next first-lock attempt, s
        self._fll_wait = np.zeros(N_MODES)  # FLL hold-off left after the first lock, s
        self._cache: tuple | None = None
        self.last_components = [0.0] * N_MODES
        self.omega_used = np.full(N_MODES, np.nan)
        self.gain_correction = (0.0, 0.0)

    def update_model(self, model: PlaneModel, servo: Servo, gains: AutopilotGains) -> None:
        self.model, self.servo, self.gains = model, servo, gains
        self._ma = ModelArrays.one(model, gains)
        self._nominal = np.asarray(model.omega, dtype=float)
        self._cache = None

    def step(self, rate: float, estimate: Any | None) -> float:
        """Vibration-cancelling component (rad) answering the INS rate ``rate`` (rad/s)."""
        b0, b1, b2, a1, a2 = self.hp
        x = b0 * rate + self._h1
        self._h1 = b1 * rate - a1 * x + self._h2
        self._h2 = b2 * rate - a2 * x
        if estimate is None or self.model is None:
            record_rate(self, x)  # the record runs on every tick, estimate or not
            self.last_components = [0.0] * N_MODES
            self.gain_correction = (0.0, 0.0)
            return 0.0
        snr = getattr(estimate, "snr_db", None)  # absent: every locked sample passes the gate
        snr = np.full(N_MODES, np.inf) if snr is None else np.asarray(snr, dtype=float)
        total, dkt, dkq, comps = proposed_tick(self, x, np.asarray(estimate.omega_hat, float),
                                               np.asarray(estimate.lock, bool), snr)
        self.last_components = [float(v) for v in comps]
        self.gain_correction = (float(dkt), float(dkq))
        return float(total)


def proposed_tick(st: Any, x: np.ndarray | float, w_hat: np.ndarray, lock: np.ndarray,
                  snr: np.ndarray):
    """One tick of the proposed control on arrays (..., 3) (scalar plane and batch).

    ``st`` carries design, dt, omega_c, servo, _ma, _nominal and the state arrays
    _ratio, _alpha, _hold, _phi, _y, _cache; ``x`` is the high-passed rate (...).
    Returns (total, dK_theta, dK_q, components).
    """
    d = st.design
    dt = st.dt
    step_alpha = dt / d.fade_s if d.fade_s > 0 else 1.0
    nominal = st._nominal
    ratio = st._ratio
    meas = w_hat / nominal
    first = lock & np.isnan(ratio)
    if st._buf.shape[-1]:
        record_rate(st, x)
        # first-lock decisions only on a fixed grid of the record (every refine_every_s):
        # they then do not depend on the tick an estimate arrived at (a real-time
        # controller holds the estimate one tick older than in lockstep)
        grid = max(1, int(round(d.refine_every_s / dt)))
        first = first & (st._retry <= 0.5 * dt) & (st._bi % grid == 0)
        st._retry = np.maximum(st._retry - dt, 0.0)
        if np.any(first):
            w_ref, line = refine_first_lock(st, w_hat, first)
            st._retry = np.where(first & ~line, d.refine_retry_s, st._retry)
            first = first & line
            meas = np.where(first, w_ref / nominal, meas)
    good = lock & (snr >= d.snr_gate_db) & ~first
    k = dt / d.ratio_tau_s if d.ratio_tau_s > 0 else 1.0
    fll_on = d.fll_bandwidth_ratio > 0.0
    if fll_on:
        kf = dt / d.fll_tau_s
        listening = (st._alpha > 0.0) & (st._fll_wait <= 0.0)
        step = np.where(listening, kf * (np.angle(st._fr) / dt) / nominal, 0.0)
        held = np.clip(ratio + step, 1.0 - d.ratio_limit, 1.0 + d.ratio_limit)
    else:
        held = ratio
    ratio = np.where(first, meas, np.where(good, ratio + k * (meas - ratio), held))
    acquired = ~np.isnan(ratio)
    # the demodulation jumps to the first-lock frequency and the component fades in:
    # the discriminator restarts empty and is not listened to until both have settled
    fll_wait = np.where(first, d.fll_holdoff_s + d.fll_avg_s, np.maximum(st._fll_wait - dt, 0.0))
    st._fll_wait = fll_wait
    hold = np.where(lock, d.hold_s, np.where(st._hold > 0.0, st._hold - dt, st._hold))
    alpha = np.where(lock | (acquired & (st._hold > 0.0)),
                     np.minimum(1.0, st._alpha + step_alpha),
                     np.maximum(0.0, st._alpha - step_alpha))
    alpha = np.where(acquired, alpha, 0.0)
    omega = np.where(acquired, ratio * nominal, w_hat)
    st._ratio, st._alpha, st._hold = ratio, alpha, hold
    c, a, leak = _gains_cached(st, omega, acquired)
    lt = alpha * leak
    leak_total = ((0j + lt[..., 0]) + lt[..., 1]) + lt[..., 2]
    phi = st._phi + omega * dt
    phi = np.where(phi > math.pi, phi - 2.0 * math.pi, phi)
    st._phi = phi
    rot = np.cos(phi) + 1j * np.sin(phi)
    v = np.asarray(x)[..., None] * rot.conj()
    if fll_on:
        # narrow discriminator around omega: the baseband rotates at omega_true - omega
        fw = st._fw
        fw[:, first] = 0.0
        af = 1.0 - np.exp(-d.fll_bandwidth_ratio * omega * dt)
        fw[0] = fw[0] + af * (v - fw[0])
        w2 = fw[1] + af * (fw[0] - fw[1])
        ka = dt / d.fll_avg_s
        st._fr = np.where(acquired & (fll_wait <= d.fll_avg_s),
                          st._fr + ka * (w2 * fw[2].conj() - st._fr), 0.0)
        fw[1] = w2
        fw[2] = w2
    ys = st._y
    for i in range(ys.shape[0]):
        ys[i] = ys[i] + a * (v - ys[i])
        v = ys[i]
    acc = 0j
    for i, s in enumerate(gain_stages(d)):
        acc = acc + c[..., i] * ys[s - 1]
    u = alpha * (2.0 * acc * rot).real
    total = ((0.0 + u[..., 0]) + u[..., 1]) + u[..., 2]
    st.omega_used = omega
    return total, -st.omega_c * leak_total.imag, leak_total.real, u


def record_rate(st: Any, x: np.ndarray | float) -> None:
    """Append the high-passed rate ``x`` to the ring the first-lock refinement reads."""
    n = st._buf.shape[-1]
    if n:
        st._buf[..., st._bi % n] = x
        st._bi += 1


def refine_buffer_len(design: ProposedDesign, dt: float) -> int:
    """Length of the ring of high-passed rate samples the first-lock refinement reads."""
    return int(round(design.refine_window_s / dt)) if design.refine_window_s > 0 else 0


def refine_first_lock(st: Any, w_hat: np.ndarray,
                      first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Refined frequencies (rad/s) of the modes at a first lock (``first``), w_hat elsewhere,
    and whether each stands as a line (peak >= ``refine_prominence_db`` over the median).

    The peak of |X(omega)|^2, X = DFT of the Hann-windowed, decimated ring of the
    high-passed rate, on a grid of step 2 span / (refine_grid - 1) relative to the model's
    frequency, over w_hat (1 +- span) clipped to the midpoints to the neighbouring
    estimates, with parabolic interpolation of log |X|^2 (module docstring,
    "First lock").  A record shorter than ``refine_min_s`` postpones the lock.
    """
    d = st.design
    buf = st._buf
    n = buf.shape[-1]
    out = np.array(w_hat, dtype=float, copy=True)
    line = np.ones(np.shape(first), dtype=bool)
    if st._bi * st.dt < d.refine_min_s:  # too short a record: not yet
        line[...] = False
        return out, line
    prominence = 10.0 ** (0.1 * d.refine_prominence_db)
    # samples oldest -> newest, decimated (keeping the newest) so the refinement is cheap
    start = st._bi % n if st._bi >= n else 0
    order = ((np.arange(min(st._bi, n)) + start) % n)[::-1][:: d.refine_decimate][::-1]
    tt = np.arange(order.size) * (d.refine_decimate * st.dt)
    win = np.hanning(order.size)
    for idx in zip(*np.nonzero(first), strict=True):
        lead, j = idx[:-1], idx[-1]
        xs = buf[lead][order] * win
        w0 = float(w_hat[idx])
        lo, hi = w0 * (1.0 - d.refine_span), w0 * (1.0 + d.refine_span)
        row = w_hat[lead]
        if j > 0:
            lo = max(lo, 0.5 * (w0 + float(row[j - 1])))
        if j + 1 < row.shape[-1]:
            hi = min(hi, 0.5 * (w0 + float(row[j + 1])))
        if not hi > lo:
            continue
        # the grid is anchored on the model's frequency, not on w0, so an estimate one
        # tick older picks the same points (and the same interpolated peak)
        wn = float(np.broadcast_to(st._nominal, np.shape(w_hat))[idx])
        step = 2.0 * d.refine_span / (d.refine_grid - 1)
        grid = wn * (1.0 + step * np.arange(math.ceil((lo / wn - 1.0) / step),
                                            math.floor((hi / wn - 1.0) / step) + 1))
        if grid.size < 3:
            continue
        p = np.abs(np.exp(-1j * np.outer(grid, tt)) @ xs) ** 2
        i = int(np.argmax(p))
        if p[i] < prominence * np.median(p):
            line[idx] = False
            continue
        w = grid[i]
        if d.refine_agree > 0.0 and abs(w / w0 - 1.0) > d.refine_agree:
            line[idx] = False  # the record and the estimator disagree: wait for more
            continue
        if 0 < i < grid.size - 1:
            l0, l1, l2 = np.log(p[i - 1:i + 2] + 1e-300)
            den = l0 - 2.0 * l1 + l2
            if den < 0.0:
                w = w + 0.5 * (l0 - l2) / den * (grid[1] - grid[0])
        out[idx] = w
    return out, line


def _gains_cached(st: Any, omega: np.ndarray, acquired: np.ndarray):
    """Joint gains, re-solved only for the planes (rows) whose active set changed or one of
    whose frequencies moved by more than ``resolve_tol`` (relative) since their last solve
    (``st._cache = None`` after a model update forces every row).  The demodulation uses
    the exact omega; the gains are those of omega_g, |omega/omega_g - 1| <= resolve_tol."""
    d = st.design
    cache = st._cache
    if cache is None:
        c, a, leak = plane_gains_v(st._ma, st.servo, omega, acquired, st.dt, d, st.omega_c)
        st._cache = (omega.copy(), acquired.copy(), c, a, leak)
        return c, a, leak
    og, ag, c, a, leak = cache
    moved = np.any((acquired != ag) | (np.abs(omega - og) > d.resolve_tol * og), axis=-1)
    if not np.any(moved):
        return c, a, leak
    if omega.ndim == 1:
        c, a, leak = plane_gains_v(st._ma, st.servo, omega, acquired, st.dt, d, st.omega_c)
        st._cache = (omega.copy(), acquired.copy(), c, a, leak)
        return c, a, leak
    idx = np.nonzero(moved)
    lead = omega.shape[:-1]
    ma = st._ma
    sub = ModelArrays(*(_rows(f, lead, idx)
                        for f in (ma.sigma, ma.kf, ma.zeta, ma.tf, ma.k_q, ma.k_theta)))
    cs, as_, ls = plane_gains_v(sub, st.servo, omega[idx], acquired[idx], st.dt, d, st.omega_c)
    og, ag, c, a, leak = og.copy(), ag.copy(), c.copy(), a.copy(), leak.copy()
    og[idx], ag[idx], c[idx], a[idx], leak[idx] = omega[idx], acquired[idx], cs, as_, ls
    st._cache = (og, ag, c, a, leak)
    return c, a, leak


def _rows(f: np.ndarray, lead: tuple, idx: tuple) -> np.ndarray:
    """Rows ``idx`` of a per-plane model field broadcast to the lead shape (..., planes)."""
    trail = f.shape[1:] if f.ndim >= 2 else ()
    return np.broadcast_to(f, lead + trail)[idx]


def plane_models(state: VehicleState) -> tuple[PlaneModel, PlaneModel]:
    """(pitch, yaw) frozen-time models."""
    return state.pitch, state.yaw


def fixed_frame_realization(
    c: complex, omega_hat: float, a: float, n: int, dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Real discrete state space (A, B, C, D) of x -> Re{c zhat} at frozen omega_hat.

    In the fixed frame s_i = y_i e^{j phi}: s_i[k] = (1 - a) e^{j omega dt} s_i[k-1]
    + a s_{i-1}[k], s_0 = x, and the output is Re{2 c s_n[k]}.  States are
    (Re s_1, Im s_1, ..., Re s_n, Im s_n) of the previous tick; the output at tick k uses
    s_n[k], hence a direct term.
    """
    p = (1.0 - a) * cmath.exp(1j * omega_hat * dt)
    R = np.array([[p.real, -p.imag], [p.imag, p.real]])
    A = np.zeros((2 * n, 2 * n))
    B = np.zeros((2 * n, 1))
    # s_i[k] = R s_i[k-1] + a s_{i-1}[k];  s_{i-1}[k] = R s_{i-1}[k-1] + a s_{i-2}[k] ...
    # expand: s_i[k] = sum_{m<=i} a^{i-m} R s_m[k-1] (m >= 1) + a^i x[k]
    for i in range(n):
        for m in range(i + 1):
            A[2 * i:2 * i + 2, 2 * m:2 * m + 2] = a ** (i - m) * R
        B[2 * i, 0] = a ** (i + 1)
    cc = 2.0 * c
    C = np.zeros((1, 2 * n))
    C[0, 2 * (n - 1)] = cc.real
    C[0, 2 * (n - 1) + 1] = -cc.imag
    # state xi[k] = s[k-1]: xi[k+1] = A xi[k] + B x[k], output Re{2c s_n[k]} = C (A xi + B x)
    return A, B, C @ A, C @ B


# ---------------------------------------------------------------------- joint design (v2)
@dataclass(frozen=True)
class ModelArrays:
    """The model data the gains need, as arrays broadcastable against omega (..., 3)."""

    sigma: np.ndarray  # (..., 3)
    kf: np.ndarray  # (..., 3)
    zeta: np.ndarray  # (..., 3)
    tf: np.ndarray  # (..., 1, 4): a1, a2, a3, a4
    k_q: np.ndarray  # (..., 1)
    k_theta: np.ndarray  # (..., 1)

    @staticmethod
    def of(models: Sequence[PlaneModel], gains: Sequence[AutopilotGains]) -> ModelArrays:
        """Stack of planes (P, 3) from sequences of models and gains."""
        return ModelArrays(
            sigma=np.array([m.sigma for m in models], dtype=float),
            kf=np.array([m.kf for m in models], dtype=float),
            zeta=np.array([m.zeta for m in models], dtype=float),
            tf=np.array([m.tf_coefficients for m in models], dtype=float)[:, None, :],
            k_q=np.array([g.k_q for g in gains], dtype=float)[:, None],
            k_theta=np.array([g.k_theta for g in gains], dtype=float)[:, None],
        )

    @staticmethod
    def one(model: PlaneModel, gains: AutopilotGains) -> ModelArrays:
        m = ModelArrays.of([model], [gains])
        return ModelArrays(m.sigma[0], m.kf[0], m.zeta[0], m.tf[0], m.k_q[0], m.k_theta[0])


def servo_response_v(servo: Servo, omega: np.ndarray, dt: float) -> np.ndarray:
    """Vectorized :func:`zoh_servo_response` (omega > 0)."""
    s = 1j * omega
    wn, zs = servo.omega_n, servo.zeta
    half = 0.5 * omega * dt
    zoh = np.exp(-0.5 * s * dt) * (np.sin(half) / half)
    return wn * wn / (s * s + 2.0 * zs * wn * s + wn * wn) * np.exp(-s * servo.delay_s) * zoh


def rigid_reaction_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float):
    """(residue sigma K f H, G_r = H (a1 s + a2)/(s^2 + a3 s + a4), C/s) at omega."""
    s = 1j * omega
    h = servo_response_v(servo, omega, dt)
    a1, a2, a3, a4 = (ma.tf[..., i] for i in range(4))
    g_r = h * (a1 * s + a2) / (s * s + a3 * s + a4)
    return ma.sigma * ma.kf * h, g_r, ma.k_q + ma.k_theta / s


def autopilot_damping_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float
                        ) -> np.ndarray:
    """First-order modal damping with the rigid autopilot alone (mode ``none``)::

        zeta_0 = zeta + Re{sigma K f H F0_eff} / (2 omega),  F0 = -C/s,
        F0_eff = F0 / (1 - F0 G_r)
    """
    residue, g_r, c_over_s = rigid_reaction_v(ma, servo, omega, dt)
    f0 = -c_over_s
    return ma.zeta + (residue * f0 / (1.0 - f0 * g_r)).real / (2.0 * omega)


def target_zeta_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float,
                  design: ProposedDesign) -> np.ndarray:
    """Scheduled target damping per mode (module docstring, "Damping target where the
    autopilot already damps the mode")::

        zeta_t = zeta_floor - kappa max(zeta_0, 0)     (kappa = ``zeta_credit``)
        zeta_t = max(zeta_t, zeta_gain * zeta_0)       (only if zeta_gain > 0)

    zeta_floor = ``target_zeta``, zeta_0 the autopilot-only damping
    (:func:`autopilot_damping_v`) at ``omega``.
    """
    floor = np.asarray(design.target_zeta, dtype=float)
    if design.zeta_gain <= 0.0 and design.zeta_credit <= 0.0:
        return np.broadcast_to(floor, np.shape(omega)).copy()
    z0 = autopilot_damping_v(ma, servo, omega, dt)
    zt = floor - design.zeta_credit * np.maximum(z0, 0.0)
    if design.zeta_gain > 0.0:
        zt = np.maximum(zt, design.zeta_gain * z0)
    return zt


def _lp(a: np.ndarray, n: int, z: np.ndarray) -> np.ndarray:
    return (a / (1.0 - (1.0 - a) / z)) ** n


def desired_feedback_v(ma: ModelArrays, servo: Servo, omega: np.ndarray, dt: float,
                       design: ProposedDesign) -> np.ndarray:
    """D(omega): the vibration feedback (q_T -> u, on top of the rigid law) that cancels the
    autopilot's reaction and injects the target damping of a mode at ``omega``::

        D = F_eff / (1 + F_eff G_r) + C/s,   F_eff = 2 omega (zeta_t - zeta) / (sigma K f H)
    """
    residue, g_r, c_over_s = rigid_reaction_v(ma, servo, omega, dt)
    zt = target_zeta_v(ma, servo, omega, dt, design)
    f_eff = 2.0 * omega * (zt - ma.zeta) / residue
    return f_eff / (1.0 + f_eff * g_r) + c_over_s


SLOPE_STEP = 1e-4  # relative step of the central differences in omega


def gain_stages(design: ProposedDesign) -> tuple[int, ...]:
    """The low-pass stages whose outputs carry a gain: (n,), or (n-1, n) with slope matching."""
    n = design.lp_order
    return (n - 1, n) if design.match_slope and n >= 2 else (n,)


def plane_gains_v(
    ma: ModelArrays, servo: Servo, omega: np.ndarray, active: np.ndarray, dt: float,
    design: ProposedDesign, omega_c: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Joint complex gains of the active components: (c (..., 3, S), a (..., 3), leak (..., 3)).

    Component j is u_j = Re{2 e^{j phi_j} sum_s c_js y_js}, y_js the output of low-pass
    stage s (:func:`gain_stages`), so at a frequency w it is::

        T_j(w) = HP(z) sum_s [c_js LP_j(z e^{-j w_j dt})^s + conj(c_js) LP_j(z e^{+j w_j dt})^s]

    At every active estimate w_k the sum of the active components must equal the desired
    feedback D(w_k) (:func:`desired_feedback_v`) and, with slope matching (S = 2), also
    its slope dD/dw (module docstring, "Joint, slope-matched design")::

        sum_j T_j(w_k) = D(w_k),   sum_j T_j'(w_k) = D'(w_k)

    a real-linear system M x = b of size 2 S |A| (inactive rows/columns: identity, c = 0).
    With ``design.gain_ridge`` = r > 0 it is solved in the ridge sense, on the
    column-normalized system (module docstring, "Two estimates close together")::

        x = (M^T M + r^2 diag(M^T M))^{-1} M^T b
    Slopes are central differences with step SLOPE_STEP w_k.  ``leak`` is each component's
    response at the design crossover omega_c.
    """
    omega = np.asarray(omega, dtype=float)
    active = np.asarray(active, dtype=bool)
    stages = gain_stages(design)
    S = len(stages)
    beta = np.asarray(design.bandwidth_ratio, dtype=float)
    a = 1.0 - np.exp(-beta * omega * dt)
    hpc = butter_highpass2(design.highpass_rad_s, dt)
    rot = np.exp(1j * omega * dt)  # demodulation rotation of component j
    aj = a[..., None, :]
    rj = rot[..., None, :]

    def basis(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(plus, minus)[..., k, j, s] at the frequencies w (..., 3) indexed by k."""
        z = np.exp(1j * w * dt)[..., :, None]
        hp = biquad_response_v(hpc, z)
        lp_p = a[..., None, :] / (1.0 - (1.0 - aj) * rj / z)
        lp_m = a[..., None, :] / (1.0 - (1.0 - aj) / (rj * z))
        return (np.stack([hp * lp_p ** s for s in stages], axis=-1),
                np.stack([hp * lp_m ** s for s in stages], axis=-1))

    rows_p, rows_m, rhs = [], [], []
    p0, m0 = basis(omega)
    rows_p.append(p0)
    rows_m.append(m0)
    rhs.append(desired_feedback_v(ma, servo, omega, dt, design))
    if S == 2:
        h = SLOPE_STEP * omega
        pp, mp = basis(omega + h)
        pm, mm = basis(omega - h)
        scale = (omega / (2.0 * h))[..., :, None, None]  # omega d/d omega
        rows_p.append((pp - pm) * scale)
        rows_m.append((mp - mm) * scale)
        dp = desired_feedback_v(ma, servo, omega + h, dt, design)
        dm = desired_feedback_v(ma, servo, omega - h, dt, design)
        rhs.append((dp - dm) * (omega / (2.0 * h)))
    shape = omega.shape[:-1]
    nu = 2 * 3 * S
    A = np.zeros(shape + (nu, nu))
    b = np.zeros(shape + (nu,))
    # row index (k, e, re/im) -> 2 (S k + e) + r; column (j, s, re/im) -> 2 (S j + s) + r
    for e in range(S):
        p = rows_p[e].reshape(shape + (3, 3 * S))  # [k, (j, s)]
        m = rows_m[e].reshape(shape + (3, 3 * S))
        sp, sm = p + m, p - m
        r0 = 2 * e
        A[..., r0::2 * S, 0::2] = sp.real
        A[..., r0::2 * S, 1::2] = -sm.imag
        A[..., r0 + 1::2 * S, 0::2] = sp.imag
        A[..., r0 + 1::2 * S, 1::2] = sm.real
        b[..., r0::2 * S] = rhs[e].real
        b[..., r0 + 1::2 * S] = rhs[e].imag
    act = np.repeat(active, 2 * S, axis=-1)  # (..., nu)
    keep = act[..., :, None] & act[..., None, :]
    eye = np.broadcast_to(np.eye(nu), A.shape)
    A = np.where(keep, A, np.where(act[..., :, None], 0.0, eye))
    b = np.where(act, b, 0.0)
    if design.gain_ridge > 0.0:
        # ridge on the column-normalized system: min |A x - b|^2 + r^2 sum_i |A_:i|^2 x_i^2
        At = np.swapaxes(A, -1, -2)
        N = At @ A
        diag = np.diagonal(N, axis1=-2, axis2=-1)
        N = N + design.gain_ridge**2 * diag[..., None, :] * np.eye(nu)
        x = np.linalg.solve(N, (At @ b[..., None]))[..., 0]
    else:
        x = np.linalg.solve(A, b[..., None])[..., 0]
    c = (x[..., 0::2] + 1j * x[..., 1::2]).reshape(shape + (3, S))
    zc = complex(math.cos(omega_c * dt), math.sin(omega_c * dt))
    lpc_p = a / (1.0 - (1.0 - a) * rot / zc)
    lpc_m = a / (1.0 - (1.0 - a) / (rot * zc))
    leak = biquad_response(hpc, zc) * sum(
        c[..., i] * lpc_p ** s + c[..., i].conj() * lpc_m ** s for i, s in enumerate(stages))
    return c, a, leak


def biquad_response_v(coef: Sequence[float], z: np.ndarray) -> np.ndarray:
    b0, b1, b2, a1, a2 = coef
    zi = 1.0 / z
    return (b0 + b1 * zi + b2 * zi * zi) / (1.0 + a1 * zi + a2 * zi * zi)


def fixed_frame_realization_stages(
    cs: Sequence[complex], stages: Sequence[int], omega_hat: float, a: float, n: int, dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`fixed_frame_realization` with the output Re{2 sum_s c_s s_s[k]} over the
    given stages (1-based)."""
    A, B, _, _ = fixed_frame_realization(1.0, omega_hat, a, n, dt)
    C = np.zeros((1, 2 * n))
    for c, st in zip(cs, stages, strict=True):
        cc = 2.0 * complex(c)
        C[0, 2 * (st - 1)] += cc.real
        C[0, 2 * (st - 1) + 1] += -cc.imag
    return A, B, C @ A, C @ B
