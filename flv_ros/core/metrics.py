"""Numbers the project is measured by (DESIGN §7), computed from plant truth.

Bending content of a signal x for mode j: the RMS of x after a zero-phase band-pass
(Butterworth, order 2 per pass, forward-backward with ``scipy.signal.sosfiltfilt``) over
[0.85 w_j, 1.15 w_j], w_j the mean true modal frequency over the window, taken over the
window after the settle time.  Suppression: 20 log10(content_with / content_without).

The q_T that is scored is the plant-truth total rate of Eq. (3), what the INS would read
without noise, bias, quantization or latency (:func:`plant_rate`)::

    q_T = q_r - q_b,   q_b = sum_j sigma_j g_j'

not the measured INS rate: the sensor noise in the band would otherwise set a floor on
the suppression that has nothing to do with the vehicle's vibration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from flv_ros.core.vehicle import PlaneModel, Servo

BAND_HALF_WIDTH = 0.15


def plant_rate(q_r: np.ndarray, q_b: np.ndarray) -> np.ndarray:
    """Plant-truth total rate q_T = q_r - q_b (Eq. 3 without sensor errors), elementwise."""
    return q_r - q_b


def _band_sos(omega: float, fs: float, half_width: float) -> np.ndarray:
    lo = omega * (1.0 - half_width) / (2.0 * np.pi)
    hi = omega * (1.0 + half_width) / (2.0 * np.pi)
    if hi >= 0.5 * fs:
        hi = 0.99 * 0.5 * fs
    return signal.butter(2, [lo, hi], btype="bandpass", fs=fs, output="sos")


def band_pass(x: np.ndarray, *, fs: float, omega: float,
              half_width: float = BAND_HALF_WIDTH) -> np.ndarray:
    """``x`` through the zero-phase band-pass of the metric around ``omega`` (rad/s)."""
    return signal.sosfiltfilt(_band_sos(omega, fs, half_width), np.asarray(x, dtype=float))


def band_rms(
    x: np.ndarray, *, fs: float, omega: float, start_index: int = 0,
    half_width: float = BAND_HALF_WIDTH,
) -> float:
    """RMS of ``x`` band-passed around ``omega`` (rad/s), from ``start_index`` on."""
    w = band_pass(x, fs=fs, omega=omega, half_width=half_width)[start_index:]
    return float(np.sqrt(np.mean(w * w))) if w.size else float("nan")


def bending_content(
    x: np.ndarray, omega_true: np.ndarray, *, fs: float, start_index: int = 0
) -> list[float]:
    """Bending content per mode; ``omega_true`` is (n, 3) over the same samples."""
    mean_omega = np.mean(omega_true[start_index:], axis=0)
    return [band_rms(x, fs=fs, omega=float(w), start_index=start_index) for w in mean_omega]


def used_frequency_error(
    omega_used: np.ndarray, omega_true: np.ndarray, *, fs: float, after_on_s: float,
    window: np.ndarray | None = None,
) -> list[float | None]:
    """Per mode: max |omega_used / omega - 1| over the samples whose component is on,
    from ``after_on_s`` s after the component first came on (the acquisition transient
    of a first lock is left out; :data:`flv_ros.core.analysis.ACQUISITION_S`).

    ``omega_used`` and ``omega_true`` are (n, 3); NaN in ``omega_used`` = component off.
    ``window``: optional (n,) boolean mask; only those samples are scored (the first-on
    time is still that of the whole record).  None for a mode that was never on long
    enough (in the window).  This is the error the L1 check's bound L must cover (the
    controller's frequency, not the estimator's).
    """
    used = np.asarray(omega_used, dtype=float)
    out: list[float | None] = []
    skip = int(round(after_on_s * fs))
    for j in range(used.shape[1]):
        on = np.flatnonzero(np.isfinite(used[:, j]))
        if on.size == 0:
            out.append(None)
            continue
        sel = on[on >= on[0] + skip]
        if window is not None:
            sel = sel[np.asarray(window, dtype=bool)[sel]]
        out.append(float(np.max(np.abs(used[sel, j] / omega_true[sel, j] - 1.0)))
                   if sel.size else None)
    return out


def suppression_db(with_control: float, without: float) -> float:
    """20 log10(with / without): negative = reduced."""
    return float(20.0 * np.log10(with_control / without))


# ---------------------------------------------------------------- what any controller can do
@dataclass(frozen=True)
class BuffetFront:
    r"""The (q_T, delta) band contents reachable by ANY control of a buffet-driven mode.

    One plane at frozen flight time, discretized exactly at dt (zero-order hold, integer
    transport delay): the held white modal force d_j (RMS ``s`` per tick) reaches q_T
    through P_d(z), the command reaches q_T and the deflection through P_uq(z) and P_ud(z).
    Whatever the controller (causal or not, even one that knows d_j), the deflection it
    produces in response to d_j is some delta = X(w) d_j, and then
    q_T = (P_d + P X) d_j with P = P_uq / P_ud (deflection -> q_T).  Every other input
    (noise, wind, the other modes' buffet) is uncorrelated with d_j and only adds power.
    With the metric's band-pass B (``sosfiltfilt``: power |B|^4) the band contents are::

        c_q^2 = (s^2 / pi) int_0^pi |B|^4 |P_d + P X|^2 dtheta,
        c_d^2 = (s^2 / pi) int_0^pi |B|^4 |X|^2 dtheta          (theta = w dt)

    Against the reference contents (Q, D) of ``none``, the weighted cost
    c_q^2/Q^2 + lam c_d^2/D^2 is minimized pointwise by
    X* = -conj(P) P_d / (|P|^2 + lam Q^2/D^2); sweeping lam > 0 traces the Pareto front of
    (c_q/Q, c_d/D).  No controller gets below it: the suppression of q_T and of delta can
    both reach -r dB only if the front passes below (-r, -r).
    """

    h4: np.ndarray  # |B|^4 on the grid
    p_d: np.ndarray  # buffet j -> q_T
    p: np.ndarray  # deflection -> q_T
    scale: float  # s^2 dtheta / pi

    def at(self, lam: float, q_none: float, d_none: float) -> tuple[float, float]:
        """(q_T, delta) suppression in dB of the front point of weight ``lam``."""
        x = -np.conj(self.p) * self.p_d / (np.abs(self.p) ** 2 + lam * (q_none / d_none) ** 2)
        cq = np.sqrt(np.sum(self.h4 * np.abs(self.p_d + self.p * x) ** 2) * self.scale)
        cd = np.sqrt(np.sum(self.h4 * np.abs(x) ** 2) * self.scale)
        return 20.0 * np.log10(cq / q_none), 20.0 * np.log10(cd / d_none)

    def best_joint_db(self, q_none: float, d_none: float) -> float:
        """The lowest r such that both suppressions can be <= r dB (front meets q = delta).

        Bisection on log10 lam over [-14, 14]: the q_T suppression rises and the delta
        suppression falls with lam, so the crossing q = delta is unique.
        """
        lo, hi = -14.0, 14.0
        for _ in range(90):
            mid = 0.5 * (lo + hi)
            q, d = self.at(10.0**mid, q_none, d_none)
            if q > d:
                hi = mid
            else:
                lo = mid
        return self.at(10.0 ** (0.5 * (lo + hi)), q_none, d_none)[0]


def buffet_front(model: PlaneModel, servo: Servo, j: int, *, fs: float, buffet_rms: float,
                 n_grid: int = 3000) -> BuffetFront:
    """:class:`BuffetFront` of mode ``j`` of one plane (``model``) at frozen flight time."""
    from flv_ros.core.plant import I_DELTA, I_GDOT, I_Q, NX, plane_matrices, zoh_integral

    dt = 1.0 / fs
    Ac, b_u, E = plane_matrices(model, servo)
    n = int(round(servo.delay_s * fs))
    phi, g = zoh_integral(Ac, np.column_stack([b_u, E[:, 1 + j]]), dt)
    c_q = np.zeros(NX)
    c_q[I_Q] = 1.0
    c_q[I_GDOT] = -model.sigma
    w0 = float(model.omega[j])
    w = np.linspace(0.3 * w0, min(2.5 * w0, 0.95 * np.pi * fs), n_grid)
    sos = _band_sos(w0, fs, BAND_HALF_WIDTH)
    _, b = signal.sosfreqz(sos, worN=w * dt)
    eye = np.eye(NX)
    p_d, p_uq, p_ud = (np.empty(n_grid, complex) for _ in range(3))
    for i, wi in enumerate(w):
        z = np.exp(1j * wi * dt)
        r = np.linalg.solve(z * eye - phi, g)  # (NX, 2): command (undelayed), buffet
        p_d[i] = c_q @ r[:, 1]
        p_uq[i] = (c_q @ r[:, 0]) * z**-n
        p_ud[i] = r[I_DELTA, 0] * z**-n
    return BuffetFront(h4=np.abs(b) ** 4, p_d=p_d, p=p_uq / p_ud,
                       scale=buffet_rms**2 * (w[1] - w[0]) * dt / np.pi)
