"""File I/O shared by the runner, the evaluation and the plug-ins: atomic writes, the strict JSON reader
(:func:`read_json`), box-file parsing and the file-name rules (:func:`safe_component` refuses a name
that cannot be one path component; :func:`file_name` makes a file name from any name).

Box files hold one ``x,y,w,h`` row per frame. They are read leniently — comma, tab or whitespace
separated, blank lines ignored, LF, CRLF or CR line ends, ``nan`` allowed — and strictly: any other
token (``inf``, an empty field, digits of other scripts), or a row with other than four values, is a
ToolkitError naming the file and line, which never quotes the file's content. Every write goes to a
temporary file in the target folder and is renamed over the target, so a crash never leaves a
half-written file behind.

The usual box file is read in one pass over its bytes by :mod:`toolkit.core.box_scan`, which leaves
every file it is not sure of to the rules here.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
import tempfile
import unicodedata
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, Optional

import numpy as np

from toolkit.core.errors import ToolkitError

_SEPARATORS = str.maketrans({",": " ", "\t": " ", ";": " "})
# an empty comma- or semicolon-separated field: "562,,126,20,23" must not read as four values
_EMPTY_FIELD = re.compile(r"(?m)^[ \t]*[,;]|[,;][ \t]*[,;]")
# what numpy's reader takes, in ASCII only (Python's float() also takes other scripts' digits)
_NUMBER = re.compile(r"[+-]?(?:(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|nan|inf|infinity)", re.ASCII | re.IGNORECASE)
# mkstemp creates files readable by their owner only; written files get the mode open() would give
# (0o666 less the umask), read once here because reading it means setting it
_UMASK = os.umask(0o022)
os.umask(_UMASK)


@contextmanager
def atomic_writer(path: str | os.PathLike) -> Iterator[BinaryIO]:
    """A binary handle on a temporary file beside ``path``, renamed over ``path`` when the block ends
    without an exception and removed when it raises: readers see the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)
        with os.fdopen(fd, "wb") as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` so that readers see either the old file or the whole new one."""
    with atomic_writer(path) as fh:
        fh.write(data)


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


def strict_json(obj: Any, **kwargs: Any) -> str:
    """``json.dumps`` that always writes valid JSON: NaN and ±inf become ``null`` (Python's default
    writes bare ``NaN`` tokens, which other JSON readers reject)."""
    if set(kwargs) == {"indent"} and type(kwargs["indent"]) is int and kwargs["indent"] >= 0:
        try:
            return "".join(_indented(obj, "\n", " " * kwargs["indent"]))
        except (_NotPlain, RecursionError):  # json.dumps says what is wrong, or writes the unusual value
            pass
    return json.dumps(_finite(obj), allow_nan=False, **kwargs)


class _NotPlain(Exception):
    """A value :func:`_indented` leaves to ``json.dumps`` (a subclass, a non-string key ...)."""


_NUMBER_TYPES = ({float}, {int}, {float, int})


def _number(x: float | int) -> str:
    if type(x) is int:
        return int.__repr__(x)
    return float.__repr__(x) if math.isfinite(x) else "null"


def _indented(obj: Any, newline: str, step: str):
    """The text ``json.dumps(_finite(obj), allow_nan=False, indent=len(step))`` writes, in pieces, for
    plain dicts (string keys), lists, tuples, strings, numbers, booleans and None. ``indent`` makes
    ``json.dumps`` use its pure-Python encoder, a generator step per number: twice the time of this,
    which writes each list of numbers (the report's curves) with one ``join``."""
    kind = type(obj)
    if kind is str:
        yield json.encoder.encode_basestring_ascii(obj)
    elif obj is None:
        yield "null"
    elif obj is True:
        yield "true"
    elif obj is False:
        yield "false"
    elif kind is float or kind is int:
        yield _number(obj)
    elif kind is list or kind is tuple:
        if not obj:
            yield "[]"
            return
        inner = newline + step
        yield "[" + inner
        types = set(map(type, obj))
        if types == {float} and all(map(math.isfinite, obj)):  # the curves: C loops only
            yield ("," + inner).join(map(float.__repr__, obj))
        elif types in _NUMBER_TYPES:
            yield ("," + inner).join(map(_number, obj))
        else:
            for i, item in enumerate(obj):
                if i:
                    yield "," + inner
                yield from _indented(item, inner, step)
        yield newline + "]"
    elif kind is dict:
        if not obj:
            yield "{}"
            return
        inner = newline + step
        yield "{" + inner
        for i, (key, value) in enumerate(obj.items()):
            if type(key) is not str:
                raise _NotPlain
            yield ("," + inner if i else "") + json.encoder.encode_basestring_ascii(key) + ": "
            yield from _indented(value, inner, step)
        yield newline + "}"
    else:
        raise _NotPlain


def _finite(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def atomic_write_json(path: str | os.PathLike, obj: Any, **kwargs: Any) -> None:
    """Write ``obj`` as strict JSON (see :func:`strict_json`) atomically, with a final newline."""
    atomic_write_text(path, strict_json(obj, **kwargs) + "\n")


#: nesting deeper than any file the toolkit writes (report.json: 6) is refused before it is walked
MAX_DEPTH = 32


def read_json(path: str | Path, what: str) -> Any:
    """The JSON value in ``path`` (``what`` names the file in the errors): a one-line error for a missing or
    unreadable file, bytes that are not UTF-8, invalid JSON (with its line), ``NaN``/``Infinity`` tokens, or
    nesting beyond :data:`MAX_DEPTH`. The one reader of every JSON file the toolkit reads back."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ToolkitError(f"{what} not found", path) from None
    except IsADirectoryError:
        raise ToolkitError(f"{what} expected, found a folder", path) from None
    except OSError as exc:
        raise ToolkitError(f"cannot read {what}: {exc.strerror or exc}", path) from None
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise ToolkitError(f"not UTF-8 text (byte {exc.start + 1})", path, line) from None
    depth = _nesting(text)
    if depth > MAX_DEPTH:  # json's recursive parser would raise RecursionError far deeper than this
        raise ToolkitError(f"nested {depth} levels deep (a file the toolkit reads has at most {MAX_DEPTH})", path)

    def refuse(token: str):
        raise ValueError(f"{token} is not JSON (a missing value is null)")

    try:
        return json.loads(text, parse_constant=refuse)
    except json.JSONDecodeError as exc:
        raise ToolkitError(f"invalid JSON: {exc.msg}", path, exc.lineno) from None
    except (ValueError, RecursionError) as exc:
        raise ToolkitError(f"invalid JSON: {exc}", path) from None


def _nesting(text: str) -> int:
    """The deepest bracket nesting of ``text`` outside strings (an upper bound where the JSON is invalid),
    counted on the bytes with numpy: a Python loop over a large report would take longer than parsing it."""
    text_bytes = np.frombuffer(_STRING.sub("", text).encode("utf-8", "surrogatepass"), np.uint8)
    brackets = text_bytes[np.isin(text_bytes, _OPEN + _CLOSE)]  # only the brackets: a few % of a report
    steps = np.where(np.isin(brackets, _OPEN), 1, -1).astype(np.int32)
    return int(np.cumsum(steps).max(initial=0))


_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_OPEN, _CLOSE = (ord("["), ord("{")), (ord("]"), ord("}"))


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
    from toolkit.core.box_scan import scan_boxes  # numba: loaded to read boxes, not with every atomic write

    values = scan_boxes(raw, columns)  # the usual file in one pass; None leaves it to the rules below
    if values is not None:
        return values
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise ToolkitError("not a text file (not UTF-8)", path) from None
    if "\r" in text:  # CR-only files (old Mac tools) count lines too
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    normalised = text.translate(_SEPARATORS)
    if not normalised.strip():
        return np.zeros((0, columns), dtype=np.float64)
    if _has_empty_field(text) or not normalised.isascii():
        _raise_first_bad_line(path, text, columns)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            # numpy's C reader: fast, and it skips blank lines; on any failure the slow path below
            # finds the exact line for the message.
            values = np.loadtxt(io.StringIO(normalised), dtype=np.float64, ndmin=2, comments=None)
        if values.shape[1] == columns and not np.isinf(values).any():
            return values
    except ValueError:
        pass
    _raise_first_bad_line(path, text, columns)
    raise AssertionError("unreachable")  # pragma: no cover


def _has_empty_field(text: str) -> bool:
    """Whether a line starts with a separator or holds two in a row, blanks aside: what ``_EMPTY_FIELD``
    finds, on the bytes with numpy (the regular expression alone took longer than parsing the file)."""
    chars = np.frombuffer(text.encode(), np.uint8)
    visible = chars[(chars != ord(" ")) & (chars != ord("\t"))]
    separator = (visible == ord(",")) | (visible == ord(";"))
    line_start = np.concatenate(([True], visible[:-1] == ord("\n")))
    return bool((separator & line_start).any() or (separator[1:] & separator[:-1]).any())


def _raise_first_bad_line(path: Path, text: str, columns: int) -> None:
    # the messages describe the problem without quoting the file: it may not be text meant to be shown
    for lineno, line in enumerate(text.splitlines(), start=1):
        if _EMPTY_FIELD.search(line):
            raise ToolkitError("empty field (two separators in a row, or one at the start of the line)", path, lineno)
        tokens = line.translate(_SEPARATORS).split()
        if not tokens:
            continue
        if len(tokens) != columns:
            raise ToolkitError(f"expected {columns} values, found {len(tokens)}", path, lineno)
        for position, token in enumerate(tokens, start=1):
            if not _NUMBER.fullmatch(token):
                raise ToolkitError(f"value {position} is not a number (ASCII digits, '.', 'e', or nan)", path, lineno)
            if math.isinf(float(token)):
                raise ToolkitError(f"value {position} is infinite (use nan for a frame without a box)", path, lineno)
    raise ToolkitError("could not be parsed as a box file", path)


#: the longest name a run writes as a file or folder: room for suffixes within NAME_MAX (255 bytes)
MAX_NAME_BYTES = 200


def safe_component(name: object, what: str, max_bytes: Optional[int] = MAX_NAME_BYTES) -> str:
    """``name`` if it can be one file or folder name inside a folder the user chose, else a one-line
    ToolkitError naming it. Names that reach paths come from files (sequence and attribute names,
    report.json and run.json), plug-ins and the command line; one that is absolute or holds a
    separator, ``..``, NUL or another control character would make a path land outside the output
    folder (or be no name at all). ``max_bytes=None`` is for a name that is shortened before it
    becomes a file name (:func:`file_name`)."""
    problem = None
    if not isinstance(name, str) or not name:
        problem = "it is empty" if name == "" else "it is not a string"
    elif name in (".", ".."):
        problem = f"{name!r} names a folder, not an entry in it"
    elif os.path.isabs(name):
        problem = "it is an absolute path"
    elif "/" in name or "\\" in name or os.sep in name or (os.altsep and os.altsep in name):
        problem = "it holds a path separator"
    elif any(unicodedata.category(c) == "Cc" for c in name):  # NUL, ESC, DEL, the C1 controls
        problem = "it holds a control character"
    elif max_bytes is not None and len(name.encode("utf-8", "surrogateescape")) > max_bytes:
        problem = f"it is longer than {max_bytes} bytes"
    if problem:
        shown = repr(name) if len(repr(name)) <= 80 else repr(name)[:76] + "...'"
        raise ToolkitError(f"{what} name {shown} cannot be a file or folder name: {problem}")
    return name


#: the characters of a name kept in the file name made from it (:func:`file_name`): with prefixes and
#: suffixes well within NAME_MAX (255)
FILE_NAME_CHARS = 80
_HASHED = re.compile(r".*-[0-9a-f]{6}")


def file_name(name: str) -> str:
    """``name`` (a sequence, attribute, enhancer or report label) as a file name that needs no URL
    escaping: the one rule by which a file or folder is named after a name, for the report site's
    pages and pictures and ``toolkit plot``'s figures alike (a figure has one name in both). Other
    characters become ``_``, a long name is cut to :data:`FILE_NAME_CHARS`, and then a short hash of
    the whole name keeps two names apart. A name that already ends like a hash (``a_b-7dbde9``) gets one too,
    so it cannot meet the file name of ``a b``."""
    safe = re.sub(r"[^A-Za-z0-9_.-]", "_", name).lstrip(".") or "_"
    if safe == name and len(name) <= FILE_NAME_CHARS and not _HASHED.fullmatch(name):
        return name
    return f"{safe[:FILE_NAME_CHARS]}-{hashlib.sha1(name.encode('utf-8', 'surrogatepass')).hexdigest()[:6]}"
