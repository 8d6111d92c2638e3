"""The package as a ROS user drives it: colcon build, ``ros2 launch``, ``ros2 run``,
``ros2 topic echo``, ``ros2 param describe`` (the real ROS 2 command line).

``ros2`` comes from a sourced ROS 2 install (``ROS_DISTRO`` set), or else from
``../shared/ros2-tools/install.sh`` run into this test environment by the ``ros2``
fixture (the folder is looked up beside the repository root and beside the main
checkout of a git worktree, or at ``$FLV_ROS2_TOOLS``); without either the tests skip
with the reason.  One colcon build is shared by the module.

* ``ros2 launch flv_ros flv_sil.launch.py timing:=lockstep duration_s:=2 record:=true
  bag:=DIR`` ends by itself and the bag, scored by ``flv-ros bag metrics``, equals the
  offline run of 2 s (so ``duration_s`` is honoured and every tick was recorded);
* ``flv_sil_composed.launch.py`` (one ``graph`` process) ends by itself after its ticks;
* ``ros2 run flv_ros plant`` with the three other nodes (lockstep, so the loop holds on a
  loaded host: in real time a late command is a tick of delay, and a loaded host ran
  the proposed loop unstable): ``ros2 topic echo --once`` of every topic of the contract
  shows, on the physical topics, only finite values in physical range named by their
  fields or the layout's dimension labels (no digest: unused fields are 0), stamps on
  the tick grid; on the tick-marker topics labelled ticks and digests; ``/clock`` and
  ``/diagnostics`` as the contract says; ``ros2 param describe`` shows the descriptors'
  ranges.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.conftest import new_domain_id
from tests.test_colcon import _colcon, _copy_sources

pytest.importorskip("rclpy")
pytestmark = pytest.mark.graph
ROOT = Path(__file__).resolve().parents[1]
CONTRACT = yaml.safe_load((ROOT / "msg_schemas" / "topics.yaml").read_text())
RATE = float(CONTRACT["rate_hz"])
# magnitude a physical value of these units cannot reach in this bench
BOUNDS = {"rad": 10.0, "rad/s": 2000.0, "m": 100.0, "m/s": 1000.0, "rad/m": 100.0,
          "s": 1.0e4, "dB": 400.0}
SAMPLE_TYPES = ("geometry_msgs/msg/Vector3Stamped", "std_msgs/msg/Float64MultiArray")
MARKER_TYPE = "std_msgs/msg/Int64MultiArray"  # the tick markers: the integrity data


def _tools_dir() -> Path | None:
    cands = [os.environ.get("FLV_ROS2_TOOLS", ""), str(ROOT.parent / "shared" / "ros2-tools")]
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        common = subprocess.run(["git", "rev-parse", "--path-format=absolute",
                                 "--git-common-dir"], cwd=ROOT, capture_output=True,
                                text=True, timeout=30).stdout.strip()
        if common:  # a worktree: beside the main checkout
            cands.append(str(Path(common).parent.parent / "shared" / "ros2-tools"))
    return next((Path(c) for c in cands if c and (Path(c) / "install.sh").is_file()), None)


@pytest.fixture(scope="module")
def ros2() -> str:
    if os.environ.get("ROS_DISTRO"):
        import shutil

        found = shutil.which("ros2")
        if found:
            return found
    exe = Path(sys.executable).parent / "ros2"
    if exe.is_file():
        return str(exe)
    tools = _tools_dir()
    if tools is None:
        pytest.skip("no ros2: no sourced ROS 2 install and no ../shared/ros2-tools/install.sh")
    p = subprocess.run(["bash", str(tools / "install.sh"), sys.executable],
                       capture_output=True, text=True, timeout=1800)
    if p.returncode != 0 or not exe.is_file():
        pytest.skip(f"ros2-tools install failed: {(p.stderr or p.stdout).strip()[-300:]}")
    return str(exe)


@pytest.fixture(scope="module")
def install(tmp_path_factory, ros2) -> Path:
    colcon = _colcon()
    ws = tmp_path_factory.mktemp("ws")
    _copy_sources(ws / "src" / "flv_ros")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")
    env.pop("PYTHONPATH", None)
    b = subprocess.run([colcon, "build", "--event-handlers", "console_direct-"], cwd=ws,
                       env=env, capture_output=True, text=True, timeout=900)
    assert b.returncode == 0, (b.stdout + b.stderr)[-3000:]
    return ws / "install" / "flv_ros"


def _env(inst: Path) -> dict[str, str]:
    site = next(inst.glob("lib/python3*/site-packages"))
    return dict(os.environ, PYTHONPATH=str(site), AMENT_PREFIX_PATH=str(inst),
                PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}",
                PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(p.pid, signal.SIGINT)
    for p in procs:
        try:
            p.wait(20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(5)


def _launch(ros2: str, inst: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    p = subprocess.Popen([ros2, "launch", "flv_ros", *args], env=_env(inst), cwd=cwd,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    try:
        out, _ = p.communicate(timeout=300)  # it must end by itself
    finally:
        _stop([p])
    return subprocess.CompletedProcess(p.args, p.returncode, out, "")


def test_ros2_launch_lockstep_records_a_bag_equal_to_offline(ros2, install, tmp_path,
                                                            ros_domain):
    from flv_ros.core.closed_loop import simulate
    from flv_ros.core.scenario import load_scenario
    from flv_ros.core.vehicle import load_vehicle
    from flv_ros.tools.summary import summarize

    bag = tmp_path / "bag"
    r = _launch(ros2, install, tmp_path, "flv_sil.launch.py", "timing:=lockstep",
                "duration_s:=2.0", "record:=true", f"bag:={bag}", "vibration_control:=proposed")
    assert r.returncode == 0, r.stdout[-3000:]
    assert "run complete: 1000 ticks" in r.stdout, r.stdout[-3000:]
    m = subprocess.run([sys.executable, "-m", "flv_ros.tools.cli", "bag", "metrics", str(bag)],
                       capture_output=True, text=True, timeout=300)
    assert m.returncode == 0, m.stderr[-2000:]
    got = json.loads(m.stdout)
    v = load_vehicle()
    scen = load_scenario(vehicle=v).with_overrides(duration_s=2.0)
    ref = summarize(simulate(v, scen, mode="proposed", with_estimator=True), scen)
    assert got["duration_s"] == 2.0 and got["mode"] == "proposed"
    for key in ("bending_rms_q_T", "bending_rms_delta", "yaw_bending_rms_q_T"):
        np.testing.assert_allclose(got[key], ref[key], rtol=1e-12, err_msg=key)


def test_ros2_launch_composed_ends_by_itself(ros2, install, tmp_path, ros_domain):
    r = _launch(ros2, install, tmp_path, "flv_sil_composed.launch.py", "timing:=lockstep",
                "duration_s:=1.0")
    assert r.returncode == 0, r.stdout[-3000:]
    assert "run complete: 500 ticks" in r.stdout, r.stdout[-3000:]
    assert "[graph-1]" in r.stdout and "[plant-" not in r.stdout  # one process


def test_ros2_launch_real_time_under_sched_fifo(ros2, install, tmp_path, ros_domain):
    from flv_ros.ros.rt_sched import rt_priority_refused

    why = rt_priority_refused(20)
    if why:
        pytest.skip(f"SCHED_FIFO not available here: {why}")
    p = subprocess.Popen([ros2, "launch", "flv_ros", "flv_sil.launch.py", "timing:=real-time",
                          "duration_s:=3.0", "rt_priority:=20"], env=_env(install), cwd=tmp_path,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                         start_new_session=True)
    policies: dict[str, set] = {}
    try:
        t_end = time.monotonic() + 120
        while p.poll() is None and time.monotonic() < t_end:  # the last look at each node
            for pid, name in _node_processes(ros_domain):
                with contextlib.suppress(OSError):  # a process or thread that just ended
                    policies[name] = {_policy(t) for t in Path(f"/proc/{pid}/task").iterdir()}
            time.sleep(0.5)
        out, _ = p.communicate(timeout=120)  # it must end by itself
    finally:
        _stop([p])
    assert p.returncode == 0, out[-3000:]
    assert "run complete: 1500 ticks" in out, out[-3000:]
    assert sorted(policies) == ["controller", "estimator", "ins", "plant"], policies
    # every thread of every node: SCHED_FIFO (policy 1) at priority 20
    assert all(v == {(1, 20)} for v in policies.values()), policies


def _node_processes(domain: int) -> list[tuple[int, str]]:
    """(pid, node) of the live flv_ros node processes of ROS domain ``domain``."""
    found = []
    for proc in Path("/proc").iterdir():
        try:
            env = (proc / "environ").read_bytes().split(b"\0")
            cmd = (proc / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if f"ROS_DOMAIN_ID={domain}".encode() not in env:
            continue
        for name in ("controller", "estimator", "ins", "plant"):
            if any(c.endswith(f"/{name}".encode()) or c.endswith(f"{name}_node".encode())
                   for c in cmd[:3]):
                found.append((int(proc.name), name))
    return found


def _policy(task: Path) -> tuple[int, int]:
    """(scheduling policy, real-time priority) of a thread (/proc stat fields 41, 40)."""
    f = (task / "stat").read_text().rsplit(")", 1)[1].split()
    return int(f[38]), int(f[37])


# ------------------------------------------------------------------ ros2 run + echo
def _echo_topics() -> list[dict]:
    """The physical (sample) topics of the contract."""
    return [t for t in CONTRACT["topics"] if t["type"] in SAMPLE_TYPES]


def _marker_topics() -> list[dict]:
    return [t for t in CONTRACT["topics"] if t["type"] == MARKER_TYPE]


@pytest.fixture(scope="module")
def live(ros2, install, tmp_path_factory):
    """The four nodes by ``ros2 run`` (lockstep, proposed); one echo of every sample
    topic and ``ros2 param describe`` outputs."""
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    dom = new_domain_id()
    cwd = tmp_path_factory.mktemp("live")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("ROS_DOMAIN_ID", str(dom))
        mp.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        env = _env(install)
        params = {"plant": ["-p", "duration_s:=600.0"],
                  "controller": ["-p", "vibration_control:=proposed", "-p", "use_sim_time:=true"],
                  "ins": ["-p", "use_sim_time:=true"], "estimator": ["-p", "use_sim_time:=true"]}
        nodes = [subprocess.Popen(
            [ros2, "run", "flv_ros", n, "--ros-args", "-p", "timing:=lockstep",
             *params.get(n, [])], env=env, cwd=cwd,
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            start_new_session=True) for n in ("controller", "estimator", "ins", "plant")]
        try:
            plant = nodes[-1]
            t_end = time.monotonic() + 120
            lines = []
            while time.monotonic() < t_end:
                line = plant.stdout.readline()
                lines.append(line)
                if "graph up" in line or (not line and plant.poll() is not None):
                    break
            assert any("graph up" in x for x in lines), "".join(lines[-20:])
            time.sleep(3.0)  # past the estimators' first locks
            echoes = {t["name"]: subprocess.Popen(
                [ros2, "topic", "echo", "--once", "--full-length", t["name"], t["type"]],
                env=env, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                for t in CONTRACT["topics"]}
            out = {}
            for name, p in echoes.items():
                so, se = p.communicate(timeout=120)
                out[name] = (p.returncode, so, se)
            desc = {}
            for node, param in (("controller", "vibration_control"), ("plant", "rate_hz"),
                                ("plant", "duration_s"), ("ins", "rt_priority")):
                d = subprocess.run([ros2, "param", "describe", f"/{node}", param], env=env,
                                   cwd=cwd, capture_output=True, text=True, timeout=120)
                desc[(node, param)] = d.stdout + d.stderr
            yield out, desc
        finally:
            _stop(nodes)
            # ``topic echo`` and ``param describe`` started the ros2 daemon of this
            # domain: it would outlive the suite
            subprocess.run([ros2, "daemon", "stop"], env=env, cwd=cwd, capture_output=True,
                           timeout=60)
            clean_shm(before)


def _fields(topic: dict, msg: dict) -> list[tuple[str, str, float]]:
    """(name, units, value) of every contract field of an echoed message."""
    rows = []
    if "layout" in topic:
        lay, data = topic["layout"], msg["data"]
        for h in lay["header"]:
            rows.append((h["name"], h["units"], data[h["index"]]))
        planes = lay["dims"][0]["size"]
        n = lay["dims"][0]["stride"] // planes  # values per plane
        assert len(lay["fields"]) == n, topic["name"]
        for p in range(planes):
            for f in lay["fields"]:
                rows.append((f"{f['name']}[{p}]", f["units"],
                             data[lay["data_offset"] + p * n + f["index"]]))
        assert len(data) == lay["data_offset"] + planes * n, (topic["name"], len(data))
        # the dimensions echoed are the contract's, labels included (readable as is)
        assert [(d["label"], d["size"], d["stride"]) for d in msg["layout"]["dim"]] == \
            [(d["label"], d["size"], d["stride"]) for d in lay["dims"]], topic["name"]
    else:
        for key, f in topic.get("fields", {}).items():
            part, comp = key.split(".")
            rows.append((key, f["units"], msg[part][comp]))
    return rows


def _stamp_tick(topic: dict, msg: dict) -> float:
    if "layout" in topic:
        return msg["data"][0] * RATE
    s = msg["header"]["stamp"]
    return (s["sec"] + s["nanosec"] * 1e-9) * RATE


@pytest.mark.parametrize("topic", _echo_topics(), ids=lambda t: t["name"])
def test_topic_echo_shows_physical_values(live, topic):
    out, _ = live
    rc, so, se = out[topic["name"]]
    assert rc == 0 and so.strip(), f"{topic['name']}: {se[-500:]}"
    msg = yaml.safe_load(so.split("\n---")[0])
    k = _stamp_tick(topic, msg)
    assert k >= 0 and abs(k - round(k)) < 1e-6, f"{topic['name']}: stamp off the tick grid"
    for name, units, value in _fields(topic, msg):
        assert np.isfinite(value), f"{topic['name']} {name}: {value}"
        if units in BOUNDS:
            assert abs(value) <= BOUNDS[units], f"{topic['name']} {name} = {value} {units}"
        if name.startswith("omega"):  # frequencies: positive, or 0 = none/off
            assert value >= 0.0, f"{topic['name']} {name} = {value}"
        if name.startswith("lock"):
            assert value in (0.0, 1.0), f"{topic['name']} {name} = {value}"
        meaning = topic.get("fields", {}).get(name, {}).get("meaning", "")
        if "unused" in meaning:
            assert value == 0.0, f"{topic['name']} {name} = {value} (unused field)"


@pytest.mark.parametrize("topic", _marker_topics(), ids=lambda t: t["name"])
def test_topic_echo_of_tick_markers_is_labelled(live, topic):
    """The integrity data travel on the tick-marker topics, each entry named by the one
    dimension's label: the tick, (INS) the sample's tick, the digest."""
    out, _ = live
    rc, so, se = out[topic["name"]]
    assert rc == 0 and so.strip(), f"{topic['name']}: {se[-500:]}"
    msg = yaml.safe_load(so.split("\n---")[0])
    lay = topic["layout"]
    assert [(d["label"], d["size"], d["stride"]) for d in msg["layout"]["dim"]] == \
        [(d["label"], d["size"], d["stride"]) for d in lay["dims"]]
    label = msg["layout"]["dim"][0]["label"]
    assert label.startswith("[k, ") and "digest" in label, label
    data = msg["data"]
    assert len(data) == len(lay["fields"]) and all(isinstance(v, int) for v in data)
    k = data[0]
    assert 0 <= k <= 600 * RATE and 0 <= data[-1] < 2**52, data
    if len(data) == 3:  # the INS's: the sample's tick, or -1 for none
        assert -1 <= data[1] <= k, data


def test_topic_echo_of_clock_and_diagnostics(live):
    out, _ = live
    rc, so, se = out["/clock"]
    assert rc == 0, se[-500:]
    clock = yaml.safe_load(so.split("\n---")[0])["clock"]
    t = clock["sec"] + clock["nanosec"] * 1e-9
    assert t >= 0 and abs(t * RATE - round(t * RATE)) < 1e-6, clock
    rc, so, se = out["/diagnostics"]
    assert rc == 0, se[-500:]
    diag = yaml.safe_load(so.split("\n---")[0])
    st = diag["status"][0]
    assert st["name"].startswith("flv_ros: ") and st["hardware_id"] == "flv_ros", st
    keys = {kv["key"] for kv in st["values"]}
    assert {"ready", "timing", "rate_hz"} <= keys, keys


def test_topic_echo_shows_no_digest(live):
    """No physical topic's field or header is integrity data (the contract's meanings),
    and the echoed messages hold only the contract's fields: the command's x is 0, the
    estimate has no tick counter or digest (its length is the labelled array's)."""
    out, _ = live
    carrying = []
    for topic in _echo_topics():
        names = [k for k, f in topic.get("fields", {}).items() if "digest" in f["meaning"]]
        names += [h["name"] for h in topic.get("layout", {}).get("header", [])
                  if "digest" in h["meaning"] or h["name"] == "digest"]
        if names:
            carrying.append(f"{topic['name']}: {', '.join(names)}")
    assert not carrying, "digest values in physical messages: " + "; ".join(carrying)
    cmd = yaml.safe_load(out["/flv/controller/command"][1].split("\n---")[0])
    assert cmd["vector"]["x"] == 0.0, cmd
    est = yaml.safe_load(out["/flv/estimator/modes"][1].split("\n---")[0])
    assert len(est["data"]) == 37 and est["layout"]["data_offset"] == 1, est


def test_param_describe_shows_descriptors(live):
    _, desc = live
    text = desc[("controller", "vibration_control")]
    assert "Type: string" in text and "Description:" in text, text
    assert "proposed" in text, text  # the modes are named in the description
    text = desc[("plant", "rate_hz")]
    assert "Type: double" in text and "Min value: 10.0" in text and "Max value: 5000.0" in text
    text = desc[("plant", "duration_s")]
    assert "Min value: 0.0" in text, text
    text = desc[("ins", "rt_priority")]
    assert "Type: integer" in text and "SCHED_FIFO" in text and "Max value: 98" in text, text
