"""Threads on shared cores: an enhancer call uses no more threads than the machine has idle cores.

A parallel kernel splits its work evenly between its threads and waits for the last one. When
another process holds a core, one of the threads waits for the scheduler at every barrier while the
other spins, and two threads end up slower than one (measurements: ``docs/shared_cores.md``;
``toolkit bench enhancers`` prints them). So before each call :func:`threads_for_idle_cores` counts
the tasks running or waiting to run on the machine (``/proc/loadavg``'s fourth field, the
scheduler's own count at this instant, less this process's running threads; the least of the last
three calls', so that a kernel thread runnable for an instant is not taken for a busy process) and
lowers torch's and numba's thread counts for the call to the cores left idle, at least one,
restoring them after. Where that count is unavailable (not Linux) nothing changes. A container that
sees its host's count sees the host's idle cores too, so it keeps its threads, as without this.

The enhancers' outputs do not depend on their thread count (``tests/enhancers/test_threads.py``), so
this changes their time, never their pixels.
"""

from __future__ import annotations

import os
import sys
from collections import deque
from contextlib import contextmanager
from typing import Iterator, Optional

_LOADAVG = "/proc/loadavg"


def _own_running_threads() -> int:
    """Threads of this process in state R (running or runnable) now; at least the caller."""
    running = 0
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return 1
    for task in tasks:
        try:
            with open(f"/proc/self/task/{task}/stat", "rb") as f:
                stat = f.read()
        except OSError:  # the thread ended meanwhile
            continue
        state = stat[stat.rfind(b")") + 2:stat.rfind(b")") + 3]
        running += state == b"R"
    return max(1, running)


def _running_tasks() -> Optional[int]:
    """Tasks running or waiting for a core on the machine now, this process's included."""
    try:
        with open(_LOADAVG, "rb") as f:
            return int(f.read().split()[3].split(b"/")[0])
    except (OSError, ValueError, IndexError):
        return None


#: the last few counts of other processes' running tasks; a call sees the smallest, so a task that is
#: runnable for an instant (a kernel thread, a short command) does not cost the next call its threads
_recent_busy: deque = deque(maxlen=3)


def idle_cores(enough: int = 0) -> Optional[int]:
    """Cores of the machine that no other process has been using over the last few calls (None where
    unknown). With ``enough``, the count is not refined below it when it is certain: the machine-wide
    count, which counts the caller, bounds the others' from above without reading this process's
    threads (~0.1 ms)."""
    running = _running_tasks()
    if running is None:
        return None
    cores = os.cpu_count() or 1
    busy = running - 1
    if not (enough and cores - busy >= enough):
        busy = max(0, running - _own_running_threads())
    _recent_busy.append(busy)
    return max(0, cores - min(_recent_busy))


def _pools() -> list:
    """(get, set) of each loaded thread pool whose count this module adapts: torch's, numba's."""
    pools = []
    torch = sys.modules.get("torch")
    if torch is not None:
        pools.append((torch.get_num_threads, torch.set_num_threads))
    numba = sys.modules.get("numba")
    if numba is not None:
        pools.append((numba.get_num_threads, numba.set_num_threads))
    return pools


@contextmanager
def threads_for_idle_cores() -> Iterator[None]:
    """Within the block torch and numba use at most as many threads as there are idle cores (at
    least one); their counts are restored after. Free when they already use one thread."""
    pools = [(get(), set_) for get, set_ in _pools()]
    wanted = max((count for count, _ in pools), default=1)
    if wanted <= 1:
        yield
        return
    idle = idle_cores(enough=wanted)
    if idle is None or idle >= wanted:
        yield
        return
    threads = max(1, idle)
    try:
        for count, set_ in pools:
            set_(min(count, threads))
        yield
    finally:
        for count, set_ in pools:
            set_(count)


def onnxruntime_options(threads: int):
    """onnxruntime session options for ``threads`` intra-op threads that wait without spinning: its
    pool's size is fixed when the session is made, so :func:`threads_for_idle_cores` cannot lower it
    per call, and a spinning waiter would hold the core the late thread needs."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    options.inter_op_num_threads = 1
    if threads > 1:
        options.add_session_config_entry("session.intra_op.allow_spinning", "0")
    return options
