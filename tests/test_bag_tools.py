"""`flv-ros bag info|metrics|export` on the golden bags (graph runs in lockstep)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from flv_ros.bags.reader import read_bag
from flv_ros.testing.golden import DURATION_S, golden_path
from flv_ros.tools.cli import main as cli
from flv_ros.tools.summary import OFFLINE_ONLY_KEYS

BAG = golden_path("none")


@pytest.mark.parametrize("mode", [m for m in ("none", "proposed") if golden_path(m).exists()])
def test_metrics_equal_sim_summary(tmp_path, capsys, mode):
    assert cli(["bag", "metrics", str(golden_path(mode)), "--out", str(tmp_path / "m.json")]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert cli(["sim", "--mode", mode, "--duration", str(DURATION_S), "--out",
                str(tmp_path / "sim"), "--no-plots", "--quiet"]) == 0
    sim = json.loads((tmp_path / "sim" / "summary.json").read_text())
    written = json.loads((tmp_path / "m.json").read_text())
    assert printed == written
    # counters the graph's nodes do not publish on /diagnostics cannot be in the bag
    missing = set(sim["counters"]) - set(printed["counters"])
    assert missing <= {"controller_rejected", "controller_degraded_ticks",
                       "estimator_rejected"}, missing
    for key in missing:
        sim["counters"].pop(key)
    # the controller's frequency in use travels on /flv/controller/frequency_in_use
    for key in OFFLINE_ONLY_KEYS:
        assert (key in printed) == (key in sim) == (mode == "proposed")
    assert list(printed) == list(sim)  # same keys, same order
    assert printed == sim  # equal values (lockstep graph == offline loop)


def test_legacy_v1_bag_scores_as_today_s(tmp_path, capsys):
    """A bag of layout version 1 (digests inside the physical messages; tests/data/
    legacy_v1, the golden bag recorded before version 2) scores with ``flv-ros bag
    metrics`` to exactly the summary of today's bag of the same run, and exports with
    its own column names."""
    legacy = BAG.parent / "legacy_v1" / "golden_none"
    assert cli(["bag", "metrics", str(legacy)]) == 0
    old = json.loads(capsys.readouterr().out)
    assert cli(["bag", "metrics", str(BAG)]) == 0
    assert old == json.loads(capsys.readouterr().out)
    assert cli(["bag", "export", str(legacy), "--out", str(tmp_path / "csv"), "--topics",
                "/flv/estimator/modes"]) == 0
    with open(tmp_path / "csv" / "flv__estimator__modes.csv", newline="") as f:
        head = next(csv.reader(f))
    assert head[:4] == ["log_time_ns", "t", "k", "digest"] and "yaw.rejected" in head


def test_info_shows_topics_qos_and_run(capsys):
    assert cli(["bag", "info", str(BAG)]) == 0
    out = capsys.readouterr().out
    assert "rosbag2 v9, mcap" in out
    assert "/flv/ins/rate" in out and "geometry_msgs/msg/Vector3Stamped" in out
    assert "reliable/volatile" in out and "mode none, lockstep" in out
    assert cli(["bag", "info", str(BAG), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["topics"]["/flv/ins/rate"]["count"] == int(DURATION_S * 500)
    assert d["topics"]["/flv/ins/rate"]["type_hash"].startswith("RIHS01_")


def test_export_csv_round_trips_values(tmp_path, capsys):
    out = tmp_path / "csv"
    assert cli(["bag", "export", str(BAG), "--out", str(out)]) == 0
    bag = read_bag(BAG)
    with open(out / "flv__ins__rate.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    rate = bag.topics["/flv/ins/rate"]
    assert len(rows) == len(rate)
    y = np.array([float(r["vector.y"]) for r in rows])
    assert np.array_equal(y, rate.fields["vector.y"])
    assert [int(r["stamp_ns"]) for r in rows[:3]] == [0, 2_000_000, 4_000_000]
    with open(out / "flv__plant__truth.csv", newline="") as f:
        head = next(csv.reader(f))
    assert head[:4] == ["log_time_ns", "t", "k", "flight_time"] and "yaw.omega1" in head
    assert (out / "diagnostics.csv").exists()
    with open(out / "flv__estimator__modes.csv", newline="") as f:
        head = next(csv.reader(f))
    assert head[:3] == ["log_time_ns", "t", "pitch.omega_hat1"] and "yaw.lock3" in head
    with open(out / "flv__ins__tick.csv", newline="") as f:
        assert next(csv.reader(f)) == ["log_time_ns", "k", "sample_k", "digest"]
    assert cli(["bag", "export", str(BAG), "--out", str(tmp_path / "one"), "--topics",
                "/flv/controller/command"]) == 0
    assert [p.name for p in (tmp_path / "one").iterdir()] == ["flv__controller__command.csv"]


def test_bad_input_is_one_line_exit_2(tmp_path, capsys):
    assert cli(["bag", "info", str(tmp_path / "missing")]) == 2
    assert cli(["bag", "export", str(BAG)]) == 2
    assert cli(["bag", "export", str(BAG), "--out", str(tmp_path / "x"), "--topics",
                "/nope"]) == 2
    (tmp_path / "empty").mkdir()
    assert cli(["bag", "metrics", str(tmp_path / "empty")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert all(line.startswith("flv-ros bag: error: ") for line in err), err
    assert any("no metadata.yaml" in line for line in err)
