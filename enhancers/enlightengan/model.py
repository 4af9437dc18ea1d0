"""The EnlightenGAN generator as the authors wrote it, with their test-time pre- and post-processing.

Jiang et al., "EnlightenGAN: Deep Light Enhancement without Paired Supervision", IEEE TIP 30 (2021);
code VITA-Group/EnlightenGAN @ b0349848, models/networks.py ``Unet_resize_conv`` with the options of
their predict command (``--self_attention --times_residual --skip 1 --use_norm 1``, no ``--tanh``).
Every fact below is from ``../shared/reference/enlightengan/README.md`` (sections 2–5):

* input x = (u/255 − 0.5)/0.5 in float32, RGB; attention A = 1 − BT.601 luma of (x + 1)/2;
* inputs wider than 2200 px are halved by 2×2 average pooling (x and A), the output upsampled back;
* x and A are reflection-padded to multiples of 16 (the extra pixel of an odd total goes last);
* a U-Net of 3×3 conv → LeakyReLU(0.2) → BatchNorm blocks (BN *after* the activation), max pooling
  down, bilinear ×2 + plain conv up, skips c1…c4 and the bottleneck weighted by max-pooled A;
* output = x + A · conv10(c9), not clamped; saved as ((v + 1)/2 · 255) clipped and *truncated*.

The parameter names are the authors' (``conv1_1`` … ``conv10``, ``bn1_1`` … ``bn9_1``), so their
``200_net_G_A.pth`` loads with ``strict=True`` once its ``module.`` prefix is stripped.
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from toolkit.core.errors import ToolkitError

#: (name, in, out) of every 3×3 conv followed by LeakyReLU and BatchNorm, in the authors' order
BLOCKS = [("1_1", 4, 32), ("1_2", 32, 32), ("2_1", 32, 64), ("2_2", 64, 64), ("3_1", 64, 128),
          ("3_2", 128, 128), ("4_1", 128, 256), ("4_2", 256, 256), ("5_1", 256, 512), ("5_2", 512, 512),
          ("6_1", 512, 256), ("6_2", 256, 256), ("7_1", 256, 128), ("7_2", 128, 128), ("8_1", 128, 64),
          ("8_2", 64, 64), ("9_1", 64, 32)]
#: the plain convs after each bilinear upsampling: deconvN reads up(cN)
DECONVS = [("deconv5", 512, 256), ("deconv6", 256, 128), ("deconv7", 128, 64), ("deconv8", 64, 32)]
MAX_WIDTH = 2200  # wider inputs are halved first (networks.py: ``if input.size()[3] > 2200``)
MULTIPLE = 16  # four 2×2 poolings
LEAK = 0.2
BN_EPS = 1e-5
#: multiply-adds per padded pixel: 23 convs at their resolutions (README section 3)
MACS_PER_PIXEL = 250_080


def pads(size: int) -> tuple[int, int]:
    """(before, after) reflection padding of one dimension to a multiple of 16 (networks.py pad_tensor)."""
    rest = size % MULTIPLE
    if rest == 0:
        return 0, 0
    total = MULTIPLE - rest
    return total // 2, total - total // 2


def check_size(height: int, width: int) -> None:
    """Reflection padding needs each pad smaller than its side: the authors' code fails below this."""
    if width > MAX_WIDTH:
        height, width = height // 2, width // 2
    for side in (height, width):
        if max(pads(side)) >= side:
            raise ToolkitError(f"enlightengan: input {width}×{height} (after halving) is too small for its "
                               f"reflection padding to a multiple of {MULTIPLE}; each side needs >= 6 px")


