"""EnlightenGAN (Jiang et al., IEEE TIP 2021) as an enhancer: the authors' generator and test pipeline.

Registered as ``enlightengan``. The network and the pre/post-processing are in
:mod:`enhancers.enlightengan.model` (bit-faithful to VITA-Group/EnlightenGAN's predict command); the
CPU inference path in :mod:`enhancers.enlightengan.fast`. Weights: the authors' ``200_net_G_A.pth``
(``module.``-prefixed keys, no ``num_batches_tracked``), or any file with the same tensors.

``align_corners`` (default True) is the bilinear upsampling of the decoder: the authors' pinned torch
0.3.1 aligned corners; the same code on torch >= 0.4 does not (``align_corners=False``), and the two
give outputs up to 93 grey levels apart (``../shared/reference/enlightengan/README.md`` 3.1).

``map_size`` bounds the cost on frames: when the long side exceeds it, the generator runs on a
bilinearly downscaled copy and its residual r (conv10's output) is upsampled and applied at full
resolution, out = x + A · up(r), with the full-resolution attention map A. None or 0 runs at full
resolution, as the authors' code (what ``toolkit enhance`` does by default).

Its tag ``enlightengan.authors`` (the default) is the authors' file at
``enhancers/enlightengan/weights/200_net_G_A.pth``, where a download is put: it is not bundled.
"""

from __future__ import annotations

import os
from typing import Annotated, Optional

import numpy as np
import torch
import torch.nn.functional as F

from enhancers.base import MAP_SIZE_RANGE, TRACKING_MAP_SIZE, Enhancer, require_weights
from enhancers.enlightengan.fast import FastGenerator, onednn_available
from enhancers.enlightengan.model import (MACS_PER_PIXEL, EnlightenGANGenerator, attention_map, network_input,
                                          saved_image, upsample)
from toolkit.core.weights import load_state, read_state_dict
from toolkit.core.errors import ToolkitError

__all__ = ["EnlightenGAN", "EnlightenGANGenerator", "load_generator"]

AUTHORS_FILE = "200_net_G_A.pth"
MIN_SIDE = 16  # a bounded copy keeps each side >= 16 px (one padding multiple)


def load_generator(model: torch.nn.Module, path: str | os.PathLike) -> int:
    """Load a ``200_net_G_A.pth``-layout file strictly into ``model``; returns how many |w| < 1e-30
    were flushed to zero. ``module.`` prefixes and ``num_batches_tracked`` buffers are optional (the
    authors' torch 0.3.1 file has the first and not the second); any float dtype is cast to float32."""
    return load_state(model, read_state_dict(path), path, optional=("num_batches_tracked",),
                      fits=f"an EnlightenGAN generator ({AUTHORS_FILE} layout)")


