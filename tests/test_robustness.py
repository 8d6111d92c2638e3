"""Worst case over the uncertainty box and the μ bound, against independent computations."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from flv_ros.core.analysis import margins, modal_damping
from flv_ros.core.linear_loop import frozen_loop
from flv_ros.core.robustness import compare
from flv_ros.core.robustness.box import PARAMS, UncertaintyBox, corners
from flv_ros.core.robustness.evaluate import LoopEvaluator
from flv_ros.core.robustness.mu import mu_peak, mu_upper
from flv_ros.core.robustness.search import nominal_point, worst_case
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools.cli import main


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()


@pytest.mark.parametrize("design", ["none", "notch", "proposed", "oracle", "classical", "robust"])
def test_nominal_point_matches_the_analysis(vehicle, design):
    ev = LoopEvaluator(vehicle, 72.0, design, UncertaintyBox(eps_bound=(0.05, 0.05, 0.05)))
    u0 = nominal_point(ev)
    fl = frozen_loop(vehicle, 72.0, design)
    m, m_ref = ev.margins(u0), margins(fl.loop(rigid=True))
    assert m.phase_margin_deg == pytest.approx(m_ref.phase_margin_deg, abs=1e-6)
    assert m.gain_margin_db == pytest.approx(m_ref.gain_margin_db, abs=1e-6)
    assert m.delay_margin_s == pytest.approx(m_ref.delay_margin_s, rel=1e-6)
    zeta, rho = ev.damping(u0)
    ref = modal_damping(fl)
    # the least damped pole near omega_j: never above the nearest pole's damping
    assert np.all(zeta[0] <= ref + 1e-12)
    if design == "none":
        np.testing.assert_allclose(zeta[0], ref, atol=1e-12)
    assert rho[0] == pytest.approx(np.max(np.abs(np.linalg.eigvals(fl.closed().A))), abs=1e-12)


def test_box_perturbation_is_the_stated_one(vehicle):
    box = UncertaintyBox(eps_bound=(0.08, 0.06, 0.04))
    st = vehicle.at(40.0)
    u = np.array([1.0, -1.0, 0.5, -0.5, 1.0, -1.0, 1.0, 1.0, -1.0])
    pm, ps, w_hat = box.perturb(st.pitch, st.servo, u)
    np.testing.assert_allclose(pm.omega, 1.3 * st.pitch.omega)
    np.testing.assert_allclose(pm.zeta, 0.5 * st.pitch.zeta)
    np.testing.assert_allclose(pm.sigma, 1.1 * st.pitch.sigma)
    np.testing.assert_allclose(pm.kf, 0.9 * st.pitch.kf)
    assert pm.A[1, 0] == pytest.approx(1.2 * st.pitch.A[1, 0])
    assert pm.A[0, 0] == pytest.approx(0.8 * st.pitch.A[0, 0])
    assert ps.omega_n == pytest.approx(1.2 * st.servo.omega_n)
    assert ps.delay_s == pytest.approx(st.servo.delay_s + 0.010)
    np.testing.assert_allclose(w_hat, 1.3 * st.pitch.omega * (1 - np.array([0.08, 0.06, 0.04])))
    assert corners([True] * 9).shape == (512, 9)


@pytest.mark.slow
def test_worst_case_against_a_brute_force_grid(vehicle):
    """Three live coordinates (omega, zeta, delay): the search (corners + local optimiser)
    finds the minimum of a 9 x 9 x 9 grid, or a lower value within the grid spacing."""
    box = UncertaintyBox(sigma_rel=0.0, kf_rel=0.0, malpha_rel=0.0, zalpha_rel=0.0,
                         servo_rel=0.0, eps_bound=(0.0, 0.0, 0.0))
    ev = LoopEvaluator(vehicle, 72.0, "notch", box)
    w = worst_case(ev)
    g = np.linspace(-1.0, 1.0, 9)
    U = np.zeros((g.size ** 3, len(PARAMS)))
    for r, (a, b, c) in enumerate(itertools.product(g, g, g)):
        U[r, [0, 1, 7]] = a, b, c
    zeta, rho = ev.damping(U)
    for j in range(3):
        found = w[f"modal_damping_{j + 1}"]["value"]
        assert found <= zeta[:, j].min() + 1e-12
        assert found >= zeta[:, j].min() - 0.1 * abs(zeta[:, j].min()) - 1e-4
        # the reported parameters reproduce the reported value
        assert ev.damping(w[f"modal_damping_{j + 1}"]["u"])[0][0, j] == pytest.approx(found)
    assert w["spectral_radius"]["value"] >= rho.max() - 1e-12


def _spectral_radius(A):
    return np.max(np.abs(np.linalg.eigvals(A)))


def _small_system(seed: int):
    rng = np.random.default_rng(seed)
    A0 = rng.normal(size=(4, 4))
    A0 *= 0.8 / _spectral_radius(A0)
    return A0, 0.3 * rng.normal(size=(4, 2)), 0.3 * rng.normal(size=(2, 4))


def test_mu_bound_equals_the_complex_stability_radius_for_two_blocks():
    """Two scalar complex blocks: the D-scaled bound is mu (Doyle), so 1 / peak is the
    smallest |delta| that moves an eigenvalue of A0 + U diag(delta) V onto the unit circle,
    found here by an eigenvalue search on the torus |delta_1| = |delta_2| = r."""
    A0, U, V = _small_system(3)
    theta = np.linspace(1e-4, np.pi, 1500)
    peak, _ = mu_peak(A0, U, V, (1, 1), theta)
    ph = np.exp(1j * np.linspace(0.0, 2 * np.pi, 49)[:-1])

    def worst(r):
        return max(_spectral_radius(A0 + U @ np.diag([r * a, r * b]) @ V)
                   for a in ph for b in ph)

    lo, hi = 0.0, 10.0 / peak
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if worst(mid) >= 1.0 else (mid, hi)
    assert hi == pytest.approx(1.0 / peak, rel=0.02)
    assert hi >= (1.0 / peak) * (1 - 1e-3)  # the bound is never beaten


def test_mu_bound_is_conservative_for_real_parameters():
    A0, U, V = _small_system(5)
    theta = np.linspace(1e-4, np.pi, 1500)
    peak, _ = mu_peak(A0, U, V, (1, 1), theta)
    g = np.linspace(-1.0, 1.0, 21)
    radii = [r for r in np.linspace(0.01, 20.0 / peak, 100)
             if max(_spectral_radius(A0 + U @ np.diag([r * a, r * b]) @ V)
                    for a in g for b in g) >= 1.0]
    r_real = radii[0] if radii else np.inf
    assert 1.0 / peak <= r_real


def test_mu_upper_is_sigma_max_for_one_block_and_scaling_invariant():
    rng = np.random.default_rng(1)
    M = rng.normal(size=(3, 3)) + 1j * rng.normal(size=(3, 3))
    assert mu_upper(M, (3,)) == pytest.approx(np.linalg.norm(M, 2))
    D = np.diag([1.0, 7.0, 0.2])
    Md = D @ M @ np.linalg.inv(D)
    assert mu_upper(Md, (1, 1, 1)) == pytest.approx(mu_upper(M, (1, 1, 1)), rel=1e-4)
    assert mu_upper(M, (1, 1, 1)) >= max(abs(np.linalg.eigvals(M))) - 1e-9


def test_compare_marks_disagreement():
    stable = {"spectral_radius": {"value": 0.999}, "modal_damping_min": {"value": 0.01}}
    unstable = {"spectral_radius": {"value": 1.001}, "modal_damping_min": {"value": -0.01}}
    assert compare(stable, {"mu_peak": 0.5})[0]
    assert not compare(stable, {"mu_peak": 2.0})[0]
    assert not compare(unstable, {"mu_peak": 0.5})[0]
    assert compare(unstable, {"mu_peak": 2.0})[0]


@pytest.mark.slow
def test_cli_quick_json(capsys):
    assert main(["robustness", "--quick", "--design", "proposed", "--time", "72",
                 "--json"]) == 0
    rec = json.loads(capsys.readouterr().out)[0]
    w = rec["worst"]
    for key in ("modal_damping_1", "modal_damping_2", "modal_damping_3", "gain_margin_db",
                "phase_margin_deg", "delay_margin_s", "spectral_radius"):
        assert set(w[key]) == {"value", "u", "params"}
    assert "eps" in rec["active"] and rec["mu"]["mu_peak"] > 0
    assert isinstance(rec["agree"], bool)


def test_cli_bad_design(capsys):
    assert main(["robustness", "--design", "bogus"]) == 2
    assert "--design" in capsys.readouterr().err
