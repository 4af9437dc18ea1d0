"""Thread counts of a process that runs jobs: :func:`set_thread_count` gives every numeric library
(torch, MKL, OpenBLAS, numba, OpenCV) the same number of threads, in a local worker process (one) or
a Ray task (its CPUs). The variables of :data:`THREAD_VARIABLES` must be set before those libraries load.
"""

from __future__ import annotations

import os
import sys

#: read by torch, MKL, OpenBLAS and numba when they load; set before any of them is imported
THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMBA_NUM_THREADS")


def set_thread_count(threads: int) -> None:
    """Let every numeric library in this process use ``threads`` threads (call before torch loads)."""
    import cv2

    for variable in THREAD_VARIABLES:
        os.environ[variable] = str(threads)
    cv2.setNumThreads(threads)
    _set_numba_threads(threads)


def _set_numba_threads(threads: int) -> None:
    """Once numba has loaded, NUMBA_NUM_THREADS must keep the value it loaded with: kernels from its
    cache start the thread pool with that many threads, and at its next configuration reload (before
    any compilation) it refuses to see the variable changed. So restore the variable and use fewer
    of the pool's threads instead (``numba.set_num_threads``, per calling thread)."""
    numba = sys.modules.get("numba")
    if numba is None:  # it will read the variable when it loads
        return
    loaded = numba.config.NUMBA_NUM_THREADS
    os.environ["NUMBA_NUM_THREADS"] = str(loaded)
    numba.set_num_threads(max(1, min(threads, loaded)))
