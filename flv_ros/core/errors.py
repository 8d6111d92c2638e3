"""Exceptions of flv_ros.

Every error caused by the user's input (a file, a key, a parameter) is an
:class:`InputError`, a :class:`ValueError`, whose message is one line naming where the
problem is.  The command line turns it into exit status 2.
"""

from __future__ import annotations


class FlvError(Exception):
    """Base class of flv_ros errors."""


class InputError(FlvError, ValueError):
    """Bad user input: a file, a key path inside it, or a parameter.

    Parameters
    ----------
    message:
        What is wrong, without the location.
    source:
        The file or parameter source (a path, ``"--bands"``, ``"parameter"``...).
    key:
        Dotted key path inside the source (``"modes.pitch[0].zeta"``), if any.
    """

    def __init__(self, message: str, *, source: str | None = None, key: str | None = None):
        self.message = message
        self.source = source
        self.key = key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ": ".join(p for p in (self.source, self.key) if p)
        return f"{where}: {self.message}" if where else self.message


class UnstableRunError(FlvError, RuntimeError):
    """A simulation diverged (non-finite or absurd state)."""
