"""Sub-band estimator: T targets on short runs, against the synthetic truth."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flv_ros.bench.estimator import default_bands, rel_error, settle_time, steady_error
from flv_ros.core.errors import InputError
from flv_ros.core.estimator import Band, SubbandEstimator, bands_from_table
from flv_ros.core.signals import modal_signal, noise_sigma

FS = 500.0
BANDS = default_bands()  # 12:30, 35:60, 75:120 rad/s, nominal = geometric centre (not truth)


def run(sig, **kw):
    est = SubbandEstimator(BANDS, FS, **kw)
    return est, est.process(sig.q)


def test_signal_snr_definition():
    s = modal_signal(duration=20.0, snr_db=0.0, seed=1, amplitude=0.02)
    assert s.sigma == pytest.approx(noise_sigma(0.02, 0.0))
    resid = s.q - np.sum(s.amplitude * np.cos(0), axis=1) * 0  # q includes the modes
    assert np.var(resid) == pytest.approx(3 * 0.02**2 / 2 + s.sigma**2, rel=0.05)


@pytest.mark.parametrize("seed", [0, 1, 2, 5, 14, 23])
def test_three_modes_20db_steady_and_onset_settle(seed):
    s = modal_signal(duration=5.0, snr_db=20, seed=seed, onset=1.0)
    est, o = run(s)
    err = rel_error(o["omega_hat"], s.omega)
    assert np.all(steady_error(err, s.t >= 2.5) <= 0.005)
    # T target: every mode within 1.0 s of the onset.  Measured over seeds 0-99 with the
    # fast onset path (module docstring, step 6): mode 1 0.52-0.74 s (median 0.67),
    # mode 2 <= 0.65 s, mode 3 <= 0.43 s; before it mode 1 took 0.67-1.24 s over 48 seeds
    # (seeds 5, 14 and 23 among the slowest).
    for j in range(3):
        assert settle_time(s.t, err, 1.0, modes=[j]) <= 1.0
    # the onset is seen as a rise over the noise floor: lock within 0.8 s in every band
    # (measured <= 0.65 s over 48 seeds; the lock-window test alone took up to 1.18 s)
    for j in range(3):
        assert s.t[np.argmax(o["lock"][:, j])] - 1.0 <= 0.8


def test_fast_path_off_is_the_main_path():
    """``fast=False`` (and the batch's ``cancel=False``) leave steps 1-5 alone; with the
    modes present from the start no rise over the noise floor is seen, so the fast path
    does not change the output either."""
    s = modal_signal(duration=4.0, snr_db=20, seed=3)
    a = SubbandEstimator(BANDS, FS).process(s.q)
    b = SubbandEstimator(BANDS, FS, fast=False).process(s.q)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert not SubbandEstimator(BANDS, FS, cancel=False).fast


@pytest.mark.parametrize("absent", [0, 1, 2])
def test_absent_mode_with_onset_of_the_others(absent):
    """The neighbours' onset transients and rises over the noise floor do not lock an
    absent band through the fast path."""
    s = modal_signal(duration=4.0, snr_db=20, seed=30 + absent, onset=1.0, absent=[absent])
    _, o = run(s)
    assert not o["lock"][:, absent].any()
    err = rel_error(o["omega_hat"], s.omega)
    others = [j for j in range(3) if j != absent]
    assert settle_time(s.t, err, 1.0, modes=others) <= 1.0


def test_0db_steady_and_lock_at_6db():
    s = modal_signal(duration=6.0, snr_db=0, seed=3)
    _, o = run(s)
    err = rel_error(o["omega_hat"], s.omega)
    assert np.all(steady_error(err, s.t >= 3.0) <= 0.03)
    s6 = modal_signal(duration=4.0, snr_db=6, seed=4, onset=1.0)
    _, o6 = run(s6)
    assert not o6["lock"][s6.t < 1.0].any()
    assert o6["lock"][s6.t >= 2.5].all()


def test_drift_tracking_and_step_resettle():
    s = modal_signal(duration=14.0, snr_db=20, seed=5, drift_start=2.0)
    _, o = run(s)
    err = rel_error(o["omega_hat"], s.omega)
    assert np.all(steady_error(err, (s.t >= 3.0) & (s.t <= 12.0)) <= 0.02)
    assert np.max(err[s.t >= 3.0]) <= 0.04
    s = modal_signal(duration=7.0, snr_db=20, seed=6, step_time=4.0)
    _, o = run(s)
    assert settle_time(s.t, rel_error(o["omega_hat"], s.omega), 4.0) <= 1.0


@pytest.mark.parametrize("absent", [0, 1, 2])
def test_absent_mode_holds_nominal_never_locks(absent):
    s = modal_signal(duration=8.0, snr_db=20, seed=7 + absent, absent=[absent])
    _, o = run(s)
    assert not o["lock"][:, absent].any()
    assert np.all(o["omega_hat"][:, absent] == BANDS[absent].nominal)
    others = [j for j in range(3) if j != absent]
    err = rel_error(o["omega_hat"], s.omega)[:, others]
    assert np.all(steady_error(err, s.t >= 4.0) <= 0.005)


def test_noise_only_never_locks_and_stays_in_band():
    rng = np.random.default_rng(11)
    _, o = run(type("S", (), {"q": rng.normal(0, 1e-3, int(30 * FS))})())
    assert not o["lock"].any()
    for j, b in enumerate(BANDS):
        assert np.all(o["omega_hat"][:, j] == b.nominal)


def test_non_finite_samples_rejected_state_untouched():
    s = modal_signal(duration=3.0, snr_db=20, seed=12)
    est = SubbandEstimator(BANDS, FS)
    for v in s.q[:1000]:
        last = est.update(v)
    snap = est.state_snapshot()
    for k, bad in enumerate([math.nan, math.inf, -math.inf]):
        out = est.update(bad)
        assert out.rejected == k + 1
        np.testing.assert_array_equal(out.omega_hat, last.omega_hat)
        assert est.state_snapshot() == snap
    # the rest of the run still converges
    for v in s.q[1000:]:
        out = est.update(v)
    assert np.all(rel_error(out.omega_hat, s.omega[-1]) <= 0.005)
    assert out.rejected == 3


def test_outputs_in_band_readonly_and_deterministic():
    s = modal_signal(duration=3.0, snr_db=0, seed=13)
    a = SubbandEstimator(BANDS, FS).process(s.q)
    est = SubbandEstimator(BANDS, FS)
    b = est.process(s.q)
    est.reset()
    c = est.process(s.q)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
        np.testing.assert_array_equal(a[k], c[k])
    for j, band in enumerate(BANDS):
        assert np.all((a["omega_hat"][:, j] >= band.lo) & (a["omega_hat"][:, j] <= band.hi))
    out = est.update(0.0)
    with pytest.raises(ValueError):
        out.omega_hat[0] = 1.0


def test_amplitude_estimate():
    s = modal_signal(duration=4.0, snr_db=20, seed=14, amplitude=[0.02, 0.01, 0.005])
    _, o = run(s)
    np.testing.assert_allclose(o["amplitude"][-1], [0.02, 0.01, 0.005], rtol=0.05)


def test_bands_from_table_rule_and_errors():
    t = np.array([0.0, 50.0, 100.0])
    w = np.array([[16.0, 40.0, 90.0], [18.0, 44.0, 95.0], [20.0, 48.0, 100.0]])
    b = bands_from_table(t, w, margin=0.15)
    assert b[0].lo == pytest.approx(16.0 * 0.85) and b[0].nominal == 16.0
    # 20*1.15 = 23 < 40*0.85 = 34: no split; 48*1.15 = 55.2 < 90*0.85 = 76.5: none
    assert b[0].hi == pytest.approx(23.0) and b[2].hi == pytest.approx(115.0)
    b = bands_from_table(t, w, margin=0.5)  # 20*1.5=30 > 40*0.5=20: split at sqrt(20*40)
    assert b[0].hi == pytest.approx(math.sqrt(20 * 40)) == b[1].lo
    with pytest.raises(InputError):
        bands_from_table(t, np.array([[16.0, 15.0]] * 3))
    with pytest.raises(InputError):
        bands_from_table(t, w[:2])
    with pytest.raises(InputError):
        Band(10.0, 5.0, 7.0)
    with pytest.raises(InputError):
        SubbandEstimator([Band(12, 30, 18), Band(25, 60, 46)], FS)


def test_dft_grid_period_exact():
    est = SubbandEstimator(BANDS, FS)
    n = est.n_dft
    tw = np.array(est._twiddle)
    np.testing.assert_allclose(tw, np.exp(-2j * np.pi * np.arange(n) / n), atol=1e-15)
    for k, c in zip(est.bins, est.centres, strict=True):
        assert c == pytest.approx(2 * math.pi * FS * k / n)


@settings(max_examples=12, deadline=None)
@given(
    # full bands: the neighbour cancellation (module docstring, step 2b) puts a zero of each
    # channel at its neighbours' frequencies, so a mode at a shared band edge no longer
    # costs the neighbour its lock
    f=st.tuples(st.floats(0.0, 1.0), st.floats(0.0, 1.0), st.floats(0.0, 1.0)),
    phase=st.tuples(*[st.floats(0.0, 2 * math.pi)] * 3),
)
def test_property_random_frequencies_inside_bands(f, phase):
    omega = [b.lo + fj * (b.hi - b.lo) for b, fj in zip(BANDS, f, strict=True)]
    s = modal_signal(duration=4.0, snr_db=20, seed=1, omega=omega, phase=phase)
    _, o = run(s)
    err = rel_error(o["omega_hat"], s.omega)
    # the T target (0.5 %) over the whole bands (measured worst ~0.12 % at the edges)
    assert np.all(steady_error(err, s.t >= 2.5) <= 0.005)
    assert o["lock"][-1].all()


@pytest.mark.slow
def test_one_hour_run_does_not_drift():
    from flv_ros.bench.estimator import hour_run

    h = hour_run(FS)
    assert h["max_diff"] <= 1e-9
    assert np.all(h["err_last_min"] <= 0.005)
    assert np.all(np.abs(h["err_last_min"] - h["err_first_min"]) <= 0.002)


def test_short_run_restart_matches():
    """Short version of the drift check: a 170 s run vs a fresh start at a clock period."""
    s = modal_signal(duration=170.0, snr_db=20, seed=42)
    est = SubbandEstimator(BANDS, FS)
    full = est.process(s.q)
    start = est.n_dft * est.decimation
    fresh = SubbandEstimator(BANDS, FS).process(s.q[start:])
    tail = int(20 * FS)
    assert np.max(np.abs(full["omega_hat"][start + tail:] - fresh["omega_hat"][tail:])) <= 1e-9


@pytest.mark.parametrize("snr", [20, 0])
def test_steady_error_beats_ipdft_on_stationary_modes(snr):
    """Variable window: a stationary mode gets the long-lag estimate (module step 3b)."""
    from flv_ros.core.reference_estimators import IpDFTEstimator

    s = modal_signal(duration=8.0, snr_db=snr, seed=snr + 100)
    _, o = run(s)
    ip = IpDFTEstimator(BANDS, FS)
    om_ip = np.array([ip.update(v).omega_hat for v in s.q])
    m = s.t >= 4.0
    e_sub = steady_error(rel_error(o["omega_hat"], s.omega), m)
    e_ip = steady_error(rel_error(om_ip, s.omega), m)
    assert np.all(e_sub < e_ip)


# ---------------------------------------------------------------- input-output reference
def test_reference_io_synthetic_matches_closed_form():
    """Step 7 on open-loop I/O data: three known 2nd-order modes, s/(s^2 + 2 zeta w s + w^2),
    driven by one known white input through a 20 ms delay, 20 dB per mode.  The fitted pole
    gives the damped frequency w sqrt(1 - zeta^2) (measured 0.57 / 0.17 / 0.17 %), where the
    output-only estimators are at 3-15 % (the broadband response of a mode driven by a white
    input biases a one-tone model)."""
    from flv_ros.bench.estimator import run_estimator
    from flv_ros.bench.estimator_cases import io_case
    from flv_ros.core.reference_estimators import IpDFTEstimator

    _, s, spec = io_case(FS, duration=8.0, snr_db=20.0, seed=1)
    est = SubbandEstimator(BANDS, FS, reference="arx")
    o = est.process(s.q, spec["delta"])
    closed_form = np.array([18.0, 46.0, 94.0]) * np.sqrt(1.0 - np.array([0.005, 0.008, 0.01]) ** 2)
    np.testing.assert_allclose(s.omega[0], closed_form)
    e_ref = steady_error(rel_error(o["omega_hat"], s.omega), spec["steady"])
    assert np.all(e_ref <= [0.01, 0.005, 0.005])
    np.testing.assert_allclose(est.reference_omega, closed_form, rtol=0.01)
    assert np.all(est.reference_sigma <= 0.01 * np.array(est.centres))
    assert o["lock"][-1].all()
    om_out = SubbandEstimator(BANDS, FS).process(s.q)["omega_hat"]
    om_ip, _, _ = run_estimator(IpDFTEstimator(BANDS, FS), s.q)
    for other in (om_out, om_ip):
        assert np.all(e_ref < steady_error(rel_error(other, s.omega), spec["steady"]))
    for j, b in enumerate(BANDS):
        assert np.all((o["omega_hat"][:, j] >= b.lo) & (o["omega_hat"][:, j] <= b.hi))


def test_reference_closed_loop():
    """Closed loop (default scenario, mode none, pitch).  Without in-band excitation of the
    command the output-only estimators sit on the frozen closed-loop poles (not the plant's
    omega_j), the command is a filtered copy of the rate in every band, and the input-output
    fit is gated off (its predicted sigma > 1 %): the output equals the output-only one.
    With a 2 mrad RMS dither on the command, modes 2 and 3 come from the fit and beat the
    output-only IpDFT on the same data (measured 0.77 / 0.34 % against 2.27 / 1.74 %)."""
    from flv_ros.bench.estimator import run_estimator
    from flv_ros.bench.estimator_cases import closed_loop_dither_case, closed_loop_poles
    from flv_ros.core.reference_estimators import IpDFTEstimator
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    bands = bands_from_table(v.times, v.modal_omega("pitch"))
    _, s, spec = closed_loop_dither_case(dither=0.0, duration=8.0)
    st_ = spec["steady"]
    om_out = SubbandEstimator(bands, FS).process(s.q)["omega_hat"]
    ref = SubbandEstimator(bands, FS, reference="arx")
    om_ref = ref.process(s.q, spec["delta"])["omega_hat"]
    np.testing.assert_array_equal(om_ref, om_out)
    assert np.all(ref.reference_sigma > 0.01 * np.array(ref.centres))
    # the diagnosis: the output-only estimate is the closed-loop pole
    ft = 60.0 + s.t  # the scenario's flight time (start 60 s, not frozen)
    grid = np.array([60.0, 64.0, 68.0])
    poles = closed_loop_poles(grid)
    cl_t = np.array([np.interp(ft, grid, poles[:, j]) for j in range(3)]).T
    assert np.all(np.abs(poles / s.omega[[0, 2000, -1]] - 1) >= 0.01)
    e_cl = steady_error(rel_error(om_out, cl_t), st_)  # measured 1.35 / 0.32 / 0.60 %
    e_ol = steady_error(rel_error(om_out, s.omega), st_)  # measured 2.21 / 1.74 / 1.33 %
    assert np.all(e_cl < e_ol)
    assert np.all(e_cl <= 0.015)
    assert np.all(e_ol >= 0.01)

    _, s, spec = closed_loop_dither_case(dither=2e-3, duration=8.0)
    st_ = spec["steady"]
    om_ref = SubbandEstimator(bands, FS, reference="arx").process(s.q, spec["delta"])["omega_hat"]
    om_ip, _, _ = run_estimator(IpDFTEstimator(bands, FS), s.q)
    e_ref = steady_error(rel_error(om_ref, s.omega), st_)
    e_ip = steady_error(rel_error(om_ip, s.omega), st_)
    assert np.all(e_ref[1:] < e_ip[1:])
    assert np.all(e_ref[1:] <= 0.01)


def test_reference_rejects_non_finite_delta_and_is_off_by_default():
    s = modal_signal(duration=1.0, snr_db=20, seed=5)
    a = SubbandEstimator(BANDS, FS).process(s.q)["omega_hat"]
    b = SubbandEstimator(BANDS, FS).process(s.q, np.full_like(s.q, np.nan))["omega_hat"]
    np.testing.assert_array_equal(a, b)  # reference=None: delta is ignored
    est = SubbandEstimator(BANDS, FS, reference="arx")
    d = np.zeros_like(s.q)
    d[100] = np.inf
    est.process(s.q, d)
    assert est.rejected == 1
    # a sample without a command restarts the fit (no stale channel data in the sums)
    from flv_ros.bench.estimator_cases import io_case

    _, s2, spec = io_case(FS, duration=6.0, seed=2)
    est = SubbandEstimator(BANDS, FS, reference="arx")
    est.process(s2.q[:2500], spec["delta"][:2500])
    assert np.all(np.isfinite(est.reference_sigma))
    for i in range(2500, 2500 + 2 * est.decimation):
        est.update(s2.q[i], None)
    n0 = 2500 + 2 * est.decimation
    for i in range(n0, n0 + est.decimation):  # through one decimation instant
        est.update(s2.q[i], spec["delta"][i])
    assert np.all(np.isinf(est.reference_sigma))
    with pytest.raises(InputError):
        SubbandEstimator(BANDS, FS, reference="oe")
    with pytest.raises(InputError):
        est.process(s.q, d[:10])


def test_reference_accepts_only_arx():
    """The instrumental-variable form was removed (on the open-loop I/O case of
    test_reference_io_synthetic_matches_closed_form it missed the closed-form frequencies
    by 1-7 % and its gate never passed): ``reference`` is None or "arx", anything else is an
    input error naming the parameter."""
    with pytest.raises(InputError) as err:
        SubbandEstimator(BANDS, FS, reference="iv")
    assert err.value.source == "reference"


@pytest.mark.parametrize("field, value", [
    ("window", 0.0), ("lock_off_db", 20.0), ("filter_order", 3), ("grid", -1.0),
    ("long_lags", (0.5,)), ("change_sigma", 0.0), ("annihilate", 3), ("fast_tw", 0.0),
    ("fast_comb", 0.0), ("reference", "iv"), ("reference_inputs", 0),
    ("reference_delay", -1), ("reference_memory", 0.0), ("reference_max_sigma", 0.0),
    ("decimation", 0),
])
def test_estimator_config_names_the_invalid_field(field, value):
    from flv_ros.core.estimator import EstimatorConfig

    with pytest.raises(InputError) as err:
        EstimatorConfig(**{field: value})
    assert err.value.source == field
    with pytest.raises(InputError) as err:  # the keyword construction validates the same way
        SubbandEstimator(BANDS, FS, **{field: value})
    assert err.value.source == field
    with pytest.raises(InputError) as err:
        SubbandEstimator(BANDS, FS, no_such_option=1)
    assert err.value.source == "no_such_option"


def test_config_and_keyword_construction_agree_bit_for_bit():
    """A frozen EstimatorConfig and the keyword form build the same estimator: the same
    outputs on the same samples (the config is what the keywords fill in)."""
    from dataclasses import FrozenInstanceError

    from flv_ros.core.estimator import EstimatorConfig

    s = modal_signal(duration=1.5, snr_db=15, seed=4)
    cfg = EstimatorConfig(window=0.4, lock_on_db=8.0)
    a = SubbandEstimator(BANDS, FS, cfg).process(s.q)
    b = SubbandEstimator(BANDS, FS, window=0.4, lock_on_db=8.0).process(s.q)
    for k in ("omega_hat", "lock", "snr_db", "amplitude"):
        assert np.array_equal(a[k], b[k]), k
    assert SubbandEstimator(BANDS, FS, cfg).config == cfg
    with pytest.raises(FrozenInstanceError):
        cfg.window = 1.0
