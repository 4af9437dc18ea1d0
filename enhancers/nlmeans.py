"""Non-local means denoising (Buades et al., CVPR 2005) by OpenCV's ``fastNlMeansDenoisingColored``:
the first denoiser, to run after an enhancer in a chain (``zerodce_pp+nlmeans``), since lighting a
night frame amplifies its sensor noise as much as its signal."""

from __future__ import annotations

import cv2
import numpy as np

from enhancers.base import Enhancer
from toolkit.core.errors import ToolkitError
from toolkit.core.registry import ENHANCERS


class NLMeans(Enhancer):
    """Non-local means denoising (OpenCV's fastNlMeansDenoisingColored): the denoiser to chain after an enhancer (zerodce+nlmeans).

    ``h`` filters CIELAB's luma, ``h_color`` its colour; the defaults are OpenCV's (3, 3, 7×7
    patches, 21×21 search window)."""

    peak_bytes_per_pixel = 15  # measured at full resolution (docs/memory.md)

    def __init__(self, h: float = 3.0, h_color: float = 3.0, template_window: int = 7, search_window: int = 21,
                 device: str = "cpu"):
        super().__init__(device)
        for key, value in (("h", h), ("h_color", h_color)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value < 1e4:
                raise ToolkitError(f"nlmeans: {key} must be a number in [0, 10000), got {value!r}")
        for key, value in (("template_window", template_window), ("search_window", search_window)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1 or value % 2 == 0 or value > 255:
                raise ToolkitError(f"nlmeans: {key} must be an odd integer in [1, 255], got {value!r}")
        self.h, self.h_color = float(h), float(h_color)
        self.template_window, self.search_window = template_window, search_window

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        return cv2.fastNlMeansDenoisingColored(np.ascontiguousarray(bgr), None, self.h, self.h_color,
                                               self.template_window, self.search_window)


ENHANCERS.declare("nlmeans", "enhancers.nlmeans:NLMeans")  # described by its docstring
