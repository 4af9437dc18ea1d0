"""Checking the values given to a plug-in's constructor against its signature, before it is built.

Parameters arrive from ``--tracker-param`` / ``--enhancer-param`` (JSON, else a string), from tags,
from a run.json that ``toolkit report`` reads back, or from Python. :func:`check_parameters` holds
each one to what the constructor declares, so that a wrong value is one line naming the parameter
before any folder, run.json or lock exists, instead of a traceback mid-run or a silently black image:

- its annotation (``float``, ``int``, ``bool``, ``str``, ``Optional[...]``, unions, ``dict``), else
  the type of its default: ``alpha=abc``, ``strategy=true``, ``flush_denormals="no"`` are refused;
  an ``int`` is a number but a ``bool`` is no number;
- every number finite, nested ones too: NaN, ±Infinity, and ``1e400`` (which JSON reads as inf);
- the bounds a plug-in states with ``Annotated[int, Range(1, 16384)]`` or ``Annotated[str, OneOf(...)]``;
- ``device``: ``cpu``, or ``cuda`` / ``cuda:N`` where torch sees that GPU;
- files (:data:`toolkit.core.registry.FILE_PARAMETERS`): a regular file or a folder, never a FIFO or
  a device, whose reading would block or never end.
"""

from __future__ import annotations

import inspect
import math
import numbers
import os
import stat
import types
import typing
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Optional

from toolkit.core.errors import ToolkitError


@dataclass(frozen=True)
class Range:
    """``Annotated[float, Range(0, None, low_open=True)]``: the bounds of a number parameter (None: no bound)."""

    low: Optional[float] = None
    high: Optional[float] = None
    low_open: bool = False

    def problem(self, value: float) -> Optional[str]:
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return f"must be {'>' if self.low_open else '>='} {self.low:g}"
        if self.high is not None and value > self.high:
            return f"must be <= {self.high:g}"
        return None


@dataclass(frozen=True)
class OneOf:
    """``Annotated[str, OneOf("a", "b")]``: the values a parameter may take."""

    choices: tuple

    def __init__(self, *choices: Any):
        object.__setattr__(self, "choices", tuple(choices))

    def problem(self, value: Any) -> Optional[str]:
        return None if value in self.choices else f"must be one of {', '.join(map(str, self.choices))}"


_UNREAD = object()


def signature_of(factory: Callable[..., Any]) -> Optional[inspect.Signature]:
    """``factory``'s signature, None for a builtin without one (only the values themselves are checked)."""
    try:
        return inspect.signature(factory)
    except (TypeError, ValueError):
        return None


def check_parameters(what: str, factory: Callable[..., Any], arguments: Mapping[str, Any],
                     file_parameters: tuple[str, ...] = (), signature: Any = _UNREAD) -> None:
    """Refuse, in one line naming ``what`` (``enhancer lime``) and the parameter, any value of
    ``arguments`` that ``factory``'s signature does not admit (see the module docstring).
    ``signature``: the one the caller has already read (:func:`signature_of`)."""
    if signature is _UNREAD:
        signature = signature_of(factory)
    hints = _hints(factory)
    for key, value in arguments.items():
        declared = signature.parameters.get(key) if signature is not None else None
        problem = _nonfinite(value)
        if problem is None and key in file_parameters and value is not None:
            problem = _file_problem(value)
        if problem is None and key == "device" and value is not None:
            problem = device_problem(value)
        if problem is None and declared is not None and key not in file_parameters:  # a path: str or Path
            expected = hints.get(key, inspect.Parameter.empty)
            if expected is inspect.Parameter.empty:
                expected = _type_of_default(declared.default)
            problem = _type_problem(value, expected)
        if problem:
            raise ToolkitError(f"{what}: parameter {key}={_shown(value)} {problem}")


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:36] + "...'"


def _hints(factory: Callable[..., Any]) -> dict[str, Any]:
    """The evaluated annotations of the constructor (``__init__`` or ``__new__``) or function."""
    candidates = [factory]
    if inspect.isclass(factory):
        candidates = [getattr(factory, "__new__", None), getattr(factory, "__init__", None)]
    hints: dict[str, Any] = {}
    for candidate in candidates:
        try:
            hints.update(typing.get_type_hints(candidate, include_extras=True))
        except Exception:  # an annotation that does not evaluate here: its default's type decides
            continue
    hints.pop("return", None)
    return hints


