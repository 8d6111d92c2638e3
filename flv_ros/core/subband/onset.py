r"""Fast onset path of the sub-band estimator (step 6 of :mod:`flv_ros.core.estimator`):
a finite-memory channel per band, separated by the inverse leakage matrix, with a
noise-floor reference that acquires lock at an onset and a fast period until the main
short window is clear.

6. **Fast onset path.**  After a mode switches on, the main channel of its band rings
   (the order-4 Butterworth low-pass of step 2, excited by the mode's own onset and by
   its neighbours', plus the high-pass of step 1) for ~0.9 s in the narrowest band, and
   the short window then needs ``M + L`` decimated samples of clean data.  The fast path is
   a second, finite-memory channel per band, used from an acquisition that follows an onset
   until the main short window is clear.  (``fast=False`` or ``cancel=False``: off, the
   estimator is steps 1-5.)

   *Channel.*  Block sums of the *raw* rate over each decimation interval (no IIR
   high-pass: its own onset transient would last ~0.5 s), then two boxcars of ``K_b``
   blocks, ``K_b = round(fast_tw fs_d / W_b)`` (``fs_d = fs/D``), i.e. a triangular FIR of
   ``2 K_b - 1`` blocks whose onset transient ends after its span::

       B_b[m] = sum_{n=(m-1)D+1}^{mD} q[n] W_N^{k_b n}
       s_b[m] = (1/(K_b^2 D)) sum_{i=0}^{K_b-1} sum_{l=0}^{K_b-1} B_b[m-i-l]

   (ring sums, re-summed at each wrap).  Remodulated to the common frame and cleared of
   the rigid-body content by a double comb with its zero at 0 rad/s::

       v_b[m] = (1 - z^-C_b)^2 [s_b[m] W_N^{-k_b n_m}]
       C_b = min(round(pi fs_d / omega_c,b), round(fast_comb fs_d),
                 floor(2 pi fs_d / (1.2 hi_b)))

   (comb peak near the band centre, its next zero above the band; transient ``2 C_b``).

   *Separation.*  The FIR skirts are wide, so every channel holds every mode.  A tone of
   frequency ``w_c`` and complex amplitude ``p_c`` gives ``v_b = G_bc(w_c) p_c`` with::

       G_bc(w) = H_b(w - omega_c,b) (1 - exp(-j w C_b D/fs))^2
       H_b(d) = sum_i h_b[i] exp(-j d i/fs)

   (tabulated over band ``c`` on ``LEAKAGE_GRID`` points, :mod:`~flv_ros.core.subband.
   fast_design`; the images, <= -30 dB, are neglected).  With
   ``g_b`` the row ``b`` of ``G^-1`` at the current column frequencies ``w_c``, the
   separated band signal is ``a_b[m] = W_N^{k_b n_m} g_b . v[m]``.  Its lagged products
   are quadratic forms of the sliding cross-sums ``S_l[m] = sum_{i=m-M_f+1}^{m} v[i]
   v[i-l]^H`` (``n x n``, ``M_f`` = ``fast_window``), so the whole window is re-separated
   with the current columns at every step (a wrong early column leaves no history)::

       R_b  = e^{-j omega_c,b L_b D/fs} g_b S_{L_b}[m] g_b^H      (lag L_b)
       P_b  = g_b S_0[m] g_b^H,   P_b' = g_b S_0[m - L_b] g_b^H     (power now, one lag back)
       R1_b = e^{-j omega_c,b D/fs} g_b S_1[m] g_b^H               (lag 1, coarse)
       omega_f,b = omega_c,b + arg(R_b) / (L_b D/fs),   omega1_f,b = omega_c,b + arg(R1_b) fs_d

   ``L_b = min(max lag of step 3, 2 K_b - 1)`` (the FIR's noise is uncorrelated beyond its
   span); the band SNR ``s_f`` follows from ``c = |R_b| / ((P_b + P_b')/2)`` as in step 4.
   The window is *clean* ("ok") when ``1/2 <= P_b / P_b' <= 2`` (flat power over the lag)
   and ``omega1_f,b`` (within the edge tolerance of step 4) and ``omega_f,b`` lie in the
   band and agree, ``|omega_f,b - omega1_f,b| <= (hi_b - lo_b)/4`` (a mixture of leaking
   neighbours has inconsistent lag-1 and lag-L phase rates).  Column frequencies:
   ``w_c = omega_f,c`` when band ``c`` is ok with ``s_f >= fast_on_db``, else the locked
   estimate outside a fast period, else held (nominal at the start).

   *Noise-floor reference and fast lock.*  The floor ``F_b`` is the running mean (time
   constant ``fast_floor``) of ``|a_b|^2`` delayed by ``fast_delay``, updated only while
   the band is unlocked; a *rise* is ``P_b >= M_f 10^(fast_jump_db/10) F_b`` (after
   ``fast_floor/4`` of floor history).  Noise cannot rise 15 dB over its own mean, which
   the lag coherence of a short window alone cannot exclude, so
   ``ok AND rise AND s_f >= fast_on_db`` acquires lock at once.

   *Fast period.*  An acquisition (either test) while a rise is on starts a fast period
   that lasts until ``n_hold`` (the gap hold of step 3b: ``L + M`` + channel settling)
   after the first instant of the rise.  While it lasts the output is ``omega_f,b`` when
   ok with the floor-referenced band SNR ``10 log10(P_b / (M_f F_b) - 1) >= fast_use_db``
   (30 dB: reached at ~20 dB per mode; the lag coherence ``s_f`` of so short a window
   saturates near 25 dB and cannot tell 20 from 10 dB; below it the fast estimate is the
   noisier one) and else the short window; lock is kept while the
   lock-window SNR or ``s_f`` is ``>= lock_off_db``, and it ends early once
   ``|omega_short - omega_f,b| <= fast_agree_tol omega_c,b`` for ``fast_agree`` s in a
   row (the main window is clear).  The long levels restart at its end.  Without a rise
   (modes present from the start, low SNR, a slow growth) there is no fast period and
   steps 1-5 act alone.  While every band is locked outside a fast period the fast path
   idles (not computed); on resuming, its filters restart and it is unusable for its
   fill time ``2 K_b - 1 + 2 C_b + L_b + M_f`` samples.  Why: after an onset the main
   path's window must clear before it locks; the fast path shortens the settling of
   every mode (the settling times are in docs/estimator.md).
"""

