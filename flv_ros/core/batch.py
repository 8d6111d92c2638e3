r"""Batched closed loop: many runs (dispersed plants, seeds) and control modes at once.

The same tick as :func:`flv_ros.core.closed_loop.simulate` (plant -> INS -> estimator ->
controller -> plant), with every state carried as an array over (run r, mode m, plane p)
so one numpy operation advances all runs.  What is per run and what is shared:

* plant: per run (dispersed modal data and aerodynamic coefficients, :class:`BatchVehicle`);
  the exact zero-order-hold discretization of :mod:`flv_ros.core.plant` is refreshed every
  ``model_update_s`` for all runs by one batched ``scipy.linalg.expm``; per sub-step
  ``x+ = [Phi | Gamma] [x; u_old; u_new; w]`` is one batched matmul, then the servo limits
  (rate on the increment and on delta', then deflection) exactly as ``Plant._clamp_servo``;
* noise: per run, the generators of the scalar loop (buffet ``[seed, 1]``, INS ``[seed, 2]``,
  turbulence ``[seed, 3]``) drawn in blocks (a block of shape (n, k) is the same stream
  as n draws of k; checked in the tests), so a run sees the noise ``simulate()`` sees;
* controller: the nominal model (the controller does not know the dispersion): rigid gains,
  fixed-notch centres and the proposed mode's model are shared, everything driven by
  omega_hat (adaptive-notch centres, proposed c_j, a_j and the crossover correction) is
  per run, vectorized (the same closed forms as :mod:`flv_ros.core.vibration` and
  :mod:`flv_ros.core.notch`);
* estimator: :class:`BatchEstimator`, steps 1-4 of :mod:`flv_ros.core.estimator` (high-pass,
  heterodyne DFT channel, Butterworth channel filter, decimation, lag-L predictor over the
  sliding window, band-SNR lock with hysteresis and fill penalty, out-of-band coarse check,
  hold on loss), parameters read from a :class:`SubbandEstimator` built with the same
  bands (:func:`short_window_estimator`): the variable-window long-lag refinement
  (step 3b) is not batched, nor the neighbour cancellation / annihilator options (off).
  The MC therefore uses the short-window estimate, which has the larger variance
  (conservative for the control); it is validated against that SubbandEstimator sample by
  sample.  Amplitudes are not computed (the controllers use omega_hat and lock only).

Not supported (raise): plant/INS faults, INS latency, a fractional transport delay.
A run whose rigid rate exceeds :data:`DIVERGED_RATE` is marked unstable at that tick and
frozen (state zeroed) so it cannot overflow; the others are unaffected.

Equality with the scalar loop holds to rounding (vectorized libm and pairwise sums
instead of sequential ones): :mod:`tests.test_batch` compares the trajectories.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from flv_ros.core.autopilot import design_gains
from flv_ros.core.closed_loop import DIVERGED_RATE
from flv_ros.core.estimator import Band, SubbandEstimator
from flv_ros.core.filters import notch_coefficients
from flv_ros.core.metrics import plant_rate
from flv_ros.core.notch import ADAPTIVE_NOTCH, FIXED_NOTCH
from flv_ros.core.plant import NOISE_BLOCK, NW, NX
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.lock import SNR_CEIL_DB, SNR_FLOOR_DB
from flv_ros.core.vehicle import PLANES, Vehicle, rigid_coefficients
from flv_ros.core.vibration import (
    DEFAULT_DESIGN,
    ModelArrays,
    ProposedDesign,
    ProposedState,
    butter_highpass2,
    proposed_tick,
)

BLOCK = NOISE_BLOCK
MODES = ("none", "notch", "adaptive-notch", "proposed")


# ---------------------------------------------------------------------- vehicle
class BatchVehicle:
    """R vehicles sharing the table times of ``base``; each run's tables scaled.

    ``rigid_scale[key]`` (R,) multiplies a rigid column; ``mode_scale[plane][key]`` (R, 3)
    multiplies a modal column (omega, zeta, sigma, f, K).  ``vehicle(r)`` builds the
    scalar :class:`Vehicle` of run r (same numbers) for validation.
    """

    def __init__(self, base: Vehicle, n_runs: int, *, rigid_scale: dict | None = None,
                 mode_scale: dict | None = None, raw: dict | None = None):
        self.base = base
        self.n = int(n_runs)
        self.times = base.times
        self.raw = raw
        rigid_scale = rigid_scale or {}
        mode_scale = mode_scale or {}
        self.rigid = {}
        for k, col in base.rigid.items():
            s = np.asarray(rigid_scale.get(k, np.ones(self.n)), dtype=float)
            self.rigid[k] = col[None, :] * s[:, None]  # (R, T)
        self.modes = {}
        for plane in PLANES:
            md = {}
            for k, col in base.modes[plane].items():  # (T, 3)
                s = np.asarray(mode_scale.get(plane, {}).get(k, np.ones((self.n, 3))))
                md[k] = col[None, :, :] * s[:, None, :]  # (R, T, 3)
            self.modes[plane] = md
        self.rigid_scale, self.mode_scale = rigid_scale, mode_scale

    def _interp(self, col: np.ndarray, t: float) -> np.ndarray:
        """np.interp's formula, slope (fp1 - fp0)/(x1 - x0) * (x - x0) + fp0, on axis 1."""
        xp = self.times
        t = float(min(max(t, xp[0]), xp[-1]))
        i = int(np.searchsorted(xp, t, side="right") - 1)
        if i >= xp.size - 1:
            return col[:, -1].copy()
        slope = (col[:, i + 1] - col[:, i]) / (xp[i + 1] - xp[i])
        return slope * (t - xp[i]) + col[:, i]

    def plane_arrays(self, t: float, plane: str) -> dict[str, np.ndarray]:
        """Per-run (A (R,2,2), B (R,2), E_wind (R,2), omega, zeta, sigma, kf (R,3))."""
        c = {k: self._interp(v, t) for k, v in self.rigid.items()}
        z_a, z_q, m_a, m_q, b_a, b_q, z_aero = rigid_coefficients(c, plane)
        md = self.modes[plane]
        mi = {k: np.stack([self._interp(v[:, :, j], t) for j in range(3)], axis=1)
              for k, v in md.items()}
        A = np.stack([np.stack([z_a, z_q], -1), np.stack([m_a, m_q], -1)], -2)
        return {"A": A, "B": np.stack([b_a, b_q], -1), "E": np.stack([z_aero, m_a], -1),
                "omega": mi["omega"], "zeta": mi["zeta"], "sigma": mi["sigma"],
                "kf": mi["K"] * mi["f"]}

    def vehicle(self, r: int) -> Vehicle:
        """The scalar Vehicle of run r (needs ``raw``, the base file's mapping)."""
        import copy

        data = copy.deepcopy(self.raw)
        n = self.times.size
        for k, col in self.rigid.items():
            data["rigid"][k] = [float(v) for v in col[r]] if n else col[r]
        for plane in PLANES:
            for j in range(3):
                for k in ("omega", "zeta", "sigma", "f", "K"):
                    data["modes"][plane][j][k] = [float(v) for v in self.modes[plane][k][r, :, j]]
        return Vehicle(data, source=f"<run {r}>")


