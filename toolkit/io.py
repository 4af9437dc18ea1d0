"""File I/O shared by the runner and the evaluation: atomic writes and box-file parsing.

Box files hold one ``x,y,w,h`` row per frame. They are read leniently — comma, tab or whitespace
separated, blank lines ignored, ``nan`` allowed — and strictly: any other token, or a row with
other than four values, is a ToolkitError naming the file and line. Every write goes to a
temporary file in the target folder and is renamed over the target, so a crash never leaves a
half-written file behind.
"""

from __future__ import annotations

import io
import os
import tempfile
import warnings
from pathlib import Path
from typing import Iterable

import numpy as np

from toolkit.errors import ToolkitError

_SEPARATORS = str.maketrans({",": " ", "\t": " ", ";": " "})
# mkstemp creates files readable by their owner only; written files get the mode open() would give
# (0o666 less the umask), read once here because reading it means setting it
_UMASK = os.umask(0o022)
os.umask(_UMASK)


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def format_boxes(boxes: Iterable[Iterable[float]]) -> str:
    """pysot's result format: ``str()`` of each value, comma separated, one row per line."""
    return "".join(",".join(repr(float(v)) for v in row) + "\n" for row in boxes)


def read_boxes(path: str | os.PathLike, columns: int = 4) -> np.ndarray:
    """Read an N×``columns`` float64 array from a box file (see the module docstring for the rules)."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ToolkitError("file not found", path) from None
    except OSError as exc:
        raise ToolkitError(f"cannot read: {exc.strerror or exc}", path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ToolkitError("not a text file (not UTF-8)", path) from None
    normalised = text.translate(_SEPARATORS)
    if not normalised.strip():
        return np.zeros((0, columns), dtype=np.float64)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # numpy's C reader: fast, and it skips blank lines; on any failure the slow path below
            # finds the exact line for the message.
            values = np.loadtxt(io.StringIO(normalised), dtype=np.float64, ndmin=2, comments=None)
        if values.shape[1] == columns:
            return values
    except ValueError:
        pass
    _raise_first_bad_line(path, text, columns)
    raise AssertionError("unreachable")  # pragma: no cover


def _raise_first_bad_line(path: Path, text: str, columns: int) -> None:
    for lineno, line in enumerate(text.splitlines(), start=1):
        tokens = line.translate(_SEPARATORS).split()
        if not tokens:
            continue
        if len(tokens) != columns:
            raise ToolkitError(f"expected {columns} values, found {len(tokens)}: {line.strip()!r}", path, lineno)
        for token in tokens:
            try:
                float(token)
            except ValueError:
                raise ToolkitError(f"not a number: {token!r}", path, lineno) from None
    raise ToolkitError("could not be parsed as a box file", path)
