"""Thin setup.py: colcon's ament_python build calls it; metadata lives in pyproject.toml.

colcon runs ``setup.py develop`` / ``setup.py install`` with setup.cfg's script
directories ($base/lib/flv_ros), where ``ros2 run flv_ros <node>`` looks for bare node
names.  A pip install builds a wheel instead; there the nodes only get prefixed names so
that a virtual environment's ``bin/`` is not filled with ``plant`` and ``ins``.
"""

import sys
from glob import glob

from setuptools import setup

NODES = ("plant", "ins", "estimator", "controller", "recorder", "graph")
scripts = ["flv-ros = flv_ros.tools.cli:main"]
scripts += [f"flv-ros-{n} = flv_ros.ros.{n}_node:main" for n in NODES]
if any(cmd in sys.argv for cmd in ("develop", "install")):
    scripts += [f"{n} = flv_ros.ros.{n}_node:main" for n in NODES]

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
