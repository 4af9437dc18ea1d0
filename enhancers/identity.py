"""The identity enhancer: the no-enhancement baseline every gain is measured against."""

from __future__ import annotations

import numpy as np

from enhancers.base import Enhancer
from toolkit.core.registry import ENHANCERS


class Identity(Enhancer):
    """No enhancement (the baseline run of every tracker)."""

    changes_pixels = False

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        return bgr

    def enhance_tensor(self, rgb):
        return rgb


ENHANCERS.declare("identity", "enhancers.identity:Identity")  # described by its docstring
