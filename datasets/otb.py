"""The one-folder-per-sequence layout of OTB and DTB70: ``<seq>/img/*.jpg`` + ``<seq>/groundtruth_rect.txt``.

Box files may be separated by commas, tabs or spaces. OTB's two-target sequences ship
``groundtruth_rect.1.txt`` and ``groundtruth_rect.2.txt``; they become sequences ``Jogging-1`` and
``Jogging-2`` over the same frames. OTB's documented frame ranges (``David`` is frames 300-770 of
its folder, ...) are applied; any other image-count mismatch is an error.
"""

from __future__ import annotations

import re
from pathlib import Path

from datasets.attributes import find_attributes
from datasets.base import Dataset, Sequence, read_ground_truth, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

#: OTB-2015 sequences whose annotation starts later than the first image (first frame, 1-based).
OTB_FIRST_FRAMES = {"David": 300, "BlurCar1": 247, "BlurCar3": 3, "BlurCar4": 18}

_MULTI_TARGET = re.compile(r"groundtruth_rect\.(\d+)\.txt$")


def load_sequence_folders(name: str, root, first_frames: dict[str, int]) -> Dataset:
    root = require_root(root, name)
    sequences = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        single = folder / "groundtruth_rect.txt"
        if single.is_file():
            sequences.append((folder.name, single, folder))
        for gt_file in sorted(folder.glob("groundtruth_rect.*.txt")):
            match = _MULTI_TARGET.search(gt_file.name)
            if match:
                sequences.append((f"{folder.name}-{match.group(1)}", gt_file, folder))
    if not sequences:
        raise ToolkitError(f"no <seq>/groundtruth_rect.txt: not a {name} root", root)
    attributes = find_attributes(root, [s[0] for s in sequences], name)
    return Dataset(name, root, [
        Sequence(seq, read_ground_truth(gt_file), frame_dir=folder / "img" if (folder / "img").is_dir() else folder,
                 attributes=attributes.get(seq, {}), first_frame=first_frames.get(folder.name))
        for seq, gt_file, folder in sequences])


def load_otb(root: str | Path | None = None) -> Dataset:
    """OTB-2013/2015 (<seq>/img/ + groundtruth_rect.txt; two-target sequences split as <seq>-1, <seq>-2)."""
    return load_sequence_folders("otb", root, OTB_FIRST_FRAMES)


def load_dtb70(root: str | Path | None = None) -> Dataset:
    """DTB70 (70 drone sequences; <seq>/img/ + groundtruth_rect.txt)."""
    return load_sequence_folders("dtb70", root, {})


DATASETS.declare("otb", f"{__name__}:load_otb")  # described by its docstring
DATASETS.declare("dtb70", f"{__name__}:load_dtb70")  # described by its docstring
