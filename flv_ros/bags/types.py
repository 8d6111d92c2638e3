"""Message types of the bags: definitions (for the mcap schema) and RIHS01 hashes.

The typestore is rosbags' Kilted store; the standard messages used by the graph have
the same definitions and hashes in Jazzy and Kilted (the tests check the hashes against
the ones rclpy reports for live publishers).
"""

from __future__ import annotations

import importlib
from functools import lru_cache
from typing import Any

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from flv_ros.core.errors import InputError

STORE = Stores.ROS2_KILTED


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The shared rosbags typestore (ROS 2 Kilted message definitions)."""
    return get_typestore(STORE)


def normalize_type(msgtype: str) -> str:
    """``pkg/msg/Name`` from ``pkg/msg/Name`` or ``pkg/Name``.

    Raises
    ------
    InputError
        If the name has neither form.
    """
    parts = msgtype.strip().split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise InputError(f"not a message type name: {msgtype!r}", source="message type")
    return "/".join(parts)


def definition(msgtype: str) -> tuple[str, str]:
    """``(msgdef, rihs01)`` of a message type, as rosbag2 stores them.

    Raises
    ------
    InputError
        If the type is not a known standard message.
    """
    store = typestore()
    msgtype = normalize_type(msgtype)
    if msgtype not in store.fielddefs:
        raise InputError(f"unknown message type {msgtype!r}", source="message type")
    msgdef, _ = store.generate_msgdef(msgtype, ros_version=2)
    return msgdef, store.hash_rihs01(msgtype)


def message_class(msgtype: str) -> Any:
    """The rclpy (rosidl Python) class of ``pkg/msg/Name``.

    Raises
    ------
    InputError
        If the package or message is not importable.
    """
    pkg, sub, name = normalize_type(msgtype).split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.{sub}"), name)
    except (ImportError, AttributeError) as exc:
        raise InputError(f"cannot import message type {msgtype!r}: {exc}",
                         source="message type") from None


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """A rosbags message object from CDR bytes."""
    return typestore().deserialize_cdr(bytes(data), normalize_type(msgtype))
