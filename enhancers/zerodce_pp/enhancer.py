"""Zero-DCE++ (Li, Guo, Loy, TPAMI 2021) in the tracking placement of LDEnhancer's ``SOT_test``.

Registered as ``zerodce_pp``. The network (:mod:`enhancers.zerodce_pp.model`) is the authors', so
their ``Epoch99.pth`` (``Zero-DCE++/snapshots_Zero_DCE++``, 10,561 parameters) loads strictly; its
curve map is estimated at 1/12 of the crop's resolution, the crop reflect-padded at the bottom and
right to a multiple of 12 as the authors' tracking code does (sides of 1–6 px, where that code
raises, are reflected repeatedly). The CPU path is :mod:`enhancers.zerodce_pp.fast`. Not Zero-DCE
(``zerodce``): another network, and its ``Epoch99.pth`` does not fit this one. Weights: the tag
``zerodce_pp.authors`` (declared in its package) or any file given as ``weights``; the
authors' licence is CC BY-NC 4.0 (academic research only).
"""

from __future__ import annotations

import torch

from enhancers.placement import PlacementEnhancer
from enhancers.zerodce_pp.fast import FastZeroDCEPP
from enhancers.zerodce_pp.model import ZeroDCEPPNet, reflect_pad, padding, tracking_placement
from toolkit.core.errors import ToolkitError

__all__ = ["ZeroDCEPP", "ZeroDCEPPNet"]


class ZeroDCEPP(PlacementEnhancer):
    """The authors' network in LDEnhancer's tracking placement (description, tags: :mod:`enhancers.zerodce_pp`)."""

    peak_bytes_per_pixel = 34  # measured at full resolution (docs/memory.md)

    model_class = ZeroDCEPPNet
    placement = staticmethod(tracking_placement)
    fast_class = FastZeroDCEPP

    #: ONNX outputs (:mod:`enhancers.export`): the crop clamped to [0, 1], and the low-resolution curve map
    export_outputs = ("enhanced", "curve")

    def export_graph(self, dynamic: bool = False) -> torch.nn.Module:
        """``image`` (1×3×H×W RGB/255) → (enhanced, curve): the placement with the padding of its size."""
        if dynamic:
            raise ToolkitError("zerodce_pp: --dynamic-size is not supported: the reflection padding to a multiple "
                               "of 12 depends on the size; export per --size")
        return _ExportGraph(self.model, self.channels == "bgr")


class _ExportGraph(torch.nn.Module):
    def __init__(self, model: ZeroDCEPPNet, bgr: bool):
        super().__init__()
        self.model, self.bgr = model, bgr

    def forward(self, image: torch.Tensor):
        x = image.flip(1) if self.bgr else image
        height, width = x.shape[-2:]
        padded = reflect_pad(x, padding(height), padding(width))
        curve = self.model.curve(self.model.downscale(padded))
        out = self.model.apply_curve(padded, self.model.upsample(curve))[:, :, :height, :width].clamp(0, 1)
        return (out.flip(1) if self.bgr else out), curve
