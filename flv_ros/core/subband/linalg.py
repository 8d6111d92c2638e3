"""Small dense complex linear algebra in plain Python (bit-reproducible, no BLAS).

Used per decimated sample by the fast onset path (``G^-1`` and the quadratic forms
``g S g^H``) and by the input-output fit (``theta = R^-1 r``); the matrices are ``n x n``
with ``n`` the number of bands or of model parameters (3-4), where plain Python beats a
NumPy call and gives the same bits on every platform.
"""

from __future__ import annotations

__all__ = ["inverse", "qform", "solve"]


def inverse(a: list[list[complex]]) -> list[list[complex]] | None:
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


def qform(g: list[complex], gc: list[complex], m: list[complex]) -> complex:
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


def solve(a: list[complex], b: list[complex], n: int) -> list[complex] | None:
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
