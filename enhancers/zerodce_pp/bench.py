"""Zero-DCE++'s entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``):
the faithful module against the fast path at 287² and 960×540 (:func:`print_placement_bench`)."""

from __future__ import annotations

from enhancers.bench_helpers import print_placement_bench
from enhancers.zerodce_pp.model import ITERATIONS, SCALE, WIDTHS

#: multiply-adds ×2 of the network per crop pixel (it runs on 1/144 of them), plus the 8 iterations'
#: 3 operations on each of 3 channels (x·x − x, ·r, + x): the curve dominates, the network is ~2 FLOP
FLOPS_PER_PIXEL = 2 * sum(9 * a + a * b for a, b in WIDTHS) / SCALE ** 2 + 3 * 3 * ITERATIONS


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print its lines; False if fast and faithful outputs differ by more than 1e-5."""
    return print_placement_bench("zerodce_pp", FLOPS_PER_PIXEL, threads, repeat)
