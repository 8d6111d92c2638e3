"""Fault injection schedule, read from the scenario's ``faults:`` list.

Each fault is active on [start_s, start_s + duration_s) of scenario time (duration
omitted = to the end of the run).  Kinds and their parameters (SI, radians):

==================  =====================================================================
``ins_dropout``     the INS publishes nothing (offline: the sample is ``None``)
``ins_nonfinite``   the INS sample carries ``value`` (``nan`` or ``inf``) in every field
``ins_stuck``       the INS repeats its last sample (values and stamp): a stale sensor
``ins_noise_burst`` extra white rate noise ``rate_noise_rad_s``
``actuator_limit``  the servo deflection limit drops to ``limit_rad`` (saturation)
``mode_shift``      mode ``mode`` (1..3) of ``plane`` runs at ``factor`` x its frequency
``frequency_jump``  every mode of both planes jumps to ``factor`` x its frequency
``node_restart``    graph only: ``node`` is killed at start_s and restarted
==================  =====================================================================
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from flv_ros.core.config import Reader

KINDS = (
    "ins_dropout", "ins_nonfinite", "ins_stuck", "ins_noise_burst", "actuator_limit",
    "mode_shift", "frequency_jump", "node_restart",
)
NODES = ("plant", "ins", "estimator", "controller", "recorder")


@dataclass(frozen=True)
class Fault:
    """One scheduled fault (see module docstring)."""

    kind: str
    start_s: float
    duration_s: float = math.inf
    value: float = math.nan
    rate_noise_rad_s: float = 0.0
    limit_rad: float = 0.0
    plane: int = 0
    mode: int = 0  # 0-based
    factor: float = 1.0
    node: str = ""

    def active(self, t: float) -> bool:
        return self.start_s <= t < self.start_s + self.duration_s


def parse_faults(reader: Reader) -> tuple[Fault, ...]:
    """Parse and validate ``faults:`` (each error names ``faults[i].key``)."""
    if not reader.has("faults"):
        return ()
    faults = []
    for f in reader.children("faults"):
        kind = f.string("kind", choices=KINDS)
        common = {
            "kind": kind,
            "start_s": f.number("start_s", minimum=0.0),
            "duration_s": f.number("duration_s", math.inf, positive=True)
            if f.has("duration_s") else math.inf,
        }
        if kind == "ins_nonfinite":
            text = f.string("value", "nan", choices=("nan", "inf", "-inf"))
            faults.append(Fault(**common, value=float(text)))
        elif kind == "ins_noise_burst":
            faults.append(Fault(**common, rate_noise_rad_s=f.number("rate_noise_rad_s",
                                                                    positive=True)))
        elif kind == "actuator_limit":
            faults.append(Fault(**common, limit_rad=f.number("limit_rad", positive=True)))
        elif kind == "mode_shift":
            faults.append(Fault(
                **common,
                plane=("pitch", "yaw").index(f.string("plane", "pitch", choices=("pitch", "yaw"))),
                mode=int(f.integer("mode", minimum=1)) - 1,
                factor=f.number("factor", positive=True, maximum=3.0),
            ))
            if faults[-1].mode > 2:
                raise f.error("mode", "must be 1, 2 or 3")
        elif kind == "frequency_jump":
            faults.append(Fault(**common, factor=f.number("factor", positive=True, maximum=3.0)))
        elif kind == "node_restart":
            faults.append(Fault(**common, node=f.string("node", choices=NODES)))
        else:
            faults.append(Fault(**common))
    return tuple(faults)


def active(faults: tuple[Fault, ...], kind: str, t: float) -> list[Fault]:
    """The faults of ``kind`` active at scenario time ``t``."""
    return [f for f in faults if f.kind == kind and f.active(t)]


def boundaries(faults: tuple[Fault, ...], kinds: tuple[str, ...]) -> list[float]:
    """Start and end times of the faults of ``kinds`` (where a model must refresh)."""
    out: set[float] = set()
    for f in faults:
        if f.kind in kinds:
            out.add(f.start_s)
            if math.isfinite(f.duration_s):
                out.add(f.start_s + f.duration_s)
    return sorted(out)
