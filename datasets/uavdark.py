"""The ``data_seq/<seq>/`` + ``anno/<seq>.txt`` layout of UAVDark135, UAVDark70, DarkTrack2021, NAT2021.

Sequences are discovered from ``anno/*.txt`` (so ground truth never needs the images); the frames
of a sequence are the sorted image files of ``data_seq/<seq>/``, whatever their naming scheme.
"""

from __future__ import annotations

from pathlib import Path

from datasets.attributes import find_attributes
from datasets.base import Dataset, Sequence, read_ground_truth, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import register_dataset


def load_data_seq_layout(name: str, root: str | Path | None) -> Dataset:
    root = require_root(root, name)
    anno = root / "anno"
    if not anno.is_dir():
        raise ToolkitError(f"no anno/ folder: not a {name} root (expected data_seq/<seq>/ and anno/<seq>.txt)", root)
    gt_files = sorted(anno.glob("*.txt"))
    if not gt_files:
        raise ToolkitError("no ground-truth files (anno/*.txt)", anno)
    frames = root / "data_seq"
    if frames.is_dir():  # a sequence without its annotation file must not silently drop out of a benchmark
        annotated = {f.stem for f in gt_files}
        orphans = sorted(p.name for p in frames.iterdir() if p.is_dir() and not p.name.startswith(".")
                         and p.name not in annotated)
        if orphans:
            more = f" and {len(orphans) - 1} more" if len(orphans) > 1 else ""
            raise ToolkitError(f"sequence {orphans[0]}{more} has frames in data_seq/ but no anno/{orphans[0]}.txt", anno)
    attributes = find_attributes(root, [f.stem for f in gt_files], name)
    sequences = [Sequence(f.stem, read_ground_truth(f), frame_dir=root / "data_seq" / f.stem,
                          attributes=attributes.get(f.stem, {})) for f in gt_files]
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
load_nat2021 = _layout_loader("nat2021", "NAT2021 (night aerial tracking test set; data_seq/ + anno/ layout).")
