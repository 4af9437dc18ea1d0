"""What the enhancers' bench entries (``toolkit bench enhancers``) share beyond timing: the seeded
dark test images and the comparison of two enhancers' maps.

Timing itself is :mod:`toolkit.core.timing`. Each plug-in's entry lives beside it
(``enhancers/<name>/bench.py``) and is declared in its row of :mod:`enhancers`.
"""

from __future__ import annotations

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
