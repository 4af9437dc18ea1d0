"""Builders shared by the command-line tests."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from toolkit.core.registry import create_dataset


def tiny_root(root: Path) -> Path:
    """A uavdark135-layout root of one sequence: the first 3 frames of ``rendered``'s render01."""
    source = create_dataset("rendered")["render01"]
    (root / "data_seq" / "seq1").mkdir(parents=True)
    (root / "anno").mkdir()
    for i, path in enumerate(source.frame_paths[:3]):
        shutil.copy(path, root / "data_seq" / "seq1" / f"{i + 1:04d}.jpg")
    np.savetxt(root / "anno" / "seq1.txt", source.ground_truth[:3], delimiter=",", fmt="%.6g")
    return root
