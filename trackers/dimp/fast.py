"""The backbone's fast inference path: eval-mode BatchNorm folded into the convolutions, channels-last memory.

``fuse_backbone(resnet)`` returns a module computing the same ``{'layer2', 'layer3'}`` as
:class:`trackers.dimp.network.ResNet50` in eval mode, ``fuse_iou_features(bb_regressor)`` the same
as ``AtomIoUNet.get_iou_feat`` (within float32 rounding, ~5e-6 relative; the tests check 1e-5
of the plain modules on real patches). Folding: ``w' = w·γ/sqrt(var + eps)``,
``b' = β − mean·γ/sqrt(var + eps)``, computed in float64 then stored in the conv's dtype.
"""

from __future__ import annotations

from collections import OrderedDict

import torch
from torch import nn


def fold_conv_bn(conv: nn.Conv2d, bn: nn.BatchNorm2d) -> nn.Conv2d:
    """A conv with bias equal to ``bn(conv(x))`` for an eval-mode BN."""
    fused = nn.Conv2d(conv.in_channels, conv.out_channels, conv.kernel_size, stride=conv.stride,
                      padding=conv.padding, dilation=conv.dilation, groups=conv.groups, bias=True)
    w = conv.weight.detach().double()
    scale = bn.weight.detach().double() / torch.sqrt(bn.running_var.detach().double() + bn.eps)
    bias = conv.bias.detach().double() if conv.bias is not None else torch.zeros_like(scale)
    fused.weight.data = (w * scale.view(-1, 1, 1, 1)).to(conv.weight.dtype)
    fused.bias.data = (bn.bias.detach().double() + (bias - bn.running_mean.detach().double()) * scale
                       ).to(conv.weight.dtype)
    fused.to(conv.weight.device)
    for p in fused.parameters():
        p.requires_grad_(False)
    return fused


class _FusedBottleneck(nn.Module):
    def __init__(self, block):
        super().__init__()
        self.conv1 = fold_conv_bn(block.conv1, block.bn1)
        self.conv2 = fold_conv_bn(block.conv2, block.bn2)
        self.conv3 = fold_conv_bn(block.conv3, block.bn3)
        self.downsample = None if block.downsample is None else fold_conv_bn(block.downsample[0], block.downsample[1])

    def forward(self, x):
        residual = x if self.downsample is None else self.downsample(x)
        out = torch.relu_(self.conv1(x))
        out = torch.relu_(self.conv2(out))
        out = self.conv3(out)
        return torch.relu_(out.add_(residual))


class FusedResNet50(nn.Module):
    """conv1+bn1 folded, maxpool, layer1–3 of folded bottlenecks; channels-last inside, contiguous outputs."""

    def __init__(self, resnet):
        super().__init__()
        self.conv1 = fold_conv_bn(resnet.conv1, resnet.bn1)
        self.maxpool = resnet.maxpool
        self.layer1 = nn.Sequential(*[_FusedBottleneck(b) for b in resnet.layer1])
        self.layer2 = nn.Sequential(*[_FusedBottleneck(b) for b in resnet.layer2])
        self.layer3 = nn.Sequential(*[_FusedBottleneck(b) for b in resnet.layer3])
        self.to(memory_format=torch.channels_last)

    def forward(self, x: torch.Tensor) -> "OrderedDict[str, torch.Tensor]":
        x = x.contiguous(memory_format=torch.channels_last)
        x = self.maxpool(torch.relu_(self.conv1(x)))
        layer2 = self.layer2(self.layer1(x))
        layer3 = self.layer3(layer2)
        # the classifier, IoU-Net and PrRoIPool expect ordinary (NCHW-contiguous) tensors
        return OrderedDict(layer2=layer2.contiguous(), layer3=layer3.contiguous())


def fuse_backbone(resnet) -> FusedResNet50:
    return FusedResNet50(resnet).eval()


class FusedIoUFeatures(nn.Module):
    """The IoU-Net's test branch (conv3_1t/3_2t on layer2, conv4_1t/4_2t on layer3) with BN folded, channels-last."""

    def __init__(self, bb_regressor):
        super().__init__()
        self.c31 = fold_conv_bn(bb_regressor.conv3_1t[0], bb_regressor.conv3_1t[1])
        self.c32 = fold_conv_bn(bb_regressor.conv3_2t[0], bb_regressor.conv3_2t[1])
        self.c41 = fold_conv_bn(bb_regressor.conv4_1t[0], bb_regressor.conv4_1t[1])
        self.c42 = fold_conv_bn(bb_regressor.conv4_2t[0], bb_regressor.conv4_2t[1])
        self.to(memory_format=torch.channels_last)

    def forward(self, feat2: torch.Tensor, feat3: torch.Tensor):
        cl = torch.channels_last
        c3 = torch.relu_(self.c32(torch.relu_(self.c31(feat2.contiguous(memory_format=cl)))))
        c4 = torch.relu_(self.c42(torch.relu_(self.c41(feat3.contiguous(memory_format=cl)))))
        return c3.contiguous(), c4.contiguous()


def fuse_iou_features(bb_regressor) -> FusedIoUFeatures:
    return FusedIoUFeatures(bb_regressor).eval()
