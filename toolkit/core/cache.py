"""Where generated data lives: ``$TOOLKIT_CACHE``, else ``$XDG_CACHE_HOME/toolkit``, else ``~/.cache/toolkit``."""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path
from typing import Callable

from toolkit.core.locks import ExclusiveLock


def cache_path(*parts: str) -> Path:
    """Where ``parts`` lie in the cache, without creating anything (for lookups)."""
    base = os.environ.get("TOOLKIT_CACHE")
    if not base:
        base = os.path.join(os.environ.get("XDG_CACHE_HOME") or os.path.expanduser("~/.cache"), "toolkit")
    return Path(base, *parts)


def cache_dir(*parts: str) -> Path:
    """The cache folder ``parts``, created if needed."""
    path = cache_path(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def build_once(target: Path, build: Callable[[Path], None]) -> Path:
    """Create folder ``target`` by calling ``build(tmp)`` on a scratch folder renamed into place.

    A crash mid-build leaves no half-built ``target``. Processes that want the same ``target`` at
    once take turns on a lock file beside it (``.<name>.lock``, where ``fcntl`` exists): the first
    builds, the others wait and find it built, instead of rendering the same frames twice.
    """
    if target.is_dir():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with ExclusiveLock(target.parent / f".{target.name}.lock"):  # waits for the builder
        if target.is_dir():  # built by the process we waited for
            return target
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", dir=target.parent))
        try:
            build(tmp)
            try:
                os.rename(tmp, target)
            except OSError:
                if not target.is_dir():
                    raise
        finally:
            if tmp.exists():
                shutil.rmtree(tmp, ignore_errors=True)
    return target
