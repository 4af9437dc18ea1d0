"""DiMPnet (pytracking ``ltr.models.tracking.dimpnet``) for dimp50 / prdimp50, in the checkpoints' state-dict layout.

Module names follow the authors' modules so that a released ``dimp50.pth`` / ``prdimp50.pth`` loads
strictly (``../shared/reference/dimp/state_dict_layout.json``; constructor arguments from
``ltr/train_settings/dimp/{dimp50,prdimp50}.py``, see ``../shared/reference/dimp/README.md``):

* ``feature_extractor``: ResNet-50 (``ltr/models/backbone/resnet.py``; stride on the 3×3 conv of
  each stage's first block, BN eps 1e-5 in eval mode). Only layer2 (stride 8, 512 ch) and layer3
  (stride 16, 1024 ch) are computed; layer4 and fc exist only to hold the checkpoint's tensors.
* ``classifier.feature_extractor``: Conv2d 1024→512 3×3 (no bias) + InstanceL2Norm with scale
  sqrt(1/(512·4·4)) (``residual_bottleneck(num_blocks=0, final_conv=True)``).
* ``classifier.filter_initializer``: ``FilterInitializerLinear`` (3×3 conv 512→512 with bias,
  PrRoIPool 4×4 @1/16, mean over samples, ``filter_norm=False``).
* ``classifier.filter_optimizer``: the learned scalars / 1×1 convs of ``DiMPSteepestDescentGN``
  (dimp50) or ``PrDiMPSteepestDescentNewton`` (prdimp50); the iterations live in :mod:`.optim`.
* ``bb_regressor``: ``AtomIoUNet(input_dim=(512, 1024), pred_input_dim=(256, 256),
  pred_inter_dim=(256, 256))``.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import torch
import torch.nn.functional as F
from torch import nn

from trackers.dimp.prroi import prroi_pool2d

FILTER_SIZE = 4  # train settings: filter_size=4
OUT_FEATURE_DIM = 512  # train settings: out_feature_dim=512
FEAT_STRIDE = 16  # dimpnet50 default feat_stride=16 (layer3)
NUM_DIST_BINS = 100  # dimp50 train settings: num_dist_bins=100
BIN_DISPLACEMENT = 0.1  # dimp50 train settings: bin_displacement=0.1
IMAGE_MEAN = (0.485, 0.456, 0.406)  # NetWithBackbone defaults (pytracking/features/net_wrappers.py)
IMAGE_STD = (0.229, 0.224, 0.225)


# -- ResNet-50 --------------------------------------------------------------------------------------------------
class Bottleneck(nn.Module):
    """ResNet bottleneck (1×1, 3×3 with the stride, 1×1 ×4) with an optional 1×1/stride downsample."""

    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1, downsample: nn.Module | None = None):
        super().__init__()
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, planes * 4, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(planes * 4)
        self.relu = nn.ReLU(inplace=True)
        self.downsample = downsample

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        residual = x if self.downsample is None else self.downsample(x)
        out = self.relu(self.bn1(self.conv1(x)))
        out = self.relu(self.bn2(self.conv2(out)))
        out = self.bn3(self.conv3(out))
        return self.relu(out + residual)


def _layer(inplanes: int, planes: int, blocks: int, stride: int) -> nn.Sequential:
    downsample = None
    if stride != 1 or inplanes != planes * 4:
        downsample = nn.Sequential(nn.Conv2d(inplanes, planes * 4, 1, stride=stride, bias=False),
                                   nn.BatchNorm2d(planes * 4))
    layers = [Bottleneck(inplanes, planes, stride, downsample)]
    layers += [Bottleneck(planes * 4, planes) for _ in range(1, blocks)]
    return nn.Sequential(*layers)


class ResNet50(nn.Module):
    """ResNet-50 that returns {'layer2', 'layer3'} and stops there (as pytracking's ResNet.forward)."""

    def __init__(self):
        super().__init__()
        self.conv1 = nn.Conv2d(3, 64, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(64)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        self.layer1 = _layer(64, 64, 3, 1)
        self.layer2 = _layer(256, 128, 4, 2)
        self.layer3 = _layer(512, 256, 6, 2)
        self.layer4 = _layer(1024, 512, 3, 2)  # in the checkpoint; never run
        self.fc = nn.Linear(2048, 1000)  # in the checkpoint; never run

    def forward(self, x: torch.Tensor) -> "OrderedDict[str, torch.Tensor]":
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        layer2 = self.layer2(self.layer1(x))
        layer3 = self.layer3(layer2)
        return OrderedDict(layer2=layer2, layer3=layer3)


# -- classifier -------------------------------------------------------------------------------------------------
class InstanceL2Norm(nn.Module):
    """x·scale·sqrt(C·H·W / (Σx² + eps)) per sample (``ltr/models/layers/normalization.py``, size_average)."""

    def __init__(self, scale: float, eps: float = 1e-5):
        super().__init__()
        self.scale, self.eps = scale, eps

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        sq = torch.sum((x * x).view(x.shape[0], 1, 1, -1), dim=3, keepdim=True)
        return x * (self.scale * ((x.shape[1] * x.shape[2] * x.shape[3]) / (sq + self.eps)).sqrt())


class FilterInitializerLinear(nn.Module):
    """3×3 conv, PrRoIPool of each training box into a 4×4 filter, mean over the samples."""

    def __init__(self, feature_dim: int = OUT_FEATURE_DIM, filter_size: int = FILTER_SIZE):
        super().__init__()
        self.filter_size = filter_size
        self.filter_conv = nn.Conv2d(feature_dim, feature_dim, 3, padding=1)

    def forward(self, feat: torch.Tensor, boxes: torch.Tensor) -> torch.Tensor:
        """feat (N, C, H, W), boxes (N, 4) [x0, y0, w, h] patch pixels → filter (1, C, 4, 4)."""
        num_images = feat.shape[0]
        feat = self.filter_conv(feat)
        rois = torch.cat((torch.arange(num_images, dtype=torch.float32, device=boxes.device).view(-1, 1),
                          boxes[:, :2], boxes[:, :2] + boxes[:, 2:]), dim=1)
        weights = prroi_pool2d(feat, rois, self.filter_size, self.filter_size, 1.0 / FEAT_STRIDE)
        if num_images > 1:
            weights = weights.reshape(num_images, -1, *weights.shape[-3:]).mean(dim=0)
        return weights


class DiMPOptimizerParams(nn.Module):
    """Learned parts of ``DiMPSteepestDescentGN``: step length, regulariser and the label/mask/weight 1×1 convs."""

    def __init__(self):
        super().__init__()
        self.log_step_length = nn.Parameter(torch.zeros(1))
        self.filter_reg = nn.Parameter(torch.zeros(1))
        self.label_map_predictor = nn.Conv2d(NUM_DIST_BINS, 1, 1, bias=False)
        self.target_mask_predictor = nn.Sequential(nn.Conv2d(NUM_DIST_BINS, 1, 1, bias=False), nn.Sigmoid())
        self.spatial_weight_predictor = nn.Conv2d(NUM_DIST_BINS, 1, 1, bias=False)


class PrDiMPOptimizerParams(nn.Module):
    """Learned parts of ``PrDiMPSteepestDescentNewton``: step length and regulariser only."""

    def __init__(self):
        super().__init__()
        self.log_step_length = nn.Parameter(torch.zeros(1))
        self.filter_reg = nn.Parameter(torch.zeros(1))


class Classifier(nn.Module):
    """``LinearFilter``: classification features, filter initialiser, optimiser parameters."""

    def __init__(self, variant: str):
        super().__init__()
        self.filter_size = FILTER_SIZE
        norm_scale = math.sqrt(1.0 / (OUT_FEATURE_DIM * FILTER_SIZE * FILTER_SIZE))
        self.feature_extractor = nn.Sequential(nn.Conv2d(1024, OUT_FEATURE_DIM, 3, padding=1, bias=False),
                                               InstanceL2Norm(norm_scale))
        self.filter_initializer = FilterInitializerLinear()
        self.filter_optimizer = DiMPOptimizerParams() if variant == "dimp50" else PrDiMPOptimizerParams()


# -- IoU-Net ----------------------------------------------------------------------------------------------------
def _conv_bn_relu(cin: int, cout: int, kernel: int = 3, padding: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, cout, kernel, padding=padding, bias=True), nn.BatchNorm2d(cout),
                         nn.ReLU(inplace=True))


class LinearBlock(nn.Module):
    """Linear on the flattened (C-major) pooled map, then BN (as a 1×1 map) and ReLU."""

    def __init__(self, cin: int, cout: int, size: int):
        super().__init__()
        self.linear = nn.Linear(cin * size * size, cout)
        self.bn = nn.BatchNorm2d(cout)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.linear(x.reshape(x.shape[0], -1))
        x = self.relu(self.bn(x.reshape(x.shape[0], x.shape[1], 1, 1)))
        return x.reshape(x.shape[0], -1)


def _rois(boxes: torch.Tensor, batch: int = 0) -> torch.Tensor:
    """(P, 4) [x0, y0, w, h] → (P, 5) [batch, x0, y0, x1, y1]."""
    index = torch.full((boxes.shape[0], 1), float(batch), dtype=boxes.dtype, device=boxes.device)
    return torch.cat((index, boxes[:, :2], boxes[:, :2] + boxes[:, 2:]), dim=1)


class AtomIoUNet(nn.Module):
    """ATOM's IoU predictor: modulation from the reference box, IoU of proposals in the test features."""

    def __init__(self, input_dim=(512, 1024), pred_input_dim=(256, 256), pred_inter_dim=(256, 256)):
        super().__init__()
        self.conv3_1r = _conv_bn_relu(input_dim[0], 128)
        self.conv3_1t = _conv_bn_relu(input_dim[0], 256)
        self.conv3_2t = _conv_bn_relu(256, pred_input_dim[0])
        self.fc3_1r = _conv_bn_relu(128, 256, 3, padding=0)
        self.conv4_1r = _conv_bn_relu(input_dim[1], 256)
        self.conv4_1t = _conv_bn_relu(input_dim[1], 256)
        self.conv4_2t = _conv_bn_relu(256, pred_input_dim[1])
        self.fc34_3r = _conv_bn_relu(256 + 256, pred_input_dim[0], 1, padding=0)
        self.fc34_4r = _conv_bn_relu(256 + 256, pred_input_dim[1], 1, padding=0)
        self.fc3_rt = LinearBlock(pred_input_dim[0], pred_inter_dim[0], 5)
        self.fc4_rt = LinearBlock(pred_input_dim[1], pred_inter_dim[1], 3)
        self.iou_predictor = nn.Linear(pred_inter_dim[0] + pred_inter_dim[1], 1, bias=True)

    def get_modulation(self, feat2: torch.Tensor, feat3: torch.Tensor, boxes: torch.Tensor):
        """Reference layer2/layer3 features (B, ...) and boxes (B, 4) → modulation vectors (B, 256, 1, 1) ×2."""
        rois = torch.cat((torch.arange(boxes.shape[0], dtype=torch.float32, device=boxes.device).view(-1, 1),
                          boxes[:, :2], boxes[:, :2] + boxes[:, 2:]), dim=1)
        roi3r = prroi_pool2d(self.conv3_1r(feat2), rois, 3, 3, 1 / 8)
        roi4r = prroi_pool2d(self.conv4_1r(feat3), rois, 1, 1, 1 / 16)
        fc34_r = torch.cat((self.fc3_1r(roi3r), roi4r), dim=1)
        return self.fc34_3r(fc34_r), self.fc34_4r(fc34_r)

    def get_iou_feat(self, feat2: torch.Tensor, feat3: torch.Tensor):
        return self.conv3_2t(self.conv3_1t(feat2)), self.conv4_2t(self.conv4_1t(feat3))

    @staticmethod
    def modulate(modulation, iou_feat):
        """Test features × modulation vectors, channel-wise, kept in float64 for the pooling.

        The product is the float32 product of pytracking's ``predict_iou``; computing it once per
        frame instead of once per refinement step changes no bit.
        """
        (m3, m4), (c3, c4) = modulation, iou_feat
        return ((c3 * m3.reshape(1, -1, 1, 1)).double(), (c4 * m4.reshape(1, -1, 1, 1)).double())

    def predict_iou_modulated(self, attended, proposals: torch.Tensor) -> torch.Tensor:
        """:meth:`modulate`'s output for one sample and proposals (P, 4) [x0, y0, w, h] → IoU (P,)."""
        c3_att, c4_att = attended
        rois = _rois(proposals)
        fc3 = self.fc3_rt(prroi_pool2d(c3_att, rois, 5, 5, 1 / 8, out_dtype=torch.float32))
        fc4 = self.fc4_rt(prroi_pool2d(c4_att, rois, 3, 3, 1 / 16, out_dtype=torch.float32))
        return self.iou_predictor(torch.cat((fc3, fc4), dim=1)).reshape(-1)

    def predict_iou(self, modulation, iou_feat, proposals: torch.Tensor) -> torch.Tensor:
        """Modulation (256,1,1) ×2, test features of one sample (1, 256, H, W) ×2, proposals (P, 4) → IoU (P,)."""
        return self.predict_iou_modulated(self.modulate(modulation, iou_feat), proposals)


class DiMPNet(nn.Module):
    """The whole network: backbone, classifier and IoU-Net under the checkpoint's names."""

    def __init__(self, variant: str):
        super().__init__()
        if variant not in ("dimp50", "prdimp50"):
            raise ValueError(f"unknown DiMP variant {variant!r}")
        self.variant = variant
        self.feature_extractor = ResNet50()
        self.classifier = Classifier(variant)
        self.bb_regressor = AtomIoUNet()
        self.register_buffer("_mean", torch.tensor(IMAGE_MEAN).view(1, -1, 1, 1), persistent=False)
        self.register_buffer("_std", torch.tensor(IMAGE_STD).view(1, -1, 1, 1), persistent=False)
        self.fast_backbone: nn.Module | None = None  # set by :func:`trackers.dimp.fast.fuse_backbone`

    def extract_backbone(self, patches: torch.Tensor) -> "OrderedDict[str, torch.Tensor]":
        """RGB patches, float 0–255 (N, 3, H, W) → {'layer2', 'layer3'} (NetWithBackbone.extract_backbone)."""
        im = patches / 255
        im -= self._mean
        im /= self._std
        backbone = self.fast_backbone if self.fast_backbone is not None else self.feature_extractor
        return backbone(im)

    def classification_features(self, layer3: torch.Tensor) -> torch.Tensor:
        return self.classifier.feature_extractor(layer3)


def apply_filter(feat: torch.Tensor, filt: torch.Tensor) -> torch.Tensor:
    """Scores (N, 1, H+1, W+1) of features (N, C, H, W) under the filter (1, C, 4, 4), padding 2."""
    return F.conv2d(feat, filt, padding=(filt.shape[-2] // 2, filt.shape[-1] // 2))


def apply_feat_transpose(feat: torch.Tensor, residual: torch.Tensor, filter_size=(FILTER_SIZE, FILTER_SIZE)):
    """Adjoint of :func:`apply_filter` w.r.t. the filter, summed over samples → (1, C, fh, fw).

    The eval-mode path of pytracking's ``apply_feat_transpose`` (``_apply_feat_transpose_v2``): a
    grouped correlation of each residual map with its sample's features, then a flip.
    """
    n = feat.shape[0]
    pad = [(k - 1) // 2 for k in filter_size]
    grad = F.conv2d(residual.reshape(1, -1, residual.shape[-2], residual.shape[-1]),
                    feat.reshape(-1, 1, feat.shape[-2], feat.shape[-1]), padding=pad, groups=n)
    return grad.view(n, 1, -1, grad.shape[-2], grad.shape[-1]).sum(dim=0).flip((2, 3))