def _continuous(pa: dict, servo) -> np.ndarray:
    """Batched ``plane_matrices`` in augmented form: (R, 16, 16) = [[A, b_u, E], 0]."""
    R = pa["A"].shape[0]
    n_in = 1 + NW
    M = np.zeros((R, NX + n_in, NX + n_in))
    M[:, 0:2, 0:2] = pa["A"]
    M[:, 0:2, 9] = pa["B"]
    M[:, 2, 1] = 1.0
    for j in range(3):
        M[:, 3 + j, 6 + j] = 1.0
        M[:, 6 + j, 3 + j] = -pa["omega"][:, j] ** 2
        M[:, 6 + j, 6 + j] = -(2.0 * pa["zeta"][:, j] * pa["omega"][:, j])
        M[:, 6 + j, 9] = pa["kf"][:, j]
        M[:, 6 + j, NX + 1 + 1 + j] = 1.0
    M[:, 9, 10] = 1.0
    M[:, 10, 9] = -servo.omega_n**2
    M[:, 10, 10] = -2.0 * servo.zeta * servo.omega_n
    M[:, 10, NX] = servo.omega_n**2
    M[:, 0:2, NX + 1] = pa["E"]
    return M


# ---------------------------------------------------------------------- estimator
def short_window_estimator(bands: Sequence[Band], fs: float, duration_s: float
                           ) -> SubbandEstimator:
    """The scalar estimator the batch reproduces: the long-lag refinement (step 3b) kept
    out of a run of ``duration_s`` by one long level whose lag exceeds the run (its sums
    never fill, so the short-window estimate is output and no change test runs).
    The options that change the per-sample algorithm beyond steps 1-4 (neighbour
    cancellation, transient annihilator, fast path) are off."""
    return SubbandEstimator(bands, fs=fs, long_lags=(float(duration_s) + 1.0,),
                            long_windows=(1.0,), cancel=False, annihilate=0, fast=False)