class EnlightenGAN(Enhancer):
    """The authors' generator and test pipeline (its description and tags: :mod:`enhancers.enlightengan`)."""

    peak_bytes_per_pixel = 1151  # measured at full resolution (docs/memory.md)

    learned = True

    def __init__(self, weights: Optional[str] = None, device: str = "cpu",
                 map_size: Annotated[Optional[int], MAP_SIZE_RANGE] = TRACKING_MAP_SIZE,
                 align_corners: bool = True, fast: bool = True):
        super().__init__(device)
        self.weights = require_weights("enlightengan", weights)
        if map_size is not None and map_size < 0:
            raise ToolkitError(f"enlightengan: map_size must be >= 0 (0 = full resolution), got {map_size}")
        self.map_size = map_size or None
        self.align_corners = bool(align_corners)
        self.model = EnlightenGANGenerator(self.align_corners)
        self.flushed_weights = load_generator(self.model, self.weights)
        self.model.eval().to(device)
        use_fast = fast and torch.device(device).type == "cpu" and onednn_available()
        self.fast = FastGenerator(self.model) if use_fast else None

    @property
    def macs_per_pixel(self) -> int:
        return MACS_PER_PIXEL

    def generator(self, x: torch.Tensor, attention: torch.Tensor, debug: Optional[dict] = None):
        """(output, latent) of the generator: the fast path where it runs, else the faithful module."""
        with torch.inference_mode():
            if self.fast is not None and x.dtype == torch.float32:
                return self.fast(x, attention, debug)
            return self.model(x, attention, debug)

    def predict(self, rgb: np.ndarray) -> tuple[np.ndarray, torch.Tensor, torch.Tensor]:
        """The authors' predict on one uint8 H×W×3 RGB image at full size: (saved RGB uint8, raw
        output 1×3×H'×W', latent). H'×W' is H×W except for W > 2200 with an odd side (1 px less)."""
        x, attention = network_input(torch.from_numpy(np.ascontiguousarray(rgb)).permute(2, 0, 1)[None].to(self.device))
        output, latent = self.generator(x, attention)
        return saved_image(output), output, latent

    def map_scale(self, height: int, width: int) -> float:
        """The factor (< 1 when bounded) by which the generator's input is downscaled."""
        if not self.map_size or max(height, width) <= self.map_size:
            return 1.0
        return max(self.map_size / max(height, width), MIN_SIDE / min(height, width))

    def _output(self, x: torch.Tensor) -> torch.Tensor:
        """Generator output for x (N×3×H×W in [−1, 1]) at x's size, bounded by ``map_size``."""
        height, width = x.shape[-2:]
        attention = attention_map(x)
        scale = self.map_scale(height, width)
        if scale >= 1.0:
            output, _ = self.generator(x, attention)
        else:
            small = F.interpolate(x, scale_factor=scale, mode="bilinear", align_corners=False, antialias=True)
            debug: dict = {}
            self.generator(small, attention_map(small), debug)
            r = debug["r"]
            if r.shape[-1] * 2 <= small.shape[-1]:  # the generator halved the copy (W > 2200)
                r = upsample(r, self.align_corners)
            r = F.interpolate(r, size=(height, width), mode="bilinear", align_corners=False)
            output = x + attention * r
        if output.shape[-2:] != x.shape[-2:]:
            # W > 2200 with an odd side: the authors' output is 1 px short; repeat the last row/column
            output = F.pad(output, (0, width - output.shape[-1], 0, height - output.shape[-2]), mode="replicate")
        return output

    def enhance(self, bgr: np.ndarray) -> np.ndarray:
        rgb = torch.from_numpy(np.ascontiguousarray(bgr[:, :, ::-1])).permute(2, 0, 1)[None].to(self.device)
        x, _ = network_input(rgb)
        with torch.inference_mode():
            out = saved_image(self._output(x))
        return np.ascontiguousarray(out[:, :, ::-1])

    def enhance_tensor(self, rgb: torch.Tensor) -> torch.Tensor:
        """N×3×H×W float RGB in [0, 1] → same, batched through the generator: (output + 1)/2, clamped."""
        if rgb.ndim != 4 or rgb.shape[1] != 3:
            raise ToolkitError(f"enhance_tensor expects N×3×H×W, got {tuple(rgb.shape)}")
        with torch.inference_mode():
            x = rgb.to(self.device, torch.float32).sub(0.5).div(0.5)  # Normalize(0.5, 0.5), as the authors
            out = self._output(x)
            return out.add(1).div(2).clamp_(0, 1).to(rgb.device, rgb.dtype)

    #: ONNX outputs (:mod:`enhancers.export`): the image, and the residual A·r at the input's size
    export_outputs = ("enhanced", "latent")

    def export_graph(self, dynamic: bool = False) -> torch.nn.Module:
        """``image`` (B×3×H×W RGB/255) → (enhanced = (output + 1)/2 clamped to [0, 1], latent), standard
        ONNX operators (Conv, LeakyRelu, BatchNormalization, MaxPool, Resize, reflect Pad)."""
        if dynamic:
            raise ToolkitError("enlightengan: --dynamic-size is not supported: the reflection padding to a "
                               "multiple of 16 and the >2200 px halving depend on the size; export per --size")
        return _ExportGraph(self.model)

    def __repr__(self) -> str:
        return (f"EnlightenGAN(weights={self.weights!r}, map_size={self.map_size}, "
                f"align_corners={self.align_corners}, fast={self.fast is not None})")


class _ExportGraph(torch.nn.Module):
    def __init__(self, model: torch.nn.Module):
        super().__init__()
        self.model = model

    def forward(self, image: torch.Tensor):
        x = image.sub(0.5).div(0.5)
        output, latent = self.model(x, attention_map(x))
        return output.add(1).div(2).clamp(0, 1), latent
