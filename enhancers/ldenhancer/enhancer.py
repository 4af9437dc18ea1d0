"""LDEnhancer (Yao, Fu et al., 2024): light-distribution suppression for night UAV tracking.

Registered as ``ldenhancer``, in the placement of the authors' tracking test (``SOT_test``, the
enhancer ``LDE``; ``../shared/reference/ldenhancer/README.md`` section 4): the network gets the
crop **in BGR** (the tracker's channel order; it was trained on RGB, and feeding RGB instead moves the
crop by 4–5 grey levels on average), divided by 255, reflect-padded at the bottom and right to a
multiple of 8, and returns x after four curve steps, cut back to size and clamped to [0, 1]. The
authors' code fails where a padded side is not a multiple of 16 (181 rows, 326, 1080, most LIME
images); there the toolkit pads to the next multiple of 16 instead (:func:`model.padded_side`).

The network and the padding are :mod:`enhancers.ldenhancer.model` (the authors' module names, so
their ``model.pth`` = ``snapshots/Epoch66.pth`` loads strictly); the CPU fast path of its curve maps
is :mod:`enhancers.ldenhancer.fast`. Weights: the tag ``ldenhancer.authors`` (declared in
:mod:`enhancers.ldenhancer`) or any file given as ``weights``.

``map_size`` bounds the cost on frames, as for DarkLighter and Zero-DCE: when the long side exceeds
it, the curve maps A come from a bilinearly downscaled copy and are upsampled, and the four curve
steps run at full resolution. None or 0 runs at full resolution, as the authors' code (``toolkit
enhance``'s default); the tracking patches (127–287 px) always do.
"""

from __future__ import annotations

from typing import Optional

import numba
import numpy as np
import torch
import torch.nn.functional as F

from enhancers.base import TRACKING_MAP_SIZE, Enhancer, require_weights
from enhancers.ldenhancer.fast import FastCurves
from enhancers.ldenhancer.model import CURVE_STEPS, LDEnhancerNet, pad
from enhancers.learned import apply_upsampled_maps, quadratic_curve_row, upsample_and_iterate
from toolkit.core.errors import ToolkitError
from toolkit.core.weights import load_weights

__all__ = ["LDEnhancer", "LDEnhancerNet"]

MIN_SIDE = 16  # a bounded copy keeps each side >= 16 px (one token)


@numba.njit(cache=True, nogil=True, inline="always")
def _row_steps(values, curves):  # curves: 12 rows, step i's maps at 3i…3i+2 in BGR order; values: B, G, R rows
    for c in range(3):
        quadratic_curve_row(values[c], curves, c)


@numba.njit(cache=True, parallel=True, nogil=True)
def _upsampled_steps(bgr, maps, rows, cols, out, quantize):  # cached: see upsample_and_iterate
    upsample_and_iterate(_row_steps, bgr, maps, rows, cols, out, quantize)


