"""colcon build of the package as ament_python into a temporary workspace.

Installs colcon-common-extensions into the test environment with pip (skipped, with
the reason, when that is impossible, e.g. offline), copies the package sources into
``<tmp>/src/flv_ros``, builds, and checks that ``install/flv_ros/lib/flv_ros/{plant,
ins,estimator,controller}`` exist and start from the install space (``ros2 run`` runs
exactly these files).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NODES = ("plant", "ins", "estimator", "controller")
pytestmark = pytest.mark.graph


def _colcon() -> str:
    exe = Path(sys.executable).parent / "colcon"
    if exe.exists():
        return str(exe)
    p = subprocess.run([sys.executable, "-m", "pip", "install", "-q",
                        "--disable-pip-version-check", "colcon-common-extensions"],
                       capture_output=True, text=True, timeout=600)
    if p.returncode != 0 or not exe.exists():
        pytest.skip(f"cannot install colcon-common-extensions with pip: "
                    f"{(p.stderr or p.stdout).strip().splitlines()[-1:]}")
    return str(exe)


def _copy_sources(dest: Path) -> None:
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        if rel.startswith(("runs/", ".venv/")):
            continue
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


def test_colcon_build_installs_and_starts_nodes(tmp_path, ros_domain):
    colcon = _colcon()
    ws = tmp_path / "ws"
    _copy_sources(ws / "src" / "flv_ros")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    env.pop("PYTHONPATH", None)
    listing = subprocess.run([colcon, "--log-level", "debug", "list"], cwd=ws, env=env,
                             capture_output=True, text=True, timeout=120)
    assert "flv_ros\tsrc/flv_ros\t(ros.ament_python)" in listing.stdout, listing.stderr[-2000:]
    build = subprocess.run([colcon, "build", "--event-handlers", "console_direct-"], cwd=ws,
                           env=env, capture_output=True, text=True, timeout=600)
    assert build.returncode == 0, (build.stdout + build.stderr)[-3000:]
    inst = ws / "install" / "flv_ros"
    for n in NODES:
        assert (inst / "lib" / "flv_ros" / n).is_file(), n
    for rel in ("share/flv_ros/package.xml", "share/flv_ros/config/flv_ros.yaml",
                "share/flv_ros/launch/flv_sil.launch.py", "share/flv_ros/msg_schemas/topics.yaml",
                "share/ament_index/resource_index/packages/flv_ros"):
        assert (inst / rel).is_file(), rel
    site = next(inst.glob("lib/python3*/site-packages"))
    run_env = dict(env, PYTHONPATH=str(site), PYTHONUNBUFFERED="1",
                   AMENT_PREFIX_PATH=str(inst))
    for n in NODES:
        exe = str(inst / "lib" / "flv_ros" / n)
        # starts, parses --ros-args and refuses a bad value, from the install space
        p = subprocess.run([exe, "--ros-args", "-p", "qos_depth:=1"], env=run_env,
                           capture_output=True, text=True, timeout=120, cwd=tmp_path)
        assert p.returncode == 2 and "qos_depth" in p.stderr, (n, p.stderr[-2000:])
    where = subprocess.run(
        [sys.executable, "-c", "import flv_ros; print(flv_ros.__file__)"], env=run_env,
        capture_output=True, text=True, cwd=tmp_path).stdout
    if str(site) not in where:  # an editable install of the source tree shadows PYTHONPATH
        print(f"note: flv_ros imported from {where.strip()}, not the install space")
    # one node starts for real, reports up and stops on SIGINT
    p = subprocess.Popen([str(inst / "lib" / "flv_ros" / "ins")], env=run_env,
                         stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        t_end = time.monotonic() + 60
        line = ""
        while time.monotonic() < t_end and "ins up" not in line:
            line = p.stderr.readline()
        assert "ins up" in line
        p.send_signal(signal.SIGINT)
        assert p.wait(30) == 130
    finally:
        if p.poll() is None:
            p.kill()
