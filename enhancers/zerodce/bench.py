"""Zero-DCE's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``): one
line, its plain module against its pruned fast path on a 287² patch, and the fast path on shared
cores."""

from __future__ import annotations

from enhancers.bench_helpers import dark_images, max_map_diff, print_shared_cores
from toolkit.core.timing import best_ms

#: the fast maps may differ from the plain module's by this much at most
MAP_LIMIT = 1e-5


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print ms per 287² patch, plain vs fast (best of ``repeat``, at torch's current thread count:
    one line is enough beside DarkLighter's; with a count above 1 in ``threads``, the fast path on
    shared cores too), their largest map difference and the MAC per pixel kept by pruning. False if
    the maps differ by more than 1e-5."""
    import torch

    from toolkit.core.registry import create_enhancer

    try:
        fast, plain = create_enhancer("zerodce"), create_enhancer("zerodce", fast=False)
    except Exception as exc:  # no checkpoint here: say so in one line, the other entries still run
        print(f"zerodce: not runnable here ({exc})")
        return False
    image = dark_images()[(287, 287)]  # the same pixels as DarkLighter's 287² patch
    diff = max_map_diff(plain, fast, image)
    print(f"zerodce 287², {torch.get_num_threads()} threads: plain {best_ms(lambda: plain(image), repeat):.1f} ms   "
          f"fast {best_ms(lambda: fast(image), repeat):.1f} ms   max |fast − plain| {diff:.1e}; "
          f"{fast.fast.macs_per_pixel} of {fast.fast.full_macs_per_pixel} MAC per pixel")
    print_shared_cores("zerodce fast", fast, image, threads)
    return diff <= MAP_LIMIT
