"""Reading and validating the YAML input files (vehicle, scenario).

Every failure raises :class:`~flv_ros.core.errors.InputError` naming the file and the
dotted key path (``rigid.Iy[3]``), so the command line can print one line and exit 2.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import yaml

from flv_ros.core.errors import InputError

T = TypeVar("T")
_FLOAT_RE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def packaged_data(name: str) -> Path:
    """Path of the file ``name`` shipped in the package's ``data/`` folder."""
    return Path(str(resources.files("flv_ros") / "data" / name))


def load_yaml_mapping(path: str | Path) -> tuple[dict[str, Any], str]:
    """Load a YAML file whose top level is a mapping; return it with its display name."""
    source = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("file not found", source=source) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read file ({exc.__class__.__name__})", source=source) from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise InputError(f"not valid YAML{where}", source=source) from None
    if not isinstance(data, Mapping):
        raise InputError("top level must be a mapping of keys", source=source)
    return dict(data), source


def load_checked(path: str | Path, parse: Callable[[dict[str, Any], str], T], what: str) -> T:
    """``parse(data, source)`` of the YAML mapping at ``path``; every failure an InputError.

    A ``TypeError`` or ``ValueError`` that the parser's own checks did not catch is reported
    as ``invalid <what> data (...)`` naming the file, never as a traceback.
    """
    data, source = load_yaml_mapping(path)
    try:
        return parse(data, source)
    except InputError:
        raise
    except (TypeError, ValueError) as exc:  # defensive: report, never crash
        raise InputError(f"invalid {what} data ({exc})", source=source) from None


class Reader:
    """Typed access to one mapping of a YAML file, with key paths in every error."""

    def __init__(self, data: Mapping[str, Any], *, source: str, path: str = ""):
        if not isinstance(data, Mapping):
            raise InputError("must be a mapping", source=source, key=path or None)
        self.data = data
        self.source = source
        self.path = path

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str | None, message: str) -> InputError:
        return InputError(message, source=self.source, key=self.key(name) if name else self.path)

    def has(self, name: str) -> bool:
        return name in self.data and self.data[name] is not None

    def raw(self, name: str, default: Any = ...) -> Any:
        if name not in self.data or self.data[name] is None:
            if default is ...:
                raise self.error(name, "missing key")
            return default
        return self.data[name]

    def child(self, name: str, default: Any = ...) -> Reader:
        value = self.raw(name, {} if default is ... else default)
        if default is ... and name not in self.data:
            raise self.error(name, "missing key")
        return Reader(value, source=self.source, path=self.key(name))

    def children(self, name: str) -> list[Reader]:
        value = self.raw(name)
        if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
            raise self.error(name, "must be a list")
        return [
            Reader(item, source=self.source, path=f"{self.key(name)}[{i}]")
            for i, item in enumerate(value)
        ]

    def number(
        self,
        name: str,
        default: Any = ...,
        *,
        minimum: float | None = None,
        maximum: float | None = None,
        positive: bool = False,
    ) -> float:
        value = self.raw(name, default)
        return check_number(
            value, where=(self.source, self.key(name)), minimum=minimum, maximum=maximum,
            positive=positive,
        )

    def integer(self, name: str, default: Any = ..., *, minimum: int | None = None) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"must be an integer, got {type(value).__name__}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return int(value)

    def string(self, name: str, default: Any = ..., *, choices: Sequence[str] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"must be a string, got {type(value).__name__}")
        if choices is not None and value not in choices:
            raise self.error(name, f"must be one of {', '.join(choices)}, got {value!r}")
        return value

    def number_list(self, name: str, default: Any = ..., **limits: Any) -> list[float]:
        value = self.raw(name, default)
        if not isinstance(value, Sequence) or isinstance(value, (str, bytes)):
            raise self.error(name, "must be a list of numbers")
        return [
            check_number(v, where=(self.source, f"{self.key(name)}[{i}]"), **limits)
            for i, v in enumerate(value)
        ]


def check_number(
    value: Any,
    *,
    where: tuple[str, str],
    minimum: float | None = None,
    maximum: float | None = None,
    positive: bool = False,
) -> float:
    """Validate one real number; ``where`` is (source, key path) for the error."""
    source, key = where
    if isinstance(value, str) and _FLOAT_RE.match(value.strip()):
        value = float(value)  # PyYAML (YAML 1.1) reads 4.0e6 as a string
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"must be a number, got {type(value).__name__}", source=source, key=key)
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"must be finite, got {x}", source=source, key=key)
    if positive and x <= 0.0:
        raise InputError(f"must be > 0, got {x:g}", source=source, key=key)
    if minimum is not None and x < minimum:
        raise InputError(f"must be >= {minimum:g}, got {x:g}", source=source, key=key)
    if maximum is not None and x > maximum:
        raise InputError(f"must be <= {maximum:g}, got {x:g}", source=source, key=key)
    return x
