"""Baseline designs of issue 13: oracle, classical, robust (time domain and linear)."""

from __future__ import annotations

import numpy as np
import pytest

from flv_ros.core.closed_loop import simulate
from flv_ros.core.scenario import load_scenario
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.summary import summarize

# oracle vs proposed on the default scenario, bending RMS per mode (measured: oracle
# -1.6 dB on mode 1 q_T, modes 2-3 within 0.3 %): oracle may exceed proposed by at most 2 %
ORACLE_TOLERANCE = 1.02


@pytest.fixture(scope="module")
def inputs():
    vehicle = load_vehicle()
    return vehicle, load_scenario(None, vehicle=vehicle)


@pytest.mark.slow
def test_oracle_has_no_more_bending_than_proposed(inputs):
    vehicle, scenario = inputs
    s = {m: summarize(simulate(vehicle, scenario, mode=m), scenario)
         for m in ("proposed", "oracle")}
    for key in ("bending_rms_q_T", "bending_rms_delta"):
        o, p = np.array(s["oracle"][key]), np.array(s["proposed"][key])
        assert np.all(o <= ORACLE_TOLERANCE * p), (key, o, p)
    assert s["oracle"]["used_freq_error_rel"] == [0.0, 0.0, 0.0]
