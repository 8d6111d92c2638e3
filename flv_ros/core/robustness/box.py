r"""The joint uncertainty box of the frozen loops and the perturbed loop at one of its points.

Every parameter is a normalised coordinate u_i in [-1, 1]; the physical value is::

    omega_j  = omega_j0 (1 + 0.3 u_omega)        (the three modes together)
    zeta_j   = zeta_j0 2^{u_zeta}                (x0.5 ... x2)
    sigma_j  = sigma_j0 (1 + 0.2 u_sigma)        K_j f_j = (K_j f_j)_0 (1 + 0.2 u_kf)
    M_alpha  = M_alpha0 (1 + 0.2 u_malpha)       Z_alpha = Z_alpha0 (1 + 0.2 u_zalpha)
    omega_n  = omega_n0 (1 + 0.2 u_servo)        (servo natural frequency)
    tau      = tau_0 + 5 ms (1 + u_delay)        (extra transport delay 0 ... 10 ms)
    eps_j    = L_j u_eps                          (controller's frequency error, one sign)

M_alpha and Z_alpha are the entries A[1, 0] and A[0, 0] of the rigid (alpha, q) model
(:mod:`flv_ros.core.vehicle`), so the aerodynamic and thrust parts of Z_alpha scale
together.  The controller is designed on the nominal model (autopilot gains, notch
centres, the proposed gains c_j), the plant is perturbed; a design that uses frequency
estimates acts at omega_hat_j = omega_j (1 + eps_j), the perturbed plant's frequency with
the error eps.  L_j is the measured table L_j(t) of :mod:`flv_ros.core.freq_bound` (an
empirical envelope, docs/robustness.md).  One common u per group keeps the corner count
at 2^9 = 512; the per-mode split is not searched.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from flv_ros.core.vehicle import PlaneModel, Servo

PARAMS = ("omega", "zeta", "sigma", "kf", "malpha", "zalpha", "servo", "delay", "eps")
"""Names of the box coordinates, in the order of a coordinate vector u."""

RIGID_PARAMS = ("omega", "malpha", "zalpha", "servo", "delay", "eps")
"""Coordinates the rigid-loop margins depend on (bending removed; omega via omega_hat)."""


@dataclass(frozen=True)
class UncertaintyBox:
    """Relative half-widths of the box (module docstring); defaults: issue 14.

    ``eps_bound``: L_j per mode (relative), ``delay_max_s``: the largest extra delay.
    """

    omega_rel: float = 0.30
    zeta_log2: float = 1.0
    sigma_rel: float = 0.20
    kf_rel: float = 0.20
    malpha_rel: float = 0.20
    zalpha_rel: float = 0.20
    servo_rel: float = 0.20
    delay_max_s: float = 0.010
    eps_bound: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def describe(self) -> str:
        """The half-widths in words, e.g. ``omega +-30 %, zeta x0.5-2, ...``."""
        rel = (("sigma", self.sigma_rel), ("K f", self.kf_rel), ("M_alpha", self.malpha_rel),
               ("Z_alpha", self.zalpha_rel), ("servo omega_n", self.servo_rel))
        return ", ".join([f"omega +-{100 * self.omega_rel:g} %",
                          f"zeta x{2.0 ** -self.zeta_log2:g}-{2.0 ** self.zeta_log2:g}",
                          *(f"{name} +-{100 * v:g} %" for name, v in rel),
                          f"extra delay 0-{1000 * self.delay_max_s:g} ms"])

    def physical(self, u: Sequence[float]) -> dict[str, float | list[float]]:
        """The parameters at coordinates ``u`` as multipliers / values (for the report)."""
        u = np.asarray(u, dtype=float)
        d = dict(zip(PARAMS, u.tolist(), strict=True))
        return {
            "omega_scale": 1.0 + self.omega_rel * d["omega"],
            "zeta_scale": float(2.0 ** (self.zeta_log2 * d["zeta"])),
            "sigma_scale": 1.0 + self.sigma_rel * d["sigma"],
            "kf_scale": 1.0 + self.kf_rel * d["kf"],
            "malpha_scale": 1.0 + self.malpha_rel * d["malpha"],
            "zalpha_scale": 1.0 + self.zalpha_rel * d["zalpha"],
            "servo_omega_scale": 1.0 + self.servo_rel * d["servo"],
            "extra_delay_s": 0.5 * self.delay_max_s * (1.0 + d["delay"]),
            "eps": [float(b * d["eps"]) for b in self.eps_bound],
        }

    def perturb(self, model: PlaneModel, servo: Servo,
                u: Sequence[float]) -> tuple[PlaneModel, Servo, np.ndarray]:
        """(perturbed plant model, perturbed servo, omega_hat) at coordinates ``u``."""
        p = self.physical(u)
        A = np.array(model.A, dtype=float)
        A[1, 0] *= p["malpha_scale"]
        A[0, 0] *= p["zalpha_scale"]
        omega = np.asarray(model.omega, dtype=float) * p["omega_scale"]
        pm = replace(model, A=A, omega=omega,
                     zeta=np.asarray(model.zeta, dtype=float) * p["zeta_scale"],
                     sigma=np.asarray(model.sigma, dtype=float) * p["sigma_scale"],
                     kf=np.asarray(model.kf, dtype=float) * p["kf_scale"])
        ps = replace(servo, omega_n=servo.omega_n * p["servo_omega_scale"],
                     delay_s=servo.delay_s + p["extra_delay_s"])
        return pm, ps, omega * (1.0 + np.asarray(p["eps"]))


def corners(active: Sequence[bool]) -> np.ndarray:
    """All vertices of the box in the active coordinates (inactive ones at 0), (2^k, 9)."""
    idx = [i for i, a in enumerate(active) if a]
    out = np.zeros((2 ** len(idx), len(PARAMS)))
    for r in range(out.shape[0]):
        for b, i in enumerate(idx):
            out[r, i] = 1.0 if (r >> b) & 1 else -1.0
    return out
