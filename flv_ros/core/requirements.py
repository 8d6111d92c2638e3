r"""Absolute requirements of a vibration-control design (``data/requirements_default.yaml``).

Each entry of the file is ``{value, unit, source}``; the loader checks that the unit is
the one expected for the key (no conversion: a unit mismatch is an input error), that
margins are positive and that a source is given.  The requirements:

* rigid loop (bending removed, broken at the actuator input): gain margin on the low
  (aerodynamic, gain-reduction) side and on the high side, dB; phase margin, deg; delay
  margin, s;
* per bending mode j: the admitted stabilisation (``gain``, ``phase`` or ``either``), the
  attenuation A_j (dB) of a gain-stabilised mode, max |L| <= -A_j around the mode, and
  the phase margin P_j (deg) of a phase-stabilised one, |wrap(arg L(j w_c) + 180)| >= P_j
  at each unit-gain crossing around the mode;
* minimum closed-loop modal damping zeta_min of the pitch bending modes;
* buffet: the modal force d_j is continuous white noise of two-sided intensity
  W_j = W_ref,j (qbar / qbar_ref)^2 ((m/s^2)^2 s), qbar = rho U0^2 / 2; the RMS responses
  of q_T (rad/s) and delta (rad) are bounded, and the actuator duty
  RMS(delta') <= f_rate * (servo rate limit).

:func:`evaluate` turns one analysis record into ``meets`` (requirement name -> bool).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flv_ros.core.config import Reader, check_number, load_checked, packaged_data

STABILISATION = ("gain", "phase", "either")
N_MODES = 3


def default_requirements_path() -> Path:
    """Path of the requirements file shipped with the package."""
    return packaged_data("requirements_default.yaml")


@dataclass(frozen=True)
class FlexRequirement:
    """Stabilisation requirement of one bending mode."""

    stabilisation: str  # gain, phase or either
    attenuation_db: float
    phase_margin_deg: float


@dataclass(frozen=True)
class Requirements:
    """The absolute requirements (module docstring); units as in the attribute names."""

    name: str
    source: str
    gain_margin_low_db: float
    gain_margin_high_db: float
    phase_margin_deg: float
    delay_margin_s: float
    flex: tuple[FlexRequirement, ...]
    modal_damping_min: float
    buffet_intensity_ref: tuple[float, float, float]
    buffet_qbar_ref_pa: float
    h2_q_T_max: float
    h2_delta_max: float
    delta_rate_rms_fraction: float

    def buffet_intensity(self, qbar_pa: float) -> np.ndarray:
        """W_j at dynamic pressure ``qbar_pa`` ((m/s^2)^2 s, two-sided)."""
        return np.asarray(self.buffet_intensity_ref) * (qbar_pa / self.buffet_qbar_ref_pa) ** 2


def _entry(r: Reader, key: str, unit: str) -> Reader:
    e = r.child(key)
    got = e.raw("unit")
    if str(got) != unit:
        raise e.error("unit", f"expected unit {unit!r}, got {got!r}")
    src = e.raw("source")
    if not isinstance(src, str) or not src.strip():
        raise e.error("source", "must be a non-empty string (where the number comes from)")
    return e


def _positive(r: Reader, key: str, unit: str) -> float:
    return _entry(r, key, unit).number("value", positive=True)


def _flex(r: Reader) -> tuple[FlexRequirement, ...]:
    items = r.children("flex")
    if len(items) != N_MODES:
        raise r.error("flex", f"needs one entry per bending mode ({N_MODES}), got {len(items)}")
    out = []
    for e in items:
        stab = _entry(e, "stabilisation", "-").string("value", choices=STABILISATION)
        out.append(FlexRequirement(stab, _positive(e, "attenuation_db", "dB"),
                                   _positive(e, "phase_margin_deg", "deg")))
    return tuple(out)


def parse_requirements(data: dict[str, Any], *, source: str = "<requirements>") -> Requirements:
    """Validate a parsed requirements mapping (module docstring); raises InputError."""
    top = Reader(data, source=source)
    rigid = top.child("rigid")
    buffet = top.child("buffet")
    w = _entry(buffet, "intensity_ref", "(m/s^2)^2 s")
    w_ref = w.number_list("value", positive=True)
    if len(w_ref) != N_MODES:
        raise w.error("value", f"needs {N_MODES} values (one per mode), got {len(w_ref)}")
    frac = _positive(top.child("actuator"), "delta_rate_rms_fraction", "-")
    if frac > 1.0:
        raise top.error("actuator.delta_rate_rms_fraction.value", f"must be <= 1, got {frac:g}")
    zeta = _entry(top, "modal_damping_min", "-").raw("value")
    return Requirements(
        name=top.string("name", "requirements"), source=source,
        gain_margin_low_db=_positive(rigid, "gain_margin_low_db", "dB"),
        gain_margin_high_db=_positive(rigid, "gain_margin_high_db", "dB"),
        phase_margin_deg=_positive(rigid, "phase_margin_deg", "deg"),
        delay_margin_s=_positive(rigid, "delay_margin_s", "s"),
        flex=_flex(top),
        modal_damping_min=check_number(zeta, where=(source, "modal_damping_min.value"),
                                       positive=True, maximum=1.0),
        buffet_intensity_ref=tuple(w_ref),
        buffet_qbar_ref_pa=_positive(buffet, "qbar_ref", "Pa"),
        h2_q_T_max=_positive(buffet, "h2_q_T_max", "rad/s"),
        h2_delta_max=_positive(buffet, "h2_delta_max", "rad"),
        delta_rate_rms_fraction=frac,
    )


def load_requirements(path: str | Path | None = None) -> Requirements:
    """Load and validate a requirements file (``None``: the packaged default).

    Raises
    ------
    InputError
        Naming the file and the key path of the first problem found.
    """
    return load_checked(default_requirements_path() if path is None else path,
                        lambda data, source: parse_requirements(data, source=source),
                        "requirements")


def flex_meets(req: FlexRequirement, margin: dict[str, Any]) -> bool:
    """Whether one mode's ``{"type", "value"}`` flex margin meets its requirement."""
    kind, value = margin["type"], margin["value"]
    if req.stabilisation not in ("either", kind) or value is None or not np.isfinite(value):
        return False
    return value >= (req.attenuation_db if kind == "gain" else req.phase_margin_deg)


