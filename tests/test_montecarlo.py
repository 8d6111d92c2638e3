"""Monte Carlo campaign: determinism, chunk/worker independence, CLI, stability."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from flv_ros.core.mc_summary import summarize_campaign
from flv_ros.core.montecarlo import Campaign, draw, run_campaign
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


def _buffet_mode(zeta: float, w: float, runs: int, seed: int, *, stationary: bool,
                 drift: float = 0.0, chunk: int = 500):
    """Band-passed rate of a buffet-driven single mode, scored like the MC (500 Hz, 30 s,
    settle 5 s, the metric's band-pass around w): yields (runs_chunk, n) arrays.  The
    mode is g'' + 2 zeta w g' + w^2 g = white, the rate g' the output; ``stationary``
    starts it from its stationary distribution (discrete Lyapunov), otherwise from rest;
    ``drift`` (rad/s per s) makes the frequency w + drift (t - 15 s)."""
    from scipy.linalg import expm, solve_discrete_lyapunov

    from flv_ros.core.metrics import band_pass

    fs, n = 500.0, 15000
    def a_of(wt: float) -> np.ndarray:
        return expm(np.array([[0.0, 1.0], [-wt * wt, -2.0 * zeta * wt]]) / fs)

    ad = a_of(w)
    ads = [a_of(w + drift * (i / fs - 15.0)) for i in range(n)] if drift else None
    b = np.array([0.0, 1.0 / fs])
    g = np.random.default_rng(seed)
    chol = np.linalg.cholesky(solve_discrete_lyapunov(ad, np.outer(b, b))) if stationary else None
    for k in range(0, runs, chunk):
        m = min(chunk, runs - k)
        x = chol @ g.standard_normal((2, m)) if stationary else np.zeros((2, m))
        e = g.standard_normal((n, m))
        y = np.empty((n, m))
        for i in range(n):
            y[i] = x[1]
            x = (ads[i] if ads else ad) @ x
            x[1] += b[1] * e[i]
        yield band_pass(y.T, fs=fs, omega=w)


def _score(zeta: float, w: float, runs: int, seed: int, *, stationary: bool,
           drift: float = 0.0, demodulate: bool = True):
    """(zeta_hat, 10 s growth dB) of every run (the MC's two statistics)."""
    from flv_ros.core.montecarlo import GROWTH_WINDOW_S, envelope_damping, window_growth_db

    fs, start = 500.0, 2500
    wt = w + drift * (np.arange(15000) / fs - 15.0)
    zh, gr = [], []
    for yb in _buffet_mode(zeta, w, runs, seed, stationary=stationary, drift=drift):
        zh.append(envelope_damping(yb, w, start=start, fs=fs,
                                   omega_true=wt if demodulate else None))
        gr.append(window_growth_db(yb, start, int(GROWTH_WINDOW_S * fs)))
    return np.concatenate(zh), np.concatenate(gr)


def test_damping_criterion_false_alarm_on_stable_stationary_modes():
    """The MC's stability test (zeta_hat < DAMPING_MIN fails a run) on 2000 runs each of
    a perfectly stable, stationary, buffet-driven mode at 21 rad/s (the proposed mode 1
    in the MC window): zeta 0.035 (the controller's target) and zeta 0.015 (the stated
    low reference): at most 0.1 % flagged.  Measured (seed 0): 0 and 1 of 2000; zeta_hat
    min 0.0057 and 0.0009.  The old 10 s / +6 dB growth test on the same runs: 24 and 70
    of 2000 (1.2 %, 3.5 %).  (zeta 0.01: 13 of 2000, 0.65 %: the module docstring's
    limit of a 25 s window; not asserted.)"""
    from flv_ros.core.montecarlo import DAMPING_MIN, GROWTH_DB

    for zeta in (0.035, 0.015):
        zh, gr = _score(zeta, 21.0, 2000, 0, stationary=True)
        flagged = int(np.sum(zh < DAMPING_MIN))
        assert flagged <= 2, (zeta, flagged)
        if zeta == 0.035:  # the old criterion's false alarm, for the record
            assert 10 <= int(np.sum(gr > GROWTH_DB)) <= 50


def test_damping_criterion_detects_negative_damping():
    """Detection power: a buffet-driven mode at 20 rad/s from rest, 30 s, with zeta -0.01
    and -0.005, is flagged in >= 99 % of 2000 runs each.  Measured (seed 1): 100 % and
    99.3 % (zeta_hat medians -0.0082, -0.0041); the old growth test: 100 % and 98.1 %."""
    from flv_ros.core.montecarlo import DAMPING_MIN

    for zeta in (-0.01, -0.005):
        zh, _ = _score(zeta, 20.0, 2000, 1, stationary=False)
        assert np.mean(zh < DAMPING_MIN) >= 0.99, (zeta, np.mean(zh < DAMPING_MIN))


def test_damping_criterion_follows_the_flight_time_frequency_drift():
    """The MC's modes drift in frequency over the window (mode 1 ~2.3 rad/s in 25 s); the
    criterion demodulates by the true phase.  zeta -0.005 at 24.6 rad/s drifting
    0.092 rad/s per s: flagged in >= 99 % of 1000 runs (measured 99.8 %); without the
    demodulation 97.3 % (the lag products rotate and read as damping; on the MC's notch
    runs with linearized zeta_1 < -0.003 the demodulation raised the flags from 12 of 83
    to 133 of 154 below -0.002, docs/vibration.md).  (A stable zeta 0.015 with the same
    drift: 0 of 1000 flagged, zeta_hat min 0.0014; not asserted.)"""
    from flv_ros.core.montecarlo import DAMPING_MIN

    zh, _ = _score(-0.005, 24.6, 1000, 2, stationary=False, drift=0.092)
    assert np.mean(zh < DAMPING_MIN) >= 0.99, np.mean(zh < DAMPING_MIN)
    zh0, _ = _score(-0.005, 24.6, 1000, 2, stationary=False, drift=0.092, demodulate=False)
    assert np.mean(zh0 < DAMPING_MIN) < 0.99, np.mean(zh0 < DAMPING_MIN)


def test_old_growth_criterion_flags_a_perfectly_stable_mode_in_some_runs():
    """The growth test (10 s windows, +6 dB; reported, no longer a failure) on a
    stationary, stable, buffet-driven mode (zeta 0.035 at 21 rad/s, scored like the MC):
    about 1 % of the runs are flagged although nothing grows (docs/vibration.md)."""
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
def test_100_runs_of_30s_proposed_all_stable():
    """Seed 3 (the 1000-run campaign, seed 1: 100 %, min zeta_hat 0.0055; docs/vibration.md).
    With the old growth test run 70 was flagged (+6.2 dB) although its linearized loop
    damps mode 1 to zeta 0.049-0.050: a false alarm of that test, now measured."""
    c = Campaign(n_runs=100, seed=3)
    s = summarize_campaign(c, run_campaign(c, workers=2))
    assert s["modes"]["proposed"]["stable_fraction"] == 1.0
    med = [d["median"] for d in s["modes"]["proposed"]["suppression_q_T_db"]]
    assert all(m < -5.0 for m in med)
