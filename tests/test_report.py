"""``flv-ros report`` and ``flv-ros analyze`` end to end on a short scenario."""

from __future__ import annotations

import json

import pytest

from flv_ros.tools.cli import main
from tests.helpers_core import scenario_dict, write_yaml


@pytest.mark.slow  # every design, the figures: ~55 s
def test_report_writes_table_and_figures(tmp_path):
    sc = scenario_dict()
    sc.update(duration_s=8.0, settle_s=3.0)
    path = write_yaml(tmp_path / "short.yaml", sc)
    out = tmp_path / "rep"
    assert main(["report", "--scenario", str(path), "--out", str(out), "--quiet"]) == 0
    text = (out / "report.md").read_text()
    for m in ("none", "notch", "adaptive-notch", "proposed"):
        assert f"| {m} |" in text
    for name in ("theta", "rates", "delta", "modes", "omega_hat", "bode_nichols"):
        assert (out / f"{name}.png").stat().st_size > 1000
    rows = {r["mode"]: r for r in json.loads((out / "report.json").read_text())["rows"]}
    assert rows["none"]["suppression_q_T_db"] == [0.0, 0.0, 0.0]
    assert rows["proposed"]["pm_cost_deg"] < rows["notch"]["pm_cost_deg"]


def test_analyze_bad_plane_exits_2(capsys):
    assert main(["analyze", "--plane", "roll"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plane" in err[0]
