r"""Proposed vibration control: the law, the choice of its gains, and its tuning.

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

so at frozen ``omega_hat`` the map q_T -> u_j is the LTI band-pass (exact, discrete;
:mod:`flv_ros.core.vibration.lti`)::

    T_j(z) = HP(z) [c_j LP_j(z e^{-j omega_hat dt}) + conj(c_j) LP_j(z e^{+j omega_hat dt})]
    LP_j(z) = (a_j / (1 - (1 - a_j) z^-1))^n,   LP_j(1) = 1,   b_j = beta_j omega_hat_j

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
C/(j omega) that destabilises the modes near max-q) and (ii) injects the damping.  The
gains of all active modes are solved jointly (:mod:`flv_ros.core.vibration.gains`).

Why a model phase and a wide band-pass: the phase of the residue sigma K f H(j omega)
changes slowly with omega (servo, delay, ZOH), so an error in omega_hat rotates the
injected damping by a few degrees, plus the band-pass phase n atan(d omega / b_j)
(2 atan(0.15 / beta) at the edge of a +-15 % band, n = 2).  ``bandwidth_ratio`` beta_j is
therefore wide (1.0 on modes 1 and 3, 0.5 on mode 2, where the neighbours are closer).
A Bodson-type integral AFC, by contrast, needs the phase of P_j(j omega_hat) itself,
which swings by 180 deg within +-zeta omega.

Damping target where the autopilot already damps the mode.  With the rigid law alone
(mode ``none``) the first-order modal damping is (:func:`~flv_ros.core.vibration.gains.
autopilot_damping_v`, from the same model, servo and gains as c_j, at the frequency in
use omega_hat_j)::

    zeta_0,j = zeta_j + Re{sigma K f H F0_eff} / (2 omega),  F0 = -C/s,  F0_eff = F0/(1 - F0 G_r)

Early in the flight zeta_0 < 0 (the autopilot destabilises the bending) and the target
``target_zeta`` sets the q_T / delta balance.  Late in the flight zeta_0 > 0: the
suppression against ``none`` is bounded by the buffet front (docs/vibration.md), and
every extra unit of injected damping costs delta content and frequency-error
sensitivity (the component's gain grows with omega_hat (zeta_t - zeta)).  The target is
therefore credited with the damping the autopilot already supplies::

    zeta_t,j = zeta_t,j^0 - kappa max(zeta_0,j, 0),     kappa = ``zeta_credit``

continuous at zeta_0 = 0, identical to the fixed target wherever ``none`` is undamped, and
never below zeta_0 while zeta_0 <= zeta_t^0 / 2.

Rigid crossover: T_j(j omega_c) with omega_c ~ 2.5 rad/s is attenuated by the band-pass
(|LP(j(omega_c - omega_j))| ~ (b_j/(omega_j - omega_c))^n) and by the high-pass
(|HP(j omega_c)| ~ (omega_c/omega_hp)^2), to |T(j omega_c)| ~ 1e-2.  The remaining leak
is known exactly at frozen omega_hat, so the rigid gains are corrected so that the rigid
loop's value at the design crossover is unchanged: with T_c = sum_j alpha_j T_j(e^{j
omega_c dt}) the law becomes delta = (K_theta + dK_theta)(theta_c - theta_T)
- (K_q + dK_q) q_T + sum_j u_j with::

    dK_q + dK_theta / (j omega_c) = T_c   =>   dK_q = Re T_c,  dK_theta = -omega_c Im T_c

(theta_T is the integral of q_T, so -dK_theta/s - dK_q cancels T_c at omega_c: the same
"two real gains meet one complex condition" as the autopilot's own design rule).
:mod:`flv_ros.core.analysis` computes the exact phase-margin cost.

Lock, hold and one tick: :mod:`flv_ros.core.vibration.runtime`; the frequency the
components act at is the estimator's tracked frequency (:mod:`flv_ros.core.subband.tracker`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

N_MODES = 3


@dataclass(frozen=True)
class ProposedDesign:
    """Tuning of the proposed vibration control (see the module docstrings).

    Attributes
    ----------
    target_zeta : tuple of float
        Target modal damping ratio zeta_t^0 per mode.
    bandwidth_ratio : tuple of float
        beta_j = b_j / omega_hat_j, the sub-band low-pass bandwidth relative to the mode.
    lp_order : int
        n, the number of one-pole stages of the sub-band low-pass.
    highpass_rad_s : float
        Corner of the 2nd-order Butterworth high-pass in front of the demodulators, rad/s.
    fade_s, hold_s : float
        Fade-in/out time and hold time after a loss of lock, s (inf: never fade out
        once acquired).
    zeta_credit : float
        kappa of the late-flight schedule (:func:`~flv_ros.core.vibration.gains.
        target_zeta_v`): zeta_t = target_zeta - kappa max(zeta_0, 0) (0: off).
    resolve_tol : float
        The joint gains of a plane are re-solved only when one of its frequencies moved by
        more than this (relative) since the last solve, its active set changed, or the model
        was updated (the demodulation always uses the exact omega).
    gain_ridge : float
        r of the ridge on the joint solve (:func:`~flv_ros.core.vibration.gains.
        plane_gains_v`, "Two estimates close together"); 0: the exact solve.
    """

    # the q_T / delta balance of the buffet-driven bands (docs/vibration.md, "Why: the
    # q_T / delta trade, and what no controller can beat")
    target_zeta: tuple[float, float, float] = (0.035, 0.035, 0.024)
    # wide band-passes keep the injected damping in phase over the frequency error
    bandwidth_ratio: tuple[float, float, float] = (1.0, 0.5, 1.0)
    lp_order: int = 2
    highpass_rad_s: float = 8.0
    fade_s: float = 0.5
    hold_s: float = math.inf
    zeta_credit: float = 1.0
    resolve_tol: float = 2e-3
    gain_ridge: float = 0.03


DEFAULT_DESIGN = ProposedDesign()
