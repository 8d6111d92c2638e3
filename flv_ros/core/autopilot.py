"""Rigid autopilot: PD on the attitude error with rate feedback, gain-scheduled.

Control law per plane (theta_T, q_T from the INS, theta_c from the pitch program)::

    delta = K_theta (theta_c - theta_T) - K_q q_T

Design rule (documented, exact): with the loop broken at the actuator input,
L(s) = (K_theta + K_q s) G(s) where G(s) = H(s) (a1 s + a2) / (s (s^2 + a3 s + a4)) is
the rigid attitude response of Eq. (2) behind the TVC servo and its delay,
H(s) = omega_n^2 / (s^2 + 2 zeta_s omega_n s + omega_n^2) e^{-s tau}.  We ask that the
rigid loop cross 0 dB at omega_c with phase margin PM:

    L(j omega_c) = -e^{j PM}   =>   K_theta + j omega_c K_q = -e^{j PM} / G(j omega_c)

so K_theta = Re(X) and K_q = Im(X) / omega_c with X = -e^{j PM} / G(j omega_c): two real
gains meet one complex condition.  omega_c and PM come from the vehicle file
(``autopilot.crossover_rad_s``, ``autopilot.phase_margin_deg``).  Gains are recomputed
from the frozen-time model at every model update of the flight-time schedule.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flv_ros.core.vehicle import PlaneModel, Servo


def servo_response(servo: Servo, s: complex | np.ndarray) -> complex | np.ndarray:
    """H(s): TVC servo with transport delay."""
    wn, z = servo.omega_n, servo.zeta
    return wn**2 / (s**2 + 2.0 * z * wn * s + wn**2) * np.exp(-s * servo.delay_s)


def rigid_attitude_response(model: PlaneModel, servo: Servo, s: complex | np.ndarray):
    """G(s) = theta/u: Eq. (2) over s, behind the servo (see module docstring)."""
    a1, a2, a3, a4 = model.tf_coefficients
    return servo_response(servo, s) * (a1 * s + a2) / (s * (s**2 + a3 * s + a4))


@dataclass(frozen=True)
class AutopilotGains:
    """PD gains: K_theta (rad/rad), K_q (rad per rad/s)."""

    k_theta: float
    k_q: float


def design_gains(
    model: PlaneModel, servo: Servo, *, crossover_rad_s: float, phase_margin_deg: float
) -> AutopilotGains:
    """Closed-form design rule of the module docstring."""
    wc = crossover_rad_s
    g = complex(rigid_attitude_response(model, servo, 1j * wc))
    x = -np.exp(1j * np.deg2rad(phase_margin_deg)) / g
    return AutopilotGains(k_theta=float(x.real), k_q=float(x.imag / wc))


def rigid_law(gains: AutopilotGains, theta_c: float, theta: float, rate: float) -> float:
    """delta = K_theta (theta_c - theta) - K_q rate (rad)."""
    return gains.k_theta * (theta_c - theta) - gains.k_q * rate
