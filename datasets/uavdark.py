"""The ``data_seq/<seq>/`` + ``anno/<seq>.txt`` layout of UAVDark135, UAVDark70, DarkTrack2021, NAT2021
and NAT2021-L.

Sequences are discovered from ``anno/*.txt`` (so ground truth never needs the images); the frames
of a sequence are the sorted image files of ``data_seq/<seq>/``, whatever their naming scheme.

NAT2021-L, the long-term test split of NAT2021 (23 sequences ``N01001`` ... ``N09001`` of a few
thousand frames each), ships in the same layout in its own folder: UDAT's loader
(``toolkit/datasets/nat_l.py`` of vision4robotics/UDAT) reads ``<dataset root>/NAT2021L/data_seq/<seq>/``
and ``<dataset root>/NAT2021L/anno/<seq>.txt``, so ``--root`` is that ``NAT2021L`` folder.

UAVDark70's low-ambient-intensity attribute (LAI) was released with UDAT's raw results
(``raw_results/UAVDark70_att_LAI/<seq>.txt`` of vision4robotics/UDAT, one ``0`` or ``1`` per
sequence, 42 of the 70 flagged); copied as ``UAVDark70_att_LAI/`` into the UAVDark70 root it adds
the per-sequence flag ``LAI`` to whatever other attribute source the root has (a source that
already names LAI for a sequence keeps its value).
"""

from __future__ import annotations

from pathlib import Path

from datasets.attributes import find_attributes, read_single_flags
from datasets.base import Dataset, Sequence, read_ground_truth, refuse_unannotated, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

#: per-sequence single-flag folders a benchmark's authors released beside it: {folder: attribute}
SINGLE_FLAG_FOLDERS = {"uavdark70": {"UAVDark70_att_LAI": "LAI"}}


def load_data_seq_layout(name: str, root: str | Path | None) -> Dataset:
    root = require_root(root, name)
    anno = root / "anno"
    if not anno.is_dir():
        raise ToolkitError(f"no anno/ folder: not a {name} root (expected data_seq/<seq>/ and anno/<seq>.txt)", root)
    gt_files = sorted(anno.glob("*.txt"))
    if not gt_files:
        raise ToolkitError("no ground-truth files (anno/*.txt)", anno)
    refuse_unannotated(root / "data_seq", anno, {f.stem for f in gt_files})
    names = [f.stem for f in gt_files]
    attributes = find_attributes(root, names, name)
    for folder, attribute in SINGLE_FLAG_FOLDERS.get(name, {}).items():
        if (root / folder).is_dir():
            for seq, flag in read_single_flags(root / folder, names, attribute).items():
                attributes[seq] = {**flag, **attributes.get(seq, {})}
    sequences = [Sequence(f.stem, read_ground_truth(f), frame_dir=root / "data_seq" / f.stem,
                          attributes=attributes.get(f.stem, {})) for f in gt_files]
    return Dataset(name, root, sequences)


def _layout_loader(name: str, description: str):
    """The loader of benchmark ``name`` in the data_seq/ + anno/ layout, declared under ``name``; its
    docstring is its description (``toolkit list``)."""
    def load(root: str | Path | None = None) -> Dataset:
        return load_data_seq_layout(name, root)

    load.__doc__ = description
    load.__name__ = load.__qualname__ = f"load_{name}"
    DATASETS.declare(name, f"{__name__}:load_{name}")
    return load


load_uavdark135 = _layout_loader("uavdark135", "UAVDark135 (135 night UAV sequences; data_seq/ + anno/ layout).")
load_uavdark70 = _layout_loader("uavdark70", "UAVDark70 (70 night UAV sequences; data_seq/ + anno/ layout).")
load_darktrack2021 = _layout_loader("darktrack2021",
                                    "DarkTrack2021 (110 night UAV sequences; data_seq/ + anno/ layout).")
load_nat2021 = _layout_loader("nat2021", "NAT2021 (night aerial tracking test set; data_seq/ + anno/ layout).")
load_nat2021_l = _layout_loader(
    "nat2021_l", "NAT2021-L (NAT2021's 23 long-term test sequences; the NAT2021L folder's data_seq/ + anno/ layout).")
