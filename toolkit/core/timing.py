"""Timing for the speed benchmarks: the best of several calls, and the machine's fp32 matmul peak.

Plug-ins' bench entries (``toolkit bench enhancers``) and the toolkit's own benchmarks share these,
so every entry measures the same way; torch is imported only when the peak is measured.
"""

from __future__ import annotations

import time
from statistics import median
from typing import Callable


def best_seconds(fn: Callable[[], object], repeat: int, warm_up: bool = True) -> float:
    """Seconds of the fastest of ``repeat`` calls of ``fn``, after one untimed call unless the caller
    has warmed it up already: on a shared machine the minimum is the stable figure (other jobs only
    ever add time)."""
    if warm_up:
        fn()
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def best_ms(fn: Callable[[], object], repeat: int) -> float:
    """:func:`best_seconds` in milliseconds, after a warm-up call."""
    return best_seconds(fn, repeat) * 1000


def matmul_gflops(size: int = 2048, repeat: int = 5) -> float:
    """fp32 matrix-multiply throughput of this machine right now, in GFLOP/s (median of ``repeat``
    ``torch.mm`` of two ``size``² matrices, at torch's current thread count)."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    torch.mm(a, b)
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        torch.mm(a, b)
        times.append(time.perf_counter() - start)
    return 2 * size ** 3 / median(times) / 1e9


def thread_count(n: int) -> str:
    """``"1 thread"``, ``"2 threads"``: how the bench lines name a thread count."""
    return f"{n} thread{'s' if n > 1 else ''}"
