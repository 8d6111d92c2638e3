"""Shared fixtures of the test suite.

``ros_domain``: a fresh ROS_DOMAIN_ID (localhost-only discovery) for one graph test, in
the environment of the test process and every node it starts; after the test the
FastDDS shared-memory files created meanwhile and no longer used are removed.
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
