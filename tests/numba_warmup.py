"""Compile the project's numba kernels into their on-disk caches before the tests run.

A fresh checkout has no ``__pycache__``: the first LIME call compiles ~170 numba functions (70 s on
a quiet core), the box-file scanner, the scoring kernels, the learned enhancers' and the camera model's a few more.
When a whole-suite run begins, ``tests/conftest.py`` starts the two groups below side by side, and
each test waits for the groups it needs (``--done FOLDER``: each group then leaves
``FOLDER/<group>.done``), so no test, no second worker and no Ray worker compiles them again
(measured without it: LIME compiled in two workers at once, ~85-110 s each, and once more in the Ray
test's workers) while the modules that never run LIME go ahead during LIME's compile.

``python tests/numba_warmup.py`` (both groups, LIME first) or ``… lime|others``; the tests themselves
still check every kernel.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def _night_image(height: int, width: int) -> np.ndarray:
    return (np.random.default_rng(0).random((height, width, 3)) * 60).astype(np.uint8)


def warm_lime() -> None:
    from enhancers.lime.enhancer import LIME
    from enhancers.lime.solver import STRATEGIES

    for strategy in STRATEGIES:  # strategy I has no gradient term: its own specialisations
        LIME(strategy=strategy)(_night_image(48, 64))


def warm_others() -> None:
    from datasets.camera import NightCamera
    from toolkit.core.box_scan import scan_boxes
    from toolkit.core.paths import SHARED_REFERENCE
    from toolkit.core.registry import create_enhancer
    from toolkit.evaluation.conventions import CONVENTION_NAMES, get_convention

    scan_boxes(b"1,2.5,3e2,nan\n", 4)  # every box file read goes through it
    rng = np.random.default_rng(0)
    gt = np.abs(rng.normal(50, 20, (12, 4)))
    boxes = gt + rng.normal(0, 5, gt.shape)
    for name in CONVENTION_NAMES:
        convention = get_convention(name)
        prepared_gt, prepared, denominator, _ = convention.prepare(gt, boxes, "warm-up", False)
        convention.curves(prepared_gt, prepared, denominator)
    NightCamera().render(_night_image(40, 56) * 4, np.random.default_rng(0))
    for name in ("darklighter", "zerodce", "ldenhancer"):
        if (SHARED_REFERENCE / name).is_dir():
            enhancer = create_enhancer(name, map_size=32)
            enhancer(_night_image(72, 96))  # larger than map_size: the upsampling kernels too
    import torch

    for name in ("highlightnet", "zerodce_pp"):  # their fast paths' numba kernels, frame and patch
        if (SHARED_REFERENCE / name).is_dir():
            enhancer = create_enhancer(name)
            enhancer(_night_image(72, 96))
            enhancer.enhance_tensor(torch.rand(1, 3, 40, 40))  # RGB in [0, 1], as the trackers pass crops


def _mark(folder: str, group: str, outcome: str) -> None:
    """``folder/<group>.done`` holding ``ok`` or ``failed``, written whole (what the tests wait for)."""
    path = Path(folder, f"{group}.done")
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(outcome)
    temporary.replace(path)


if __name__ == "__main__":
    groups = {"lime": warm_lime, "others": warm_others}
    args = sys.argv[1:]
    done = None
    if args[:1] == ["--done"]:
        done, args = args[1], args[2:]
    for group in args or list(groups):
        try:
            groups[group]()
        except BaseException:
            if done:
                _mark(done, group, "failed")
            raise
        if done:
            _mark(done, group, "ok")
