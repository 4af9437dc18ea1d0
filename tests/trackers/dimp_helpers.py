"""Stand-in DiMPnet checkpoints and golden frames for the dimp50 / prdimp50 tests.

The weights are regenerated bit for bit by ``../shared/reference/dimp/make_weights.py`` (numpy
only) into a scratch folder and checked against the README's sha256; nothing is committed.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np

SHA256 = {"dimp50": "4b50bc789b74fa75e0a8ff662218ba57c518b768a2aa7dd76ebd7ca8012a24c0",
          "prdimp50": "6f7c7e8a2919ba8d178156a3cc8c6a3f0d1b5ba98f2f86103c06df77186737fa"}


def _make_weights_module(reference: Path):
    spec = importlib.util.spec_from_file_location("dimp_make_weights", reference / "make_weights.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def standin_state_dict(reference: Path, variant: str) -> dict:
    """{key: np.ndarray} of the stand-in weights; raises if the regeneration does not hash as documented."""
    mw = _make_weights_module(reference)
    layout = json.loads((reference / "state_dict_layout.json").read_text())
    weights = mw.make_weights([(e["key"], e["shape"]) for e in layout[variant]], seed=0)
    digest = mw.state_dict_sha256(weights)
    if digest != SHA256[variant]:
        raise AssertionError(f"{variant} stand-in weights hash {digest}, expected {SHA256[variant]}")
    return weights


def write_checkpoint(reference: Path, variant: str, folder: Path, wrap: bool = True) -> Path:
    """Write the stand-in weights as pytracking's {'net': state_dict} (or bare) .pth under ``folder``."""
    import torch

    state = {k: torch.from_numpy(v) for k, v in standin_state_dict(reference, variant).items()}
    path = folder / f"{variant}_standin{'' if wrap else '_bare'}.pth"
    tmp = path.with_suffix(".tmp")
    torch.save({"net": state, "net_type": variant} if wrap else state, tmp)
    tmp.replace(path)
    return path


def read_frames(data: Path, frames: list[str]) -> list[np.ndarray]:
    import cv2

    return [cv2.imread(str(data / f)) for f in frames]
