"""The joint-box campaign: separate draws, batched servo/delay dispersion, the linearised
damping score, the segmented envelope, and the replay of a run by the scalar loop."""

from __future__ import annotations

import json
from pathlib import Path

import control as ct
import numpy as np
import pytest

from flv_ros.core import closed_loop
from flv_ros.core.batch import simulate_batch
from flv_ros.core.config import load_yaml_mapping
from flv_ros.core.linear_loop import frozen_loop, plant_ss
from flv_ros.core.mc_joint import JointBox, draw_joint, linear_damping
from flv_ros.core.mc_replay import dispersion_record, load_dispersion_file, replay_inputs
from flv_ros.core.montecarlo import (
    Campaign,
    batch_vehicle,
    campaign_scenario,
    draw,
    run_chunk,
    run_scenario,
    segments,
    window_bands,
)
from flv_ros.core.robustness.evaluate import damping_from_eigs
from flv_ros.core.vehicle import default_vehicle_path, load_vehicle
from flv_ros.tools.cli import main as cli_main

SCENARIO = str(Path(__file__).resolve().parent / "data" / "campaign_scenario.yaml")
JOINT = Campaign(n_runs=4, duration_s=3.0, flight_time_start_s=70.0,
                 modes=("none", "proposed", "classical"), chunk=4, joint=JointBox())


def test_joint_draws_are_a_separate_stream_in_range():
    xs = [draw_joint(1, r, JointBox(), 500.0) for r in range(300)]
    assert {round(x["delay_s"] * 500) for x in xs} == {0, 1, 2, 3, 4, 5}
    assert all(0.8 <= x["servo"] <= 1.2 and 0.8 <= x["x_ac"] <= 1.2 for x in xs)
    assert all(0.5 <= x["buffet"] <= 2.0 for x in xs)
    assert draw_joint(1, 3, JointBox(), 500.0) == xs[3]
    d = Campaign().dispersion  # the Monte Carlo's draw does not see the joint box
    assert draw(1, 3, d)["seed"] == draw(1, 3, d)["seed"]


def test_joint_chunk_shapes_and_old_keys_absent_without_it():
    p = run_chunk(JOINT, [0, 1], scenario_path=SCENARIO)
    assert p["lin_damping"].shape == (2, 3, 1, 3) and p["lin_radius"].shape == (2, 3, 1)
    assert p["joint_factors"].shape == (2, 4)
    q = run_chunk(Campaign(n_runs=2, duration_s=3.0, chunk=2, modes=("none",)), [0, 1],
                  scenario_path=SCENARIO)
    assert "lin_damping" not in q


def test_linear_damping_equals_python_control_closed_loop():
    """One run's linearised loop at 72 s against python-control's feedback of the same
    plant (built from the run's scalar Vehicle) and controller."""
    v = load_vehicle()
    raw, _ = load_yaml_mapping(default_vehicle_path())
    j = draw_joint(1, 5, JointBox(), 500.0)
    j["delay_s"] = 0.004
    bv = batch_vehicle(v, [draw(1, 5, Campaign().dispersion)], raw=raw, joint=[j])
    zeta, radius = linear_damping(bv, v, ("classical", "proposed"), np.array([72.0]),
                                  rate_hz=500.0)
    run_v = bv.vehicle(0)
    st = run_v.at(72.0)
    assert st.servo.delay_s == pytest.approx(0.024)
    dt = 0.002
    p = plant_ss(st.plane("pitch"), st.servo, dt)
    for mi, m in enumerate(("classical", "proposed")):
        fl = frozen_loop(v, 72.0, m, omega_hat=st.plane("pitch").omega)
        k = fl.ctrl
        cl = ct.feedback(ct.ss(p.A, p.B, p.C, p.D, dt), ct.ss(k.A, k.B, k.C, k.D, dt), sign=1)
        lam = np.linalg.eigvals(np.asarray(cl.A))
        np.testing.assert_allclose(zeta[0, mi, 0], damping_from_eigs(lam, st.plane("pitch").omega,
                                                                     dt), rtol=1e-6, atol=1e-9)
        assert radius[0, mi, 0] == pytest.approx(np.max(np.abs(lam)), rel=1e-9)


