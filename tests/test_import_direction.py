"""One import direction: core -> wire -> bags / ros -> tools (issue 16).

Every module of each layer is parsed (``ast``), function-level imports included:

* ``flv_ros.core`` imports none of wire, bags, ros, tools, nor rclpy or ROS messages;
* ``flv_ros.wire`` imports neither bags, ros nor tools, nor rclpy or ROS messages;
* ``flv_ros.bags`` does not import ``flv_ros.ros`` (nor tools, nor rclpy);
* nothing but the benchmarks imports the test helpers ``flv_ros.testing``.

And importing every wire and bags module in a fresh interpreter loads no rclpy.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "flv_ros"
ROS_PY = ("rclpy", "rosidl_runtime_py", "geometry_msgs", "std_msgs", "sensor_msgs",
          "diagnostic_msgs", "rosgraph_msgs", "builtin_interfaces", "rcl_interfaces")
FORBIDDEN = {
    "core": ("flv_ros.wire", "flv_ros.bags", "flv_ros.ros", "flv_ros.tools", *ROS_PY),
    "wire": ("flv_ros.bags", "flv_ros.ros", "flv_ros.tools", "flv_ros.bench", *ROS_PY),
    "bags": ("flv_ros.ros", "flv_ros.tools", "flv_ros.bench", "rclpy"),
}


def imported_names(path: Path) -> list[str]:
    """Every module name ``path`` imports, at any depth (``from a import b`` gives
    ``a`` and ``a.b``)."""
    names = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def _hits(name: str, banned: tuple[str, ...]) -> bool:
    return any(name == b or name.startswith(b + ".") for b in banned)


def test_layers_import_in_one_direction():
    offenders = []
    for layer, banned in FORBIDDEN.items():
        paths = sorted((PKG / layer).rglob("*.py"))
        assert paths, layer
        for path in paths:
            offenders += [f"{path.relative_to(PKG)}: {n}" for n in imported_names(path)
                          if _hits(n, banned)]
    assert offenders == []


def test_test_helpers_are_not_imported_at_run_time():
    """flv_ros.testing is imported by the tests and the benchmarks only."""
    offenders = [
        f"{path.relative_to(PKG)}: {n}" for path in sorted(PKG.rglob("*.py"))
        if path.relative_to(PKG).parts[0] not in ("testing", "bench")
        for n in imported_names(path) if _hits(n, ("flv_ros.testing",))
    ]
    assert offenders == []


def test_the_walk_sees_function_level_imports(tmp_path):
    src = tmp_path / "x.py"
    src.write_text("def f():\n    from flv_ros.ros import messages\n    import rclpy\n")
    assert [n for n in imported_names(src) if _hits(n, FORBIDDEN["bags"])] == \
        ["flv_ros.ros", "flv_ros.ros.messages", "rclpy"]


def test_importing_wire_and_bags_loads_no_rclpy():
    mods = sorted(
        ".".join(p.relative_to(PKG.parent).with_suffix("").parts)
        for layer in ("wire", "bags") for p in (PKG / layer).rglob("*.py")
        if p.stem != "__main__"
    )
    code = (
        "import importlib, sys\n"
        f"for m in {mods!r}: importlib.import_module(m)\n"
        f"print(','.join(m for m in sys.modules if m.split('.')[0] in {ROS_PY!r}))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == ""
