"""Requirements file (issue 13): loader validation and the judgement of a record."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from flv_ros.core.errors import InputError
from flv_ros.core.requirements import (
    default_requirements_path,
    evaluate,
    flex_meets,
    load_requirements,
)


@pytest.fixture
def data() -> dict:
    return yaml.safe_load(default_requirements_path().read_text(encoding="utf-8"))


def _write(tmp_path: Path, data: dict) -> Path:
    p = tmp_path / "req.yaml"
    p.write_text(yaml.safe_dump(data), encoding="utf-8")
    return p


def test_default_file_loads_with_a_source_for_every_entry(data):
    req = load_requirements()
    assert req.phase_margin_deg == data["rigid"]["phase_margin_deg"]["value"]
    assert len(req.flex) == 3
    assert req.buffet_intensity(req.buffet_qbar_ref_pa) == pytest.approx(
        req.buffet_intensity_ref)
    # W scales with qbar^2 (PSD of a force proportional to qbar)
    assert req.buffet_intensity(2 * req.buffet_qbar_ref_pa) == pytest.approx(
        [4 * w for w in req.buffet_intensity_ref])


@pytest.mark.parametrize("edit,key", [
    (lambda d: d["rigid"].pop("delay_margin_s"), "rigid.delay_margin_s"),
    (lambda d: d["rigid"]["phase_margin_deg"].update(unit="rad"),
     "rigid.phase_margin_deg.unit"),
    (lambda d: d["rigid"]["gain_margin_low_db"].update(value=-6.0),
     "rigid.gain_margin_low_db.value"),
    (lambda d: d["flex"][1]["attenuation_db"].update(value=0.0),
     "flex[1].attenuation_db.value"),
    (lambda d: d["flex"][0]["stabilisation"].update(value="notch"),
     "flex[0].stabilisation.value"),
    (lambda d: d["buffet"]["qbar_ref"].pop("source"), "buffet.qbar_ref.source"),
    (lambda d: d["buffet"]["intensity_ref"].update(value=[1e-7, 1e-7]),
     "buffet.intensity_ref.value"),
])
def test_bad_file_names_file_and_key(tmp_path, data, edit, key):
    edit(data)
    path = _write(tmp_path, data)
    with pytest.raises(InputError) as exc:
        load_requirements(path)
    assert str(path) in str(exc.value) and key in str(exc.value)


def test_cli_bad_requirements_exit_2_one_line(tmp_path, data):
    data["rigid"]["phase_margin_deg"]["unit"] = "rad"
    path = _write(tmp_path, data)
    p = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "analyze", "--requirements",
                        str(path), "--no-l1", "--json"], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2
    assert p.stdout == ""
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "rigid.phase_margin_deg.unit" in lines[0]


def _record(**kw) -> dict:
    rec = {"flexible_spectral_radius": 0.999, "gain_margin_low_db": 10.0,
           "gain_margin_high_db": 8.0, "phase_margin_deg": 40.0, "delay_margin_s": 0.2,
           "flex_margin": [{"type": "phase", "value": 80.0}, {"type": "gain", "value": 7.0},
                           {"type": "gain", "value": 5.0}],
           "modal_damping": [0.03, 0.02, 0.01], "h2_q_T": 1e-4, "h2_delta": 1e-4,
           "h2_delta_rate": 0.01}
    rec.update(kw)
    return rec


def test_evaluate_judges_each_requirement():
    req = load_requirements()
    meets = evaluate(req, _record(), max_rate_rad_s=0.5236)
    assert [k for k, ok in meets.items() if not ok] == ["flex_margin_3"]  # 5 dB < 6 dB
    assert not evaluate(req, _record(h2_delta_rate=0.06), 0.5236)["actuator_duty"]
    unstable = evaluate(req, _record(flexible_spectral_radius=1.001), 0.5236)
    assert not any(unstable.values())
    assert not flex_meets(req.flex[0].__class__("gain", 6.0, 30.0),
                          {"type": "phase", "value": 90.0})
