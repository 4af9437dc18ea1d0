"""UAV123 and UAV123@10fps: ``data_seq/UAV123/<folder>/`` + ``anno/UAV123/<seq>.txt`` (+ ``att/``).

UAV123 cuts some long recordings into several sequences that share one image folder: its
configuration (``configSeqs.m`` of the official toolkit) gives each part's first frame, and the
part is as long as its annotation file. ``person12_1`` is frames 1-201 of folder ``person12`` at
10 fps (1-601 at 30 fps), ``person12_2`` starts at frame 201 (601). Parts may overlap by one frame
and may leave gaps (``bird1``, ``uav1``), exactly as the configuration says. Rows of ``NaN`` mark
frames where the target is absent; the evaluation skips them.

The image and annotation subfolder is ``UAV123`` (30 fps) or, for the 10 fps release,
``UAV123_10fps`` / ``UAV123@10fps`` / ``UAV123``, whichever exists.
"""

from __future__ import annotations

from pathlib import Path

from datasets.attributes import find_attributes
from datasets.base import Dataset, Sequence, read_ground_truth, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

#: First frame (1-based, 30 fps) of each part of a split folder, from UAV123's configuration.
SPLITS_30FPS = {
    "bird1": (1, 775, 1573), "car1": (1, 751, 1627), "car6": (1, 487, 1807, 2953, 3925),
    "car8": (1, 1357), "car16": (1, 415), "group1": (1, 1333, 2515, 3925), "group2": (1, 907, 1771),
    "group3": (1, 1567, 2827, 4369), "person2": (1, 1189), "person4": (1, 1501), "person5": (1, 877),
    "person7": (1, 1249), "person8": (1, 1075), "person12": (1, 601), "person14": (1, 847, 1813),
    "person17": (1, 1501), "person19": (1, 1243, 2791), "truck4": (1, 577), "uav1": (1, 1555, 2473),
}


def first_frames(fps: int) -> dict[str, tuple[str, int]]:
    """``{"person12_2": ("person12", 601), ...}``; the 10 fps release keeps every third frame."""
    table = {}
    for folder, starts in SPLITS_30FPS.items():
        for part, start in enumerate(starts, start=1):
            table[f"{folder}_{part}"] = (folder, start if fps == 30 else (start - 1) // 3 + 1)
    return table


SUBFOLDERS = {30: ("UAV123",), 10: ("UAV123_10fps", "UAV123@10fps", "UAV123")}


def load_uav123(name: str, root, fps: int) -> Dataset:
    root = require_root(root, name)
    for sub in SUBFOLDERS[fps]:
        anno = root / "anno" / sub
        if anno.is_dir():
            break
    else:
        expected = " or ".join(f"anno/{s}/" for s in SUBFOLDERS[fps])
        raise ToolkitError(f"no {expected} folder: not a {name} root", root)
    frames_root = root / "data_seq" / sub
    gt_files = sorted(anno.glob("*.txt"))
    if not gt_files:
        raise ToolkitError("no ground-truth files", anno)
    names = [f.stem for f in gt_files]
    attributes = find_attributes(root, names, name, att_folders=[anno / "att"])
    splits = first_frames(fps)
    sequences = []
    for gt_file in gt_files:
        folder, start = splits.get(gt_file.stem, (gt_file.stem, None))
        sequences.append(Sequence(gt_file.stem, read_ground_truth(gt_file), frame_dir=frames_root / folder,
                                  first_frame=start, attributes=attributes.get(gt_file.stem, {})))
    return Dataset(name, root, sequences)


def load_uav123_30fps(root: str | Path | None = None) -> Dataset:
    """UAV123 (123 sequences, 30 fps; data_seq/UAV123/ + anno/UAV123/, split folders by frame range)."""
    return load_uav123("uav123", root, fps=30)


def load_uav123_10fps(root: str | Path | None = None) -> Dataset:
    """UAV123@10fps (the same 123 sequences at every third frame; split folders by frame range)."""
    return load_uav123("uav123_10fps", root, fps=10)


DATASETS.declare("uav123", f"{__name__}:load_uav123_30fps")  # described by its docstring
DATASETS.declare("uav123_10fps", f"{__name__}:load_uav123_10fps")  # described by its docstring
