"""What HighlightNet and Zero-DCE++ share: the Enhancer of a network run in the tracking placement of
LDEnhancer's ``SOT_test`` harness, the only tracking code that runs them.

There the tracker's crop, float32 1×3×H×W **BGR** in 0…255, is divided by 255, enhanced, clamped to
[0, 1] and multiplied by 255; the float crop replaces the tracker's (``../shared/reference/
highlightnet/README.md`` §4, ``zerodce_pp/README.md`` §4). So the network is fed BGR here
(``channels="bgr"``, the default), although both were trained on RGB (their image scripts read
with PIL): ``channels="rgb"`` feeds it as the image scripts do. A subclass names its faithful module
(``model_class``, the authors' keys, loaded strictly and weights-only by
:func:`toolkit.core.weights.load_weights`), its ``placement`` function (the authors' ``enhance``
before the clamp) and its CPU fast path (``fast_class``); ``enhance`` (uint8 BGR frames and windows:
``frame`` and ``roi`` modes, ``toolkit enhance``) and ``enhance_tensor`` (the trackers' crops:
``patch`` mode) both go through :meth:`PlacementEnhancer.network_output`.
"""

from __future__ import annotations

from typing import Callable, Optional

import numba
import numpy as np
import torch

from enhancers.base import Enhancer, require_weights
from toolkit.core.errors import ToolkitError
from toolkit.core.weights import load_weights

#: the channel order the network is fed: the tracking placement's (bgr) or the image scripts' (rgb)
CHANNELS = ("bgr", "rgb")


@numba.njit(cache=True, parallel=True, nogil=True)
def _planes(bgr, flip, out):
    # uint8 H×W×3 BGR → float32 3×H×W /255 (float32 division, as torch.div(img, 255.)), RGB if flip
    for i in numba.prange(bgr.shape[0]):
        for c in range(3):
            k = 2 - c if flip else c
            for j in range(bgr.shape[1]):
                out[k, i, j] = np.float32(bgr[i, j, c]) / np.float32(255)


@numba.njit(cache=True, parallel=True, nogil=True)
def _saved(planes, flip, out):
    # float32 3×H×W → uint8 H×W×3 BGR: clamp to [0, 1], ×255 in float32 (the pipeline's crop), rounded
    for i in numba.prange(out.shape[0]):
        for c in range(3):
            k = 2 - c if flip else c
            for j in range(out.shape[1]):
                v = min(max(planes[k, i, j], np.float32(0)), np.float32(1))
                out[i, j, c] = np.rint(v * np.float32(255))


class PlacementEnhancer(Enhancer):
    """A faithful module, its fast path, and the tracking placement's channel order (see the module)."""

    learned = True
    model_class: type[torch.nn.Module]
    #: the authors' ``enhance`` before its clamp: (module, N×3×H×W in the fed order) → same size
    placement: Callable
    fast_class: Optional[type] = None

    def __init__(self, weights: Optional[str] = None, device: str = "cpu", fast: bool = True,
                 channels: str = "bgr"):
        super().__init__(device)
        if channels not in CHANNELS:
            raise ToolkitError(f"{self.name}: channels must be one of {', '.join(CHANNELS)}, got {channels!r}")
        self.channels = channels
        self.weights = require_weights(self.name, weights)
        self.model = self.model_class()
        self.flushed_weights = load_weights(self.model, self.weights)  # strict, weights-only
        self.model.eval().to(device)
        use_fast = fast and self.fast_class is not None and torch.device(device).type == "cpu"
        self.fast = self.fast_class(self.model) if use_fast else None

    def network_output(self, x: torch.Tensor) -> torch.Tensor:
        """The enhanced crops before the clamp: ``x`` N×3×H×W in [0, 1] in the fed channel order;
        the fast path's where there is one, else the faithful module's."""
        if x.ndim != 4 or x.shape[1] != 3 or 0 in x.shape:
            raise ToolkitError(f"{self.name}: expects N×3×H×W images with H, W >= 1, got {tuple(x.shape)}")
        with torch.inference_mode():
            if self.fast is not None:
                return self.fast(x)
            return type(self).placement(self.model, x)

    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        x = rgb.to(self.device, torch.float32)
        fed = x.flip(1) if self.channels == "bgr" else x
        out = self.network_output(fed).clamp(0, 1)
        return (out.flip(1) if self.channels == "bgr" else out).to(rgb.device, rgb.dtype)

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        if 0 in bgr.shape:
            raise ToolkitError(f"{self.name}: cannot enhance an empty image {bgr.shape}")
        flip = self.channels == "rgb"
        planes = np.empty((3, *bgr.shape[:2]), np.float32)
        _planes(bgr, flip, planes)
        out = self.network_output(torch.from_numpy(planes)[None].to(self.device))[0]
        saved = np.empty_like(bgr)
        _saved(np.ascontiguousarray(out.cpu().numpy()), flip, saved)
        return saved

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(weights={self.weights!r}, channels={self.channels!r}, "
                f"fast={self.fast is not None})")
