"""SiamAPN's network (vision4robotics/SiamAPN ``ModelBuilderAPN``): AlexNet + anchor proposal net + cls/loc net.

Layout read from the authors' code (``../shared/reference/siamapn/README.md``, keys as in
``state_dict_manifest.json``):

* ``backbone`` (:class:`~trackers.models.alexnet.AlexNet`) returns (f4: 384 ch, f5: 256 ch).
* ``grader`` (the APN): 3×3 conv+BN+ReLU on the search f4 (``conv1``) and template f4 (``conv2``),
  depth-wise correlation → ``ress`` (384×21×21), ``conv_shape`` → 4 maps (left, right, top, bottom)/143.
* ``new`` (classification/regression, GroupNorm 32): correlation of f5 (``conv1`` search,
  ``conv2`` template) → ``resize``; ``conv_offset`` on ``ress``; concatenation (resize first) →
  ReLU → ``add`` = ConvTranspose2d 512→256, 3×3 → ``convcls`` → ``cls1``, ``cls2`` (2 logits),
  ``cls3`` (1 logit); ``convloc`` → ``loc`` (dx, dy, dw, dh).
"""

from __future__ import annotations

import torch
from torch import nn

from trackers.models.alexnet import AlexNet
from trackers.models.xcorr import xcorr_depthwise

GROUPS = 32  # cfg.TRAIN.groupchannel


def _conv_bn_relu(cin: int, cout: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, 3), nn.BatchNorm2d(cout), nn.ReLU(inplace=True))


def _conv_gn_relu(cin: int, cout: int) -> list[nn.Module]:
    return [nn.Conv2d(cin, cout, 3, padding=1), nn.GroupNorm(GROUPS, cout), nn.ReLU(inplace=True)]


class APN(nn.Module):
    """Anchor proposal network on layer 4: per-position anchor extents from the correlation map."""

    def __init__(self, channels: int = 384):
        super().__init__()
        self.conv_shape = nn.Sequential(nn.Conv2d(channels, channels, 3, padding=1), nn.BatchNorm2d(channels),
                                        nn.ReLU(inplace=True), nn.Conv2d(channels, 4, 3, padding=1))
        self.conv1 = _conv_bn_relu(channels, channels)
        self.conv2 = _conv_bn_relu(channels, channels)

    def forward(self, x_f4, z_f4):
        ress = xcorr_depthwise(self.conv1(x_f4), self.conv2(z_f4))
        return self.conv_shape(ress), ress


class ClsAndLoc(nn.Module):
    """The authors' ``clsandloc``: layer-5 correlation fused with the APN map, three score heads and loc."""

    def __init__(self, channels: int = 256, apn_channels: int = 384):
        super().__init__()
        self.conv1 = _conv_bn_relu(channels, channels)
        self.conv2 = _conv_bn_relu(channels, channels)
        self.convloc = nn.Sequential(*_conv_gn_relu(channels, channels), *_conv_gn_relu(channels, channels),
                                     nn.Conv2d(channels, 4, 3, padding=1))
        self.convcls = nn.Sequential(*_conv_gn_relu(channels, channels), *_conv_gn_relu(channels, channels))
        self.conv_offset = nn.Sequential(*_conv_gn_relu(apn_channels, channels), nn.Conv2d(channels, channels, 3))
        self.add = nn.ConvTranspose2d(2 * channels, channels, 3, 1)
        self.resize = nn.Sequential(*_conv_gn_relu(channels, channels), nn.Conv2d(channels, channels, 3))
        self.relu = nn.ReLU(inplace=True)
        self.cls1 = nn.Conv2d(channels, 2, 3, padding=1)
        self.cls2 = nn.Conv2d(channels, 2, 3, padding=1)
        self.cls3 = nn.Conv2d(channels, 1, 3, padding=1)

    def forward(self, x_f5, z_f5, ress):
        res = self.resize(xcorr_depthwise(self.conv1(x_f5), self.conv2(z_f5)))
        res = self.add(self.relu(torch.cat((res, self.conv_offset(ress)), 1)))
        cls = self.convcls(res)
        return self.cls1(cls), self.cls2(cls), self.cls3(cls), self.convloc(res)


class SiamAPNModel(nn.Module):
    """``ModelBuilderAPN``: ``template(z)`` stores (f4, f5); ``track(x)`` → cls1, cls2, cls3, loc, ranchors."""

    def __init__(self):
        super().__init__()
        self.backbone = AlexNet()
        self.grader = APN()
        self.new = ClsAndLoc()
        self.zf = None

    @torch.inference_mode()
    def template(self, z: torch.Tensor):
        self.zf = self.backbone(z)
        return self.zf

    @torch.inference_mode()
    def track(self, x: torch.Tensor) -> dict:
        xf = self.backbone(x)
        ranchors, ress = self.grader(xf[0], self.zf[0])
        cls1, cls2, cls3, loc = self.new(xf[1], self.zf[1], ress)
        return {"cls1": cls1, "cls2": cls2, "cls3": cls3, "loc": loc, "ranchors": ranchors,
                "xf": xf, "ress": ress}
