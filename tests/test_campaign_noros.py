"""Campaigns without ROS: ``pip install`` of the package into a fresh virtual environment
without rclpy (no system site packages), then ``flv-ros sim``, ``analyze``, ``report``
(short forms) and ``montecarlo`` (tiny, embedded Dask cluster) run there.  pip's cache
makes the install quick after the first time; the package is copied first so the build
leaves nothing in the checkout."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow
ROOT = Path(__file__).resolve().parents[1]
COPY = ("pyproject.toml", "setup.py", "setup.cfg", "README.md", "package.xml", "flv_ros",
        "resource", "launch", "config", "msg_schemas")


def _run(cmd: list[str], **kw) -> subprocess.CompletedProcess:
    p = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert p.returncode == 0, (cmd, p.stdout[-1500:], p.stderr[-3000:])
    return p


def test_sim_analyze_report_montecarlo_in_a_venv_without_rclpy(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    for name in COPY:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__"))
        elif path.exists():
            shutil.copy2(path, src / name)
    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", str(venv)], timeout=300)
    py, cli = venv / "bin" / "python", str(venv / "bin" / "flv-ros")
    _run([str(py), "-m", "pip", "install", "--disable-pip-version-check", "-q", str(src)],
         timeout=900)
    no = subprocess.run([str(py), "-c", "import rclpy"], capture_output=True, text=True)
    assert no.returncode != 0 and "rclpy" in no.stderr
    env = {"PATH": f"{venv / 'bin'}:/usr/bin:/bin", "MPLBACKEND": "Agg",
           "OPENBLAS_NUM_THREADS": "1", "HOME": str(tmp_path)}
    sc = tmp_path / "short.yaml"
    text = (ROOT / "tests" / "data" / "campaign_scenario.yaml").read_text()
    sc.write_text(text.replace("duration_s: 20.0", "duration_s: 3.0", 1))
    _run([cli, "sim", "--scenario", str(sc), "--mode", "proposed", "--no-plots", "--quiet",
          "--out", str(tmp_path / "sim")], env=env, cwd=tmp_path, timeout=600)
    assert (tmp_path / "sim").is_dir() and any((tmp_path / "sim").iterdir())
    a = _run([cli, "analyze", "--grid", "3", "--json"], env=env, cwd=tmp_path, timeout=900)
    assert isinstance(json.loads(a.stdout), list) and json.loads(a.stdout)
    _run([cli, "report", "--scenario", str(sc), "--quiet", "--out", str(tmp_path / "rep")],
         env=env, cwd=tmp_path, timeout=900)
    assert any((tmp_path / "rep").iterdir())
    _run([cli, "montecarlo", "-n", "4", "--duration", "3", "--scenario", str(sc),
          "--modes", "proposed", "--chunk", "2", "--workers", "2", "--out",
          str(tmp_path / "mc")], env=env, cwd=tmp_path, timeout=900)
    s = json.loads((tmp_path / "mc" / "montecarlo.json").read_text())
    assert s["n_runs"] == 4 and set(s["modes"]) == {"none", "proposed"}
    assert sorted(p.name for p in (tmp_path / "mc" / "runs").iterdir()) == [
        "task-000000-000001.parquet", "task-000002-000003.parquet"]
