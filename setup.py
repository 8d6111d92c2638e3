"""Thin setup.py: colcon's ament_python build calls it; metadata lives in pyproject.toml.

colcon runs ``setup.py develop`` / ``setup.py install`` with setup.cfg's script
directories ($base/lib/flv_ros), where ``ros2 run flv_ros <node>`` looks for bare node
names.  A pip install builds a wheel instead; there the nodes only get prefixed names so
that a virtual environment's ``bin/`` is not filled with ``plant`` and ``ins``.
"""

import os
import sys
from glob import glob

from setuptools import setup

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from flv_ros.wire.nodes import console_scripts  # noqa: E402 - the node registry

bare = any(cmd in sys.argv for cmd in ("develop", "install"))
scripts = ["flv-ros = flv_ros.tools.cli:main", *console_scripts(bare)]

setup(
    entry_points={"console_scripts": scripts},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/flv_ros"]),
        ("share/flv_ros", ["package.xml"]),
        ("share/flv_ros/launch", glob("launch/*.launch.py")),
        ("share/flv_ros/config", glob("config/*.yaml")),
        ("share/flv_ros/msg_schemas", glob("msg_schemas/*.yaml")),
    ],
)
