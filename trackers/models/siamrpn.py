"""pysot's ``siamrpn_alex_dwxcorr`` network: AlexNetLegacy backbone + DepthwiseRPN head (no neck, no mask).

State-dict keys are pysot's ``ModelBuilder`` ones (``backbone.features.*``, ``rpn_head.cls.*``,
``rpn_head.loc.*``; ``../shared/reference/siamrpn_alex/state_dict_manifest.json``).
"""

from __future__ import annotations

import torch
from torch import nn

from trackers.models.alexnet import AlexNetLegacy
from trackers.models.xcorr import xcorr_depthwise


class DepthwiseXCorr(nn.Module):
    """pysot ``DepthwiseXCorr``: 3×3 bias-free conv+BN+ReLU on both maps, correlation, 1×1 head."""

    def __init__(self, in_channels: int, hidden: int, out_channels: int):
        super().__init__()
        self.conv_kernel = nn.Sequential(nn.Conv2d(in_channels, hidden, 3, bias=False),
                                         nn.BatchNorm2d(hidden), nn.ReLU(inplace=True))
        self.conv_search = nn.Sequential(nn.Conv2d(in_channels, hidden, 3, bias=False),
                                         nn.BatchNorm2d(hidden), nn.ReLU(inplace=True))
        self.head = nn.Sequential(nn.Conv2d(hidden, hidden, 1, bias=False), nn.BatchNorm2d(hidden),
                                  nn.ReLU(inplace=True), nn.Conv2d(hidden, out_channels, 1))

    def forward(self, kernel, search):
        return self.head(xcorr_depthwise(self.conv_search(search), self.conv_kernel(kernel)))


class DepthwiseRPN(nn.Module):
    """Two independent branches: ``cls`` (2 logits per anchor) and ``loc`` (4 deltas per anchor)."""

    def __init__(self, anchor_num: int = 5, in_channels: int = 256, out_channels: int = 256):
        super().__init__()
        self.cls = DepthwiseXCorr(in_channels, out_channels, 2 * anchor_num)
        self.loc = DepthwiseXCorr(in_channels, out_channels, 4 * anchor_num)

    def forward(self, z_f, x_f):
        return self.cls(z_f, x_f), self.loc(z_f, x_f)


class SiamRPNAlex(nn.Module):
    """``ModelBuilder`` for siamrpn_alex_dwxcorr: ``template(z)`` stores the feature, ``track(x)`` → (cls, loc)."""

    def __init__(self):
        super().__init__()
        self.backbone = AlexNetLegacy()
        self.rpn_head = DepthwiseRPN(anchor_num=5, in_channels=256, out_channels=256)
        self.zf = None

    @torch.inference_mode()
    def template(self, z: torch.Tensor) -> torch.Tensor:
        self.zf = self.backbone(z)
        return self.zf

    @torch.inference_mode()
    def track(self, x: torch.Tensor) -> dict:
        xf = self.backbone(x)
        cls, loc = self.rpn_head(self.zf, xf)
        return {"cls": cls, "loc": loc, "xf": xf}
