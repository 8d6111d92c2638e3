"""Scenario file: what one run does (window, pitch program, wind, noise, seed).

The scenario is checked against the vehicle it runs on: its flight-time window
``[flight_time_start_s, flight_time_start_s + duration_s]`` must lie in the vehicle's
table.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flv_ros.core.config import Reader, load_yaml_mapping, packaged_data
from flv_ros.core.errors import InputError
from flv_ros.core.faults import Fault, parse_faults
from flv_ros.core.vehicle import PLANES, Vehicle

DEFAULT_RATE_HZ = 500.0  # loop rate when a scenario gives none; default of the linear analyses


def default_scenario_path() -> Path:
    """Path of the scenario file shipped with the package."""
    return packaged_data("scenario_default.yaml")


@dataclass(frozen=True)
class Gust:
    """A (1 - cos) discrete gust of wind angle ``amplitude_rad`` in one plane."""

    plane: str
    start_s: float
    duration_s: float
    amplitude_rad: float


@dataclass(frozen=True)
class SensorSpec:
    """INS error model: white noise, bias, quantization and latency (SI, radians)."""

    rate_noise_rad_s: float = 0.0
    angle_noise_rad: float = 0.0
    rate_bias_rad_s: float = 0.0
    quantization_rad_s: float = 0.0
    latency_samples: int = 0


@dataclass(frozen=True)
class Scenario:
    """One run's definition; times in scenario seconds (0 = start of the run)."""

    name: str
    duration_s: float
    flight_time_start_s: float
    rate_hz: float
    seed: int
    program_t_s: np.ndarray
    program_rad: np.ndarray  # (n, 2): commanded pitch and yaw angle
    gusts: tuple[Gust, ...]
    turbulence_rad: float
    turbulence_tau_s: float
    modal_excitation: np.ndarray  # (3,) RMS modal force per mode, m/s^2
    sensor: SensorSpec
    faults: tuple[Fault, ...] = ()
    frozen_time: bool = False
    settle_s: float = 5.0
    model_update_s: float = 0.1
    source: str = "<scenario>"
    raw: dict = field(default_factory=dict, compare=False, repr=False)

    def attitude_command(self, t: float) -> tuple[float, float]:
        """Commanded (pitch, yaw) angle at scenario time ``t`` (rad), piecewise linear.

        Pure-Python interpolation (same values as ``numpy.interp``): it runs every tick.
        """
        ts = self._program_times
        if t <= ts[0]:
            return self._program_values[0]
        if t >= ts[-1]:
            return self._program_values[-1]
        i = bisect.bisect_right(ts, t) - 1
        t0, t1 = ts[i], ts[i + 1]
        (p0, y0), (p1, y1) = self._program_values[i], self._program_values[i + 1]
        w = (t - t0) / (t1 - t0)
        return p0 + w * (p1 - p0), y0 + w * (y1 - y0)

    def attitude_commands(self, t: np.ndarray) -> np.ndarray:
        """:meth:`attitude_command` at each of the times ``t`` (n,), as (n, 2): the same
        arithmetic element by element, so the recorded program equals what was flown."""
        t = np.asarray(t, dtype=float)
        ts = np.asarray(self._program_times)
        vals = np.asarray(self._program_values, dtype=float).reshape(-1, 2)
        out = np.empty((t.size, 2))
        lo = t <= ts[0]
        hi = (t >= ts[-1]) & ~lo
        mid = ~(lo | hi)
        i = np.searchsorted(ts, t[mid], side="right") - 1
        w = (t[mid] - ts[i]) / (ts[i + 1] - ts[i])
        out[mid] = vals[i] + w[:, None] * (vals[i + 1] - vals[i])
        out[lo] = vals[0]
        out[hi] = vals[-1]
        return out

    def __post_init__(self) -> None:
        # plain-Python copies for the per-tick interpolation (frozen dataclass)
        object.__setattr__(self, "_program_times", [float(x) for x in self.program_t_s])
        object.__setattr__(
            self, "_program_values", [(float(a), float(b)) for a, b in self.program_rad]
        )

    def flight_time(self, t: float) -> float:
        """Flight time (s) of scenario time ``t``; constant when ``frozen_time``."""
        return self.flight_time_start_s if self.frozen_time else self.flight_time_start_s + t

    def flight_times(self, t: np.ndarray) -> np.ndarray:
        """:meth:`flight_time` at each of the times ``t`` (array in, array out)."""
        t = np.asarray(t, dtype=float)
        if self.frozen_time:
            return np.full(t.shape, self.flight_time_start_s)
        return self.flight_time_start_s + t

    def with_overrides(self, **changes) -> Scenario:
        from dataclasses import replace

        return replace(self, **changes)


