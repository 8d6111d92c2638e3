"""Vehicle model: the seed's Eq. (1), (2) and (5) from a tabulated vehicle file.

Rigid pitch channel (Eq. 1, delta_2 = delta_4 = delta so the input terms double)::

    alpha' = Z_alpha alpha + Z_q q + b_alpha delta        theta' = q
    q'     = M_alpha alpha + M_q q + b_q delta

    Z_alpha = rho U0 S (Cz_alpha - Cx0) / (2 m) - T / (m U0)
    Z_q     = rho S D Cz_q / (4 m) + 1
    M_alpha = rho U0^2 S x_ac Cz_alpha / (2 Iy)
    M_q     = rho U0 S D^2 Cm_q / (4 Iy)
    b_alpha = -2 C_T / (m U0)           b_q = -2 C_T d_x / Iy

Yaw (beta, r, delta_1 = delta_3) by the same structure with the seed's signs::

    Y_beta = rho U0 S (Cy_beta - Cx0) / (2 m) - T / (m U0)     Y_r = rho S D Cy_r / (4 m) - 1
    N_beta = -rho U0^2 S x_ac Cy_beta / (2 Iz)                 N_r = rho U0 S D^2 Cn_r / (4 Iz)
    b_beta = +2 C_T / (m U0)                                    b_r = -2 C_T d_x / Iz

For x' = A x + B delta with x = (alpha, q) and output q, Eq. (2) follows as::

    q/delta = (a1 s + a2) / (s^2 + a3 s + a4)
    a1 = B2,  a2 = A21 B1 - A11 B2,  a3 = -(A11 + A22),  a4 = A11 A22 - A12 A21

which for pitch is a1 = b_q, a2 = M_alpha b_alpha - Z_alpha b_q, a3 = -(Z_alpha + M_q),
a4 = Z_alpha M_q - Z_q M_alpha (DESIGN §2).  Bending, Eq. (5), per plane and mode j::

    g_j'' + 2 zeta_j omega_j g_j' + omega_j^2 g_j = K_j f_j delta

All coefficients are tabulated over flight time and interpolated linearly (the same
values as ``numpy.interp``, all columns in one vectorized step).  The wind
angle of attack alpha_w enters the aerodynamic terms only: it adds
rho U0 S (Cz_alpha - Cx0)/(2 m) alpha_w to alpha' and M_alpha alpha_w to q'.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flv_ros.core.config import Reader, load_checked, packaged_data

PLANES = ("pitch", "yaw")
DEFAULT_CROSSOVER_RAD_S = 2.5  # the autopilot design crossover when the file gives none
N_MODES = 3
RIGID_KEYS = (
    "rho", "U0", "S", "D", "T", "m", "Iy", "Iz", "Cz_alpha", "Cx0", "Cz_q", "Cm_q",
    "Cy_beta", "Cy_r", "Cn_r", "x_ac", "C_T", "d_x",
)
POSITIVE_KEYS = {"rho", "U0", "S", "D", "T", "m", "Iy", "Iz", "C_T"}
MODE_KEYS = ("omega", "zeta", "sigma", "f", "K")


def default_vehicle_path() -> Path:
    """Path of the vehicle file shipped with the package."""
    return packaged_data("vehicle_default.yaml")


@dataclass(frozen=True)
class Servo:
    """Second-order TVC servo with limits and a transport delay (SI, radians)."""

    omega_n: float
    zeta: float
    max_deflection_rad: float
    max_rate_rad_s: float
    delay_s: float


@dataclass(frozen=True)
class PlaneModel:
    """Frozen-time model of one plane (pitch or yaw) at one flight time.

    ``A``/``B``: rigid (alpha, q) or (beta, r) dynamics; ``E_wind``: input vector of the
    wind angle; ``omega``, ``zeta``, ``sigma``, ``kf`` = K_j f_j: the three modes.
    """

    A: np.ndarray
    B: np.ndarray
    E_wind: np.ndarray
    omega: np.ndarray
    zeta: np.ndarray
    sigma: np.ndarray
    kf: np.ndarray

    @property
    def tf_coefficients(self) -> tuple[float, float, float, float]:
        """(a1, a2, a3, a4) of Eq. (2): rate / deflection = (a1 s + a2)/(s^2 + a3 s + a4)."""
        return rigid_tf_coefficients(self.A, self.B)


@dataclass(frozen=True)
class VehicleState:
    """The vehicle at one flight time ``t`` (s)."""

    t: float
    pitch: PlaneModel
    yaw: PlaneModel
    servo: Servo

    def plane(self, name: str) -> PlaneModel:
        return self.pitch if name == "pitch" else self.yaw


def rigid_coefficients(c: dict, plane: str) -> tuple:
    """Eq. (1) coefficients of one plane from the physical ones (module docstring).

    ``c`` maps the names of :data:`RIGID_KEYS` to floats or to arrays of equal shape
    (one value per run of a batch); returns ``(Z_alpha, Z_q, M_alpha, M_q, b_alpha, b_q,
    Z_aero)`` with ``Z_aero`` the aerodynamic part of Z_alpha (the wind-angle input).
    """
    rho, U0, S, D, T, m = c["rho"], c["U0"], c["S"], c["D"], c["T"], c["m"]
    if plane == "pitch":
        inertia = c["Iy"]
        z_aero = rho * U0 * S * (c["Cz_alpha"] - c["Cx0"]) / (2.0 * m)
        z_q = rho * S * D * c["Cz_q"] / (4.0 * m) + 1.0
        m_a = rho * U0**2 * S * c["x_ac"] * c["Cz_alpha"] / (2.0 * inertia)
        m_q = rho * U0 * S * D**2 * c["Cm_q"] / (4.0 * inertia)
        b_a = -2.0 * c["C_T"] / (m * U0)
    else:
        inertia = c["Iz"]
        z_aero = rho * U0 * S * (c["Cy_beta"] - c["Cx0"]) / (2.0 * m)
        z_q = rho * S * D * c["Cy_r"] / (4.0 * m) - 1.0
        m_a = -rho * U0**2 * S * c["x_ac"] * c["Cy_beta"] / (2.0 * inertia)
        m_q = rho * U0 * S * D**2 * c["Cn_r"] / (4.0 * inertia)
        b_a = 2.0 * c["C_T"] / (m * U0)
    z_a = z_aero - T / (m * U0)
    b_q = -2.0 * c["C_T"] * c["d_x"] / inertia
    return z_a, z_q, m_a, m_q, b_a, b_q, z_aero


def rigid_tf_coefficients(A: np.ndarray, B: np.ndarray) -> tuple[float, float, float, float]:
    """Eq. (2) coefficients of the rate output of a 2-state rigid model (see module doc)."""
    a1 = B[1]
    a2 = A[1, 0] * B[0] - A[0, 0] * B[1]
    a3 = -(A[0, 0] + A[1, 1])
    a4 = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return float(a1), float(a2), float(a3), float(a4)


class Vehicle:
    """A vehicle file: rigid coefficients and modal data tabulated over flight time.

    Parameters
    ----------
    data:
        The parsed YAML mapping.
    source:
        File name used in error messages.
    """

    def __init__(self, data: dict, *, source: str = "<vehicle>"):
        top = Reader(data, source=source)
        self.source = source
        self.name = top.string("name", "vehicle")
        self.times = np.asarray(top.number_list("flight_time_s", minimum=0.0))
        if self.times.size < 2:
            raise top.error("flight_time_s", "needs at least 2 flight-time points")
        if np.any(np.diff(self.times) <= 0.0):
            i = int(np.argmax(np.diff(self.times) <= 0.0)) + 1
            raise top.error(f"flight_time_s[{i}]", "flight-time table must be strictly increasing")
        n = self.times.size
        rigid = top.child("rigid")
        self.rigid = {
            k: self._column(rigid, k, n, positive=k in POSITIVE_KEYS) for k in RIGID_KEYS
        }
        modes = top.child("modes")
        self.modes: dict[str, dict[str, np.ndarray]] = {}
        for plane in PLANES:
            entries = modes.children(plane)
            if len(entries) != N_MODES:
                raise modes.error(
                    plane, f"needs exactly {N_MODES} bending modes, got {len(entries)}")
            cols = {k: [] for k in MODE_KEYS}
            for entry in entries:
                for k in MODE_KEYS:
                    cols[k].append(
                        self._column(entry, k, n, positive=k == "omega",
                                     minimum=0.0 if k == "zeta" else None)
                    )
            self.modes[plane] = {k: np.stack(v, axis=1) for k, v in cols.items()}  # (n, 3)
            om = self.modes[plane]["omega"]
            if np.any(np.diff(om, axis=1) <= 0.0):
                raise modes.error(plane, "modal frequencies must increase with the mode number")
        s = top.child("servo")
        self.servo = Servo(
            omega_n=s.number("omega_n", positive=True),
            zeta=s.number("zeta", positive=True),
            max_deflection_rad=s.number("max_deflection_rad", positive=True),
            max_rate_rad_s=s.number("max_rate_rad_s", positive=True),
            delay_s=s.number("delay_s", minimum=0.0, maximum=1.0),
        )
        ap = top.child("autopilot", {})
        self.crossover_rad_s = ap.number("crossover_rad_s", DEFAULT_CROSSOVER_RAD_S,
                                           positive=True)
        self.phase_margin_deg = ap.number("phase_margin_deg", 40.0, minimum=5.0, maximum=85.0)
        # every tabulated column side by side: at() interpolates them in one vectorized step
        # (it runs at each model refresh of the plant and the controller)
        cols = [self.rigid[k] for k in RIGID_KEYS]
        for plane in PLANES:
            cols += [self.modes[plane][k][:, j] for k in MODE_KEYS for j in range(N_MODES)]
        self._table = np.column_stack(cols)  # (n_times, 18 + 2 * 5 * 3)
        self._times_list = self.times.tolist()
        self._last_at: VehicleState | None = None

    @staticmethod
    def _column(
        reader: Reader, key: str, n: int, *, positive: bool = False, minimum: float | None = None
    ) -> np.ndarray:
        value = reader.raw(key)
        if isinstance(value, list):
            if len(value) != n:
                raise reader.error(key, f"table has {len(value)} values, flight_time_s has {n}")
            return np.asarray(reader.number_list(key, positive=positive, minimum=minimum))
        return np.full(n, reader.number(key, positive=positive, minimum=minimum))

    @property
    def t_start(self) -> float:
        return float(self.times[0])

    @property
    def t_end(self) -> float:
        return float(self.times[-1])

    def modal_omega(self, plane: str = "pitch") -> np.ndarray:
        """Modal frequencies tabulated over flight time, shape (n_times, 3), rad/s."""
        return self.modes[plane]["omega"].copy()

    def _row(self, t: float) -> np.ndarray:
        """All table columns at ``t`` (inside the table), as ``numpy.interp`` computes them:
        ``slope (t - t_j) + y_j`` with ``slope = (y_j+1 - y_j) / (t_j+1 - t_j)``, the
        tabulated value itself at a table point, and numpy's NaN fallbacks."""
        xs, tab = self._times_list, self._table
        j = bisect.bisect_right(xs, t) - 1
        if j >= len(xs) - 1 or xs[j] == t:
            return tab[j].copy()  # a fresh row: the models built from it own their arrays
        y0, y1 = tab[j], tab[j + 1]
        slope = (y1 - y0) / (xs[j + 1] - xs[j])
        row = slope * (t - xs[j]) + y0
        bad = np.isnan(row)
        if bad.any():  # numpy.interp: try the other end, then a flat segment
            row[bad] = (slope * (t - xs[j + 1]) + y1)[bad]
            flat = np.isnan(row) & (y0 == y1)
            row[flat] = y0[flat]
        return row

    def at(self, t: float) -> VehicleState:
        """Frozen-time model at flight time ``t`` (s), clamped to the table.

        Treat the result as read-only: the last one is kept and returned again for the
        same ``t`` (the plant and the controller refresh at the same flight times).
        """
        t = float(min(max(t, self.t_start), self.t_end))
        last = self._last_at
        if last is not None and last.t == t:
            return last
        self._last_at = last = self._at(t)
        return last

    def _at(self, t: float) -> VehicleState:
        row = self._row(t)
        values = row.tolist()
        nr = len(RIGID_KEYS)
        c = dict(zip(RIGID_KEYS, values[:nr], strict=True))
        per_plane = len(MODE_KEYS) * N_MODES
        planes = []
        for p, plane in enumerate(PLANES):
            o = nr + p * per_plane
            md = {k: row[o + i * N_MODES:o + (i + 1) * N_MODES] for i, k in enumerate(MODE_KEYS)}
            planes.append(self._plane(c, plane, md))
        return VehicleState(t=t, pitch=planes[0], yaw=planes[1], servo=self.servo)

    @staticmethod
    def _plane(c: dict, plane: str, md: dict[str, np.ndarray]) -> PlaneModel:
        z_a, z_q, m_a, m_q, b_a, b_q, z_aero = rigid_coefficients(c, plane)
        return PlaneModel(
            A=np.array([[z_a, z_q], [m_a, m_q]]),
            B=np.array([b_a, b_q]),
            E_wind=np.array([z_aero, m_a]),
            omega=md["omega"],  # views of the fresh row of this call
            zeta=md["zeta"],
            sigma=md["sigma"],
            kf=md["K"] * md["f"],
        )


def load_vehicle(path: str | Path | None = None) -> Vehicle:
    """Load and validate a vehicle file (``None``: the packaged default).

    Raises
    ------
    InputError
        Naming the file and the key path of the first problem found.
    """
    return load_checked(default_vehicle_path() if path is None else path,
                        lambda data, source: Vehicle(data, source=source), "vehicle")
