"""ME-Net of DarkLighter (Ye et al., IROS 2021) exactly as the authors released it, and its loading.

conv1 3→32, conv2 32→32, conv3/conv4/conv5 64→32 on the concatenations [1,2], [2,3], [3,4]; all 3×3,
stride 1, padding 1, ReLU. Two heads 64→8 on [4,5] with tanh: gain maps E_i = 1 + tanh(conv7) and
noise maps N_i = tanh(conv8). Eight iterations S_i = (S_{i−1} − N_i)·E_i on the RGB/255 input, one
map per iteration shared by R, G and B. Module and key names (``e_conv1`` … ``e_conv5``, ``e_conv7``,
``e_conv8``; no ``e_conv6``) are the authors', so their ``Epoch193.pth`` loads with ``strict=True``.
"""

from __future__ import annotations

import numba
import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from enhancers.learned import apply_upsampled_maps, upsample_and_iterate

ITERATIONS = 8


@numba.njit(cache=True, nogil=True)
def _apply_nhwc(x, gains, noise):  # x B×C×H×W; maps B×H×W×8: S ← (S − N_i)·E_i, as apply_maps
    for b in range(x.shape[0]):
        for c in range(x.shape[1]):
            for i in range(x.shape[2]):
                for j in range(x.shape[3]):
                    v = x[b, c, i, j]
                    for k in range(gains.shape[3]):
                        v = (v - noise[b, i, j, k]) * gains[b, i, j, k]
                    x[b, c, i, j] = v


@numba.njit(cache=True, nogil=True, inline="always")
def _row_steps(values, maps):  # maps: 8 gain then 8 noise rows, shared by B, G, R; values: 3 rows
    half = maps.shape[0] // 2
    for c in range(3):
        v = values[c]
        for k in range(half):
            gain, noise = maps[k], maps[half + k]
            for j in range(v.shape[0]):
                v[j] = (v[j] - noise[j]) * gain[j]


@numba.njit(cache=True, parallel=True, nogil=True)
def _upsampled_steps(bgr, maps, rows, cols, out, quantize):  # cached: see upsample_and_iterate
    upsample_and_iterate(_row_steps, bgr, maps, rows, cols, out, quantize)


class MENet(nn.Module):
    def __init__(self, width: int = 32):
        super().__init__()
        self.e_conv1 = nn.Conv2d(3, width, 3, 1, 1)
        self.e_conv2 = nn.Conv2d(width, width, 3, 1, 1)
        self.e_conv3 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv4 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv5 = nn.Conv2d(2 * width, width, 3, 1, 1)
        self.e_conv7 = nn.Conv2d(2 * width, ITERATIONS, 3, 1, 1)
        self.e_conv8 = nn.Conv2d(2 * width, ITERATIONS, 3, 1, 1)

    map_outputs = ("e_conv7", "e_conv8")
    map_names = ("gains", "noise")

    def conv_graph(self) -> list:
        """The layers as ``(name, conv, inputs, activation)`` for :class:`enhancers.learned.FastConvGraph`."""
        return [("e_conv1", self.e_conv1, ["x"], "relu"), ("e_conv2", self.e_conv2, ["e_conv1"], "relu"),
                ("e_conv3", self.e_conv3, ["e_conv1", "e_conv2"], "relu"),
                ("e_conv4", self.e_conv4, ["e_conv2", "e_conv3"], "relu"),
                ("e_conv5", self.e_conv5, ["e_conv3", "e_conv4"], "relu"),
                ("e_conv7", self.e_conv7, ["e_conv4", "e_conv5"], "tanh"),
                ("e_conv8", self.e_conv8, ["e_conv4", "e_conv5"], "tanh")]

    @staticmethod
    def maps_from_outputs(gain_tanh: torch.Tensor, noise: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return 1 + gain_tanh, noise

    def maps(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Gain maps E = 1 + tanh(·) and noise maps N = tanh(·), each B×8×H×W."""
        x1 = F.relu(self.e_conv1(x))
        x2 = F.relu(self.e_conv2(x1))
        x3 = F.relu(self.e_conv3(torch.cat([x1, x2], 1)))
        x4 = F.relu(self.e_conv4(torch.cat([x2, x3], 1)))
        x5 = F.relu(self.e_conv5(torch.cat([x3, x4], 1)))
        head = torch.cat([x4, x5], 1)
        return 1 + torch.tanh(self.e_conv7(head)), torch.tanh(self.e_conv8(head))

    @staticmethod
    def apply_maps(x: torch.Tensor, gains: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        for i in range(ITERATIONS):
            x = (x - noise[:, i:i + 1]) * gains[:, i:i + 1]
        return x

    @staticmethod
    def apply_maps_(x: torch.Tensor, gains: torch.Tensor, noise: torch.Tensor) -> torch.Tensor:
        """``apply_maps`` in place on ``x`` (inference only; the same operations, bit-identical).

        Channels-last maps (B×H×W×8 in memory, as the fast path upsamples them) go through one numba
        pass per pixel instead of 16 strided tensor sweeps."""
        if (x.device.type == "cpu" and x.is_contiguous() and x.dtype == gains.dtype == noise.dtype == torch.float32
                and gains.is_contiguous(memory_format=torch.channels_last)
                and noise.is_contiguous(memory_format=torch.channels_last)):
            _apply_nhwc(x.numpy(), gains.permute(0, 2, 3, 1).numpy(), noise.permute(0, 2, 3, 1).numpy())
            return x
        for i in range(ITERATIONS):
            x.sub_(noise[:, i:i + 1]).mul_(gains[:, i:i + 1])
        return x

    @staticmethod
    def apply_maps_bgr(bgr: np.ndarray, maps: tuple[torch.Tensor, torch.Tensor], out: np.ndarray) -> np.ndarray:
        """The eight steps on uint8 BGR ``bgr`` with low-resolution ``(gains, noise)`` upsampled
        bilinearly on the fly, clamped to [0, 1]; into ``out`` (H×W×3 BGR: uint8 ×255 rounded, or
        float32). Equals ``upsample_maps`` + ``apply_maps`` up to float rounding."""
        return apply_upsampled_maps(_upsampled_steps, bgr, maps, out)

    def forward(self, x: torch.Tensor):
        """(enhanced image, gain maps, noise maps); the image is not clamped, as the authors'."""
        gains, noise = self.maps(x)
        return self.apply_maps(x, gains, noise), gains, noise
