"""Flight controller: the scheduled rigid autopilot plus a vibration-control slot.

Per plane p and tick k::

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
on the sample's tick so that the offline loop and the ROS node agree exactly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from flv_ros.core.autopilot import AutopilotGains, design_gains
from flv_ros.core.errors import InputError
from flv_ros.core.ins import InsSample
from flv_ros.core.notch import ADAPTIVE_NOTCH, FIXED_NOTCH, AdaptiveCentres, NotchPlane
from flv_ros.core.scenario import Scenario
from flv_ros.core.vehicle import PLANES, Vehicle, VehicleState
from flv_ros.core.vibration import DEFAULT_DESIGN, ProposedDesign, ProposedPlane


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

    def observe(self, plane: int, estimate: Any | None) -> None:
        """Called first at each tick with the plane's EstimatorOutput (or None)."""

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        """Measurement fed to the rigid law (a notch would filter here)."""
        return rate, angle

    def component(self, plane: int, rate: float, estimate: Any | None) -> float:
        """Additive vibration-cancelling component of the command (rad)."""
        return 0.0

    def gain_correction(self, plane: int) -> tuple[float, float]:
        """(dK_theta, dK_q) added to the rigid gains at this tick (after ``component``)."""
        return 0.0, 0.0


class NotchControl(VibrationControl):
    """``notch``: fixed notches at the scheduled nominal modal frequencies (feedback path)."""

    name = "notch"
    needs_estimator = False
    design = FIXED_NOTCH

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.planes = [NotchPlane(rate_hz, self.design) for _ in range(2)]
        self.nominal = [vehicle.at(scenario.flight_time(0.0)).plane(p).omega for p in PLANES]
        for p in (0, 1):
            self.planes[p].set_centres(self.nominal[p])

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        self.nominal = [state.plane(p).omega for p in PLANES]
        for p in (0, 1):
            self.planes[p].set_centres(self.nominal[p])

    def feedback(self, plane: int, rate: float, angle: float) -> tuple[float, float]:
        return self.planes[plane].step(rate, angle)


class AdaptiveNotchControl(NotchControl):
    """``adaptive-notch``: the notches follow the estimator's locked omega_hat."""

    name = "adaptive-notch"
    needs_estimator = True
    design = ADAPTIVE_NOTCH

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.centres = [AdaptiveCentres() for _ in range(2)]

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        self.nominal = [state.plane(p).omega for p in PLANES]

    def observe(self, plane: int, estimate: Any | None) -> None:
        self.planes[plane].set_centres(self.centres[plane].centres(self.nominal[plane], estimate))


class ProposedControl(VibrationControl):
    """``proposed``: model-based components at omega_hat, no filter in the feedback path."""

    name = "proposed"
    needs_estimator = True
    design: ProposedDesign = DEFAULT_DESIGN

    def __init__(self, vehicle: Vehicle, scenario: Scenario, *, rate_hz: float):
        super().__init__(vehicle, scenario, rate_hz=rate_hz)
        self.planes = [ProposedPlane(rate_hz, self.design, vehicle.crossover_rad_s)
                       for _ in range(2)]

    def update_model(self, state: VehicleState, gains: Sequence[AutopilotGains]) -> None:
        for p, name in enumerate(PLANES):
            self.planes[p].update_model(state.plane(name), state.servo, gains[p])

    def component(self, plane: int, rate: float, estimate: Any | None) -> float:
        return self.planes[plane].step(rate, estimate)

    def gain_correction(self, plane: int) -> tuple[float, float]:
        return self.planes[plane].gain_correction


VIBRATION_MODES: dict[str, Callable[..., VibrationControl]] = {
    "none": VibrationControl,
    "notch": NotchControl,
    "adaptive-notch": AdaptiveNotchControl,
    "proposed": ProposedControl,
}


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
        rate_hz: float | None = None,
    ):
        self.vehicle = vehicle
        self.scenario = scenario
        self.rate_hz = float(rate_hz or scenario.rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.update_every = max(1, int(round(scenario.model_update_s * self.rate_hz)))
        self.vibration = make_vibration_control(mode, vehicle, scenario, rate_hz=self.rate_hz)
        self.mode = mode
        self.gains: tuple[AutopilotGains, AutopilotGains] | None = None
        self._block = -1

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
        self.vibration.update_model(state, self.gains)

    def command(
        self, sample: InsSample, estimates: Sequence[Any | None] | None = None
    ) -> np.ndarray:
        """Deflection command (pitch, yaw; rad) answering the INS sample of tick ``k``."""
        self.schedule(sample.k)
        theta_c = self.scenario.attitude_command(sample.t)
        out = np.empty(2)
        vib = self.vibration
        for p in (0, 1):
            rate, angle = float(sample.rate[p]), float(sample.angle[p])
            g = self.gains[p]
            est = estimates[p] if estimates is not None else None
            vib.observe(p, est)
            rate_fb, angle_fb = vib.feedback(p, rate, angle)
            comp = vib.component(p, rate, est)
            dk_theta, dk_q = vib.gain_correction(p)
            out[p] = (
                (g.k_theta + dk_theta) * (theta_c[p] - angle_fb) - (g.k_q + dk_q) * rate_fb
                + comp
            )
        return out
