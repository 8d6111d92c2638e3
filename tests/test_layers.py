"""The numerical core never imports rclpy (three layers, one direction of imports)."""

import ast
import subprocess
import sys
from pathlib import Path

CORE = Path(__file__).resolve().parents[1] / "flv_ros" / "core"


def _core_modules() -> list[str]:
    """Dotted names of every module of flv_ros.core, subpackages included."""
    out = []
    for path in sorted(CORE.rglob("*.py")):
        parts = path.relative_to(CORE).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out.append(".".join(("flv_ros", "core") + parts))
    return out


def test_the_walk_reaches_the_subpackages():
    modules = _core_modules()
    assert "flv_ros.core.subband.estimator" in modules
    assert "flv_ros.core.vibration.runtime" in modules
    assert "flv_ros.core.vibration" in modules


def test_core_sources_do_not_import_rclpy_or_adapters():
    offenders = []
    for path in CORE.rglob("*.py"):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            for name in names:
                layer_up = name.startswith(("flv_ros.ros", "flv_ros.tools"))
                if name.split(".")[0] == "rclpy" or layer_up:
                    offenders.append(f"{path.relative_to(CORE)}: {name}")
    assert offenders == []


def test_importing_every_core_module_loads_no_rclpy():
    modules = _core_modules()
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""
