"""Campaign file, results store and progress lines (no cluster: fast)."""

from __future__ import annotations

import argparse
import io

import numpy as np
import pyarrow.parquet as pq
import pytest

from flv_ros.campaign.progress import Progress
from flv_ros.campaign.spec import from_args
from flv_ros.campaign.store import Store, from_table, to_table
from flv_ros.core.errors import InputError
from flv_ros.core.montecarlo import RESULT_KEYS, Campaign, Dispersion, draw, run_chunk
from flv_ros.core.vehicle import load_vehicle
from flv_ros.tools import montecarlo_cmd
from flv_ros.tools.cli import main as cli_main


def _args(**kw) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    montecarlo_cmd.add_arguments(p)
    argv = ["--out", "unused"]
    for k, v in kw.items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return p.parse_args(argv)


def test_campaign_file_keys_and_flag_overrides(tmp_path):
    v = tmp_path / "veh.yaml"
    from flv_ros.core.vehicle import default_vehicle_path

    v.write_text(default_vehicle_path().read_text())
    f = tmp_path / "c.yaml"
    f.write_text("designs: [notch]\nruns: 40\nseed: 7\nwindow: {start_s: 70, duration_s: 12}\n"
                 "dispersion: {omega: 0.1}\nvehicle: veh.yaml\ntask_size: 8\n"
                 "target_failure: 0.01\n")
    s = from_args(_args(campaign=f))
    c = s.campaign
    assert (c.modes, c.n_runs, c.seed, c.flight_time_start_s, c.duration_s, c.chunk) == (
        ("none", "notch"), 40, 7, 70.0, 12.0, 8)
    assert c.dispersion == Dispersion(omega=0.1) and c.target_failure == 0.01
    assert s.vehicle_path == str(v.resolve())
    s2 = from_args(_args(campaign=f, runs=5, seed=2, duration=8))  # flags win
    assert (s2.campaign.n_runs, s2.campaign.seed, s2.campaign.duration_s) == (5, 2, 8.0)
    assert s2.campaign.flight_time_start_s == 70.0


def test_whole_flight_window(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("window: whole\n")
    c = from_args(_args(campaign=f)).campaign
    v = load_vehicle()
    assert (c.flight_time_start_s, c.duration_s) == (v.t_start, v.t_end - v.t_start)
    assert (v.t_start, v.t_end) == (0.0, 150.0)


@pytest.mark.parametrize("text,key", [
    ("runs: 10\nbogus: 1\n", "bogus"),
    ("designs: [notch, warp]\n", "designs"),
    ("runs: 0\n", "runs"),
    ("window: {start_s: 60, duration_s: -3}\n", "window.duration_s"),
    ("window: {start_s: 140, duration_s: 30}\n", "flight-time window"),
    ("window: {duration_s: 4}\n", "window.duration_s"),
    ("dispersion: {omega: 1.5}\n", "dispersion.omega"),
    ("dispersion: {omegaa: 0.1}\n", "dispersion.omegaa"),
    ("vehicle: nowhere.yaml\n", "vehicle"),
    ("target_failure: 2\n", "target_failure"),
    ("dispersions: wobbly\n", "dispersions"),
])
def test_bad_campaign_file_one_line_exit_2_nothing_written(tmp_path, capsys, text, key):
    f = tmp_path / "c.yaml"
    f.write_text(text)
    out = tmp_path / "out"
    assert cli_main(["montecarlo", "--campaign", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(f) in err and key in err, err
    assert not out.exists()


def test_existing_store_needs_resume_and_the_same_campaign(tmp_path):
    st = Store(tmp_path / "s")
    ident = from_args(_args(runs=4)).identity()
    st.create(ident)
    with pytest.raises(InputError, match="--resume"):
        st.check(ident, resume=False)
    st.check(ident, resume=True)
    st.check(from_args(_args(runs=4, target_failure=0.01)).identity(), resume=True)
    other = from_args(_args(runs=4, seed=9)).identity()
    with pytest.raises(InputError, match=r"campaign\.seed"):
        st.check(other, resume=True)


def test_store_round_trips_bit_for_bit_and_in_run_order(tmp_path):
    c = Campaign(n_runs=4, duration_s=6.0, modes=("none", "proposed"), chunk=2)
    parts = [run_chunk(c, t) for t in c.tasks()]
    seeds = [[draw(c.seed, r, c.dispersion)["seed"] for r in t] for t in c.tasks()]
    back = from_table(to_table(parts[0], seeds[0]))
    for k in RESULT_KEYS:
        assert back[k].dtype == parts[0][k].dtype and back[k].tobytes() == parts[0][k].tobytes()
    st = Store(tmp_path / "s")
    st.create({"x": 1})
    for p, s in reversed(list(zip(parts, seeds, strict=True))):  # arrival order reversed
        st.write(p, s)
    st.write(parts[0], seeds[0])  # the same task written twice: replaces itself
    res = st.read()
    assert res["runs"] == [0, 1, 2, 3] and st.stored_runs() == 4
    assert res["noise_seed"].tolist() == [x for s in seeds for x in s]
    assert np.array_equal(res["content"], np.concatenate([p["content"] for p in parts]),
                          equal_nan=True)
    f = sorted((tmp_path / "s" / "runs").iterdir())
    assert [p.name for p in f] == ["task-000000-000001.parquet", "task-000002-000003.parquet"]
    assert pq.read_metadata(f[0]).num_rows == 2


def test_progress_lines_when_not_a_terminal():
    buf = io.StringIO()
    p = Progress(10, 2, stream=buf, every_s=0.0)
    p.update(4)
    p.update(4, failed=True)
    lines = buf.getvalue().splitlines()
    assert lines[0].startswith("montecarlo: 6/10 runs (60.0 %),") and "runs/s, eta" in lines[0]
    assert lines[1].startswith("montecarlo: 6/10 runs (60.0 %), 4 failed,")


def test_progress_bar_on_a_terminal():
    buf = io.StringIO()
    p = Progress(10, 2, stream=buf, tty=True)
    p.update(4)
    p.close()
    out = buf.getvalue()
    assert "montecarlo" in out and "6/10" in out and "run/s" in out, out


def test_baseline_designs_selectable_default_unchanged(tmp_path):
    f = tmp_path / "c.yaml"
    f.write_text("designs: [robust, oracle, classical, proposed]\n")
    assert from_args(_args(campaign=f)).campaign.modes == (
        "none", "proposed", "oracle", "classical", "robust")
    assert from_args(_args(modes="classical")).campaign.modes == ("none", "classical")
    assert from_args(_args()).campaign.modes == ("none", "notch", "adaptive-notch", "proposed")
