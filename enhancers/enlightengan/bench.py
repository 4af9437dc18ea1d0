"""EnlightenGAN's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``).

Its generator (250,080 MAC per padded pixel), plain module against the oneDNN fast path, at full
resolution (map_size off) against each thread count's fp32 matmul peak, then the plain module on one
1280×720 frame. Its row comes last in the table: that frame alone takes tens of seconds.
"""

from __future__ import annotations

import os
import time
from typing import Optional

import numpy as np

from enhancers.bench_helpers import standin_weights
from toolkit.core.paths import SHARED_REFERENCE
from toolkit.core.timing import best_ms, matmul_gflops, thread_count
from toolkit.core.registry import ENHANCERS

#: best of at most this many: each call of the generator takes up to seconds
MAX_REPEAT = 2
#: fast and plain may differ by this much at most (each is ~1e-5 of float64)
OUTPUT_LIMIT = 2e-5
#: makes the reference's stand-in generator weights (random BatchNorm statistics)
STANDIN_SCRIPT = SHARED_REFERENCE / "enlightengan" / "make_weights.py"


def benched_weights() -> Optional[str]:
    """The user's EnlightenGAN weights, else the reference's random-BN stand-in weights made once in
    the cache by ../shared/reference/enlightengan/make_weights.py (speed does not depend on values);
    None when neither is there."""
    found = ENHANCERS.default_file("enlightengan")
    if found or not STANDIN_SCRIPT.is_file():
        return found
    return standin_weights("enlightengan", "standin_bnrandom_200_net_G_A.pth", STANDIN_SCRIPT, "--bn", "random")


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print plain vs fast at 287² and 960×540 at each of ``threads`` (best of ``repeat``, at most 2;
    the plain 960×540 once) with their shares of the matmul peak, then the plain module's 1280×720
    frame. False if fast and plain differ by more than 2e-5; True when skipped (no weights, no oneDNN)."""
    import torch

    from enhancers.enlightengan.enhancer import EnlightenGAN
    from enhancers.enlightengan.model import MACS_PER_PIXEL, attention_map, pads

    weights = benched_weights()
    if weights is None:
        print("enlightengan: no weights and no stand-in generator found; skipped")
        return True
    fast, plain = EnlightenGAN(weights=weights, map_size=None), EnlightenGAN(weights=weights, map_size=None, fast=False)
    if fast.fast is None:
        print("enlightengan: no oneDNN fast path here; skipped")
        return True
    repeat = min(repeat, MAX_REPEAT)
    print(f"enlightengan weights: {weights}; {MACS_PER_PIXEL:,} MAC per padded pixel; best of {repeat}")
    rng = np.random.default_rng(0)
    saved_threads = torch.get_num_threads()
    worst = 0.0
    for n in threads:
        torch.set_num_threads(n)
        peak = matmul_gflops()
        print(f"  {thread_count(n)}: fp32 matmul peak {peak:.0f} GFLOP/s; load average {os.getloadavg()[0]:.2f}")
        for h, w in ((287, 287), (540, 960)):
            x = torch.from_numpy(rng.uniform(-1, -0.7, (1, 3, h, w)).astype(np.float32))
            a = attention_map(x)
            t_plain = best_ms(lambda: plain.generator(x, a), repeat if h < 500 else 1)
            t_fast = best_ms(lambda: fast.generator(x, a), repeat)
            worst = max(worst, float((plain.generator(x, a)[0] - fast.generator(x, a)[0]).abs().max()))
            gflop = 2 * MACS_PER_PIXEL * (h + sum(pads(h))) * (w + sum(pads(w))) / 1e9
            share = [gflop / (t / 1000) / peak * 100 for t in (t_plain, t_fast)]
            print(f"    {w}×{h}  plain {t_plain:8.1f} ms   fast {t_fast:8.1f} ms   {t_plain / t_fast:4.2f}x   "
                  f"of peak: plain {share[0]:4.0f} %, fast {share[1]:4.0f} %   ({gflop / 2:.1f} GMAC)")
    torch.set_num_threads(saved_threads)
    x = torch.from_numpy(rng.uniform(-1, -0.7, (1, 3, 720, 1280)).astype(np.float32))
    a = attention_map(x)
    start = time.perf_counter()
    plain.generator(x, a)  # one run: tens of seconds per frame in the authors' own code here
    t_hd = (time.perf_counter() - start) * 1000
    print(f"  1280×720 plain module, {saved_threads} threads: {t_hd / 1000:.1f} s per frame (230 GMAC); "
          f"max |fast − plain| above {worst:.1e} (limit 2e-5: each is ~1e-5 of float64)")
    return worst <= OUTPUT_LIMIT
