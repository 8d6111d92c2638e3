"""Flight controller: the scheduled rigid autopilot plus a vibration-control slot.

Per tick k ``V.prepare((rate_T pitch, rate_T yaw), est)`` (a mode that handles both
planes at once, as ``proposed`` does, computes here), then per plane p::

    V.observe(p, est_p)                                             # estimator output
    (rate_fb, angle_fb) = V.feedback(p, rate_T, angle_T)          # notch modes filter here
    u_v = V.component(p, rate_T, est_p);  (dK_theta, dK_q) = V.gain_correction(p)
    delta_p = (K_theta + dK_theta)(theta_c - angle_fb) - (K_q + dK_q) rate_fb + u_v

``V`` is the vibration control of the selected mode (:data:`VIBRATION_MODES`): ``none``
passes the measurement through and adds nothing; ``notch`` filters q_T and theta_T with
notches scheduled on the nominal modal frequencies; ``adaptive-notch`` centres them on the
estimator's omega_hat (:mod:`flv_ros.core.notch`); ``proposed`` leaves the feedback
untouched and adds vibration-cancelling components built from omega_hat and the model
(:mod:`flv_ros.core.vibration`).  Gains (and V's model) are refreshed
from the frozen-time vehicle at every model update (``scenario.model_update_s``), keyed
on the tick so that the offline loop and the ROS node agree exactly.

Stale or missing input (defined behaviour, DESIGN §6 / issue 7): each tick's sample
passes an :class:`~flv_ros.core.input_guard.InputGuard` (finite, tick newer than the last
accepted, not from the future).  A rejected or missing sample is replaced by the last
accepted one (zero-order hold of the measurement).  When no sample has been accepted for
more than ``STALE_TIMEOUT_S`` (20 ms = 10 ticks at 500 Hz) the controller is *degraded*:
its safe command is the rigid autopilot alone on the held measurement, the vibration
components faded out linearly over ``FADE_S`` (0.2 s); when fresh samples return they
fade back in over the same time.  Before the first accepted sample the command is zero.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from flv_ros.core.autopilot import AutopilotGains, design_gains
from flv_ros.core.designs.classical import StreamingFilter, classical_design, gain_corrections
from flv_ros.core.designs.oracle import ORACLE_DESIGN, ORACLE_TRACKER, TrueEstimate, true_estimates
from flv_ros.core.errors import InputError
from flv_ros.core.input_guard import InputGuard
from flv_ros.core.ins import InsSample
from flv_ros.core.notch import ADAPTIVE_NOTCH, FIXED_NOTCH, AdaptiveCentres, NotchPlane
from flv_ros.core.scenario import Scenario
from flv_ros.core.subband.tracker import TrackerState, track_tick
from flv_ros.core.vehicle import PLANES, Vehicle, VehicleState
from flv_ros.core.vibration import DEFAULT_DESIGN, ModelArrays, ProposedDesign
from flv_ros.core.vibration.planes import ProposedPlanes

STALE_TIMEOUT_S = 0.02  # s without an accepted sample before the controller degrades
FADE_S = 0.2  # s to fade the vibration components out (degraded) or back in


class VibrationControl:
    """No vibration control (mode ``none``); base class of the other modes."""

    name = "none"
    needs_estimator = False

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        self.vehicle = vehicle
        self.scenario = scenario
        self.rate_hz = rate_hz

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        """Called at each schedule refresh with the frozen-time vehicle and gains."""

    def set_plant_vehicle(self, vehicle: Vehicle) -> None:
        """The plant's vehicle, when it differs from the model (a dispersed run)."""

    def prepare(self, rates: tuple[float, float], estimates: Sequence[Any | None] | None
                ) -> None:
        """Called first at each tick with both planes' INS rates (rad/s) and
        EstimatorOutputs (or None)."""

    def observe(self, plane: int, estimate: Any | None) -> None:
        """Called at each tick, per plane, with the plane's EstimatorOutput (or None)."""

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        """Measurement fed to the rigid law (a notch would filter here)."""
        return rate, angle

    def component(self, plane: int, rate: float, estimate: Any | None) -> float:
        """Additive vibration-cancelling component of the command (rad)."""
        return 0.0

    def gain_correction(self, plane: int) -> tuple[float, float]:
        """(dK_theta, dK_q) added to the rigid gains at this tick (after ``component``)."""
        return 0.0, 0.0

    def frequency_in_use(self, plane: int) -> np.ndarray | None:
        """(3,) modal frequencies (rad/s) the vibration control acts at this tick, NaN
        where a mode's part is off; None for a mode of control without such frequencies."""
        return None


