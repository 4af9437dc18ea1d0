"""What the enhancers' bench entries (``toolkit bench enhancers``) share beyond timing: the seeded
dark test images and the comparison of two enhancers' maps.

Timing itself is :mod:`toolkit.core.timing`. Each plug-in's entry lives beside it
(``enhancers/<name>/bench.py``) and is declared with its enhancer, in its package's ``__init__``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

#: (height, width): the trackers' template and search patches (127², 255², 287²) and a 960×540 frame
BENCH_SIZES = ((127, 127), (255, 255), (287, 287), (540, 960))


def dark_images(sizes: tuple[tuple[int, int], ...] = BENCH_SIZES, seed: int = 0) -> dict[tuple[int, int], np.ndarray]:
    """One seeded uint8 BGR image per (height, width), values 0–39 like a night frame's, drawn in
    the order of ``sizes``: every entry that asks for the same sizes times the same pixels."""
    rng = np.random.default_rng(seed)
    return {hw: rng.integers(0, 40, (*hw, 3), dtype=np.uint8) for hw in sizes}


def max_map_diff(a, b, image: np.ndarray) -> float:
    """Largest |difference| between the maps of two learned enhancers for ``image`` at full
    resolution (their plain module and their fast path, say)."""
    import torch

    from enhancers.learned import to_network_input

    x = to_network_input(image)
    with torch.inference_mode():
        return max(float((p - q).abs().max()) for p, q in zip(a.maps(x), b.maps(x)))


def print_placement_bench(name: str, flops_per_pixel: float, threads: tuple[int, ...], repeat: int,
                          limit: float = 1e-5) -> bool:
    """The bench lines of an enhancer in the tracking placement (:mod:`enhancers.placement`): its
    faithful module (the authors' structure) against its fast path, uint8 crop in and out, at 287²
    and per 960×540 frame on each of ``threads`` (torch and numba), best of ``repeat`` rounds
    interleaved with the matmul that measures the peak, with each
    one's share of the fp32 matmul peak counted on ``flops_per_pixel`` (the faithful network's).
    False when the two float outputs differ by more than ``limit`` (the golden tolerance)."""
    import os

    import numba
    import torch

    from toolkit.core.registry import create_enhancer
    from toolkit.core.timing import interleaved_best_ms, matmul_call, thread_count

    try:
        fast, plain = create_enhancer(name), create_enhancer(name, fast=False)
    except Exception as exc:  # no checkpoint here: say so in one line, the other entries still run
        print(f"{name}: not runnable here ({exc})")
        return False
    images = dark_images(((287, 287), (540, 960)))
    worst = 0.0
    for image in images.values():
        x = torch.from_numpy(image.transpose(2, 0, 1)[None] / np.float32(255))
        worst = max(worst, float((fast.network_output(x) - plain.network_output(x)).abs().max()))
    print(f"{name} weights: {fast.weights}; faithful module vs fast path, uint8 crop in and out; best of {repeat}")
    saved_threads, saved_numba = torch.get_num_threads(), numba.get_num_threads()
    for n in threads:
        torch.set_num_threads(n)
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))
        matmul, matmul_flop = matmul_call()
        print(f"  {thread_count(n)}: load average {os.getloadavg()[0]:.2f}; each size timed in rounds of "
              f"faithful, fast and one torch.mm 2048² (the peak of those same moments)")
        for (h, w), image in images.items():
            ms = interleaved_best_ms({"peak": matmul, "plain": lambda: plain(image), "fast": lambda: fast(image)},
                                     repeat)
            peak = matmul_flop / ms["peak"] / 1e6
            share = [h * w * flops_per_pixel / (ms[k] / 1000) / 1e9 / peak * 100 for k in ("plain", "fast")]
            print(f"    {f'{w}×{h}':<8} faithful {ms['plain']:7.1f} ms   fast {ms['fast']:7.1f} ms   "
                  f"{ms['plain'] / ms['fast']:5.2f}x   peak {peak:4.0f} GFLOP/s, "
                  f"of it: faithful {share[0]:5.1f} %, fast {share[1]:5.1f} %")
    torch.set_num_threads(saved_threads)
    numba.set_num_threads(saved_numba)
    print(f"  max |fast − faithful| of the float output at 287² and 960×540: {worst:.1e} (limit {limit:.0e})")
    return worst <= limit


def standin_weights(plugin: str, name: str, script: Path, *args: str) -> str:
    """Stand-in weights made once in the cache by a reference ``make_weights.py`` (speed does not
    depend on the values): ``script OUT *args`` writes them, renamed into place whole."""
    from toolkit.core.cache import cache_dir

    path = cache_dir(plugin) / name
    if not path.is_file():
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        subprocess.run([sys.executable, str(script), str(tmp), *args], check=True, capture_output=True)
        os.replace(tmp, path)  # atomic: the file appears whole or not at all
    return str(path)


def print_shared_cores(name: str, enhancer, image: np.ndarray, threads: tuple[int, ...]) -> None:
    """The enhancer on ``image`` on shared cores (:func:`toolkit.core.timing.contention_lines`): 1
    thread, the most of ``threads`` forced (its ``enhance`` alone) and adapted (``enhancer(image)``,
    as every command calls it), quiet and beside one and two busy processes. Nothing unless
    ``threads`` holds a count above 1 that this machine has."""
    from toolkit.core.timing import contention_lines

    most = min(max(threads), os.cpu_count() or 1)
    if most < 2:
        return
    h, w = image.shape[:2]
    print(f"  {name} {w}×{h} on shared cores (median of 8 calls; adapted: fewer threads while cores are taken):")
    for line in contention_lines(lambda: enhancer(image), lambda: enhancer.enhance(image), threads=most):
        print(line)