from __future__ import annotations

import math

from flv_ros.core.subband.config import EstimatorConfig
from flv_ros.core.subband.fast_design import LEAKAGE_GRID, design_fast
from flv_ros.core.subband.linalg import inverse, qform
from flv_ros.core.subband.lock import SNR_FLOOR_DB, snr_db_of

__all__ = ["FAST_AGREE_COARSE", "FastOnsetMixin"]

FAST_AGREE_COARSE = 0.25
"""Largest difference of the fast lag-L and lag-1 estimates, relative to the band width, for
a clean fast window (a mixture of leaking neighbours gives inconsistent phase rates)."""


class FastOnsetMixin:
    """Fast onset path of :class:`~flv_ros.core.subband.estimator.SubbandEstimator` (step 6)."""

    def _init_fast(self, cfg: EstimatorConfig) -> None:
        """Constants of the fast path (:mod:`~flv_ros.core.subband.fast_design`)."""
        fd = design_fast(self.bands, self.centres, self.half_width, self.fs, self.decimation,
                         cfg)
        self.fast_agree_n, self.fast_agree_tol = fd.agree_n, float(cfg.fast_agree_tol)
        self.fast_comb_n, self.fast_jump = fd.comb_n, fd.jump
        self.fast_on_db, self.fast_use_db = float(cfg.fast_on_db), float(cfg.fast_use_db)
        self.fast_window_n, self._fast_n_floor = fd.window_n, fd.n_floor
        self.fast_box, self.fast_lags, self.fast_rho, self.fast_tau = (fd.box, fd.lags,
                                                                       fd.rho, fd.tau)
        self._fast_norm, self._fast_npw = fd.norm, fd.n_delay
        self._fast_lagset, self._fast_lagi = fd.lagset, fd.lag_index
        self._fast_nv = self._fast_ns0 = fd.n_ring
        self._fast_rot, self._fast_rot1 = fd.rot, fd.rot1
        self._fast_dirty_n, self._fast_g = fd.dirty_n, fd.leakage

    def _resume_fast(self) -> None:
        """Clear the fast path's filters and sums after it idled (its floor is kept)."""
        keep = (self._ffloor, self._ffloor_n, self._fcol, self._fleft)
        self._reset_fast()
        self._ffloor, self._ffloor_n, self._fcol, self._fleft = keep
        self._fdirty = list(self._fast_dirty_n)

    def _reset_fast(self) -> None:
        """Initial state of the fast path (no floor, nominal columns)."""
        nb = self.n_modes
        self._factive = self.fast
        nn = nb * nb
        mf = self.fast_window_n
        lags = self._fast_lagset
        self._facc = [0j] * nb
        self._fc1 = [[0j] * k for k in self.fast_comb_n]
        self._fc2 = [[0j] * k for k in self.fast_comb_n]
        self._fcp = [0] * nb
        self._fr1 = [[0j] * k for k in self.fast_box]
        self._fr2 = [[0j] * k for k in self.fast_box]
        self._fp1 = [0] * nb
        self._fp2 = [0] * nb
        self._fs1 = [0j] * nb
        self._fs2 = [0j] * nb
        self._fv = [[0j] * nb for _ in range(self._fast_nv)]  # remodulated outputs, ring
        self._fvpos = 0
        self._fprod = [[[0j] * nn for _ in range(mf)] for _ in lags]  # products, per lag
        self._fsum = [[0j] * nn for _ in lags]  # their sliding sums over mf
        self._fpos = 0
        self._fs0h = [[0j] * nn for _ in range(self._fast_ns0)]  # lag-0 sums, history
        self._fs0p = 0
        self._fn = 0
        self._fpw = [[0.0] * n for n in self._fast_npw]
        self._fq = [0] * nb
        self._ffloor = [0.0] * nb
        self._ffloor_n = [0] * nb
        self._fleft = [0] * nb
        self._fcoarse = [b.nominal for b in self.bands]
        self._fcol = [b.nominal for b in self.bands]
        self._fom = [b.nominal for b in self.bands]
        self._fsnr = [SNR_FLOOR_DB] * nb
        self._fsnrf = [SNR_FLOOR_DB] * nb
        self._fdirty = [0] * nb
        self._facq = [False] * nb
        self._fjump = [-1] * nb
        self._fagree = [0] * nb
        self._fok = [False] * nb

    def _fast_step(self, gap: bool) -> None:
        """Fast path at a decimation instant (module docstring, step 6)."""
        nb = self.n_modes
        idx = self._idx
        tw = self._twiddle
        v = [0j] * nb
        for b in range(nb):
            blk = self._facc[b]
            self._facc[b] = 0j
            r = self._fr1[b]
            k = self._fp1[b]
            s1 = self._fs1[b] + blk - r[k]
            r[k] = blk
            k += 1
            if k >= len(r):  # wrapped: re-sum (bounded round-off)
                k = 0
                s1 = sum(r, 0j)
            self._fp1[b] = k
            self._fs1[b] = s1
            r = self._fr2[b]
            k = self._fp2[b]
            s2 = self._fs2[b] + s1 - r[k]
            r[k] = s1
            k += 1
            if k >= len(r):
                k = 0
                s2 = sum(r, 0j)
            self._fp2[b] = k
            self._fs2[b] = s2
            v[b] = s2 * self._fast_norm[b] * tw[idx[b]].conjugate()
        # double comb: the rigid-body content (0 rad/s in this frame) removed
        for b in range(nb):
            cp = self._fcp[b]
            r1c, r2c = self._fc1[b], self._fc2[b]
            d1 = v[b] - r1c[cp]
            r1c[cp] = v[b]
            v[b] = d1 - r2c[cp]
            r2c[cp] = d1
            self._fcp[b] = cp + 1 if cp + 1 < len(r1c) else 0
        # lagged cross-products of the remodulated outputs, sliding sums over mf
        vh = self._fv
        vp = self._fvpos
        vh[vp] = v
        self._fvpos = vp + 1 if vp + 1 < len(vh) else 0
        mf = self.fast_window_n
        k = self._fpos
        prods = []
        for li, lag in enumerate(self._fast_lagset):
            vl = [x.conjugate() for x in vh[vp - lag]]
            prod = [vc * vd for vc in v for vd in vl]
            prods.append(prod)
            ring = self._fprod[li]
            self._fsum[li] = [a + b - c for a, b, c in zip(self._fsum[li], prod, ring[k],
                                                            strict=True)]
            ring[k] = prod
        k += 1
        if k >= mf:  # wrapped: re-sum
            k = 0
            for li in range(len(self._fast_lagset)):
                self._fsum[li] = [sum(col, 0j) for col in zip(*self._fprod[li], strict=True)]
        self._fpos = k
        s0 = self._fsum[0]
        s0h = self._fs0h
        sp = self._fs0p
        s0h[sp] = s0
        self._fs0p = sp + 1 if sp + 1 < len(s0h) else 0
        s1sum = self._fsum[1]
        fn = self._fn
        if fn < 1 << 30:
            fn += 1
            self._fn = fn
        # separation with the current columns (quadratic forms of the sums)
        ng = LEAKAGE_GRID
        g = [[0j] * nb for _ in range(nb)]
        for c in range(nb):
            band = self.bands[c]
            om = self._fcol[c]
            pos = (om - band.lo) / (band.hi - band.lo) * (ng - 1)
            if pos < 0.0:
                pos = 0.0
            elif pos > ng - 1:
                pos = ng - 1.0
            i0 = int(pos)
            if i0 >= ng - 1:
                i0 = ng - 2
            frac = pos - i0
            for b in range(nb):
                t = self._fast_g[b][c]
                g[b][c] = t[i0] + frac * (t[i0 + 1] - t[i0])
        gi = inverse(g)
        if gi is None:  # (numerically) singular: no separation
            gi = [[1.0 + 0j if c == b else 0j for c in range(nb)] for b in range(nb)]
        for b in range(nb):
            if gap:
                self._fdirty[b] = self._fast_dirty_n[b]
            elif self._fdirty[b] > 0:
                self._fdirty[b] -= 1
            if self._lock[b] and self._fleft[b] == 0:
                # a band locked outside a fast period needs no fast statistics
                self._fok[b] = self._facq[b] = False
                self._fjump[b] = -1
                continue
            gr = gi[b]
            gc = [x.conjugate() for x in gr]
            lag = self.fast_lags[b]
            li = self._fast_lagi[b]
            rl = self._fast_rot[b] * qform(gr, gc, self._fsum[li])
            p0 = qform(gr, gc, s0).real
            pl = qform(gr, gc, s0h[sp - lag]).real
            r1 = self._fast_rot1[b] * qform(gr, gc, s1sum)
            ab = sum(gr[c] * v[c] for c in range(nb))
            e = ab.real * ab.real + ab.imag * ab.imag
            ring = self._fpw[b]
            q = self._fq[b]
            old = ring[q]
            ring[q] = e
            self._fq[b] = q + 1 if q + 1 < len(ring) else 0
            if not self._lock[b] and self._fdirty[b] == 0 and fn > len(ring):
                nf = self._ffloor_n[b] + 1
                self._ffloor_n[b] = nf
                self._ffloor[b] += (old - self._ffloor[b]) / min(nf, self._fast_n_floor)
            band = self.bands[b]
            centre = self.centres[b]
            om = centre + math.atan2(rl.imag, rl.real) / self.fast_tau[b]
            snr = snr_db_of(abs(rl), 0.5 * (p0 + pl), self.fast_rho[b])
            coarse = centre + math.atan2(r1.imag, r1.real) * self._fs_dec
            self._fcoarse[b] = coarse
            self._fom[b] = om
            self._fsnr[b] = snr
            tol = self._edge_tol[b]
            stat = (self._fdirty[b] == 0 and fn > lag + mf and pl > 0.0
                    and 0.5 * pl <= p0 <= 2.0 * pl)
            ok = (stat and band.lo - tol <= coarse <= band.hi + tol and band.lo <= om <= band.hi
                  and abs(om - coarse) <= FAST_AGREE_COARSE * (band.hi - band.lo))
            self._fok[b] = ok
            floor_ok = self._ffloor_n[b] >= self._fast_n_floor // 4 and self._ffloor[b] > 0.0
            jump = floor_ok and p0 >= mf * self.fast_jump * self._ffloor[b]
            # band SNR against the noise floor (the lag coherence saturates, ~25 dB)
            rise = p0 / (mf * self._ffloor[b]) - 1.0 if floor_ok else 0.0
            self._fsnrf[b] = 10.0 * math.log10(rise) if rise > 1e-3 else SNR_FLOOR_DB
            if not jump:
                self._fjump[b] = -1
            elif self._fjump[b] < 0:
                self._fjump[b] = fn  # first instant of this rise over the noise floor
            self._facq[b] = ok and jump and snr >= self.fast_on_db
        for b in range(nb):  # the columns of the next separation
            if self._fok[b] and self._fsnr[b] >= self.fast_on_db:
                self._fcol[b] = self._fom[b]
            elif self._lock[b] and self._fleft[b] == 0:
                self._fcol[b] = self._omega[b]

    def _fast_period_start(self, j: int) -> int:
        """Samples of the fast period of band ``j`` at its acquisition: until the main
        windows are clear of the onset transient, ``n_hold`` after the first instant of
        the rise over the noise floor (0 when no rise was seen: no onset from noise)."""
        self._fagree[j] = 0
        fl = 0
        if self._fjump[j] >= 0:
            fl = max(0, self._n_hold[j] - (self._fn - self._fjump[j]))
        return fl

    def _fast_period(self, j: int, om: float, fl: int) -> tuple[float, int]:
        """Output of band ``j`` in its fast period (``fl`` samples left) given the short-window
        estimate ``om``: the fast estimate while usable, until the hand-over.  Returns the
        estimate (not clipped) and the samples left."""
        centre = self.centres[j]
        # fast period after an acquisition: the transient-free fast estimate
        if self._fok[j] and self._fsnrf[j] >= self.fast_use_db:
            # hand over to the main path once its short window agrees with the fast
            # estimate (its transient has cleared) for fast_agree consecutive samples
            if abs(om - self._fom[j]) <= self.fast_agree_tol * centre:
                self._fagree[j] += 1
            else:
                self._fagree[j] = 0
            if self._fagree[j] >= self.fast_agree_n:
                fl = 1
            else:
                om = self._fom[j]
        else:
            self._fagree[j] = 0
        fl -= 1
        if fl == 0:
            self._restart_levels(j)  # the main windows are clear of the transient
        return om, fl

    def _fast_schedule(self, was_active: bool) -> None:
        """The fast path idles while every band is locked outside a fast period."""
        act = not all(self._lock) or any(self._fleft)
        if act and not was_active:
            self._resume_fast()
        elif was_active and not act:
            nb = self.n_modes
            self._facq = [False] * nb
            self._fok = [False] * nb
            self._fjump = [-1] * nb
        self._factive = act