def parse_scenario(data: dict, *, source: str, vehicle: Vehicle | None = None) -> Scenario:
    top = Reader(data, source=source)
    duration = top.number("duration_s", positive=True)
    start = top.number("flight_time_start_s", minimum=0.0)
    rate = top.number("rate_hz", DEFAULT_RATE_HZ, minimum=10.0, maximum=5000.0)
    seed = top.integer("seed", 0, minimum=0)
    frozen = bool(top.raw("frozen_time", False))
    prog = top.child("program", {})
    t_prog = prog.number_list("t_s", [0.0], minimum=0.0)
    n = len(t_prog)
    pitch = prog.number_list("pitch_rad", [0.0] * n, minimum=-0.5, maximum=0.5)
    yaw = prog.number_list("yaw_rad", [0.0] * n, minimum=-0.5, maximum=0.5)
    if len(pitch) != n or len(yaw) != n:
        raise prog.error("pitch_rad", f"pitch_rad and yaw_rad need {n} values like t_s")
    if np.any(np.diff(t_prog) <= 0.0):
        raise prog.error("t_s", "program times must be strictly increasing")
    wind = top.child("wind", {})
    gusts = []
    if wind.has("gusts"):
        for g in wind.children("gusts"):
            gusts.append(Gust(
                plane=g.string("plane", choices=PLANES),
                start_s=g.number("start_s", minimum=0.0),
                duration_s=g.number("duration_s", positive=True),
                amplitude_rad=g.number("amplitude_rad", minimum=-0.2, maximum=0.2),
            ))
    modal = top.number_list("modal_excitation", [0.0, 0.0, 0.0], minimum=0.0)
    if len(modal) != 3:
        raise top.error("modal_excitation", f"needs 3 values (one per mode), got {len(modal)}")
    s = top.child("sensor", {})
    sensor = SensorSpec(
        rate_noise_rad_s=s.number("rate_noise_rad_s", 0.0, minimum=0.0),
        angle_noise_rad=s.number("angle_noise_rad", 0.0, minimum=0.0),
        rate_bias_rad_s=s.number("rate_bias_rad_s", 0.0),
        quantization_rad_s=s.number("quantization_rad_s", 0.0, minimum=0.0),
        latency_samples=s.integer("latency_samples", 0, minimum=0),
    )
    scenario = Scenario(
        name=top.string("name", "scenario"),
        duration_s=duration,
        flight_time_start_s=start,
        rate_hz=rate,
        seed=seed,
        program_t_s=np.asarray(t_prog),
        program_rad=np.column_stack([pitch, yaw]),
        gusts=tuple(gusts),
        turbulence_rad=wind.number("turbulence_rad", 0.0, minimum=0.0),
        turbulence_tau_s=wind.number("turbulence_tau_s", 0.5, positive=True),
        modal_excitation=np.asarray(modal),
        sensor=sensor,
        faults=parse_faults(top),
        frozen_time=frozen,
        settle_s=top.number("settle_s", min(5.0, 0.25 * duration), minimum=0.0),
        model_update_s=top.number("model_update_s", 0.1, positive=True),
        source=source,
        raw=dict(data),
    )
    if scenario.settle_s >= duration:
        raise top.error("settle_s", f"must be shorter than duration_s ({duration:g} s)")
    if vehicle is not None:
        check_window(scenario, vehicle)
    return scenario


def check_window(scenario: Scenario, vehicle: Vehicle) -> None:
    """Refuse a flight-time window outside the vehicle's table."""
    end = scenario.flight_time_start_s + (0.0 if scenario.frozen_time else scenario.duration_s)
    if scenario.flight_time_start_s < vehicle.t_start or end > vehicle.t_end + 1e-9:
        raise InputError(
            f"flight-time window [{scenario.flight_time_start_s:g}, {end:g}] s lies outside "
            f"the vehicle table [{vehicle.t_start:g}, {vehicle.t_end:g}] s of {vehicle.source}",
            source=scenario.source,
            key="flight_time_start_s",
        )


def load_scenario(path: str | Path | None = None, *, vehicle: Vehicle | None = None) -> Scenario:
    """Load and validate a scenario file (``None``: the packaged default)."""
    data, source = load_yaml_mapping(default_scenario_path() if path is None else path)
    return parse_scenario(data, source=source, vehicle=vehicle)
