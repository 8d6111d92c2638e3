r"""Per-run vehicle tables of the batched loop, and the batched plant ZOH with servo clamp.

:class:`BatchVehicle`: R vehicles sharing the table times of a base vehicle, each run's
rigid and modal columns scaled (the Monte Carlo dispersion); interpolation is np.interp's
formula, so run r's numbers are those of the scalar :class:`~flv_ros.core.vehicle.Vehicle`
``vehicle(r)``.

:class:`BatchPlant`: the plant of :mod:`flv_ros.core.plant` over a leading batch axis
(run r, control mode m, plane p), state per plane x (11) followed by the held inputs
[u[k-n-1], u[k-n], alpha_w, d1..d3]::

    [x; v]+ = [Phi_i | Gamma_i] [x; v]    per sub-step i (exact ZOH, :mod:`~flv_ros.core.plant_zoh`)

refreshed for all runs by one batched ``scipy.linalg.expm``; after each sub-step the servo
limits as ``Plant._clamp_servo``: the increment of delta limited to rate_max h, delta'
clamped to the rate limit, delta to the deflection limit (delta' zeroed when pushing
outward).  Commands are clamped to the deflection limit before the delay line (a whole
number of ticks: a fractional transport delay is not batched).  Per run (the joint-box
dispersion, :mod:`flv_ros.core.mc_joint`): the servo natural frequency
omega_n,r = omega_n s_r and an extra delay of e_r whole ticks, u[k - n - e_r] read from a
delay line of n + max(e) + 2 commands.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import expm

from flv_ros.core.plant_zoh import NW, NX
from flv_ros.core.vehicle import PLANES, Servo, Vehicle, rigid_coefficients

NV = NX + 2 + NW  # per plane: x (11), u_old, u_new, w (4)


class BatchVehicle:
    """R vehicles sharing the table times of ``base``; each run's tables scaled.

    ``rigid_scale[key]`` (R,) multiplies a rigid column; ``mode_scale[plane][key]`` (R, 3)
    multiplies a modal column (omega, zeta, sigma, f, K).  ``vehicle(r)`` builds the
    scalar :class:`Vehicle` of run r (same numbers) for validation.
    """

    def __init__(self, base: Vehicle, n_runs: int, *, rigid_scale: dict | None = None,
                 mode_scale: dict | None = None, raw: dict | None = None,
                 servo_scale: np.ndarray | None = None,
                 extra_delay_s: np.ndarray | None = None):
        self.base = base
        self.servo_scale = None if servo_scale is None else np.asarray(servo_scale, float)
        self.extra_delay_s = None if extra_delay_s is None else np.asarray(extra_delay_s, float)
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
        data = copy.deepcopy(self.raw)
        n = self.times.size
        for k, col in self.rigid.items():
            data["rigid"][k] = [float(v) for v in col[r]] if n else col[r]
        for plane in PLANES:
            for j in range(3):
                for k in ("omega", "zeta", "sigma", "f", "K"):
                    data["modes"][plane][j][k] = [float(v) for v in self.modes[plane][k][r, :, j]]
        sv = data["servo"]
        if self.servo_scale is not None:
            sv["omega_n"] = float(sv["omega_n"]) * float(self.servo_scale[r])
        if self.extra_delay_s is not None:
            sv["delay_s"] = self.servo(r).delay_s
        return Vehicle(data, source=f"<run {r}>")

    def servo(self, r: int) -> Servo:
        """The servo of run r (natural frequency and delay dispersed)."""
        sv = self.base.servo
        wn = sv.omega_n * (1.0 if self.servo_scale is None else float(self.servo_scale[r]))
        e = 0.0 if self.extra_delay_s is None else float(self.extra_delay_s[r])
        return replace(sv, omega_n=wn, delay_s=sv.delay_s + e)

    def extra_delay_ticks(self, dt: float) -> np.ndarray | None:
        """The extra delay of each run in ticks of ``dt`` (R,) (None: no extra delay)."""
        if self.extra_delay_s is None:
            return None
        ticks = np.rint(self.extra_delay_s / dt)
        if np.any(np.abs(ticks * dt - self.extra_delay_s) > 1e-12):
            raise NotImplementedError("a fractional extra delay is not batched")
        return ticks.astype(np.int64)


def augmented_matrices(pa: dict, servo: Servo, omega_n: np.ndarray | None = None
                       ) -> np.ndarray:
    """Batched ``plane_matrices`` in augmented form: (R, 16, 16) = [[A, b_u, E], 0], the
    servo natural frequency ``omega_n`` (R,) per run (None: the servo's)."""
    R = pa["A"].shape[0]
    wn = servo.omega_n if omega_n is None else omega_n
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
    M[:, 10, 9] = -wn**2
    M[:, 10, 10] = -2.0 * servo.zeta * wn
    M[:, 10, NX] = wn**2
    M[:, 0:2, NX + 1] = pa["E"]
    return M


@dataclass
class BatchPlant:
    """Plant state over (R, M, 2) planes and its ZOH kernel (module docstring)."""

    servo: Servo
    lead: tuple[int, int]  # (R, M)
    dt: float
    substeps: int
    delay_ticks: int
    extra_ticks: np.ndarray | None = None  # (R,) whole ticks added per run
    xv: np.ndarray = field(init=False)  # (R, M, 2, NV) states and held inputs
    ring: np.ndarray = field(init=False)  # (R, M, 2, n + 2) delay line of the commands
    ring_pos: int = field(init=False)  # index of the oldest element
    step_mat: np.ndarray | None = field(init=False)  # (R, 1, 2, NX, NV)
    sigma: np.ndarray | None = field(init=False)  # (R, 2, 3) modal slopes
    omega: np.ndarray | None = field(init=False)  # (R, 2, 3) modal frequencies

    def __post_init__(self) -> None:
        R, M = self.lead
        self.xv = np.zeros((R, M, 2, NV))
        e_max = 0 if self.extra_ticks is None else int(self.extra_ticks.max())
        self.ring = np.zeros((R, M, 2, self.delay_ticks + e_max + 2))
        # read offset of each run from the oldest slot (module docstring)
        self.offset = (None if self.extra_ticks is None
                       else (e_max - self.extra_ticks)[:, None, None, None])
        self.ring_pos = 0
        self.step_mat = self.sigma = self.omega = None

    @property
    def x(self) -> np.ndarray:
        """The plant states (R, M, 2, 11) (a view)."""
        return self.xv[..., :NX]

    def refresh(self, bv: BatchVehicle, t_f: float) -> None:
        """Sub-step matrices of every run at flight time ``t_f`` (one batched expm)."""
        R = self.lead[0]
        h = self.dt / self.substeps
        blocks, sig, om = [], [], []
        for plane in PLANES:
            pa = bv.plane_arrays(t_f, plane)
            wn = None if bv.servo_scale is None else self.servo.omega_n * bv.servo_scale
            E = expm(augmented_matrices(pa, self.servo, wn) * h)  # (R, 16, 16)
            mat = np.zeros((R, NX, NV))
            mat[:, :, :NX] = E[:, :NX, :NX]
            mat[:, :, NX + 1] = E[:, :NX, NX]  # u_new (delay_frac = 0: old input unused)
            mat[:, :, NX + 2:] = E[:, :NX, NX + 1:]
            blocks.append(mat)
            sig.append(pa["sigma"])
            om.append(pa["omega"])
        self.step_mat = np.stack(blocks, axis=1)[:, None]  # (R, 1, 2, 11, 17)
        self.sigma = np.stack(sig, axis=1)  # (R, 2, 3)
        self.omega = np.stack(om, axis=1)

    def step(self, u: np.ndarray, wind: np.ndarray, buffet: np.ndarray) -> np.ndarray:
        """Advance one tick with the commands ``u`` (R, M, 2), the wind (R, 2) and the
        modal forces (R, 6); returns the servo clamp count of each (run, mode)."""
        sv = self.servo
        lim_defl, rate_lim = sv.max_deflection_rad, sv.max_rate_rad_s
        step_lim = rate_lim * self.dt / self.substeps
        xv = self.xv
        finite = np.isfinite(u)
        u = np.where(finite, u, 0.0)
        over = np.any(np.abs(u) > lim_defl, axis=-1)
        u = np.clip(u, -lim_defl, lim_defl)
        clamps = (over | ~np.all(finite, axis=-1)).astype(np.int64)
        nr = self.ring.shape[-1]
        self.ring[..., self.ring_pos] = u
        self.ring_pos = (self.ring_pos + 1) % nr
        if self.offset is None:
            xv[..., NX] = self.ring[..., self.ring_pos]  # oldest: u[k-n-1]
            xv[..., NX + 1] = self.ring[..., (self.ring_pos + 1) % nr]  # u[k-n]
        else:  # u[k-n-e_r-1], u[k-n-e_r]
            i = (self.ring_pos + self.offset) % nr
            xv[..., NX] = np.take_along_axis(self.ring, i, axis=-1)[..., 0]
            xv[..., NX + 1] = np.take_along_axis(self.ring, (i + 1) % nr, axis=-1)[..., 0]
        xv[..., NX + 2] = wind[:, None, :]
        xv[..., 0, NX + 3:] = buffet[:, None, 0:3]
        xv[..., 1, NX + 3:] = buffet[:, None, 3:6]
        for _ in range(self.substeps):
            prev = xv[..., 9].copy()
            xv[..., :NX] = np.matmul(self.step_mat, xv[..., None])[..., 0]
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
        return clamps
