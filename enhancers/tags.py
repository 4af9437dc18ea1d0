"""What the built-in enhancers' declarations share (torch-free): where the authors' files are
published and under which licence, and the pair of tags a trainable enhancer carries (the
authors' checkpoint and ours).

Each enhancer package's ``__init__`` declares its enhancer with these; the registry reads the
declarations without importing torch (:mod:`toolkit.core.registry`).
"""

from __future__ import annotations

from pathlib import Path

from toolkit.core.paths import SHARED_REFERENCE
from toolkit.core.registry import Tag
from toolkit.core.sources import Source

HERE = Path(__file__).resolve().parent
#: commit-pinned raw files: a release is the exact file (its sha256), fetched from the source, never committed
RAW = "https://raw.githubusercontent.com"
NO_LICENCE = "no licence file in the repository (all rights reserved): fetched from the source, not redistributed"
CC_BY_NC = "CC BY-NC 4.0 (academic research only), per its README"
OURS = "ours: `make weights`, 350 steps on synthdark's seed-1 day frames and lime_lowlight (model card beside it)"


def authors_tag(name: str, authors_file: str, about: str, source: Source) -> Tag:
    """The authors' released checkpoint: fetched into the weights cache, or ../shared's copy here."""
    return Tag({"weights": SHARED_REFERENCE / name / authors_file}, about, source=source)


def authors_and_ours(name: str, authors_file: str, about: str, source: Source) -> dict[str, Tag]:
    """The tags of DarkLighter and Zero-DCE: the authors' checkpoint (the default), and ours, committed."""
    return {"authors": authors_tag(name, authors_file, about, source),
            "synthdark_s350": Tag({"weights": HERE / name / "weights" / f"{name}_synthdark_s350.pth"}, OURS)}


def hand_placed_tag(name: str, file: str, about: str, source: Source) -> Tag:
    """A checkpoint the user downloads by hand (not bundled): the tag names where to put it."""
    return Tag({"weights": HERE / name / "weights" / file}, about, source=source)
