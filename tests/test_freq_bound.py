"""The bound table L_j(t_k) of the L1 check: rounding rule, lookup, file, ``flv-ros bound``'s
per-point envelope, and the packaged table's consistency with the analysis."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core.analysis import FREQ_ERROR_BOUND_CL
from flv_ros.core.freq_bound import FrequencyErrorBound, load_bound, round_up_bound
from flv_ros.core.metrics import used_frequency_error
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.bound_cmd import cases_for, per_point_max, run_errors
from flv_ros.tools.cli import main as cli_main


@pytest.mark.parametrize(("measured", "stated"), [
    (0.0731, 0.080), (0.0672, 0.075), (0.0524, 0.060), (0.0427, 0.050), (0.0460, 0.050),
    (0.0461, 0.055), (0.0, 0.005), (0.011, 0.015)])
def test_round_up_is_next_half_percent_at_least_0p4_points_above(measured, stated):
    got = float(round_up_bound(np.array([measured]))[0])
    assert got == pytest.approx(stated, abs=1e-12)
    assert got >= measured + 0.004 - 1e-12 and got - (measured + 0.004) < 0.005


def _table() -> FrequencyErrorBound:
    b = np.array([[0.05, 0.04, 0.03], [0.07, np.nan, 0.02], [0.06, 0.05, 0.04]])
    return FrequencyErrorBound(times=(0.0, 10.0, 20.0), bound=b, measured_max=b - 0.004)


def test_lookup_at_points_between_and_outside():
    tab = _table()
    assert tab.at(0.0) == pytest.approx((0.05, 0.04, 0.03))
    assert tab.at(10.0) == pytest.approx((0.07, 0.05, 0.02))  # NaN -> pooled max
    assert tab.at(5.0) == pytest.approx((0.07, 0.04, 0.03))  # max of the neighbours
    assert tab.at(15.0) == pytest.approx((0.07, 0.05, 0.04))
    assert tab.at(-1.0) == pytest.approx((0.07, 0.05, 0.04))  # outside: pooled
    assert tab.at(25.0) == pytest.approx(tuple(tab.pooled))


def test_yaml_round_trip(tmp_path):
    tab = _table()
    path = tmp_path / "b.yaml"
    path.write_text(tab.to_yaml(header="provenance\nline two"))
    back = load_bound(path)
    assert back.times == tab.times
    np.testing.assert_allclose(back.bound, tab.bound, atol=5e-6, equal_nan=True)
    np.testing.assert_allclose(back.measured_max, tab.measured_max, atol=5e-6,
                               equal_nan=True)
    assert path.read_text().startswith("# provenance\n# line two\n")


@pytest.mark.parametrize(("text", "key", "message"), [
    ("points: []\n", "points", "at least one"),
    ("points:\n  - {t_s: 0, bound_rel: [0.1, 0.1], measured_max_rel: [0, 0, 0]}\n",
     "points[0].bound_rel", "list of 3"),
    ("points:\n  - {t_s: 0, bound_rel: [0.1, 2, 0.1], measured_max_rel: [0, 0, 0]}\n",
     "points[0].bound_rel", "[0, 1)"),
    ("points:\n  - {bound_rel: [0.1, 0.1, 0.1], measured_max_rel: [0, 0, 0]}\n",
     "points[0].t_s", "missing key"),
    ("points:\n  - {t_s: 5, bound_rel: [0.1, 0.1, 0.1], measured_max_rel: [0, 0, 0]}\n"
     "  - {t_s: 5, bound_rel: [0.1, 0.1, 0.1], measured_max_rel: [0, 0, 0]}\n",
     "points", "strictly increasing"),
])
def test_bad_table_is_one_line_exit_2_naming_file_and_key(tmp_path, capsys, text, key,
                                                          message):
    path = tmp_path / "bound.yaml"
    path.write_text(text)
    rc = cli_main(["analyze", "--bound-file", str(path), "--json"])
    lines = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(lines) == 1, lines
    assert str(path) in lines[0] and key in lines[0] and message in lines[0]


def test_bound_and_bound_file_together_is_a_usage_error(tmp_path, capsys):
    rc = cli_main(["analyze", "--bound", "0.05", "--bound-file", str(tmp_path / "x.yaml")])
    assert rc == 2 and "--bound" in capsys.readouterr().err


def test_per_point_envelope_takes_the_runs_through_each_point():
    times = (0.0, 20.0, 40.0)
    cases = cases_for(times)
    assert [c[0] for c in cases] == ["frozen 0", "frozen 20", "frozen 40", "0-20", "20-40",
                                     "flight", "default"]
    rows = [
        {"windows": [{"span_s": [0.0, 0.0], "pitch": [0.01, 0.02, None],
                      "yaw": [0.03, 0.01, None]}]},
        {"windows": [{"span_s": [0.0, 20.0], "pitch": [0.02, 0.05, None],
                      "yaw": [None, 0.01, None]}]},
        {"windows": [{"span_s": [40.0, 40.0], "pitch": [0.04, 0.01, 0.02],
                      "yaw": [0.01, 0.01, 0.01]}]},
    ]
    got = per_point_max(rows, times)
    np.testing.assert_allclose(got, [[0.03, 0.05, np.nan], [0.02, 0.05, np.nan],
                                     [0.04, 0.01, 0.02]], equal_nan=True)
    assert run_errors(rows[1]) == {"pitch": [0.02, 0.05, None], "yaw": [None, 0.01, None]}


def test_whole_flight_run_is_scored_per_segment():
    """The whole-flight window scores only the samples inside it, with the first-on time of
    the whole record (the acquisition skip is not restarted per window)."""
    n = 1000
    truth = np.full((n, 3), 10.0)
    used = np.full((n, 3), np.nan)
    used[100:, 0] = 10.5  # +5 % ...
    used[700:, 0] = 10.1  # ... then +1 %
    late = np.arange(n) >= 600
    assert used_frequency_error(used, truth, fs=100.0, after_on_s=1.0)[0] == pytest.approx(0.05)
    assert used_frequency_error(used, truth, fs=100.0, after_on_s=1.0,
                                window=late)[0] == pytest.approx(0.05)
    assert used_frequency_error(used, truth, fs=100.0, after_on_s=1.0,
                                window=np.arange(n) >= 700)[0] == pytest.approx(0.01)
    assert used_frequency_error(used, truth, fs=100.0, after_on_s=1.0,
                                window=np.arange(n) < 150)[0] is None  # still acquiring


def test_packaged_table_covers_the_vehicle_and_is_its_rounded_measurement():
    tab = load_bound()
    assert tab.times == tuple(float(t) for t in load_vehicle().times)
    assert tab.seeds >= 20
    np.testing.assert_allclose(tab.bound, round_up_bound(tab.measured_max), atol=1e-9)
    # the pooled constant of the analysis is the table's max
    np.testing.assert_allclose(tab.pooled, FREQ_ERROR_BOUND_CL, atol=1e-12)
