"""LDEnhancer's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``).

The faithful module (the authors' structure, ``fast=False``) against the fast path, both in the
tracking placement at full resolution (uint8 BGR in, padded, curves, clamped, uint8 out), on a 287²
search patch and a 960×540 frame at each thread count, with their shares of that count's fp32 matmul
peak (the faithful network's multiply-adds, :func:`enhancers.ldenhancer.fast.macs`).
"""

from __future__ import annotations

import os

from enhancers.bench_helpers import dark_images
from toolkit.core.timing import best_ms, matmul_gflops, thread_count

#: fast and faithful outputs (before the clamp) may differ by this much at most: the golden tolerance
OUTPUT_LIMIT = 1e-5
SIZES = ((287, 287), (540, 960))


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms per image, faithful vs fast, best of ``repeat`` (the faithful 960×540 once after its
    warm-up: seconds per frame), at each of ``threads``. False if the outputs differ by more than 1e-5."""
    import torch

    from toolkit.core.registry import create_enhancer
    from enhancers.ldenhancer.fast import macs
    from enhancers.ldenhancer.model import padded_side

    try:
        fast, plain = (create_enhancer("ldenhancer", map_size=None),
                       create_enhancer("ldenhancer", map_size=None, fast=False))
    except Exception as exc:  # no checkpoint here: say so in one line, the other entries still run
        print(f"ldenhancer: not runnable here ({exc})")
        return False
    images = dark_images(SIZES)
    worst = 0.0
    with torch.inference_mode():
        for image in images.values():
            x = torch.from_numpy(image.transpose(2, 0, 1).copy())[None].float() / 255.0
            outputs = [e.model.apply_curves(x, e.curves(x)) for e in (plain, fast)]  # before the clamp
            worst = max(worst, float((outputs[0] - outputs[1]).abs().max()))
            outputs = [e.enhance_tensor(x.flip(1)) for e in (plain, fast)]  # clamped: the fused tanh and steps
            worst = max(worst, float((outputs[0] - outputs[1]).abs().max()))
    print(f"ldenhancer weights: {fast.weights}; oneDNN estimation nets: {fast.fast.oneDNN}; best of {repeat}; "
          f"max |fast − faithful| {worst:.1e} (limit 1e-5)")
    saved_threads = torch.get_num_threads()
    for n in threads:
        torch.set_num_threads(n)
        peak = matmul_gflops()
        print(f"  {thread_count(n)}: fp32 matmul peak {peak:.0f} GFLOP/s; load average {os.getloadavg()[0]:.2f}")
        for (h, w), image in images.items():
            t_plain = best_ms(lambda: plain(image), repeat if h < 500 else 1)
            t_fast = best_ms(lambda: fast(image), repeat)
            gflop = 2 * macs(padded_side(h), padded_side(w)) / 1e9
            share = [gflop / (t / 1000) / peak * 100 for t in (t_plain, t_fast)]
            print(f"    {w}×{h}  faithful {t_plain:7.1f} ms   fast {t_fast:7.1f} ms   {t_plain / t_fast:4.2f}x   "
                  f"of peak: faithful {share[0]:3.0f} %, fast {share[1]:3.0f} %   ({gflop / 2:.2f} GMAC)")
    torch.set_num_threads(saved_threads)
    return worst <= OUTPUT_LIMIT
