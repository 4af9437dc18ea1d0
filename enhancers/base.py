"""The enhancer interface every low-light enhancer implements.

An enhancer maps a uint8 BGR image (H×W×3, any size, as OpenCV reads it) to a uint8 BGR image of the
same size. Trackers that own their crops may instead call :meth:`Enhancer.enhance_tensor` on a
batch (N×3×H×W float RGB in [0, 1], the layout learned enhancers work in) and keep the result on
their device.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from toolkit.core.cores import threads_for_idle_cores
from toolkit.core.errors import ToolkitError
from toolkit.core.memory import MEMORY_VARIABLE, describe_bytes, memory_bound
from toolkit.core.params import Range

#: bytes per pixel of the full-resolution image itself around a call with bounded maps (input,
#: output, the float copies of the fused steps)
FULL_RESOLUTION_BYTES = 16

#: the bounds of a learned enhancer's ``map_size`` (long side of the maps in px; 0 or None: full
#: resolution): past a 16K frame's side a value can only be a typo
MAP_SIZE_RANGE = Range(0, 16384)
#: the long side of the learned enhancers' maps on frames in `run` and `track` (their ``map_size``)
TRACKING_MAP_SIZE = 320


def require_weights(name: str, weights: Optional[str]) -> str:
    """The weights an enhancer is built with. Built by name (``create_enhancer``, every command), it is
    given its tag's file, or the tag's one-line error says how to get it; the class itself looks up no
    default, so its tags have one home, its declaration."""
    if weights is None:
        raise ToolkitError(f"{name}: no weights given; build it by name (its default tag's file) or pass a weights "
                           f"file (--enhancer-weights PATH; --weights in `toolkit enhance`/`export`)")
    return weights


class Enhancer:
    """Base class: subclasses implement ``enhance`` (numpy) and may override ``enhance_tensor``."""

    #: True for enhancers with trained weights (DarkLighter, Zero-DCE); False for LIME, identity.
    learned: bool = False
    #: False for an enhancer that returns its input unchanged (identity): trackers then skip the call
    changes_pixels: bool = True
    #: peak memory of one call per pixel it computes at, in bytes, measured (peak resident set growth
    #: of a call at 1280×720 and 1920×1080 on a fresh process, docs/memory.md); 0: nothing measurable
    peak_bytes_per_pixel: int = 0
    #: whether one built enhancer may serve every sequence of a run: no state carried from one call to
    #: the next (the runner builds each enhancer once per process, and again per sequence where False)
    reusable: bool = True

    def __init__(self, device: str = "cpu"):
        self.device = device

    @property
    def num_parameters(self) -> int:
        """Number of learned parameters (0 for hand-crafted enhancers)."""
        module = getattr(self, "model", None)
        if module is None:
            return 0
        return int(sum(p.numel() for p in module.parameters()))

    @property
    def name(self) -> str:
        from toolkit.core.registry import ENHANCERS

        return ENHANCERS.name_of(type(self)) or type(self).__name__.lower()

    def __call__(self, bgr: np.ndarray) -> np.ndarray:
        """``enhance`` on a checked image that fits the memory bound, on no more threads than the
        machine has idle cores."""
        check_bgr_image(bgr)
        self.check_memory(*bgr.shape[:2])
        with threads_for_idle_cores():
            out = self.enhance(bgr)
        if out.shape != bgr.shape or out.dtype != np.uint8:
            raise AssertionError(
                f"enhancer {self.name} returned {out.dtype} {out.shape} for uint8 {bgr.shape}"
            )
        return out

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def memory_need(self, height: int, width: int) -> int:
        """Bytes one call on a ``height``×``width`` image needs at its peak: the measured bytes per
        pixel over the pixels the network runs at (a copy whose long side is ``map_size``, when the
        enhancer has one that bounds this size), plus the full-resolution image around it."""
        map_size = getattr(self, "map_size", None)
        if not map_size or max(height, width) <= map_size:
            return int(self.peak_bytes_per_pixel * height * width)
        scale = map_size / max(height, width)
        return int(self.peak_bytes_per_pixel * height * width * scale * scale + FULL_RESOLUTION_BYTES * height * width)

    def check_memory(self, height: int, width: int) -> None:
        """One line, before any allocation, when the call would need more than the memory bound."""
        need, bound = self.memory_need(height, width), memory_bound()
        if bound and need > bound:
            raise ToolkitError(f"{self.name}: a {width}×{height} image needs about {describe_bytes(need)} "
                               f"({self.peak_bytes_per_pixel} bytes per pixel, measured), over the bound of "
                               f"{describe_bytes(bound)} ({MEMORY_VARIABLE} or `toolkit enhance --memory-limit`; "
                               f"--map-size N bounds the maps)")

    def enhance_tensor(self, rgb: Any) -> Any:
        """Batched path: N×3×H×W float RGB in [0, 1] → same shape and device.

        The default goes through :meth:`enhance` image by image (uint8 round trip); learned
        enhancers override it to stay on the tensor's device.
        """
        import torch

        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ToolkitError(f"enhance_tensor expects N×3×H×W, got {tuple(rgb.shape)}")
        images = (rgb.detach().clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()
        out = np.stack([self(np.ascontiguousarray(img[..., ::-1]))[..., ::-1] for img in images])
        return torch.from_numpy(np.ascontiguousarray(out)).permute(0, 3, 1, 2).to(rgb.device, rgb.dtype) / 255.0

    def __repr__(self) -> str:
        return f"{type(self).__name__}(device={self.device!r})"


def check_bgr_image(image: np.ndarray) -> None:
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
        got = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise ToolkitError(f"enhancers take a uint8 H×W×3 BGR image, got {got}")
