"""DarkLighter's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``).

The plain module against the pruned, fused fast path, the raw against the denormal-flushed
checkpoint, each timed against the fp32 matmul peak of the thread count it runs at. Its first lines
describe the machine (torch, CPUs, load), so its row comes first in the table.
"""

from __future__ import annotations

import os

from enhancers.bench_helpers import BENCH_SIZES, dark_images, max_map_diff, print_shared_cores
from toolkit.core.timing import best_ms, matmul_gflops, thread_count

#: multiply-adds of ME-Net ×2 (FLOP), biases excluded: the faithful network's, so pruning shows as a higher share
FLOPS_PER_PIXEL = 2 * 74_592
#: the fast maps may differ from the plain module's by this much at most
MAP_LIMIT = 1e-5


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms per patch (uint8 in, uint8 out) at 127², 255², 287² and per 960×540 frame with
    bounded maps, plain vs fast, at each of ``threads``, best of ``repeat``; the share of the matmul
    peak counts the faithful network's FLOP. False if the checkpoint's flushed denormals change the
    output or the fast maps differ by more than 1e-5."""
    import numba
    import torch

    from toolkit.core.registry import create_enhancer
    from enhancers.darklighter.model import MENet
    from toolkit.core.weights import load_weights

    try:
        fast, plain = create_enhancer("darklighter"), create_enhancer("darklighter", fast=False)
    except Exception as exc:  # no checkpoint here: say so in one line, the other entries still run
        print(f"darklighter: not runnable here ({exc})")
        return False
    saved_threads = torch.get_num_threads()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"darklighter weights: {fast.weights} ({fast.flushed_weights} weights |w| < 1e-30 flushed)")
    print(f"torch {torch.__version__}, oneDNN fast path: {fast.fast.oneDNN}; {os.cpu_count()} CPUs, "
          f"load average {load:.2f}; best of {repeat}")
    f = fast.fast
    print(f"pruned channels kept (conv1–5, heads): {[f.live[k] for k in f.live if k != 'x']} of "
          f"{[f.widths[k] for k in f.widths if k != 'x']}; {f.macs_per_pixel} of {f.full_macs_per_pixel} MAC "
          f"per pixel; constant (positive-bias) dead channels kept: {f.constant_kept}")

    raw = MENet().eval()
    load_weights(raw, fast.weights, flush_denormals=False)
    x = torch.rand(1, 3, 127, 127)
    with torch.inference_mode():
        t_raw = best_ms(lambda: raw(x), 1)  # denormals make it ~20x slower: one call is enough
        t_flushed = best_ms(lambda: plain.model(x), repeat)
        same = torch.equal(raw(x)[0], plain.model(x)[0])
    print(f"127² plain module, {saved_threads} threads: raw checkpoint {t_raw:8.1f} ms   flushed {t_flushed:6.1f} ms   "
          f"ratio {t_raw / t_flushed:5.1f}x   bit-identical output: {same}")

    images = dark_images()
    worst = max(max_map_diff(plain, fast, images[hw]) for hw in BENCH_SIZES[:3])
    saved_numba = numba.get_num_threads()
    for n in threads:
        torch.set_num_threads(n)
        numba.set_num_threads(min(n, numba.config.NUMBA_NUM_THREADS))  # the frame path's fused steps
        peak = matmul_gflops()
        print(f"{thread_count(n)}: fp32 matmul peak (torch.mm 2048²) {peak:.0f} GFLOP/s; "
              f"load average {os.getloadavg()[0]:.2f}")
        for h, w in BENCH_SIZES:
            image = images[(h, w)]
            t_plain = best_ms(lambda: plain(image), repeat)
            t_fast = best_ms(lambda: fast(image), repeat)
            bounded = max(h, w) > (fast.map_size or 10 ** 9)
            label = f"{w}×{h}" + (f" (maps ≤ {fast.map_size} px)" if bounded else "")
            line = f"  {label:<34} plain {t_plain:7.1f} ms   fast {t_fast:7.1f} ms   {t_plain / t_fast:4.2f}x"
            if not bounded:
                share = [h * w * FLOPS_PER_PIXEL / (t / 1000) / 1e9 / peak * 100 for t in (t_plain, t_fast)]
                line += f"   of peak: plain {share[0]:4.0f} %, fast {share[1]:4.0f} %"
            else:  # the fast path upsamples inside the steps; against materialised upsampled maps:
                t_unfused = best_ms(lambda: fast.enhance(image, fuse=False), repeat)
                line += f"   (fast, maps upsampled first: {t_unfused:.1f} ms)"
            print(line)
    torch.set_num_threads(saved_threads)
    numba.set_num_threads(saved_numba)
    print_shared_cores("darklighter fast", fast, images[(287, 287)], threads)
    print(f"  max |fast − plain| over the E/N maps at 127², 255², 287²: {worst:.1e} (limit 1e-5)")
    return same and worst <= MAP_LIMIT