class NotchControl(VibrationControl):
    """``notch``: fixed notches at the scheduled nominal modal frequencies (feedback path)."""

    name = "notch"
    needs_estimator = False
    design = FIXED_NOTCH

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.planes = [NotchPlane(rate_hz, self.design) for _ in range(2)]
        NotchControl.update_model(self, vehicle.at(scenario.flight_time(0.0)), ())

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        self.nominal = [state.plane(p).omega for p in PLANES]
        for p in (0, 1):
            self.planes[p].set_centres(self.nominal[p])

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        return self.planes[plane].step(rate, angle)


class AdaptiveNotchControl(NotchControl):
    """``adaptive-notch``: the notches follow the sub-band estimator's locked omega_hat
    (``omega_subband`` of the tracked estimate)."""

    name = "adaptive-notch"
    needs_estimator = True
    design = ADAPTIVE_NOTCH

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.centres = [AdaptiveCentres() for _ in range(2)]

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        self.nominal = [state.plane(p).omega for p in PLANES]

    def observe(self, plane: int, estimate: Any | None) -> None:
        w, lock = (None, None) if estimate is None else (estimate.omega_subband, estimate.lock)
        self.planes[plane].set_centres(self.centres[plane].centres(self.nominal[plane], w, lock))


class ProposedControl(VibrationControl):
    """``proposed``: model-based components at the estimator's tracked frequency
    (omega_hat of the tracked estimate, :mod:`flv_ros.core.estimation`), no filter in the
    feedback path.

    Both planes run as one :class:`~flv_ros.core.vibration.planes.ProposedPlanes` over
    the plane axis (the Monte Carlo's kernel): the arithmetic of one plane at a time,
    with half the array operations per tick."""

    name = "proposed"
    needs_estimator = True
    design: ProposedDesign = DEFAULT_DESIGN

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.kernel = ProposedPlanes(self.design, 1.0 / rate_hz, vehicle.crossover_rad_s,
                                     lead=(len(PLANES),))
        self._u = np.zeros(2)
        self._dk = (np.zeros(2), np.zeros(2))

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        models = [state.plane(name) for name in PLANES]
        self.kernel.state.set_model(state.servo, ModelArrays.of(models, gains))

    def prepare(self, rates: tuple[float, float], estimates: Sequence[Any | None] | None
                ) -> None:
        """Both planes' components; a tick without both planes' estimates (or before the
        first model) only runs the high-pass."""
        rate = np.array(rates, dtype=float)
        if (estimates is None or any(e is None for e in estimates)
                or self.kernel.state.ma is None):
            self.kernel.skip(rate)
            self._u = np.zeros(2)
            self._dk = (np.zeros(2), np.zeros(2))
            return
        omega = np.array([e.omega_hat for e in estimates], dtype=float)
        acquired = np.array([e.acquired for e in estimates], dtype=bool)
        lock = np.array([e.lock for e in estimates], dtype=bool)
        self._u, dk_theta, dk_q = self.kernel.step(rate, omega, acquired, lock)
        self._dk = (dk_theta, dk_q)

    def component(self, plane: int, rate: float, estimate: Any | None) -> float:
        return float(self._u[plane])

    def frequency_in_use(self, plane: int) -> np.ndarray:
        """omega_used of each mode whose component is on (alpha > 0), NaN otherwise: the
        frequency whose error the L1 check bounds (:mod:`flv_ros.core.analysis`)."""
        st = self.kernel.state
        return np.where(st.alpha[plane] > 0.0, st.omega_used[plane], np.nan)

    def gain_correction(self, plane: int) -> tuple[float, float]:
        return float(self._dk[0][plane]), float(self._dk[1][plane])


class OracleControl(ProposedControl):
    """``oracle``: proposed fed the plant's true frequencies through the tracker without
    its correcting machinery (:mod:`.designs.oracle`), both planes in one call."""

    name = "oracle"
    needs_estimator = False
    design = ORACLE_DESIGN

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self._ticks = 0  # ticks with a command, the scenario time
        self._truth = ()
        self._plant_vehicle: Vehicle | None = None
        self.tracker = TrackerState(ORACLE_TRACKER, 1.0 / rate_hz, lead=(len(PLANES),))

    def set_plant_vehicle(self, vehicle: Vehicle) -> None:
        """Take the truth from the plant's (dispersed) vehicle, as the batch oracle does."""
        self._plant_vehicle = vehicle

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        super().update_model(state, gains)
        pv = self._plant_vehicle
        self._state = state if pv is None else pv.at(state.t)
        # the tracker's schedule is the model's, as the batch's
        self.tracker.set_nominal(np.array([state.plane(n).omega for n in PLANES], dtype=float))

    def prepare(self, rates: tuple[float, float], estimates: Sequence[Any | None] | None
                ) -> None:
        self._truth = true_estimates(self._state, self.scenario, self._ticks / self.rate_hz)
        self._ticks += 1
        w = np.array([t.omega_hat for t in self._truth], dtype=float)
        lock = np.array([t.lock for t in self._truth], dtype=bool)
        snr = np.array([t.snr_db for t in self._truth], dtype=float)
        omega, acquired = track_tick(self.tracker, np.array(rates, dtype=float), w, lock, snr)
        super().prepare(rates, [TrueEstimate(omega[p], acquired[p]) for p in range(len(PLANES))])