def test_segments_tile_the_flight_after_each_settle():
    n, start, seg = 75000, 2500, 15000
    f = segments(n, start, seg)
    assert f[0] == 0 and f[-1] + seg == n
    covered = np.zeros(n, bool)
    for a in f:
        covered[a + start:a + seg] = True
    assert covered[start:].all()
    assert segments(seg, start, seg) == [0]


@pytest.mark.parametrize("mode", ["proposed", "classical", "oracle"])
def test_replay_of_a_run_equals_the_batch_run(tmp_path, mode):
    """flv-ros sim --dispersion-file flies the batch run (plant, noise, estimator) again;
    the oracle's truth is the dispersed plant's, as in the batch."""
    c, r = JOINT, 2
    v = load_vehicle()
    raw, _ = load_yaml_mapping(default_vehicle_path())
    dr, j = draw(c.seed, r, c.dispersion), draw_joint(c.seed, r, c.joint, 500.0)
    base = campaign_scenario(c, v, SCENARIO)
    bands = window_bands(v, 70.0, 73.0, c.band_margin)
    br = simulate_batch(batch_vehicle(v, [dr], raw=raw, joint=[j]), v,
                        [run_scenario(base, dr, j)], modes=(mode,), bands=bands,
                        duration=3.0, record_full=True)
    f = tmp_path / "run.json"
    f.write_text(json.dumps(dispersion_record(c, r, 500.0)))
    vehicle, plant, sc, est = replay_inputs(load_dispersion_file(str(f)), None, SCENARIO)
    res = closed_loop.simulate(vehicle, sc, mode=mode, plant_vehicle=plant, estimators=est)
    tol = 1e-11 if mode == "classical" else 1e-12  # classical: tests/test_batch.py
    for a, b in ((res.q_T, br.rate_truth[0, 0]), (res.delta, br.delta[0, 0])):
        assert np.max(np.abs(a - b)) / np.max(np.abs(a)) < tol
    out = tmp_path / "sim"
    assert cli_main(["sim", "--mode", mode, "--dispersion-file", str(f), "--scenario",
                     SCENARIO, "--out", str(out), "--no-plots", "--quiet"]) == 0
    ts = np.load(out / "timeseries.npz")
    assert np.array_equal(ts["delta"], res.delta)  # the CLI flies the same replay


def test_bad_dispersion_file_names_the_key(tmp_path, capsys):
    f = tmp_path / "run.json"
    rec = dispersion_record(JOINT, 1, 500.0)
    del rec["draw"]["aero"]["Cm_q"]
    f.write_text(json.dumps(rec))
    out = tmp_path / "sim"
    assert cli_main(["sim", "--mode", "proposed", "--dispersion-file", str(f),
                     "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "draw.aero.Cm_q" in err and str(f) in err
    assert not out.exists()


def test_joint_campaign_cli_reports_both_criteria_and_writes_replay_files(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text(f"designs: [classical]\nruns: 4\nwindow: {{start_s: 70, duration_s: 3}}\n"
                 f"dispersions: joint-box\ntask_size: 2\nscenario: {SCENARIO}\n")
    out = tmp_path / "out"
    assert cli_main(["montecarlo", "--campaign", str(f), "--out", str(out)]) in (0, 1)
    s = json.loads((out / "montecarlo.json").read_text())
    rec = s["modes"]["classical"]
    assert rec["linear_failure"]["n"] == 4 and "either_failure" in rec
    failed = s["replay"]["failed_runs"]["classical"]
    assert s["replay"]["dispersion_files"] == len(failed)
    for r in failed:
        assert (out / "failed" / f"run-{r:06d}.json").is_file()
    assert "linearised" in (out / "montecarlo.md").read_text()
