"""Two network namespaces joined by a veth pair: two "hosts" on one kernel (needs root
and iproute2; installs iproute2 with apt-get when root and missing)."""

from __future__ import annotations

import os
import shutil
import subprocess
from collections.abc import Iterator


def ip_unavailable() -> str:
    """Why namespaces cannot be made here ("" when they can)."""
    if os.geteuid() != 0:
        return "not root: creating network namespaces and a veth pair needs root"
    if shutil.which("ip") is None:
        r = subprocess.run("apt-get install -y -q iproute2", shell=True,
                           capture_output=True, text=True, timeout=300)
        if shutil.which("ip") is None:
            return f"iproute2 (ip) missing and could not be installed: {r.stderr[-200:]}"
    return ""


def sh(*cmd: str) -> None:
    subprocess.run(list(cmd), check=True, capture_output=True, text=True, timeout=30)


def make_namespace_pair(prefix: str = "flv", subnet: str = "10.77.0") -> tuple[str, str]:
    """Namespaces (a, b) with ``subnet``.1 in a and ``subnet``.2 in b, multicast routed on
    the veth; raises OSError / CalledProcessError (after cleaning up) when they cannot be
    made.  :func:`remove_namespaces` deletes them."""
    tag = f"{os.getpid() % 10000}"
    a, b = f"{prefix}_a{tag}", f"{prefix}_b{tag}"
    va, vb = f"{prefix[:2]}va{tag}", f"{prefix[:2]}vb{tag}"
    try:
        sh("ip", "netns", "add", a)
        sh("ip", "netns", "add", b)
        sh("ip", "link", "add", va, "type", "veth", "peer", "name", vb)
        sh("ip", "link", "set", va, "netns", a)
        sh("ip", "link", "set", vb, "netns", b)
        for ns, dev, addr in ((a, va, f"{subnet}.1/24"), (b, vb, f"{subnet}.2/24")):
            sh("ip", "-n", ns, "addr", "add", addr, "dev", dev)
            sh("ip", "-n", ns, "link", "set", dev, "up", "multicast", "on")
            sh("ip", "-n", ns, "link", "set", "lo", "up")
            sh("ip", "-n", ns, "route", "add", "224.0.0.0/4", "dev", dev)
    except (subprocess.CalledProcessError, OSError):
        remove_namespaces(a, b)
        raise
    return a, b


def remove_namespaces(*names: str) -> None:
    """Delete the namespaces (their veth pair goes with them)."""
    for ns in names:
        subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def namespace_pair_or_skip(prefix: str, subnet: str) -> Iterator[tuple[str, str]]:
    """Fixture body: a namespace pair (removed afterwards), or a skip naming why not."""
    import pytest

    why = ip_unavailable()
    if why:
        pytest.skip(why)
    try:
        a, b = make_namespace_pair(prefix, subnet)
    except (subprocess.CalledProcessError, OSError) as exc:
        pytest.skip(f"cannot create network namespaces here: {exc}")
    yield a, b
    remove_namespaces(a, b)
