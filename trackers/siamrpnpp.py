"""SiamRPN++ with the AlexNet backbone (pysot ``siamrpn_alex_dwxcorr``): anchors, scores and boxes.

Hyper-parameters from pysot's ``experiments/siamrpn_alex_dwxcorr/config.yaml`` over
``pysot/core/config.py`` (``../shared/reference/siamrpn_alex/README.md``): exemplar 127, instance
287, stride 8, score size (287 − 127)//8 + 1 = 21, 5 anchors (ratios 0.33, 0.5, 1, 2, 3; scale 8),
penalty_k 0.16, window influence 0.40, lr 0.30. Outputs are **anchor-major**: flat index
a·441 + 21·row + col; ``cls`` channels 0–4 background, 5–9 foreground; ``loc`` channels
coordinate-major (dx of anchors 0–4, then dy, dw, dh). Crops and post-processing: :mod:`trackers.siamese`.
"""

from __future__ import annotations

import math
from typing import Optional

import numpy as np

from toolkit.core.registry import TRACKERS
from trackers.siamese import SiameseConfig, TorchSiameseTracker, decode_anchor_deltas, hanning_window, \
    softmax_foreground

CONFIG = SiameseConfig(exemplar_size=127, instance_size=287, penalty_k=0.16, window_influence=0.40, lr=0.30)
STRIDE, RATIOS, SCALES = 8, (0.33, 0.5, 1, 2, 3), (8,)
SCORE_SIZE = (CONFIG.instance_size - CONFIG.exemplar_size) // STRIDE + 1  # + TRACK.BASE_SIZE 0
OFFICIAL = "pysot publishes siamrpn_alex_dwxcorr/model.pth in https://github.com/STVIR/pysot/blob/master/MODEL_ZOO.md"


def anchor_shapes(stride: int = STRIDE, ratios=RATIOS, scales=SCALES) -> np.ndarray:
    """pysot ``Anchors``: (w, h) per anchor, with its int() truncations: (104,32) (88,40) (64,64) (40,80) (32,96)."""
    size = stride * stride
    shapes = []
    for r in ratios:
        ws = int(math.sqrt(size * 1.0 / r))
        hs = int(ws * r)
        shapes += [(ws * s, hs * s) for s in scales]
    return np.array(shapes, np.float32)


def generate_anchors(score_size: int = SCORE_SIZE, stride: int = STRIDE) -> np.ndarray:
    """(A·S², 4) float32 anchors (cx, cy, w, h) relative to the crop centre, anchor-major."""
    shapes = anchor_shapes(stride)
    grid = -(score_size // 2) * stride + stride * np.arange(score_size)
    xx, yy = np.meshgrid(grid, grid)  # x fastest
    n = score_size * score_size
    anchors = np.zeros((len(shapes) * n, 4), np.float32)
    anchors[:, 0] = np.tile(xx.ravel(), len(shapes))
    anchors[:, 1] = np.tile(yy.ravel(), len(shapes))
    anchors[:, 2:] = np.repeat(shapes, n, axis=0)
    return anchors


class SiamRPNpp(TorchSiameseTracker):
    """SiamRPN++ AlexNet (pysot siamrpn_alex_dwxcorr); needs --tracker-weights (pysot model zoo)."""

    config = CONFIG
    official = OFFICIAL

    def build_model(self):
        from trackers.models.siamrpn import SiamRPNAlex

        return SiamRPNAlex()

    def __init__(self, weights: Optional[str] = None, device: str = "cpu"):
        super().__init__(weights, device)
        self.anchors = generate_anchors()

    def make_window(self) -> np.ndarray:
        return hanning_window(SCORE_SIZE, len(RATIOS) * len(SCALES))

    def set_template(self, z: np.ndarray) -> None:
        self.model.template(self.torch.from_numpy(z).to(self.device))

    def predict(self, x: np.ndarray):
        out = self.model.track(self.torch.from_numpy(x).to(self.device))
        cls, loc = out["cls"][0].cpu().numpy(), out["loc"][0].cpu().numpy()
        self.last_outputs = {"cls": cls, "loc": loc}
        # (10, 21, 21) → (2, 2205): row 0 = background logits of all anchors, row 1 = foreground
        return softmax_foreground(cls.reshape(2, -1)), decode_anchor_deltas(loc, self.anchors)


TRACKERS.declare("siamrpnpp", f"{__name__}:SiamRPNpp", availability=SiamRPNpp.availability)  # described by its docstring
