"""HighlightNet (Dong et al., IROS 2022) in the tracking placement of LDEnhancer's ``SOT_test``.

Registered as ``highlightnet``. The network (:mod:`enhancers.highlightnet.model`) is the authors',
so their ``Epoch99.pth`` (14,951 parameters) loads strictly; any crop size, no padding. The CPU path
is :mod:`enhancers.highlightnet.fast`. The authors' tracking code, as committed, clamps the tuple the
network returns and raises a TypeError; this is its evident intent, the enhanced image (element 0),
as their image script takes it (``../shared/reference/highlightnet/README.md`` §4). Weights: the tag
``highlightnet.authors`` (declared in its package) or any file given as ``weights``.
"""

from __future__ import annotations

import torch

from enhancers.highlightnet.fast import FastHighlightNet
from enhancers.highlightnet.model import HighlightNetModule, V_HIGH, V_LOW, TRUNCATION_BELOW, tracking_placement
from enhancers.placement import PlacementEnhancer

__all__ = ["HighlightNet", "HighlightNetModule"]


class HighlightNet(PlacementEnhancer):
    """The authors' network on a crop, element 0 of its output (description, tags: :mod:`enhancers.highlightnet`)."""

    peak_bytes_per_pixel = 172  # measured at full resolution (docs/memory.md)

    model_class = HighlightNetModule
    placement = staticmethod(tracking_placement)
    fast_class = FastHighlightNet

    #: ONNX outputs (:mod:`enhancers.export`): the crop clamped to [0, 1], and the exponent map r
    export_outputs = ("enhanced", "r")

    def export_graph(self, dynamic: bool = False) -> torch.nn.Module:
        """``image`` (B×3×H×W RGB/255) → (enhanced, r), standard ONNX operators; any size."""
        return _ExportGraph(self.model, self.channels == "bgr")


class _ExportGraph(torch.nn.Module):
    """The placement with the levels kept as tensors (the authors' ``.item()`` would freeze them in a trace)."""

    def __init__(self, model: HighlightNetModule, bgr: bool):
        super().__init__()
        self.model, self.bgr = model, bgr

    def forward(self, image: torch.Tensor):
        x = image.flip(1) if self.bgr else image
        v = self.model.mean_channel(x)
        r = self.model.exponent_map(v)
        levels = self.model.levels(v)[:, :, None, None]
        gamma, threshold = 0.1 * levels[:, 0:1] + 0.2, 0.04 * levels[:, 1:2] + 0.06
        low = torch.full_like(v, V_LOW)
        v0 = torch.where(v < V_LOW, low, torch.where(v > V_HIGH, torch.full_like(v, V_HIGH), v))
        truncation = 400 * torch.pow(threshold - v, 3)
        ev = torch.pow(v0, torch.pow(gamma, r)) - torch.where(truncation < TRUNCATION_BELOW, low, truncation)
        out = (x / (v + V_LOW) * ev).clamp(0, 1)
        return (out.flip(1) if self.bgr else out), r
