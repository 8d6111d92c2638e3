r"""L1 norm of a stable discrete system from its impulse response, with a rigorous tail.

L1 norm.  From the impulse response with a rigorous tail bound, :func:`l1_norm` (block
powers, ||A^c||_2 <= 1/2); summed until the tail is <= 1e-6 of the norm.
"""

from __future__ import annotations

import numpy as np
from scipy import fft as sp_fft
from scipy.fft import next_fast_len

from flv_ros.core.linear_loop import StateSpace

L1_TAIL_REL = 1e-6


def _impulse_blocks(A: np.ndarray, B: np.ndarray,
                    block: int) -> tuple[np.ndarray, np.ndarray, int, float]:
    """Blocks of the impulse response's state part, shared by the L1 norm and the
    impulse response: X = [B, A B, ..., A^(c-1) B] (columns (k, j)), P = A^c with c a
    power of two >= ``block`` and ||P||_2 <= 1/2, and q = ||P||_2 (the tail's ratio)."""
    if np.max(np.abs(np.linalg.eigvals(A))) >= 1.0:
        raise ValueError("system is not stable (spectral radius >= 1)")
    X = B.astype(float).copy()
    P = A.astype(float).copy()
    c = 1
    while c < block or np.linalg.norm(P, 2) > 0.5:
        X = np.hstack([X, P @ X])
        P = P @ P
        c *= 2
    return X, P, c, float(np.linalg.norm(P, 2))


def l1_norm(ss: StateSpace, *, tail_rel: float = L1_TAIL_REL, block: int = 1024,
            max_steps: int = 50_000_000) -> tuple[float, np.ndarray, int, float]:
    """l1 norm of a stable discrete system's impulse response (module docstring, "L1 norm").

    The impulse response g_0 = D, g_k = C A^(k-1) B is summed in blocks of c steps,
    X_{b+1} = A^c X_b, with c a power of two (>= ``block``) such that q = ||A^c||_2 <= 1/2.
    After the blocks summed so far, the rest is bounded by (rigorous for any A, also
    non-normal or defective, unlike a modal bound)::

        sum_{k >= K} |g_ij[k]| <= ||c_i||_2 sum_{x in X_b} ||x_j||_2 / (1 - q)

    (X_b the next block's states x_K .. x_{K+c-1} of input j; every later block is A^c
    times the previous one).  Summation stops when the largest row of the bound is
    <= ``tail_rel`` times the norm.

    Parameters
    ----------
    ss : StateSpace
        Stable discrete system (spectral radius < 1).
    tail_rel : float
        Relative bound on the truncated tail.
    block, max_steps : int
        Minimum block length and the step limit (the bound is reported either way).

    Returns
    -------
    norm : float
        max_i sum_j sum_k |g_ij[k]| (the l-infinity induced gain).
    sums : numpy.ndarray
        Entry-wise sums, shape (n_out, n_in).
    steps : int
        Number of impulse-response samples summed after g_0.
    tail : float
        Bound on the largest row of the truncated tail.
    """
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    sums = np.abs(D).astype(float)
    n, m = A.shape[0], B.shape[1]
    if n == 0:
        return float(sums.sum(axis=1).max()), sums, 0, 0.0
    X, P, c, q = _impulse_blocks(A, B, block)
    c_norm = np.linalg.norm(C, axis=1)
    steps = 0
    while True:
        sums += np.abs(C @ X).reshape(C.shape[0], c, m).sum(axis=1)
        steps += c
        X = P @ X
        x_norm = np.linalg.norm(X, axis=0).reshape(c, m).sum(axis=0)
        tail = float((c_norm[:, None] * x_norm[None, :]).sum(axis=1).max() / (1.0 - q))
        norm = float(sums.sum(axis=1).max())
        if tail <= tail_rel * norm or steps >= max_steps:
            return norm, sums, steps, tail


def impulse_response(ss: StateSpace, *, tail_rel: float = 1e-9, block: int = 1024,
                     max_steps: int = 50_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Impulse response g[0..K] (shape (K+1, n_out, n_in)) and the bound on each entry's
    tail sum_{k>K} |g_ij[k]| (shape (n_out, n_in)), same blocks and bound as
    :func:`l1_norm`; stops when the largest row of the bound is <= ``tail_rel`` times the
    largest row sum."""
    A, B, C, D = ss.A, ss.B, ss.C, ss.D
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return D[None].astype(float), np.zeros((p, m))
    X, P, c, q = _impulse_blocks(A, B, block)
    c_norm = np.linalg.norm(C, axis=1)
    out = [D[None].astype(float)]
    sums = np.abs(D).astype(float)
    steps = 0
    while True:
        g = (C @ X).reshape(p, c, m).transpose(1, 0, 2)
        out.append(g)
        sums += np.abs(g).sum(axis=0)
        steps += c
        X = P @ X
        x_norm = np.linalg.norm(X, axis=0).reshape(c, m).sum(axis=0)
        tail = c_norm[:, None] * x_norm[None, :] / (1.0 - q)
        if (tail.sum(axis=1).max() <= tail_rel * sums.sum(axis=1).max()
                or steps >= max_steps):
            return np.concatenate(out, axis=0), tail


class FactoredLoop:
    """||Delta S||_L1 for many Delta (2 -> 1) and one S (1 -> 2), by convolving impulse
    responses: h = sum_i h_Delta,i * s_i.  With the truncated responses (sums n, tails t)
    the truncation error of the norm is at most
    sum_i [(n_Delta,i + t_Delta,i) t_s,i + t_Delta,i (n_s,i + t_s,i)], which is added:
    the value returned is an upper bound."""

    def __init__(self, S: StateSpace, *, tail_rel: float = 1e-9):
        self.s, self.s_tail = impulse_response(S, tail_rel=tail_rel)
        self.s_sum = np.abs(self.s).sum(axis=0)[:, 0]  # (n_y,)
        self.s_tail = self.s_tail[:, 0]
        self.tail_rel = tail_rel
        self._n = 0
        self._sf = None

    def _s_fft(self, n_delta: int) -> tuple[int, np.ndarray]:
        need = self.s.shape[0] + n_delta - 1
        if self._sf is None or need > self._n:
            self._n = next_fast_len(self.s.shape[0] + max(n_delta, 16384), real=True)
            self._sf = sp_fft.rfft(self.s[:, :, 0], n=self._n, axis=0)
        return self._n, self._sf

    def norm(self, delta: StateSpace) -> tuple[float, float]:
        """(upper bound of ||delta S||_L1, its truncation allowance)."""
        hd, td = impulse_response(delta, tail_rel=self.tail_rel)
        hd, td = hd[:, 0, :], td[0]  # (K, n_y), (n_y,)
        nd = np.abs(hd).sum(axis=0)
        n, sf = self._s_fft(hd.shape[0])
        h = sp_fft.irfft((sp_fft.rfft(hd, n=n, axis=0) * sf).sum(axis=1), n=n)
        h = h[:self.s.shape[0] + hd.shape[0] - 1]
        err = float(np.sum((nd + td) * self.s_tail + td * (self.s_sum + self.s_tail)))
        return float(np.abs(h).sum()) + err, err

