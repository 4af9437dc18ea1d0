"""The two AlexNet backbones of pysot: ``AlexNetLegacy`` (SiamRPN++ AlexNet) and ``AlexNet`` (SiamAPN).

Channels 3→96→256→384→384→256, no padding; BatchNorm comes *before* the max-pool, the ReLU after
it, and the last block has no ReLU (pysot ``models/backbone/alexnet.py``). The two differ only in
module layout, which fixes the checkpoint keys: one ``features`` Sequential vs ``layer1``…``layer5``
(SiamAPN's variant also returns the layer-4 map for its anchor proposal network).
"""

from __future__ import annotations

from torch import nn

CHANNELS = (3, 96, 256, 384, 384, 256)


def _blocks() -> list[list[nn.Module]]:
    c = CHANNELS
    return [
        [nn.Conv2d(c[0], c[1], kernel_size=11, stride=2), nn.BatchNorm2d(c[1]),
         nn.MaxPool2d(kernel_size=3, stride=2), nn.ReLU(inplace=True)],
        [nn.Conv2d(c[1], c[2], kernel_size=5), nn.BatchNorm2d(c[2]),
         nn.MaxPool2d(kernel_size=3, stride=2), nn.ReLU(inplace=True)],
        [nn.Conv2d(c[2], c[3], kernel_size=3), nn.BatchNorm2d(c[3]), nn.ReLU(inplace=True)],
        [nn.Conv2d(c[3], c[4], kernel_size=3), nn.BatchNorm2d(c[4]), nn.ReLU(inplace=True)],
        [nn.Conv2d(c[4], c[5], kernel_size=3), nn.BatchNorm2d(c[5])],
    ]


class AlexNetLegacy(nn.Module):
    """pysot ``alexnetlegacy``: keys ``features.0`` … ``features.15``; returns the last feature map."""

    def __init__(self):
        super().__init__()
        self.features = nn.Sequential(*[m for block in _blocks() for m in block])

    def forward(self, x):
        return self.features(x)


class AlexNet(nn.Module):
    """SiamAPN's ``AlexNet``: keys ``layer1`` … ``layer5``; returns (layer-4 map, layer-5 map)."""

    def __init__(self):
        super().__init__()
        blocks = _blocks()
        self.layer1, self.layer2, self.layer3, self.layer4, self.layer5 = (nn.Sequential(*b) for b in blocks)

    def forward(self, x):
        x = self.layer3(self.layer2(self.layer1(x)))
        f4 = self.layer4(x)
        return f4, self.layer5(f4)