class LDEnhancer(Enhancer):
    """The authors' network in its tracking placement (its description and tags: :mod:`enhancers.ldenhancer`)."""

    peak_bytes_per_pixel = 514  # measured at full resolution (docs/memory.md)

    learned = True

    def __init__(self, weights: Optional[str] = None, device: str = "cpu",
                 map_size: Optional[int] = TRACKING_MAP_SIZE, fast: bool = True):
        super().__init__(device)
        self.weights = require_weights("ldenhancer", weights)
        if map_size is not None and map_size < 0:
            raise ToolkitError(f"ldenhancer: map_size must be >= 0 (0 = full resolution), got {map_size}")
        self.map_size = map_size or None
        self.model = LDEnhancerNet()
        self.flushed_weights = load_weights(self.model, self.weights)  # weights-only, strict
        self.model.eval().to(device)
        self.fast = FastCurves(self.model).to(device) if fast else None

    # -- the placement --------------------------------------------------------------------------------
    def curves(self, x: torch.Tensor) -> torch.Tensor:
        """The 12 curve maps for ``x`` (N×3×H×W in [0, 1], BGR as the authors feed it), at x's size:
        padded (:func:`model.pad`), estimated, cut back."""
        height, width = x.shape[-2:]
        with torch.inference_mode():
            padded = pad(x)
            a = self.fast(padded) if self.fast is not None else self.model.curves(padded)[0]
            return a[:, :, :height, :width]

    def map_scale(self, height: int, width: int) -> float:
        """The factor (< 1 when bounded) by which the maps' input is downscaled."""
        if not self.map_size or max(height, width) <= self.map_size:
            return 1.0
        return min(1.0, max(self.map_size / max(height, width), MIN_SIDE / min(height, width)))

    def bounded_curves(self, x: torch.Tensor) -> tuple[torch.Tensor, bool]:
        """(maps, upsampled?): at x's size, or from a downscaled copy (not yet upsampled) when bounded."""
        scale = self.map_scale(*x.shape[-2:])
        if scale >= 1.0:
            return self.curves(x), False
        small = F.interpolate(x, scale_factor=scale, mode="bilinear", align_corners=False, antialias=True)
        return self.curves(small), True

    def _fused(self, x: torch.Tensor) -> bool:
        """Whether ``x`` takes the fast path's one pass of tanh and curve steps (CPU, full resolution)."""
        return self.fast is not None and x.device.type == "cpu" and x.dtype == torch.float32 \
            and self.map_scale(*x.shape[-2:]) >= 1.0

    def _enhanced(self, x: torch.Tensor) -> torch.Tensor:
        """x (BGR, [0, 1]) after the four curve steps, clamped."""
        if self._fused(x):
            out = torch.empty_like(x, memory_format=torch.contiguous_format)
            with torch.inference_mode():
                for image, lit in zip(x, out):
                    self.fast.enhanced(pad(image[None]), image.permute(1, 2, 0).numpy(), lit.permute(1, 2, 0).numpy())
            return out
        a, small = self.bounded_curves(x)
        with torch.inference_mode():
            if small:
                a = F.interpolate(a, size=x.shape[-2:], mode="bilinear", align_corners=False)
            return self.model.apply_curves(x, a).clamp_(0, 1)

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        # float32 BGR / 255, as the authors' torch.div(img, 255.) on the float32 crop
        # (a channels-last view of the HWC pixels, the layout of the fast path's maps)
        x = torch.from_numpy(np.ascontiguousarray(bgr)).permute(2, 0, 1)[None].to(self.device, torch.float32) / 255.0
        if torch.device(self.device).type == "cpu" and self.map_scale(*bgr.shape[:2]) < 1.0:
            a, _ = self.bounded_curves(x)  # the steps with the maps upsampled per pixel (never materialised)
            return apply_upsampled_maps(_upsampled_steps, bgr, (a,), np.empty_like(bgr))
        if self._fused(x):
            with torch.inference_mode():
                return self.fast.enhanced(pad(x), np.ascontiguousarray(bgr), np.empty_like(bgr), 255.0)
        with torch.inference_mode():
            out = self._enhanced(x)[0].mul_(255.0).round_().to(torch.uint8)
        return np.ascontiguousarray(out.permute(1, 2, 0).cpu().numpy())

    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        """N×3×H×W float RGB in [0, 1] → same: through the network in BGR, as the authors' crops."""
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ToolkitError(f"enhance_tensor expects N×3×H×W, got {tuple(rgb.shape)}")
        x = rgb.to(self.device, torch.float32).flip(1)
        return self._enhanced(x).flip(1).to(rgb.device, rgb.dtype)

    # -- export ---------------------------------------------------------------------------------------
    #: ONNX outputs (:mod:`enhancers.export`): the clamped image and the 12 curve maps, both RGB order
    export_outputs = ("enhanced", "curves")

    def export_graph(self, dynamic: bool = False) -> torch.nn.Module:
        """``image`` (B×3×H×W RGB/255) → (enhanced, curves) at a static size: the faithful network
        (standard ONNX operators: Conv, ConvTranspose, BatchNormalization, reflect Pad, MatMul, Softmax)."""
        if dynamic:
            raise ToolkitError("ldenhancer: --dynamic-size is not supported: the padding to a multiple of 8 "
                               "(or 16) and the token grid depend on the size; export per --size")
        return _ExportGraph(self.model)

    def __repr__(self) -> str:
        return f"LDEnhancer(weights={self.weights!r}, map_size={self.map_size}, fast={self.fast is not None})"


class _ExportGraph(torch.nn.Module):
    def __init__(self, model: LDEnhancerNet):
        super().__init__()
        self.model = model

    def forward(self, image: torch.Tensor):
        height, width = image.shape[-2:]
        x = image.flip(1)  # the network's BGR
        a = self.model.curves(pad(x))[0][:, :, :height, :width]
        out = self.model.apply_curves(x, a).clamp(0, 1)
        rgb_curves = torch.cat([a[:, 3 * i:3 * i + 3].flip(1) for i in range(CURVE_STEPS)], 1)
        return out.flip(1), rgb_curves
