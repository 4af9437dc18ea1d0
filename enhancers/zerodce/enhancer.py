"""Zero-DCE (Guo et al., CVPR 2020): DCE-Net estimates 8 RGB curve maps, x ← x + r_i·(x² − x).

Registered as ``zerodce``; the network is the authors' (``e_conv1`` … ``e_conv7``), so their
``Epoch99.pth`` loads with ``strict=True``. Seven 3×3 convolutions of 32 channels with ReLU,
``e_conv5`` on [x3, x4], ``e_conv6`` on [x2, x5], ``e_conv7`` 64→24 on [x1, x6] with tanh
(``../shared/reference/README.md`` Part C). Weights: its tags ``zerodce.authors`` (the default) and
``zerodce.synthdark_s350``, declared in its package, or any file given as ``weights``.
"""

from __future__ import annotations

from typing import Optional

import numba
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from enhancers.learned import LearnedEnhancer, apply_upsampled_maps, quadratic_curve_row, upsample_and_iterate

ITERATIONS = 8


@numba.njit(cache=True, nogil=True, inline="always")
def _row_steps(values, curves):  # curves: 24 rows, iteration i's R, G, B at 3i…3i+2; values: B, G, R rows
    for c in range(3):
        quadratic_curve_row(values[c], curves, 2 - c)  # BGR channel c is RGB channel 2 − c


@numba.njit(cache=True, parallel=True, nogil=True)
def _upsampled_steps(bgr, maps, rows, cols, out, quantize):  # cached: see upsample_and_iterate
    upsample_and_iterate(_row_steps, bgr, maps, rows, cols, out, quantize)


class DCENet(nn.Module):
    def __init__(self, width: int = 32):
        super().__init__()
        self.e_conv1 = nn.Conv2d(3, width, 3, 1, 1)
        self.e_conv2 = nn.Conv2d(width, width, 3, 1, 1)
        self.e_conv3 = nn.Conv2d(width, width, 3, 1, 1)
        self.e_conv4 = nn.Conv2d(width, width, 3, 1, 1)
        self.e_conv5 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv6 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv7 = nn.Conv2d(2 * width, 3 * ITERATIONS, 3, 1, 1)

    map_outputs = ("e_conv7",)
    map_names = ("curves",)

    def conv_graph(self) -> list:
        """The layers as ``(name, conv, inputs, activation)`` for :class:`enhancers.learned.FastConvGraph`."""
        return [("e_conv1", self.e_conv1, ["x"], "relu"), ("e_conv2", self.e_conv2, ["e_conv1"], "relu"),
                ("e_conv3", self.e_conv3, ["e_conv2"], "relu"), ("e_conv4", self.e_conv4, ["e_conv3"], "relu"),
                ("e_conv5", self.e_conv5, ["e_conv3", "e_conv4"], "relu"),
                ("e_conv6", self.e_conv6, ["e_conv2", "e_conv5"], "relu"),
                ("e_conv7", self.e_conv7, ["e_conv1", "e_conv6"], "tanh")]

    @staticmethod
    def maps_from_outputs(curves: torch.Tensor) -> tuple[torch.Tensor]:
        return (curves,)

    def maps(self, x: torch.Tensor) -> tuple[torch.Tensor]:
        """The 24 curve maps tanh(conv7): iteration i uses channels 3i…3i+2 (R, G, B)."""
        x1 = F.relu(self.e_conv1(x))
        x2 = F.relu(self.e_conv2(x1))
        x3 = F.relu(self.e_conv3(x2))
        x4 = F.relu(self.e_conv4(x3))
        x5 = F.relu(self.e_conv5(torch.cat([x3, x4], 1)))
        x6 = F.relu(self.e_conv6(torch.cat([x2, x5], 1)))
        return (torch.tanh(self.e_conv7(torch.cat([x1, x6], 1))),)

    @staticmethod
    def apply_maps(x: torch.Tensor, curves: torch.Tensor, halfway: Optional[list] = None) -> torch.Tensor:
        for i in range(ITERATIONS):
            x = x + curves[:, 3 * i:3 * i + 3] * (torch.pow(x, 2) - x)
            if halfway is not None and i == ITERATIONS // 2 - 1:
                halfway.append(x)
        return x

    @staticmethod
    def apply_maps_bgr(bgr: np.ndarray, maps: tuple[torch.Tensor], out: np.ndarray) -> np.ndarray:
        """The eight curve steps on uint8 BGR ``bgr`` with low-resolution curve maps upsampled
        bilinearly on the fly, clamped to [0, 1]; into ``out`` (H×W×3 BGR: uint8 ×255 rounded, or
        float32). Equals ``upsample_maps`` + ``apply_maps`` up to float rounding."""
        return apply_upsampled_maps(_upsampled_steps, bgr, maps, out)

    def forward(self, x: torch.Tensor):
        """(image after 4 iterations, final image, curve maps), as the authors' forward; not clamped."""
        (curves,) = self.maps(x)
        halfway: list = []
        out = self.apply_maps(x, curves, halfway)
        return halfway[0], out, curves


class ZeroDCE(LearnedEnhancer):
    """DCE-Net's 8 curve maps applied to the image (its description and tags: :mod:`enhancers.zerodce`)."""

    peak_bytes_per_pixel = 870  # measured at full resolution (docs/memory.md)

    model_class = DCENet
