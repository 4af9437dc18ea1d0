"""LDEnhancer's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``).

The faithful module (the authors' structure, ``fast=False``) against the fast path, both in the
tracking placement at full resolution (uint8 BGR in, padded, curves, clamped, uint8 out), on a 287²
search patch and a 960×540 frame at each thread count, with their shares of that count's fp32 matmul
peak (the faithful network's multiply-adds, :func:`enhancers.ldenhancer.fast.macs`).
"""

from __future__ import annotations

import os

from enhancers.bench_helpers import dark_images
from toolkit.core.timing import interleaved_best_ms, matmul_call, thread_count

#: fast and faithful outputs (before the clamp) may differ by this much at most: the golden tolerance
OUTPUT_LIMIT = 1e-5
SIZES = ((287, 287), (540, 960))


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms per image, faithful vs fast, best of ``repeat`` rounds interleaved with the matmul
    that measures the peak (the faithful 960×540, a second a frame, in the first two), at each of
    ``threads``. False if the outputs differ by more than 1e-5."""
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
        matmul, matmul_flop = matmul_call()
        print(f"  {thread_count(n)}: load average {os.getloadavg()[0]:.2f}; each size timed in rounds of "
              f"faithful, fast and one torch.mm 2048² (the peak of those same moments)")
        for (h, w), image in images.items():
            ms = interleaved_best_ms({"peak": matmul, "plain": lambda: plain(image), "fast": lambda: fast(image)},
                                     repeat, rounds={"plain": repeat if h < 500 else 2})  # ~1 s a faithful frame
            peak = matmul_flop / ms["peak"] / 1e6
            gflop = 2 * macs(padded_side(h), padded_side(w)) / 1e9
            share = [gflop / (ms[k] / 1000) / peak * 100 for k in ("plain", "fast")]
            print(f"    {w}×{h}  faithful {ms['plain']:7.1f} ms   fast {ms['fast']:7.1f} ms   "
                  f"{ms['plain'] / ms['fast']:4.2f}x   peak {peak:4.0f} GFLOP/s, "
                  f"of it: faithful {share[0]:3.0f} %, fast {share[1]:3.0f} %   ({gflop / 2:.2f} GMAC)")
    torch.set_num_threads(saved_threads)
    return worst <= OUTPUT_LIMIT
