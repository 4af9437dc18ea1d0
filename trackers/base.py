"""The tracker interface: ``init(frame, box)`` then ``track(frame) -> box`` for every later frame.

Frames are uint8 BGR images as OpenCV reads them; boxes are ``(x, y, w, h)`` in 0-based float
pixels, top-left corner plus size. A tracker that crops its own template and search patches sets
``supports_patch = True`` and applies ``self.enhancer`` to those patches (the DarkLighter paper's
placement); the runner then leaves the frames alone.
"""

from __future__ import annotations

from typing import Optional, Sequence

import numpy as np

Box = tuple[float, float, float, float]


class Tracker:
    """Base class for single-object trackers."""

    #: True if the tracker can enhance its own template/search crops (``--mode patch``).
    supports_patch: bool = False
    #: False if the same sequence can give other boxes depending on what the process ran before.
    deterministic: bool = True

    def __init__(self) -> None:
        self.enhancer = None  # set by the runner in patch mode

    @property
    def name(self) -> str:
        return getattr(type(self), "registered_name", type(self).__name__.lower())

    def init(self, frame: np.ndarray, box: Sequence[float]) -> None:
        raise NotImplementedError

    def track(self, frame: np.ndarray) -> Box:
        raise NotImplementedError

    def set_enhancer(self, enhancer: Optional[object]) -> None:
        self.enhancer = enhancer
