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
phase n atan(d omega / b_j): with beta = b_j/omega = 0.25 and n = 2 a 5 % error costs
~22 deg, the damping stays > 90 % of the target.  A Bodson-type integral AFC, by contrast,
needs the phase of P_j(j omega_hat) itself, which swings by 180 deg within +-zeta omega.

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
        Fade-in/out time and hold time after a loss of lock, s.
    """

    target_zeta: tuple[float, float, float] = (0.05, 0.04, 0.022)
    bandwidth_ratio: tuple[float, float, float] = (0.25, 0.25, 0.25)
    lp_order: int = 2
    highpass_rad_s: float = 8.0
    fade_s: float = 0.5
    hold_s: float = 10.0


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
        self.reset()

    def reset(self) -> None:
        self._h1 = 0.0
        self._h2 = 0.0
        n = self.design.lp_order
        self._y = [[0j] * n for _ in range(N_MODES)]
        self._phi = [0.0] * N_MODES
        self._alpha = [0.0] * N_MODES
        self._hold = [0.0] * N_MODES
        self._omega = [float("nan")] * N_MODES  # last locked omega_hat / nominal (nan: never)
        self._cache: list[tuple[float, complex, float, complex] | None] = [None] * N_MODES
        self.last_components = [0.0] * N_MODES
        self.gain_correction = (0.0, 0.0)

    def update_model(self, model: PlaneModel, servo: Servo, gains: AutopilotGains) -> None:
        self.model, self.servo, self.gains = model, servo, gains
        self._cache = [None] * N_MODES

    def _gain(self, j: int, omega: float) -> tuple[complex, float, complex]:
        cached = self._cache[j]
        if cached is not None and cached[0] == omega:
            return cached[1], cached[2], cached[3]
        c = modal_gain(self.model, self.servo, self.gains, j, omega, dt=self.dt,
                       design=self.design)
        a = lowpass_coefficient(j, omega, self.dt, self.design)
        leak = component_response(c, omega, a, self.design.lp_order, self.hp, self.omega_c,
                                  self.dt)
        self._cache[j] = (omega, c, a, leak)
        return c, a, leak

    def step(self, rate: float, estimate: Any | None) -> float:
        """Vibration-cancelling component (rad) answering the INS rate ``rate`` (rad/s)."""
        b0, b1, b2, a1, a2 = self.hp
        x = b0 * rate + self._h1
        self._h1 = b1 * rate - a1 * x + self._h2
        self._h2 = b2 * rate - a2 * x
        if estimate is None or self.model is None:
            self.last_components = [0.0] * N_MODES
            self.gain_correction = (0.0, 0.0)
            return 0.0
        d = self.design
        dt = self.dt
        step_alpha = dt / d.fade_s if d.fade_s > 0 else 1.0
        total = 0.0
        leak_total = 0j
        for j in range(N_MODES):
            locked = bool(estimate.lock[j])
            nominal = float(self.model.omega[j])
            if locked:
                omega = float(estimate.omega_hat[j])
                self._omega[j] = omega / nominal  # held as a ratio to the model schedule
                self._alpha[j] = min(1.0, self._alpha[j] + step_alpha)
                self._hold[j] = d.hold_s
            else:
                if self._hold[j] > 0.0:
                    self._hold[j] -= dt
                else:
                    self._alpha[j] = max(0.0, self._alpha[j] - step_alpha)
                ratio = self._omega[j]
                # never locked: demodulate at the estimator's (nominal) value
                omega = float(estimate.omega_hat[j]) if ratio != ratio else ratio * nominal
            c, a, leak = self._gain(j, omega)
            leak_total += self._alpha[j] * leak
            phi = self._phi[j] + omega * dt
            if phi > math.pi:
                phi -= 2.0 * math.pi
            self._phi[j] = phi
            rot = complex(math.cos(phi), math.sin(phi))
            v = x * rot.conjugate()
            ys = self._y[j]
            for i in range(len(ys)):
                ys[i] += a * (v - ys[i])
                v = ys[i]
            u = self._alpha[j] * (c * (2.0 * v * rot)).real
            self.last_components[j] = u
            total += u
        self.gain_correction = crossover_correction(leak_total, self.omega_c)
        return total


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
