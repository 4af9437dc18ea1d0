"""UAVDT's single-object benchmark: ``anno/<seq>_gt.txt`` + ``data_seq/<seq>/img000001.jpg``.

The ground-truth files are also found directly at the root (``<seq>_gt.txt``) and the frame
folders directly under it (``<seq>/``), as some copies of UAVDT-S are unpacked.
"""

from __future__ import annotations

from pathlib import Path

from datasets.attributes import find_attributes
from datasets.base import Dataset, Sequence, read_ground_truth, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

SUFFIX = "_gt.txt"


def load_uavdt(root: str | Path | None = None) -> Dataset:
    """UAVDT-S (50 sequences; anno/<seq>_gt.txt + data_seq/<seq>/)."""
    root = require_root(root, "uavdt")
    anno = root / "anno" if (root / "anno").is_dir() else root
    gt_files = sorted(anno.glob(f"*{SUFFIX}"))
    if not gt_files:
        raise ToolkitError(f"no anno/<seq>{SUFFIX} files: not a uavdt root", root)
    names = [f.name[: -len(SUFFIX)] for f in gt_files]
    frames_root = root / "data_seq" if (root / "data_seq").is_dir() else root
    attributes = find_attributes(root, names, "uavdt")
    return Dataset("uavdt", root, [Sequence(n, read_ground_truth(f), frame_dir=frames_root / n, attributes=attributes.get(n, {}))
                                   for n, f in zip(names, gt_files)])


DATASETS.declare("uavdt", f"{__name__}:load_uavdt")  # described by its docstring