def _type_of_default(default: Any) -> Any:
    if default is inspect.Parameter.empty or default is None:
        return inspect.Parameter.empty
    return type(default) if type(default) in (bool, int, float, str) else inspect.Parameter.empty


def _nonfinite(value: Any, depth: int = 0) -> Optional[str]:
    if isinstance(value, numbers.Real) and not isinstance(value, numbers.Integral) and not math.isfinite(value):
        return "is not a finite number (NaN, Infinity and 1e400 are refused)"
    if depth < 16 and isinstance(value, dict):
        value = list(value.values())
    if depth < 16 and isinstance(value, (list, tuple)):
        return next((p for p in (_nonfinite(v, depth + 1) for v in value) if p), None)
    return None


_NAMES = {bool: "true or false", int: "an integer", float: "a number", str: "a string", dict: "an object",
          list: "a list"}


def _type_problem(value: Any, expected: Any) -> Optional[str]:
    """Why ``value`` does not fit annotation ``expected`` (None: it fits, or nothing is known)."""
    if expected is inspect.Parameter.empty or expected is Any:
        return None
    origin = typing.get_origin(expected)
    if origin is typing.Annotated:
        base, *metadata = typing.get_args(expected)
        problem = _type_problem(value, base)
        if problem is None and value is not None:
            problem = next((p for p in (m.problem(value) for m in metadata if hasattr(m, "problem")) if p), None)
        return problem
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(expected)
        if any(_type_problem(value, option) is None for option in options):
            return None
        names = [_NAMES.get(o, "null" if o is type(None) else getattr(o, "__name__", str(o))) for o in options
                 if typing.get_origin(o) is None]
        return f"must be {' or '.join(names)}" if names else "has the wrong type"
    if expected is type(None):
        return None if value is None else "must be null"
    expected = origin or expected
    if expected is float:  # numpy's scalars too: a script may pass them
        ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    elif expected is int:
        ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    elif expected in (bool, str, dict, list):
        ok = isinstance(value, expected)
    elif expected is os.PathLike or (inspect.isclass(expected) and issubclass(expected, os.PathLike)):
        ok = isinstance(value, (str, os.PathLike))
    else:
        return None  # a class the command line cannot give: let the constructor judge
    return None if ok else f"must be {_NAMES.get(expected, expected.__name__)}, not {_kind(value)}"


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "true/false", int: "an integer", float: "a number", str: "a string", dict: "an object",
            list: "a list"}.get(type(value), type(value).__name__)


def _file_problem(value: Any) -> Optional[str]:
    """Why a file parameter's value cannot be read as one (a missing file is left to the plug-in,
    which names what it expected)."""
    if not isinstance(value, (str, os.PathLike)):
        return f"must be a path, not {_kind(value)}"
    try:
        mode = os.stat(value).st_mode
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"cannot be read: {exc.strerror or exc}"
    if not (stat.S_ISREG(mode) or stat.S_ISDIR(mode)):
        return "is not a regular file or folder (a pipe or a device would block the read)"
    return None


def device_problem(device: Any) -> Optional[str]:
    """Why ``device`` is no device a plug-in can run on here: ``cpu``, or ``cuda`` / ``cuda:N`` with
    that GPU present (``meta`` and the like hold no data: outputs would be garbage)."""
    if not isinstance(device, str):
        return f"must be a string (cpu, cuda, cuda:N), not {_kind(device)}"
    if device == "cpu":
        return None
    kind, _, index = device.partition(":")
    if kind != "cuda" or (index and not index.isdigit()):
        return "is not a device this toolkit runs on (cpu, cuda, cuda:N)"
    import torch

    count = torch.cuda.device_count() if torch.cuda.is_available() else 0
    if count == 0:
        return "names a GPU, but torch sees none here"
    if index and int(index) >= count:
        return f"names GPU {index}, but torch sees {count}"
    return None
