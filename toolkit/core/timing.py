"""Timing for the speed benchmarks: the best of several calls, the machine's fp32 matmul peak, and
one call's time on shared cores (beside busy processes).

Plug-ins' bench entries (``toolkit bench enhancers``) and the toolkit's own benchmarks share these,
so every entry measures the same way; torch is imported only when the peak is measured.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from statistics import median
from typing import Callable, Iterator, Optional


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


def interleaved_best_ms(calls: dict[str, Callable[[], object]], repeat: int,
                        rounds: Optional[dict[str, int]] = None) -> dict[str, float]:
    """Milliseconds of the fastest call of each of ``calls``, called in turn, one call of each per
    round for ``repeat`` rounds after one untimed call of each: all of them see the same moments of a
    shared machine, so their ratios do not drift with it the way figures taken minutes apart do
    (on this project's VM the matmul peak moved 54–83 GFLOP/s within two minutes). ``rounds`` gives
    a slow call fewer rounds (it takes part in the first ones)."""
    for fn in calls.values():
        fn()
    best = dict.fromkeys(calls, float("inf"))
    for r in range(repeat):
        for name, fn in calls.items():
            if rounds is not None and r >= rounds.get(name, repeat):
                continue
            start = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - start)
    return {name: seconds * 1000 for name, seconds in best.items()}


def matmul_call(size: int = 2048) -> tuple[Callable[[], object], float]:
    """One ``torch.mm`` of two ``size``² fp32 matrices and its FLOP: the peak's measuring call, for
    timing beside others (:func:`interleaved_best_ms`); GFLOP/s = flop / seconds / 1e9."""
    import torch

    a, b = torch.randn(size, size), torch.randn(size, size)
    return (lambda: torch.mm(a, b)), 2.0 * size ** 3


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


@contextmanager
def busy_processes(count: int) -> Iterator[None]:
    """``count`` processes spinning on a core each for the duration of the block (a shared machine)."""
    import subprocess
    import sys

    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        time.sleep(0.3 if count else 0)  # let them start spinning
        yield
    finally:
        for spinner in spinners:
            spinner.kill()
        for spinner in spinners:
            spinner.wait()


def contention_lines(adapted: Callable[[], object], forced: Callable[[], object], calls: int = 8,
                     threads: int = 2) -> list[str]:
    """Bench lines of one call on shared cores: median ms on 1 thread, on ``threads`` threads forced
    (``forced``, the kernels alone) and on ``threads`` threads as a user's call runs them
    (``adapted``: :func:`toolkit.core.cores.threads_for_idle_cores` first), quiet and beside one and
    two busy processes. Medians, not minima: under contention the best call is the one the scheduler
    happened to leave alone."""
    import sys

    pools = [(m.get_num_threads, m.set_num_threads) for m in (sys.modules.get("torch"), sys.modules.get("numba"))
             if m is not None]
    saved = [get() for get, _ in pools]

    def timed(fn, n):
        for _, set_ in pools:
            set_(n)
        start = time.perf_counter()
        fn()
        return (time.perf_counter() - start) * 1000

    # one block per count, the forced one last: a pool left spinning by forced calls would slow the
    # single-threaded calls measured after it (its threads spin a while before they sleep)
    cases = ((1, forced), (threads, adapted), (threads, forced))
    lines, quiet = [], None
    try:
        for count in (0, 1, 2):
            with busy_processes(count):
                ms = []
                for n, fn in cases:
                    timed(fn, n)
                    ms.append(median(timed(fn, n) for _ in range(calls)))
            ms = [ms[0], ms[2], ms[1]]  # printed as 1 thread, forced, adapted
            quiet = quiet or ms
            label = "quiet" if count == 0 else f"{count} busy process{'es' if count > 1 else ''}"
            line = (f"    {label:<18} 1 thread {ms[0]:7.1f} ms   {threads} forced {ms[1]:7.1f} ms   "
                    f"{threads} adapted {ms[2]:7.1f} ms")
            if count:
                line += (f"   adapted ÷ 1 thread {ms[2] / ms[0]:4.2f}, ÷ quiet {threads} threads "
                         f"{ms[2] / quiet[2]:4.2f}")
            lines.append(line)
    finally:
        for (_, set_), count in zip(pools, saved):
            set_(count)
    return lines


def cpu_model() -> str:
    """The CPU's model name as the kernel reports it (``/proc/cpuinfo``), else the platform's."""
    import platform

    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_line() -> str:
    """What every ``toolkit bench`` prints first, so that figures from two machines can be compared:
    the CPU, its logical cores, the load average, and the fp32 matmul peak on 1 thread and on all."""
    import os

    import torch

    cores = os.cpu_count() or 1
    saved = torch.get_num_threads()
    try:
        torch.set_num_threads(1)
        one = matmul_gflops()
        torch.set_num_threads(cores)
        every = matmul_gflops() if cores > 1 else one
    finally:
        torch.set_num_threads(saved)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    peak = f"{one:.0f} GFLOP/s on 1 thread" + (f", {every:.0f} on {cores}" if cores > 1 else "")
    return f"machine: {cpu_model()}, {cores} logical CPUs, load average {load:.2f}; fp32 matmul peak (torch.mm 2048²) {peak}"
