"""``folder``: one sequence from a folder of images (or its ``img/``) and one box file beside them.

The box file is ``groundtruth_rect.txt``, ``groundtruth.txt``, ``gt.txt`` or else the folder's only
``.txt`` file; one ``x,y,w,h`` row per image (commas, tabs or spaces). The sequence is named after
the folder. Useful for a user's own recording.
"""

from __future__ import annotations

from pathlib import Path

from datasets.attributes import find_attributes
from datasets.base import Dataset, Sequence, read_ground_truth, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

BOX_FILES = ("groundtruth_rect.txt", "groundtruth.txt", "gt.txt")


def find_box_file(root: Path) -> Path:
    for name in BOX_FILES:
        if (root / name).is_file():
            return root / name
    texts = sorted(p for p in root.glob("*.txt") if p.is_file())
    if len(texts) == 1:
        return texts[0]
    found = ", ".join(p.name for p in texts) or "none"
    raise ToolkitError(f"needs one box file ({' or '.join(BOX_FILES)}); .txt files found: {found}", root)


def load_folder(root: str | Path | None = None) -> Dataset:
    """One sequence: a folder of images (or its img/) plus one box file (groundtruth_rect.txt ...)."""
    root = require_root(root, "folder").resolve()
    frames = root / "img" if (root / "img").is_dir() else root
    attributes = find_attributes(root, [root.name])
    return Dataset("folder", root, [Sequence(root.name, read_ground_truth(find_box_file(root)), frame_dir=frames,
                                             attributes=attributes.get(root.name, {}))])


DATASETS.declare("folder", f"{__name__}:load_folder")  # described by its docstring
