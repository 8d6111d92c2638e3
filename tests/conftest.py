"""Shared fixtures of the test suite.

``ros_domain``: a fresh ROS_DOMAIN_ID (localhost-only discovery) for one graph test, in
the environment of the test process and every node it starts; after the test the
FastDDS shared-memory files created meanwhile and no longer used are removed.
Every graph test gets that clean-up (``_no_fastdds_files_left``): with localhost-only
discovery rmw_fastrtps opens shared-memory ports (files in /dev/shm) even with
``FASTDDS_BUILTIN_TRANSPORTS=UDPv4``, and a killed process leaves its files, as does a
graph stopped while another process (a recorder stopped after it) still has them open.
"""

from __future__ import annotations

import itertools
import os

import pytest

_counter = itertools.count()


def new_domain_id() -> int:
    """A domain id in [120, 219], different for each call of this process."""
    return 120 + (os.getpid() * 7 + next(_counter) * 13) % 100


@pytest.fixture
def ros_domain(monkeypatch):
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    dom = new_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(dom))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    yield dom
    clean_shm(before)


@pytest.fixture(autouse=True)
def _no_fastdds_files_left(request):
    """Graph tests (run one at a time): remove the FastDDS files in /dev/shm that the
    test's processes left and no live process uses."""
    if request.node.get_closest_marker("graph") is None:
        yield
        return
    from flv_ros.ros.bringup import clean_shm, shm_files

    before = shm_files()
    yield
    clean_shm(before)