def evaluate(req: Requirements, rec: dict[str, Any], max_rate_rad_s: float) -> dict[str, bool]:
    """``meets`` of one analysis record (requirement name -> bool).

    A record of an unstable closed loop (``flexible_spectral_radius`` >= 1) meets no
    margin requirement.  ``max_rate_rad_s``: the servo rate limit of the vehicle.
    """
    stable = rec["flexible_spectral_radius"] < 1.0
    out = {
        "stable": bool(stable),
        "gain_margin_low": stable and rec["gain_margin_low_db"] >= req.gain_margin_low_db,
        "gain_margin_high": stable and rec["gain_margin_high_db"] >= req.gain_margin_high_db,
        "phase_margin": stable and rec["phase_margin_deg"] >= req.phase_margin_deg,
        "delay_margin": stable and rec["delay_margin_s"] >= req.delay_margin_s,
    }
    for j, (fr, m) in enumerate(zip(req.flex, rec["flex_margin"], strict=True)):
        out[f"flex_margin_{j + 1}"] = stable and flex_meets(fr, m)
    out["modal_damping"] = stable and min(rec["modal_damping"]) >= req.modal_damping_min
    out["h2_q_T"] = stable and rec["h2_q_T"] <= req.h2_q_T_max
    out["h2_delta"] = stable and rec["h2_delta"] <= req.h2_delta_max
    out["actuator_duty"] = stable and (
        rec["h2_delta_rate"] <= req.delta_rate_rms_fraction * max_rate_rad_s)
    return {k: bool(v) for k, v in out.items()}
