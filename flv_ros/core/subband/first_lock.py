r"""First lock of the frequency tracker: the frequency from the tracker's own record.

The frequency-locked loop (:mod:`flv_ros.core.subband.tracker`) pulls in only what lies
within its narrow window (+-b_f), so the ratio set at the first lock decides where it
rests.  A mode first locked at the lock threshold (low band SNR) is estimated poorly by
the estimator's short window, but a buffet-driven mode at zeta ~ 0.01 is a line of width
2 zeta omega ~ 0.02 omega: over a long record it stands far above the floor even where
the band SNR is low (the band is ~25x wider than the line).  At a first lock the
tracker therefore takes the peak of the periodogram of its own record of the
high-passed rate (the last ``refine_window_s``, every ``refine_decimate``-th sample, Hann
window h)::

    X(w) = sum_n h[n] x[d n] e^{-j w d n dt},   w on a grid over w_hat (1 +- refine_span)

clipped to the midpoints to the neighbouring modes' estimates (so two close modes are not
merged), with a parabolic fit of log |X|^2 at the peak; that frequency sets the ratio.
The grid is anchored on the model's frequency (step 2 span / (refine_grid - 1) relative),
so an estimate one tick older picks the same points.  A peak less than
``refine_prominence_db`` above the median of the span is no line: the lock is refused and
retried after ``refine_retry_s``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from flv_ros.core.subband.tracker import TrackerDesign, TrackerState


def refine_buffer_len(design: TrackerDesign, dt: float) -> int:
    """Length of the ring of high-passed rate samples the first-lock refinement reads."""
    return int(round(design.refine_window_s / dt)) if design.refine_window_s > 0 else 0


def refine_first_lock(st: TrackerState, w_hat: np.ndarray,
                      first: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Refined frequencies at a first lock, and whether each stands as a line.

    Parameters
    ----------
    st : TrackerState
        The tracker's state (its ring ``buf`` of the high-passed rate, ``bi`` samples
        written so far, the model's frequencies ``nominal``).
    w_hat : ndarray (..., 3)
        The estimator's frequencies, rad/s.
    first : ndarray of bool (..., 3)
        The modes at a first lock.

    Returns
    -------
    omega : ndarray (..., 3)
        The refined frequency (rad/s) where ``first``, ``w_hat`` elsewhere.
    line : ndarray of bool (..., 3)
        False where the lock is refused (record shorter than ``refine_min_s``, no
        prominent peak, or a peak farther than ``refine_agree`` from ``w_hat``).
    """
    d = st.design
    buf = st.buf
    n = buf.shape[-1]
    out = np.array(w_hat, dtype=float, copy=True)
    line = np.ones(np.shape(first), dtype=bool)
    if st.bi * st.dt < d.refine_min_s:  # too short a record: not yet
        line[...] = False
        return out, line
    prominence = 10.0 ** (0.1 * d.refine_prominence_db)
    # samples oldest -> newest, decimated (keeping the newest) so the refinement is cheap
    start = st.bi % n if st.bi >= n else 0
    order = ((np.arange(min(st.bi, n)) + start) % n)[::-1][:: d.refine_decimate][::-1]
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
        wn = float(np.broadcast_to(st.nominal, np.shape(w_hat))[idx])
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