class BatchEstimator:
    """Steps 1-4 of :class:`SubbandEstimator` over (B, planes) inputs (module docstring)."""

    def __init__(self, bands: Sequence[Sequence[Band]], fs: float, batch: int,
                 duration_s: float):
        self.est = [short_window_estimator(b, fs, duration_s) for b in bands]
        e0 = self.est[0]
        for e in self.est:
            if e.n_dft != e0.n_dft or e.decimation != e0.decimation or e.n_window != e0.n_window:
                raise ValueError("planes need the same DFT size, decimation and window")
        self.n_dft, self.D, self.n_win = e0.n_dft, e0.decimation, e0.n_window
        P = len(bands)
        nb = e0.n_modes
        self.P, self.nb = P, nb
        C = P * nb
        self.plane_of = np.repeat(np.arange(P), nb)
        cat = lambda f: np.array([f(e, j) for e in self.est for j in range(nb)])  # noqa: E731
        self.bins = cat(lambda e, j: e.bins[j])
        self.centres = cat(lambda e, j: e.centres[j])
        self.tau = cat(lambda e, j: e.tau[j])
        self.rho = np.abs(cat(lambda e, j: e.rho_n[j]))
        self.lags = cat(lambda e, j: e.lags[j]).astype(int)
        self.n_lock = cat(lambda e, j: e.n_lock[j]).astype(int)
        self.lo = cat(lambda e, j: e.bands[j].lo)
        self.hi = cat(lambda e, j: e.bands[j].hi)
        self.nominal = cat(lambda e, j: e.bands[j].nominal)
        self.tol = cat(lambda e, j: e._edge_tol[j])
        self.lock_on, self.lock_off = e0.lock_on_db, e0.lock_off_db
        self.pen = e0.fill_penalty_db
        self.lam, self.fs_dec = e0._coarse_lambda, e0._fs_dec
        hp = [e._hp for e in self.est]
        if any(h is None for h in hp):
            raise ValueError("the batched estimator needs the high-pass")
        self.hp = np.array(hp)  # (P, 5)
        nsec = len(e0._sos[0])
        self.sos = np.array([e._sos[j] for e in self.est for j in range(nb)])  # (C, nsec, 5)
        ang = -2.0 * math.pi * np.arange(self.n_dft) / self.n_dft
        self.tw = np.cos(ang) + 1j * np.sin(ang)
        self.C, self.nsec = C, nsec
        Bn = batch
        self.idx = np.zeros(C, dtype=np.int64)
        self.dc = 0
        self.hs = np.zeros((2, Bn, P))
        self.fst = np.zeros((nsec, 2, Bn, C), dtype=complex)
        self.zring = np.zeros((Bn, C, int(self.lags.max())), dtype=complex)
        self.zpos = np.zeros(C, dtype=np.int64)
        L = int(self.n_lock.max())
        self.pring = np.zeros((Bn, C, L), dtype=complex)
        self.wring = np.zeros((Bn, C, L))
        self.ppos = np.zeros(C, dtype=np.int64)
        self.filled = -self.lags.copy()
        self.zprev = np.zeros((Bn, C), dtype=complex)
        self.r1 = np.zeros((Bn, C), dtype=complex)
        self.r_est = np.zeros((Bn, C), dtype=complex)
        self.p_est = np.zeros((Bn, C))
        self.r_lock = np.zeros((Bn, C), dtype=complex)
        self.p_lock = np.zeros((Bn, C))
        self.omega = np.broadcast_to(self.nominal, (Bn, C)).copy()
        self.lock = np.zeros((Bn, C), dtype=bool)
        self.snr = np.full((Bn, C), SNR_FLOOR_DB)  # EstimatorOutput.snr_db (lock-window band SNR)
        self._ar = np.arange(C)

    def _snr_db(self, r_abs: np.ndarray, p: np.ndarray) -> np.ndarray:
        with np.errstate(divide="ignore", invalid="ignore"):
            c = r_abs / p
            snr = (c - self.rho) / (1.0 - c)
            db = 10.0 * np.log10(np.where(snr > 1e-3, snr, 1.0))
        db = np.where(snr <= 1e-3, SNR_FLOOR_DB, np.minimum(db, SNR_CEIL_DB))
        db = np.where(c >= 1.0, SNR_CEIL_DB, db)
        return np.where(p <= 0.0, SNR_FLOOR_DB, db)

    def update(self, q: np.ndarray) -> bool:
        """One sample of the INS rates q (B, P); returns True at a decimated update."""
        i = self.idx + self.bins
        self.idx = np.where(i >= self.n_dft, i - self.n_dft, i)
        self.dc += 1
        if self.dc >= self.D:
            self.dc = 0
        b0, b1, b2, a1, a2 = (self.hp[:, i] for i in range(5))
        h1, h2 = self.hs
        v = b0 * q + h1
        self.hs[0] = b1 * q - a1 * v + h2
        self.hs[1] = b2 * q - a2 * v
        u = v[:, self.plane_of] * self.tw[self.idx]
        for s in range(self.nsec):
            b0, b1, b2, a1, a2 = (self.sos[:, s, i] for i in range(5))
            st0, st1 = self.fst[s]
            y = b0 * u + st0
            self.fst[s, 0] = b1 * u - a1 * y + st1
            self.fst[s, 1] = b2 * u - a2 * y
            u = y
        if self.dc == 0:
            self._decimated(u)
            return True
        return False

    def _decimated(self, z: np.ndarray) -> None:
        ar = self._ar
        zl = self.zring[:, ar, self.zpos]
        self.zring[:, ar, self.zpos] = z
        zp = self.zpos + 1
        self.zpos = np.where(zp >= self.lags, 0, zp)
        prod = z * zl.conj()
        pw = np.abs(prod)
        k = self.ppos
        ke = k - self.n_win
        ke = np.where(ke < 0, ke + self.n_lock, ke)
        r_est = self.r_est + prod - self.pring[:, ar, ke]
        p_est = self.p_est + pw - self.wring[:, ar, ke]
        r_lock = self.r_lock + prod - self.pring[:, ar, k]
        p_lock = self.p_lock + pw - self.wring[:, ar, k]
        self.pring[:, ar, k] = prod
        self.wring[:, ar, k] = pw
        k = k + 1
        for c in np.flatnonzero(k >= self.n_lock):  # wrapped: re-sum (as the scalar)
            k[c] = 0
            nl = self.n_lock[c]
            r_lock[:, c] = self.pring[:, c, :nl].sum(axis=1)
            p_lock[:, c] = self.wring[:, c, :nl].sum(axis=1)
            r_est[:, c] = self.pring[:, c, nl - self.n_win:nl].sum(axis=1)
            p_est[:, c] = self.wring[:, c, nl - self.n_win:nl].sum(axis=1)
        self.ppos = k
        self.r_est, self.p_est, self.r_lock, self.p_lock = r_est, p_est, r_lock, p_lock
        self.filled = np.where(self.filled < self.n_lock, self.filled + 1, self.filled)
        snr_est = self._snr_db(np.abs(r_est), p_est)
        snr_lock = self._snr_db(np.abs(r_lock), p_lock)
        self.snr = snr_lock
        prev = self.lock
        with np.errstate(divide="ignore"):
            need = self.lock_on + self.pen * np.log10(self.n_lock / np.maximum(self.filled, 1))
        acquire = (self.filled >= self.n_win) & (snr_lock >= need)
        locked = np.where(prev, snr_lock >= self.lock_off, acquire)
        om = self.centres + np.arctan2(r_est.imag, r_est.real) / self.tau
        r1 = self.lam * self.r1 + z * self.zprev.conj()
        self.zprev = z
        self.r1 = r1
        om1 = self.centres + np.arctan2(r1.imag, r1.real) * self.fs_dec
        inside = (self.lo - self.tol <= om1) & (om1 <= self.hi + self.tol)
        locked &= inside
        upd = locked & (snr_est >= self.lock_off)
        self.omega = np.where(upd, np.clip(om, self.lo, self.hi), self.omega)
        self.lock = locked

    def outputs(self) -> tuple[np.ndarray, np.ndarray]:
        """(omega_hat, lock), each (B, P, n_modes)."""
        B = self.omega.shape[0]
        return self.omega.reshape(B, self.P, self.nb), self.lock.reshape(B, self.P, self.nb)

    def snr_db(self) -> np.ndarray:
        """Band SNR (dB) as EstimatorOutput.snr_db, (B, P, n_modes)."""
        return self.snr.reshape(self.snr.shape[0], self.P, self.nb)