class ClassicalControl(VibrationControl):
    """``classical``: a fixed bending filter on q_T and theta_T, the rigid gains re-solved
    around it (:mod:`.designs.classical`, synthesised over the dispersion box, cached)."""

    name = "classical"

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.design = classical_design(vehicle, rate_hz=rate_hz)
        abcd = self.design.discrete(1.0 / rate_hz)
        self.filters = [(StreamingFilter(*abcd), StreamingFilter(*abcd)) for _ in PLANES]
        self._dk = [(0.0, 0.0), (0.0, 0.0)]

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        self._dk = gain_corrections(state, gains, self.design, self.vehicle)

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        f_rate, f_angle = self.filters[plane]
        return f_rate.step(rate), f_angle.step(angle)

    def gain_correction(self, plane: int) -> tuple[float, float]:
        return self._dk[plane]


class RobustControl(ClassicalControl):
    """``robust``: H-infinity loop-shaping K_inf per flight point, blended over flight time
    (:mod:`.designs.robust`); filters K_inf F the rate and the attitude error."""

    name = "robust"

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        # python-control (and the matplotlib it loads) only for this design: every
        # other controller process starts 0.6 s sooner
        from flv_ros.core.designs.robust import BlendedController, robust_table

        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.filters = [tuple(BlendedController(robust_table(vehicle, name, rate_hz=rate_hz),
                                                vehicle.times) for _ in range(2))
                        for name in PLANES]
        self._ticks = 0  # ticks with a command (plane 0 calls), the scenario time

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        super().update_model(state, gains)
        for pair in self.filters:
            for f in pair:
                f.schedule(state.t)

    def observe(self, plane: int, estimate: Any | None) -> None:
        if plane == 0:
            self._theta_c = self.scenario.attitude_command(self._ticks / self.rate_hz)
            self._ticks += 1

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        f_rate, f_err = self.filters[plane]
        theta_c = float(self._theta_c[plane])
        return f_rate.step(rate), theta_c - f_err.step(theta_c - angle)


VIBRATION_MODES: dict[str, Callable[..., VibrationControl]] = {
    "none": VibrationControl,
    "notch": NotchControl,
    "adaptive-notch": AdaptiveNotchControl,
    "proposed": ProposedControl,
    "oracle": OracleControl,
    "classical": ClassicalControl,
    "robust": RobustControl,
}


def acts_at_frequencies(mode: str) -> bool:
    """Whether the mode's vibration control reports the frequencies it acts at
    (:meth:`VibrationControl.frequency_in_use`): the offline loop then records
    ``omega_used`` and the controller node publishes ``/flv/controller/frequency_in_use``."""
    cls = VIBRATION_MODES.get(mode)
    return isinstance(cls, type) and \
        cls.frequency_in_use is not VibrationControl.frequency_in_use


def make_vibration_control(
    mode: str, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float
) -> VibrationControl:
    if mode not in VIBRATION_MODES:
        raise InputError(
            f"unknown vibration-control mode {mode!r}; available: {', '.join(VIBRATION_MODES)}",
            source="--mode",
        )
    return VIBRATION_MODES[mode](vehicle, scenario, rate_hz=rate_hz)


