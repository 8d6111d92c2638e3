"""No dead code in flv_ros/: vulture at 60 % confidence lists nothing (issue 16 item 5).

The names vulture cannot see used (API read only by the tests, fields set for ROS, dead
code other branches still have to delete) are listed, each with its reason, in
pyproject.toml's ``[tool.vulture] ignore_names``; this test runs vulture with that
configuration, so a new unused function, option or attribute fails here.
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _vulture() -> list[str]:
    if importlib.util.find_spec("vulture") is None:
        pytest.skip("vulture is not installed (it is in the test extra: pip install -e '.[test]')")
    out = subprocess.run([sys.executable, "-m", "vulture", "flv_ros", "--min-confidence", "60"],
                         cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode in (0, 3), out.stderr  # 3: vulture found dead code
    return out.stdout.splitlines()


def test_vulture_lists_nothing():
    assert _vulture() == []
