"""`flv-ros estimate`: black-box through the CLI dispatcher."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from flv_ros.core.signals import modal_signal
from flv_ros.tools.cli import main

BANDS = "12:30,35:60,75:120"
HEADER = ["t", "omega_1", "omega_2", "omega_3", "amp_1", "amp_2", "amp_3",
          "lock_1", "lock_2", "lock_3"]


def write_input(path: Path, t, q, delta=None, bad_rows=()):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["t", "q"] + (["delta"] if delta is not None else []))
        for i in range(len(t)):
            row = [repr(float(t[i])), "nan" if i in bad_rows else repr(float(q[i]))]
            if delta is not None:
                row.append(repr(float(delta[i])))
            w.writerow(row)


def read_output(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_estimate_bands_matches_truth_and_counts_rejected(tmp_path, capsys):
    s = modal_signal(duration=4.0, snr_db=20, seed=3)
    inp, out = tmp_path / "in.csv", tmp_path / "out.csv"
    write_input(inp, s.t, s.q, delta=np.zeros_like(s.q), bad_rows={100, 1500})
    rc = main(["estimate", str(inp), "--fs", "500", "--bands", BANDS, "--out", str(out)])
    assert rc == 0
    header, data = read_output(out)
    assert header == HEADER
    assert data.shape == (s.t.size, 10)
    np.testing.assert_array_equal(data[:, 0], s.t)
    np.testing.assert_allclose(data[-1, 1:4], s.omega[-1], rtol=0.005)
    np.testing.assert_allclose(data[-1, 4:7], 0.01, rtol=0.1)
    assert np.all(data[-1, 7:] == 1)
    # rejected rows are written with the held estimate of the sample before
    np.testing.assert_array_equal(data[1500, 1:4], data[1499, 1:4])
    assert "2 non-finite sample(s) rejected" in capsys.readouterr().err


def test_estimate_vehicle_bands(tmp_path):
    from flv_ros.core.estimator import bands_from_table
    from flv_ros.core.vehicle import load_vehicle

    v = load_vehicle()
    bands = bands_from_table(v.times, v.modal_omega("pitch"))
    omega = [b.nominal for b in bands]
    s = modal_signal(duration=3.0, snr_db=20, seed=4, omega=[1.05 * w for w in omega])
    inp, out = tmp_path / "in.csv", tmp_path / "out.csv"
    write_input(inp, s.t, s.q)
    assert main(["estimate", str(inp), "--fs", "500", "--out", str(out)]) == 0
    _, data = read_output(out)
    np.testing.assert_allclose(data[-1, 1:4], s.omega[-1], rtol=0.01)


@pytest.mark.parametrize(
    "content, message",
    [
        ("", "empty file"),
        ("t,x\n0,1\n", "missing column 'q'"),
        ("t,q\n0,1\n0.002,abc\n", "row 3"),
        ("t,q\n", "no data rows"),
    ],
)
def test_estimate_bad_input_exit_2_no_output(tmp_path, capsys, content, message):
    inp, out = tmp_path / "in.csv", tmp_path / "out.csv"
    inp.write_text(content)
    rc = main(["estimate", str(inp), "--fs", "500", "--bands", BANDS, "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1
    assert not out.exists()
    assert list(tmp_path.iterdir()) == [inp]


@pytest.mark.parametrize("bands", ["12:30,abc", "30:12", "12:30,25:60", "12"])
def test_estimate_bad_bands_exit_2(tmp_path, capsys, bands):
    inp, out = tmp_path / "in.csv", tmp_path / "out.csv"
    write_input(inp, [0.0, 0.002], [0.0, 0.0])
    rc = main(["estimate", str(inp), "--fs", "500", "--bands", bands, "--out", str(out)])
    assert rc == 2
    assert "--bands" in capsys.readouterr().err
    assert not out.exists()


def test_estimate_missing_file_and_bad_fs(tmp_path, capsys):
    out = tmp_path / "o.csv"
    assert main(["estimate", str(tmp_path / "nope.csv"), "--fs", "500", "--bands", BANDS,
                 "--out", str(out)]) == 2
    inp = tmp_path / "in.csv"
    write_input(inp, [0.0], [0.0])
    assert main(["estimate", str(inp), "--fs", "nan", "--bands", BANDS,
                 "--out", str(out)]) == 2
    assert not out.exists()
    assert math.isnan(float("nan"))


def test_estimate_reference_uses_delta_column(tmp_path, capsys):
    """``--reference arx``: the delta column as a model reference (estimator step 7), on
    open-loop input-output data where the output-only estimate is biased."""
    from flv_ros.bench.estimator_cases import io_case

    _, s, spec = io_case(500.0, duration=8.0, snr_db=20.0, seed=1)
    inp, out, out0 = tmp_path / "in.csv", tmp_path / "out.csv", tmp_path / "out0.csv"
    write_input(inp, s.t, s.q, delta=spec["delta"])
    assert main(["estimate", str(inp), "--fs", "500", "--bands", BANDS, "--out", str(out),
                 "--reference", "arx"]) == 0
    assert main(["estimate", str(inp), "--fs", "500", "--bands", BANDS, "--out", str(out0)]) == 0
    _, data = read_output(out)
    _, data0 = read_output(out0)
    steady = s.t >= 4.0
    e_ref = np.sqrt(np.mean((data[steady, 1:4] / s.omega[steady] - 1) ** 2, axis=0))
    e_out = np.sqrt(np.mean((data0[steady, 1:4] / s.omega[steady] - 1) ** 2, axis=0))
    assert np.all(e_ref <= 0.01) and np.all(e_ref < e_out)
    # --reference without a delta column is an input error
    inp2 = tmp_path / "in2.csv"
    write_input(inp2, s.t[:10], s.q[:10])
    out2 = tmp_path / "o2.csv"
    assert main(["estimate", str(inp2), "--fs", "500", "--bands", BANDS, "--out", str(out2),
                 "--reference", "arx"]) == 2
    assert "delta" in capsys.readouterr().err
    assert not out2.exists()
