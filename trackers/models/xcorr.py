"""Depth-wise cross-correlation, the Siamese matching operator of SiamRPN++ and SiamAPN."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def xcorr_depthwise(search: torch.Tensor, kernel: torch.Tensor) -> torch.Tensor:
    """Correlate each channel of ``search`` with the same channel of ``kernel`` (pysot's grouped conv2d)."""
    batch, channels = kernel.shape[:2]
    x = search.reshape(1, batch * channels, search.shape[2], search.shape[3])
    k = kernel.reshape(batch * channels, 1, kernel.shape[2], kernel.shape[3])
    out = F.conv2d(x, k, groups=batch * channels)
    return out.reshape(batch, channels, out.shape[2], out.shape[3])
