"""The memory bound an enhancer call must fit in: ``TOOLKIT_MEMORY_LIMIT`` (GiB), by default 80 % of
this machine's physical memory.

An enhancer states its measured peak bytes per pixel (``Enhancer.peak_bytes_per_pixel``) and refuses
an image whose need exceeds the bound in one line, before allocating anything: on a machine without
swap the alternative is the kernel's OOM killer ending the process, half-way through a folder.
"""

from __future__ import annotations

import functools
import os

from toolkit.core.errors import ToolkitError

MEMORY_VARIABLE = "TOOLKIT_MEMORY_LIMIT"
DEFAULT_SHARE = 0.8  # of physical memory: the rest for the OS, the page cache and the frames being read


@functools.cache
def physical_memory() -> int:
    """Bytes of physical memory (0 where the platform does not say)."""
    try:
        return os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, OSError, ValueError):
        return 0


def memory_bound() -> int:
    """Bytes one enhancer call may need at its peak: ``$TOOLKIT_MEMORY_LIMIT`` GiB, else 80 % of the
    physical memory (0: no bound known)."""
    value = os.environ.get(MEMORY_VARIABLE)
    if value is None:
        return int(DEFAULT_SHARE * physical_memory())
    try:
        gib = float(value)
    except ValueError:
        gib = float("nan")
    if not gib > 0 or gib == float("inf"):
        raise ToolkitError(f"{MEMORY_VARIABLE} must be a positive number of GiB, got {value!r}")
    return int(gib * 2 ** 30)


def describe_bytes(count: float) -> str:
    """``"40 MiB"``, ``"1.3 GiB"``: a size as the messages write it."""
    return f"{count / 2 ** 20:.0f} MiB" if count < 2 ** 30 else f"{count / 2 ** 30:.1f} GiB"


def describe_bound() -> str:
    """The default bound on this machine, for ``--help``."""
    return f"{DEFAULT_SHARE:.0%} of this machine's memory: {describe_bytes(DEFAULT_SHARE * physical_memory())}"