def network_input(rgb_u8: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """N×3×H×W uint8 RGB → (x, A): ToTensor + Normalize(0.5, 0.5) in float32, in that order, and the
    attention map N×1×H×W (unaligned_dataset.py). The op order matters for bit-exactness."""
    x = rgb_u8.float().div(255).sub(0.5).div(0.5)
    return x, attention_map(x)


def attention_map(x: torch.Tensor) -> torch.Tensor:
    """A = 1 − (0.299·r + 0.587·g + 0.114·b)/2 with r, g, b = x + 1, left to right in float32."""
    r, g, b = x[:, 0:1] + 1, x[:, 1:2] + 1, x[:, 2:3] + 1
    return 1. - (0.299 * r + 0.587 * g + 0.114 * b) / 2.


def saved_image(output: torch.Tensor) -> np.ndarray:
    """util.tensor2im of batch item 0: H×W×3 uint8 RGB, (v + 1)/2·255 in float32, clipped, truncated."""
    v = output[0].detach().to("cpu", torch.float32).permute(1, 2, 0).numpy()
    v = (v + 1) / 2.0 * 255.0
    return np.minimum(np.maximum(v, 0), 255).astype(np.uint8)


def upsample(t: torch.Tensor, align_corners: bool) -> torch.Tensor:
    """The authors' ``F.upsample(t, scale_factor=2, mode='bilinear')``: under their pinned torch 0.3.1
    that was corner-aligned (``align_corners=True``); torch >= 0.4 defaults to False."""
    return F.interpolate(t, scale_factor=2, mode="bilinear", align_corners=align_corners)


class EnlightenGANGenerator(nn.Module):
    """``Unet_resize_conv`` at the predict options: ``forward(x, A) -> (output, latent)``."""

    def __init__(self, align_corners: bool = True):
        super().__init__()
        self.align_corners = align_corners
        # creation order = the authors' state-dict order: conv1_1, bn1_1, …, deconv5, conv6_1, …
        for name, cin, cout in BLOCKS:
            if name in ("6_1", "7_1", "8_1", "9_1"):  # deconvN precedes conv(N+1)_1
                dname, dcin, dcout = DECONVS[int(name[0]) - 6]
                setattr(self, dname, nn.Conv2d(dcin, dcout, 3, padding=1))
            setattr(self, f"conv{name}", nn.Conv2d(cin, cout, 3, padding=1))
            setattr(self, f"bn{name}", nn.BatchNorm2d(cout, eps=BN_EPS))
        self.conv9_2 = nn.Conv2d(32, 32, 3, padding=1)
        self.conv10 = nn.Conv2d(32, 3, 1)

    def block(self, name: str, t: torch.Tensor) -> torch.Tensor:
        t = F.leaky_relu(getattr(self, f"conv{name}")(t), LEAK)
        return getattr(self, f"bn{name}")(t)

    def forward(self, x: torch.Tensor, attention: torch.Tensor, debug: dict | None = None):
        """The generator on N×3×H×W x in [−1, 1] and N×1×H×W A; ``debug`` collects the padded
        conv1_1 input, bn5_1's output (before ·A5), conv10's output (before ·A, padded) and ``r``,
        that output cropped (the residual at the generator's resolution, halved when W > 2200)."""
        x, (a1, a2, a3, a4, a5), (top, bottom, left, right), halved = prepare(x, attention)

        t = torch.cat([x, a1], 1)
        if debug is not None:
            debug["conv1_1_input"] = t
        c1 = self.block("1_2", self.block("1_1", t))
        c2 = self.block("2_2", self.block("2_1", F.max_pool2d(c1, 2)))
        c3 = self.block("3_2", self.block("3_1", F.max_pool2d(c2, 2)))
        c4 = self.block("4_2", self.block("4_1", F.max_pool2d(c3, 2)))
        t = self.block("5_1", F.max_pool2d(c4, 2))
        if debug is not None:
            debug["bn5_1_output"] = t
        c5 = self.block("5_2", t * a5)

        ac = self.align_corners
        t = torch.cat([self.deconv5(upsample(c5, ac)), c4 * a4], 1)
        c6 = self.block("6_2", self.block("6_1", t))
        t = torch.cat([self.deconv6(upsample(c6, ac)), c3 * a3], 1)
        c7 = self.block("7_2", self.block("7_1", t))
        t = torch.cat([self.deconv7(upsample(c7, ac)), c2 * a2], 1)
        c8 = self.block("8_2", self.block("8_1", t))
        t = torch.cat([self.deconv8(upsample(c8, ac)), c1 * a1], 1)
        c9 = F.leaky_relu(self.conv9_2(self.block("9_1", t)), LEAK)
        r = self.conv10(c9)
        if debug is not None:
            debug["conv10_output"] = r
        latent = r * a1
        output = latent + x
        return finish(output, latent, (top, bottom, left, right), halved, ac, r, debug)


def prepare(x: torch.Tensor, attention: torch.Tensor) -> tuple:
    """Steps 0–1 of the generator: halve inputs wider than 2200 px, reflect-pad x and A to multiples
    of 16, and A at the five U-Net levels (max-pooled). Returns (x, (A1…A5), padding, halved)."""
    halved = x.shape[3] > MAX_WIDTH
    if halved:
        x, attention = F.avg_pool2d(x, 2), F.avg_pool2d(attention, 2)
    check_size(x.shape[2], x.shape[3])
    (top, bottom), (left, right) = pads(x.shape[2]), pads(x.shape[3])
    x = F.pad(x, (left, right, top, bottom), mode="reflect")
    levels = [F.pad(attention, (left, right, top, bottom), mode="reflect")]
    for _ in range(4):
        levels.append(F.max_pool2d(levels[-1], 2))
    return x, tuple(levels), (top, bottom, left, right), halved


def finish(output: torch.Tensor, latent: torch.Tensor, padding: tuple, halved: bool, align_corners: bool,
           residual: torch.Tensor, debug: dict | None):
    """Steps 6–7 of the generator: crop the padding off; upsample the output of a halved input."""
    top, bottom, left, right = padding
    h, w = output.shape[2:]
    output = output[:, :, top:h - bottom, left:w - right]
    latent = latent[:, :, top:h - bottom, left:w - right]
    if debug is not None:
        debug["r"] = residual[:, :, top:h - bottom, left:w - right]
    if halved:
        output = upsample(output, align_corners)
    return output, latent
