"""Monte Carlo campaign: determinism, chunk/worker independence, CLI, stability."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from flv_ros.core.montecarlo import Campaign, draw, run_campaign, summarize_campaign
from flv_ros.tools.cli import main as cli_main

SHORT = Campaign(n_runs=4, duration_s=8.0, chunk=2)


def test_draws_are_per_run_and_in_range():
    d = SHORT.dispersion
    a, b = draw(1, 3, d), draw(1, 3, d)
    assert a["seed"] == b["seed"] and np.array_equal(a["omega"], b["omega"])
    assert draw(1, 4, d)["seed"] != a["seed"]
    xs = [draw(1, r, d) for r in range(200)]
    om = np.array([x["omega"] for x in xs])
    z = np.array([x["zeta"] for x in xs])
    assert om.min() >= 0.7 and om.max() <= 1.3 and z.min() >= 0.5 and z.max() <= 2.0
    assert all(0.8 <= x["aero"]["Cm_q"] <= 1.2 for x in xs)


def test_campaign_is_deterministic_and_independent_of_chunking():
    a = run_campaign(SHORT)
    b = run_campaign(replace(SHORT, chunk=4))
    for k in ("stable", "content", "clamps"):
        np.testing.assert_array_equal(a[k], b[k])
    s = summarize_campaign(SHORT, a)
    assert set(s["modes"]) == set(SHORT.modes)
    assert s["modes"]["proposed"]["suppression_q_T_db"][0]["n"] == 4
    assert len(s["modes"]["proposed"]["growing_fraction_5s"]) == 3


def test_cli_writes_summary(tmp_path):
    rc = cli_main(["montecarlo", "-n", "2", "--duration", "6", "--workers", "2",
                   "--modes", "proposed", "--out", str(tmp_path)])
    assert rc == 0
    s = json.loads((tmp_path / "montecarlo.json").read_text())
    assert set(s["modes"]) == {"none", "proposed"}
    assert s["n_runs"] == 2 and s["wall_s"] > 0
    assert (tmp_path / "montecarlo.md").exists()


def test_cli_rejects_bad_arguments(tmp_path, capsys):
    assert cli_main(["montecarlo", "-n", "0", "--out", str(tmp_path)]) != 0
    assert cli_main(["montecarlo", "-n", "2", "--modes", "bogus", "--out", str(tmp_path)]) != 0


def test_growth_criterion_flags_a_perfectly_stable_mode_in_some_runs():
    """The growth test (10 s windows, +6 dB) on a stationary, stable, buffet-driven mode
    (zeta 0.035 at 21 rad/s, the proposed mode 1 in the MC window, scored like the MC):
    about 1 % of the runs are flagged although nothing grows, so a campaign of 1000 runs
    cannot show 100 % with this criterion whatever the controller (docs/vibration.md)."""
    from scipy import signal
    from scipy.linalg import expm

    from flv_ros.core.metrics import band_pass
    from flv_ros.core.montecarlo import GROWTH_DB, GROWTH_WINDOW_S, window_growth_db

    fs, n, start, runs = 500.0, 15000, 2500, 1000
    zeta, w = 0.035, 21.0
    ad = expm(np.array([[0.0, 1.0], [-w * w, -2.0 * zeta * w]]) / fs)
    b, a = signal.ss2tf(ad, np.array([[0.0], [1.0 / fs]]), np.array([[0.0, 1.0]]),
                        np.zeros((1, 1)))
    warm = 20000  # 40 s: the process is stationary when the window starts
    y = signal.lfilter(b[0], a, np.random.default_rng(0).standard_normal((runs, n + warm)),
                       axis=1)[:, warm:]
    yb = np.stack([band_pass(x, fs=fs, omega=w) for x in y])
    g = window_growth_db(yb, start, int(GROWTH_WINDOW_S * fs))
    flagged = int(np.sum(g > GROWTH_DB))
    assert 3 <= flagged <= 30, flagged  # measured 13 (> 7 dB: 6, > 8 dB: 1, > 9 dB: 0)


@pytest.mark.slow
@pytest.mark.xfail(reason="measured 99 % (seed 3): run 70 is flagged by the growth test "
                   "(mode 1 +6.2 dB) while its linearized loop damps mode 1 to zeta 0.049-0.050 "
                   "over the window: the criterion's false alarm (test above); 1000 runs: "
                   "99.5 %, the 5 flagged runs likewise (docs/vibration.md)", strict=True)
def test_100_runs_of_30s_proposed_all_stable():
    c = Campaign(n_runs=100, seed=3)
    s = summarize_campaign(c, run_campaign(c, workers=2))
    assert s["modes"]["proposed"]["stable_fraction"] == 1.0
    med = [d["median"] for d in s["modes"]["proposed"]["suppression_q_T_db"]]
    assert all(m < -5.0 for m in med)
