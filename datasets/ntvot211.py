"""NT-VOT211 (ACCV 2024): 211 night-time videos, 211,000 frames, with eight frame-wise attributes.

Where it comes from (github.com/LiuYuML/NT-VOT211): the frames and boxes are the Zenodo record 13768180
that the repository's README links (``NT-VOT211.zip``, unzipped by ``misc/dataloader/NT-VOT211_Unziper.sh``
into a folder ``NT-VOT211``); the frame-wise attributes are ``misc/Other/meta.zip`` of the repository.

The layout, as the benchmark's own pytracking loader (``misc/dataloader/nt_vot_211dataset.py``, dataset
``ntvot211``) reads it, with ``--root`` the folder its ``settings.nt_vot211_path`` names:

- ``GT/<seq>.txt``: one ``x y w h`` box per frame (the loader reads it space-separated; commas or
  tabs work here too);
- ``sequences/<seq>/img_00001.jpg`` ...: the frames, ``img_%05d.jpg`` from 1.

Sequence names are the files' stems, kept exactly: some hold a space (``Gujars_outside the window``)
or a dot (``xju_avenue_1_1.mp4``), as in the loader's list of 211 names. Sequences are discovered from
``GT/*.txt``, and a ``sequences/`` folder without its ``GT`` file is an error.

Frame-wise attributes: ``meta.zip`` holds, under ``deformation/NV-VOT211_/``, one folder per attribute,
``camera_motion``, ``deformation``, ``fast_motion``, ``full_occlusion``, ``low_discriminative`` (the
paper's *distractors*), ``motion_blur``, ``out_of_view`` and ``tiny_target``, each with one file per
sequence: ``<seq>.txt``, or ``<seq>_<attribute>.txt`` for the two annotated by hand
(``full_occlusion``, ``out_of_view``), holding a single line of comma-separated 0/1, one per frame
(211,000 values per attribute). Moved as ``NV-VOT211_/`` into the root (the folder's name as released),
they become each sequence's ``frame_attributes`` under those folder names, and ``toolkit eval
--frame-attributes`` scores the frames each selects. (Outside ``NV-VOT211_/``, ``meta.zip`` repeats
six of them computed by scripts, under ``<attribute>/NV-VOT211/``, and the same for other benchmarks.)

Not found in the benchmark's code: a per-sequence attribute list (the loader points at a
``nt-vot211_attributes.json`` that the repository does not ship), so per-sequence attributes come
from the usual sources (:func:`datasets.attributes.find_attributes`) or are derived; and whether
every ``GT`` file of the Zenodo archive holds a box for every frame (the archive could not be read
here). The loader pairs frame k with row k, as done here, and a count mismatch is an error.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datasets.attributes import find_attributes, read_flag_row
from datasets.base import Dataset, Sequence, read_ground_truth, refuse_unannotated, require_root
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import DATASETS

#: the folder of ``meta.zip`` (at ``deformation/NV-VOT211_/``) that holds the eight frame-wise attributes
FRAME_ATTRIBUTE_FOLDER = "NV-VOT211_"


def frame_attribute_file(folder: Path, seq: str) -> Path:
    """``<attribute>/<seq>.txt``, or ``<attribute>/<seq>_<attribute>.txt`` as the hand-annotated two are named."""
    plain = folder / f"{seq}.txt"
    return plain if plain.is_file() else folder / f"{seq}_{folder.name}.txt"


def read_frame_attributes(folder: Path, ground_truth: dict[str, np.ndarray]) -> dict[str, dict[str, np.ndarray]]:
    """{seq: {attribute: frame mask}} from ``folder/<attribute>/``; every sequence needs every file."""
    attributes = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not attributes:
        raise ToolkitError("no attribute folders (camera_motion/, deformation/ ...)", folder)
    return {seq: {a.name: read_flag_row(frame_attribute_file(a, seq), len(gt)) for a in attributes}
            for seq, gt in ground_truth.items()}


def load_ntvot211(root: str | Path | None = None) -> Dataset:
    """NT-VOT211 (211 night-time videos; GT/<seq>.txt + sequences/<seq>/img_00001.jpg; frame-wise attributes)."""
    root = require_root(root, "ntvot211")
    gt_folder = root / "GT"
    if not gt_folder.is_dir():
        raise ToolkitError("no GT/ folder: not an NT-VOT211 root (expected GT/<seq>.txt and sequences/<seq>/)", root)
    gt_files = sorted(gt_folder.glob("*.txt"))
    if not gt_files:
        raise ToolkitError("no ground-truth files (GT/*.txt)", gt_folder)
    frames = root / "sequences"
    refuse_unannotated(frames, gt_folder, {f.stem for f in gt_files})
    ground_truth = {f.stem: read_ground_truth(f) for f in gt_files}
    attributes = find_attributes(root, list(ground_truth), "ntvot211")
    frame_folder = root / FRAME_ATTRIBUTE_FOLDER
    frame_attributes = read_frame_attributes(frame_folder, ground_truth) if frame_folder.is_dir() else {}
    return Dataset("ntvot211", root, [
        Sequence(seq, gt, frame_dir=frames / seq, attributes=attributes.get(seq, {}),
                 frame_attributes=frame_attributes.get(seq, {})) for seq, gt in ground_truth.items()])


DATASETS.declare("ntvot211", f"{__name__}:load_ntvot211")  # described by its docstring
