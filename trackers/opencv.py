"""OpenCV's classical trackers (opencv-contrib): CSRT, KCF, MOSSE and MIL.

The non-legacy ``cv2.Tracker*`` API is used where OpenCV 5 still has it (CSRT, KCF, MIL); MOSSE only
exists in ``cv2.legacy``. These trackers take whole frames, so enhancement reaches them through the
runner's ``roi`` or ``frame`` mode. When OpenCV reports a lost target the previous box is kept,
which is what the OPE protocol scores (the tracker is never re-initialised).
"""

from __future__ import annotations

from typing import Callable, Sequence

import cv2
import numpy as np

from toolkit.core.errors import ToolkitError, first_line
from toolkit.core.registry import TRACKERS
from trackers.base import Box, Tracker


class OpenCVTracker(Tracker):
    """Adapter from an OpenCV tracker object to the toolkit's Tracker interface."""

    legacy: bool = False

    def __init__(self) -> None:
        super().__init__()
        self._impl = None
        self._last: Box | None = None

    def _create(self):  # pragma: no cover - overridden
        raise NotImplementedError

    def init(self, frame: np.ndarray, box: Sequence[float]) -> None:
        x, y, w, h = (float(v) for v in box)
        if not (np.isfinite([x, y, w, h]).all() and w > 0 and h > 0):
            raise ToolkitError(f"{self.name}: cannot initialise on box {box!r} (needs finite w, h > 0)")
        self._impl = self._create()
        rect = (x, y, w, h) if self.legacy else tuple(int(round(v)) for v in (x, y, w, h))
        try:
            self._impl.init(frame, rect)
        except cv2.error as exc:  # OpenCV asserts on boxes it cannot crop (e.g. partly outside the frame)
            raise ToolkitError(f"{self.name}: OpenCV cannot initialise on box {x:g},{y:g},{w:g},{h:g} in a "
                               f"{frame.shape[1]}×{frame.shape[0]} frame ({_first_line(exc)})") from None
        self._last = (x, y, w, h)

    def track(self, frame: np.ndarray) -> Box:
        if self._impl is None:
            raise ToolkitError(f"{self.name}: track() called before init()")
        try:
            ok, rect = self._impl.update(frame)
        except cv2.error as exc:
            raise ToolkitError(f"{self.name}: OpenCV failed to track from box {self._last} ({_first_line(exc)})") from None
        if ok:
            self._last = tuple(float(v) for v in rect)
        return self._last


def _first_line(exc: Exception) -> str:
    """OpenCV's message without its source path: '(-215:Assertion failed) 0 <= roi.x ...'."""
    return first_line(exc, limit=None).split(" error: ", 1)[-1][:160]


def _opencv_tracker(name: str, create: Callable[[], object], description: str, legacy: bool = False):
    """OpenCV's ``name`` tracker behind :class:`OpenCVTracker`, declared under ``name``; its docstring
    is its description (``toolkit list``)."""
    cls = type(f"{name.upper()}Tracker", (OpenCVTracker,), {
        "__doc__": description, "legacy": legacy, "_create": staticmethod(create)})
    cls.__module__ = __name__
    cls.__qualname__ = cls.__name__
    TRACKERS.declare(name, f"{__name__}:{cls.__name__}")
    return cls


CSRTTracker = _opencv_tracker(
    "csrt", cv2.TrackerCSRT.create, "OpenCV CSRT (discriminative correlation filter with channel and spatial reliability).")
KCFTracker = _opencv_tracker("kcf", cv2.TrackerKCF.create, "OpenCV KCF (kernelized correlation filter).")
MILTracker = _opencv_tracker("mil", cv2.TrackerMIL.create,
                             "OpenCV MIL (multiple-instance learning; not deterministic across sequence order).")
# OpenCV's MIL samples from a static RNG that neither cv2.setRNGSeed nor a new tracker resets: the same
# sequence tracked twice in one process gives different boxes (measured). Results are reproducible
# for the same process history only, so --workers N can differ from --workers 1 for MIL.
MILTracker.deterministic = False
MOSSETracker = _opencv_tracker("mosse", cv2.legacy.TrackerMOSSE_create,
                               "OpenCV MOSSE (minimum output sum of squared error filter; cv2.legacy).", legacy=True)
