"""SIGKILL of the recorder mid-run: `flv-ros bag recover` salvages every message of every
complete chunk, checked against an independent reader (mcap's record stream)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

from flv_ros.testing import ros_procs as T
from flv_ros.testing.synthetic import values
from flv_ros.tools.cli import main as cli

pytestmark = pytest.mark.graph


def _complete_chunk_messages(path) -> dict[str, int]:
    """Messages per topic in the complete chunks, read with the mcap package's stream
    reader (it yields a chunk's records only once the whole chunk is read)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    counts: dict[str, int] = {}
    channels: dict[int, str] = {}
    with open(path, "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False).records:
                if isinstance(rec, Channel):
                    channels[rec.id] = rec.topic
                elif isinstance(rec, Message):
                    t = channels[rec.channel_id]
                    counts[t] = counts.get(t, 0) + 1
        except McapError:
            pass  # the torn end of the file
    return counts


def test_sigkill_midrun_then_recover(tmp_path, capsys):
    env = T.ros_env(T.new_domain_id())  # the files the killed process leaves: conftest
    bag = tmp_path / "bag"
    log = tmp_path / "recorder.log"
    rec = T.start_recorder(bag, env=env, params={"record_all": True, "flush_interval_s": 0.25},
                           log=log)
    assert T.wait_for_log(log, "recording", 30)
    pub = subprocess.Popen([sys.executable, "-m", "flv_ros.testing.synthetic", "--duration", "6",
                            "--extra", "2"], env=env, cwd=T.ROOT, stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True)
    mcap_file = bag / "bag.mcap"
    t_end = time.monotonic() + 60.0  # kill once ~1.5 s of data are on the file (any load)
    while time.monotonic() < t_end and pub.poll() is None:
        if mcap_file.exists() and mcap_file.stat().st_size > 250_000:
            break
        time.sleep(0.05)
    rec.send_signal(signal.SIGKILL)
    rec.wait(10)
    pub.wait(60)
    assert not (bag / "metadata.yaml").exists()
    expected = _complete_chunk_messages(mcap_file)
    assert expected.get("/flv/ins/rate", 0) > 300  # chunks reached the file before the kill

    # the bag tools point at the fix
    assert cli(["bag", "info", str(bag)]) == 2
    assert "bag recover" in capsys.readouterr().err

    out = tmp_path / "recovered"
    assert cli(["bag", "recover", str(bag), "--out", str(out)]) == 0
    from flv_ros.bags.reader import read_bag

    data = read_bag(out)
    for topic, n in expected.items():
        assert len(data.topics[topic]) == n, topic
    rate = data.topics["/flv/ins/rate"]
    # a prefix of what was published, values intact
    for k in range(len(rate)):
        assert rate.fields["vector.y"][k] == values(k)[0]
    # the run info is restored into custom_data; the new bag is complete for both readers
    assert data.run_info()["scenario_yaml"]
    assert "flv_ros.recovered_from" in data.custom_data
    mc = T.mcap_summary(out / "recovered.mcap")
    assert mc["/flv/ins/rate"]["count"] == len(rate) and mc["/flv/ins/rate"]["increasing"]
    # refusing to overwrite
    assert cli(["bag", "recover", str(bag), "--out", str(out)]) == 2


def test_recover_refuses_non_mcap(tmp_path, capsys):
    (tmp_path / "b").mkdir()
    (tmp_path / "b" / "b.mcap").write_bytes(b"not an mcap file")
    assert cli(["bag", "recover", str(tmp_path / "b")]) == 2
    assert "not an mcap file" in capsys.readouterr().err
