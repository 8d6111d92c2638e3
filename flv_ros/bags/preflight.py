"""Checks on a bag's output path, done before a run starts (nothing is created)."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

from flv_ros.core.errors import InputError

DEFAULT_MIN_FREE_MB = 50.0


def check_output_path(
    path: str | Path, *, min_free_mb: float = DEFAULT_MIN_FREE_MB, source: str = "bag_path"
) -> Path:
    """Refuse a bag path that exists, is not writable, or lies on a (nearly) full disk.

    Parameters
    ----------
    path:
        The bag folder to be created.
    min_free_mb:
        Free space the file system must have, in MB (10^6 bytes).
    source:
        Where the path came from, for the message (a parameter or option name).

    Returns
    -------
    Path
        The absolute path.

    Raises
    ------
    InputError
        One line naming the path and the problem.
    """
    if not str(path).strip():
        raise InputError("no bag path given", source=source)
    p = Path(path).expanduser().absolute()
    if p.exists() or p.is_symlink():
        raise InputError("already exists; a bag is never overwritten, choose a new path",
                         source=source, key=str(p))
    parent = p.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"{parent} is not a folder", source=source, key=str(p))
    try:  # a real probe: permission bits do not tell root (or read-only mounts) apart
        probe = tempfile.mkdtemp(prefix=".flv_ros_probe_", dir=parent)
        os.rmdir(probe)
    except OSError as exc:
        raise InputError(f"cannot write in {parent}: {exc.strerror or exc}",
                         source=source, key=str(p)) from None
    free_mb = shutil.disk_usage(parent).free / 1e6
    if free_mb < min_free_mb:
        raise InputError(
            f"only {free_mb:.1f} MB free on the file system of {parent}; the recorder needs "
            f"at least {min_free_mb:g} MB (parameter min_free_mb)", source=source, key=str(p))
    return p