class Controller:
    """Autopilot + vibration control, one call per tick (see module docstring)."""

    def __init__(
        self, vehicle: Vehicle, scenario: Scenario, *, mode: str = "none",
        rate_hz: float | None = None, plant_vehicle: Vehicle | None = None,
    ):
        """``plant_vehicle``: the plant's vehicle when it is not the model ``vehicle`` (a
        dispersed run); only the ``oracle`` reads it (its truth is the plant's)."""
        self.vehicle = vehicle
        self.scenario = scenario
        self.rate_hz = float(rate_hz or scenario.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.update_every = max(1, int(round(scenario.model_update_s * self.rate_hz)))
        self.vibration = make_vibration_control(mode, vehicle, scenario, rate_hz=self.rate_hz)
        if plant_vehicle is not None:
            self.vibration.set_plant_vehicle(plant_vehicle)
        self.mode = mode
        self.gains: tuple[AutopilotGains, AutopilotGains] | None = None
        self._gain_floats: tuple[tuple[float, float], ...] = ()  # (K_theta, K_q) per plane
        self._block = -1
        # mode none: feedback passes through, no component, no gain correction; the
        # command is then the rigid law alone, computed without the per-plane hooks
        self._passive = type(self.vibration) is VibrationControl
        self.guard = InputGuard(n_values=4)
        self.timeout_ticks = max(1, int(round(STALE_TIMEOUT_S * self.rate_hz)))
        self._fade_step = self.dt / FADE_S
        self.fade = 1.0  # weight of the vibration components, 0..1
        self._last: InsSample | None = None
        self._last_values: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._since_accept = 0  # ticks since the last accepted sample
        self.stale_ticks = 0  # ticks spent degraded

    @property
    def degraded(self) -> bool:
        """True while the input is stale or missing beyond the timeout."""
        return self._since_accept > self.timeout_ticks

    @property
    def needs_estimator(self) -> bool:
        return self.vibration.needs_estimator

    def schedule(self, k: int) -> None:
        block = k // self.update_every
        if block == self._block:
            return
        self._block = block
        state = self.vehicle.at(self.scenario.flight_time(block * self.update_every * self.dt))
        v = self.vehicle
        self.gains = tuple(
            design_gains(state.plane(p), state.servo, crossover_rad_s=v.crossover_rad_s,
                         phase_margin_deg=v.phase_margin_deg)
            for p in ("pitch", "yaw")
        )
        self._gain_floats = tuple((g.k_theta, g.k_q) for g in self.gains)
        self.vibration.update_model(state, self.gains)

    def accept(self, sample: InsSample | None, k: int) -> InsSample | None:
        """Input guard and hold: the sample to use at tick ``k`` (None before the first)."""
        if sample is None:
            self.guard.rejected["missing"] += 1
            ok = False
        else:
            values = sample.floats()
            ok = self.guard.check(sample.k, values, k_expected=k) == ""
        if ok:
            self._last = sample
            self._last_values = values
            self._since_accept = 0
        else:
            self._since_accept += 1
        if self._since_accept > self.timeout_ticks:  # degraded
            self.stale_ticks += 1
            self.fade = max(0.0, self.fade - self._fade_step)
        elif self.fade < 1.0:
            self.fade = min(1.0, self.fade + self._fade_step)
        return self._last

    def command(
        self,
        sample: InsSample | None,
        estimates: Sequence[Any | None] | None = None,
        *,
        k: int | None = None,
    ) -> np.ndarray:
        """Deflection command (pitch, yaw; rad) at tick ``k`` (default: the sample's tick).

        ``sample`` is the INS sample held for this tick, or None when none arrived.
        """
        if k is None:
            if sample is None:
                raise ValueError("command() needs the tick k when there is no sample")
            k = sample.k
        use = self.accept(sample, k)
        if k // self.update_every != self._block:
            self.schedule(k)
        if use is None:
            return np.zeros(2)
        theta_c = self.scenario.attitude_command(k * self.dt)
        r0, r1, a0, a1 = self._last_values
        if self._passive:
            # the general law below with dK = 0 and u_v = 0: the same floating-point result
            (kt0, kq0), (kt1, kq1) = self._gain_floats
            return np.array(((kt0 * (theta_c[0] - a0) - kq0 * r0) + 0.0,
                             (kt1 * (theta_c[1] - a1) - kq1 * r1) + 0.0))
        out = np.empty(2)
        vib = self.vibration
        fade = self.fade
        vib.prepare((r0, r1), estimates)
        for p in (0, 1):
            rate, angle = (r0, a0) if p == 0 else (r1, a1)
            g = self.gains[p]
            est = estimates[p] if estimates is not None else None
            vib.observe(p, est)
            rate_fb, angle_fb = vib.feedback(p, rate, angle)
            comp = vib.component(p, rate, est) * fade
            dk_theta, dk_q = vib.gain_correction(p)
            dk_theta, dk_q = dk_theta * fade, dk_q * fade
            out[p] = (
                (g.k_theta + dk_theta) * (theta_c[p] - angle_fb) - (g.k_q + dk_q) * rate_fb
                + comp
            )
        return out
