"""HighlightNet's entry in ``toolkit bench enhancers`` (declared with the enhancer in its package's ``__init__``):
the faithful module against the fast path at 287² and 960×540 (:func:`print_placement_bench`)."""

from __future__ import annotations

from enhancers.bench_helpers import print_placement_bench

#: multiply-adds ×2 of the local branch at full resolution (1,116 MAC per pixel, biases excluded;
#: the 32² global branch and the curve's few operations per pixel are not counted)
FLOPS_PER_PIXEL = 2 * 1_116


def print_bench(threads: tuple[int, ...], repeat: int) -> bool:
    """Print its lines; False if fast and faithful outputs differ by more than 1e-5."""
    return print_placement_bench("highlightnet", FLOPS_PER_PIXEL, threads, repeat)
