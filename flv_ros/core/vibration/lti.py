r"""Frozen-omega_hat realisations of one proposed component (used by the analysis).

At frozen omega_hat the map x -> u = Re{2 c s_n} (x the high-passed rate) is LTI
(:mod:`flv_ros.core.vibration.design`)::

    T(z) = c LP(z e^{-j omega_hat dt}) + conj(c) LP(z e^{+j omega_hat dt}),
    LP(z) = (a / (1 - (1 - a) z^-1))^n

In the fixed frame s_i = y_i e^{j phi}: s_i[k] = (1 - a) e^{j omega_hat dt} s_i[k-1]
+ a s_{i-1}[k], s_0 = x, a real state space of dimension 2 n.
"""

from __future__ import annotations

import cmath
from collections.abc import Sequence

import numpy as np

from flv_ros.core.filters import biquad_response

Realization = tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]


def component_response(c: complex, omega_hat: float, a: float, n: int, hp: Sequence[float],
                       omega: float, dt: float) -> complex:
    """T_j(e^{j omega dt}) of one component at frozen omega_hat, behind the biquad ``hp``."""
    z = cmath.exp(1j * omega * dt)

    def lp(zz: complex) -> complex:
        return (a / (1.0 - (1.0 - a) / zz)) ** n

    return biquad_response(hp, z) * (c * lp(z * cmath.exp(-1j * omega_hat * dt))
                                     + c.conjugate() * lp(z * cmath.exp(1j * omega_hat * dt)))


def fixed_frame_realization(c: complex, omega_hat: float, a: float, n: int, dt: float
                            ) -> Realization:
    """Real discrete state space (A, B, C, D) of x -> Re{c zhat} at frozen omega_hat.

    States are (Re s_1, Im s_1, ..., Re s_n, Im s_n) of the previous tick; the output at
    tick k uses s_n[k], hence a direct term.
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


def fixed_frame_realization_stages(
    cs: Sequence[complex], stages: Sequence[int], omega_hat: float, a: float, n: int, dt: float,
) -> Realization:
    """:func:`fixed_frame_realization` with the output Re{2 sum_s c_s s_s[k]} over the
    given stages (1-based)."""
    A, B, _, _ = fixed_frame_realization(1.0, omega_hat, a, n, dt)
    C = np.zeros((1, 2 * n))
    for c, st in zip(cs, stages, strict=True):
        cc = 2.0 * complex(c)
        C[0, 2 * (st - 1)] += cc.real
        C[0, 2 * (st - 1) + 1] += -cc.imag
    return A, B, C @ A, C @ B
