"""The ``data_seq/<seq>/`` + ``anno/<seq>.txt`` layout of UAVDark135, UAVDark70, DarkTrack2021, NAT2021.

Sequences are discovered from ``anno/*.txt`` (so ground truth never needs the images); the frames
of a sequence are the sorted image files of ``data_seq/<seq>/``, whatever their naming scheme.
"""

from __future__ import annotations

from pathlib import Path

from datasets.base import Dataset, Sequence, read_attributes_json, require_root
from toolkit.errors import ToolkitError
from toolkit.io import read_boxes
from toolkit.registry import register_dataset


def load_data_seq_layout(name: str, root: str | Path | None) -> Dataset:
    root = require_root(root, name)
    anno = root / "anno"
    if not anno.is_dir():
        raise ToolkitError(f"no anno/ folder: not a {name} root (expected data_seq/<seq>/ and anno/<seq>.txt)", root)
    attributes = read_attributes_json(root)
    sequences = []
    for gt_file in sorted(anno.glob("*.txt")):
        seq = gt_file.stem
        sequences.append(Sequence(seq, read_boxes(gt_file), frame_dir=root / "data_seq" / seq,
                                  attributes=attributes.get(seq, {})))
    if not sequences:
        raise ToolkitError("no ground-truth files (anno/*.txt)", anno)
    return Dataset(name, root, sequences)


def _layout_loader(name: str, doc: str):
    def load(root: str | Path | None = None) -> Dataset:
        return load_data_seq_layout(name, root)

    load.__doc__ = doc
    load.__name__ = load.__qualname__ = f"load_{name}"
    return register_dataset(name)(load)


load_uavdark135 = _layout_loader("uavdark135", "UAVDark135 (135 night UAV sequences; data_seq/ + anno/ layout).")
load_uavdark70 = _layout_loader("uavdark70", "UAVDark70 (70 night UAV sequences; data_seq/ + anno/ layout).")
load_darktrack2021 = _layout_loader("darktrack2021", "DarkTrack2021 (110 night UAV sequences; data_seq/ + anno/ layout).")