# ---------------------------------------------------------------------- the loop
@dataclass
class BatchResult:
    """Recorded series, index [r, m, k(, plane)] (pitch and yaw)."""

    modes: tuple[str, ...]
    rate_hz: float
    rate_truth: np.ndarray  # (R, M, n, 2) plant-truth q_T = q_r - q_b (the scored rate)
    ins_rate: np.ndarray | None  # (R, M, n, 2) measured INS rate, if recorded
    delta: np.ndarray  # (R, M, n, 2)
    omega_true: np.ndarray  # (R, n_blocks, 2, 3) truth at each refresh (block-constant)
    omega_hat: np.ndarray | None  # (R, M, n, 2, 3) if recorded
    lock: np.ndarray | None
    rigid: np.ndarray | None  # (R, M, n, 2, 3) if recorded
    stable: np.ndarray  # (R, M) bool
    diverged_at: np.ndarray  # (R, M) tick or -1
    servo_clamps: np.ndarray  # (R, M)
    update_every: int

    def truth_omega(self, r: int, n: int) -> np.ndarray:
        """(n, 2, 3) true modal frequencies per tick of run r."""
        idx = np.minimum(np.arange(n) // self.update_every, self.omega_true.shape[1] - 1)
        return self.omega_true[r, idx]


def simulate_batch(
    bv: BatchVehicle, model: Vehicle, scenarios: Sequence[Scenario], *,
    modes: Sequence[str] = MODES, bands: Sequence[Sequence[Band]] | None = None,
    duration: float | None = None, record_full: bool = False, substeps: int = 2,
    design: ProposedDesign = DEFAULT_DESIGN, progress=None,
) -> BatchResult:
    """Run R runs (plant ``bv``, per-run ``scenarios``) for each of ``modes`` at once.

    ``model`` is the controller's (nominal) vehicle; ``bands`` the estimator bands per plane
    (needed by adaptive-notch / proposed).  Scenarios must share rate, window, program,
    gusts, turbulence time constant and model update; seeds, sensor noise, modal excitation
    and turbulence level may differ per run.
    """
    modes = tuple(modes)
    R, M = bv.n, len(modes)
    sc0 = scenarios[0]
    if len(scenarios) != R:
        raise ValueError("one scenario per run")
    for sc in scenarios:
        if sc.faults:
            raise NotImplementedError("faults are not batched")
        if sc.sensor.latency_samples:
            raise NotImplementedError("INS latency is not batched")
        if (sc.rate_hz, sc.flight_time_start_s, sc.frozen_time, sc.model_update_s,
                sc.turbulence_tau_s) != (sc0.rate_hz, sc0.flight_time_start_s, sc0.frozen_time,
                                         sc0.model_update_s, sc0.turbulence_tau_s):
            raise ValueError("scenarios differ in a shared field")
    rate = sc0.rate_hz
    dt = 1.0 / rate
    n = int(round((duration or sc0.duration_s) * rate))
    servo = bv.base.servo
    ticks = servo.delay_s * rate
    nd = int(np.floor(ticks + 1e-9))
    if (ticks - nd) * dt > 1e-12:
        raise NotImplementedError("fractional transport delay is not batched")
    update_every = max(1, int(round(sc0.model_update_s * rate)))
    h = dt / substeps
    mi = {m: i for i, m in enumerate(modes)}
    need_est = any(m in ("adaptive-notch", "proposed") for m in modes)
    est_modes = [m for m in modes if m in ("adaptive-notch", "proposed")]
    if need_est and bands is None:
        raise ValueError("bands needed for the estimator-driven modes")

    # per-run noise parameters
    seeds = [sc.seed for sc in scenarios]
    rn = np.array([sc.sensor.rate_noise_rad_s for sc in scenarios])[:, None, None]
    an = np.array([sc.sensor.angle_noise_rad for sc in scenarios])[:, None, None]
    bias = np.array([sc.sensor.rate_bias_rad_s for sc in scenarios])[:, None, None]
    quant = np.array([sc.sensor.quantization_rad_s for sc in scenarios])
    modal_exc = np.array([np.tile(sc.modal_excitation, 2) for sc in scenarios])  # (R, 6)
    has_buffet = np.array([bool(np.any(sc.modal_excitation > 0.0)) for sc in scenarios])
    turb_rad = np.array([sc.turbulence_rad for sc in scenarios])
    decay = math.exp(-dt / sc0.turbulence_tau_s)
    turb_gain = turb_rad * math.sqrt(1.0 - decay**2)
    rng_buf = [np.random.default_rng([s, 1]) for s in seeds]
    rng_ins = [np.random.default_rng([s, 2]) for s in seeds]
    rng_turb = [np.random.default_rng([s, 3]) for s in seeds]
    buf_blk = ins_blk = turb_blk = None

    # state
    xv = np.zeros((R, M, 2, NX + 2 + NW))  # per plane: x(11), u_old, u_new, w(4)
    cmd_ring = np.zeros((R, M, 2, nd + 2))
    ring_pos = 0  # index of the oldest element
    turb = np.zeros((R, 2))
    lim_defl = servo.max_deflection_rad
    rate_lim = servo.max_rate_rad_s
    step_lim = rate_lim * dt / substeps
    stable = np.ones((R, M), dtype=bool)
    diverged_at = np.full((R, M), -1)
    clamps = np.zeros((R, M), dtype=np.int64)
    rate_truth = np.empty((R, M, n, 2))
    ins_rate = np.empty((R, M, n, 2)) if record_full else None
    delta_rec = np.empty((R, M, n, 2))
    n_blocks = (n - 1) // update_every + 1
    omega_true = np.empty((R, n_blocks + 1, 2, 3))
    rec_hat = np.empty((R, M, n, 2, 3)) if record_full and need_est else None
    rec_lock = np.zeros((R, M, n, 2, 3), dtype=bool) if record_full and need_est else None
    rec_rigid = np.empty((R, M, n, 2, 3)) if record_full else None

    est = {m: BatchEstimator(bands, rate, R, n * dt) for m in est_modes}
    # controller state
    kth = np.zeros(2)
    kq = np.zeros(2)
    gains = None
    models = None
    notch_st = {m: np.zeros((R, 2, 2, 3, 2)) for m in ("notch", "adaptive-notch") if m in mi}
    fixed_coef = None
    held_an = np.full((R, 2, 3), np.nan)
    hpp = butter_highpass2(design.highpass_rad_s, dt)
    pst = {"h": np.zeros((2, R, 2))}

    pp = ProposedState(design, dt, model.crossover_rad_s, lead=(R, 2))

    step_mat = None
    sigma = None
    refreshed = False

    def refresh(k: int) -> None:
        nonlocal step_mat, sigma
        t_f = sc0.flight_time(k * dt)
        blocks = []
        sig, om = [], []
        for plane in PLANES:
            pa = bv.plane_arrays(t_f, plane)
            E = expm(_continuous(pa, servo) * h)  # (R, 16, 16)
            mat = np.zeros((R, NX, NX + 2 + NW))
            mat[:, :, :NX] = E[:, :NX, :NX]
            mat[:, :, NX + 1] = E[:, :NX, NX]  # u_new (delay_frac = 0: old input unused)
            mat[:, :, NX + 2:] = E[:, :NX, NX + 1:]
            blocks.append(mat)
            sig.append(pa["sigma"])
            om.append(pa["omega"])
        step_mat = np.stack(blocks, axis=1)[:, None]  # (R, 1, 2, 11, 17)
        sigma = np.stack(sig, axis=1)  # (R, 2, 3)
        omega_true[:, k // update_every] = np.stack(om, axis=1)

    def schedule(k: int) -> None:
        nonlocal gains, models, fixed_coef
        t_f = sc0.flight_time(k * dt)
        st = model.at(t_f)
        models = [st.plane(p) for p in PLANES]
        gains = [design_gains(m, st.servo, crossover_rad_s=model.crossover_rad_s,
                              phase_margin_deg=model.phase_margin_deg) for m in models]
        kth[:] = [g.k_theta for g in gains]
        kq[:] = [g.k_q for g in gains]
        nom = np.array([m.omega for m in models])  # (2, 3)
        fixed_coef = notch_coefficients(nom, FIXED_NOTCH.zeta_z, FIXED_NOTCH.zeta_p, dt)
        pst["nominal"] = nom
        pp.set_model(servo, ModelArrays.of(models, gains), nom)

    def notch_step(m: str, coef, rate_in, angle_in):
        stt = notch_st[m]  # (R, plane, signal, mode, 2)
        out = []
        for sgi, x in enumerate((rate_in, angle_in)):
            for j in range(3):
                b0, b1, b2, a1, a2 = (c[..., j] for c in coef)
                s0 = stt[:, :, sgi, j, 0]
                s1 = stt[:, :, sgi, j, 1]
                y = b0 * x + s0
                stt[:, :, sgi, j, 0] = b1 * x - a1 * y + s1
                stt[:, :, sgi, j, 1] = b2 * x - a2 * y
                x = y
            out.append(x)
        return out

    def proposed_step(rate_in, w_hat, lock, snr):
        b0, b1, b2, a1, a2 = hpp
        h1, h2 = pst["h"]
        x = b0 * rate_in + h1
        pst["h"][0] = b1 * rate_in - a1 * x + h2
        pst["h"][1] = b2 * rate_in - a2 * x
        total, dk_theta, dk_q, _ = proposed_tick(pp, x, w_hat, lock, snr)
        return total, dk_theta, dk_q

    refresh(0)
    every = max(1, n // 100)
    for k in range(n):
        if k % update_every == 0:
            schedule(k)
        bi = k % BLOCK
        if bi == 0:
            ins_blk = np.stack([g.standard_normal((BLOCK, 4)) for g in rng_ins], axis=1)
            turb_blk = np.stack([g.standard_normal((BLOCK, 2)) for g in rng_turb], axis=1)
            buf_blk = np.stack([g.standard_normal((BLOCK, 6)) for g in rng_buf], axis=1)
            buf_blk = buf_blk * modal_exc[None]
        x = xv[..., :NX]  # (R, M, 2, 11)
        # --- truth and INS (sample of tick k)
        g_dot = x[..., 6:9]
        gg = x[..., 3:6]
        sg = sigma[:, None]
        qb = ((sg[..., 0] * g_dot[..., 0] + sg[..., 1] * g_dot[..., 1])
              + sg[..., 2] * g_dot[..., 2])
        thb = ((sg[..., 0] * gg[..., 0] + sg[..., 1] * gg[..., 1]) + sg[..., 2] * gg[..., 2])
        nz = ins_blk[bi][:, None, :]  # (R, 1, 4)
        q_t = plant_rate(x[..., 1], qb)
        y_rate = q_t + (bias + rn * nz[..., 0:2])
        y_angle = x[..., 2] - thb + an * nz[..., 2:4]
        if np.any(quant > 0):
            qq = quant[:, None, None]
            y_rate = np.where(qq > 0, np.round(y_rate / np.where(qq > 0, qq, 1.0)) * qq, y_rate)
        rate_truth[:, :, k] = q_t
        if ins_rate is not None:
            ins_rate[:, :, k] = y_rate
        delta_rec[:, :, k] = x[..., 9]
        if rec_rigid is not None:
            rec_rigid[:, :, k] = x[..., 0:3]
        # --- controller
        theta_c = np.asarray(sc0.attitude_command(k * dt))
        u = np.empty((R, M, 2))
        for m, i in mi.items():
            rate_i, ang_i = y_rate[:, i], y_angle[:, i]
            if m in est:
                e = est[m]
                e.update(rate_i)
                w_hat, lock = e.outputs()
                if rec_hat is not None:
                    rec_hat[:, i, k] = w_hat
                    rec_lock[:, i, k] = lock
            if m == "none":
                u[:, i] = (kth + 0.0) * (theta_c - ang_i) - (kq + 0.0) * rate_i + 0.0
            elif m == "notch":
                rf, af = notch_step(m, fixed_coef, rate_i, ang_i)
                u[:, i] = (kth + 0.0) * (theta_c - af) - (kq + 0.0) * rf + 0.0
            elif m == "adaptive-notch":
                nom = pst["nominal"]
                held_an = np.where(lock, w_hat / nom, held_an)
                cen = np.where(lock, w_hat, np.where(np.isnan(held_an), nom, held_an * nom))
                coef = notch_coefficients(cen, ADAPTIVE_NOTCH.zeta_z, ADAPTIVE_NOTCH.zeta_p,
                                            dt)
                rf, af = notch_step(m, coef, rate_i, ang_i)
                u[:, i] = (kth + 0.0) * (theta_c - af) - (kq + 0.0) * rf + 0.0
            elif m == "proposed":
                comp, dkt, dkq = proposed_step(rate_i, w_hat, lock, e.snr_db())
                u[:, i] = (kth + dkt) * (theta_c - ang_i) - (kq + dkq) * rate_i + comp
            else:
                raise ValueError(f"unknown mode {m!r}")
        # --- divergence (as simulate: on the truth of tick k)
        bad = ~((np.abs(x[..., 0, 1]) < DIVERGED_RATE) & (np.abs(x[..., 1, 1]) < DIVERGED_RATE))
        newly = bad & stable
        if np.any(newly):
            diverged_at[newly] = k
            stable &= ~newly
        # --- plant step
        finite = np.isfinite(u)
        u = np.where(finite, u, 0.0)
        over = np.any(np.abs(u) > lim_defl, axis=-1)
        u = np.clip(u, -lim_defl, lim_defl)
        clamps += over | ~np.all(finite, axis=-1)
        cmd_ring[..., ring_pos] = u
        ring_pos = (ring_pos + 1) % (nd + 2)
        xv[..., NX] = cmd_ring[..., ring_pos]  # oldest: u[k-n-1]
        xv[..., NX + 1] = cmd_ring[..., (ring_pos + 1) % (nd + 2)]  # u[k-n]
        wind = turb.copy()
        for gust in sc0.gusts:
            tau = k * dt - gust.start_s
            if 0.0 <= tau <= gust.duration_s:
                p = 0 if gust.plane == "pitch" else 1
                wind[:, p] += 0.5 * gust.amplitude_rad * (1.0 - math.cos(
                    2.0 * math.pi * tau / gust.duration_s))
        xv[..., NX + 2] = wind[:, None, :]
        bb = np.where(has_buffet[:, None], buf_blk[bi], 0.0)
        xv[..., 0, NX + 3:] = bb[:, None, 0:3]
        xv[..., 1, NX + 3:] = bb[:, None, 3:6]
        for _ in range(substeps):
            prev = xv[..., 9].copy()
            xv[..., :NX] = np.matmul(step_mat, xv[..., None])[..., 0]
            # servo limits (Plant._clamp_servo)
            rt, df = xv[..., 10], xv[..., 9]
            inc = df - prev
            c1 = (inc > step_lim) | (inc < -step_lim)
            df = np.where(c1, prev + np.where(inc > 0.0, step_lim, -step_lim), df)
            c2 = (rt > rate_lim) | (rt < -rate_lim)
            rt = np.where(c2, np.where(rt > 0.0, rate_lim, -rate_lim), rt)
            c3 = (df > lim_defl) | (df < -lim_defl)
            rt = np.where(c3 & (rt * df > 0.0), 0.0, rt)
            df = np.where(c3, np.where(df > 0.0, lim_defl, -lim_defl), df)
            xv[..., 9], xv[..., 10] = df, rt
            clamps += np.sum(c1 | c2 | c3, axis=-1)
        if np.any(~stable):
            xv[~stable] = 0.0
        if np.any(turb_rad > 0.0):
            tb = turb_gain[:, None] * turb_blk[bi]
            turb = np.where(turb_rad[:, None] > 0.0, decay * turb + tb, turb)
        if (k + 1) % update_every == 0 and not sc0.frozen_time:
            refresh(k + 1)
        elif (k + 1) % update_every == 0:
            omega_true[:, (k + 1) // update_every] = omega_true[:, k // update_every]
        if progress is not None and k % every == 0:
            progress(k / n)
    del refreshed
    return BatchResult(
        modes=modes, rate_hz=rate, rate_truth=rate_truth, ins_rate=ins_rate, delta=delta_rec,
        omega_true=omega_true, omega_hat=rec_hat, lock=rec_lock, rigid=rec_rigid,
        stable=stable, diverged_at=diverged_at, servo_clamps=clamps,
        update_every=update_every,
    )
