"""SCT's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``).

The faithful module against the fast path (oneDNN convolutions with fused post-ops, the maps' resize
and the 8 curve steps fused per pixel in numba), on uint8 images of 287² and 960×540, against each
thread count's fp32 matmul peak. The network's cost is fixed (3.26 GMAC: every input is resized to
112², padded to 128²); what grows with the image is the resize back and the curve.
"""

from __future__ import annotations

import os
from typing import Optional

import numpy as np

from enhancers.bench_helpers import dark_images, standin_weights
from toolkit.core.paths import SHARED_REFERENCE
from toolkit.core.timing import interleaved_best_ms, matmul_call, thread_count
from toolkit.core.registry import ENHANCERS

#: the golden tolerance of the float output; the uint8 images may differ by one grey level
OUTPUT_LIMIT = 1e-5
#: makes stand-in weights in the layout of the authors' model_latest.pth
STANDIN_SCRIPT = SHARED_REFERENCE / "sct" / "make_weights.py"
SIZES = ((287, 287), (540, 960))


def benched_weights() -> Optional[str]:
    """The user's model_latest.pth, else the reference's stand-in weights made once in the cache by
    ../shared/reference/sct/make_weights.py (speed does not depend on values); None when neither is there."""
    found = ENHANCERS.default_file("sct")
    if found or not STANDIN_SCRIPT.is_file():
        return found
    return standin_weights("sct", "standin_seed20210131_model_latest.pth", STANDIN_SCRIPT)


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print plain vs fast per size and thread count (best of ``repeat`` rounds, interleaved with the
    matmul that measures the peak) with their shares of it; False if their float outputs differ by
    more than 1e-5 or their images by more than one grey level; True when skipped (no weights, no
    oneDNN)."""
    import numba
    import torch

    from enhancers.sct.enhancer import SCT
    from enhancers.sct.model import MACS

    weights = benched_weights()
    if weights is None:
        print("sct: no weights and no stand-in weights found; skipped")
        return True
    fast, plain = SCT(weights=weights), SCT(weights=weights, fast=False)
    if fast.fast is None:
        print("sct: no oneDNN fast path here; skipped")
        return True
    print(f"sct weights: {weights}; {MACS / 1e9:.2f} GMAC per image (112² core); best of {repeat}")
    images = dark_images(SIZES)
    saved = torch.get_num_threads(), numba.get_num_threads()
    worst, worst_levels = 0.0, 0
    for n in threads:
        torch.set_num_threads(n)
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))  # the fused curve's threads
        matmul, matmul_flop = matmul_call()
        print(f"  {thread_count(n)}: load average {os.getloadavg()[0]:.2f}; each size timed in rounds of "
              f"faithful, fast and one torch.mm 2048² (the peak of those same moments)")
        for hw in SIZES:
            image = images[hw]
            ms = interleaved_best_ms({"peak": matmul, "plain": lambda: plain(image), "fast": lambda: fast(image)},
                                     repeat)
            peak = matmul_flop / ms["peak"] / 1e6
            x = torch.from_numpy(image).permute(2, 0, 1)[None].float().div(255.)
            worst = max(worst, float((plain.network_output(x) - fast.network_output(x)).abs().max()))
            worst_levels = max(worst_levels, int(np.abs(plain(image).astype(int) - fast(image)).max()))
            share = [2 * MACS / 1e9 / (ms[k] / 1000) / peak * 100 for k in ("plain", "fast")]
            print(f"    {hw[1]}×{hw[0]}  plain {ms['plain']:7.1f} ms   fast {ms['fast']:7.1f} ms   "
                  f"{ms['plain'] / ms['fast']:4.2f}x   peak {peak:4.0f} GFLOP/s, "
                  f"of it: plain {share[0]:4.0f} %, fast {share[1]:4.0f} %")
    torch.set_num_threads(saved[0])
    numba.set_num_threads(saved[1])
    print(f"  max |fast − plain| {worst:.1e} (limit 1e-5), images within {worst_levels} grey level(s) (limit 1)")
    return worst <= OUTPUT_LIMIT and worst_levels <= 1
