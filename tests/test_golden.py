"""Golden-bag regression: today's code must reproduce the recorded lockstep runs.

The golden bags (``tests/data/golden_<mode>``, ``scripts/make_golden_bags``) are graph
runs; the lockstep graph equals the offline loop sample for sample, so the offline loop
of the bag's own vehicle, scenario and mode must give every recorded series and every
summary metric exactly.  A failure names the topic field or metric that moved and by
how much.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from flv_ros.bags import compare
from flv_ros.bags.result import load_run
from flv_ros.core.closed_loop import simulate
from flv_ros.core.controller import VIBRATION_MODES
from flv_ros.testing import ros_procs as T
from flv_ros.testing.golden import DURATION_S, MAX_BYTES, golden_path
from flv_ros.tools.summary import only_in_offline, summarize

MODES = [m for m in ("none", "proposed") if golden_path(m).exists()]


@pytest.fixture(scope="module", params=MODES)
def golden(request):
    run = load_run(str(golden_path(request.param)), with_estimator=True)
    return request.param, run


def test_golden_bags_exist_and_are_small():
    assert "none" in MODES
    if "proposed" in VIBRATION_MODES:
        assert "proposed" in MODES
    for mode in MODES:
        size = sum(f.stat().st_size for f in golden_path(mode).iterdir())
        assert size <= MAX_BYTES, f"{mode}: {size} bytes"


def test_golden_bag_is_reproduced_by_todays_code(golden):
    mode, run = golden
    assert run.result.mode == mode and run.info["timing_mode"] == "lockstep"
    assert len(run.result.t) == int(round(DURATION_S * run.scenario.rate_hz))
    offline = simulate(run.vehicle, run.scenario, mode=mode, with_estimator=True)
    diffs = compare.compare_series(run.result, offline)
    assert not diffs, f"golden {mode}: behaviour changed:\n{compare.report(diffs)}"
    # the summaries as `flv-ros bag metrics` and `flv-ros sim` compute them
    golden_summary = summarize(load_run(str(golden_path(mode))).result, run.scenario)
    new_summary = summarize(simulate(run.vehicle, run.scenario, mode=mode), run.scenario)
    diffs = [d for d in compare.compare_metrics(golden_summary, new_summary)
             if not only_in_offline(d.what)]
    # (a counter the core added after the bag was recorded, or a metric whose topic came later,
    # is not a behaviour change)
    assert not diffs, f"golden {mode}: metrics moved:\n{compare.report(diffs)}"


def test_golden_bag_second_reader(golden):
    mode, run = golden
    mc = T.mcap_summary(golden_path(mode) / f"golden_{mode}.mcap")
    n = len(run.result.t)
    for topic in ("/clock", "/flv/plant/truth", "/flv/ins/rate", "/flv/ins/angle",
                  "/flv/estimator/modes", "/flv/controller/command", "/flv/plant/deflection",
                  "/flv/ins/tick", "/flv/estimator/tick", "/flv/controller/tick",
                  *(["/flv/controller/frequency_in_use"] if mode == "proposed" else [])):
        assert mc[topic]["count"] == n, topic
        assert mc[topic]["increasing"], topic
    if mode != "proposed":  # the publisher is silent outside proposed mode
        assert mc.get("/flv/controller/frequency_in_use", {"count": 0})["count"] == 0
    assert mc["/flv/ins/rate"]["type"] == "geometry_msgs/msg/Vector3Stamped"
    assert mc["/flv/plant/truth"]["type"] == "std_msgs/msg/Float64MultiArray"
    for marker in ("/flv/ins/tick", "/flv/estimator/tick", "/flv/controller/tick"):
        assert mc[marker]["type"] == "std_msgs/msg/Int64MultiArray", marker  # layout v2


def test_regression_report_names_topic_and_size(golden):
    _mode, run = golden
    moved = copy.deepcopy(run.result)
    moved.command = moved.command.copy()
    moved.command[1234, 0] += 1e-6
    diffs = compare.compare_series(run.result, moved)
    assert len(diffs) == 1
    text = compare.report(diffs)
    assert "/flv/controller/command y (pitch)" in text and "1.000e-06" in text
    assert "tick 1234" in text
    s0 = summarize(run.result, run.scenario)
    s1 = copy.deepcopy(s0)
    s1["bending_rms_q_T"][1] *= 1.01
    d = compare.compare_metrics(s0, s1)
    assert len(d) == 1 and "bending_rms_q_T[1]" in str(d[0])
    assert np.isclose(d[0].max_rel, 0.01)
