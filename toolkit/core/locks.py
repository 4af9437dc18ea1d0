"""The one lock of the toolkit: an exclusive ``flock`` on a lock file, which keeps a second process
out of a folder while one writes it (a run folder's ``.lock``, a report site's ``.<site>.lock``, a
cache entry being built).

The kernel drops the lock when its holder dies, even by SIGKILL, so no stale lock is ever left
behind; the lock file itself stays (removing it would let a waiter and a newcomer lock two different
files). Where ``fcntl`` is missing (Windows) nothing is held, as before locks existed.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Optional

from toolkit.core.errors import ToolkitError

try:
    import fcntl
except ImportError:  # Windows
    fcntl = None


class ExclusiveLock:
    """An exclusive ``flock`` on ``path`` (created if needed), held until :meth:`release`.

    ``busy``: the one-line refusal (a ToolkitError naming ``where``) when another process holds it;
    None waits for that process instead. Usable as a context manager."""

    def __init__(self, path: Path, busy: Optional[str] = None, where: Optional[Path] = None):
        self.path, self.fd = Path(path), None
        if fcntl is None:
            return
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_NOFOLLOW", 0),
                     0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX if busy is None else fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BaseException as exc:  # held by another process, or Ctrl-C while waiting
            os.close(fd)
            if busy is not None and isinstance(exc, OSError):
                raise ToolkitError(busy, where if where is not None else self.path) from None
            raise
        self.fd = fd

    def release(self) -> None:
        if self.fd is not None:
            os.close(self.fd)  # closing the descriptor releases the flock
            self.fd = None

    def __enter__(self) -> "ExclusiveLock":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
